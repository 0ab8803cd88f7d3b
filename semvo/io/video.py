"""Turn a video file of a recorded run into a semvo sequence folder (`semvo convert`).

The frames are decoded with OpenCV (its FFmpeg backend reads mp4, avi, mkv, mov, ...) and written
as images/000000.jpg, ... with times.txt from the video's own frame timestamps, the camera's
calib.yaml, meta.yaml and, if given, mask.png. Each times.txt line is written, flushed, after its
image, and an image without its line is removed at the end, so an interrupted conversion leaves a
valid, shorter sequence.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import yaml

from semvo.camera import load_calibration, save_calibration
from semvo.errors import SequenceError
from semvo.io.images import discard_frames_from, frame_write_params, read_image
from semvo.io.output import make_folder


def video_to_sequence(
    video_path: str | Path,
    out_dir: str | Path,
    calibration_path: str | Path,
    every: int = 1,
    start_s: float = 0.0,
    max_frames: int | None = None,
    rate_hz: float | None = None,
    mask_path: str | Path | None = None,
    image_format: str = "jpg",
    progress: Callable | None = None,
) -> int:
    """Write the frames of `video_path` into the new (absent or empty) sequence folder `out_dir`.

    Keeps every `every`-th frame from `start_s` seconds of video time on, at most `max_frames` of
    them. A frame's time is its timestamp in the video (seconds, the first kept frame at its own
    time, not at 0); with `rate_hz`, frame k of the video is at k / rate_hz instead, for files whose
    timestamps are missing or wrong. The frames must have the calibration's size. `progress(iterable,
    total)` wraps the loop over decoded frames (e.g. tqdm; total may be None). Returns the number of
    frames written. Raises SequenceError naming the file and the problem.
    """
    video_path, out_dir, calibration_path = Path(video_path), Path(out_dir), Path(calibration_path)
    if not video_path.is_file():
        raise SequenceError(f"{video_path}: video not found")
    if out_dir.exists() and (not out_dir.is_dir() or any(out_dir.iterdir())):
        raise SequenceError(f"{out_dir}: output folder exists and is not empty (choose a new one)")
    if every < 1:
        raise SequenceError(f"--every must be at least 1, got {every}")
    if max_frames is not None and max_frames < 1:
        raise SequenceError(f"--max-frames must be at least 1, got {max_frames}")
    if not (math.isfinite(start_s) and start_s >= 0):
        raise SequenceError(f"--start must be a time >= 0 in seconds, got {start_s}")
    if rate_hz is not None and not (math.isfinite(rate_hz) and rate_hz > 0):
        raise SequenceError(f"--rate must be a frame rate > 0 in Hz, got {rate_hz}")
    if image_format not in ("jpg", "png"):
        raise SequenceError(f"image format must be jpg or png, got {image_format!r}")
    camera = load_calibration(calibration_path)
    mask = _read_mask(mask_path, camera.width, camera.height) if mask_path is not None else None

    capture = cv2.VideoCapture(str(video_path))
    if not capture.isOpened():
        raise SequenceError(f"{video_path}: cannot be opened as a video (not a video file, or a codec "
                            "that OpenCV's FFmpeg cannot decode)")
    created = not out_dir.exists()
    try:
        size = (int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)), int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT)))
        _check_size(size, video_path, calibration_path, camera)
        video_fps = capture.get(cv2.CAP_PROP_FPS)
        frame_count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
        clock = FrameClock(video_path, rate_hz, video_fps)
        make_folder(out_dir)
        (out_dir / "images").mkdir()
        save_calibration(camera, out_dir / "calib.yaml")
        if mask is not None:
            shutil.copyfile(mask_path, out_dir / "mask.png")
        nominal_rate = rate_hz or (video_fps if video_fps > 0 else 0.0)
        meta = {"name": video_path.stem, "rate_hz": float(nominal_rate / every) if nominal_rate else 10.0,
                "description": f"converted from {video_path.name} by semvo convert (1 frame in {every}, "
                               f"from {start_s:g} s of video time on)"}
        (out_dir / "meta.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
        total = None
        if frame_count > 0:
            total = frame_count if max_frames is None else min(frame_count, max_frames * every)
        frames = decoded_frames(capture)
        written = eligible = 0
        with open(out_dir / "times.txt", "w") as times:
            try:
                for index, image in (progress(frames, total) if progress else frames):
                    t = clock.time(index, capture.get(cv2.CAP_PROP_POS_MSEC))
                    if t < start_s:
                        continue
                    eligible += 1
                    if (eligible - 1) % every:
                        continue
                    _check_size((image.shape[1], image.shape[0]), video_path, calibration_path, camera)
                    _write_frame(out_dir / "images" / f"{written:06d}.{image_format}", image)
                    times.write(f"{t!r}\n")
                    times.flush()
                    written += 1
                    if max_frames is not None and written >= max_frames:
                        break
            finally:
                discard_frames_from(out_dir, written)
    finally:
        capture.release()
    if written == 0:
        if created:
            shutil.rmtree(out_dir)
        raise SequenceError(f"{video_path}: no frame decoded" + (f" after {start_s:g} s" if start_s else ""))
    return written


class FrameClock:
    """Frame times in seconds: the video's timestamps, or index / rate with an explicit rate.

    A timestamp that does not increase (some containers report 0 or repeat values) is replaced by
    the previous time plus one frame period of the video."""

    def __init__(self, video_path: Path, rate_hz: float | None, video_fps: float):
        self.video_path, self.rate_hz = video_path, rate_hz
        self.period_s = 1.0 / video_fps if video_fps > 0 else None
        self.previous: float | None = None

    def time(self, index: int, position_ms: float) -> float:
        if self.rate_hz is not None:
            t = index / self.rate_hz
        else:
            t = position_ms / 1000.0
            if not math.isfinite(t) or (self.previous is not None and t <= self.previous):
                if self.period_s is None:
                    raise SequenceError(f"{self.video_path}: the video gives no usable frame times; give "
                                        "its frame rate with --rate HZ")
                t = 0.0 if self.previous is None else self.previous + self.period_s
        self.previous = t
        return t


def _check_size(size: tuple[int, int], video_path: Path, calibration_path: Path, camera) -> None:
    if size != (camera.width, camera.height):
        raise SequenceError(f"{video_path}: frames are {size[0]}x{size[1]}, but {calibration_path} is for "
                            f"{camera.width}x{camera.height} (calibrate at the video's size)")


def decoded_frames(capture: cv2.VideoCapture):
    """(index, uint8 BGR image [H, W, 3]) of each frame OpenCV decodes, up to the first it cannot."""
    index = 0
    while True:
        ok, image = capture.read()
        if not ok:
            return
        yield index, image
        index += 1


def _write_frame(path: Path, image_bgr: np.ndarray) -> None:
    if not cv2.imwrite(str(path), image_bgr, frame_write_params(path)):
        raise SequenceError(f"{path}: cannot write the image")


def _read_mask(mask_path: str | Path, width: int, height: int) -> np.ndarray:
    mask = read_image(mask_path)
    if mask.shape[:2] != (height, width):
        raise SequenceError(f"{mask_path}: mask is {mask.shape[1]}x{mask.shape[0]}, "
                            f"the camera {width}x{height}")
    return mask
