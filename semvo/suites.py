"""Runs over suites: `semvo compare` (with vs without semantics) and `semvo bench` (eval/RESULTS.md).

Both run one loop (`run_suite`) over (sequence, variant, RANSAC seed) and hand the run folders'
figures to eval/, which writes the reports.

compare: every sequence is run without semantics and with each part of the semantic gate
(consistency only, class policy only, both), once per RANSAC seed, or existing run folders are
taken as they are; eval/ computes the metrics; DIR/report.md, DIR/metrics.json and
DIR/plots/*.png are written. Sequences with motion/ masks also get the dose-response table
(eval/dose_response.py): the gate's change against each sequence's moving share.

bench: the default suite (eval/RESULTS.md), or `--suite dynamic`, the dose-response suite:
campus-dynamic at 0, 1, 2 and 4 times its agents and campus-crowd over several world seeds,
without semantics and with each variant of GATED_VARIANTS, for the change of ATE and of velocity
error std against the moving share of the view.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from eval.compare_report import format_compare_report
from eval.errors import EvalError
from eval.files import write_text_atomically
from eval.results_report import format_results
from eval.suite import averaged_over_seeds, mean_over_sequences, run_figures
from semvo.config import GATE_PARTS, OdometryConfig, SemanticsMode, make_config, with_semantics
from semvo.errors import SemvoError, SequenceError
from semvo.io import Sequence
from semvo.io.motion import MOTION_DIR, moving_share
from semvo.io.output import OutputError, make_folder
from semvo.runner import RunResult, evaluate_run, run_and_evaluate
from semvo.semantics_source import label_reader

NO_GATE = "none"
"""The variant with the semantic gate off: the reference of every change in the reports."""
WHOLE_GATE = "both"
"""The variant with the whole gate (label consistency and class policy)."""

VARIANTS = (NO_GATE, *GATE_PARTS)
"""`none` (semantic gate off) and every gate variant of GATE_PARTS, in report order."""

WITH_AND_WITHOUT = (NO_GATE, WHOLE_GATE)
"""The variants that `semvo bench` runs on a sequence without moving agents."""

GATED_VARIANTS = (WHOLE_GATE,)
"""The gated variants that the dose-response reports set against `none` (`semvo bench --suite
dynamic` runs them; `semvo compare` reports those of them it ran)."""

COMPARE_RANSAC_SEEDS = (0, 1)
"""`semvo compare` runs every variant with each of these RANSAC seeds by default: the change
that the seed alone makes to `none` is the yardstick of every other change in the report."""

BENCH_RANSAC_SEEDS = (0, 1)
"""`semvo bench` runs every configuration with each of these RANSAC seeds. On 18 simulated
campus-dynamic seeds a change of the RANSAC seed alone moved the mean ATE by 39%
(eval/STUDIES.md): one run per sequence cannot tell variants apart in ATE."""


def variant_config(
    base: OdometryConfig,
    variant: str,
    mode: SemanticsMode,
    semantics_dir: str | None = None,
    labels_unfolded: bool = False,
):
    """`base` for one variant: `none` turns the gate off, the others use `mode` and their gate
    parts, with labels from `semantics_dir` (panoramas when `labels_unfolded`) for mode files."""
    if variant == NO_GATE:
        return with_semantics(base, SemanticsMode.NONE)
    return with_semantics(base, mode, variant, semantics_dir, labels_unfolded)


def file_name(sequence_name: str) -> str:
    """A sequence's name as a file name: `day1/rec` (see `distinguishing_names`) as `day1-rec`."""
    return sequence_name.replace("/", "-")


def run_folder_name(sequence_name: str, variant: str, ransac_seed: int) -> str:
    """`NAME-VARIANT` for RANSAC seed 0, `NAME-VARIANT-ransacS` for another seed S (NAME as a
    file name, `file_name`)."""
    return f"{file_name(sequence_name)}-{variant}" + (f"-ransac{ransac_seed}" if ransac_seed else "")


def distinguishing_names(paths: list[Path], names: list[str]) -> list[str]:
    """Each sequence's name in a suite's report and run folders: its own name (meta.yaml's, or
    its folder's) where no other sequence has it, else the shortest end of its path that no
    other path of that name ends with (`day1/rec` and `day2/rec`). `paths`: distinct, absolute."""
    distinct = []
    for path, name in zip(paths, names, strict=True):
        namesakes = [other for other, other_name in zip(paths, names, strict=True)
                     if other_name == name and other != path]
        if not namesakes:
            distinct.append(name)
            continue
        count = next(count for count in range(1, len(path.parts) + 1)
                     if all(other.parts[-count:] != path.parts[-count:] for other in namesakes))
        distinct.append(Path(*path.parts[-count:]).as_posix())
    return distinct


def _names_of_the_sequences(
    inputs: list[Path], sequences: dict[Path, Sequence], collected: dict[Path, CollectedRun]
) -> dict[Path, str]:
    """{sequence folder (absolute): its name in the report (`distinguishing_names`)} of every
    sequence that compare's `inputs` ran on or will run, in the order of the inputs."""
    names: dict[Path, str] = {}
    for path in inputs:
        if path in sequences:
            names.setdefault(sequences[path].path.resolve(), sequences[path].name)
        else:
            names.setdefault(collected[path].sequence_path, collected[path].name)
    return dict(zip(names, distinguishing_names(list(names), list(names.values())), strict=True))


def _check_given_once(sequence_folders: list[Path]) -> None:
    """SemvoError when a sequence folder is among the inputs twice (its runs would be one)."""
    seen: dict[Path, Path] = {}
    for folder in sequence_folders:
        if folder.resolve() in seen:
            raise SemvoError(f"{folder}: given twice (also as {seen[folder.resolve()]})")
        seen[folder.resolve()] = folder


@dataclass(frozen=True)
class SuiteEntry:
    """One sequence of a suite and the variants to run it with."""

    name: str
    """Names its run folders, progress bars and report rows."""
    sequence: Sequence
    variants: tuple[str, ...]


@dataclass(frozen=True)
class SuiteRun:
    """One finished run of a suite."""

    entry: SuiteEntry
    variant: str
    ransac_seed: int
    run_dir: Path
    result: RunResult


def run_suite(
    entries: list[SuiteEntry],
    base: OdometryConfig,
    ransac_seeds: tuple[int, ...],
    runs_root: Path,
    quiet: bool = False,
    mode: SemanticsMode = SemanticsMode.GT,
    semantics_dir: str | None = None,
    labels_unfolded: bool = False,
) -> Iterator[SuiteRun]:
    """Run every entry with each of its variants (`variant_config` of `base`, labels from `mode`)
    and each RANSAC seed, into runs_root/NAME-VARIANT[-ransacS] (replacing the run an earlier
    suite left there); yields each run as it ends."""
    to_run, done = len(ransac_seeds) * sum(len(entry.variants) for entry in entries), 0
    for entry in entries:
        for variant in entry.variants:
            config = variant_config(base, variant, mode, semantics_dir, labels_unfolded)
            for seed in ransac_seeds:
                run_dir = runs_root / run_folder_name(entry.name, variant, seed)
                done += 1
                # The suite owns its run folders: running it again replaces their runs.
                label = f"[{done}/{to_run}] {entry.name} {variant} seed {seed}"
                result = run_and_evaluate(entry.sequence, dataclasses.replace(config, seed=seed), run_dir,
                                          quiet=quiet, progress_label=label, overwrite=True)
                yield SuiteRun(entry, variant, seed, run_dir, result)


def _check_ransac_seeds(ransac_seeds: tuple[int, ...]) -> None:
    """SemvoError unless the RANSAC seeds are distinct and >= 0 (the odometry's `seed`)."""
    if not ransac_seeds or len(set(ransac_seeds)) != len(ransac_seeds) or min(ransac_seeds) < 0:
        raise SemvoError(f"--ransac-seeds: need distinct seeds >= 0, got {list(ransac_seeds)}")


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
    and plots. A sequence's figures are averaged over its seeds. Returns metrics.json's content:
    {"sequences": {sequence: {variant: figures}}, "mean": {variant: figures}}, each sequence by
    a name that tells it apart from the others (`distinguishing_names`), which also names its
    run folders in out_dir/runs/; with "moving_share": {sequence: {frames, mean, p10, max}} of
    the sequences with motion/ masks, which with two or more get the dose-response table."""
    from eval.plots import plot_comparison, plot_speed_profiles

    _check_ransac_seeds(ransac_seeds)
    base = make_config(preset)
    inputs = [Path(path) for path in inputs]
    _check_given_once([path for path in inputs if not _is_run_folder(path)])
    sequences = {path: Sequence(path) for path in inputs if not _is_run_folder(path)}
    gated = variant_config(base, WHOLE_GATE, mode, semantics_dir, labels_unfolded).semantics
    for sequence in sequences.values():  # every input and its labels are checked before hours of runs
        label_reader(sequence, gated)
    out_dir = make_folder(out_dir)
    collected = {path: _collected_run(path) for path in inputs if path not in sequences}
    label_of = _names_of_the_sequences(inputs, sequences, collected)
    # Read (and checked) before the runs too: a malformed mask is refused now, not hours later.
    shares = {label: moving_share(Sequence(path)) for path, label in label_of.items() if path.is_dir()
              and (path / MOTION_DIR).is_dir()}
    # sequence -> variant -> seed -> figures
    by_seed: dict[str, dict[str, dict[int, dict]]] = {label: {} for label in label_of.values()}
    groundtruths: dict[str, Path | None] = {}
    for run in collected.values():
        groundtruths[label_of[run.sequence_path]] = run.groundtruth
        by_seed[label_of[run.sequence_path]].setdefault(run.variant, {})[run.ransac_seed] = run.figures
    entries = []
    for sequence in sequences.values():
        label = label_of[sequence.path.resolve()]
        # Without ground truth (a user's own recording) the report compares smoothness only.
        groundtruths[label] = sequence.path / "groundtruth.txt" if sequence.groundtruth else None
        entries.append(SuiteEntry(label, sequence, VARIANTS))
    for run in run_suite(entries, base, ransac_seeds, out_dir / "runs", quiet, mode, semantics_dir,
                         labels_unfolded):
        figures = _run_figures(run.run_dir, groundtruths[run.entry.name], run.result)
        by_seed[run.entry.name].setdefault(run.variant, {})[run.ransac_seed] = figures
    results = {
        name: {variant: averaged_over_seeds(runs[variant]) for variant in sorted(runs, key=VARIANTS.index)}
        for name, runs in by_seed.items()
    }
    plotted: dict[str, dict[str, str]] = {}  # sequence -> kind of plot -> its file, from out_dir
    for name, runs in results.items():
        if not all(variant in runs and _all_evaluated(runs[variant]) for variant in (NO_GATE, WHOLE_GATE)):
            continue
        estimates = {
            "without semantics": Path(runs[NO_GATE]["run_dir"]) / "trajectory.txt",
            "with semantics": Path(runs[WHOLE_GATE]["run_dir"]) / "trajectory.txt",
        }
        if groundtruths[name] and groundtruths[name].is_file():
            written = plot_comparison(groundtruths[name], estimates, out_dir / "plots", file_name(name))
            kinds = ["topview", "velocity", "error"]
        else:
            written = [plot_speed_profiles(estimates, out_dir / "plots", file_name(name))]
            kinds = ["speed"]
        plotted[name] = {kind: path.relative_to(out_dir).as_posix()
                         for kind, path in zip(kinds, written, strict=True)}
    means = mean_over_sequences(results, list(VARIANTS))
    metrics = {"sequences": results, "mean": means}
    dose_sequences, dose_plot = _dose_sequences_of(results, shares), None
    if shares:
        metrics["moving_share"] = {name: dataclasses.asdict(share) for name, share in shares.items()}
    if len(dose_sequences) >= 2:
        from eval.dose_response import dose_response_rows
        from eval.plots import plot_dose_response

        gated_variants = [variant for variant in GATED_VARIANTS if variant in VARIANTS]
        written = plot_dose_response({variant: dose_response_rows(dose_sequences, variant, NO_GATE)
                                      for variant in gated_variants}, out_dir / "plots" / "dose_response.png")
        dose_plot = written.relative_to(out_dir).as_posix() if written else None
    write_text_atomically(out_dir / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    # One sequence's dose-response row would repeat its own table: the section needs two.
    report = format_compare_report(results, means, mode.value, plotted, list(VARIANTS),
                                   dose_sequences if len(dose_sequences) >= 2 else None,
                                   list(GATED_VARIANTS), dose_plot)
    write_text_atomically(out_dir / "report.md", report)
    return metrics


def _dose_sequences_of(results: dict[str, dict[str, dict]], shares: dict) -> list:
    """compare's sequences with motion/ masks as dose-response sequences, each its own level:
    {variant: {RANSAC seed: figures}} of its runs and its moving share (`shares`: {name: MovingShare})."""
    from eval.dose_response import DoseSequence

    return [DoseSequence(name, name, shares[name].mean,
                         {variant: figures["runs"] for variant, figures in runs.items()}, shares[name].p10)
            for name, runs in results.items() if name in shares]


def _all_evaluated(figures: dict) -> bool:
    """Whether eval evaluated every run (each RANSAC seed) behind a variant's figures."""
    return not any(run.get("evaluation_error") for run in figures["runs"].values())


def _is_run_folder(path: Path) -> bool:
    return (path / "summary.json").is_file() and (path / "trajectory.txt").is_file()


def _run_figures(run_dir: Path, groundtruth: Path | None, result: RunResult) -> dict:
    """The report's figures of a run just made: its own evaluation, where the runner made one
    (against ground truth), else one made here (smoothness only, without ground truth)."""
    if result.evaluation_error is not None:
        return _unevaluated_figures(result.evaluation_error, result.summary.get("fps"), run_dir)
    if result.metrics is not None:
        return run_figures(result.metrics, result.summary.get("fps"), str(run_dir))
    return _evaluated_figures(run_dir, groundtruth, result.summary.get("fps"))


def _evaluated_figures(run_dir: Path, groundtruth: Path | None, fps: float | None) -> dict:
    """`evaluate_run`'s figures of a run folder; when eval cannot evaluate it (a run too short,
    a clock that matches no ground truth), no figures and the reason, for the report."""
    try:
        metrics = evaluate_run(run_dir, groundtruth)
    except EvalError as exc:
        return _unevaluated_figures(str(exc), fps, run_dir)
    return run_figures(metrics, fps, str(run_dir))


def _unevaluated_figures(reason: str, fps: float | None, run_dir: Path) -> dict:
    """A run's figures when it could not be evaluated: n/a everywhere, `evaluation_error` why."""
    return {**run_figures({}, fps, str(run_dir)), "evaluation_error": reason}


class CollectedRun(NamedTuple):
    """An existing run folder given to `compare`, and its figures."""

    sequence_path: Path
    """The sequence it ran on (absolute, as its summary.json says)."""
    name: str
    """That sequence's name (meta.yaml's, or its folder's)."""
    groundtruth: Path
    """The sequence's groundtruth.txt (which may not exist)."""
    variant: str
    ransac_seed: int
    figures: dict


def _collected_run(run_dir: Path) -> CollectedRun:
    """The sequence, variant, RANSAC seed and figures of an existing run folder."""
    summary = json.loads((run_dir / "summary.json").read_text())
    sequence_path = Path(summary["sequence"])
    name = Sequence(sequence_path).name if sequence_path.is_dir() else sequence_path.name
    groundtruth = sequence_path / "groundtruth.txt"
    variant, seed = _variant_and_seed_of(run_dir)
    figures = _evaluated_figures(run_dir, groundtruth if groundtruth.is_file() else None, summary.get("fps"))
    return CollectedRun(sequence_path, name, groundtruth, variant, seed, figures)


def _variant_and_seed_of(run_dir: Path) -> tuple[str, int]:
    """The gate variant and the RANSAC seed a run folder was made with (its config.yaml)."""
    import yaml

    config = yaml.safe_load((run_dir / "config.yaml").read_text())
    seed = int(config.get("seed", 0))
    semantics = config["semantics"]
    if semantics["mode"] == "none":
        return NO_GATE, seed
    parts = (semantics["gate"]["consistency"], semantics["gate"]["class_policy"])
    return next((name for name, gate_parts in GATE_PARTS.items() if gate_parts == parts), NO_GATE), seed


def _rendered(scenario, folder: Path, frames: int, seed: int, resolution: tuple[int, int], quiet: bool,
              label: str, with_motion: bool = False) -> Path:
    """`folder` holding `frames` frames of (scenario, seed) at `resolution`: rendered unless an
    earlier suite left it complete (and with motion/ masks, when `with_motion`)."""
    from tqdm import tqdm

    from semvo.sim.simulate import simulate_sequence

    if not _complete(folder, frames) or (with_motion and not (folder / MOTION_DIR).is_dir()):
        if folder.exists():
            import shutil

            shutil.rmtree(folder)
        simulate_sequence(
            scenario,
            folder,
            frames,
            seed,
            resolution,
            progress=lambda it, n=label: tqdm(it, desc=f"simulate {n}", disable=quiet, leave=False),
        )
    return folder


def _complete(folder: Path, frames: int) -> bool:
    """Whether `folder` is a sequence of `frames` frames (an interrupted render has fewer, or none)."""
    if not (folder / "groundtruth.txt").is_file():
        return False
    try:
        return len(Sequence(folder)) == frames
    except SequenceError:
        return False


def _suite_sequences(cache: Path, frames: int | None, quiet: bool) -> list[tuple[Path, bool]]:
    """(sequence folder, has dynamic agents) of the simulator's benchmark suite, rendered once."""
    from semvo.sim.scenarios import BENCHMARK_SUITE, get_scenario

    sequences = []
    for name, seed in BENCHMARK_SUITE:
        scenario = get_scenario(name)
        count = frames or scenario.frames
        folder = _rendered(scenario, cache / f"{name}-{seed}-{count}", count, seed, scenario.resolution,
                           quiet, name)
        sequences.append((folder, name != "campus-static"))
    return sequences


def _real_sequences(shared_data: Path, cache: Path) -> list[Path]:
    """The KITTI excerpt and the real-texture cylinder as sequences (converted once into `cache`),
    when `shared_data` holds them; neither has moving agents or labels."""
    if not (shared_data / "kitti_excerpt" / "seq1").is_dir():
        return []
    from semvo.io.kitti import kitti_to_sequence

    kitti = kitti_to_sequence(shared_data / "kitti_excerpt" / "seq1", cache / "kitti-seq1")
    cylinder = cache / "cylinder-1027U_0"
    if not (cylinder / "groundtruth.txt").is_file():
        from semvo.sim.cylinder import write_cylinder_sequence

        write_cylinder_sequence(
            shared_data / "pass_panoramas" / "1027U_0.png",
            shared_data / "pal_calib" / "lfvio_pal_mindvision.yaml",
            cylinder,
            frames=300,
        )
    return [kitti, cylinder]


SUITES = ("default", "dynamic")
"""`semvo bench --suite`: the benchmark suite (eval/RESULTS.md) or the dose-response suite."""

DEFAULT_RESULTS = {"default": Path("eval/RESULTS.md"), "dynamic": Path("eval/DOSE_RESPONSE.md")}
"""The results file of each suite when `--results` is not given."""

DOSE_LEVELS: tuple[tuple[str, str, float], ...] = (
    ("campus-dynamic x0", "campus-dynamic", 0.0),
    ("campus-dynamic x1", "campus-dynamic", 1.0),
    ("campus-dynamic x2", "campus-dynamic", 2.0),
    ("campus-dynamic x4", "campus-dynamic", 4.0),
    ("campus-crowd", "campus-crowd", 1.0),
)
"""(level, scenario, agent density factor) of the dose-response suite: campus-dynamic from its
static twin (x0) to 4x its traffic, and the crowd; one row of the report each."""

DOSE_SEEDS = (901, 902, 903)
"""World seeds of the dose-response suite (other studies keep to their own seed ranges, so that
no figure is measured on the seeds a design was tried on)."""

DOSE_FRAMES = 300
DOSE_RESOLUTION = (640, 480)


def bench(
    results_path: Path,
    cache: Path,
    frames: int | None = None,
    shared_data: Path | None = None,
    quiet: bool = False,
    ransac_seeds: tuple[int, ...] = BENCH_RANSAC_SEEDS,
    suite: str = "default",
    seeds: tuple[int, ...] | None = None,
    resolution: tuple[int, int] | None = None,
    gated_variants: tuple[str, ...] = GATED_VARIANTS,
) -> str:
    """Run a suite with and without semantics, every run once per RANSAC seed (the odometry's
    `seed`); write `results_path` (markdown) and return it. `suite` "default": the benchmark
    suite (simulated, KITTI excerpt, real-texture cylinder when shared data is there) at each
    scenario's resolution; "dynamic": the dose-response suite (`bench_dynamic`, which alone takes
    `seeds`, `resolution` and `gated_variants`)."""
    if suite not in SUITES:
        raise SemvoError(f"--suite: unknown suite '{suite}' (known: {', '.join(SUITES)})")
    if suite == "dynamic":
        return bench_dynamic(results_path, cache, DOSE_FRAMES if frames is None else frames,
                             DOSE_SEEDS if seeds is None else seeds, resolution or DOSE_RESOLUTION, quiet,
                             ransac_seeds, gated_variants)
    for option, value in (("--seeds", seeds), ("--resolution", resolution)):
        if value is not None:
            raise SemvoError(f"{option}: only for --suite dynamic (the default suite renders fixed seeds "
                             "at each scenario's resolution)")
    _check_ransac_seeds(ransac_seeds)
    _check_frames(frames)
    results_path = _writable_results(results_path)
    cache = make_folder(cache)
    runs_root = cache / "runs"
    # Moving agents: every gate part; labels without them: with and without; no labels: without.
    simulated = _suite_sequences(cache, frames, quiet)
    real = _real_sequences(shared_data, cache) if shared_data is not None else []
    dynamic = {folder.name for folder, moving in simulated if moving}
    entries = [SuiteEntry(folder.name, Sequence(folder), VARIANTS if moving else WITH_AND_WITHOUT)
               for folder, moving in simulated]
    entries += [SuiteEntry(folder.name, Sequence(folder), (NO_GATE,)) for folder in real]
    rows = [{**run.result.summary, "sequence": run.entry.name, "variant": run.variant,
             "dynamic": run.entry.name in dynamic, "ransac_seed": run.ransac_seed}
            for run in run_suite(entries, make_config(), ransac_seeds, runs_root, quiet)]
    text = format_results(rows, list(VARIANTS))
    _write_results(results_path, text, runs_root)
    return text


def bench_dynamic(
    results_path: Path,
    cache: Path,
    frames: int = DOSE_FRAMES,
    seeds: tuple[int, ...] = DOSE_SEEDS,
    resolution: tuple[int, int] = DOSE_RESOLUTION,
    quiet: bool = False,
    ransac_seeds: tuple[int, ...] = BENCH_RANSAC_SEEDS,
    gated_variants: tuple[str, ...] = GATED_VARIANTS,
) -> str:
    """The dose-response suite: every level of DOSE_LEVELS with each world seed of `seeds`,
    `frames` frames at `resolution` (rendered once into `cache`), run without semantics and with
    each of `gated_variants` (gt labels), every run once per RANSAC seed; write `results_path`
    (markdown: the dose-response table of each gated variant with the chance row, and every
    run) and the plot RESULTS-STEM_dose_response.png next to it; return the markdown."""
    from eval.dose_response import DoseSequence, dose_response_rows, format_dose_response_results
    from eval.plots import plot_dose_response
    from semvo.sim.scenarios import get_scenario, with_agent_density

    _check_ransac_seeds(ransac_seeds)
    _check_frames(frames)
    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise SemvoError(f"--seeds: need distinct world seeds >= 0, got {list(seeds)}")
    unknown = [variant for variant in gated_variants if variant not in GATE_PARTS]
    if not gated_variants or unknown:
        raise SemvoError(f"gated variants: need some of {', '.join(GATE_PARTS)}, got {list(gated_variants)}")
    results_path = _writable_results(results_path)
    cache = make_folder(cache)
    runs_root = cache / "runs"
    width, height = resolution
    entries, levels = [], {}
    for level, scenario_name, density in DOSE_LEVELS:
        scenario = with_agent_density(get_scenario(scenario_name), density)
        for seed in seeds:
            name = f"{level.replace(' ', '-')}-{seed}-{frames}-{width}x{height}"
            folder = _rendered(scenario, cache / name, frames, seed, resolution, quiet, name,
                               with_motion=True)
            entries.append(SuiteEntry(name, Sequence(folder), (NO_GATE, *gated_variants)))
            levels[name] = level
    by_seed: dict[str, dict[str, dict[int, dict]]] = {entry.name: {} for entry in entries}
    for run in run_suite(entries, make_config(), ransac_seeds, runs_root, quiet):
        figures = _run_figures(run.run_dir, run.entry.sequence.path / "groundtruth.txt", run.result)
        if figures.get("tracked_fraction") is None:  # a run too short to evaluate still tracked (little)
            figures["tracked_fraction"] = run.result.summary.get("tracked_fraction")
        by_seed[run.entry.name].setdefault(run.variant, {})[run.ransac_seed] = figures
    sequences = []
    for entry in entries:
        share = moving_share(entry.sequence)
        sequences.append(DoseSequence(levels[entry.name], entry.name, share.mean if share else None,
                                      by_seed[entry.name], share.p10 if share else None))
    plot_path = results_path.with_name(f"{results_path.stem}_dose_response.png")
    written = plot_dose_response({variant: dose_response_rows(sequences, variant, NO_GATE)
                                  for variant in gated_variants}, plot_path)
    levels_text = ", ".join(level for level, _, _ in DOSE_LEVELS)
    suite_text = (f"The dose-response suite: {levels_text} (campus-dynamic at 0 to 4 times its moving "
                  f"agents), world seeds {', '.join(map(str, seeds))}, {frames} frames at {width}x{height}.")
    text = format_dose_response_results(sequences, list(gated_variants), NO_GATE,
                                        written.name if written else None, suite_text)
    _write_results(results_path, text, runs_root)
    return text


def _check_frames(frames: int | None) -> None:
    if frames is not None and frames < 1:
        raise SemvoError(f"--frames must be at least 1, got {frames}")


def _writable_results(results_path: Path) -> Path:
    """`results_path`, its folder made: checked before the hours of running, not after."""
    results_path = Path(results_path)
    make_folder(results_path.parent)
    if results_path.is_dir():
        raise OutputError(f"{results_path}: is a folder; the results need a file name (e.g. RESULTS.md)")
    return results_path


def _write_results(results_path: Path, text: str, runs_root: Path) -> None:
    try:
        write_text_atomically(results_path, text)
    except OSError as exc:
        raise OutputError(f"{results_path}: cannot write the results ({exc.strerror}); every run's "
                          f"summary.json is kept under {runs_root}") from exc
