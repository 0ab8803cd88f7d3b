"""The sequence folder format (sequences/README.md) and its validating, lazy reader.

    sequence/
      calib.yaml | calib_results.txt
      images/          frames whose names sort in time order
      times.txt        optional: one timestamp (s) per frame, else index / rate_hz
      groundtruth.txt  optional: TUM T_world_cam, same clock
      semantics/       optional: uint8 label PNGs, same stems and size as images
      depth/           optional: uint16 PNGs, range along the ray in mm
      mask.png         optional: static mask of usable pixels (255 = usable)
      meta.yaml        optional: name, rate_hz, description, classes
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eval.errors import EvalError
from semvo.camera import Camera, OCamCamera, load_calibration
from semvo.classes import ClassTable
from semvo.errors import SequenceError
from semvo.io.annulus import ANNULUS_FRAMES, estimate_missing_annulus
from semvo.io.images import IMAGE_SUFFIXES, read_depth, read_image, read_labels
from semvo.io.source import FrameSource
from semvo.io.trajectory import Trajectory, read_trajectory
from semvo.yaml_io import read_yaml

log = logging.getLogger(__name__)

CALIBRATION_NAMES = ("calib.yaml", "calib_results.txt")
DEFAULT_RATE_HZ = 10.0
META_KEYS = {"name", "rate_hz", "description", "classes"}
# A timestamp in seconds: a plain decimal number (Python's float() would also take "0_1", "nan", "inf").
_SECONDS = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
# Median frame step above which times.txt looks like nanoseconds (or microseconds), not seconds.
IMPLAUSIBLE_STEP_S = 1e5


@dataclass
class Frame:
    """One frame: `index` (counting from 0), time `t` (s), `image` uint8 [H, W(, 3)] (grey or
    BGR, the calibration's size), optional `semantics` uint8 [H, W] (class ids, 255 unknown),
    `depth_m` float32 [H, W] (range along the ray in metres, NaN = none) and `path` (the file
    it was read from; None for a frame from a live camera)."""

    index: int
    t: float
    image: np.ndarray
    path: Path | None = None
    semantics: np.ndarray | None = None
    depth_m: np.ndarray | None = None
    prepared: object | None = None
    """Work on `image` done ahead of the odometry (`Odometry.prepare`, e.g. in the decoding
    thread); None: the odometry does it itself."""


VIDEO_SUFFIXES = (".mp4", ".avi", ".mkv", ".mov", ".webm", ".m4v", ".mpg", ".mpeg", ".h264", ".h265")
"""Video files that `semvo convert` converts, named in the error for a video given as a sequence."""


class Sequence(FrameSource):
    """A sequence folder (a recorded or simulated run); validated when opened, frames read lazily.

    Attributes: `camera`, `timestamps` [N] s, `groundtruth` (Trajectory or None), `classes`,
    `name`, `rate_hz`, `notes` (what was inferred, e.g. an estimated annulus).
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        recorded = self._recording_kind()
        if recorded is not None:
            options = " --topic TOPIC" if recorded == "bag" else ""
            raise SequenceError(f"{self.path}: a {recorded}, not a sequence folder: convert it with "
                                f"`semvo convert {self.path} OUT_DIR{options} --calib CALIB`")
        if self.path.is_file():
            raise SequenceError(f"{self.path}: a file, not a sequence folder (see sequences/README.md)")
        if not self.path.is_dir():
            raise SequenceError(f"{self.path}: sequence folder not found")
        self.notes: list[str] = []
        self.meta = self._read_meta()
        self.name = str(self.meta.get("name", self.path.resolve().name))
        self.rate_hz = self._rate()
        self.classes = (ClassTable.from_entries(self.meta["classes"], str(self.path / "meta.yaml"))
                        if "classes" in self.meta else ClassTable.load())
        self._check_class_names()
        self.camera = self._read_camera()
        self.image_paths = self._list_images()
        first = read_image(self.image_paths[0])
        if first.shape[:2] != (self.camera.height, self.camera.width):
            raise SequenceError(
                f"{self.image_paths[0]}: image is {first.shape[1]}x{first.shape[0]}, the calibration "
                f"{self.calibration_path.name} says {self.camera.width}x{self.camera.height}")
        self.timestamps = self._read_times()
        self.groundtruth = self._read_groundtruth()
        self.semantics_dir = self._optional_dir("semantics")
        self.depth_dir = self._optional_dir("depth")
        self._read_mask()
        if isinstance(self.camera, OCamCamera) and self.camera.annulus is None:
            self._estimate_annulus()

    # --- opening ----------------------------------------------------------------------------
    def _recording_kind(self) -> str | None:
        """'video' or 'bag' for a recording that `semvo convert` turns into a sequence."""
        if self.path.is_file() and self.path.suffix.lower() in VIDEO_SUFFIXES:
            return "video"
        if (self.path.is_file() and self.path.suffix.lower() in (".bag", ".db3", ".mcap")) or (
                self.path.is_dir() and (self.path / "metadata.yaml").is_file()):
            return "bag"
        return None

    def _read_meta(self) -> dict:
        path = self.path / "meta.yaml"
        if not path.is_file():
            return {}
        try:
            meta = read_yaml(path)
        except ValueError as exc:
            raise SequenceError(f"{path}: cannot read meta.yaml ({exc})") from exc
        if meta is None:
            return {}
        if not isinstance(meta, dict):
            raise SequenceError(f"{path}: meta.yaml must be a mapping")
        for key in ("name", "description"):
            if key in meta and not isinstance(meta[key], str):
                value = meta[key]
                raise SequenceError(f"{path}: '{key}' must be text, got {type(value).__name__} {value!r}")
        unknown = set(meta) - META_KEYS
        if unknown:
            raise SequenceError(f"{path}: unknown key(s) {', '.join(sorted(map(str, unknown)))} "
                                f"(known: {', '.join(sorted(META_KEYS))})")
        return meta

    def _rate(self) -> float:
        rate = self.meta.get("rate_hz", DEFAULT_RATE_HZ)
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not rate > 0:
            raise SequenceError(f"{self.path / 'meta.yaml'}: rate_hz must be a positive number, got {rate!r}")
        return float(rate)

    def _check_class_names(self) -> None:
        known = {c.name for c in ClassTable.load()}
        unknown = [c.name for c in self.classes if c.name not in known]
        if unknown:
            raise SequenceError(f"{self.path / 'meta.yaml'}: class name(s) {', '.join(unknown)} are "
                                f"not in the project's class table (sequences/classes.yaml)")

    def _read_camera(self) -> Camera:
        for name in CALIBRATION_NAMES:
            if (self.path / name).is_file():
                self.calibration_path = self.path / name
                return load_calibration(self.calibration_path)
        raise SequenceError(f"{self.path}: no calibration (expected {' or '.join(CALIBRATION_NAMES)})")

    def _list_images(self) -> list[Path]:
        folder = self.path / "images"
        if not folder.is_dir():
            raise SequenceError(f"{folder}: images folder not found")
        # In numeric order: 2.jpg before 10.jpg (zero-padded names sort as they always did).
        paths = sorted((p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES),
                       key=lambda p: natural_key(p.name))
        if not paths:
            raise SequenceError(f"{folder}: no images (expected .png or .jpg files)")
        for path in paths:
            if path.is_symlink() and not path.exists():
                raise SequenceError(f"{path}: a symbolic link to nothing (broken, or a loop)")
        return paths

    def _read_times(self) -> np.ndarray:
        path = self.path / "times.txt"
        if not path.is_file():
            return np.arange(len(self.image_paths), dtype=np.float64) / self.rate_hz
        times, numbers = [], []
        try:
            text = path.read_text(encoding="utf-8-sig")
        except UnicodeDecodeError:
            raise SequenceError(f"{path}: not a text file (it is not UTF-8)") from None
        for number, line in enumerate(text.splitlines(), start=1):
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            text = line.split()[0]
            if not _SECONDS.fullmatch(text):
                raise SequenceError(f"{path}:{number}: not a timestamp in seconds: '{line.strip()}'")
            times.append(float(text))
            numbers.append(number)
        if len(times) != len(self.image_paths):
            raise SequenceError(f"{path}: {len(times)} timestamps for {len(self.image_paths)} images")
        times = np.array(times)
        for i in np.flatnonzero(~np.isfinite(times)):
            raise SequenceError(f"{path}:{numbers[i]}: timestamp {float(times[i])!r} is too large")
        for i in np.flatnonzero(np.diff(times) <= 0):
            raise SequenceError(f"{path}:{numbers[i + 1]}: timestamps must increase strictly "
                                f"({float(times[i])!r} then {float(times[i + 1])!r})")
        if len(times) > 1 and np.median(np.diff(times)) > IMPLAUSIBLE_STEP_S:
            log.warning(f"{path}: the median step between frames is {np.median(np.diff(times)):.3g} s: "
                        "these look like nanoseconds or microseconds; times.txt must be in seconds")
        return times

    def _read_groundtruth(self) -> Trajectory | None:
        path = self.path / "groundtruth.txt"
        if not path.is_file():
            return None
        try:
            return read_trajectory(path)
        except EvalError as exc:
            raise SequenceError(str(exc)) from exc

    def _optional_dir(self, name: str) -> Path | None:
        folder = self.path / name
        if not folder.is_dir():
            return None
        missing = [p.stem for p in self.image_paths if not (folder / (p.stem + ".png")).is_file()]
        if missing:
            raise SequenceError(f"{folder}: {len(missing)} of {len(self.image_paths)} frames have no "
                                f"{name} file (first missing: {missing[0]}.png)")
        return folder

    def _read_mask(self) -> None:
        path = self.path / "mask.png"
        if not path.is_file():
            return
        mask = read_image(path)
        if mask.shape[:2] != (self.camera.height, self.camera.width):
            raise SequenceError(f"{path}: mask is {mask.shape[1]}x{mask.shape[0]}, the calibration "
                                f"says {self.camera.width}x{self.camera.height}")
        self.camera.set_static_mask(mask if mask.ndim == 2 else mask[:, :, 0])
        if not self.camera.valid_mask().any():
            raise SequenceError(f"{path}: the mask leaves no usable pixel in the camera's field of view "
                                "(nonzero = usable)")

    def _estimate_annulus(self) -> None:
        """Annulus = the radii where most pixels are bright in at least one of the first frames."""
        images = [self.read_image(index) for index in range(min(ANNULUS_FRAMES, len(self)))]
        note = estimate_missing_annulus(self.camera, images)
        self.notes.append(note)
        log.info(note)

    # --- reading ----------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.image_paths)

    @property
    def has_semantics(self) -> bool:
        return self.semantics_dir is not None

    @property
    def has_depth(self) -> bool:
        return self.depth_dir is not None

    def read_image(self, index: int) -> np.ndarray:
        path = self.image_paths[index]
        image = read_image(path)
        if image.shape[:2] != (self.camera.height, self.camera.width):
            raise SequenceError(f"{path}: image is {image.shape[1]}x{image.shape[0]}, expected "
                                f"{self.camera.width}x{self.camera.height}")
        return image

    def read_semantics(self, index: int) -> np.ndarray:
        if self.semantics_dir is None:
            raise SequenceError(f"{self.path}: the sequence has no semantics/ folder")
        return read_labels(self.semantics_dir / (self.image_paths[index].stem + ".png"),
                           (self.camera.height, self.camera.width))

    def read_depth(self, index: int) -> np.ndarray:
        if self.depth_dir is None:
            raise SequenceError(f"{self.path}: the sequence has no depth/ folder")
        return read_depth(self.depth_dir / (self.image_paths[index].stem + ".png"),
                          (self.camera.height, self.camera.width))

    def frame(self, index: int, semantics: bool = True, depth: bool = False) -> Frame:
        """Frame `index`, with its label map when present and `semantics`, depth when `depth`."""
        return Frame(
            index=index, t=float(self.timestamps[index]), image=self.read_image(index),
            path=self.image_paths[index],
            semantics=self.read_semantics(index) if semantics and self.has_semantics else None,
            depth_m=self.read_depth(index) if depth and self.has_depth else None)

    def __iter__(self) -> Iterator[Frame]:
        for index in range(len(self)):
            yield self.frame(index)

    def frames(self, start: int = 0, stop: int | None = None, depth: bool = False) -> Iterator[Frame]:
        stop = len(self) if stop is None else min(stop, len(self))
        for index in range(start, stop):
            yield self.frame(index, semantics=False, depth=depth)

    def origin(self) -> dict:
        return {"kind": "sequence", "path": str(self.path.resolve())}

    def describe_origin(self) -> str:
        return str(self.path)

    def groundtruth_file(self, run_dir: Path) -> Path | None:
        return self.path / "groundtruth.txt" if self.groundtruth is not None else None

    def duration(self) -> float:
        return float(self.timestamps[-1] - self.timestamps[0]) if len(self) > 1 else 0.0


def natural_key(name: str) -> tuple:
    """Sort key of a file name that orders its digit runs by value: 'f2.png' before 'f10.png'."""
    return tuple((0, int(part), part) if part.isdigit() else (1, 0, part)
                 for part in re.split(r"(\d+)", name) if part)
