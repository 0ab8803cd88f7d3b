"""The motion prior: the recent poses, the constant-velocity prediction of the next one, and the
re-attachment of a new segment after a tracking loss.

Poses are T_world_cam [4, 4] in the run's world frame; times in seconds.
"""

from __future__ import annotations

import numpy as np

from semvo.camera import Camera
from semvo.odometry.state import Segment
from semvo.pose_math import Sim3, extrapolate_pose, predict_speed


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
