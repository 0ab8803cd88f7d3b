"""The streaming odometry: `vo = Odometry(config, camera); for f in frames: vo.step(f); vo.result()`.

PALVO-style: KLT tracks on the raw image -> bearings -> semantic gate -> two-view initialisation
(essential matrix on the sphere; the new map is bundle-adjusted with the frames seen while
waiting for it; `initializer`) -> frame-to-map absolute pose (P3P RANSAC with a motion prior,
then refinement; `tracking`, `motion`) -> keyframes with triangulated landmarks (`keyframes`,
`map`) -> gtsam sliding-window bundle adjustment on bearings, anchored by fixed older keyframes
that see the window's landmarks -> a pose graph over all keyframes; frames between two keyframes
are posed again against the map of the later keyframe's bundle adjustment, then take both
keyframes' later corrections, blended by time (`adjuster`, `state.frame_poses`). Landmarks whose
tracks were lost are looked for again (`refind`). A tracking failure starts a new segment,
attached to the last good pose with its scale matched to the speed of the last second before the
loss (a constant-acceleration fit).

`Odometry.step` is the per-frame script; each unit it calls owns its state.

Frames: each segment has its own frame `seg` (its first keyframe at the origin, first baseline
of length 1); `Segment.sim3_world_seg` maps it into the run's world frame.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from semvo.backend.solver import InlineSolver
from semvo.camera import Camera
from semvo.classes import ClassTable
from semvo.config import OdometryConfig
from semvo.config_io import ConfigError
from semvo.frontend import (
    DetectorConfig,
    FeatureTracker,
    MotionProbation,
    PreparedImage,
    SemanticGate,
    Tracks,
)
from semvo.geometry import RansacOptions, relative_transform
from semvo.io import Frame
from semvo.odometry.adjuster import Adjuster
from semvo.odometry.initializer import Initializer
from semvo.odometry.keyframes import KeyframeSchedule
from semvo.odometry.map import OdometryMap, attached_pose
from semvo.odometry.motion import MotionPrior
from semvo.odometry.refind import LandmarkRefinder
from semvo.odometry.state import (
    AttachedFrame,
    FrameInfo,
    FrameStats,
    Keyframe,
    OdometryResult,
    Segment,
    State,
    TrackedFrame,
    TrackState,
    world_trajectory,
)
from semvo.odometry.tracking import PoseTracker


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
            raise ConfigError(
                f"tracking.ransac_threshold_px: {config.tracking.ransac_threshold_px} px is "
                f"{threshold_deg:.0f} deg on this camera; it must stay below 90 deg"
            )
        self.ransac = RansacOptions(
            threshold_deg=threshold_deg, max_iterations=config.tracking.ransac_max_iterations
        )
        self.solver = solver if solver is not None else InlineSolver()
        self.state = State.INITIALISING
        self.frames_processed = 0
        self.last_info: FrameInfo | None = None
        """What the last frame looked like to the odometry (for viewers)."""
        self.map = OdometryMap(config.keyframes)
        self.motion = MotionPrior(config.tracking.reattach_speed_window_s)
        gate_config = config.semantics.gate
        self.probation = MotionProbation(
            gate_config.object_caught_tracks if gate_config.probation_by_object else None
        )
        self.initializer = Initializer(config, self.ransac)
        self.pose_tracker = PoseTracker(config.tracking, self.ransac, config.seed)
        self.keyframes = KeyframeSchedule(config.keyframes)
        self.adjuster = Adjuster(
            config,
            self.solver,
            threshold_deg,
            self.pose_tracker.min_inliers,
            self.motion,
            self.probation,
            since_keyframe=lambda: self.keyframes.since_keyframe,
        )
        self.refinder = LandmarkRefinder(config, camera, self.tracker, self.gate)
        self._unsettled: list[FrameStats] = []
        self._previous_t: float | None = None
        self._previous_index: int | None = None
        self._avoid: np.ndarray | None = None  # this frame's detection mask from the class policy

    @property
    def segments(self) -> list[Segment]:
        """The run's segments, oldest first."""
        return self.map.segments

    def landmarks_world(self) -> tuple[np.ndarray, np.ndarray]:
        """Current segment's landmarks in the world frame: ids [M] and points [M, 3]."""
        return self.map.landmarks_world()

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
            first_pending = self.initializer.first_pending_index(default=frame.index + 1)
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
            raise ValueError(
                f"frame {frame.index}: time {frame.t} s after {self._previous_t} s: times "
                "must be finite and increase"
            )
        size = (self.camera.height, self.camera.width)
        if frame.semantics is not None and np.shape(frame.semantics)[:2] != size:
            raise ValueError(
                f"frame {frame.index}: labels are {np.shape(frame.semantics)}, the camera is "
                f"{size[1]}x{size[0]}"
            )

    def flush(self) -> list[FrameStats]:
        """Settle every held row: a frame has a pose exactly when it is in the trajectory, and a
        frame posed once a new segment initialised is counted in that segment."""
        segment_of_posed = self.map.segment_of_posed
        for row in self._unsettled:
            row.lost = int(row.frame not in segment_of_posed)
            row.segment = segment_of_posed.get(row.frame, row.segment)
        settled, self._unsettled = self._unsettled, []
        return settled

    def finish(self) -> None:
        """Apply the bundle adjustment still pending (`keyframes.adjust_delay_frames`) and take
        the frames posed again after it; `result` does it as well. Call it after the last frame,
        not in between: applying an adjustment early changes the estimates of the frames that
        follow."""
        self.adjuster.apply_pending()
        self.adjuster.take_reposes()

    # --- one frame ----------------------------------------------------------------------------
    def _process(self, frame: Frame) -> FrameStats:
        """The per-frame script: due adjustment, prediction, KLT, gate, then initialise or track."""
        started = time.perf_counter()
        self.adjuster.apply_due(self.frames_processed)
        self.motion.predict(frame.t)
        prepared = frame.prepared if isinstance(frame.prepared, PreparedImage) else self.prepare(frame)
        self._avoid = self.gate.detection_mask(frame.semantics)  # where new corners would be dropped
        tracks = self.tracker.track(prepared, self._predict_pixels(), avoid=self._avoid)
        ids = tracks.ids
        bearings = self.camera.unproject(tracks.pixels.astype(np.float64))
        gate = self.gate.update(tracks, frame.semantics)
        caught = self.probation.note(ids, gate)
        if caught.any() and self.map.segments:
            # Caught with their object: their landmarks leave the map as a caught track's do.
            for track_id in ids[caught].tolist():
                self.map.current.points_seg.pop(track_id, None)
        if self.config.semantics.release_rejected_tracks:
            # Rejected for good: give their share of the feature budget to usable corners.
            self.tracker.remove(gate.inconsistent | gate.dropped_by_policy | caught)
            self.probation.forget(ids[caught].tolist())
        usable_by_semantics = gate.usable & ~caught
        usable = usable_by_semantics & np.all(np.isfinite(bearings), axis=1)
        ids, bearings = ids[usable], bearings[usable]
        keyframe, pose = False, None
        self.pose_tracker.new_frame()
        if self.state is State.INITIALISING:
            inliers = self.initialise(frame, ids, bearings)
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
                    self.refinder.refind(self.map.current, pose, frame.semantics, self.frames_processed)
        self.last_info = self._frame_info(frame, tracks, usable_by_semantics, pose, keyframe)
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

    def _predict_pixels(self) -> np.ndarray | None:
        """KLT's initial guess for the current tracks (`MotionPrior.predict_pixels`), while tracking."""
        if self.state is not State.TRACKING:
            return None
        return self.motion.predict_pixels(
            self.camera, self.tracker.tracks.pixels.astype(np.float64), self._previous_t
        )

    def _frame_info(
        self, frame: Frame, tracks: Tracks, gate_usable: np.ndarray, T_seg_cam, keyframe: bool
    ) -> FrameInfo:
        states = np.full(len(tracks.ids), TrackState.TRACKED, dtype=np.int8)
        states[~gate_usable] = TrackState.REJECTED_BY_SEMANTICS
        states[np.isin(tracks.ids, self.pose_tracker.inlier_ids)] = TrackState.INLIER
        states[np.isin(tracks.ids, self.pose_tracker.outlier_ids)] = TrackState.OUTLIER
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

    # --- initialisation -----------------------------------------------------------------------
    def initialise(self, frame: Frame, ids: np.ndarray, bearings: np.ndarray) -> int:
        """Try to start a segment at this frame, from its usable tracks `ids` [N] and their
        bearings [N, 3] (`Initializer.try_two_view`); returns the essential-matrix inlier count
        on success, else 0. On success the waiting frames are resectioned on the new map (and
        adjusted with it) and tracking starts. `step` calls it while initialising."""
        two_view = self.initializer.try_two_view(frame, ids, bearings)
        if two_view is None:
            return 0
        reference = two_view.reference
        self.adjuster.take_reposes()  # the motion history complete
        previous = self.segments[-1] if self.segments else None
        segment = self.map.new_segment(self.motion.attach_segment(reference.t, frame.t, previous))
        triangulated = two_view.triangulated
        for track_id, point in zip(
            two_view.inlier_ids[triangulated.valid],
            triangulated.points_world[triangulated.valid],
            strict=True,
        ):
            segment.points_seg[int(track_id)] = point
        newest = self.initializer.pending[-1]
        for pending, T_seg_cam in (
            (reference, two_view.poses_T_seg_cam[0]),
            (newest, two_view.poses_T_seg_cam[1]),
        ):
            keyframe = self.map.add_keyframe(
                segment, pending.frame_index, pending.t, T_seg_cam, pending.ids, pending.bearings
            )
            self.map.attach(segment, pending.frame_index, pending.t, keyframe.kf_id, np.eye(4))
        self.adjuster.submit(segment, [], 0, self.frames_processed)
        resectioned = self.initializer.resection(segment, reference, self.pose_tracker, self.map)
        if self.config.init.adjust_with_waiting_frames and resectioned:
            self.initializer.adjust_initial_map(segment, resectioned)
        if self.config.keyframes.refine_first_baseline:
            # The waiting frames agree with both initial keyframes now: later moves of the
            # second one are spread over them (frame_poses) instead of a step into it.
            segment.keyframes[1].agree_with(segment.keyframes[0])
        self.motion.remember(segment, segment.keyframes[1].t, segment.keyframes[1].T_seg_cam)
        self.initializer.clear()
        self.keyframes.reset()
        self.state = State.TRACKING
        self.pose_tracker.reset()
        return int(two_view.relative.inliers.sum())

    # --- tracking -----------------------------------------------------------------------------
    def _track(self, frame: Frame, ids: np.ndarray, bearings: np.ndarray) -> tuple[np.ndarray | None, int]:
        """Pose the frame on the map (T_seg_cam or None, inlier count); a long enough streak of
        lost frames gives the segment up and initialises again from this frame."""
        segment = self.map.current
        T_seg_cam, inliers, mapped_ids, inlier_mask = self.pose_tracker.absolute_pose(
            segment, frame.index, ids, bearings, self.motion.predicted_in(segment)
        )
        if T_seg_cam is None:
            if self.pose_tracker.lost():
                self.state = State.INITIALISING
                self.initializer.clear()
                self.initialise(frame, ids, bearings)
            return None, inliers
        self.pose_tracker.tracked(mapped_ids, inlier_mask)
        self.pose_tracker.drop_outlier_landmarks(
            segment,
            mapped_ids,
            inlier_mask,
            map_refined=self.adjuster.pending is None,
            probation=self.probation,
        )
        if len(mapped_ids) < self.config.keyframes.map_every_frame_below:
            self.map.triangulate_new(segment, ids, bearings, T_seg_cam)
        keyframe = segment.keyframes[-1]
        T_kf_cam = relative_transform(keyframe.T_seg_cam, T_seg_cam)
        self.map.attach(segment, frame.index, frame.t, keyframe.kf_id, T_kf_cam)
        self.keyframes.tracked(TrackedFrame(frame.index, frame.t, ids, bearings, len(segment.frames) - 1))
        self.motion.remember(segment, frame.t, T_seg_cam)
        return T_seg_cam, inliers

    # --- keyframes ----------------------------------------------------------------------------
    def _maybe_keyframe(
        self, frame: Frame, ids: np.ndarray, bearings: np.ndarray, T_seg_cam: np.ndarray
    ) -> bool:
        """Make the frame just tracked a keyframe when it is due (`KeyframeSchedule.is_due`): new
        landmarks, its window's bundle adjustment handed to the solver, lost landmarks looked
        for, new corners; returns whether it became one."""
        segment = self.map.current
        last = segment.keyframes[-1]
        if not self.keyframes.is_due(segment, ids, bearings, T_seg_cam):
            return False
        if self.adjuster.pending is not None:
            # The window is about to move on: the pending adjustment must have its effect first,
            # and this frame, tracked against the map before it, its pose against the new map
            # (triangulating from the old one against adjusted keyframes would skew landmarks).
            self.adjuster.apply_pending()  # poses this frame again as well (re-posing since)
            T_seg_cam = attached_pose(last, segment.frames[-1].T_kf_cam)
        self.map.triangulate_new(segment, ids, bearings, T_seg_cam)
        keyframe = self.map.add_keyframe(segment, frame.index, frame.t, T_seg_cam, ids, bearings)
        keyframe.agree_with(last)
        # The frame itself is now the keyframe: re-attach it with an identity offset.
        segment.frames[-1] = AttachedFrame(frame.index, frame.t, keyframe.kf_id, np.eye(4))
        intervals = self.keyframes.close_interval(last, keyframe)
        self.adjuster.submit(
            segment, intervals, self.config.keyframes.adjust_delay_frames, self.frames_processed
        )
        refind = self.config.tracking.refind_lost_landmarks
        if refind:
            self.refinder.refind(
                segment, keyframe.T_seg_cam, frame.semantics, self.frames_processed, keyframe
            )
        self._replenish_at(keyframe)
        if refind:
            # Its observations are complete now (replenished and found corners included).
            self.refinder.remember_template(segment, keyframe)
        return True

    def _replenish_at(self, keyframe: Keyframe) -> None:
        """New corners at a keyframe, observed by it at once so they can be mapped at the next frames."""
        tracks = self.tracker.replenish(avoid=self._avoid)  # the keyframe's image, as tracked
        newborn = tracks.age == 0
        if newborn.any():
            bearings = self.camera.unproject(tracks.pixels[newborn].astype(np.float64))
            for track_id, bearing in zip(tracks.ids[newborn], bearings, strict=True):
                if np.all(np.isfinite(bearing)):
                    keyframe.observations[int(track_id)] = bearing

    # --- results ------------------------------------------------------------------------------
    def result(self) -> OdometryResult:
        """All poses estimated so far (valid at any moment, also after a failure); applies the
        pending bundle adjustment first (`finish`)."""
        self.finish()
        return world_trajectory(self.segments, refined=True)

    def poses_so_far(self) -> OdometryResult:
        """The poses estimated so far as they stand: every keyframe at its window estimate, the
        frames attached to them, without the pose graph's refinement and without applying the
        bundle adjustment still pending. Taking them changes nothing that the odometry computes
        afterwards, so a run may checkpoint them at any moment; `result` gives the refined ones."""
        return world_trajectory(self.segments, refined=False)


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
