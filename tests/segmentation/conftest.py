"""A tiny labelled dataset in the `folders` layout and semvo's class table."""

from pathlib import Path

import cv2
import numpy as np
import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
SEMVO_CLASSES = REPO_ROOT / "sequences" / "classes.yaml"

# three classes told apart by colour, so a few steps of training can learn them
COLOURS = np.array([[200, 40, 40], [40, 200, 40], [40, 40, 200]], np.uint8)


def write_labelled_folder(root: Path, count: int = 6, size_hw=(64, 96), seed: int = 0) -> Path:
    """root/images/*.png and root/labels/*.png: random blocks of three coloured classes (ids 0..2)."""
    rng = np.random.default_rng(seed)
    (root / "images").mkdir(parents=True)
    (root / "labels").mkdir()
    for index in range(count):
        blocks = rng.integers(0, 3, (size_hw[0] // 16, size_hw[1] // 16)).astype(np.uint8)
        labels = np.kron(blocks, np.ones((16, 16), np.uint8))
        image = COLOURS[labels] + rng.integers(0, 20, (*size_hw, 3)).astype(np.uint8)
        cv2.imwrite(str(root / "images" / f"{index:03d}.png"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(root / "labels" / f"{index:03d}.png"), labels)
    return root


@pytest.fixture
def labelled_folder(tmp_path) -> Path:
    return write_labelled_folder(tmp_path / "data")


@pytest.fixture
def make_labelled_folder():
    """write_labelled_folder, for tests that need several folders or other sizes."""
    return write_labelled_folder


@pytest.fixture
def semvo_classes() -> Path:
    return SEMVO_CLASSES


@pytest.fixture
def three_class_table(tmp_path) -> Path:
    path = tmp_path / "classes.yaml"
    path.write_text(
        "classes:\n"
        "  - {id: 0, name: red, color: [200, 40, 40]}\n"
        "  - {id: 1, name: green, color: [40, 200, 40]}\n"
        "  - {id: 2, name: blue, color: [40, 40, 200]}\n"
    )
    return path
