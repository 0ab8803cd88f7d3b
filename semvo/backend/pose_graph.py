"""Pose graph over all keyframes (gtsam ISAM2), and poses of the frames between keyframes.

Vertices are keyframe poses ``T_world_cam`` (4x4, camera to world). Edges are relative poses
``T_a_b = inv(T_world_a) @ T_world_b`` (frame ``b`` in frame ``a``, ``semvo.geometry.relative_transform``),
typically read off the sliding window's estimates, as ``BetweenFactorPose3`` with diagonal sigmas.
The first keyframe added gets a tight prior, which fixes the gauge (6-DoF: edges are SE(3), monocular scale is
whatever the edges carry). ISAM2 keeps the factorisation between calls, so each
:meth:`PoseGraph.optimize` after a few new keyframes and edges costs little, loop closures
included (they trigger relinearisation of the affected part only).
"""

from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np
from gtsam.symbol_shorthand import X

from semvo.backend._pose import from_pose3, to_pose3


@dataclass(frozen=True)
class PoseGraphConfig:
    """Settings of the keyframe pose graph."""

    prior_sigma_rot_rad: float = 1e-6
    """Sigma (rad) of the prior that holds the first keyframe's orientation."""
    prior_sigma_trans_m: float = 1e-6
    """Sigma (m) of the prior that holds the first keyframe's position."""
    relinearize_threshold: float = 0.01
    """ISAM2 relinearises a variable whose tangent update exceeds this (rad / m)."""
    extra_updates: int = 2
    """Extra ISAM2 ``update()`` calls per :meth:`PoseGraph.optimize`, so a loop closure converges."""

    def __post_init__(self) -> None:
        if not (self.prior_sigma_rot_rad > 0.0 and self.prior_sigma_trans_m > 0.0):
            raise ValueError("prior sigmas must be > 0")
        if not self.relinearize_threshold > 0.0 or self.extra_updates < 0:
            raise ValueError("relinearize_threshold must be > 0 and extra_updates >= 0")


class PoseGraph:
    """Incremental SE(3) pose graph of keyframes.

    Keyframes and edges are buffered and handed to ISAM2 by :meth:`optimize` once they are
    connected, through edges, to the first keyframe; a keyframe not yet connected keeps its
    initial pose in the output (an unconnected part has no gauge and would be indeterminant).
    """

    def __init__(self, config: PoseGraphConfig | None = None) -> None:
        self._config = config or PoseGraphConfig()
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(self._config.relinearize_threshold)
        params.relinearizeSkip = 1
        self._isam = gtsam.ISAM2(params)
        self._initial: dict[int, np.ndarray] = {}
        self._parent: dict[int, int] = {}  # union-find over keyframes joined by edges
        self._first: int | None = None
        self._pending_values: list[int] = []
        self._pending_factors: list[tuple[tuple[int, ...], gtsam.NonlinearFactor]] = []
        self._in_isam: set[int] = set()

    def __len__(self) -> int:
        return len(self._initial)

    def _root(self, kf_id: int) -> int:
        while self._parent[kf_id] != kf_id:
            self._parent[kf_id] = self._parent[self._parent[kf_id]]
            kf_id = self._parent[kf_id]
        return kf_id

    def add_keyframe(self, kf_id: int, T_world_cam_initial: np.ndarray) -> None:
        """Add keyframe ``kf_id`` with its initial 4x4 ``T_world_cam``; the first one is held by a prior."""
        if kf_id in self._initial:
            raise ValueError(f"keyframe {kf_id} is already in the pose graph")
        pose = to_pose3(T_world_cam_initial, f"keyframe {kf_id}")
        self._initial[kf_id] = from_pose3(pose)
        self._parent[kf_id] = kf_id
        self._pending_values.append(kf_id)
        if self._first is None:
            self._first = kf_id
            c = self._config
            sigmas = np.array([c.prior_sigma_rot_rad] * 3 + [c.prior_sigma_trans_m] * 3)
            prior = gtsam.PriorFactorPose3(X(kf_id), pose, gtsam.noiseModel.Diagonal.Sigmas(sigmas))
            self._pending_factors.append(((kf_id,), prior))

    def add_relative(
        self, kf_a: int, kf_b: int, T_a_b: np.ndarray, sigma_rot_rad: float, sigma_trans_m: float
    ) -> None:
        """Add the edge ``T_a_b = inv(T_world_a) @ T_world_b``; sigmas: rotation (rad), translation (m)."""
        for kf_id in (kf_a, kf_b):
            if kf_id not in self._initial:
                raise ValueError(f"add_relative: keyframe {kf_id} was never added")
        if kf_a == kf_b:
            raise ValueError(f"add_relative: an edge needs two keyframes, got {kf_a} twice")
        if not (sigma_rot_rad > 0.0 and sigma_trans_m > 0.0):
            raise ValueError("add_relative: sigmas must be > 0")
        noise = gtsam.noiseModel.Diagonal.Sigmas(np.array([sigma_rot_rad] * 3 + [sigma_trans_m] * 3))
        factor = gtsam.BetweenFactorPose3(X(kf_a), X(kf_b), to_pose3(T_a_b, "T_a_b"), noise)
        self._pending_factors.append(((kf_a, kf_b), factor))
        self._parent[self._root(kf_a)] = self._root(kf_b)

    def optimize(self) -> dict[int, np.ndarray]:
        """Hand connected new keyframes and edges to ISAM2; keyframe id -> optimised 4x4 ``T_world_cam``."""
        if self._first is None:
            return {}
        root = self._root(self._first)
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        waiting = []
        for kf_id in self._pending_values:
            if self._root(kf_id) == root:
                values.insert(X(kf_id), to_pose3(self._initial[kf_id]))
                self._in_isam.add(kf_id)
            else:
                waiting.append(kf_id)
        self._pending_values = waiting
        left = []
        for keys, factor in self._pending_factors:
            if all(k in self._in_isam for k in keys):
                graph.add(factor)
            else:
                left.append((keys, factor))
        self._pending_factors = left
        if graph.size() or values.size():
            self._isam.update(graph, values)
            for _ in range(self._config.extra_updates):
                self._isam.update()
        estimate = self._isam.calculateEstimate()
        poses = {k: T.copy() for k, T in self._initial.items()}
        for kf_id in self._in_isam:
            poses[kf_id] = from_pose3(estimate.atPose3(X(kf_id)))
        return poses
