"""The `semvo` command line: thin wiring of the library; every SemvoError becomes one line, exit 1."""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

from semvo import __version__
from semvo.errors import SemvoError, describe_error

DESCRIPTION = """\
semvo: semantic visual odometry for panoramic annular lens (PAL) cameras.

Features are tracked on the raw annular image, turned into bearing vectors by the camera model,
and matches whose semantic labels disagree across frames are rejected as outliers.
Run `semvo COMMAND --help` for the options and an example of each command."""

EPILOG = """\
examples:
  semvo info sequences/sample
  semvo run sequences/sample --semantics gt
  semvo calib ../shared/data/pal_calib/lfvio_pal_calib_results.txt --to calib.yaml
  semvo unfold frame.png --calib calib.yaml -o panorama.png --width 2048
  semvo fold panorama.png --calib calib.yaml -o annular.png"""


def _quiet_parent() -> argparse.ArgumentParser:
    parent = argparse.ArgumentParser(add_help=False)
    parent.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        default=argparse.SUPPRESS,
        help="print only results and errors (no progress bars), for scripts",
    )
    return parent


def _add_ransac_seeds(parser: argparse.ArgumentParser, help_text: str) -> None:
    """`--ransac-seeds SEED...` (default 0 1): the odometry's seeds to run each configuration with."""
    parser.add_argument("--ransac-seeds", type=int, nargs="+", default=[0, 1], metavar="SEED", help=help_text)


def build_parser() -> argparse.ArgumentParser:
    quiet = _quiet_parent()
    parser = argparse.ArgumentParser(
        prog="semvo",
        description=DESCRIPTION,
        epilog=EPILOG,
        parents=[quiet],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"semvo {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    def command(name: str, help_text: str, example: str) -> argparse.ArgumentParser:
        return commands.add_parser(
            name,
            help=help_text,
            description=help_text,
            parents=[quiet],
            epilog=f"example:\n  {example}",
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )

    info = command(
        "info",
        "describe a sequence: frames, duration, camera, what it contains",
        "semvo info sequences/sample",
    )
    info.add_argument("sequence", type=Path, help="sequence folder (see sequences/README.md)")
    info.add_argument(
        "--check",
        action="store_true",
        help="also read every image, label and depth file to find unreadable ones",
    )

    calib = command(
        "calib",
        "describe a calibration and convert it to semvo's calib.yaml",
        "semvo calib calib_results.txt --to calib.yaml",
    )
    calib.add_argument(
        "calibration", type=Path, help="calib.yaml, OCamCalib calib_results.txt, camodocal or Kimera YAML"
    )
    calib.add_argument("--to", type=Path, metavar="CALIB_YAML", help="write it as calib.yaml here")

    unfold = command(
        "unfold",
        "unfold an annular image into a panorama (360 deg wide, sky up)",
        "semvo unfold frame.png --calib calib.yaml -o panorama.png --width 2048",
    )
    _remap_arguments(unfold, "IMAGE", "annular camera image")
    unfold.add_argument("--width", type=int, default=2048, help="panorama width, px (default 2048)")
    unfold.add_argument("--height", type=int, help="panorama height, px (default: square angular pixels)")

    fold = command(
        "fold",
        "fold a panorama back onto the annular image (inverse of unfold)",
        "semvo fold panorama.png --calib calib.yaml -o annular.png",
    )
    _remap_arguments(fold, "PANORAMA", "panorama image; its size sets the mapping")

    simulate = command(
        "simulate",
        "render a synthetic PAL sequence with ground truth, labels and depth",
        "semvo simulate runs/sim --scenario campus-dynamic --frames 300",
    )
    from semvo.sim.cli import add_arguments as add_simulate_arguments

    add_simulate_arguments(simulate)

    run = command(
        "run",
        "estimate the camera trajectory of a sequence (the odometry)",
        "semvo run sequences/sample --semantics gt --out runs/sample-gt",
    )
    run.add_argument("sequence", type=Path, help="sequence folder (see sequences/README.md)")
    run.add_argument(
        "--semantics",
        choices=["auto", "none", "gt", "files", "swaftnet"],
        default="auto",
        help="label source for the semantic gate: gt = the sequence's semantics/, files = "
        "--semantics-dir, none = gate off (the very same pipeline otherwise); "
        "auto (default): gt when the sequence has semantics/, else none",
    )
    run.add_argument(
        "--semantics-dir", type=Path, help="label PNGs named like the images (--semantics files)"
    )
    run.add_argument(
        "--labels-unfolded",
        action="store_true",
        help="the --semantics-dir PNGs are panoramas (unfolded in semvo's convention, e.g. a "
        "segmentation network's output on `semvo unfold` images): folded back onto the annular image",
    )
    run.add_argument(
        "--gate",
        choices=["both", "consistency", "policy"],
        default="both",
        help="which part of the semantic gate to use: label consistency across frames, "
        "the class policy (drop dynamic classes and sky), or both (default)",
    )
    run.add_argument(
        "--out", type=Path, metavar="RUN_DIR", help="run folder (default: runs/<sequence>-<date>-<time>)"
    )
    run.add_argument(
        "--config",
        type=Path,
        help="YAML file of configuration overrides (see config.yaml of any run for every key)",
    )
    run.add_argument(
        "--preset", default="default", help="named configuration preset: default, fast, accurate"
    )
    run.add_argument("--max-frames", type=int, help="stop after this many frames")
    run.add_argument("--rerun", action="store_true", help="watch the run live in the rerun viewer")
    run.add_argument(
        "--rerun-save",
        nargs="?",
        const="",
        metavar="FILE.rrd",
        help="save a rerun recording (default file: RUN_DIR/run.rrd); `semvo view` opens it",
    )
    run.add_argument(
        "--rerun-every",
        type=int,
        default=5,
        metavar="K",
        help="log images, features and landmarks every K-th frame (default 5)",
    )

    view = command(
        "view",
        "open a run's rerun recording (RUN_DIR/run.rrd) or an .rrd file in the viewer",
        "semvo view runs/sample",
    )
    view.add_argument("path", type=Path, metavar="RUN_DIR|FILE.rrd")

    compare = command(
        "compare",
        "run with and without semantics (and each gate part) and compare accuracy (smoothness "
        "without ground truth)",
        "semvo compare sequences/sample --out runs/compare\n"
        "  semvo compare runs/my_recording --semantics files --semantics-dir labels/ --out runs/mine",
    )
    compare.add_argument(
        "inputs",
        type=Path,
        nargs="+",
        metavar="SEQUENCE_OR_RUN",
        help="sequence folders to run, or existing run folders to collect",
    )
    compare.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="writes DIR/report.md, DIR/metrics.json, DIR/plots/*.png (and DIR/runs/)",
    )
    compare.add_argument(
        "--semantics",
        choices=["gt", "files", "swaftnet"],
        default="gt",
        help="label source of the runs with semantics (default gt)",
    )
    compare.add_argument("--semantics-dir", type=Path, help="label PNGs for --semantics files")
    compare.add_argument(
        "--labels-unfolded",
        action="store_true",
        help="the --semantics-dir PNGs are panoramas (unfolded in semvo's convention, e.g. a "
        "segmentation network's output on `semvo unfold` images): folded back onto the annular image",
    )
    compare.add_argument("--preset", default="default", help="configuration preset of every run")
    _add_ransac_seeds(
        compare,
        "run every variant once per RANSAC seed and average; with 2 or more the report shows "
        "what the seed alone changes, the yardstick for every other change (default: 0 1)",
    )

    bench = command(
        "bench",
        "run the benchmark suite with and without semantics; write eval/RESULTS.md",
        "semvo bench --frames 300",
    )
    bench.add_argument("--frames", type=int, help="frames per simulated sequence (default: each scenario's)")
    bench.add_argument(
        "--cache",
        type=Path,
        default=Path("runs/bench"),
        help="where simulated sequences and runs are kept (default runs/bench)",
    )
    bench.add_argument("--results", type=Path, default=Path("eval/RESULTS.md"), help="markdown file to write")
    _add_ransac_seeds(
        bench,
        "run every configuration once per RANSAC seed; the means average them per sequence "
        "and 2 or more also show the change chance alone makes (default: 0 1)",
    )
    bench.add_argument(
        "--shared-data",
        type=Path,
        default=Path("../shared/data"),
        help="real data (KITTI excerpt, PAL calibration, PASS panoramas), used when present",
    )

    from_kitti = command(
        "from-kitti",
        "convert a KITTI odometry sequence folder into a semvo sequence",
        "semvo from-kitti ../shared/data/kitti_excerpt/seq1 runs/kitti-seq1",
    )
    from_kitti.add_argument(
        "kitti_dir", type=Path, help="folder with calib.txt, image_0/ (or image_l/), poses.txt"
    )
    from_kitti.add_argument("out_dir", type=Path, help="sequence folder to write (images are symlinked)")
    from_kitti.add_argument("--copy", action="store_true", help="copy the images instead of symlinking them")

    from_video = command(
        "from-video",
        "convert a video file of a recorded run into a semvo sequence",
        "semvo from-video robot_run.mp4 runs/robot_run --calib calib_results.txt --every 3\n"
        "  semvo run runs/robot_run",
    )
    from_video.add_argument("video", type=Path,
                            help="video file (mp4, avi, mkv, mov, ...: what OpenCV decodes)")
    from_video.add_argument("out_dir", type=Path,
                            help="sequence folder to write (must not exist or be empty)")
    from_video.add_argument("--calib", type=Path, required=True,
                            help="the camera's calibration (calib.yaml, OCamCalib calib_results.txt, ...; "
                            "see `semvo calib`); its size must be the video's")
    from_video.add_argument("--every", type=int, default=1, metavar="K",
                            help="keep every K-th frame (default 1: all; e.g. 3 turns 30 Hz into 10 Hz)")
    from_video.add_argument("--start", type=float, default=0.0, metavar="SECONDS",
                            help="skip the video before this time (default 0)")
    from_video.add_argument("--max-frames", type=int, metavar="N", help="stop after writing N frames")
    from_video.add_argument("--rate", type=float, metavar="HZ",
                            help="frame rate to time the frames by (frame k at k / HZ), for videos whose "
                            "own timestamps are missing or wrong (default: the video's timestamps)")
    from_video.add_argument("--mask", type=Path, metavar="PNG",
                            help="static mask of usable pixels (255 = usable, e.g. hiding the robot), "
                            "written as mask.png")
    from_video.add_argument("--png", action="store_true", help="write PNG images (default JPEG quality 95)")

    evaluate = command(
        "eval",
        "trajectory accuracy and smoothness against ground truth",
        "semvo eval runs/sample --gt sequences/sample/groundtruth.txt",
    )
    evaluate.add_argument("args", nargs=argparse.REMAINDER, help="see `semvo eval --help`")
    return parser


def _remap_arguments(parser: argparse.ArgumentParser, metavar: str, what: str) -> None:
    parser.add_argument("input", type=Path, metavar=metavar, help=what)
    parser.add_argument("--calib", type=Path, required=True, help="camera calibration file")
    parser.add_argument("-o", "--output", type=Path, required=True, help="output PNG")
    parser.add_argument(
        "--labels",
        action="store_true",
        help="the input is a label map: nearest neighbour, 255 where nothing maps",
    )
    parser.add_argument(
        "--band",
        type=float,
        nargs=2,
        metavar=("MIN_DEG", "MAX_DEG"),
        help="angles from the optical axis the panorama covers (default: the calibration's valid band)",
    )


def _silence_opencv() -> None:
    """OpenCV logs its own warnings for unreadable files; semvo reports them as one clear line."""
    import cv2

    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["eval"]:
        from eval.cli import main as eval_main  # eval has its own parser and error handling

        return eval_main(argv[1:])
    args = build_parser().parse_args(argv)
    quiet = getattr(args, "quiet", False)
    logging.basicConfig(level=logging.WARNING if quiet else logging.INFO, format="%(message)s")
    _silence_opencv()
    from semvo import commands

    try:
        return getattr(commands, args.command.replace("-", "_"))(args, quiet=quiet)
    except BrokenPipeError:  # e.g. `semvo info SEQ | head`: the reader left, nothing to report
        sys.stdout = open(os.devnull, "w")
        return 0
    except (SemvoError, OSError) as exc:  # bad input, or the file system refused (full disk, ...)
        print(f"semvo {args.command}: error: {describe_error(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"semvo {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
