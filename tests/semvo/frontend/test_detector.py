"""Detection: inside the eroded valid mask, spread over every bucket, away from existing tracks."""

import cv2
import numpy as np
import pytest

from semvo.frontend import DetectorConfig, FeatureDetector


@pytest.mark.parametrize("level", [0, 1])
def test_detection_stays_inside_the_eroded_annulus(pal_camera, scenes, level):
    config = DetectorConfig(max_features=200, min_distance_px=6, margin_px=8,  # smaller than default
                            detect_level=level)
    detector = FeatureDetector(pal_camera, config)
    corners = detector.detect(scenes.masked(scenes.make_texture(), pal_camera))
    assert corners.dtype == np.float32 and corners.shape[1] == 2
    assert 150 <= len(corners) <= 200
    cols, rows = corners[:, 0].astype(int), corners[:, 1].astype(int)
    assert np.all(detector.mask[rows, cols] > 0)
    radius = np.hypot(corners[:, 0] - 159.5, corners[:, 1] - 119.5)
    assert radius.min() >= 40 + 8 - 1 and radius.max() <= 118 - 8 + 1


def test_detection_covers_every_azimuth_sector_and_ring(pal_camera, scenes):
    config = DetectorConfig(max_features=200, min_distance_px=6, azimuth_sectors=24, radial_rings=3)
    detector = FeatureDetector(pal_camera, config)
    corners = detector.detect(scenes.masked(scenes.make_texture(seed=3), pal_camera))
    counts = np.bincount(detector.bucket_of(corners), minlength=detector.n_buckets)
    assert detector.polar and detector.n_buckets == 72
    assert counts.reshape(3, 24).sum(axis=0).min() >= 3  # every sector
    assert counts.reshape(3, 24).sum(axis=1).min() >= 30  # every ring
    assert counts.max() <= -(-200 // 72)  # the per-bucket cap


def test_bucketing_beats_a_strongly_textured_half(pal_camera, scenes):
    """One half of the annulus has 4x the contrast (16x the corner response): with polar
    buckets the weak half still gets its share; one single bucket would give it nothing."""
    image = scenes.make_texture(seed=4).astype(np.float32)
    image[:, :160] = 120 + (image[:, :160] - 128) * 0.25
    image = scenes.masked(np.clip(image, 0, 255).astype(np.uint8), pal_camera)
    bucketed = FeatureDetector(pal_camera, DetectorConfig(max_features=120, min_distance_px=6))
    single = FeatureDetector(pal_camera, DetectorConfig(max_features=120, min_distance_px=6,
                                                        azimuth_sectors=1, radial_rings=1))
    corners = bucketed.detect(image)
    assert len(corners) == 120
    assert np.count_nonzero(corners[:, 0] < 160) >= 0.35 * len(corners)
    assert np.count_nonzero(single.detect(image)[:, 0] < 160) < 0.1 * len(corners)


@pytest.mark.parametrize("level", [0, 1])
def test_new_corners_keep_away_from_existing_tracks(pal_camera, scenes, level):
    config = DetectorConfig(max_features=200, min_distance_px=7, detect_level=level)
    detector = FeatureDetector(pal_camera, config)
    image = scenes.masked(scenes.make_texture(seed=5), pal_camera)
    existing = detector.detect(image, max_new=60)
    new = detector.detect(image, existing=existing)
    assert len(existing) == 60 and 0 < len(new) <= 200 - 60
    distance = np.linalg.norm(new[:, None, :] - existing[None, :, :], axis=2)
    assert distance.min() >= 7 - 1  # rounding of the existing pixels
    assert len(detector.detect(image, existing=np.zeros((200, 2)))) == 0


@pytest.mark.parametrize("level, subpixel, tolerance_px", [(0, False, 2.5), (1, False, 4.0),
                                                         (1, True, 0.5)])
def test_corners_found_on_a_pyramid_level_lie_on_the_full_resolution_corners(
        pinhole_camera, level, subpixel, tolerance_px):
    """Bright 12 px squares, slightly blurred: the corner response peaks a pixel or two inside
    a square's corner, more on a coarse level; refined at full resolution, every corner is
    placed within 0.5 px of the true one. About as many are found on every level."""
    image = np.full((240, 320), 40, np.uint8)
    true_corners = []
    for x0 in range(20, 290, 30):
        for y0 in range(20, 210, 30):
            image[y0:y0 + 12, x0:x0 + 12] = 200
            # the corner points of pixels x0..x0+11 lie half a pixel outside them
            true_corners += [(x0 - 0.5 + dx, y0 - 0.5 + dy) for dx in (0, 12) for dy in (0, 12)]
    image = cv2.GaussianBlur(image, (0, 0), 0.6)
    true_corners = np.array(true_corners)
    detector = FeatureDetector(pinhole_camera, DetectorConfig(
        max_features=400, min_distance_px=6, margin_px=4, grid_cols=1, grid_rows=1,
        quality_level=0.1, detect_level=level, subpixel=subpixel))
    corners = detector.detect(image)
    distance = np.linalg.norm(corners[:, None, :] - true_corners[None], axis=2).min(axis=1)
    assert distance.max() <= tolerance_px
    assert len(corners) >= 0.9 * len(true_corners)


def test_pinhole_camera_gets_a_grid(pinhole_camera, scenes):
    detector = FeatureDetector(pinhole_camera, DetectorConfig(max_features=192, min_distance_px=6,
                                                              grid_cols=8, grid_rows=6))
    corners = detector.detect(scenes.make_texture(seed=6))
    assert not detector.polar and detector.n_buckets == 48
    counts = np.bincount(detector.bucket_of(corners), minlength=48)
    assert counts.min() >= 2 and counts.max() <= 4
    assert corners[:, 0].min() >= 8 and corners[:, 0].max() <= 320 - 9


@pytest.mark.parametrize("bad", [dict(max_features=0), dict(quality_level=0.0), dict(block_size=4),
                                 dict(azimuth_sectors=0), dict(margin_px=-1), dict(detect_level=-1),
                                 dict(detect_level=4)])
def test_config_rejects_bad_values(bad):
    with pytest.raises(ValueError):
        DetectorConfig(**bad)


def test_detection_is_deterministic(pal_camera, scenes):
    image = scenes.masked(scenes.make_texture(seed=7), pal_camera)
    first = FeatureDetector(pal_camera).detect(image)
    second = FeatureDetector(pal_camera).detect(image)
    np.testing.assert_array_equal(first, second)


def test_no_corners_where_the_avoid_mask_is_set(pal_camera, scenes):
    detector = FeatureDetector(pal_camera, DetectorConfig(max_features=200, min_distance_px=6))
    image = scenes.masked(scenes.make_texture(seed=6), pal_camera)
    avoid = np.zeros(image.shape[:2], bool)
    avoid[:, :160] = True  # the left half of the annulus
    corners = detector.detect(image, avoid=avoid)
    assert len(corners) > 50
    assert np.all(corners[:, 0] >= 160 - 0.5)
    assert np.count_nonzero(detector.detect(image)[:, 0] < 160) > 50  # without it, both halves
    with pytest.raises(ValueError, match="avoid mask"):
        detector.detect(image, avoid=avoid[:10])
