"""Pyramidal KLT tracking on the raw (annular) image, never unfolded.

Each frame: the surround outside the camera's valid mask is filled with the valid area's mean
grey (its static black edge would otherwise hold nearby tracks), KLT runs forward and backward on
the valid area's bounding box, and a track survives if both passes converge, the backward pass
returns within `fb_threshold_px`, the new pixel lies inside the (eroded) valid mask and its patch
still correlates with the previous one (`min_ncc`). When fewer than `replenish_fraction` of
`max_features` survive, new corners are detected (see `detector`).

A PAL's yaw turns the whole annular image about its centre, and KLT's windows follow
translation, not rotation: for cameras with an image centre the rotation between frames is
measured first (`ImageRotation`, phase correlation of polar images, ~0.3 ms), and from
`derotate_min_deg` on KLT tracks from the previous image turned into place.

    tracker = FeatureTracker(camera, DetectorConfig(), TrackerConfig())
    for image in images:
        tracks = tracker.track(image)           # first call detects
        matched = tracks.matched                # tracks seen in the previous frame too
        bearings_prev = camera.unproject(tracks.prev_pixels[matched])
        bearings_cur = camera.unproject(tracks.pixels[matched])

`find` looks for points of an older frame (a keyframe's image) in the latest one from a guess
of where they are, and `revive` tracks lost features again under their old ids: the odometry
uses both to find landmarks again after an occluder has passed.

The returned `Tracks` is the tracker's state for that frame: read it, let `SemanticGate.update`
write its semantic fields, but do not modify the geometry arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from semvo.camera import Camera
from semvo.frontend.detector import DetectorConfig, FeatureDetector, erode_mask
from semvo.frontend.tracks import Tracks


@dataclass(frozen=True)
class TrackerConfig:
    """KLT tracking and replenishment."""

    window_px: int = 11
    """Side of the square KLT window (cv2 winSize), pixels. A small window holds less of an
    object's outline or of a patch's perspective change (eval/STUDIES.md, section
    `tracker.window_px`)."""
    pyramid_levels: int = 4
    """Pyramid levels above full resolution (cv2 maxLevel) for a 1280x960 image: KLT follows
    motions up to about window_px * 2**pyramid_levels / 2 pixels (88 px; fast shaking moves a
    PAL image ~40 px per frame there, and 3 levels with an 11 px window lost track)."""
    scale_pyramid_to_image: bool = True
    """Use one pyramid level fewer per halving of the image diagonal against 1280x960, one more
    per doubling (rounded; `pyramid_levels_for`), so that KLT's reach stays the same share of
    the image: 3 levels (44 px) at 640x480, 4 on the KITTI excerpt's 1226x370. The same motion
    moves a smaller image by fewer pixels, and each level costs time."""
    max_iterations: int = 20
    """KLT iterations per pyramid level, at most."""
    epsilon_px: float = 0.03
    """KLT stops at a level when the update is smaller than this, pixels."""
    min_eigen: float = 1e-4
    """Drop a track whose window's normalised minimum eigenvalue is below this (cv2 minEigThreshold)."""
    min_ncc: float = 0.8
    """Appearance check: drop a track whose patch around the new pixel correlates (zero-mean
    normalised cross-correlation) with its patch in the previous frame by less than this; catches
    occluders that KLT and the forward-backward check lock onto. 0 turns the check off."""
    ncc_window_px: int = 11
    """Side of the square patch of the appearance check, pixels."""
    reuse_patches: bool = True
    """The appearance check keeps each survivor's new patch as the next frame's old one instead
    of sampling it again from the previous image: the same result with less work."""
    ncc_blur_sigma_px: float = 0.0
    """The appearance check compares patches of the images smoothed by a Gaussian of this sigma
    (pixels; 0: unsmoothed). A corner that the detector does not refine (`subpixel` off) has
    its first patch taken at an integer pixel, the next one bilinearly between pixels, which
    low-passes it: on fine texture (e.g. near paving) the two then correlate poorly although
    KLT tracked the corner correctly. Smoothing both first makes the comparison symmetric and
    less sensitive to sensor noise. Off by default: the detector's subpixel corners already
    have bilinear first patches (on a pixel-fine synthetic texture 65% of them pass the raw
    check, against 27% of integer corners; see the tests)."""
    fb_threshold_px: float = 1.0
    """Forward-backward check: drop a track whose backward-tracked point misses its origin by more."""
    mask_margin_px: int = 8
    """A track is dropped when it leaves the camera's valid mask eroded by this many pixels
    (its KLT window would lie mostly outside the image content)."""
    replenish_fraction: float = 0.7
    """`track` detects new features when fewer than this fraction of the detector's max_features
    survive."""
    derotate_min_deg: float = 4.0
    """Cameras with an image centre (PAL): the image rotation about the centre between frames
    (the camera's rotation about its axis, e.g. a fast yaw) is measured by phase correlation of
    polar images; from this many degrees on, KLT starts from the previous image rotated into
    place, since its windows follow translation but not rotation. Below it KLT copes alone, and
    a tilt that shifts the image can fake a rotation of a degree or two. 0 turns it off."""
    derotate_min_response: float = 0.08
    """Phase-correlation peak (0..1) the rotation estimate needs to be used."""

    def __post_init__(self):
        if self.window_px < 3 or self.window_px % 2 == 0:
            raise ValueError(f"window_px must be an odd number >= 3, got {self.window_px}")
        if self.pyramid_levels < 0 or self.max_iterations < 1 or self.epsilon_px <= 0:
            raise ValueError("need pyramid_levels >= 0, max_iterations >= 1 and epsilon_px > 0")
        if self.fb_threshold_px <= 0 or self.mask_margin_px < 0:
            raise ValueError("need fb_threshold_px > 0 and mask_margin_px >= 0")
        if not -1 <= self.min_ncc <= 1 or self.ncc_window_px < 3 or self.ncc_window_px % 2 == 0:
            raise ValueError("need min_ncc in [-1, 1] and ncc_window_px an odd number >= 3")
        if not 0 <= self.replenish_fraction <= 1:
            raise ValueError(f"replenish_fraction must be in [0, 1], got {self.replenish_fraction}")
        if self.ncc_blur_sigma_px < 0:
            raise ValueError(f"ncc_blur_sigma_px must be >= 0, got {self.ncc_blur_sigma_px}")
        if self.derotate_min_deg < 0 or not 0 <= self.derotate_min_response <= 1:
            raise ValueError("need derotate_min_deg >= 0 and derotate_min_response in [0, 1]")
        if not self.min_eigen >= 0:
            raise ValueError(f"min_eigen must be >= 0, got {self.min_eigen}")


class ImageRotation:
    """The rotation of an annular image about its centre between two frames, in degrees: the
    vertical shift that best aligns their polar images (rows = azimuth), by phase correlation.

    Positive angles follow cv2.getRotationMatrix2D (counter-clockwise on screen):
    `cv2.warpAffine(previous, cv2.getRotationMatrix2D(centre, angle, 1), ...)` looks like the
    current frame.
    """

    ANGLE_BINS = 360  # 1 deg rows; the peak is interpolated to a small fraction of a row
    RADIAL_BINS = 64

    def __init__(self, centre: tuple[float, float], r_min: float, r_max: float):
        self.centre = (float(centre[0]), float(centre[1]))
        self.r_max = float(r_max)
        # columns strictly inside the annulus (the rim mixes in the surround)
        self._columns = slice(int(np.ceil(r_min / r_max * self.RADIAL_BINS)) + 2, self.RADIAL_BINS - 2)

    def polar(self, grey: np.ndarray) -> np.ndarray:
        """float32 [ANGLE_BINS, K] polar image of the annulus of `grey` (uint8 [H, W])."""
        polar = cv2.warpPolar(grey, (self.RADIAL_BINS, self.ANGLE_BINS), self.centre, self.r_max,
                              cv2.WARP_POLAR_LINEAR | cv2.INTER_AREA)
        return np.ascontiguousarray(polar[:, self._columns], dtype=np.float32)

    def between(self, polar_previous: np.ndarray, polar_current: np.ndarray) -> tuple[float, float]:
        """(angle in degrees, phase-correlation peak 0..1) from the previous to the current frame."""
        (_, shift_rows), response = cv2.phaseCorrelate(polar_previous, polar_current)
        return -shift_rows * 360.0 / self.ANGLE_BINS, float(response)


@dataclass(frozen=True)
class PreparedImage:
    """A frame as `FeatureTracker.track` works on it: made by `FeatureTracker.prepare`, which
    reads only the camera and the configuration, so a decoding thread can make it ahead of the
    odometry (its OpenCV calls release the GIL)."""

    grey: np.ndarray
    """uint8 [H, W]: the image in grey, the surround outside the valid mask filled."""
    ncc_image: np.ndarray
    """`grey` as the appearance check sees it (smoothed when `ncc_blur_sigma_px` > 0)."""
    polar: np.ndarray | None
    """The polar image of the annulus for the rotation measurement (cameras with a centre)."""
    rotation: tuple[np.ndarray, float, float] | None = None
    """(previous polar image, angle in degrees, peak response): the rotation from the image
    prepared before this one, measured by `prepare`. `track` uses it only when that previous
    polar image is the one it tracks from; else it measures again (same numbers)."""


# Side of the tiles `FeatureTracker.find` runs KLT on, pixels: the KLT window at one pyramid
# level stays inside (2 x 11 px).
_FIND_TILE_PX = 40


class FeatureTracker:
    """Detects, tracks (KLT, forward-backward checked) and replenishes features; deterministic.

    Args:
        camera: the camera of the images (its valid mask bounds detection and tracking).
        detector: detection parameters (`max_features` is the number of tracks aimed at).
        tracker: tracking parameters.
    """

    def __init__(self, camera: Camera, detector: DetectorConfig | None = None,
                 tracker: TrackerConfig | None = None):
        if not isinstance(detector, DetectorConfig | None) or not isinstance(tracker, TrackerConfig | None):
            raise TypeError("FeatureTracker(camera, detector: DetectorConfig, tracker: TrackerConfig)")
        self.camera = camera
        self.config = tracker or TrackerConfig()
        self.detector = FeatureDetector(camera, detector)
        self._track_mask = erode_mask(camera.valid_mask(), self.config.mask_margin_px) > 0
        valid = camera.valid_mask()
        self._fill_mask = None if np.all(valid) else valid.astype(np.uint8)
        rows, cols = np.nonzero(valid)
        # KLT runs on the bounding box of the valid area (the annulus of a PAL image).
        self._roi = (slice(int(rows.min()), int(rows.max()) + 1), slice(int(cols.min()), int(cols.max()) + 1))
        self._offset = np.float32([cols.min(), rows.min()])
        cfg = self.config
        levels = pyramid_levels_for(cfg, camera.width, camera.height)
        self._lk = dict(winSize=(cfg.window_px, cfg.window_px), maxLevel=levels,
                        criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS,
                                  cfg.max_iterations, cfg.epsilon_px),
                        minEigThreshold=cfg.min_eigen)
        self._tracks = Tracks.empty()
        self._grey: np.ndarray | None = None
        self._ncc_image: np.ndarray | None = None  # _grey as the appearance check sees it
        self._next_id = 0
        self._patch_ids = np.zeros(0, dtype=np.int64)
        self._patch_data = np.zeros((0, self.config.ncc_window_px, self.config.ncc_window_px), np.float32)
        self.lost_ids = np.zeros(0, dtype=np.int64)
        """int64 ids of the tracks lost in the latest `track` call."""
        self.rotation_deg = 0.0
        """The image rotation measured in the latest `track` call (0 if not measured)."""
        self._rotation = None
        centre, annulus = getattr(camera, "annulus_center", None), getattr(camera, "annulus", None)
        if centre is not None and annulus is not None and self.config.derotate_min_deg > 0:
            self._rotation = ImageRotation(centre, annulus[0], annulus[1])
        self._polar: np.ndarray | None = None
        self._prepared_polar: np.ndarray | None = None  # prepare's previous polar image

    @property
    def tracks(self) -> Tracks:
        """The tracks of the latest frame."""
        return self._tracks

    def prepare(self, image: np.ndarray) -> PreparedImage:
        """The work of `track` that depends on the images alone (grey, filled surround, polar
        image, the rotation from the image prepared before); safe to call from another thread
        while this tracker tracks, as long as one thread prepares the frames, in order."""
        grey = self._grey_image(image)
        polar, rotation = None, None
        if self._rotation is not None:
            polar = self._rotation.polar(grey)
            previous = self._prepared_polar
            if previous is not None:
                rotation = (previous, *self._rotation.between(previous, polar))
            self._prepared_polar = polar
        return PreparedImage(grey, self._appearance_image(grey), polar, rotation)

    def track(self, image: np.ndarray | PreparedImage, predicted_pixels: np.ndarray | None = None,
              avoid: np.ndarray | None = None) -> Tracks:
        """Track the features into a new frame, then replenish if they run low.

        Args:
            image: uint8 [H, W] grey or [H, W, 3] RGB, the raw image, or `prepare(image)`.
            predicted_pixels: optional float [N, 2], a guess of where each current track (rows of
                `self.tracks`) lands in `image`, e.g. from a rotation prior; rows with NaN use the
                current pixel. Used as KLT's initial flow (helps rapid rotation).
            avoid: optional bool [H, W], where a replenishment must not place new corners.
        Returns:
            the tracks of this frame (survivors first, then newborns, ids increasing).
        """
        if isinstance(image, PreparedImage):  # a raw image is checked by _grey_image
            if image.grey.shape != (self.camera.height, self.camera.width):
                raise ValueError(f"prepared image is {image.grey.shape}, the camera is "
                                 f"{self.camera.width}x{self.camera.height}")
            prepared = image
        else:
            prepared = self.prepare(image)
        grey, ncc_image, polar = prepared.grey, prepared.ncc_image, prepared.polar
        frame = self._tracks.frame + 1
        first = self._grey is None
        self.rotation_deg = 0.0
        if first:
            self._tracks = Tracks.empty(frame)
            self.lost_ids = np.zeros(0, dtype=np.int64)
        else:
            if polar is not None and self._polar is not None:
                if prepared.rotation is not None and prepared.rotation[0] is self._polar:
                    angle, response = prepared.rotation[1:]  # measured ahead, by `prepare`
                else:
                    angle, response = self._rotation.between(self._polar, polar)
                if response >= self.config.derotate_min_response:
                    self.rotation_deg = angle
            self._tracks = self._advance(self._grey, grey, ncc_image, predicted_pixels, frame)
        self._grey, self._ncc_image, self._polar = grey, ncc_image, polar
        if first or self.needs_replenish():
            self.replenish(avoid=avoid)
        return self._tracks

    @property
    def next_id(self) -> int:
        """The id the next new track gets (every id below it has been given out)."""
        return self._next_id

    @property
    def image(self) -> np.ndarray | None:
        """The latest frame as KLT sees it (uint8 [H, W], the surround filled), or None."""
        return self._grey

    def find(self, templates: np.ndarray | list[np.ndarray], template_pixels: np.ndarray,
             predicted_pixels: np.ndarray, template_of: np.ndarray | None = None,
             ) -> tuple[np.ndarray, np.ndarray]:
        """Find points of older frames in the latest one, e.g. landmarks lost behind an
        occluder, from a good guess of where they are (their projection).

        Args:
            templates: an older frame's `image` (uint8 [H, W]), or a list of them.
            template_pixels: float [N, 2], the points in their templates.
            predicted_pixels: float [N, 2], where they should be in the latest frame, within
                about `window_px` pixels.
            template_of: int [N], each point's template in `templates` (a list); default 0.
        Returns:
            (pixels float32 [N, 2] in the latest frame, found bool [N]): KLT from the guess, with
            the forward-backward, valid-mask and appearance (`min_ncc`) checks of `track`.

        KLT runs once on mosaics of small tiles, one per point (cost independent of the image
        size): the template's tile is turned about the point by the point's turn about the
        image centre between the two frames (cameras with an image centre: a yaw turns the
        whole annular image, and KLT's windows follow translation only), the latest frame's
        tile is cut around the guess. One pyramid level: the guess is close.
        """
        templates = [templates] if isinstance(templates, np.ndarray) else list(templates)
        template_pixels = np.asarray(template_pixels, np.float64).reshape(-1, 2)
        predicted_pixels = np.asarray(predicted_pixels, np.float64).reshape(-1, 2)
        n = len(template_pixels)
        template_of = np.zeros(n, np.intp) if template_of is None else np.asarray(template_of, np.intp)
        found = np.zeros(n, dtype=bool)
        if self._grey is None or n == 0:
            return predicted_pixels.astype(np.float32), found
        side, half = _FIND_TILE_PX, _FIND_TILE_PX // 2
        columns = int(np.ceil(np.sqrt(n)))
        rows = int(np.ceil(n / columns))
        tile_origin = np.stack([np.arange(n) % columns, np.arange(n) // columns], axis=1) * side
        turn = np.zeros(n)
        if self._rotation is not None:
            centre = np.array(self._rotation.centre)
            before, after = template_pixels - centre, predicted_pixels - centre
            turn = np.arctan2(after[:, 1], after[:, 0]) - np.arctan2(before[:, 1], before[:, 0])
        tiles = _turned_tiles(templates, template_of, template_pixels, turn, side)
        template_mosaic = _mosaic(tiles, rows, columns, 0)
        grey = self._grey
        cut = np.floor(predicted_pixels).astype(np.intp) - half  # top-left corner of the cut
        offsets = np.arange(side, dtype=np.intp)
        ys = np.clip(cut[:, 1, None] + offsets, 0, grey.shape[0] - 1)
        xs = np.clip(cut[:, 0, None] + offsets, 0, grey.shape[1] - 1)
        current_mosaic = _mosaic(grey[ys[:, :, None], xs[:, None, :]], rows, columns, 0)
        p0 = (tile_origin + half).astype(np.float32).reshape(-1, 1, 2)
        guess = (tile_origin + predicted_pixels - cut).astype(np.float32).reshape(-1, 1, 2)
        lk = dict(self._lk, maxLevel=1)
        flags = cv2.OPTFLOW_USE_INITIAL_FLOW
        p1, status, _ = cv2.calcOpticalFlowPyrLK(template_mosaic, current_mosaic, p0, guess.copy(),
                                                 flags=flags, **lk)
        back_guess = (p1 - (guess - p0)).astype(np.float32)
        pb, status_b, _ = cv2.calcOpticalFlowPyrLK(current_mosaic, template_mosaic, p1, back_guess,
                                                   flags=flags, **lk)
        p1, pb, p0 = p1.reshape(-1, 2), pb.reshape(-1, 2), p0.reshape(-1, 2)
        pixels = p1 - tile_origin + cut
        within = np.all(np.abs(p1 - tile_origin - half) < half - self.config.window_px // 2, axis=1)
        found = (status.ravel() == 1) & (status_b.ravel() == 1) & np.all(np.isfinite(p1), axis=1) & within
        found &= np.linalg.norm(pb - p0, axis=1) <= self.config.fb_threshold_px
        found &= self._inside(pixels, found)
        if self.config.min_ncc > 0 and found.any():
            idx = np.flatnonzero(found)
            patch = self.config.ncc_window_px // 2
            ncc = patch_ncc(sample_patches(self._appearance_image(template_mosaic), p0[idx], patch),
                            sample_patches(self._appearance_image(current_mosaic), p1[idx], patch))
            found[idx[ncc < self.config.min_ncc]] = False
        return pixels.astype(np.float32), found

    def revive(self, ids: np.ndarray, pixels: np.ndarray, ref_label: np.ndarray | None = None,
               ref_set: np.ndarray | None = None) -> Tracks:
        """Track again, from the latest frame on, features lost earlier (`ids` [N], not alive,
        from this tracker) at `pixels` [N, 2] of the latest frame, as newborns (age 0) that keep
        their semantic reference (`ref_label` uint8 [N], `ref_set` uint64 [N]) if given."""
        ids = np.asarray(ids, dtype=np.int64)
        if len(ids) == 0:
            return self._tracks
        if np.any(ids >= self._next_id) or np.any(ids < 0):
            raise ValueError("revive() takes ids this tracker gave out")
        revived = Tracks.new(self._tracks.frame, ids, pixels)
        if ref_label is not None:
            revived.ref_label = np.asarray(ref_label, dtype=np.uint8).copy()
        if ref_set is not None:
            revived.ref_set = np.asarray(ref_set, dtype=np.uint64).copy()
        self._tracks = self._tracks.merge(revived)
        return self._tracks

    def needs_replenish(self) -> bool:
        """Fewer than `replenish_fraction` of max_features tracks are alive."""
        return len(self._tracks) < self.config.replenish_fraction * self.detector.config.max_features

    def replenish(self, image: np.ndarray | None = None, avoid: np.ndarray | None = None) -> Tracks:
        """Detect new features in the current frame up to max_features (e.g. at a keyframe).

        Args:
            image: the current frame, if the caller holds it; default: the image of the latest
                `track` call (a different frame would place the newborns wrongly).
            avoid: optional bool [H, W], pixels where no new corner may be placed.
        """
        if image is not None:
            self._grey = self._grey_image(image)
            self._ncc_image = self._appearance_image(self._grey)
        if self._grey is None:
            raise RuntimeError("replenish() needs an image before the first track() call")
        new = self.detector.detect(self._grey, existing=self._tracks.pixels, avoid=avoid)
        if len(new):
            ids = np.arange(self._next_id, self._next_id + len(new), dtype=np.int64)
            self._next_id += len(new)
            self._tracks = self._tracks.concat(Tracks.new(self._tracks.frame, ids, new))
        return self._tracks

    def remove(self, drop: np.ndarray) -> Tracks:
        """Stop tracking the rows where `drop` (bool [N] over `self.tracks`) is true."""
        drop = np.asarray(drop, dtype=bool)
        if drop.shape != (len(self._tracks),):
            raise ValueError(f"drop has shape {drop.shape}, there are {len(self._tracks)} tracks")
        self._tracks = self._tracks.select(~drop)
        return self._tracks

    def _appearance_image(self, grey: np.ndarray) -> np.ndarray:
        """The image the appearance check samples: `grey`, smoothed by ncc_blur_sigma_px."""
        sigma = self.config.ncc_blur_sigma_px
        return cv2.GaussianBlur(grey, (0, 0), sigma) if sigma > 0 else grey

    def _grey_image(self, image: np.ndarray) -> np.ndarray:
        image = np.asarray(image)
        if image.dtype != np.uint8:
            raise ValueError(f"images must be uint8, got {image.dtype}")
        if image.ndim == 3 and image.shape[2] == 3:
            image = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
        if image.shape != (self.camera.height, self.camera.width):
            raise ValueError(f"image is {image.shape}, the camera is "
                             f"{self.camera.width}x{self.camera.height} (grey or RGB expected)")
        if self._fill_mask is None:
            return np.ascontiguousarray(image)
        # Outside the valid area (the black surround of an annular image), put the mean grey of
        # the valid area: a strong static edge there would hold the tracks near it.
        roi = self._roi
        filled = np.full_like(image, int(round(cv2.mean(image[roi], self._fill_mask[roi])[0])))
        cv2.copyTo(image[roi], self._fill_mask[roi], filled[roi])
        return filled

    def _advance(self, prev_grey: np.ndarray, grey: np.ndarray, ncc_image: np.ndarray,
                 predicted: np.ndarray | None, frame: int) -> Tracks:
        """Tracks of the previous image `prev_grey` in `grey`; `ncc_image` is `grey` as the
        appearance check sees it (self._ncc_image is the previous one)."""
        old = self._tracks
        if len(old) == 0:
            self.lost_ids = np.zeros(0, dtype=np.int64)
            return Tracks.empty(frame)
        offset, roi = self._offset, self._roi
        start, derotated = old.pixels, abs(self.rotation_deg) >= self.config.derotate_min_deg > 0
        prev_ncc = self._ncc_image
        if derotated:
            # Track from the previous image turned into place: same content, windows aligned.
            turn = cv2.getRotationMatrix2D(self._rotation.centre, self.rotation_deg, 1.0)
            size = (prev_grey.shape[1], prev_grey.shape[0])
            prev_grey = cv2.warpAffine(prev_grey, turn, size, flags=cv2.INTER_LINEAR,
                                       borderMode=cv2.BORDER_REPLICATE)
            if self.config.ncc_blur_sigma_px > 0:
                prev_ncc = cv2.warpAffine(prev_ncc, turn, size, flags=cv2.INTER_LINEAR,
                                          borderMode=cv2.BORDER_REPLICATE)
            else:
                prev_ncc = prev_grey
            start = (old.pixels.astype(np.float64) @ turn[:, :2].T + turn[:, 2]).astype(np.float32)
        p0 = (start - offset).reshape(-1, 1, 2)
        prev_roi, cur_roi = prev_grey[roi], grey[roi]
        flags, guess, back_guess = 0, None, None
        if predicted is not None:
            predicted = np.asarray(predicted, dtype=np.float32).reshape(-1, 2)
            if len(predicted) != len(old):
                raise ValueError(f"predicted_pixels has {len(predicted)} rows for {len(old)} tracks")
            guess = (np.where(np.isfinite(predicted), predicted, start) - offset).reshape(-1, 1, 2)
            flags = cv2.OPTFLOW_USE_INITIAL_FLOW
        p1, status, _ = cv2.calcOpticalFlowPyrLK(prev_roi, cur_roi, p0, guess, flags=flags, **self._lk)
        if guess is not None:
            # Start the backward pass from the predicted motion undone, not from the origin,
            # so that it checks the forward result instead of being drawn to the answer.
            back_guess = (p1 - (guess - p0)).astype(np.float32)
        pb, status_b, _ = cv2.calcOpticalFlowPyrLK(cur_roi, prev_roi, p1, back_guess, flags=flags,
                                                   **self._lk)
        p1, pb = p1.reshape(-1, 2) + offset, pb.reshape(-1, 2) + offset
        ok = (status.ravel() == 1) & (status_b.ravel() == 1) & np.all(np.isfinite(p1), axis=1)
        ok &= np.linalg.norm(pb - start, axis=1) <= self.config.fb_threshold_px
        ok &= self._inside(p1, ok)
        if self.config.min_ncc > 0:
            use_cache = self.config.reuse_patches and not derotated
            self._appearance_check(prev_ncc, start, ncc_image, old, p1, ok, use_cache=use_cache)
        self.lost_ids = old.ids[~ok]
        tracks = old.select(ok)
        tracks.frame = frame
        tracks.prev_pixels = old.pixels[ok]
        tracks.pixels = p1[ok].astype(np.float32)
        tracks.age = tracks.age + 1
        return tracks

    def _appearance_check(self, prev_grey: np.ndarray, prev_pixels: np.ndarray, grey: np.ndarray,
                          old: Tracks, p1: np.ndarray, ok: np.ndarray, use_cache: bool = True) -> None:
        """Clear `ok` where the patches at the old pixels (`prev_pixels` [N, 2] in `prev_grey`)
        and the new ones do not correlate. The new patches of the survivors are kept (by track
        id) as the next frame's old patches; `use_cache=False` (a derotated previous image, whose
        patches differ from the cached ones) samples them all again."""
        idx = np.flatnonzero(ok)
        half = self.config.ncc_window_px // 2
        ids = old.ids[idx]
        before = np.empty((len(idx), 2 * half + 1, 2 * half + 1), dtype=np.float32)
        slot = np.minimum(np.searchsorted(self._patch_ids, ids), max(len(self._patch_ids) - 1, 0))
        cached = (self._patch_ids[slot] == ids) if len(self._patch_ids) else np.zeros(len(ids), bool)
        cached &= use_cache
        before[cached] = self._patch_data[slot[cached]]
        before[~cached] = sample_patches(prev_grey, prev_pixels[idx[~cached]], half)
        after = sample_patches(grey, p1[idx], half)
        good = patch_ncc(before, after) >= self.config.min_ncc
        ok[idx[~good]] = False
        self._patch_ids, self._patch_data = ids[good], after[good]

    def _inside(self, pixels: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """bool [N]: candidate pixels [N, 2] whose nearest pixel lies in the tracking mask."""
        inside = np.zeros(len(pixels), dtype=bool)
        idx = np.flatnonzero(candidates)
        cols = np.rint(pixels[idx, 0]).astype(np.int64)
        rows = np.rint(pixels[idx, 1]).astype(np.int64)
        in_image = (cols >= 0) & (cols < self.camera.width) & (rows >= 0) & (rows < self.camera.height)
        idx, cols, rows = idx[in_image], cols[in_image], rows[in_image]
        inside[idx] = self._track_mask[rows, cols]
        return inside


REFERENCE_DIAGONAL_PX = float(np.hypot(1280, 960))
"""The image diagonal that `TrackerConfig.pyramid_levels` is given for."""


def pyramid_levels_for(config: TrackerConfig, width: int, height: int) -> int:
    """KLT's pyramid levels (cv2 maxLevel) for a width x height image (`scale_pyramid_to_image`)."""
    if not config.scale_pyramid_to_image:
        return config.pyramid_levels
    change = int(np.round(np.log2(np.hypot(width, height) / REFERENCE_DIAGONAL_PX)))
    return max(0, config.pyramid_levels + change)


def _turned_tiles(templates: list[np.ndarray], template_of: np.ndarray, template_pixels: np.ndarray,
                  turn: np.ndarray, side: int) -> np.ndarray:
    """uint8 [N, side, side] tiles centred on the `template_pixels` [N, 2] of their templates
    (`templates[template_of[i]]`), each turned by `turn` [N] (rad) about its point."""
    half = side // 2
    # Tile pixel d from the tile centre shows the template at template_pixel + R(-turn) d
    # (image coordinates, y down): the template turned about the point into the new view.
    d = np.arange(side, dtype=np.float32) - half
    c, s = np.cos(turn).astype(np.float32)[:, None, None], np.sin(turn).astype(np.float32)[:, None, None]
    pixels32 = template_pixels.astype(np.float32)
    map_x = pixels32[:, 0, None, None] + c * d[None, None, :] + s * d[None, :, None]
    map_y = pixels32[:, 1, None, None] - s * d[None, None, :] + c * d[None, :, None]
    tiles = np.empty((len(template_pixels), side, side), np.uint8)
    for index, template in enumerate(templates):
        mine = np.flatnonzero(template_of == index)
        if len(mine):
            turned = cv2.remap(template, map_x[mine].reshape(-1, side), map_y[mine].reshape(-1, side),
                               cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            tiles[mine] = turned.reshape(-1, side, side)
    return tiles


def _mosaic(tiles: np.ndarray, rows: int, columns: int, fill) -> np.ndarray:
    """[rows * k, columns * k]: tiles [N, k, k] laid out row by row, empty places `fill`."""
    count, side = tiles.shape[0], tiles.shape[1]
    padded = np.full((rows * columns, side, side), fill, dtype=tiles.dtype)
    padded[:count] = tiles
    laid_out = padded.reshape(rows, columns, side, side).transpose(0, 2, 1, 3)
    return laid_out.reshape(rows * side, columns * side)


def sample_patches(image: np.ndarray, pixels: np.ndarray, half: int) -> np.ndarray:
    """float32 [N, 2h+1, 2h+1]: bilinear patches of a grey image [H, W] around pixels [N, 2]
    (x, y), clamped at the image border. One gather of a (2h+2)^2 integer patch per pixel (by
    flat index: half the time of a 2-D fancy index); the bilinear weights are the same over a
    patch, the horizontal step is done once for all rows."""
    height, width = image.shape
    pixels = np.asarray(pixels, dtype=np.float32).reshape(-1, 2)
    side = 2 * half + 1
    corner = np.floor(pixels) - half
    frac = (pixels - corner - half).astype(np.float32)
    offsets = np.arange(side + 1, dtype=np.intp)
    cols = np.clip(corner[:, 0].astype(np.intp)[:, None] + offsets, 0, width - 1)
    rows = np.clip(corner[:, 1].astype(np.intp)[:, None] + offsets, 0, height - 1)
    flat = (rows * width)[:, :, None] + cols[:, None, :]
    block = np.take(np.ascontiguousarray(image).ravel(), flat).astype(np.float32)
    fx = frac[:, 0, None, None]
    fy = frac[:, 1, None, None]
    left, right = block[:, :, :-1], block[:, :, 1:]
    across = left + fx * (right - left)  # [N, 2h+2, 2h+1]
    top, bottom = across[:, :-1], across[:, 1:]
    return top + fy * (bottom - top)


def patch_ncc(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """[N] zero-mean normalised cross-correlation of patches [N, k, k]; 1 where a patch is flat
    (nothing to judge by)."""
    size = int(np.prod(first.shape[1:]))  # explicit: reshape(0, -1) is ambiguous
    a = first.reshape(len(first), size)
    b = second.reshape(len(second), size)
    a = a - a.mean(axis=1, keepdims=True)
    b = b - b.mean(axis=1, keepdims=True)
    denominator = np.sqrt(np.einsum("ij,ij->i", a, a) * np.einsum("ij,ij->i", b, b))
    flat = denominator < 1e-3 * a.shape[1]
    return np.where(flat, 1.0, np.einsum("ij,ij->i", a, b) / np.where(flat, 1.0, denominator))
