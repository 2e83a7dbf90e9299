"""Bag reading and writing through the pure-Python ``rosbags`` library (no rosbag2 needed).

- :func:`detect_format`: ``ros1`` (a ROS 1 ``.bag`` file), ``sqlite3`` or ``mcap`` (a ROS 2 bag
  directory with ``metadata.yaml``, or a bare ``.db3`` / ``.mcap`` file).
- :class:`InputBag`: opens any of them; :meth:`InputBag.topic` checks a topic is there, of the
  expected type and not empty; :meth:`InputBag.raw_messages` yields a topic's messages as stored,
  :meth:`InputBag.decode` decodes one. Every failure is a :class:`BagError` with a one-line message
  naming the bag and the problem.
- :class:`OutputBag`: writes a ROS 2 bag (``sqlite3`` or ``mcap``) into a temporary sibling
  directory and renames it onto the requested path only in :meth:`OutputBag.commit`; a failed run
  leaves nothing that looks like a bag.

Messages are written with the ROS 2 Jazzy typestore. A ROS 1 ``sensor_msgs/Imu`` is re-encoded as
its ROS 2 form (the header loses ``seq``); a ROS 2 message of the Jazzy definition is copied byte
for byte.
"""

from __future__ import annotations

import os
import shutil
import struct
import tempfile
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader
from rosbags.interfaces import Connection
from rosbags.rosbag2 import CompressionMode, StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from sins_ukf_ros.bags.mcap_read import fast_messages

ROS1 = "ros1"
STORAGES = ("sqlite3", "mcap")
"""ROS 2 storage plugins rosbags can write."""
FORMATS = (ROS1, *STORAGES)

IMU_TYPE = "sensor_msgs/msg/Imu"
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
NAVSATFIX_TYPE = "sensor_msgs/msg/NavSatFix"
TWIST_COVARIANCE_TYPE = "geometry_msgs/msg/TwistWithCovarianceStamped"
TF_TYPE = "tf2_msgs/msg/TFMessage"
"""Written as :func:`sins_ukf_ros.tf.tf_message_cdr` serialises it; rosbags' Jazzy typestore holds
its definition, so no tf2_msgs install is needed to write it."""

_MAGIC = {b"#ROSBAG V2.0\n": ROS1, b"\x89MCAP": "mcap", b"SQLite format 3\x00": "sqlite3"}
_SUFFIX = {".bag": ROS1, ".mcap": "mcap", ".db3": "sqlite3"}

_JAZZY: Typestore | None = None


def jazzy_typestore() -> Typestore:
    """The ROS 2 Jazzy typestore (built once)."""
    global _JAZZY
    if _JAZZY is None:
        _JAZZY = get_typestore(Stores.ROS2_JAZZY)
    return _JAZZY


class BagError(Exception):
    """A bag cannot be used; the message is one line naming the bag and the problem."""


def _one_line(error: BaseException) -> str:
    text = " ".join(str(error).split()) or type(error).__name__
    return text if len(text) <= 300 else text[:297] + "..."


def detect_format(path: str | Path) -> str:
    """``ros1``, ``sqlite3`` or ``mcap`` for a bag at ``path``; :class:`BagError` otherwise."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such file or directory")
    if path.is_dir():
        meta = path / "metadata.yaml"
        if not meta.is_file():
            raise BagError(f"{path}: not a ROS 2 bag directory (no metadata.yaml)")
        try:
            import yaml

            info = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
            storage = info["storage_identifier"]
        except Exception as error:
            raise BagError(f"{meta}: not a valid rosbag2 metadata file ({_one_line(error)})") from None
        if storage not in STORAGES:
            raise BagError(f"{path}: unknown storage format {storage!r} (supported: {', '.join(STORAGES)})")
        return str(storage)
    try:
        with open(path, "rb") as stream:
            head = stream.read(16)
    except OSError as error:
        raise BagError(f"{path}: cannot read ({error.strerror})") from None
    for magic, kind in _MAGIC.items():
        if head.startswith(magic):
            expected = _SUFFIX.get(path.suffix)
            if expected != kind:
                want = next(s for s, k in _SUFFIX.items() if k == kind)
                raise BagError(f"{path}: looks like a {kind} bag but is not named *{want}; rename it")
            return kind
    if not head:
        raise BagError(f"{path}: empty file, not a bag")
    raise BagError(f"{path}: unknown storage format (not a ROS 1 bag, an MCAP file or an SQLite database; "
                   f"supported: ROS 1 .bag, ROS 2 sqlite3 and mcap)")


@dataclass(frozen=True)
class TopicInfo:
    name: str
    msgtype: str
    count: int
    connections: tuple[Connection, ...]


class InputBag:
    """A ROS 1 or ROS 2 bag open for reading (a context manager)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.format = detect_format(self.path)
        default = get_typestore(Stores.ROS1_NOETIC if self.format == ROS1 else Stores.ROS2_JAZZY)
        try:
            self._reader = AnyReader([self.path], default_typestore=default)
            self._reader.open()
        except Exception as error:
            raise BagError(f"{self.path}: cannot open {self.format} bag, corrupt or truncated? "
                           f"({_one_line(error)})") from None
        self._is_open = True
        self._raw_ok: dict[int, bool] = {}
        self._migrations: dict[str, object] = {}
        self._between: tuple[int, int | None] | None = None
        self.read_counts: Counter[str] = Counter()
        """With :meth:`read_between`: the messages :meth:`raw_messages` yielded, by topic."""

    @property
    def is_ros1(self) -> bool:
        return self.format == ROS1

    def close(self) -> None:
        if self._is_open:
            self._is_open = False
            try:
                self._reader.close()
            except Exception:
                pass

    def __enter__(self) -> InputBag:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    @property
    def start_ns(self) -> int:
        return int(self._reader.start_time)

    @property
    def end_ns(self) -> int:
        return int(self._reader.end_time)

    def topics(self) -> dict[str, TopicInfo]:
        """Topics in the bag by name (a topic recorded with several types has msgtype ``?``)."""
        result = {}
        for name, info in self._reader.topics.items():
            result[name] = TopicInfo(name, info.msgtype or "?", int(info.msgcount), tuple(info.connections))
        return result

    def topic(self, name: str, msgtypes: Sequence[str], allow_empty: bool = False) -> TopicInfo:
        """The topic ``name``, checked to exist, to have one of ``msgtypes`` and (unless
        ``allow_empty``) to hold messages; :class:`BagError` naming the problem otherwise."""
        topics = self.topics()
        info = topics.get(name)
        if info is None and not name.startswith("/") and "/" + name in topics:
            info = topics["/" + name]
        if info is None:
            listing = ", ".join(f"{t.name} ({t.msgtype})" for t in topics.values()) or "none"
            raise BagError(f"{self.path}: topic {name} is not in the bag (topics: {listing})")
        if info.msgtype not in msgtypes:
            raise BagError(f"{self.path}: topic {info.name} has type {info.msgtype}, expected "
                           f"{' or '.join(msgtypes)}")
        if info.count == 0 and not allow_empty:
            raise BagError(f"{self.path}: topic {info.name} ({info.msgtype}) has no messages")
        return info

    def read_between(self, start_ns: int, stop_ns: int | None) -> None:
        """From now on :meth:`raw_messages` reads only the messages received in ``[start_ns,
        stop_ns)`` (None: to the end; rosbags filters them in its storage's reader), and counts
        them in :attr:`read_counts` (:mod:`sins_ukf_ros.bags.window`)."""
        self._between = (start_ns, stop_ns)

    def raw_messages(self, topics: Sequence[TopicInfo]) -> Iterator[tuple[Connection, int, bytes]]:
        """``(connection, receive time ns, raw bytes)`` in receive-time order (within
        :meth:`read_between`'s span, if set); storage errors become :class:`BagError`."""
        connections = [c for info in topics for c in info.connections]
        if self._between is None:
            # a chunked MCAP bag's records parsed in place, rosbags' messages in rosbags' order
            iterator = (fast_messages(self._reader, connections)
                        or self._reader.messages(connections=connections))
        else:
            iterator = _counted(self._reader.messages(connections, *self._between), self.read_counts)
        index = 0
        while True:
            try:
                item = next(iterator)
            except StopIteration:
                return
            except Exception as error:
                raise BagError(f"{self.path}: corrupt or truncated bag after {index} messages "
                               f"({_one_line(error)})") from None
            index += 1
            yield item

    def decode(self, connection: Connection, raw: bytes, time_ns: int) -> Any:
        """Deserialize one message; :class:`BagError` if its bytes do not decode."""
        try:
            return self._reader.deserialize(raw, connection.msgtype)
        except Exception as error:
            raise BagError(f"{self.path}: corrupt {connection.msgtype} message on {connection.topic} "
                           f"at t={time_ns * 1e-9:.9f} s ({_one_line(error)})") from None

    def jazzy_cdr(self, connection: Connection, raw: bytes, time_ns: int) -> bytes:
        """``raw`` as Jazzy CDR: the bytes as they are where :meth:`copies_raw_cdr`, else (a ROS 1
        message) the same fields re-encoded by rosbags' own migration; :class:`BagError` if they
        do not decode."""
        if self.copies_raw_cdr(connection):
            return raw
        from rosbags.convert.converter import migrate_bytes  # only a ROS 1 input needs it

        msgtype = connection.msgtype
        try:
            return bytes(migrate_bytes(self._reader.typestore, jazzy_typestore(), msgtype, msgtype,
                                       self._migrations, raw, src_is2=not self.is_ros1, dst_is2=True))
        except Exception as error:
            raise BagError(f"{self.path}: corrupt {msgtype} message on {connection.topic} "
                           f"at t={time_ns * 1e-9:.9f} s ({_one_line(error)})") from None

    def copies_raw_cdr(self, connection: Connection) -> bool:
        """True if ``connection``'s bytes are CDR of the Jazzy definition (so can be copied)."""
        if self.is_ros1:
            return False
        known = self._raw_ok.get(connection.id)
        if known is None:
            digest = connection.digest
            known = self._raw_ok[connection.id] = (not digest or digest == jazzy_typestore().hash_rihs01(
                connection.msgtype))
        return known


def _counted(messages: Iterator[tuple[Connection, int, bytes]], counts: Counter[str]
             ) -> Iterator[tuple[Connection, int, bytes]]:
    for item in messages:
        counts[item[0].topic] += 1
        yield item


def imu_ros2(msg: Any) -> Any:
    """A Jazzy ``sensor_msgs/msg/Imu`` with the fields of ``msg`` (a ROS 1 or ROS 2 message object)."""
    ts = jazzy_typestore()
    t = ts.types
    h = msg.header

    def vec(v: Any) -> Any:
        return t["geometry_msgs/msg/Vector3"](x=float(v.x), y=float(v.y), z=float(v.z))

    q = msg.orientation
    return t[IMU_TYPE](
        header=t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=int(h.stamp.sec), nanosec=int(h.stamp.nanosec)),
            frame_id=str(h.frame_id)),
        orientation=t["geometry_msgs/msg/Quaternion"](x=float(q.x), y=float(q.y), z=float(q.z), w=float(q.w)),
        orientation_covariance=_f64(msg.orientation_covariance),
        angular_velocity=vec(msg.angular_velocity),
        angular_velocity_covariance=_f64(msg.angular_velocity_covariance),
        linear_acceleration=vec(msg.linear_acceleration),
        linear_acceleration_covariance=_f64(msg.linear_acceleration_covariance),
    )


def _f64(values: Any) -> Any:
    import numpy as np

    return np.array(values, dtype=np.float64).reshape(9)


_MCAP_MESSAGE = struct.Struct("<BQHIQQ")
"""An MCAP Message record's head: opcode 0x05, the record's length (the 22 bytes below and the
data), channel id, sequence (rosbags writes 0), log time and publish time (both the receive time)."""
_MCAP_CHUNK_BYTES = 2**20
"""rosbags closes a chunk once it holds more than this."""


def _direct_mcap_write(writer: Writer) -> Callable[[Connection, int, bytes | memoryview], None] | None:
    """rosbags' ``Writer.write`` of an uncompressed MCAP bag in one function: the same bookkeeping
    (the bag's and the chunk's first and last times, each channel's count, the chunk's message
    index) and the same record, packed in one call instead of rosbags' five writes into a fresh
    ``BytesIO`` (:meth:`OutputBag.write_raw` 2.2 against 3.1 us a message, CPU time in a ``timeit``
    loop; a car run writes four messages per IMU reading). None (rosbags' own write, then) for a
    compressed bag, another storage, or a rosbags whose writer does not hold these attributes.
    test_bag_fast_paths.py compares the files of both byte for byte."""
    storage = writer.storage
    if (not isinstance(storage, McapWriter) or writer.compression_mode != CompressionMode.NONE
            or not all(hasattr(storage, a) for a in ("chunk", "channel_stats", "message_start_time",
                                                     "message_end_time", "close_chunk"))
            or not all(hasattr(storage.chunk, a) for a in ("bio", "msgs", "message_start_time",
                                                           "message_end_time"))):
        return None
    pack = _MCAP_MESSAGE.pack

    def write(connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        cid = connection.id
        writer.counts[cid] += 1
        # rosbags' min and max, as comparisons (six builtin calls a message, 0.4 us)
        if timestamp < writer.min_timestamp:
            writer.min_timestamp = timestamp
        if timestamp > writer.max_timestamp:
            writer.max_timestamp = timestamp
        if timestamp < storage.message_start_time:
            storage.message_start_time = timestamp
        if timestamp > storage.message_end_time:
            storage.message_end_time = timestamp
        storage.channel_stats[cid] += 1
        chunk = storage.chunk
        if timestamp < chunk.message_start_time:
            chunk.message_start_time = timestamp
        if timestamp > chunk.message_end_time:
            chunk.message_end_time = timestamp
        bio = chunk.bio
        chunk.msgs[cid].append((timestamp, bio.tell()))
        bio.write(pack(0x05, 22 + len(data), cid, 0, timestamp, timestamp))
        bio.write(data)
        if bio.tell() > _MCAP_CHUNK_BYTES:
            storage.close_chunk()

    return write


def _plugin(storage: str) -> StoragePlugin:
    if storage not in STORAGES:
        raise BagError(f"unknown output storage format {storage!r} (supported: {', '.join(STORAGES)})")
    return StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP


class OutputBag:
    """A ROS 2 bag written to a temporary directory beside ``path`` and renamed on :meth:`commit`.

    Until then ``path`` does not exist; :meth:`abort` (also on an exception in a ``with`` block)
    removes the temporary directory. ``overwrite`` replaces an existing ``path`` at commit.
    """

    def __init__(self, path: str | Path, storage: str, overwrite: bool = False) -> None:
        self.path = Path(path)
        self.storage = storage
        plugin = _plugin(storage)
        check_output_path(self.path, overwrite)
        self.overwrite = overwrite
        parent = self.path.parent
        try:
            self._tmpdir = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".partial", dir=parent))
        except OSError as error:
            raise BagError(f"{self.path}: cannot create output ({error.strerror})") from None
        self._tmp_bag = self._tmpdir / self.path.name
        try:
            self._writer = Writer(self._tmp_bag, version=Writer.VERSION_LATEST, storage_plugin=plugin)
            self._writer.open()
        except Exception as error:
            shutil.rmtree(self._tmpdir, ignore_errors=True)
            raise BagError(f"{self.path}: cannot create output bag ({_one_line(error)})") from None
        self._ts = jazzy_typestore()
        self.counts: dict[str, int] = {}
        self._done = False
        self._write = _direct_mcap_write(self._writer) or self._writer.write
        self._connections: set[int] = set()
        """The ids of :meth:`add_topic`'s connections: rosbags' write refuses any other."""

    def add_topic(self, topic: str, msgtype: str) -> Connection:
        """Register ``topic`` of the Jazzy type ``msgtype``."""
        self.counts[topic] = 0
        connection = self._writer.add_connection(topic, msgtype, typestore=self._ts)
        self._connections.add(id(connection))
        return connection

    def write_raw(self, connection: Connection, time_ns: int, data: bytes | memoryview) -> None:
        if id(connection) not in self._connections:  # as rosbags' write refuses one
            raise BagError(f"{self.path}: {connection.topic} is not a topic of this bag")
        self._write(connection, int(time_ns), data)
        self.counts[connection.topic] += 1

    def write(self, connection: Connection, time_ns: int, msg: Any) -> None:
        self.write_raw(connection, time_ns, self._ts.serialize_cdr(msg, connection.msgtype))

    def commit(self) -> None:
        """Finish the bag and move it onto ``path``."""
        self._writer.close()
        self._done = True
        trash = None
        if self.path.exists():
            if not self.overwrite:  # appeared while we were writing
                self.abort()
                raise BagError(f"{self.path}: exists already (use --overwrite to replace it)")
            trash = self._tmpdir / ".old"
            os.replace(self.path, trash)
        os.replace(self._tmp_bag, self.path)
        shutil.rmtree(self._tmpdir, ignore_errors=True)
        del trash

    def abort(self) -> None:
        """Drop everything written so far."""
        if not self._done:
            self._done = True
            try:
                self._writer.abort()
            except Exception:
                pass
        shutil.rmtree(self._tmpdir, ignore_errors=True)

    def __enter__(self) -> OutputBag:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *_exc: object) -> None:
        if exc_type is not None or not self._done:
            self.abort()


def check_output_path(path: Path, overwrite: bool) -> None:
    """:class:`BagError` if ``path`` cannot become an output bag."""
    if path.exists() and not overwrite:
        raise BagError(f"{path}: exists already (use --overwrite to replace it)")
    if path.exists() and not path.is_dir():
        raise BagError(f"{path}: exists and is not a bag directory; not replacing it")
    if path.exists() and not (path / "metadata.yaml").exists():
        raise BagError(f"{path}: exists and is not a ROS 2 bag (no metadata.yaml); not replacing it")
    if not path.parent.is_dir():
        raise BagError(f"{path}: parent directory {path.parent} does not exist")


def staged_bytes(path: Path, data: bytes) -> Path:
    """``data`` written to a temporary sibling of ``path``, returned for the caller to rename into
    place (``os.replace``) or remove: several files staged so, then renamed together, appear all or
    none (:func:`atomic_write_bytes` for one)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)  # as open() would create it, not mkstemp's 0600
        with os.fdopen(fd, "wb") as stream:
            stream.write(data)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return Path(tmp)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary sibling and a rename."""
    tmp = staged_bytes(path, data)
    try:
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
