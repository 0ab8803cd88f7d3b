"""Posing a frame again from a close pose, against landmarks that an adjustment moved."""

from __future__ import annotations

import numpy as np

from semvo.backend.repose import REPOSE_GATE, repose
from semvo.geometry import make_transform, so3_exp, so3_log


def _frame(rng, count: int = 120):
    """A true T_seg_cam, landmarks all around it (bearings beyond 90 deg from the axis too), and
    their exact bearings."""
    T_seg_cam = make_transform(so3_exp(np.array([0.2, -0.4, 1.0])), np.array([1.0, 2.0, 0.5]))
    points = T_seg_cam[:3, 3] + rng.normal(size=(count, 3)) * 4.0
    directions = (points - T_seg_cam[:3, 3]) @ T_seg_cam[:3, :3]
    return T_seg_cam, points, directions / np.linalg.norm(directions, axis=1, keepdims=True)


def _errors(T, truth):
    rotation_deg = np.degrees(np.linalg.norm(so3_log(T[:3, :3].T @ truth[:3, :3])))
    return rotation_deg, np.linalg.norm(T[:3, 3] - truth[:3, 3])


def test_repose_recovers_the_pose_and_ignores_far_outliers(rng):
    truth, points, bearings = _frame(rng)
    threshold_deg = 0.3
    # a fifth of the bearings point elsewhere entirely: beyond the gate, they must not pull
    wrong = rng.choice(len(bearings), len(bearings) // 5, replace=False)
    turned = bearings[wrong] @ so3_exp(np.array([0.0, 0.0, 0.5])).T
    bearings = bearings.copy()
    bearings[wrong] = turned
    start = truth @ make_transform(so3_exp(np.radians([0.4, -0.3, 0.2])), np.array([0.02, -0.01, 0.01]))
    assert _errors(start, truth)[0] > threshold_deg  # not within one threshold: the wide gate matters
    posed = repose(bearings, points, start, threshold_deg, min_inliers=20)
    rotation_deg, translation = _errors(posed, truth)
    assert rotation_deg < 1e-6 and translation < 1e-6


def test_repose_gives_none_without_enough_correspondences_near_the_pose(rng):
    truth, points, bearings = _frame(rng)
    assert repose(bearings[:9], points[:9], truth, 0.3, min_inliers=10) is None
    # every landmark beyond REPOSE_GATE thresholds of a start pose turned by 10 degrees
    far = truth @ make_transform(so3_exp(np.radians([0.0, 0.0, 10.0])), np.zeros(3))
    assert 10.0 > REPOSE_GATE * 0.3
    assert repose(bearings, points, far, 0.3, min_inliers=10) is None
