"""Read LaserScan and PointCloud2 messages from ROS 1 bags, ROS 2 bags and MCAP files.

Needs the optional dependency ``rosbags`` (``pip install moving-objects-flow[bag]``),
imported only when a recording is opened. A ROS 1 recording is a ``.bag`` file; a
ROS 2 recording is its directory (sqlite3 or mcap storage) or a single ``.db3`` /
``.mcap`` file. A ROS 1 bag whose index is missing or damaged (a recording cut
short, or never closed) is read record by record up to the damage, as
``rosbag reindex`` does; :attr:`BagReader.recovery` then says what was recovered.
"""

from __future__ import annotations

import bz2
import os
import struct
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType, TracebackType
from typing import TYPE_CHECKING, Any, BinaryIO, Callable, Iterator, Sequence

import numpy as np

if TYPE_CHECKING:
    from rosbags.highlevel import AnyReader

LASERSCAN = "sensor_msgs/msg/LaserScan"
POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
SENSOR_TYPES = (LASERSCAN, POINTCLOUD2)
TFMESSAGE = "tf2_msgs/msg/TFMessage"
TF_TYPES = (TFMESSAGE, "tf/msg/tfMessage")
"""Message types of transforms: tf2's, and the older ROS 1 ``tf/tfMessage`` of the same layout."""
STATIC_TF_SUFFIX = "tf_static"
"""A TFMessage topic whose name ends in this (``/tf_static``) holds static transforms, valid for all time."""
ROS1_SUFFIX = ".bag"
ROS2_FILE_SUFFIXES = (".db3", ".mcap")
ACCEPTED = "a ROS 1 .bag file, a ROS 2 bag directory (holding metadata.yaml), or a ROS 2 .db3 / .mcap file"

_INSTALL_HINT = "reading bag files needs rosbags: pip install moving-objects-flow[bag]"
_ROS1_MAGIC = b"#ROSBAG V2.0\n"


class BagError(ValueError):
    """A recording that cannot be read: corrupt, truncated or of an unsupported format."""


@dataclass(frozen=True)
class BagTopic:
    """One topic of a recording: name, message type (ROS 2 spelling) and message count."""

    name: str
    msgtype: str
    count: int

    @property
    def is_sensor(self) -> bool:
        """Whether the detector reads this topic (LaserScan or PointCloud2)."""
        return self.msgtype in SENSOR_TYPES

    @property
    def is_tf(self) -> bool:
        """Whether this topic holds transforms (``tf2_msgs/TFMessage`` or ``tf/tfMessage``, as ``/tf``)."""
        return self.msgtype in TF_TYPES

    @property
    def is_static_tf(self) -> bool:
        """Whether this topic holds static transforms (a TFMessage topic named ``.../tf_static``)."""
        return self.is_tf and self.name.endswith(STATIC_TF_SUFFIX)


@dataclass(frozen=True)
class ScanMessage:
    """One LaserScan: header stamp (s), frame, beam geometry (rad, m), ranges (m) and the time between beams (s)."""

    topic: str
    stamp: float
    frame_id: str
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: np.ndarray
    time_increment: float = 0.0


@dataclass(frozen=True)
class CloudMessage:
    """One PointCloud2: header stamp (s), frame and its (N, 3) points (m, sensor frame)."""

    topic: str
    stamp: float
    frame_id: str
    points: np.ndarray


SensorMessage = ScanMessage | CloudMessage


@dataclass(frozen=True)
class BadMessage:
    """A message whose bytes could not be decoded: its topic, record time (s) and why."""

    topic: str
    record_time: float
    reason: str


@dataclass(frozen=True)
class Recovery:
    """What was read of a damaged ROS 1 bag: the damage, where it starts (byte) and the messages before it."""

    reason: str
    damaged_at: int
    file_size: int
    messages: int

    def describe(self) -> str:
        """One line for a user: where the recording is damaged and what was recovered."""
        return (
            f"recording truncated or damaged at byte {self.damaged_at:,} of {self.file_size:,} "
            f"({self.reason}): {self.messages} messages recovered before it"
        )


class BagReader:
    """An open recording; use as a context manager.

    ``with BagReader(path) as bag: for msg in bag.messages(["/scan"]): ...``
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise FileNotFoundError(f"recording {str(self.path)!r} does not exist")
        self._rosbags = _import_rosbags()
        _check_recording_kind(self.path)
        self._errors = _read_errors()
        self._reader: AnyReader | None = None
        self._salvage: _Ros1Salvage | None = None
        self.recovery: Recovery | None = None
        """Set when the recording is a damaged ROS 1 bag read up to its damage."""

    def __enter__(self) -> BagReader:
        highlevel = self._rosbags.highlevel
        # A ROS 1 bag always embeds its message definitions; a ROS 2 recording may
        # not, so only then is a default type store (costly to build) needed.
        default_store = None
        if self.path.suffix != ROS1_SUFFIX:
            typesys = self._rosbags.typesys
            default_store = typesys.get_typestore(typesys.Stores.LATEST)
        try:
            with _translated_errors(self.path, self._errors):
                reader = highlevel.AnyReader([self.path], default_typestore=default_store)
                reader.open()
        except BagError as err:
            if self.path.suffix != ROS1_SUFFIX:
                raise
            self._salvage = _Ros1Salvage.open(self.path, err)
            self.recovery = self._salvage.recovery
            return self
        self._reader = reader
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        reader, self._reader = self._reader, None
        salvage, self._salvage = self._salvage, None
        if reader is not None:
            reader.close()
        if salvage is not None:
            salvage.close()

    # ------------------------------------------------------------ metadata
    @property
    def topics(self) -> list[BagTopic]:
        """Every topic of the recording, sorted by name."""
        if self._salvage is not None:
            return self._salvage.topics()
        reader = self._open_reader()
        return [
            BagTopic(name, info.msgtype or "", info.msgcount)
            for name, info in sorted(reader.topics.items())
        ]

    @property
    def sensor_topics(self) -> list[BagTopic]:
        """The LaserScan and PointCloud2 topics, sorted by name."""
        return [t for t in self.topics if t.is_sensor]

    # ------------------------------------------------------------ messages
    def select(self, topics: Sequence[str] | None = None) -> list[BagTopic]:
        """The sensor topics named (all of them when ``topics`` is None or empty).

        A name that is missing or not a LaserScan/PointCloud2 raises ValueError
        listing the topics that can be read.
        """
        sensors = self.sensor_topics
        if not topics:
            if not sensors:
                raise ValueError(
                    f"{str(self.path)!r} has no LaserScan or PointCloud2 topic; "
                    f"its topics: {_describe(self.topics)}"
                )
            return sensors
        by_name = {t.name: t for t in self.topics}
        chosen: list[BagTopic] = []
        for name in dict.fromkeys(topics):
            topic = by_name.get(name)
            if topic is None or not topic.is_sensor:
                problem = "is not in" if topic is None else f"has type {topic.msgtype}, not readable from"
                raise ValueError(
                    f"topic {name!r} {problem} {str(self.path)!r}; "
                    f"LaserScan/PointCloud2 topics there: {_describe(sensors)}"
                )
            chosen.append(topic)
        return chosen

    def messages(
        self, topics: Sequence[str] | None = None, *, on_bad: Callable[[BadMessage], None] | None = None
    ) -> Iterator[SensorMessage]:
        """LaserScan and PointCloud2 messages of ``topics`` in the recording's timestamp order.

        A message whose bytes cannot be decoded raises :class:`BagError`; with
        ``on_bad`` it is passed there as a :class:`BadMessage` and skipped.
        Damage to the storage itself (not to one message) always raises.
        """
        names = {t.name for t in self.select(topics)}
        yield from self._decoded(names, _convert, on_bad)

    @property
    def tf_topics(self) -> list[BagTopic]:
        """The topics of transforms (``/tf``, ``/tf_static``; see ``TF_TYPES``), sorted by name."""
        return [t for t in self.topics if t.is_tf]

    def tf_messages(
        self, *, on_bad: Callable[[BadMessage], None] | None = None
    ) -> Iterator[tuple[BagTopic, list[PlanarTransform]]]:
        """Every message of the transform topics with its topic, in timestamp order, as planar transforms.

        Each transform is ``(parent, child, stamp, (x, y, yaw))`` (frames without
        a leading ``/``, stamp in s, the pose of child in parent projected to the
        plane). Undecodable messages are handled as in :meth:`messages`.
        """
        by_name = {t.name: t for t in self.tf_topics}
        ros1 = self._salvage is not None or self.path.suffix == ROS1_SUFFIX
        fast = _tf_ros1 if ros1 else _tf_cdr

        def deserialize(raw: bytes, msgtype: str, slow: Callable[[bytes, str], Any]) -> list[PlanarTransform]:
            try:
                return fast(raw)
            except (struct.error, ValueError, IndexError):  # an unusual layout: rosbags decides
                return [_planar(t) for t in slow(raw, msgtype).transforms]

        yield from self._decoded(set(by_name), lambda topic, _t, msg, _ns: (by_name[topic], msg), on_bad, deserialize)

    def _decoded(
        self, names: set[str], convert: Callable[[str, str, Any, int], Any],
        on_bad: Callable[[BadMessage], None] | None,
        decode: Callable[[bytes, str, Callable[[bytes, str], Any]], Any] | None = None,
    ) -> Iterator[Any]:
        """``convert(topic, msgtype, decoded message, record time in ns)`` of each message on ``names``.

        ``decode(raw, msgtype, rosbags' deserialize)``, when given, decodes in its place.
        """
        if self._salvage is not None:
            records, deserialize = self._salvage.messages(names), self._salvage.deserialize
        else:
            reader = self._open_reader()
            connections = [c for c in reader.connections if c.topic in names]
            if not connections:
                return
            records = ((c.topic, c.msgtype, ns, raw) for c, ns, raw in reader.messages(connections=connections))
            deserialize = reader.deserialize
        if decode is not None:
            slow = deserialize

            def deserialize(raw: bytes, msgtype: str) -> Any:
                return decode(raw, msgtype, slow)
        undecodable = self._errors + (ValueError, TypeError)
        while True:
            with _translated_errors(self.path, self._errors):
                record = next(records, None)
            if record is None:
                return
            topic, msgtype, record_ns, raw = record
            try:
                converted = convert(topic, msgtype, deserialize(raw, msgtype), record_ns)
            except undecodable as exc:
                bad = BadMessage(topic, record_ns * 1e-9, f"{type(exc).__name__}: {exc}")
                if on_bad is None:
                    raise BagError(
                        f"cannot read {str(self.path)!r} (corrupt, truncated or unsupported): "
                        f"message on {topic} at {bad.record_time:.3f} s: {bad.reason}"
                    ) from exc
                on_bad(bad)
                continue
            yield converted

    # ------------------------------------------------------------ helpers
    def _open_reader(self) -> AnyReader:
        if self._reader is None:
            raise RuntimeError("BagReader is not open; use it as `with BagReader(path) as bag:`")
        return self._reader


@contextmanager
def _translated_errors(path: Path, errors: tuple[type[Exception], ...]) -> Iterator[None]:
    """Turn rosbags' own read errors into a BagError that names the file."""
    try:
        yield
    except errors as exc:
        raise BagError(f"cannot read {str(path)!r} (corrupt, truncated or unsupported): {exc}") from exc


def _check_recording_kind(path: Path) -> None:
    """Refuse a path that is none of the kinds of recording this module reads, saying which it accepts."""
    if path.is_dir():
        if not (path / "metadata.yaml").is_file():
            raise BagError(f"{str(path)!r} is a directory without metadata.yaml, not a recording; expected {ACCEPTED}")
        return
    suffix = path.suffix.lower()
    if suffix not in (ROS1_SUFFIX, *ROS2_FILE_SUFFIXES):
        raise BagError(f"{str(path)!r} is not a recording (suffix {path.suffix or 'none'!r}); expected {ACCEPTED}")
    if suffix == ROS1_SUFFIX:
        with path.open("rb") as stream:
            magic = stream.read(len(_ROS1_MAGIC))
        if magic != _ROS1_MAGIC:
            raise BagError(
                f"{str(path)!r} is not a ROS 1 bag (it does not start with {_ROS1_MAGIC.decode().strip()!r}); "
                f"expected {ACCEPTED}"
            )


def list_topics(path: str | os.PathLike[str]) -> list[BagTopic]:
    """Every topic of a recording with its type and message count."""
    with BagReader(path) as bag:
        return bag.topics


def read_messages(
    path: str | os.PathLike[str], topics: Sequence[str] | None = None
) -> Iterator[SensorMessage]:
    """LaserScan / PointCloud2 messages of ``topics`` (all sensor topics when None), in order."""
    with BagReader(path) as bag:
        yield from bag.messages(topics)


def _convert(topic: str, msgtype: str, msg: Any, record_ns: int) -> SensorMessage:
    header = msg.header
    stamp = header.stamp.sec + header.stamp.nanosec * 1e-9
    if stamp == 0.0:
        # Some drivers leave the header stamp unset; the record time is then the best stamp.
        stamp = record_ns * 1e-9
    if msgtype == LASERSCAN:
        return ScanMessage(
            topic=topic,
            stamp=stamp,
            frame_id=header.frame_id,
            angle_min=float(msg.angle_min),
            angle_increment=float(msg.angle_increment),
            range_min=float(msg.range_min),
            range_max=float(msg.range_max),
            ranges=_ranges(msg.ranges),
            time_increment=float(msg.time_increment),
        )
    from detector.pointcloud import points_from_pointcloud2

    return CloudMessage(topic=topic, stamp=stamp, frame_id=header.frame_id, points=points_from_pointcloud2(msg))


PlanarTransform = tuple[str, str, float, tuple[float, float, float]]
"""parent, child, stamp (s), and the child's (x, y, yaw) in the parent."""
_U32_LE = struct.Struct("<I")
_ROS1_STAMP = struct.Struct("<III")  # seq, sec, nsec
_POSE_LE, _POSE_BE = struct.Struct("<7d"), struct.Struct(">7d")  # translation x y z, rotation x y z w


def _tf_ros1(raw: bytes) -> list[PlanarTransform]:
    """A ROS 1 ``tf2_msgs/TFMessage`` (or ``tf/tfMessage``) read straight from its bytes; ValueError if it is not one.

    rosbags' generic decoding costs ~50 us a message, most of the time of a run on a recording with tf.
    """
    (count,) = _U32_LE.unpack_from(raw, 0)
    pos, out = 4, []
    for _ in range(count):
        _, sec, nsec = _ROS1_STAMP.unpack_from(raw, pos)
        parent, pos = _ros1_string(raw, pos + 12)
        child, pos = _ros1_string(raw, pos)
        out.append(_planar_values(parent, child, sec, nsec, _POSE_LE.unpack_from(raw, pos)))
        pos += _POSE_LE.size
    if pos != len(raw):
        raise ValueError(f"{len(raw) - pos} bytes after the transforms")
    return out


def _ros1_string(raw: bytes, pos: int) -> tuple[str, int]:
    (size,) = _U32_LE.unpack_from(raw, pos)
    end = pos + 4 + size
    if end > len(raw):
        raise ValueError("a string runs past the message")
    return bytes(raw[pos + 4 : end]).decode(), end


def _tf_cdr(raw: bytes) -> list[PlanarTransform]:
    """A ROS 2 ``tf2_msgs/msg/TFMessage`` read straight from its CDR bytes; ValueError if it is not one."""
    if len(raw) < 8 or raw[0] != 0 or raw[1] not in (0, 1):
        raise ValueError("not plain CDR")
    order = "<" if raw[1] == 1 else ">"
    u32, stamp, pose = struct.Struct(order + "I"), struct.Struct(order + "iI"), _POSE_LE if order == "<" else _POSE_BE
    body = memoryview(raw)[4:]  # CDR aligns relative to the body, after the 4-byte encapsulation header

    def string(pos: int) -> tuple[str, int]:
        pos += -pos % 4
        (size,) = u32.unpack_from(body, pos)
        end = pos + 4 + size
        if size < 1 or end > len(body):
            raise ValueError("a string runs past the message")
        return bytes(body[pos + 4 : end - 1]).decode(), end

    (count,) = u32.unpack_from(body, 0)
    pos, out = 4, []
    for _ in range(count):
        pos += -pos % 4
        sec, nsec = stamp.unpack_from(body, pos)
        parent, pos = string(pos + 8)
        child, pos = string(pos)
        pos += -pos % 8
        out.append(_planar_values(parent, child, sec, nsec, pose.unpack_from(body, pos)))
        pos += pose.size
    return out


def _planar_values(parent: str, child: str, sec: int, nsec: int, values: tuple[float, ...]) -> PlanarTransform:
    from detector.transforms import yaw_of_quaternion

    x, y, _z, qx, qy, qz, qw = values
    return parent.lstrip("/"), child.lstrip("/"), sec + 1e-9 * nsec, (x, y, yaw_of_quaternion(qx, qy, qz, qw))


def _planar(transform: Any) -> PlanarTransform:
    """A ``TransformStamped`` as rosbags decodes it, as a planar transform."""
    stamp, t = transform.header.stamp, transform.transform
    values = (t.translation.x, t.translation.y, t.translation.z, t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w)
    return _planar_values(transform.header.frame_id, transform.child_frame_id, stamp.sec, stamp.nanosec, values)


def _ranges(values: np.ndarray) -> np.ndarray:
    """float32 ranges as float64, every NaN (no return) a quiet NaN.

    Casting a signalling NaN (a bit pattern some drivers and damaged bytes
    hold) raises the CPU's invalid flag, which numpy reports as a warning;
    selecting, unlike casting, copies no float through arithmetic.
    """
    ranges = np.asarray(values)
    return np.where(np.isnan(ranges), np.nan, ranges).astype(np.float64)


def _describe(topics: Sequence[BagTopic]) -> str:
    if not topics:
        return "none"
    return ", ".join(f"{t.name} ({t.msgtype}, {t.count} msgs)" for t in topics)


def _import_rosbags() -> ModuleType:
    try:
        import rosbags.highlevel
        import rosbags.typesys
    except ImportError as err:
        raise ImportError(_INSTALL_HINT) from err
    return rosbags


def _read_errors() -> tuple[type[Exception], ...]:
    import sqlite3

    import apsw  # rosbags' sqlite3 storage reads through apsw
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Reader1Error
    from rosbags.rosbag2 import ReaderError as Reader2Error
    from rosbags.serde import SerdeError

    own = (AnyReaderError, Reader1Error, Reader2Error, SerdeError, apsw.Error, sqlite3.DatabaseError)
    # Corrupt bytes inside an MCAP file surface from rosbags' parser as these
    # (a bad string, a short record, or a length field asking for an impossible size).
    malformed = (UnicodeDecodeError, struct.error, OverflowError, MemoryError)
    return own + malformed


# ------------------------------------------------------- damaged ROS 1 bags
_OP_MESSAGE, _OP_BAG_HEADER, _OP_INDEX, _OP_CHUNK, _OP_CHUNK_INFO, _OP_CONNECTION = 2, 3, 4, 5, 6, 7
_UINT32 = struct.Struct("<I")


class _Damage(Exception):
    """Where and why a record of a ROS 1 bag could not be read."""

    def __init__(self, at: int, reason: str) -> None:
        super().__init__(reason)
        self.at, self.reason = at, reason


@dataclass(frozen=True)
class _Chunk:
    """A chunk record: its compression and where its (possibly cut) data lies in the file."""

    compression: str
    data_pos: int
    data_size: int


@dataclass(frozen=True)
class _Entry:
    """One message record found in a chunk: record time (ns), connection, chunk and place in its data."""

    time_ns: int
    conn: int
    chunk: int
    offset: int
    size: int


class _Ros1Salvage:
    """A ROS 1 bag read record by record from its start, without the index at its end.

    Every message before the first record that cannot be read (the file ends,
    or bytes are damaged) is kept, in record-time order as the index would
    give them; connection records are taken from the chunks that hold them.
    """

    def __init__(self, path: Path, stream: BinaryIO) -> None:
        self.path = path
        self._stream = stream
        self._size = path.stat().st_size
        self._chunks: list[_Chunk] = []
        self._connections: dict[int, tuple[str, str, str]] = {}  # id -> topic, msgtype, definition
        self._entries: list[_Entry] = []
        self._cached: tuple[int, bytes] = (-1, b"")
        damage = self._walk()
        self._entries.sort(key=lambda e: e.time_ns)
        self.recovery = Recovery(damage.reason, damage.at, self._size, len(self._entries))
        self._typestore = self._build_typestore()

    @classmethod
    def open(cls, path: Path, cause: BagError) -> _Ros1Salvage:
        """Read ``path`` up to its damage; BagError (naming ``cause``) when no message precedes it."""
        salvage = cls(path, path.open("rb"))
        if not salvage.recovery.messages:
            salvage.close()
            raise BagError(f"{cause}; reading it record by record recovered no message "
                           f"({salvage.recovery.reason} at byte {salvage.recovery.damaged_at})")
        return salvage

    def close(self) -> None:
        self._stream.close()

    def topics(self) -> list[BagTopic]:
        counts: dict[str, int] = {}
        for entry in self._entries:
            topic = self._connections[entry.conn][0]
            counts[topic] = counts.get(topic, 0) + 1
        types = {topic: msgtype for topic, msgtype, _ in self._connections.values()}
        return [BagTopic(name, types[name], counts.get(name, 0)) for name in sorted(types)]

    def messages(self, topics: set[str]) -> Iterator[tuple[str, str, int, bytes]]:
        """(topic, msgtype, record time in ns, serialized bytes) of the recovered messages on ``topics``."""
        for entry in self._entries:
            topic, msgtype, _ = self._connections[entry.conn]
            if topic in topics:
                data = self._chunk_data(entry.chunk)
                yield topic, msgtype, entry.time_ns, data[entry.offset : entry.offset + entry.size]

    def deserialize(self, raw: bytes, msgtype: str) -> Any:
        return self._typestore.deserialize_ros1(raw, msgtype)

    # ----------------------------------------------------------- reading
    def _walk(self) -> _Damage:
        """Read the records in file order; the damage (or the end of the file) that stopped it."""
        stream = self._stream
        stream.seek(len(_ROS1_MAGIC))
        while True:
            start = stream.tell()
            if start == self._size:
                return _Damage(start, "the bag has no valid index")
            try:
                fields, data_pos, data_size = _read_record(stream, self._size)
                op = _op(fields, start)
                if op != _OP_CHUNK and data_pos + data_size > self._size:
                    raise _Damage(start, "the file ends inside a record")
                if op == _OP_CHUNK:
                    self._read_chunk(fields, data_pos, data_size, start)
                elif op == _OP_CONNECTION:
                    stream.seek(data_pos)
                    self._add_connection(fields, stream.read(data_size), start)
                elif op not in (_OP_BAG_HEADER, _OP_INDEX, _OP_CHUNK_INFO):
                    raise _Damage(start, f"unexpected record op {op}")
                stream.seek(data_pos + data_size)
            except _Damage as damage:
                return damage

    def _read_chunk(self, fields: dict[bytes, bytes], data_pos: int, data_size: int, start: int) -> None:
        compression = fields.get(b"compression", b"").decode("ascii", "replace")
        if compression not in ("none", "bz2", "lz4"):
            raise _Damage(start, f"chunk compression {compression!r} is not supported")
        present = min(data_size, self._size - data_pos)
        chunk = _Chunk(compression, data_pos, present)
        self._chunks.append(chunk)
        try:
            data = self._chunk_data(len(self._chunks) - 1)
        except ValueError as err:
            raise _Damage(data_pos, str(err)) from None
        buffer = _Buffer(data)
        while buffer.pos < len(data):
            record_start = buffer.pos
            try:
                record_fields, inner_pos, inner_size = _read_record(buffer, len(data))
            except _Damage as damage:
                raise _Damage(data_pos if compression != "none" else data_pos + damage.at, damage.reason) from None
            op = _op(record_fields, data_pos + record_start)
            if inner_pos + inner_size > len(data):
                raise _Damage(data_pos + present, "the file ends inside a chunk")
            if op == _OP_MESSAGE:
                self._add_message(record_fields, len(self._chunks) - 1, inner_pos, inner_size, data_pos + record_start)
            elif op == _OP_CONNECTION:
                self._add_connection(record_fields, data[inner_pos : inner_pos + inner_size], data_pos + record_start)
            else:
                raise _Damage(data_pos + record_start, f"unexpected record op {op} inside a chunk")
            buffer.pos = inner_pos + inner_size
        if present < data_size:
            raise _Damage(data_pos + present, "the file ends inside a chunk")

    def _add_connection(self, fields: dict[bytes, bytes], data: bytes, at: int) -> None:
        from rosbags.typesys.msg import normalize_msgtype

        conn = _uint32(fields, b"conn", at)
        details = _fields(data, at)
        try:
            topic = fields[b"topic"].decode()
            msgtype = normalize_msgtype(details[b"type"].decode())
            definition = details[b"message_definition"].decode()
        except (KeyError, UnicodeDecodeError) as err:
            raise _Damage(at, f"connection record without a readable {err}") from None
        self._connections.setdefault(conn, ("/" + "/".join(p for p in topic.split("/") if p), msgtype, definition))

    def _add_message(self, fields: dict[bytes, bytes], chunk: int, pos: int, size: int, at: int) -> None:
        conn = _uint32(fields, b"conn", at)
        time = fields.get(b"time", b"")
        if conn not in self._connections or len(time) != 8:
            raise _Damage(at, "message record of an unknown connection or without a time")
        sec, nsec = struct.unpack("<II", time)
        self._entries.append(_Entry(sec * 1_000_000_000 + nsec, conn, chunk, pos, size))

    def _chunk_data(self, index: int) -> bytes:
        """The uncompressed records of chunk ``index`` (what its present bytes decompress to)."""
        if self._cached[0] == index:
            return self._cached[1]
        chunk = self._chunks[index]
        self._stream.seek(chunk.data_pos)
        raw = self._stream.read(chunk.data_size)
        data = _decompress_prefix(chunk.compression, raw)
        self._cached = (index, data)
        return data

    def _build_typestore(self) -> Any:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        types: dict[str, Any] = {}
        for _, msgtype, definition in self._connections.values():
            types.update(get_types_from_msg(definition, msgtype))
        store = get_typestore(Stores.EMPTY)
        store.register(types)
        return store


class _Buffer:
    """Bytes read like a file (``read``, ``seek``, ``tell``), for records inside a chunk."""

    def __init__(self, data: bytes) -> None:
        self.data, self.pos = data, 0

    def read(self, size: int) -> bytes:
        out = self.data[self.pos : self.pos + size]
        self.pos += len(out)
        return out

    def seek(self, pos: int) -> None:
        self.pos = pos

    def tell(self) -> int:
        return self.pos


def _read_record(stream: BinaryIO | _Buffer, end: int) -> tuple[dict[bytes, bytes], int, int]:
    """Header fields, data position and data size of the record at the stream's position.

    The data may reach past ``end`` (a cut file); the header may not.
    """
    start = stream.tell()
    header_size = _read_uint32(stream, start)
    if header_size > end - stream.tell():
        raise _Damage(start, "the file ends inside a record header")
    fields = _fields(stream.read(header_size), start)
    data_size = _read_uint32(stream, start)
    return fields, stream.tell(), data_size


def _read_uint32(stream: BinaryIO | _Buffer, at: int) -> int:
    raw = stream.read(4)
    if len(raw) != 4:
        raise _Damage(at, "the file ends inside a record")
    return _UINT32.unpack(raw)[0]


def _fields(header: bytes, at: int) -> dict[bytes, bytes]:
    """The ``name=value`` fields of a record header."""
    fields: dict[bytes, bytes] = {}
    pos = 0
    while pos < len(header):
        if pos + 4 > len(header):
            raise _Damage(at, "a record header field is cut")
        size = _UINT32.unpack_from(header, pos)[0]
        name, sep, value = header[pos + 4 : pos + 4 + size].partition(b"=")
        if not sep or pos + 4 + size > len(header):
            raise _Damage(at, "a record header field is malformed")
        fields[name] = value
        pos += 4 + size
    return fields


def _op(fields: dict[bytes, bytes], at: int) -> int:
    op = fields.get(b"op", b"")
    if len(op) != 1:
        raise _Damage(at, "a record without an op code")
    return op[0]


def _uint32(fields: dict[bytes, bytes], name: bytes, at: int) -> int:
    value = fields.get(name, b"")
    if len(value) != 4:
        raise _Damage(at, f"a record without its {name.decode()} field")
    return _UINT32.unpack(value)[0]


def _decompress_prefix(compression: str, raw: bytes) -> bytes:
    """What the first bytes of a (possibly cut) compressed chunk decompress to; ValueError if they are not."""
    try:
        if compression == "bz2":
            return bz2.BZ2Decompressor().decompress(raw)
        if compression == "lz4":
            from lz4.frame import LZ4FrameDecompressor  # rosbags' own dependency

            return LZ4FrameDecompressor().decompress(raw)
    except (OSError, RuntimeError, EOFError) as err:
        raise ValueError(f"a {compression} chunk does not decompress: {err}") from None
    return raw


__all__ = [
    "ACCEPTED",
    "BadMessage",
    "BagError",
    "BagReader",
    "BagTopic",
    "CloudMessage",
    "LASERSCAN",
    "POINTCLOUD2",
    "PlanarTransform",
    "Recovery",
    "ScanMessage",
    "SensorMessage",
    "STATIC_TF_SUFFIX",
    "TFMESSAGE",
    "TF_TYPES",
    "list_topics",
    "read_messages",
]
