"""Calibration files: every reader, write-then-read, and a clear error for each bad input."""

import numpy as np
import pytest

from semvo.camera import OCamCamera, PinholeCamera, camera_from_dict, load_calibration, save_calibration
from semvo.errors import CalibrationError

OCAM_TXT = """#polynomial coefficients for the DIRECT mapping function (ocam_model.ss in MATLAB).

5 -62.0 0.000000e+00 1.8e-02 -1.2e-04 4.4e-06

#polynomial coefficients for the inverse mapping function (ocam_model.invpol in MATLAB).

{inverse}
#center: "row" and "column", starting from 0 (C convention)

110.0 150.0

#affine parameters "c", "d", "e"

1.000045 0.000016 -0.000022

#image size: "height" and "width"

240 320
"""


def test_ocamcalib_txt_centre_is_row_then_column(tmp_path):
    path = tmp_path / "calib_results.txt"
    path.write_text(OCAM_TXT.format(inverse=""))
    camera = load_calibration(path)
    assert isinstance(camera, OCamCamera)
    assert (camera.width, camera.height) == (320, 240)
    assert np.allclose(camera.center, [150.0, 110.0])
    assert "none in the file" in camera.inv_poly_origin


def test_ocamcalib_txt_with_inverse_polynomial(tmp_path):
    fitted = load_calibration(_write(tmp_path / "a.txt", OCAM_TXT.format(inverse="")))
    inverse = " ".join(f"{v:.9f}" for v in fitted.inv_poly)
    path = _write(tmp_path / "b.txt", OCAM_TXT.format(inverse=f"{len(fitted.inv_poly)} {inverse}\n"))
    assert load_calibration(path).inv_poly_origin.startswith("from file")


def test_calib_yaml_write_then_read(tmp_path):
    camera = OCamCamera(320, 240, poly=[-62.0, 0.0, 1.8e-2, -1.2e-4, 4.4e-6], center=(150.5, 110.25),
                        affine=(1.001, 0.002, -0.003), annulus=(40, 118), annulus_center=(151, 111),
                        mount="down")
    save_calibration(camera, tmp_path / "calib.yaml")
    again = load_calibration(tmp_path / "calib.yaml")
    assert again.to_dict() == camera.to_dict()
    pixels = np.array([[200.0, 120.0], [150.0, 30.0]])
    assert np.allclose(again.unproject(pixels), camera.unproject(pixels))
    pinhole = PinholeCamera(640, 480, 500, 501, 320, 240, distortion=[0.1, -0.01, 0.001, 0.002, 0.0])
    save_calibration(pinhole, tmp_path / "pinhole.yaml")
    assert load_calibration(tmp_path / "pinhole.yaml").to_dict() == pinhole.to_dict()


@pytest.mark.shared_data
def test_camodocal_yaml_with_annulus(shared_data_dir):
    camera = load_calibration(shared_data_dir / "pal_calib/lfvio_pal_mindvision.yaml")
    assert (camera.width, camera.height) == (1280, 960)
    assert camera.annulus == (160.0, 500.0)
    assert np.allclose(camera.annulus_center, (640.991301, 490.937512))
    assert np.allclose(camera.center, (645.107791, 486.025172))
    radius = np.hypot(*(np.indices((960, 1280))[::-1] - np.array([640.991301, 490.937512])[:, None, None]))
    mask = camera.valid_mask()
    assert mask[(radius > 162) & (radius < 498)].all() and not mask[(radius < 158) | (radius > 502)].any()


@pytest.mark.shared_data
def test_kimera_omni_yaml_is_ocamcalib_negated(shared_data_dir):
    camera = load_calibration(shared_data_dir / "omni_calib/kimera_OmniCamParams.yaml")
    assert (camera.width, camera.height) == (2000, 1500)
    assert camera.poly[0] == pytest.approx(-875.074642516832)
    # Kimera's back-projection: (x, y) - centre, z = poly(rho): the ray on the axis looks along +z.
    bearing = camera.unproject(np.array([[1005.817454205254 + 100, 743.034296906609]]))[0]
    z = np.polynomial.polynomial.polyval(100.0, [875.074642516832, 0.0, -0.00030379174233022,
                                                -4.81892212543229e-08, 1.71277628064668e-11])
    assert np.allclose(bearing, np.array([100.0, 0.0, z]) / np.hypot(100.0, z))


def _write(path, text):
    path.write_text(text)
    return path


@pytest.mark.parametrize("text, message", [
    ("model: fisheye\nwidth: 10\nheight: 10\n", "unknown camera model 'fisheye'"),
    ("model: ocam\nwidth: 10\nheight: 10\ncenter: [5, 5]\n", "missing key 'poly'"),
    ("model: ocam\nwidth: 10\nheight: 10\npoly: [-5, 0, 0.1]\ncenter: [5, 5]\nannulos: [1, 4]\n",
     "unknown key"),
    ("model: pinhole\nwidth: 10\nheight: 10\nfx: 5\nfy: 5\ncx: 5\n", "missing key 'cy'"),
    ("model: pinhole\nwidth: 10\nheight: 10\nfx: a\nfy: 5\ncx: 5\ncy: 5\n", "'fx' must be numbers"),
    ("model: ocam\nwidth: 64\nheight: 48\npoly: [-1, 0, -5]\ncenter: [32, 24]\n", "no valid ray"),
    ("model: ocam\nwidth: 64\nheight: 48\npoly: [-5, 0, 0.1]\ncenter: [32, 24]\nmount: sideways\n",
     "mount must be"),
    ("[1, 2", "not valid YAML"),
    ("model: pinhole\nwidth: 1e10\nheight: 10\nfx: 5\nfy: 5\ncx: 5\ncy: 5\n",
     r"image size must be whole numbers of pixels from 1 to 16384, got 1e\+?10 x 10"),
    ("model: pinhole\nwidth: 640.7\nheight: 480\nfx: 5\nfy: 5\ncx: 5\ncy: 5\n", "got 640.7 x 480"),
    ("model: pinhole\nwidth: 0\nheight: 480\nfx: 5\nfy: 5\ncx: 5\ncy: 5\n", "got 0 x 480"),
])
def test_bad_calibrations_name_the_file_and_problem(tmp_path, text, message):
    path = _write(tmp_path / "calib.yaml", text)
    with pytest.raises(CalibrationError, match=message) as error:
        load_calibration(path)
    assert str(path) in str(error.value)


def test_missing_and_unreadable_calibrations(tmp_path):
    with pytest.raises(CalibrationError, match="not found"):
        load_calibration(tmp_path / "nope.yaml")
    binary = tmp_path / "calib_results.txt"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(CalibrationError, match="cannot read"):
        load_calibration(binary)
    broken = _write(tmp_path / "broken.txt", "#x\n5 -1 0 2\n")
    with pytest.raises(CalibrationError, match="blocks|number of terms"):
        load_calibration(broken)


def test_camera_from_dict_rejects_a_misspelled_key():
    with pytest.raises(CalibrationError, match="distorsion"):
        camera_from_dict({"model": "pinhole", "width": 4, "height": 4, "fx": 1, "fy": 1, "cx": 2,
                          "cy": 2, "distorsion": [0, 0, 0, 0]})
