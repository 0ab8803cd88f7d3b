"""Log a run of the odometry to rerun: a live viewer (`spawn`) and/or an .rrd file (`save_path`).

    logger = RerunLogger(sequence.camera, sequence.classes, save_path=run_dir / "run.rrd")
    logger.log_static(sequence.groundtruth.poses_T_world_cam if sequence.groundtruth else None)
    for frame in sequence:
        odometry.step(frame)
        logger.log_frame(frame, odometry.last_info, odometry)
    logger.close()

Entity tree (3D entities in the odometry's world frame, whose unit is its first baseline):

    /                        AnnotationContext: the class table (ids, names, colours); 255 unknown
    world                    ViewCoordinates: RIGHT_HAND_Z_UP (RIGHT_HAND_Z_DOWN for a down mount)
    world/groundtruth        LineStrips3D, the ground truth AS GIVEN: in its own world frame
    world/trajectory/NNNN    LineStrips3D, the estimated camera centres so far, in pieces
    world/camera             Transform3D T_world_cam of the latest posed frame
    world/camera/axes        Arrows3D: camera x (red), y (green), z = optical axis (blue)
    world/landmarks          Points3D of the current segment, coloured by class    (every k-th)
    annular/image            EncodedImage (JPEG) of the raw image, `image_width` wide (every k-th)
    annular/semantics        SegmentationImage of the frame's label map, if it has one (every k-th)
    annular/features         Points2D of the tracks, coloured by TrackState         (every k-th)
    panorama/image           EncodedImage (JPEG) of the unfolded image              (every k-th)
    panorama/semantics       SegmentationImage of the unfolded label map            (every k-th)
    panorama/features        Points2D of the tracks on the panorama                 (every k-th)
    metrics/tracks           Scalars [4]: tracked (all tracks), inliers, RANSAC outliers, rejected by
                             semantics: the series' names and colours are logged static
    metrics/speed            Scalars, world units per second between consecutive posed frames

Timelines: "frame" (sequence, the frame index) and "time" (duration, the frame's `t` in seconds).

World axes: the odometry's world is the camera frame of its first keyframe (x = image columns,
y = image rows, z = optical axis). A PAL is mounted axis-up, so that z points up in practice and
the world is logged as RIGHT_HAND_Z_UP (z down for `mount: down`). No Pinhole is logged for the
camera: a PAL sees a 360 deg band around its axis, which a pinhole frustum would misrepresent.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from semvo.camera.base import Camera, Mount
from semvo.camera.panorama import Panorama
from semvo.classes import UNKNOWN_LABEL, ClassTable
from semvo.errors import SemvoError
from semvo.io.output import make_folder
from semvo.viz.view import display_available

if TYPE_CHECKING:  # semvo.odometry pulls in gtsam: not needed to import semvo.viz
    from semvo.io import Frame
    from semvo.odometry import FrameInfo, Odometry

log = logging.getLogger(__name__)

TRACKED, INLIER, OUTLIER, REJECTED_BY_SEMANTICS = range(4)
"""The semvo.odometry.TrackState codes (a test checks they agree)."""
STATE_COLORS = np.array([(160, 160, 160), (0, 220, 0), (230, 0, 0), (255, 0, 255)], dtype=np.uint8)
STATE_COLORS.setflags(write=False)
"""[4, 3] RGB by TrackState code: tracked grey, inlier green, RANSAC outlier red, rejected magenta."""

TRAJECTORY_PIECE = 256
"""Poses per `world/trajectory/NNNN` strip (a piece starts at the last pose of the one before): a
frame's row holds only its own piece, so the recording grows linearly with the run's length."""
UNKNOWN_COLOR = (128, 128, 128)
ESTIMATE_COLOR = (0, 150, 255)
GROUNDTRUTH_COLOR = (255, 170, 0)
_COUNT_SERIES = (  # (series, colour) of `track_counts`
    ("tracked", (160, 160, 160)),
    ("inliers", (0, 220, 0)),
    ("outliers", (230, 0, 0)),
    ("rejected_by_semantics", (255, 0, 255)),
)


def track_counts(states: np.ndarray) -> list[int]:
    """[tracked (all tracks), inliers, RANSAC outliers, rejected by semantics] of TrackState codes."""
    counts = np.bincount(np.asarray(states, dtype=np.int64), minlength=len(STATE_COLORS))
    return [len(states), int(counts[INLIER]), int(counts[OUTLIER]), int(counts[REJECTED_BY_SEMANTICS])]


def default_blueprint():
    """The viewer layout: the 3D world left; annular image, panorama and metrics right."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="world"),
            rrb.Vertical(
                rrb.Horizontal(rrb.Spatial2DView(origin="annular", name="annular image"),
                               rrb.TimeSeriesView(origin="metrics/tracks", name="tracks"),
                               column_shares=[3, 2]),
                rrb.Spatial2DView(origin="panorama", name="panorama"),
                rrb.TimeSeriesView(origin="metrics/speed", name="speed (world units / s)"),
                row_shares=[3, 2, 1],
            ),
            column_shares=[1, 1],
        ),
        rrb.TimePanel(timeline="frame"),
    )


class RerunLogger:
    """Streams the odometry's per-frame state to rerun; see the module docstring for the entities.

    Args:
        camera: the sequence's camera (for the panorama and the world's up direction).
        classes: the class table (annotation context, landmark colours); default: the project's.
        spawn: start a live viewer and stream to it (SemvoError on Linux without a display).
        save_path: write the recording to this .rrd file (parent folders are created).
        every: log the images, features and landmarks every `every`-th logged frame (the
            metrics, trajectory and camera pose every frame).
        image_width: width of the logged annular image, pixels (never upscaled).
        panorama_width: width of the logged panorama, pixels.
        jpeg_quality: JPEG quality 0..100 of the logged images.
        axis_length: length of the camera's axis arrows, world units (the odometry's unit is its
            first baseline).
        application_id, recording_name: shown by the viewer.
    """

    def __init__(self, camera: Camera, classes: ClassTable | None = None, *, spawn: bool = False,
                 save_path: Path | None = None, every: int = 5, image_width: int = 640,
                 panorama_width: int = 1024, jpeg_quality: int = 80, axis_length: float = 0.5,
                 application_id: str = "semvo", recording_name: str | None = None):
        import rerun as rr

        if not spawn and save_path is None:
            raise ValueError("RerunLogger needs spawn=True and/or a save_path")
        if spawn and not display_available():
            raise SemvoError("no display for a live rerun viewer (DISPLAY is unset): save the recording "
                             "to a file instead and open it where there is one")
        if every < 1 or image_width < 2 or panorama_width < 2 or not 0 <= jpeg_quality <= 100:
            raise ValueError(f"bad settings: every={every}, image_width={image_width}, "
                             f"panorama_width={panorama_width}, jpeg_quality={jpeg_quality}")
        self.camera = camera
        self.classes = classes or ClassTable.load()
        self.every = int(every)
        self.image_width = int(image_width)
        self.panorama_width = int(panorama_width)
        self.jpeg_quality = int(jpeg_quality)
        self.axis_length = float(axis_length)
        self.save_path = None if save_path is None else Path(save_path)
        self._rr = rr
        self.recording = rr.RecordingStream(application_id)
        if self.save_path is not None:
            make_folder(self.save_path.parent)
        layout = default_blueprint()
        if spawn and self.save_path is not None:
            self.recording.spawn(connect=False)
            self.recording.set_sinks(rr.GrpcSink(), rr.FileSink(str(self.save_path)),
                                     default_blueprint=layout)
        elif spawn:
            self.recording.spawn(default_blueprint=layout)
        else:
            self.recording.save(self.save_path, default_blueprint=layout)
        if recording_name is not None:
            self.recording.send_recording_name(recording_name)
        self._static_done = False
        self._closed = False
        self._frames_logged = 0
        self._piece = np.zeros((TRAJECTORY_PIECE + 1, 3))
        self._piece_length = 0
        self._pieces = 0
        self._last_pose: tuple[float, np.ndarray] | None = None
        self._track_labels = np.full(1024, UNKNOWN_LABEL, dtype=np.uint8)
        self._landmark_palette = self.classes.palette()
        self._landmark_palette[UNKNOWN_LABEL] = UNKNOWN_COLOR

    # --- once ---------------------------------------------------------------------------------
    def log_static(self, groundtruth_T_world_cam: np.ndarray | None = None, *,
                   align: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        """Log what does not change: world axes, class table, camera axes, series styles and the
        ground truth [N, 4, 4] T_world_cam when given.

        The ground truth is in its own world frame, which differs from the odometry's by a
        similarity: it is logged as given, unless `align` maps its positions [N, 3] into the
        odometry's world. `log_frame` calls this (without ground truth) if you did not.
        """
        rr, rec = self._rr, self.recording
        up = rr.ViewCoordinates.RIGHT_HAND_Z_UP if self.camera.mount is Mount.UP \
            else rr.ViewCoordinates.RIGHT_HAND_Z_DOWN
        rec.log("world", up, static=True)
        infos = [rr.AnnotationInfo(id=c.id, label=c.name, color=c.color) for c in self.classes]
        infos.append(rr.AnnotationInfo(id=UNKNOWN_LABEL, label="unknown", color=(0, 0, 0, 0)))
        rec.log("/", rr.AnnotationContext(infos), static=True)
        rec.log("world/camera/axes", rr.Arrows3D(
            vectors=np.eye(3) * self.axis_length, colors=[(255, 0, 0), (0, 255, 0), (0, 0, 255)],
            labels=["x", "y", "z"]), static=True)
        rec.log("metrics/tracks", rr.SeriesLines(colors=[color for _, color in _COUNT_SERIES],
                                                 names=[name for name, _ in _COUNT_SERIES]), static=True)
        rec.log("metrics/speed", rr.SeriesLines(colors=[ESTIMATE_COLOR], names=["speed"]), static=True)
        if groundtruth_T_world_cam is not None:
            positions = np.asarray(groundtruth_T_world_cam, dtype=np.float64).reshape(-1, 4, 4)[:, :3, 3]
            if align is not None:
                positions = np.asarray(align(positions), dtype=np.float64).reshape(-1, 3)
            rec.log("world/groundtruth", rr.LineStrips3D(
                [positions], colors=[GROUNDTRUTH_COLOR], radii=rr.components.Radius.ui_points(1.5),
                labels=["ground truth" if align is not None else "ground truth (own world frame)"]),
                static=True)
        self._static_done = True

    # --- every frame --------------------------------------------------------------------------
    def log_frame(self, frame: Frame, info: FrameInfo, odometry: Odometry) -> None:
        """Log one frame after `odometry.step(frame)`; `info` is `odometry.last_info`."""
        if self._closed:
            raise RuntimeError("RerunLogger.log_frame after close()")
        if not self._static_done:
            self.log_static()
        rr, rec = self._rr, self.recording
        rec.set_time("frame", sequence=int(frame.index))
        rec.set_time("time", duration=float(frame.t))
        self._remember_labels(info)
        rec.log("metrics/tracks", rr.Scalars(track_counts(info.states)))
        if info.T_world_cam is not None:
            self._log_pose(float(frame.t), np.asarray(info.T_world_cam, dtype=np.float64))
        if self._frames_logged % self.every == 0:
            self._log_images(frame, info)
            self._log_landmarks(odometry)
        self._frames_logged += 1

    def close(self) -> None:
        """Flush the sinks and finish the file; later calls do nothing."""
        if self._closed:
            return
        self._closed = True
        try:
            self.recording.flush()
        except RuntimeError as exc:  # a viewer that was closed or never came up; the file is kept
            log.warning("rerun: %s", exc)
        self.recording.disconnect()

    def __enter__(self) -> RerunLogger:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- parts --------------------------------------------------------------------------------
    def _remember_labels(self, info: FrameInfo) -> None:
        """Track id -> reference label (a landmark id is a track id), kept after a track dies."""
        known = info.labels != UNKNOWN_LABEL
        ids = info.ids[known]
        if len(ids) == 0:
            return
        if ids.max() >= len(self._track_labels):
            grown = np.full(max(2 * len(self._track_labels), int(ids.max()) + 1), UNKNOWN_LABEL, np.uint8)
            grown[:len(self._track_labels)] = self._track_labels
            self._track_labels = grown
        self._track_labels[ids] = info.labels[known]

    def _log_pose(self, t: float, T_world_cam: np.ndarray) -> None:
        rr, rec = self._rr, self.recording
        position = T_world_cam[:3, 3].copy()
        if self._last_pose is not None and t > self._last_pose[0]:
            speed = np.linalg.norm(position - self._last_pose[1]) / (t - self._last_pose[0])
            rec.log("metrics/speed", rr.Scalars(float(speed)))
        self._last_pose = (t, position)
        rec.log("world/camera", rr.Transform3D(translation=position, mat3x3=T_world_cam[:3, :3]))
        if self._piece_length == len(self._piece):
            self._piece[0] = self._piece[-1]
            self._piece_length = 1
            self._pieces += 1
        entity = f"world/trajectory/{self._pieces:04d}"
        if self._piece_length <= 1:  # a new piece: its style once, static (cheaper than per frame)
            rec.log(entity, rr.LineStrips3D.from_fields(
                colors=[ESTIMATE_COLOR], radii=rr.components.Radius.ui_points(1.5)), static=True)
        self._piece[self._piece_length] = position
        self._piece_length += 1
        rec.log(entity, rr.LineStrips3D.from_fields(strips=[self._piece[:self._piece_length]]))

    def _log_images(self, frame: Frame, info: FrameInfo) -> None:
        rr, rec = self._rr, self.recording
        image = frame.image
        height, width = image.shape[:2]
        scale = min(1.0, self.image_width / width)
        size = (max(1, round(width * scale)), max(1, round(height * scale)))
        small = cv2.resize(image, size, interpolation=cv2.INTER_AREA) if scale < 1 else image
        rec.log("annular/image", self._jpeg(small))
        if frame.semantics is not None:
            labels = cv2.resize(frame.semantics, size, interpolation=cv2.INTER_NEAREST) \
                if scale < 1 else frame.semantics
            rec.log("annular/semantics", rr.SegmentationImage(labels, opacity=0.5))
        pixels = np.asarray(info.pixels, dtype=np.float64).reshape(-1, 2)
        colors = STATE_COLORS[np.asarray(info.states, dtype=np.int64)]
        rec.log("annular/features", rr.Points2D((pixels + 0.5) * np.array(size) / (width, height),
                                                colors=colors, radii=2.0))
        panorama = Panorama.for_camera(self.camera, width=self.panorama_width)
        rec.log("panorama/image", self._jpeg(panorama.unfold(image)))
        if frame.semantics is not None:
            rec.log("panorama/semantics", rr.SegmentationImage(panorama.unfold_labels(frame.semantics),
                                                               opacity=0.5))
        coords = panorama.panorama_coordinates(self.camera.unproject(pixels)) if len(pixels) \
            else np.zeros((0, 2))
        inside = np.all(np.isfinite(coords), axis=1) & (coords[:, 1] >= -0.5) \
            & (coords[:, 1] < panorama.height - 0.5)
        rec.log("panorama/features", rr.Points2D(coords[inside] + 0.5, colors=colors[inside], radii=2.0))

    def _log_landmarks(self, odometry: Odometry) -> None:
        rr = self._rr
        ids, points = odometry.landmarks_world()
        labels = np.full(len(ids), UNKNOWN_LABEL, dtype=np.uint8)
        seen = ids < len(self._track_labels)
        labels[seen] = self._track_labels[ids[seen]]
        self.recording.log("world/landmarks", rr.Points3D(
            points, colors=self._landmark_palette[labels], class_ids=labels,
            radii=rr.components.Radius.ui_points(2.0)))

    def _jpeg(self, image: np.ndarray):
        bgr = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
        ok, data = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        if not ok:
            raise RuntimeError(f"JPEG encoding of a {image.shape} image failed")
        return self._rr.EncodedImage(contents=data.tobytes(), media_type="image/jpeg")
