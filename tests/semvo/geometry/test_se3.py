"""SE(3) / SO(3) helpers: round trips, edge angles, frame composition."""

import numpy as np
import pytest

from semvo.geometry import (
    compose,
    invert_transform,
    kabsch_rotation,
    make_transform,
    nearest_rotation,
    relative_transform,
    rotation_angle_deg,
    skew,
    so3_exp,
    so3_log,
    transform_points,
)


def test_skew_is_the_cross_product():
    rng = np.random.default_rng(0)
    v, w = rng.normal(size=(2, 10, 3))
    np.testing.assert_allclose(skew(v) @ w[..., None], np.cross(v, w)[..., None], atol=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-5, 0.3, 2.0, np.pi - 1e-3, np.pi - 1e-7, np.pi])
def test_exp_log_round_trip(angle):
    rng = np.random.default_rng(1)
    axes = rng.normal(size=(20, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    rotvecs = axes * angle
    R = so3_exp(rotvecs)
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    logs = so3_log(R)
    if angle < np.pi - 1e-6:
        np.testing.assert_allclose(logs, rotvecs, atol=1e-9)
    np.testing.assert_allclose(so3_exp(logs), R, atol=1e-9)  # at pi, +axis and -axis are the same rotation


@pytest.mark.parametrize("angle", [0.0, 1e-9, 5e-5, 2e-4, 0.3, 2.0, np.pi])
def test_exp_of_one_vector_matches_the_batched_exp(angle):
    """so3_exp of a [3] vector takes a scalar path; it must agree with the batched one."""
    rng = np.random.default_rng(2)
    axes = rng.normal(size=(10, 3))
    rotvecs = axes / np.linalg.norm(axes, axis=1, keepdims=True) * angle
    for rotvec, batched in zip(rotvecs, so3_exp(rotvecs), strict=True):
        np.testing.assert_allclose(so3_exp(rotvec), batched, atol=1e-15, rtol=0)


def test_exp_matches_scipy():
    from scipy.spatial.transform import Rotation

    rotvec = np.array([0.3, -1.2, 0.7])
    np.testing.assert_allclose(so3_exp(rotvec), Rotation.from_rotvec(rotvec).as_matrix(), atol=1e-14)


def test_transforms_compose_and_invert():
    rng = np.random.default_rng(2)
    T_a_b = make_transform(so3_exp(rng.normal(size=3)), rng.normal(size=3))
    T_b_c = make_transform(so3_exp(rng.normal(size=3)), rng.normal(size=3))
    points_c = rng.normal(size=(7, 3))
    points_b = transform_points(T_b_c, points_c)
    points_a = transform_points(T_a_b, points_b)
    np.testing.assert_allclose(transform_points(compose(T_a_b, T_b_c), points_c), points_a, atol=1e-12)
    np.testing.assert_allclose(compose(T_a_b, invert_transform(T_a_b)), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(transform_points(invert_transform(T_a_b), points_a), points_b, atol=1e-12)


def test_rotation_angle_and_kabsch():
    rng = np.random.default_rng(3)
    R = so3_exp(np.array([0.0, 0.0, np.radians(30.0)]))
    assert rotation_angle_deg(np.eye(3), R) == pytest.approx(30.0)
    src = rng.normal(size=(10, 3))
    np.testing.assert_allclose(kabsch_rotation(src, src @ R.T), R, atol=1e-12)
    weights = rng.uniform(0.5, 2.0, size=10)
    np.testing.assert_allclose(kabsch_rotation(src, src @ R.T, weights), R, atol=1e-12)


def test_nearest_rotation_repairs_a_drifted_rotation_and_keeps_a_proper_one():
    rng = np.random.default_rng(3)
    R = so3_exp(rng.normal(size=3))
    assert np.allclose(nearest_rotation(R), R, atol=1e-14)
    drifted = R + 1e-6 * rng.normal(size=(3, 3))
    repaired = nearest_rotation(drifted)
    assert np.abs(repaired.T @ repaired - np.eye(3)).max() < 1e-14
    assert np.linalg.det(repaired) > 0.0
    assert np.abs(repaired - R).max() < 1e-5
    # batched, and a reflection comes back as the closest proper rotation
    reflected = R @ np.diag([1.0, 1.0, -1.0])
    both = nearest_rotation(np.stack([drifted, reflected]))
    assert both.shape == (2, 3, 3) and np.all(np.linalg.det(both) > 0.0)


def test_relative_transform_is_inv_a_times_b():
    T_world_a = make_transform(so3_exp(np.array([0.1, 0.2, -0.3])), np.array([1.0, -2.0, 0.5]))
    T_world_b = make_transform(so3_exp(np.array([-0.4, 0.0, 0.9])), np.array([0.0, 3.0, 1.0]))
    expected = np.linalg.inv(T_world_a) @ T_world_b
    np.testing.assert_allclose(relative_transform(T_world_a, T_world_b), expected, atol=1e-12)
    T_a_b = relative_transform(T_world_a, T_world_b)
    np.testing.assert_allclose(compose(T_world_a, T_a_b), T_world_b, atol=1e-12)
