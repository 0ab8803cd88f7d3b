"""ROS 1 bags read from their start, record by record, without their index.

ROS writes a bag's index (connection and chunk-info records) last, so a recording cut short (a
crash, a full disk, a partial copy) has none and the indexed reader refuses it. `Ros1Scan` walks
the records instead (format 2.0: `#ROSBAG V2.0`, then records of a header and data, messages and
connections grouped in chunks, uncompressed, bz2 or lz4) and gives every message that is whole
before the damage; `damage` says where reading stopped. It offers the part of rosbags'
AnyReader that semvo.io.rosbag.Bag uses (topics, messages, deserialize, duration, close).
"""

from __future__ import annotations

import bz2
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

MAGIC = b"#ROSBAG V2.0\n"
OP_MESSAGE, OP_CHUNK, OP_CONNECTION = 0x02, 0x05, 0x07


class DamagedBag(Exception):
    """A record that is cut short or malformed, `offset` bytes into the file."""

    def __init__(self, offset: int, reason: str):
        self.offset, self.reason = offset, reason
        super().__init__(f"{reason} at byte {offset}")


@dataclass
class Connection:
    """A topic's connection: its id in the bag, topic, message type (ROS 2 style name, e.g.
    sensor_msgs/msg/Image) and message definition (ROS 1 text)."""

    id: int
    topic: str
    msgtype: str
    msgdef: str


@dataclass
class TopicInfo:
    msgtype: str
    msgcount: int = 0
    connections: list[Connection] = field(default_factory=list)


def _fields(data: bytes, offset: int) -> dict[str, bytes]:
    """The `name=value` fields of a record header (each prefixed by its uint32 length)."""
    fields, position = {}, 0
    while position < len(data):
        if position + 4 > len(data):
            raise DamagedBag(offset, "a record header is cut short")
        (length,) = struct.unpack_from("<I", data, position)
        entry = data[position + 4: position + 4 + length]
        name, equals, value = entry.partition(b"=")
        if len(entry) < length or not equals:
            raise DamagedBag(offset, "a record header field is malformed")
        fields[name.decode("latin-1")] = value
        position += 4 + length
    return fields


def _records(data: bytes, base: int) -> Iterator[tuple[int, dict[str, bytes], bytes]]:
    """(file offset, header fields, data) of each record in `data` (which starts at file offset
    `base`); raises DamagedBag at the first record that is not whole."""
    position = 0
    while position < len(data):
        offset = base + position
        if position + 4 > len(data):
            raise DamagedBag(offset, "the bag ends inside a record")
        (header_length,) = struct.unpack_from("<I", data, position)
        header_end = position + 4 + header_length
        if header_end + 4 > len(data):
            raise DamagedBag(offset, "the bag ends inside a record")
        fields = _fields(data[position + 4: header_end], offset)
        (data_length,) = struct.unpack_from("<I", data, header_end)
        end = header_end + 4 + data_length
        if end > len(data):
            raise DamagedBag(offset, "the bag ends inside a record")
        if "op" not in fields:
            raise DamagedBag(offset, "a record has no op field")
        yield offset, fields, data[header_end + 4: end]
        position = end


class Ros1Scan:
    """A ROS 1 bag file read sequentially (see the module's docstring). Opening reads every
    record once, keeping only the connections and message counts; `messages` reads them again."""

    def __init__(self, path: Path):
        from rosbags.typesys import Stores, get_typestore

        self.path = Path(path)
        self.size = self.path.stat().st_size
        with open(self.path, "rb") as bag:
            if bag.read(len(MAGIC)) != MAGIC:
                raise DamagedBag(0, "not a ROS 1 bag of format 2.0 (no #ROSBAG V2.0 line)")
        self.damage: DamagedBag | None = None
        """Where reading stopped, or None when every record was whole."""
        self._connections: dict[int, Connection] = {}
        self._typestore = get_typestore(Stores.EMPTY)
        self._registered: set[str] = set()
        self.topics: dict[str, TopicInfo] = {}
        first_ns = last_ns = None
        for connection, time_ns, _ in self._messages(None):
            info = self.topics[connection.topic]
            info.msgcount += 1
            first_ns = time_ns if first_ns is None else min(first_ns, time_ns)
            last_ns = time_ns if last_ns is None else max(last_ns, time_ns)
        self.duration = 0 if first_ns is None else last_ns - first_ns
        """Nanoseconds between the first and the last message's record time."""

    def _add_connection(self, fields: dict[str, bytes], data: bytes, offset: int) -> None:
        from rosbags.typesys.msg import normalize_msgtype

        details = _fields(data, offset)
        try:
            connection = Connection(struct.unpack("<I", fields["conn"])[0], fields["topic"].decode(),
                                    normalize_msgtype(details["type"].decode()),
                                    details.get("message_definition", b"").decode())
        except (KeyError, struct.error, UnicodeDecodeError) as exc:
            raise DamagedBag(offset, f"a connection record is malformed ({exc})") from None
        if connection.id not in self._connections:
            self._connections[connection.id] = connection
            info = self.topics.setdefault(connection.topic, TopicInfo(connection.msgtype))
            info.connections.append(connection)

    def _chunk_records(self, fields: dict[str, bytes], data: bytes, offset: int):
        compression = fields.get("compression", b"none").decode("latin-1")
        if compression == "none":
            return _records(data, offset)
        try:
            if compression == "bz2":
                return _records(bz2.decompress(data), offset)
            if compression == "lz4":
                from lz4.frame import decompress

                return _records(decompress(data), offset)
        except (OSError, ValueError, RuntimeError) as exc:
            raise DamagedBag(offset, f"a {compression} chunk does not decompress ({exc})") from None
        raise DamagedBag(offset, f"a chunk has the unknown compression '{compression}'")

    def _messages(self, connection_ids: set[int] | None) -> Iterator[tuple[Connection, int, bytes]]:
        """(connection, record time ns, raw message) in file order, of `connection_ids` (None: all);
        stops at the first damaged record, noted in `damage`."""
        self.damage = None
        try:
            with open(self.path, "rb") as bag:
                for offset, fields, payload in self._top_records(bag):
                    op = fields["op"][:1]
                    if op == bytes([OP_CONNECTION]):
                        self._add_connection(fields, payload, offset)
                    elif op == bytes([OP_MESSAGE]):
                        yield from self._message(fields, payload, offset, connection_ids)
                    elif op == bytes([OP_CHUNK]):
                        for inner_offset, inner, data in self._chunk_records(fields, payload, offset):
                            if inner["op"][:1] == bytes([OP_CONNECTION]):
                                self._add_connection(inner, data, inner_offset)
                            elif inner["op"][:1] == bytes([OP_MESSAGE]):
                                yield from self._message(inner, data, inner_offset, connection_ids)
        except DamagedBag as damage:
            self.damage = damage

    def _top_records(self, bag) -> Iterator[tuple[int, dict[str, bytes], bytes]]:
        """The file's top-level records, read one at a time (a chunk at most in memory). The last
        one, cut short, is given as far as it goes when it is an uncompressed chunk (its whole
        messages are kept; `_records` stops at the cut), else DamagedBag is raised."""
        bag.seek(len(MAGIC))
        while True:
            offset = bag.tell()
            head = bag.read(4)
            if not head:
                return  # the end of the file, between two records
            cut = DamagedBag(offset, "the bag ends inside a record")
            if len(head) < 4:
                raise cut
            (header_length,) = struct.unpack("<I", head)
            if header_length > self.size:
                raise DamagedBag(offset, "a record header claims more bytes than the file has")
            header = bag.read(header_length)
            length = bag.read(4)
            if len(header) < header_length or len(length) < 4:
                raise cut
            fields = _fields(header, offset)
            if "op" not in fields:
                raise DamagedBag(offset, "a record has no op field")
            (data_length,) = struct.unpack("<I", length)
            if data_length > self.size:
                raise DamagedBag(offset, "a record claims more bytes than the file has")
            payload = bag.read(data_length)
            if len(payload) < data_length:
                is_plain_chunk = (fields["op"][:1] == bytes([OP_CHUNK])
                                  and fields.get("compression", b"none") == b"none")
                if not is_plain_chunk:
                    raise cut
                yield offset, fields, payload
                raise cut  # reached only when the cut fell between the chunk's records
            yield offset, fields, payload

    def _message(self, fields, payload, offset, connection_ids):
        try:
            connection_id = struct.unpack("<I", fields["conn"])[0]
            seconds, nanoseconds = struct.unpack("<II", fields["time"])
        except (KeyError, struct.error):
            raise DamagedBag(offset, "a message record is malformed") from None
        if connection_id not in self._connections:
            raise DamagedBag(offset, f"a message of connection {connection_id}, which the bag never declared")
        if connection_ids is None or connection_id in connection_ids:
            yield self._connections[connection_id], seconds * 1_000_000_000 + nanoseconds, payload

    # --- what semvo.io.rosbag.Bag uses of rosbags' AnyReader ---------------------------------
    def messages(self, connections) -> Iterator[tuple[Connection, int, bytes]]:
        return self._messages({connection.id for connection in connections})

    def deserialize(self, raw: bytes, msgtype: str):
        if msgtype not in self._registered:
            from rosbags.typesys import get_types_from_msg

            connection = next(c for c in self._connections.values() if c.msgtype == msgtype)
            self._typestore.register(get_types_from_msg(connection.msgdef, msgtype))
            self._registered.add(msgtype)
        return self._typestore.deserialize_ros1(raw, msgtype)

    def close(self) -> None:
        """Nothing to close: every pass opens and reads the file itself."""
