"""`semvo info`: what a sequence holds, and with --check whether every file of it reads; for a ROS
bag, its image and pose topics."""

from __future__ import annotations

import argparse
from pathlib import Path

from semvo.cli.common import Commands


def add_commands(commands: Commands) -> None:
    """Add `info`."""
    parser = commands.add(
        "info",
        "describe a sequence (frames, duration, camera, what it contains) or a ROS bag (its image and "
        "pose topics)",
        "semvo info sequences/sample\n  semvo info run.bag",
        info,
    )
    parser.add_argument("sequence", type=Path,
                        help="sequence folder (see sequences/README.md), or a ROS 1 .bag / ROS 2 bag folder")
    parser.add_argument(
        "--check",
        action="store_true",
        help="also read every image, label and depth file to find unreadable ones (sequences)",
    )


def bag_info(args: argparse.Namespace) -> int:
    """The image and pose topics of a bag: message counts, rates, encodings."""
    from semvo.errors import SequenceError
    from semvo.io.rosbag import Bag

    if args.check:
        raise SequenceError(f"{args.sequence}: --check reads sequence folders; convert the bag first "
                            "(semvo convert)")
    with Bag(args.sequence) as bag:
        rows = [("topic", "type", "messages", "rate (Hz)", "encoding")]
        rows += [(s.topic, s.msgtype, str(s.count), f"{s.rate_hz:.2f}", s.encoding or "-")
                 for s in bag.summaries()]
    if len(rows) == 1:
        print(f"{args.sequence}: no image or pose topics")
        return 0
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    for row in rows:
        print("  ".join(f"{cell:<{width}}" for cell, width in zip(row, widths, strict=True)).rstrip())
    print("rates are messages over the whole bag's duration")
    return 0


def info(args: argparse.Namespace, quiet: bool = False) -> int:
    import numpy as np
    from tqdm import tqdm

    from semvo.io import Sequence
    from semvo.io.motion import moving_share
    from semvo.io.rosbag import is_bag

    if is_bag(args.sequence):
        return bag_info(args)

    sequence = Sequence(args.sequence)
    camera = sequence.camera

    clock = "times.txt" if (sequence.path / "times.txt").is_file() else f"{sequence.rate_hz:g} Hz"

    def present(flag: bool) -> str:
        return "yes" if flag else "no"

    rows = [
        ("sequence", f"{sequence.name} ({sequence.path})"),
        ("frames", f"{len(sequence)}"),
        ("duration", f"{sequence.duration():.2f} s ({clock})"),
        ("resolution", f"{camera.width}x{camera.height}"),
        ("calibration", sequence.calibration_path.name),
        ("ground truth", present(sequence.groundtruth is not None)),
        ("semantics", present(sequence.has_semantics)),
        ("depth", present(sequence.has_depth)),
        ("mask", present((sequence.path / "mask.png").is_file())),
        ("classes", f"{len(sequence.classes)}"),
    ]
    if sequence.groundtruth is not None:
        rows.append(("path length", f"{sequence.groundtruth.path_length():.2f} m (ground truth)"))
    width = max(len(key) for key, _ in rows)
    print("\n".join(f"{key:<{width}}  {value}" for key, value in rows))
    print("camera:")
    print("\n".join("  " + line for line in camera.describe().splitlines()))
    for note in sequence.notes:
        print(f"note: {note}")
    if args.check:
        label_counts = np.zeros(256, np.int64)
        for index in tqdm(range(len(sequence)), desc="checking frames", disable=quiet, unit="frame"):
            frame = sequence.frame(index, semantics=True, depth=True)
            if frame.semantics is not None:
                label_counts += np.bincount(frame.semantics.ravel(), minlength=256)
        print(f"all {len(sequence)} frames read without error")
        if label_counts.any():
            print(_label_summary(label_counts, sequence.classes))
        share = moving_share(sequence)
        if share is not None:
            print(f"moving:       {100 * share.mean:.1f}% of the valid pixels see moving agents (motion/, "
                  f"mean of the frames; 10th percentile {100 * share.p10:.1f}%, max {100 * share.max:.1f}%)")
    return 0


def _label_summary(counts, classes) -> str:
    """What the label maps hold (`counts` [256]: pixels per id over the frames): each class's
    share of the labelled pixels (largest first), the dynamic classes together, the unknown
    (255) share of all pixels, and the ids that the class table does not know."""
    from semvo.classes import UNKNOWN_LABEL

    total, labelled = counts.sum(), counts.sum() - counts[UNKNOWN_LABEL]
    shares = sorted(((counts[c.id] / labelled, c.name) for c in classes if counts[c.id]), reverse=True)
    dynamic = [c for c in classes if c.dynamic]
    dynamic_share = sum(counts[c.id] for c in dynamic) / labelled if labelled else 0.0
    indent = " " * 14
    lines, line = [], "labels:      "
    for item in [f"{name} {100 * share:.1f}%," for share, name in shares] + ["of the labelled pixels"]:
        if len(line) + 1 + len(item) > 100:
            lines.append(line)
            line = indent[:-1]
        line += " " + item
    lines.append(line)
    names = ", ".join(c.name for c in dynamic)
    lines.append(f"{indent}dynamic classes ({names}) {100 * dynamic_share:.1f}%; "
                 f"unknown (255) {100 * counts[UNKNOWN_LABEL] / total:.1f}% of all pixels")
    foreign = classes.foreign_ids(counts)
    if foreign:
        share = 100 * counts[foreign].sum() / total
        lines.append(f"warning:      label ids {', '.join(map(str, foreign))} ({share:.1f}% of the pixels) "
                     f"are not in the class table;\n{indent}the semantic gate takes them as unknown")
    return "\n".join(lines)

