"""What the odometry reads frames from: a sequence folder or a recording as it comes (a ROS bag,
an EuRoC / TUM-VI folder, a video), behind one interface.

    source = open_source(path, ...)      # semvo.io.recorded
    for frame in source.frames(stop=100):
        ...

Every source streams: `frames` yields one decoded frame at a time, and no source holds more than
its ground truth (4x4 poses) and the times of the frames it has given.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator
from pathlib import Path

from semvo.camera import Camera
from semvo.classes import ClassTable
from semvo.io.trajectory import Trajectory


class FrameSource(ABC):
    """Frames of one recorded or simulated run, in time order.

    Attributes: `path` (the folder or file), `name`, `camera`, `classes`, `groundtruth`
    (T_world_cam samples on the frames' clock, s, or None), `notes` (what was inferred, e.g. an
    estimated annulus), `has_semantics` and `has_depth` (label maps and depth for each frame).
    """

    path: Path
    name: str
    camera: Camera
    classes: ClassTable
    groundtruth: Trajectory | None
    notes: list[str]
    has_semantics: bool = False
    has_depth: bool = False

    @abstractmethod
    def __len__(self) -> int:
        """The number of frames (for a stream, of messages: frames with bad stamps are skipped)."""

    @abstractmethod
    def frames(self, start: int = 0, stop: int | None = None, depth: bool = False) -> Iterator:
        """Frames `start`..`stop - 1` (semvo.io.Frame, no label map), decoded one at a time;
        `depth`: with their depth maps, where the source has them."""

    @abstractmethod
    def origin(self) -> dict:
        """What the frames come from, for a run's summary.json: {'kind', 'path', ...} (a bag's
        topics, say)."""

    def describe_origin(self) -> str:
        """`origin` as one line: the path, then the other entries as `key value`."""
        details = self.origin()
        extra = "".join(f", {key} {value}" for key, value in details.items()
                        if key not in ("kind", "path") and value is not None)
        return f"{details['path']} ({details['kind']}{extra})"

    @abstractmethod
    def groundtruth_file(self, run_dir: Path) -> Path | None:
        """A TUM file of the ground truth at the times of the frames given so far (to evaluate a
        run against), written into `run_dir` where the source has no such file; None without
        ground truth. Raises SemvoError when the ground truth covers none of those times."""
