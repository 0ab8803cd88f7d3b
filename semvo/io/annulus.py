"""The annulus of a panoramic annular lens measured from its frames: a dark centre (the blind spot
round the axis) and a dark outside (beyond the lens' image circle) around a lit ring.

Sequences whose calibration gives no annulus estimate it from their first frames
(`annulus_from_frames`, around the calibration's centre); `semvo calib --annulus-from IMAGE`
measures it from one frame, its centre included (`measure_annulus`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np

ANNULUS_FRAMES = 10
"""Frames a sequence without an annulus in its calibration estimates it from."""
DARK_LEVEL = 12
"""Grey level below which a pixel counts as outside the lens' image circle."""
LIT_SHARE = 0.5
"""A radius belongs to the ring when more than this share of its pixels is lit."""
NOISE_KERNEL_PX = 5
"""Median filter (px) that `measure_annulus` applies first: sensor noise on the dark parts must
not light them."""


@dataclass(frozen=True)
class Annulus:
    """The lit ring: radii `r_min`..`r_max` (px) around `center` (x, y) = (column, row), px."""

    center: tuple[float, float]
    r_min: float
    r_max: float


def lit_pixels(images: Iterable[np.ndarray]) -> np.ndarray:
    """bool [H, W]: pixels brighter than DARK_LEVEL in at least one of `images` (uint8 [H, W] grey
    or [H, W, 3], one size)."""
    lit = None
    for image in images:
        grey = image if image.ndim == 2 else image.max(axis=2)
        lit = grey > DARK_LEVEL if lit is None else lit | (grey > DARK_LEVEL)
    if lit is None:
        raise ValueError("no image to find the annulus in")
    return lit


def ring_radii(lit: np.ndarray, center: tuple[float, float]) -> tuple[float, float] | None:
    """(r_min, r_max) px: the longest run of whole-pixel radii around `center` (x, y) where most
    pixels of `lit` bool [H, W] are lit; None when every radius is (no dark ring at all)."""
    cx, cy = center
    rows, cols = np.indices(lit.shape)
    radius = np.rint(np.hypot(cols - cx, rows - cy)).astype(np.int64)
    pixel_count = np.bincount(radius.ravel())
    lit_count = np.bincount(radius.ravel(), lit.ravel())
    good = (lit_count > LIT_SHARE * pixel_count) | (pixel_count == 0)
    if good.all():
        return None
    runs = np.flatnonzero(np.diff(np.concatenate([[0], good.astype(np.int8), [0]])))
    starts, ends = runs[0::2], runs[1::2]
    longest = int(np.argmax(ends - starts))
    return float(starts[longest]), float(ends[longest] - 1)


def annulus_from_frames(images: Iterable[np.ndarray],
                        center: tuple[float, float]) -> tuple[float, float] | None:
    """(r_min, r_max) px around `center` of the ring lit in at least one of `images` (a sequence's
    first frames), or None when no radius is dark."""
    return ring_radii(lit_pixels(images), center)


def measure_annulus(image: np.ndarray, source: str = "image") -> Annulus:
    """The annulus of one real frame, uint8 [H, W] or [H, W, 3]: its centre is the centroid of
    the dark disc round the axis (the connected dark region nearest the image centre, which lies
    wholly inside the image even where the outer ring is cut by the image's border), its radii
    the lit ring around that centre. A median filter first keeps noise from lighting dark pixels.
    Raises ValueError (naming `source`) when the frame shows no dark centre inside a lit ring."""
    grey = image if image.ndim == 2 else image.max(axis=2)
    grey = cv2.medianBlur(np.ascontiguousarray(grey, dtype=np.uint8), NOISE_KERNEL_PX)
    lit = grey > DARK_LEVEL
    height, width = lit.shape
    dark = (~lit).astype(np.uint8)
    count, _, stats, centroids = cv2.connectedComponentsWithStats(dark, connectivity=8)
    candidates = []
    for label in range(1, count):
        x, y, w, h, area = stats[label]
        touches_border = x == 0 or y == 0 or x + w == width or y + h == height
        if touches_border or area < 20:
            continue  # the outside, or a dark speck of the scene
        distance = np.hypot(centroids[label][0] - (width - 1) / 2, centroids[label][1] - (height - 1) / 2)
        # a disc fills pi/4 of its bounding box; a dark object of the scene rarely does
        roundness = area / (w * h) if w * h else 0.0
        if roundness > 0.6 and 0.6 < w / h < 1.0 / 0.6:
            candidates.append((distance, -area, label))
    if not candidates:
        raise ValueError(f"{source}: no dark centre inside a lit ring (is it a frame of an annular lens, "
                         f"exposed well enough? pixels darker than {DARK_LEVEL} count as dark)")
    label = min(candidates)[2]
    center = (float(centroids[label][0]), float(centroids[label][1]))
    radii = ring_radii(lit, center)
    if radii is None:
        raise ValueError(f"{source}: no dark ring around the centre ({center[0]:.1f}, {center[1]:.1f})")
    return Annulus(center, *radii)


def estimate_missing_annulus(camera, images: list[np.ndarray]) -> str:
    """Give `camera` (an OCamCamera without an annulus) the ring lit in `images` (its recording's
    first frames), around its calibration centre; returns the note that says what was done."""
    radii = annulus_from_frames(images, tuple(float(v) for v in camera.center))
    if radii is None:
        return (f"no annulus in the calibration and no dark ring in the first {len(images)} frames: "
                "the whole image is used")
    camera.set_annulus(radii, tuple(float(v) for v in camera.center))
    return (f"no annulus in the calibration: estimated r = {radii[0]:g}..{radii[1]:g} px from the dark "
            f"pixels of the first {len(images)} frames")
