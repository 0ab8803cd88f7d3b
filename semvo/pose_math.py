"""The odometry's motion prior: constant-velocity pose prediction, speed prediction, pose blending."""

from __future__ import annotations

import numpy as np

from semvo.geometry import relative_transform, so3_exp, so3_log


def extrapolate_pose(history: list[tuple[float, np.ndarray]], t: float) -> np.ndarray:
    """Constant-velocity prediction T_world_cam at time t from the last two (t, T_world_cam)."""
    t1, T1 = history[-1]
    if len(history) < 2:
        return T1.copy()
    t0, T0 = history[-2]
    ratio = (t - t1) / max(t1 - t0, 1e-9)
    T_0_1 = relative_transform(T0, T1)
    step = np.eye(4)
    step[:3, :3] = so3_exp(ratio * so3_log(T_0_1[:3, :3]))
    step[:3, 3] = ratio * T_0_1[:3, 3]
    return T1 @ step


def predict_speed(history: list[tuple[float, np.ndarray]], t: float) -> float:
    """Speed (position units per second) at time t from the (t, T_world_cam) history [N >= 2].

    The mean speed of the history's steps, which averages their noise; when the step speeds
    trend clearly (a least-squares slope beyond 3 standard errors: the camera accelerates),
    that line evaluated at t instead, with t held within the history's span past its end.
    """
    times = np.array([time for time, _ in history], np.float64)
    positions = np.array([T[:3, 3] for _, T in history], np.float64)
    dt = np.maximum(np.diff(times), 1e-9)
    speeds = np.linalg.norm(np.diff(positions, axis=0), axis=1) / dt
    mean = float(np.sum(speeds * dt) / np.sum(dt))
    if len(speeds) < 4:
        return mean
    midpoints = 0.5 * (times[1:] + times[:-1])
    centre = float(np.sum(midpoints * dt) / np.sum(dt))
    offsets = midpoints - centre
    spread = max(float(np.sum(dt * offsets**2)), 1e-12)
    slope = float(np.sum(dt * offsets * speeds)) / spread
    residuals = speeds - mean - slope * offsets
    noise_variance = np.sum(residuals**2) / (len(speeds) - 2)
    slope_error = np.sqrt(noise_variance * np.sum(dt**2 * offsets**2)) / spread
    if abs(slope) <= 3.0 * slope_error:
        return mean
    predicted = mean + slope * (min(t, times[-1] + (times[-1] - times[0])) - centre)
    return predicted if predicted > 0 else mean


def blend_poses(T_a: np.ndarray, T_b: np.ndarray, weight: float) -> np.ndarray:
    """Pose between two 4x4 poses of one frame: rotation along the geodesic from T_a to T_b,
    translation linear; weight 0 gives T_a, 1 gives T_b."""
    blended = np.eye(4)
    blended[:3, :3] = T_a[:3, :3] @ so3_exp(weight * so3_log(T_a[:3, :3].T @ T_b[:3, :3]))
    blended[:3, 3] = (1.0 - weight) * T_a[:3, 3] + weight * T_b[:3, 3]
    return blended
