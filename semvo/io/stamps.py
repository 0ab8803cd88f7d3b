"""Timestamps of recorded runs (nanoseconds on the recorder's clock) and ground truth at frame times.

Recorders stamp in integer nanoseconds; semvo sequences time frames in seconds (times.txt). The
conversion happens here, once (`ns_to_s`). Ground truth comes at its own rate and is interpolated
to the frame times: linearly in position, by slerp in rotation, and only between two samples
close enough in time (`DEFAULT_MAX_GAP_S`); a frame outside every such interval gets no pose
(never an extrapolated one).
"""

from __future__ import annotations

import logging

import numpy as np
from scipy.spatial.transform import Rotation

from semvo.io.trajectory import Trajectory

log = logging.getLogger(__name__)

NS_PER_S = 1_000_000_000
DEFAULT_MAX_GAP_S = 0.1
"""Longest gap (s) between the two ground-truth samples around a frame that is interpolated over."""


def ns_to_s(stamp_ns: int) -> float:
    """A timestamp in integer nanoseconds as seconds (float64: sub-microsecond at epoch times)."""
    return int(stamp_ns) / NS_PER_S


class StampFilter:
    """Keeps frames whose stamps increase strictly; a frame stamped at or before the last kept
    one is reported (with its index in the source, and `source`) and skipped."""

    def __init__(self, source: str):
        self.source = source
        self.last_ns: int | None = None
        self.skipped: list[int] = []

    def accept(self, index: int, stamp_ns: int) -> bool:
        if self.last_ns is not None and stamp_ns <= self.last_ns:
            kind = "a duplicate" if stamp_ns == self.last_ns else "an earlier"
            log.warning(f"{self.source}: frame {index} has {kind} timestamp ({stamp_ns} ns after "
                        f"{self.last_ns} ns): skipped")
            self.skipped.append(index)
            return False
        self.last_ns = stamp_ns
        return True


def pose_matrix(position_xyz, quaternion_xyzw) -> np.ndarray:
    """4x4 pose from a position [3] and a unit quaternion [4] (x, y, z, w)."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(np.asarray(quaternion_xyzw, dtype=np.float64)).as_matrix()
    T[:3, 3] = position_xyz
    return T


def sorted_samples(stamps_s: np.ndarray, poses: np.ndarray, source: str) -> Trajectory:
    """Ground-truth samples in time order, a repeated stamp kept once (its first pose), reported."""
    stamps_s = np.asarray(stamps_s, dtype=np.float64).reshape(-1)
    order = np.argsort(stamps_s, kind="stable")
    stamps_s, poses = stamps_s[order], np.asarray(poses).reshape(-1, 4, 4)[order]
    unique = np.concatenate([[True], np.diff(stamps_s) > 0]) if len(stamps_s) else np.zeros(0, bool)
    if not unique.all():
        log.warning(f"{source}: {int((~unique).sum())} ground-truth sample(s) repeat a timestamp: "
                    "the first of each is kept")
    return Trajectory(stamps_s[unique], poses[unique])


def interpolate_poses(groundtruth: Trajectory, times_s: np.ndarray,
                      max_gap_s: float = DEFAULT_MAX_GAP_S) -> tuple[np.ndarray, np.ndarray]:
    """Ground truth at `times_s` [N] (s, the clock of `groundtruth`, whose stamps increase).

    Returns `has_pose` bool [N] and poses [N, 4, 4] (identity where there is none): a time equal to
    a sample's gets that pose; one between two samples at most `max_gap_s` apart gets the linear
    interpolation of their positions and the slerp of their rotations; any other time none.
    """
    times_s = np.asarray(times_s, dtype=np.float64).reshape(-1)
    poses = np.tile(np.eye(4), (len(times_s), 1, 1))
    stamps = groundtruth.timestamps
    if len(stamps) == 0 or len(times_s) == 0:
        return np.zeros(len(times_s), bool), poses
    exact = np.searchsorted(stamps, times_s, side="left")
    exact_hit = (exact < len(stamps)) & (stamps[np.minimum(exact, len(stamps) - 1)] == times_s)
    after = np.searchsorted(stamps, times_s, side="right")  # first sample later than t
    inside = (after > 0) & (after < len(stamps))
    before = np.clip(after - 1, 0, len(stamps) - 1)
    after = np.clip(after, 0, len(stamps) - 1)
    gap_ok = inside & (stamps[after] - stamps[before] <= max_gap_s) & ~exact_hit
    poses[exact_hit] = groundtruth.poses_T_world_cam[exact[exact_hit]]
    if gap_ok.any():
        i0, i1 = before[gap_ok], after[gap_ok]
        fraction = (times_s[gap_ok] - stamps[i0]) / (stamps[i1] - stamps[i0])
        T0, T1 = groundtruth.poses_T_world_cam[i0], groundtruth.poses_T_world_cam[i1]
        poses[gap_ok, :3, 3] = T0[:, :3, 3] + fraction[:, None] * (T1[:, :3, 3] - T0[:, :3, 3])
        # slerp of each pair: the relative rotation R0^T R1, scaled by the fraction
        R0 = Rotation.from_matrix(T0[:, :3, :3])
        relative = R0.inv() * Rotation.from_matrix(T1[:, :3, :3])
        rotations = R0 * Rotation.from_rotvec(relative.as_rotvec() * fraction[:, None])
        poses[gap_ok, :3, :3] = rotations.as_matrix()
    return exact_hit | gap_ok, poses

