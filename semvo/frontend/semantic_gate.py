"""The semantic gate: label consistency across frames and a class policy, switchable separately.

Label consistency. Each observation of a track reads the *set* of classes in a (2w+1)^2 window
around its pixel in the annular label map (a uint64 bitmask over the class table; unknown (255)
and ids outside the table contribute nothing). The track's reference set is the first known
set; while the reference spans several classes (the track was born on a boundary), the first
later single-class observation inside it narrows the reference to that class. An observation is
consistent when its set intersects the reference set, or when it knows nothing (unknown never
decides). So a track on a boundary, or under 1-px label jitter, keeps seeing the reference class
in its window and stays consistent, while a track sliding from a car onto the road loses the car
class from its window and is not. A correspondence is usable only when both of its frames'
observations were consistent; after `max_inconsistent_frames` consecutive inconsistent
observations the track is marked inconsistent for good.

Class policy. A track whose reference class (the class at the pixel when the reference was
taken, or in `PolicyMode.WINDOW` any class of the reference set) is in `drop_classes` (default:
the dynamic classes of the table, and sky) is dropped. With `policy_verifies_motion` (default
on), a track of a dynamic class in `verified_classes` (default: car) is not dropped at once but
put on probation (`on_probation`): the odometry uses it while the geometry agrees that it is
static and drops it for good the first time its landmark is an outlier of the frame's absolute
pose or of the window's bundle adjustment. With `probation_by_object` (default on) such catches
are pooled per object, the connected region of the class in the frame's label map: two caught
tracks, or a quarter of the object's probation tracks, catch the whole object, and the landmarks
of its tracks leave the map.

The decision rule, and why: labels tell what *can* move, geometry tells what *does*, and each
is trusted where it is reliable. People, riders and bicycles are dropped on their label alone:
they are nearly always moving in the scenes this is for, their limbs move even when they stand,
and the classic hard case, a group walking along with the robot at its speed, looks static to
any geometric test. Cars are rigid and often parked, and a parked car is near, well-textured,
high-parallax structure (DynaSLAM lost accuracy on KITTI by dropping them); a moving car breaks
the geometry at once and visibly, so the geometry decides, per object. Sky is dropped (nothing
there is static at a finite depth). `mover_margin_px` (off by default) also drops tracks beside
the classes dropped at once. The measurements behind the defaults are in eval/STUDIES.md,
section `semantics.gate` (the gate on campus-crowd).

Call `update` once per frame on the tracker's tracks; calling it again in the same frame (e.g.
after a keyframe replenishment) only reads labels for the tracks not yet labelled that frame.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from enum import StrEnum

import cv2
import numpy as np

from semvo.classes import UNKNOWN_LABEL, ClassTable
from semvo.frontend.tracks import Tracks

MAX_CLASSES = 64

DEFAULT_VERIFIED_CLASSES = ("car",)
"""The classes whose motion the geometry decides by default (`verified_classes` None): rigid,
and often parked."""


class PolicyMode(StrEnum):
    """What the class policy looks at: the reference class, or every class of the reference set."""

    LABEL = "label"
    WINDOW = "window"


@dataclass(frozen=True)
class SemanticGateConfig:
    """Switches and parameters of the semantic gate."""

    consistency: bool = True
    """Reject correspondences whose labels disagree across their frames."""
    class_policy: bool = True
    """Reject tracks whose reference class is one of `drop_classes`."""
    drop_classes: tuple[str, ...] | None = None
    """Class names the policy drops; None: the dynamic classes of the class table, and sky."""
    window_px: int = 2
    """Half side of the label window: the set is read over (2 w + 1)^2 pixels around the track."""
    max_inconsistent_frames: int = 2
    """Consecutive inconsistent observations after which a track is inconsistent for good
    (a single one already makes that frame's correspondences unusable)."""
    policy_mode: PolicyMode = PolicyMode.LABEL
    """LABEL: drop by the reference class; WINDOW: drop if any class of the reference set is
    dropped (stricter at object silhouettes, but also drops e.g. rooflines against the sky)."""
    policy_guides_detection: bool = False
    """With the class policy on, new corners are not detected where the policy would drop them
    at once (on the dropped classes; in WINDOW mode also within `window_px` of them), so their
    share of the feature budget goes to the classes that are kept. Off by default: it changed
    the accuracy only within chance (eval/STUDIES.md, section `semantics.gate.policy_guides_detection`)."""
    policy_verifies_motion: bool = True
    """With the class policy on, tracks of the dynamic classes in `verified_classes` are put on
    probation instead of being dropped (`GateResult.on_probation`): the odometry uses them
    while their landmark agrees with the geometry, and drops the track for good at the first
    frame its landmark is a RANSAC or bundle-adjustment outlier (other landmarks get
    `landmark_max_outlier_frames` and may be mapped again). Static classes in the list (sky)
    are still dropped at once. Class ids tell what *can* move; this lets the geometry tell what
    does, so parked cars (near, static, high-parallax structure) keep serving
    (eval/STUDIES.md, section `semantics.gate.policy_verifies_motion`)."""
    verified_classes: tuple[str, ...] | None = None
    """With `policy_verifies_motion`, the dynamic classes whose tracks go on probation; the other
    dynamic classes in `drop_classes` are dropped at once. None: those of DEFAULT_VERIFIED_CLASSES
    (car) that the class table has among the dynamic classes dropped."""
    probation_by_object: bool = True
    """With `policy_verifies_motion`, an object is caught moving as a whole: when at least
    `object_caught_tracks` of the probation tracks in one connected region of a verified class
    (8-connected in the frame's label map), or a quarter of them, are caught in a frame, every
    probation track in that region is caught with them (DS-SLAM's moving-consistency per object)."""
    object_caught_tracks: int = 2
    """Caught tracks that make their whole object caught (`probation_by_object`)."""
    mover_margin_px: int = 0
    """With the class policy on, a track is dropped when a pixel of a dynamic class that the
    policy drops at once (not one on probation) lies within this many pixels of it: a static
    point beside a moving object is about to be occluded or dragged along its silhouette (a
    T-junction, which keeps the static class in its label window), and a network's boundaries
    of people are a few pixels off. 0: off."""

    def __post_init__(self):
        if self.window_px < 0:
            raise ValueError(f"window_px must be >= 0, got {self.window_px}")
        if self.max_inconsistent_frames < 1:
            raise ValueError(f"max_inconsistent_frames must be >= 1, got {self.max_inconsistent_frames}")
        if self.mover_margin_px < 0:
            raise ValueError(f"mover_margin_px must be >= 0, got {self.mover_margin_px}")
        if self.object_caught_tracks < 1:
            raise ValueError(f"object_caught_tracks must be >= 1, got {self.object_caught_tracks}")
        object.__setattr__(self, "policy_mode", PolicyMode(self.policy_mode))
        if self.drop_classes is not None:
            object.__setattr__(self, "drop_classes", tuple(self.drop_classes))
        if self.verified_classes is not None:
            object.__setattr__(self, "verified_classes", tuple(self.verified_classes))


@dataclass(frozen=True)
class GateResult:
    """The gate's verdict for the rows of the tracks it was given.

    usable: bool [N], the track's current correspondence may enter pose estimation.
    inconsistent: bool [N], rejected by label consistency this frame (switch on).
    dropped_by_policy: bool [N], rejected by the class policy (switch on).
    rejected: number of tracks rejected by semantics this frame.
    on_probation: bool [N], usable, but of a dynamic class that the policy keeps only while the
        geometry shows it static (`policy_verifies_motion`).
    object_ids: int32 [N], with `probation_by_object`, the object (connected region of verified
        classes in this frame's label map, ids from 1) that a probation track's pixel is on; 0 for
        no object, and everywhere without `probation_by_object`.
    """

    usable: np.ndarray
    inconsistent: np.ndarray
    dropped_by_policy: np.ndarray
    rejected: int
    on_probation: np.ndarray
    object_ids: np.ndarray

    @classmethod
    def pass_all(cls, n: int) -> GateResult:
        nothing = np.zeros(n, dtype=bool)
        return cls(np.ones(n, dtype=bool), nothing, nothing.copy(), 0, nothing.copy(),
                   np.zeros(n, dtype=np.int32))


def _single_class(sets: np.ndarray) -> np.ndarray:
    return (sets != 0) & ((sets & (sets - np.uint64(1))) == 0)


def _pixel_indices(pixels: np.ndarray, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rows, cols, finite) of `pixels` [N, 2] (x, y) in an image of `shape` (H, W): rounded to the
    nearest pixel and clipped to the image; non-finite pixels read (0, 0) and are False in `finite`."""
    pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    finite = np.all(np.isfinite(pixels), axis=1)
    pixels = np.where(finite[:, None], pixels, 0.0)
    cols = np.clip(np.rint(pixels[:, 0]).astype(np.intp), 0, shape[1] - 1)
    rows = np.clip(np.rint(pixels[:, 1]).astype(np.intp), 0, shape[0] - 1)
    return rows, cols, finite


def sample_label_sets(labels: np.ndarray, pixels: np.ndarray, window_px: int,
                      bit_of_label: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Label sets and centre labels of pixels in a label map, by direct window reads.

    Args:
        labels: uint8 [H, W] class ids (255 unknown).
        pixels: [N, 2] (x, y); rounded to the nearest pixel, windows clipped at the image border.
        window_px: half side w of the (2w+1)^2 window.
        bit_of_label: uint64 [256], the bit of each class id (0 for unknown / unlisted ids).
    Returns:
        sets uint64 [N] (bitwise or of the window's bits) and centre labels uint8 [N].
    """
    height, width = labels.shape
    rows, cols, finite = _pixel_indices(pixels, labels.shape)
    offsets = np.arange(-window_px, window_px + 1, dtype=np.intp)
    window_rows = np.clip(rows[:, None, None] + offsets[None, :, None], 0, height - 1)
    window_cols = np.clip(cols[:, None, None] + offsets[None, None, :], 0, width - 1)
    window = labels[window_rows, window_cols].reshape(len(rows), -1)
    sets = np.bitwise_or.reduce(bit_of_label[window], axis=1)
    centre = labels[rows, cols]
    sets[~finite] = 0
    centre[~finite] = UNKNOWN_LABEL
    return sets, centre


class SemanticGate:
    """Label consistency and class policy over `Tracks`.

    Args:
        config: the switches and parameters.
        class_table: the classes of the label maps (at most 64).
    Raises:
        ValueError: a name in `drop_classes` is not in the class table, or the table is too large.
    """

    def __init__(self, config: SemanticGateConfig | None, class_table: ClassTable):
        self.config = config or SemanticGateConfig()
        if len(class_table) > MAX_CLASSES:
            raise ValueError(f"the semantic gate handles at most {MAX_CLASSES} classes, "
                             f"{class_table.source} has {len(class_table)}")
        self.class_table = class_table
        self.bit_of_label = np.zeros(256, dtype=np.uint64)
        self._label_of_bit = np.full(MAX_CLASSES, UNKNOWN_LABEL, dtype=np.uint8)
        for position, cls in enumerate(class_table):
            self.bit_of_label[cls.id] = np.uint64(1) << np.uint64(position)
            self._label_of_bit[position] = cls.id
        names = self.config.drop_classes
        if names is None:
            names = tuple(c.name for c in class_table if c.dynamic or c.name == "sky")
        known = {c.name for c in class_table}
        unknown = [name for name in names if name not in known]
        if unknown:
            raise ValueError(f"drop_classes {unknown} not in {class_table.source} "
                             f"(classes: {', '.join(sorted(known))})")
        self.drop_names = tuple(names)
        verified = self.config.verified_classes
        if verified is None:
            verified = tuple(name for name in DEFAULT_VERIFIED_CLASSES
                             if name in names and class_table[name].dynamic)
        else:
            wrong = [name for name in verified if name not in names or not class_table[name].dynamic]
            if wrong:
                raise ValueError(f"verified_classes {wrong}: not dynamic classes of drop_classes "
                                 f"({', '.join(names)})")
        self._drop_label = np.zeros(256, dtype=bool)
        self._drop_bits = np.uint64(0)
        self._probation_label = np.zeros(256, dtype=bool)  # dropped classes verified by geometry
        self._mover_label = np.zeros(256, dtype=bool)  # dynamic classes dropped at once
        self._drop_at_once_bits = np.uint64(0)
        for name in names:
            cls = class_table[name]
            self._drop_label[cls.id] = True
            self._drop_bits |= self.bit_of_label[cls.id]
            if cls.dynamic and self.config.policy_verifies_motion and name in verified:
                self._probation_label[cls.id] = True
            else:
                self._drop_at_once_bits |= self.bit_of_label[cls.id]
                self._mover_label[cls.id] = cls.dynamic

    def update(self, tracks: Tracks, labels_annular: np.ndarray | None) -> GateResult:
        """Read this frame's labels for the tracks, update their semantic state, give the verdict.

        Args:
            tracks: the tracker's tracks of this frame (their semantic fields are updated).
            labels_annular: uint8 [H, W] label map on the raw image, or None (semantics off:
                everything passes and nothing is updated).
        """
        if labels_annular is None:
            return GateResult.pass_all(len(tracks))
        labels_annular = np.asarray(labels_annular)
        if labels_annular.dtype != np.uint8 or labels_annular.ndim != 2:
            raise ValueError(f"labels must be uint8 [H, W], got {labels_annular.dtype} "
                             f"{labels_annular.shape}")
        fresh = np.flatnonzero(tracks.labelled_frame != tracks.frame)
        if len(fresh):
            self._observe(tracks, labels_annular, fresh)
        verdict = self._verdict(tracks)
        margin = self.config.mover_margin_px
        if self.config.class_policy and margin > 0 and len(tracks):
            near = self._near_movers(labels_annular, tracks.pixels, margin) & verdict.usable
            if near.any():
                verdict = dataclasses.replace(
                    verdict,
                    usable=verdict.usable & ~near,
                    dropped_by_policy=verdict.dropped_by_policy | near,
                    rejected=verdict.rejected + int(near.sum()),
                    on_probation=verdict.on_probation & ~near,
                )
        if self.config.probation_by_object and verdict.on_probation.any():
            verdict.object_ids[verdict.on_probation] = self._objects_at(
                labels_annular, tracks.pixels[verdict.on_probation])
        return verdict

    def _near_movers(self, labels: np.ndarray, pixels: np.ndarray, margin: int) -> np.ndarray:
        """bool [N]: whether a pixel of a dynamic class dropped at once lies within `margin` px
        (a square window) of each of `pixels` [N, 2] (x, y), rounded."""
        movers = self._mover_label[labels].view(np.uint8)
        if not movers.any():
            return np.zeros(len(pixels), dtype=bool)
        near = cv2.dilate(movers, np.ones((2 * margin + 1, 2 * margin + 1), np.uint8))
        rows, cols, finite = _pixel_indices(pixels, labels.shape)
        return (near[rows, cols] > 0) & finite

    def _objects_at(self, labels: np.ndarray, pixels: np.ndarray) -> np.ndarray:
        """int32 [N]: the 8-connected region of verified-class pixels (ids from 1, 0 = none) at
        each of `pixels` [N, 2] (x, y), rounded."""
        verified = self._probation_label[labels].view(np.uint8)
        _, regions = cv2.connectedComponents(verified, connectivity=8, ltype=cv2.CV_32S)
        rows, cols, finite = _pixel_indices(pixels, labels.shape)
        return np.where(finite, regions[rows, cols], 0)

    def agrees(self, ref_set: np.ndarray, pixels: np.ndarray,
               labels_annular: np.ndarray | None) -> np.ndarray:
        """bool [N]: with label consistency on, whether the label windows at `pixels` [N, 2]
        intersect the reference sets `ref_set` (uint64 [N]); unknown on either side agrees, and
        everything agrees when consistency is off or there are no labels. For a lost track
        found again: it must be back on its own class."""
        agree = np.ones(len(ref_set), dtype=bool)
        if labels_annular is None or not self.config.consistency or len(ref_set) == 0:
            return agree
        sets, _ = sample_label_sets(np.asarray(labels_annular), pixels, self.config.window_px,
                                    self.bit_of_label)
        ref_set = np.asarray(ref_set, dtype=np.uint64)
        return (sets == 0) | (ref_set == 0) | ((sets & ref_set) != 0)

    def detection_mask(self, labels_annular: np.ndarray | None) -> np.ndarray | None:
        """bool [H, W], where the policy would drop a corner born there: pixels of the classes
        dropped at once (LABEL mode: a newborn's reference is its own pixel's class; classes on
        probation are not dropped at birth), and in WINDOW mode every pixel within `window_px` of
        them. None when there are no labels, the policy is off, or `policy_guides_detection` is off."""
        cfg = self.config
        if labels_annular is None or not cfg.class_policy or not cfg.policy_guides_detection:
            return None
        dropped = (self._drop_label & ~self._probation_label)[np.asarray(labels_annular)].view(np.uint8)
        if cfg.policy_mode is PolicyMode.WINDOW and cfg.window_px > 0:
            side = 2 * cfg.window_px + 1
            dropped = cv2.dilate(dropped, np.ones((side, side), np.uint8))
        return dropped.view(bool)

    def _observe(self, tracks: Tracks, labels: np.ndarray, rows: np.ndarray) -> None:
        sets, centre = sample_label_sets(labels, tracks.pixels[rows], self.config.window_px,
                                         self.bit_of_label)
        ref_set, ref_label = tracks.ref_set[rows], tracks.ref_label[rows]
        known = sets != 0
        has_ref = ref_set != 0
        ok = ~known | ~has_ref | ((sets & ref_set) != 0)
        # The reference: the first known set, narrowed once to a single class inside it.
        take = known & (~has_ref | (~_single_class(ref_set) & _single_class(sets) & ok))
        centre_known = (self.bit_of_label[centre] & sets) != 0
        lowest = sets & (~sets + np.uint64(1))
        lowest_label = self._label_of_bit[np.log2(np.maximum(lowest, 1).astype(np.float64)).astype(np.intp)]
        ref_set = np.where(take, sets, ref_set)
        ref_label = np.where(take, np.where(centre_known, centre, lowest_label), ref_label)
        bad_run = np.where(ok, np.where(known, 0, tracks.bad_run[rows]), tracks.bad_run[rows] + 1)
        tracks.ref_set[rows] = ref_set
        tracks.ref_label[rows] = ref_label
        tracks.label[rows] = centre
        tracks.label_set[rows] = sets
        # A correspondence spans the previous frame too: its observation must have agreed.
        tracks.pair_ok[rows] = ok & (tracks.label_ok[rows] | (tracks.age[rows] == 0))
        tracks.label_ok[rows] = ok
        tracks.bad_run[rows] = bad_run
        tracks.inconsistent[rows] |= bad_run >= self.config.max_inconsistent_frames
        tracks.labelled_frame[rows] = tracks.frame

    def _verdict(self, tracks: Tracks) -> GateResult:
        n = len(tracks)
        inconsistent = np.zeros(n, dtype=bool)
        dropped = np.zeros(n, dtype=bool)
        if self.config.consistency:
            inconsistent = tracks.inconsistent | ~tracks.pair_ok
        probation = np.zeros(n, dtype=bool)
        if self.config.class_policy:
            if self.config.policy_mode is PolicyMode.WINDOW:
                dropped = (tracks.ref_set & self._drop_bits) != 0
                movable = dropped & ((tracks.ref_set & self._drop_at_once_bits) == 0)
            else:
                dropped = self._drop_label[tracks.ref_label]
                movable = self._probation_label[tracks.ref_label]
            if self.config.policy_verifies_motion:
                probation = movable
                dropped = dropped & ~movable
        rejected = inconsistent | dropped
        return GateResult(~rejected, inconsistent, dropped, int(rejected.sum()), probation & ~rejected,
                          np.zeros(n, dtype=np.int32))


class MotionProbation:
    """The tracks on probation (`policy_verifies_motion`): tracks of classes that can move, kept
    while the geometry shows them static, and those caught moving, which are dropped for good.

    The gate names the tracks on probation each frame (`GateResult.on_probation`); the odometry
    reports a probation track whose landmark disagrees with the geometry (`catch`). With
    `object_caught_tracks` (the gate's `probation_by_object`), the catches of one frame are
    pooled per object (`GateResult.object_ids` of that frame): an object with at least that many
    caught tracks, or with a quarter of its probation tracks caught, is caught whole at the next
    `note`, so a moving car goes at once rather than track by track.
    """

    def __init__(self, object_caught_tracks: int | None = None) -> None:
        self._object_caught_tracks = object_caught_tracks
        self._movable_ids: set[int] = set()  # by the latest verdict
        self._caught_ids: set[int] = set()
        self._object_of: dict[int, int] = {}  # probation track id -> its object, latest verdict
        self._caught_since_note: list[int] = []

    def note(self, ids: np.ndarray, gate: GateResult) -> np.ndarray:
        """Update the movable set from this frame's verdict on the tracks `ids` [N]; returns
        bool [N], the tracks caught moving earlier (to be dropped)."""
        if self._caught_since_note:
            self._catch_objects()
        if gate.on_probation.any() or self._movable_ids:
            self._movable_ids.difference_update(ids[gate.usable & ~gate.on_probation].tolist())
            self._movable_ids.update(ids[gate.on_probation].tolist())
        if self._object_caught_tracks is not None:
            on_object = gate.on_probation & (gate.object_ids > 0)
            self._object_of = dict(zip(ids[on_object].tolist(), gate.object_ids[on_object].tolist(),
                                       strict=True))
        if not self._caught_ids:
            return np.zeros(len(ids), dtype=bool)
        return np.isin(ids, np.fromiter(self._caught_ids, np.int64))

    def catch(self, track_id: int) -> bool:
        """The landmark of track `track_id` disagreed with the geometry: whether the track was on
        probation, i.e. is caught moving now (its landmark and track are to be dropped)."""
        if track_id not in self._movable_ids:
            return False
        self._movable_ids.discard(track_id)
        self._caught_ids.add(track_id)
        if self._object_caught_tracks is not None:
            self._caught_since_note.append(track_id)
        return True

    def _catch_objects(self) -> None:
        """Catch every probation track of the objects that enough of this frame's catches fell on."""
        caught, self._caught_since_note = self._caught_since_note, []
        members: dict[int, list[int]] = {}
        for track_id, object_id in self._object_of.items():
            members.setdefault(object_id, []).append(track_id)
        hits: dict[int, int] = {}
        for track_id in caught:
            if track_id in self._object_of:
                hits[self._object_of[track_id]] = hits.get(self._object_of[track_id], 0) + 1
        for object_id, count in hits.items():
            if count >= self._object_caught_tracks or 4 * count >= len(members[object_id]):
                for track_id in members[object_id]:
                    if track_id in self._movable_ids:
                        self._movable_ids.discard(track_id)
                        self._caught_ids.add(track_id)

    def forget(self, track_ids: list[int]) -> None:
        """The tracks `track_ids` were removed from the tracker: no need to recognise them again."""
        self._caught_ids.difference_update(track_ids)
