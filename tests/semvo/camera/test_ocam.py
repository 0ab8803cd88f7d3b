"""OCamCalib model: independent reference values, round trips, rays behind the image plane."""

from pathlib import Path

import numpy as np
import pytest

from semvo.camera import OCamCamera, PinholeCamera, load_calibration
from semvo.camera.base import angle_from_axis_deg
from semvo.errors import CalibrationError

REPO_ROOT = Path(__file__).resolve().parents[3]
LFVIO_TXT = "pal_calib/lfvio_pal_calib_results.txt"
REAL_CALIBRATIONS = [LFVIO_TXT, "pal_calib/lfvio_pal_mindvision.yaml",
                     "omni_calib/ocamcalib_calib_results.txt", "omni_calib/kimera_OmniCamParams.yaml"]


def toy_pal() -> OCamCamera:
    """A small PAL-like camera with a known polynomial (not read from any file)."""
    return OCamCamera(320, 240, poly=[-62.0, 0.0, 1.8e-2, -1.2e-4, 1.1e-6 * 4],
                      center=(159.5, 119.5), annulus=(40, 118))


def valid_pixels(camera, step: int = 1) -> np.ndarray:
    rows, cols = np.nonzero(camera.valid_mask()[::step, ::step])
    return np.stack([cols * step, rows * step], axis=1).astype(np.float64)


@pytest.mark.shared_data
def test_reference_values_of_the_real_pal(shared_data_dir):
    # OCamCalib's own definition evaluated by hand (issue 2), not semvo's code.
    camera = load_calibration(shared_data_dir / LFVIO_TXT)
    cx, cy = 645.104835, 485.978236
    assert np.allclose(camera.center, [cx, cy])
    pixels = np.array([[cx + 160, cy], [cx + 300, cy], [cx + 500, cy], [cx, cy + 300]])
    bearings = camera.unproject(pixels)
    assert np.allclose(angle_from_axis_deg(bearings[[0, 1, 2]]), [38.05, 71.86, 116.92], atol=0.01)
    assert np.allclose(bearings[1], [0.9503, 0.0000, 0.3114], atol=2e-4)
    assert np.allclose(bearings[3], [0.0000, 0.9503, 0.3115], atol=2e-4)
    assert np.allclose(np.linalg.norm(bearings, axis=1), 1.0)


@pytest.mark.shared_data
@pytest.mark.parametrize("name", REAL_CALIBRATIONS)
def test_round_trips_of_real_calibrations(shared_data_dir, name):
    camera = load_calibration(shared_data_dir / name)
    pixels = valid_pixels(camera, step=2)
    reprojected, valid = camera.project(camera.unproject(pixels))
    assert valid.all()
    assert np.abs(reprojected - pixels).max() < 0.05
    rng = np.random.default_rng(0)
    points_cam = camera.unproject(pixels[rng.choice(len(pixels), 5000)]) * rng.uniform(0.5, 50, (5000, 1))
    pixels_of_points, valid = camera.project(points_cam)
    assert valid.all()
    bearings_back = camera.unproject(pixels_of_points)
    unit = points_cam / np.linalg.norm(points_cam, axis=1, keepdims=True)
    assert np.degrees(np.arccos(np.clip(np.sum(bearings_back * unit, axis=1), -1, 1))).max() < 1e-4


def test_round_trip_of_a_shipped_calibration(shipped_calibration):
    camera = load_calibration(shipped_calibration)
    pixels = valid_pixels(camera, step=3)
    reprojected, valid = camera.project(camera.unproject(pixels))
    assert valid.all()
    assert np.abs(reprojected - pixels).max() < 0.05


@pytest.fixture(params=["semvo_pal_640x480.yaml", "semvo_pal_1280x960.yaml"])
def shipped_calibration(request):
    return REPO_ROOT / "sequences" / "calib" / request.param


def test_rays_behind_the_image_plane_project_and_come_back():
    camera = toy_pal()
    fov_min, fov_max = camera.field_of_view_deg()
    assert fov_max > 100, "the toy PAL must see behind its image plane"
    angles = np.radians(np.linspace(fov_min + 1, fov_max - 1, 50))
    azimuths = np.linspace(0, 2 * np.pi, 50, endpoint=False)
    theta, phi = np.meshgrid(angles, azimuths)
    rays = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)
    rays = rays.reshape(-1, 3)
    assert (rays[:, 2] < 0).sum() > 500
    pixels, valid = camera.project(rays * 7.0)
    assert valid.all()
    assert np.allclose(camera.unproject(pixels), rays, atol=1e-9)


def test_frame_convention_x_columns_y_rows():
    camera = toy_pal()
    cx, cy = camera.center
    right, down = camera.unproject(np.array([[cx + 80, cy], [cx, cy + 80]]))
    assert right[0] > 0.3 and abs(right[1]) < 1e-9
    assert down[1] > 0.3 and abs(down[0]) < 1e-9


def test_rays_outside_the_field_of_view_are_invalid():
    camera = toy_pal()
    pixels, valid = camera.project(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]))
    assert list(valid) == [False, False, True]


def test_projection_solves_the_model_exactly_inside_and_outside_its_radius():
    """Projection starts from an interpolated table inside the valid radius and from the inverse
    polynomial beyond it: both must land on the model's exact inverse (bisection here)."""
    camera = toy_pal()
    rng = np.random.default_rng(3)
    rays = camera.unproject(valid_pixels(camera, step=7))
    beyond = np.array([[0.02, 0.0, -1.0], [0.0, -0.03, -1.0], [0.1, 0.0, 1.0]])  # past rho_max; inside r_min
    pixels, valid = camera.project(np.concatenate([beyond, rays * rng.uniform(0.5, 20, (len(rays), 1))]))
    assert not valid[:3].any() and valid[3:].all()
    x_ocam, y_ocam, z_ocam = rays[:, 1], rays[:, 0], -rays[:, 2]
    theta = np.arctan2(z_ocam, np.hypot(x_ocam, y_ocam))
    low, high = np.zeros(len(rays)), np.full(len(rays), camera.rho_max)
    for _ in range(60):
        middle = 0.5 * (low + high)
        rises = np.arctan2(np.polynomial.polynomial.polyval(middle, camera.poly), middle) < theta
        low, high = np.where(rises, middle, low), np.where(rises, high, middle)
    rho = 0.5 * (low + high)
    scale = rho / np.hypot(x_ocam, y_ocam)
    expected = np.stack([y_ocam * scale + camera.center[0], x_ocam * scale + camera.center[1]], axis=1)
    assert np.abs(pixels[3:] - expected).max() < 1e-9


def test_affine_is_undone_as_ocamcalib_does():
    # OCamCalib: row = c*xp + d*yp + xc ; col = e*xp + yp + yc (xp along rows).
    c, d, e = 1.01, 0.02, -0.03
    camera = OCamCamera(320, 240, poly=[-62.0, 0.0, 1.8e-2, -1.2e-4, 4.4e-6], center=(159.5, 119.5),
                        affine=(c, d, e))
    xp, yp = 30.0, -45.0
    pixel = np.array([[e * xp + yp + 159.5, c * xp + d * yp + 119.5]])
    f = np.polynomial.polynomial.polyval(np.hypot(xp, yp), camera.poly)
    expected = np.array([yp, xp, -f]) / np.linalg.norm([yp, xp, -f])
    assert np.allclose(camera.unproject(pixel)[0], expected, atol=1e-12)
    back, valid = camera.project(expected[None])
    assert valid[0] and np.allclose(back, pixel, atol=1e-6)


def test_inverse_polynomial_is_fitted_when_missing_or_poor():
    good = toy_pal()
    assert good.inv_poly_origin.startswith("fitted (none")
    poor = OCamCamera(320, 240, poly=good.poly, center=good.center, inv_poly=[100.0, 1.0])
    assert "fitted" in poor.inv_poly_origin
    rays = good.unproject(valid_pixels(good, step=5))
    assert np.allclose(poor.project(rays)[0], good.project(rays)[0], atol=1e-6)


@pytest.mark.parametrize("poly, message", [
    ([62.0, 0.0, 1e-3], "must be negative"),
    ([-1.0, 0.0, -5.0], "no valid ray"),
])
def test_polynomial_without_a_valid_ray_is_rejected(poly, message):
    with pytest.raises(CalibrationError, match=message):
        OCamCamera(320, 240, poly=poly, center=(160, 120))


def test_pixel_angle_is_the_angle_between_neighbouring_bearings():
    camera = toy_pal()
    left, right = camera.unproject(np.array([[250.0, 119.0], [251.0, 119.0]]))
    neighbour_deg = np.degrees(np.arccos(np.clip(left @ right, -1.0, 1.0)))
    assert camera.pixel_angle_deg() == pytest.approx(neighbour_deg, rel=0.3)


def test_set_annulus_rebuilds_the_valid_mask():
    camera = toy_pal()
    assert camera.valid_mask()[119, 159 + 60]
    camera.set_annulus((80.0, 118.0), (159.5, 119.5))
    assert not camera.valid_mask()[119, 159 + 60]
    assert camera.valid_mask()[119, 159 + 100]


def test_pinhole_round_trip_with_distortion():
    camera = PinholeCamera(640, 480, 400.0, 410.0, 321.0, 238.0, distortion=[-0.28, 0.07, 1e-3, -5e-4, 0.0])
    pixels = valid_pixels(camera, step=4)
    assert len(pixels) > 0.95 * (640 * 480 / 16)
    reprojected, valid = camera.project(camera.unproject(pixels))
    assert valid.all()
    assert np.abs(reprojected - pixels).max() < 0.05
    behind, valid = camera.project(np.array([[0.0, 0.0, -1.0]]))
    assert not valid[0]


@pytest.mark.shared_data
def test_kitti_pinhole_matches_the_projection_matrix(shared_data_dir):
    first_line = (shared_data_dir / "kitti_excerpt/seq1/calib.txt").read_text().split()
    P = np.array([float(v) for v in first_line[:12]]).reshape(3, 4)
    camera = PinholeCamera(1226, 370, P[0, 0], P[1, 1], P[0, 2], P[1, 2])
    point = np.array([[2.0, -1.0, 10.0]])
    homogeneous = P[:, :3] @ point[0]
    assert np.allclose(camera.project(point)[0][0], homogeneous[:2] / homogeneous[2])
