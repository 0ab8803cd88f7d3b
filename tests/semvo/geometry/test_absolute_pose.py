"""Absolute pose on bearings: P3P exactness (rays beyond 90 deg), RANSAC, prior, refinement, determinism."""

import numpy as np
import pytest

from semvo.geometry import (
    compose,
    estimate_absolute_pose,
    make_transform,
    p3p,
    refine_absolute_pose,
    rotation_angle_deg,
    so3_exp,
)
from semvo.geometry.absolute_pose import retract_pose, tangent_residuals
from semvo.geometry.sphere import tangent_basis


def _pose_errors(T_true, T_estimate):
    """(rotation error in degrees, camera-centre error in metres)."""
    position_error = np.linalg.norm(T_true[:3, 3] - T_estimate[:3, 3])
    return rotation_angle_deg(T_true[:3, :3], T_estimate[:3, :3]), position_error


def test_p3p_is_exact_for_random_configurations(synthetic):
    rng = np.random.default_rng(0)
    beyond_90 = 0
    for _ in range(300):
        scene = synthetic.posed_view(rng, count=3)
        beyond_90 += np.sum(scene.bearings_cam[:, 2] < 0.0)
        candidates = p3p(scene.bearings_cam, scene.points_world)
        assert 1 <= len(candidates) <= 4
        errors = [max(_pose_errors(scene.T_world_cam, T)) for T in candidates]
        assert min(errors) < 1e-6
    assert beyond_90 > 300


def test_p3p_with_all_rays_behind_the_image_plane(synthetic):
    rng = np.random.default_rng(1)
    for _ in range(50):
        T_world_cam = make_transform(synthetic.random_rotation(rng), rng.normal(size=3))
        directions = synthetic.random_directions(rng, 50)
        bearings = directions[directions[:, 2] < -0.2][:3]  # 100+ deg from the optical axis
        points_cam = bearings * rng.uniform(5.0, 20.0, size=(3, 1))
        points_world = points_cam @ T_world_cam[:3, :3].T + T_world_cam[:3, 3]
        errors = [max(_pose_errors(T_world_cam, T)) for T in p3p(bearings, points_world)]
        assert min(errors) < 1e-6


@pytest.mark.parametrize("seed", [2, 3, 4, 5])
def test_ransac_with_outliers_and_noise(synthetic, seed):
    scene = synthetic.posed_view(np.random.default_rng(seed), count=300, noise_deg=0.05, outlier_ratio=0.3)
    result = estimate_absolute_pose(scene.bearings_cam, scene.points_world, rng=seed)
    rotation_error, position_error = _pose_errors(scene.T_world_cam, result.T_world_cam)
    assert rotation_error < 0.1 and position_error < 0.01
    assert np.mean(result.inliers[~scene.outliers]) > 0.95
    assert np.mean(~scene.outliers[result.inliers]) > 0.99


def test_prior_pose_shortens_ransac(synthetic):
    scene = synthetic.posed_view(np.random.default_rng(6), count=300, noise_deg=0.05, outlier_ratio=0.3)
    bearings, points = scene.bearings_cam, scene.points_world
    without = estimate_absolute_pose(bearings, points, rng=0)
    offset = make_transform(so3_exp(np.radians([0.5, -0.3, 0.2])), [0.05, -0.03, 0.02])
    prior = compose(scene.T_world_cam, offset)  # a motion-model prediction a bit off the truth
    with_prior = estimate_absolute_pose(bearings, points, rng=0, T_world_cam_prior=prior)
    assert with_prior.iterations < without.iterations
    rotation_error, position_error = _pose_errors(scene.T_world_cam, with_prior.T_world_cam)
    assert rotation_error < 0.1 and position_error < 0.01


def test_same_seed_same_result(synthetic):
    scene = synthetic.posed_view(np.random.default_rng(7), noise_deg=0.05, outlier_ratio=0.5)
    first = estimate_absolute_pose(scene.bearings_cam, scene.points_world, rng=3)
    again = estimate_absolute_pose(scene.bearings_cam, scene.points_world, rng=np.random.default_rng(3))
    np.testing.assert_array_equal(first.T_world_cam, again.T_world_cam)
    np.testing.assert_array_equal(first.inliers, again.inliers)
    assert first.iterations == again.iterations


def test_refinement_converges_from_a_perturbed_pose(synthetic):
    scene = synthetic.posed_view(np.random.default_rng(8), count=100)
    start = compose(scene.T_world_cam, make_transform(so3_exp([0.02, -0.01, 0.03]), [0.2, -0.1, 0.1]))
    refined = refine_absolute_pose(scene.bearings_cam, scene.points_world, start, max_iterations=20)
    rotation_error, position_error = _pose_errors(scene.T_world_cam, refined)
    assert rotation_error < 1e-8 and position_error < 1e-8


def test_refinement_jacobian_matches_finite_differences(synthetic):
    rng = np.random.default_rng(9)
    bearings = synthetic.random_directions(rng, 15)
    points = rng.normal(scale=5.0, size=(15, 3))
    state = (synthetic.random_rotation(rng), rng.normal(size=3))
    basis = tangent_basis(bearings)
    _, jacobian = tangent_residuals(state, bearings, basis, points)
    numeric = np.zeros_like(jacobian)
    step = 1e-7
    for k in range(6):
        delta = np.zeros(6)
        delta[k] = step
        plus = tangent_residuals(retract_pose(state, delta), bearings, basis, points)[0]
        minus = tangent_residuals(retract_pose(state, -delta), bearings, basis, points)[0]
        numeric[..., k] = (plus - minus) / (2 * step)
    np.testing.assert_allclose(jacobian, numeric, atol=1e-7)


@pytest.mark.filterwarnings("error")
def test_degenerate_input_fails_softly(synthetic):
    bearings = synthetic.random_directions(np.random.default_rng(10), 30)
    assert len(p3p(bearings[:3], np.zeros((3, 3)))) == 0
    result = estimate_absolute_pose(bearings, np.ones((30, 3)))  # every point at the same place
    assert not result.inliers.any()
    np.testing.assert_array_equal(result.T_world_cam, np.eye(4))


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="at least 3"):
        estimate_absolute_pose(np.eye(3)[:2], np.eye(3)[:2])
    with pytest.raises(ValueError, match="finite"):
        estimate_absolute_pose(np.full((4, 3), np.inf), np.ones((4, 3)))
