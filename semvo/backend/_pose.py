"""Small conversions between plain numpy poses and gtsam types, private to the back-end.

Poses are 4x4 homogeneous matrices ``T_a_b`` mapping frame ``b`` coordinates into frame ``a``
(docs/ARCHITECTURE.md). Nothing here leaks gtsam types to callers of :mod:`semvo.backend`.
"""

from __future__ import annotations

import gtsam
import numpy as np

_ORTHONORMAL_TOL = 1e-6  # max |R^T R - I| accepted for a rotation block


def to_pose3(T: np.ndarray, name: str = "pose") -> gtsam.Pose3:
    """``gtsam.Pose3`` of a 4x4 rigid transform; raises ``ValueError`` when it is not one."""
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError(f"{name}: expected a finite 4x4 transform, got shape {T.shape}")
    R = T[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > _ORTHONORMAL_TOL or np.linalg.det(R) < 0.0:
        raise ValueError(f"{name}: rotation block is not a proper rotation")
    if np.abs(T[3] - (0.0, 0.0, 0.0, 1.0)).max() > 0.0:
        raise ValueError(f"{name}: last row must be [0, 0, 0, 1]")
    return gtsam.Pose3(gtsam.Rot3(R), T[:3, 3])


def from_pose3(pose: gtsam.Pose3) -> np.ndarray:
    """4x4 numpy matrix of a ``gtsam.Pose3``."""
    return np.array(pose.matrix(), dtype=float)


def angular_errors(
    R_world_cam: np.ndarray, t_world_cam: np.ndarray, points_world: np.ndarray, bearings_cam: np.ndarray
) -> np.ndarray:
    """Angle (rad) between measured bearings and the directions to the points, per observation.

    ``R_world_cam [N, 3, 3]``, ``t_world_cam [N, 3]``, ``points_world [N, 3]``, unit
    ``bearings_cam [N, 3]`` -> ``[N]`` in ``[0, pi]``. Uses ``atan2(|a x b|, a . b)`` so small
    and near-antipodal angles are both accurate (rays may point behind the image plane).
    """
    p_cam = np.einsum("nji,nj->ni", R_world_cam, points_world - t_world_cam)
    cross = np.linalg.norm(np.cross(p_cam, bearings_cam), axis=1)
    dot = np.einsum("ni,ni->n", p_cam, bearings_cam)
    return np.arctan2(cross, dot)
