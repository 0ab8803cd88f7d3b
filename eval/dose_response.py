"""The dose-response report: the change that the semantic gate makes against the moving share.

A level (a row) is a group of sequences rendered alike, e.g. campus-dynamic at 2x its agents
over several world seeds; in `semvo compare` every sequence is its own level. A level's moving
share is the mean over its sequences of each sequence's mean share of the camera's valid pixels
that see a moving agent (its motion/ masks). Each run's figures are first averaged over its RANSAC
seeds; a change is that of the mean over the level's sequences, gated against the reference,
with its 90% paired bootstrap interval over those sequences (`eval.paired`, from 2 on). The chance
row compares the reference with one RANSAC seed against itself with another, over every sequence:
a change no larger than that says nothing about the gate.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eval.machine import git_commit, machine_description, today
from eval.paired import change_of_means
from eval.report import format_cell

DOSE_METRICS = ("ape_trans_rmse_pct", "velocity_err_std", "velocity_std_x", "velocity_std_y",
                "velocity_std_z")
"""Figures of every dose-response row (keys of ``eval.suite.run_figures``): Sim3 ATE in % of the
path, std over time of |v_est - v_gt| (m/s), std over time of the velocity per axis (m/s, the
DS-PASS figure)."""

CHANGED_METRICS = ("ape_trans_rmse_pct", "velocity_err_std")
"""The figures whose change of the mean gets an interval (and a panel of the plot)."""


@dataclass(frozen=True)
class DoseSequence:
    """One sequence of a dose-response study."""

    level: str
    """the row it counts towards"""
    name: str
    moving_share: float | None
    """mean over its frames of the share of the camera's valid pixels that see a moving agent,
    0..1; None without motion/ masks"""
    runs: dict[str, dict]
    """{variant: {RANSAC seed: figures (``eval.suite.run_figures``, None where not measured)}}"""
    moving_share_p10: float | None = None
    """10th percentile of its frames' moving shares"""


@dataclass(frozen=True)
class DoseChange:
    """Relative change of a mean, as fractions (-0.2 = 20% less than the reference)."""

    change: float
    low: float | None
    """lower end of the 90% paired interval; None with a single pair"""
    high: float | None

    def format(self) -> str:
        """'-20.1% [-43%, +5%]', or '-20.1%' without an interval."""
        text = f"{100 * self.change:+.1f}%"
        return text if self.low is None else f"{text} [{100 * self.low:+.0f}%, {100 * self.high:+.0f}%]"


@dataclass(frozen=True)
class DoseRow:
    """One row of the table: a level's gated runs against its reference runs, or a chance row
    (the reference with another RANSAC seed against the reference)."""

    label: str
    sequences: int
    moving_share: float | None
    """mean over the sequences; None when one of them has no motion/ masks"""
    reference: dict[str, float | None]
    """{key of DOSE_METRICS: mean over the sequences where both sides have the figure}"""
    gated: dict[str, float | None]
    changes: dict[str, DoseChange | None]
    """{key of CHANGED_METRICS: change of the gated mean against the reference's}"""
    tracked_mean: float | None
    """mean tracked-frame share of the gated side's runs (every RANSAC seed)"""
    tracked_min: float | None
    is_chance: bool = False


def dose_response_rows(sequences: list[DoseSequence], gated: str, reference: str = "none") -> list[DoseRow]:
    """One row per level (in order of moving share, levels without one last), `gated` against
    `reference` over the level's sequences that ran both, then one chance row per RANSAC seed
    of the reference after its first (over every sequence that ran both seeds)."""
    levels: dict[str, list[DoseSequence]] = {}
    for sequence in sequences:
        if gated in sequence.runs and reference in sequence.runs:
            levels.setdefault(sequence.level, []).append(sequence)
    rows = [_row(level, members, [_seed_mean(s.runs[reference]) for s in members],
                 [_seed_mean(s.runs[gated]) for s in members], _runs_of(members, gated))
            for level, members in levels.items()]
    rows.sort(key=lambda row: (row.moving_share is None, row.moving_share or 0.0))
    return rows + chance_rows(sequences, reference)


def chance_rows(sequences: list[DoseSequence], reference: str = "none") -> list[DoseRow]:
    """`chance: REFERENCE seed S vs seed S0` for each RANSAC seed S after the first S0 of the
    reference: its figures with S against those with S0, over the sequences that ran both."""
    with_reference = [s for s in sequences if reference in s.runs]
    seeds = sorted({seed for s in with_reference for seed in s.runs[reference]}, key=int)
    rows = []
    for other in seeds[1:]:
        members = [s for s in with_reference if seeds[0] in s.runs[reference] and other in s.runs[reference]]
        if not members:
            continue
        rows.append(_row(f"chance: {reference} seed {other} vs seed {seeds[0]}", members,
                         [s.runs[reference][seeds[0]] for s in members],
                         [s.runs[reference][other] for s in members],
                         [s.runs[reference][other] for s in members], is_chance=True))
    return rows


def _seed_mean(by_seed: dict) -> dict[str, float | None]:
    """Each figure of DOSE_METRICS averaged over the RANSAC seeds (None when a seed lacks it)."""
    means = {}
    for key in DOSE_METRICS:
        values = [figures.get(key) for figures in by_seed.values()]
        means[key] = None if not values or any(v is None for v in values) else float(np.mean(values))
    return means


def _runs_of(members: list[DoseSequence], variant: str) -> list[dict]:
    return [figures for sequence in members for figures in sequence.runs[variant].values()]


def _row(label: str, members: list[DoseSequence], references: list[dict], gated: list[dict],
         gated_runs: list[dict], is_chance: bool = False) -> DoseRow:
    shares = [sequence.moving_share for sequence in members]
    moving_share = None if any(share is None for share in shares) else float(np.mean(shares))
    reference_means, gated_means, changes = {}, {}, {}
    for key in DOSE_METRICS:
        pairs = [(g[key], r[key]) for g, r in zip(gated, references, strict=True)
                 if g.get(key) is not None and r.get(key) is not None
                 and np.isfinite(g[key]) and np.isfinite(r[key])]
        values, base = np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
        reference_means[key] = float(base.mean()) if pairs else None
        gated_means[key] = float(values.mean()) if pairs else None
        if key in CHANGED_METRICS:
            changes[key] = _change(values, base)
    tracked = [run.get("tracked_fraction") for run in gated_runs]
    tracked = [value for value in tracked if value is not None]
    return DoseRow(label, len(members), moving_share, reference_means, gated_means, changes,
                   float(np.mean(tracked)) if tracked else None, float(min(tracked)) if tracked else None,
                   is_chance)


def _change(values: np.ndarray, reference: np.ndarray) -> DoseChange | None:
    """The change of the mean with its paired interval from 2 pairs on; None without pairs or
    with a reference mean that is not positive."""
    if len(values) == 0 or not reference.mean() > 0:
        return None
    if len(values) == 1:
        return DoseChange(float(values[0] / reference[0] - 1), None, None)
    paired = change_of_means(values, reference)
    return DoseChange(paired.change, paired.low, paired.high)


def format_dose_response_table(rows: list[DoseRow], gated: str, reference: str = "none") -> list[str]:
    """The markdown table of `rows` (``dose_response_rows``): markdown lines."""
    pair = f"{reference} / {gated}"
    lines = [
        f"| level | sequences | moving share | ATE % {reference} | ATE % {gated} | change of ATE | "
        f"vel err std {reference} | vel err std {gated} | change of vel err std | vel std x {pair} | "
        f"vel std y {pair} | vel std z {pair} | tracked {gated}: mean (min) |",
        "|---" * 13 + "|",
    ]
    for row in rows:
        def both(key: str, fmt: str, row: DoseRow = row) -> str:
            return f"{format_cell(row.reference[key], fmt)} / {format_cell(row.gated[key], fmt)}"

        changes = [row.changes[key].format() if row.changes[key] else "n/a" for key in CHANGED_METRICS]
        tracked = ("n/a" if row.tracked_mean is None
                   else f"{row.tracked_mean:.3f} ({row.tracked_min:.3f})")
        share = "n/a" if row.moving_share is None else f"{100 * row.moving_share:.1f}%"
        cells = [row.label, str(row.sequences), share,
                 format_cell(row.reference["ape_trans_rmse_pct"], "{:.3f}"),
                 format_cell(row.gated["ape_trans_rmse_pct"], "{:.3f}"), changes[0],
                 format_cell(row.reference["velocity_err_std"], "{:.4f}"),
                 format_cell(row.gated["velocity_err_std"], "{:.4f}"), changes[1],
                 *(both(f"velocity_std_{axis}", "{:.4f}") for axis in "xyz"), tracked]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def format_dose_response_section(sequences: list[DoseSequence], gated_variants: list[str],
                                 reference: str = "none", plot: str | None = None,
                                 heading: str = "##") -> list[str]:
    """A markdown section: for each of `gated_variants` that ran, its dose-response table
    against `reference` with the chance rows, what the columns mean, and the plot's link
    (`plot`: its path relative to the report) when there is one."""
    lines = [
        f"{heading} Dose-response: the change with semantics against the moving share",
        "",
        "Moving share: the share of the camera's valid pixels that see a moving agent (the sequence's "
        "motion/ masks), mean over the frames and then over the level's sequences. Each run's figures "
        "are first averaged over its RANSAC seeds; `change` is that of the mean over the level's "
        "sequences, with its 90% paired bootstrap interval over them from 2 sequences on (`eval.paired`; "
        "with few sequences it is too narrow: read it as the least uncertainty there is). Velocity std "
        "per axis: the std over time of the aligned estimate's velocity along x, y, z (m/s; the DS-PASS "
        "figure). `tracked`: share of the frames the gated runs tracked, mean and least over their runs "
        "(accuracy figures of a run below 0.95 are not comparable). The `chance` row compares "
        "the reference with one RANSAC seed against itself with another, over every sequence, "
        "with the same figures: a change within its interval says nothing about the gate.",
        "",
    ]
    for gated in gated_variants:
        rows = dose_response_rows(sequences, gated, reference)
        if not any(not row.is_chance for row in rows):
            continue
        lines += [f"`{gated}` against `{reference}`:", "",
                  *format_dose_response_table(rows, gated, reference), ""]
    if plot:
        lines += [f"![dose-response: change of ATE and of vel err std against the moving share]({plot})", ""]
    return lines


RUN_COLUMNS = [
    ("tracked_fraction", "tracked", "{:.3f}"),
    ("ape_trans_rmse_pct", "ATE %", "{:.3f}"),
    ("velocity_err_std", "vel err std m/s", "{:.4f}"),
    ("fps", "fps", "{:.1f}"),
]
"""Columns of the table of every run in the dose-response results: key, label, format."""


def format_dose_response_results(sequences: list[DoseSequence], gated_variants: list[str],
                                 reference: str = "none", plot: str | None = None,
                                 suite: str = "") -> str:
    """The markdown of `semvo bench --suite dynamic`'s results file: the stamp (date, commit,
    machine), `suite` (what was rendered, one sentence), the dose-response section (with the
    link to `plot`, relative to the file) and every run."""
    repo = Path(__file__).resolve().parents[1]
    seeds = sorted({seed for s in sequences for runs in s.runs.values() for seed in runs}, key=int)
    lines = [
        "# semvo dose-response results",
        "",
        f"Run {today()} at commit `{git_commit(repo)}` by `semvo bench --suite dynamic`, on "
        f"{machine_description()}. {suite} Accuracy: Sim3-aligned ATE RMSE in % of the ground-truth "
        f"path length; velocity error std = std over time of |v_est - v_gt|; `{reference}` = semantic "
        "gate off, labels of the gated runs from the sequences' ground-truth semantics. Every "
        f"configuration ran with RANSAC seed{'s' if len(seeds) > 1 else ''} {', '.join(map(str, seeds))}.",
        "",
        *format_dose_response_section(sequences, gated_variants, reference, plot),
        "## Every run",
        "",
        "| sequence | level | moving share mean / p10 | variant | RANSAC seed | "
        + " | ".join(label for _, label, _ in RUN_COLUMNS) + " |",
        "|---" * (5 + len(RUN_COLUMNS)) + "|",
    ]
    for sequence in sequences:
        share = " / ".join("n/a" if value is None else f"{100 * value:.1f}%"
                           for value in (sequence.moving_share, sequence.moving_share_p10))
        for variant, by_seed in sequence.runs.items():
            for seed in sorted(by_seed, key=int):
                cells = [format_cell(by_seed[seed].get(key), fmt) for key, _, fmt in RUN_COLUMNS]
                lines.append(f"| {sequence.name} | {sequence.level} | {share} | {variant} | {seed} | "
                             + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
