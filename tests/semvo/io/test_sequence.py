"""The sequence reader: a valid tiny sequence reads back; each bad input gives a precise error."""

from pathlib import Path

import cv2
import numpy as np
import pytest
from sequence_factory import HEIGHT, WIDTH, make_sequence

from semvo.errors import CalibrationError, SequenceError
from semvo.io import Sequence, write_labels


def test_a_valid_sequence_reads_back(tmp_path):
    sequence = Sequence(make_sequence(tmp_path / "seq"))
    assert len(sequence) == 4
    assert np.allclose(sequence.timestamps, [100.0, 100.1, 100.2, 100.3])
    assert sequence.groundtruth.path_length() == pytest.approx(1.5)
    frames = list(sequence)
    assert [f.index for f in frames] == [0, 1, 2, 3]
    assert frames[2].semantics.dtype == np.uint8 and np.all(frames[2].semantics == 2)
    assert frames[1].t == sequence.timestamps[1]
    depth = sequence.frame(0, depth=True).depth_m
    assert np.allclose(depth, 2.5)
    assert sequence.notes == []


def test_times_default_to_rate_from_meta(tmp_path):
    root = make_sequence(tmp_path / "seq", times=False, groundtruth=False)
    (root / "meta.yaml").write_text("name: tiny\nrate_hz: 20\n")
    sequence = Sequence(root)
    assert sequence.name == "tiny"
    assert np.allclose(sequence.timestamps, [0.0, 0.05, 0.1, 0.15])


def test_annulus_is_estimated_from_dark_pixels_when_missing(tmp_path):
    sequence = Sequence(make_sequence(tmp_path / "seq", annulus=None))
    r_min, r_max = sequence.camera.annulus
    assert 7 <= r_min <= 10 and 33 <= r_max <= 36
    assert any("estimated" in note for note in sequence.notes)


def test_static_mask_is_applied(tmp_path):
    root = make_sequence(tmp_path / "seq")
    mask = np.full((HEIGHT, WIDTH), 255, np.uint8)
    mask[:, :48] = 0
    cv2.imwrite(str(root / "mask.png"), mask)
    sequence = Sequence(root)
    assert not sequence.camera.valid_mask()[:, :48].any() and sequence.camera.valid_mask()[:, 48:].any()


def test_a_mask_that_leaves_no_usable_pixel_is_an_error(tmp_path):
    root = make_sequence(tmp_path / "seq")
    mask = np.zeros((HEIGHT, WIDTH), np.uint8)
    mask[:5, :5] = 255  # usable only outside the lens' ring
    cv2.imwrite(str(root / "mask.png"), mask)
    _expect(root, SequenceError, "the mask leaves no usable pixel in the camera's field of view", "mask.png")


def _expect(root: Path, error, message: str, name: str | None = None, index: int | None = None):
    with pytest.raises(error, match=message) as caught:
        sequence = Sequence(root)
        if index is not None:
            sequence.frame(index)
    if name is not None:
        assert name in str(caught.value)


def test_missing_folder_and_calibration(tmp_path):
    _expect(tmp_path / "nothing", SequenceError, "not found")
    root = make_sequence(tmp_path / "seq")
    (root / "calib.yaml").unlink()
    _expect(root, SequenceError, "no calibration")


def test_unknown_model_and_bad_polynomial(tmp_path):
    root = make_sequence(tmp_path / "seq")
    (root / "calib.yaml").write_text("model: kannala\nwidth: 96\nheight: 72\n")
    _expect(root, CalibrationError, "unknown camera model", "calib.yaml")
    (root / "calib.yaml").write_text(
        "model: ocam\nwidth: 96\nheight: 72\npoly: [-1, 0, -5]\ncenter: [48, 36]\n")
    _expect(root, CalibrationError, "no valid ray", "calib.yaml")


def test_missing_or_empty_images(tmp_path):
    root = make_sequence(tmp_path / "seq")
    for path in (root / "images").iterdir():
        path.unlink()
    _expect(root, SequenceError, "no images", "images")
    (root / "images").rmdir()
    _expect(root, SequenceError, "images folder not found")


def test_image_size_different_from_calibration(tmp_path):
    root = make_sequence(tmp_path / "seq")
    cv2.imwrite(str(root / "images" / "000000.png"), np.zeros((50, 60), np.uint8))
    _expect(root, SequenceError, "image is 60x50, the calibration calib.yaml says 96x72", "000000.png")


def test_unreadable_image(tmp_path):
    root = make_sequence(tmp_path / "seq")
    (root / "images" / "000002.png").write_bytes(b"not a png")
    _expect(root, SequenceError, "cannot read the image", "000002.png", index=2)


@pytest.mark.parametrize("keep", [1 / 3, 0.999])
def test_a_truncated_jpeg_is_refused_naming_the_file(tmp_path, keep):
    root = make_sequence(tmp_path / "seq")
    image = cv2.imread(str(root / "images" / "000002.png"))
    (root / "images" / "000002.png").unlink()
    for index in (0, 1, 3):
        (root / "images" / f"{index:06d}.png").rename(root / "images" / f"{index:06d}.jpg")
    cv2.imwrite(str(root / "images" / "000002.jpg"), image)
    data = (root / "images" / "000002.jpg").read_bytes()
    (root / "images" / "000002.jpg").write_bytes(data[: int(len(data) * keep)])
    _expect(root, SequenceError, "the image file is truncated", "000002.jpg", index=2)


def test_a_truncated_png_is_refused_and_a_complete_one_read(tmp_path):
    root = make_sequence(tmp_path / "seq")
    Sequence(root).read_image(1)
    data = (root / "images" / "000001.png").read_bytes()
    (root / "images" / "000001.png").write_bytes(data[:-20])
    _expect(root, SequenceError, "the image file is truncated", "000001.png", index=1)


def test_an_unreadable_image_says_why(tmp_path, monkeypatch):
    """As for a file without read permission (which root, running the tests here, could read)."""
    root = make_sequence(tmp_path / "seq")
    sequence = Sequence(root)
    read_bytes = Path.read_bytes

    def refuse(path):
        if path.name == "000001.png":
            raise PermissionError(13, "Permission denied", str(path))
        return read_bytes(path)

    monkeypatch.setattr(Path, "read_bytes", refuse)
    with pytest.raises(SequenceError, match=r"000001.png: cannot read the image \(Permission denied\)"):
        sequence.frame(1)


def test_a_symbolic_link_loop_among_the_images_is_named(tmp_path):
    root = make_sequence(tmp_path / "seq")
    (root / "images" / "000009.png").symlink_to(root / "images" / "000009.png")
    with pytest.raises(SequenceError, match=r"000009.png: a symbolic link to nothing \(broken, or a loop\)"):
        Sequence(root)


def test_times_with_wrong_count_or_not_increasing(tmp_path):
    root = make_sequence(tmp_path / "seq")
    (root / "times.txt").write_text("1.0\n2.0\n3.0\n")
    _expect(root, SequenceError, "3 timestamps for 4 images", "times.txt")
    (root / "times.txt").write_text("1.0\n2.0\n2.0\n3.0\n")
    _expect(root, SequenceError, r"times.txt:3: timestamps must increase strictly \(2.0 then 2.0\)")
    (root / "times.txt").write_text("1.0\n2.0\nabc\n3.0\n")
    _expect(root, SequenceError, r"times.txt:3: not a timestamp")


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "0_1", "0x10", "1e400"])
def test_times_that_are_not_finite_plain_seconds_are_refused_by_line(tmp_path, value):
    root = make_sequence(tmp_path / "seq")
    (root / "times.txt").write_text(f"1.0\n2.0\n{value}\n3.0\n")
    message = "is too large" if value == "1e400" else "not a timestamp in seconds"
    _expect(root, SequenceError, rf"times.txt:3: .*{message}")


def test_times_in_nanoseconds_get_a_warning(tmp_path, caplog):
    root = make_sequence(tmp_path / "seq")
    stamps_ns = [1_700_000_000_000_000_000 + 33_333_333 * i for i in range(4)]
    (root / "times.txt").write_text("".join(f"{stamp}\n" for stamp in stamps_ns))
    Sequence(root)
    assert "look like nanoseconds or microseconds; times.txt must be in seconds" in caplog.text


def test_frame_names_without_zero_padding_are_taken_in_numeric_order(tmp_path):
    root = make_sequence(tmp_path / "seq", frames=12, semantics=False, depth=False)
    for path in (root / "images").iterdir():
        path.rename(path.with_name(f"{int(path.stem)}.png"))
    sequence = Sequence(root)
    assert [p.stem for p in sequence.image_paths] == [str(i) for i in range(12)]


def test_malformed_groundtruth_line_names_the_line(tmp_path):
    root = make_sequence(tmp_path / "seq")
    lines = (root / "groundtruth.txt").read_text().splitlines()
    lines[2] = "100.2 1.0 0 0 0 0 1"
    (root / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    _expect(root, SequenceError, r"groundtruth.txt, line 3: expected 8 numbers like the first line \(TUM\)")
    lines[2] = "100.2 1.0 0 0 0 0 x 1"
    (root / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    _expect(root, SequenceError, r"groundtruth.txt, line 3: not a number")


def test_label_map_of_the_wrong_size(tmp_path):
    root = make_sequence(tmp_path / "seq")
    write_labels(root / "semantics" / "000001.png", np.zeros((10, 10), np.uint8))
    _expect(root, SequenceError, "label map is 10x10, expected 96x72", "000001.png", index=1)


def test_label_map_must_be_single_channel(tmp_path):
    root = make_sequence(tmp_path / "seq")
    cv2.imwrite(str(root / "semantics" / "000001.png"), np.zeros((HEIGHT, WIDTH, 3), np.uint8))
    _expect(root, SequenceError, "single-channel", "000001.png", index=1)


def test_missing_label_files(tmp_path):
    root = make_sequence(tmp_path / "seq")
    (root / "semantics" / "000003.png").unlink()
    _expect(root, SequenceError, "1 of 4 frames have no semantics file", "semantics")


@pytest.mark.parametrize("meta, message", [
    ("classes: 3\n", "'classes' must be a non-empty list"),
    ("classes:\n  - {id: 0, name: road}\n", "lacks color"),
    ("classes:\n  - {id: 300, name: road, color: [1, 2, 3]}\n", "id must be an integer in 0..254"),
    ("classes:\n  - {id: 1, name: Road, color: [1, 2, 3]}\n", "lowercase"),
    ("classes:\n  - {id: 1, name: road, color: [1, 2]}\n", "color must be"),
    ("classes:\n  - {id: 1, name: road, color: [1, 2, 3]}\n  - {id: 1, name: sky, color: [1, 2, 3]}\n",
     "unique"),
    ("classes:\n  - {id: 1, name: dragon, color: [1, 2, 3]}\n", "not in the project's class table"),
    ("rate: 10\n", "unknown key"),
    ("rate_hz: -1\n", "rate_hz must be a positive number"),
])
def test_malformed_meta_class_table(tmp_path, meta, message):
    root = make_sequence(tmp_path / "seq")
    (root / "meta.yaml").write_text(meta)
    _expect(root, SequenceError, message, "meta.yaml")
