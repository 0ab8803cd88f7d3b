"""Figures of a suite of runs: sequences x variants x RANSAC seeds, as plain dicts.

A run's figures are those of ``eval.metrics.evaluate`` and a few derived from them
(``run_figures``); a variant's figures on a sequence are averaged over its RANSAC seeds
(``averaged_over_seeds``), and over the sequences for the mean table (``mean_over_sequences``).
"""

from __future__ import annotations

import numpy as np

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

PAIRED_METRICS = [("ape_trans_rmse_pct", "ATE %"), ("velocity_err_std", "vel err std m/s")]
"""Figures whose change against the reference gets a paired interval over sequences: key, label."""

NO_GT_PAIRED_METRICS = [("relative_speed_std", "speed std / mean speed"),
                        ("angular_velocity_jitter_deg_s", "angular speed std deg/s")]
"""The same where no sequence has ground truth: smoothness figures."""


def run_figures(metrics: dict, fps: float | None, run_dir: str) -> dict:
    """One run's figures: `metrics` (``eval.metrics.evaluate``'s) with the velocity std per axis
    (`velocity_std_x` ...), the length-carrying smoothness figures divided by the mean speed
    (`relative_speed_std` ..., None without a speed), the run's frames/s and its folder."""
    figures = dict(metrics)
    if figures.get("velocity_std_xyz"):
        figures["velocity_std_x"], figures["velocity_std_y"], figures["velocity_std_z"] = figures[
            "velocity_std_xyz"
        ]
    speed = figures.get("mean_speed")
    for key in ("speed_std", "velocity_std_x", "velocity_std_y", "jerk_rms"):
        value = figures.get(key)
        figures[f"relative_{key}"] = value / speed if value is not None and speed else None
    figures["fps"] = fps
    figures["run_dir"] = run_dir
    return figures


def averaged_over_seeds(by_seed: dict[int, dict]) -> dict:
    """One variant's figures on one sequence over its runs (`by_seed`: {RANSAC seed: figures}):
    every report and paired figure averaged over the seeds (None when a seed lacks it), `run_dir`
    of the lowest seed (the one plotted), and `ransac_seeds` / `runs` holding each run's own figures."""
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


def mean_over_sequences(results: dict[str, dict[str, dict]], variants: list[str]) -> dict[str, dict]:
    """{variant: {key: mean}} of every report column over the sequences of `results`
    ({sequence: {variant: figures}}) that ran the variant, missing figures left out (None when
    none has it); the variants that ran, in the order of `variants`."""
    ran = sorted({v for runs in results.values() for v in runs}, key=variants.index)
    means = {}
    for variant in ran:
        means[variant] = {}
        for key, _, _ in (*REPORT_METRICS, *NO_GT_REPORT_METRICS):
            values = [runs[variant].get(key) for runs in results.values() if variant in runs]
            values = [v for v in values if v is not None]
            means[variant][key] = float(np.mean(values)) if values else None
    return means
