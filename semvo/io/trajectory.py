"""semvo's trajectory type: timestamps and T_world_cam poses, e.g. a sequence's ground truth.

Trajectory files (TUM, KITTI) are read and written by `eval.trajectory_io`, the one
implementation that `eval` uses as well: `read_trajectory` (ground truth) builds a `Trajectory`
from its `read_poses`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eval.trajectory_io import TrajectoryFormat, read_poses


@dataclass
class Trajectory:
    """timestamps [N] seconds and poses T_world_cam [N, 4, 4]."""

    timestamps: np.ndarray
    poses_T_world_cam: np.ndarray

    def __post_init__(self):
        self.timestamps = np.asarray(self.timestamps, dtype=np.float64).reshape(-1)
        self.poses_T_world_cam = np.asarray(self.poses_T_world_cam, dtype=np.float64).reshape(-1, 4, 4)
        if len(self.timestamps) != len(self.poses_T_world_cam):
            raise ValueError("timestamps and poses differ in length")

    def __len__(self) -> int:
        return len(self.timestamps)

    @property
    def positions_xyz(self) -> np.ndarray:
        """[N, 3] camera centres in the world frame, metres."""
        return self.poses_T_world_cam[:, :3, 3]

    def path_length(self) -> float:
        """Sum of distances between consecutive positions, metres."""
        if len(self) < 2:
            return 0.0
        return float(np.linalg.norm(np.diff(self.positions_xyz, axis=0), axis=1).sum())


def read_trajectory(path: str | Path, fmt: TrajectoryFormat | None = TrajectoryFormat.TUM) -> Trajectory:
    """The trajectory of a file (TUM by default; None: TUM or KITTI by the column count);
    `eval.errors.EvalError` naming the file and line for a malformed one."""
    return Trajectory(*read_poses(path, fmt))
