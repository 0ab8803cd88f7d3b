"""Recordings read as they come (semvo.io.recorded): ROS bags, EuRoC / TUM-VI folders and videos
streamed frame by frame through the same interface as a sequence folder (semvo.io.source)."""

import json
import shutil

import numpy as np
import pytest
import yaml
from bag_factory import NS, SAMPLE, BagWriter, bag_path, frame_image, pinhole_calib, sample_as_bag
from euroc_factory import FRAMES as EUROC_FRAMES
from euroc_factory import make_euroc

from semvo.camera import KannalaBrandtCamera, load_calibration
from semvo.cli import main
from semvo.config import make_config
from semvo.errors import SequenceError
from semvo.io import Sequence, read_trajectory
from semvo.io.euroc import euroc_to_sequence
from semvo.io.recorded import BagSource, EurocSource, RecordedSource, open_source
from semvo.runner import run_sequence

T0_NS = 1_700_000_000 * NS
STEP_NS = NS // 10
FRAMES = 5


def _bag(path, kind, gt_offset_ns=0):
    """FRAMES raw rgb8 images on /cam/image_raw at 10 Hz, a PoseStamped on /gt at 20 Hz moving
    along x at 1 m/s (shifted by `gt_offset_ns`), and a compressed topic /cam/compressed."""
    with BagWriter(path, kind) as bag:
        for k in range(2 * FRAMES + 1):
            t_ns = T0_NS + k * STEP_NS // 2 + gt_offset_ns
            bag.pose("/gt", t_ns, ((t_ns - T0_NS) / NS, 0, 0), (0, 0, 0, 1))
        for i in range(FRAMES):
            bag.image("/cam/image_raw", T0_NS + i * STEP_NS, frame_image(i))
            bag.compressed("/cam/compressed", T0_NS + i * STEP_NS, frame_image(i), ".png")
    return path


@pytest.mark.parametrize("kind", ["ros1", "sqlite3", "mcap"])
def test_a_bag_streams_its_frames_and_its_ground_truth_at_their_times(tmp_path, kind):
    source = BagSource(_bag(bag_path(tmp_path, kind), kind), pinhole_calib(tmp_path / "calib.yaml"),
                       "/cam/image_raw", gt_topic="/gt")
    assert len(source) == FRAMES
    frames = source.frames(start=1, stop=4)
    assert not isinstance(frames, list)  # a generator: one frame decoded at a time
    frames = list(frames)
    assert [frame.index for frame in frames] == [1, 2, 3]
    for frame in frames:
        assert frame.t == (T0_NS + frame.index * STEP_NS) / NS
        np.testing.assert_array_equal(frame.image, frame_image(frame.index))
    truth = read_trajectory(source.groundtruth_file(tmp_path))
    np.testing.assert_array_equal(truth.timestamps, [frame.t for frame in frames])
    np.testing.assert_allclose(truth.positions_xyz[:, 0], [0.1, 0.2, 0.3], atol=1e-9)
    assert source.origin()["topic"] == "/cam/image_raw" and source.origin()["kind"] == "ROS bag"


def test_ground_truth_on_another_clock_is_refused_by_name(tmp_path):
    bag = _bag(bag_path(tmp_path, "ros1"), "ros1", gt_offset_ns=1000 * NS)
    source = BagSource(bag, pinhole_calib(tmp_path / "calib.yaml"), "/cam/image_raw", gt_topic="/gt")
    list(source.frames())
    message = r"run.bag: the ground truth \(1700001000.0\.\..* covers no frame time"
    with pytest.raises(SequenceError, match=message):
        source.groundtruth_file(tmp_path)


@pytest.mark.parametrize("options, message", [
    ({"topic": "/cam/image_raw"},
     "run.bag: a ROS bag carries no calibration: give the camera's with --calib CALIB"),
    ({"topic": "/nope", "calib": "CALIB"},
     "run.bag: no topic /nope (image topics: /cam/compressed, /cam/image_raw)"),
    ({"calib": "CALIB"}, "run.bag: choose the image topic with --topic (image topics: /cam/compressed, "
                         "/cam/image_raw)"),
    ({"topic": "/gt", "calib": "CALIB"}, "run.bag: /gt is a geometry_msgs/msg/PoseStamped topic, not images"),
    ({"topic": "/cam/image_raw", "calib": "CALIB", "rate_hz": 10.0},
     "run.bag: --rate applies to videos, not to a ROS bag"),
    ({"topic": "/cam/image_raw", "calib": "SMALL"}, "run.bag /cam/image_raw message 0: image is 96x72, the "
                                                    "calibration"),
])
def test_bad_bag_input_names_the_bag_and_the_problem(tmp_path, options, message):
    bag = _bag(bag_path(tmp_path, "ros1"), "ros1")
    calibs = {"CALIB": pinhole_calib(tmp_path / "calib.yaml"),
              "SMALL": pinhole_calib(tmp_path / "small.yaml", 64, 48)}
    options = {key: calibs.get(value, value) for key, value in options.items()}
    with pytest.raises(SequenceError) as error:
        open_source(bag, **options)
    assert message in str(error.value) and "\n" not in str(error.value)


def test_a_sequence_folder_takes_no_recording_options(tmp_path):
    with pytest.raises(SequenceError, match="sample: --topic applies to ROS bags, not to a sequence folder"):
        open_source(SAMPLE, topic="/cam")
    assert isinstance(open_source(SAMPLE), Sequence)


def test_an_euroc_folder_streams_what_its_conversion_writes(tmp_path):
    root = make_euroc(tmp_path / "MH_01")
    source = open_source(root)
    assert isinstance(source, EurocSource) and len(source) == EUROC_FRAMES
    frames = list(source.frames())
    euroc_to_sequence(root, tmp_path / "seq")
    sequence = Sequence(tmp_path / "seq")
    np.testing.assert_array_equal([frame.t for frame in frames], sequence.timestamps)
    for frame in frames:
        np.testing.assert_array_equal(frame.image, sequence.read_image(frame.index))
    truth = read_trajectory(source.groundtruth_file(tmp_path))
    np.testing.assert_allclose(truth.poses_T_world_cam, sequence.groundtruth.poses_T_world_cam, atol=1e-12)


def test_a_tum_vi_folder_runs_with_its_own_fisheye_calibration(tmp_path):
    source = open_source(make_euroc(tmp_path / "tumvi", distortion="equidistant"))
    assert isinstance(source.camera, KannalaBrandtCamera) and source.groundtruth is not None
    assert source.origin()["calibration"].endswith("mav0/cam0/sensor.yaml")


def test_an_euroc_folder_without_its_frame_list_is_refused(tmp_path):
    root = make_euroc(tmp_path / "MH_01")
    (root / "mav0" / "cam0" / "data.csv").unlink()
    with pytest.raises(SequenceError, match="cam0/data.csv: the camera's frame list data.csv not found"):
        open_source(root)


def test_a_calibration_without_annulus_gets_the_one_a_sequence_estimates(tmp_path):
    calibration = yaml.safe_load((SAMPLE / "calib.yaml").read_text())
    del calibration["annulus"]
    (tmp_path / "calib.yaml").write_text(yaml.safe_dump(calibration))
    sequence_dir = tmp_path / "seq"
    shutil.copytree(SAMPLE, sequence_dir, ignore=shutil.ignore_patterns("calib.yaml", "semantics"))
    shutil.copy(tmp_path / "calib.yaml", sequence_dir / "calib.yaml")
    sample_as_bag(tmp_path / "bag")
    source = open_source(tmp_path / "bag", calib=tmp_path / "calib.yaml")
    assert source.camera.annulus == Sequence(sequence_dir).camera.annulus
    assert source.camera.annulus is not None and "estimated r = " in source.notes[0]


@pytest.mark.slow
def test_semvo_run_on_the_sample_as_an_euroc_folder_gives_the_samples_trajectory(tmp_path):
    frames = 15
    cam = tmp_path / "sample_euroc" / "mav0" / "cam0"
    (cam / "data").mkdir(parents=True)
    sample = Sequence(SAMPLE)
    lines = ["#timestamp [ns],filename"]
    for index in range(frames):
        stamp_ns = round(float(sample.timestamps[index]) * NS)
        shutil.copy(sample.image_paths[index], cam / "data" / f"{stamp_ns}.jpg")
        lines.append(f"{stamp_ns},{stamp_ns}.jpg")
    (cam / "data.csv").write_text("\n".join(lines) + "\n")
    options = ["-q", "--semantics", "none", "--max-frames", str(frames)]
    assert main(["run", str(SAMPLE), "--out", str(tmp_path / "sequence_run"), *options]) == 0
    assert main(["run", str(tmp_path / "sample_euroc"), "--calib", str(SAMPLE / "calib.yaml"),
                 "--out", str(tmp_path / "euroc_run"), *options]) == 0
    trajectory = (tmp_path / "euroc_run" / "trajectory.txt").read_bytes()
    assert trajectory == (tmp_path / "sequence_run" / "trajectory.txt").read_bytes()
    summary = json.loads((tmp_path / "euroc_run" / "summary.json").read_text())
    assert summary["source"]["kind"] == "EuRoC / TUM-VI folder"


class _StreamOfUnknownLength(RecordedSource):
    """The sample's first 8 frames from a stream whose container gives no frame count (as some
    videos do)."""

    kind = "stream"

    def __init__(self):
        self._sample = Sequence(SAMPLE)
        super().__init__(SAMPLE, load_calibration(SAMPLE / "calib.yaml"), None)

    def __len__(self) -> int:
        return 0

    def _images(self):
        for index in range(8):
            yield float(self._sample.timestamps[index]), self._sample.read_image(index), f"frame {index}"


def test_a_run_reads_a_stream_to_its_end_whatever_length_it_announces(tmp_path):
    summary = run_sequence(_StreamOfUnknownLength(), make_config(), tmp_path / "run", quiet=True)
    assert summary["frames"] == 8 and summary["source"]["kind"] == "stream"
