"""The back-end's schedule: a keyframe's window bundle adjustment handed to the solver, applied a
fixed number of frames later, the keyframes leaving the window moved into the pose graph, and
the frames tracked against the old map posed again against the refined one.

A keyframe's bundle adjustment takes effect `keyframes.adjust_delay_frames` frames later (or
before the next keyframe, if that comes first), so that it can run in a worker process while the
next frames are tracked (`semvo.backend.solver`), and so does the re-posing of the frames between
keyframes after it; the schedule is fixed by frame counts, never by the worker's timing.

Poses are T_seg_cam [4, 4] in the adjusted segment's frame.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from semvo.backend import WindowProblem
from semvo.backend.repose import ReposeJob, repose
from semvo.backend.solver import InlineSolver, Job, JobResult, Ticket
from semvo.backend.window import WindowConfig, WindowResult
from semvo.config import KeyframeConfig, OdometryConfig
from semvo.frontend import MotionProbation
from semvo.geometry import relative_transform
from semvo.odometry.map import attached_pose, mapped_points, seen_twice
from semvo.odometry.motion import MotionPrior
from semvo.odometry.state import AttachedFrame, Interval, Keyframe, Segment, TrackedFrame

PRIOR_FRAMES = 2
"""The newest frames whose poses the constant-velocity prediction reads (`extrapolate_pose`):
after a delayed adjustment they are posed again at once, the older ones in the solver."""


class SolverQueue:
    """The solver's jobs in the order submitted, each with the function that takes its result
    into the odometry. A job's result is taken only after those of every job submitted before
    it: the order in which `ProcessSolver` must be collected, and the order in which the jobs'
    effects must reach the map (a re-posing writes frames that the next adjustment's re-posing
    starts from)."""

    def __init__(self, solver: InlineSolver):
        self.solver = solver
        self._jobs: deque[tuple[Ticket, Callable[[JobResult], None]]] = deque()

    def submit(
        self, job: Job, take_result: Callable[[JobResult], None], config: WindowConfig | None = None
    ) -> Ticket:
        ticket = self.solver.submit(job, config)
        self._jobs.append((ticket, take_result))
        return ticket

    def take_through(self, ticket: Ticket) -> None:
        """Take the results of the jobs up to `ticket`, oldest first (none if it was taken)."""
        if not any(queued is ticket for queued, _ in self._jobs):
            return
        while True:
            queued, take_result = self._jobs.popleft()
            take_result(self.solver.collect(queued))
            if queued is ticket:
                return


@dataclass
class PendingAdjustment:
    """A keyframe's window bundle adjustment, submitted to the solver and applied (with the
    re-posing of `intervals`) once `frames_processed` reaches `due`."""

    segment: Segment
    problem: WindowProblem
    anchors: list[Keyframe]
    window: list[Keyframe]
    intervals: list[Interval]
    ticket: Ticket
    due: int
    delayed: bool
    """Frames are tracked before it is applied (they are posed again then)."""


@dataclass
class Reposing:
    """Frames of `segment` to pose again in the solver (`job`, one entry per frame), attached
    again to the keyframe pose `T_seg_kf` of the time once posed. A frame tracked while the
    adjustment was pending (`since`) takes its starting pose where the refinement fails, and its
    motion-prior history entry takes the new pose; a frame between keyframes keeps its entry
    where the refinement fails."""

    segment: Segment
    job: ReposeJob
    positions: list[int] = field(default_factory=list)
    T_seg_kf: list[np.ndarray] = field(default_factory=list)
    since: list[bool] = field(default_factory=list)

    def add(
        self,
        position: int,
        bearings_cam: np.ndarray,
        points_seg: np.ndarray,
        T_seg_cam: np.ndarray,
        T_seg_kf: np.ndarray,
        since: bool,
    ) -> None:
        """A frame: its `Segment.frames` position, usable bearings [N, 3] and their landmarks
        [N, 3], the starting pose T_seg_cam [4, 4]."""
        self.job.bearings_cam.append(bearings_cam)
        self.job.points_seg.append(points_seg)
        self.job.T_seg_cam.append(T_seg_cam)
        self.positions.append(position)
        self.T_seg_kf.append(T_seg_kf)
        self.since.append(since)


class Adjuster:
    """Schedules the window bundle adjustments and the re-posing after them.

    It reads the frames tracked since the newest keyframe (`since_keyframe`, owned by the
    keyframe schedule), writes poses into the segments' frames and the motion prior's history,
    and reports landmarks of tracks on probation that the adjustment finds to be outliers.
    """

    def __init__(
        self,
        config: OdometryConfig,
        solver: InlineSolver,
        threshold_deg: float,
        min_inliers: int,
        motion: MotionPrior,
        probation: MotionProbation,
        since_keyframe: Callable[[], list[TrackedFrame]],
    ):
        self.config = config
        self.queue = SolverQueue(solver)
        self.threshold_deg = threshold_deg
        """The RANSAC inlier angle of tracking, which the re-posing uses too."""
        self.min_inliers = min_inliers
        self._motion = motion
        self._probation = probation
        self._since_keyframe = since_keyframe
        self.pending: PendingAdjustment | None = None
        """Submitted, not applied yet."""
        self._reposing: Ticket | None = None  # the newest re-posing submitted

    def submit(
        self, segment: Segment, intervals: list[Interval], delay_frames: int, frames_processed: int
    ) -> None:
        """Hand the bundle adjustment of the segment's newest window to the solver, to take
        effect `delay_frames` frames from now (0: at once); the frames of `intervals` are posed
        again then. A pending adjustment (of this or an earlier segment) is applied first."""
        self.apply_pending()
        problem, anchors, window = window_problem(segment, self.config.keyframes)
        adjustment: PendingAdjustment | None = None

        def take_result(result: JobResult) -> None:
            self._apply(adjustment, result)

        ticket = self.queue.submit(problem, take_result, self.config.window)
        due = frames_processed + delay_frames
        adjustment = PendingAdjustment(
            segment, problem, anchors, window, intervals, ticket, due, delayed=delay_frames > 0
        )
        self.pending = adjustment
        if delay_frames == 0:
            self.apply_pending()

    def apply_due(self, frames_processed: int) -> None:
        """Apply the pending adjustment if it is due at this frame."""
        if self.pending is not None and frames_processed >= self.pending.due:
            self.apply_pending()

    def apply_pending(self) -> None:
        """Apply the pending adjustment now, if there is one (after the re-posing before it)."""
        if self.pending is not None:
            adjustment, self.pending = self.pending, None
            self.queue.take_through(adjustment.ticket)

    def take_reposes(self) -> None:
        """Write the poses of the frames posed again in the solver after the last adjustment.
        Until then only the trajectory, and a re-attachment after a loss, would read them."""
        if self._reposing is not None:
            ticket, self._reposing = self._reposing, None
            self.queue.take_through(ticket)

    def _apply(self, adjustment: PendingAdjustment, result: WindowResult) -> None:
        """Take the adjustment's result into the map, finalise the keyframes that left the
        window, and pose the frames of its intervals again.

        Landmarks dropped or triangulated anew since the submission keep their current state:
        only a point still the very array submitted takes its optimised value."""
        segment, problem, window = adjustment.segment, adjustment.problem, adjustment.window
        if result.ok:
            for kf in window:
                kf.T_seg_cam = result.poses_T_seg_cam[kf.kf_id]
            points_seg, submitted = segment.points_seg, problem.points_seg
            for track_id, point in result.points_seg.items():
                if points_seg.get(track_id) is submitted[track_id]:
                    points_seg[track_id] = point
            by_id = {kf.kf_id: kf for kf in (*adjustment.anchors, *window)}
            outliers = result.outlier_observations
            for (kf_id, track_id, _), outlier in zip(problem.observations, outliers, strict=True):
                if not outlier:
                    continue
                if self._probation.catch(track_id):
                    segment.points_seg.pop(track_id, None)
                else:
                    by_id[kf_id].observations.pop(track_id, None)
        self._finalise_keyframes(segment, window)
        reposing = Reposing(
            segment, ReposeJob(threshold_deg=self.threshold_deg, min_inliers=self.min_inliers)
        )
        if adjustment.intervals:
            self.repose_between(segment, adjustment.intervals, seen_twice(window), reposing)
        if adjustment.delayed and segment.keyframes[-1] is window[-1]:
            self._repose_since(segment, window[-1], reposing)
        self.submit_reposing(reposing)

    def submit_reposing(self, reposing: Reposing) -> None:
        """Hand `reposing` to the solver (when it holds a frame); `take_reposes` writes its poses."""
        if reposing.positions:
            self._reposing = self.queue.submit(
                reposing.job, lambda posed: self._take_reposing(reposing, posed)
            )

    def _finalise_keyframes(self, segment: Segment, window: list[Keyframe]) -> None:
        """Keyframes leaving the window are final: they and their relative pose enter the pose graph."""
        config = self.config.keyframes
        while segment.final_keyframes < len(segment.keyframes) - len(window):
            keyframe = segment.keyframes[segment.final_keyframes]
            segment.pose_graph.add_keyframe(keyframe.kf_id, keyframe.T_seg_cam)
            if segment.final_keyframes > 0:
                previous = segment.keyframes[segment.final_keyframes - 1]
                segment.pose_graph.add_relative(
                    previous.kf_id,
                    keyframe.kf_id,
                    relative_transform(previous.T_seg_cam, keyframe.T_seg_cam),
                    np.radians(config.pose_graph_sigma_rot_deg),
                    config.pose_graph_sigma_trans,
                )
            segment.final_keyframes += 1

    def _take_reposing(self, reposing: Reposing, posed: list[np.ndarray | None]) -> None:
        history = self._motion.index()
        segment = reposing.segment
        for position, T_seg_kf, since, start, refined in zip(
            reposing.positions,
            reposing.T_seg_kf,
            reposing.since,
            reposing.job.T_seg_cam,
            posed,
            strict=True,
        ):
            if since:
                self._set_reposed(segment, position, T_seg_kf, start if refined is None else refined, history)
            elif refined is not None:
                self._set_reposed(segment, position, T_seg_kf, refined)

    def _set_reposed(
        self,
        segment: Segment,
        position: int,
        T_seg_kf: np.ndarray,
        T_seg_cam: np.ndarray,
        history: dict[float, int] | None = None,
    ) -> None:
        """A frame posed again: its `Segment.frames` entry attached to the keyframe pose T_seg_kf
        by T_seg_cam [4, 4], and with `history` (`MotionPrior.index`) its motion-prior entry too."""
        frame_index, t, kf_id, _ = segment.frames[position]
        segment.frames[position] = AttachedFrame(
            frame_index, t, kf_id, relative_transform(T_seg_kf, T_seg_cam)
        )
        if history is not None and t in history:
            self._motion.history[history[t]] = (t, segment.sim3_world_seg.apply_pose(T_seg_cam))

    def repose_between(
        self, segment: Segment, intervals: list[Interval], refined: np.ndarray, reposing: Reposing
    ) -> None:
        """Pose the frames tracked between the keyframes `previous` and `keyframe` of each
        interval again, against the landmarks just optimised that two window keyframes see
        (`refined`, ids), starting from their current poses: added to `reposing`, for the
        solver (in its worker beside tracking, with `ProcessSolver`).

        They were posed against the map before this bundle adjustment, which moved both
        keyframes and the landmarks. Landmarks that one keyframe sees (mapped against a later
        frame) are left out: the adjustment hardly constrains their depth. The frames stay
        attached to `previous`; `keyframe`'s relative pose is reset to the optimised one, so the
        blending of `frame_poses` starts from agreement and spreads only later corrections
        (eval/STUDIES.md has what each choice changed).
        """
        for previous, keyframe, tracked in intervals:
            for item in tracked:
                # Entries of segment.frames are only appended once tracking runs: `position` holds.
                use = np.isin(item.ids, refined)
                mapped, points = mapped_points(segment, item.ids[use])
                T_seg_cam = previous.T_seg_cam @ segment.frames[item.position].T_kf_cam
                reposing.add(
                    item.position,
                    item.bearings[use][mapped],
                    points,
                    T_seg_cam,
                    previous.T_seg_cam,
                    since=False,
                )
            keyframe.agree_with(previous)

    def _repose_since(self, segment: Segment, keyframe: Keyframe, reposing: Reposing) -> None:
        """Pose the frames tracked since `keyframe` (the segment's newest) again, against the
        map its delayed adjustment just changed, as if they had been tracked against it: from
        their poses moved along with `keyframe`, on every mapped track. The pose history of the
        motion prior takes the new poses. The newest `PRIOR_FRAMES`, which the next frame's
        prediction reads, are posed here; the others are added to `reposing`, for the solver."""
        history = self._motion.index()
        items = [
            item for item in self._since_keyframe() if segment.frames[item.position].kf_id == keyframe.kf_id
        ]
        for rank, item in enumerate(items):
            T_seg_cam = attached_pose(keyframe, segment.frames[item.position].T_kf_cam)
            if rank < len(items) - PRIOR_FRAMES:
                mapped, points = mapped_points(segment, item.ids)
                reposing.add(
                    item.position, item.bearings[mapped], points, T_seg_cam, keyframe.T_seg_cam, since=True
                )
                continue
            mapped, points = mapped_points(segment, item.ids)
            refined = repose(item.bearings[mapped], points, T_seg_cam, self.threshold_deg, self.min_inliers)
            self._set_reposed(
                segment, item.position, keyframe.T_seg_cam, T_seg_cam if refined is None else refined, history
            )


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
        poses_T_seg_cam={kf.kf_id: kf.T_seg_cam for kf in (*anchors, *window)},
        fixed_keyframes={kf.kf_id for kf in (*anchors, *window[:held_in_window])},
        points_seg={i: segment.points_seg[i] for i in landmark_ids},
        observations=observations,
        scale_pair=scale_pair,
        linearized_keyframes={kf.kf_id for kf in anchors} if config.linearize_anchors else set(),
    )
    return problem, anchors, window
