"""The streaming odometry: `vo = Odometry(config, camera); for f in frames: vo.step(f); vo.result()`.

PALVO-style: KLT tracks on the raw image -> bearings -> semantic gate -> two-view initialisation
(essential matrix on the sphere; the new map is bundle-adjusted with the frames seen while
waiting for it) -> frame-to-map absolute pose (P3P RANSAC with a motion prior,
then refinement) -> keyframes with triangulated landmarks -> gtsam sliding-window bundle
adjustment on bearings, anchored by fixed older keyframes that see the window's landmarks -> a
pose graph over all keyframes; frames between two keyframes are posed again against the map
of the later keyframe's bundle adjustment, then take both keyframes' later corrections, blended
by time. A keyframe's bundle adjustment takes effect `keyframes.adjust_delay_frames` frames
later (or before the next keyframe, if that comes first), so that it can run in a worker
process while the next frames are tracked (`semvo.backend.solver`), and so does the re-posing
of the frames between keyframes after it; the schedule is fixed by frame counts, never by the
worker's timing. Landmarks whose tracks were lost (an occluder
passed) are looked for again where the frame's pose projects them, by KLT from a recent
keyframe's image, and tracked again under their old ids. A tracking failure starts a new
segment, attached to the last good pose with its scale matched to the speed of the last second
before the loss (a constant-acceleration fit).

Frames: each segment has its own frame `seg` (its first keyframe at the origin, first baseline
of length 1); `Segment.sim3_world_seg` maps it into the run's world frame.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from semvo.backend import WindowProblem, optimize_window
from semvo.backend.repose import ReposeJob, repose
from semvo.backend.solver import InlineSolver, Ticket
from semvo.camera import Camera
from semvo.classes import UNKNOWN_LABEL, ClassTable
from semvo.config import KeyframeConfig, OdometryConfig
from semvo.config_io import ConfigError
from semvo.frontend import DetectorConfig, FeatureTracker, GateResult, PreparedImage, SemanticGate
from semvo.geometry import (
    RansacOptions,
    Sim3,
    angle_between_deg,
    estimate_absolute_pose,
    estimate_essential,
    invert_transform,
    nearest_rotation,
    transform_points,
    triangulate,
)
from semvo.io import Frame
from semvo.odometry_data import (
    FrameInfo,
    FrameStats,
    Keyframe,
    OdometryResult,
    Segment,
    TrackState,
    as_result,
    frame_poses,
    keyframe_poses,
)
from semvo.pose_math import extrapolate_pose, predict_speed

# The newest frames whose poses the constant-velocity prediction reads (`extrapolate_pose`).
_PRIOR_FRAMES = 2
# A landmark found again within this distance of a live track's pixel is the same corner: a mapped
# track keeps it, an unmapped one hands it back.
_REFIND_MIN_SEPARATION_PX = 2.0
# Frames between two looks for a landmark that keeps not being found, at most.
_REFIND_MAX_WAIT = 8
# Pose variables of the frames seen while initialising, in the initial bundle adjustment:
# this plus the frame index (keyframe ids count from 0, so they never reach it).
_INIT_FRAME_POSE_ID = 1 << 40


class State(Enum):
    INITIALISING = "initialising"
    TRACKING = "tracking"


@dataclass
class _Pending:
    """A frame observed while initialising: kept to get its pose once the map exists."""

    frame_index: int
    t: float
    ids: np.ndarray
    bearings: np.ndarray


@dataclass
class _Tracked:
    """A posed frame's usable observations and `position`, its entry in `Segment.frames`: kept
    for a frame tracked since the last keyframe, to pose it again once the next keyframe's
    bundle adjustment has refined the map, and for a frame resectioned while initialising, to
    adjust it with the initial map."""

    frame_index: int
    t: float
    ids: np.ndarray
    bearings: np.ndarray
    position: int


@dataclass
class _Adjustment:
    """A keyframe's window bundle adjustment, submitted to the solver and applied (with the
    re-posing of `intervals`) once `frames_processed` reaches `due`."""

    segment: Segment
    problem: WindowProblem
    anchors: list[Keyframe]
    window: list[Keyframe]
    intervals: list[tuple[Keyframe, Keyframe, list[_Tracked]]]
    ticket: Ticket
    due: int
    delayed: bool
    """Frames are tracked before it is applied (they are posed again then)."""


@dataclass
class _Reposing:
    """Frames of `segment` to pose again in the solver (`job`, one entry per frame).
    `_take_reposes` writes their new poses into `Segment.frames`, attached to the keyframe pose
    `T_seg_kf` of the time. A frame tracked while the adjustment was pending (`since`) takes its
    starting pose where the refinement fails, and its motion-prior history entry takes the new
    pose; a frame between keyframes keeps its entry where the refinement fails."""

    segment: Segment
    job: ReposeJob
    positions: list[int] = field(default_factory=list)
    T_seg_kf: list[np.ndarray] = field(default_factory=list)
    since: list[bool] = field(default_factory=list)
    ticket: Ticket | None = None

    def add(self, position: int, bearings_cam: np.ndarray, points_seg: np.ndarray, T_seg_cam: np.ndarray,
            T_seg_kf: np.ndarray, since: bool) -> None:
        """A frame: its `Segment.frames` position, usable bearings [N, 3] and their landmarks
        [N, 3], the starting pose T_seg_cam [4, 4]."""
        self.job.bearings_cam.append(bearings_cam)
        self.job.points_seg.append(points_seg)
        self.job.T_seg_cam.append(T_seg_cam)
        self.positions.append(position)
        self.T_seg_kf.append(T_seg_kf)
        self.since.append(since)


@dataclass
class _Template:
    """A keyframe as a template for finding its landmarks again: its image (`FeatureTracker.image`)
    and the pixels [M, 2] of its observations, by track ids [M] in increasing order."""

    image: np.ndarray
    ids: np.ndarray
    pixels: np.ndarray


class Odometry:
    """Monocular semantic visual odometry on bearings; see the module docstring."""

    def __init__(
        self,
        config: OdometryConfig,
        camera: Camera,
        classes: ClassTable | None = None,
        solver: InlineSolver | None = None,
    ):
        """`solver`: where the window bundle adjustments run (`semvo.backend.solver`; default
        in this process). It changes the speed, never the result."""
        self.config = config
        self.camera = camera
        self.tracker = FeatureTracker(camera, scaled_detector(config, camera), config.tracker)
        self.gate = SemanticGate(config.semantics.gate, classes or ClassTable.load())
        threshold_deg = config.tracking.ransac_threshold_px * camera.pixel_angle_deg()
        if not threshold_deg < 90.0:
            raise ConfigError(f"tracking.ransac_threshold_px: {config.tracking.ransac_threshold_px} px is "
                              f"{threshold_deg:.0f} deg on this camera; it must stay below 90 deg")
        self.ransac = RansacOptions(
            threshold_deg=threshold_deg, max_iterations=config.tracking.ransac_max_iterations
        )
        self.state = State.INITIALISING
        self.segments: list[Segment] = []
        self.frames_processed = 0
        self._pending: list[_Pending] = []
        self._since_keyframe: list[_Tracked] = []  # frames tracked against the newest keyframe
        # (previous keyframe, next keyframe, frames tracked between them) of the newest intervals
        self._intervals: list[tuple[Keyframe, Keyframe, list[_Tracked]]] = []
        self._lost_streak = 0
        self._outlier_counts: dict[int, int] = {}
        self._next_kf_id = 0
        # (t, T_world_cam) of the good frames of the last reattach_speed_window_s, at least 2
        self._last_good: list[tuple[float, np.ndarray]] = []
        self._unsettled: list[FrameStats] = []
        self._inlier_ids = np.zeros(0, np.int64)
        self._outlier_ids = np.zeros(0, np.int64)
        self.last_info: FrameInfo | None = None
        self._previous_t: float | None = None
        self._previous_index: int | None = None
        self._segment_of_posed: dict[int, int] = {}  # frame index -> segment that holds its pose
        self._avoid: np.ndarray | None = None  # this frame's detection mask from the class policy
        # Tracks of classes that can move, kept while the geometry shows them static
        # (policy_verifies_motion): their ids, by the latest verdict, and those caught moving.
        self._movable_ids: set[int] = set()
        self._caught_moving: set[int] = set()
        # Finding lost landmarks again (tracking.refind_lost_landmarks): the newest keyframes'
        # templates by kf_id, and the semantic reference (ref_label, ref_set) of each track.
        self._templates: dict[int, _Template] = {}
        # by track id: the frame (frames_processed) from which a landmark that was not found may
        # be looked for again, and how often in a row it was not found
        self._refind_after = np.zeros(0, np.int64)
        self._refind_misses = np.zeros(0, np.int64)
        self._references: dict[int, tuple[int, int]] = {}
        # this frame's constant-velocity prediction T_world_cam (None without a history): KLT's
        # guess and the pose prior both use it
        self._T_world_predicted: np.ndarray | None = None
        self.solver = solver if solver is not None else InlineSolver()
        self._adjustment: _Adjustment | None = None  # submitted, not applied yet
        self._reposing: _Reposing | None = None  # submitted, not collected yet

    # --- the stream ---------------------------------------------------------------------------
    def prepare(self, frame: Frame) -> PreparedImage:
        """The work on `frame.image` that needs no odometry state (grey, filled surround, polar
        image, the rotation from the frame prepared before): `step` uses `frame.prepared` when
        it holds this. Thread-safe when one thread prepares the frames in order, so the decoding
        thread can do it ahead (`prefetch_frames(..., prepare=odometry.prepare)`)."""
        return self.tracker.prepare(frame.image)

    def step(self, frame: Frame) -> list[FrameStats]:
        """Process one frame; returns the stats rows that are settled, in frame order.

        A frame seen while initialising may still get a pose once the map exists, so its row
        is held back until that is decided; `flush()` returns the rows still held.
        """
        self._check_frame(frame)
        stats = self._process(frame)
        self._previous_index = frame.index
        self._unsettled.append(stats)
        if self.state is State.INITIALISING:
            first_pending = self._pending[0].frame_index if self._pending else frame.index + 1
            settled = [row for row in self._unsettled if row.frame < first_pending]
            self._unsettled = [row for row in self._unsettled if row.frame >= first_pending]
            return settled
        return self.flush()

    def _check_frame(self, frame: Frame) -> None:
        """ValueError for a frame the odometry cannot take (API use; `semvo run` validates the
        sequence before): indices and times must increase, labels must be the image's size."""
        if self._previous_index is not None and not frame.index > self._previous_index:
            raise ValueError(f"frame index {frame.index} after {self._previous_index}: indices must increase")
        if not np.isfinite(frame.t) or (self._previous_t is not None and not frame.t > self._previous_t):
            raise ValueError(f"frame {frame.index}: time {frame.t} s after {self._previous_t} s: times "
                             "must be finite and increase")
        size = (self.camera.height, self.camera.width)
        if frame.semantics is not None and np.shape(frame.semantics)[:2] != size:
            raise ValueError(f"frame {frame.index}: labels are {np.shape(frame.semantics)}, the camera is "
                             f"{size[1]}x{size[0]}")

    def flush(self) -> list[FrameStats]:
        """Settle every held row: a frame has a pose exactly when it is in the trajectory, and a
        frame posed once a new segment initialised is counted in that segment."""
        for row in self._unsettled:
            row.lost = int(row.frame not in self._segment_of_posed)
            row.segment = self._segment_of_posed.get(row.frame, row.segment)
        settled, self._unsettled = self._unsettled, []
        return settled

    def finish(self) -> None:
        """Apply the bundle adjustment still pending (`keyframes.adjust_delay_frames`) and take
        the frames posed again after it; `result` does it as well. Call it after the last frame,
        not in between: applying an adjustment early changes the estimates of the frames that
        follow."""
        self._apply_pending()
        self._take_reposes()

    def _apply_pending(self) -> None:
        if self._adjustment is not None:
            adjustment, self._adjustment = self._adjustment, None
            self._apply_adjustment(adjustment)

    def _take_reposes(self) -> None:
        """Write the poses of the frames posed again in the solver after the last adjustment.
        Until then only the trajectory, and a re-attachment after a loss, would read them: it
        takes them first (`_attach_segment`)."""
        if self._reposing is None:
            return
        reposing, self._reposing = self._reposing, None
        history = self._history_index()
        segment = reposing.segment
        for position, T_seg_kf, since, start, refined in zip(
            reposing.positions, reposing.T_seg_kf, reposing.since, reposing.job.T_seg_cam,
            self.solver.collect(reposing.ticket), strict=True,
        ):
            if since:
                self._set_reposed(segment, position, T_seg_kf, start if refined is None else refined, history)
            elif refined is not None:
                self._set_reposed(segment, position, T_seg_kf, refined)

    def _history_index(self) -> dict[float, int]:
        """Where each time of the motion prior's history is in `_last_good`."""
        return {t: k for k, (t, _) in enumerate(self._last_good)}

    def _set_reposed(self, segment: Segment, position: int, T_seg_kf: np.ndarray, T_seg_cam: np.ndarray,
                     history: dict[float, int] | None = None) -> None:
        """A frame posed again: its `Segment.frames` entry attached to the keyframe pose T_seg_kf
        by T_seg_cam [4, 4], and with `history` (`_history_index`) its motion-prior entry too."""
        frame_index, t, kf_id, _ = segment.frames[position]
        segment.frames[position] = (frame_index, t, kf_id, invert_transform(T_seg_kf) @ T_seg_cam)
        if history is not None and t in history:
            self._last_good[history[t]] = (t, segment.sim3_world_seg.apply_pose(T_seg_cam))

    def _process(self, frame: Frame) -> FrameStats:
        started = time.perf_counter()
        if self._adjustment is not None and self.frames_processed >= self._adjustment.due:
            self._apply_pending()
        self._T_world_predicted = extrapolate_pose(self._last_good, frame.t) if self._last_good else None
        prepared = frame.prepared if isinstance(frame.prepared, PreparedImage) else self.prepare(frame)
        self._avoid = self.gate.detection_mask(frame.semantics)  # where new corners would be dropped
        tracks = self.tracker.track(prepared, self._predict_pixels(), avoid=self._avoid)
        ids = tracks.ids
        bearings = self.camera.unproject(tracks.pixels.astype(np.float64))
        gate = self.gate.update(tracks, frame.semantics)
        caught = self._note_movable(ids, gate)
        if self.config.semantics.release_rejected_tracks:
            # Rejected for good: give their share of the feature budget to usable corners.
            self.tracker.remove(gate.inconsistent | gate.dropped_by_policy | caught)
            self._caught_moving.difference_update(ids[caught].tolist())
        usable_by_semantics = gate.usable & ~caught
        usable = usable_by_semantics & np.all(np.isfinite(bearings), axis=1)
        ids, bearings = ids[usable], bearings[usable]
        inliers, keyframe, lost, pose = 0, False, True, None
        self._inlier_ids = self._outlier_ids = np.zeros(0, np.int64)
        if self.state is State.INITIALISING:
            inliers = self._initialise(frame, ids, bearings)
            lost = inliers == 0
        else:
            pose, inliers = self._track(frame, ids, bearings)
            lost = pose is None
            if not lost:
                keyframe = self._maybe_keyframe(frame, ids, bearings, pose)
                tracking = self.config.tracking
                if (
                    not keyframe
                    and tracking.refind_lost_landmarks
                    and self.frames_processed % tracking.refind_every_frames == 0
                ):
                    self._refind_lost(self.segments[-1], pose, frame.semantics)
        self.last_info = self._frame_info(
            frame, tracks, usable_by_semantics, pose if not lost else None, keyframe
        )
        if self.state is State.TRACKING and self.tracker.needs_replenish():
            self.tracker.replenish(avoid=self._avoid)  # this frame's image, as tracked
        self.frames_processed += 1
        self._previous_t = frame.t
        return FrameStats(
            frame.index,
            frame.t,
            int(len(tracks.ids)),
            int(inliers),
            int(gate.rejected + caught.sum()),
            int(keyframe),
            int(lost),
            max(len(self.segments) - 1, 0),
            round((time.perf_counter() - started) * 1000, 3),
        )

    def _note_movable(self, ids: np.ndarray, gate: GateResult) -> np.ndarray:
        """Update the movable set from this frame's verdict on the tracks `ids` [N]; returns
        bool [N], the tracks caught moving earlier (to be dropped)."""
        if gate.on_probation.any() or self._movable_ids:
            self._movable_ids.difference_update(ids[gate.usable & ~gate.on_probation].tolist())
            self._movable_ids.update(ids[gate.on_probation].tolist())
        if not self._caught_moving:
            return np.zeros(len(ids), dtype=bool)
        return np.isin(ids, np.fromiter(self._caught_moving, np.int64))

    def _catch_moving(self, segment: Segment, track_id: int) -> bool:
        """A movable track's landmark disagreed with the geometry: drop it and the track for good."""
        if track_id not in self._movable_ids:
            return False
        segment.points_seg.pop(track_id, None)
        self._movable_ids.discard(track_id)
        self._caught_moving.add(track_id)
        return True

    def _predict_pixels(self) -> np.ndarray | None:
        """Where the current tracks should land, rotated by the constant-velocity prediction:
        KLT's initial guess, so fast yaw does not outrun its search window. Only when the last
        pose is the previous frame's (after a lost frame the prediction is stale)."""
        if (
            self.state is not State.TRACKING
            or len(self._last_good) < 2
            or self._last_good[-1][0] != self._previous_t
        ):
            return None
        pixels = self.tracker.tracks.pixels.astype(np.float64)
        if len(pixels) == 0:
            return None
        T_world_last = self._last_good[-1][1]
        R_predicted_last = self._T_world_predicted[:3, :3].T @ T_world_last[:3, :3]
        predicted, valid = self.camera.project(self.camera.unproject(pixels) @ R_predicted_last.T)
        predicted[~valid] = np.nan
        return predicted

    def _frame_info(
        self, frame: Frame, tracks, gate_usable: np.ndarray, T_seg_cam, keyframe: bool
    ) -> FrameInfo:
        states = np.full(len(tracks.ids), TrackState.TRACKED, dtype=np.int8)
        states[~gate_usable] = TrackState.REJECTED_BY_SEMANTICS
        states[np.isin(tracks.ids, self._inlier_ids)] = TrackState.INLIER
        states[np.isin(tracks.ids, self._outlier_ids)] = TrackState.OUTLIER
        T_world_cam = None
        if T_seg_cam is not None and self.segments:
            T_world_cam = self.segments[-1].sim3_world_seg.apply_pose(T_seg_cam)
        return FrameInfo(
            frame.index,
            frame.t,
            tracks.ids.copy(),
            tracks.pixels.copy(),
            states,
            tracks.ref_label.copy(),
            T_world_cam,
            keyframe,
        )

    def landmarks_world(self) -> tuple[np.ndarray, np.ndarray]:
        """Current segment's landmarks in the world frame: ids [M] and points [M, 3]."""
        if not self.segments:
            return np.zeros(0, np.int64), np.zeros((0, 3))
        segment = self.segments[-1]
        ids = np.fromiter(segment.points_seg.keys(), dtype=np.int64, count=len(segment.points_seg))
        if len(ids) == 0:
            return ids, np.zeros((0, 3))
        points = np.array([segment.points_seg[int(i)] for i in ids])
        sim3 = segment.sim3_world_seg
        return ids, sim3.scale * points @ sim3.R.T + sim3.t

    # --- initialisation -----------------------------------------------------------------------
    def _initialise(self, frame: Frame, ids: np.ndarray, bearings: np.ndarray) -> int:
        """Try the two-view initialisation against the oldest pending frame that still shares
        `min_tracks` tracks with this one (the longest baseline there is), then, if that fails,
        against up to `max_references - 1` younger ones; returns the essential-matrix inlier
        count on success, else 0. Older pending frames are kept: once the map exists they are
        resectioned like the frames between the two views."""
        config = self.config.init
        self._pending.append(_Pending(frame.index, frame.t, ids, bearings))
        if len(self._pending) > config.max_wait_frames:
            self._pending.pop(0)
        shared = [(reference, *np.intersect1d(reference.ids, ids, return_indices=True))
                  for reference in self._pending[:-1]]
        candidates = [item for item in shared if len(item[1]) >= config.min_tracks]
        # Oldest first, then halfway, three quarters, ... of the way to the newest.
        picks = sorted({int(len(candidates) * (1.0 - 0.5**k)) for k in range(config.max_references)})
        for pick in picks if candidates else []:
            reference, common, ref_at, cur_at = candidates[pick]
            two_view = self._two_view(frame.index, common, reference.bearings[ref_at], bearings[cur_at])
            if two_view is not None:
                break
        else:
            return 0
        relative, inlier_ids, poses_T_seg_cam, triangulated = two_view  # `reference` is the pick's
        segment = Segment(len(self.segments), self._attach_segment(reference.t, frame.t))
        self.segments.append(segment)
        for track_id, point in zip(
            inlier_ids[triangulated.valid], triangulated.points_world[triangulated.valid], strict=True
        ):
            segment.points_seg[int(track_id)] = point
        for pending, T_seg_cam in ((reference, poses_T_seg_cam[0]), (self._pending[-1], poses_T_seg_cam[1])):
            keyframe = self._add_keyframe(
                segment, pending.frame_index, pending.t, T_seg_cam, pending.ids, pending.bearings
            )
            self._attach(segment, pending.frame_index, pending.t, keyframe.kf_id, np.eye(4))
        self._adjust(segment, [], delay_frames=0)
        resectioned = self._resection_pending(segment, [p for p in self._pending[:-1] if p is not reference])
        if self.config.init.adjust_with_waiting_frames and resectioned:
            self._adjust_initial_map(segment, resectioned)
        if self.config.keyframes.refine_first_baseline:
            # The waiting frames agree with both initial keyframes now: later moves of the
            # second one are spread over them (frame_poses) instead of a step into it.
            segment.keyframes[1].agree_with(segment.keyframes[0])
        self._remember(segment, segment.keyframes[1].t, segment.keyframes[1].T_seg_cam)
        self._pending = []
        self._since_keyframe, self._intervals = [], []
        self.state = State.TRACKING
        self._lost_streak = 0
        self._outlier_counts = {}
        return int(relative.inliers.sum())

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

    def _attach_segment(self, t_reference: float, t_current: float) -> Sim3:
        """World <- segment similarity: the first segment defines the world; a later one starts at
        the constant-velocity prediction of the last good pose, its unit baseline scaled to the
        distance travelled at the speed before the loss."""
        self._take_reposes()  # the history complete
        if not self._last_good:
            return Sim3.identity()
        T_world_ref = extrapolate_pose(self._last_good, t_reference)
        scale = 1.0
        if len(self._last_good) >= 2:
            # From the speeds of the last `reattach_speed_window_s`, not one step's (a few
            # percent of noise): the whole new segment carries this scale.
            speed = predict_speed(self._last_good, 0.5 * (t_reference + t_current))
            travelled = speed * (t_current - t_reference)
            if travelled > 1e-6:
                scale = travelled
            elif self.segments:
                scale = self.segments[-1].sim3_world_seg.scale
        return Sim3(scale, T_world_ref[:3, :3], T_world_ref[:3, 3])

    def _resection_pending(self, segment: Segment, pending_frames: list[_Pending]) -> list[_Tracked]:
        """Poses of the frames seen while initialising (other than the two initial keyframes),
        from the new map, attached to the first keyframe; returns those posed, with their
        entries in `segment.frames`."""
        first = segment.keyframes[0]
        posed = []
        for pending in pending_frames:
            T_seg_cam = self._absolute_pose(
                segment, pending.frame_index, pending.ids, pending.bearings, first.T_seg_cam
            )[0]
            if T_seg_cam is not None:
                T_kf_cam = invert_transform(first.T_seg_cam) @ T_seg_cam
                self._attach(segment, pending.frame_index, pending.t, first.kf_id, T_kf_cam)
                posed.append(pending)
        segment.frames.sort(key=lambda item: item[0])
        position_of = {item[0]: position for position, item in enumerate(segment.frames)}
        return [_Tracked(p.frame_index, p.t, p.ids, p.bearings, position_of[p.frame_index]) for p in posed]

    def _adjust_initial_map(self, segment: Segment, resectioned: list[_Tracked]) -> None:
        """Bundle adjustment of the new map over the two initial keyframes and the frames
        `resectioned` while initialising: the first keyframe fixed, the distance to the second
        held by a range factor (the scale), everything else free; the frames keep the poses it
        gives them.

        The two-view map alone holds both keyframes fixed (the gauge) and has only their two
        rays per landmark; the frames between them see the same landmarks from other places.
        Without this, single steps among those frames could decide a run's velocity error
        (a simulated campus run: 0.7 m/s at frame 1, against about 0.02 m/s later).
        """
        first, second = segment.keyframes[0], segment.keyframes[1]
        # The two keyframes' window, with the frames added, and the gauge changed.
        problem = window_problem(segment, self.config.keyframes)[0]
        problem.fixed_keyframes = {first.kf_id}
        problem.scale_pair = (first.kf_id, second.kf_id)
        for item in resectioned:
            pose_id = _INIT_FRAME_POSE_ID + item.frame_index
            problem.poses_T_world_cam[pose_id] = first.T_seg_cam @ segment.frames[item.position][3]
            for track_id, bearing in zip(item.ids.tolist(), item.bearings, strict=True):
                if track_id in segment.points_seg:
                    problem.observations.append((pose_id, track_id, bearing))
                    problem.points_world.setdefault(track_id, segment.points_seg[track_id])
        result = optimize_window(problem, self.config.window)
        if not result.ok:
            return
        second.T_seg_cam = result.poses_T_world_cam[second.kf_id]
        segment.points_seg.update(result.points_world)
        for item in resectioned:
            T_seg_cam = result.poses_T_world_cam[_INIT_FRAME_POSE_ID + item.frame_index]
            segment.frames[item.position] = (
                item.frame_index, item.t, first.kf_id, invert_transform(first.T_seg_cam) @ T_seg_cam
            )
        keyframes = {first.kf_id: first, second.kf_id: second}
        outliers = result.outlier_observations
        for (pose_id, track_id, _), outlier in zip(problem.observations, outliers, strict=True):
            if outlier and pose_id in keyframes:
                keyframes[pose_id].observations.pop(track_id, None)

    def _attach(self, segment: Segment, frame_index: int, t: float, kf_id: int, T_kf_cam: np.ndarray) -> None:
        """Record a tracked frame by its pose relative to keyframe `kf_id`."""
        segment.frames.append((frame_index, t, kf_id, T_kf_cam))
        self._segment_of_posed[frame_index] = segment.index

    # --- tracking -----------------------------------------------------------------------------
    def _absolute_pose(
        self,
        segment: Segment,
        frame_index: int,
        ids: np.ndarray,
        bearings: np.ndarray,
        prior: np.ndarray | None,
    ):
        mapped, points = _mapped_points(segment, ids)
        if mapped.sum() < max(self.config.tracking.min_inliers, 4):
            return None, 0, ids[mapped], np.zeros(int(mapped.sum()), bool)
        rng = np.random.default_rng(self.config.seed + frame_index)
        estimate = estimate_absolute_pose(bearings[mapped], points, self.ransac, rng, prior)
        inliers = int(estimate.inliers.sum())
        if inliers < self.config.tracking.min_inliers:
            return None, inliers, ids[mapped], estimate.inliers
        return estimate.T_world_cam, inliers, ids[mapped], estimate.inliers

    def _track(self, frame: Frame, ids: np.ndarray, bearings: np.ndarray):
        segment = self.segments[-1]
        prior = self._predict_seg(segment)
        T_seg_cam, inliers, mapped_ids, inlier_mask = self._absolute_pose(
            segment, frame.index, ids, bearings, prior
        )
        if T_seg_cam is None:
            self._lost_streak += 1
            if self._lost_streak >= self.config.tracking.max_lost_frames:
                self.state = State.INITIALISING
                self._pending = []
                self._initialise(frame, ids, bearings)
            return None, inliers
        self._lost_streak = 0
        self._inlier_ids, self._outlier_ids = mapped_ids[inlier_mask], mapped_ids[~inlier_mask]
        self._drop_outlier_landmarks(segment, mapped_ids, inlier_mask)
        if len(mapped_ids) < self.config.keyframes.map_every_frame_below:
            self._triangulate_new(segment, ids, bearings, T_seg_cam)
        keyframe = segment.keyframes[-1]
        T_kf_cam = invert_transform(keyframe.T_seg_cam) @ T_seg_cam
        self._attach(segment, frame.index, frame.t, keyframe.kf_id, T_kf_cam)
        self._since_keyframe.append(_Tracked(frame.index, frame.t, ids, bearings, len(segment.frames) - 1))
        self._remember(segment, frame.t, T_seg_cam)
        return T_seg_cam, inliers

    def _drop_outlier_landmarks(
        self, segment: Segment, mapped_ids: np.ndarray, inlier_mask: np.ndarray
    ) -> None:
        limit = self.config.tracking.landmark_max_outlier_frames
        # While a keyframe's adjustment is pending, the map is not refined yet: its new
        # landmarks miss by more than a threshold often enough, and counting that against them
        # drops good ones for good (on the real-texture cylinder, +35% velocity error).
        judged = self._adjustment is None
        for track_id in mapped_ids[~inlier_mask]:
            track_id = int(track_id)
            if self._catch_moving(segment, track_id) or not judged:
                continue
            self._outlier_counts[track_id] = self._outlier_counts.get(track_id, 0) + 1
            if self._outlier_counts[track_id] >= limit:
                segment.points_seg.pop(track_id, None)

    def _predict_seg(self, segment: Segment) -> np.ndarray | None:
        if self._T_world_predicted is None:
            return None
        return segment.sim3_world_seg.inverse().apply_pose(self._T_world_predicted)

    def _remember(self, segment: Segment, t: float, T_seg_cam: np.ndarray) -> None:
        self._last_good.append((t, segment.sim3_world_seg.apply_pose(T_seg_cam)))
        window_start = t - self.config.tracking.reattach_speed_window_s
        while len(self._last_good) > 2 and self._last_good[0][0] < window_start:
            self._last_good.pop(0)

    # --- keyframes ----------------------------------------------------------------------------
    def _maybe_keyframe(self, frame: Frame, ids, bearings, T_seg_cam) -> bool:
        config = self.config.keyframes
        segment = self.segments[-1]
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
        if not (
            parallax >= config.min_parallax_deg
            or len(self._since_keyframe) >= config.max_interval_frames  # this frame included
            or landmarks_now < config.min_landmark_fraction * max(landmarks_last, 1)
        ):
            return False
        if self._adjustment is not None:
            # The window is about to move on: the pending adjustment must have its effect first,
            # and this frame, tracked against the map before it, its pose against the new map
            # (triangulating from the old one against adjusted keyframes would skew landmarks).
            self._apply_pending()  # poses this frame again as well (_repose_since)
            T_seg_cam = _attached_pose(last, segment.frames[-1][3])
        self._triangulate_new(segment, ids, bearings, T_seg_cam)
        keyframe = self._add_keyframe(segment, frame.index, frame.t, T_seg_cam, ids, bearings)
        keyframe.agree_with(last)
        # The frame itself is now the keyframe: re-attach it with an identity offset.
        segment.frames[-1] = (frame.index, frame.t, keyframe.kf_id, np.eye(4))
        self._intervals.append((last, keyframe, self._since_keyframe[:-1]))
        self._intervals = self._intervals[max(0, len(self._intervals) - config.repose_intervals) :]
        self._adjust(segment, list(self._intervals), config.adjust_delay_frames)
        self._since_keyframe = []
        refind = self.config.tracking.refind_lost_landmarks
        if refind:
            self._refind_lost(segment, keyframe.T_seg_cam, frame.semantics, keyframe)
        self._replenish_at(keyframe)
        if refind:
            # Its observations are complete now (replenished and found corners included).
            ids = np.fromiter(keyframe.observations, np.int64, len(keyframe.observations))
            order = np.argsort(ids)
            pixels, _ = self.camera.project(np.array(list(keyframe.observations.values())).reshape(-1, 3))
            self._templates[keyframe.kf_id] = _Template(self.tracker.image, ids[order], pixels[order])
            newest = {kf.kf_id for kf in segment.keyframes[-self.config.tracking.refind_template_keyframes :]}
            self._templates = {k: v for k, v in self._templates.items() if k in newest}
        return True

    def _refind_lost(
        self,
        segment: Segment,
        T_seg_cam: np.ndarray,
        labels: np.ndarray | None,
        keyframe: Keyframe | None = None,
    ) -> None:
        """Track again the landmarks of the newest window keyframes that lost their tracks and
        that this frame (pose `T_seg_cam`; `keyframe` if it just became one) should see: KLT
        from the newest of `refind_template_keyframes` keyframes that observed each one,
        started at its projection (`FeatureTracker.find`). A landmark counts as found within
        `refind_max_error_px` of its projection, back on its own class (`SemanticGate.agrees`,
        labels uint8 [H, W] or None) and not on a pixel that a mapped track holds; a track
        without a landmark on that pixel (a replenishment found the corner again) hands it
        back. Found tracks continue as newborns with their old ids; a keyframe observes them at
        once (`_replenish_at`).

        Why: a person or car passing in front of static structure ends its tracks; without this
        the structure returns under new tracks that need new triangulations, and the map near
        the path thins out (on simulated campus runs, 20.8 tracks died a frame against 11.2 in
        the same world without agents).
        """
        tracks = self.tracker.tracks
        if len(self._refind_after) <= self.tracker.next_id:
            grown = max(2 * len(self._refind_after), self.tracker.next_id + 1)
            self._refind_after = np.pad(self._refind_after, (0, grown - len(self._refind_after)))
            self._refind_misses = np.pad(self._refind_misses, (0, grown - len(self._refind_misses)))
        known = tracks.ref_set != 0
        if known.any():
            self._references.update(
                zip(tracks.ids[known].tolist(), zip(tracks.ref_label[known].tolist(),
                                                    tracks.ref_set[known].tolist(), strict=True), strict=True)
            )
        window = segment.keyframes[-self.config.keyframes.window_size :]
        templates = window[:-1] if keyframe is not None else window
        templates = templates[::-1][: self.config.tracking.refind_template_keyframes]
        # by track id: to be looked for (not alive, not waiting, not taken by a newer template)
        wanted = self._refind_after[: self.tracker.next_id] <= self.frames_processed
        wanted[tracks.ids] = False
        images, template_of, candidate_ids, template_pixels = [], [], [], []
        for template_kf in templates:
            template = self._templates.get(template_kf.kf_id)
            if template is None:
                continue
            ids = np.fromiter(template_kf.observations, np.int64, len(template_kf.observations))
            ids = ids[wanted[ids]]
            ids = ids[np.fromiter((i in segment.points_seg for i in ids.tolist()), bool, len(ids))]
            if len(ids) == 0:
                continue
            wanted[ids] = False
            template_of.append(np.full(len(ids), len(images)))
            images.append(template.image)
            candidate_ids.append(ids)
            template_pixels.append(template.pixels[np.searchsorted(template.ids, ids)])
        if not images:
            return
        ids = np.concatenate(candidate_ids)
        points = np.array([segment.points_seg[int(i)] for i in ids])
        predicted_bearings = transform_points(invert_transform(T_seg_cam), points)
        predicted_bearings /= np.linalg.norm(predicted_bearings, axis=1, keepdims=True)
        predicted, use = self.camera.project(predicted_bearings)
        template_pixels = np.concatenate(template_pixels)
        use &= np.all(np.isfinite(template_pixels), axis=1)
        if not use.any():
            return
        ids, predicted_bearings = ids[use], predicted_bearings[use]
        pixels, found = self.tracker.find(
            images, template_pixels[use], predicted[use], np.concatenate(template_of)[use]
        )
        bearings = self.camera.unproject(pixels.astype(np.float64))
        found &= np.all(np.isfinite(bearings), axis=1)
        max_error_deg = self.config.tracking.refind_max_error_px * self.camera.pixel_angle_deg()
        found[found] &= angle_between_deg(bearings[found], predicted_bearings[found]) < max_error_deg
        # Most landmarks looked for are not visible (gone behind static structure, or changed too
        # much): look again after 1, 2, 4, then every `_REFIND_MAX_WAIT` frames.
        missed = ids[~found]
        self._refind_misses[missed] += 1
        wait = np.minimum(2 ** (self._refind_misses[missed] - 1), _REFIND_MAX_WAIT)
        self._refind_after[missed] = self.frames_processed + wait
        self._refind_misses[ids[found]] = 0
        ids, pixels = ids[found], pixels[found]
        if len(ids) == 0:
            return
        unknown = (UNKNOWN_LABEL, 0)
        references = np.array([self._references.get(int(i), unknown) for i in ids], dtype=np.uint64)
        ref_label, ref_set = references[:, 0].astype(np.uint8), references[:, 1]
        free = self.gate.agrees(ref_set, pixels, labels)
        self._settle_same_pixel(segment, pixels, free)
        self.tracker.revive(ids[free], pixels[free], ref_label[free], ref_set[free])
        if keyframe is not None:
            self._references = {i: r for i, r in self._references.items() if i in segment.points_seg}

    def _settle_same_pixel(self, segment: Segment, pixels: np.ndarray, free: np.ndarray) -> None:
        """Landmarks found again at `pixels` [N, 2] (those where `free` bool [N] holds) that a
        live track already sits on (within `_REFIND_MIN_SEPARATION_PX`) are the same corner: a
        mapped track keeps it (`free` cleared); an unmapped one, born there since (a
        replenishment found the corner again), hands it to the first landmark found on it and
        is removed."""
        tracks = self.tracker.tracks
        if len(tracks) == 0 or not free.any():
            return
        rows = np.flatnonzero(free)
        squared = np.sum((pixels[rows, None, :] - tracks.pixels[None, :, :]) ** 2, axis=2)
        nearest = np.argmin(squared, axis=1)
        close = np.sqrt(squared[np.arange(len(rows)), nearest]) <= _REFIND_MIN_SEPARATION_PX
        mapped = np.array([int(i) in segment.points_seg for i in tracks.ids[nearest]], dtype=bool)
        handing = np.flatnonzero(close & ~mapped)
        _, first = np.unique(nearest[handing], return_index=True)
        refused = close.copy()
        refused[handing[first]] = False
        free[rows[refused]] = False
        if len(handing):
            self.tracker.remove(np.isin(np.arange(len(tracks)), nearest[handing]))

    def _repose_between(
        self,
        segment: Segment,
        intervals: list[tuple[Keyframe, Keyframe, list[_Tracked]]],
        refined: np.ndarray,
        reposing: _Reposing,
    ) -> None:
        """Pose the frames tracked between the keyframes `previous` and `keyframe` of each
        interval again, against the landmarks just optimised that two window keyframes see
        (`refined`, ids), starting from their current poses: added to `reposing`, for the
        solver (in its worker beside tracking, with `ProcessSolver`).

        They were posed against the map before this bundle adjustment, which moved both
        keyframes and the landmarks; on simulated runs the velocity error grew with the distance
        from the previous keyframe and peaked at the step into the next one. Landmarks that one
        keyframe sees (mapped against a later frame) are left out: the adjustment hardly
        constrains their depth, and with them the in-between frames of the real KITTI excerpt came out
        rougher than before re-posing. The frames stay attached to `previous`; `keyframe`'s
        relative pose is reset to the optimised one, so the blending of `frame_poses` starts
        from agreement and spreads only later corrections.
        """
        for previous, keyframe, tracked in intervals:
            for item in tracked:
                # Entries of segment.frames are only appended once tracking runs: `position` holds.
                use = np.isin(item.ids, refined)
                mapped, points = _mapped_points(segment, item.ids[use])
                T_seg_cam = previous.T_seg_cam @ segment.frames[item.position][3]
                reposing.add(item.position, item.bearings[use][mapped], points, T_seg_cam,
                             previous.T_seg_cam, since=False)
            keyframe.agree_with(previous)

    def _repose_min_inliers(self) -> int:
        return max(self.config.tracking.min_inliers, 4)

    def _refine_on_map(
        self, segment: Segment, ids: np.ndarray, bearings: np.ndarray, T_seg_cam: np.ndarray
    ) -> np.ndarray | None:
        """`repose` of T_seg_cam on the mapped tracks among `ids` [N] (bearings [N, 3])."""
        mapped, points = _mapped_points(segment, ids)
        threshold_deg, min_inliers = self.ransac.threshold_deg, self._repose_min_inliers()
        return repose(bearings[mapped], points, T_seg_cam, threshold_deg, min_inliers)

    def _replenish_at(self, keyframe: Keyframe) -> None:
        """New corners at a keyframe, observed by it at once so they can be mapped at the next frames."""
        tracks = self.tracker.replenish(avoid=self._avoid)  # the keyframe's image, as tracked
        newborn = tracks.age == 0
        if newborn.any():
            bearings = self.camera.unproject(tracks.pixels[newborn].astype(np.float64))
            for track_id, bearing in zip(tracks.ids[newborn], bearings, strict=True):
                if np.all(np.isfinite(bearing)):
                    keyframe.observations[int(track_id)] = bearing

    def _add_keyframe(
        self,
        segment: Segment,
        frame_index: int,
        t: float,
        T_seg_cam: np.ndarray,
        ids: np.ndarray,
        bearings: np.ndarray,
    ) -> Keyframe:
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

    def _triangulate_new(self, segment: Segment, ids, bearings, T_seg_cam) -> None:
        """New landmarks for tracks seen in an older window keyframe and now, with enough angle."""
        window = segment.keyframes[-self.config.keyframes.window_size :]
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
                self.config.keyframes.min_triangulation_angle_deg,
            )
            for i, valid, point in zip(indices, triangulated.valid, triangulated.points_world, strict=True):
                if valid:
                    segment.points_seg[int(ids[i])] = point

    def _adjust(
        self,
        segment: Segment,
        intervals: list[tuple[Keyframe, Keyframe, list[_Tracked]]],
        delay_frames: int,
    ) -> None:
        """Hand the bundle adjustment of the segment's newest window to the solver, to take
        effect `delay_frames` frames from now (0: at once); the frames of `intervals` are posed
        again then. A pending adjustment (of this or an earlier segment) is applied first."""
        self._apply_pending()
        problem, anchors, window = window_problem(segment, self.config.keyframes)
        ticket = self.solver.submit(problem, self.config.window)
        due = self.frames_processed + delay_frames
        self._adjustment = _Adjustment(
            segment, problem, anchors, window, intervals, ticket, due, delayed=delay_frames > 0
        )
        if delay_frames == 0:
            self._apply_pending()

    def _apply_adjustment(self, adjustment: _Adjustment) -> None:
        """Take the adjustment's result into the map, finalise the keyframes that left the
        window, and pose the frames of its intervals again.

        Landmarks dropped or triangulated anew since the submission keep their current state:
        only a point still the very array submitted takes its optimised value."""
        segment, problem, window = adjustment.segment, adjustment.problem, adjustment.window
        self._take_reposes()  # submitted before this adjustment: the solver's order
        result = self.solver.collect(adjustment.ticket)
        if result.ok:
            for kf in window:
                kf.T_seg_cam = result.poses_T_world_cam[kf.kf_id]
            points_seg, submitted = segment.points_seg, problem.points_world
            for track_id, point in result.points_world.items():
                if points_seg.get(track_id) is submitted[track_id]:
                    points_seg[track_id] = point
            by_id = {kf.kf_id: kf for kf in (*adjustment.anchors, *window)}
            outliers = result.outlier_observations
            for (kf_id, track_id, _), outlier in zip(problem.observations, outliers, strict=True):
                if outlier and not self._catch_moving(segment, track_id):
                    by_id[kf_id].observations.pop(track_id, None)
        # Keyframes leaving the window are final: they and their relative pose enter the pose graph.
        while segment.final_keyframes < len(segment.keyframes) - len(window):
            keyframe = segment.keyframes[segment.final_keyframes]
            segment.pose_graph.add_keyframe(keyframe.kf_id, keyframe.T_seg_cam)
            if segment.final_keyframes > 0:
                previous = segment.keyframes[segment.final_keyframes - 1]
                segment.pose_graph.add_relative(
                    previous.kf_id,
                    keyframe.kf_id,
                    invert_transform(previous.T_seg_cam) @ keyframe.T_seg_cam,
                    np.radians(self.config.keyframes.pose_graph_sigma_rot_deg),
                    self.config.keyframes.pose_graph_sigma_trans,
                )
            segment.final_keyframes += 1
        reposing = _Reposing(segment, ReposeJob(threshold_deg=self.ransac.threshold_deg,
                                                min_inliers=self._repose_min_inliers()))
        if adjustment.intervals:
            self._repose_between(segment, adjustment.intervals, _seen_twice(window), reposing)
        if adjustment.delayed and segment.keyframes[-1] is window[-1]:
            self._repose_since(segment, window[-1], reposing)
        if reposing.positions:
            reposing.ticket = self.solver.submit(reposing.job)
            self._reposing = reposing

    def _repose_since(self, segment: Segment, keyframe: Keyframe, reposing: _Reposing) -> None:
        """Pose the frames tracked since `keyframe` (the segment's newest) again, against the
        map its delayed adjustment just changed, as if they had been tracked against it: from
        their poses moved along with `keyframe`, on every mapped track. The pose history of the
        motion prior takes the new poses. The newest `_PRIOR_FRAMES`, which the next frame's
        prediction reads, are posed here; the others are added to `reposing`, for the solver."""
        history = self._history_index()
        items = [item for item in self._since_keyframe if segment.frames[item.position][2] == keyframe.kf_id]
        for rank, item in enumerate(items):
            T_seg_cam = _attached_pose(keyframe, segment.frames[item.position][3])
            if rank < len(items) - _PRIOR_FRAMES:
                mapped, points = _mapped_points(segment, item.ids)
                reposing.add(item.position, item.bearings[mapped], points, T_seg_cam, keyframe.T_seg_cam,
                             since=True)
                continue
            refined = self._refine_on_map(segment, item.ids, item.bearings, T_seg_cam)
            self._set_reposed(segment, item.position, keyframe.T_seg_cam,
                              T_seg_cam if refined is None else refined, history)

    # --- results ------------------------------------------------------------------------------
    def result(self) -> OdometryResult:
        """All poses estimated so far (valid at any moment, also after a failure); applies the
        pending bundle adjustment first (`finish`)."""
        self.finish()
        frames, keyframes = [], []
        for segment in self.segments:
            optimised = keyframe_poses(segment)
            sim3 = segment.sim3_world_seg
            for kf in segment.keyframes:
                keyframes.append((kf.frame_index, kf.t, sim3.apply_pose(optimised[kf.kf_id])))
            for frame_index, t, T_seg_cam in frame_poses(segment, optimised):
                frames.append((frame_index, t, sim3.apply_pose(T_seg_cam)))
        return as_result(frames, keyframes)


def _mapped_points(segment: Segment, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """bool [N], which of the track `ids` [N] have a landmark, and those landmarks [M, 3] (seg)."""
    # plain ints: iterating a numpy array of ids costs a scalar object per element
    points_seg, id_list = segment.points_seg, ids.tolist()
    mapped = np.fromiter((i in points_seg for i in id_list), bool, len(id_list))
    points = np.array([points_seg[i] for i in id_list if i in points_seg]).reshape(-1, 3)
    return mapped, points


def _attached_pose(keyframe: Keyframe, T_kf_cam: np.ndarray) -> np.ndarray:
    """T_seg_cam [4, 4] of a frame attached to `keyframe` by `T_kf_cam`, its rotation made
    orthonormal again: such a pose may become a keyframe's, and rounding errors must not grow
    along chains of keyframes composed from one another."""
    T_seg_cam = keyframe.T_seg_cam @ T_kf_cam
    T_seg_cam[:3, :3] = nearest_rotation(T_seg_cam[:3, :3])
    return T_seg_cam


def _seen_twice(keyframes: list[Keyframe]) -> np.ndarray:
    """Ids [M] of the tracks that at least two of `keyframes` observe."""
    if not keyframes:
        return np.zeros(0, np.int64)
    ids, counts = np.unique(
        np.concatenate([np.fromiter(kf.observations, np.int64, len(kf.observations)) for kf in keyframes]),
        return_counts=True,
    )
    return ids[counts >= 2]


def window_problem(
    segment: Segment, config: KeyframeConfig
) -> tuple[WindowProblem, list[Keyframe], list[Keyframe]]:
    """The bundle adjustment of the segment's newest `window_size` keyframes.

    Its observations: the window keyframes' bearings of mapped landmarks, and the bearings of
    the same landmarks from the `anchor_keyframes` keyframes just before the window. Anchors
    are final (already in the pose graph) and held fixed, with the window's oldest
    `fixed_window_keyframes`; at least two keyframes are always fixed (the gauge). Anchors tie
    the window's scale to the map's longer history through the landmarks they share, instead
    of the one baseline between two fixed window keyframes. With `refine_first_baseline`, a
    segment's first windows hold only its first keyframe and the first baseline's length
    (`scale_pair`) instead.

    Returns (problem, anchors, window), poses in the segment frame.
    """
    window = segment.keyframes[-config.window_size :]
    start = len(segment.keyframes) - len(window)
    anchors = segment.keyframes[max(0, start - config.anchor_keyframes) : start]
    held_in_window = max(config.fixed_window_keyframes, 2 - len(anchors))
    observations = [
        (kf.kf_id, track_id, bearing)
        for kf in window
        for track_id, bearing in kf.observations.items()
        if track_id in segment.points_seg
    ]
    landmark_ids = {track_id for _, track_id, _ in observations}
    observations += [
        (kf.kf_id, track_id, bearing)
        for kf in anchors
        for track_id, bearing in kf.observations.items()
        if track_id in landmark_ids
    ]
    scale_pair = None
    if config.refine_first_baseline and config.fixed_window_keyframes < 2 and start == 0 and len(window) >= 2:
        held_in_window, scale_pair = 1, (window[0].kf_id, window[1].kf_id)
    problem = WindowProblem(
        poses_T_world_cam={kf.kf_id: kf.T_seg_cam for kf in (*anchors, *window)},
        fixed_keyframes={kf.kf_id for kf in (*anchors, *window[:held_in_window])},
        points_world={i: segment.points_seg[i] for i in landmark_ids},
        observations=observations,
        scale_pair=scale_pair,
        linearized_keyframes={kf.kf_id for kf in anchors} if config.linearize_anchors else set(),
    )
    return problem, anchors, window


REFERENCE_PIXELS = 1280 * 960


def scaled_detector(config: OdometryConfig, camera: Camera) -> DetectorConfig:
    """The detector settings for this camera: `min_distance_px` is given for a 1280x960 image
    and scales with the image diagonal when `config.scale_detector_to_image` (so 300 corners
    still fit into a 640x480 annulus)."""
    if not config.scale_detector_to_image:
        return config.detector
    scale = np.sqrt(camera.width * camera.height / REFERENCE_PIXELS)
    return dataclasses.replace(
        config.detector, min_distance_px=max(5.0, config.detector.min_distance_px * scale)
    )


__all__ = [
    "FrameInfo",
    "FrameStats",
    "Odometry",
    "OdometryResult",
    "TrackState",
    "scaled_detector",
    "window_problem",
]
