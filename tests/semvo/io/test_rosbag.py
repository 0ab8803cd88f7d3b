"""ROS 1 and ROS 2 (sqlite3, mcap) bags written with rosbags' writers, converted into sequences
(semvo.io.rosbag, semvo.io.convert.bag_to_sequence) and read back by semvo.io.Sequence."""

import logging

import cv2
import numpy as np
import pytest
from bag_factory import NS, BagWriter, bag_path, frame_image, pinhole_calib
from rosbags.rosbag1 import Reader as Ros1Reader
from rosbags.rosbag1 import ReaderError as Ros1ReaderError
from rosbags.rosbag1 import Writer as Ros1Writer
from scipy.spatial.transform import Rotation

from semvo.cli import main
from semvo.errors import SequenceError
from semvo.io import Sequence
from semvo.io.convert import bag_to_sequence
from semvo.io.recorded import BagSource
from semvo.io.rosbag import Bag

KINDS = ["ros1", "sqlite3", "mcap"]
T0_NS = 1_700_000_000 * NS + 123_456_789  # an epoch time with nanoseconds
STEP_NS = NS // 10
FRAMES = 4


def _stamp(i: int) -> int:
    return T0_NS + i * STEP_NS


def _write(path, kind, encoding="rgb8", compressed=False, stamps=None, groundtruth=True):
    """FRAMES images on /cam/image_raw (or /cam/compressed), ground truth at 20 Hz on /gt
    (PoseStamped: x = 1 m/s, yaw 10 deg/s) and /odom (Odometry), a static /tf."""
    stamps = [_stamp(i) for i in range(FRAMES)] if stamps is None else stamps
    with BagWriter(path, kind) as bag:
        if groundtruth:
            for k in range(2 * FRAMES + 2):
                t_ns = T0_NS - STEP_NS // 2 + k * STEP_NS // 2
                seconds = (t_ns - T0_NS) / NS
                q = Rotation.from_euler("z", 10 * seconds, degrees=True).as_quat()
                bag.pose("/gt", t_ns, (seconds, 0, 0), q)
                bag.odometry("/odom", t_ns, (seconds, 0, 0), q)
                bag.tf("/tf", t_ns, [("map", "base", (0, 0, 0), (0, 0, 0, 1)),
                                     ("world", "cam", (seconds, 2, 0), q)])
        for i, stamp_ns in enumerate(stamps):
            if compressed:
                bag.compressed("/cam/compressed", stamp_ns, frame_image(i), ".png")
            else:
                bag.image("/cam/image_raw", stamp_ns, frame_image(i), encoding, log_ns=_stamp(i))
    return path


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("compressed", [False, True], ids=["raw", "compressed"])
def test_a_bag_becomes_a_sequence_with_its_stamps_and_ground_truth(tmp_path, kind, compressed):
    bag = _write(bag_path(tmp_path, kind), kind, compressed=compressed)
    topic = "/cam/compressed" if compressed else "/cam/image_raw"
    out = tmp_path / "seq"
    written = bag_to_sequence(bag, out, pinhole_calib(tmp_path / "calib.yaml"), topic=topic, gt_topic="/gt")
    assert written == FRAMES
    sequence = Sequence(out)
    np.testing.assert_array_equal(sequence.timestamps, [_stamp(i) / NS for i in range(FRAMES)])
    for i in range(FRAMES):
        np.testing.assert_array_equal(sequence.frame(i).image, frame_image(i))  # PNG either way: lossless
    truth = sequence.groundtruth
    np.testing.assert_array_equal(truth.timestamps, sequence.timestamps)
    seconds = (np.arange(FRAMES) * STEP_NS) / NS
    np.testing.assert_allclose(truth.positions_xyz[:, 0], seconds, atol=1e-6)
    yaw = Rotation.from_matrix(truth.poses_T_world_cam[:, :3, :3]).as_euler("zyx", degrees=True)[:, 0]
    np.testing.assert_allclose(yaw, 10 * seconds, atol=1e-5)


@pytest.mark.parametrize("encoding", ["mono8", "mono16", "bgr8"])
def test_raw_encodings_are_decoded(tmp_path, encoding):
    bag = _write(bag_path(tmp_path, "ros1"), "ros1", encoding=encoding, groundtruth=False)
    bag_to_sequence(bag, tmp_path / "seq", pinhole_calib(tmp_path / "calib.yaml"))
    image = Sequence(tmp_path / "seq").frame(2).image
    expected = frame_image(2) if encoding == "bgr8" else frame_image(2)[:, :, 0]
    np.testing.assert_array_equal(image, expected)  # mono16 = 257 x grey: its high byte is the grey


def test_a_jpeg_topic_is_written_as_its_own_jpeg_files(tmp_path):
    with BagWriter(bag_path(tmp_path, "mcap"), "mcap") as bag:
        for i in range(2):
            bag.compressed("/cam/compressed", _stamp(i), frame_image(i), ".jpg")
    bag_to_sequence(bag_path(tmp_path, "mcap"), tmp_path / "seq", pinhole_calib(tmp_path / "calib.yaml"))
    ok, encoded = cv2.imencode(".jpg", cv2.cvtColor(frame_image(1), cv2.COLOR_RGB2BGR))
    assert (tmp_path / "seq" / "images" / "000001.jpg").read_bytes() == encoded.tobytes()


def test_odometry_and_tf_ground_truth(tmp_path):
    bag = _write(bag_path(tmp_path, "sqlite3"), "sqlite3")
    calib = pinhole_calib(tmp_path / "calib.yaml")
    bag_to_sequence(bag, tmp_path / "odom", calib, gt_topic="/odom")
    bag_to_sequence(bag, tmp_path / "tf", calib, gt_topic="/tf", gt_frames=("world", "cam"))
    odom, tf = Sequence(tmp_path / "odom").groundtruth, Sequence(tmp_path / "tf").groundtruth
    np.testing.assert_allclose(odom.positions_xyz[:, 0], np.arange(FRAMES) / 10, atol=1e-6)
    np.testing.assert_allclose(tf.positions_xyz[:, 1], 2.0)  # the world -> cam transform, not map -> base
    with pytest.raises(SequenceError, match="name the two frames with --gt-frames"):
        bag_to_sequence(bag, tmp_path / "x", calib, gt_topic="/tf")
    with pytest.raises(SequenceError, match=r"no pose from world to base on /tf"):
        bag_to_sequence(bag, tmp_path / "y", calib, gt_topic="/tf", gt_frames=("world", "base"))


def test_frames_outside_the_ground_truth_have_none(tmp_path, caplog):
    """Ground truth from the second frame on, with a 0.3 s hole around the last frame."""
    path = bag_path(tmp_path, "ros1")
    with BagWriter(path, "ros1") as bag:
        for t_ns in (_stamp(1), _stamp(2), _stamp(2) + STEP_NS // 2, _stamp(3) + 2 * STEP_NS):
            bag.pose("/gt", t_ns, ((t_ns - T0_NS) / NS, 0, 0), (0, 0, 0, 1))
        for i in range(FRAMES):
            bag.image("/cam/image_raw", _stamp(i), frame_image(i))
    with caplog.at_level(logging.INFO):
        bag_to_sequence(path, tmp_path / "seq", pinhole_calib(tmp_path / "calib.yaml"), gt_topic="/gt")
    truth = Sequence(tmp_path / "seq").groundtruth
    np.testing.assert_array_equal(truth.timestamps, [_stamp(1) / NS, _stamp(2) / NS])
    assert "2 of 4 frames lie outside the ground truth" in caplog.text
    bag_to_sequence(path, tmp_path / "wide", pinhole_calib(tmp_path / "calib.yaml"), gt_topic="/gt",
                    max_gap_s=0.3)
    assert len(Sequence(tmp_path / "wide").groundtruth) == 3


def test_stamps_that_go_back_or_repeat_are_skipped_with_their_index(tmp_path, caplog):
    stamps = [_stamp(0), _stamp(1), _stamp(1), _stamp(0), _stamp(2)]
    bag = _write(bag_path(tmp_path, "mcap"), "mcap", stamps=stamps, groundtruth=False)
    with caplog.at_level(logging.WARNING):
        assert bag_to_sequence(bag, tmp_path / "seq", pinhole_calib(tmp_path / "calib.yaml")) == 3
    assert "/cam/image_raw: frame 2 has a duplicate timestamp" in caplog.text
    assert "/cam/image_raw: frame 3 has an earlier timestamp" in caplog.text
    sequence = Sequence(tmp_path / "seq")
    np.testing.assert_array_equal(sequence.timestamps, [_stamp(i) / NS for i in range(3)])
    np.testing.assert_array_equal(sequence.frame(2).image, frame_image(4))


def test_every_and_max_frames(tmp_path):
    bag = _write(bag_path(tmp_path, "ros1"), "ros1", groundtruth=False)
    assert bag_to_sequence(bag, tmp_path / "seq", pinhole_calib(tmp_path / "calib.yaml"), every=2,
                           max_frames=1) == 1
    assert bag_to_sequence(bag, tmp_path / "seq2", pinhole_calib(tmp_path / "calib.yaml"), every=2) == 2
    np.testing.assert_array_equal(Sequence(tmp_path / "seq2").timestamps, [_stamp(0) / NS, _stamp(2) / NS])


def test_an_interrupted_conversion_leaves_a_valid_prefix(tmp_path, monkeypatch):
    """Interrupted after the 3rd image is on disk but before its times.txt line: 2 frames remain."""
    bag = _write(bag_path(tmp_path, "sqlite3"), "sqlite3")
    written = []
    imwrite = cv2.imwrite

    def write_then_interrupt(path, image, *args):
        done = imwrite(path, image, *args)
        written.append(path)
        if len(written) == 3:
            raise KeyboardInterrupt
        return done

    monkeypatch.setattr(cv2, "imwrite", write_then_interrupt)  # as a Ctrl-C would come
    with pytest.raises(KeyboardInterrupt):
        bag_to_sequence(bag, tmp_path / "seq", pinhole_calib(tmp_path / "calib.yaml"), gt_topic="/gt")
    sequence = Sequence(tmp_path / "seq")
    assert len(sequence) == 2 and len(sequence.groundtruth) == 2


def test_bad_bags_name_the_problem(tmp_path):
    calib = pinhole_calib(tmp_path / "calib.yaml")
    bag = _write(bag_path(tmp_path, "ros1"), "ros1")
    with pytest.raises(SequenceError, match=r"run.bag: no topic /camera \(image topics: /cam/image_raw\)"):
        bag_to_sequence(bag, tmp_path / "a", calib, topic="/camera")
    with pytest.raises(SequenceError, match=r"/gt is a geometry_msgs/msg/PoseStamped topic, not images"):
        bag_to_sequence(bag, tmp_path / "b", calib, topic="/gt")
    with pytest.raises(SequenceError, match=r"image is 96x72, the calibration is for 64x48"):
        bag_to_sequence(bag, tmp_path / "c", pinhole_calib(tmp_path / "small.yaml", 64, 48))
    assert not (tmp_path / "c").exists()
    (tmp_path / "empty").mkdir()
    with pytest.raises(SequenceError, match=r"image is 96x72"):
        bag_to_sequence(bag, tmp_path / "empty", pinhole_calib(tmp_path / "small.yaml", 64, 48))
    assert not any((tmp_path / "empty").iterdir())  # left as it was found
    other = _write(tmp_path / "yuv.bag", "ros1", encoding="yuv422", groundtruth=False)
    with pytest.raises(SequenceError, match=r"message 0: image encoding 'yuv422' is not supported"):
        bag_to_sequence(other, tmp_path / "d", calib)
    (tmp_path / "junk.bag").write_bytes(b"not a bag at all")
    with pytest.raises(SequenceError, match=r"junk.bag: cannot read the bag"):
        Bag(tmp_path / "junk.bag")


def test_two_image_topics_need_a_choice(tmp_path):
    path = bag_path(tmp_path, "mcap")
    with BagWriter(path, "mcap") as bag:
        bag.image("/left", _stamp(0), frame_image(0))
        bag.image("/right", _stamp(0), frame_image(0))
    with pytest.raises(SequenceError, match=r"with --topic \(image topics: /left, /right\)"):
        bag_to_sequence(path, tmp_path / "seq", pinhole_calib(tmp_path / "calib.yaml"))


def _long_ros1_bag(path, frames=20, compression=None):
    """`frames` images on /cam/image_raw and poses on /gt at 10 Hz, in chunks of about 2 images
    (`compression`: 'bz2' or 'lz4' chunks, default none)."""
    writer = BagWriter(path, "ros1")
    writer.writer.chunk_threshold = 40_000  # ROS's default is 768 KB: several chunks here
    if compression is not None:
        writer.writer.set_compression(Ros1Writer.CompressionFormat[compression.upper()])
    with writer as bag:
        for i in range(frames):
            bag.image("/cam/image_raw", _stamp(i), frame_image(i))
            bag.pose("/gt", _stamp(i), (i, 0, 0), (0, 0, 0, 1))
    return path


@pytest.mark.parametrize("kept_share", [0.33, 0.999])
def test_a_ros1_bag_cut_short_gives_the_frames_before_the_cut(tmp_path, caplog, kept_share):
    """A recording that stopped midway has no index (ROS writes it last): the frames whose
    records are whole are read, from a cut inside a chunk too, and one warning says where
    reading stopped."""
    data = _long_ros1_bag(tmp_path / "whole.bag").read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: int(len(data) * kept_share)])
    with pytest.raises(Ros1ReaderError):  # the indexed reader refuses it
        Ros1Reader(cut).open()
    with caplog.at_level(logging.WARNING):
        written = bag_to_sequence(cut, tmp_path / "seq", pinhole_calib(tmp_path / "calib.yaml"),
                                  gt_topic="/gt")
    expected = 6 if kept_share < 0.5 else 20  # 20 KB a frame: the 6 whole ones of the first 142 KB
    assert written == expected
    sequence = Sequence(tmp_path / "seq")
    for i in range(written):
        np.testing.assert_array_equal(sequence.frame(i).image, frame_image(i))
    assert len(sequence.groundtruth) == written
    stops = [r.getMessage() for r in caplog.records if "reading stopped" in r.getMessage()]
    assert len(stops) == 1 and stops[0].startswith(f"{cut}: the bag is damaged (the bag ends inside a record")
    assert (f"reading stopped after message {written - 1} of /cam/image_raw "
            f"(t = {_stamp(written - 1) / NS!r} s); the {written} message(s) before are used") in stops[0]


@pytest.mark.parametrize("compression", [None, "bz2", "lz4"])
def test_semvo_info_and_run_read_a_bag_cut_short(tmp_path, capsys, compression):
    data = _long_ros1_bag(tmp_path / "whole.bag", compression=compression).read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) // 2])
    assert main(["info", str(cut)]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()]
    assert rows[1][:2] == ["/cam/image_raw", "sensor_msgs/msg/Image"]
    whole = int(rows[1][2])
    assert 0 < whole < 20
    source = BagSource(cut, pinhole_calib(tmp_path / "calib.yaml"), gt_topic="/gt")
    assert [frame.index for frame in source.frames()] == list(range(whole))
