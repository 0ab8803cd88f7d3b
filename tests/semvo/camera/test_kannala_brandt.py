"""The Kannala-Brandt (equidistant) fisheye model: round trips, OpenCV's cv::fisheye as the
reference projection, rays beyond 90 deg, and its calibration files (kalibr camchain, calib.yaml)."""

import cv2
import numpy as np
import pytest

from semvo.camera import KannalaBrandtCamera, load_calibration, save_calibration
from semvo.errors import CalibrationError

# of the kind TUM-VI's 512x512 fisheye cameras have
INTRINSICS = (190.978, 190.973, 254.932, 256.897)
DISTORTION = (0.003482, 0.000715, -0.002053, 0.000203)


def _camera() -> KannalaBrandtCamera:
    return KannalaBrandtCamera(512, 512, *INTRINSICS, DISTORTION)


def _rays(max_angle_deg: float, count: int = 2000) -> np.ndarray:
    rng = np.random.default_rng(0)
    theta = np.radians(rng.uniform(0, max_angle_deg, count))
    phi = rng.uniform(-np.pi, np.pi, count)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=1)


def test_projection_matches_opencv_fisheye():
    rays = _rays(80)
    pixels, valid = _camera().project(rays * 3.0)  # any norm
    K = np.array([[INTRINSICS[0], 0, INTRINSICS[2]], [0, INTRINSICS[1], INTRINSICS[3]], [0, 0, 1]])
    expected, _ = cv2.fisheye.projectPoints(rays.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K,
                                            np.array(DISTORTION))
    inside = valid & np.all((expected.reshape(-1, 2) >= 0) & (expected.reshape(-1, 2) < 512), axis=1)
    assert inside.sum() > 1000
    np.testing.assert_allclose(pixels[inside], expected.reshape(-1, 2)[inside], atol=1e-6)


def test_unproject_inverts_project_beyond_90_degrees():
    camera = _camera()
    rays = _rays(97)  # TUM-VI's lenses see about 195 deg across
    pixels, _ = camera._project(rays)
    np.testing.assert_allclose(camera.unproject(pixels), rays, atol=1e-9)
    grid = camera.pixel_grid()[::97]
    inside = camera.valid_mask().ravel()[::97]
    back, _ = camera.project(camera.unproject(grid[inside]))
    np.testing.assert_allclose(back, grid[inside], atol=1e-6)
    assert camera.field_of_view_deg()[1] > 95


def test_the_axis_and_the_limits():
    camera = _camera()
    pixel, valid = camera.project(np.array([[0.0, 0.0, 1.0]]))
    np.testing.assert_allclose(pixel, [INTRINSICS[2:]])
    assert valid.all()
    np.testing.assert_allclose(camera.unproject(pixel), [[0, 0, 1]], atol=1e-12)
    # a distortion whose theta_d turns back ends the model there
    folding = KannalaBrandtCamera(512, 512, *INTRINSICS, (0.0, -0.2, 0.0, 0.0))
    assert folding.theta_max < np.radians(90)
    _, valid = folding.project(np.array([[1.0, 0.0, 0.1]]))
    assert not valid.any()
    assert np.isnan(folding.unproject(np.array([[511.0, 511.0]]))).all()
    with pytest.raises(CalibrationError, match="needs 4 numbers"):
        KannalaBrandtCamera(512, 512, *INTRINSICS, (0.1, 0.2))


def test_a_kalibr_camchain_and_calib_yaml_give_the_model(tmp_path):
    camchain = tmp_path / "camchain.yaml"
    camchain.write_text(
        "cam0:\n  camera_model: pinhole\n  distortion_model: equidistant\n"
        f"  distortion_coeffs: {list(DISTORTION)}\n  intrinsics: {list(INTRINSICS)}\n"
        "  resolution: [512, 512]\n  rostopic: /cam0/image_raw\n"
        "  T_cam_imu:\n  - [1, 0, 0, 0]\n  - [0, 1, 0, 0]\n  - [0, 0, 1, 0]\n  - [0, 0, 0, 1]\n")
    camera = load_calibration(camchain)
    assert isinstance(camera, KannalaBrandtCamera) and "kannala_brandt" in camera.describe()
    save_calibration(camera, tmp_path / "calib.yaml")
    again = load_calibration(tmp_path / "calib.yaml")
    pixels = camera.pixel_grid()[::331]
    np.testing.assert_array_equal(again.unproject(pixels), camera.unproject(pixels))
    camchain.write_text(camchain.read_text().replace("equidistant", "fov"))
    message = "camchain.yaml cam0: camera model 'pinhole' with distortion 'fov'"
    with pytest.raises(CalibrationError, match=message):
        load_calibration(camchain)
