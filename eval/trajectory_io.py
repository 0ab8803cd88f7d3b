"""Read and write trajectory files: the one TUM / KITTI implementation of the project.

Both `eval` (as evo ``PoseTrajectory3D`` objects) and `semvo` (as 4x4 ``T_world_cam`` arrays:
ground truth, run folders, the simulator) read and write through this module. Two formats are
read, recognised by the number of columns of the first data line:

- TUM (8 columns): ``t tx ty tz qx qy qz qw``, one ``T_world_cam`` per line, ``t`` in seconds.
- KITTI (12 columns): the first three rows of ``T_world_cam`` flattened row-major, no time.
  The line index (0, 1, 2, ...) becomes the timestamp, so two KITTI files are matched by index;
  times of a KITTI trajectory are therefore in frames, not seconds.

Values are separated by spaces (commas are read as spaces). Blank lines and lines starting with
``#`` are skipped. Every problem of a file read raises ``EvalError`` naming the file and, for a
malformed line, its line number (1-based, counting every line of the file). TUM files are written
as ``t tx ty tz qx qy qz qw``: ``t`` as Python's ``repr`` (it reads back exactly), the rest with 9
decimals; evo reads them.
"""

from enum import Enum
from pathlib import Path

import numpy as np
from evo.core.trajectory import PoseTrajectory3D
from scipy.spatial.transform import Rotation

from eval.errors import EvalError
from eval.files import write_text_atomically

FORMAT_KEY = "format"
"""Key of ``PoseTrajectory3D.meta`` that holds the ``TrajectoryFormat`` a trajectory was read from."""

ROTATION_TOLERANCE = 1e-2
"""Largest |R^T R - I| entry (and |det R - 1|) accepted for a KITTI rotation before projecting it."""


class TrajectoryFormat(Enum):
    """Trajectory file layouts, by their number of columns."""

    TUM = 8
    KITTI = 12


def has_timestamps(traj: PoseTrajectory3D) -> bool:
    """True when the trajectory's timestamps are times (TUM), False when they are indices (KITTI)."""
    return traj.meta.get(FORMAT_KEY) is not TrajectoryFormat.KITTI


def read_trajectory(path: str | Path) -> PoseTrajectory3D:
    """Read a TUM or KITTI trajectory file (format auto-detected by the column count).

    Returns a ``PoseTrajectory3D`` with ``N`` poses (``positions_xyz`` [N, 3] in metres,
    ``timestamps`` [N] in seconds for TUM or frame indices for KITTI) and
    ``meta[FORMAT_KEY]`` set to the detected ``TrajectoryFormat``. KITTI rotations are projected
    onto SO(3) (nearest rotation, by SVD), since such files store them with only 6 to 9 digits.
    """
    path = Path(path)
    fmt, line_numbers, values = _read_table(path, None)
    if fmt is TrajectoryFormat.TUM:
        return _tum_trajectory(path, line_numbers, values)
    return _kitti_trajectory(path, line_numbers, values)


def read_poses(path: str | Path, fmt: TrajectoryFormat | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Timestamps [N] and poses ``T_world_cam`` [N, 4, 4] of a trajectory file, with the checks of
    :func:`read_trajectory`; ``fmt`` None: TUM or KITTI by the column count, else that format only.

    TUM: timestamps in seconds, quaternions normalised. KITTI: timestamps are the line indices
    0..N-1, matrices as stored (within ``ROTATION_TOLERANCE`` of a rotation, not projected).
    """
    path = Path(path)
    fmt, line_numbers, values = _read_table(path, fmt)
    poses = np.tile(np.eye(4), (len(values), 1, 1))
    if fmt is TrajectoryFormat.KITTI:
        for number, row, pose in zip(line_numbers, values, poses, strict=True):
            pose[:3, :] = row.reshape(3, 4)
            _check_rotation(path, number, pose[:3, :3])
        return np.arange(len(values), dtype=np.float64), poses
    quat_xyzw = _tum_quaternions_xyzw(path, line_numbers, values)
    poses[:, :3, :3] = Rotation.from_quat(quat_xyzw).as_matrix()
    poses[:, :3, 3] = values[:, 1:4]
    return values[:, 0].copy(), poses


def format_tum_line(timestamp: float, T_world_cam: np.ndarray) -> str:
    """One TUM line (no newline) of a 4x4 ``T_world_cam``; ``t`` keeps full precision (repr)."""
    x, y, z, w = Rotation.from_matrix(T_world_cam[:3, :3]).as_quat()
    tx, ty, tz = T_world_cam[:3, 3]
    return f"{float(timestamp)!r} {tx:.9f} {ty:.9f} {tz:.9f} {x:.9f} {y:.9f} {z:.9f} {w:.9f}"


def write_tum(path: str | Path, timestamps: np.ndarray, poses_T_world_cam: np.ndarray) -> None:
    """Write timestamps [N] (s) and poses ``T_world_cam`` [N, 4, 4] as a TUM file, one
    :func:`format_tum_line` each, replacing the file in one step (``write_text_atomically``); an
    ``OSError`` naming the file when the file system refuses."""
    timestamps = np.asarray(timestamps, dtype=np.float64).reshape(-1)
    poses_T_world_cam = np.asarray(poses_T_world_cam, dtype=np.float64).reshape(-1, 4, 4)
    pairs = zip(timestamps, poses_T_world_cam, strict=True)
    lines = [format_tum_line(t, T_world_cam) for t, T_world_cam in pairs]
    write_text_atomically(path, "\n".join(lines) + ("\n" if lines else ""))


def _read_table(path: Path, fmt: TrajectoryFormat | None) -> tuple[TrajectoryFormat, list[int], np.ndarray]:
    """The file's format (detected, or checked against ``fmt``), its data lines' 1-based numbers
    and their values [N, columns]."""
    line_numbers, rows = _read_rows(path)
    detected = _detect_format(path, line_numbers, rows)
    if fmt is not None and detected is not fmt:
        raise EvalError(
            f"{path}, line {line_numbers[0]}: expected {fmt.value} numbers ({fmt.name}), "
            f"found {detected.value}"
        )
    return detected, line_numbers, np.array(rows)


def _read_rows(path: Path) -> tuple[list[int], list[list[float]]]:
    """Numbers of each data line, with the 1-based line numbers they came from."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError as error:
        raise EvalError(f"{path}: trajectory file not found") from error
    except IsADirectoryError as error:
        raise EvalError(f"{path}: is a folder, expected a trajectory file") from error
    except (OSError, UnicodeDecodeError) as error:
        raise EvalError(f"{path}: cannot read the trajectory file: {error}") from error
    line_numbers, rows = [], []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        try:
            row = [float(field) for field in stripped.replace(",", " ").split()]
        except ValueError as error:
            raise EvalError(f"{path}, line {number}: not a number: {error}") from error
        if not np.all(np.isfinite(row)):
            raise EvalError(f"{path}, line {number}: contains nan or inf")
        line_numbers.append(number)
        rows.append(row)
    if not rows:
        raise EvalError(f"{path}: no poses (the file is empty or holds only comments)")
    return line_numbers, rows


def _detect_format(path: Path, line_numbers: list[int], rows: list[list[float]]) -> TrajectoryFormat:
    """The format given by the first data line's column count; every line must have that count."""
    try:
        fmt = TrajectoryFormat(len(rows[0]))
    except ValueError as error:
        raise EvalError(
            f"{path}, line {line_numbers[0]}: expected 8 (TUM) or 12 (KITTI) numbers, found {len(rows[0])}"
        ) from error
    for number, row in zip(line_numbers, rows, strict=True):
        if len(row) != fmt.value:
            raise EvalError(
                f"{path}, line {number}: expected {fmt.value} numbers like the first line "
                f"({fmt.name}), found {len(row)}"
            )
    return fmt


def _tum_trajectory(path: Path, line_numbers: list[int], values: np.ndarray) -> PoseTrajectory3D:
    """Trajectory from TUM rows [N, 8]."""
    quat_xyzw = _tum_quaternions_xyzw(path, line_numbers, values)
    return PoseTrajectory3D(
        positions_xyz=values[:, 1:4],
        orientations_quat_wxyz=np.roll(quat_xyzw, 1, axis=1),
        timestamps=values[:, 0],
        meta={FORMAT_KEY: TrajectoryFormat.TUM},
        name=str(path),
    )


def _tum_quaternions_xyzw(path: Path, line_numbers: list[int], values: np.ndarray) -> np.ndarray:
    """Unit quaternions [N, 4] (x, y, z, w) of TUM rows [N, 8]; timestamps must increase strictly,
    quaternions be non-zero."""
    stamps, quat_xyzw = values[:, 0], values[:, 4:8]
    not_increasing = np.flatnonzero(np.diff(stamps) <= 0)
    if not_increasing.size:
        index = not_increasing[0] + 1
        raise EvalError(
            f"{path}, line {line_numbers[index]}: timestamp {float(stamps[index])} does not increase "
            f"(previous {float(stamps[index - 1])})"
        )
    norms = np.linalg.norm(quat_xyzw, axis=1)
    zero = np.flatnonzero(norms < 1e-6)
    if zero.size:
        raise EvalError(f"{path}, line {line_numbers[zero[0]]}: quaternion qx qy qz qw is zero")
    return quat_xyzw / norms[:, None]


def _kitti_trajectory(path: Path, line_numbers: list[int], values: np.ndarray) -> PoseTrajectory3D:
    """Trajectory from KITTI rows [N, 12]; timestamps are the pose indices 0..N-1."""
    poses = []
    for number, row in zip(line_numbers, values, strict=True):
        pose = np.eye(4)
        pose[:3, :] = row.reshape(3, 4)
        pose[:3, :3] = _nearest_rotation(path, number, pose[:3, :3])
        poses.append(pose)
    return PoseTrajectory3D(
        poses_se3=poses,
        timestamps=np.arange(len(poses), dtype=float),
        meta={FORMAT_KEY: TrajectoryFormat.KITTI},
        name=str(path),
    )


def _nearest_rotation(path: Path, number: int, matrix: np.ndarray) -> np.ndarray:
    """The rotation nearest to ``matrix`` [3, 3]; ``EvalError`` if it is not nearly one already."""
    _check_rotation(path, number, matrix)
    u, _, vt = np.linalg.svd(matrix)
    return u @ vt


def _check_rotation(path: Path, number: int, matrix: np.ndarray) -> None:
    """``EvalError`` unless ``matrix`` [3, 3] is within ``ROTATION_TOLERANCE`` of a rotation."""
    orthogonality = np.max(np.abs(matrix.T @ matrix - np.eye(3)))
    determinant = np.linalg.det(matrix)
    if orthogonality > ROTATION_TOLERANCE or abs(determinant - 1.0) > ROTATION_TOLERANCE:
        raise EvalError(
            f"{path}, line {number}: the 3x3 block is not a rotation matrix "
            f"(max |R^T R - I| = {orthogonality:.3g}, det = {determinant:.6g})"
        )
