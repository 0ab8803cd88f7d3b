"""Fixtures for the eval tests: the shared real data (skipped when absent) and synthetic trajectories."""

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from evo.core import lie_algebra as lie
from evo.core.trajectory import PoseTrajectory3D
from evo.tools import file_interface

SHARED_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The ``../shared/data`` folder next to the project; the test is skipped when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared data folder {SHARED_DATA} is absent")
    return SHARED_DATA


def trajectory(
    positions: np.ndarray, times: np.ndarray, yaw_deg: np.ndarray | None = None
) -> PoseTrajectory3D:
    """Trajectory through ``positions`` [N, 3] (m) at ``times`` [N] (s), heading ``yaw_deg`` [N] about z."""
    yaw = np.zeros(len(times)) if yaw_deg is None else np.deg2rad(yaw_deg)
    poses = [
        lie.se3(lie.so3_exp(np.array([0.0, 0.0, angle])), p) for angle, p in zip(yaw, positions, strict=True)
    ]
    return PoseTrajectory3D(poses_se3=poses, timestamps=np.asarray(times, dtype=float))


@pytest.fixture
def make_trajectory() -> Callable[..., PoseTrajectory3D]:
    """The ``trajectory(positions, times, yaw_deg=None)`` builder."""
    return trajectory


@pytest.fixture
def curved_trajectory() -> PoseTrajectory3D:
    """A 3-D curve (not planar, so Umeyama is well posed): 200 poses at 10 Hz, yaw turning."""
    t = np.arange(200) * 0.1
    positions = np.column_stack([2.0 * t, 3.0 * np.sin(0.3 * t), 0.5 * np.cos(0.2 * t) + 0.05 * t**1.5])
    return trajectory(positions, t, yaw_deg=5.0 * t)


@pytest.fixture
def write_file(tmp_path: Path) -> Callable[[str, str], Path]:
    """Write ``text`` to ``tmp_path / name`` and return the path."""

    def write(name: str, text: str) -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return write


@pytest.fixture
def write_trajectory(tmp_path: Path) -> Callable[[str, PoseTrajectory3D], Path]:
    """Write a trajectory as TUM to ``tmp_path / name`` and return the path; evo's writer, whose 18
    digits keep the metric tests' exact answers exact (eval.trajectory_io writes 9 decimals)."""

    def write(name: str, traj: PoseTrajectory3D) -> Path:
        path = tmp_path / name
        file_interface.write_tum_trajectory_file(str(path), traj)
        return path

    return write
