"""The semantic gate: label consistency across frames (robust at boundaries) and class policy."""

import dataclasses

import numpy as np
import pytest

from semvo.classes import UNKNOWN_LABEL
from semvo.frontend import (
    DetectorConfig,
    FeatureTracker,
    GateResult,
    MotionProbation,
    PolicyMode,
    SemanticGate,
    SemanticGateConfig,
    TrackerConfig,
    Tracks,
    sample_label_sets,
)

ROAD, BUILDING, CAR, PERSON, SKY = 0, 6, 12, 13, 16


def split_labels(boundary_col, left=CAR, right=ROAD, shape=(120, 160)) -> np.ndarray:
    """Columns < boundary_col (an int or one per row) are `left`, the others `right`."""
    cols = np.arange(shape[1])[None, :]
    boundary = np.broadcast_to(np.asarray(boundary_col).reshape(-1, 1), (shape[0], 1))
    return np.where(cols < boundary, left, right).astype(np.uint8)


def start(pixels) -> Tracks:
    pixels = np.asarray(pixels, dtype=np.float32).reshape(-1, 2)
    return Tracks.new(0, np.arange(len(pixels)), pixels)


def move(tracks: Tracks, pixels) -> Tracks:
    """What the tracker does between frames: same rows, new pixels, one frame older."""
    moved = tracks.select(np.arange(len(tracks)))
    moved.frame += 1
    moved.prev_pixels = tracks.pixels
    moved.pixels = np.asarray(pixels, dtype=np.float32).reshape(-1, 2)
    moved.age = tracks.age + 1
    return moved


@pytest.fixture
def gate(class_table) -> SemanticGate:
    return SemanticGate(SemanticGateConfig(class_policy=False), class_table)


def test_label_sets_read_the_window(class_table, gate):
    labels = split_labels(50)
    sets, centre = sample_label_sets(labels, np.array([[40.0, 60.0], [49.4, 60.0], [52.0, 60.0],
                                                       [0.0, 0.0], [np.nan, 3.0]]), 2, gate.bit_of_label)
    car, road = gate.bit_of_label[CAR], gate.bit_of_label[ROAD]
    np.testing.assert_array_equal(sets, [car, car | road, road, car, 0])
    np.testing.assert_array_equal(centre, [CAR, CAR, ROAD, CAR, UNKNOWN_LABEL])
    assert gate.bit_of_label[UNKNOWN_LABEL] == 0


def test_track_crossing_a_boundary_region_stays_consistent(gate):
    """A track jittering back and forth across a car/road boundary sees both classes in its
    window all along: consistent."""
    labels = split_labels(50)
    tracks = start([[50.0, 60.0]])
    for x in [49.0, 51.0, 48.5, 50.5, 51.5, 49.5, 48.0, 52.0]:
        result = gate.update(tracks, labels)
        assert result.usable.all() and not result.inconsistent.any()
        tracks = move(tracks, [[x, 60.0]])
    assert gate.update(tracks, labels).usable.all()


def test_track_sliding_from_a_car_onto_the_road_becomes_inconsistent(gate):
    labels = split_labels(50)
    tracks = start([[40.0, 60.0]])
    usable, permanent = [], []
    path = [44.0, 48.0, 51.0, 53.0, 56.0, 60.0, 40.0]
    for x in [None, *path]:
        if x is not None:
            tracks = move(tracks, [[x, 60.0]])
        result = gate.update(tracks, labels)
        usable.append(bool(result.usable[0]))
        permanent.append(bool(tracks.inconsistent[0]))
    # At 53 the window (51..55) holds road only: that frame's correspondence is out; the second
    # inconsistent frame marks the track for good, even back on the car.
    assert usable == [True, True, True, True, False, False, False, False]
    assert permanent == [False, False, False, False, False, True, True, True]
    assert tracks.ref_label[0] == CAR and tracks.label[0] == CAR


def test_track_born_on_a_boundary_narrows_its_reference(gate):
    labels = split_labels(50)
    tracks = start([[50.0, 60.0]])
    gate.update(tracks, labels)
    assert tracks.ref_set[0] == gate.bit_of_label[CAR] | gate.bit_of_label[ROAD]
    for x in [46.0, 44.0, 49.0, 52.0, 55.0]:  # into the car, then off it onto the road
        tracks = move(tracks, [[x, 60.0]])
        result = gate.update(tracks, labels)
    assert tracks.ref_set[0] == gate.bit_of_label[CAR] and tracks.ref_label[0] == CAR
    assert tracks.inconsistent[0] and not result.usable[0]


def test_one_pixel_label_jitter_does_not_flag_everything(class_table):
    """The segmentation's car/road boundary jitters by +-1 px per row and per frame; tracks sit at
    every column around it (with sub-pixel tracking noise). With the 5x5 window none is flagged;
    reading the single pixel would flag many."""
    rng = np.random.default_rng(0)
    xs = np.repeat(np.arange(42.0, 59.0), 4)
    ys = np.tile([20.0, 45.0, 70.0, 95.0], 17)
    outcome = {}
    for window in (2, 0):
        gate = SemanticGate(SemanticGateConfig(class_policy=False, window_px=window), class_table)
        tracks = start(np.c_[xs, ys])
        rejected = 0
        for k in range(30):
            if k:
                tracks = move(tracks, np.c_[xs, ys] + rng.normal(0, 0.2, (len(xs), 2)))
            labels = split_labels(50 + rng.integers(-1, 2, 120))
            rejected += gate.update(tracks, labels).rejected
        outcome[window] = (rejected, int(tracks.inconsistent.sum()))
    assert outcome[2] == (0, 0)
    assert outcome[0][1] > 5


def test_unknown_never_decides(gate):
    labels = split_labels(50)
    labels[:, 45:] = UNKNOWN_LABEL  # the road is unknown
    tracks = start([[70.0, 60.0], [40.0, 60.0]])
    gate.update(tracks, labels)
    assert tracks.ref_set[0] == 0 and tracks.ref_label[0] == UNKNOWN_LABEL
    for x in [60.0, 48.0, 44.0]:  # the first track moves from unknown onto the car
        tracks = move(tracks, [[x, 60.0], [47.0, 60.0]])  # the second from the car into unknown
        result = gate.update(tracks, labels)
        assert result.usable.all()
    assert tracks.ref_label[0] == CAR and tracks.ref_label[1] == CAR


def test_class_policy_drops_dynamic_classes_and_sky(class_table):
    labels = np.full((120, 160), ROAD, dtype=np.uint8)
    labels[:, 100:] = BUILDING
    labels[:30] = SKY
    labels[60:90, 20:60] = CAR
    pixels = [[40.0, 75.0], [80.0, 100.0], [130.0, 60.0], [80.0, 10.0]]  # car, road, building, sky
    gate = SemanticGate(SemanticGateConfig(policy_verifies_motion=False), class_table)
    assert set(gate.drop_names) == {"car", "person", "rider", "bicycle", "sky"}
    tracks = start(pixels)
    result = gate.update(tracks, labels)
    np.testing.assert_array_equal(result.dropped_by_policy, [True, False, False, True])
    np.testing.assert_array_equal(result.usable, [False, True, True, False])
    assert result.rejected == 2
    # By default the geometry decides about the car: it is on probation, sky is dropped.
    default = SemanticGate(SemanticGateConfig(), class_table).update(start(pixels), labels)
    np.testing.assert_array_equal(default.on_probation, [True, False, False, False])
    np.testing.assert_array_equal(default.usable, [True, True, True, False])
    custom = SemanticGate(SemanticGateConfig(drop_classes=("road",)), class_table)
    np.testing.assert_array_equal(custom.update(start(pixels), labels).usable, [True, False, True, True])
    off = SemanticGate(SemanticGateConfig(class_policy=False), class_table)
    assert off.update(start(pixels), labels).usable.all()


def test_policy_that_verifies_motion_puts_movable_classes_on_probation(class_table):
    """Dynamic classes are kept on probation (the odometry's geometry decides), sky is still
    dropped; in WINDOW mode a set touching a static dropped class is dropped."""
    labels = np.full((120, 160), ROAD, dtype=np.uint8)
    labels[:30] = SKY
    labels[60:90, 20:60] = CAR
    labels[30:38, 100:140] = CAR  # a car against the sky
    pixels = [[40.0, 75.0], [80.0, 100.0], [80.0, 10.0], [120.0, 31.0], [20.0, 75.0]]
    # car, road, sky, car/sky silhouette, car/road silhouette (window sets)
    verify = SemanticGate(SemanticGateConfig(policy_verifies_motion=True, consistency=False), class_table)
    result = verify.update(start(pixels), labels)
    np.testing.assert_array_equal(result.usable, [True, True, False, True, True])
    np.testing.assert_array_equal(result.on_probation, [True, False, False, True, True])
    np.testing.assert_array_equal(result.dropped_by_policy, [False, False, True, False, False])
    assert result.rejected == 1
    window = SemanticGate(SemanticGateConfig(policy_verifies_motion=True, consistency=False,
                                             policy_mode="window"), class_table)
    result = window.update(start(pixels), labels)
    np.testing.assert_array_equal(result.usable, [True, True, False, False, True])
    np.testing.assert_array_equal(result.on_probation, [True, False, False, False, True])
    # Probation is the policy's: with the policy off, or verification off, nobody is on it.
    for config in (SemanticGateConfig(policy_verifies_motion=True, class_policy=False),
                   SemanticGateConfig(policy_verifies_motion=False)):
        assert not SemanticGate(config, class_table).update(start(pixels), labels).on_probation.any()


def test_verified_classes_choose_which_movable_classes_go_on_probation(class_table):
    """With verified_classes=("car",) a car waits for the geometry's verdict, a person is dropped
    at once; a verified class must be a dynamic class the policy drops."""
    labels = np.full((120, 160), ROAD, dtype=np.uint8)
    labels[60:90, 20:60] = CAR
    labels[60:90, 100:120] = PERSON
    config = SemanticGateConfig(policy_verifies_motion=True, consistency=False, verified_classes=["car"])
    pixels = [[40.0, 75.0], [110.0, 75.0], [80.0, 20.0]]  # car, person, road
    result = SemanticGate(config, class_table).update(start(pixels), labels)
    np.testing.assert_array_equal(result.usable, [True, False, True])
    np.testing.assert_array_equal(result.on_probation, [True, False, False])
    for wrong in (["road"], ["sky"], ["unicorn"]):
        with pytest.raises(ValueError, match="verified_classes"):
            SemanticGate(SemanticGateConfig(policy_verifies_motion=True, verified_classes=wrong), class_table)


def test_objects_are_the_connected_regions_of_verified_classes(class_table):
    labels = np.full((120, 160), ROAD, dtype=np.uint8)
    labels[60:90, 20:60] = CAR
    labels[60:90, 100:140] = CAR
    config = SemanticGateConfig(policy_verifies_motion=True, consistency=False, probation_by_object=True)
    pixels = [[25.0, 65.0], [55.0, 85.0], [105.0, 65.0], [80.0, 20.0]]
    objects = SemanticGate(config, class_table).update(start(pixels), labels).object_ids
    assert objects[0] == objects[1] > 0 and objects[2] > 0 and objects[2] != objects[0]
    assert objects[3] == 0  # road: not on probation
    plain = SemanticGateConfig(policy_verifies_motion=True, consistency=False, probation_by_object=False)
    assert not SemanticGate(plain, class_table).update(start(pixels), labels).object_ids.any()


def test_tracks_beside_a_mover_are_dropped_within_the_margin(class_table):
    """mover_margin_px=4: road tracks 3 px from a person go, 6 px away they stay; a parked car on
    probation is no mover, so its neighbours stay; off (0), nothing beside a person goes."""
    labels = np.full((120, 160), ROAD, dtype=np.uint8)
    labels[40:80, 40:60] = PERSON
    labels[40:80, 100:130] = CAR
    pixels = [[63.0, 60.0], [66.0, 60.0], [50.0, 36.0], [97.0, 60.0], [50.0, 60.0]]
    config = SemanticGateConfig(consistency=False, policy_verifies_motion=True, verified_classes=["car"],
                                mover_margin_px=4)
    result = SemanticGate(config, class_table).update(start(pixels), labels)
    np.testing.assert_array_equal(result.usable, [False, True, False, True, False])
    np.testing.assert_array_equal(result.dropped_by_policy, [True, False, True, False, True])
    assert result.rejected == 3
    off = dataclasses.replace(config, mover_margin_px=0)
    np.testing.assert_array_equal(SemanticGate(off, class_table).update(start(pixels), labels).usable,
                                  [True, True, True, True, False])


def _probation_verdict(objects) -> GateResult:
    n = len(objects)
    objects = np.asarray(objects, dtype=np.int32)
    return GateResult(np.ones(n, bool), np.zeros(n, bool), np.zeros(n, bool), 0, objects > 0, objects)


def test_an_object_is_caught_whole_when_enough_of_its_tracks_are():
    """Tracks 0-7 on object 1, 8-11 on object 2, 12 not on probation: two catches on object 1
    catch all of it at the next frame; one catch on object 2 (a quarter of it) catches it too;
    without pooling per object only the caught tracks go."""
    ids = np.arange(13)
    objects = [1] * 8 + [2] * 4 + [0]
    for pooled, expected in ((True, list(range(12))), (False, [0, 1, 8])):
        probation = MotionProbation(2 if pooled else None)
        probation.note(ids, _probation_verdict(objects))
        assert probation.catch(0) and probation.catch(1) and probation.catch(8)
        assert not probation.catch(12)  # not on probation
        caught = probation.note(ids, _probation_verdict(objects))
        assert np.flatnonzero(caught).tolist() == expected


def test_one_catch_on_a_large_object_is_not_enough():
    ids = np.arange(10)
    probation = MotionProbation(2)
    probation.note(ids, _probation_verdict([1] * 10))
    probation.catch(3)
    assert np.flatnonzero(probation.note(ids, _probation_verdict([1] * 10))).tolist() == [3]


def test_policy_modes_at_a_silhouette(class_table):
    labels = split_labels(50)
    drop_at_once = SemanticGateConfig(consistency=False, policy_verifies_motion=False)
    label_mode = SemanticGate(drop_at_once, class_table)
    window_mode = SemanticGate(SemanticGateConfig(consistency=False, policy_verifies_motion=False,
                                                  policy_mode="window"), class_table)
    assert window_mode.config.policy_mode is PolicyMode.WINDOW
    assert label_mode.update(start([[51.0, 60.0]]), labels).usable.all()  # the road side
    assert not window_mode.update(start([[51.0, 60.0]]), labels).usable.any()


def test_switches_are_independent(class_table):
    labels = split_labels(50, left=BUILDING)
    gate = SemanticGate(SemanticGateConfig(consistency=False), class_table)
    tracks = start([[40.0, 60.0]])
    gate.update(tracks, labels)
    for x in [50.0, 56.0, 60.0]:  # building -> road
        tracks = move(tracks, [[x, 60.0]])
        result = gate.update(tracks, labels)
    assert result.usable.all() and not result.inconsistent.any()
    assert tracks.inconsistent[0]  # the state is kept, only the switch ignores it


def test_no_labels_passes_everything_and_keeps_the_state(gate):
    tracks = start([[40.0, 60.0], [60.0, 60.0]])
    result = gate.update(tracks, None)
    assert result.usable.all() and result.rejected == 0
    assert np.all(tracks.labelled_frame == -1) and np.all(tracks.ref_set == 0)


def test_updating_twice_in_a_frame_counts_once(gate):
    labels = split_labels(50)
    tracks = start([[40.0, 60.0]])
    gate.update(tracks, labels)
    tracks = move(tracks, [[56.0, 60.0]])
    for _ in range(3):
        result = gate.update(tracks, labels)
    assert tracks.bad_run[0] == 1 and not tracks.inconsistent[0] and not result.usable[0]


def test_config_errors(class_table):
    with pytest.raises(ValueError, match="carr"):
        SemanticGate(SemanticGateConfig(drop_classes=("carr",)), class_table)
    with pytest.raises(ValueError):
        SemanticGateConfig(window_px=-1)
    with pytest.raises(ValueError):
        SemanticGateConfig(policy_mode="majority")
    with pytest.raises(ValueError):
        SemanticGate(None, class_table).update(start([[1.0, 1.0]]), np.zeros((4, 4), dtype=np.int32))


def test_gate_state_lives_in_the_tracker(pal_camera, scenes, class_table):
    """The tracker carries the gate's per-track state from frame to frame; a track on a car
    region whose label moves away from it becomes inconsistent."""
    texture = scenes.make_texture(seed=8)
    tracker = FeatureTracker(pal_camera, DetectorConfig(max_features=150, min_distance_px=6),
                             TrackerConfig())
    gate = SemanticGate(SemanticGateConfig(class_policy=False), class_table)
    labels = np.full((240, 320), BUILDING, dtype=np.uint8)
    labels[:, 200:] = CAR
    first = tracker.track(scenes.masked(texture, pal_camera))
    gate.update(first, labels)
    on_car = first.ids[first.ref_label == CAR]
    labels[:, 200:] = ROAD  # the car left: what was seen there is road now
    tracks = tracker.track(scenes.masked(scenes.warp(texture, shift=(0.5, 0.0))[0], pal_camera))
    result = gate.update(tracks, labels)
    moved_car = np.isin(tracks.ids, on_car)
    assert moved_car.sum() > 10
    deep = moved_car & (tracks.pixels[:, 0] > 203)
    assert not result.usable[deep].any() and result.usable[~moved_car].all()
    assert np.all(tracks.ref_label[moved_car] == CAR)


def test_detection_mask_is_where_the_policy_would_drop_a_newborn(class_table):
    labels = np.full((120, 160), ROAD, dtype=np.uint8)
    labels[60:90, 20:60] = CAR
    labels[:30] = SKY
    gate = SemanticGate(SemanticGateConfig(window_px=2, policy_guides_detection=True,
                                           policy_verifies_motion=False), class_table)
    mask = gate.detection_mask(labels)
    assert mask.dtype == bool and mask.shape == labels.shape
    assert mask[75, 40] and mask[10, 80]  # car, sky
    assert not mask[75, 60] and not mask[45, 100]  # road next to the car, road
    pixels = np.argwhere(np.ones_like(labels, bool))[::37, ::-1].astype(np.float32)
    verdict = gate.update(start(pixels), labels)
    rows, cols = pixels[:, 1].astype(int), pixels[:, 0].astype(int)
    np.testing.assert_array_equal(mask[rows, cols], verdict.dropped_by_policy)
    window = SemanticGate(SemanticGateConfig(window_px=2, policy_mode="window", policy_guides_detection=True,
                                             policy_verifies_motion=False), class_table)
    rim = window.detection_mask(labels)
    assert rim[75, 61] and not rim[75, 63]  # WINDOW mode: also the car's rim, 2 px wide
    # A class on probation is not dropped at birth: corners may be born on a car.
    verifying = SemanticGate(SemanticGateConfig(policy_guides_detection=True), class_table)
    verified = verifying.detection_mask(labels)
    assert not verified[75, 40] and verified[10, 80]
    assert gate.detection_mask(None) is None
    policy_off = SemanticGateConfig(class_policy=False, policy_guides_detection=True)
    assert SemanticGate(policy_off, class_table).detection_mask(labels) is None
    assert SemanticGate(SemanticGateConfig(), class_table).detection_mask(labels) is None  # off by default


def test_tracker_replenishes_off_the_dropped_classes(class_table, pal_camera, scenes):
    """With the policy's mask, a replenishment puts no newborn on a car."""
    image = scenes.masked(scenes.make_texture(seed=7), pal_camera)
    labels = np.full(image.shape[:2], ROAD, dtype=np.uint8)
    labels[:, :160] = CAR
    config = SemanticGateConfig(policy_guides_detection=True, policy_verifies_motion=False)
    gate = SemanticGate(config, class_table)
    tracker = FeatureTracker(pal_camera, DetectorConfig(max_features=150, min_distance_px=6), TrackerConfig())
    tracks = tracker.track(image, avoid=gate.detection_mask(labels))
    assert len(tracks) > 40
    assert np.all(tracks.pixels[:, 0] >= 160 - 0.5)


def test_a_track_found_again_must_be_back_on_its_class(class_table, gate):
    """`agrees`: a lost building track found again agrees on the building or at its boundary,
    not inside the car now in front of it; unknown references and missing labels agree."""
    labels = split_labels(50, left=CAR, right=BUILDING)
    building = gate.bit_of_label[BUILDING]
    ref_set = np.array([building, building, building, 0], dtype=np.uint64)
    pixels = np.array([[80.0, 60.0], [49.0, 60.0], [20.0, 60.0], [20.0, 60.0]])
    np.testing.assert_array_equal(gate.agrees(ref_set, pixels, labels), [True, True, False, True])
    assert gate.agrees(ref_set, pixels, None).all()
    off = SemanticGate(SemanticGateConfig(consistency=False), class_table)
    assert off.agrees(ref_set, pixels, labels).all()
