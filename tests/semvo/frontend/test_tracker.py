"""KLT tracking on synthetic annular images with known motion."""

import dataclasses

import numpy as np
import pytest

from semvo.frontend import DetectorConfig, FeatureTracker, TrackerConfig, erode_mask
from semvo.frontend.tracker import ImageRotation, pyramid_levels_for, sample_patches

DETECTOR = DetectorConfig(max_features=150, min_distance_px=6)
CONFIG = TrackerConfig()


def errors_against_truth(tracks, matrix, scenes):
    """Distance between each matched track's pixel and where the known motion puts it."""
    matched = tracks.matched
    truth = scenes.apply(matrix, tracks.prev_pixels[matched])
    return np.linalg.norm(tracks.pixels[matched] - truth, axis=1)


def two_frames(camera, scenes, angle_deg=0.0, shift=(0.0, 0.0), config=CONFIG, seed=1):
    texture = scenes.make_texture(seed=seed)
    tracker = FeatureTracker(camera, DETECTOR, config)
    first = tracker.track(scenes.masked(scenes.warp(texture)[0], camera))
    image, matrix = scenes.warp(texture, angle_deg, shift)
    return tracker, first, tracker.track(scenes.masked(image, camera)), matrix


@pytest.mark.parametrize("shift", [(1.5, -0.75), (4.3, 2.1), (-7.0, 0.4)])
def test_klt_recovers_a_known_shift(pal_camera, scenes, shift):
    tracker, first, tracks, matrix = two_frames(pal_camera, scenes, shift=shift)
    assert len(first) == 150 and first.frame == 0 and tracks.frame == 1
    errors = errors_against_truth(tracks, matrix, scenes)
    assert len(errors) >= 0.9 * len(first)
    assert np.median(errors) < 0.05
    assert np.percentile(errors, 95) < 0.1


def test_klt_follows_a_rotation_about_the_axis(pal_camera, scenes):
    """A yaw of a PAL rotates the annular image about its centre."""
    _, first, tracks, matrix = two_frames(pal_camera, scenes, angle_deg=2.0)
    errors = errors_against_truth(tracks, matrix, scenes)
    assert len(errors) >= 0.9 * len(first)
    assert np.median(errors) < 0.1 and errors.max() < 0.3


def test_survivors_carry_their_previous_pixels(pal_camera, scenes):
    _, first, tracks, _ = two_frames(pal_camera, scenes, shift=(2.0, 1.0))
    matched = tracks.matched
    assert np.all(np.diff(tracks.ids) > 0)
    rows = np.searchsorted(first.ids, tracks.ids[matched])
    np.testing.assert_array_equal(first.ids[rows], tracks.ids[matched])
    np.testing.assert_array_equal(tracks.prev_pixels[matched], first.pixels[rows])
    assert np.all(tracks.age[matched] == 1)
    assert np.all(np.isnan(tracks.prev_pixels[~matched])) and np.all(tracks.age[~matched] == 0)


@pytest.mark.parametrize("ncc_blur_sigma_px", [0.0, 1.0])
def test_forward_backward_check_drops_tracks_on_a_changing_occluder(pal_camera, scenes, ncc_blur_sigma_px):
    texture = scenes.make_texture(seed=2)
    occluder = (slice(10, 70), slice(120, 200))  # rows, cols: a patch in the upper annulus
    # 4 pyramid levels, as at 1280x960: with the 2 that this 320x240 image would get, 1 or 2 of
    # the 21 tracks on the occluder pass both checks (and 91% instead of 86% of the others
    # survive); on 12 simulated 640x480 runs, 3 levels against 4 changed neither ATE nor the
    # velocity error beyond chance
    config = TrackerConfig(ncc_blur_sigma_px=ncc_blur_sigma_px, scale_pyramid_to_image=False)
    tracker = FeatureTracker(pal_camera, DETECTOR, config)
    image = scenes.warp(texture)[0]
    image[occluder] = scenes.make_texture((60, 80), seed=10)
    first = tracker.track(scenes.masked(image, pal_camera))
    image, matrix = scenes.warp(texture, shift=(1.0, 0.5))
    image[occluder] = scenes.make_texture((60, 80), seed=11)
    tracks = tracker.track(scenes.masked(image, pal_camera))
    inside = ((first.pixels[:, 1] >= 10 + 6) & (first.pixels[:, 1] < 70 - 6)
              & (first.pixels[:, 0] >= 120 + 6) & (first.pixels[:, 0] < 200 - 6))
    assert inside.sum() >= 5
    survived = np.isin(first.ids, tracks.ids)
    assert not np.any(survived[inside])
    assert survived[~inside].mean() > 0.85
    assert set(tracker.lost_ids) >= set(first.ids[inside])


def test_smoothed_appearance_check_keeps_corners_on_fine_texture(pal_camera, scenes):
    """Corners found at full resolution and not refined sit on integer pixels; half a pixel
    later bilinear sampling low-passes their patch. On pixel-fine texture the raw patches then
    correlate poorly although KLT is right; on smoothed images they match (and a changing
    occluder is still caught: above). Subpixel corners are sampled bilinearly from their birth:
    more of them pass the raw check."""
    texture = scenes.make_texture(seed=3, sigma=0.5)
    integer_corners = dataclasses.replace(DETECTOR, detect_level=0, subpixel=False)
    survivors = {}
    for detector, sigma in ((integer_corners, 0.0), (integer_corners, 1.0), (DETECTOR, 0.0)):
        tracker = FeatureTracker(pal_camera, detector, TrackerConfig(ncc_blur_sigma_px=sigma))
        first = tracker.track(scenes.masked(scenes.warp(texture)[0], pal_camera))
        image, matrix = scenes.warp(texture, shift=(0.5, 0.5))
        tracks = tracker.track(scenes.masked(image, pal_camera))
        survivors[detector.subpixel, sigma] = tracks.matched.sum() / len(first)
        if sigma > 0:
            assert np.median(errors_against_truth(tracks, matrix, scenes)) < 0.05
    assert survivors[False, 0.0] < 0.5 and survivors[False, 1.0] > 0.85
    assert survivors[True, 0.0] > 2 * survivors[False, 0.0]


def test_tracks_leaving_the_valid_mask_are_dropped(pal_camera, scenes):
    tracker, first, tracks, _ = two_frames(pal_camera, scenes, shift=(9.0, 0.0))
    cols, rows = np.rint(tracks.pixels).astype(int).T
    assert np.all(erode_mask(pal_camera.valid_mask(), CONFIG.mask_margin_px)[rows, cols] > 0)
    gone = first.pixels[~np.isin(first.ids, tracks.ids)]
    # Mostly tracks pushed out through the right-hand edges of the annulus.
    assert len(gone) >= 5
    assert np.median(gone[:, 0]) > 159.5 or np.median(np.abs(gone[:, 1] - 119.5)) < 40


def test_replenishment_keeps_the_count_up(pal_camera, scenes):
    texture = scenes.make_texture((480, 640), seed=3)
    tracker = FeatureTracker(pal_camera, DetectorConfig(max_features=120, min_distance_px=6),
                             TrackerConfig(replenish_fraction=0.8))
    seen = set()
    last_id = -1
    for k in range(12):
        image = scenes.warp(texture, angle_deg=-3.0 * k, shift=(-4.0 * k, 0.0),
                            center=(319.5, 239.5))[0][120:360, 160:480]
        tracks = tracker.track(scenes.masked(image, pal_camera))
        assert len(tracks) >= 0.8 * 120 and not tracker.needs_replenish()
        new = tracks.ids[tracks.age == 0]
        assert np.all(new > last_id) and not seen & set(new.tolist())
        seen |= set(new.tolist())
        last_id = tracks.ids.max()
    assert len(seen) > 150  # tracks were lost and replaced


def test_explicit_replenish_and_remove(pal_camera, scenes):
    tracker, _, tracks, _ = two_frames(pal_camera, scenes, shift=(2.0, 0.0))
    keep = tracks.ids.copy()
    tracks = tracker.remove(np.arange(len(tracks)) % 2 == 0)
    assert len(tracks) == len(keep) // 2
    tracks = tracker.replenish()
    assert len(tracks) >= 140 and np.all(np.diff(tracks.ids) > 0)
    assert tracks.ids.max() > keep.max()
    with pytest.raises(ValueError):
        tracker.remove(np.zeros(3, dtype=bool))


def test_motion_prediction_rescues_a_fast_rotation(pal_camera, scenes):
    angle = 10.0
    config = TrackerConfig(pyramid_levels=1, replenish_fraction=0.0, derotate_min_deg=0.0)
    texture = scenes.make_texture(seed=4)
    plain = FeatureTracker(pal_camera, DETECTOR, config)
    guided = FeatureTracker(pal_camera, DETECTOR, config)
    first = scenes.masked(scenes.warp(texture)[0], pal_camera)
    image, matrix = scenes.warp(texture, angle)
    image = scenes.masked(image, pal_camera)
    plain.track(first)
    start = guided.track(first)
    predicted = scenes.apply(matrix, start.pixels)
    lost_plain = len(start) - len(plain.track(image))
    tracks = guided.track(image, predicted_pixels=predicted)
    errors = errors_against_truth(tracks, matrix, scenes)
    assert lost_plain > 0.5 * len(start)
    assert len(tracks) > 0.9 * len(start)
    assert np.median(errors) < 0.5  # a translation-only window rotated by 10 deg
    with pytest.raises(ValueError):
        guided.track(image, predicted_pixels=np.zeros((3, 2)))


def test_tracking_is_deterministic(pal_camera, scenes):
    runs = []
    texture = scenes.make_texture(seed=5)
    for _ in range(2):
        tracker = FeatureTracker(pal_camera, DETECTOR, CONFIG)
        for k in range(4):
            tracks = tracker.track(scenes.masked(scenes.warp(texture, 1.0 * k, (k, 0.5 * k))[0],
                                                 pal_camera))
        runs.append(tracks)
    np.testing.assert_array_equal(runs[0].ids, runs[1].ids)
    np.testing.assert_array_equal(runs[0].pixels, runs[1].pixels)


@pytest.mark.parametrize("turn_deg", [1.0, 8.0])  # 8 deg a frame: derotated, the polar image used
def test_prepared_images_track_like_raw_ones(pal_camera, scenes, turn_deg):
    """`prepare` (callable from another thread, here another tracker) does the image's share of
    `track`: tracking its results gives the very same tracks."""
    texture = scenes.make_texture(seed=6)
    images = [scenes.masked(scenes.warp(texture, turn_deg * k, (k, 0.5 * k))[0], pal_camera)
              for k in range(4)]
    raw, prepared, preparer = (FeatureTracker(pal_camera, DETECTOR, CONFIG) for _ in range(3))
    for image in images:
        from_raw = raw.track(np.repeat(image[:, :, None], 3, axis=2))
        from_prepared = prepared.track(preparer.prepare(image))
        np.testing.assert_array_equal(from_raw.ids, from_prepared.ids)
        np.testing.assert_array_equal(from_raw.pixels, from_prepared.pixels)
        assert prepared.rotation_deg == raw.rotation_deg
    assert len(from_raw) > 50 and abs(raw.rotation_deg) == pytest.approx(turn_deg, abs=0.5)


def test_rotation_measured_ahead_only_from_the_image_tracked_before(pal_camera, scenes):
    """`prepare` measures the rotation from the image prepared before; a frame prepared but
    never tracked must not lend its rotation: the tracker then measures from its own
    previous image."""
    texture = scenes.make_texture(seed=6)
    images = [scenes.masked(scenes.warp(texture, 3.0 * k, (k, 0.5 * k))[0], pal_camera)
              for k in range(3)]
    preparer, tracker = (FeatureTracker(pal_camera, DETECTOR, CONFIG) for _ in range(2))
    prepared = [preparer.prepare(image) for image in images]
    assert prepared[0].rotation is None
    assert abs(prepared[1].rotation[1]) == pytest.approx(3.0, abs=0.5)
    tracker.track(prepared[0])
    tracker.track(prepared[2])  # frame 1 skipped: its measurement (from frame 1) is not used
    assert abs(tracker.rotation_deg) == pytest.approx(6.0, abs=0.5)


def test_rgb_images_and_wrong_sizes(pal_camera, scenes):
    tracker = FeatureTracker(pal_camera, DETECTOR, CONFIG)
    grey = scenes.masked(scenes.make_texture(), pal_camera)
    tracks = tracker.track(np.repeat(grey[:, :, None], 3, axis=2))
    assert len(tracks) == 150
    with pytest.raises(ValueError):
        tracker.track(grey[:100])
    with pytest.raises(ValueError):
        tracker.track(grey.astype(np.float32))
    with pytest.raises(RuntimeError):
        FeatureTracker(pal_camera, DETECTOR, CONFIG).replenish()


@pytest.mark.parametrize("ncc_blur_sigma_px", [0.0, 1.0])
def test_cached_patches_give_the_same_result(pal_camera, scenes, ncc_blur_sigma_px):
    """The appearance check keeps each survivor's patch for the next frame; re-sampling it from
    the previous image must give the same tracks."""
    texture = scenes.make_texture(seed=6)
    config = TrackerConfig(ncc_blur_sigma_px=ncc_blur_sigma_px)
    cached = FeatureTracker(pal_camera, DETECTOR, config)
    fresh = FeatureTracker(pal_camera, DETECTOR, dataclasses.replace(config, reuse_patches=False))
    for k in range(5):
        image = scenes.masked(scenes.warp(texture, 1.5 * k, (0.7 * k, -0.4 * k))[0], pal_camera)
        a, b = cached.track(image), fresh.track(image)
        np.testing.assert_array_equal(a.ids, b.ids)
        np.testing.assert_array_equal(a.pixels, b.pixels)
    assert len(a) > 20 and config.min_ncc > 0  # the check ran on many tracks


def test_pinhole_tracking(pinhole_camera, scenes):
    _, first, tracks, matrix = two_frames(pinhole_camera, scenes, shift=(2.5, -1.5))
    errors = errors_against_truth(tracks, matrix, scenes)
    assert len(errors) >= 0.9 * len(first)
    assert np.median(errors) < 0.05


@pytest.mark.parametrize(("size", "levels"), [
    ((1280, 960), 4), ((640, 480), 3), ((1241, 376), 4), ((2560, 1920), 5), ((320, 240), 2), ((40, 30), 0),
])
def test_the_pyramid_keeps_its_reach_a_share_of_the_image(size, levels):
    assert pyramid_levels_for(TrackerConfig(), *size) == levels
    assert pyramid_levels_for(TrackerConfig(scale_pyramid_to_image=False), *size) == 4


@pytest.mark.parametrize("bad", [dict(window_px=20), dict(pyramid_levels=-1), dict(fb_threshold_px=0.0),
                                 dict(min_ncc=1.5), dict(ncc_window_px=4), dict(replenish_fraction=2.0),
                                 dict(ncc_blur_sigma_px=-1.0)])
def test_tracker_config_rejects_bad_values(bad):
    with pytest.raises(ValueError):
        TrackerConfig(**bad)


@pytest.mark.parametrize("angle_deg", [-14.0, -3.0, 0.0, 5.5, 12.0])
def test_image_rotation_is_measured_about_the_centre(pal_camera, scenes, angle_deg):
    texture = scenes.make_texture(seed=8)
    rotation = ImageRotation(pal_camera.annulus_center, *pal_camera.annulus)
    before = rotation.polar(scenes.masked(scenes.warp(texture)[0], pal_camera))
    after = rotation.polar(scenes.masked(scenes.warp(texture, angle_deg)[0], pal_camera))
    measured, response = rotation.between(before, after)
    # scenes.warp turns towards +y from +x: clockwise on screen, the opposite of cv2's sign
    assert measured == pytest.approx(-angle_deg, abs=0.3)
    assert response > 0.3


@pytest.mark.parametrize("ncc_blur_sigma_px", [0.0, 1.0])
def test_a_fast_yaw_is_tracked_by_derotating(pal_camera, scenes, ncc_blur_sigma_px):
    """12 deg about the axis between two frames: KLT's windows do not rotate, so on its own it
    lands half a pixel off; from the derotated previous image it is exact (and its smoothed
    image, for the appearance check, is derotated too)."""
    config = TrackerConfig(ncc_blur_sigma_px=ncc_blur_sigma_px)
    tracker, first, tracks, matrix = two_frames(pal_camera, scenes, angle_deg=12.0, config=config, seed=9)
    errors = errors_against_truth(tracks, matrix, scenes)
    assert tracker.rotation_deg == pytest.approx(-12.0, abs=0.3)
    assert len(errors) >= 0.95 * len(first)
    assert np.median(errors) < 0.02
    plain = TrackerConfig(derotate_min_deg=0.0)
    tracker, _, plain_tracks, _ = two_frames(pal_camera, scenes, angle_deg=12.0, config=plain, seed=9)
    assert tracker.rotation_deg == 0.0
    assert np.median(errors_against_truth(plain_tracks, matrix, scenes)) > 0.2


def test_a_small_rotation_or_a_shift_is_left_to_klt(pal_camera, scenes):
    tracker, *_ = two_frames(pal_camera, scenes, shift=(4.3, 2.1))
    assert abs(tracker.rotation_deg) < TrackerConfig().derotate_min_deg


def test_a_frame_that_loses_every_track_is_survived(pal_camera, scenes):
    """A blank frame (lens covered, exposure dropout) loses every track; the tracker goes on and
    detects afresh when texture returns."""
    texture = scenes.make_texture(seed=3)
    tracker = FeatureTracker(pal_camera, DETECTOR, CONFIG)
    textured = scenes.masked(scenes.warp(texture)[0], pal_camera)
    assert len(tracker.track(textured)) == 150
    blank = scenes.masked(np.full_like(textured, 128), pal_camera)
    lost = tracker.track(blank)
    assert len(lost) == 0 and len(tracker.lost_ids) == 150
    assert len(tracker.track(textured)) == 150


def test_find_locates_older_points_after_a_turn_and_a_shift(pal_camera, scenes):
    """Points of frame 0 found in a frame turned by 30 deg about the centre and shifted, from
    guesses up to 3 px off: KLT on the turned template tiles lands on the truth."""
    texture = scenes.make_texture(seed=5)
    tracker = FeatureTracker(pal_camera, DETECTOR, CONFIG)
    first = tracker.track(scenes.masked(scenes.warp(texture)[0], pal_camera))
    template = tracker.image.copy()
    image, matrix = scenes.warp(texture, 30.0, (2.0, -1.0))
    tracker.track(scenes.masked(image, pal_camera))
    truth = scenes.apply(matrix, first.pixels)
    inside = pal_camera.project(pal_camera.unproject(truth))[1]
    guess = truth + np.random.default_rng(0).uniform(-3, 3, truth.shape)
    pixels, found = tracker.find(template, first.pixels[inside], guess[inside])
    assert found.mean() > 0.8
    errors = np.linalg.norm(pixels[found] - truth[inside][found], axis=1)
    assert np.median(errors) < 0.05 and np.percentile(errors, 95) < 0.2


def test_find_does_not_find_points_behind_an_occluder(pal_camera, scenes):
    """Where a flat grey occluder now covers the points, or the guess lies on other texture,
    nothing is found."""
    texture = scenes.make_texture(seed=6)
    tracker = FeatureTracker(pal_camera, DETECTOR, CONFIG)
    first = tracker.track(scenes.masked(scenes.warp(texture)[0], pal_camera))
    template = tracker.image.copy()
    image = scenes.warp(texture, 0.0, (1.0, 0.5))[0].copy()
    image[:, :160] = 90  # the left half occluded
    tracker.track(scenes.masked(image, pal_camera))
    truth = first.pixels + np.float32([1.0, 0.5])
    left = truth[:, 0] < 150
    _, found = tracker.find(template, first.pixels, truth)
    assert not found[left].any()
    assert found[~left].mean() > 0.8
    # From guesses 30 px off (outside their tiles) hardly any is found (the odometry also
    # checks a found point against its projection).
    _, far = tracker.find(template, first.pixels[~left], truth[~left] + np.float32([0.0, 30.0]))
    assert far.mean() < 0.05


def test_revive_tracks_old_ids_again_in_id_order(pal_camera, scenes):
    texture = scenes.make_texture(seed=7)
    tracker = FeatureTracker(pal_camera, DETECTOR, CONFIG)
    tracks = tracker.track(scenes.masked(scenes.warp(texture)[0], pal_camera))
    drop = np.zeros(len(tracks), bool)
    drop[::3] = True
    gone_ids, gone_pixels = tracks.ids[drop], tracks.pixels[drop]
    tracker.remove(drop)
    revived = tracker.revive(gone_ids, gone_pixels, ref_label=np.full(len(gone_ids), 4),
                             ref_set=np.full(len(gone_ids), 16, np.uint64))
    assert np.all(np.diff(revived.ids) > 0) and len(revived) == len(tracks)
    rows = np.isin(revived.ids, gone_ids)
    assert np.all(revived.age[rows] == 0) and np.all(revived.ref_label[rows] == 4)
    assert np.all(revived.ref_set[rows] == 16) and np.all(revived.ref_set[~rows] == 0)
    image, matrix = scenes.warp(texture, 0.0, (2.0, 1.0))
    moved = tracker.track(scenes.masked(image, pal_camera))
    again = np.isin(moved.ids, gone_ids)
    assert again.sum() > 0.9 * len(gone_ids)
    assert np.median(errors_against_truth(moved.select(again), matrix, scenes)) < 0.05
    with pytest.raises(ValueError, match="not alive"):
        tracker.revive(moved.ids[:1], moved.pixels[:1])
    with pytest.raises(ValueError, match="gave out"):
        tracker.revive(np.array([10_000]), np.zeros((1, 2)))


def test_sampled_patches_are_bilinear_and_clamped_at_the_border():
    """The appearance check's patches against bilinear interpolation written out pixel by pixel,
    for points inside the image and near its edges (where the image is clamped)."""
    rng = np.random.default_rng(4)
    image = rng.integers(0, 256, (30, 40), dtype=np.uint8)
    pixels = np.array([[12.3, 7.8], [0.4, 0.2], [38.9, 29.6], [20.0, 15.0]], np.float32)
    half = 3
    patches = sample_patches(image, pixels, half)

    def at(x: int, y: int) -> float:
        return float(image[min(max(y, 0), 29), min(max(x, 0), 39)])

    for patch, (x, y) in zip(patches, pixels.astype(np.float64), strict=True):
        for dy in range(-half, half + 1):
            for dx in range(-half, half + 1):
                px, py = x + dx, y + dy
                x0, y0 = int(np.floor(px)), int(np.floor(py))
                fx, fy = px - x0, py - y0
                expected = ((1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x0 + 1, y0))
                            + fy * ((1 - fx) * at(x0, y0 + 1) + fx * at(x0 + 1, y0 + 1)))
                assert patch[dy + half, dx + half] == pytest.approx(expected, abs=1e-3)
