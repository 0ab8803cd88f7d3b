"""Comparison plots from trajectory files: top view, velocity curves, error over distance.

Every estimate is Sim3-aligned (Umeyama, evo) onto the ground truth before plotting, so runs of
a monocular odometry with different scales can be drawn together; without ground truth, speeds
are drawn divided by each run's mean speed. PNG files, matplotlib Agg.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402

from eval.metrics import Alignment, apply_alignment, associate, fit_alignment  # noqa: E402
from eval.motion import finite_difference  # noqa: E402
from eval.trajectory_io import read_trajectory  # noqa: E402


def _aligned(est_path: Path, gt_path: Path):
    est, gt = associate(read_trajectory(est_path), read_trajectory(gt_path))
    return apply_alignment(est, fit_alignment(est, gt, Alignment.SIM3)), gt


def plot_comparison(
    gt_path: str | Path, estimates: dict[str, str | Path], out_dir: str | Path, name: str
) -> list[Path]:
    """Write `{name}_topview.png`, `{name}_velocity.png`, `{name}_error.png` into `out_dir`.

    `estimates` maps a label (e.g. "with semantics") to a trajectory file. Returns the paths.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    gt_full = read_trajectory(gt_path)
    aligned = {label: _aligned(Path(path), Path(gt_path)) for label, path in estimates.items()}
    written = []

    figure, axes = plt.subplots(figsize=(6, 6))
    axes.plot(gt_full.positions_xyz[:, 0], gt_full.positions_xyz[:, 1], "k--", lw=1.5, label="ground truth")
    for label, (est, _) in aligned.items():
        axes.plot(est.positions_xyz[:, 0], est.positions_xyz[:, 1], lw=1.2, label=label)
    axes.set(xlabel="x (m)", ylabel="y (m)", title=f"{name}: top view (Sim3-aligned)")
    axes.set_aspect("equal", adjustable="box")
    centre = gt_full.positions_xyz[:, :2].mean(axis=0)
    half = max(np.ptp(gt_full.positions_xyz[:, :2], axis=0).max() / 2 * 1.1, 1.0)
    axes.set_xlim(centre[0] - half, centre[0] + half)
    axes.set_ylim(centre[1] - half, centre[1] + half)
    axes.legend(loc="best", fontsize=8)
    written.append(_save(figure, out_dir / f"{name}_topview.png"))

    figure, rows = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for axis_index, (axes, axis_name) in enumerate(zip(rows, "xy", strict=True)):
        velocity, times = finite_difference(gt_full.positions_xyz, gt_full.timestamps)
        axes.plot(times - gt_full.timestamps[0], velocity[:, axis_index], "k--", lw=1, label="ground truth")
        for label, (est, _) in aligned.items():
            velocity, times = finite_difference(est.positions_xyz, est.timestamps)
            axes.plot(times - gt_full.timestamps[0], velocity[:, axis_index], lw=0.9, label=label)
        axes.set(ylabel=f"v{axis_name} (m/s)")
    rows[0].set_title(f"{name}: velocity per axis")
    rows[-1].set(xlabel="time (s)")
    rows[0].legend(loc="best", fontsize=8)
    written.append(_save(figure, out_dir / f"{name}_velocity.png"))

    figure, axes = plt.subplots(figsize=(8, 4))
    for label, (est, gt) in aligned.items():
        distance = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(gt.positions_xyz, axis=0), axis=1))])
        error = np.linalg.norm(est.positions_xyz - gt.positions_xyz, axis=1)
        axes.plot(distance, error, lw=1, label=label)
    axes.set(
        xlabel="distance travelled (m)", ylabel="position error (m)", title=f"{name}: error over distance"
    )
    axes.legend(loc="best", fontsize=8)
    written.append(_save(figure, out_dir / f"{name}_error.png"))
    return written


def plot_speed_profiles(estimates: dict[str, str | Path], out_dir: str | Path, name: str) -> Path:
    """Write `{name}_speed.png`: each estimate's speed over time divided by its mean speed, for
    runs without ground truth (each monocular run has its own scale; the ratio has none)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    figure, axes = plt.subplots(figsize=(8, 3.5))
    start = None
    for label, path in estimates.items():
        est = read_trajectory(path)
        velocity, times = finite_difference(est.positions_xyz, est.timestamps)
        speed = np.linalg.norm(velocity, axis=1)
        start = times[0] if start is None else start
        if len(speed) and speed.mean() > 0:
            axes.plot(times - start, speed / speed.mean(), lw=0.9, label=label)
    axes.set(xlabel="time (s)", ylabel="speed / mean speed", title=f"{name}: speed (no ground truth)")
    axes.legend(loc="best", fontsize=8)
    return _save(figure, out_dir / f"{name}_speed.png")


def _save(figure, path: Path) -> Path:
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def plot_dose_response(rows_by_variant: dict[str, list], path: str | Path) -> Path | None:
    """Write `path` (PNG): the change of the mean ATE and of the mean velocity error std against
    the moving share (%), one series per gated variant with its 90% intervals as error bars, and
    each chance row (the reference against itself with another RANSAC seed) as a band of its
    interval. `rows_by_variant`: {gated variant: ``eval.dose_response.dose_response_rows``}.
    Returns None (and writes nothing) when no row has both a moving share and a change."""
    from eval.dose_response import CHANGED_METRICS

    plotted = {variant: [row for row in rows if not row.is_chance and row.moving_share is not None
                         and any(row.changes[key] for key in CHANGED_METRICS)]
               for variant, rows in rows_by_variant.items()}
    if not any(plotted.values()):
        return None
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    chance = next((rows for rows in rows_by_variant.values() if any(row.is_chance for row in rows)), [])
    chance = [row for row in chance if row.is_chance]
    titles = {"ape_trans_rmse_pct": "change of the mean ATE",
              "velocity_err_std": "change of the mean vel err std"}
    figure, panels = plt.subplots(1, len(CHANGED_METRICS), figsize=(11, 4.2))
    for axes, key in zip(panels, CHANGED_METRICS, strict=True):
        for row in chance:
            change = row.changes[key]
            if change is None:
                continue
            # One pair has no interval: the band is then the line of its change alone.
            low = change.change if change.low is None else change.low
            high = change.change if change.high is None else change.high
            axes.axhspan(100 * low, 100 * high, color="0.85", zorder=0)
            axes.axhline(100 * change.change, color="0.5", lw=0.8, ls=":", label=row.label)
        for variant, rows in plotted.items():
            points = [(100 * row.moving_share, row.changes[key], row.label)
                      for row in rows if row.changes[key]]
            if not points:
                continue
            shares = np.array([share for share, _, _ in points])
            changes = np.array([100 * change.change for _, change, _ in points])
            below = [0.0 if c.low is None else 100 * (c.change - c.low) for _, c, _ in points]
            above = [0.0 if c.high is None else 100 * (c.high - c.change) for _, c, _ in points]
            # Points, not a line: the levels are different worlds (the crowd is no campus-dynamic).
            axes.errorbar(shares, changes, yerr=[below, above], fmt="o", capsize=4, lw=1.2, label=variant)
            for share, change, label in zip(shares, changes, (label for *_, label in points), strict=True):
                axes.annotate(label, (share, change), textcoords="offset points", xytext=(4, 4), fontsize=7)
        axes.axhline(0, color="k", lw=0.6)
        axes.set(xlabel="moving share of the view (%)", ylabel="change with semantics (%)", title=titles[key])
        axes.legend(loc="best", fontsize=7)
    return _save(figure, path)
