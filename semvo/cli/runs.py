"""`semvo run`, `semvo view`, `semvo compare`, `semvo bench`: the odometry over a sequence, its
recording in the viewer, and the suites of runs with and without semantics."""

from __future__ import annotations

import argparse
from pathlib import Path

from semvo.cli.common import Commands, add_ransac_seeds
from semvo.errors import SemvoError

LABELS_UNFOLDED_HELP = (
    "the --semantics-dir PNGs are panoramas (unfolded in semvo's convention, e.g. a "
    "segmentation network's output on `semvo unfold` images): folded back onto the annular image"
)


def add_commands(commands: Commands) -> None:
    """Add `run`, `view`, `compare` and `bench`."""
    _add_run(commands)
    view_parser = commands.add(
        "view",
        "open a run's rerun recording (RUN_DIR/run.rrd) or an .rrd file in the viewer",
        "semvo view runs/sample",
        view,
    )
    view_parser.add_argument("path", type=Path, metavar="RUN_DIR|FILE.rrd")
    _add_compare(commands)
    _add_bench(commands)


def _add_run(commands: Commands) -> None:
    parser = commands.add(
        "run",
        "estimate the camera trajectory of a sequence or a recording (the odometry)",
        "semvo run sequences/sample --semantics gt --out runs/sample-gt\n"
        "  semvo run robot.bag --topic /camera/image_raw --calib calib.yaml --gt-topic /vicon/pose",
        run,
    )
    parser.add_argument("sequence", type=Path, metavar="SOURCE",
                        help="sequence folder (see sequences/README.md), or a recording read as it is: "
                        "a ROS 1 .bag, a ROS 2 bag folder, an EuRoC / TUM-VI folder (mav0/), a video file")
    _add_recording_arguments(parser)
    parser.add_argument(
        "--semantics",
        choices=["auto", "none", "gt", "files", "swaftnet"],
        default="auto",
        help="label source for the semantic gate: gt = the sequence's semantics/, files = "
        "--semantics-dir, none = gate off (the very same pipeline otherwise); "
        "auto (default): gt when the sequence has semantics/, else none",
    )
    parser.add_argument(
        "--semantics-dir", type=Path, help="label PNGs named like the images (--semantics files)"
    )
    parser.add_argument("--labels-unfolded", action="store_true", help=LABELS_UNFOLDED_HELP)
    parser.add_argument(
        "--gate",
        choices=["both", "consistency", "policy"],
        default="both",
        help="which part of the semantic gate to use: label consistency across frames, "
        "the class policy (drop people, riders, bicycles and sky; cars only when the geometry "
        "shows them moving), or both (default)",
    )
    parser.add_argument(
        "--out", type=Path, metavar="RUN_DIR", help="run folder (default: runs/<sequence>-<date>-<time>)"
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="RUN_DIR may hold an earlier run: remove its files first (else a non-empty RUN_DIR is refused)",
    )
    parser.add_argument(
        "--config",
        type=Path,
        help="YAML file of configuration overrides (see config.yaml of any run for every key)",
    )
    parser.add_argument(
        "--preset", default="default", help="named configuration preset: default, fast, accurate"
    )
    parser.add_argument("--max-frames", type=int, help="stop after this many frames")
    parser.add_argument("--rerun", action="store_true", help="watch the run live in the rerun viewer")
    parser.add_argument(
        "--rerun-save",
        nargs="?",
        const="",
        metavar="FILE.rrd",
        help="save a rerun recording (default file: RUN_DIR/run.rrd); `semvo view` opens it",
    )
    parser.add_argument(
        "--rerun-every",
        type=int,
        default=5,
        metavar="K",
        help="log images, features and landmarks every K-th frame (default 5)",
    )


def _add_recording_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `semvo run` on a recording (as `semvo convert`'s)."""
    parser.add_argument("--calib", type=Path,
                        help="recording: the camera's calibration at its image size (required for bags and "
                        "videos; replaces an EuRoC / TUM-VI folder's own)")
    parser.add_argument("--topic", metavar="TOPIC",
                        help="bag: the image topic (default: the only one; `semvo info BAG` lists them)")
    parser.add_argument("--gt-topic", metavar="TOPIC",
                        help="bag: ground truth T_world_cam (geometry_msgs/PoseStamped, nav_msgs/Odometry, "
                        "or /tf with --gt-frames), interpolated to the frame times; the run is evaluated "
                        "against it")
    parser.add_argument("--gt-frames", nargs=2, metavar=("PARENT", "CHILD"),
                        help="bag: the transform of a /tf ground-truth topic, from PARENT (world) to CHILD")
    parser.add_argument("--gt-max-gap", type=float, default=0.1, metavar="SECONDS",
                        help="recording: interpolate the ground truth only between samples at most this far "
                        "apart (default 0.1 s)")
    parser.add_argument("--rate", type=float, metavar="HZ",
                        help="video: time frame k at k / HZ instead of by the video's timestamps")


def _add_compare(commands: Commands) -> None:
    parser = commands.add(
        "compare",
        "run with and without semantics (and each gate part) and compare accuracy (smoothness "
        "without ground truth)",
        "semvo compare sequences/sample --out runs/compare\n"
        "  semvo compare runs/my_recording --semantics files --semantics-dir labels/ --out runs/mine",
        compare,
    )
    parser.add_argument(
        "inputs",
        type=Path,
        nargs="+",
        metavar="SEQUENCE_OR_RUN",
        help="sequence folders to run, or existing run folders to collect",
    )
    parser.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="writes DIR/report.md, DIR/metrics.json, DIR/plots/*.png and the runs in DIR/runs/ "
        "(replaced when compare runs again into DIR)",
    )
    parser.add_argument(
        "--semantics",
        choices=["gt", "files", "swaftnet"],
        default="gt",
        help="label source of the runs with semantics (default gt)",
    )
    parser.add_argument("--semantics-dir", type=Path, help="label PNGs for --semantics files")
    parser.add_argument("--labels-unfolded", action="store_true", help=LABELS_UNFOLDED_HELP)
    parser.add_argument("--preset", default="default", help="configuration preset of every run")
    add_ransac_seeds(
        parser,
        "run every variant once per RANSAC seed and average; with 2 or more the report shows "
        "what the seed alone changes, the yardstick for every other change (default: 0 1)",
    )


def _add_bench(commands: Commands) -> None:
    parser = commands.add(
        "bench",
        "run the benchmark suite with and without semantics; write eval/RESULTS.md (or, with "
        "--suite dynamic, the dose-response suite: the gate's change against the moving share)",
        "semvo bench --frames 300\n"
        "  semvo bench --suite dynamic --seeds 901 902 --results runs/dose/RESULTS.md",
        bench,
    )
    parser.add_argument(
        "--suite",
        default="default",
        metavar="NAME",
        help="default: the simulator's benchmark suite, KITTI excerpt and real-texture cylinder; "
        "dynamic: campus-dynamic at agent density 0, 1, 2, 4 and campus-crowd, several world seeds "
        "each, without semantics and with the whole gate (writes RESULTS-STEM_dose_response.png too)",
    )
    parser.add_argument(
        "--frames",
        type=int,
        help="frames per simulated sequence (default: each scenario's; --suite dynamic: 300)",
    )
    parser.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        metavar="SEED",
        help="--suite dynamic: world seeds of every level (default 901 902 903)",
    )
    parser.add_argument(
        "--resolution", metavar="WxH", help="--suite dynamic: image size of the renders (default 640x480)"
    )
    parser.add_argument(
        "--cache",
        type=Path,
        default=Path("runs/bench"),
        help="where simulated sequences and runs are kept (default runs/bench)",
    )
    parser.add_argument(
        "--results",
        type=Path,
        help="markdown file to write (default eval/RESULTS.md; --suite dynamic: eval/DOSE_RESPONSE.md)",
    )
    add_ransac_seeds(
        parser,
        "run every configuration once per RANSAC seed; the means average them per sequence "
        "and 2 or more also show the change chance alone makes (default: 0 1)",
    )
    parser.add_argument(
        "--shared-data",
        type=Path,
        default=Path("../shared/data"),
        help="real data (KITTI excerpt, PAL calibration, PASS panoramas), used when present",
    )


def run(args: argparse.Namespace, quiet: bool = False) -> int:
    from semvo.config import make_config, with_semantics
    from semvo.config_io import load_overrides
    from semvo.runner import default_run_dir, run_sequence

    sequence = _open_source(args)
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
    summary = run_sequence(sequence, config, run_dir, quiet=quiet, max_frames=args.max_frames, viewer=viewer,
                           overwrite=args.overwrite)
    print(f"{sequence.name}: semantics {mode} -> {run_dir}")
    print(_format_summary(summary))
    return 0


def _open_source(args: argparse.Namespace):
    """The sequence folder or recording `semvo run` reads (semvo.io.recorded.open_source)."""
    import math

    from semvo.io import Sequence
    from semvo.io.recorded import open_source

    if not (math.isfinite(args.gt_max_gap) and args.gt_max_gap >= 0):
        raise SemvoError(f"--gt-max-gap must be a time >= 0 in seconds, got {args.gt_max_gap}")
    if args.rate is not None and not (math.isfinite(args.rate) and args.rate > 0):
        raise SemvoError(f"--rate must be a frame rate > 0 in Hz, got {args.rate}")
    source = open_source(args.sequence, calib=args.calib, topic=args.topic, gt_topic=args.gt_topic,
                         gt_frames=tuple(args.gt_frames) if args.gt_frames else None,
                         gt_max_gap_s=args.gt_max_gap, rate_hz=args.rate)
    if args.semantics == "files" and not isinstance(source, Sequence):
        raise SemvoError(f"{args.sequence}: --semantics files reads label PNGs named like a sequence's "
                         "images: convert the recording first (semvo convert)")
    return source


def _format_summary(summary: dict) -> str:
    """The figures of summary.json that `semvo run` prints, one `  key value` line each."""

    def show(value):
        if isinstance(value, float):
            return f"{value:.4g}"
        return "n/a" if value is None else str(value)

    keys = [
        "frames",
        "tracked_fraction",
        "keyframes",
        "segments",
        "fps",
        "semantics",
        "ape_trans_rmse_pct",
        "rpe_trans_rmse",
        "velocity_err_std",
    ]
    return "\n".join(f"  {key:<20} {show(summary.get(key))}" for key in keys if key in summary)


def compare(args: argparse.Namespace, quiet: bool = False) -> int:
    from semvo.config import SemanticsMode
    from semvo.suites import compare as run_compare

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
    from semvo.sim.simulate import parse_resolution
    from semvo.suites import DEFAULT_RESULTS, SUITES
    from semvo.suites import bench as run_bench

    if args.suite not in SUITES:  # a one-line error, as every other one
        raise SemvoError(f"--suite: unknown suite '{args.suite}' (known: {', '.join(SUITES)})")
    results = args.results or DEFAULT_RESULTS[args.suite]
    shared = args.shared_data if args.shared_data.is_dir() else None
    resolution = parse_resolution(args.resolution) if args.resolution else None
    text = run_bench(results, args.cache, args.frames, shared, quiet=quiet,
                     ransac_seeds=tuple(args.ransac_seeds), suite=args.suite,
                     seeds=tuple(args.seeds) if args.seeds else None, resolution=resolution)
    print(text)
    print(f"wrote {results}")
    return 0


def view(args: argparse.Namespace, quiet: bool = False) -> int:
    from semvo.viz import view as open_viewer

    open_viewer(args.path)
    return 0
