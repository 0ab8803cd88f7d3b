"""The Scaramuzza / OCamCalib omnidirectional model, in semvo's camera frame.

OCamCalib works on (row, column): with the centre (xc, yc) = (row, column) and the affine
[[c, d], [e, 1]], a pixel maps to ideal coordinates (xp, yp) (xp along rows), rho = |(xp, yp)|
and the ray (xp, yp, f(rho)) with f the direct polynomial (a0 < 0: the viewing direction is -z).
semvo's frame has x along columns, y along rows and z the viewing direction, so a pixel's
bearing is (yp, xp, -f(rho)) normalised: a proper rotation of OCamCalib's frame.
"""

from __future__ import annotations

import numpy as np

from semvo.camera.base import Camera, Mount
from semvo.errors import CalibrationError

# An inverse polynomial is only a starting guess (Newton refines it); refit it when worse.
INV_POLY_MAX_ERROR_PX = 0.5
NEWTON_STEPS = 4
# Projection inside the model starts from a table of the exact inverse (linear interpolation,
# ~1e-6 px off), which one Newton step brings to rounding error: the polynomial's start needs
# NEWTON_STEPS, each several array operations, and projection runs many times a frame.
INVERSE_TABLE_SIZE = 4096
TABLE_NEWTON_STEPS = 1
# The model ends where d(angle)/d(radius) falls below this fraction of its value on the axis.
MIN_SLOPE_FRACTION = 0.1


class OCamCamera(Camera):
    """OCamCalib model.

    Args:
        width, height: image size, pixels.
        poly: direct polynomial a0, a1, ... (OCamCalib `ss`), f(rho) = sum a_k rho^k, a0 < 0.
        center: (cx, cy) = (column, row) of the distortion centre, pixels.
        affine: (c, d, e) as OCamCalib (acting on row, column).
        inv_poly: optional inverse polynomial p0, p1, ... (rho = sum p_k theta^k, theta the
            elevation atan(z / |(x, y)|) in OCamCalib's frame); fitted when missing or poor.
        annulus: optional (r_min, r_max), pixels from `annulus_center`.
        annulus_center: optional (x, y) of the annulus, pixels; default: `center`.
        mount: `up` (axis towards the sky) or `down`.
        source: where the calibration came from, for messages.
    """

    model = "ocam"

    def __init__(self, width, height, poly, center, affine=(1.0, 0.0, 0.0), inv_poly=None,
                 annulus=None, annulus_center=None, mount: Mount | str = Mount.UP,
                 static_mask=None, source: str = "<calibration>"):
        super().__init__(width, height, mount)
        self.source = source
        self.poly = np.asarray(poly, dtype=np.float64).ravel()
        self._dpoly = np.polynomial.polynomial.polyder(self.poly)
        self.center = np.asarray(center, dtype=np.float64).ravel()
        self.affine = np.asarray(affine, dtype=np.float64).ravel()
        if len(self.poly) < 2 or len(self.center) != 2 or len(self.affine) != 3:
            raise CalibrationError(f"{source}: need a polynomial of >= 2 terms, a 2-value centre "
                                   f"and 3 affine values")
        if not (np.all(np.isfinite(self.poly)) and np.all(np.isfinite(self.center))
                and np.all(np.isfinite(self.affine))):
            raise CalibrationError(f"{source}: calibration values must be finite numbers")
        c, d, e = self.affine
        if abs(c - d * e) < 1e-9:
            raise CalibrationError(f"{source}: affine (c, d, e) = {tuple(self.affine)} is singular")
        self.annulus = None if annulus is None else tuple(float(r) for r in annulus)
        if self.annulus is not None and not (0 <= self.annulus[0] < self.annulus[1]):
            raise CalibrationError(f"{source}: annulus {self.annulus} needs 0 <= r_min < r_max")
        self.annulus_center = (tuple(float(v) for v in annulus_center)
                               if annulus_center is not None else tuple(self.center))
        self.rho_max = self._monotonic_rho_limit()
        self.inv_poly, self.inv_poly_origin = self._choose_inverse(inv_poly)
        # theta rises monotonically with rho up to rho_max: the table inverts it there
        self._rho_table = np.linspace(0.0, self.rho_max, INVERSE_TABLE_SIZE)
        self._theta_table = self._elevation(self._rho_table)
        if static_mask is not None:
            self.set_static_mask(static_mask)

    # --- the direct model -------------------------------------------------------------------
    def _ideal_from_pixels(self, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Undo the affine exactly as OCamCalib: returns (xp along rows, yp along columns)."""
        c, d, e = self.affine
        inv_det = 1.0 / (c - d * e)
        d_row = pixels[:, 1] - self.center[1]
        d_col = pixels[:, 0] - self.center[0]
        xp = inv_det * (d_row - d * d_col)
        yp = inv_det * (-e * d_row + c * d_col)
        return xp, yp

    def _f(self, rho: np.ndarray) -> np.ndarray:
        return np.polynomial.polynomial.polyval(rho, self.poly)

    def _df(self, rho: np.ndarray) -> np.ndarray:
        return np.polynomial.polynomial.polyval(rho, self._dpoly)

    def _elevation(self, rho: np.ndarray) -> np.ndarray:
        """OCamCalib's theta = atan2(f(rho), rho): -90 deg on the axis, rising with rho."""
        return np.arctan2(self._f(rho), rho)

    def _monotonic_rho_limit(self) -> float:
        """Largest rho (px) up to which the ray angle rises monotonically from the axis."""
        corners = np.array([[0, 0], [self.width - 1, 0], [0, self.height - 1],
                            [self.width - 1, self.height - 1]], dtype=np.float64)
        xp, yp = self._ideal_from_pixels(corners)
        rho_image = float(np.hypot(xp, yp).max()) + 1.0
        if self.poly[0] >= 0:
            raise CalibrationError(
                f"{self.source}: direct polynomial a0 = {self.poly[0]:g} must be negative "
                f"(OCamCalib convention: the viewing direction is -z)")
        rho = np.linspace(0.0, rho_image, max(2000, int(rho_image * 4)))
        f = self._f(rho)
        slope = (self._df(rho) * rho - f) / (rho * rho + f * f)  # d(theta)/d(rho), rad/px
        # Stop well before the angle turns back: near the turning point a pixel spans a
        # vanishing angle and the inverse is ill-conditioned.
        flat = np.flatnonzero(slope[1:] < MIN_SLOPE_FRACTION * slope[0])
        limit = rho_image if len(flat) == 0 else float(rho[flat[0]])
        if limit < 2.0:
            raise CalibrationError(f"{self.source}: the direct polynomial gives no valid ray "
                                   f"inside the image (angle not increasing with radius)")
        return limit

    # --- the inverse polynomial -------------------------------------------------------------
    def _inverse_error_px(self, inv_poly: np.ndarray, rho: np.ndarray) -> float:
        predicted = np.polynomial.polynomial.polyval(self._elevation(rho), inv_poly)
        return float(np.max(np.abs(predicted - rho)))

    def _choose_inverse(self, inv_poly) -> tuple[np.ndarray, str]:
        rho = np.linspace(0.0, self.rho_max, 2000)
        if inv_poly is not None and len(inv_poly) > 0 and np.any(inv_poly):
            inv_poly = np.asarray(inv_poly, dtype=np.float64).ravel()
            error = self._inverse_error_px(inv_poly, rho)
            if error <= INV_POLY_MAX_ERROR_PX:
                return inv_poly, f"from file, max error {error:.3f} px before refinement"
            origin = f"fitted (the file's was off by up to {error:.2f} px)"
        else:
            origin = "fitted (none in the file)"
        theta = self._elevation(rho)
        best = None
        for degree in range(4, 20):
            fitted = np.polynomial.polynomial.polyfit(theta, rho, degree)
            error = self._inverse_error_px(fitted, rho)
            if best is None or error < best[2]:
                best = (fitted, degree, error)
            if error < 0.01:
                break
        fitted, degree, error = best
        return fitted, f"{origin}, degree {degree}, max error {error:.3f} px before refinement"

    # --- Camera interface -------------------------------------------------------------------
    def unproject(self, pixels: np.ndarray) -> np.ndarray:
        """Pixels [N, 2] (x, y) -> unit bearings [N, 3]; NaN beyond the model's valid radius."""
        pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        xp, yp = self._ideal_from_pixels(pixels)
        rho = np.hypot(xp, yp)
        rays = np.stack([yp, xp, -self._f(rho)], axis=1)
        bearings = rays / np.linalg.norm(rays, axis=1, keepdims=True)
        bearings[rho > self.rho_max] = np.nan
        return bearings

    def _project(self, points_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x_ocam, y_ocam, z_ocam = points_cam[:, 1], points_cam[:, 0], -points_cam[:, 2]
        norm = np.hypot(x_ocam, y_ocam)
        theta = np.arctan2(z_ocam, norm)
        in_table = (theta >= self._theta_table[0]) & (theta <= self._theta_table[-1])
        if in_table.all():
            rho = self._rho_of(theta)
        else:  # rays beyond the model's valid radius (or NaN): from the inverse polynomial
            rho = np.empty_like(theta)
            rho[in_table] = self._rho_of(theta[in_table])
            beyond = theta[~in_table]
            rho[~in_table] = self._newton(
                beyond, np.polynomial.polynomial.polyval(beyond, self.inv_poly), NEWTON_STEPS)
        in_model = (rho >= 0) & (rho <= self.rho_max) & (np.linalg.norm(points_cam, axis=1) > 0)
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = np.where(norm > 0, rho / norm, 0.0)
        xp, yp = x_ocam * scale, y_ocam * scale
        c, d, e = self.affine
        rows = xp * c + yp * d + self.center[1]
        cols = xp * e + yp + self.center[0]
        return np.stack([cols, rows], axis=1), in_model

    def _rho_of(self, theta: np.ndarray) -> np.ndarray:
        """rho [N] of elevations theta [N] inside the table's range: interpolated, then refined."""
        return self._newton(theta, np.interp(theta, self._theta_table, self._rho_table), TABLE_NEWTON_STEPS)

    def _newton(self, theta: np.ndarray, rho: np.ndarray, steps: int) -> np.ndarray:
        """rho [N] with elevation(rho) = theta [N] (rad), by `steps` Newton steps from `rho`."""
        for _ in range(steps):
            f, df = self._f(rho), self._df(rho)
            residual = np.arctan2(f, rho) - theta
            slope = (df * rho - f) / (rho * rho + f * f)
            rho = rho - residual / np.where(np.abs(slope) > 1e-12, slope, 1e-12)
        return rho

    def set_annulus(self, annulus: tuple[float, float], center: tuple[float, float]) -> None:
        """Use only the ring of radii `annulus` (r_min, r_max), pixels around `center` (x, y)."""
        self.annulus = (float(annulus[0]), float(annulus[1]))
        self.annulus_center = (float(center[0]), float(center[1]))
        self._cache.clear()  # masks, bearings and panoramas depend on the annulus

    def _model_mask(self) -> np.ndarray:
        pixels = self.pixel_grid()
        xp, yp = self._ideal_from_pixels(pixels)
        mask = np.hypot(xp, yp) <= self.rho_max
        if self.annulus is not None:
            radius = np.hypot(pixels[:, 0] - self.annulus_center[0],
                              pixels[:, 1] - self.annulus_center[1])
            mask &= (radius >= self.annulus[0]) & (radius <= self.annulus[1])
        return mask.reshape(self.height, self.width)

    def describe(self) -> str:
        fov_min, fov_max = self.field_of_view_deg()
        sign = 1.0 if self.mount is Mount.UP else -1.0
        annulus = ("not given" if self.annulus is None else
                   f"r = {self.annulus[0]:g}..{self.annulus[1]:g} px around "
                   f"({self.annulus_center[0]:.2f}, {self.annulus_center[1]:.2f})")
        return "\n".join([
            f"model:          ocam (Scaramuzza / OCamCalib), {self.width}x{self.height}",
            f"centre (x, y):  ({self.center[0]:.3f}, {self.center[1]:.3f}) px",
            f"polynomial:     {len(self.poly)} terms, a0 = {self.poly[0]:.4f}",
            f"inverse:        {self.inv_poly_origin}",
            f"field of view:  360 deg azimuth, {fov_min:.1f}..{fov_max:.1f} deg from the axis",
            f"elevation:      {sign * (90 - fov_min):+.1f}..{sign * (90 - fov_max):+.1f} deg "
            f"(mount: {self.mount.value})",
            f"annulus:        {annulus}",
            f"valid pixels:   {int(self.valid_mask().sum())}",
        ])

    def to_dict(self) -> dict:
        data = {
            "model": "ocam", "width": self.width, "height": self.height, "mount": self.mount.value,
            "poly": [float(v) for v in self.poly],
            "inv_poly": [float(v) for v in self.inv_poly],
            "center": [float(v) for v in self.center],
            "affine": [float(v) for v in self.affine],
        }
        if self.annulus is not None:
            data["annulus"] = list(self.annulus)
            if tuple(self.annulus_center) != tuple(self.center):
                data["annulus_center"] = list(self.annulus_center)
        return data
