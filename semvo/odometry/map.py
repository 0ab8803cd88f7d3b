"""The map: segments with their keyframes, landmarks and attached frames; triangulation of new
landmarks.

Each segment has its own frame `seg` (its first keyframe at the origin, first baseline of length
1); `Segment.sim3_world_seg` maps it into the run's world frame. Landmarks are points [3] in
their segment's frame, keyed by the id of the track that observes them.
"""

from __future__ import annotations

import numpy as np

from semvo.config import KeyframeConfig
from semvo.geometry import Sim3, nearest_rotation, triangulate
from semvo.odometry.state import AttachedFrame, Keyframe, Segment


class OdometryMap:
    """The segments of a run and which segment holds each posed frame."""

    def __init__(self, config: KeyframeConfig):
        self.config = config
        self.segments: list[Segment] = []
        self.segment_of_posed: dict[int, int] = {}
        """frame index -> index of the segment that holds its pose."""
        self._next_kf_id = 0

    @property
    def current(self) -> Segment:
        """The newest segment (the one being tracked)."""
        return self.segments[-1]

    def new_segment(self, sim3_world_seg: Sim3) -> Segment:
        segment = Segment(len(self.segments), sim3_world_seg)
        self.segments.append(segment)
        return segment

    def add_keyframe(
        self,
        segment: Segment,
        frame_index: int,
        t: float,
        T_seg_cam: np.ndarray,
        ids: np.ndarray,
        bearings: np.ndarray,
    ) -> Keyframe:
        """A new keyframe of `segment` at pose T_seg_cam [4, 4], observing the tracks `ids` [N]
        along `bearings` [N, 3] (camera frame)."""
        keyframe = Keyframe(
            self._next_kf_id,
            frame_index,
            t,
            T_seg_cam.copy(),
            {int(i): b for i, b in zip(ids, bearings, strict=True)},
        )
        self._next_kf_id += 1
        segment.keyframes.append(keyframe)
        return keyframe

    def attach(self, segment: Segment, frame_index: int, t: float, kf_id: int, T_kf_cam: np.ndarray) -> None:
        """Record a tracked frame by its pose T_kf_cam [4, 4] relative to keyframe `kf_id`."""
        segment.frames.append(AttachedFrame(frame_index, t, kf_id, T_kf_cam))
        self.segment_of_posed[frame_index] = segment.index

    def triangulate_new(
        self, segment: Segment, ids: np.ndarray, bearings: np.ndarray, T_seg_cam: np.ndarray
    ) -> None:
        """New landmarks for the tracks `ids` [N] (bearings [N, 3] at pose T_seg_cam) seen in an
        older window keyframe and now, with enough angle between the two rays."""
        window = segment.keyframes[-self.config.window_size :]
        candidates: dict[int, list[int]] = {}
        for index, track_id in enumerate(ids.tolist()):
            if track_id in segment.points_seg:
                continue
            for keyframe_index, keyframe in enumerate(window):
                if track_id in keyframe.observations:
                    candidates.setdefault(keyframe_index, []).append(index)
                    break
        for keyframe_index, indices in candidates.items():
            keyframe = window[keyframe_index]
            indices = np.array(indices)
            b_kf = np.array([keyframe.observations[int(ids[i])] for i in indices])
            triangulated = triangulate(
                np.stack([b_kf, bearings[indices]]),
                np.stack([keyframe.T_seg_cam, T_seg_cam]),
                self.config.min_triangulation_angle_deg,
            )
            for i, valid, point in zip(indices, triangulated.valid, triangulated.points_world, strict=True):
                if valid:
                    segment.points_seg[int(ids[i])] = point

    def landmarks_world(self) -> tuple[np.ndarray, np.ndarray]:
        """The newest segment's landmarks in the world frame: ids [M] and points [M, 3]."""
        if not self.segments:
            return np.zeros(0, np.int64), np.zeros((0, 3))
        segment = self.segments[-1]
        ids = np.fromiter(segment.points_seg.keys(), dtype=np.int64, count=len(segment.points_seg))
        if len(ids) == 0:
            return ids, np.zeros((0, 3))
        points = np.array([segment.points_seg[int(i)] for i in ids])
        sim3 = segment.sim3_world_seg
        return ids, sim3.scale * points @ sim3.R.T + sim3.t


def mapped_points(segment: Segment, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """bool [N], which of the track `ids` [N] have a landmark, and those landmarks [M, 3] (seg)."""
    # plain ints: iterating a numpy array of ids costs a scalar object per element
    points_seg, id_list = segment.points_seg, ids.tolist()
    mapped = np.fromiter((i in points_seg for i in id_list), bool, len(id_list))
    points = np.array([points_seg[i] for i in id_list if i in points_seg]).reshape(-1, 3)
    return mapped, points


def attached_pose(keyframe: Keyframe, T_kf_cam: np.ndarray) -> np.ndarray:
    """T_seg_cam [4, 4] of a frame attached to `keyframe` by `T_kf_cam`, its rotation made
    orthonormal again: such a pose may become a keyframe's, and rounding errors must not grow
    along chains of keyframes composed from one another."""
    T_seg_cam = keyframe.T_seg_cam @ T_kf_cam
    T_seg_cam[:3, :3] = nearest_rotation(T_seg_cam[:3, :3])
    return T_seg_cam


def seen_twice(keyframes: list[Keyframe]) -> np.ndarray:
    """Ids [M] of the tracks that at least two of `keyframes` observe."""
    if not keyframes:
        return np.zeros(0, np.int64)
    ids, counts = np.unique(
        np.concatenate([np.fromiter(kf.observations, np.int64, len(kf.observations)) for kf in keyframes]),
        return_counts=True,
    )
    return ids[counts >= 2]
