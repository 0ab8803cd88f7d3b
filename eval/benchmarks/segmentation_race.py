"""CamVid race: networks trained from scratch with one recipe and one budget, scored on CamVid val.

Each (network, seed) is a run of `python -m segmentation.train` (11 classes, void ignored; AdamW,
cosine over the budget, batch 8, 480x352 crops, bf16); by default all runs go side by side, as
processes started together, so that they share whatever else loads the machine. The budget is either
minutes of training (--minutes: a race decided by images per second as much as by the network) or
steps (--steps: the same data and steps for each). Prints a markdown table (mean and std over seeds
where there are several) with per-class IoU; the run folders stay in --out.

    python eval/benchmarks/segmentation_race.py --minutes 10 --threads 1 --out runs/race
    python eval/benchmarks/segmentation_race.py --models swiftnet swaftnet --steps 100 --out runs/steps
    python eval/benchmarks/segmentation_race.py --minutes 10 --seeds 0 1 --collect runs/race runs/race-seed1
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
CAMVID = REPO_ROOT.parent / "shared" / "data" / "camvid"


def training_command(args: argparse.Namespace, model: str, seed: int, run_dir: Path) -> list[str]:
    source = f"camvid:{args.camvid}"
    command = [
        sys.executable,
        "-m",
        "segmentation.train",
        str(run_dir),
        "--model",
        model,
        "--classes",
        "camvid",
        "--train",
        source,
        "--val",
        source,
        "--seed",
        str(seed),
        "--threads",
        str(args.threads),
        "--batch",
        "8",
        "--crop",
        "480x352",
        "--lr",
        "1e-3",
        "--schedule",
        "cosine",
        "--augment",
        args.augment,
        "--no-progress",
    ]
    if args.minutes:
        command += ["--max-minutes", str(args.minutes)]
    if args.steps:
        command += ["--steps", str(args.steps)]
    if args.channels_last:
        command.append("--channels-last")
    return command


def run_all(args: argparse.Namespace) -> dict[tuple[str, int], dict]:
    """Start every (model, seed) run (side by side unless --one-at-a-time); their metrics.json."""
    jobs = [(model, seed) for seed in args.seeds for model in args.models]
    environment = {**os.environ, "OMP_NUM_THREADS": str(args.threads), "PYTHONPATH": str(REPO_ROOT)}
    running = []
    for model, seed in jobs:
        run_dir = args.out / f"{model}-seed{seed}"
        log = open(args.out / f"{model}-seed{seed}.log", "w")
        process = subprocess.Popen(
            training_command(args, model, seed, run_dir),
            stdout=log,
            stderr=subprocess.STDOUT,
            env=environment,
            cwd=REPO_ROOT,
        )
        running.append((model, seed, run_dir, process, log))
        if args.one_at_a_time:
            process.wait()
    results = {}
    for model, seed, run_dir, process, log in running:
        if process.wait() != 0:
            sys.exit(f"{model} seed {seed} failed: see {log.name}")
        log.close()
        results[model, seed] = json.loads((run_dir / "metrics.json").read_text())
    return results


def collect(args: argparse.Namespace) -> dict[tuple[str, int], dict]:
    """The metrics.json of each (model, seed) run found in the --collect folders."""
    results = {}
    for folder in args.collect:
        for model in args.models:
            for seed in args.seeds:
                path = folder / f"{model}-seed{seed}" / "metrics.json"
                if path.is_file():
                    results[model, seed] = json.loads(path.read_text())
    missing = [f"{m} seed {s}" for m in args.models for s in args.seeds if (m, s) not in results]
    if missing:
        sys.exit(f"no finished run of {', '.join(missing)} in {', '.join(map(str, args.collect))}")
    return results


def spread(values: list[float], scale: float = 1.0, digits: int = 1) -> str:
    """'mean' or 'mean +- std' of the values times `scale`."""
    scaled = [scale * v for v in values]
    text = f"{statistics.fmean(scaled):.{digits}f}"
    return text + (f" ± {statistics.stdev(scaled):.{digits}f}" if len(scaled) > 1 else "")


def report(results: dict[tuple[str, int], dict], args: argparse.Namespace, load_before: float | None) -> str:
    budget = f"{args.minutes} min of training" if args.minutes else f"{args.steps} steps"
    lines = [
        f"CamVid train -> val (101 images), 11 classes, void ignored; budget {budget} per run, "
        f"{args.threads} thread(s), seeds {', '.join(map(str, args.seeds))}, augmentation {args.augment}, "
        f"{'one at a time' if args.one_at_a_time else 'side by side'}; "
        + (f"load average before: {load_before:.2f}" if load_before is not None else "collected runs"),
        "",
        "| network | val mIoU % | images seen | epochs | steps | training images/s | pixel acc % |",
        "|---|---|---|---|---|---|---|",
    ]
    class_names = None
    for model in args.models:
        runs = [results[model, seed] for seed in args.seeds]
        class_names = list(runs[0]["iou"])
        lines.append(
            f"| {model} | {spread([r['mean_iou'] for r in runs], 100)} | "
            f"{spread([r['images'] for r in runs], digits=0)} | "
            f"{spread([r['epochs'] for r in runs], digits=2)} | "
            f"{spread([r['step'] for r in runs], digits=0)} | "
            f"{spread([r['images_per_s'] for r in runs], digits=2)} | "
            f"{spread([r['pixel_accuracy'] for r in runs], 100)} |"
        )
    lines += ["", "| network | " + " | ".join(class_names) + " |", "|---|" + "---|" * len(class_names)]
    for model in args.models:
        runs = [results[model, seed] for seed in args.seeds]
        cells = [spread([r["iou"][c] or 0.0 for r in runs], 100) for c in class_names]
        lines.append(f"| {model} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--camvid", type=Path, default=CAMVID, help="CamVid folder (default ../shared/data/camvid)"
    )
    parser.add_argument("--models", nargs="+", default=["unet-r18", "swaftnet"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    budget = parser.add_mutually_exclusive_group(required=True)
    budget.add_argument("--minutes", type=float, help="training minutes per run")
    budget.add_argument("--steps", type=int, help="training steps per run")
    parser.add_argument("--threads", type=int, default=1, help="torch threads per run (default 1)")
    parser.add_argument(
        "--augment",
        default="plain",
        choices=("plain", "dspass"),
        help="plain (the peer's crop + flip, default) or dspass",
    )
    parser.add_argument("--channels-last", action="store_true", help="train in NHWC layout")
    parser.add_argument("--one-at-a-time", action="store_true", help="run the trainings one after another")
    parser.add_argument("--out", type=Path, help="folder for the runs (must not exist)")
    parser.add_argument(
        "--collect",
        nargs="+",
        type=Path,
        metavar="DIR",
        help="train nothing: tabulate the finished MODEL-seedN runs of these earlier --out folders",
    )
    args = parser.parse_args()
    if args.collect:
        print(report(collect(args), args, None))
        return 0
    if args.out is None:
        sys.exit("give --out (or --collect)")
    if not args.camvid.is_dir():
        sys.exit(f"{args.camvid}: no such folder (CamVid: give --camvid)")
    args.out.mkdir(parents=True, exist_ok=False)
    load_before = os.getloadavg()[0]
    start = time.perf_counter()
    results = run_all(args)
    text = report(results, args, load_before)
    minutes = (time.perf_counter() - start) / 60
    text += f"\n\nwall time {minutes:.1f} min; load average after: {os.getloadavg()[0]:.2f}"
    (args.out / "report.md").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
