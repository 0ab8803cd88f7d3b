"""Motion statistics of a trajectory that need no ground truth (the DS-PASS paper's figures).

Derivatives are finite differences between consecutive poses: the velocity between poses i and
i+1 is (p[i+1] - p[i]) / (t[i+1] - t[i]) and belongs to the midpoint time (t[i] + t[i+1]) / 2;
acceleration and jerk difference the previous derivative the same way. On evenly spaced times
this is exact for polynomials: a cubic position has exactly its constant third derivative as jerk.

Lengths are in metres and times in the trajectory's time unit (seconds for TUM files, frames for
KITTI files), so a velocity is in m/s (or m/frame), an acceleration in m/s^2, a jerk in m/s^3.
A statistic that has too few samples (fewer than two derivatives) is ``None``.
"""

import numpy as np
from evo.core import lie_algebra as lie
from evo.core.trajectory import PoseTrajectory3D


def finite_difference(values: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Derivative of ``values`` [N, D] sampled at strictly increasing ``times`` [N].

    Returns (derivatives [N-1, D], midpoint times [N-1]).
    """
    dt = np.diff(times)
    return np.diff(values, axis=0) / dt[:, None], times[:-1] + dt / 2


def velocities(traj: PoseTrajectory3D) -> np.ndarray:
    """Velocity between consecutive poses, [N-1, 3] in m per time unit."""
    return finite_difference(traj.positions_xyz, traj.timestamps)[0]


def derivative_rms(traj: PoseTrajectory3D, order: int) -> float | None:
    """RMS of the norm of the position's ``order``-th derivative (2: acceleration, 3: jerk).

    Units: m / (time unit)^order. ``None`` with fewer than two samples of that derivative.
    """
    values, times = traj.positions_xyz, traj.timestamps
    for _ in range(order):
        values, times = finite_difference(values, times)
    if len(values) < 2:
        return None
    return float(np.sqrt(np.mean(np.sum(values**2, axis=1))))


def velocity_std_xyz(traj: PoseTrajectory3D) -> list[float] | None:
    """Standard deviation over time of the velocity per axis (x, y, z), [3] in m per time unit."""
    v = velocities(traj)
    return [float(s) for s in np.std(v, axis=0)] if len(v) >= 2 else None


def mean_speed(traj: PoseTrajectory3D) -> float | None:
    """Mean over time of the speed |v|, in m per time unit: the yardstick that makes the other
    figures of a monocular trajectory without ground truth (in its own scale) comparable."""
    v = velocities(traj)
    return float(np.mean(np.linalg.norm(v, axis=1))) if len(v) >= 2 else None


def speed_std(traj: PoseTrajectory3D) -> float | None:
    """Standard deviation over time of the speed |v|, in m per time unit."""
    v = velocities(traj)
    return float(np.std(np.linalg.norm(v, axis=1))) if len(v) >= 2 else None


def angular_speeds_deg(traj: PoseTrajectory3D) -> np.ndarray:
    """Rotation angle between consecutive orientations divided by their time step, [N-1] in deg/time unit."""
    rotations = [pose[:3, :3] for pose in traj.poses_se3]
    angles = [
        lie.so3_log_angle(lie.relative_so3(r1, r2), degrees=True)
        for r1, r2 in zip(rotations[:-1], rotations[1:], strict=True)
    ]
    return np.array(angles) / np.diff(traj.timestamps)


def angular_velocity_jitter_deg(traj: PoseTrajectory3D) -> float | None:
    """Standard deviation over time of the angular speed, in deg per time unit (deg/s for TUM)."""
    speeds = angular_speeds_deg(traj)
    return float(np.std(speeds)) if len(speeds) >= 2 else None


def velocity_error_std(est: PoseTrajectory3D, gt: PoseTrajectory3D) -> float | None:
    """Standard deviation over time of |v_est - v_gt| (norm of the vector difference), m per time unit.

    ``est`` and ``gt`` are associated pose by pose (same length N) and ``est`` is already aligned;
    both velocities are differenced over the estimate's timestamps, so that they share each dt.
    """
    v_est = velocities(est)
    v_gt = finite_difference(gt.positions_xyz, est.timestamps)[0]
    errors = np.linalg.norm(v_est - v_gt, axis=1)
    return float(np.std(errors)) if len(errors) >= 2 else None
