"""The bundled sample written as a ROS 2 bag (mcap: its JPEG frames as CompressedImage messages,
its ground truth as PoseStamped), converted back: the same frames byte for byte, the same times,
the same ground truth, and the odometry's trajectory is the sample's own (its pinned hash)."""

import hashlib
from pathlib import Path

import numpy as np
import pytest
from bag_factory import NS, BagWriter
from scipy.spatial.transform import Rotation

from semvo.config import make_config
from semvo.io import Sequence
from semvo.io.convert import bag_to_sequence
from semvo.runner import run_sequence

SAMPLE = Path(__file__).resolve().parents[3] / "sequences" / "sample"
SAMPLE_NONE_SEED_0 = "ca4751107784a09018b0655159b53c56a0add790b11afb33d363ae9ea353da7c"
"""sha256 of the sample's trajectory.txt without semantics, RANSAC seed 0 (test_trajectory_hashes.py)."""


def _sample_as_bag(path: Path) -> None:
    sample = Sequence(SAMPLE)
    with BagWriter(path, "mcap") as bag:
        types = bag.store.types
        for t, T in zip(sample.groundtruth.timestamps, sample.groundtruth.poses_T_world_cam, strict=True):
            bag.pose("/groundtruth", round(t * NS), T[:3, 3], Rotation.from_matrix(T[:3, :3]).as_quat())
        for index, image_path in enumerate(sample.image_paths):
            stamp_ns = round(float(sample.timestamps[index]) * NS)
            message = types["sensor_msgs/msg/CompressedImage"](
                header=bag.header(stamp_ns), format="jpeg",
                data=np.frombuffer(image_path.read_bytes(), np.uint8))
            bag.write("/pal/image/compressed", message, stamp_ns)


@pytest.mark.slow
def test_the_sample_as_a_bag_gives_the_samples_trajectory(tmp_path):
    _sample_as_bag(tmp_path / "sample_bag")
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
