"""Recordings read as they come, frame by frame, for `semvo run`: ROS bags, EuRoC / TUM-VI folders,
videos (`open_source` picks the reader; sequence folders are semvo.io.Sequence).

A recording carries no semvo calibration (a bag, a video) or one in its own format (EuRoC's
sensor.yaml): the camera is `--calib`'s, else the folder's own. Ground truth is kept as the
recording gives it (T_world_cam samples on the frames' clock) and interpolated to the times of
the frames that were read, within `max_gap_s`, when the run is evaluated (`groundtruth_file`).
"""

from __future__ import annotations

import logging
from abc import abstractmethod
from collections.abc import Iterator
from itertools import islice
from pathlib import Path

import numpy as np

from eval.trajectory_io import write_tum
from semvo.camera import Camera, OCamCamera, load_calibration
from semvo.classes import ClassTable
from semvo.errors import SequenceError
from semvo.io.annulus import ANNULUS_FRAMES, estimate_missing_annulus
from semvo.io.sequence import VIDEO_SUFFIXES, Frame, Sequence
from semvo.io.source import FrameSource
from semvo.io.stamps import DEFAULT_MAX_GAP_S, interpolate_poses
from semvo.io.trajectory import Trajectory

log = logging.getLogger(__name__)

GROUNDTRUTH_NAME = "groundtruth.txt"
"""The ground truth at the frame times that a run of a recording writes into its folder."""


class RecordedSource(FrameSource):
    """A recording read frame by frame: subclasses give `_images()`, the (time s, image, what)
    of each frame in order (`what` names it in errors), decoded lazily.

    The frames must have the camera's size; an OCamCalib camera without an annulus gets the one
    lit in the first frames, as a sequence's does."""

    kind = "recording"

    def __init__(self, path: Path, camera: Camera, groundtruth: Trajectory | None,
                 max_gap_s: float = DEFAULT_MAX_GAP_S, calibration_path: Path | None = None):
        self.path, self.camera, self.groundtruth = Path(path), camera, groundtruth
        self.max_gap_s = max_gap_s
        self.calibration_path = calibration_path
        self.name = self.path.stem if self.path.is_file() else self.path.resolve().name
        self.classes = ClassTable.load()
        self.notes: list[str] = []
        self.times_read: list[float] = []
        """Times (s) of the frames `frames` has given, for the ground truth at those times."""
        first = list(islice(self._images(), ANNULUS_FRAMES))
        if not first:
            raise SequenceError(f"{self.path}: no frame to read")
        _, image, what = first[0]
        self._check_size(image, what)
        if isinstance(camera, OCamCamera) and camera.annulus is None:
            note = estimate_missing_annulus(camera, [image for _, image, _ in first])
            self.notes.append(note)
            log.info(f"{self.path}: {note}")

    @abstractmethod
    def _images(self) -> Iterator[tuple[float, np.ndarray, str]]:
        """(time s, uint8 image [H, W] or [H, W, 3] RGB, what) of each frame, in order."""

    def _check_size(self, image: np.ndarray, what: str) -> None:
        if image.shape[:2] != (self.camera.height, self.camera.width):
            calibration = f" {self.calibration_path}" if self.calibration_path else ""
            raise SequenceError(f"{what}: image is {image.shape[1]}x{image.shape[0]}, the calibration"
                                f"{calibration} is for {self.camera.width}x{self.camera.height} "
                                "(calibrate at the recording's size)")

    def frames(self, start: int = 0, stop: int | None = None, depth: bool = False) -> Iterator[Frame]:
        self.times_read = []
        for index, (t_s, image, what) in enumerate(self._images()):
            if stop is not None and index >= stop:
                return
            if index < start:
                continue
            self._check_size(image, what)
            self.times_read.append(t_s)
            yield Frame(index=index, t=t_s, image=image)

    def origin(self) -> dict:
        details = {"kind": self.kind, "path": str(self.path.resolve()), **self._origin_details()}
        if self.calibration_path is not None:
            details["calibration"] = str(Path(self.calibration_path).resolve())
        return details

    def _origin_details(self) -> dict:
        """What `origin` says besides the kind, the path and the calibration (a bag's topics)."""
        return {}

    def groundtruth_file(self, run_dir: Path) -> Path | None:
        if self.groundtruth is None:
            return None
        times_s = np.asarray(self.times_read)
        has_pose, poses = interpolate_poses(self.groundtruth, times_s, self.max_gap_s)
        if not has_pose.any():
            samples = self.groundtruth.timestamps
            frames = f"{float(times_s[0])!r}..{float(times_s[-1])!r} s" if len(times_s) else "no frames"
            span = f"{float(samples[0])!r}..{float(samples[-1])!r} s"
            raise SequenceError(f"{self.path}: the ground truth ({span}) covers no frame time "
                                f"({frames}, gaps up to {self.max_gap_s:g} s): is it on "
                                "another clock?")
        path = Path(run_dir) / GROUNDTRUTH_NAME
        write_tum(path, times_s[has_pose], poses[has_pose])
        return path


class BagSource(RecordedSource):
    """The images of one topic of a ROS 1 / ROS 2 bag (semvo.io.rosbag), timed by their header
    stamps; ground truth from `gt_topic` (with `gt_frames` for /tf)."""

    kind = "ROS bag"

    def __init__(self, path: Path, calibration_path: Path, topic: str | None = None,
                 gt_topic: str | None = None, gt_frames: tuple[str, str] | None = None,
                 max_gap_s: float = DEFAULT_MAX_GAP_S):
        from semvo.io.rosbag import Bag

        camera = load_calibration(calibration_path)
        with Bag(path) as bag:
            self.topic = bag.image_topic(topic)
            self._count = bag.message_count(self.topic)
            groundtruth = bag.poses(gt_topic, gt_frames) if gt_topic is not None else None
            path = bag.path
        self.gt_topic, self.gt_frames = gt_topic, gt_frames
        super().__init__(path, camera, groundtruth, max_gap_s, calibration_path)

    def __len__(self) -> int:
        return self._count

    def _images(self) -> Iterator[tuple[float, np.ndarray, str]]:
        from semvo.io.rosbag import Bag, decode_image
        from semvo.io.stamps import ns_to_s

        with Bag(self.path) as bag:
            for index, stamp_ns, message in bag.images(self.topic):
                what = f"{self.path} {self.topic} message {index}"
                yield ns_to_s(stamp_ns), decode_image(message, what)[0], what

    def _origin_details(self) -> dict:
        details = {"topic": self.topic}
        if self.gt_topic is not None:
            details["gt_topic"] = self.gt_topic
            if self.gt_frames is not None:
                details["gt_frames"] = list(self.gt_frames)
        return details


class EurocSource(RecordedSource):
    """An EuRoC / TUM-VI run's camera (`camera_name`, default cam0): its data.csv and images, its
    sensor.yaml's camera unless `calibration_path` is given, the body's ground truth moved to the
    camera by sensor.yaml's T_BS (semvo.io.euroc)."""

    kind = "EuRoC / TUM-VI folder"

    def __init__(self, path: Path, calibration_path: Path | None = None, camera_name: str = "cam0",
                 max_gap_s: float = DEFAULT_MAX_GAP_S):
        from semvo.io.euroc import (
            GROUNDTRUTH_FILES,
            T_body_cam_of,
            camera_of,
            euroc_root,
            read_groundtruth,
            read_sensor_yaml,
        )

        root = euroc_root(path)
        if root is None:
            raise SequenceError(f"{path}: not an EuRoC / TUM-VI folder (no mav0/)")
        self.cam_dir = root / camera_name
        self.list_path = self.cam_dir / "data.csv"
        if not self.list_path.is_file():
            raise SequenceError(f"{self.list_path}: the camera's frame list data.csv not found")
        sensor_path = self.cam_dir / "sensor.yaml"
        gt_path = next((root / name for name in GROUNDTRUTH_FILES if (root / name).is_file()), None)
        sensor = read_sensor_yaml(sensor_path) if (calibration_path is None or gt_path is not None) else {}
        camera = (load_calibration(calibration_path) if calibration_path is not None
                  else camera_of(sensor, sensor_path))
        groundtruth = read_groundtruth(gt_path, T_body_cam_of(sensor, sensor_path)) if gt_path else None
        self._count = sum(1 for _ in self._rows())
        super().__init__(root.parent, camera, groundtruth, max_gap_s,
                         calibration_path if calibration_path is not None else sensor_path)

    def _rows(self) -> Iterator[tuple[int, list[str]]]:
        with open(self.list_path) as lines:
            for number, line in enumerate(lines, start=1):
                if line.strip() and not line.lstrip().startswith("#"):
                    yield number, [field.strip() for field in line.split(",")]

    def __len__(self) -> int:
        return self._count

    def _images(self) -> Iterator[tuple[float, np.ndarray, str]]:
        from semvo.io.images import read_image
        from semvo.io.stamps import StampFilter, ns_to_s

        stamps = StampFilter(str(self.list_path))
        for index, (number, fields) in enumerate(self._rows()):
            try:
                stamp_ns, name = int(fields[0]), fields[1]
            except (ValueError, IndexError):
                raise SequenceError(f"{self.list_path}:{number}: expected timestamp [ns],filename") from None
            if stamps.accept(index, stamp_ns):
                image_path = self.cam_dir / "data" / name
                yield ns_to_s(stamp_ns), read_image(image_path), str(image_path)


class VideoSource(RecordedSource):
    """A video's frames (OpenCV), timed by the video's own timestamps or, with `rate_hz`, frame k
    at k / rate_hz (semvo.io.video)."""

    kind = "video"

    def __init__(self, path: Path, calibration_path: Path, rate_hz: float | None = None):
        import cv2

        if not Path(path).is_file():
            raise SequenceError(f"{path}: video not found")
        self.rate_hz = rate_hz
        capture = cv2.VideoCapture(str(path))
        if not capture.isOpened():
            raise SequenceError(f"{path}: cannot be opened as a video (not a video file, or a codec that "
                                "OpenCV's FFmpeg cannot decode)")
        self._count = max(0, int(capture.get(cv2.CAP_PROP_FRAME_COUNT)))
        capture.release()
        super().__init__(Path(path), load_calibration(calibration_path), None,
                         calibration_path=calibration_path)

    def __len__(self) -> int:
        return self._count

    def _images(self) -> Iterator[tuple[float, np.ndarray, str]]:
        import cv2

        from semvo.io.video import FrameClock, decoded_frames

        capture = cv2.VideoCapture(str(self.path))
        try:
            clock = FrameClock(self.path, self.rate_hz, capture.get(cv2.CAP_PROP_FPS))
            for index, image_bgr in decoded_frames(capture):
                t_s = clock.time(index, capture.get(cv2.CAP_PROP_POS_MSEC))
                yield t_s, cv2.cvtColor(image_bgr, cv2.COLOR_BGR2RGB), f"{self.path} frame {index}"
        finally:
            capture.release()


def open_source(path: str | Path, calib: Path | None = None, topic: str | None = None,
                gt_topic: str | None = None, gt_frames: tuple[str, str] | None = None,
                gt_max_gap_s: float = DEFAULT_MAX_GAP_S, rate_hz: float | None = None) -> FrameSource:
    """The frame source of `path`: a ROS bag (.bag, .db3, .mcap, a folder with metadata.yaml), an
    EuRoC / TUM-VI folder (mav0/), a video file, else a sequence folder. Options that the kind of
    source does not take are refused (SequenceError naming the option)."""
    from semvo.io.euroc import euroc_root
    from semvo.io.rosbag import is_bag

    path = Path(path)
    given = {"calib": calib, "topic": topic, "gt_topic": gt_topic, "gt_frames": gt_frames, "rate": rate_hz}
    if is_bag(path):
        kind, takes = "ROS bag", ("calib", "topic", "gt_topic", "gt_frames")
    elif path.is_dir() and euroc_root(path) is not None:
        kind, takes = "EuRoC / TUM-VI folder", ("calib",)
    elif path.suffix.lower() in VIDEO_SUFFIXES:
        kind, takes = "video", ("calib", "rate")
    else:
        kind, takes = "sequence folder", ()
    for name, value in given.items():
        if value is not None and name not in takes:
            option = "--" + name.replace("_", "-")
            raise SequenceError(f"{path}: {option} applies to {_takers(name)}, not to a {kind}")
    if kind in ("ROS bag", "video") and calib is None:
        raise SequenceError(f"{path}: a {kind} carries no calibration: give the camera's with --calib CALIB")
    if kind == "ROS bag":
        return BagSource(path, calib, topic, gt_topic, gt_frames, gt_max_gap_s)
    if kind == "EuRoC / TUM-VI folder":
        return EurocSource(path, calib, max_gap_s=gt_max_gap_s)
    if kind == "video":
        return VideoSource(path, calib, rate_hz)
    return Sequence(path)


def _takers(option: str) -> str:
    takers = {"calib": "ROS bags, EuRoC / TUM-VI folders and videos", "topic": "ROS bags",
              "gt_topic": "ROS bags", "gt_frames": "ROS bags", "rate": "videos"}
    return takers[option]
