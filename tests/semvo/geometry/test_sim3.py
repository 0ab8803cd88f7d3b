"""Similarity transforms and vector angles: round trips against plain matrix algebra."""

import numpy as np
import pytest

from semvo.geometry import Sim3, angle_between_deg, angle_between_rad, make_transform, so3_exp


def test_sim3_maps_poses_and_inverts():
    sim3_a_b = Sim3(2.5, so3_exp(np.array([0.3, -0.1, 0.7])), np.array([1.0, -2.0, 0.5]))
    T_b_cam = make_transform(so3_exp(np.array([-0.2, 0.4, 0.1])), np.array([0.3, 0.2, -1.0]))
    T_a_cam = sim3_a_b.apply_pose(T_b_cam)
    np.testing.assert_allclose(T_a_cam[:3, :3], sim3_a_b.R @ T_b_cam[:3, :3], atol=1e-12)
    np.testing.assert_allclose(T_a_cam[:3, 3], 2.5 * sim3_a_b.R @ T_b_cam[:3, 3] + sim3_a_b.t, atol=1e-12)
    np.testing.assert_allclose(sim3_a_b.inverse().apply_pose(T_a_cam), T_b_cam, atol=1e-12)
    np.testing.assert_array_equal(Sim3.identity().apply_pose(T_b_cam), T_b_cam)


@pytest.mark.parametrize("angle_deg", [0.0, 1e-6, 30.0, 90.0, 179.9, 180.0])
def test_angle_between_in_degrees_and_radians(angle_deg):
    a = np.array([[1.0, 0.0, 0.0]])
    b = np.array([[np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg)), 0.0]])
    np.testing.assert_allclose(angle_between_deg(a, b), [angle_deg], atol=1e-9)
    np.testing.assert_array_equal(angle_between_deg(a, b), np.degrees(angle_between_rad(a, b)))
