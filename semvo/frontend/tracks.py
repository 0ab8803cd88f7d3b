"""`Tracks`: the tracked features of one frame as parallel numpy arrays (no per-track objects)."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from semvo.classes import UNKNOWN_LABEL


@dataclass
class Tracks:
    """Features alive in frame `frame`, one row per track, rows sorted by increasing id.

    Geometry (written by the tracker):
        ids: int64 [N], unique and increasing over the life of a tracker.
        pixels: float32 [N, 2], (x, y) in the current frame.
        prev_pixels: float32 [N, 2], (x, y) in the previous frame; NaN for tracks born this frame.
        age: int32 [N], frames since birth (0 = born this frame, i.e. no correspondence yet).

    Semantic state (written by `SemanticGate.update`; a label set is a uint64 bitmask over the
    positions of the classes in the class table, 0 = nothing known):
        label: uint8 [N], class id at the tracked pixel in the latest labelled frame (255 unknown).
        label_set: uint64 [N], classes seen in the window around the pixel in that frame.
        ref_label: uint8 [N], the track's reference class (255 until one is known).
        ref_set: uint64 [N], the track's reference label set (0 until one is known).
        label_ok: bool [N], the latest observation agreed with the reference.
        pair_ok: bool [N], so did the one before it (the correspondence's both ends agree).
        bad_run: int32 [N], consecutive observations that disagreed with the reference.
        inconsistent: bool [N], permanently inconsistent (bad_run reached the gate's limit).
        labelled_frame: int64 [N], the frame whose labels were read last (-1 = never).
    """

    frame: int
    ids: np.ndarray
    pixels: np.ndarray
    prev_pixels: np.ndarray
    age: np.ndarray
    label: np.ndarray
    label_set: np.ndarray
    ref_label: np.ndarray
    ref_set: np.ndarray
    label_ok: np.ndarray
    pair_ok: np.ndarray
    bad_run: np.ndarray
    inconsistent: np.ndarray
    labelled_frame: np.ndarray

    @classmethod
    def new(cls, frame: int, ids: np.ndarray, pixels: np.ndarray) -> Tracks:
        """Tracks born in `frame` at `pixels` [N, 2], with no semantic state yet."""
        n = len(ids)
        return cls(
            frame=frame,
            ids=np.asarray(ids, dtype=np.int64),
            pixels=np.asarray(pixels, dtype=np.float32).reshape(n, 2),
            prev_pixels=np.full((n, 2), np.nan, dtype=np.float32),
            age=np.zeros(n, dtype=np.int32),
            label=np.full(n, UNKNOWN_LABEL, dtype=np.uint8),
            label_set=np.zeros(n, dtype=np.uint64),
            ref_label=np.full(n, UNKNOWN_LABEL, dtype=np.uint8),
            ref_set=np.zeros(n, dtype=np.uint64),
            label_ok=np.ones(n, dtype=bool),
            pair_ok=np.ones(n, dtype=bool),
            bad_run=np.zeros(n, dtype=np.int32),
            inconsistent=np.zeros(n, dtype=bool),
            labelled_frame=np.full(n, -1, dtype=np.int64),
        )

    @classmethod
    def empty(cls, frame: int = -1) -> Tracks:
        return cls.new(frame, np.zeros(0, dtype=np.int64), np.zeros((0, 2), dtype=np.float32))

    def __len__(self) -> int:
        return len(self.ids)

    def _arrays(self) -> list[str]:
        return [f.name for f in fields(self) if f.name != "frame"]

    def select(self, keep: np.ndarray) -> Tracks:
        """A copy holding the rows picked by `keep` (bool [N] or increasing indices)."""
        return Tracks(frame=self.frame, **{name: getattr(self, name)[keep] for name in self._arrays()})

    def concat(self, other: Tracks) -> Tracks:
        """A copy with `other`'s rows (whose ids must all be larger) appended."""
        if len(self) and len(other) and other.ids[0] <= self.ids[-1]:
            raise ValueError("appended tracks must have larger ids")
        return Tracks(frame=self.frame, **{name: np.concatenate([getattr(self, name), getattr(other, name)])
                                           for name in self._arrays()})

    def merge(self, other: Tracks) -> Tracks:
        """A copy with `other`'s rows (ids not in `self`) added, rows sorted by id again."""
        ids = np.concatenate([self.ids, other.ids])
        order = np.argsort(ids, kind="stable")
        if len(ids) > 1 and np.any(np.diff(ids[order]) == 0):
            raise ValueError("merged tracks must have ids that are not alive")
        return Tracks(frame=self.frame, **{
            name: np.concatenate([getattr(self, name), getattr(other, name)])[order]
            for name in self._arrays()
        })

    @property
    def matched(self) -> np.ndarray:
        """bool [N]: the track was also seen in the previous frame (prev_pixels is valid)."""
        return self.age > 0
