"""The odometry configuration: dataclasses with a docstring per field, named presets.

`semvo run --config FILE` applies a YAML file of overrides on top of `--preset NAME`; unknown
keys are errors. The resolved configuration is written to RUN_DIR/config.yaml.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from enum import StrEnum

from semvo.backend import WindowConfig
from semvo.config_io import ConfigError, update
from semvo.frontend import DetectorConfig, SemanticGateConfig, TrackerConfig


def _at_least(config, minimum: float, *names: str, why: str = "") -> None:
    """ValueError naming the first field of `config` below `minimum` (`why`: the reason, if any)."""
    for name in names:
        value = getattr(config, name)
        if not value >= minimum:
            raise ValueError(f"{name} must be >= {minimum}{why}, got {value}")


def _positive(config, *names: str) -> None:
    """ValueError naming the first field of `config` that is not > 0."""
    for name in names:
        value = getattr(config, name)
        if not value > 0:
            raise ValueError(f"{name} must be > 0, got {value}")


class SemanticsMode(StrEnum):
    """Where label maps come from: none (gate off), gt (semantics/), files, swaftnet."""

    NONE = "none"
    GT = "gt"
    FILES = "files"
    SWAFTNET = "swaftnet"


@dataclass(frozen=True)
class SemanticsConfig:
    mode: SemanticsMode = SemanticsMode.NONE
    """Label source; `none` runs the very same pipeline with the semantic gate off."""
    semantics_dir: str | None = None
    """Folder of label PNGs named like the images, for mode `files`."""
    labels_unfolded: bool = False
    """Mode `files`: the label PNGs are panoramas (unfolded in semvo's convention, 360 deg wide,
    over the calibration's valid band, any size; sequences/README.md), as a segmentation network
    run on unfolded panoramas writes them (DS-PASS); each is folded back onto the annular image
    (nearest, 255 where nothing maps) as it is read."""
    gate: SemanticGateConfig = field(default_factory=SemanticGateConfig)
    """The gate's two parts (label consistency, class policy), switchable separately."""
    release_rejected_tracks: bool = True
    """Stop tracking what the gate rejected for good (dropped classes, inconsistent tracks), so
    new corners are detected elsewhere and the usable tracks keep the full feature budget."""


@dataclass(frozen=True)
class InitConfig:
    min_tracks: int = 60
    """Tracks shared with the reference frame needed to try a two-view initialisation."""
    min_parallax_deg: float = 1.5
    """Median rotation-compensated parallax (deg) the first baseline must reach; below it the
    motion is treated as (near) pure rotation and the reference is kept."""
    min_inliers: int = 50
    """Essential-matrix inliers needed to accept the initialisation."""
    min_landmarks: int = 40
    """Triangulated points (positive depth along both rays, enough angle) needed."""
    max_wait_frames: int = 40
    """After this many frames without initialising, the reference frame moves forward."""
    max_references: int = 3
    """Reference frames tried per frame, longest baseline first: the oldest waiting frame that
    shares `min_tracks` tracks, then ones halfway and three quarters of the way to the newest.
    A long baseline is the most accurate, but its tracks have drifted the longest, and in a
    turn among moving agents it may never gather `min_inliers`. 1 tries the oldest only
    (eval/STUDIES.md, section `init.max_references`)."""

    adjust_with_waiting_frames: bool = True
    """Bundle-adjust the new map together with the frames seen while initialising (posed
    from it), the first keyframe fixed and the first baseline's length held, instead of
    leaving the two-view map (both keyframes fixed) and those frames' first poses as they
    are (eval/STUDIES.md, section `init.adjust_with_waiting_frames`)."""

    def __post_init__(self):
        _at_least(self, 5, "min_tracks", "min_inliers", why=" (the essential matrix's minimal sample)")
        _at_least(self, 4, "min_landmarks", why=" (tracking needs 4 landmarks)")
        _at_least(self, 1, "max_wait_frames", "max_references")
        _at_least(self, 0, "min_parallax_deg")


@dataclass(frozen=True)
class TrackingConfig:
    ransac_threshold_px: float = 1.5
    """Inlier threshold of the RANSAC estimators, pixels; converted to an angle with the
    camera's median angular pixel size so one setting serves every camera."""
    ransac_max_iterations: int = 300
    """Upper bound of the absolute-pose and essential RANSAC samples."""
    min_inliers: int = 20
    """Absolute-pose inliers below which a frame is lost."""
    max_lost_frames: int = 3
    """Consecutive lost frames after which the odometry re-initialises (a new segment)."""
    reattach_speed_window_s: float = 1.0
    """A new segment's scale makes it move at the speed of the good frames in this many seconds
    before the loss, fitted with a constant acceleration (monocular: nothing else carries the
    scale across a tracking loss)."""
    landmark_max_outlier_frames: int = 2
    """A landmark that is a RANSAC outlier in this many frames is dropped."""
    refind_lost_landmarks: bool = True
    """Look again for the landmarks of the newest keyframe whose tracks were lost since (e.g.
    behind a passing person): KLT from that keyframe's image, started where the frame's pose
    projects the landmark; those found are tracked again under their old ids. A landmark not
    found is looked for again after 1, 2, 4, then every 8 frames (eval/STUDIES.md, section
    `tracking.refind_lost_landmarks`)."""
    refind_every_frames: int = 2
    """Look at every keyframe and every this many frames between (1: every frame)."""
    refind_template_keyframes: int = 1
    """How many of the newest keyframes serve as templates (a frame that just became a
    keyframe uses the ones before it); each landmark is looked for from the newest that
    observed it."""
    refind_max_error_px: float = 3.0
    """A landmark found again must lie within this many pixels (as an angle, like
    `ransac_threshold_px`) of its projection."""

    def __post_init__(self):
        _positive(self, "ransac_threshold_px", "reattach_speed_window_s")
        _at_least(self, 1, "ransac_max_iterations", "max_lost_frames", "landmark_max_outlier_frames")
        _at_least(self, 3, "min_inliers", why=" (the absolute pose's minimal sample)")
        if self.refind_max_error_px <= 0:
            raise ValueError(f"refind_max_error_px must be > 0, got {self.refind_max_error_px}")
        if self.refind_template_keyframes < 1 or self.refind_every_frames < 1:
            raise ValueError("need refind_template_keyframes >= 1 and refind_every_frames >= 1, got "
                             f"{self.refind_template_keyframes} and {self.refind_every_frames}")


@dataclass(frozen=True)
class KeyframeConfig:
    min_parallax_deg: float = 2.0
    """New keyframe when the median rotation-compensated parallax since the last one exceeds this."""
    max_interval_frames: int = 8
    """New keyframe at least every this many tracked frames."""
    min_landmark_fraction: float = 0.6
    """New keyframe when fewer than this fraction of the last keyframe's landmarks are tracked."""
    min_triangulation_angle_deg: float = 1.0
    """Smallest angle between two rays for a new landmark."""
    map_every_frame_below: int = 80
    """While fewer landmarks than this are tracked, map new ones at every frame (against their
    first window keyframe), not only at keyframes: short-lived tracks (fast forward motion) then
    still become landmarks. With a healthy map, short-baseline points would only add noise."""
    window_size: int = 6
    """Keyframes in the sliding-window bundle adjustment."""
    anchor_keyframes: int = 8
    """Keyframes just before the window that join its bundle adjustment held fixed, with their
    observations of the window's landmarks: they tie the window's scale to the map's longer
    history. 0 fixes only the window's own oldest keyframes, whose single baseline then carries
    the scale from window to window (about 3x the ATE on simulated robot runs)."""
    linearize_anchors: bool = True
    """Anchors' observations enter the bundle adjustment as priors on the landmarks, linearized
    once (no pose variables for the anchors: about half the solve time)."""
    fixed_window_keyframes: int = 1
    """Oldest window keyframes held fixed as well (at least two keyframes are: the gauge)."""
    pose_graph_sigma_rot_deg: float = 0.1
    """Rotation sigma of the pose graph's keyframe-to-keyframe edges, degrees."""
    pose_graph_sigma_trans: float = 0.01
    """Translation sigma of those edges, in units of the segment's first baseline."""
    repose_intervals: int = 1
    """After each new keyframe's bundle adjustment, pose the frames tracked in this many of the
    newest keyframe intervals again (a robust refinement from their poses, no sampling) against
    the optimised landmarks that at least two window keyframes see, so that they agree with the
    keyframes on both sides of them. 0: frames keep the poses they were tracked with
    (eval/STUDIES.md, section `keyframes.repose_intervals`)."""

    refine_first_baseline: bool = True
    """While a segment's first keyframe is in the window (its first `window_size` keyframes),
    hold only that keyframe fixed and the first baseline's length (a range factor: the scale),
    so that the second keyframe's pose, which the two-view geometry gave, is refined with the
    later keyframes' views instead of holding the gauge as it is; the frames seen while
    initialising are blended between the two (`frame_poses`), so its moves are no step into
    it. No effect with `fixed_window_keyframes` >= 2 (eval/STUDIES.md, section
    `keyframes.refine_first_baseline`)."""

    adjust_delay_frames: int = 6
    """Frames tracked after a new keyframe before its window bundle adjustment takes effect. 0:
    at once, before the next frame. With more, `semvo run` solves it in a worker process while
    those frames are tracked (gtsam holds the GIL, so a thread could not overlap it), and the
    next keyframe, if it comes sooner, waits for it. Frames tracked meanwhile are posed again
    against the adjusted map once it is applied (all but the newest two, which the next frame's
    prediction reads, in the worker), and their RANSAC outliers do not count against the
    landmarks. The re-posing of the interval before the keyframe (`repose_intervals`) runs in
    the worker as well; its poses are taken at the next adjustment. The trajectory depends on
    this number, never on the worker's timing (eval/STUDIES.md, section
    `keyframes.adjust_delay_frames`)."""

    def __post_init__(self):
        _at_least(self, 0, "min_parallax_deg", "map_every_frame_below", "anchor_keyframes",
                  "fixed_window_keyframes")
        _positive(self, "min_triangulation_angle_deg", "pose_graph_sigma_rot_deg", "pose_graph_sigma_trans")
        _at_least(self, 1, "max_interval_frames")
        _at_least(self, 2, "window_size")
        if not 0 <= self.min_landmark_fraction <= 1:
            raise ValueError(f"min_landmark_fraction must be in [0, 1], got {self.min_landmark_fraction}")
        if self.adjust_delay_frames < 0:
            raise ValueError(f"adjust_delay_frames must be >= 0, got {self.adjust_delay_frames}")
        if self.repose_intervals < 0:
            raise ValueError(f"repose_intervals must be >= 0, got {self.repose_intervals}")


@dataclass(frozen=True)
class OdometryConfig:
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    """Corner detection inside the valid annulus, bucketed over azimuth and elevation."""
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    """Pyramidal KLT with a forward-backward check on the raw image."""
    semantics: SemanticsConfig = field(default_factory=SemanticsConfig)
    """Label source and semantic gate."""
    init: InitConfig = field(default_factory=InitConfig)
    """Two-view initialisation."""
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    """Frame-to-map tracking (absolute pose)."""
    keyframes: KeyframeConfig = field(default_factory=KeyframeConfig)
    """Keyframe selection, triangulation and the window size."""
    window: WindowConfig = field(default_factory=WindowConfig)
    """The gtsam sliding-window bundle adjustment."""
    scale_detector_to_image: bool = True
    """`detector.min_distance_px` is for a 1280x960 image; scale it with the image diagonal."""
    seed: int = 0
    """Seed of every RANSAC; the same input and configuration give the same trajectory."""

    def __post_init__(self):
        _at_least(self, 0, "seed")


GATE_PARTS: dict[str, tuple[bool, bool]] = {
    "consistency": (True, False),
    "policy": (False, True),
    "both": (True, True),
}
"""Gate variant name -> (label consistency on, class policy on)."""


def with_semantics(
    config: OdometryConfig,
    mode: SemanticsMode | str,
    gate: str = "both",
    semantics_dir: str | None = None,
    labels_unfolded: bool | None = None,
) -> OdometryConfig:
    """`config` with its label source `mode` and the parts of the semantic gate named by `gate`
    (`semantics_dir` and `labels_unfolded` replace the configuration's when given)."""
    consistency, class_policy = GATE_PARTS[gate]
    semantics = dataclasses.replace(
        config.semantics,
        mode=SemanticsMode(mode),
        semantics_dir=semantics_dir or config.semantics.semantics_dir,
        labels_unfolded=config.semantics.labels_unfolded if labels_unfolded is None else labels_unfolded,
        gate=dataclasses.replace(config.semantics.gate, consistency=consistency, class_policy=class_policy),
    )
    return dataclasses.replace(config, semantics=semantics)


PRESETS: dict[str, dict] = {
    "default": {},
    "fast": {
        "detector": {"max_features": 200},
        "keyframes": {"window_size": 4},
        "tracking": {"ransac_max_iterations": 150},
    },
    "accurate": {
        "detector": {"max_features": 500},
        "keyframes": {"window_size": 10},
        "tracking": {"ransac_max_iterations": 600},
    },
}
"""Named presets: overrides of the defaults (`semvo run --preset NAME`). `fast` is for slower
CPUs (faster, less accurate); `accurate` is for 1280x960 or offline runs (a smoother
trajectory, slower). eval/STUDIES.md, section `PRESETS`, has their measured cost."""


def make_config(
    preset: str = "default", overrides: dict | None = None, where: str = "config"
) -> OdometryConfig:
    """The defaults with a preset and then `overrides` (nested dict) applied."""
    if preset not in PRESETS:
        raise ConfigError(f"unknown preset '{preset}' (known: {', '.join(PRESETS)})")
    config = update(OdometryConfig(), PRESETS[preset], f"preset {preset}")
    return update(config, overrides or {}, where)
