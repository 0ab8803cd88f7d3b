"""semvo's Trajectory: reading ground truth through eval.trajectory_io, errors naming file and line."""

import numpy as np
import pytest

from eval.errors import EvalError
from eval.trajectory_io import write_tum
from semvo.io import Trajectory, read_trajectory


def test_read_trajectory_gives_the_written_poses(tmp_path):
    poses = np.tile(np.eye(4), (3, 1, 1))
    poses[:, :3, 3] = [[0.0, 0.0, 0.0], [1.0, 2.0, 3.0], [1.5, 2.0, 3.0]]
    write_tum(tmp_path / "t.txt", [0.5, 0.6, 0.7], poses)
    trajectory = read_trajectory(tmp_path / "t.txt")
    np.testing.assert_array_equal(trajectory.timestamps, [0.5, 0.6, 0.7])
    np.testing.assert_array_equal(trajectory.poses_T_world_cam, poses)


def test_read_trajectory_wants_tum_unless_told(tmp_path):
    (tmp_path / "k.txt").write_text("1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 5 0 1 0 0 0 0 1 0\n")
    with pytest.raises(EvalError, match=r"k.txt, line 1: expected 8 numbers \(TUM\), found 12"):
        read_trajectory(tmp_path / "k.txt")
    kitti = read_trajectory(tmp_path / "k.txt", fmt=None)
    np.testing.assert_array_equal(kitti.timestamps, [0.0, 1.0])
    assert kitti.path_length() == pytest.approx(5.0)


def test_path_length():
    poses = np.tile(np.eye(4), (3, 1, 1))
    poses[1, :3, 3] = [3, 4, 0]
    poses[2, :3, 3] = [3, 4, 2]
    assert Trajectory([0, 1, 2], poses).path_length() == pytest.approx(7.0)
