"""Peak resident memory of `semvo convert` on synthetic bags of growing length: the bag reader
streams, so a 10x longer bag must not need much more memory (target: within 1.5x).

For each frame count a bag of `sensor_msgs/Image` mono8 frames (a gradient shifted by one pixel a
frame, so the PNGs stay small on disk) with a PoseStamped ground-truth topic at the same rate is
written with rosbags' writer, then converted by `semvo convert` in a child process; its peak
resident set (ru_maxrss of that child alone, from os.wait4) and wall time are reported.

    python eval/benchmarks/convert_memory.py [--frames 1000 10000] [--size 640x480] [--kind ros1|sqlite3|mcap]

Needs about frames x width x height bytes of temporary disk for the bag (3.1 GB for 10 000
640x480 frames); the temporary folder is removed at the end.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

NS = 1_000_000_000
RATE_HZ = 20
IMAGE_TOPIC, POSE_TOPIC = "/camera/image_raw", "/groundtruth/pose"
TARGET_RATIO = 1.5


def write_bag(path: Path, kind: str, frames: int, width: int, height: int) -> None:
    """`frames` mono8 images at RATE_HZ and a pose per frame, as a ROS 1 bag or a ROS 2 bag folder."""
    store = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
    types = store.types
    writer = Writer1(path) if kind == "ros1" else Writer2(path, version=9,
                                                          storage_plugin=StoragePlugin[kind.upper()])
    serialize = store.serialize_ros1 if kind == "ros1" else store.serialize_cdr
    base = (np.arange(width + frames, dtype=np.int64)[None, :] + np.arange(height)[:, None]) % 256
    start_ns = 1_700_000_000 * NS
    with writer:
        images = writer.add_connection(IMAGE_TOPIC, "sensor_msgs/msg/Image", typestore=store)
        poses = writer.add_connection(POSE_TOPIC, "geometry_msgs/msg/PoseStamped", typestore=store)
        for i in range(frames):
            stamp_ns = start_ns + i * NS // RATE_HZ
            stamp = types["builtin_interfaces/msg/Time"](sec=stamp_ns // NS, nanosec=stamp_ns % NS)
            header = (types["std_msgs/msg/Header"](seq=i, stamp=stamp, frame_id="cam") if kind == "ros1"
                      else types["std_msgs/msg/Header"](stamp=stamp, frame_id="cam"))
            pixels = np.ascontiguousarray(base[:, i:i + width], dtype=np.uint8).reshape(-1)
            image = types["sensor_msgs/msg/Image"](header=header, height=height, width=width,
                                                   encoding="mono8", is_bigendian=0, step=width, data=pixels)
            writer.write(images, stamp_ns, serialize(image, "sensor_msgs/msg/Image"))
            pose = types["geometry_msgs/msg/Pose"](
                position=types["geometry_msgs/msg/Point"](0.05 * i, 0.0, 0.0),
                orientation=types["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.0, 1.0))
            message = types["geometry_msgs/msg/PoseStamped"](header=header, pose=pose)
            writer.write(poses, stamp_ns, serialize(message, "geometry_msgs/msg/PoseStamped"))


def peak_memory_of_convert(bag: Path, out_dir: Path, calib: Path) -> tuple[float, float]:
    """(peak resident MiB, wall seconds) of `semvo convert` on `bag`, run as a child process."""
    command = [sys.executable, "-m", "semvo.cli", "-q", "convert", str(bag), str(out_dir),
               "--topic", IMAGE_TOPIC, "--gt-topic", POSE_TOPIC, "--calib", str(calib)]
    start = time.perf_counter()
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(child.pid, 0)  # this child's own rusage, not all children's
    child.returncode = os.waitstatus_to_exitcode(status)
    seconds = time.perf_counter() - start
    if child.returncode != 0:
        raise SystemExit(f"semvo convert failed on {bag} (exit {child.returncode})")
    return usage.ru_maxrss / 1024.0, seconds  # ru_maxrss is in KiB on Linux


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, nargs="+", default=[1000, 10000])
    parser.add_argument("--size", default="640x480", help="WIDTHxHEIGHT of the frames (default 640x480)")
    parser.add_argument("--kind", choices=["ros1", "sqlite3", "mcap"], default="ros1")
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.lower().split("x"))
    rows = []
    with tempfile.TemporaryDirectory(prefix="convert_memory_") as tmp:
        calib = Path(tmp) / "calib.yaml"
        calib.write_text(f"model: pinhole\nwidth: {width}\nheight: {height}\nfx: {width / 2}\n"
                         f"fy: {width / 2}\ncx: {width / 2 - 0.5}\ncy: {height / 2 - 0.5}\n")
        for frames in args.frames:
            bag = Path(tmp) / (f"run{frames}.bag" if args.kind == "ros1" else f"run{frames}")
            write_bag(bag, args.kind, frames, width, height)
            size_mb = sum(p.stat().st_size for p in ([bag] if bag.is_file() else bag.iterdir())) / 1e6
            peak_mib, seconds = peak_memory_of_convert(bag, Path(tmp) / f"seq{frames}", calib)
            rows.append((frames, size_mb, peak_mib, seconds))
            print(f"{frames} frames done: {peak_mib:.0f} MiB peak, {seconds:.1f} s", file=sys.stderr)
            if bag.is_file():
                bag.unlink()
            else:
                shutil.rmtree(bag)
    print(f"`semvo convert` peak resident memory, {args.kind} bag of {width}x{height} mono8 frames at "
          f"{RATE_HZ} Hz with a PoseStamped ground truth\n")
    print("| frames | bag size (MB) | peak RSS (MiB) | wall (s) | frames/s |")
    print("|---:|---:|---:|---:|---:|")
    for frames, size_mb, peak_mib, seconds in rows:
        print(f"| {frames} | {size_mb:.0f} | {peak_mib:.0f} | {seconds:.1f} | {frames / seconds:.0f} |")
    ratio = rows[-1][2] / rows[0][2]
    verdict = "within" if ratio <= TARGET_RATIO else "OVER"
    print(f"\npeak RSS ratio {rows[-1][0]} / {rows[0][0]} frames: {ratio:.2f}x "
          f"({verdict} the {TARGET_RATIO}x target)")
    return 0 if ratio <= TARGET_RATIO else 1


if __name__ == "__main__":
    sys.exit(main())
