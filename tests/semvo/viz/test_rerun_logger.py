"""RerunLogger: run the odometry on a small cylinder world, log to an .rrd, read it back with rerun."""

import dataclasses
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from sequence_factory import HEIGHT, WIDTH, texture_panorama, tiny_camera

from semvo.camera import OCamCamera
from semvo.config import make_config
from semvo.errors import SemvoError
from semvo.frontend.tracks import Tracks
from semvo.io import Frame, Sequence
from semvo.odometry import FrameInfo, Odometry, TrackState
from semvo.sim.cylinder import write_cylinder_sequence
from semvo.viz import STATE_COLORS, RerunLogger
from semvo.viz.rerun_logger import TRAJECTORY_PIECE

REPO_ROOT = Path(__file__).resolve().parents[3]
CALIB_640 = REPO_ROOT / "sequences" / "calib" / "semvo_pal_640x480.yaml"
FRAMES, EVERY, IMAGE_WIDTH = 30, 2, 320
BUILDING, CAR = 6, 12


@dataclasses.dataclass
class Logged:
    sequence: Sequence
    infos: list
    """FrameInfo copies of every frame."""
    rrd: Path
    chunks: dict
    """entity path -> the file's chunks of it."""

    def posed(self) -> list:
        return [info for info in self.infos if info.T_world_cam is not None]


def with_semantics(frame):
    """The frame with a synthetic label map: building, and a car in the right quarter."""
    labels = np.full(frame.image.shape[:2], BUILDING, np.uint8)
    labels[:, 3 * labels.shape[1] // 4:] = CAR
    return dataclasses.replace(frame, semantics=labels)


def read_chunks(rrd: Path) -> dict:
    from rerun.chunk import RrdReader

    chunks = {}
    for chunk in RrdReader(rrd).stream():
        chunks.setdefault(chunk.entity_path, []).append(chunk)
    return chunks


def column(chunks, name: str) -> list:
    """All rows of one column (e.g. 'frame', 'Scalars:scalars') over the chunks, in frame order."""
    rows = []
    for chunk in chunks:
        batch = chunk.to_record_batch()
        if name not in batch.schema.names:
            continue
        frames = batch.column("frame").to_pylist() if "frame" in batch.schema.names else [0] * batch.num_rows
        rows += list(zip(frames, batch.column(name).to_pylist(), strict=True))
    return [value for _, value in sorted(rows, key=lambda row: row[0])]


@pytest.fixture(scope="module")
def logged(tmp_path_factory) -> Logged:
    root = tmp_path_factory.mktemp("viz")
    path = write_cylinder_sequence(texture_panorama(root / "panorama.png"), CALIB_640, root / "seq",
                                   frames=FRAMES, radius_m=12.0)
    sequence = Sequence(path)
    # The car quarter is dropped at once (not verified by the geometry), so no landmark is a car's.
    drop_cars = {"semantics": {"gate": {"policy_verifies_motion": False}}}
    odometry = Odometry(make_config("default", drop_cars), sequence.camera, sequence.classes)
    rrd = root / "run" / "run.rrd"
    infos = []
    with RerunLogger(sequence.camera, sequence.classes, save_path=rrd, every=EVERY,
                     image_width=IMAGE_WIDTH, recording_name="test") as logger:
        logger.log_static(sequence.groundtruth.poses_T_world_cam)
        for frame in map(with_semantics, sequence):
            odometry.step(frame)
            logger.log_frame(frame, odometry.last_info, odometry)
            infos.append(odometry.last_info)
    return Logged(sequence, infos, rrd, read_chunks(rrd))


def test_every_entity_is_recorded(logged):
    expected = {
        "/", "/world", "/world/groundtruth", "/world/trajectory/0000", "/world/camera",
        "/world/camera/axes", "/world/landmarks", "/annular/image", "/annular/semantics",
        "/annular/features", "/panorama/image", "/panorama/semantics", "/panorama/features",
        "/metrics/tracks", "/metrics/speed",
    }
    assert expected <= set(logged.chunks), expected - set(logged.chunks)


def test_frames_carry_the_frame_and_time_timelines(logged):
    chunks = logged.chunks
    for entity in ("/metrics/tracks", "/annular/image", "/world/landmarks", "/world/camera"):
        temporal = [chunk for chunk in chunks[entity] if not chunk.is_static]
        assert temporal, entity
        for chunk in temporal:
            assert {"frame", "time"} <= set(chunk.timeline_names), entity
    assert column(chunks["/metrics/tracks"], "frame") == list(range(FRAMES))
    times = column(chunks["/metrics/tracks"], "time")
    assert np.allclose([t.total_seconds() for t in times], logged.sequence.timestamps)
    for entity in ("/", "/world", "/world/groundtruth", "/world/camera/axes"):
        assert all(chunk.is_static for chunk in chunks[entity]), entity


def test_metrics_are_the_frame_counts(logged):
    chunks = logged.chunks
    tracked, inliers, outliers, rejected = np.array(column(chunks["/metrics/tracks"], "Scalars:scalars")).T
    assert list(tracked) == [len(info.states) for info in logged.infos]
    assert list(inliers) == [np.sum(info.states == TrackState.INLIER) for info in logged.infos]
    rejected_states = [np.sum(info.states == TrackState.REJECTED_BY_SEMANTICS) for info in logged.infos]
    assert list(rejected) == rejected_states
    assert max(rejected) > 0  # the car quarter is dropped by the class policy
    names = column(chunks["/metrics/tracks"], "SeriesLines:names")[0]
    assert names == ["tracked", "inliers", "outliers", "rejected_by_semantics"]
    speeds = column(chunks["/metrics/speed"], "Scalars:scalars")
    assert len(speeds) == len(logged.posed()) - 1
    assert all(values[0] > 0 for values in speeds)


def test_images_every_kth_frame_downscaled_jpeg(logged):
    chunks = logged.chunks
    assert column(chunks["/annular/image"], "frame") == list(range(0, FRAMES, EVERY))
    assert column(chunks["/annular/image"], "EncodedImage:media_type")[0] == ["image/jpeg"]
    blob = column(chunks["/annular/image"], "EncodedImage:blob")[0][0]
    image = cv2.imdecode(np.frombuffer(bytes(blob), np.uint8), cv2.IMREAD_UNCHANGED)
    assert image.shape[:2] == (IMAGE_WIDTH * 480 // 640, IMAGE_WIDTH)
    panorama = column(chunks["/panorama/image"], "EncodedImage:blob")[0][0]
    assert cv2.imdecode(np.frombuffer(bytes(panorama), np.uint8), cv2.IMREAD_UNCHANGED).shape[1] == 1024
    features = np.array(column(chunks["/annular/features"], "Points2D:positions")[-1])
    last = logged.infos[FRAMES - EVERY]
    assert np.allclose(features, (last.pixels + 0.5) * IMAGE_WIDTH / 640, atol=1e-4)
    colors = set(column(chunks["/annular/features"], "Points2D:colors")[-1])
    assert len(colors) >= 2  # several states: at least inliers and semantic rejections
    segmentation = column(chunks["/annular/semantics"], "SegmentationImage:format")[0][0]
    assert (segmentation["width"], segmentation["height"]) == (IMAGE_WIDTH, IMAGE_WIDTH * 3 // 4)


def test_trajectory_camera_and_landmarks(logged):
    chunks, posed = logged.chunks, logged.posed()
    strips = column(chunks["/world/trajectory/0000"], "LineStrips3D:strips")
    assert len(posed) >= 10
    assert np.allclose(strips[-1][0], [info.T_world_cam[:3, 3] for info in posed], atol=1e-6)
    translations = column(chunks["/world/camera"], "Transform3D:translation")
    assert np.allclose(translations[-1][0], posed[-1].T_world_cam[:3, 3], atol=1e-6)
    rotation = np.array(column(chunks["/world/camera"], "Transform3D:mat3x3")[-1][0]).reshape(3, 3).T
    assert np.allclose(rotation, posed[-1].T_world_cam[:3, :3], atol=1e-6)  # stored column-major
    class_ids = column(chunks["/world/landmarks"], "Points3D:class_ids")[-1]
    positions = column(chunks["/world/landmarks"], "Points3D:positions")[-1]
    assert len(class_ids) == len(positions) > 20
    assert BUILDING in class_ids and CAR not in class_ids


def test_the_file_is_finished_and_has_the_default_layout(logged):
    from rerun.chunk import RrdReader

    reader = RrdReader(logged.rrd)
    assert len(reader.recordings()) == 1
    assert len(reader.blueprints()) == 1
    assert len(reader.store()) > 0  # reads the footer's manifest: the file was closed properly


def test_long_trajectories_are_split_into_connected_pieces(tmp_path):
    """A stub odometry: grey images, no labels, lost frames, more poses than one piece holds."""
    camera = tiny_camera()
    tracks = Tracks.new(0, np.arange(3), np.float32([[30, 30], [60, 40], [50, 20]]))
    odometry = SimpleNamespace(tracker=SimpleNamespace(tracks=tracks),
                               landmarks_world=lambda: (np.arange(3), np.eye(3)))
    frames = TRAJECTORY_PIECE + 60
    rrd = tmp_path / "stub.rrd"
    with RerunLogger(camera, save_path=rrd, every=7) as logger:
        for index in range(frames):
            pose = np.eye(4)
            pose[:3, 3] = (index, 0, 0)
            info = FrameInfo(index, 0.1 * index, tracks.ids, tracks.pixels, np.int8([0, 1, 2]),
                             tracks.ref_label, None if index % 10 == 3 else pose, False)
            image = np.full((camera.height, camera.width), 100, np.uint8)
            logger.log_frame(Frame(index, 0.1 * index, image, tmp_path / f"{index}.png"), info, odometry)
    chunks = read_chunks(rrd)
    first = column(chunks["/world/trajectory/0000"], "LineStrips3D:strips")[-1][0]
    second = column(chunks["/world/trajectory/0001"], "LineStrips3D:strips")[-1][0]
    xs = [index for index in range(frames) if index % 10 != 3]
    assert len(first) == TRAJECTORY_PIECE + 1
    assert [p[0] for p in first] + [p[0] for p in second[1:]] == xs  # shares one point, no gap
    assert column(chunks["/annular/image"], "frame") == list(range(0, frames, 7))
    assert "/annular/semantics" not in chunks
    assert column(chunks["/world/landmarks"], "Points3D:class_ids")[-1] == [255, 255, 255]


def test_state_colors_follow_track_states():
    assert len(STATE_COLORS) == len(TrackState)
    assert tuple(STATE_COLORS[TrackState.INLIER]) == (0, 220, 0)
    assert tuple(STATE_COLORS[TrackState.OUTLIER]) == (230, 0, 0)
    assert tuple(STATE_COLORS[TrackState.REJECTED_BY_SEMANTICS]) == (255, 0, 255)


def test_logger_needs_a_sink():
    with pytest.raises(ValueError, match="spawn"):
        RerunLogger(tiny_camera())


def test_importing_semvo_viz_does_not_import_rerun():
    code = "import sys, semvo.viz; assert 'rerun' not in sys.modules and 'gtsam' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_static_world_axes_and_aligned_groundtruth(tmp_path):
    import rerun as rr

    camera = OCamCamera(WIDTH, HEIGHT, poly=[-18.0, 0.0, 0.05, -1e-3, 2e-5], center=(47.5, 35.5),
                        annulus=(10.0, 34.0), mount="down")
    groundtruth = np.tile(np.eye(4), (5, 1, 1))
    groundtruth[:, :3, 3] = np.arange(15).reshape(5, 3)
    with RerunLogger(camera, save_path=tmp_path / "static.rrd") as logger:
        logger.log_static(groundtruth, align=lambda positions: 2 * positions)
    chunks = read_chunks(tmp_path / "static.rrd")
    axes = column(chunks["/world"], "ViewCoordinates:xyz")[0][0]
    assert axes == [d.value for d in rr.ViewCoordinates.RIGHT_HAND_Z_DOWN.coordinates]  # R, B, D
    strip = column(chunks["/world/groundtruth"], "LineStrips3D:strips")[0][0]
    assert np.allclose(strip, 2 * groundtruth[:, :3, 3])
    context = column(chunks["/"], "AnnotationContext:context")[0][0]
    labels = {entry["class_id"]: entry["class_description"]["info"]["label"] for entry in context}
    assert labels[BUILDING] == "building" and labels[CAR] == "car" and labels[255] == "unknown"


def test_spawning_a_viewer_needs_a_display(monkeypatch):
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(SemvoError, match="no display"):
        RerunLogger(tiny_camera(), spawn=True)
