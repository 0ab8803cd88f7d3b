"""A tiny EuRoC / TUM-VI folder converted into a sequence (semvo.io.euroc): ns stamps, the
sensor.yaml camera, ground truth moved from the body to the camera by T_BS."""

import cv2
import numpy as np
import pytest
from bag_factory import frame_image, pinhole_calib
from scipy.spatial.transform import Rotation

from semvo.camera import PinholeCamera
from semvo.errors import SequenceError
from semvo.io import Sequence
from semvo.io.euroc import euroc_to_sequence
from semvo.io.stamps import pose_matrix

T0_NS = 1_403_636_579_763_555_584  # EuRoC MH_01's first frame
STEP_NS = 50_000_000  # 20 Hz
FRAMES = 4
# the camera 5 cm to the body's right, turned 90 deg about z
T_BODY_CAM = pose_matrix((0.05, 0, 0), Rotation.from_euler("z", 90, degrees=True).as_quat())


def _sensor_yaml(distortion: str = "radial-tangential") -> str:
    T_BS = ", ".join(f"{float(v)!r}" for v in T_BODY_CAM.ravel())
    return ("%YAML:1.0\nsensor_type: camera\ncomment: VI-Sensor cam0\n"
            f"T_BS:\n  cols: 4\n  rows: 4\n  data: [{T_BS}]\nrate_hz: 20\nresolution: [96, 72]\n"
            "camera_model: pinhole\nintrinsics: [60.0, 61.0, 47.5, 35.5]\n"
            f"distortion_model: {distortion}\ndistortion_coefficients: [-0.28, 0.07, 0.0002, 0.00002]\n")


def make_euroc(root, stamps_ns=None, distortion="radial-tangential", groundtruth=True):
    """root/mav0 with cam0 (frames at 20 Hz) and ground truth at 200 Hz: the body moves along x at
    1 m/s and turns about z at 10 deg/s."""
    stamps_ns = [T0_NS + i * STEP_NS for i in range(FRAMES)] if stamps_ns is None else stamps_ns
    cam = root / "mav0" / "cam0"
    (cam / "data").mkdir(parents=True)
    lines = ["#timestamp [ns],filename"]
    for i, stamp_ns in enumerate(stamps_ns):
        cv2.imwrite(str(cam / "data" / f"{stamp_ns}.png"), frame_image(i)[:, :, 0])
        lines.append(f"{stamp_ns},{stamp_ns}.png")
    (cam / "data.csv").write_text("\n".join(lines) + "\n")
    (cam / "sensor.yaml").write_text(_sensor_yaml(distortion))
    if groundtruth:
        gt = root / "mav0" / "state_groundtruth_estimate0"
        gt.mkdir()
        rows = ["#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], "
                "q_RS_z [], v_RS_R_x [m s^-1], ..."]
        for k in range(-2, 10 * FRAMES):
            t_ns = T0_NS + k * STEP_NS // 10
            seconds = (t_ns - T0_NS) / 1e9
            x, y, z, w = map(float, Rotation.from_euler("z", 10 * seconds, degrees=True).as_quat())
            rows.append(f"{t_ns},{seconds!r},0.0,1.0,{w!r},{x!r},{y!r},{z!r},0,0,0,0,0,0,0,0,0")
        (gt / "data.csv").write_text("\n".join(rows) + "\n")
    return root


def test_an_euroc_run_becomes_a_sequence_with_the_cameras_ground_truth(tmp_path):
    root = make_euroc(tmp_path / "MH_01")
    assert euroc_to_sequence(root, tmp_path / "seq") == FRAMES
    sequence = Sequence(tmp_path / "seq")
    # int / int rounds once: the nearest double to the nanosecond stamp
    np.testing.assert_array_equal(sequence.timestamps, [(T0_NS + i * STEP_NS) / 10**9 for i in range(FRAMES)])
    np.testing.assert_array_equal(sequence.frame(3).image, frame_image(3)[:, :, 0])
    assert isinstance(sequence.camera, PinholeCamera) and sequence.camera.width == 96
    assert sequence.camera.fy == 61.0 and sequence.camera.distortion[0] == -0.28
    truth = sequence.groundtruth
    assert len(truth) == FRAMES
    for i, T_world_cam in enumerate(truth.poses_T_world_cam):
        seconds = i * STEP_NS / 1e9
        q_world_body = Rotation.from_euler("z", 10 * seconds, degrees=True).as_quat()
        T_world_body = pose_matrix((seconds, 0, 1), q_world_body)
        np.testing.assert_allclose(T_world_cam, T_world_body @ T_BODY_CAM, atol=1e-6)


def test_the_mav0_folder_itself_and_frame_selection(tmp_path):
    root = make_euroc(tmp_path / "run")
    assert euroc_to_sequence(root / "mav0", tmp_path / "seq", every=2, max_frames=1, link=False) == 1
    assert not (tmp_path / "seq" / "images" / "000000.png").is_symlink()


def test_stamps_that_do_not_increase_are_skipped(tmp_path, caplog):
    stamps = [T0_NS, T0_NS + STEP_NS, T0_NS + STEP_NS, T0_NS + 3 * STEP_NS]
    root = make_euroc(tmp_path / "run", stamps_ns=stamps, groundtruth=False)
    (root / "mav0" / "cam0" / "data.csv").write_text(
        "#timestamp [ns],filename\n" + "".join(f"{s},{s}.png\n" for s in stamps))
    assert euroc_to_sequence(root, tmp_path / "seq") == 3
    assert "data.csv: frame 2 has a duplicate timestamp" in caplog.text


def test_a_fisheye_sensor_yaml_needs_a_calibration(tmp_path):
    root = make_euroc(tmp_path / "tumvi", distortion="equidistant")
    with pytest.raises(SequenceError, match=r"sensor.yaml: camera model 'pinhole' with distortion "
                                            r"'equidistant' is not one semvo reads from sensor.yaml: give"):
        euroc_to_sequence(root, tmp_path / "seq")
    assert euroc_to_sequence(root, tmp_path / "seq", calibration_path=pinhole_calib(tmp_path / "c.yaml")) == 4
    assert Sequence(tmp_path / "seq").groundtruth is not None


def test_bad_euroc_folders_name_the_file(tmp_path):
    root = make_euroc(tmp_path / "run")
    (root / "mav0" / "cam0" / "data.csv").unlink()
    with pytest.raises(SequenceError, match=r"cam0/data.csv: the camera's frame list data.csv not found"):
        euroc_to_sequence(root, tmp_path / "seq")
    with pytest.raises(SequenceError, match="not an EuRoC / TUM-VI folder"):
        euroc_to_sequence(tmp_path / "seq", tmp_path / "x")
    root = make_euroc(tmp_path / "run2")
    (root / "mav0" / "cam0" / "sensor.yaml").write_text("T_BS: {data: [1, 0, 0]}\n")
    with pytest.raises(SequenceError, match=r"sensor.yaml: T_BS must hold 16 numbers"):
        euroc_to_sequence(root, tmp_path / "seq", calibration_path=pinhole_calib(tmp_path / "c.yaml"))
