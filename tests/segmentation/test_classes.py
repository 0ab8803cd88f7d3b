"""Class tables and the mappings between them."""

import pytest

from segmentation.classes import CAMVID, CITYSCAPES, UNKNOWN, label_lookup, load_table
from segmentation.errors import SegmentationError


def test_semvo_table_loads_from_its_yaml(semvo_classes):
    table = load_table(semvo_classes)
    assert table.family == "semvo"
    assert table.names[:3] == ["road", "sidewalk", "crosswalk"]
    assert len(table) == 17


def test_camvid_maps_onto_semvo_by_name_and_synonym(semvo_classes):
    semvo = load_table(semvo_classes)
    lookup = label_lookup(CAMVID, semvo)
    expected = {
        "sky": "sky",
        "pavement": "sidewalk",
        "tree": "vegetation",
        "sign_symbol": "traffic_sign",
        "pedestrian": "person",
        "bicyclist": "rider",
        "road": "road",
        "car": "car",
    }
    for camvid_name, semvo_name in expected.items():
        assert lookup[CAMVID.names.index(camvid_name)] == semvo.names.index(semvo_name)
    assert lookup[11] == UNKNOWN  # CamVid's unlabelled


def test_cityscapes_maps_vehicles_onto_car_and_leaves_unknown_what_semvo_lacks(semvo_classes):
    semvo = load_table(semvo_classes)
    lookup = label_lookup(CITYSCAPES, semvo)
    car = semvo.names.index("car")
    assert [lookup[CITYSCAPES.names.index(n)] for n in ("car", "truck", "bus")] == [car] * 3
    assert lookup[CITYSCAPES.names.index("traffic_light")] == UNKNOWN
    assert lookup[CITYSCAPES.names.index("train")] == UNKNOWN


def test_a_table_onto_itself_is_the_identity():
    lookup = label_lookup(CAMVID, CAMVID)
    assert list(lookup[:11]) == list(range(11))
    assert (lookup[11:] == UNKNOWN).all()


def test_bad_tables_name_the_file(tmp_path):
    with pytest.raises(SegmentationError, match="no such class table"):
        load_table(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("classes:\n  - {id: 1, name: road, color: [1, 2, 3]}\n")
    with pytest.raises(SegmentationError, match="bad.yaml: class ids must be 0, 1, 2"):
        load_table(bad)
