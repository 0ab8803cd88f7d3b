"""Relative pose from bearings: 5-point solver, RANSAC, cheirality on the sphere, refinement, degeneracy."""

import numpy as np
import pytest

from semvo.geometry import (
    RansacOptions,
    decompose_essential,
    epipolar_error_rad,
    essential_from_pose,
    estimate_essential,
    five_point,
    pose_from_essential,
    rotation_angle_deg,
    so3_exp,
    tangent_basis,
)
from semvo.geometry.essential import epipolar_residuals, retract_relative


def _distance_to_truth(candidates, E_true):
    E_true = E_true / np.linalg.norm(E_true)
    candidates = [E / np.linalg.norm(E) for E in candidates]
    return min(min(np.linalg.norm(E - E_true), np.linalg.norm(E + E_true)) for E in candidates)


def test_five_point_is_exact_on_minimal_samples_all_around(synthetic):
    rng = np.random.default_rng(0)
    behind = 0
    for _ in range(200):
        scene = synthetic.two_view(rng, count=5)
        behind += np.sum(scene.bearings_cam1[:, 2] < 0.0)
        candidates = five_point(scene.bearings_cam1, scene.bearings_cam2)
        assert 0 < len(candidates) <= 10
        assert _distance_to_truth(candidates, essential_from_pose(scene.R, scene.t)) < 1e-6
    assert behind > 300  # about half of the 1000 rays are more than 90 deg off the axis


def test_decomposition_gives_four_factorisations(synthetic):
    scene = synthetic.two_view(np.random.default_rng(1), count=5)
    E = essential_from_pose(scene.R, scene.t)
    rotations, translations = decompose_essential(E)
    for R, t in zip(rotations, translations, strict=True):
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        assert _distance_to_truth([essential_from_pose(R, t)], E) < 1e-9
    assert min(rotation_angle_deg(scene.R, R) for R in rotations) < 1e-6


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_noise_free_recovers_the_pose(synthetic, seed):
    scene = synthetic.two_view(np.random.default_rng(seed), count=200)
    result = estimate_essential(scene.bearings_cam1, scene.bearings_cam2, rng=seed)
    assert not result.degenerate
    assert rotation_angle_deg(scene.R, result.R) < 1e-6
    assert synthetic.angle_deg(scene.t, result.t) < 1e-5
    assert result.inliers.all()
    assert result.iterations <= 16  # all inliers: the first batch of samples suffices


@pytest.mark.parametrize("seed", [3, 4, 5, 6])
def test_outliers_and_noise(synthetic, seed):
    scene = synthetic.two_view(np.random.default_rng(seed), count=300, noise_deg=0.02, outlier_ratio=0.3)
    result = estimate_essential(scene.bearings_cam1, scene.bearings_cam2, rng=seed)
    assert not result.degenerate and result.parallax_deg > 1.0
    assert rotation_angle_deg(scene.R, result.R) < 0.1
    assert synthetic.angle_deg(scene.t, result.t) < 0.5
    assert np.linalg.norm(result.t) == pytest.approx(1.0)
    inliers = ~scene.outliers
    assert np.mean(result.inliers[inliers]) > 0.95  # recall
    assert np.mean(inliers[result.inliers]) > 0.97  # precision (a random ray can meet its epipolar plane)
    assert result.iterations < RansacOptions().max_iterations


def test_cheirality_with_every_point_behind_the_image_plane(synthetic):
    """All points have z < 0 in both cameras: a z > 0 test would pick a wrong candidate or none."""
    rng = np.random.default_rng(7)
    directions = synthetic.random_directions(rng, 400)
    directions = directions[directions[:, 2] < -0.5][:150]
    points_cam1 = directions * rng.uniform(5.0, 20.0, size=(len(directions), 1))
    R = so3_exp(np.radians([5.0, -8.0, 20.0]))  # camera 2 looks about the same way as camera 1
    scene = synthetic.two_view(rng, points_cam1=points_cam1, R=R, baseline=1.0)
    assert np.all(scene.bearings_cam1[:, 2] < 0.0) and np.all(scene.bearings_cam2[:, 2] < 0.0)
    R_best, t_best, in_front = pose_from_essential(
        essential_from_pose(scene.R, scene.t), scene.bearings_cam1, scene.bearings_cam2
    )
    assert rotation_angle_deg(scene.R, R_best) < 1e-6 and synthetic.angle_deg(scene.t, t_best) < 1e-6
    assert in_front.all()
    result = estimate_essential(scene.bearings_cam1, scene.bearings_cam2, rng=0)
    assert rotation_angle_deg(scene.R, result.R) < 1e-6 and synthetic.angle_deg(scene.t, result.t) < 1e-5


def test_pure_rotation_is_flagged_and_gives_the_rotation(synthetic):
    scene = synthetic.two_view(np.random.default_rng(9), baseline=0.0, noise_deg=0.02, outlier_ratio=0.3)
    result = estimate_essential(scene.bearings_cam1, scene.bearings_cam2, rng=0)
    assert result.degenerate
    assert result.parallax_deg < 0.1
    assert rotation_angle_deg(scene.R, result.R) < 0.1
    np.testing.assert_array_equal(result.t, np.zeros(3))
    assert np.mean(result.inliers[~scene.outliers]) > 0.95


def test_small_baseline_is_flagged_by_the_parallax_threshold(synthetic):
    scene = synthetic.two_view(np.random.default_rng(10), baseline=0.05, noise_deg=0.01)
    assert estimate_essential(scene.bearings_cam1, scene.bearings_cam2, min_parallax_deg=1.0).degenerate
    result = estimate_essential(scene.bearings_cam1, scene.bearings_cam2, min_parallax_deg=0.05)
    assert not result.degenerate and 0.05 < result.parallax_deg < 1.0
    assert rotation_angle_deg(scene.R, result.R) < 0.1


def test_same_seed_same_result(synthetic):
    scene = synthetic.two_view(np.random.default_rng(11), noise_deg=0.05, outlier_ratio=0.4)
    first = estimate_essential(scene.bearings_cam1, scene.bearings_cam2, rng=5)
    again = estimate_essential(scene.bearings_cam1, scene.bearings_cam2, rng=np.random.default_rng(5))
    np.testing.assert_array_equal(first.R, again.R)
    np.testing.assert_array_equal(first.t, again.t)
    np.testing.assert_array_equal(first.inliers, again.inliers)
    assert first.iterations == again.iterations


def test_epipolar_error_is_zero_on_truth_and_large_on_outliers(synthetic):
    scene = synthetic.two_view(np.random.default_rng(12), outlier_ratio=0.3)
    E = essential_from_pose(scene.R, scene.t)
    errors = epipolar_error_rad(E, scene.bearings_cam1, scene.bearings_cam2)
    assert np.all(errors[~scene.outliers] < 1e-12)
    assert np.median(errors[scene.outliers]) > np.radians(5.0)


def test_refinement_jacobian_matches_finite_differences(synthetic):
    rng = np.random.default_rng(13)
    scene = synthetic.two_view(rng, count=20, noise_deg=1.0)
    state = (scene.R, scene.t, tangent_basis(scene.t))
    b1, b2 = scene.bearings_cam1.T, scene.bearings_cam2.T
    _, jacobian = epipolar_residuals(state, b1, b2)
    numeric = np.zeros_like(jacobian)
    step = 1e-7
    for k in range(5):
        delta = np.zeros(5)
        delta[k] = step
        plus = epipolar_residuals(retract_relative(state, delta), b1, b2)[0]
        minus = epipolar_residuals(retract_relative(state, -delta), b1, b2)[0]
        numeric[..., k] = (plus - minus) / (2 * step)
    np.testing.assert_allclose(jacobian, numeric, atol=1e-7)


@pytest.mark.filterwarnings("error")
def test_degenerate_input_fails_softly(synthetic):
    """Identical bearings in both views: no essential matrix, a rotation (identity) is all there is."""
    bearings = synthetic.random_directions(np.random.default_rng(14), 30)
    result = estimate_essential(bearings, bearings)
    assert result.degenerate and result.inliers.all()
    np.testing.assert_allclose(result.R, np.eye(3), atol=1e-12)
    np.testing.assert_array_equal(result.t, np.zeros(3))


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="at least 5"):
        estimate_essential(np.eye(3), np.eye(3))
    with pytest.raises(ValueError, match="same shape"):
        estimate_essential(np.ones((6, 3)), np.ones((7, 3)))
    with pytest.raises(ValueError, match="finite"):
        estimate_essential(np.full((6, 3), np.nan), np.ones((6, 3)))
    with pytest.raises(ValueError, match="non-zero"):
        estimate_essential(np.zeros((6, 3)), np.ones((6, 3)))
