"""Ground-truth-free motion statistics on trajectories with known derivatives."""

import numpy as np
import pytest

from eval import motion


def test_constant_velocity_has_no_velocity_spread_acceleration_or_jerk(make_trajectory) -> None:
    t = np.arange(50) * 0.1
    traj = make_trajectory(np.outer(t, [1.0, -2.0, 0.5]), t, yaw_deg=10.0 * t)
    np.testing.assert_allclose(motion.velocities(traj), np.tile([1.0, -2.0, 0.5], (49, 1)), atol=1e-12)
    np.testing.assert_allclose(motion.velocity_std_xyz(traj), [0.0, 0.0, 0.0], atol=1e-12)
    assert motion.speed_std(traj) == pytest.approx(0.0, abs=1e-12)
    assert motion.derivative_rms(traj, 2) == pytest.approx(0.0, abs=1e-9)
    assert motion.derivative_rms(traj, 3) == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(motion.angular_speeds_deg(traj), 10.0, rtol=1e-9)
    assert motion.angular_velocity_jitter_deg(traj) == pytest.approx(0.0, abs=1e-9)


def test_cubic_position_has_its_exact_jerk_and_acceleration(make_trajectory) -> None:
    """p(t) = c t^3: jerk 6 c everywhere; second differences are exact at the inner sample times."""
    c = np.array([0.2, -0.1, 0.05])
    t = np.arange(40) * 0.25
    traj = make_trajectory(np.outer(t**3, c), t)
    jerk_expected = 6.0 * np.linalg.norm(c)
    acc_expected = 6.0 * np.linalg.norm(c) * np.sqrt(np.mean(t[1:-1] ** 2))
    assert motion.derivative_rms(traj, 3) == pytest.approx(jerk_expected, rel=1e-9)
    assert motion.derivative_rms(traj, 2) == pytest.approx(acc_expected, rel=1e-9)


def test_alternating_speed_and_turn_rate_give_known_spreads(make_trajectory) -> None:
    """x speed alternates 1 and 3 m/s, turn rate 1 and 3 deg/s (dt = 1 s): both stds are 1."""
    steps = np.tile([1.0, 3.0], 10)
    t = np.arange(21, dtype=float)
    x = np.concatenate([[0.0], np.cumsum(steps)])
    traj = make_trajectory(np.column_stack([x, np.zeros(21), np.zeros(21)]), t, yaw_deg=x)
    np.testing.assert_allclose(motion.velocity_std_xyz(traj), [1.0, 0.0, 0.0], atol=1e-12)
    assert motion.speed_std(traj) == pytest.approx(1.0)
    assert motion.mean_speed(traj) == pytest.approx(2.0)
    assert motion.angular_velocity_jitter_deg(traj) == pytest.approx(1.0, rel=1e-9)


def test_velocity_error_std_is_spread_of_the_velocity_error_norm(make_trajectory) -> None:
    """The estimate's x velocity is off by 0 and 2 m/s in turn: |error| has mean 1 and std 1."""
    t = np.arange(21, dtype=float)
    gt_positions = np.outer(t, [1.0, 0.5, 0.0])
    offsets = np.concatenate([[0.0], np.cumsum(np.tile([0.0, 2.0], 10))])
    est_positions = gt_positions + np.outer(offsets, [1.0, 0.0, 0.0])
    gt, est = make_trajectory(gt_positions, t), make_trajectory(est_positions, t)
    assert motion.velocity_error_std(est, gt) == pytest.approx(1.0)
    assert motion.velocity_error_std(gt, gt) == pytest.approx(0.0)


def test_too_few_poses_give_none(make_trajectory) -> None:
    t = np.arange(3, dtype=float)
    traj = make_trajectory(np.outer(t, [1.0, 0.0, 0.0]), t)
    assert motion.velocity_std_xyz(traj) is not None
    assert motion.derivative_rms(traj, 2) is None
    assert motion.derivative_rms(traj, 3) is None
    two = make_trajectory(np.zeros((2, 3)), t[:2])
    assert motion.velocity_std_xyz(two) is None
    assert motion.speed_std(two) is None and motion.mean_speed(two) is None
    assert motion.angular_velocity_jitter_deg(two) is None
    assert motion.velocity_error_std(two, two) is None
