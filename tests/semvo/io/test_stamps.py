"""Ground truth at frame times (semvo.io.stamps): interpolation, its tolerance, no extrapolation;
stamps that do not increase are reported and skipped."""

import logging

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from semvo.io.stamps import StampFilter, interpolate_poses, ns_to_s, pose_matrix, sorted_samples
from semvo.io.trajectory import Trajectory


def _groundtruth() -> Trajectory:
    """Samples at 10.0, 10.1 (x 0 -> 1 m, yaw 0 -> 90 deg) and 10.5 s (a 0.4 s gap)."""
    yaw90 = Rotation.from_euler("z", 90, degrees=True).as_quat()
    poses = [pose_matrix((0, 0, 0), (0, 0, 0, 1)), pose_matrix((1, 0, 0), yaw90),
             pose_matrix((5, 0, 0), yaw90)]
    return Trajectory(np.array([10.0, 10.1, 10.5]), np.array(poses))


def test_positions_are_linear_and_rotations_slerped_between_close_samples():
    has_pose, poses = interpolate_poses(_groundtruth(), np.array([10.025, 10.05]))
    assert has_pose.all()
    np.testing.assert_allclose(poses[:, 0, 3], [0.25, 0.5], atol=1e-9)
    yaw = Rotation.from_matrix(poses[:, :3, :3]).as_euler("zyx", degrees=True)[:, 0]
    np.testing.assert_allclose(yaw, [22.5, 45.0], atol=1e-6)


def test_sample_times_give_the_samples_and_nothing_is_extrapolated():
    groundtruth = _groundtruth()
    times = np.array([9.99, 10.0, 10.1, 10.3, 10.5, 10.6])
    has_pose, poses = interpolate_poses(groundtruth, times, max_gap_s=0.1)
    # 9.99 and 10.6 lie outside the samples; 10.3 in a 0.4 s gap, over the 0.1 s limit
    assert has_pose.tolist() == [False, True, True, False, True, False]
    np.testing.assert_array_equal(poses[[1, 2, 4]], groundtruth.poses_T_world_cam)


def test_a_wider_tolerance_bridges_the_gap():
    has_pose, poses = interpolate_poses(_groundtruth(), np.array([10.3]), max_gap_s=0.5)
    assert has_pose.all()
    np.testing.assert_allclose(poses[0, :3, 3], [3.0, 0, 0], atol=1e-9)


def test_ground_truth_samples_are_sorted_and_a_repeated_stamp_kept_once(caplog):
    poses = np.array([pose_matrix((x, 0, 0), (0, 0, 0, 1)) for x in (2, 0, 1, 9)])
    with caplog.at_level(logging.WARNING):
        samples = sorted_samples(np.array([2.0, 0.0, 1.0, 1.0]), poses, "gt.csv")
    np.testing.assert_array_equal(samples.timestamps, [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(samples.positions_xyz[:, 0], [0, 1, 2])
    assert "gt.csv: 1 ground-truth sample(s) repeat a timestamp" in caplog.text


def test_stamps_that_do_not_increase_are_skipped_by_index(caplog):
    stamps = StampFilter("run.bag /cam")
    with caplog.at_level(logging.WARNING):
        kept = [stamps.accept(i, ns) for i, ns in enumerate([10, 20, 20, 15, 30])]
    assert kept == [True, True, False, False, True] and stamps.skipped == [2, 3]
    assert "run.bag /cam: frame 2 has a duplicate timestamp" in caplog.text
    assert "run.bag /cam: frame 3 has an earlier timestamp" in caplog.text


@pytest.mark.parametrize("stamp_ns, seconds", [(1_403_636_579_763_555_584, 1403636579.7635555),
                                               (5, 5e-9), (2_000_000_000, 2.0)])
def test_nanoseconds_become_seconds(stamp_ns, seconds):
    assert ns_to_s(stamp_ns) == pytest.approx(seconds, abs=1e-9, rel=0)
