"""The annulus measured from frames (semvo.io.annulus): from one noisy frame with its centre, and
from a sequence's first frames around the calibration's centre."""

import cv2
import numpy as np
import pytest
from bag_factory import SAMPLE

from semvo.io import Sequence, read_image
from semvo.io.annulus import annulus_from_frames, measure_annulus


def ring_frame(size_wh, center_xy, radii, seed=0, noise=0.0) -> np.ndarray:
    """uint8 RGB [H, W, 3]: a textured ring of `radii` around `center_xy`, black elsewhere (the
    blind spot and the outside of the image circle), plus Gaussian sensor noise of `noise` grey levels."""
    width, height = size_wh
    rng = np.random.default_rng(seed)
    texture = cv2.GaussianBlur(rng.uniform(30, 255, (height, width, 3)), (0, 0), 2)
    rows, cols = np.indices((height, width))
    radius = np.hypot(cols - center_xy[0], rows - center_xy[1])
    image = texture * ((radius >= radii[0]) & (radius <= radii[1]))[:, :, None]
    return np.clip(image + rng.normal(0, noise, image.shape), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("noise", [0.0, 8.0])
def test_one_noisy_frame_gives_the_rings_centre_and_radii(noise):
    center = (331.3, 228.6)
    annulus = measure_annulus(ring_frame((640, 480), center, (70, 235), noise=noise))
    np.testing.assert_allclose(annulus.center, center, atol=0.3)
    assert abs(annulus.r_min - 70) <= 1.5 and abs(annulus.r_max - 235) <= 1.5


def test_a_ring_cut_by_the_images_border_keeps_its_centre():
    """The real PAL's ring (r 160..500 in a 1280x960 image) leaves the image at top and bottom."""
    center = (640.99, 490.94)
    annulus = measure_annulus(ring_frame((1280, 960), center, (160, 500), noise=5.0))
    np.testing.assert_allclose(annulus.center, center, atol=0.3)
    assert abs(annulus.r_min - 160) <= 1.5 and abs(annulus.r_max - 500) <= 1.5


def test_a_frame_of_the_sample_shifted_gives_the_shift():
    image = read_image(Sequence(SAMPLE).image_paths[0])
    shifted = cv2.warpAffine(image, np.float32([[1, 0, 7.25], [0, 1, -4.5]]), (640, 480))
    annulus = measure_annulus(shifted)
    np.testing.assert_allclose(annulus.center, (319.5 + 7.25, 239.5 - 4.5), atol=0.5)
    assert abs(annulus.r_min - 80) <= 1.5 and abs(annulus.r_max - 250) <= 1.5  # the sample's calib.yaml


def test_a_frame_without_a_dark_centre_is_refused():
    with pytest.raises(ValueError, match="frame.png: no dark centre inside a lit ring"):
        measure_annulus(np.full((48, 64), 128, np.uint8), "frame.png")


def test_the_first_frames_give_the_ring_around_the_calibration_centre():
    frames = [ring_frame((320, 240), (160, 120), (30, 100), seed=seed) for seed in range(3)]
    assert annulus_from_frames(frames, (159.5, 119.5)) == (30.0, 100.0)
    assert annulus_from_frames([np.full((24, 32), 200, np.uint8)], (16, 12)) is None
