"""Label corruptions: each changes the share it claims, keeps unknown pixels, is reproducible."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from semvo.classes import ClassTable
from semvo.config import SemanticsConfig, SemanticsMode
from semvo.errors import SemvoError
from semvo.io import Sequence, read_labels
from semvo.semantics_source import label_reader
from semvo.sim import label_noise
from semvo.sim.label_noise import NoiseKind, corrupt_labels

SAMPLE = Path(__file__).resolve().parents[3] / "sequences" / "sample"
CLASSES = ClassTable.load()
ROAD, BUILDING, PERSON, SKY = (CLASSES[n].id for n in ("road", "building", "person", "sky"))


def annulus_labels(height: int = 240, width: int = 320) -> np.ndarray:
    """uint8 [H, W]: 255 outside an annulus; inside, sky near the centre, buildings, then road,
    with a few people standing on the road (rectangles)."""
    rows, cols = np.mgrid[0:height, 0:width]
    radius = np.hypot(cols - (width - 1) / 2, rows - (height - 1) / 2)
    labels = np.full((height, width), 255, np.uint8)
    labels[(radius >= 20) & (radius < 115)] = SKY
    labels[(radius >= 45) & (radius < 115)] = BUILDING
    labels[(radius >= 80) & (radius < 115)] = ROAD
    labels[30:50, 150:162] = PERSON
    labels[170:190, 90:100] = PERSON
    return labels


@pytest.fixture(scope="module")
def sample_labels() -> np.ndarray:
    return Sequence(SAMPLE).read_semantics(10)


@pytest.mark.parametrize("kind", list(NoiseKind))
def test_every_kind_keeps_unknown_pixels_and_writes_classes_of_the_table(kind, sample_labels):
    out = corrupt_labels(sample_labels, kind, CLASSES, seed=4, frame=7)
    assert out.dtype == np.uint8 and out.shape == sample_labels.shape
    np.testing.assert_array_equal(out == 255, sample_labels == 255)
    changed = out != sample_labels
    assert changed.any()
    assert set(np.unique(out[changed]).tolist()) <= {c.id for c in CLASSES}


@pytest.mark.parametrize("kind", list(NoiseKind))
def test_every_kind_is_reproducible_by_seed_and_frame(kind, sample_labels):
    first = corrupt_labels(sample_labels, kind, CLASSES, seed=4, frame=7)
    np.testing.assert_array_equal(first, corrupt_labels(sample_labels, kind, CLASSES, seed=4, frame=7))
    assert not np.array_equal(first, corrupt_labels(sample_labels, kind, CLASSES, seed=5, frame=7))
    np.testing.assert_array_equal(sample_labels, Sequence(SAMPLE).read_semantics(10))  # input untouched


@pytest.mark.parametrize("labels_name", ["sample", "annulus"])
def test_blobs_change_five_percent_of_the_valid_pixels(labels_name, sample_labels):
    labels = sample_labels if labels_name == "sample" else annulus_labels()
    valid = labels != 255
    for frame in (0, 1, 30):
        out = label_noise.wrong_class_blobs(labels, CLASSES, seed=2, frame=frame)
        share = (out != labels)[valid].mean()
        assert 0.05 <= share < 0.06, (frame, share)


def test_blobs_stay_a_few_frames(sample_labels):
    """Consecutive frames share most blobs (they live 3..15 frames); far apart frames few."""
    masks = [label_noise.wrong_class_blobs(sample_labels, CLASSES, 2, frame) != sample_labels
             for frame in (20, 21, 60)]
    overlap_next = (masks[0] & masks[1]).sum() / masks[0].sum()
    overlap_far = (masks[0] & masks[2]).sum() / masks[0].sum()
    assert overlap_next > 0.6 and overlap_far < 0.2, (overlap_next, overlap_far)


def test_flicker_changes_a_few_small_regions_differently_every_frame():
    labels = annulus_labels()
    changes = [corrupt_labels(labels, "flicker", CLASSES, seed=3, frame=f) != labels for f in range(6)]
    for changed in changes:
        count, _, stats, _ = cv2.connectedComponentsWithStats(changed.view(np.uint8), connectivity=8)
        assert 1 <= count - 1 <= 5  # blobs may merge or fall partly outside, never more than drawn
        assert stats[1:, cv2.CC_STAT_WIDTH].max() <= 41 and stats[1:, cv2.CC_STAT_HEIGHT].max() <= 41
        assert changed.sum() <= 5 * np.pi * 21**2  # 5 blobs of 40 px across at most
    for first, second in zip(changes, changes[1:], strict=False):
        assert (first ^ second).any()


def test_person_leak_only_turns_ground_into_person_and_reaches_further_down():
    labels = np.full((120, 120), ROAD, np.uint8)
    labels[:, :10] = BUILDING
    labels[40:60, 50:60] = PERSON
    downward = np.zeros((120, 120, 2), np.float32)
    downward[..., 1] = 1.0  # the ground is down the image
    for frame in range(5):
        out = label_noise.person_leak(labels, CLASSES, seed=1, frame=frame, downward=downward)
        changed = out != labels
        assert np.all(out[changed] == PERSON) and np.all(labels[changed] == ROAD)
        rows = np.flatnonzero((out[:, 50:60] == PERSON).any(axis=1))
        above, below = 40 - rows.min(), rows.max() - 59
        assert 2 <= above <= 4 and 6 + 2 <= below <= 12 + 4, (above, below)
        cols = np.flatnonzero((out[40:60] == PERSON).any(axis=0))
        assert 2 <= 50 - cols.min() <= 4 and 2 <= cols.max() - 59 <= 4


def test_person_leak_follows_the_camera_down_direction():
    """Up-mounted PAL: down in the world is away from the image centre (`radial_field`)."""
    labels = annulus_labels()
    out = label_noise.person_leak(labels, CLASSES, seed=1, frame=0)
    rows = np.flatnonzero((out[:, 150:162] == PERSON)[:60].any(axis=1))  # the person above the centre
    assert 30 - rows.min() >= 6 and rows.max() - 49 <= 4  # grown towards the top: outward


def test_downward_field_points_outward_for_an_up_mounted_pal():
    camera = Sequence(SAMPLE).camera
    field = label_noise.downward_field(camera)
    rows, cols = np.nonzero(camera.valid_mask())
    outward = np.stack([cols - camera.width / 2, rows - camera.height / 2], axis=1)
    outward /= np.linalg.norm(outward, axis=1, keepdims=True)
    cosine = np.sum(field[rows, cols] * outward, axis=1)
    assert np.median(cosine) > 0.95


def test_boundary_shift_moves_a_straight_boundary_by_2_to_4_px():
    labels = np.full((60, 80), 255, np.uint8)
    labels[5:55, 5:40] = ROAD
    labels[5:55, 40:75] = BUILDING
    shifts = set()
    for frame in range(20):
        out = label_noise.shift_boundaries(labels, CLASSES, seed=8, frame=frame)
        np.testing.assert_array_equal(out == 255, labels == 255)
        boundaries = {int(np.flatnonzero(row[5:75] != row[5])[0]) + 5 for row in out[10:50]}
        assert len(boundaries) == 1  # straight, moved as a whole
        shift = boundaries.pop() - 40
        assert 2 <= abs(shift) <= 4, shift
        shifts.add(shift)
    assert len(shifts) > 1 and len({np.sign(s) for s in shifts}) == 1  # drawn per frame, one bias per seed


def test_write_corrupted_labels_serves_semantics_files(tmp_path):
    sequence = Sequence(SAMPLE)
    share = label_noise.write_corrupted_labels(sequence, tmp_path, "flicker", seed=1)
    assert len(list(tmp_path.glob("*.png"))) == len(sequence) and 0 < share < 0.05
    config = SemanticsConfig(mode=SemanticsMode.FILES, semantics_dir=str(tmp_path))
    read = label_reader(sequence, config)
    expected = corrupt_labels(sequence.read_semantics(3), "flicker", sequence.classes, 1, 3)
    np.testing.assert_array_equal(read(3), expected)
    assert read_labels(tmp_path / f"{sequence.image_paths[3].stem}.png").shape == expected.shape


def test_unknown_kind_and_bad_input_are_refused(sample_labels):
    with pytest.raises(SemvoError, match="unknown label noise"):
        corrupt_labels(sample_labels, "speckle", CLASSES, 0, 0)
    with pytest.raises(SemvoError, match="uint8"):
        corrupt_labels(sample_labels.astype(np.int32), "blobs", CLASSES, 0, 0)
    with pytest.raises(SemvoError, match="seed"):
        corrupt_labels(sample_labels, "blobs", CLASSES, -1, 0)


def test_blobs_reach_their_share_when_the_living_ones_run_short():
    labels = annulus_labels()
    for share in (0.2, 0.4):
        out = label_noise.wrong_class_blobs(labels, CLASSES, seed=6, frame=3, share=share,
                                            lifetime_frames=(1, 1))
        assert share <= (out != labels)[labels != 255].mean() < share + 0.05


def test_corrupt_labels_command_writes_labels_that_semvo_run_reads(tmp_path, capsys):
    from semvo.cli import main
    from semvo.cli.simulate import NOISE_KINDS

    assert NOISE_KINDS == tuple(kind.value for kind in NoiseKind)
    out = tmp_path / "labels"
    assert main(["corrupt-labels", str(SAMPLE), str(out), "--kind", "flicker", "--seed", "2", "-q"]) == 0
    assert f"{len(Sequence(SAMPLE))} label maps (flicker, seed 2" in capsys.readouterr().out
    sequence = Sequence(SAMPLE)
    expected = corrupt_labels(sequence.read_semantics(5), "flicker", sequence.classes, 2, 5)
    np.testing.assert_array_equal(read_labels(out / f"{sequence.image_paths[5].stem}.png"), expected)
    assert main(["corrupt-labels", str(SAMPLE), str(out)]) == 1  # not empty: refused
    assert "not an empty folder" in capsys.readouterr().err
