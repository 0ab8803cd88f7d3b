"""Motion masks (motion/<stem>.png): write-then-read, and the moving share of a sequence."""

import numpy as np
import pytest
from sequence_factory import HEIGHT, WIDTH, make_sequence

from semvo.errors import SequenceError
from semvo.io import Sequence, write_labels
from semvo.io.motion import moving_share, read_motion_mask, write_motion_mask


def test_a_motion_mask_reads_back(tmp_path):
    moving = np.zeros((HEIGHT, WIDTH), bool)
    moving[10:20, 30:45] = True
    write_motion_mask(tmp_path / "m.png", moving)
    assert np.array_equal(read_motion_mask(tmp_path / "m.png", (HEIGHT, WIDTH)), moving)
    with pytest.raises(ValueError):
        write_motion_mask(tmp_path / "bad.png", moving.astype(np.uint8))


def test_moving_share_is_the_mean_share_of_the_valid_pixels(tmp_path):
    root = make_sequence(tmp_path / "seq")
    sequence = Sequence(root)
    assert moving_share(sequence) is None
    valid = sequence.camera.valid_mask()
    (root / "motion").mkdir()
    shares = []
    for index in range(len(sequence)):
        moving = np.zeros((HEIGHT, WIDTH), bool)
        moving[:, : 12 * index] = True  # more of the ring each frame; pixels outside it do not count
        write_motion_mask(root / "motion" / f"{index:06d}.png", moving)
        shares.append(moving[valid].mean())
    share = moving_share(sequence)
    assert share.frames == 4
    assert share.mean == pytest.approx(np.mean(shares))
    assert share.p10 == pytest.approx(np.percentile(shares, 10)) and share.max == pytest.approx(max(shares))


def test_a_missing_or_malformed_mask_names_the_file(tmp_path):
    root = make_sequence(tmp_path / "seq")
    (root / "motion").mkdir()
    for index in range(3):
        write_motion_mask(root / "motion" / f"{index:06d}.png", np.zeros((HEIGHT, WIDTH), bool))
    with pytest.raises(SequenceError, match="000003.png"):
        moving_share(Sequence(root))
    write_labels(root / "motion" / "000003.png", np.zeros((HEIGHT - 1, WIDTH), np.uint8))
    with pytest.raises(SequenceError, match="000003.png"):
        moving_share(Sequence(root))
