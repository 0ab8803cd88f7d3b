"""Two-view initialisation of a segment: an essential matrix on the bearings of a waiting frame
and the current one, the triangulated first map, and the frames seen while waiting, resectioned
on that map and bundle-adjusted with it.

Poses are T_seg_cam [4, 4] in the new segment's frame (the reference frame at the origin, the
baseline of length 1).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from semvo.backend import optimize_window
from semvo.config import OdometryConfig
from semvo.geometry import (
    EssentialResult,
    RansacOptions,
    Triangulation,
    estimate_essential,
    invert_transform,
    relative_transform,
    triangulate,
)
from semvo.io import Frame
from semvo.odometry.adjuster import window_problem
from semvo.odometry.map import OdometryMap
from semvo.odometry.state import AttachedFrame, PendingFrame, Segment, TrackedFrame
from semvo.odometry.tracking import PoseTracker

# Pose variables of the frames seen while initialising, in the initial bundle adjustment:
# this plus the frame index (keyframe ids count from 0, so they never reach it).
INIT_FRAME_POSE_ID = 1 << 40


class TwoView(NamedTuple):
    """A successful two-view geometry between a waiting frame (`reference`) and the current one."""

    reference: PendingFrame
    relative: EssentialResult
    inlier_ids: np.ndarray
    """[M] ids of the tracks that are inliers of the essential matrix."""
    poses_T_seg_cam: np.ndarray
    """[2, 4, 4] the reference's and the current frame's poses."""
    triangulated: Triangulation
    """The inliers' landmarks (seg frame)."""


class Initializer:
    """The frames waiting for a map, and the two-view geometry that makes one."""

    def __init__(self, config: OdometryConfig, ransac: RansacOptions):
        self.config = config
        self.ransac = ransac
        self.pending: list[PendingFrame] = []
        """The frames seen since initialising began (at most `init.max_wait_frames`), oldest first."""

    def clear(self) -> None:
        self.pending = []

    def first_pending_index(self, default: int) -> int:
        """The index of the oldest waiting frame (it may still get a pose), else `default`."""
        return self.pending[0].frame_index if self.pending else default

    def try_two_view(self, frame: Frame, ids: np.ndarray, bearings: np.ndarray) -> TwoView | None:
        """Add the frame (tracks `ids` [N], bearings [N, 3]) to the waiting ones, then try the
        two-view geometry against the oldest waiting frame that still shares `min_tracks`
        tracks with it (the longest baseline there is), and if that fails against up to
        `max_references - 1` younger ones. Older waiting frames are kept: once the map exists
        they are resectioned like the frames between the two views."""
        config = self.config.init
        self.pending.append(PendingFrame(frame.index, frame.t, ids, bearings))
        if len(self.pending) > config.max_wait_frames:
            self.pending.pop(0)
        shared = [
            (reference, *np.intersect1d(reference.ids, ids, return_indices=True))
            for reference in self.pending[:-1]
        ]
        candidates = [item for item in shared if len(item[1]) >= config.min_tracks]
        # Oldest first, then halfway, three quarters, ... of the way to the newest.
        picks = sorted({int(len(candidates) * (1.0 - 0.5**k)) for k in range(config.max_references)})
        for pick in picks if candidates else []:
            reference, common, ref_at, cur_at = candidates[pick]
            two_view = self._two_view(frame.index, common, reference.bearings[ref_at], bearings[cur_at])
            if two_view is not None:
                return TwoView(reference, *two_view)
        return None

    def _two_view(self, frame_index: int, common: np.ndarray, b_ref: np.ndarray, b_cur: np.ndarray):
        """The two-view geometry of a reference frame and frame `frame_index` from the bearings
        [M, 3] of their `common` tracks [M] in each: (essential result, inlier track ids, the
        two T_seg_cam [2, 4, 4], the triangulation), or None when it is degenerate or has too
        few inliers or points."""
        config = self.config.init
        rng = np.random.default_rng(self.config.seed + frame_index)
        relative = estimate_essential(b_ref, b_cur, self.ransac, rng, config.min_parallax_deg)
        if relative.degenerate or relative.inliers.sum() < config.min_inliers:
            return None
        poses_T_seg_cam = np.stack([np.eye(4), invert_transform(relative.T_cam2_cam1)])
        triangulated = triangulate(
            np.stack([b_ref[relative.inliers], b_cur[relative.inliers]]),
            poses_T_seg_cam,
            self.config.keyframes.min_triangulation_angle_deg,
        )
        if triangulated.valid.sum() < config.min_landmarks:
            return None
        return relative, common[relative.inliers], poses_T_seg_cam, triangulated

    def resection(
        self, segment: Segment, reference: PendingFrame, pose_tracker: PoseTracker, odometry_map: OdometryMap
    ) -> list[TrackedFrame]:
        """Poses of the frames seen while initialising other than the two initial keyframes
        (`reference` and the newest), from the new map, attached to the first keyframe; returns
        those posed, with their entries in `segment.frames`."""
        first = segment.keyframes[0]
        posed = []
        for pending in [p for p in self.pending[:-1] if p is not reference]:
            T_seg_cam = pose_tracker.absolute_pose(
                segment, pending.frame_index, pending.ids, pending.bearings, first.T_seg_cam
            )[0]
            if T_seg_cam is not None:
                T_kf_cam = relative_transform(first.T_seg_cam, T_seg_cam)
                odometry_map.attach(segment, pending.frame_index, pending.t, first.kf_id, T_kf_cam)
                posed.append(pending)
        segment.frames.sort(key=lambda item: item.frame_index)
        position_of = {item.frame_index: position for position, item in enumerate(segment.frames)}
        return [
            TrackedFrame(p.frame_index, p.t, p.ids, p.bearings, position_of[p.frame_index]) for p in posed
        ]

    def adjust_initial_map(self, segment: Segment, resectioned: list[TrackedFrame]) -> None:
        """Bundle adjustment of the new map over the two initial keyframes and the frames
        `resectioned` while initialising: the first keyframe fixed, the distance to the second
        held by a range factor (the scale), everything else free; the frames keep the poses it
        gives them.

        The two-view map alone holds both keyframes fixed (the gauge) and has only their two
        rays per landmark; the frames between them see the same landmarks from other places
        (see eval/STUDIES.md for what it changed).
        """
        first, second = segment.keyframes[0], segment.keyframes[1]
        # The two keyframes' window, with the frames added, and the gauge changed.
        problem = window_problem(segment, self.config.keyframes)[0]
        problem.fixed_keyframes = {first.kf_id}
        problem.scale_pair = (first.kf_id, second.kf_id)
        for item in resectioned:
            pose_id = INIT_FRAME_POSE_ID + item.frame_index
            problem.poses_T_seg_cam[pose_id] = first.T_seg_cam @ segment.frames[item.position].T_kf_cam
            for track_id, bearing in zip(item.ids.tolist(), item.bearings, strict=True):
                if track_id in segment.points_seg:
                    problem.observations.append((pose_id, track_id, bearing))
                    problem.points_seg.setdefault(track_id, segment.points_seg[track_id])
        result = optimize_window(problem, self.config.window)
        if not result.ok:
            return
        second.T_seg_cam = result.poses_T_seg_cam[second.kf_id]
        segment.points_seg.update(result.points_seg)
        for item in resectioned:
            T_seg_cam = result.poses_T_seg_cam[INIT_FRAME_POSE_ID + item.frame_index]
            segment.frames[item.position] = AttachedFrame(
                item.frame_index, item.t, first.kf_id, relative_transform(first.T_seg_cam, T_seg_cam)
            )
        keyframes = {first.kf_id: first, second.kf_id: second}
        outliers = result.outlier_observations
        for (pose_id, track_id, _), outlier in zip(problem.observations, outliers, strict=True):
            if outlier and pose_id in keyframes:
                keyframes[pose_id].observations.pop(track_id, None)
