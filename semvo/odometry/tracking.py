"""Frame-to-map tracking: the absolute pose of a frame from its bearings to mapped landmarks
(P3P RANSAC with the motion prior, then refinement), the streak of lost frames, and the
landmarks that keep being outliers.

Poses are T_seg_cam [4, 4] in the tracked segment's frame.
"""

from __future__ import annotations

import numpy as np

from semvo.config import TrackingConfig
from semvo.frontend import MotionProbation
from semvo.geometry import RansacOptions, estimate_absolute_pose
from semvo.odometry.map import mapped_points
from semvo.odometry.state import Segment


class PoseTracker:
    """Absolute pose on the map, and what it tells about the map's landmarks."""

    def __init__(self, config: TrackingConfig, ransac: RansacOptions, seed: int):
        self.config = config
        self.ransac = ransac
        self.seed = seed
        self.lost_streak = 0
        """Frames in a row without a pose."""
        self.inlier_ids = np.zeros(0, np.int64)
        """This frame's mapped tracks that are inliers of its pose (for viewers)."""
        self.outlier_ids = np.zeros(0, np.int64)
        """This frame's mapped tracks that are not."""
        self._outlier_counts: dict[int, int] = {}  # track id -> frames it was an outlier

    def reset(self) -> None:
        """A new segment: no streak, no landmark judged yet."""
        self.lost_streak = 0
        self._outlier_counts = {}

    def new_frame(self) -> None:
        self.inlier_ids = self.outlier_ids = np.zeros(0, np.int64)

    @property
    def min_inliers(self) -> int:
        """The fewest inliers of a pose (and at least the 4 a pose needs)."""
        return max(self.config.min_inliers, 4)

    def absolute_pose(
        self,
        segment: Segment,
        frame_index: int,
        ids: np.ndarray,
        bearings: np.ndarray,
        prior: np.ndarray | None,
    ) -> tuple[np.ndarray | None, int, np.ndarray, np.ndarray]:
        """The pose T_seg_cam of frame `frame_index` from its tracks `ids` [N] (bearings [N, 3])
        on the segment's landmarks, near `prior` (T_seg_cam or None). Returns (pose or None,
        inlier count, the mapped track ids [M], bool [M] which of them are inliers)."""
        mapped, points = mapped_points(segment, ids)
        if mapped.sum() < self.min_inliers:
            return None, 0, ids[mapped], np.zeros(int(mapped.sum()), bool)
        rng = np.random.default_rng(self.seed + frame_index)
        estimate = estimate_absolute_pose(bearings[mapped], points, self.ransac, rng, prior)
        inliers = int(estimate.inliers.sum())
        if inliers < self.config.min_inliers:
            return None, inliers, ids[mapped], estimate.inliers
        return estimate.T_world_cam, inliers, ids[mapped], estimate.inliers

    def lost(self) -> bool:
        """A frame without a pose; whether the streak is long enough to give the segment up."""
        self.lost_streak += 1
        return self.lost_streak >= self.config.max_lost_frames

    def tracked(self, mapped_ids: np.ndarray, inlier_mask: np.ndarray) -> None:
        """A frame with a pose, whose mapped tracks `mapped_ids` [M] are inliers where
        `inlier_mask` [M] holds."""
        self.lost_streak = 0
        self.inlier_ids, self.outlier_ids = mapped_ids[inlier_mask], mapped_ids[~inlier_mask]

    def drop_outlier_landmarks(
        self,
        segment: Segment,
        mapped_ids: np.ndarray,
        inlier_mask: np.ndarray,
        map_refined: bool,
        probation: MotionProbation,
    ) -> None:
        """Drop the landmarks that were outliers of `landmark_max_outlier_frames` poses, and at
        once those of tracks on probation (`probation`, caught moving). `map_refined`: no
        keyframe's bundle adjustment is pending; while one is, the map is not refined yet: its
        new landmarks miss by more than a threshold often enough, and counting that against
        them drops good ones for good (on the real-texture cylinder, +35% velocity error)."""
        limit = self.config.landmark_max_outlier_frames
        for track_id in mapped_ids[~inlier_mask]:
            track_id = int(track_id)
            if probation.catch(track_id):
                segment.points_seg.pop(track_id, None)
                continue
            if not map_refined:
                continue
            self._outlier_counts[track_id] = self._outlier_counts.get(track_id, 0) + 1
            if self._outlier_counts[track_id] >= limit:
                segment.points_seg.pop(track_id, None)
