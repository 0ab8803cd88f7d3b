"""Window bundle adjustment: simulate a PAL scene, perturb, optimise, compare to truth."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from gtsam.symbol_shorthand import L, X

from semvo.backend import RobustKernel, WindowConfig, WindowProblem, optimize_window


def _perturbed_points(rng, points, sigma_m):
    return {j: p + rng.normal(size=3) * sigma_m for j, p in points.items()}


def _max_errors(sim, poses, truth, ids):
    errors = [sim.pose_errors(poses[k], truth[k]) for k in ids]
    return max(e[0] for e in errors), max(e[1] for e in errors)


def test_bearing_factor_predicts_the_camera_frame_bearing_of_T_world_cam(sim):
    T_world_cam = sim.transform(np.array([0.3, -0.2, 1.1]), np.array([1.0, 2.0, -0.5]))
    for p_cam in ([0.5, -0.3, 2.0], [2.0, 1.0, -1.0], [-0.2, 0.1, -3.0]):  # 17, 114 and 176 deg off axis
        p_cam = np.array(p_cam)
        p_world = T_world_cam[:3, :3] @ p_cam + T_world_cam[:3, 3]
        bearing_cam = p_cam / np.linalg.norm(p_cam)
        pose = gtsam.Pose3(T_world_cam)
        np.testing.assert_allclose(pose.bearing(p_world).point3(), bearing_cam, atol=1e-12)
        factor = gtsam.BearingFactor3D(
            X(0), L(0), gtsam.Unit3(bearing_cam), gtsam.noiseModel.Isotropic.Sigma(2, 1e-3)
        )
        values = gtsam.Values()
        values.insert(X(0), pose)
        values.insert(L(0), p_world)
        assert np.abs(factor.unwhitenedError(values)).max() < 1e-12
        # the residual norm is the angle between measured and predicted rays, small or gross
        axis = np.cross(bearing_cam, [0.3, 1.0, 0.2])
        for angle in (0.01, 1.0, 3.0):
            tilted = gtsam.Rot3.Expmap(axis / np.linalg.norm(axis) * angle).matrix() @ bearing_cam
            factor = gtsam.BearingFactor3D(
                X(0), L(0), gtsam.Unit3(tilted), gtsam.noiseModel.Isotropic.Sigma(2, 1e-3)
            )
            assert np.linalg.norm(factor.unwhitenedError(values)) == pytest.approx(angle, rel=1e-6)


def test_window_recovers_poses_and_flags_outliers(sim, rng):
    scene = sim.make_scene(rng, n_keyframes=8, n_landmarks=300, views_per_landmark=4, outlier_fraction=0.1)
    bearings = np.array([o[2] for o in scene.observations])
    axis_angle = np.degrees(np.arccos(bearings[:, 2]))
    assert np.mean(axis_angle > 90.0) > 0.3 and axis_angle.max() > 110.0  # many rays behind the image plane
    fixed = {0, 1}
    initial = sim.perturb_poses(rng, scene.poses_T_world_cam, trans_m=0.05, rot_deg=1.0, skip=fixed)
    problem = WindowProblem(
        initial, fixed, _perturbed_points(rng, scene.points_world, 0.1), scene.observations
    )

    result = optimize_window(problem, WindowConfig())

    assert result.ok and result.final_error < result.initial_error and 1 <= result.iterations <= 10
    free = sorted(set(initial) - fixed)
    rot0, trans0 = _max_errors(sim, initial, scene.poses_T_world_cam, free)
    rot1, trans1 = _max_errors(sim, result.poses_T_seg_cam, scene.poses_T_world_cam, free)
    assert rot1 < rot0 / 5.0 and trans1 < trans0 / 5.0, (rot0, rot1, trans0, trans1)
    for k in fixed:
        assert np.array_equal(result.poses_T_seg_cam[k], initial[k])
    point_errors = [np.linalg.norm(result.points_seg[j] - p) for j, p in scene.points_world.items()]
    assert np.median(point_errors) < 0.03  # 13-24 mm over seeds 0-9, points 2-8 m away
    flagged, truth = result.outlier_observations, scene.is_outlier
    assert flagged.shape == (len(scene.observations),)
    assert np.sum(flagged & truth) >= 0.95 * truth.sum()  # recall
    assert np.sum(flagged & truth) >= 0.9 * flagged.sum()  # precision
    assert np.degrees(np.median(result.angular_errors_rad[~truth])) < 0.1


def test_huber_and_plain_least_squares_on_clean_data(sim, rng):
    scene = sim.make_scene(rng, n_keyframes=5, n_landmarks=120, views_per_landmark=3, outlier_fraction=0.0)
    fixed = {0, 1}
    initial = sim.perturb_poses(rng, scene.poses_T_world_cam, trans_m=0.03, rot_deg=1.0, skip=fixed)
    points = _perturbed_points(rng, scene.points_world, 0.05)
    for kernel in (RobustKernel.HUBER, RobustKernel.NONE):
        result = optimize_window(
            WindowProblem(initial, fixed, points, scene.observations), WindowConfig(robust_kernel=kernel)
        )
        rot0, trans0 = _max_errors(sim, initial, scene.poses_T_world_cam, [2, 3, 4])
        rot1, trans1 = _max_errors(sim, result.poses_T_seg_cam, scene.poses_T_world_cam, [2, 3, 4])
        assert result.ok and rot1 < rot0 / 5.0 and trans1 < trans0 / 5.0, (kernel, rot1, trans1)
        assert not result.outlier_observations.any()


def test_scale_pair_keeps_the_initial_pair_distance(sim, rng):
    scene = sim.make_scene(rng, n_keyframes=2, n_landmarks=150, views_per_landmark=2, outlier_fraction=0.0)
    truth = scene.poses_T_world_cam
    initial = sim.perturb_poses(rng, truth, trans_m=0.02, rot_deg=0.5, skip={0})
    problem = WindowProblem(
        initial, {0}, _perturbed_points(rng, scene.points_world, 0.05), scene.observations, scale_pair=(0, 1)
    )
    result = optimize_window(problem)
    distance = np.linalg.norm(result.poses_T_seg_cam[1][:3, 3] - result.poses_T_seg_cam[0][:3, 3])
    assert distance == pytest.approx(np.linalg.norm(initial[1][:3, 3] - initial[0][:3, 3]), abs=1e-3)
    assert np.array_equal(result.poses_T_seg_cam[0], initial[0])
    rot0, _ = _max_errors(sim, initial, truth, [1])
    rot1, _ = _max_errors(sim, result.poses_T_seg_cam, truth, [1])
    assert rot1 < rot0 / 5.0
    baseline = truth[1][:3, 3] - truth[0][:3, 3]
    direction = result.poses_T_seg_cam[1][:3, 3] - result.poses_T_seg_cam[0][:3, 3]
    cos = direction @ baseline / (np.linalg.norm(direction) * np.linalg.norm(baseline))
    assert np.degrees(np.arccos(min(cos, 1.0))) < 1.0


def test_two_fixed_keyframes_hold_the_scale(sim, rng):
    scene = sim.make_scene(rng, n_keyframes=6, n_landmarks=200, views_per_landmark=3, outlier_fraction=0.05)
    truth = scene.poses_T_world_cam
    fixed = {0, 1}
    # start the free keyframes and all points 10% too far from keyframe 0: a wrong scale
    origin = truth[0][:3, 3]
    initial = {k: T.copy() for k, T in truth.items()}
    for k in set(truth) - fixed:
        initial[k][:3, 3] = origin + 1.1 * (truth[k][:3, 3] - origin)
    points = {j: origin + 1.1 * (p - origin) for j, p in scene.points_world.items()}
    result = optimize_window(WindowProblem(initial, fixed, points, scene.observations))
    for k in set(truth) - fixed:
        ratio = np.linalg.norm(result.poses_T_seg_cam[k][:3, 3] - origin) / np.linalg.norm(
            truth[k][:3, 3] - origin
        )
        assert ratio == pytest.approx(1.0, abs=0.015), (k, ratio)  # 0.1-0.9% off over seeds 0-9
    for k in fixed:
        assert np.array_equal(result.poses_T_seg_cam[k], truth[k])


def test_fixed_landmarks_hold_the_scale_with_one_fixed_keyframe(sim, rng):
    scene = sim.make_scene(rng, n_keyframes=5, n_landmarks=150, views_per_landmark=3, outlier_fraction=0.0)
    truth = scene.poses_T_world_cam
    fixed_landmarks = set(range(30))
    initial = sim.perturb_poses(rng, truth, trans_m=0.03, rot_deg=1.0, skip={0})
    points = {
        j: (p if j in fixed_landmarks else p + rng.normal(size=3) * 0.05)
        for j, p in scene.points_world.items()
    }
    problem = WindowProblem(initial, {0}, points, scene.observations, fixed_landmarks=fixed_landmarks)
    result = optimize_window(problem)
    _, trans1 = _max_errors(sim, result.poses_T_seg_cam, truth, [1, 2, 3, 4])
    assert trans1 < 0.005
    for j in fixed_landmarks:
        assert np.array_equal(result.points_seg[j], points[j])


def test_gauge_without_scale_is_refused(sim, rng):
    scene = sim.make_scene(rng, n_keyframes=3, n_landmarks=50, views_per_landmark=2, outlier_fraction=0.0)
    problem = WindowProblem(scene.poses_T_world_cam, {0}, scene.points_world, scene.observations)
    with pytest.raises(ValueError, match="gauge"):
        optimize_window(problem)
    with pytest.raises(ValueError, match="gauge"):
        optimize_window(WindowProblem(scene.poses_T_world_cam, set(), scene.points_world, scene.observations))


def test_single_view_landmarks_are_left_out(sim, rng):
    scene = sim.make_scene(rng, n_keyframes=4, n_landmarks=80, views_per_landmark=2, outlier_fraction=0.0)
    lonely = np.array([0.3, -4.0, 1.0])
    points = dict(scene.points_world) | {999: lonely}
    observations = [*scene.observations, (3, 999, np.array([0.0, 0.0, -1.0]))]
    result = optimize_window(WindowProblem(scene.poses_T_world_cam, {0, 1}, points, observations))
    assert result.ok and not result.used_observations[-1] and result.used_observations[:-1].all()
    assert np.array_equal(result.points_seg[999], lonely)


def test_degenerate_inputs_are_reported_not_raised(sim, rng, monkeypatch):
    poses = {k: sim.transform(np.array([0.0, 0.0, 0.1 * k]), np.zeros(3)) for k in range(4)}  # pure rotation
    points = {j: rng.normal(size=3) * 3.0 for j in range(40)}
    observations = []
    for k, T in poses.items():
        for j, p in points.items():
            b = T[:3, :3].T @ (p - T[:3, 3])
            observations.append((k, j, b / np.linalg.norm(b)))
    initial = sim.perturb_poses(rng, poses, trans_m=0.0, rot_deg=1.0, skip={0, 1})
    # zero baseline: depths are unobservable, LM damping keeps them, rotations are still recovered
    result = optimize_window(WindowProblem(initial, {0, 1}, points, observations))
    assert result.ok
    assert _max_errors(sim, result.poses_T_seg_cam, poses, [2, 3])[0] < 0.01
    # a landmark exactly at a camera centre has no bearing: ok=False, input returned unchanged
    bad = dict(points) | {0: poses[2][:3, 3].copy()}
    result = optimize_window(WindowProblem(initial, {0, 1}, bad, observations))
    assert not result.ok and "finite" in result.message
    assert all(np.array_equal(result.poses_T_seg_cam[k], initial[k]) for k in initial)
    assert result.iterations == 0

    # gtsam's IndeterminantLinearSystemException surfaces in Python as RuntimeError
    def fail(message):
        def optimizer(*args, **kwargs):
            raise RuntimeError(message)

        return optimizer

    message = "Indeterminate linear system detected while working near variable 7782220156096217321"
    monkeypatch.setattr(gtsam, "LevenbergMarquardtOptimizer", fail(message))
    result = optimize_window(WindowProblem(initial, {0, 1}, points, observations))
    assert not result.ok and "Indeterminate" in result.message
    assert all(np.array_equal(result.points_seg[j], points[j]) for j in points)
    monkeypatch.setattr(gtsam, "LevenbergMarquardtOptimizer", fail("some other gtsam error"))
    with pytest.raises(RuntimeError, match="other"):  # not a degenerate system: a bug, left to surface
        optimize_window(WindowProblem(initial, {0, 1}, points, observations))


def test_malformed_input_raises(sim, rng):
    scene = sim.make_scene(rng, n_keyframes=3, n_landmarks=30, views_per_landmark=2, outlier_fraction=0.0)
    observations = [*scene.observations, (0, 12345, np.array([1.0, 0.0, 0.0]))]
    with pytest.raises(ValueError, match="landmarks without a point"):
        optimize_window(WindowProblem(scene.poses_T_world_cam, {0, 1}, scene.points_world, observations))
    observations = [*scene.observations[:-1], (0, 0, np.array([2.0, 0.0, 0.0]))]
    with pytest.raises(ValueError, match="unit"):
        optimize_window(WindowProblem(scene.poses_T_world_cam, {0, 1}, scene.points_world, observations))
    with pytest.raises(ValueError, match="linearized_keyframes must be fixed"):
        optimize_window(
            WindowProblem(scene.poses_T_world_cam, {0, 1}, scene.points_world, scene.observations,
                          linearized_keyframes={2})
        )
    with pytest.raises(ValueError, match="robust_threshold_rad"):
        WindowConfig(robust_threshold_rad=0.0)


def test_linearized_keyframes_match_bearing_factors_near_the_solution(sim, rng):
    """Fixed keyframes entered as linearized landmark priors (no pose variables) give the
    window of their bearing factors when the points start near where those keyframes see them."""
    scene = sim.make_scene(rng, n_keyframes=10, n_landmarks=250, views_per_landmark=5, outlier_fraction=0.0)
    fixed = {0, 1, 2, 3}
    initial = sim.perturb_poses(rng, scene.poses_T_world_cam, trans_m=0.03, rot_deg=0.5, skip=fixed)
    points = _perturbed_points(rng, scene.points_world, 0.002)
    full = optimize_window(WindowProblem(initial, fixed, points, scene.observations))
    linear = optimize_window(
        WindowProblem(initial, fixed, points, scene.observations, linearized_keyframes={0, 1, 2})
    )
    assert full.ok and linear.ok
    for k in set(initial) - fixed:
        rot, trans = sim.pose_errors(linear.poses_T_seg_cam[k], full.poses_T_seg_cam[k])
        assert rot < 0.01 and trans < 1e-3, (k, rot, trans)
        rot_true, trans_true = sim.pose_errors(linear.poses_T_seg_cam[k], scene.poses_T_world_cam[k])
        assert rot_true < 0.05 and trans_true < 5e-3, (k, rot_true, trans_true)
    for k in fixed:
        assert np.array_equal(linear.poses_T_seg_cam[k], initial[k])
