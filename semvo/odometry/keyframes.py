"""Keyframe selection: when a tracked frame becomes a keyframe, and the frames tracked between
keyframes that are posed again after the next bundle adjustment.
"""

from __future__ import annotations

import numpy as np

from semvo.config import KeyframeConfig
from semvo.geometry import angle_between_deg
from semvo.odometry.state import Interval, Keyframe, Segment, TrackedFrame


class KeyframeSchedule:
    """The frames tracked since the newest keyframe and the newest intervals between keyframes."""

    def __init__(self, config: KeyframeConfig):
        self.config = config
        self.since_keyframe: list[TrackedFrame] = []
        """The frames tracked against the newest keyframe, oldest first."""
        self.intervals: list[Interval] = []
        """The newest `repose_intervals` intervals, oldest first."""

    def reset(self) -> None:
        """A new segment: nothing tracked yet."""
        self.since_keyframe, self.intervals = [], []

    def tracked(self, item: TrackedFrame) -> None:
        self.since_keyframe.append(item)

    def is_due(self, segment: Segment, ids: np.ndarray, bearings: np.ndarray, T_seg_cam: np.ndarray) -> bool:
        """Whether the frame just tracked (tracks `ids` [N], bearings [N, 3], pose T_seg_cam)
        becomes a keyframe: enough median parallax to the newest keyframe, or
        `max_interval_frames` frames since it, or too few of its landmarks still seen."""
        config = self.config
        last = segment.keyframes[-1]
        id_list = ids.tolist()
        common = [i for i, track_id in enumerate(id_list) if track_id in last.observations]
        landmarks_last = sum(1 for track_id in last.observations if track_id in segment.points_seg)
        landmarks_now = sum(1 for track_id in id_list if track_id in segment.points_seg)
        parallax = 0.0
        if common:
            R_cam_kf = T_seg_cam[:3, :3].T @ last.T_seg_cam[:3, :3]
            b_kf = np.array([last.observations[id_list[i]] for i in common]) @ R_cam_kf.T
            parallax = float(np.median(angle_between_deg(b_kf, bearings[common])))
        return (
            parallax >= config.min_parallax_deg
            or len(self.since_keyframe) >= config.max_interval_frames  # this frame included
            or landmarks_now < config.min_landmark_fraction * max(landmarks_last, 1)
        )

    def close_interval(self, previous: Keyframe, keyframe: Keyframe) -> list[Interval]:
        """The frame just tracked became `keyframe`: the frames tracked since `previous` (but it)
        form an interval; returns the newest intervals, for the keyframe's bundle adjustment."""
        self.intervals.append(Interval(previous, keyframe, self.since_keyframe[:-1]))
        self.intervals = self.intervals[max(0, len(self.intervals) - self.config.repose_intervals) :]
        self.since_keyframe = []
        return list(self.intervals)
