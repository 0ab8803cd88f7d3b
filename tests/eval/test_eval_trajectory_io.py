"""Reading and writing TUM and KITTI trajectory files, and the errors for bad files."""

from pathlib import Path

import numpy as np
import pytest
from evo.core import lie_algebra as lie
from evo.core.trajectory import PosePath3D, PoseTrajectory3D
from evo.tools import file_interface

from eval.errors import EvalError
from eval.trajectory_io import TrajectoryFormat, has_timestamps, read_poses, read_trajectory, write_tum

TUM_LINE = "1.0 0 0 0 0 0 0 1\n"


def write_curve(path: Path, traj: PoseTrajectory3D) -> None:
    write_tum(path, traj.timestamps, np.stack(traj.poses_se3))


def test_tum_round_trip(tmp_path: Path, curved_trajectory) -> None:
    path = tmp_path / "traj.txt"
    write_curve(path, curved_trajectory)
    read = read_trajectory(path)
    assert read.meta["format"] is TrajectoryFormat.TUM and has_timestamps(read)
    np.testing.assert_array_equal(read.timestamps, curved_trajectory.timestamps)
    np.testing.assert_allclose(read.positions_xyz, curved_trajectory.positions_xyz, atol=1e-9)
    np.testing.assert_allclose(np.stack(read.poses_se3), np.stack(curved_trajectory.poses_se3), atol=1e-8)


def test_written_times_read_back_exactly_and_evo_reads_the_file(tmp_path: Path, curved_trajectory) -> None:
    path = tmp_path / "traj.txt"
    times = 1.7e9 + np.cumsum(np.random.default_rng(0).uniform(0.05, 0.15, curved_trajectory.num_poses))
    write_tum(path, times, np.stack(curved_trajectory.poses_se3))
    timestamps, poses = read_poses(path)
    np.testing.assert_array_equal(timestamps, times)
    np.testing.assert_allclose(poses, np.stack(curved_trajectory.poses_se3), atol=1e-8)
    by_evo = file_interface.read_tum_trajectory_file(str(path))
    np.testing.assert_allclose(by_evo.positions_xyz, curved_trajectory.positions_xyz, atol=1e-9)
    np.testing.assert_allclose(np.stack(by_evo.poses_se3), poses, atol=1e-8)


def test_read_poses_keeps_kitti_matrices_as_stored(tmp_path: Path, curved_trajectory) -> None:
    path = tmp_path / "poses.txt"
    file_interface.write_kitti_poses_file(str(path), PosePath3D(poses_se3=curved_trajectory.poses_se3))
    timestamps, poses = read_poses(path, TrajectoryFormat.KITTI)
    np.testing.assert_array_equal(timestamps, np.arange(curved_trajectory.num_poses))
    np.testing.assert_array_equal(poses[:, :3, :], np.loadtxt(path).reshape(-1, 3, 4))
    with pytest.raises(EvalError, match=r"line 1: expected 8 numbers \(TUM\), found 12"):
        read_poses(path, TrajectoryFormat.TUM)


def test_kitti_round_trip_uses_indices_as_times(tmp_path: Path, curved_trajectory) -> None:
    path = tmp_path / "poses.txt"
    file_interface.write_kitti_poses_file(str(path), PosePath3D(poses_se3=curved_trajectory.poses_se3))
    read = read_trajectory(path)
    assert read.meta["format"] is TrajectoryFormat.KITTI and not has_timestamps(read)
    np.testing.assert_array_equal(read.timestamps, np.arange(curved_trajectory.num_poses))
    np.testing.assert_allclose(np.stack(read.poses_se3), np.stack(curved_trajectory.poses_se3), atol=1e-12)


def test_comments_and_blank_lines_are_skipped(write_file) -> None:
    path = write_file("traj.txt", "# t x y z qx qy qz qw\n\n" + TUM_LINE + "  \n2.0 1 2 3 0 0 0 2\n")
    read = read_trajectory(path)
    np.testing.assert_array_equal(read.timestamps, [1.0, 2.0])
    np.testing.assert_array_equal(read.positions_xyz[1], [1, 2, 3])
    np.testing.assert_allclose(read.orientations_quat_wxyz[1], [1, 0, 0, 0])


def test_slightly_off_kitti_rotation_is_projected_onto_so3(write_file) -> None:
    rotation = lie.so3_exp(np.array([0.1, -0.2, 0.3])) * 1.0001
    row = np.hstack([rotation, [[1.0], [2.0], [3.0]]]).ravel()
    read = read_trajectory(write_file("poses.txt", " ".join(f"{v:.9f}" for v in row) + "\n"))
    assert lie.is_so3(read.poses_se3[0][:3, :3])
    np.testing.assert_allclose(read.poses_se3[0][:3, :3], rotation / 1.0001, atol=1e-8)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", "no poses"),
        ("# only a comment\n", "no poses"),
        ("1 2 3 4 5\n", "line 1: expected 8 (TUM) or 12 (KITTI) numbers, found 5"),
        (TUM_LINE + "2.0 0 0 0 0 0 1\n", "line 2: expected 8 numbers like the first line (TUM), found 7"),
        (
            "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0\n",
            "line 2: expected 12 numbers like the first line (KITTI), found 3",
        ),
        ("# header\n" + TUM_LINE + "2.0 0 0 zero 0 0 0 1\n", "line 3: not a number"),
        (TUM_LINE + "2.0 0 nan 0 0 0 0 1\n", "line 2: contains nan or inf"),
        (TUM_LINE + TUM_LINE, "line 2: timestamp 1.0 does not increase"),
        (TUM_LINE + "2.0 0 0 0 0 0 0 0\n", "line 2: quaternion qx qy qz qw is zero"),
        (
            "1 0 0 0 0 1 0 0 0 0 1 0\n2 0 0 0 0 1 0 0 0 0 1 0\n",
            "line 2: the 3x3 block is not a rotation matrix",
        ),
    ],
)
def test_bad_file_raises_eval_error_naming_file_and_line(write_file, text: str, expected: str) -> None:
    path = write_file("bad.txt", text)
    with pytest.raises(EvalError) as error:
        read_trajectory(path)
    assert str(error.value).startswith(str(path))
    assert expected in str(error.value)


def test_missing_file_and_folder_raise_eval_error(tmp_path: Path) -> None:
    with pytest.raises(EvalError, match="not found") as error:
        read_trajectory(tmp_path / "missing.txt")
    assert str(tmp_path / "missing.txt") in str(error.value)
    with pytest.raises(EvalError, match="is a folder"):
        read_trajectory(tmp_path)


def test_comma_separated_values_are_read(write_file) -> None:
    read = read_trajectory(write_file("traj.txt", "1.0,1,2,3,0,0,0,1\n2.0, 1, 2, 4, 0, 0, 0, 1\n"))
    np.testing.assert_array_equal(read.positions_xyz, [[1, 2, 3], [1, 2, 4]])


def test_write_into_missing_folder_raises_os_error(tmp_path: Path, curved_trajectory) -> None:
    with pytest.raises(FileNotFoundError, match="traj.txt"):
        write_curve(tmp_path / "no" / "traj.txt", curved_trajectory)
