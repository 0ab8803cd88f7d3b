"""`semvo convert` (and its aliases from-kitti, from-video) and `semvo info BAG` end to end on tiny
recordings (semvo.cli.convert, semvo.cli.info)."""

import cv2
import numpy as np
import pytest
from bag_factory import NS, BagWriter, bag_path, frame_image, pinhole_calib

from semvo.cli import main
from semvo.io import Sequence

STAMPS_NS = [1_700_000_000 * NS + i * NS // 10 for i in range(3)]


@pytest.fixture
def bag(tmp_path):
    path = bag_path(tmp_path, "ros1")
    with BagWriter(path, "ros1") as writer:
        for i, stamp_ns in enumerate(STAMPS_NS):
            writer.pose("/vicon/pose", stamp_ns, (i, 0, 0), (0, 0, 0, 1))
            writer.image("/camera/image_raw", stamp_ns, frame_image(i), "mono8")
            writer.compressed("/camera/compressed", stamp_ns, frame_image(i))
    return path


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_convert_a_bag(tmp_path, bag, capsys):
    out = tmp_path / "seq"
    args = ["-q", "convert", str(bag), str(out), "--topic", "/camera/image_raw", "--gt-topic", "/vicon/pose",
            "--calib", str(pinhole_calib(tmp_path / "calib.yaml"))]
    assert main(args) == 0
    assert f"wrote {out} (3 frames, 0.20 s, with ground truth)" in capsys.readouterr().out
    sequence = Sequence(out)
    np.testing.assert_array_equal(sequence.timestamps, [s / NS for s in STAMPS_NS])
    np.testing.assert_allclose(sequence.groundtruth.positions_xyz[:, 0], [0, 1, 2])


@pytest.mark.parametrize("options, message", [
    (["--topic", "/camera/image_raw"], "run.bag: a ROS bag carries no calibration: give the camera's with "
                                       "--calib CALIB"),
    (["--topic", "/cam", "--calib", "CALIB"],
     "run.bag: no topic /cam (image topics: /camera/compressed, /camera/image_raw)"),
    (["--calib", "CALIB"], "run.bag: choose the image topic with --topic (image topics: /camera/compressed, "
                           "/camera/image_raw)"),
    (["--topic", "/camera/image_raw", "--calib", "CALIB", "--rate", "10"],
     "run.bag: --rate applies to a video, not to a ROS bag"),
    (["--topic", "/camera/image_raw", "--calib", "CALIB", "--gt-topic", "/nope"],
     "run.bag: no topic /nope (pose topics: /vicon/pose)"),
])
def test_bad_bag_conversions_are_one_line_exit_1(tmp_path, bag, capsys, options, message):
    calib = str(pinhole_calib(tmp_path / "calib.yaml"))
    args = ["convert", str(bag), str(tmp_path / "seq"), *[calib if o == "CALIB" else o for o in options]]
    assert main(args) == 1
    assert message in _one_line_error(capsys)
    assert not (tmp_path / "seq").exists()


def test_info_lists_a_bags_image_and_pose_topics(bag, capsys):
    assert main(["info", str(bag)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["topic", "type", "messages", "rate", "(Hz)", "encoding"]
    assert lines[1].split() == ["/camera/compressed", "sensor_msgs/msg/CompressedImage", "3", "10.00", "jpeg"]
    assert lines[2].split() == ["/camera/image_raw", "sensor_msgs/msg/Image", "3", "10.00", "mono8"]
    assert lines[3].split() == ["/vicon/pose", "geometry_msgs/msg/PoseStamped", "3", "10.00", "-"]


def test_a_bag_given_to_run_without_a_calibration_asks_for_one(bag, capsys):
    assert main(["run", str(bag)]) == 1
    message = "run.bag: a ROS bag carries no calibration: give the camera's with --calib CALIB"
    assert message in _one_line_error(capsys)


def _kitti(root):
    (root / "image_0").mkdir(parents=True)
    for i in range(4):
        cv2.imwrite(str(root / "image_0" / f"{i:06d}.png"), frame_image(i)[:, :, 0])
    (root / "calib.txt").write_text("P0: 60 0 47.5 0 0 60 35.5 0 0 0 1 0\n")
    (root / "times.txt").write_text("".join(f"{0.1 * i:.6f}\n" for i in range(4)))
    (root / "poses.txt").write_text("".join(f"1 0 0 {i} 0 1 0 0 0 0 1 0\n" for i in range(4)))
    return root


@pytest.mark.parametrize("command", ["convert", "from-kitti"])
def test_kitti_through_convert_and_its_alias(tmp_path, capsys, command):
    kitti = _kitti(tmp_path / "kitti")
    assert main(["-q", command, str(kitti), str(tmp_path / "seq"), "--every", "2"]) == 0
    sequence = Sequence(tmp_path / "seq")
    np.testing.assert_allclose(sequence.timestamps, [0.0, 0.2])
    np.testing.assert_allclose(sequence.groundtruth.positions_xyz[:, 0], [0, 2])
    assert main(["convert", str(kitti), str(tmp_path / "seq2"), "--calib", "c.yaml"]) == 1
    error = _one_line_error(capsys)
    assert "--calib applies to a ROS bag or EuRoC / TUM-VI folder or video, not to a KITTI" in error


def test_a_source_of_no_known_kind_is_named(tmp_path, capsys):
    (tmp_path / "folder").mkdir()
    assert main(["convert", str(tmp_path / "folder"), str(tmp_path / "seq")]) == 1
    assert "folder: not a recording semvo converts" in _one_line_error(capsys)


@pytest.mark.parametrize("kind", ["ros1", "sqlite3", "mcap"])
def test_a_truncated_bag_is_one_line_naming_it(tmp_path, capsys, kind):
    """rosbags needs a bag's index (ROS 1), its database (sqlite3) or its summary (mcap) intact:
    a bag cut in half is refused whole, in one line."""
    path = bag_path(tmp_path, kind)
    with BagWriter(path, kind) as writer:
        for i in range(10):
            writer.image("/camera/image_raw", STAMPS_NS[0] + i * NS // 10, frame_image(i))
    storage = path if path.is_file() else next(p for p in path.iterdir() if p.suffix in (".db3", ".mcap"))
    storage.write_bytes(storage.read_bytes()[: storage.stat().st_size // 2])
    calib = str(pinhole_calib(tmp_path / "calib.yaml"))
    assert main(["-q", "convert", str(path), str(tmp_path / "seq"), "--calib", calib]) == 1
    assert f"{path}: cannot read the bag (" in _one_line_error(capsys)
