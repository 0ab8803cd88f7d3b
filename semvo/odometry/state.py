"""The odometry's data: per-frame stats and viewer info, keyframes, segments and the frames
attached to them, the frames kept for later posing, the result.

Poses are T_world_cam (4x4) in the run's world frame, or T_seg_cam in a segment's own frame
(its first keyframe at the origin, first baseline of length 1; `Segment.sim3_world_seg` maps it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum, IntEnum
from typing import NamedTuple

import numpy as np

from semvo.backend import PoseGraph
from semvo.geometry import Sim3, blend_poses, invert_transform, relative_transform


class State(Enum):
    INITIALISING = "initialising"
    TRACKING = "tracking"


@dataclass
class FrameStats:
    """One row of stats.csv."""

    frame: int
    t: float
    tracked: int
    inliers: int
    rejected_by_semantics: int
    keyframe: int
    lost: int
    segment: int
    time_ms: float


class TrackState(IntEnum):
    """What became of a track in a frame (for visualisation)."""

    TRACKED = 0
    """Tracked, not used for the pose (no landmark yet, or initialising)."""
    INLIER = 1
    """Used: an inlier of the frame's pose."""
    OUTLIER = 2
    """Rejected by RANSAC."""
    REJECTED_BY_SEMANTICS = 3
    """Rejected by the semantic gate (label inconsistency or class policy)."""


@dataclass
class FrameInfo:
    """What one frame looked like to the odometry; for viewers, valid until the next step."""

    frame: int
    t: float
    ids: np.ndarray
    """[N] track ids (a landmark's id is its track's id)."""
    pixels: np.ndarray
    """[N, 2] track positions (x, y) in the raw image."""
    states: np.ndarray
    """[N] TrackState codes."""
    labels: np.ndarray
    """[N] uint8 reference label of each track (255 = unknown)."""
    T_world_cam: np.ndarray | None
    """The frame's pose when tracked (before later window optimisation), else None."""
    keyframe: bool


@dataclass
class OdometryResult:
    """Poses T_world_cam of the tracked frames and of the keyframes, in time order."""

    frame_indices: np.ndarray
    timestamps: np.ndarray
    poses_T_world_cam: np.ndarray
    keyframe_frame_indices: np.ndarray
    keyframe_timestamps: np.ndarray
    keyframe_poses_T_world_cam: np.ndarray


@dataclass
class Keyframe:
    kf_id: int
    frame_index: int
    t: float
    T_seg_cam: np.ndarray
    observations: dict[int, np.ndarray]
    """track id -> unit bearing (camera frame) of the tracks usable at this keyframe."""
    T_kf_previous: np.ndarray | None = None
    """The previous keyframe's pose in this keyframe's frame with which the frames tracked in
    between agree: as optimised by this keyframe's first bundle adjustment when those frames
    were posed again against its map (`KeyframeConfig.repose_intervals`), else as tracked before it;
    for a segment's second keyframe, as the initialisation left it (`refine_first_baseline`);
    None for its first keyframe (and its second without that option)."""

    def agree_with(self, previous: Keyframe) -> None:
        """Set `T_kf_previous` from both keyframes' poses as they are now."""
        self.T_kf_previous = relative_transform(self.T_seg_cam, previous.T_seg_cam)


class AttachedFrame(NamedTuple):
    """A tracked frame recorded in its segment by its pose relative to a keyframe."""

    frame_index: int
    t: float
    kf_id: int
    T_kf_cam: np.ndarray
    """[4, 4] the frame's pose in the frame of keyframe `kf_id`."""


@dataclass
class PendingFrame:
    """A frame observed while initialising: kept to get its pose once the map exists."""

    frame_index: int
    t: float
    ids: np.ndarray
    """[N] ids of its usable tracks."""
    bearings: np.ndarray
    """[N, 3] their unit bearings (camera frame)."""


@dataclass
class TrackedFrame:
    """A posed frame's usable observations and `position`, its entry in `Segment.frames`: kept
    for a frame tracked since the last keyframe, to pose it again once the next keyframe's
    bundle adjustment has refined the map, and for a frame resectioned while initialising, to
    adjust it with the initial map."""

    frame_index: int
    t: float
    ids: np.ndarray
    """[N] ids of its usable tracks."""
    bearings: np.ndarray
    """[N, 3] their unit bearings (camera frame)."""
    position: int


class Interval(NamedTuple):
    """Two consecutive keyframes and the frames tracked between them."""

    previous: Keyframe
    keyframe: Keyframe
    tracked: list[TrackedFrame]


@dataclass
class Segment:
    """One continuously tracked stretch: its keyframes, landmarks and attached frames."""

    index: int
    sim3_world_seg: Sim3
    keyframes: list[Keyframe] = field(default_factory=list)
    points_seg: dict[int, np.ndarray] = field(default_factory=dict)
    frames: list[AttachedFrame] = field(default_factory=list)
    """Every tracked frame, attached to a keyframe."""
    pose_graph: PoseGraph = field(default_factory=PoseGraph)
    final_keyframes: int = 0
    """Keyframes that left the window: their poses are final and in the pose graph."""


def frame_poses(
    segment: Segment, keyframe_poses_seg: dict[int, np.ndarray]
) -> list[tuple[int, float, np.ndarray]]:
    """(frame index, t, T_seg_cam) of the segment's tracked frames, given its keyframe poses.

    A frame between keyframes a and b agrees with b's pose relative to a at one moment (b's
    tracking, or b's first bundle adjustment when the frame was posed again after it). Later
    bundle adjustments correct a and b differently, so attaching the frame to a alone would put
    the whole difference into the step from the frame before b to b (3.5x the velocity error of
    other steps on simulated runs). The frame's pose is therefore blended, by time, between its
    pose attached to a and its pose attached to b through that relative pose
    (`Keyframe.T_kf_previous`). Frames after the newest keyframe stay attached to it.
    """
    keyframes = segment.keyframes
    by_id = {kf.kf_id: kf for kf in keyframes}
    next_of = {kf.kf_id: nxt for kf, nxt in zip(keyframes, keyframes[1:], strict=False)}
    poses = []
    for frame_index, t, kf_id, T_kf_cam in segment.frames:
        T_seg_cam = keyframe_poses_seg[kf_id] @ T_kf_cam
        following = next_of.get(kf_id)
        if following is not None and following.T_kf_previous is not None:
            start = by_id[kf_id].t
            weight = (t - start) / (following.t - start) if following.t > start else 0.0
            if 0.0 < weight < 1.0:
                T_seg_following = keyframe_poses_seg[following.kf_id] @ following.T_kf_previous
                T_seg_cam = blend_poses(T_seg_cam, T_seg_following @ T_kf_cam, weight)
        poses.append((frame_index, t, T_seg_cam))
    return poses


def keyframe_poses(segment: Segment) -> dict[int, np.ndarray]:
    """T_seg_cam of every keyframe: final ones from the optimised pose graph, the window's attached
    to the last final keyframe by their window estimates."""
    if segment.final_keyframes == 0:
        return {kf.kf_id: kf.T_seg_cam for kf in segment.keyframes}
    poses = segment.pose_graph.optimize()
    anchor = segment.keyframes[segment.final_keyframes - 1]
    T_graph_window = poses[anchor.kf_id] @ invert_transform(anchor.T_seg_cam)
    for keyframe in segment.keyframes[segment.final_keyframes :]:
        poses[keyframe.kf_id] = T_graph_window @ keyframe.T_seg_cam
    return poses


def as_result(frames: list, keyframes: list) -> OdometryResult:
    def stack(items):
        items = sorted({item[0]: item for item in items}.values(), key=lambda item: item[0])
        indices = np.array([item[0] for item in items], dtype=np.int64)
        times = np.array([item[1] for item in items], dtype=np.float64)
        poses = np.array([item[2] for item in items]).reshape(-1, 4, 4)
        return indices, times, poses

    return OdometryResult(*stack(frames), *stack(keyframes))


def world_trajectory(segments: list[Segment], refined: bool) -> OdometryResult:
    """The poses T_world_cam of every frame and keyframe of `segments`: with `refined`, the
    keyframes from the pose graph (`keyframe_poses`), else at their window estimates."""
    frames, keyframes = [], []
    for segment in segments:
        if refined:
            keyframe_poses_seg = keyframe_poses(segment)
        else:
            keyframe_poses_seg = {kf.kf_id: kf.T_seg_cam for kf in segment.keyframes}
        sim3 = segment.sim3_world_seg
        for kf in segment.keyframes:
            keyframes.append((kf.frame_index, kf.t, sim3.apply_pose(keyframe_poses_seg[kf.kf_id])))
        for frame_index, t, T_seg_cam in frame_poses(segment, keyframe_poses_seg):
            frames.append((frame_index, t, sim3.apply_pose(T_seg_cam)))
    return as_result(frames, keyframes)
