"""Runs over suites: `semvo compare` (with vs without semantics) and `semvo bench` (eval/RESULTS.md).

compare: every sequence is run without semantics and with each part of the semantic gate
(consistency only, class policy only, both), once per RANSAC seed, or existing run folders are
taken as they are; eval/ computes the metrics; DIR/report.md, DIR/metrics.json and
DIR/plots/*.png are written.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np

from eval.paired import format_change
from semvo.config import GATE_PARTS, OdometryConfig, SemanticsMode, make_config, with_semantics
from semvo.errors import SemvoError
from semvo.io import Sequence
from semvo.io.output import OutputError, make_folder
from semvo.runner import run_sequence
from semvo.semantics_source import label_reader

VARIANTS = ("none", *GATE_PARTS)
"""`none` (semantic gate off) and every gate variant of GATE_PARTS, in report order."""

REPORT_METRICS = [
    ("ape_trans_rmse_pct", "ATE %", "{:.3f}"),
    ("ape_trans_rmse", "ATE m", "{:.3f}"),
    ("velocity_err_std", "vel err std m/s", "{:.4f}"),
    ("velocity_std_x", "vel std x", "{:.4f}"),
    ("velocity_std_y", "vel std y", "{:.4f}"),
    ("jerk_rms", "jerk rms", "{:.3g}"),
    ("rpe_rot_rmse_deg", "RPE rot deg", "{:.4f}"),
    ("tracked_fraction", "tracked", "{:.3f}"),
    ("semantic_rejection_rate", "rejected", "{:.3f}"),
    ("fps", "fps", "{:.1f}"),
]
"""Columns of a `semvo compare` table for a sequence with ground truth: key, label, format."""

NO_GT_REPORT_METRICS = [
    ("relative_speed_std", "speed std / mean speed", "{:.4f}"),
    ("relative_velocity_std_x", "vel std x / mean speed", "{:.4f}"),
    ("relative_velocity_std_y", "vel std y / mean speed", "{:.4f}"),
    ("relative_jerk_rms", "jerk rms / mean speed (1/s^2)", "{:.3g}"),
    ("angular_velocity_jitter_deg_s", "angular speed std deg/s", "{:.3f}"),
    ("tracked_fraction", "tracked", "{:.3f}"),
    ("semantic_rejection_rate", "rejected", "{:.3f}"),
    ("fps", "fps", "{:.1f}"),
]
"""Columns for a sequence without ground truth (a user's own recording): the DS-PASS paper's
smoothness figures, divided by the run's mean speed where they carry a length. A monocular run
has its own scale, set by its first baseline, so velocity figures in that scale would differ
between variants by the scale alone; the angular figure needs no scale."""


def variant_config(
    base: OdometryConfig,
    variant: str,
    mode: SemanticsMode,
    semantics_dir: str | None = None,
    labels_unfolded: bool = False,
):
    """`base` for one variant: `none` turns the gate off, the others use `mode` and their gate
    parts, with labels from `semantics_dir` (panoramas when `labels_unfolded`) for mode files."""
    if variant == "none":
        return with_semantics(base, SemanticsMode.NONE)
    return with_semantics(base, mode, variant, semantics_dir, labels_unfolded)


def _check_ransac_seeds(ransac_seeds: tuple[int, ...]) -> None:
    """SemvoError unless the RANSAC seeds are distinct and >= 0 (the odometry's `seed`)."""
    if not ransac_seeds or len(set(ransac_seeds)) != len(ransac_seeds) or min(ransac_seeds) < 0:
        raise SemvoError(f"--ransac-seeds: need distinct seeds >= 0, got {list(ransac_seeds)}")


def _is_run_folder(path: Path) -> bool:
    return (path / "summary.json").is_file() and (path / "trajectory.txt").is_file()


def _run_metrics(run_dir: Path, groundtruth: Path | None, summary: dict) -> dict:
    from eval.metrics import evaluate

    metrics = evaluate(
        run_dir / "trajectory.txt", groundtruth, align="sim3", rpe_delta="1f", stats_csv=run_dir / "stats.csv"
    )
    if metrics.get("velocity_std_xyz"):
        metrics["velocity_std_x"], metrics["velocity_std_y"], metrics["velocity_std_z"] = metrics[
            "velocity_std_xyz"
        ]
    speed = metrics.get("mean_speed")
    for key in ("speed_std", "velocity_std_x", "velocity_std_y", "jerk_rms"):
        value = metrics.get(key)
        metrics[f"relative_{key}"] = value / speed if value is not None and speed else None
    metrics["fps"] = summary.get("fps")
    metrics["run_dir"] = str(run_dir)
    return metrics


def _variant_and_seed_of(run_dir: Path) -> tuple[str, int]:
    """The gate variant and the RANSAC seed a run folder was made with (its config.yaml)."""
    import yaml

    config = yaml.safe_load((run_dir / "config.yaml").read_text())
    seed = int(config.get("seed", 0))
    semantics = config["semantics"]
    if semantics["mode"] == "none":
        return "none", seed
    parts = (semantics["gate"]["consistency"], semantics["gate"]["class_policy"])
    return next((name for name, gate_parts in GATE_PARTS.items() if gate_parts == parts), "none"), seed


def run_folder_name(sequence_name: str, variant: str, ransac_seed: int) -> str:
    """`NAME-VARIANT` for RANSAC seed 0, `NAME-VARIANT-ransacS` for another seed S."""
    return f"{sequence_name}-{variant}" + (f"-ransac{ransac_seed}" if ransac_seed else "")


def _averaged_runs(by_seed: dict[int, dict]) -> dict:
    """One variant's metrics over its runs (`by_seed`: {RANSAC seed: metrics}): every report and
    paired figure averaged over the seeds (None when a seed lacks it), `run_dir` of the lowest
    seed (the one plotted), and `ransac_seeds` / `runs` holding each run's own figures."""
    seeds = sorted(by_seed)
    keys = {key for key, _, _ in (*REPORT_METRICS, *NO_GT_REPORT_METRICS)}
    keys |= {key for key, _ in (*PAIRED_METRICS, *NO_GT_PAIRED_METRICS)}
    averaged = {}
    for key in sorted(keys):
        values = [by_seed[seed].get(key) for seed in seeds]
        averaged[key] = None if any(v is None for v in values) else float(np.mean(values))
    averaged["run_dir"] = by_seed[seeds[0]].get("run_dir")
    averaged["ransac_seeds"] = seeds
    averaged["runs"] = {str(seed): by_seed[seed] for seed in seeds}
    return averaged


COMPARE_RANSAC_SEEDS = (0, 1)
"""`semvo compare` runs every variant with each of these RANSAC seeds by default: the change
that the seed alone makes to `none` is the yardstick of every other change in the report."""


def compare(
    inputs: list[Path],
    out_dir: Path,
    mode: SemanticsMode = SemanticsMode.GT,
    preset: str = "default",
    semantics_dir: str | None = None,
    quiet: bool = False,
    ransac_seeds: tuple[int, ...] = COMPARE_RANSAC_SEEDS,
    labels_unfolded: bool = False,
) -> dict:
    """Run (or collect) the variants of every input, each once per RANSAC seed (the odometry's
    `seed`; collected run folders keep the seed they ran with); write report.md, metrics.json
    and plots. A sequence's figures are averaged over its seeds."""
    from eval.plots import plot_comparison, plot_speed_profiles

    _check_ransac_seeds(ransac_seeds)
    base = make_config(preset)
    to_run_paths = [Path(p) for p in inputs if not _is_run_folder(Path(p))]
    gated = variant_config(base, "both", mode, semantics_dir, labels_unfolded).semantics
    for path in to_run_paths:  # every input and its labels are checked before hours of runs
        label_reader(Sequence(path), gated)
    out_dir = make_folder(out_dir)
    by_seed: dict[str, dict[str, dict[int, dict]]] = {}  # sequence -> variant -> seed -> metrics
    groundtruths: dict[str, Path] = {}
    to_run, done = len(VARIANTS) * len(ransac_seeds) * len(to_run_paths), 0
    for path in inputs:
        path = Path(path)
        if _is_run_folder(path):
            summary = json.loads((path / "summary.json").read_text())
            sequence_path = Path(summary["sequence"])
            name = Sequence(sequence_path).name if sequence_path.is_dir() else sequence_path.name
            groundtruth = sequence_path / "groundtruth.txt"
            groundtruths[name] = groundtruth
            variant, seed = _variant_and_seed_of(path)
            by_seed.setdefault(name, {}).setdefault(variant, {})[seed] = _run_metrics(
                path, groundtruth if groundtruth.is_file() else None, summary
            )
            continue
        sequence = Sequence(path)
        # Without ground truth (a user's own recording) the report compares smoothness only.
        groundtruths[sequence.name] = sequence.path / "groundtruth.txt" if sequence.groundtruth else None
        for variant in VARIANTS:
            config = variant_config(base, variant, mode, semantics_dir, labels_unfolded)
            for seed in ransac_seeds:
                run_dir = out_dir / "runs" / run_folder_name(sequence.name, variant, seed)
                done += 1
                label = f"[{done}/{to_run}] {sequence.name} {variant} seed {seed}"
                summary = run_sequence(sequence, dataclasses.replace(config, seed=seed), run_dir, quiet=quiet,
                                       progress_label=label)
                by_seed.setdefault(sequence.name, {}).setdefault(variant, {})[seed] = _run_metrics(
                    run_dir, groundtruths[sequence.name], summary
                )
    results = {
        name: {variant: _averaged_runs(runs[variant]) for variant in sorted(runs, key=VARIANTS.index)}
        for name, runs in by_seed.items()
    }
    plotted: dict[str, list[str]] = {}  # sequence -> the plots written for it
    for name, runs in results.items():
        if "none" not in runs or "both" not in runs:
            continue
        estimates = {
            "without semantics": Path(runs["none"]["run_dir"]) / "trajectory.txt",
            "with semantics": Path(runs["both"]["run_dir"]) / "trajectory.txt",
        }
        if groundtruths[name] and groundtruths[name].is_file():
            plot_comparison(groundtruths[name], estimates, out_dir / "plots", name)
            plotted[name] = ["topview", "velocity", "error"]
        else:
            plot_speed_profiles(estimates, out_dir / "plots", name)
            plotted[name] = ["speed"]
    means = _means(results)
    (out_dir / "metrics.json").write_text(json.dumps({"sequences": results, "mean": means}, indent=2) + "\n")
    (out_dir / "report.md").write_text(format_report(results, means, mode, plotted))
    return {"sequences": results, "mean": means}


def _means(results: dict[str, dict[str, dict]]) -> dict[str, dict]:
    variants = sorted({v for runs in results.values() for v in runs}, key=VARIANTS.index)
    means = {}
    for variant in variants:
        means[variant] = {}
        for key, _, _ in (*REPORT_METRICS, *NO_GT_REPORT_METRICS):
            values = [runs[variant].get(key) for runs in results.values() if variant in runs]
            values = [v for v in values if v is not None]
            means[variant][key] = float(np.mean(values)) if values else None
    return means


def _cell(value, fmt: str) -> str:
    return "n/a" if value is None else fmt.format(value)


def _change(with_value, without_value) -> str:
    if with_value is None or without_value in (None, 0):
        return "n/a"
    return f"{100 * (with_value - without_value) / without_value:+.1f}%"


def _has_groundtruth(runs: dict[str, dict]) -> bool:
    """Whether the runs (of one sequence, or means) were measured against ground truth."""
    return any(metrics.get("ape_trans_rmse_pct") is not None for metrics in runs.values())


def _table(runs: dict[str, dict]) -> list[str]:
    columns = REPORT_METRICS if _has_groundtruth(runs) else NO_GT_REPORT_METRICS
    lines = [
        "| variant | " + " | ".join(label for _, label, _ in columns) + " |",
        "|---" * (len(columns) + 1) + "|",
    ]
    for variant, metrics in runs.items():
        lines.append(f"| {variant} | " + " | ".join(_cell(metrics.get(k), f) for k, _, f in columns) + " |")
    if "none" in runs:
        for variant in [v for v in runs if v != "none"]:
            lines.append(
                f"| change {variant} vs none | "
                + " | ".join(_change(runs[variant].get(k), runs["none"].get(k)) for k, _, _ in columns)
                + " |"
            )
        lines += _chance_rows(runs["none"], columns)
    return lines


def _chance_rows(none: dict, columns: list[tuple[str, str, str]]) -> list[str]:
    """Rows `chance: none seed S vs seed S0`: what the RANSAC seed alone changes, from the
    per-seed figures of the `none` runs (none when it ran with one seed only)."""
    runs = none.get("runs", {})
    seeds = sorted(runs, key=int)
    rows = []
    for other in seeds[1:]:
        cells = [_change(runs[other].get(k), runs[seeds[0]].get(k)) for k, _, _ in columns]
        rows.append(f"| chance: none seed {other} vs seed {seeds[0]} | " + " | ".join(cells) + " |")
    return rows


def format_report(
    results: dict, means: dict, mode: SemanticsMode, plotted: dict[str, list[str]]
) -> str:
    """report.md of `semvo compare`; `plotted`: {sequence: the kinds of plots written for it}."""
    seeds = sorted({int(seed) for runs in results.values() for metrics in runs.values()
                    for seed in metrics.get("runs", {})})
    lines = [
        "# semvo compare: with vs without semantics",
        "",
        f"Semantics source: `{mode.value}`. Variants: `none` (gate off), `consistency` (label consistency "
        "across frames only), `policy` (class policy only: dynamic classes and sky dropped), `both`.",
    ]
    if any(_has_groundtruth(runs) for runs in results.values()):
        lines.append(
            "Accuracy: Sim3-aligned ATE RMSE (% of the ground-truth path length); velocity error std = "
            "std over time of |v_est - v_gt| after the alignment; velocity std per axis as in the DS-PASS "
            "paper."
        )
    if not all(_has_groundtruth(runs) for runs in results.values()):
        lines.append(
            "Without ground truth (a recording of your own) only smoothness is compared: the spread of "
            "the speed and of the velocity per axis and the jerk, each divided by the run's mean speed "
            "(every monocular run has its own scale), and the spread of the angular speed. On a run "
            "at a steady speed and turn rate, lower is smoother; they say nothing about drift."
        )
    if len(seeds) > 1:
        lines.append(
            f"Every variant ran with RANSAC seeds {', '.join(map(str, seeds))}; its figures are their mean. "
            "The `chance` rows give what changing the seed alone does to `none`: a change between "
            "variants no larger than that says nothing about the variants."
        )
    else:
        lines.append(
            "Every variant ran once: a change between variants may be chance (the odometry's "
            "RANSAC draws alone can move ATE by tens of percent); `--ransac-seeds 0 1` measures that."
        )
    lines.append("")
    for name, runs in results.items():
        lines += [f"## {name}", ""] + _table(runs) + [""]
        if plotted.get(name):
            lines += [" ".join(f"![{kind}](plots/{name}_{kind}.png)" for kind in plotted[name]), ""]
    if len(results) >= 2:
        lines += [f"## Mean over {len(results)} sequences", ""] + _table(means) + [""]
        lines += _paired_table(results)
    return "\n".join(lines)


PAIRED_METRICS = [("ape_trans_rmse_pct", "ATE %"), ("velocity_err_std", "vel err std m/s")]
NO_GT_PAIRED_METRICS = [("relative_speed_std", "speed std / mean speed"),
                        ("angular_velocity_jitter_deg_s", "angular speed std deg/s")]


def _paired_table(results: dict[str, dict[str, dict]]) -> list[str]:
    """Each variant's change of the mean against none over the sequences that ran both, with
    its 90% paired bootstrap interval: how far the mean's change can be trusted. Over the
    sequences with ground truth by accuracy; when none has it, by smoothness."""
    with_groundtruth = {name: runs for name, runs in results.items() if _has_groundtruth(runs)}
    if with_groundtruth:
        results, columns = with_groundtruth, PAIRED_METRICS
    else:
        columns = NO_GT_PAIRED_METRICS
    lines = [
        "Change of the mean against `none`, with its 90% paired bootstrap interval over the sequences "
        "(`eval.paired`; with few sequences it is too narrow, so read it as the least uncertainty):",
        "",
        "| variant | " + " | ".join(label for _, label in columns) + " |",
        "|---" * (len(columns) + 1) + "|",
    ]
    variants = sorted({v for runs in results.values() for v in runs} - {"none"}, key=VARIANTS.index)
    for variant in variants:
        cells = [_paired_change(results, variant, key) for key, _ in columns]
        lines.append(f"| {variant} | " + " | ".join(cells) + " |")
    # The same for `none` run with another RANSAC seed: the change chance alone makes.
    none_runs = {name: runs["none"].get("runs", {}) for name, runs in results.items() if "none" in runs}
    seeds = sorted({seed for per_seed in none_runs.values() for seed in per_seed}, key=int)
    for other, cells in _paired_chance(none_runs, seeds, columns):
        lines.append(f"| chance: none seed {other} vs seed {seeds[0]} | " + " | ".join(cells) + " |")
    return lines + [""]


def _paired_chance(
    none_by_seed: dict[str, dict], seeds: list, columns: list[tuple[str, str]] = PAIRED_METRICS
) -> list[tuple[object, list[str]]]:
    """For each of `seeds` after the first: (that seed, the change of the mean of `none` run with
    it against the first seed, per `columns` (key, label), with its paired interval over the
    sequences of `none_by_seed` ({sequence: {seed: metrics}}) that ran both seeds)."""
    changes = []
    for other in seeds[1:]:
        chance = {name: {"none": per_seed[seeds[0]], "other": per_seed[other]}
                  for name, per_seed in none_by_seed.items() if seeds[0] in per_seed and other in per_seed}
        changes.append((other, [_paired_change(chance, "other", key) for key, _ in columns]))
    return changes


def git_commit(repo: Path) -> str:
    try:
        return subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def today() -> str:
    return time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())


def machine_description() -> str:
    """The CPU model, core count and the versions of the libraries that set the speed, e.g.
    "AMD EPYC, 2 cores; Python 3.11.7, numpy 2.4.6, OpenCV 5.1.0, gtsam 4.3.0": frames/s
    figures are comparable only between runs on the same description."""
    import importlib.metadata
    import platform

    import cv2

    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            names = [line.split(":", 1)[1].strip() for line in cpuinfo if line.startswith("model name")]
        model = names[0] if names else model
    except OSError:
        pass
    return (f"{model}, {os.cpu_count()} cores; Python {platform.python_version()}, numpy {np.__version__}, "
            f"OpenCV {cv2.__version__}, gtsam {importlib.metadata.version('gtsam')}")


BENCH_RANSAC_SEEDS = (0, 1)
"""`semvo bench` runs every configuration with each of these RANSAC seeds. On 18 simulated
campus-dynamic seeds a change of the RANSAC seed alone moved the mean ATE by 39%
(eval/STUDIES.md): one run per sequence cannot tell variants apart in ATE."""

MIN_TRACKED_FRACTION = 0.95
"""Accuracy counts only with at least this fraction of frames tracked (lost frames count against a run)."""

BENCH_COLUMNS = [
    ("tracked_fraction", "tracked", "{:.3f}"),
    ("ape_trans_rmse_pct", "ATE %", "{:.3f}"),
    ("velocity_err_std", "vel err std m/s", "{:.4f}"),
    ("rpe_rot_rmse_deg", "RPE rot deg/frame", "{:.4f}"),
    ("segments", "segments", "{}"),
    ("fps", "fps", "{:.1f}"),
]


def _suite_sequences(cache: Path, frames: int | None, quiet: bool) -> list[tuple[Path, bool]]:
    """(sequence folder, has dynamic agents) of the simulator's benchmark suite, rendered once."""
    from tqdm import tqdm

    from semvo.sim.scenarios import BENCHMARK_SUITE, get_scenario
    from semvo.sim.simulate import simulate_sequence

    sequences = []
    for name, seed in BENCHMARK_SUITE:
        scenario = get_scenario(name)
        count = frames or scenario.frames
        folder = cache / f"{name}-{seed}-{count}"
        if not (folder / "groundtruth.txt").is_file() or len(Sequence(folder)) != count:
            if folder.exists():
                import shutil

                shutil.rmtree(folder)
            simulate_sequence(
                scenario,
                folder,
                count,
                seed,
                scenario.resolution,
                progress=lambda it, n=name: tqdm(it, desc=f"simulate {n}", disable=quiet, leave=False),
            )
        sequences.append((folder, name != "campus-static"))
    return sequences


def bench(
    results_path: Path,
    cache: Path,
    frames: int | None = None,
    shared_data: Path | None = None,
    quiet: bool = False,
    ransac_seeds: tuple[int, ...] = BENCH_RANSAC_SEEDS,
) -> str:
    """Run the benchmark suite (simulated, KITTI excerpt, real-texture cylinder when shared data
    is there) with and without semantics, every run once per RANSAC seed (the odometry's
    `seed`); write `results_path` (markdown) and return it."""
    _check_ransac_seeds(ransac_seeds)
    if frames is not None and frames < 1:
        raise SemvoError(f"--frames must be at least 1, got {frames}")
    # Before the hours of running, not after: where the results go must be writable.
    results_path = Path(results_path)
    make_folder(results_path.parent)
    if results_path.is_dir():
        raise OutputError(f"{results_path}: is a folder; the results need a file name (e.g. RESULTS.md)")
    cache = make_folder(cache)
    runs_root = cache / "runs"
    base = make_config()
    entries = [(folder, dynamic, "gt") for folder, dynamic in _suite_sequences(cache, frames, quiet)]
    if shared_data is not None and (shared_data / "kitti_excerpt" / "seq1").is_dir():
        from semvo.io.kitti import kitti_to_sequence

        entries.append(
            (kitti_to_sequence(shared_data / "kitti_excerpt" / "seq1", cache / "kitti-seq1"), False, None)
        )
        folder = cache / "cylinder-1027U_0"
        if not (folder / "groundtruth.txt").is_file():
            from semvo.sim.cylinder import write_cylinder_sequence

            write_cylinder_sequence(
                shared_data / "pass_panoramas" / "1027U_0.png",
                shared_data / "pal_calib" / "lfvio_pal_mindvision.yaml",
                folder,
                frames=300,
            )
        entries.append((folder, False, None))
    rows = []
    plan = [(folder, dynamic, ["none"] + (["consistency", "policy", "both"] if dynamic else
                                          ["both"] if semantics else []))
            for folder, dynamic, semantics in entries]
    to_run, done = len(ransac_seeds) * sum(len(variants) for _, _, variants in plan), 0
    for folder, dynamic, variants in plan:
        sequence = Sequence(folder)
        for variant in variants:
            config = variant_config(base, variant, SemanticsMode.GT)
            for ransac_seed in ransac_seeds:
                config = dataclasses.replace(config, seed=ransac_seed)
                run_dir = runs_root / run_folder_name(folder.name, variant, ransac_seed)
                done += 1
                summary = run_sequence(sequence, config, run_dir, quiet=quiet,
                                       progress_label=f"[{done}/{to_run}] {folder.name} {variant} "
                                                      f"seed {ransac_seed}")
                rows.append({**summary, "sequence": folder.name, "variant": variant, "dynamic": dynamic,
                             "ransac_seed": ransac_seed})
    text = format_results(rows)
    try:
        results_path.write_text(text)
    except OSError as exc:
        raise OutputError(f"{results_path}: cannot write the results ({exc.strerror}); every run's "
                          f"summary.json is kept under {runs_root}") from exc
    return text


def format_results(rows: list[dict]) -> str:
    """The markdown of eval/RESULTS.md from the runs' `rows` (summary.json figures with
    sequence, variant, dynamic and ransac_seed, 0 where absent): every run, then the means over
    the sequences with moving agents, each sequence's figures first averaged over its RANSAC
    seeds, and with 2 or more seeds the change that chance alone makes (`none` against `none`)."""
    repo = Path(__file__).resolve().parents[1]
    seeds = sorted({row.get("ransac_seed", 0) for row in rows})
    lines = [
        "# semvo benchmark results",
        "",
        f"Run {today()} at commit `{git_commit(repo)}` by `semvo bench`, on this project's CI-sized "
        f"machine ({machine_description()}; no GPU). Accuracy: Sim3-aligned ATE RMSE in % of the "
        "ground-truth path length; velocity error std = std over time of |v_est - v_gt|; `none` = "
        "semantic gate off, `consistency` / `policy` = one part of the gate, `both` = the whole gate, "
        "labels from the sequence's ground-truth semantics. "
        f"Every configuration ran with RANSAC seed{'s' if len(seeds) > 1 else ''} "
        f"{', '.join(map(str, seeds))}.",
        "",
        "| sequence | variant | RANSAC seed | " + " | ".join(label for _, label, _ in BENCH_COLUMNS) + " |",
        "|---|---|---|" + "---|" * len(BENCH_COLUMNS),
    ]
    for row in rows:
        lines.append(
            f"| {row['sequence']} | {row['variant']} | {row.get('ransac_seed', 0)} | "
            + " | ".join(_cell(row.get(key), fmt) for key, _, fmt in BENCH_COLUMNS)
            + " |"
        )
    failed = sorted(
        {row["sequence"] for row in rows if (row.get("tracked_fraction") or 0) < MIN_TRACKED_FRACTION}
    )
    dynamic = [row for row in rows if row["dynamic"] and row["sequence"] not in failed]
    if failed:
        lines += [
            "",
            f"Tracked fewer than {MIN_TRACKED_FRACTION:.0%} of the frames in some variant, so left out "
            f"of the mean below (their accuracy figures are not comparable): {', '.join(failed)}.",
        ]
    if dynamic:
        lines += [
            "",
            "Mean over the sequences with moving agents"
            + (" (each sequence's figures first averaged over its RANSAC seeds)" if len(seeds) > 1 else "")
            + ":",
            "",
            "| variant | ATE % | vel err std m/s | change in ATE vs none | change in vel err std vs none |",
            "|---|---|---|---|---|",
        ]
        by_sequence = _averaged_over_seeds(dynamic)
        for variant in ("none", "consistency", "policy", "both"):
            picked = [runs[variant] for runs in by_sequence.values() if variant in runs]
            if not picked:
                continue
            cells = [
                f"{np.mean([row.get(key) if row.get(key) is not None else np.nan for row in picked]):{fmt}}"
                for key, fmt in (("ape_trans_rmse_pct", ".3f"), ("velocity_err_std", ".4f"))
            ] + [_paired_change(by_sequence, variant, key) for key, _ in PAIRED_METRICS]
            lines.append(f"| {variant} | " + " | ".join(cells) + " |")
        reference = [runs for runs in by_sequence.values() if "none" in runs]
        if len(reference) >= 2:
            lines += [
                "",
                f"Changes: of the mean over the {len(reference)} sequences, with the 90% paired bootstrap "
                "interval over them (`eval.paired`; with this few it is too narrow, so read it as the "
                "least uncertainty there is).",
            ]
        for other, cells in _paired_chance(_none_by_seed(dynamic), seeds):
            lines += [
                "",
                f"Chance alone: `none` with RANSAC seed {other} against seed {seeds[0]} changes the mean ATE "
                f"by {cells[0]} and the mean velocity error std by {cells[1]}; differences between variants "
                "within that say nothing.",
            ]
    return "\n".join(lines) + "\n"


def _averaged_over_seeds(rows: list[dict]) -> dict[str, dict[str, dict]]:
    """{sequence: {variant: figures}}: the paired metrics of `rows` averaged over the RANSAC
    seeds of each sequence and variant (None when a seed's figure is missing)."""
    grouped: dict[str, dict[str, list[dict]]] = {}
    for row in rows:
        grouped.setdefault(row["sequence"], {}).setdefault(row["variant"], []).append(row)
    averaged: dict[str, dict[str, dict]] = {}
    for sequence, variants in grouped.items():
        for variant, runs in variants.items():
            figures = {}
            for key, _ in PAIRED_METRICS:
                values = [run.get(key) for run in runs]
                figures[key] = None if any(v is None for v in values) else float(np.mean(values))
            averaged.setdefault(sequence, {})[variant] = figures
    return averaged


def _none_by_seed(rows: list[dict]) -> dict[str, dict[int, dict]]:
    """{sequence: {RANSAC seed: row}} of the `none` runs in `rows`."""
    runs: dict[str, dict[int, dict]] = {}
    for row in rows:
        if row["variant"] == "none":
            runs.setdefault(row["sequence"], {})[row.get("ransac_seed", 0)] = row
    return runs


def _paired_change(results: dict[str, dict[str, dict]], variant: str, key: str) -> str:
    """'+1.7% [-20%, +31%]': the change of `variant`'s mean `key` against none's over the
    sequences of `results` ({sequence: {variant: metrics}}) that ran both, with its paired
    interval from 2 pairs on; n/a when a figure is missing or none's mean is not positive."""
    paired = [runs for runs in results.values() if variant in runs and "none" in runs]
    values = [runs[variant].get(key) for runs in paired]
    reference = [runs["none"].get(key) for runs in paired]
    if not values or any(v is None or not np.isfinite(v) for v in [*values, *reference]):
        return "n/a"
    if not np.mean(reference) > 0:
        return "n/a"
    return format_change(values, reference, digits=1)
