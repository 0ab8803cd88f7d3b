"""Label sources of a run: labels numbered by another table are reported, not silently ignored."""

import logging
from pathlib import Path

import numpy as np

from semvo.classes import ClassTable
from semvo.semantics_source import _warning_of_unknown_ids


def test_ids_outside_the_class_table_are_warned_about_once(caplog):
    classes = ClassTable.load()
    person = classes["person"].id
    maps = [np.full((4, 6), person, np.uint8) for _ in range(3)]
    maps[0][0, :3] = [200, 240, 255]  # two ids of no class, and unknown
    read = _warning_of_unknown_ids(lambda index: maps[index], classes, Path("labels"))
    with caplog.at_level(logging.WARNING):
        for index in range(3):
            assert read(index) is maps[index]  # the labels themselves pass unchanged
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert warnings == [f"labels: label ids 200, 240 (frame 0) are not in the class table "
                        f"({classes.source}); they count as unknown"]


def test_labels_of_the_table_give_no_warning(caplog):
    classes = ClassTable.load()
    labels = np.array([[c.id for c in classes] + [255]], np.uint8)
    with caplog.at_level(logging.WARNING):
        _warning_of_unknown_ids(lambda index: labels, classes, Path("labels"))(0)
    assert not caplog.records
