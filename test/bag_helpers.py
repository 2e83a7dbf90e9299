"""Test helpers: write small bags with rosbags in ROS 2 sqlite3, ROS 2 mcap and ROS 1 form, damage
copies of them, and read an output bag back."""

from __future__ import annotations

import shutil
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.convert.converter import default_message
from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from sins_ukf_ros import conversions as cv

IMU = "sensor_msgs/msg/Imu"
ODOM = "nav_msgs/msg/Odometry"

_STORES: dict[str, Typestore] = {}


def typestore(fmt: str) -> Typestore:
    key = "ros1" if fmt == "ros1" else "ros2"
    if key not in _STORES:
        _STORES[key] = get_typestore(Stores.ROS1_NOETIC if key == "ros1" else Stores.ROS2_JAZZY)
    return _STORES[key]


def bag_path(directory: Path, name: str, fmt: str) -> Path:
    """``name.bag`` for ROS 1, a directory ``name`` for ROS 2."""
    return directory / (f"{name}.bag" if fmt == "ros1" else name)


def imu_msg(fmt: str, stamp_ns: int, accel: Sequence[float], gyro: Sequence[float],
            frame_id: str = "imu_link", accel_std: float | None = None, gyro_std: float | None = None) -> Any:
    ts = typestore(fmt)
    msg = default_message(ts, IMU)
    sec, nsec = cv.nanoseconds_to_stamp(stamp_ns)
    cv.fill_imu(msg, accel, gyro, sec, nsec, frame_id,
                None if accel_std is None else cv.imu_covariance(accel_std),
                None if gyro_std is None else cv.imu_covariance(gyro_std))
    return msg


def odom_msg(fmt: str, stamp_ns: int, position: Sequence[float], q_wxyz: Sequence[float] = (1, 0, 0, 0),
             v_b: Sequence[float] = (0, 0, 0), w_b: Sequence[float] = (0, 0, 0), frame_id: str = "odom",
             child_frame_id: str = "imu_link") -> Any:
    ts = typestore(fmt)
    msg = default_message(ts, ODOM)
    sec, nsec = cv.nanoseconds_to_stamp(stamp_ns)
    cv.fill_odometry(msg, cv.truth_odometry_fields(position, q_wxyz, v_b, w_b), sec, nsec, frame_id,
                     child_frame_id)
    return msg


def other_msg(fmt: str, text: str = "hello") -> Any:
    ts = typestore(fmt)
    return ts.types["std_msgs/msg/String"](data=text)


def write_bag(path: Path, fmt: str, topics: dict[str, tuple[str, Iterable[tuple[int, Any]]]]) -> Path:
    """Write ``{topic: (msgtype, [(receive_ns, msg), ...])}`` as a ``fmt`` bag at ``path``."""
    ts = typestore(fmt)
    records: list[tuple[int, int, str, Any]] = []
    for order, (topic, (_msgtype, items)) in enumerate(topics.items()):
        records += [(t_ns, order, topic, msg) for t_ns, msg in items]
    records.sort(key=lambda r: (r[0], r[1]))
    if fmt == "ros1":
        with Writer1(path) as writer:
            conns = {topic: writer.add_connection(topic, msgtype, typestore=ts)
                     for topic, (msgtype, _) in topics.items()}
            for t_ns, _, topic, msg in records:
                writer.write(conns[topic], t_ns, ts.serialize_ros1(msg, conns[topic].msgtype))
    else:
        plugin = StoragePlugin.SQLITE3 if fmt == "sqlite3" else StoragePlugin.MCAP
        with Writer2(path, version=9, storage_plugin=plugin) as writer:
            conns = {topic: writer.add_connection(topic, msgtype, typestore=ts)
                     for topic, (msgtype, _) in topics.items()}
            for t_ns, _, topic, msg in records:
                writer.write(conns[topic], t_ns, ts.serialize_cdr(msg, conns[topic].msgtype))
    return path


def static_imu_items(fmt: str, n: int, rate_hz: float = 100.0, start_ns: int = 1_000_000_000,
                     frame_id: str = "imu_link", gravity: float = 9.80,
                     seed: int = 0) -> list[tuple[int, Any]]:
    """``n`` readings of a level, still IMU (specific force +z) with a little noise."""
    rng = np.random.default_rng(seed)
    period_ns = round(1e9 / rate_hz)
    items = []
    for k in range(n):
        t_ns = start_ns + k * period_ns
        accel = np.array([0.0, 0.0, gravity]) + 0.01 * rng.standard_normal(3)
        gyro = 0.001 * rng.standard_normal(3)
        items.append((t_ns, imu_msg(fmt, t_ns, accel, gyro, frame_id)))
    return items


def static_bag(directory: Path, fmt: str, n: int = 150, with_truth: bool = True, name: str = "in",
               extra_imu: Sequence[tuple[int, Any]] = ()) -> Path:
    """A still, level IMU at 100 Hz (with the ``extra_imu`` messages among them) with a truth at rest
    at the origin and an unrelated topic."""
    items = static_imu_items(fmt, n)
    topics = {"/imu/data": (IMU, items + list(extra_imu)),
              "/chatter": ("std_msgs/msg/String", [(items[0][0], other_msg(fmt))])}
    if with_truth:
        topics["/ground_truth/odometry"] = (ODOM, [(t, odom_msg(fmt, t, (0.0, 0.0, 0.0))) for t, _ in items])
    return write_bag(bag_path(directory, name, fmt), fmt, topics)


def read_bag(path: Path) -> dict[str, list[tuple[int, object]]]:
    """``{topic: [(receive_ns, message), ...]}`` of a ROS 2 output bag, and ``__types__``:
    ``{topic: msgtype}``."""
    out: dict[str, list[tuple[int, object]]] = {}
    with AnyReader([path], default_typestore=typestore("sqlite3")) as reader:
        for conn, t_ns, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t_ns, reader.deserialize(raw, conn.msgtype)))
        types = {c.topic: c.msgtype for c in reader.connections}
    out["__types__"] = types  # type: ignore[assignment]
    return out


def truncated(src: Path, directory: Path, fraction: float) -> Path:
    """A copy of the bag ``src`` in ``directory`` with its storage file cut to ``fraction`` of its size."""
    dst = directory / ("t_" + src.name)
    (shutil.copytree if src.is_dir() else shutil.copy)(src, dst)
    data = dst if dst.is_file() else next(p for p in dst.iterdir() if p.suffix in (".db3", ".mcap"))
    size = data.stat().st_size
    with open(data, "r+b") as stream:
        stream.truncate(int(size * fraction))
    return dst


def corrupted(src: Path, directory: Path) -> Path:
    """A copy of the ROS 1 bag ``src``, ``directory/corrupt.bag``, with a slice in the middle
    overwritten: the index is fine, the messages after it are not."""
    data = bytearray(src.read_bytes())
    start = int(len(data) * 0.5)
    data[start:start + len(data) // 10] = b"\xff" * (len(data) // 10)
    path = directory / "corrupt.bag"
    path.write_bytes(bytes(data))
    return path


BAG_PARAMS = """\
estimator:
  ros__parameters:
    imu_role: {imu_role}
    filter_states: {filter_states}
    init_mode: static_levelling
    levelling_samples: 20
    initial_latitude_deg: 45.0
    accel_noise_std_m_s2: 0.02
    gyro_noise_std_rad_s: 0.002
    world_frame: odom
    base_link_frame: base_link
"""
PARAMS_FILTER = {"imu_role": "measurement", "filter_states": 16}
"""The filter of ``BAG_PARAMS`` (a still IMU at 45 deg latitude, as :func:`static_imu_items` writes
it) the bag tests were written for (what they check of the bag tools does not depend on it; the
tests of ``filter_params`` run every filter)."""
