"""Image, label map and depth file reading/writing with errors that name the file."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from semvo.errors import SequenceError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


# The last bytes of a complete file: JPEG's end-of-image marker, PNG's IEND chunk (with its CRC).
_JPEG_START, _JPEG_END = b"\xff\xd8", b"\xff\xd9"
_PNG_START, _PNG_END = b"\x89PNG", b"IEND\xaeB`\x82"
_END_SEARCH_BYTES = 64  # writers may pad a file after its end marker


def read_image(path: str | Path) -> np.ndarray:
    """Read an image as uint8 [H, W] (grey) or [H, W, 3] (RGB).

    A JPEG or PNG file cut short (no end marker: a copy or a recording that stopped midway) is
    refused like an unreadable one; the decoders would return the part they got without a word.
    """
    if not Path(path).is_file():
        raise SequenceError(f"{path}: image file not found")
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise SequenceError(f"{path}: cannot read the image ({exc.strerror or exc})") from None
    tail = data[-_END_SEARCH_BYTES:]
    if (data.startswith(_JPEG_START) and _JPEG_END not in tail) or (
        data.startswith(_PNG_START) and _PNG_END not in tail
    ):
        raise SequenceError(f"{path}: the image file is truncated (it has no end marker)")
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) if data else None
    if image is None:
        raise SequenceError(f"{path}: cannot read the image (empty or not a PNG/JPEG)")
    if image.dtype == np.uint16:
        image = (image >> 8).astype(np.uint8)
    elif image.dtype != np.uint8:
        raise SequenceError(f"{path}: unsupported pixel type {image.dtype} (expected 8 or 16 bit)")
    if image.ndim == 3:
        if image.shape[2] == 4:
            image = image[:, :, :3]
        image = cv2.cvtColor(image, cv2.COLOR_BGR2RGB) if image.shape[2] == 3 else image[:, :, 0]
    return image


JPEG_QUALITY = 95
"""Quality of the JPEG frames semvo writes (simulated runs, converted videos)."""
FRAME_PNG_COMPRESSION = 1  # frames as PNG: the fastest compression
FRAME_FOLDERS = ("images", "semantics", "depth", "motion", "panoramas", "panorama_labels")
"""A sequence folder's per-frame folders, files named by frame number (000123.png)."""


def frame_write_params(path: str | Path, jpeg_quality: int = JPEG_QUALITY) -> list[int]:
    """cv2.imwrite parameters for a frame image: JPEG of `jpeg_quality` for a .jpg path, else PNG
    at the fastest compression."""
    if Path(path).suffix == ".jpg":
        return [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)]
    return [cv2.IMWRITE_PNG_COMPRESSION, FRAME_PNG_COMPRESSION]


def discard_frames_from(out_dir: str | Path, count: int) -> None:
    """Delete the per-frame files (`FRAME_FOLDERS`) of frames `count`, `count + 1`, ...: written
    but never recorded in times.txt (an interrupted run), so the folder stays a valid sequence."""
    for folder in FRAME_FOLDERS:
        directory = Path(out_dir) / folder
        if not directory.is_dir():
            continue
        for path in directory.iterdir():
            if path.stem.isdigit() and int(path.stem) >= count:
                path.unlink()


def write_image(path: str | Path, image: np.ndarray) -> None:
    """Write a uint8 grey or RGB image (PNG or JPEG by suffix)."""
    path = Path(path)
    data = cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if image.ndim == 3 else image
    if not cv2.imwrite(str(path), data):
        raise SequenceError(f"{path}: cannot write the image")


def _read_single_channel(path, dtype, expected_hw, what: str, format_hint: str) -> np.ndarray:
    """A single-channel PNG of `dtype`, checked against `expected_hw`; errors name the file."""
    if not Path(path).is_file():
        raise SequenceError(f"{path}: {what} not found")
    data = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if data is None:
        raise SequenceError(f"{path}: cannot read the {what}")
    if data.ndim != 2 or data.dtype != dtype:
        raise SequenceError(
            f"{path}: a {what} must be a {format_hint}, found shape {data.shape} of {data.dtype}"
        )
    _check_size(path, data, expected_hw, what)
    return data


def _check_size(path, data: np.ndarray, expected_hw: tuple[int, int] | None, what: str) -> None:
    """SequenceError naming the file when `data` [H, W] is not `expected_hw` (None: any size)."""
    if expected_hw is not None and data.shape[:2] != tuple(expected_hw):
        raise SequenceError(
            f"{path}: {what} is {data.shape[1]}x{data.shape[0]}, expected {expected_hw[1]}x{expected_hw[0]}"
        )


def read_labels(path: str | Path, expected_hw: tuple[int, int] | None = None) -> np.ndarray:
    """Read a label map: uint8 single-channel PNG of class ids, 255 = unknown. A palette PNG
    (as many segmentation tools write them) gives its palette indices as the class ids."""
    indices = _palette_indices(path)
    if indices is not None:
        _check_size(path, indices, expected_hw, "label map")
        return indices
    return _read_single_channel(
        path, np.uint8, expected_hw, "label map", "uint8 single-channel PNG (or a palette PNG)"
    )


def _palette_indices(path: str | Path) -> np.ndarray | None:
    """uint8 [H, W] palette indices of a palette PNG; None for any other file. OpenCV turns a
    palette PNG into colours, so Pillow reads the indices."""
    try:
        with open(path, "rb") as file:
            header = file.read(26)
    except OSError:
        return None
    # PNG signature, then the IHDR chunk: colour type (byte 25) 3 is a palette image
    if header[:8] != b"\x89PNG\r\n\x1a\n" or len(header) < 26 or header[25] != 3:
        return None
    from PIL import Image

    with Image.open(path) as image:
        return np.asarray(image, dtype=np.uint8) if image.mode == "P" else None


# Label and depth maps: zlib level 1 after PNG's "up" filter (each row minus the one above). On
# 1280x960 frames this is as small as level 6 with adaptive filters for labels (27 kB, 4x
# quicker) and smaller than level 1 with adaptive filters for depth (440 vs 480 kB, 2x quicker);
# run-length matching suits the long runs of equal labels.
LABEL_PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP,
                    cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_RLE]
DEPTH_PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP]


def write_labels(path: str | Path, labels: np.ndarray) -> None:
    """Write a uint8 [H, W] label map as a compact single-channel PNG (`read_labels` reads it)."""
    if labels.dtype != np.uint8 or labels.ndim != 2:
        raise ValueError("labels must be a uint8 [H, W] array")
    if not cv2.imwrite(str(path), labels, LABEL_PNG_PARAMS):
        raise SequenceError(f"{path}: cannot write the label map")


def read_depth(path: str | Path, expected_hw: tuple[int, int] | None = None) -> np.ndarray:
    """Read a depth PNG (uint16 mm along the ray, 0 = none) as float32 metres, NaN for none."""
    depth = _read_single_channel(path, np.uint16, expected_hw, "depth map", "uint16 single-channel PNG")
    metres = depth.astype(np.float32) / 1000.0
    metres[depth == 0] = np.nan
    return metres


def depth_to_millimetres(depth_m: np.ndarray) -> np.ndarray:
    """uint16 [H, W] millimetres of range [H, W] in metres (0 = none: NaN, inf or beyond
    65.535 m), computed in float32 (4x quicker than float64, and exact to the millimetre)."""
    millimetres = np.rint(np.asarray(depth_m, np.float32) * np.float32(1000.0))
    unusable = ~((millimetres >= 0) & (millimetres <= 65535))  # NaN compares false
    millimetres[unusable] = 0
    return millimetres.astype(np.uint16)


def write_depth(path: str | Path, depth_m: np.ndarray) -> None:
    """Write range along the ray (metres, NaN/inf = none) as uint16 mm; beyond 65.535 m -> 0."""
    if not cv2.imwrite(str(path), depth_to_millimetres(depth_m), DEPTH_PNG_PARAMS):
        raise SequenceError(f"{path}: cannot write the depth map")
