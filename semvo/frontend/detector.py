"""Corner detection on the raw image, inside the valid area, spread evenly by bucketing.

For a camera with a centre (OCamCalib / PAL, annular images) the buckets are polar: azimuth
sectors x radial rings over the valid annulus, so features cover every direction around the
axis and every elevation band. For a pinhole camera they are a regular grid. Each bucket gets
at most its share of `max_features`, minus the tracks already in it.

By default the corners are searched on the image halved once (`detect_level`), then refined at
full resolution to subpixel positions (`subpixel`); KLT tracks them at full resolution. That
takes 3.6 ms at 1280x960, against 10 ms for a search at full resolution.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from semvo.camera import Camera


@dataclass(frozen=True)
class DetectorConfig:
    """Shi-Tomasi corner detection with bucketing."""

    max_features: int = 300
    """Number of tracks the detector fills up to (existing tracks count). More tracks give a
    smoother trajectory at a cost in speed (eval/STUDIES.md, section `detector.max_features`)."""
    min_distance_px: float = 20.0
    """Minimum distance between two features, and between a new feature and an existing track."""
    quality_level: float = 0.005
    """Minimum corner response relative to the best corner in the valid area (cv2 qualityLevel);
    low, because bucketing, not a global threshold, decides where features go."""
    block_size: int = 3
    """Neighbourhood (px) of the structure tensor (cv2 blockSize)."""
    margin_px: int = 12
    """Erode the camera's valid mask by this many pixels before detecting: keeps the KLT window
    (11 px) off the annulus edges and the image border, whose static edge would hold a track."""
    azimuth_sectors: int = 24
    """Polar buckets (cameras with a centre): sectors over 360 deg of azimuth."""
    radial_rings: int = 3
    """Polar buckets: rings of equal width between the inner and outer radius of the valid area."""
    grid_cols: int = 8
    """Grid buckets (pinhole cameras): columns."""
    grid_rows: int = 6
    """Grid buckets: rows."""
    detect_level: int = 1
    """Detect on the image halved this many times (a Gaussian pyramid level; 0: full
    resolution), with min_distance_px scaled along, and place the corners back at full
    resolution, where KLT tracks them. The corner search costs ~4x less per level."""
    subpixel: bool = True
    """Refine the corners at full resolution (cv2.cornerSubPix, a window of 2**detect_level + 1
    pixels each side): a corner found on a coarse level lies up to a few pixels off."""

    def __post_init__(self):
        if self.max_features < 1:
            raise ValueError(f"max_features must be >= 1, got {self.max_features}")
        if self.min_distance_px < 1:
            raise ValueError(f"min_distance_px must be >= 1, got {self.min_distance_px}")
        if not 0 < self.quality_level < 1:
            raise ValueError(f"quality_level must be in (0, 1), got {self.quality_level}")
        if self.margin_px < 0 or self.block_size < 3 or self.block_size % 2 == 0:
            raise ValueError("margin_px must be >= 0 and block_size an odd number >= 3")
        for name in ("azimuth_sectors", "radial_rings", "grid_cols", "grid_rows"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} (a bucket count) must be >= 1, got {getattr(self, name)}")
        if not 0 <= self.detect_level <= 3:
            raise ValueError(f"detect_level must be in 0..3, got {self.detect_level}")


def erode_mask(mask: np.ndarray, margin_px: int) -> np.ndarray:
    """uint8 [H, W] (255 = usable): `mask` (bool [H, W]) eroded by a disc of radius margin_px;
    everything outside the image counts as unusable."""
    mask = np.asarray(mask, dtype=bool).astype(np.uint8) * 255
    if margin_px <= 0:
        return mask
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * margin_px + 1, 2 * margin_px + 1))
    return cv2.erode(mask, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0)


class FeatureDetector:
    """Detects corners in the eroded valid area of `camera`, evenly over the buckets.

    Args:
        camera: the camera of the images; its `valid_mask()` bounds the detection. A camera with
            an `annulus_center` attribute (OCamCamera) gets polar buckets, others a grid.
        config: detection parameters.
    """

    def __init__(self, camera: Camera, config: DetectorConfig | None = None):
        self.camera = camera
        self.config = config or DetectorConfig()
        self.mask = erode_mask(camera.valid_mask(), self.config.margin_px)
        rows, cols = np.nonzero(self.mask)
        if len(rows) == 0:
            raise ValueError(f"the valid area of the {camera.width}x{camera.height} camera (its field of "
                             f"view and static mask) is empty after eroding by {self.config.margin_px} px "
                             "(detector.margin_px): too little image to detect corners in")
        self._roi = (int(cols.min()), int(rows.min()), int(cols.max()) + 1, int(rows.max()) + 1)
        centre = getattr(camera, "annulus_center", None)
        self.polar = centre is not None
        if self.polar:
            self._centre = np.asarray(centre, dtype=np.float64)
            radius = np.hypot(cols - self._centre[0], rows - self._centre[1])
            self._radius_range = (float(radius.min()), float(radius.max()) + 1e-6)
            self.n_buckets = self.config.azimuth_sectors * self.config.radial_rings
        else:
            self.n_buckets = self.config.grid_cols * self.config.grid_rows

    def bucket_of(self, pixels: np.ndarray) -> np.ndarray:
        """int64 [N]: the bucket index (0..n_buckets-1) of each pixel [N, 2] (x, y)."""
        pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        cfg = self.config
        if self.polar:
            dx, dy = pixels[:, 0] - self._centre[0], pixels[:, 1] - self._centre[1]
            sector = np.floor((np.arctan2(dy, dx) + np.pi) * (cfg.azimuth_sectors / (2 * np.pi)))
            sector = np.mod(sector.astype(np.int64), cfg.azimuth_sectors)
            r_lo, r_hi = self._radius_range
            ring = np.floor((np.hypot(dx, dy) - r_lo) * (cfg.radial_rings / (r_hi - r_lo)))
            ring = np.clip(ring.astype(np.int64), 0, cfg.radial_rings - 1)
            return ring * cfg.azimuth_sectors + sector
        col = np.clip((pixels[:, 0] * (cfg.grid_cols / self.camera.width)).astype(np.int64),
                      0, cfg.grid_cols - 1)
        row = np.clip((pixels[:, 1] * (cfg.grid_rows / self.camera.height)).astype(np.int64),
                      0, cfg.grid_rows - 1)
        return row * cfg.grid_cols + col

    def detect(self, grey: np.ndarray, existing: np.ndarray | None = None,
               max_new: int | None = None, avoid: np.ndarray | None = None) -> np.ndarray:
        """New corners, best first within each bucket's quota.

        Args:
            grey: uint8 [H, W] image.
            existing: [M, 2] pixels of current tracks: new corners keep min_distance_px from them,
                and they use up their buckets' quotas.
            max_new: at most this many corners; default max_features - M.
            avoid: optional bool [H, W], pixels where no corner may be placed (e.g. the classes
                the semantic policy drops: a corner there would only be rejected).
        Returns:
            float32 [K, 2] pixels (x, y), K <= max_new.
        """
        cfg = self.config
        existing = np.zeros((0, 2)) if existing is None else np.asarray(existing).reshape(-1, 2)
        if max_new is None:
            max_new = cfg.max_features - len(existing)
        if max_new <= 0:
            return np.zeros((0, 2), dtype=np.float32)
        x0, y0, x1, y1 = self._roi
        mask = self.mask[y0:y1, x0:x1]
        if avoid is not None:
            if avoid.shape != grey.shape[:2]:
                raise ValueError(f"avoid mask has shape {avoid.shape}, the image {grey.shape[:2]}")
            mask = np.where(avoid[y0:y1, x0:x1], np.uint8(0), mask)
        usable = mask  # full resolution, over the ROI
        image = np.ascontiguousarray(grey[y0:y1, x0:x1])
        # pyrDown's pixel i is centred on pixel 2i of the level below: corners scale by 2**level.
        step = 2**cfg.detect_level
        for _ in range(cfg.detect_level):
            image = cv2.pyrDown(image)
        mask = mask[::step, ::step][: image.shape[0], : image.shape[1]].copy()  # circles go in
        min_distance = cfg.min_distance_px / step
        if len(existing):
            radius = int(np.ceil(min_distance))
            for x, y in np.rint((existing - (x0, y0)) / step).astype(np.int64):
                cv2.circle(mask, (int(x), int(y)), radius, 0, -1)
        corners = cv2.goodFeaturesToTrack(image, 0, cfg.quality_level, min_distance, mask=mask,
                                          blockSize=cfg.block_size)
        if corners is None:
            return np.zeros((0, 2), dtype=np.float32)
        corners = corners.reshape(-1, 2) * np.float32(step) + np.float32((x0, y0))
        corners = corners[self._select(corners, existing, max_new)]
        if cfg.subpixel and len(corners):
            corners = self._refine(grey, corners, usable, existing)
        return corners

    def _refine(self, grey: np.ndarray, corners: np.ndarray, usable: np.ndarray,
                existing: np.ndarray) -> np.ndarray:
        """float32 [K, 2]: corners [K, 2] (pixels of `grey`) refined at full resolution. A corner
        keeps its coarse pixel where the refinement wanders off (along an edge: no corner there)
        or would break what the selection ensured: its bucket, the detection mask `usable` (over
        the ROI; all four pixels around it, which bilinear patches read) and min_distance_px from
        the `existing` [M, 2] tracks."""
        cfg = self.config
        step = 2**cfg.detect_level
        half = step + 1
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 10, 0.05)
        refined = cv2.cornerSubPix(grey, corners.reshape(-1, 1, 2).copy(), (half, half), (-1, -1),
                                   criteria).reshape(-1, 2)
        keep = np.linalg.norm(refined - corners, axis=1) <= 2 * step + 1
        keep &= self.bucket_of(refined) == self.bucket_of(corners)
        x0, y0 = self._roi[:2]
        cols = np.floor(refined[:, 0] - x0).astype(np.int64)
        rows = np.floor(refined[:, 1] - y0).astype(np.int64)
        keep &= (cols >= 0) & (rows >= 0) & (cols < usable.shape[1] - 1) & (rows < usable.shape[0] - 1)
        cols, rows = np.where(keep, cols, 0), np.where(keep, rows, 0)
        for dy in (0, 1):
            for dx in (0, 1):
                keep &= usable[rows + dy, cols + dx] > 0
        if len(existing):
            gap = np.linalg.norm(refined[:, None, :] - existing[None, :, :], axis=2).min(axis=1)
            keep &= gap >= cfg.min_distance_px
        return np.where(keep[:, None], refined, corners).astype(np.float32)

    def _select(self, corners: np.ndarray, existing: np.ndarray, max_new: int) -> np.ndarray:
        """Indices of the corners [K, 2] (sorted best first) within the bucket quotas: every
        bucket's best corner first, then every bucket's second best, ... (so a cut at max_new
        keeps the spread)."""
        quota = -(-self.config.max_features // self.n_buckets)
        free = quota - np.bincount(self.bucket_of(existing), minlength=self.n_buckets)
        bucket = self.bucket_of(corners)
        order = np.argsort(bucket, kind="stable")
        sorted_bucket = bucket[order]
        rank = np.arange(len(order)) - np.searchsorted(sorted_bucket, sorted_bucket, side="left")
        keep = rank < free[sorted_bucket]
        chosen, rank = order[keep], rank[keep]
        return chosen[np.lexsort((chosen, rank))][:max_new]
