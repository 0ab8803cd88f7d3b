"""Checkpoints carry the weights, the configuration and the class table."""

import pytest
import torch

from segmentation import checkpoint, models
from segmentation.classes import CAMVID
from segmentation.errors import SegmentationError


def test_round_trip_keeps_weights_configuration_and_classes(tmp_path):
    torch.manual_seed(0)
    network = models.build("swaftnet", len(CAMVID), segments=1, ring=False, bf16=False).eval()
    path = tmp_path / "net.pt"
    checkpoint.save(path, network, CAMVID, training={"step": 7})
    loaded = checkpoint.load(path)
    assert loaded.network.config == network.config
    assert loaded.classes == CAMVID
    assert loaded.training == {"step": 7}
    image = torch.rand(1, 3, 64, 64)
    with torch.no_grad():
        torch.testing.assert_close(loaded.network.eval()(image), network(image))


def test_a_network_trained_on_images_loads_for_panoramas(tmp_path):
    network = models.build("swiftnet", len(CAMVID), segments=1, ring=False)
    checkpoint.save(tmp_path / "net.pt", network, CAMVID)
    loaded = checkpoint.load(tmp_path / "net.pt", segments=4, ring=True)
    assert (loaded.network.config.segments, loaded.network.config.wraps) == (4, True)
    with pytest.raises(ValueError, match="num_classes"):
        checkpoint.load(tmp_path / "net.pt", num_classes=3)


def test_a_class_table_of_another_size_is_refused(tmp_path):
    with pytest.raises(ValueError, match="11 classes"):
        checkpoint.save(tmp_path / "net.pt", models.build("swiftnet", 4, segments=1), CAMVID)


def test_bad_files_give_one_line_errors(tmp_path):
    with pytest.raises(SegmentationError, match="no such checkpoint"):
        checkpoint.load(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_text("not a checkpoint")
    with pytest.raises(SegmentationError, match="junk.pt: not a readable checkpoint"):
        checkpoint.load(tmp_path / "junk.pt")
