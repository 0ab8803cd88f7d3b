"""Trajectory metrics on evo: association, alignment, APE, RPE, drift and motion figures.

``est`` is the estimated trajectory, ``gt`` the ground truth; both are evo ``PoseTrajectory3D``
objects of ``T_world_cam`` poses in metres, with timestamps in seconds (TUM) or frame indices
(KITTI). ``evaluate`` reads the files and returns every figure in one JSON-ready dict.
"""

import copy
import re
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

import numpy as np
from evo import EvoException
from evo.core import lie_algebra as lie
from evo.core import metrics as evo_metrics
from evo.core import sync
from evo.core.filters import FilterException
from evo.core.geometry import UmeyamaResult
from evo.core.trajectory import PoseTrajectory3D
from evo.core.units import Unit

from eval import motion
from eval.drift import segment_drift
from eval.errors import EvalError
from eval.run_stats import read_run_stats
from eval.trajectory_io import has_timestamps, read_trajectory

MAX_TIME_DIFF_S = 0.01
"""Largest timestamp difference (s) for two poses to be associated (evo's default)."""


class Alignment(StrEnum):
    """How the estimate is aligned to the ground truth before comparing (Umeyama, on positions)."""

    SE3 = "se3"
    """Rotation and translation."""
    SIM3 = "sim3"
    """Rotation, translation and scale: the default, since a monocular estimate has no scale."""
    NONE = "none"
    """Compare as is."""


@dataclass(frozen=True)
class RpeDelta:
    """RPE pair distance: ``value`` metres of travelled path or ``value`` frames."""

    value: float
    unit: Unit
    """``Unit.meters`` or ``Unit.frames``."""


@dataclass(frozen=True)
class RpeResult:
    """Relative pose error statistics over the pose pairs of one delta."""

    trans_rmse_m: float
    rot_rmse_deg: float
    n_pairs: int


def parse_rpe_delta(text: str) -> RpeDelta:
    """Parse ``"10m"`` (metres of path) or ``"1f"`` (frames); frames must be a positive integer."""
    match = re.fullmatch(r"\s*(\d+(?:\.\d*)?|\.\d+)\s*([mf])\s*", text)
    if match is None or float(match.group(1)) <= 0:
        raise EvalError(f"RPE delta {text!r}: expected a positive number then m or f, e.g. 10m or 1f")
    value, unit = float(match.group(1)), match.group(2)
    if unit == "f" and not value.is_integer():
        raise EvalError(f"RPE delta {text!r}: a delta in frames must be a whole number")
    return RpeDelta(value, Unit.meters if unit == "m" else Unit.frames)


def share_time_base(est: PoseTrajectory3D, gt: PoseTrajectory3D) -> tuple[PoseTrajectory3D, PoseTrajectory3D]:
    """Give both trajectories comparable timestamps before association.

    If exactly one of them is a KITTI file (indices instead of times), the two are matched by
    index: it gets a copy of the other's timestamps, which needs equal pose counts. Otherwise both
    are returned unchanged (two KITTI files are matched by index through their index times).
    """
    if has_timestamps(est) == has_timestamps(gt):
        return est, gt
    if est.num_poses != gt.num_poses:
        raise EvalError(
            f"{est.name} and {gt.name}: one has timestamps and the other (KITTI) has none, so they "
            f"can only be matched by index, which needs equal pose counts ({est.num_poses} vs "
            f"{gt.num_poses}); write the ground truth as TUM with the frames' timestamps"
        )
    if has_timestamps(est):
        gt = copy.deepcopy(gt)
        gt.timestamps = est.timestamps.copy()
    else:
        est = copy.deepcopy(est)
        est.timestamps = gt.timestamps.copy()
    return est, gt


def associate(
    est: PoseTrajectory3D, gt: PoseTrajectory3D, max_diff: float = MAX_TIME_DIFF_S
) -> tuple[PoseTrajectory3D, PoseTrajectory3D]:
    """Pose pairs with timestamps at most ``max_diff`` apart (evo's ``associate_trajectories``).

    Returns copies (est [M], gt [M]) of the M associated poses, in time order. ``EvalError``
    (evo's message, which names both files) when no pose pair is close enough.
    """
    try:
        gt_sync, est_sync = sync.associate_trajectories(gt, est, max_diff=max_diff)
    except sync.SyncException as error:
        raise EvalError(str(error)) from error
    return est_sync, gt_sync


def fit_alignment(est: PoseTrajectory3D, gt: PoseTrajectory3D, alignment: Alignment) -> UmeyamaResult:
    """Umeyama (rotation [3, 3], translation [3] in m, scale) mapping associated ``est`` onto ``gt``.

    Identity for ``Alignment.NONE``; scale 1 for ``Alignment.SE3``.
    """
    if alignment is Alignment.NONE:
        return np.eye(3), np.zeros(3), 1.0
    try:
        return copy.deepcopy(est).align(gt, correct_scale=alignment is Alignment.SIM3)
    except EvoException as error:
        raise EvalError(f"{est.name}: {alignment.value} alignment to {gt.name} failed: {error}") from error


def apply_alignment(traj: PoseTrajectory3D, umeyama: UmeyamaResult) -> PoseTrajectory3D:
    """Copy of ``traj`` scaled by s, then rotated and translated: p -> s R p + t."""
    rotation, translation, scale = umeyama
    aligned = copy.deepcopy(traj)
    aligned.scale(scale)
    aligned.transform(lie.se3(rotation, translation))
    return aligned


def ape_trans_rmse(est: PoseTrajectory3D, gt: PoseTrajectory3D) -> float:
    """RMSE of the position error |p_est - p_gt| (m) of associated, aligned trajectories [M]."""
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((gt, est))
    return float(ape.get_statistic(evo_metrics.StatisticsType.rmse))


def rpe(
    est: PoseTrajectory3D, gt: PoseTrajectory3D, delta: RpeDelta, all_pairs: bool = False
) -> RpeResult | None:
    """Relative pose error (evo's ``RPE``) of associated trajectories [M] for pairs ``delta`` apart.

    Pairs are chosen on the estimate, as evo does; with ``all_pairs`` every pose starts a pair,
    otherwise pairs are consecutive (each starts where the previous ended, evo's default).
    Translation RMSE in m, rotation-angle RMSE in deg; ``None`` when no pair fits.
    """
    results = []
    for relation in (evo_metrics.PoseRelation.translation_part, evo_metrics.PoseRelation.rotation_angle_deg):
        metric = evo_metrics.RPE(relation, delta.value, delta.unit, all_pairs=all_pairs)
        try:
            metric.process_data((gt, est))
        except FilterException:
            return None
        results.append(metric)
    translation, rotation = results
    return RpeResult(
        trans_rmse_m=float(translation.get_statistic(evo_metrics.StatisticsType.rmse)),
        rot_rmse_deg=float(rotation.get_statistic(evo_metrics.StatisticsType.rmse)),
        n_pairs=len(translation.error),
    )


def motion_figures(est: PoseTrajectory3D) -> dict:
    """Figures that need no ground truth (see ``eval.motion``), keyed as in ``evaluate``."""
    return {
        "velocity_std_xyz": motion.velocity_std_xyz(est),
        "mean_speed": motion.mean_speed(est),
        "speed_std": motion.speed_std(est),
        "acc_rms": motion.derivative_rms(est, 2),
        "jerk_rms": motion.derivative_rms(est, 3),
        "angular_velocity_jitter_deg_s": motion.angular_velocity_jitter_deg(est),
    }


def ground_truth_figures(
    est: PoseTrajectory3D, gt: PoseTrajectory3D, delta: RpeDelta, rpe_all_pairs: bool
) -> dict:
    """Figures of associated, aligned trajectories [M], keyed as in ``evaluate``."""
    path_length = float(gt.path_length)
    ape = ape_trans_rmse(est, gt)
    rpe_result = rpe(est, gt, delta, rpe_all_pairs)
    drift = segment_drift(est, gt)
    return {
        "path_length_m": path_length,
        "ape_trans_rmse": ape,
        "ape_trans_rmse_pct": 100.0 * ape / path_length if path_length > 0 else None,
        "rpe_trans_rmse": rpe_result.trans_rmse_m if rpe_result else None,
        "rpe_rot_rmse_deg": rpe_result.rot_rmse_deg if rpe_result else None,
        "n_rpe_pairs": rpe_result.n_pairs if rpe_result else 0,
        "drift_trans_pct": drift.trans_pct if drift else None,
        "drift_rot_deg_per_100m": drift.rot_deg_per_100m if drift else None,
        "drift_segment_lengths_m": list(drift.lengths_m) if drift else None,
        "velocity_err_std": motion.velocity_error_std(est, gt),
    }


RESULT_KEYS = (
    "est_path",
    "gt_path",
    "align",
    "align_scale",
    "rpe_delta",
    "rpe_pairs",
    "time_unit",
    "n_est",
    "n_gt",
    "n_matched",
    "n_rpe_pairs",
    "path_length_m",
    "ape_trans_rmse",
    "ape_trans_rmse_pct",
    "rpe_trans_rmse",
    "rpe_rot_rmse_deg",
    "drift_trans_pct",
    "drift_rot_deg_per_100m",
    "drift_segment_lengths_m",
    "velocity_std_xyz",
    "mean_speed",
    "speed_std",
    "velocity_err_std",
    "acc_rms",
    "jerk_rms",
    "angular_velocity_jitter_deg_s",
    "tracked_fraction",
    "semantic_rejection_rate",
)
"""Keys of the dict ``evaluate`` returns, in display order."""


def evaluate(
    est_path: str | Path,
    gt_path: str | Path | None = None,
    align: str | Alignment = Alignment.SIM3,
    rpe_delta: str = "1f",
    stats_csv: str | Path | None = None,
    rpe_all_pairs: bool = False,
) -> dict:
    """All metrics of one estimated trajectory file: a JSON-ready dict with ``RESULT_KEYS``.

    A figure without the data it needs is ``None``. With ``gt_path`` the estimate is associated
    to the ground truth (by time, or by index for KITTI files), aligned on the associated poses
    (``align``: se3, sim3 or none; ``align_scale`` is the scale found) and compared:

    - ``ape_trans_rmse`` (m), ``ape_trans_rmse_pct`` (% of ``path_length_m``, the length of the
      associated ground truth);
    - ``rpe_trans_rmse`` (m), ``rpe_rot_rmse_deg`` (deg) for pairs ``rpe_delta`` apart ("10m" or
      "1f"), consecutive pairs as evo unless ``rpe_all_pairs``, over ``n_rpe_pairs`` pairs;
    - ``drift_trans_pct`` (%), ``drift_rot_deg_per_100m`` (deg/100 m): KITTI segment drift over
      ``drift_segment_lengths_m`` (see ``eval.drift``);
    - ``velocity_err_std``: std over time of |v_est - v_gt| (m/s).

    Always, on the whole estimate (aligned when ground truth is given, so then in metres and in
    the ground truth's axes): ``velocity_std_xyz`` [3], ``mean_speed`` and ``speed_std`` (m/s),
    ``acc_rms`` (m/s^2), ``jerk_rms`` (m/s^3), ``angular_velocity_jitter_deg_s`` (deg/s); without
    ground truth the lengths are in the estimate's own (monocular) scale. ``time_unit`` is
    "s", or "frame" when the estimate is a KITTI file (then every "/s" reads "/frame").
    Without ground truth ``path_length_m`` is the estimate's own.

    ``tracked_fraction`` comes from ``stats_csv`` (rows with lost == 0) when given, else from the
    ground truth: the fraction of its poses that have an associated estimate (meaningful when it
    has one pose per frame). ``semantic_rejection_rate`` needs ``stats_csv``. Counts: ``n_est``,
    ``n_gt``, ``n_matched``.
    """
    alignment = _parse_alignment(align)
    delta = parse_rpe_delta(rpe_delta)
    est = read_trajectory(est_path)
    result = dict.fromkeys(RESULT_KEYS)
    result.update(
        est_path=str(est_path),
        rpe_delta=rpe_delta,
        rpe_pairs="all" if rpe_all_pairs else "consecutive",
        time_unit="s" if has_timestamps(est) else "frame",
        n_est=est.num_poses,
    )
    if gt_path is None:
        result.update(motion_figures(est), path_length_m=float(est.path_length), n_rpe_pairs=0)
    else:
        gt = read_trajectory(gt_path)
        result.update(gt_path=str(gt_path), align=alignment.value, n_gt=gt.num_poses)
        result.update(_figures_against(est, gt, alignment, delta, rpe_all_pairs))
    if stats_csv is not None:
        stats = read_run_stats(stats_csv)
        result.update(
            tracked_fraction=stats.tracked_fraction, semantic_rejection_rate=stats.semantic_rejection_rate
        )
    return result


def _parse_alignment(align: str | Alignment) -> Alignment:
    """``Alignment`` named by ``align``; ``EvalError`` listing the choices otherwise."""
    try:
        return Alignment(align)
    except ValueError as error:
        choices = ", ".join(option.value for option in Alignment)
        raise EvalError(f"alignment {align!r}: expected one of {choices}") from error


def _figures_against(
    est: PoseTrajectory3D, gt: PoseTrajectory3D, alignment: Alignment, delta: RpeDelta, rpe_all_pairs: bool
) -> dict:
    """Associate, align, and compute every figure that the ground truth ``gt`` allows."""
    est, gt = share_time_base(est, gt)
    est_matched, gt_matched = associate(est, gt)
    umeyama = fit_alignment(est_matched, gt_matched, alignment)
    figures = ground_truth_figures(apply_alignment(est_matched, umeyama), gt_matched, delta, rpe_all_pairs)
    figures.update(motion_figures(apply_alignment(est, umeyama)))
    figures.update(
        align_scale=float(umeyama[2]),
        time_unit="s" if has_timestamps(est) else "frame",
        n_matched=est_matched.num_poses,
        tracked_fraction=est_matched.num_poses / gt.num_poses,
    )
    return figures
