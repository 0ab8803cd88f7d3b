"""DS-PASS augmentation and the plain crop + flip."""

import numpy as np

from segmentation.augment import Augmentation, plain_augmentation
from segmentation.classes import UNKNOWN


def stripes(height=60, width=80):
    labels = (np.arange(width)[None, :] * 3 // width).repeat(height, 0).astype(np.uint8)
    image = np.stack([labels * 100] * 3, axis=-1).astype(np.uint8)
    return image, labels


def test_output_has_the_crop_size_and_only_known_labels():
    image, labels = stripes()
    augment = Augmentation((32, 64))
    for seed in range(10):
        out_image, out_labels = augment(image, labels, np.random.default_rng(seed))
        assert out_image.shape == (32, 64, 3) and out_image.dtype == np.uint8
        assert out_labels.shape == (32, 64)
        assert set(np.unique(out_labels)) <= {0, 1, 2, UNKNOWN}


def test_same_seed_same_sample_and_seeds_differ():
    image, labels = stripes()
    augment = Augmentation((32, 64))
    first = augment(image, labels, np.random.default_rng(3))
    assert np.array_equal(first[0], augment(image, labels, np.random.default_rng(3))[0])
    assert not np.array_equal(first[0], augment(image, labels, np.random.default_rng(4))[0])


def test_plain_crop_keeps_pixels_and_labels_together():
    image, labels = stripes(40, 80)
    augment = plain_augmentation((40, 80))
    flipped = unflipped = 0
    for seed in range(12):
        out_image, out_labels = augment(image, labels, np.random.default_rng(seed))
        assert np.array_equal(out_image[..., 0], out_labels * 100)  # no colour change, labels follow
        if np.array_equal(out_labels, labels):
            unflipped += 1
        elif np.array_equal(out_labels, labels[:, ::-1]):
            flipped += 1
    assert flipped and unflipped and flipped + unflipped == 12
