"""Pinhole camera with optional OpenCV radial-tangential distortion (k1 k2 p1 p2 k3)."""

from __future__ import annotations

import numpy as np

from semvo.camera.base import Camera, Mount
from semvo.errors import CalibrationError

UNDISTORT_ITERATIONS = 40



def intrinsics(source: str, fx, fy, cx, cy) -> tuple[float, float, float, float]:
    """(fx, fy, cx, cy) in pixels as floats; CalibrationError naming `source` unless both focal
    lengths are positive."""
    fx, fy, cx, cy = (float(v) for v in (fx, fy, cx, cy))
    if not (fx > 0 and fy > 0):
        raise CalibrationError(f"{source}: focal lengths must be positive, got {fx}, {fy}")
    return fx, fy, cx, cy


class PinholeCamera(Camera):
    """Pinhole model: pixel = K * distort(x / z, y / z); only rays with z > 0 project.

    Args:
        width, height: image size, pixels.
        fx, fy, cx, cy: intrinsics, pixels.
        distortion: optional (k1, k2, p1, p2[, k3]) as OpenCV.
    """

    model = "pinhole"

    def __init__(self, width, height, fx, fy, cx, cy, distortion=None,
                 mount: Mount | str = Mount.UP, static_mask=None, source: str = "<calibration>"):
        super().__init__(width, height, mount)
        self.source = source
        self.fx, self.fy, self.cx, self.cy = intrinsics(source, fx, fy, cx, cy)
        coeffs = np.zeros(5)
        if distortion is not None:
            distortion = np.asarray(distortion, dtype=np.float64).ravel()
            if len(distortion) not in (4, 5):
                raise CalibrationError(f"{source}: distortion needs 4 or 5 values "
                                       f"(k1 k2 p1 p2 [k3]), got {len(distortion)}")
            coeffs[: len(distortion)] = distortion
        self.distortion = coeffs
        if static_mask is not None:
            self.set_static_mask(static_mask)

    def _distort(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k1, k2, p1, p2, k3 = self.distortion
        r2 = x * x + y * y
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        x_d = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        y_d = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return x_d, y_d

    def _undistort(self, x_d: np.ndarray, y_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Invert `_distort` by fixed-point iteration (as OpenCV's undistortPoints)."""
        if not np.any(self.distortion):
            return x_d, y_d
        k1, k2, p1, p2, k3 = self.distortion
        x, y = x_d.copy(), y_d.copy()
        for _ in range(UNDISTORT_ITERATIONS):
            r2 = x * x + y * y
            radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
            dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
            dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
            x = (x_d - dx) / radial
            y = (y_d - dy) / radial
        return x, y

    def _project(self, points_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = points_cam[:, 2]
        in_front = z > 1e-12
        safe_z = np.where(in_front, z, 1.0)
        x_d, y_d = self._distort(points_cam[:, 0] / safe_z, points_cam[:, 1] / safe_z)
        pixels = np.stack([self.fx * x_d + self.cx, self.fy * y_d + self.cy], axis=1)
        return pixels, in_front

    def unproject(self, pixels: np.ndarray) -> np.ndarray:
        pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        x, y = self._undistort((pixels[:, 0] - self.cx) / self.fx, (pixels[:, 1] - self.cy) / self.fy)
        rays = np.stack([x, y, np.ones_like(x)], axis=1)
        return rays / np.linalg.norm(rays, axis=1, keepdims=True)

    def _model_mask(self) -> np.ndarray:
        """Pixels whose undistortion converged (round trip within 0.01 px)."""
        pixels = self.pixel_grid()
        if np.any(self.distortion):
            reprojected, _ = self._project(self.unproject(pixels))
            mask = np.linalg.norm(reprojected - pixels, axis=1) < 0.01
        else:
            mask = np.ones(len(pixels), dtype=bool)
        return mask.reshape(self.height, self.width)

    def describe(self) -> str:
        fov_min, fov_max = self.field_of_view_deg()
        distortion = ("none" if not np.any(self.distortion) else
                      "k1 k2 p1 p2 k3 = " + " ".join(f"{v:.5g}" for v in self.distortion))
        return "\n".join([
            f"model:          pinhole, {self.width}x{self.height}",
            f"intrinsics:     fx {self.fx:.3f}  fy {self.fy:.3f}  cx {self.cx:.3f}  cy {self.cy:.3f}",
            f"distortion:     {distortion}",
            f"field of view:  up to {fov_max:.1f} deg from the axis "
            f"({np.degrees(2 * np.arctan2(self.width / 2, self.fx)):.1f} deg horizontal)",
            f"valid pixels:   {int(self.valid_mask().sum())}",
        ])

    def to_dict(self) -> dict:
        data = {"model": "pinhole", "width": self.width, "height": self.height,
                "mount": self.mount.value, "fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy}
        if np.any(self.distortion):
            data["distortion"] = [float(v) for v in self.distortion]
        return data
