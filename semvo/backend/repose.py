"""Posing tracked frames again against a map that a bundle adjustment has just refined.

A function of arrays alone, so that the solver's worker process can run it beside tracking
(`semvo.backend.solver`) and give the very numbers the odometry would get in its own process.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from semvo.geometry import angle_between_deg, invert_transform, refine_absolute_pose, transform_points
from semvo.geometry.robust import huber_knee_deg

REPOSE_GATE = 5.0
"""Re-posing starts from the landmarks within this many RANSAC thresholds of the old pose (the
bundle adjustment moved the map under it by more than one threshold)."""


def repose(
    bearings_cam: np.ndarray,
    points_seg: np.ndarray,
    T_seg_cam: np.ndarray,
    threshold_deg: float,
    min_inliers: int,
) -> np.ndarray | None:
    """T_seg_cam [4, 4] refined from a pose already close, without sampling (half the time of a
    RANSAC pose).

    Robust Levenberg-Marquardt on the correspondences (bearings [N, 3] in the camera frame,
    landmarks [N, 3] in the segment's frame) within `REPOSE_GATE` thresholds (`threshold_deg`,
    the RANSAC inlier angle) of `T_seg_cam`, then again on those within one threshold of the
    refined pose. None when fewer than `min_inliers` are left at any stage.
    """
    if len(bearings_cam) < min_inliers:
        return None
    for gate in (REPOSE_GATE, 1.0):
        predicted = transform_points(invert_transform(T_seg_cam), points_seg)
        errors_deg = angle_between_deg(bearings_cam, predicted)
        inliers = errors_deg < gate * threshold_deg
        if inliers.sum() < min_inliers:
            return None
        knee_deg = huber_knee_deg(np.radians(errors_deg[inliers]) ** 2, threshold_deg)
        T_seg_cam = refine_absolute_pose(bearings_cam[inliers], points_seg[inliers], T_seg_cam, knee_deg)
    return T_seg_cam


@dataclass
class ReposeJob:
    """Frames to pose again (`repose`), one list entry each: the usable bearings [N_i, 3]
    (camera frame), their landmarks [N_i, 3] and the starting T_seg_cam [4, 4] (segment frame)."""

    bearings_cam: list[np.ndarray] = field(default_factory=list)
    points_seg: list[np.ndarray] = field(default_factory=list)
    T_seg_cam: list[np.ndarray] = field(default_factory=list)
    threshold_deg: float = 1.0
    min_inliers: int = 4


def run_repose_job(job: ReposeJob) -> list[np.ndarray | None]:
    """Each frame's refined T_seg_cam [4, 4], or None where `repose` gave none."""
    return [
        repose(bearings, points, T_seg_cam, job.threshold_deg, job.min_inliers)
        for bearings, points, T_seg_cam in zip(job.bearings_cam, job.points_seg, job.T_seg_cam, strict=True)
    ]
