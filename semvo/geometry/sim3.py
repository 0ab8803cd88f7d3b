"""Similarity transforms: a rotation, a translation and one scale, as between two monocular maps."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Sim3:
    """x_a = scale * R @ x_b + t: maps frame b to frame a (e.g. world <- segment)."""

    scale: float
    R: np.ndarray
    t: np.ndarray

    @classmethod
    def identity(cls) -> Sim3:
        return cls(1.0, np.eye(3), np.zeros(3))

    def apply_pose(self, T_b_cam: np.ndarray) -> np.ndarray:
        """T_a_cam [4, 4] of a camera whose pose in frame b is T_b_cam (rotation kept orthonormal)."""
        T_a_cam = np.eye(4)
        T_a_cam[:3, :3] = self.R @ T_b_cam[:3, :3]
        T_a_cam[:3, 3] = self.scale * self.R @ T_b_cam[:3, 3] + self.t
        return T_a_cam

    def inverse(self) -> Sim3:
        R_inv = self.R.T
        return Sim3(1.0 / self.scale, R_inv, -(R_inv @ self.t) / self.scale)
