"""The dataset layouts, their label mappings and their errors."""

import cv2
import numpy as np
import pytest
import yaml

from segmentation.classes import CAMVID, UNKNOWN, load_table
from segmentation.datasets import load_sample, open_source
from segmentation.errors import SegmentationError


def write_pair(image_path, label_path, labels: np.ndarray):
    image_path.parent.mkdir(parents=True, exist_ok=True)
    label_path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(image_path), np.zeros((*labels.shape, 3), np.uint8))
    cv2.imwrite(str(label_path), labels)


def test_folders_layout_reads_pairs_in_the_target_ids(labelled_folder, three_class_table):
    samples = open_source(f"folders:{labelled_folder}", "train", load_table(three_class_table))
    assert len(samples) == 6
    image, labels = load_sample(samples[0])
    assert image.shape == (64, 96, 3) and image.dtype == np.uint8
    assert set(np.unique(labels)) <= {0, 1, 2}


def test_camvid_layout_maps_onto_semvo(tmp_path, semvo_classes):
    labels = np.array([[4, 5], [11, 9]], np.uint8)  # pavement, tree, unlabelled, pedestrian
    write_pair(tmp_path / "val" / "a.jpg", tmp_path / "valannot" / "a.png", labels)
    semvo = load_table(semvo_classes)
    _, mapped = load_sample(open_source(f"camvid:{tmp_path}", "val", semvo)[0])
    names = semvo.names
    assert mapped.tolist() == [
        [names.index("sidewalk"), names.index("vegetation")],
        [UNKNOWN, names.index("person")],
    ]


def test_cityscapes_layout_reads_label_ids(tmp_path):
    labels = np.array([[7, 26], [0, 33]], np.uint8)  # road, car, unlabelled, bicycle
    write_pair(
        tmp_path / "leftImg8bit" / "train" / "ulm" / "ulm_000001_leftImg8bit.png",
        tmp_path / "gtFine" / "train" / "ulm" / "ulm_000001_gtFine_labelIds.png",
        labels,
    )
    _, mapped = load_sample(open_source(f"cityscapes:{tmp_path}", "train", load_table("cityscapes"))[0])
    assert mapped.tolist() == [[0, 13], [UNKNOWN, 18]]


def test_sim_layout_reads_panoramas_and_pinhole_views_with_the_sequence_table(tmp_path, semvo_classes):
    table = yaml.safe_load(semvo_classes.read_text())
    (tmp_path / "meta.yaml").write_text(yaml.safe_dump({"name": "x", "classes": table["classes"]}))
    labels = np.full((2, 4), 13, np.uint8)  # semvo's person
    write_pair(tmp_path / "panoramas" / "000000.png", tmp_path / "panorama_labels" / "000000.png", labels)
    write_pair(
        tmp_path / "pinhole_views" / "images" / "000000.png",
        tmp_path / "pinhole_views" / "labels" / "000000.png",
        labels,
    )
    samples = open_source(f"sim:{tmp_path}", "train", CAMVID)
    assert len(samples) == 2
    _, mapped = load_sample(samples[0])
    assert (mapped == UNKNOWN).all()  # semvo's names are not CamVid's: unknown, not a wrong class


def test_a_missing_folder_is_named(tmp_path):
    (tmp_path / "camvid").mkdir()
    with pytest.raises(
        SegmentationError, match=r"camvid/train: no such folder \(needed by the camvid layout\)"
    ):
        open_source(f"camvid:{tmp_path / 'camvid'}", "train", CAMVID)
    with pytest.raises(SegmentationError, match="nowhere: no such folder"):
        open_source(f"camvid:{tmp_path / 'nowhere'}", "train", CAMVID)
    with pytest.raises(SegmentationError, match="LAYOUT:PATH"):
        open_source("voc:/data", "train", CAMVID)


def test_a_label_map_of_the_wrong_size_is_named(labelled_folder, three_class_table):
    cv2.imwrite(str(labelled_folder / "labels" / "002.png"), np.zeros((10, 10), np.uint8))
    samples = open_source(f"folders:{labelled_folder}", "train", load_table(three_class_table))
    with pytest.raises(SegmentationError, match=r"002.png: label map is 10x10, its image 002.png is 96x64"):
        load_sample(samples[2])


def test_a_missing_or_colour_label_map_is_named(labelled_folder, three_class_table):
    table = load_table(three_class_table)
    cv2.imwrite(str(labelled_folder / "labels" / "001.png"), np.zeros((64, 96, 3), np.uint8))
    with pytest.raises(SegmentationError, match="001.png: a label map must be a single-channel"):
        load_sample(open_source(f"folders:{labelled_folder}", "train", table)[1])
    (labelled_folder / "labels" / "003.png").unlink()
    with pytest.raises(SegmentationError, match="003.png: missing label map"):
        open_source(f"folders:{labelled_folder}", "train", table)


@pytest.mark.shared_data
def test_camvid_from_shared_data(shared_data_dir):
    root = shared_data_dir / "camvid"
    train = open_source(f"camvid:{root}", "train", CAMVID)
    val = open_source(f"camvid:{root}", "val", CAMVID)
    assert (len(train), len(val)) == (367, 101)
    image, labels = load_sample(val[0])
    assert image.shape == (360, 480, 3)
    assert set(np.unique(labels)) <= set(range(11)) | {UNKNOWN}
    assert val[0].image.is_relative_to(root)
