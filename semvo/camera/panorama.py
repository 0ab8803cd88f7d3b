"""Annular image <-> panorama (unfolded) remapping, with semvo's panorama convention.

Convention (docs/ARCHITECTURE.md): panorama rows are linear in the angle from the optical axis,
columns linear in azimuth over 360 deg. For an up-mounted camera row 0 is nearest the axis (the sky)
and column 0 lies at image angle 0 (the +x direction), columns increasing clockwise seen from
above, i.e. with decreasing image angle atan2(y, x). A down mount flips both, so a panorama
always reads like a normal photograph, sky up. Pixel centres: column j is at azimuth step j
(column 0 exactly at image angle 0), row i at the centre of its angle bin.
"""

from __future__ import annotations

import cv2
import numpy as np

from semvo.camera.base import Camera, Mount

UNKNOWN_LABEL = 255


class Panorama:
    """Remap tables between one camera's image and a width x height panorama.

    Args:
        camera: any Camera.
        width: panorama width, pixels (360 deg of azimuth).
        height: panorama height, pixels; default keeps square angular pixels.
        band_deg: (min, max) angle from the optical axis covered by the rows, degrees;
            default: the camera's whole valid band.
    Use `Panorama.for_camera` to share the tables: they are computed once per camera.
    """

    def __init__(self, camera: Camera, width: int = 2048, height: int | None = None,
                 band_deg: tuple[float, float] | None = None):
        self.camera = camera
        band = camera.field_of_view_deg() if band_deg is None else band_deg
        self.band_deg = (float(band[0]), float(band[1]))
        if not (0 <= self.band_deg[0] < self.band_deg[1] <= 180):
            raise ValueError(f"angle band {self.band_deg} must satisfy 0 <= min < max <= 180 deg")
        self.width = int(width)
        span = self.band_deg[1] - self.band_deg[0]
        self.height = int(height) if height is not None else max(1, round(self.width * span / 360))
        if self.width < 2 or self.height < 1:
            raise ValueError(f"panorama size {self.width}x{self.height} is too small")
        self._unfold_maps = self._compute_unfold_maps()
        self._fold_maps = self._compute_fold_maps()

    @classmethod
    def for_camera(cls, camera: Camera, width: int = 2048, height: int | None = None,
                   band_deg: tuple[float, float] | None = None) -> Panorama:
        """The cached Panorama of `camera` for these settings (built on first use)."""
        key = ("panorama", width, height, None if band_deg is None else tuple(band_deg))
        return camera.cached(key, lambda: cls(camera, width, height, band_deg))

    # --- geometry ---------------------------------------------------------------------------
    @property
    def _up(self) -> bool:
        return self.camera.mount is Mount.UP

    def bearings(self) -> np.ndarray:
        """[H, W, 3] unit bearings (camera frame) of the panorama's pixel centres."""
        rows = np.arange(self.height, dtype=np.float64)
        cols = np.arange(self.width, dtype=np.float64)
        fraction = (rows + 0.5) / self.height
        lo, hi = np.radians(self.band_deg)
        theta = lo + fraction * (hi - lo) if self._up else hi - fraction * (hi - lo)
        azimuth = (-1.0 if self._up else 1.0) * 2 * np.pi * cols / self.width
        theta, azimuth = np.meshgrid(theta, azimuth, indexing="ij")
        return np.stack([np.sin(theta) * np.cos(azimuth), np.sin(theta) * np.sin(azimuth),
                         np.cos(theta)], axis=-1)

    def panorama_coordinates(self, bearings: np.ndarray) -> np.ndarray:
        """Bearings [N, 3] -> panorama (column, row) [N, 2], float; rows may fall outside."""
        bearings = np.asarray(bearings, dtype=np.float64).reshape(-1, 3)
        theta = np.arccos(np.clip(bearings[:, 2] / np.linalg.norm(bearings, axis=1), -1, 1))
        azimuth = np.arctan2(bearings[:, 1], bearings[:, 0])
        lo, hi = np.radians(self.band_deg)
        fraction = (theta - lo) / (hi - lo) if self._up else (hi - theta) / (hi - lo)
        turn = (-azimuth if self._up else azimuth) % (2 * np.pi)
        return np.stack([turn * self.width / (2 * np.pi), fraction * self.height - 0.5], axis=1)

    def _compute_unfold_maps(self) -> tuple[np.ndarray, np.ndarray]:
        pixels, valid = self.camera.project(self.bearings().reshape(-1, 3))
        pixels[~valid] = -1.0
        maps = pixels.reshape(self.height, self.width, 2).astype(np.float32)
        return maps[..., 0].copy(), maps[..., 1].copy()

    def _compute_fold_maps(self) -> tuple[np.ndarray, np.ndarray]:
        camera = self.camera
        coords = np.full((camera.height * camera.width, 2), -1.0)
        valid = camera.valid_mask().ravel()
        coords[valid] = self.panorama_coordinates(camera.bearing_grid().reshape(-1, 3)[valid])
        outside = (coords[:, 1] < -0.5) | (coords[:, 1] > self.height - 0.5)
        coords[outside] = -1.0
        maps = coords.reshape(camera.height, camera.width, 2).astype(np.float32)
        return maps[..., 0].copy(), maps[..., 1].copy()

    # --- remapping --------------------------------------------------------------------------
    def unfold(self, image: np.ndarray) -> np.ndarray:
        """Camera image [H, W(, C)] -> panorama [h, w(, C)], bilinear; 0 where nothing maps."""
        self._check_size(image, (self.camera.height, self.camera.width), "image")
        return cv2.remap(image, *self._unfold_maps, cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=0)

    def unfold_labels(self, labels: np.ndarray) -> np.ndarray:
        """Camera label map [H, W] uint8 -> panorama labels, nearest; 255 where nothing maps."""
        self._check_size(labels, (self.camera.height, self.camera.width), "label map")
        return cv2.remap(labels, *self._unfold_maps, cv2.INTER_NEAREST,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=UNKNOWN_LABEL)

    def fold(self, panorama: np.ndarray) -> np.ndarray:
        """Panorama [h, w(, C)] -> camera image, bilinear; 0 where nothing maps."""
        self._check_size(panorama, (self.height, self.width), "panorama")
        return cv2.remap(self._wrap(panorama), *self._fold_maps, cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=0)

    def fold_labels(self, labels: np.ndarray) -> np.ndarray:
        """Panorama labels [h, w] uint8 -> camera label map, nearest; 255 where nothing maps."""
        self._check_size(labels, (self.height, self.width), "panorama label map")
        return cv2.remap(self._wrap(labels), *self._fold_maps, cv2.INTER_NEAREST,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=UNKNOWN_LABEL)

    @staticmethod
    def _wrap(panorama: np.ndarray) -> np.ndarray:
        """Append column 0 on the right, so samples in [w - 1, w) wrap around 360 deg."""
        return np.concatenate([panorama, panorama[:, :1]], axis=1)

    @staticmethod
    def _check_size(image: np.ndarray, expected_hw: tuple[int, int], what: str) -> None:
        if image.shape[:2] != expected_hw:
            raise ValueError(f"{what} is {image.shape[1]}x{image.shape[0]}, expected "
                             f"{expected_hw[1]}x{expected_hw[0]}")
