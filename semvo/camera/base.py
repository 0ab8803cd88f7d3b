"""The camera interface shared by every model.

Frame convention (docs/ARCHITECTURE.md): x along image columns (right), y along image rows (down),
z the viewing direction of the optical axis. Pixels are (x, y) = (column, row), with pixel centres at
integer coordinates (OpenCV's convention).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from enum import StrEnum
from typing import Any

import numpy as np

from semvo.geometry import angle_between_deg


class Mount(StrEnum):
    """Which way the optical axis points in the world: `up` (sky in the inner ring) or `down`."""

    UP = "up"
    DOWN = "down"


class Camera(ABC):
    """A calibrated camera: projection between camera-frame rays and pixels.

    Subclasses implement `_project` and `unproject`, and `_model_mask` (where the model itself
    is valid). `valid_mask()` intersects that with an optional static mask (e.g. the robot body).
    """

    model: str = "camera"

    def __init__(self, width: int, height: int, mount: Mount | str = Mount.UP,
                 static_mask: np.ndarray | None = None):
        self.width = int(width)
        self.height = int(height)
        self.mount = Mount(mount)
        self.static_mask = None
        self._cache: dict = {}
        if static_mask is not None:
            self.set_static_mask(static_mask)

    # --- projection -------------------------------------------------------------------------
    def project(self, points_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project camera-frame points (or rays) to pixels.

        Args:
            points_cam: [N, 3] points or directions in the camera frame (any norm > 0).
        Returns:
            pixels [N, 2] float64 (x = column, y = row) and valid [N] bool: the ray lies in the
            model's field of view and its pixel inside the image and the valid mask.
        """
        points_cam = np.asarray(points_cam, dtype=np.float64).reshape(-1, 3)
        pixels, in_model = self._project(points_cam)
        valid = in_model & np.all(np.isfinite(pixels), axis=1)
        valid &= self._inside_valid_mask(pixels, valid)
        return pixels, valid

    @abstractmethod
    def _project(self, points_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Model projection: pixels [N, 2] and whether each ray is inside the model's FoV."""

    @abstractmethod
    def unproject(self, pixels: np.ndarray) -> np.ndarray:
        """Pixels [N, 2] (x, y) -> unit bearings [N, 3] in the camera frame (NaN where undefined)."""

    @abstractmethod
    def _model_mask(self) -> np.ndarray:
        """bool [H, W]: pixels where the model is defined (before any static mask)."""

    @abstractmethod
    def describe(self) -> str:
        """A readable multi-line description: model, field of view, annulus."""

    @abstractmethod
    def to_dict(self) -> dict:
        """The calibration as a calib.yaml mapping (see sequences/README.md)."""

    # --- masks ------------------------------------------------------------------------------
    def set_static_mask(self, mask: np.ndarray) -> None:
        """Intersect the valid area with a static mask (bool or uint8, nonzero = usable), [H, W]."""
        mask = np.asarray(mask)
        if mask.shape[:2] != (self.height, self.width):
            raise ValueError(f"static mask is {mask.shape[1]}x{mask.shape[0]}, "
                             f"camera is {self.width}x{self.height}")
        self.static_mask = mask.reshape(self.height, self.width) > 0
        self._cache.clear()

    def valid_mask(self) -> np.ndarray:
        """bool [H, W]: pixels that carry a usable image (model area and static mask)."""
        if "valid_mask" not in self._cache:
            mask = self._model_mask()
            if self.static_mask is not None:
                mask = mask & self.static_mask
            mask.setflags(write=False)
            self._cache["valid_mask"] = mask
        return self._cache["valid_mask"]

    def _inside_valid_mask(self, pixels: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        inside = np.zeros(len(pixels), dtype=bool)
        idx = np.flatnonzero(candidates)
        cols = np.rint(pixels[idx, 0]).astype(np.int64)
        rows = np.rint(pixels[idx, 1]).astype(np.int64)
        in_image = (cols >= 0) & (cols < self.width) & (rows >= 0) & (rows < self.height)
        idx, cols, rows = idx[in_image], cols[in_image], rows[in_image]
        inside[idx] = self.valid_mask()[rows, cols]
        return inside

    # --- helpers ----------------------------------------------------------------------------
    def pixel_grid(self) -> np.ndarray:
        """[H*W, 2] pixel centres (x, y), row-major."""
        cols, rows = np.meshgrid(np.arange(self.width, dtype=np.float64),
                                 np.arange(self.height, dtype=np.float64))
        return np.stack([cols.ravel(), rows.ravel()], axis=1)

    def bearing_grid(self) -> np.ndarray:
        """[H, W, 3] unit bearings of every pixel (NaN outside the model), cached."""
        if "bearing_grid" not in self._cache:
            grid = self.unproject(self.pixel_grid()).reshape(self.height, self.width, 3)
            grid.setflags(write=False)
            self._cache["bearing_grid"] = grid
        return self._cache["bearing_grid"]

    def field_of_view_deg(self) -> tuple[float, float]:
        """(min, max) angle from the optical axis over the valid area, degrees."""
        if "fov" not in self._cache:
            bearings = self.bearing_grid()[self.valid_mask()]
            if len(bearings) == 0:
                self._cache["fov"] = (float("nan"), float("nan"))
            else:
                angles = np.degrees(np.arccos(np.clip(bearings[:, 2], -1.0, 1.0)))
                self._cache["fov"] = (float(angles.min()), float(angles.max()))
        return self._cache["fov"]

    def pixel_angle_deg(self) -> float:
        """Median angle (deg) between the bearings of horizontally adjacent valid pixels, cached."""
        if "pixel_angle_deg" not in self._cache:
            mask = self.valid_mask()
            rows, cols = np.nonzero(mask[:, :-1] & mask[:, 1:])
            step = max(1, len(rows) // 20000)
            rows, cols = rows[::step], cols[::step]
            left = self.unproject(np.stack([cols, rows], axis=1).astype(np.float64))
            right = self.unproject(np.stack([cols + 1, rows], axis=1).astype(np.float64))
            self._cache["pixel_angle_deg"] = float(np.median(angle_between_deg(left, right)))
        return self._cache["pixel_angle_deg"]

    # --- derived tables ---------------------------------------------------------------------
    def cached(self, key: Any, build: Callable[[], Any]) -> Any:
        """The table stored under the hashable `key`, built by `build()` on first use and kept
        until the calibration or the static mask changes: per-camera tables that other units share
        (e.g. `Panorama.for_camera`)."""
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]


def angle_from_axis_deg(bearings: np.ndarray) -> np.ndarray:
    """[N] angle between each bearing [N, 3] and the optical axis (+z), degrees."""
    bearings = np.asarray(bearings, dtype=np.float64).reshape(-1, 3)
    norms = np.linalg.norm(bearings, axis=1)
    return np.degrees(np.arccos(np.clip(bearings[:, 2] / norms, -1.0, 1.0)))
