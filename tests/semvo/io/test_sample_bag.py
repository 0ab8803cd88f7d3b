"""The bundled sample written as a ROS 2 bag (mcap: its JPEG frames as CompressedImage messages,
its ground truth as PoseStamped), converted back: the same frames byte for byte, the same times,
the same ground truth, and the odometry's trajectory is the sample's own (its pinned hash); run
as it is (`semvo run BAG`): the same trajectory as the sample's run."""

import hashlib
import json

import numpy as np
import pytest
from bag_factory import SAMPLE, sample_as_bag

from semvo.config import make_config
from semvo.io import Sequence
from semvo.io.convert import bag_to_sequence
from semvo.runner import run_sequence

SAMPLE_NONE_SEED_0 = "8909c7c58d8051860af440e50cd85b8a8ed674c173966f36c1d749ee8a16df17"
"""sha256 of the sample's trajectory.txt without semantics, RANSAC seed 0 (test_trajectory_hashes.py)."""


@pytest.mark.slow
def test_the_sample_as_a_bag_gives_the_samples_trajectory(tmp_path):
    sample_as_bag(tmp_path / "sample_bag")
    out = tmp_path / "seq"
    bag_to_sequence(tmp_path / "sample_bag", out, SAMPLE / "calib.yaml", gt_topic="/groundtruth")
    sample, converted = Sequence(SAMPLE), Sequence(out)
    np.testing.assert_array_equal(converted.timestamps, sample.timestamps)
    for original, copy in zip(sample.image_paths, converted.image_paths, strict=True):
        assert copy.read_bytes() == original.read_bytes()
    np.testing.assert_allclose(converted.groundtruth.poses_T_world_cam, sample.groundtruth.poses_T_world_cam,
                               atol=1e-9)
    run_sequence(converted, make_config("default", {"seed": 0}), tmp_path / "run", quiet=True)
    trajectory = (tmp_path / "run" / "trajectory.txt").read_bytes()
    assert hashlib.sha256(trajectory).hexdigest() == SAMPLE_NONE_SEED_0


def test_semvo_run_on_the_sample_as_a_bag_gives_the_samples_trajectory(tmp_path):
    """`semvo run BAG` reads the bag as it is (no conversion): the trajectory file is the one of
    `semvo run sequences/sample` byte for byte, the run folder names the bag and its topics, and
    the run is evaluated against the ground-truth topic as the sample against its groundtruth.txt."""
    from semvo.cli import main

    bag = tmp_path / "sample_bag"
    sample_as_bag(bag)
    frames = ["--max-frames", "40", "--semantics", "none", "-q"]
    assert main(["run", str(SAMPLE), "--out", str(tmp_path / "sequence_run"), *frames]) == 0
    assert main(["run", str(bag), "--topic", "/pal/image/compressed", "--calib", str(SAMPLE / "calib.yaml"),
                 "--gt-topic", "/groundtruth", "--out", str(tmp_path / "bag_run"), *frames]) == 0
    sequence_run, bag_run = tmp_path / "sequence_run", tmp_path / "bag_run"
    assert (bag_run / "trajectory.txt").read_bytes() == (sequence_run / "trajectory.txt").read_bytes()
    summary = json.loads((bag_run / "summary.json").read_text())
    assert summary["source"] == {"kind": "ROS bag", "path": str(bag.resolve()),
                                 "topic": "/pal/image/compressed", "gt_topic": "/groundtruth",
                                 "calibration": str((SAMPLE / "calib.yaml").resolve())}
    assert f"{bag} (ROS bag, topic /pal/image/compressed" in (bag_run / "config.yaml").read_text()
    expected = json.loads((sequence_run / "summary.json").read_text())
    for key in ("frames", "tracked_frames", "keyframes"):
        assert summary[key] == expected[key]
    assert summary["ape_trans_rmse"] == pytest.approx(expected["ape_trans_rmse"], rel=1e-6)
    assert len((bag_run / "groundtruth.txt").read_text().splitlines()) == 40
