"""Writes tiny ROS 1 and ROS 2 bags for tests with rosbags' own writers (importable: pytest puts
tests/ on the path)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from scipy.spatial.transform import Rotation

from semvo.io import Sequence

NS = 1_000_000_000
SAMPLE = Path(__file__).resolve().parents[1] / "sequences" / "sample"
STORES = {"ros1": Stores.ROS1_NOETIC, "sqlite3": Stores.ROS2_HUMBLE, "mcap": Stores.ROS2_HUMBLE}


def frame_image(index: int, width: int = 96, height: int = 72) -> np.ndarray:
    """uint8 RGB [H, W, 3] image that differs per frame and channel."""
    rows, cols = np.indices((height, width))
    return np.stack([(cols * 2 + index) % 256, (rows * 3 + index) % 256, np.full_like(rows, 40 + index)],
                    axis=2).astype(np.uint8)


class BagWriter:
    """`kind` 'ros1' (a .bag file), 'sqlite3' or 'mcap' (ROS 2 bag folders) at `path`."""

    def __init__(self, path: Path, kind: str):
        self.kind, self.store = kind, get_typestore(STORES[kind])
        if "tf2_msgs/msg/TFMessage" not in self.store.types:  # the Noetic store lacks it
            self.store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms",
                                                   "tf2_msgs/msg/TFMessage"))
        self.writer = (Writer1(path) if kind == "ros1" else
                       Writer2(path, version=9, storage_plugin=StoragePlugin[kind.upper()]))
        self.connections: dict[str, object] = {}

    def __enter__(self) -> BagWriter:
        self.writer.open()
        return self

    def __exit__(self, *exc_info) -> None:
        self.writer.close()

    def header(self, stamp_ns: int, frame_id: str = "cam"):
        types = self.store.types
        stamp = types["builtin_interfaces/msg/Time"](sec=stamp_ns // NS, nanosec=stamp_ns % NS)
        if self.kind == "ros1":
            return types["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame_id)
        return types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)

    def write(self, topic: str, message, log_ns: int) -> None:
        msgtype = message.__msgtype__
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(topic, msgtype, typestore=self.store)
        data = (self.store.serialize_ros1(message, msgtype) if self.kind == "ros1"
                else self.store.serialize_cdr(message, msgtype))
        self.writer.write(self.connections[topic], log_ns, data)

    def image(self, topic: str, stamp_ns: int, image_rgb: np.ndarray, encoding: str = "rgb8",
              log_ns: int | None = None) -> None:
        """sensor_msgs/Image of `image_rgb` in `encoding` (rgb8, bgr8, mono8, mono16 or any name,
        whose data is then the RGB bytes), stamped `stamp_ns`, recorded at `log_ns` (default the stamp)."""
        if encoding == "bgr8":
            pixels = image_rgb[:, :, ::-1]
        elif encoding == "mono8":
            pixels = image_rgb[:, :, 0]
        elif encoding == "mono16":
            pixels = image_rgb[:, :, 0].astype("<u2") * 257
        else:
            pixels = image_rgb
        data = np.ascontiguousarray(pixels).view(np.uint8).reshape(-1)
        height, width = image_rgb.shape[:2]
        message = self.store.types["sensor_msgs/msg/Image"](
            header=self.header(stamp_ns), height=height, width=width, encoding=encoding, is_bigendian=0,
            step=data.size // height, data=data)
        self.write(topic, message, stamp_ns if log_ns is None else log_ns)

    def compressed(self, topic: str, stamp_ns: int, image_rgb: np.ndarray, suffix: str = ".jpg") -> None:
        ok, data = cv2.imencode(suffix, cv2.cvtColor(image_rgb, cv2.COLOR_RGB2BGR))
        assert ok
        message = self.store.types["sensor_msgs/msg/CompressedImage"](
            header=self.header(stamp_ns), format=suffix.lstrip(".").replace("jpg", "jpeg"),
            data=data.reshape(-1))
        self.write(topic, message, stamp_ns)

    def _pose(self, position_xyz, quaternion_xyzw):
        types = self.store.types
        return types["geometry_msgs/msg/Pose"](
            position=types["geometry_msgs/msg/Point"](*map(float, position_xyz)),
            orientation=types["geometry_msgs/msg/Quaternion"](*map(float, quaternion_xyzw)))

    def pose(self, topic: str, stamp_ns: int, position_xyz, quaternion_xyzw) -> None:
        message = self.store.types["geometry_msgs/msg/PoseStamped"](
            header=self.header(stamp_ns, "world"), pose=self._pose(position_xyz, quaternion_xyzw))
        self.write(topic, message, stamp_ns)

    def odometry(self, topic: str, stamp_ns: int, position_xyz, quaternion_xyzw) -> None:
        types = self.store.types
        covariance = np.zeros(36)
        pose = types["geometry_msgs/msg/PoseWithCovariance"](pose=self._pose(position_xyz, quaternion_xyzw),
                                                             covariance=covariance)
        zero = types["geometry_msgs/msg/Vector3"](0.0, 0.0, 0.0)
        twist = types["geometry_msgs/msg/TwistWithCovariance"](
            twist=types["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=covariance)
        message = types["nav_msgs/msg/Odometry"](header=self.header(stamp_ns, "world"), child_frame_id="cam",
                                                 pose=pose, twist=twist)
        self.write(topic, message, stamp_ns)

    def tf(self, topic: str, stamp_ns: int, transforms: list[tuple[str, str, tuple, tuple]]) -> None:
        """A tf2_msgs/TFMessage of (parent, child, translation xyz, rotation xyzw) transforms."""
        types = self.store.types
        stamped = [types["geometry_msgs/msg/TransformStamped"](
            header=self.header(stamp_ns, parent), child_frame_id=child,
            transform=types["geometry_msgs/msg/Transform"](
                translation=types["geometry_msgs/msg/Vector3"](*map(float, t)),
                rotation=types["geometry_msgs/msg/Quaternion"](*map(float, q))))
            for parent, child, t, q in transforms]
        self.write(topic, types["tf2_msgs/msg/TFMessage"](transforms=stamped), stamp_ns)


def bag_path(root: Path, kind: str) -> Path:
    """Where a test bag of `kind` goes: run.bag for ROS 1, a folder run/ for ROS 2."""
    return root / ("run.bag" if kind == "ros1" else "run")


def pinhole_calib(path: Path, width: int = 96, height: int = 72) -> Path:
    path.write_text(f"model: pinhole\nwidth: {width}\nheight: {height}\nfx: 60\nfy: 60\n"
                    f"cx: {width / 2 - 0.5}\ncy: {height / 2 - 0.5}\n")
    return path


def sample_as_bag(path: Path) -> None:
    """The bundled sample as a ROS 2 bag (mcap): its JPEG frames as CompressedImage messages on
    /pal/image/compressed, its ground truth as PoseStamped on /groundtruth."""
    sample = Sequence(SAMPLE)
    with BagWriter(path, "mcap") as bag:
        types = bag.store.types
        for t, T in zip(sample.groundtruth.timestamps, sample.groundtruth.poses_T_world_cam, strict=True):
            bag.pose("/groundtruth", round(t * NS), T[:3, 3], Rotation.from_matrix(T[:3, :3]).as_quat())
        for index, image_path in enumerate(sample.image_paths):
            stamp_ns = round(float(sample.timestamps[index]) * NS)
            message = types["sensor_msgs/msg/CompressedImage"](
                header=bag.header(stamp_ns), format="jpeg",
                data=np.frombuffer(image_path.read_bytes(), np.uint8))
            bag.write("/pal/image/compressed", message, stamp_ns)
