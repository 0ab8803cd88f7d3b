"""Corrupted label maps: the errors of a segmentation network, put on ground-truth labels.

A network's labels are not ground truth, so the semantic gate is studied on gt labels corrupted
in the ways networks err (eval/benchmarks/gate_robustness.py). Every corruption takes an
annular label map (uint8 [H, W] class ids of the class table, 255 = unknown) and returns a new
one. Only pixels with a class change: 255 stays 255 (outside the valid annulus, or unknown) and
no pixel becomes 255. Each corruption is deterministic by (seed, frame index): frame f of a
sequence is corrupted the same way whichever frames are corrupted before it.

Kinds (`NoiseKind`) and their strength:

- `boundary`: every class boundary moves by `s` px, `s` drawn per frame from 2..4. The classes
  are ranked at random once per seed (a network's bias: it bloats some classes at the cost of
  others, the same ones in every frame); at each boundary the higher-ranked class grows by `s`
  px (a disk) into the lower-ranked one. Thin structures of a low-ranked class (poles, lane
  markings) narrower than 2 s vanish, as in a network's output.
- `blobs`: 5% of the valid pixels relabelled by elliptic blobs (semi-axes 2..20 px, log-uniform,
  any orientation), each of one class of the table drawn at random (pixels of that class under
  it are left alone and not counted). A blob stays at its image position for 3..15 frames, as a
  network's confusion lasts while the same content is in view; the oldest blobs alive are
  drawn first until the share is reached, so the set changes slowly.
- `flicker`: 2..5 blobs per frame, 10..40 px across, of a wrong class (not the one under the
  blob's centre), for that frame only: the frame-to-frame noise of a network.
- `person-leak`: the person class bleeds onto the ground beneath and around people: person is
  grown 6..12 px (per frame) towards the ground (world down, in the image: radially outward
  for an up-mounted PAL, see `downward_field`) and 2..4 px every way, over the ground classes
  (`GROUND_CLASSES`) only, as networks smear a person's silhouette into the road at the feet.
- `all`: boundary, person-leak, blobs and flicker in that order, each with its own stream.
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path

import cv2
import numpy as np

from semvo.classes import UNKNOWN_LABEL, ClassTable
from semvo.errors import SemvoError


class NoiseKind(StrEnum):
    """A corruption of label maps (module docstring)."""

    BOUNDARY = "boundary"
    BLOBS = "blobs"
    FLICKER = "flicker"
    PERSON_LEAK = "person-leak"
    ALL = "all"


GROUND_CLASSES = ("road", "sidewalk", "crosswalk", "curb", "lane_marking", "terrain")
"""The classes `person_leak` may paint over (those of the table that exist)."""

_STREAMS = {NoiseKind.BOUNDARY: 1, NoiseKind.BLOBS: 2, NoiseKind.FLICKER: 3, NoiseKind.PERSON_LEAK: 4}
"""Each kind draws from its own random stream, so `all` is the composition of the others."""


def _rng(seed: int, kind: NoiseKind, *keys: int) -> np.random.Generator:
    """The generator of (seed, kind, keys), keys >= 0. Trailing zeros do not change numpy's seed
    ([s, k] and [s, k, 0] give one stream), so the streams of one kind differ in a leading key."""
    if seed < 0:
        raise SemvoError(f"label noise: seed must be >= 0, got {seed}")
    return np.random.default_rng([seed, _STREAMS[kind], *keys])


def _class_ids(classes: ClassTable) -> np.ndarray:
    return np.array([c.id for c in classes], dtype=np.uint8)


def _disk(radius_px: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius_px + 1, 2 * radius_px + 1))


def shift_boundaries(labels: np.ndarray, classes: ClassTable, seed: int, frame: int,
                     shift_px: tuple[int, int] = (2, 4)) -> np.ndarray:
    """Move every class boundary by s px, s uniform in `shift_px` (inclusive) per frame, towards
    the lower of the two classes in a ranking drawn once per `seed`.

    Args:
        labels: uint8 [H, W] class ids, 255 unknown.
        shift_px: (min, max) shift, whole pixels.
    Returns:
        uint8 [H, W], 255 where `labels` is 255 and nowhere else.
    """
    ids = _class_ids(classes)
    rank = np.zeros(256, dtype=np.int64)
    rank[ids] = _rng(seed, NoiseKind.BOUNDARY, 0).permutation(len(ids)) + 1
    shift = int(_rng(seed, NoiseKind.BOUNDARY, 1, frame).integers(shift_px[0], shift_px[1] + 1))
    label_rank = rank[labels]
    valid = labels != UNKNOWN_LABEL
    out = labels.copy()
    kernel = _disk(shift)
    present = set(np.unique(labels[valid]).tolist())
    for class_id in ids[np.argsort(rank[ids])]:  # ascending: the highest-ranked class wins
        if int(class_id) not in present:
            continue
        grown = cv2.dilate((labels == class_id).view(np.uint8), kernel).astype(bool)
        out[grown & valid & (label_rank < rank[class_id])] = class_id
    return out


def _ellipse_patch(shape: tuple[int, int], ellipse) -> tuple[tuple[slice, slice], np.ndarray]:
    """The filled ellipse ((cx, cy), (a, b) semi-axes px, angle deg) as (the slices of its
    bounding box in an image of `shape`, bool mask of that box)."""
    (cx, cy), (a, b), angle = ellipse
    reach = int(np.ceil(max(a, b))) + 1
    x0, y0 = max(0, int(round(cx)) - reach), max(0, int(round(cy)) - reach)
    x1, y1 = min(shape[1], int(round(cx)) + reach + 1), min(shape[0], int(round(cy)) + reach + 1)
    canvas = np.zeros((max(0, y1 - y0), max(0, x1 - x0)), dtype=np.uint8)
    if canvas.size:
        cv2.ellipse(canvas, (int(round(cx)) - x0, int(round(cy)) - y0),
                    (max(1, int(round(a))), max(1, int(round(b)))), float(angle), 0, 360, 1, -1)
    return (slice(y0, y1), slice(x0, x1)), canvas.astype(bool)


def _random_ellipses(rng: np.random.Generator, count: int, box: tuple[int, int, int, int],
                     semi_axes_px: tuple[float, float]):
    """`count` ellipses with centres uniform in box (x0, y0, x1, y1) and log-uniform semi-axes."""
    x0, y0, x1, y1 = box
    centers = np.stack([rng.uniform(x0, x1, count), rng.uniform(y0, y1, count)], axis=1)
    axes = np.exp(rng.uniform(*np.log(semi_axes_px), size=(count, 2)))
    angles = rng.uniform(0.0, 180.0, count)
    return list(zip(centers, axes, angles, strict=True))


def _valid_box(valid: np.ndarray) -> tuple[int, int, int, int]:
    rows, cols = np.nonzero(valid)
    return int(cols.min()), int(rows.min()), int(cols.max()) + 1, int(rows.max()) + 1


def wrong_class_blobs(labels: np.ndarray, classes: ClassTable, seed: int, frame: int,
                      share: float = 0.05, semi_axes_px: tuple[float, float] = (2.0, 20.0),
                      lifetime_frames: tuple[int, int] = (3, 15)) -> np.ndarray:
    """Relabel `share` of the valid pixels with blobs of a random class (module docstring).

    Blobs are born in every frame (from a stream of (seed, birth frame)) and live a number of
    frames uniform in `lifetime_frames`; frame `frame` draws those alive, oldest first, until
    `share` of its valid pixels are changed (more blobs of the frame's own stream if they run
    short), so the share is reached within one blob.

    Args:
        labels: uint8 [H, W] class ids, 255 unknown.
        share: fraction of the valid pixels (not 255) to change, in [0, 1).
        semi_axes_px: (min, max) of the blobs' semi-axes, px (log-uniform).
        lifetime_frames: (min, max) frames a blob stays, inclusive.
    Returns:
        uint8 [H, W], 255 where `labels` is 255 and nowhere else.
    """
    if not 0.0 <= share < 1.0:
        raise SemvoError(f"label noise: blob share must be in [0, 1), got {share}")
    valid = labels != UNKNOWN_LABEL
    out = labels.copy()
    if share == 0 or not valid.any():
        return out
    ids = _class_ids(classes)
    valid_box = _valid_box(valid)
    target = share * valid.sum()
    # Births per frame: twice the blobs the share needs on average, so that the alive ones
    # nearly always suffice (blob area: E[a] E[b] pi, halved for what falls outside the annulus).
    mean_semi_axis = (semi_axes_px[1] - semi_axes_px[0]) / np.log(semi_axes_px[1] / semi_axes_px[0])
    mean_area = 0.5 * np.pi * mean_semi_axis**2
    mean_life = 0.5 * (lifetime_frames[0] + lifetime_frames[1])
    births = max(1, int(np.ceil(2.0 * target / (mean_area * mean_life))))
    alive = []
    for birth in range(frame - lifetime_frames[1] + 1, frame + 1):
        rng = _rng(seed, NoiseKind.BLOBS, 0, birth + lifetime_frames[1])  # keys must be >= 0
        ellipses = _random_ellipses(rng, births, valid_box, semi_axes_px)
        lives = rng.integers(lifetime_frames[0], lifetime_frames[1] + 1, births)
        blob_classes = rng.choice(ids, births)
        born = zip(ellipses, lives, blob_classes, strict=True)
        alive += [(ellipse, class_id) for ellipse, life, class_id in born if birth + life > frame]
    extra = _rng(seed, NoiseKind.BLOBS, 1, frame)
    changed = 0
    while changed < target:
        if not alive:
            fresh = _random_ellipses(extra, births, valid_box, semi_axes_px)
            alive = list(zip(fresh, extra.choice(ids, births), strict=True))
        ellipse, class_id = alive.pop(0)
        box, inside = _ellipse_patch(labels.shape, ellipse)
        original, patch = labels[box], out[box]  # patch: a view, painted in place
        mask = inside & (original != UNKNOWN_LABEL) & (patch == original) & (original != class_id)
        patch[mask] = class_id
        changed += int(mask.sum())
    return out


def flicker(labels: np.ndarray, classes: ClassTable, seed: int, frame: int,
            blobs: tuple[int, int] = (2, 5), diameter_px: tuple[float, float] = (10.0, 40.0)) -> np.ndarray:
    """Relabel a few small blobs for this frame only (module docstring).

    Args:
        labels: uint8 [H, W] class ids, 255 unknown.
        blobs: (min, max) blobs per frame, inclusive.
        diameter_px: (min, max) blob diameter (each axis, uniform), px.
    Returns:
        uint8 [H, W], 255 where `labels` is 255 and nowhere else.
    """
    valid = labels != UNKNOWN_LABEL
    out = labels.copy()
    if not valid.any():
        return out
    rng = _rng(seed, NoiseKind.FLICKER, frame)
    ids = _class_ids(classes)
    rows, cols = np.nonzero(valid)
    count = int(rng.integers(blobs[0], blobs[1] + 1))
    for pick in rng.integers(0, len(rows), count):  # centres on valid pixels: every blob shows
        center = (cols[pick], rows[pick])
        axes = rng.uniform(*diameter_px, 2) / 2
        under = labels[rows[pick], cols[pick]]
        class_id = rng.choice(ids[ids != under])
        box, inside = _ellipse_patch(labels.shape, (center, axes, rng.uniform(0, 180)))
        patch = out[box]  # a view, painted in place
        patch[inside & (labels[box] != UNKNOWN_LABEL)] = class_id
    return out


def downward_field(camera) -> np.ndarray:
    """float32 [H, W, 2]: unit image direction (dx, dy) of world-down at every pixel of `camera`,
    held level on its mount (axis up: down is -z of the camera frame; axis down: +z); 0 where
    the camera has no valid pixel or the direction is undefined."""
    from semvo.camera.base import Mount

    down_cam = np.array([0.0, 0.0, -1.0 if camera.mount is Mount.UP else 1.0])
    bearings = camera.bearing_grid().reshape(-1, 3)
    pixels = camera.pixel_grid()
    finite = np.all(np.isfinite(bearings), axis=1) & camera.valid_mask().ravel()
    field = np.zeros((len(pixels), 2))
    stepped, _ = camera.project(bearings[finite] + 0.01 * down_cam)  # ~0.6 deg down
    direction = stepped - pixels[finite]
    norm = np.linalg.norm(direction, axis=1, keepdims=True)
    ok = np.isfinite(norm[:, 0]) & (norm[:, 0] > 1e-9)
    field[np.flatnonzero(finite)[ok]] = direction[ok] / norm[ok]
    return field.reshape(camera.height, camera.width, 2).astype(np.float32)


def radial_field(height: int, width: int) -> np.ndarray:
    """float32 [H, W, 2]: unit direction away from the image centre (0 at it): world-down for a
    level, up-mounted PAL centred in the image."""
    rows, cols = np.mgrid[0:height, 0:width].astype(np.float32)
    direction = np.stack([cols - (width - 1) / 2, rows - (height - 1) / 2], axis=-1)
    norm = np.linalg.norm(direction, axis=-1, keepdims=True)
    return np.divide(direction, norm, out=np.zeros_like(direction), where=norm > 0)


def person_leak(labels: np.ndarray, classes: ClassTable, seed: int, frame: int,
                downward: np.ndarray | None = None, down_px: tuple[int, int] = (6, 12),
                side_px: tuple[int, int] = (2, 4)) -> np.ndarray:
    """Grow the person class onto the ground classes around and below people (module docstring).

    Args:
        labels: uint8 [H, W] class ids, 255 unknown.
        downward: float32 [H, W, 2] image direction of world-down (`downward_field`); None:
            `radial_field` (an up-mounted PAL centred in the image).
        down_px: (min, max) growth towards the ground, px, drawn per frame.
        side_px: (min, max) growth every way, px, drawn per frame.
    Returns:
        uint8 [H, W]: `labels` with some ground pixels turned person; nothing else changes.
    """
    out = labels.copy()
    try:
        person = classes["person"].id
    except KeyError as exc:
        raise SemvoError(f"label noise: person-leak needs a person class ({exc})") from None
    people = (labels == person).view(np.uint8)
    if not people.any():
        return out
    height, width = labels.shape
    if downward is None:
        downward = radial_field(height, width)
    if downward.shape != (height, width, 2):
        raise SemvoError(f"label noise: downward field is {downward.shape}, labels are {labels.shape}")
    rng = _rng(seed, NoiseKind.PERSON_LEAK, frame)
    down = int(rng.integers(down_px[0], down_px[1] + 1))
    side = int(rng.integers(side_px[0], side_px[1] + 1))
    rows, cols = np.mgrid[0:height, 0:width].astype(np.float32)
    leak = people.copy()
    for step in range(1, down + 1):  # leak(p) if a person is `step` px above p
        shifted = cv2.remap(people, cols - step * downward[..., 0], rows - step * downward[..., 1],
                            cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        leak |= shifted
    leak = cv2.dilate(leak, _disk(side)).astype(bool)
    ground = np.isin(labels, [classes[n].id for n in GROUND_CLASSES if n in {c.name for c in classes}])
    out[leak & ground] = person
    return out


def corrupt_labels(labels: np.ndarray, kind: NoiseKind | str, classes: ClassTable, seed: int, frame: int,
                   downward: np.ndarray | None = None) -> np.ndarray:
    """`labels` (uint8 [H, W], 255 unknown) corrupted by `kind` with each kind's default strength
    (module docstring); `downward` as in `person_leak`."""
    try:
        kind = NoiseKind(kind)
    except ValueError:
        known = ", ".join(k.value for k in NoiseKind)
        raise SemvoError(f"unknown label noise {kind!r} (known: {known})") from None
    if labels.dtype != np.uint8 or labels.ndim != 2:
        raise SemvoError(f"label noise: labels must be uint8 [H, W], got {labels.dtype} {labels.shape}")
    out = labels
    if kind in (NoiseKind.BOUNDARY, NoiseKind.ALL):
        out = shift_boundaries(out, classes, seed, frame)
    if kind in (NoiseKind.PERSON_LEAK, NoiseKind.ALL):
        out = person_leak(out, classes, seed, frame, downward)
    if kind in (NoiseKind.BLOBS, NoiseKind.ALL):
        out = wrong_class_blobs(out, classes, seed, frame)
    if kind in (NoiseKind.FLICKER, NoiseKind.ALL):
        out = flicker(out, classes, seed, frame)
    return out.copy() if out is labels else out


def write_corrupted_labels(sequence, out_dir: str | Path, kind: NoiseKind | str, seed: int,
                           progress=None) -> float:
    """Write `sequence`'s semantics/ labels corrupted by `kind` as OUT_DIR/<image stem>.png, the
    layout of `semvo run --semantics files --semantics-dir OUT_DIR`; returns the mean share of
    the valid pixels (not 255) changed per frame. `progress(iterable, total)` wraps the loop
    over frames (e.g. tqdm)."""
    from semvo.io.images import write_labels

    if not sequence.has_semantics:
        raise SemvoError(f"{sequence.path}: has no semantics/ folder to corrupt")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    downward = downward_field(sequence.camera)
    indices = range(len(sequence))
    shares = []
    for index in indices if progress is None else progress(indices, len(sequence)):
        labels = sequence.read_semantics(index)
        corrupted = corrupt_labels(labels, kind, sequence.classes, seed, index, downward)
        write_labels(out_dir / f"{sequence.image_paths[index].stem}.png", corrupted)
        valid = labels != UNKNOWN_LABEL
        shares.append(float((corrupted != labels)[valid].mean()) if valid.any() else 0.0)
    return float(np.mean(shares)) if shares else 0.0
