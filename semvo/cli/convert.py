"""`semvo convert` (with its aliases `from-kitti` and `from-video`): recordings of other formats
(ROS bags, EuRoC / TUM-VI folders, KITTI odometry folders, videos) as semvo sequences
(sequences/README.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from semvo.cli.common import Commands

ALIASES = ("from-kitti", "from-video")
"""Earlier names of `convert`, kept for scripts: the same options, the same behaviour."""


def add_commands(commands: Commands) -> None:
    """Add `convert` and its aliases."""
    _add_parser(commands, "convert", "convert a recording (ROS 1 / ROS 2 bag, EuRoC / TUM-VI or KITTI "
                "folder, video) into a semvo sequence")
    for alias in ALIASES:
        _add_parser(commands, alias, "the same as `semvo convert`")


def _add_parser(commands: Commands, name: str, help_text: str) -> None:
    parser = commands.add(
        name,
        help_text,
        f"semvo {name} run.bag runs/robot_run --topic /camera/image_raw --calib calib.yaml "
        "--gt-topic /vicon/pose\n"
        f"  semvo {name} MH_01_easy runs/mh01          (EuRoC: calibration and ground truth from mav0/)\n"
        f"  semvo {name} robot_run.mp4 runs/robot_run --calib calib_results.txt --every 3\n"
        "  semvo run runs/robot_run",
        convert,
    )
    parser.add_argument("source", type=Path,
                        help="a ROS 1 .bag, a ROS 2 bag folder (sqlite3 or mcap), an EuRoC / TUM-VI run "
                        "folder (with mav0/), a KITTI odometry folder (calib.txt, image_0/, poses.txt), "
                        "or a video file (mp4, avi, mkv, mov, ...: what OpenCV decodes)")
    parser.add_argument("out_dir", type=Path, help="sequence folder to write (must not exist or be empty)")
    parser.add_argument("--calib", type=Path,
                        help="the camera's calibration (calib.yaml, OCamCalib calib_results.txt, ...; see "
                        "`semvo calib`), at the recording's image size; required for bags and videos, "
                        "replaces the one of an EuRoC / TUM-VI folder")
    parser.add_argument("--topic", metavar="TOPIC",
                        help="bag: the image topic (sensor_msgs/Image or CompressedImage; default: the "
                        "only one; `semvo info BAG` lists them)")
    parser.add_argument("--gt-topic", metavar="TOPIC",
                        help="bag: ground truth T_world_cam (geometry_msgs/PoseStamped, nav_msgs/Odometry, "
                        "or /tf with --gt-frames), interpolated to the frame times")
    parser.add_argument("--gt-frames", nargs=2, metavar=("PARENT", "CHILD"),
                        help="bag: the transform of a /tf ground-truth topic, from PARENT (world) to CHILD "
                        "(the camera)")
    parser.add_argument("--gt-max-gap", type=float, default=0.1, metavar="SECONDS",
                        help="bag, EuRoC: interpolate the ground truth only between samples at most this far "
                        "apart (default 0.1 s); other frames get no ground-truth pose, none is extrapolated")
    parser.add_argument("--every", type=int, default=1, metavar="K",
                        help="keep every K-th frame (default 1: all; e.g. 3 turns 30 Hz into 10 Hz)")
    parser.add_argument("--max-frames", type=int, metavar="N", help="stop after writing N frames")
    parser.add_argument("--copy", action="store_true",
                        help="KITTI, EuRoC: copy the images instead of symlinking them")
    parser.add_argument("--start", type=float, metavar="SECONDS",
                        help="video: skip the video before this time (default 0)")
    parser.add_argument("--rate", type=float, metavar="HZ",
                        help="video: frame rate to time the frames by (frame k at k / HZ), for videos whose "
                        "own timestamps are missing or wrong (default: the video's timestamps)")
    parser.add_argument("--mask", type=Path, metavar="PNG",
                        help="video: static mask of usable pixels (255 = usable, e.g. hiding the robot), "
                        "written as mask.png")
    parser.add_argument("--png", action="store_true",
                        help="video: write PNG images (default JPEG quality 95)")


_OPTIONS_FOR = {
    "calib": ("BAG", "EUROC", "VIDEO"), "topic": ("BAG",), "gt_topic": ("BAG",), "gt_frames": ("BAG",),
    "copy": ("EUROC", "KITTI"),
    "start": ("VIDEO",), "rate": ("VIDEO",), "mask": ("VIDEO",), "png": ("VIDEO",),
}
"""The options that apply to some sources only, and to which (SourceKind names)."""


def _check_options_apply(args: argparse.Namespace, kind) -> None:
    """SequenceError for an option given that does nothing for this kind of source."""
    from semvo.errors import SequenceError
    from semvo.io.convert import SourceKind

    for name, kinds in _OPTIONS_FOR.items():
        if getattr(args, name) not in (None, False) and kind.name not in kinds:
            option = "--" + name.replace("_", "-")
            sources = " or ".join(SourceKind[k].value for k in kinds)
            raise SequenceError(f"{args.source}: {option} applies to a {sources}, not to a {kind.value}")


def convert(args: argparse.Namespace, quiet: bool = False) -> int:
    import math

    from tqdm import tqdm

    from semvo.errors import SequenceError
    from semvo.io import Sequence
    from semvo.io.convert import SourceKind, bag_to_sequence, source_kind

    kind = source_kind(args.source)
    _check_options_apply(args, kind)
    if kind in (SourceKind.BAG, SourceKind.VIDEO) and args.calib is None:
        raise SequenceError(f"{args.source}: a {kind.value} carries no calibration: give the camera's with "
                            "--calib CALIB")
    if not (math.isfinite(args.gt_max_gap) and args.gt_max_gap >= 0):
        raise SequenceError(f"--gt-max-gap must be a time >= 0 in seconds, got {args.gt_max_gap}")

    def progress(iterable, total):
        return tqdm(iterable, total=total, desc=f"convert {args.source.name}", unit="frame", disable=quiet)

    if kind is SourceKind.BAG:
        bag_to_sequence(args.source, args.out_dir, args.calib, topic=args.topic, gt_topic=args.gt_topic,
                        gt_frames=tuple(args.gt_frames) if args.gt_frames else None, every=args.every,
                        max_frames=args.max_frames, max_gap_s=args.gt_max_gap, progress=progress)
    elif kind is SourceKind.EUROC:
        from semvo.io.euroc import euroc_to_sequence

        euroc_to_sequence(args.source, args.out_dir, args.calib, every=args.every, max_frames=args.max_frames,
                          max_gap_s=args.gt_max_gap, link=not args.copy, progress=progress)
    elif kind is SourceKind.KITTI:
        from semvo.io.kitti import kitti_to_sequence

        kitti_to_sequence(args.source, args.out_dir, link=not args.copy, every=args.every,
                          max_frames=args.max_frames)
    else:
        from semvo.io.video import video_to_sequence

        video_to_sequence(args.source, args.out_dir, args.calib, every=args.every, start_s=args.start or 0.0,
                          max_frames=args.max_frames, rate_hz=args.rate, mask_path=args.mask,
                          image_format="png" if args.png else "jpg", progress=progress)
    sequence = Sequence(args.out_dir)
    truth = "with ground truth" if sequence.groundtruth is not None else "no ground truth"
    print(f"wrote {args.out_dir} ({len(sequence)} frames, {sequence.duration():.2f} s, {truth})")
    return 0
