"""A tiny EuRoC / TUM-VI folder converted into a sequence (semvo.io.euroc): ns stamps, the
sensor.yaml camera, ground truth moved from the body to the camera by T_BS."""

import numpy as np
import pytest
from bag_factory import frame_image, pinhole_calib
from euroc_factory import FRAMES, STEP_NS, T0_NS, T_BODY_CAM, make_euroc
from scipy.spatial.transform import Rotation

from semvo.camera import KannalaBrandtCamera, PinholeCamera
from semvo.errors import SequenceError
from semvo.io import Sequence
from semvo.io.euroc import euroc_to_sequence
from semvo.io.stamps import pose_matrix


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


def test_a_tum_vi_fisheye_sensor_yaml_is_read_as_kannala_brandt(tmp_path):
    root = make_euroc(tmp_path / "tumvi", distortion="equidistant")
    assert euroc_to_sequence(root, tmp_path / "seq") == 4
    camera = Sequence(tmp_path / "seq").camera
    assert isinstance(camera, KannalaBrandtCamera)
    np.testing.assert_allclose(camera.distortion, [-0.28, 0.07, 0.0002, 0.00002])


def test_a_sensor_yaml_of_another_model_needs_a_calibration(tmp_path):
    root = make_euroc(tmp_path / "run", distortion="fov")
    with pytest.raises(SequenceError, match=r"sensor.yaml: camera model 'pinhole' with distortion "
                                            r"'fov' is not one semvo reads .*--calib CALIB"):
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
