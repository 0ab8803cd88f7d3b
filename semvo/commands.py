"""Implementations of the CLI commands: each takes the parsed arguments and returns an exit code."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from tqdm import tqdm

from semvo.camera import Panorama, load_calibration, save_calibration
from semvo.classes import UNKNOWN_LABEL
from semvo.errors import SemvoError
from semvo.io import Sequence, read_image, read_labels, write_image, write_labels
from semvo.io.motion import moving_share
from semvo.io.output import make_folder


def info(args: argparse.Namespace, quiet: bool = False) -> int:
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


def _label_summary(counts: np.ndarray, classes) -> str:
    """What the label maps hold (`counts` [256]: pixels per id over the frames): each class's
    share of the labelled pixels (largest first), the dynamic classes together, the unknown
    (255) share of all pixels, and the ids that the class table does not know."""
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


def calib(args: argparse.Namespace, quiet: bool = False) -> int:
    camera = load_calibration(args.calibration)
    print(camera.describe())
    if args.to is not None:
        save_calibration(camera, args.to)
        print(f"wrote {args.to}")
    return 0


def _panorama(args: argparse.Namespace, camera, width: int, height: int | None) -> Panorama:
    try:
        return Panorama.for_camera(camera, width, height, tuple(args.band) if args.band else None)
    except ValueError as exc:
        raise SemvoError(f"{args.calib}: {exc}") from exc


def _read_input(args: argparse.Namespace):
    return read_labels(args.input) if args.labels else read_image(args.input)


def _write_output(args: argparse.Namespace, image) -> None:
    make_folder(args.output.parent)
    (write_labels if args.labels else write_image)(args.output, image)
    print(f"wrote {args.output} ({image.shape[1]}x{image.shape[0]})")


def unfold(args: argparse.Namespace, quiet: bool = False) -> int:
    camera = load_calibration(args.calib)
    image = _read_input(args)
    if image.shape[:2] != (camera.height, camera.width):
        raise SemvoError(
            f"{args.input}: image is {image.shape[1]}x{image.shape[0]}, the calibration "
            f"{args.calib} says {camera.width}x{camera.height}"
        )
    panorama = _panorama(args, camera, args.width, args.height)
    _write_output(args, panorama.unfold_labels(image) if args.labels else panorama.unfold(image))
    return 0


def fold(args: argparse.Namespace, quiet: bool = False) -> int:
    camera = load_calibration(args.calib)
    image = _read_input(args)
    height, width = image.shape[:2]
    if width < 16 or height < 4:
        raise SemvoError(f"{args.input}: a {width}x{height} panorama is too small to fold")
    panorama = _panorama(args, camera, width, height)
    _write_output(args, panorama.fold_labels(image) if args.labels else panorama.fold(image))
    return 0


def simulate(args: argparse.Namespace, quiet: bool = False) -> int:
    from semvo.sim.cli import run

    return run(args, quiet=quiet)


def run(args: argparse.Namespace, quiet: bool = False) -> int:
    from semvo.config import make_config, with_semantics
    from semvo.config_io import load_overrides
    from semvo.runner import default_run_dir, format_summary, run_sequence

    sequence = Sequence(args.sequence)
    overrides = load_overrides(args.config) if args.config else {}
    config = make_config(args.preset, overrides, str(args.config or "config"))
    mode = args.semantics
    if mode == "auto":
        mode = "gt" if sequence.has_semantics else "none"
    semantics_dir = str(args.semantics_dir) if args.semantics_dir else None
    config = with_semantics(config, mode, args.gate, semantics_dir, True if args.labels_unfolded else None)
    if args.max_frames is not None and args.max_frames < 1:
        raise SemvoError(f"--max-frames must be at least 1, got {args.max_frames}")
    run_dir = args.out or default_run_dir(sequence)
    viewer = None
    if args.rerun or args.rerun_save is not None:
        from semvo.runner import RerunOptions

        if args.rerun_every < 1:
            raise SemvoError(f"--rerun-every must be >= 1, got {args.rerun_every}")
        save_path = None
        if args.rerun_save is not None:
            save_path = Path(args.rerun_save) if args.rerun_save else run_dir / "run.rrd"
        viewer = RerunOptions(spawn=args.rerun, save_path=save_path, every=args.rerun_every)
    summary = run_sequence(sequence, config, run_dir, quiet=quiet, max_frames=args.max_frames, viewer=viewer)
    print(f"{sequence.name}: semantics {mode} -> {run_dir}")
    print(format_summary(summary))
    return 0


def compare(args: argparse.Namespace, quiet: bool = False) -> int:
    from semvo.bench import compare as run_compare
    from semvo.config import SemanticsMode

    run_compare(
        args.inputs,
        args.out,
        SemanticsMode(args.semantics),
        args.preset,
        str(args.semantics_dir) if args.semantics_dir else None,
        quiet=quiet,
        ransac_seeds=tuple(args.ransac_seeds),
        labels_unfolded=args.labels_unfolded,
    )
    plots = f" and {args.out / 'plots'}/" if (args.out / "plots").is_dir() else ""
    print(f"wrote {args.out / 'report.md'}, {args.out / 'metrics.json'}{plots}")
    print((args.out / "report.md").read_text())
    return 0


def bench(args: argparse.Namespace, quiet: bool = False) -> int:
    from semvo.bench import bench as run_bench

    shared = args.shared_data if args.shared_data.is_dir() else None
    text = run_bench(args.results, args.cache, args.frames, shared, quiet=quiet,
                     ransac_seeds=tuple(args.ransac_seeds))
    print(text)
    print(f"wrote {args.results}")
    return 0


def view(args: argparse.Namespace, quiet: bool = False) -> int:
    from semvo.viz import view as open_viewer

    open_viewer(args.path)
    return 0


def from_kitti(args: argparse.Namespace, quiet: bool = False) -> int:
    from semvo.io.kitti import kitti_to_sequence

    out = kitti_to_sequence(args.kitti_dir, args.out_dir, link=not args.copy)
    print(f"wrote {out} ({len(Sequence(out))} frames)")
    return 0


def from_video(args: argparse.Namespace, quiet: bool = False) -> int:
    from semvo.io.video import video_to_sequence

    def progress(iterable, total):
        return tqdm(iterable, total=total, desc=f"decode {args.video.name}", unit="frame", disable=quiet)

    written = video_to_sequence(args.video, args.out_dir, args.calib, every=args.every, start_s=args.start,
                                max_frames=args.max_frames, rate_hz=args.rate, mask_path=args.mask,
                                image_format="png" if args.png else "jpg", progress=progress)
    sequence = Sequence(args.out_dir)
    print(f"wrote {args.out_dir} ({written} frames, {sequence.duration():.2f} s)")
    return 0
