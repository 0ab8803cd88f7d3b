"""Finding lost landmarks again: landmarks whose tracks were lost (an occluder passed) are looked
for where the frame's pose projects them, by KLT from a recent keyframe's image, and tracked
again under their old ids.

Why: a person or car passing in front of static structure ends its tracks; without this the
structure returns under new tracks that need new triangulations, and the map near the path thins
out (eval/STUDIES.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semvo.camera import Camera
from semvo.classes import UNKNOWN_LABEL
from semvo.config import OdometryConfig
from semvo.frontend import FeatureTracker, SemanticGate
from semvo.geometry import angle_between_deg, invert_transform, transform_points
from semvo.odometry.state import Keyframe, Segment

# A landmark found again within this distance of a live track's pixel is the same corner: a mapped
# track keeps it, an unmapped one hands it back.
REFIND_MIN_SEPARATION_PX = 2.0
# Frames between two looks for a landmark that keeps not being found, at most.
REFIND_MAX_WAIT = 8


@dataclass
class Template:
    """A keyframe as a template for finding its landmarks again: its image (`FeatureTracker.image`)
    and the pixels [M, 2] of its observations, by track ids [M] in increasing order."""

    image: np.ndarray
    ids: np.ndarray
    pixels: np.ndarray


class LandmarkRefinder:
    """The newest keyframes' templates, when each lost landmark may be looked for again, and the
    semantic reference of each track (so that a landmark found again keeps its label)."""

    def __init__(self, config: OdometryConfig, camera: Camera, tracker: FeatureTracker, gate: SemanticGate):
        self.config = config
        self.camera = camera
        self.tracker = tracker
        self.gate = gate
        self._templates: dict[int, Template] = {}  # by kf_id
        # by track id: the frame (frames_processed) from which a landmark that was not found may
        # be looked for again, and how often in a row it was not found
        self._refind_after = np.zeros(0, np.int64)
        self._refind_misses = np.zeros(0, np.int64)
        self._references: dict[int, tuple[int, int]] = {}  # track id -> (ref_label, ref_set)

    def remember_template(self, segment: Segment, keyframe: Keyframe) -> None:
        """`keyframe` (the segment's newest, its observations complete, the tracker's image its
        image) becomes a template; only the newest `refind_template_keyframes` are kept."""
        ids = np.fromiter(keyframe.observations, np.int64, len(keyframe.observations))
        order = np.argsort(ids)
        pixels, _ = self.camera.project(np.array(list(keyframe.observations.values())).reshape(-1, 3))
        self._templates[keyframe.kf_id] = Template(self.tracker.image, ids[order], pixels[order])
        newest = {kf.kf_id for kf in segment.keyframes[-self.config.tracking.refind_template_keyframes :]}
        self._templates = {k: v for k, v in self._templates.items() if k in newest}

    def refind(
        self,
        segment: Segment,
        T_seg_cam: np.ndarray,
        labels: np.ndarray | None,
        frames_processed: int,
        keyframe: Keyframe | None = None,
    ) -> None:
        """Track again the landmarks of the newest window keyframes that lost their tracks and
        that this frame (pose `T_seg_cam`; `keyframe` if it just became one) should see: KLT
        from the newest of `refind_template_keyframes` keyframes that observed each one,
        started at its projection (`FeatureTracker.find`). A landmark counts as found within
        `refind_max_error_px` of its projection, back on its own class (`SemanticGate.agrees`,
        labels uint8 [H, W] or None) and not on a pixel that a mapped track holds; a track
        without a landmark on that pixel (a replenishment found the corner again) hands it
        back. Found tracks continue as newborns with their old ids; a keyframe observes them at
        once (its replenishment)."""
        self._note_references()
        found = self._look(segment, T_seg_cam, frames_processed, keyframe)
        if found is None:
            return
        ids, pixels = found
        unknown = (UNKNOWN_LABEL, 0)
        references = np.array([self._references.get(int(i), unknown) for i in ids], dtype=np.uint64)
        ref_label, ref_set = references[:, 0].astype(np.uint8), references[:, 1]
        free = self.gate.agrees(ref_set, pixels, labels)
        self._settle_same_pixel(segment, pixels, free)
        self.tracker.revive(ids[free], pixels[free], ref_label[free], ref_set[free])
        if keyframe is not None:
            self._references = {i: r for i, r in self._references.items() if i in segment.points_seg}

    def _note_references(self) -> None:
        """Grow the per-track arrays to the tracker's ids; keep the live tracks' references."""
        tracks = self.tracker.tracks
        if len(self._refind_after) <= self.tracker.next_id:
            grown = max(2 * len(self._refind_after), self.tracker.next_id + 1)
            self._refind_after = np.pad(self._refind_after, (0, grown - len(self._refind_after)))
            self._refind_misses = np.pad(self._refind_misses, (0, grown - len(self._refind_misses)))
        known = tracks.ref_set != 0
        if known.any():
            self._references.update(
                zip(
                    tracks.ids[known].tolist(),
                    zip(tracks.ref_label[known].tolist(), tracks.ref_set[known].tolist(), strict=True),
                    strict=True,
                )
            )

    def _look(
        self, segment: Segment, T_seg_cam: np.ndarray, frames_processed: int, keyframe: Keyframe | None
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """KLT from the templates for the wanted landmarks; the found ones' ids [K] and pixels
        [K, 2], or None when there was nothing to look for or nothing was found."""
        tracks = self.tracker.tracks
        window = segment.keyframes[-self.config.keyframes.window_size :]
        templates = window[:-1] if keyframe is not None else window
        templates = templates[::-1][: self.config.tracking.refind_template_keyframes]
        # by track id: to be looked for (not alive, not waiting, not taken by a newer template)
        wanted = self._refind_after[: self.tracker.next_id] <= frames_processed
        wanted[tracks.ids] = False
        images, template_of, candidate_ids, template_pixels = [], [], [], []
        for template_kf in templates:
            template = self._templates.get(template_kf.kf_id)
            if template is None:
                continue
            ids = np.fromiter(template_kf.observations, np.int64, len(template_kf.observations))
            ids = ids[wanted[ids]]
            ids = ids[np.fromiter((i in segment.points_seg for i in ids.tolist()), bool, len(ids))]
            if len(ids) == 0:
                continue
            wanted[ids] = False
            template_of.append(np.full(len(ids), len(images)))
            images.append(template.image)
            candidate_ids.append(ids)
            template_pixels.append(template.pixels[np.searchsorted(template.ids, ids)])
        if not images:
            return None
        ids = np.concatenate(candidate_ids)
        points = np.array([segment.points_seg[int(i)] for i in ids])
        predicted_bearings = transform_points(invert_transform(T_seg_cam), points)
        predicted_bearings /= np.linalg.norm(predicted_bearings, axis=1, keepdims=True)
        predicted, use = self.camera.project(predicted_bearings)
        template_pixels = np.concatenate(template_pixels)
        use &= np.all(np.isfinite(template_pixels), axis=1)
        if not use.any():
            return None
        ids, predicted_bearings = ids[use], predicted_bearings[use]
        pixels, found = self.tracker.find(
            images, template_pixels[use], predicted[use], np.concatenate(template_of)[use]
        )
        bearings = self.camera.unproject(pixels.astype(np.float64))
        found &= np.all(np.isfinite(bearings), axis=1)
        max_error_deg = self.config.tracking.refind_max_error_px * self.camera.pixel_angle_deg()
        found[found] &= angle_between_deg(bearings[found], predicted_bearings[found]) < max_error_deg
        # Most landmarks looked for are not visible (gone behind static structure, or changed too
        # much): look again after 1, 2, 4, then every `REFIND_MAX_WAIT` frames.
        missed = ids[~found]
        self._refind_misses[missed] += 1
        wait = np.minimum(2 ** (self._refind_misses[missed] - 1), REFIND_MAX_WAIT)
        self._refind_after[missed] = frames_processed + wait
        self._refind_misses[ids[found]] = 0
        if not found.any():
            return None
        return ids[found], pixels[found]

    def _settle_same_pixel(self, segment: Segment, pixels: np.ndarray, free: np.ndarray) -> None:
        """Landmarks found again at `pixels` [N, 2] (those where `free` bool [N] holds) that a
        live track already sits on (within `REFIND_MIN_SEPARATION_PX`) are the same corner: a
        mapped track keeps it (`free` cleared); an unmapped one, born there since (a
        replenishment found the corner again), hands it to the first landmark found on it and
        is removed."""
        tracks = self.tracker.tracks
        if len(tracks) == 0 or not free.any():
            return
        rows = np.flatnonzero(free)
        squared = np.sum((pixels[rows, None, :] - tracks.pixels[None, :, :]) ** 2, axis=2)
        nearest = np.argmin(squared, axis=1)
        close = np.sqrt(squared[np.arange(len(rows)), nearest]) <= REFIND_MIN_SEPARATION_PX
        mapped = np.array([int(i) in segment.points_seg for i in tracks.ids[nearest]], dtype=bool)
        handing = np.flatnonzero(close & ~mapped)
        _, first = np.unique(nearest[handing], return_index=True)
        refused = close.copy()
        refused[handing[first]] = False
        free[rows[refused]] = False
        if len(handing):
            self.tracker.remove(np.isin(np.arange(len(tracks)), nearest[handing]))
