"""eval/RESULTS.md of `semvo bench`: every run, then the means over the sequences with moving
agents with each variant's paired change against the reference, and what chance alone changes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from eval.machine import git_commit, machine_description, today
from eval.paired import chance_pairs, format_paired_change
from eval.report import format_cell
from eval.suite import PAIRED_METRICS, averaged_over_seeds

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
"""Columns of the table of every run: key (of summary.json), label, format."""


def format_results(rows: list[dict], variants: list[str]) -> str:
    """The markdown of eval/RESULTS.md from the runs' `rows` (summary.json figures with
    sequence, variant, dynamic and ransac_seed, 0 where absent): every run, then the means over
    the sequences with moving agents, each sequence's figures first averaged over its RANSAC
    seeds, and with 2 or more seeds the change that chance alone makes (the reference against
    itself). `variants`: the order of the means, the reference (gate off) first."""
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
            + " | ".join(format_cell(row.get(key), fmt) for key, _, fmt in BENCH_COLUMNS)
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
        lines += _dynamic_means(dynamic, variants, seeds)
    return "\n".join(lines) + "\n"


def _dynamic_means(rows: list[dict], variants: list[str], seeds: list[int]) -> list[str]:
    """The mean table over the sequences of `rows` (those with moving agents), its paired
    intervals, and the chance lines of the reference with each other seed of `seeds`."""
    reference = variants[0]
    lines = [
        "",
        "Mean over the sequences with moving agents"
        + (" (each sequence's figures first averaged over its RANSAC seeds)" if len(seeds) > 1 else "")
        + ":",
        "",
        "| variant | ATE % | vel err std m/s | change in ATE vs none | change in vel err std vs none |",
        "|---|---|---|---|---|",
    ]
    by_seed = _by_seed(rows)
    by_sequence = {name: {variant: averaged_over_seeds(runs) for variant, runs in per_variant.items()}
                   for name, per_variant in by_seed.items()}
    for variant in variants:
        picked = [runs[variant] for runs in by_sequence.values() if variant in runs]
        if not picked:
            continue
        cells = [
            f"{np.mean([row.get(key) if row.get(key) is not None else np.nan for row in picked]):{fmt}}"
            for key, fmt in (("ape_trans_rmse_pct", ".3f"), ("velocity_err_std", ".4f"))
        ] + [format_paired_change(by_sequence, variant, key, reference) for key, _ in PAIRED_METRICS]
        lines.append(f"| {variant} | " + " | ".join(cells) + " |")
    compared = [runs for runs in by_sequence.values() if reference in runs]
    if len(compared) >= 2:
        lines += [
            "",
            f"Changes: of the mean over the {len(compared)} sequences, with the 90% paired bootstrap "
            "interval over them (`eval.paired`; with this few it is too narrow, so read it as the "
            "least uncertainty there is).",
        ]
    reference_by_seed = {name: per_variant[reference] for name, per_variant in by_seed.items()
                         if reference in per_variant}
    for other, pairs in chance_pairs(reference_by_seed, seeds):
        cells = [format_paired_change(pairs, "other", key, "first") for key, _ in PAIRED_METRICS]
        lines += [
            "",
            f"Chance alone: `{reference}` with RANSAC seed {other} against seed {seeds[0]} changes the mean "
            f"ATE by {cells[0]} and the mean velocity error std by {cells[1]}; differences between variants "
            "within that say nothing.",
        ]
    return lines


def _by_seed(rows: list[dict]) -> dict[str, dict[str, dict[int, dict]]]:
    """{sequence: {variant: {RANSAC seed: row}}} of `rows`."""
    grouped: dict[str, dict[str, dict[int, dict]]] = {}
    for row in rows:
        per_seed = grouped.setdefault(row["sequence"], {}).setdefault(row["variant"], {})
        per_seed[row.get("ransac_seed", 0)] = row
    return grouped
