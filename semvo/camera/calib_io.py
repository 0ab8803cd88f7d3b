"""Read and write calibrations.

Accepted inputs:
- semvo's `calib.yaml` (`model: ocam | pinhole`, see sequences/README.md);
- OCamCalib's `calib_results.txt` (centre stored as row, column: converted here, nowhere else);
- camodocal-style `model_type: scaramuzza` YAML (OpenCV FileStorage, `%YAML:1.0` header),
  including the annulus keys `center_x`, `center_y`, `min_r`, `max_r` that LF-VIO adds;
- Kimera-VIO's omni YAML (`camera_model: omni`), whose polynomial is OCamCalib's negated and
  whose affine [a, b, c] is the matrix [[1, a], [b, c]] on (column, row), i.e. (e, d, c);
- kalibr-style pinhole cameras (`camera_model: pinhole` with `distortion_model: equidistant`, the
  Kannala-Brandt fisheye, or `radtan` / `none`): a camchain YAML (its `cam0`), EuRoC / TUM-VI
  sensor.yaml, Kimera's pinhole YAML (`camera_from_kalibr`).
"""

from __future__ import annotations

from pathlib import Path

import yaml

from semvo.camera.base import Camera
from semvo.camera.kannala_brandt import KannalaBrandtCamera
from semvo.camera.ocam import OCamCamera
from semvo.camera.pinhole import PinholeCamera
from semvo.errors import CalibrationError
from semvo.yaml_io import parse_opencv_yaml

MODELS = ("ocam", "pinhole", "kannala_brandt")
KALIBR_DISTORTIONS = ("equidistant", "radtan", "radial-tangential", "none")


def load_calibration(path: str | Path) -> Camera:
    """Load any supported calibration file into a Camera; raises CalibrationError."""
    path = Path(path)
    if not path.is_file():
        raise CalibrationError(f"{path}: calibration file not found")
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except (OSError, UnicodeDecodeError) as exc:
        raise CalibrationError(f"{path}: cannot read the calibration ({exc})") from exc
    if path.suffix.lower() == ".txt":
        return _read_ocamcalib_txt(path, text)
    data = _parse_yaml(path, text)
    if "model_type" in data:
        return _read_camodocal(path, data)
    if isinstance(data.get("cam0"), dict) and "camera_model" in data["cam0"]:
        return camera_from_kalibr(data["cam0"], f"{path} cam0")  # a kalibr camchain: its first camera
    if data.get("camera_model") == "pinhole":
        return camera_from_kalibr(data, str(path))
    if "camera_model" in data:
        return _read_kimera(path, data)
    return camera_from_dict(data, source=str(path))


def _parse_yaml(path: Path, text: str) -> dict:
    try:
        data = parse_opencv_yaml(text)
    except ValueError as exc:
        raise CalibrationError(f"{path}: not valid YAML ({exc})") from exc
    if not isinstance(data, dict):
        raise CalibrationError(f"{path}: expected a YAML mapping of calibration keys")
    return data


MAX_IMAGE_SIDE = 16384
"""The largest image width or height a calibration may give, in pixels (the camera's tables are
several arrays of that size; a typo such as 1e10 must not end in a MemoryError)."""


def image_size(width, height, source: str) -> tuple[int, int]:
    """(width, height) in pixels from a calibration's values: whole numbers in 1..MAX_IMAGE_SIDE."""
    try:
        size = (float(width), float(height))
    except (TypeError, ValueError):
        raise CalibrationError(f"{source}: image size must be numbers, got {width!r} x {height!r}") from None
    for value in size:
        if not (value.is_integer() and 1 <= value <= MAX_IMAGE_SIDE):
            raise CalibrationError(f"{source}: image size must be whole numbers of pixels from 1 to "
                                   f"{MAX_IMAGE_SIDE}, got {size[0]:g} x {size[1]:g}")
    return int(size[0]), int(size[1])


def _require(data: dict, key: str, source: str):
    if key not in data or data[key] is None:
        raise CalibrationError(f"{source}: missing key '{key}'")
    return data[key]


def _numbers(value, key: str, source: str, count: int | None = None) -> list[float]:
    try:
        values = [float(v) for v in (value if isinstance(value, (list, tuple)) else [value])]
    except (TypeError, ValueError) as exc:
        raise CalibrationError(f"{source}: '{key}' must be numbers, got {value!r}") from exc
    if count is not None and len(values) != count:
        raise CalibrationError(f"{source}: '{key}' needs {count} values, got {len(values)}")
    return values


def camera_from_dict(data: dict, source: str = "<calibration>") -> Camera:
    """Build a camera from a calib.yaml mapping (unknown keys are errors, not ignored)."""
    model = _require(data, "model", source)
    if model not in MODELS:
        raise CalibrationError(f"{source}: unknown camera model '{model}' (known: {', '.join(MODELS)})")
    common = {"model", "width", "height", "mount"}
    specific = ({"poly", "inv_poly", "center", "affine", "annulus", "annulus_center"}
                if model == "ocam" else {"fx", "fy", "cx", "cy", "distortion"})
    unknown = sorted(set(data) - common - specific)
    if unknown:
        raise CalibrationError(f"{source}: unknown key(s) for model '{model}': {', '.join(unknown)}")
    width, height = image_size(_numbers(_require(data, "width", source), "width", source, 1)[0],
                               _numbers(_require(data, "height", source), "height", source, 1)[0], source)
    mount = data.get("mount", "up")
    if mount not in ("up", "down"):
        raise CalibrationError(f"{source}: mount must be 'up' or 'down', got {mount!r}")
    if model == "kannala_brandt":
        return KannalaBrandtCamera(
            width, height,
            *(_numbers(_require(data, k, source), k, source, 1)[0] for k in ("fx", "fy", "cx", "cy")),
            distortion=_numbers(data.get("distortion", [0, 0, 0, 0]), "distortion", source, 4),
            mount=mount, source=source)
    if model == "pinhole":
        return PinholeCamera(
            width, height,
            *(_numbers(_require(data, k, source), k, source, 1)[0] for k in ("fx", "fy", "cx", "cy")),
            distortion=(_numbers(data["distortion"], "distortion", source)
                        if data.get("distortion") is not None else None),
            mount=mount, source=source)
    return OCamCamera(
        width, height,
        poly=_numbers(_require(data, "poly", source), "poly", source),
        center=_numbers(_require(data, "center", source), "center", source, 2),
        affine=_numbers(data.get("affine", [1.0, 0.0, 0.0]), "affine", source, 3),
        inv_poly=(_numbers(data["inv_poly"], "inv_poly", source)
                  if data.get("inv_poly") is not None else None),
        annulus=(_numbers(data["annulus"], "annulus", source, 2)
                 if data.get("annulus") is not None else None),
        annulus_center=(_numbers(data["annulus_center"], "annulus_center", source, 2)
                        if data.get("annulus_center") is not None else None),
        mount=mount, source=source)


def camera_from_kalibr(data: dict, source: str) -> Camera:
    """A kalibr-style `camera_model: pinhole` entry: `intrinsics` [fu, fv, cu, cv], `resolution`
    [w, h], `distortion_model` equidistant (Kannala-Brandt) or radtan / radial-tangential / none,
    and its coefficients (`distortion_coeffs` as kalibr, or `distortion_coefficients` as EuRoC)."""
    model = data.get("camera_model")
    distortion = str(data.get("distortion_model", "none"))
    if model != "pinhole" or distortion not in KALIBR_DISTORTIONS:
        raise CalibrationError(f"{source}: camera model '{model}' with distortion '{distortion}' is not one "
                               f"semvo reads (pinhole with {', '.join(KALIBR_DISTORTIONS)}): write a semvo "
                               "calib.yaml instead")
    resolution = _numbers(_require(data, "resolution", source), "resolution", source, 2)
    width, height = image_size(*resolution, source)
    fx, fy, cx, cy = _numbers(_require(data, "intrinsics", source), "intrinsics", source, 4)
    key = "distortion_coeffs" if "distortion_coeffs" in data else "distortion_coefficients"
    coefficients = (_numbers(_require(data, key, source), key, source)
                    if distortion != "none" else None)
    if distortion == "equidistant":
        if len(coefficients) != 4:
            raise CalibrationError(f"{source}: '{key}' of an equidistant camera needs 4 values "
                                   f"(k1 k2 k3 k4), got {len(coefficients)}")
        return KannalaBrandtCamera(width, height, fx, fy, cx, cy, coefficients, source=source)
    return PinholeCamera(width, height, fx, fy, cx, cy, distortion=coefficients, source=source)


def _read_ocamcalib_txt(path: Path, text: str) -> OCamCamera:
    """OCamCalib calib_results.txt: blocks of numbers after '#' comment lines."""
    blocks = [line.split() for line in text.splitlines() if line.strip() and not line.startswith("#")]
    try:
        blocks = [[float(v) for v in block] for block in blocks]
    except ValueError as exc:
        raise CalibrationError(f"{path}: not an OCamCalib calib_results.txt ({exc})") from exc

    def counted(block: list[float], what: str) -> list[float]:
        if not block or int(block[0]) != len(block) - 1:
            raise CalibrationError(f"{path}: the {what} line must start with its number of terms")
        return block[1:]

    # Newer exports omit the inverse polynomial: 4 blocks instead of 5.
    if len(blocks) == 5:
        poly_block, inv_block, center, affine, size = blocks
        inv_poly = counted(inv_block, "inverse polynomial")
    elif len(blocks) == 4:
        poly_block, center, affine, size = blocks
        inv_poly = None
    else:
        raise CalibrationError(f"{path}: expected 4 or 5 blocks (polynomial, [inverse], centre, "
                               f"affine, size), found {len(blocks)}")
    if len(center) != 2 or len(affine) != 3 or len(size) != 2:
        raise CalibrationError(f"{path}: centre needs 2 values, affine 3, image size 2")
    center_row, center_col = center
    width, height = image_size(size[1], size[0], str(path))
    return OCamCamera(width, height, poly=counted(poly_block, "polynomial"),
                      center=(center_col, center_row), affine=affine, inv_poly=inv_poly,
                      source=str(path))


def _indexed(block, key: str, source: str) -> list[float]:
    """camodocal stores coefficients as {p0: .., p1: ..}: return them in index order."""
    if not isinstance(block, dict):
        raise CalibrationError(f"{source}: '{key}' must be a mapping p0, p1, ...")
    try:
        return [float(block[f"p{i}"]) for i in range(len(block))]
    except (KeyError, TypeError, ValueError) as exc:
        raise CalibrationError(f"{source}: '{key}' must hold numbers p0..p{len(block) - 1}") from exc


def _read_camodocal(path: Path, data: dict) -> OCamCamera:
    source = str(path)
    if data["model_type"] != "scaramuzza":
        raise CalibrationError(f"{source}: unknown camodocal model_type '{data['model_type']}' "
                               f"(known: scaramuzza)")
    affine = _require(data, "affine_parameters", source)
    try:
        c, d, e = (float(affine[k]) for k in ("ac", "ad", "ae"))
        center = (float(affine["cx"]), float(affine["cy"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise CalibrationError(f"{source}: affine_parameters needs ac, ad, ae, cx, cy") from exc
    annulus, annulus_center = None, None
    if "min_r" in data and "max_r" in data:
        annulus = (float(data["min_r"]), float(data["max_r"]))
        if "center_x" in data and "center_y" in data:
            annulus_center = (float(data["center_x"]), float(data["center_y"]))
    width, height = image_size(_require(data, "image_width", source), _require(data, "image_height", source),
                               source)
    return OCamCamera(
        width, height,
        poly=_indexed(_require(data, "poly_parameters", source), "poly_parameters", source),
        center=center, affine=(c, d, e),
        inv_poly=(_indexed(data["inv_poly_parameters"], "inv_poly_parameters", source)
                  if "inv_poly_parameters" in data else None),
        annulus=annulus, annulus_center=annulus_center, source=source)


def _read_kimera(path: Path, data: dict) -> OCamCamera:
    source = str(path)
    if data["camera_model"] != "omni":
        raise CalibrationError(f"{source}: only Kimera's 'omni' camera_model is read here, "
                               f"got '{data['camera_model']}' (write a semvo calib.yaml instead)")
    resolution = _numbers(_require(data, "resolution", source), "resolution", source, 2)
    width, height = image_size(*resolution, source)
    poly = _numbers(_require(data, "distortion_coefficients", source), "distortion_coefficients", source)
    a, b, c = _numbers(_require(data, "omni_affine", source), "omni_affine", source, 3)
    inv_poly = data.get("omni_pol_inv")
    return OCamCamera(
        width, height, poly=[-v for v in poly],
        center=_numbers(_require(data, "omni_distortion_center", source),
                        "omni_distortion_center", source, 2),
        affine=(c, b, a),
        inv_poly=_numbers(inv_poly, "omni_pol_inv", source) if inv_poly else None, source=source)


def save_calibration(camera: Camera, path: str | Path) -> None:
    """Write a camera as semvo calib.yaml."""
    data = camera.to_dict()
    Path(path).write_text("# semvo calibration (see sequences/README.md)\n"
                          + yaml.safe_dump(data, sort_keys=False, default_flow_style=None))
