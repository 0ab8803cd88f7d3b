"""Odometry benchmark: accuracy and speed on real and simulated sequences, printed as a table.

    python eval/benchmarks/odometry.py --kitti --cylinder          # real data (needs ../shared/data)
    python eval/benchmarks/odometry.py --sequence SEQ [--semantics none gt]
    python eval/benchmarks/odometry.py --speed SEQ --repeats 3       # fps, median and worst
    python eval/benchmarks/odometry.py --speed SEQ --preset fast     # any named preset
    python eval/benchmarks/odometry.py --speed SEQ --config FILE     # YAML overrides, as semvo run's

Accuracy: Sim3-aligned ATE RMSE in % of the ground-truth path length (eval.metrics), RPE rotation
per frame (deg), velocity error std (m/s), tracked fraction. Speed: end-to-end frames/s of
`semvo run` (decoding in the prefetch thread included) and the decode-only rate of the same frames.
This is a script, not part of the `eval` package: it runs semvo.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
SHARED_DATA = REPO_ROOT.parent / "shared" / "data"


def run_once(
    sequence_path: Path,
    semantics: str,
    out: Path,
    gate: str = "both",
    preset: str = "default",
    config_file: Path | None = None,
) -> dict:
    from semvo.config import make_config, with_semantics
    from semvo.config_io import load_overrides
    from semvo.io import Sequence
    from semvo.runner import run_sequence

    sequence = Sequence(sequence_path)
    overrides = load_overrides(config_file) if config_file is not None else None
    config = with_semantics(make_config(preset, overrides, str(config_file)), semantics, gate)
    return run_sequence(sequence, config, out, quiet=True, overwrite=True)  # the benchmark owns its runs


def decode_rate(sequence_path: Path) -> float:
    from semvo.io import Sequence

    sequence = Sequence(sequence_path)
    started = time.perf_counter()
    for index in range(len(sequence)):
        sequence.read_image(index)
    return len(sequence) / (time.perf_counter() - started)


def print_table(rows: list[dict], columns: list[str]) -> None:
    def show(value):
        if isinstance(value, float):
            return f"{value:.4g}"
        return "n/a" if value is None else str(value)

    cells = [[show(row.get(c)) for c in columns] for row in rows]
    widths = [max(len(c), *(len(r[i]) for r in cells)) for i, c in enumerate(columns)]
    print("  ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True)))
    for r in cells:
        print("  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)))


ACCURACY_COLUMNS = [
    "sequence",
    "semantics",
    "gate",
    "tracked_fraction",
    "ape_trans_rmse_pct",
    "rpe_rot_rmse_deg",
    "velocity_err_std",
    "segments",
    "fps",
]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--kitti", action="store_true", help="../shared/data/kitti_excerpt/seq1 (pinhole)")
    parser.add_argument(
        "--cylinder",
        action="store_true",
        help="a PASS panorama on a cylinder through the real LF-VIO PAL calibration",
    )
    parser.add_argument("--cylinder-frames", type=int, default=300)
    parser.add_argument("--sequence", type=Path, nargs="*", default=[], help="sequence folders")
    parser.add_argument("--semantics", nargs="+", default=["none"], help="modes to run per sequence")
    parser.add_argument("--gates", nargs="+", default=["both"], help="gate parts for semantic modes")
    parser.add_argument("--speed", type=Path, nargs="*", default=[], help="sequences to time")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--preset", default="default", help="named configuration preset of every run")
    parser.add_argument("--config", type=Path, help="YAML overrides of every run (as semvo run --config)")
    args = parser.parse_args(argv)

    rows = []
    with tempfile.TemporaryDirectory(prefix="semvo-bench-") as tmp:
        tmp = Path(tmp)
        sequences = list(args.sequence)
        if args.kitti:
            from semvo.io.kitti import kitti_to_sequence

            sequences.append(kitti_to_sequence(SHARED_DATA / "kitti_excerpt" / "seq1", tmp / "kitti-seq1"))
        if args.cylinder:
            from semvo.sim.cylinder import write_cylinder_sequence

            print("rendering the real-texture cylinder sequence ...", file=sys.stderr)
            sequences.append(
                write_cylinder_sequence(
                    SHARED_DATA / "pass_panoramas" / "1027U_0.png",
                    SHARED_DATA / "pal_calib" / "lfvio_pal_mindvision.yaml",
                    tmp / "cylinder-1027U_0",
                    frames=args.cylinder_frames,
                )
            )
        for sequence in sequences:
            for semantics in args.semantics:
                for gate in args.gates if semantics != "none" else ["-"]:
                    out = tmp / "runs" / f"{Path(sequence).name}-{semantics}-{gate}"
                    summary = run_once(
                        Path(sequence),
                        semantics,
                        out,
                        gate if gate != "-" else "both",
                        args.preset,
                        args.config,
                    )
                    rows.append(
                        {"sequence": Path(sequence).name, "semantics": semantics, "gate": gate, **summary}
                    )
        if rows:
            print_table(rows, ACCURACY_COLUMNS)
        speed_rows = []
        for sequence in args.speed:
            fps = [
                run_once(
                    Path(sequence), "none", tmp / "speed" / str(i), "both", args.preset, args.config
                )["fps"]
                for i in range(args.repeats)
            ]
            speed_rows.append(
                {
                    "sequence": Path(sequence).name,
                    "fps_median": statistics.median(fps),
                    "fps_worst": min(fps),
                    "decode_only_fps": decode_rate(Path(sequence)),
                    "runs": args.repeats,
                }
            )
        if speed_rows:
            from eval.machine import machine_description

            print()
            extra = f"; config: {args.config}" if args.config else ""
            print(f"machine: {machine_description()}; preset: {args.preset}{extra}")
            print_table(speed_rows, ["sequence", "fps_median", "fps_worst", "decode_only_fps", "runs"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
