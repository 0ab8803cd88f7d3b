"""Write a new sequence folder frame by frame, from any recorded source (bags, dataset layouts).

Each times.txt line is written, flushed, after its image; when the writer closes (normally or
interrupted) images without their line are removed and groundtruth.txt is written for the frames
there are, so an interrupted conversion leaves a valid, shorter sequence.
"""

from __future__ import annotations

import logging
import os
import shutil
from pathlib import Path

import cv2
import numpy as np
import yaml

from eval.trajectory_io import write_tum
from semvo.camera import Camera, save_calibration
from semvo.errors import SequenceError
from semvo.io.images import discard_frames_from, frame_write_params
from semvo.io.output import make_folder
from semvo.io.stamps import DEFAULT_MAX_GAP_S, interpolate_poses
from semvo.io.trajectory import Trajectory

log = logging.getLogger(__name__)


def check_new_folder(out_dir: Path) -> None:
    """SequenceError unless `out_dir` is absent or an empty folder."""
    if out_dir.exists() and (not out_dir.is_dir() or any(out_dir.iterdir())):
        raise SequenceError(f"{out_dir}: output folder exists and is not empty (choose a new one)")


def check_selection(every: int, max_frames: int | None) -> None:
    """SequenceError unless `every` (keep every k-th frame) >= 1 and `max_frames` is None or >= 1."""
    if every < 1:
        raise SequenceError(f"--every must be at least 1, got {every}")
    if max_frames is not None and max_frames < 1:
        raise SequenceError(f"--max-frames must be at least 1, got {max_frames}")


class SequenceWriter:
    """A context manager writing `out_dir` (absent or empty) as a semvo sequence of `camera`'s frames.

    `groundtruth`: T_world_cam samples on the frames' clock (s), interpolated to each frame's time
    within `max_gap_s` (see semvo.io.stamps); frames outside have no line in groundtruth.txt.
    `source` names the recording in messages and meta.yaml.
    """

    def __init__(self, out_dir: str | Path, camera: Camera, source: str,
                 groundtruth: Trajectory | None = None, max_gap_s: float = DEFAULT_MAX_GAP_S):
        self.out_dir, self.camera, self.source = Path(out_dir), camera, source
        self.groundtruth, self.max_gap_s = groundtruth, max_gap_s
        self.times_s: list[float] = []
        self._times_file = None

    def __enter__(self) -> SequenceWriter:
        check_new_folder(self.out_dir)
        self._created = not self.out_dir.exists()
        make_folder(self.out_dir / "images")
        save_calibration(self.camera, self.out_dir / "calib.yaml")
        self._times_file = open(self.out_dir / "times.txt", "w")
        return self

    def check_size(self, shape: tuple[int, ...], what: str) -> None:
        """SequenceError naming `what` unless an image of `shape` [H, W(, C)] has the camera's size."""
        if shape[:2] != (self.camera.height, self.camera.width):
            raise SequenceError(f"{what}: image is {shape[1]}x{shape[0]}, the calibration is for "
                                f"{self.camera.width}x{self.camera.height} "
                                "(calibrate at the recording's size)")

    def _next_path(self, suffix: str) -> Path:
        return self.out_dir / "images" / f"{len(self.times_s):06d}{suffix}"

    def _record(self, t_s: float) -> None:
        self._times_file.write(f"{t_s!r}\n")
        self._times_file.flush()
        self.times_s.append(t_s)

    def write_image(self, t_s: float, image: np.ndarray, what: str) -> None:
        """Frame at `t_s` (s) from uint8 `image` [H, W] grey or [H, W, 3] RGB, written as PNG;
        `what` names the frame in the source for errors."""
        self.check_size(image.shape, what)
        path = self._next_path(".png")
        data = cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if image.ndim == 3 else image
        if not cv2.imwrite(str(path), data, frame_write_params(path)):
            raise SequenceError(f"{path}: cannot write the image")
        self._record(t_s)

    def write_encoded(self, t_s: float, data: bytes, suffix: str, shape: tuple[int, ...], what: str) -> None:
        """Frame at `t_s` (s) from an encoded PNG or JPEG file's bytes (`suffix` '.png' or '.jpg'),
        written as they are (no second lossy compression); `shape` is the decoded image's."""
        self.check_size(shape, what)
        self._next_path(suffix).write_bytes(data)
        self._record(t_s)

    def link_image(self, t_s: float, source_path: Path, link: bool = True) -> None:
        """Frame at `t_s` (s) from an image file, symlinked (`link`) or copied (its size is the
        caller's to check, see `check_size`)."""
        target = self._next_path(source_path.suffix.lower())
        if link:
            os.symlink(source_path.resolve(), target)
        else:
            shutil.copy2(source_path, target)
        self._record(t_s)

    def __exit__(self, exc_type, exc, traceback) -> None:
        if self._times_file is not None:
            self._times_file.close()
        count = len(self.times_s)
        discard_frames_from(self.out_dir, count)
        if count == 0:  # nothing worth keeping: the folder is left as it was found
            if self._created:
                shutil.rmtree(self.out_dir)
            else:
                shutil.rmtree(self.out_dir / "images")
                (self.out_dir / "calib.yaml").unlink()
                (self.out_dir / "times.txt").unlink()
            if exc_type is None:
                raise SequenceError(f"{self.source}: no frame to write")
            return
        self._write_groundtruth()
        steps = np.diff(self.times_s)
        rate_hz = float(1.0 / np.median(steps)) if len(steps) else 10.0
        meta = {"name": self.out_dir.resolve().name, "rate_hz": rate_hz,
                "description": f"converted from {self.source} by semvo convert"}
        (self.out_dir / "meta.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))

    def _write_groundtruth(self) -> None:
        if self.groundtruth is None:
            return
        times_s = np.asarray(self.times_s)
        has_pose, poses = interpolate_poses(self.groundtruth, times_s, self.max_gap_s)
        if not has_pose.any():
            gt = self.groundtruth.timestamps
            span = f"{gt[0]!r}..{gt[-1]!r} s" if len(gt) else "no samples"
            log.warning(f"{self.source}: the ground truth ({span}) never covers a frame time "
                        f"({times_s[0]!r}..{times_s[-1]!r} s, gaps up to {self.max_gap_s:g} s): "
                        "no groundtruth.txt written")
            return
        if not has_pose.all():
            log.info(f"{self.source}: {int((~has_pose).sum())} of {len(times_s)} frames lie outside the "
                     f"ground truth (or in a gap over {self.max_gap_s:g} s): they have no ground-truth pose")
        write_tum(self.out_dir / "groundtruth.txt", times_s[has_pose], poses[has_pose])
