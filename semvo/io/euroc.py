"""EuRoC / ASL dataset folders (and TUM-VI, which keeps the same layout) as semvo sequences.

    run/mav0/
      cam0/data.csv          #timestamp [ns],filename
      cam0/data/*.png
      cam0/sensor.yaml       T_BS (camera -> body), resolution, intrinsics, distortion
      state_groundtruth_estimate0/data.csv   optional: timestamp [ns], p_RS_R xyz, q_RS wxyz, ...
      mocap0/data.csv        optional (TUM-VI): timestamp [ns], p_RS_R xyz, q_RS wxyz

The ground truth gives the body's pose in the world, T_world_body; with the camera's extrinsics
T_body_cam (`T_BS` of cam0/sensor.yaml) the sequence's ground truth is T_world_cam =
T_world_body @ T_body_cam.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from semvo.camera import Camera, camera_from_kalibr, load_calibration
from semvo.errors import CalibrationError, SequenceError
from semvo.io.images import read_image
from semvo.io.sequence_writer import SequenceWriter, check_new_folder, check_selection
from semvo.io.stamps import DEFAULT_MAX_GAP_S, StampFilter, ns_to_s, pose_matrix, sorted_samples
from semvo.io.trajectory import Trajectory
from semvo.yaml_io import parse_opencv_yaml

GROUNDTRUTH_FILES = ("state_groundtruth_estimate0/data.csv", "mocap0/data.csv")


def euroc_root(path: str | Path) -> Path | None:
    """The `mav0` folder of an EuRoC / TUM-VI run given as the run folder or as mav0 itself."""
    path = Path(path)
    if (path / "mav0").is_dir():
        return path / "mav0"
    if path.name == "mav0" and path.is_dir():
        return path
    return None


def read_sensor_yaml(path: Path) -> dict:
    """A sensor.yaml as a mapping (its OpenCV `%YAML:1.0` header, when there is one, dropped)."""
    if not path.is_file():
        raise SequenceError(f"{path}: sensor.yaml not found (it holds the camera's extrinsics T_BS)")
    try:
        data = parse_opencv_yaml(path.read_text())
    except ValueError as exc:
        raise SequenceError(f"{path}: {exc}") from None
    if not isinstance(data, dict):
        raise SequenceError(f"{path}: expected a mapping")
    return data


def T_body_cam_of(sensor: dict, path: Path) -> np.ndarray:
    """The camera-to-body transform T_BS [4, 4] of a sensor.yaml."""
    block = sensor.get("T_BS")
    values = block.get("data") if isinstance(block, dict) else block
    try:
        T = np.array(values, dtype=np.float64).reshape(4, 4)
    except (TypeError, ValueError):
        raise SequenceError(f"{path}: T_BS must hold 16 numbers (a 4x4 matrix, row by row)") from None
    if not np.allclose(T[3], [0, 0, 0, 1]) or not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-4):
        raise SequenceError(f"{path}: T_BS is not a rigid transform")
    return T


def camera_of(sensor: dict, path: Path) -> Camera:
    """The camera of a sensor.yaml: pinhole with radial-tangential distortion or none, or TUM-VI's
    equidistant fisheye (Kannala-Brandt)."""
    try:
        return camera_from_kalibr(sensor, str(path))
    except CalibrationError as exc:
        raise SequenceError(f"{exc}, or give one with --calib CALIB") from None


def _csv_rows(path: Path) -> list[tuple[int, list[str]]]:
    """(line number, fields) of each data line of a csv file ('#' lines are headers)."""
    rows = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        if line.strip() and not line.lstrip().startswith("#"):
            rows.append((number, [field.strip() for field in line.split(",")]))
    return rows


def read_groundtruth(path: Path, T_body_cam: np.ndarray) -> Trajectory:
    """T_world_cam samples (s) from a ground-truth csv of body poses (ns, p xyz, q wxyz)."""
    stamps, poses = [], []
    for number, fields in _csv_rows(path):
        try:
            stamp_ns = int(fields[0])
            p, q_wxyz = [float(v) for v in fields[1:4]], [float(v) for v in fields[4:8]]
        except (ValueError, IndexError):
            raise SequenceError(f"{path}:{number}: expected timestamp [ns], p x y z, q w x y z") from None
        if len(q_wxyz) < 4 or not np.isclose(np.linalg.norm(q_wxyz), 1.0, atol=1e-3):
            raise SequenceError(f"{path}:{number}: expected a unit quaternion w x y z in columns 5..8")
        stamps.append(ns_to_s(stamp_ns))
        poses.append(pose_matrix(p, q_wxyz[1:] + q_wxyz[:1]) @ T_body_cam)
    if not poses:
        raise SequenceError(f"{path}: no ground-truth samples")
    return sorted_samples(np.array(stamps), np.array(poses), str(path))


def euroc_to_sequence(
    folder: str | Path,
    out_dir: str | Path,
    calibration_path: str | Path | None = None,
    camera_name: str = "cam0",
    every: int = 1,
    max_frames: int | None = None,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
    link: bool = True,
    progress: Callable | None = None,
) -> int:
    """Write the EuRoC / TUM-VI run `folder` as the new (absent or empty) sequence `out_dir`.

    The camera is `calibration_path`'s, else the pinhole model of `camera_name`/sensor.yaml. Keeps
    every `every`-th frame, at most `max_frames`; images are symlinked (`link`) or copied. Frames
    whose stamps do not increase are reported and skipped. Returns the number of frames written.
    """
    check_selection(every, max_frames)
    root = euroc_root(folder)
    if root is None:
        raise SequenceError(f"{folder}: not an EuRoC / TUM-VI folder (no mav0/)")
    cam_dir = root / camera_name
    list_path = cam_dir / "data.csv"
    if not list_path.is_file():
        raise SequenceError(f"{list_path}: the camera's frame list data.csv not found")
    check_new_folder(Path(out_dir))
    sensor_path = cam_dir / "sensor.yaml"
    gt_path = next((root / name for name in GROUNDTRUTH_FILES if (root / name).is_file()), None)
    sensor = read_sensor_yaml(sensor_path) if (calibration_path is None or gt_path is not None) else {}
    camera = (load_calibration(calibration_path) if calibration_path is not None
              else camera_of(sensor, sensor_path))
    groundtruth = read_groundtruth(gt_path, T_body_cam_of(sensor, sensor_path)) if gt_path else None
    rows = _csv_rows(list_path)
    stamps = StampFilter(str(list_path))
    total = len(rows) if max_frames is None else min(len(rows), max_frames * every)
    with SequenceWriter(out_dir, camera, str(root.parent), groundtruth, max_gap_s) as writer:
        kept = 0
        for index, (number, fields) in enumerate(progress(rows, total) if progress else rows):
            try:
                stamp_ns, name = int(fields[0]), fields[1]
            except (ValueError, IndexError):
                raise SequenceError(f"{list_path}:{number}: expected timestamp [ns],filename") from None
            if not stamps.accept(index, stamp_ns):
                continue
            kept += 1
            if (kept - 1) % every:
                continue
            image_path = cam_dir / "data" / name
            if not image_path.is_file():
                raise SequenceError(f"{image_path}: image not found ({list_path.name} line {number})")
            if kept == 1:  # the dataset's frames share one size: the first one is checked
                writer.check_size(read_image(image_path).shape, str(image_path))
            writer.link_image(ns_to_s(stamp_ns), image_path, link=link)
            if max_frames is not None and len(writer.times_s) >= max_frames:
                break
    return len(writer.times_s)
