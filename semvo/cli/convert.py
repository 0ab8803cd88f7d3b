"""`semvo from-kitti`, `semvo from-video`: recordings of other formats converted into semvo
sequences (sequences/README.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from semvo.cli.common import Commands


def add_commands(commands: Commands) -> None:
    """Add `from-kitti` and `from-video`."""
    kitti = commands.add(
        "from-kitti",
        "convert a KITTI odometry sequence folder into a semvo sequence",
        "semvo from-kitti ../shared/data/kitti_excerpt/seq1 runs/kitti-seq1",
        from_kitti,
    )
    kitti.add_argument(
        "kitti_dir", type=Path, help="folder with calib.txt, image_0/ (or image_l/), poses.txt"
    )
    kitti.add_argument("out_dir", type=Path, help="sequence folder to write (images are symlinked)")
    kitti.add_argument("--copy", action="store_true", help="copy the images instead of symlinking them")

    video = commands.add(
        "from-video",
        "convert a video file of a recorded run into a semvo sequence",
        "semvo from-video robot_run.mp4 runs/robot_run --calib calib_results.txt --every 3\n"
        "  semvo run runs/robot_run",
        from_video,
    )
    video.add_argument("video", type=Path, help="video file (mp4, avi, mkv, mov, ...: what OpenCV decodes)")
    video.add_argument("out_dir", type=Path, help="sequence folder to write (must not exist or be empty)")
    video.add_argument("--calib", type=Path, required=True,
                       help="the camera's calibration (calib.yaml, OCamCalib calib_results.txt, ...; "
                       "see `semvo calib`); its size must be the video's")
    video.add_argument("--every", type=int, default=1, metavar="K",
                       help="keep every K-th frame (default 1: all; e.g. 3 turns 30 Hz into 10 Hz)")
    video.add_argument("--start", type=float, default=0.0, metavar="SECONDS",
                       help="skip the video before this time (default 0)")
    video.add_argument("--max-frames", type=int, metavar="N", help="stop after writing N frames")
    video.add_argument("--rate", type=float, metavar="HZ",
                       help="frame rate to time the frames by (frame k at k / HZ), for videos whose "
                       "own timestamps are missing or wrong (default: the video's timestamps)")
    video.add_argument("--mask", type=Path, metavar="PNG",
                       help="static mask of usable pixels (255 = usable, e.g. hiding the robot), "
                       "written as mask.png")
    video.add_argument("--png", action="store_true", help="write PNG images (default JPEG quality 95)")


def from_kitti(args: argparse.Namespace, quiet: bool = False) -> int:
    from semvo.io import Sequence
    from semvo.io.kitti import kitti_to_sequence

    out = kitti_to_sequence(args.kitti_dir, args.out_dir, link=not args.copy)
    print(f"wrote {out} ({len(Sequence(out))} frames)")
    return 0


def from_video(args: argparse.Namespace, quiet: bool = False) -> int:
    from tqdm import tqdm

    from semvo.io import Sequence
    from semvo.io.video import video_to_sequence

    def progress(iterable, total):
        return tqdm(iterable, total=total, desc=f"decode {args.video.name}", unit="frame", disable=quiet)

    written = video_to_sequence(args.video, args.out_dir, args.calib, every=args.every, start_s=args.start,
                                max_frames=args.max_frames, rate_hz=args.rate, mask_path=args.mask,
                                image_format="png" if args.png else "jpg", progress=progress)
    sequence = Sequence(args.out_dir)
    print(f"wrote {args.out_dir} ({written} frames, {sequence.duration():.2f} s)")
    return 0
