"""The odometry end to end on a textured cylinder world with exact ground truth (no shared data)."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from sequence_factory import texture_panorama

from semvo.backend import WindowConfig, optimize_window
from semvo.backend.repose import ReposeJob
from semvo.camera import load_calibration
from semvo.classes import ClassTable
from semvo.config import KeyframeConfig, make_config, with_semantics
from semvo.config_io import ConfigError
from semvo.frontend import PreparedImage
from semvo.geometry import Sim3, blend_poses, so3_exp, so3_log
from semvo.io import Frame, Sequence
from semvo.io.images import read_image
from semvo.io.prefetch import prefetch_frames
from semvo.odometry import Odometry, window_problem
from semvo.odometry.adjuster import Reposing
from semvo.odometry.map import seen_twice
from semvo.odometry.motion import predict_speed
from semvo.odometry.state import (
    AttachedFrame,
    Interval,
    Keyframe,
    Segment,
    TrackedFrame,
    TrackState,
    frame_poses,
)
from semvo.sim.cylinder import CylinderWorld, smooth_path_T_world_cam, write_cylinder_sequence

REPO_ROOT = Path(__file__).resolve().parents[3]
CALIB_640 = REPO_ROOT / "sequences" / "calib" / "semvo_pal_640x480.yaml"


@pytest.fixture(scope="module")
def cylinder_sequence(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("cylinder")
    panorama = texture_panorama(root / "panorama.png")
    return write_cylinder_sequence(panorama, CALIB_640, root / "seq", frames=60, radius_m=12.0)


def sim3_aligned(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Positions [N, 3] of `estimate` after its best similarity alignment to `truth` (Umeyama)."""
    mu_e, mu_t = estimate.mean(0), truth.mean(0)
    e, t = estimate - mu_e, truth - mu_t
    U, S, Vt = np.linalg.svd(t.T @ e / len(e))
    D = np.diag([1, 1, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    scale = np.trace(np.diag(S) @ D) / e.var(0).sum()
    return scale * e @ R.T + mu_t


def sim3_ate(estimate: np.ndarray, truth: np.ndarray) -> float:
    """RMSE (m) of positions [N, 3] after the best similarity alignment (Umeyama)."""
    aligned = sim3_aligned(estimate, truth)
    return float(np.sqrt(np.mean(np.sum((aligned - truth) ** 2, axis=1))))


def run(sequence: Sequence, config):
    odometry = Odometry(config, sequence.camera)
    stats = [row for frame in sequence for row in odometry.step(frame)] + odometry.flush()
    assert [row.frame for row in stats] == list(range(len(sequence)))
    return odometry.result(), stats


def test_odometry_tracks_the_cylinder_world_accurately(cylinder_sequence):
    sequence = Sequence(cylinder_sequence)
    result, stats = run(sequence, make_config())
    assert len(result.timestamps) >= 0.9 * len(sequence)
    truth = sequence.groundtruth.poses_T_world_cam[result.frame_indices, :3, 3]
    ate = sim3_ate(result.poses_T_world_cam[:, :3, 3], truth)
    path_length = sequence.groundtruth.path_length()
    assert ate / path_length < 0.02, (ate, path_length)
    assert np.all(np.diff(result.timestamps) > 0)
    assert set(result.timestamps) <= set(sequence.timestamps)
    assert sum(s.keyframe for s in stats) >= 3


def test_odometry_is_deterministic(cylinder_sequence):
    sequence = Sequence(cylinder_sequence)
    first, _ = run(sequence, make_config())
    second, _ = run(sequence, make_config())
    assert np.array_equal(first.poses_T_world_cam, second.poses_T_world_cam)


def test_frames_prepared_in_the_decoding_thread_give_the_same_trajectory(cylinder_sequence):
    """`semvo run` prepares each image (grey, filled surround, polar image) in the prefetch
    thread; that must change nothing but where the work is done."""
    sequence = Sequence(cylinder_sequence)
    alone, _ = run(sequence, make_config())
    odometry = Odometry(make_config(), sequence.camera)
    frames = list(prefetch_frames(sequence, prepare=odometry.prepare))
    assert all(isinstance(frame.prepared, PreparedImage) for frame in frames)
    for frame in frames:
        odometry.step(frame)
    odometry.flush()
    prepared = odometry.result()
    assert np.array_equal(alone.poses_T_world_cam, prepared.poses_T_world_cam)


def test_first_windows_move_the_second_keyframe_on_its_baseline_sphere(cylinder_sequence):
    """With `refine_first_baseline` the second keyframe leaves its two-view pose but keeps the
    unit baseline (the segment's scale), and the frames before it are blended towards it
    (`T_kf_previous`); without, the first windows hold it where the two-view geometry put it."""
    sequence = Sequence(cylinder_sequence)
    second_keyframes = {}
    for refine in (False, True):
        config = make_config()
        config = dataclasses.replace(
            config, keyframes=dataclasses.replace(config.keyframes, refine_first_baseline=refine)
        )
        odometry = Odometry(config, sequence.camera)
        for frame in sequence:
            odometry.step(frame)
        odometry.flush()
        first, second = odometry.segments[0].keyframes[:2]
        assert np.allclose(first.T_seg_cam, np.eye(4))
        assert np.linalg.norm(second.T_seg_cam[:3, 3]) == pytest.approx(1.0, abs=1e-3)
        assert (second.T_kf_previous is not None) == refine
        second_keyframes[refine] = second.T_seg_cam
    moved = np.linalg.norm(second_keyframes[True][:3, 3] - second_keyframes[False][:3, 3])
    assert moved > 1e-3, moved


def _straight_run_segment(rng, keyframes: int, step_m: float = 0.3) -> tuple[Segment, np.ndarray]:
    """A segment of keyframes along +x (exact poses) seeing 150 landmarks; also the true points."""
    points = np.column_stack(
        [rng.uniform(-4, 8, 150), rng.uniform(-6, 6, 150), rng.uniform(-2, 3, 150)]
    )
    segment = Segment(0, Sim3.identity())
    for k in range(keyframes):
        T_seg_cam = np.eye(4)
        T_seg_cam[:3, 3] = (k * step_m, 0.0, 0.0)
        rays = points - T_seg_cam[:3, 3]
        bearings = rays / np.linalg.norm(rays, axis=1, keepdims=True)
        segment.keyframes.append(Keyframe(k, 10 * k, float(k), T_seg_cam, dict(enumerate(bearings))))
    segment.points_seg = {i: p.copy() for i, p in enumerate(points)}
    return segment, points


def test_window_problem_holds_anchors_fixed_with_their_views_of_window_landmarks():
    segment, _ = _straight_run_segment(np.random.default_rng(1), 14)
    segment.keyframes[0].observations[999] = np.array([1.0, 0.0, 0.0])  # not a window landmark
    config = KeyframeConfig(window_size=6, anchor_keyframes=8, fixed_window_keyframes=1)
    problem, anchors, window = window_problem(segment, config)
    assert [kf.kf_id for kf in anchors] == list(range(8))
    assert [kf.kf_id for kf in window] == list(range(8, 14))
    assert problem.fixed_keyframes == set(range(9))
    assert 999 not in {lm for _, lm, _ in problem.observations}
    assert len(problem.observations) == 14 * 150
    # Without anchors (the segment's first windows), two window keyframes hold the gauge.
    problem, anchors, _ = window_problem(segment, KeyframeConfig(window_size=6, anchor_keyframes=0))
    assert anchors == [] and problem.fixed_keyframes == {8, 9}


@pytest.mark.parametrize("refine", [False, True])
def test_first_windows_can_refine_the_second_keyframe_on_its_baseline_sphere(refine):
    """The two-view estimate put the second keyframe 8 deg off its true direction from the
    first (the baseline's length right): with `refine_first_baseline` the segment's first
    windows hold only the first keyframe and that length, and the later keyframes' views of
    the map move the second keyframe back; without it both stay fixed, the error with them."""
    segment, _ = _straight_run_segment(np.random.default_rng(3), 5)
    second = segment.keyframes[1]
    truth = second.T_seg_cam.copy()
    second.T_seg_cam = second.T_seg_cam.copy()
    second.T_seg_cam[:3, 3] = so3_exp(np.array([0.0, 0.0, np.deg2rad(8.0)])) @ truth[:3, 3]
    config = KeyframeConfig(window_size=6, refine_first_baseline=refine)
    problem, anchors, _ = window_problem(segment, config)
    assert anchors == []
    assert problem.fixed_keyframes == ({0} if refine else {0, 1})
    assert problem.scale_pair == ((0, 1) if refine else None)
    result = optimize_window(problem, WindowConfig(max_iterations=30, relative_error_tol=1e-8))
    assert result.ok
    error = np.linalg.norm(result.poses_T_seg_cam[1][:3, 3] - truth[:3, 3])
    length = np.linalg.norm(result.poses_T_seg_cam[1][:3, 3])
    if refine:
        assert error < 1e-3 and abs(length - 0.3) < 1e-3, (error, length)
    else:
        assert error > 0.04, error
    # Once the first keyframe is an anchor, the usual gauge holds again.
    segment, _ = _straight_run_segment(np.random.default_rng(3), 9)
    problem, anchors, window = window_problem(segment, config)
    assert len(anchors) == 3 and problem.scale_pair is None
    assert problem.fixed_keyframes == {0, 1, 2, window[0].kf_id}


@pytest.mark.parametrize(
    "anchor_keyframes, linearize, points_drifted",
    [(0, False, False), (8, False, True), (8, True, False)],
)
def test_anchored_window_recovers_the_map_scale(anchor_keyframes, linearize, points_drifted):
    """The window after its oldest keyframe starts 10% too large (scale drift), and its points
    too when `points_drifted`: anchors pull it back to the map's scale (linearized anchors hold
    the points where the map has them, so they correct poses that drifted from them); two fixed
    window keyframes keep the error."""
    segment, points = _straight_run_segment(np.random.default_rng(2), 14)
    origin = segment.keyframes[8].T_seg_cam[:3, 3].copy()
    truth = {kf.kf_id: kf.T_seg_cam.copy() for kf in segment.keyframes}
    for kf in segment.keyframes[9:]:
        kf.T_seg_cam[:3, 3] = origin + 1.1 * (kf.T_seg_cam[:3, 3] - origin)
    if points_drifted:
        segment.points_seg = {i: origin + 1.1 * (p - origin) for i, p in enumerate(points)}
    config = KeyframeConfig(
        window_size=6,
        anchor_keyframes=anchor_keyframes,
        fixed_window_keyframes=1,
        linearize_anchors=linearize,
    )
    problem, _, window = window_problem(segment, config)
    assert problem.linearized_keyframes == (set(range(8)) if linearize else set())
    result = optimize_window(problem, WindowConfig(max_iterations=30, relative_error_tol=1e-8))
    assert result.ok
    errors = [
        np.linalg.norm(result.poses_T_seg_cam[kf.kf_id][:3, 3] - truth[kf.kf_id][:3, 3]) for kf in window
    ]
    if anchor_keyframes:
        assert max(errors) < 1e-3, errors
    else:
        assert max(errors) > 0.05, errors  # the wrong scale stays: what anchors are for


def test_frames_between_keyframes_share_both_keyframes_corrections():
    """Frames tracked between keyframes a and b move with a's correction near a and with b's
    near b, so a correction of b is not one step into b."""
    a_tracked, b_tracked = np.eye(4), np.eye(4)
    b_tracked[:3, 3] = (1.0, 0.0, 0.0)
    a = Keyframe(0, 0, 0.0, a_tracked.copy(), {})
    b = Keyframe(1, 4, 0.4, b_tracked.copy(), {}, T_kf_previous=np.linalg.inv(b_tracked) @ a_tracked)
    segment = Segment(0, Sim3.identity(), keyframes=[a, b])
    for i in range(4):  # frames 0..3 tracked against a, moving 0.25 per frame
        T_kf_cam = np.eye(4)
        T_kf_cam[:3, 3] = (0.25 * i, 0.0, 0.0)
        segment.frames.append((i, 0.1 * i, 0, T_kf_cam))
    segment.frames.append((4, 0.4, 1, np.eye(4)))
    late = np.eye(4)
    late[:3, 3] = (0.25, 0.0, 0.0)
    segment.frames.append((5, 0.5, 1, late))
    b_corrected = b_tracked.copy()
    b_corrected[:3, 3] = (1.2, 0.0, 0.0)  # the bundle adjustment moved b by 0.2 along x
    poses = frame_poses(segment, {0: a_tracked, 1: b_corrected})
    x = [T[:3, 3][0] for _, _, T in poses]
    np.testing.assert_allclose(x, [0.0, 0.3, 0.6, 0.9, 1.2, 1.45], atol=1e-12)  # even steps of 0.3
    # Without b's tracked relative pose (a segment's initial keyframes) frames stay on a.
    b.T_kf_previous = None
    x = [T[:3, 3][0] for _, _, T in frame_poses(segment, {0: a_tracked, 1: b_corrected})]
    np.testing.assert_allclose(x[:4], [0.0, 0.25, 0.5, 0.75], atol=1e-12)


def test_frames_between_keyframes_are_posed_again_against_the_optimised_map():
    """After b's bundle adjustment the frames tracked since a are posed again from their own
    bearings against the refined map (by the solver, taken later): off poses (as tracked
    against the older map) come back to the truth, and b's relative pose is reset to the one
    they now agree with. Landmarks that
    only one keyframe sees (not in `refined`) are left out, here 60 with wrong positions."""
    rng = np.random.default_rng(5)
    odometry = Odometry(make_config(), load_calibration(CALIB_640))
    points = rng.uniform(-8, 8, (210, 3))
    T_a, T_b = np.eye(4), np.eye(4)
    T_b[:3, 3] = (1.0, 0.0, 0.0)
    a, b = Keyframe(0, 0, 0.0, T_a, {}), Keyframe(1, 4, 0.4, T_b, {}, T_kf_previous=np.eye(4))
    mapped = points.copy()
    mapped[150:] += rng.normal(0.0, 0.3, (60, 3))  # depth unknown to the adjustment
    segment = Segment(0, Sim3.identity(), keyframes=[a, b], points_seg=dict(enumerate(mapped)))
    ids = np.arange(len(points))
    truths, tracked = [], []
    for i in (1, 2, 3):
        T_true = np.eye(4)
        T_true[:3, :3] = so3_exp(np.radians([0.0, 0.0, 3.0 * i]))
        T_true[:3, 3] = (0.25 * i, 0.02 * i, 0.0)
        in_cam = (points - T_true[:3, 3]) @ T_true[:3, :3]
        bearings = in_cam / np.linalg.norm(in_cam, axis=1, keepdims=True)
        T_off = T_true.copy()
        T_off[:3, 3] += (0.05, -0.03, 0.02)  # as tracked against the map before the adjustment
        T_off[:3, :3] = so3_exp(np.radians([0.4, 0.0, 0.0])) @ T_off[:3, :3]
        segment.frames.append(AttachedFrame(i, 0.1 * i, 0, T_off))
        tracked.append(TrackedFrame(i, 0.1 * i, ids, bearings, len(segment.frames) - 1))
        truths.append(T_true)
    before = [entry.T_kf_cam.copy() for entry in segment.frames]
    adjuster = odometry.adjuster
    reposing = Reposing(segment, ReposeJob(threshold_deg=adjuster.threshold_deg, min_inliers=10))
    adjuster.repose_between(segment, [Interval(a, b, tracked)], ids[:150], reposing)
    adjuster.submit_reposing(reposing)
    # the solver has the job: the frames keep their poses until it is taken
    assert all(np.array_equal(entry.T_kf_cam, T) for entry, T in zip(segment.frames, before, strict=True))
    adjuster.take_reposes()
    for (frame_index, _, kf_id, T_kf_cam), T_true in zip(segment.frames, truths, strict=True):
        assert kf_id == 0
        np.testing.assert_allclose(T_kf_cam, T_true, atol=1e-6, err_msg=f"frame {frame_index}")
    np.testing.assert_allclose(b.T_kf_previous, np.linalg.inv(T_b) @ T_a, atol=1e-12)


def test_initial_map_is_adjusted_with_the_frames_seen_while_initialising():
    """The two-view map (noisy depths) and the frames resectioned from it (off poses) are
    bundle-adjusted together: with exact bearings from the frames between the two keyframes,
    points, the second keyframe and the frames come back to the truth; the first keyframe stays,
    and the baseline keeps its length (the scale)."""
    rng = np.random.default_rng(7)
    odometry = Odometry(make_config(), load_calibration(CALIB_640))
    points = rng.uniform(-8, 8, (200, 3))

    def truth(i):
        T = np.eye(4)
        T[:3, :3] = so3_exp(np.radians([0.0, 0.0, 2.0 * i]))
        T[:3, 3] = (0.2 * i, 0.03 * i, 0.0)
        return T

    def bearings_at(T):
        in_cam = (points - T[:3, 3]) @ T[:3, :3]
        return in_cam / np.linalg.norm(in_cam, axis=1, keepdims=True)

    ids = np.arange(len(points))
    T_b_true = truth(5)
    T_b_off = T_b_true.copy()
    T_b_off[:3, :3] = so3_exp(np.radians([0.3, -0.2, 0.0])) @ T_b_off[:3, :3]  # on the same sphere
    a = Keyframe(0, 0, 0.0, truth(0), dict(zip(ids.tolist(), bearings_at(truth(0)), strict=True)))
    b = Keyframe(1, 5, 0.5, T_b_off, dict(zip(ids.tolist(), bearings_at(T_b_true), strict=True)))
    mapped = points + rng.normal(0.0, 0.05, points.shape)
    segment = Segment(0, Sim3.identity(), keyframes=[a, b], points_seg=dict(enumerate(mapped)))
    segment.frames = [AttachedFrame(0, 0.0, 0, np.eye(4))]
    tracked = []
    for i in (1, 2, 3, 4):
        T_off = truth(i)
        T_off[:3, 3] += rng.normal(0.0, 0.02, 3)  # as resectioned from the noisy map
        segment.frames.append(AttachedFrame(i, 0.1 * i, 0, T_off))
        tracked.append(TrackedFrame(i, 0.1 * i, ids, bearings_at(truth(i)), len(segment.frames) - 1))
    segment.frames.append(AttachedFrame(5, 0.5, 1, np.eye(4)))
    error_before = np.linalg.norm(mapped - points, axis=1).mean()
    odometry.initializer.adjust_initial_map(segment, tracked)
    np.testing.assert_array_equal(a.T_seg_cam, truth(0))
    np.testing.assert_allclose(b.T_seg_cam, T_b_true, atol=1e-4)
    for (frame_index, _, kf_id, T_kf_cam), item in zip(segment.frames[1:5], tracked, strict=True):
        assert (frame_index, kf_id) == (item.frame_index, 0)
        np.testing.assert_allclose(T_kf_cam, truth(frame_index), atol=1e-4, err_msg=f"frame {frame_index}")
    adjusted = np.array([segment.points_seg[i] for i in ids.tolist()])
    assert np.linalg.norm(adjusted - points, axis=1).mean() < 0.01 * error_before


def test_seen_twice_keeps_the_tracks_two_keyframes_observe():
    bearing = np.array([0.0, 0.0, 1.0])
    keyframes = [Keyframe(k, k, 0.1 * k, np.eye(4), {i: bearing for i in seen})
                 for k, seen in enumerate([(1, 2, 3), (2, 3, 4), (3, 5)])]
    np.testing.assert_array_equal(seen_twice(keyframes), [2, 3])
    assert len(seen_twice([])) == 0


def test_posing_frames_again_lowers_the_velocity_error(cylinder_sequence):
    """On the cylinder world, the frames between keyframes posed again after each keyframe's
    bundle adjustment give a smaller velocity error (RMS of |v_est - v_gt|, Sim3-aligned)."""
    sequence = Sequence(cylinder_sequence)
    rms = {}
    for repose in (False, True):
        config = make_config()
        config = dataclasses.replace(
            config, keyframes=dataclasses.replace(config.keyframes, repose_intervals=int(repose))
        )
        result, _ = run(sequence, config)
        assert len(result.timestamps) == len(sequence)
        estimate = sim3_aligned(result.poses_T_world_cam[:, :3, 3],
                                sequence.groundtruth.poses_T_world_cam[:, :3, 3])
        truth = sequence.groundtruth.poses_T_world_cam[:, :3, 3]
        dt = np.diff(result.timestamps)[:, None]
        errors = np.linalg.norm(np.diff(estimate, axis=0) / dt - np.diff(truth, axis=0) / dt, axis=1)
        rms[repose] = float(np.sqrt(np.mean(errors**2)))
    assert rms[True] < 0.95 * rms[False], rms


@pytest.mark.parametrize("refind", [True, False])
def test_landmarks_whose_tracks_were_lost_are_found_again(cylinder_sequence, refind):
    """Half of the mapped tracks are cut off at frame 30 (as if an occluder had passed): with
    `refind_lost_landmarks` most of them are tracked again under their old ids at the next
    frame, where their landmarks project; without it none comes back."""
    sequence = Sequence(cylinder_sequence)
    config = make_config("default", {"tracking": {"refind_lost_landmarks": refind, "refind_every_frames": 1}})
    odometry = Odometry(config, sequence.camera)
    frames = list(sequence)
    for frame in frames[:31]:
        odometry.step(frame)
    tracks, segment = odometry.tracker.tracks, odometry.segments[-1]
    mapped = np.array([int(i) in segment.points_seg for i in tracks.ids])
    cut = mapped & (np.arange(len(tracks)) % 2 == 0)
    cut_ids = tracks.ids[cut]
    assert len(cut_ids) > 40
    odometry.tracker.remove(cut)
    odometry.step(frames[31])
    back = np.isin(odometry.tracker.tracks.ids, cut_ids)
    if not refind:
        assert not back.any()
        return
    assert back.sum() > 0.6 * len(cut_ids)
    # They are where the frame's pose projects their landmarks.
    T_seg_cam = odometry.motion.history[-1][1]  # the first segment is the world
    points = np.array([segment.points_seg[int(i)] for i in odometry.tracker.tracks.ids[back]])
    projected, _ = sequence.camera.project((points - T_seg_cam[:3, 3]) @ T_seg_cam[:3, :3])
    errors = np.linalg.norm(odometry.tracker.tracks.pixels[back] - projected, axis=1)
    assert np.median(errors) < 0.5
    result = odometry.result()
    assert len(result.timestamps) == 32


def test_blend_poses_follows_the_rotation_geodesic():
    T_a, T_b = np.eye(4), np.eye(4)
    T_b[:3, :3] = so3_exp(np.array([0.0, 0.0, 0.6]))
    T_b[:3, 3] = (2.0, 0.0, 0.0)
    half = blend_poses(T_a, T_b, 0.5)
    np.testing.assert_allclose(so3_log(half[:3, :3]), [0.0, 0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(half[:3, 3], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(blend_poses(T_a, T_b, 1.0), T_b, atol=1e-12)


def test_tracking_loss_starts_a_new_segment_at_the_speed_before(cylinder_sequence):
    """Frames 30-32 are blank (lens covered): they are lost, and the odometry re-initialises in
    a second segment attached to the last good pose, moving at the speed before the loss."""
    sequence = Sequence(cylinder_sequence)
    covered = range(30, 33)
    odometry = Odometry(make_config(), sequence.camera)
    stats = []
    for frame in sequence:
        if frame.index in covered:
            frame = dataclasses.replace(frame, image=np.full_like(frame.image, 128))
        stats += odometry.step(frame)
    stats += odometry.flush()
    result = odometry.result()
    lost = {row.frame for row in stats if row.lost}
    assert lost == set(covered)  # the cylinder's texture re-initialises at once
    assert set(result.frame_indices) == set(range(len(sequence))) - lost
    segment_of = np.array([stats[i].segment for i in result.frame_indices])
    assert np.array_equal(segment_of, result.frame_indices > 32)
    # Local scale (estimated over true step length) next to the loss: the new segment's
    # matches the old one's. The first segment's last steps set the speed to continue at.
    truth = sequence.groundtruth.poses_T_world_cam[result.frame_indices, :3, 3]
    estimate = result.poses_T_world_cam[:, :3, 3]
    scale = np.linalg.norm(np.diff(estimate, axis=0), axis=1) / np.linalg.norm(np.diff(truth, axis=0), axis=1)
    before, after = np.median(scale[20:29]), np.median(scale[30:40])  # scale[29]: 29 -> 33
    assert after == pytest.approx(before, rel=0.1)
    assert sim3_ate(estimate, truth) / sequence.groundtruth.path_length() < 0.01


def test_initialisation_keeps_the_frames_whose_tracks_outlive_the_first_reference(cylinder_sequence):
    """While it waits for parallax, the initialisation loses the first frame's tracks (a 90 deg
    sector of the image is blank in frames 1-12, a different one each frame). It moves its
    reference to the oldest frame that still shares enough tracks, and once the map exists
    poses every frame that can be resectioned: only the first frames, whose tracks all died,
    are lost (moving the reference to the newest frame instead lost frames 0-11)."""
    sequence = Sequence(cylinder_sequence)
    camera = sequence.camera
    rows, cols = np.mgrid[0 : camera.height, 0 : camera.width]
    azimuth_deg = np.degrees(np.arctan2(rows - camera.center[1], cols - camera.center[0])) % 360
    odometry = Odometry(make_config(), camera)
    stats = []
    for frame in sequence:
        if 1 <= frame.index <= 12:
            image = frame.image.copy()
            image[(azimuth_deg - 40.0 * (frame.index - 1)) % 360 < 90] = 128
            frame = dataclasses.replace(frame, image=image)
        stats += odometry.step(frame)
    stats += odometry.flush()
    lost = [row.frame for row in stats if row.lost]
    assert lost == list(range(len(lost))) and len(lost) <= 9
    result = odometry.result()
    truth = sequence.groundtruth.poses_T_world_cam[result.frame_indices, :3, 3]
    assert sim3_ate(result.poses_T_world_cam[:, :3, 3], truth) / sequence.groundtruth.path_length() < 0.01


def test_initialisation_tries_a_shorter_baseline_when_the_longest_fails():
    """Two-view initialisation on bearings of a synthetic world (the camera moving 0.1 m a
    frame among points 5-15 m away): 95% of the tracks of the oldest waiting frame are wrong, so
    the longest baseline has too few essential inliers. Trying younger references
    (`init.max_references`) initialises within a few frames, and the frames older than the
    reference are resectioned; trying only the oldest waits until it is pushed out."""
    rng = np.random.default_rng(11)
    directions = rng.normal(size=(400, 3))
    ranges_m = rng.uniform(5, 15, (400, 1))
    points_world = directions / np.linalg.norm(directions, axis=1, keepdims=True) * ranges_m
    ids = np.arange(400)
    camera = load_calibration(CALIB_640)

    def bearings_at(index: int) -> np.ndarray:
        rays = points_world - np.array([0.1 * index, 0.0, 0.0])
        if index == 0:  # 95% of the oldest frame's tracks are wrong (e.g. they jumped)
            wrong = rng.random(400) < 0.95
            rays[wrong] = rng.normal(size=(int(wrong.sum()), 3))
        return rays / np.linalg.norm(rays, axis=1, keepdims=True)

    frames = [Frame(index, 0.1 * index, np.zeros((1, 1), np.uint8), Path(f"{index}.png"))
              for index in range(14)]
    observations = [bearings_at(frame.index) for frame in frames]

    def first_success(max_references: int) -> tuple[int | None, Odometry]:
        odometry = Odometry(make_config("default", {"init": {"max_references": max_references}}), camera)
        for frame, bearings in zip(frames, observations, strict=True):
            if odometry.initialise(frame, ids, bearings):
                return frame.index, odometry
        return None, odometry

    initialised_at, odometry = first_success(3)
    assert initialised_at is not None and initialised_at <= 10, initialised_at
    segment = odometry.segments[0]
    assert segment.keyframes[0].frame_index > 0  # a younger reference than frame 0
    posed = sorted(index for index, *_ in segment.frames)
    assert posed == list(range(posed[0], initialised_at + 1)) and posed[0] <= 1
    assert first_success(1)[0] is None


def test_predict_speed_averages_noise_and_follows_acceleration():
    rng = np.random.default_rng(4)

    def history(speeds):
        positions = np.concatenate([[0.0], np.cumsum(np.asarray(speeds) * 0.1)])
        poses = np.tile(np.eye(4), (len(positions), 1, 1))
        poses[:, 0, 3] = positions
        return [(0.1 * k, T) for k, T in enumerate(poses)]

    # Constant 1 m/s with 3% step noise: the mean of 10 steps, about 3x better than the last step.
    errors, last_step_errors = [], []
    for _ in range(200):
        speeds = 1.0 + 0.03 * rng.standard_normal(10)
        errors.append(predict_speed(history(speeds), 1.5) - 1.0)
        last_step_errors.append(speeds[-1] - 1.0)
    assert np.std(errors) < 0.5 * np.std(last_step_errors)
    # Accelerating at 0.5 m/s^2 (1% noise): the trend, evaluated at t.
    speeds = 1.0 + 0.5 * (0.1 * np.arange(10) + 0.05) + 0.01 * rng.standard_normal(10)
    assert predict_speed(history(speeds), 1.5) == pytest.approx(1.75, abs=0.03)
    # Held at one history span past its end; two poses give their one step.
    assert predict_speed(history(speeds), 9.0) == pytest.approx(2.0, abs=0.04)
    assert predict_speed(history([0.7]), 5.0) == pytest.approx(0.7)


def cylinder_with_cars(panorama: np.ndarray, camera, frames: int = 60, radius_m: float = 12.0,
                       slide_columns_per_frame: int = 1):
    """Frames of the cylinder world with two 'car' patches of the wall, labelled in `semantics`
    (the rest is 'building'): columns 1700-2040 stay put (a parked car), columns 170-510 of
    time 0 slide along the wall by `slide_columns_per_frame` a frame, their texture with them
    (one column a frame is 0.37 m/s at 12 m: a car pulling out, slow enough to be mapped).
    Yields (Frame, bool [2, H, W] moving / parked pixels, T_world_cam)."""
    classes = ClassTable.load()
    width = panorama.shape[1]
    valid = camera.valid_mask()
    bearings_cam = camera.bearing_grid()[valid]
    times = np.arange(frames) / 10.0
    rng = np.random.default_rng(0)
    for index, (t, T_world_cam) in enumerate(zip(times, smooth_path_T_world_cam(times), strict=True)):
        shift = slide_columns_per_frame * index
        directions = bearings_cam @ T_world_cam[:3, :3].T
        origins = np.broadcast_to(T_world_cam[:3, 3], directions.shape)
        colours, ranges = CylinderWorld(panorama, radius_m).trace(origins, directions)
        hits = origins + ranges[:, None] * directions
        columns = (-np.arctan2(hits[:, 1], hits[:, 0]) % (2 * np.pi)) / (2 * np.pi) * width
        moving = (columns - 170 - shift) % width < 340
        parked = (columns >= 1700) & (columns < 2040)
        rolled = CylinderWorld(np.roll(panorama, shift, axis=1), radius_m)
        colours[moving] = rolled.trace(origins[moving], directions[moving])[0]
        image = np.zeros((camera.height, camera.width, 3), np.uint8)
        image[valid] = np.clip(colours + rng.normal(0, 2.0, colours.shape), 0, 255).astype(np.uint8)
        labels = np.full((camera.height, camera.width), 255, np.uint8)
        labels[valid] = np.where(moving | parked, classes["car"].id, classes["building"].id)
        masks = np.zeros((2, camera.height, camera.width), bool)
        masks[0][valid], masks[1][valid] = moving, parked
        yield Frame(index, float(t), image, Path(f"{index:06d}.png"), labels), masks, T_world_cam


@pytest.mark.slow
def test_class_policy_that_verifies_motion_keeps_a_parked_car_and_not_a_moving_one(tmp_path):
    """With `policy_verifies_motion` (the default), a parked car's tracks serve the pose as with the gate off,
    while the class policy alone drops them; a moving car's landmarks are dropped for good at
    their first disagreement with the geometry, so it yields fewer RANSAC outliers and inliers."""
    camera = load_calibration(CALIB_640)
    panorama = read_image(texture_panorama(tmp_path / "panorama.png"))
    frames = list(cylinder_with_cars(panorama, camera))
    truth = np.array([T for _, _, T in frames])[:, :3, 3]
    drop_at_once = {"semantics": {"gate": {"policy_verifies_motion": False}}}
    configs = {
        "none": with_semantics(make_config(), "none"),
        "policy": with_semantics(make_config("default", drop_at_once), "gt", "policy"),
        "verify": with_semantics(make_config(), "gt", "policy"),  # the default: cars verified
    }
    states = {}
    for name, config in configs.items():
        odometry = Odometry(config, camera)
        counts = np.zeros((2, len(TrackState)), int)  # moving / parked car pixels x track state
        for frame, masks, _ in frames:
            odometry.step(frame if name != "none" else dataclasses.replace(frame, semantics=None))
            info = odometry.last_info
            if frame.index >= 10:  # after the initialisation
                x, y = np.rint(info.pixels).astype(int).T
                for car in range(2):
                    counts[car] += np.bincount(info.states[masks[car][y, x]], minlength=len(TrackState))
        odometry.flush()
        result = odometry.result()
        assert len(result.frame_indices) == len(frames)
        ate = sim3_ate(result.poses_T_world_cam[:, :3, 3], truth[result.frame_indices])
        assert ate / np.sum(np.linalg.norm(np.diff(truth, axis=0), axis=1)) < 0.01
        states[name] = counts
    moving, parked = 0, 1
    inlier, outlier, rejected = TrackState.INLIER, TrackState.OUTLIER, TrackState.REJECTED_BY_SEMANTICS
    assert states["policy"][parked, inlier] == 0 and states["policy"][parked, rejected] > 0
    assert states["verify"][parked, inlier] >= 0.8 * states["none"][parked, inlier] > 500
    assert states["verify"][moving, rejected] > 0  # caught moving, dropped for good
    assert states["verify"][moving, outlier] < 0.5 * states["none"][moving, outlier]
    assert states["verify"][moving, inlier] < states["none"][moving, inlier]


@pytest.mark.parametrize(("overrides", "message"), [
    ({"refind_every_frames": 0}, "refind_every_frames >= 1"),
    ({"refind_template_keyframes": 0}, "refind_template_keyframes >= 1"),
    ({"refind_max_error_px": 0.0}, "refind_max_error_px must be > 0"),
])
def test_refind_settings_are_checked(overrides, message):
    with pytest.raises(ConfigError, match=f"config.tracking: .*{message}"):
        make_config("default", {"tracking": overrides})


def test_a_delayed_adjustment_gives_the_same_trajectory_in_a_worker_process(cylinder_sequence):
    """With `adjust_delay_frames`, the window adjustment may run beside tracking; the result is
    applied at a fixed frame, so the trajectory is the worker's timing's business not at all."""
    from semvo.backend.solver import ProcessSolver

    sequence = Sequence(cylinder_sequence)
    config = make_config("default", {"keyframes": {"adjust_delay_frames": 3}})
    inline, stats = run(sequence, config)
    with ProcessSolver() as solver:
        solver.wait_ready(timeout_s=60.0)
        odometry = Odometry(config, sequence.camera, solver=solver)
        for frame in sequence:
            odometry.step(frame)
        odometry.flush()
        beside = odometry.result()
    assert np.array_equal(inline.poses_T_world_cam, beside.poses_T_world_cam)
    assert np.array_equal(inline.keyframe_poses_T_world_cam, beside.keyframe_poses_T_world_cam)
    # a different schedule, still an accurate one
    at_once, _ = run(sequence, make_config())
    assert not np.array_equal(at_once.poses_T_world_cam, inline.poses_T_world_cam)
    assert len(inline.timestamps) == len(sequence)
    truth = sequence.groundtruth.poses_T_world_cam[inline.frame_indices, :3, 3]
    ate = sim3_ate(inline.poses_T_world_cam[:, :3, 3], truth)
    assert ate / sequence.groundtruth.path_length() < 0.02
    assert sum(s.keyframe for s in stats) >= 3


def test_posing_frames_again_later_in_the_solver_changes_nothing(cylinder_sequence, monkeypatch):
    """The frames posed again after an adjustment take their poses at the next one: the same
    trajectory as taking them at once, and as posing every frame tracked meanwhile here
    (nothing but the trajectory reads them in between)."""
    import semvo.odometry.adjuster as adjuster

    sequence = Sequence(cylinder_sequence)
    config = make_config("default", {"keyframes": {"adjust_delay_frames": 3}})
    deferred, _ = run(sequence, config)
    submit = adjuster.Adjuster.submit_reposing

    def submit_and_take(self, reposing):
        submit(self, reposing)
        self.take_reposes()

    monkeypatch.setattr(adjuster.Adjuster, "submit_reposing", submit_and_take)
    monkeypatch.setattr(adjuster, "PRIOR_FRAMES", 1 << 20)
    at_once, _ = run(sequence, config)
    assert np.array_equal(deferred.poses_T_world_cam, at_once.poses_T_world_cam)
    assert np.array_equal(deferred.keyframe_poses_T_world_cam, at_once.keyframe_poses_T_world_cam)


def test_the_pending_adjustment_is_applied_by_result(cylinder_sequence):
    sequence = Sequence(cylinder_sequence)
    config = make_config("default", {"keyframes": {"adjust_delay_frames": 50}})  # never due by count
    odometry = Odometry(config, sequence.camera)
    for frame in sequence:
        odometry.step(frame)
    assert odometry.adjuster.pending is not None
    keyframe = odometry.segments[-1].keyframes[-1]
    before = keyframe.T_seg_cam.copy()
    odometry.result()
    assert odometry.adjuster.pending is None
    assert not np.array_equal(before, keyframe.T_seg_cam)


def test_outliers_against_a_map_awaiting_its_adjustment_do_not_drop_landmarks(cylinder_sequence):
    sequence = Sequence(cylinder_sequence)
    config = make_config("default", {"keyframes": {"adjust_delay_frames": 50}})
    odometry = Odometry(config, sequence.camera)
    for frame in sequence:
        odometry.step(frame)
        if odometry.adjuster.pending is not None:
            break
    segment = odometry.segments[-1]
    ids = np.array(sorted(segment.points_seg)[:10])
    all_outliers = np.zeros(len(ids), bool)
    limit = config.tracking.landmark_max_outlier_frames
    assert odometry.adjuster.pending is not None

    def judge():  # as tracking does: the map is refined unless an adjustment is pending
        refined = odometry.adjuster.pending is None
        odometry.pose_tracker.drop_outlier_landmarks(segment, ids, all_outliers, refined, odometry.probation)

    for _ in range(limit):
        judge()
    assert all(int(i) in segment.points_seg for i in ids)
    odometry.finish()
    for _ in range(limit):
        judge()
    assert not any(int(i) in segment.points_seg for i in ids)


@pytest.mark.parametrize("second, message", [
    (dict(index=1, t=0.0), r"time 0.0 s after 0.1 s: times must be finite and increase"),
    (dict(index=1, t=float("nan")), r"time nan s after 0.1 s"),
    (dict(index=0, t=0.2), r"frame index 0 after 0: indices must increase"),
    (dict(index=1, t=0.2, semantics=np.zeros((10, 10), np.uint8)),
     r"labels are \(10, 10\), the camera is 640x480"),
])
def test_step_refuses_frames_out_of_order_or_with_labels_of_another_size(second, message):
    sample = REPO_ROOT / "sequences" / "sample"
    odometry = Odometry(make_config(), load_calibration(sample / "calib.yaml"))
    image = read_image(sample / "images" / "000000.jpg")
    odometry.step(Frame(0, 0.1, image))
    with pytest.raises(ValueError, match=message):
        odometry.step(Frame(image=image, **second))
