"""ROS 1 `.bag` files and ROS 2 bag folders (sqlite3 or mcap), read with `rosbags` (no ROS install).

Images come from `sensor_msgs/Image` (mono8, mono16 scaled to 8 bit, rgb8, bgr8) or
`sensor_msgs/CompressedImage` (JPEG, PNG) topics, timed by their header stamps (ns). Ground truth
comes from `geometry_msgs/PoseStamped`, `nav_msgs/Odometry`, or the `TransformStamped`s of a
`tf2_msgs/TFMessage` topic (/tf) between a named parent and child frame. Messages are read one at
a time (never the whole bag); only the ground-truth poses, 4x4 each, are kept in memory.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from semvo.errors import SequenceError
from semvo.io.stamps import NS_PER_S, StampFilter, ns_to_s, pose_matrix, sorted_samples
from semvo.io.trajectory import Trajectory

log = logging.getLogger(__name__)

IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
POSE_TYPES = ("geometry_msgs/msg/PoseStamped", "nav_msgs/msg/Odometry", "tf2_msgs/msg/TFMessage")
RAW_ENCODINGS = ("mono8", "mono16", "rgb8", "bgr8")
BAG_SUFFIXES = (".bag", ".db3", ".mcap")


def is_bag(path: Path) -> bool:
    """A ROS 1 .bag file, a ROS 2 bag folder (metadata.yaml), or a ROS 2 storage file in one."""
    path = Path(path)
    if path.is_dir():
        return (path / "metadata.yaml").is_file()
    return path.suffix.lower() in BAG_SUFFIXES


@dataclass
class TopicSummary:
    """An image or pose topic: `count` messages, `rate_hz` (count over the bag's span; 0 for one
    message), `encoding` (an Image's encoding, a CompressedImage's format; '' for poses)."""

    topic: str
    msgtype: str
    count: int
    rate_hz: float
    encoding: str


class Bag:
    """An open bag (a context manager). `path`: a ROS 1 .bag, a ROS 2 bag folder, or the .db3 /
    .mcap file in one. Raises SequenceError naming the bag when it cannot be read."""

    def __init__(self, path: str | Path):
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        path = Path(path)
        if not path.exists():
            raise SequenceError(f"{path}: bag not found")
        if path.is_file() and path.suffix.lower() in (".db3", ".mcap"):
            path = path.parent  # ROS 2 reads the folder, whose metadata.yaml lists the storage files
        self.path = path
        try:
            # ROS 2 bags may lack their message definitions: Humble's are the default ones
            self._reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
            self._reader.open()
        except reader_errors() as exc:
            if not (path.is_file() and path.suffix.lower() == ".bag"):
                raise self._unreadable(exc) from exc
            self._reader = self._scan_unindexed(exc)

    def _scan_unindexed(self, cause: Exception):
        """A ROS 1 bag whose index cannot be read (one cut short has none): read record by record."""
        from semvo.io.rosbag1_scan import DamagedBag, Ros1Scan

        try:
            scan = Ros1Scan(self.path)
        except (DamagedBag, OSError) as exc:
            raise self._unreadable(exc) from exc
        if not scan.topics:
            raise self._unreadable(cause)
        log.debug(f"{self.path}: the bag's index cannot be read ({cause}): reading it from the start")
        return scan

    def _unreadable(self, exc: Exception, where: str = "") -> SequenceError:
        return SequenceError(f"{self.path}: cannot read the bag{where} ({exc})")

    def __enter__(self) -> Bag:
        return self

    def __exit__(self, *exc_info) -> None:
        self._reader.close()

    def _topics(self) -> dict:
        return self._reader.topics

    def _first_message(self, topic: str):
        connections = self._topics()[topic].connections
        for connection, _, raw in self._reader.messages(connections=connections):
            return self._reader.deserialize(raw, connection.msgtype)
        return None

    def summaries(self) -> list[TopicSummary]:
        """The image and pose topics, by name."""
        span_s = self._reader.duration / NS_PER_S
        rows = []
        for topic, info in sorted(self._topics().items()):
            if info.msgtype not in IMAGE_TYPES + POSE_TYPES:
                continue
            encoding = ""
            if info.msgtype in IMAGE_TYPES and info.msgcount:
                message = self._first_message(topic)
                encoding = message.encoding if hasattr(message, "encoding") else message.format
            rate = (info.msgcount - 1) / span_s if info.msgcount > 1 and span_s > 0 else 0.0
            rows.append(TopicSummary(topic, info.msgtype, info.msgcount, rate, encoding))
        return rows

    def _topics_of(self, types: tuple[str, ...]) -> list[str]:
        return [topic for topic, info in sorted(self._topics().items()) if info.msgtype in types]

    def image_topic(self, topic: str | None) -> str:
        """`topic` checked to be an image topic of the bag; None: the bag's only image topic."""
        images = self._topics_of(IMAGE_TYPES)
        listed = ", ".join(images) if images else "none"
        if topic is None:
            if len(images) != 1:
                raise SequenceError(f"{self.path}: choose the image topic with --topic "
                                    f"(image topics: {listed})")
            return images[0]
        if topic not in self._topics():
            raise SequenceError(f"{self.path}: no topic {topic} (image topics: {listed})")
        msgtype = self._topics()[topic].msgtype
        if msgtype not in IMAGE_TYPES:
            raise SequenceError(f"{self.path}: {topic} is a {msgtype} topic, not images "
                                f"(image topics: {listed})")
        return topic

    def message_count(self, topic: str) -> int:
        return self._topics()[topic].msgcount

    def images(self, topic: str) -> Iterator[tuple[int, int, object]]:
        """(index on the topic, header stamp ns, message) of each image message whose stamp is
        later than the last kept one (the others are reported with their index and skipped).

        A bag damaged midway (cut short, a corrupt chunk) gives the messages before the damage,
        and one warning says where reading stopped."""
        stamps = StampFilter(f"{self.path} {topic}")
        index, stamp_ns, damage = -1, None, None
        try:
            for connection, _, raw in self._reader.messages(connections=self._topics()[topic].connections):
                message = self._reader.deserialize(raw, connection.msgtype)
                index += 1
                stamp_ns = stamp_to_ns(message.header.stamp)
                if stamps.accept(index, stamp_ns):
                    yield index, stamp_ns, message
            damage = getattr(self._reader, "damage", None)
        except reader_errors() as exc:
            damage = exc
        if damage is not None:
            last = (f"after message {index} of {topic} (t = {ns_to_s(stamp_ns)!r} s)" if index >= 0
                    else f"before the first message of {topic}")
            log.warning(f"{self.path}: the bag is damaged ({damage}): reading stopped {last}; "
                        f"the {index + 1} message(s) before are used")

    def poses(self, topic: str, frames: tuple[str, str] | None = None) -> Trajectory:
        """The poses of a ground-truth topic, time-sorted (s): T_parent_child of each message.

        For a tf2_msgs/TFMessage topic `frames` = (parent, child) picks the transforms."""
        if topic not in self._topics():
            poses = ", ".join(self._topics_of(POSE_TYPES)) or "none"
            raise SequenceError(f"{self.path}: no topic {topic} (pose topics: {poses})")
        msgtype = self._topics()[topic].msgtype
        if msgtype not in POSE_TYPES:
            raise SequenceError(f"{self.path}: {topic} is a {msgtype} topic; ground truth must be one of "
                                f"{', '.join(POSE_TYPES)}")
        is_tf = msgtype == "tf2_msgs/msg/TFMessage"
        if is_tf and frames is None:
            raise SequenceError(f"{self.path}: {topic} holds transforms: name the two frames with "
                                "--gt-frames PARENT CHILD")
        stamps, poses = [], []
        try:
            for connection, _, raw in self._reader.messages(connections=self._topics()[topic].connections):
                message = self._reader.deserialize(raw, connection.msgtype)
                for stamp_ns, T in _message_poses(message, msgtype, frames):
                    stamps.append(ns_to_s(stamp_ns))
                    poses.append(T)
        except reader_errors() as exc:
            raise self._unreadable(exc, f" on {topic}") from exc
        if not poses:
            which = f" from {frames[0]} to {frames[1]}" if is_tf else ""
            raise SequenceError(f"{self.path}: no pose{which} on {topic}")
        return sorted_samples(np.array(stamps), np.array(poses), f"{self.path} {topic}")


def reader_errors() -> tuple[type[Exception], ...]:
    """What rosbags raises for a bag it cannot read (and the file system's errors)."""
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Ros1Error
    from rosbags.rosbag2 import ReaderError as Ros2Error

    return AnyReaderError, Ros1Error, Ros2Error, OSError


def stamp_to_ns(stamp) -> int:
    """A header stamp (builtin_interfaces/Time: sec, nanosec) as integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def _pose(pose) -> np.ndarray:
    p, q = pose.position, pose.orientation
    return pose_matrix((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))


def _message_poses(message, msgtype: str, frames: tuple[str, str] | None):
    if msgtype == "geometry_msgs/msg/PoseStamped":
        yield stamp_to_ns(message.header.stamp), _pose(message.pose)
    elif msgtype == "nav_msgs/msg/Odometry":
        yield stamp_to_ns(message.header.stamp), _pose(message.pose.pose)
    else:
        parent, child = (name.lstrip("/") for name in frames)
        for transform in message.transforms:
            names = (transform.header.frame_id.lstrip("/"), transform.child_frame_id.lstrip("/"))
            if names == (parent, child):
                t, q = transform.transform.translation, transform.transform.rotation
                yield stamp_to_ns(transform.header.stamp), pose_matrix((t.x, t.y, t.z), (q.x, q.y, q.z, q.w))


def decode_image(message, what: str) -> tuple[np.ndarray, tuple[bytes, str] | None]:
    """A sensor_msgs Image or CompressedImage as uint8 [H, W] grey or [H, W, 3] RGB, and for a
    compressed one its file bytes and suffix ('.jpg', '.png') when they can be written as they are.
    `what` names the message in errors."""
    if hasattr(message, "format"):
        return _decode_compressed(message, what)
    encoding = message.encoding.lower()
    if encoding not in RAW_ENCODINGS:
        raise SequenceError(f"{what}: image encoding '{message.encoding}' is not supported "
                            f"(supported: {', '.join(RAW_ENCODINGS)}, or a CompressedImage topic)")
    height, width, step = int(message.height), int(message.width), int(message.step)
    data = np.asarray(message.data, dtype=np.uint8)
    if data.size < height * step:
        raise SequenceError(f"{what}: {data.size} bytes of image data for {height} rows of {step} bytes")
    rows = data[: height * step].reshape(height, step)
    if encoding == "mono8":
        return rows[:, :width].copy(), None
    if encoding == "mono16":
        pixels = rows[:, : 2 * width].copy().view(">u2" if message.is_bigendian else "<u2")
        return (pixels >> 8).astype(np.uint8), None  # the 8 most significant bits, as read_image does
    image = rows[:, : 3 * width].reshape(height, width, 3)
    return (image[:, :, ::-1] if encoding == "bgr8" else image).copy(), None


def _decode_compressed(message, what: str) -> tuple[np.ndarray, tuple[bytes, str] | None]:
    data = np.asarray(message.data, dtype=np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if image is None:
        raise SequenceError(f"{what}: cannot decode the compressed image (format '{message.format}')")
    if image.dtype == np.uint16:
        image = (image >> 8).astype(np.uint8)
        encoded = None  # 16-bit PNG: written again as 8 bit
    elif image.dtype != np.uint8:
        raise SequenceError(f"{what}: unsupported pixel type {image.dtype} in format '{message.format}'")
    else:
        raw = data.tobytes()
        suffix = ".jpg" if raw.startswith(b"\xff\xd8") else ".png" if raw.startswith(b"\x89PNG") else None
        encoded = (raw, suffix) if suffix else None
    if image.ndim == 3:
        image = cv2.cvtColor(image[:, :, :3], cv2.COLOR_BGR2RGB)
    return image, encoded
