"""Recordings of other formats as semvo sequences (`semvo convert`): which reader a source needs,
and the conversion of ROS bags (EuRoC / TUM-VI: semvo.io.euroc, KITTI: semvo.io.kitti, video:
semvo.io.video)."""

from __future__ import annotations

import enum
from collections.abc import Callable
from pathlib import Path

from semvo.camera import load_calibration
from semvo.errors import SequenceError
from semvo.io.euroc import euroc_root
from semvo.io.rosbag import Bag, decode_image, is_bag
from semvo.io.sequence_writer import SequenceWriter, check_new_folder, check_selection
from semvo.io.stamps import DEFAULT_MAX_GAP_S, ns_to_s


class SourceKind(enum.Enum):
    """The recordings `semvo convert` reads."""

    BAG = "ROS bag"
    EUROC = "EuRoC / TUM-VI folder"
    KITTI = "KITTI odometry folder"
    VIDEO = "video"


def source_kind(path: str | Path) -> SourceKind:
    """What `path` holds: a bag (.bag, .db3, .mcap, a folder with metadata.yaml), an EuRoC /
    TUM-VI folder (mav0/), a KITTI folder (calib.txt), else a file is taken for a video."""
    path = Path(path)
    if not path.exists():
        if path.suffix.lower() in (".bag", ".db3", ".mcap"):
            raise SequenceError(f"{path}: bag not found")
        if path.suffix:
            return SourceKind.VIDEO  # the video reader says it is not found
        raise SequenceError(f"{path}: not found")
    if is_bag(path):
        return SourceKind.BAG
    if path.is_dir():
        if euroc_root(path) is not None:
            return SourceKind.EUROC
        if (path / "calib.txt").is_file():
            return SourceKind.KITTI
        raise SequenceError(f"{path}: not a recording semvo converts (a ROS 2 bag has metadata.yaml, "
                            "an EuRoC / TUM-VI run mav0/, a KITTI sequence calib.txt)")
    return SourceKind.VIDEO


def bag_to_sequence(
    bag_path: str | Path,
    out_dir: str | Path,
    calibration_path: str | Path,
    topic: str | None = None,
    gt_topic: str | None = None,
    gt_frames: tuple[str, str] | None = None,
    every: int = 1,
    max_frames: int | None = None,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
    progress: Callable | None = None,
) -> int:
    """Write the images of `topic` (None: the bag's only image topic) as the new (absent or empty)
    sequence `out_dir`, timed by their header stamps; every `every`-th frame, at most `max_frames`.

    `gt_topic` (with `gt_frames` = (parent, child) for a /tf topic) gives the ground truth,
    T_world_cam on the same clock, interpolated to the frame times within `max_gap_s`. Images must
    have the calibration's size. `progress(iterable, total)` wraps the loop over the messages.
    Returns the number of frames written.
    """
    check_new_folder(Path(out_dir))
    check_selection(every, max_frames)
    camera = load_calibration(calibration_path)
    with Bag(bag_path) as bag:
        topic = bag.image_topic(topic)
        groundtruth = bag.poses(gt_topic, gt_frames) if gt_topic is not None else None
        count = bag.message_count(topic)
        total = count if max_frames is None else min(count, max_frames * every)
        frames = bag.images(topic)
        with SequenceWriter(out_dir, camera, f"{bag.path} {topic}", groundtruth, max_gap_s) as writer:
            kept = 0
            for index, stamp_ns, message in progress(frames, total) if progress else frames:
                kept += 1
                if (kept - 1) % every:
                    continue
                what = f"{bag.path} {topic} message {index}"
                image, encoded = decode_image(message, what)
                if encoded is None:
                    writer.write_image(ns_to_s(stamp_ns), image, what)
                else:
                    writer.write_encoded(ns_to_s(stamp_ns), encoded[0], encoded[1], image.shape, what)
                if max_frames is not None and len(writer.times_s) >= max_frames:
                    break
    return len(writer.times_s)
