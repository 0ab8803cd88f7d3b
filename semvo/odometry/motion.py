"""The motion prior: the recent poses, the constant-velocity prediction of the next one, and the
re-attachment of a new segment after a tracking loss.

Poses are T_world_cam [4, 4] in the run's world frame; times in seconds.
"""

from __future__ import annotations

import numpy as np

from semvo.camera import Camera
from semvo.geometry import Sim3, relative_transform, so3_exp, so3_log
from semvo.odometry.state import Segment


class MotionPrior:
    """The good frames' poses of the last `window_s` seconds (at least two) and this frame's
    constant-velocity prediction, which KLT's initial guess and the pose prior both use."""

    def __init__(self, window_s: float):
        self.window_s = window_s
        self.history: list[tuple[float, np.ndarray]] = []
        """(t, T_world_cam) of the good frames, oldest first."""
        self.T_world_predicted: np.ndarray | None = None
        """This frame's predicted T_world_cam (None without a history)."""

    def predict(self, t: float) -> None:
        """Predict the pose at time `t`, the frame about to be processed."""
        self.T_world_predicted = extrapolate_pose(self.history, t) if self.history else None

    def predicted_in(self, segment: Segment) -> np.ndarray | None:
        """The prediction as T_seg_cam [4, 4] in `segment`'s frame, or None."""
        if self.T_world_predicted is None:
            return None
        return segment.sim3_world_seg.inverse().apply_pose(self.T_world_predicted)

    def remember(self, segment: Segment, t: float, T_seg_cam: np.ndarray) -> None:
        """A good frame's pose (in `segment`'s frame) joins the history."""
        self.history.append((t, segment.sim3_world_seg.apply_pose(T_seg_cam)))
        window_start = t - self.window_s
        while len(self.history) > 2 and self.history[0][0] < window_start:
            self.history.pop(0)

    def index(self) -> dict[float, int]:
        """Where each time of the history is in `history`."""
        return {t: k for k, (t, _) in enumerate(self.history)}

    def predict_pixels(
        self, camera: Camera, pixels: np.ndarray, previous_t: float | None
    ) -> np.ndarray | None:
        """Where the tracks at `pixels` [N, 2] should land, rotated by the prediction: KLT's
        initial guess, so fast yaw does not outrun its search window ([N, 2], NaN where the ray
        leaves the image). Only when the last pose is the previous frame's (`previous_t`; after a
        lost frame the prediction is stale)."""
        if len(self.history) < 2 or self.history[-1][0] != previous_t or len(pixels) == 0:
            return None
        T_world_last = self.history[-1][1]
        R_predicted_last = self.T_world_predicted[:3, :3].T @ T_world_last[:3, :3]
        predicted, valid = camera.project(camera.unproject(pixels) @ R_predicted_last.T)
        predicted[~valid] = np.nan
        return predicted

    def attach_segment(self, t_reference: float, t_current: float, previous: Segment | None) -> Sim3:
        """World <- segment similarity of a segment initialised from the times `t_reference` to
        `t_current`: the first segment defines the world; a later one starts at the
        constant-velocity prediction of the last good pose, its unit baseline scaled to the
        distance travelled at the speed before the loss (`previous`: the segment before it)."""
        if not self.history:
            return Sim3.identity()
        T_world_ref = extrapolate_pose(self.history, t_reference)
        scale = 1.0
        if len(self.history) >= 2:
            # From the speeds of the last `window_s`, not one step's (a few percent of noise):
            # the whole new segment carries this scale.
            speed = predict_speed(self.history, 0.5 * (t_reference + t_current))
            travelled = speed * (t_current - t_reference)
            if travelled > 1e-6:
                scale = travelled
            elif previous is not None:
                scale = previous.sim3_world_seg.scale
        return Sim3(scale, T_world_ref[:3, :3], T_world_ref[:3, 3])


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
