"""report.md of `semvo compare`: per sequence, each variant's figures against the reference's
(the semantic gate off), with what the RANSAC seed alone changes; over several sequences the
mean and its paired intervals. Works on the figures of ``eval.suite``."""

from __future__ import annotations

from eval.dose_response import DoseSequence, format_dose_response_section
from eval.paired import chance_pairs, format_paired_change, format_relative_change
from eval.report import format_cell
from eval.suite import NO_GT_PAIRED_METRICS, NO_GT_REPORT_METRICS, PAIRED_METRICS, REPORT_METRICS


def _has_groundtruth(runs: dict[str, dict]) -> bool:
    """Whether the runs (of one sequence, or means) were measured against ground truth."""
    return any(metrics.get("ape_trans_rmse_pct") is not None for metrics in runs.values())


def format_compare_report(
    results: dict[str, dict[str, dict]],
    means: dict[str, dict],
    semantics_source: str,
    plotted: dict[str, dict[str, str]],
    variants: list[str],
    dose_sequences: list[DoseSequence] | None = None,
    gated_variants: tuple[str, ...] | list[str] = (),
    dose_plot: str | None = None,
) -> str:
    """report.md of `semvo compare`. `results`: {sequence: {variant: figures averaged over seeds}}
    (``eval.suite.averaged_over_seeds``; a run that could not be evaluated has n/a figures and
    its reason in `evaluation_error`); `means`: {variant: mean figures} over the sequences;
    `semantics_source`: where the gated runs' labels came from (gt, files, swaftnet);
    `plotted`: {sequence: {kind of plot: its file, relative to the report}}; `variants`: the report order, the
    reference (gate off) first. `dose_sequences` (those with motion/ masks, each its own level):
    a dose-response section of `gated_variants` against the reference, sequences in order of
    their moving share, linking `dose_plot` (relative to the report) when given."""
    seeds = sorted({int(seed) for runs in results.values() for metrics in runs.values()
                    for seed in metrics.get("runs", {})})
    lines = [
        "# semvo compare: with vs without semantics",
        "",
        f"Semantics source: `{semantics_source}`. Variants: `none` (gate off), `consistency` (label "
        "consistency across frames only), `policy` (class policy only: people, riders, bicycles and "
        "sky dropped, cars while the geometry shows them moving), "
        "`both`.",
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
    reference = variants[0]
    for name, runs in results.items():
        lines += [f"## {name}", ""] + _table(runs, reference) + [""] + _unevaluated(runs)
        if plotted.get(name):
            lines += [" ".join(f"![{kind}]({path})" for kind, path in plotted[name].items()), ""]
    if len(results) >= 2:
        lines += [f"## Mean over {len(results)} sequences", ""] + _table(means, reference) + [""]
        lines += _paired_table(results, variants)
    if dose_sequences:
        lines += format_dose_response_section(dose_sequences, list(gated_variants), reference, dose_plot)
    return "\n".join(lines)


def _table(runs: dict[str, dict], reference: str) -> list[str]:
    """Rows of each variant's figures, each one's change against `reference`, and the chance rows."""
    columns = REPORT_METRICS if _has_groundtruth(runs) else NO_GT_REPORT_METRICS
    lines = [
        "| variant | " + " | ".join(label for _, label, _ in columns) + " |",
        "|---" * (len(columns) + 1) + "|",
    ]
    for variant, metrics in runs.items():
        cells = [format_cell(metrics.get(key), fmt) for key, _, fmt in columns]
        lines.append(f"| {variant} | " + " | ".join(cells) + " |")
    if reference in runs:
        for variant in [v for v in runs if v != reference]:
            lines.append(
                f"| change {variant} vs {reference} | "
                + " | ".join(format_relative_change(runs[variant].get(k), runs[reference].get(k))
                             for k, _, _ in columns)
                + " |"
            )
        lines += _chance_rows(runs[reference], reference, columns)
    return lines


def _unevaluated(runs: dict[str, dict]) -> list[str]:
    """A line for each run that eval could not evaluate (its figures are n/a), with the reason."""
    lines = [
        f"- Not evaluated: `{variant}` seed {seed}: {figures['evaluation_error']}"
        for variant, metrics in runs.items()
        for seed, figures in metrics.get("runs", {}).items()
        if figures.get("evaluation_error")
    ]
    return [*lines, ""] if lines else []


def _chance_rows(reference_runs: dict, reference: str, columns: list[tuple[str, str, str]]) -> list[str]:
    """Rows `chance: none seed S vs seed S0`: what the RANSAC seed alone changes, from the
    per-seed figures of the reference's runs (none when it ran with one seed only)."""
    by_seed = reference_runs.get("runs", {})
    seeds = sorted(by_seed, key=int)
    rows = []
    for other, pairs in chance_pairs({reference: by_seed}, seeds):
        pair = pairs[reference]
        cells = [format_relative_change(pair["other"].get(k), pair["first"].get(k)) for k, _, _ in columns]
        rows.append(f"| chance: {reference} seed {other} vs seed {seeds[0]} | " + " | ".join(cells) + " |")
    return rows


def _paired_table(results: dict[str, dict[str, dict]], variants: list[str]) -> list[str]:
    """Each variant's change of the mean against the reference over the sequences that ran both,
    with its 90% paired bootstrap interval: how far the mean's change can be trusted. Over the
    sequences with ground truth by accuracy; when none has it, by smoothness."""
    reference = variants[0]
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
    ran = sorted({v for runs in results.values() for v in runs} - {reference}, key=variants.index)
    for variant in ran:
        cells = [format_paired_change(results, variant, key, reference) for key, _ in columns]
        lines.append(f"| {variant} | " + " | ".join(cells) + " |")
    # The same for the reference run with another RANSAC seed: the change chance alone makes.
    by_seed = {name: runs[reference].get("runs", {}) for name, runs in results.items() if reference in runs}
    seeds = sorted({seed for per_seed in by_seed.values() for seed in per_seed}, key=int)
    for other, pairs in chance_pairs(by_seed, seeds):
        cells = [format_paired_change(pairs, "other", key, "first") for key, _ in columns]
        lines.append(f"| chance: {reference} seed {other} vs seed {seeds[0]} | " + " | ".join(cells) + " |")
    return lines + [""]
