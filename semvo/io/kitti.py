"""Turn a KITTI odometry sequence folder into a semvo sequence folder.

KITTI layout read here: `calib.txt` (3x4 projection matrices, first line = the left camera,
`P0:` prefix optional), an image folder (`image_0/`, `image_l/` or `image_2/`), `poses.txt`
(optional, 3x4 T_world_cam per line) and `times.txt` (optional, seconds).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np

from eval.errors import EvalError
from eval.trajectory_io import TrajectoryFormat, read_poses, write_tum
from semvo.camera import PinholeCamera, save_calibration
from semvo.errors import SequenceError
from semvo.io.images import IMAGE_SUFFIXES, read_image
from semvo.io.output import make_folder
from semvo.io.sequence_writer import check_selection

IMAGE_FOLDERS = ("image_0", "image_l", "image_2", "images")
KITTI_RATE_HZ = 10.0


def kitti_to_sequence(kitti_dir: str | Path, out_dir: str | Path, link: bool = True, every: int = 1,
                      max_frames: int | None = None) -> Path:
    """Write `out_dir` as a semvo sequence (pinhole calib.yaml, images/, times.txt,
    groundtruth.txt) of every `every`-th frame, at most `max_frames`; images are symlinked when
    `link`, else copied. Returns `out_dir`."""
    kitti_dir, out_dir = Path(kitti_dir), Path(out_dir)
    check_selection(every, max_frames)
    calib_path = kitti_dir / "calib.txt"
    if not calib_path.is_file():
        raise SequenceError(f"{calib_path}: KITTI calibration not found")
    fields = calib_path.read_text().splitlines()[0].split()
    if fields and fields[0].endswith(":"):
        fields = fields[1:]
    try:
        P = np.array([float(v) for v in fields[:12]]).reshape(3, 4)
    except ValueError:
        raise SequenceError(f"{calib_path}:1: expected 12 numbers of a 3x4 projection matrix") from None
    folder = next((kitti_dir / name for name in IMAGE_FOLDERS if (kitti_dir / name).is_dir()), None)
    if folder is None:
        raise SequenceError(f"{kitti_dir}: no image folder ({', '.join(IMAGE_FOLDERS)})")
    images = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not images:
        raise SequenceError(f"{folder}: no images")
    kept = np.arange(len(images))[::every][:max_frames]
    height, width = read_image(images[0]).shape[:2]
    make_folder(out_dir)
    save_calibration(PinholeCamera(width, height, P[0, 0], P[1, 1], P[0, 2], P[1, 2]), out_dir / "calib.yaml")
    (out_dir / "images").mkdir(exist_ok=True)
    for image in (images[i] for i in kept):
        target = out_dir / "images" / image.name
        if target.exists() or target.is_symlink():
            target.unlink()
        if link:
            os.symlink(image.resolve(), target)
        else:
            shutil.copy2(image, target)
    times_path = kitti_dir / "times.txt"
    times = (
        np.loadtxt(times_path, ndmin=1)[: len(images)]
        if times_path.is_file()
        else np.arange(len(images)) / KITTI_RATE_HZ
    )
    if len(times) < len(images):
        raise SequenceError(f"{times_path}: {len(times)} timestamps for {len(images)} images")
    times = times[kept]
    (out_dir / "times.txt").write_text("".join(f"{float(t)!r}\n" for t in times))
    if (kitti_dir / "poses.txt").is_file():
        try:
            _, poses = read_poses(kitti_dir / "poses.txt", TrajectoryFormat.KITTI)
        except EvalError as exc:
            raise SequenceError(str(exc)) from exc
        if len(poses) < len(images):
            raise SequenceError(f"{kitti_dir / 'poses.txt'}: {len(poses)} poses for {len(images)} images")
        write_tum(out_dir / "groundtruth.txt", times, poses[kept])
    (out_dir / "meta.yaml").write_text(
        f"name: kitti-{kitti_dir.name}\nrate_hz: {KITTI_RATE_HZ / every:g}\n"
        f"description: converted from {kitti_dir}\n"
    )
    return out_dir
