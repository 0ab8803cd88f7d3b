"""The Kannala-Brandt fisheye model (kalibr's `pinhole` camera with `equidistant` distortion,
OpenCV's cv::fisheye), as TUM-VI and many wide-angle robots calibrate their cameras.

A ray at angle theta from the optical axis (+z) lands at distance theta_d (normalised units) from
the principal point, in the ray's azimuth:

    theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)
    (x, y) = (fx theta_d cos(phi) + cx, fy theta_d sin(phi) + cy)

so rays beyond 90 deg from the axis project too (TUM-VI's lenses see about 195 deg across).
"""

from __future__ import annotations

import numpy as np

from semvo.camera.base import Camera, Mount
from semvo.camera.pinhole import intrinsics
from semvo.errors import CalibrationError

NEWTON_STEPS = 8
MAX_THETA = np.pi
"""No ray beyond straight back: the model ends at 180 deg from the axis or where theta_d stops rising."""


class KannalaBrandtCamera(Camera):
    """Kannala-Brandt (equidistant) fisheye camera.

    Args:
        width, height: image size, pixels.
        fx, fy, cx, cy: intrinsics, pixels.
        distortion: (k1, k2, k3, k4), the odd polynomial in theta above (kalibr's
            `distortion_coeffs` of an `equidistant` camera; OpenCV fisheye's D).
        mount: `up` or `down` (which way the optical axis points in the world).
    """

    model = "kannala_brandt"

    def __init__(self, width, height, fx, fy, cx, cy, distortion=(0.0, 0.0, 0.0, 0.0),
                 mount: Mount | str = Mount.UP, static_mask=None, source: str = "<calibration>"):
        super().__init__(width, height, mount)
        self.source = source
        self.fx, self.fy, self.cx, self.cy = intrinsics(source, fx, fy, cx, cy)
        self.distortion = np.asarray(distortion, dtype=np.float64).ravel()
        if len(self.distortion) != 4 or not np.all(np.isfinite(self.distortion)):
            raise CalibrationError(f"{source}: equidistant distortion needs 4 numbers (k1 k2 k3 k4), "
                                   f"got {list(np.atleast_1d(distortion))}")
        self.theta_max = self._monotonic_theta_limit()
        self.theta_d_max = float(self._theta_d(np.array([self.theta_max]))[0])
        if static_mask is not None:
            self.set_static_mask(static_mask)

    def _theta_d(self, theta: np.ndarray) -> np.ndarray:
        t2 = theta * theta
        k1, k2, k3, k4 = self.distortion
        return theta * (1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))

    def _dtheta_d(self, theta: np.ndarray) -> np.ndarray:
        t2 = theta * theta
        k1, k2, k3, k4 = self.distortion
        return 1 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))

    def _monotonic_theta_limit(self) -> float:
        """Largest theta (rad, at most MAX_THETA) up to which theta_d rises with theta."""
        theta = np.linspace(0.0, MAX_THETA, 4000)
        falling = np.flatnonzero(self._dtheta_d(theta) <= 0)
        limit = MAX_THETA if len(falling) == 0 else float(theta[max(falling[0] - 1, 0)])
        if limit < np.radians(1.0):
            raise CalibrationError(f"{self.source}: the distortion k1..k4 = {list(self.distortion)} gives "
                                   "no valid ray (theta_d does not rise with the angle)")
        return limit

    def _project(self, points_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rays [N, 3] -> pixels [N, 2]; in the model up to `theta_max` from the axis."""
        x, y, z = points_cam[:, 0], points_cam[:, 1], points_cam[:, 2]
        r = np.hypot(x, y)
        theta = np.arctan2(r, z)
        theta_d = self._theta_d(theta)
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = np.where(r > 0, theta_d / r, 0.0)  # the axis itself lands on the principal point
        pixels = np.stack([self.fx * x * scale + self.cx, self.fy * y * scale + self.cy], axis=1)
        in_model = (theta <= self.theta_max) & (np.linalg.norm(points_cam, axis=1) > 0)
        return pixels, in_model

    def unproject(self, pixels: np.ndarray) -> np.ndarray:
        """Pixels [N, 2] (x, y) -> unit bearings [N, 3]; NaN beyond `theta_max` from the axis.
        theta is found from theta_d by Newton's method from theta = theta_d."""
        pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        mx, my = (pixels[:, 0] - self.cx) / self.fx, (pixels[:, 1] - self.cy) / self.fy
        theta_d = np.hypot(mx, my)
        theta = np.minimum(theta_d, self.theta_max)
        for _ in range(NEWTON_STEPS):
            theta = theta - (self._theta_d(theta) - theta_d) / self._dtheta_d(theta)
            theta = np.clip(theta, 0.0, self.theta_max)
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = np.where(theta_d > 0, np.sin(theta) / theta_d, 0.0)
        bearings = np.stack([mx * scale, my * scale, np.cos(theta)], axis=1)
        bearings /= np.linalg.norm(bearings, axis=1, keepdims=True)
        bearings[theta_d > self.theta_d_max] = np.nan
        return bearings

    def _model_mask(self) -> np.ndarray:
        pixels = self.pixel_grid()
        theta_d = np.hypot((pixels[:, 0] - self.cx) / self.fx, (pixels[:, 1] - self.cy) / self.fy)
        return (theta_d <= self.theta_d_max).reshape(self.height, self.width)

    def describe(self) -> str:
        fov_min, fov_max = self.field_of_view_deg()
        return "\n".join([
            f"model:          kannala_brandt (equidistant fisheye), {self.width}x{self.height}",
            f"intrinsics:     fx {self.fx:.3f}  fy {self.fy:.3f}  cx {self.cx:.3f}  cy {self.cy:.3f}",
            "distortion:     k1 k2 k3 k4 = " + " ".join(f"{v:.5g}" for v in self.distortion),
            f"field of view:  up to {fov_max:.1f} deg from the axis (the model up to "
            f"{np.degrees(self.theta_max):.1f} deg)",
            f"valid pixels:   {int(self.valid_mask().sum())}",
        ])

    def to_dict(self) -> dict:
        return {"model": "kannala_brandt", "width": self.width, "height": self.height,
                "mount": self.mount.value, "fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy,
                "distortion": [float(v) for v in self.distortion]}
