"""Label and depth PNGs: what is written reads back as it was meant."""

import cv2
import numpy as np

from semvo.io import read_depth, read_labels, write_depth, write_labels


def test_depth_maps_match_a_float64_millimetre_reference(tmp_path):
    """write_depth converts in float32 for speed; it must store what float64 would."""
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.0, 80.0, (50, 60)).astype(np.float32)
    depth[rng.random((50, 60)) < 0.1] = np.nan
    depth[0, :4] = [np.inf, 65.5354, 65.5356, 0.0004]
    millimetres = np.rint(np.nan_to_num(depth.astype(np.float64) * 1000.0, nan=0.0, posinf=0.0))
    millimetres[(millimetres > 65535) | (millimetres < 0)] = 0
    cv2.imwrite(str(tmp_path / "reference.png"), millimetres.astype(np.uint16))
    write_depth(tmp_path / "fast.png", depth)
    reference, fast = read_depth(tmp_path / "reference.png"), read_depth(tmp_path / "fast.png")
    assert np.array_equal(np.isnan(reference), np.isnan(fast))
    assert np.allclose(np.nan_to_num(reference), np.nan_to_num(fast), atol=1e-3)


def test_label_maps_round_trip(tmp_path):
    labels = np.random.default_rng(1).integers(0, 17, (48, 64)).astype(np.uint8)
    labels[:10] = 255
    write_labels(tmp_path / "labels.png", labels)
    np.testing.assert_array_equal(read_labels(tmp_path / "labels.png", (48, 64)), labels)


def test_palette_label_pngs_give_their_indices_as_class_ids(tmp_path):
    import pytest
    from PIL import Image

    from semvo.errors import SequenceError

    labels = np.random.default_rng(0).integers(0, 17, (30, 40)).astype(np.uint8)
    labels[:5] = 255
    image = Image.fromarray(labels, mode="L").convert("P")  # palette indices = the grey levels
    image.putpalette([v for i in range(256) for v in (i, (7 * i) % 256, (13 * i) % 256)])
    image.save(tmp_path / "palette.png")
    assert cv2.imread(str(tmp_path / "palette.png"), cv2.IMREAD_UNCHANGED).ndim == 3  # OpenCV: colours
    np.testing.assert_array_equal(read_labels(tmp_path / "palette.png", (30, 40)), labels)
    with pytest.raises(SequenceError, match="label map is 40x30, expected 20x10"):
        read_labels(tmp_path / "palette.png", (10, 20))
    cv2.imwrite(str(tmp_path / "colour.png"), np.dstack([labels] * 3))  # colours are not ids
    with pytest.raises(SequenceError, match=r"must be a uint8 single-channel PNG \(or a palette PNG\)"):
        read_labels(tmp_path / "colour.png")
