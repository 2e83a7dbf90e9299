"""Serialised messages (CDR) read and written in place: the fast path of the IMU in and the
odometry out, beside the message path of :mod:`sins_ukf_ros.conversions` it must equal
(test/test_conversions.py checks each against ``rclpy.serialization`` and rosbags).

Why: building the Python message of an Imu, or an Odometry, costs several times the filter
step at the node's rate; a raw subscription hands over CDR bytes and a raw publisher or a bag
writer takes them. Only the layout of these two messages is known here; anything else goes
through a library.
"""

from __future__ import annotations

import functools
import struct
from collections import namedtuple
from collections.abc import Sequence

import numpy as np

from . import conversions as cv

# Little-endian XCDR1, the encoding rmw implementations publish and rosbag2 stores: a 4-byte
# encapsulation header, then the fields in order, each aligned to its size relative to the end
# of that header; a string is a uint32 length (its null terminator included) and its bytes.
_CDR_HEADER = b"\x00\x01\x00\x00"
_STAMP = struct.Struct("<iI")
_LENGTH = struct.Struct("<I")
_IMU_DOUBLES = 4 + 9 + 3 + 9 + 3 + 9
"""orientation, its covariance, angular_velocity, its covariance, linear_acceleration, its covariance."""
_IMU_FLOATS = struct.Struct(f"<{_IMU_DOUBLES}d")
_ODOMETRY_DOUBLES = struct.Struct("<85d")
"""pose.pose (position, orientation x y z w), pose.covariance, twist.twist (linear, angular) and
twist.covariance."""
_POSE_DOUBLES = struct.Struct("<43d")
"""pose.pose and pose.covariance: the first 43 of :data:`_ODOMETRY_DOUBLES`."""
_SEVEN_DOUBLES, _SIX_DOUBLES = struct.Struct("<7d"), struct.Struct("<6d")
"""pose.pose (position, orientation) and twist.twist (linear, angular): of :data:`_ODOMETRY_DOUBLES`,
from 0 and from 43."""


def _align(offset: int, size: int) -> int:
    """``offset`` in the payload (after the encapsulation header) rounded up to ``size``."""
    return offset + (-offset) % size


def cdr_stamp(data: bytes | memoryview) -> tuple[int, int]:
    """``header.stamp`` ``(sec, nanosec)`` of a serialised message that starts with a
    ``std_msgs/Header`` (little-endian CDR: Imu, Odometry, ...)."""
    return _STAMP.unpack_from(data, 4)


def _imu_layout(data: bytes | memoryview) -> tuple[int, int, str, int] | None:
    """``(sec, nanosec, frame_id, offset of the first double)`` of a serialised Imu, or None."""
    if len(data) < 16 or bytes(data[:2]) != _CDR_HEADER[:2]:
        return None
    sec, nanosec = cdr_stamp(data)
    (length,) = _LENGTH.unpack_from(data, 12)
    start = 4 + _align(12 + length, 8)
    if length == 0 or start + 8 * _IMU_DOUBLES > len(data):
        return None
    return sec, nanosec, bytes(data[16:15 + length]).decode("utf-8", "replace"), start


def _cdr_string(text: str, offset: int) -> tuple[bytes, int]:
    """A string field written at payload ``offset`` (4-aligned first): its bytes and the end offset."""
    encoded = text.encode("utf-8")
    pad = (-offset) % 4
    out = b"\x00" * pad + _LENGTH.pack(len(encoded) + 1) + encoded + b"\x00"
    return out, offset + len(out)


@functools.lru_cache(maxsize=64)
def _two_strings(offset: int, frame_id: str, child_frame_id: str) -> bytes:
    """Two string fields written from payload ``offset`` and the padding to the 8-aligned doubles
    after them: the same bytes for every message of a topic, so made once per pair of frames."""
    frame, offset = _cdr_string(frame_id, offset)
    child, offset = _cdr_string(child_frame_id, offset)
    return frame + child + b"\x00" * ((-offset) % 8)


def odometry_cdr(fields: cv.OdometryFields, stamp_sec: int, stamp_nanosec: int, frame_id: str,
                 child_frame_id: str) -> bytes:
    """A ``nav_msgs/Odometry`` serialised (little-endian CDR), as
    :func:`~sins_ukf_ros.conversions.fill_odometry` would fill it: what a publisher or a bag writer
    takes as it is, without a Python message."""
    return b"".join((_CDR_HEADER, _STAMP.pack(stamp_sec, stamp_nanosec),
                     _two_strings(8, str(frame_id), str(child_frame_id)),
                     _ODOMETRY_DOUBLES.pack(*fields.position, *fields.orientation, *fields.pose_covariance,
                                            *fields.linear, *fields.angular, *fields.twist_covariance)))


def odometry_cdr_rows(table: np.ndarray, stamp_sec: Sequence[int], stamp_nanosec: Sequence[int],
                      frame_id: str, child_frame_id: str) -> list[bytes]:
    """:func:`odometry_cdr` of each row of ``table`` ``(B, 85)`` (a ``nav_msgs/Odometry``'s doubles
    in its order: :mod:`sins_ukf_ros.odometry_table`) with its stamp, the same bytes: the messages
    laid out side by side in one structured array (the header, stamp and strings, then the 85
    doubles little-endian, which the strings' padding leaves 8-aligned) and cut apart, instead of
    85 Python floats packed per message."""
    strings = _two_strings(8, str(frame_id), str(child_frame_id))
    layout = np.dtype([("head", "V4"), ("sec", "<i4"), ("nanosec", "<u4"), ("strings", f"V{len(strings)}"),
                       ("doubles", "<f8", (_ODOMETRY_DOUBLES.size // 8,))])
    records = np.empty(len(table), dtype=layout)
    records["head"], records["strings"] = np.void(_CDR_HEADER), np.void(strings)
    records["sec"], records["nanosec"], records["doubles"] = stamp_sec, stamp_nanosec, table
    data, size = records.tobytes(), layout.itemsize
    return [data[i:i + size] for i in range(0, len(data), size)]


def odometry_position_from_cdr(data: bytes | memoryview) -> tuple[int, tuple[float, ...],
                                                                   tuple[float, ...]] | None:
    """``(stamp ns, pose.pose.position (x, y, z), the position's variances (the diagonal's first
    three))`` of a serialised ``nav_msgs/Odometry`` (little-endian CDR, m and m^2), read in place:
    what a scorer of thousands of messages a second needs, for a fraction of a deserialisation.
    None for what this does not read (not little-endian CDR, or too short)."""
    if len(data) < 16 or bytes(data[:2]) != _CDR_HEADER[:2]:
        return None
    sec, nanosec = cdr_stamp(data)
    offset = 8
    for _ in range(2):  # header.frame_id, then child_frame_id
        offset = _align(offset, 4)
        if 4 + offset + 4 > len(data):
            return None
        (length,) = _LENGTH.unpack_from(data, 4 + offset)
        offset += 4 + length
    start = 4 + _align(offset, 8)
    if start + _ODOMETRY_DOUBLES.size > len(data):
        return None
    values = _POSE_DOUBLES.unpack_from(data, start)
    return sec * cv.NANOSECONDS_PER_SECOND + nanosec, values[0:3], values[7:43:7][:3]


Time = namedtuple("Time", "sec nanosec")
Header = namedtuple("Header", "stamp frame_id")
Vector3 = namedtuple("Vector3", "x y z")
Quaternion = namedtuple("Quaternion", "x y z w")
Pose = namedtuple("Pose", "position orientation")
Twist = namedtuple("Twist", "linear angular")
PoseWithCovariance = namedtuple("PoseWithCovariance", "pose covariance")
TwistWithCovariance = namedtuple("TwistWithCovariance", "twist covariance")
Odometry = namedtuple("Odometry", "header child_frame_id pose twist")
"""A read-only ``nav_msgs/Odometry`` of :func:`odometry_from_cdr`: the fields' names of the
message (``pose.pose.position.x``, ``twist.covariance``, ...), tuples made in one call each."""


def odometry_from_cdr(data: bytes | memoryview) -> Odometry | None:
    """The ``nav_msgs/Odometry`` serialised in ``data`` (little-endian CDR), read in place: the
    numbers rosbags' deserialiser gives (the covariances as read-only float64 arrays, as rosbags' are)
    in 4.3 against its 6.0 us (CPU time, ``timeit`` on a car wheel message: 4974 on the car
    recording; with the last message's strings taken for the same bytes, :func:`_odometry_strings`,
    4.4-4.8 against 5.4-5.8 us, alternated, load 3). None for what this does not read or what
    rosbags would refuse (not little-endian CDR, a string of length 0 (which rosbags reads), longer
    than the message, without its NUL terminator or not UTF-8, too short, bytes left over beyond
    the final padding): the caller deserialises that with rosbags, which reads it or raises its own
    error."""
    if len(data) < 16 or bytes(data[:2]) != _CDR_HEADER[:2]:
        return None
    strings, start = _odometry_strings(data)
    if start < 0:
        return None
    end = start + _ODOMETRY_DOUBLES.size
    if not end <= len(data) <= end + 3:  # rosbags refuses more than the padding left over
        return None
    # the pose's and the twist's seven and six doubles as floats, the covariances as arrays (85
    # floats made and 72 dropped cost 3.0 against 0.8 us, timeit)
    p, t = _SEVEN_DOUBLES.unpack_from(data, start), _SIX_DOUBLES.unpack_from(data, start + 43 * 8)
    covariances = np.frombuffer(data, dtype="<f8", count=85, offset=start)
    return Odometry(Header(Time(*_STAMP.unpack_from(data, 4)), strings[0]), strings[1],
                    PoseWithCovariance(Pose(Vector3(*p[0:3]), Quaternion(*p[3:7])), covariances[7:43]),
                    TwistWithCovariance(Twist(Vector3(*t[0:3]), Vector3(*t[3:6])), covariances[49:85]))


_LAST_STRINGS: list[tuple[bytes, tuple[str, str], int]] = [(b"", ("", ""), -1)]
"""The last message's bytes from its frame_id's length to its doubles, its two strings and where
its doubles start: a topic's messages share them, and the same bytes parse to the same strings (one
entry, replaced whole: a thread reads one message's or another's, never a mix)."""


def _odometry_strings(data: bytes | memoryview) -> tuple[tuple[str, str], int]:
    """An Odometry's ``header.frame_id`` and ``child_frame_id`` and the offset of its doubles
    (-1: what :func:`odometry_from_cdr` leaves to rosbags); the last message's where the bytes
    they are read from are the same (a comparison of about 30 bytes instead of the parse: 1 us)."""
    region, strings, start = _LAST_STRINGS[0]
    if start > 0 and data[12:start] == region:
        return strings, start
    offset, found = 8, []
    for _ in range(2):  # header.frame_id, then child_frame_id
        offset = _align(offset, 4)
        if 4 + offset + 4 > len(data):
            return ("", ""), -1
        (length,) = _LENGTH.unpack_from(data, 4 + offset)
        end = 4 + offset + 4 + length
        if length == 0 or end > len(data) or data[end - 1] != 0:  # rosbags refuses no terminator
            return ("", ""), -1
        try:
            found.append(bytes(data[4 + offset + 4:end - 1]).decode())
        except UnicodeDecodeError:
            return ("", ""), -1
        offset += 4 + length
    start = 4 + _align(offset, 8)
    _LAST_STRINGS[0] = bytes(data[12:start]), (found[0], found[1]), start
    return (found[0], found[1]), start


_COUNT_AND_STAMP = struct.Struct("<IiI")
"""``transforms``' length (one), then the first transform's ``header.stamp`` (sec, nanosec)."""
_TRANSFORM = struct.Struct("<7d")
"""``transform``: translation x y z, rotation x y z w."""


def tf_message_cdr(pose: cv.OdometryFields, stamp_sec: int, stamp_nanosec: int, frame_id: str,
                   child_frame_id: str) -> bytes:
    """A ``tf2_msgs/TFMessage`` of one ``geometry_msgs/TransformStamped`` serialised (little-endian
    CDR, the conventions of :mod:`sins_ukf_ros.cdr`): the pose of ``child_frame_id`` in ``frame_id``,
    ``pose.position`` (m) and ``pose.orientation`` (x, y, z, w; child to parent)."""
    # Strings start after the sequence length and the stamp (payload offset 12); the doubles are
    # 8-aligned.
    return b"".join((_CDR_HEADER, _COUNT_AND_STAMP.pack(1, stamp_sec, stamp_nanosec),
                     _two_strings(_COUNT_AND_STAMP.size, str(frame_id), str(child_frame_id)),
                     _TRANSFORM.pack(*pose.position, *pose.orientation)))


def imu_reading_from_cdr(data: bytes | memoryview, use_message_covariance: bool = False,
                         accel_noise_std_m_s2: float | None = None,
                         gyro_noise_std_rad_s: float | None = None,
                         with_orientation: bool = False) -> cv.ImuReading | None:
    """:func:`~sins_ukf_ros.conversions.imu_reading_from_msg` of a serialised ``sensor_msgs/Imu``
    (as rmw delivers it and rosbag2 stores it), read in place: the same arithmetic
    (:func:`~sins_ukf_ros.conversions.imu_reading`) on the same numbers.

    Returns None for what this does not read (not little-endian CDR, or too short to hold an
    Imu): the caller deserialises that with a library, which reports what is wrong with it.
    """
    layout = _imu_layout(data)
    if layout is None:
        return None
    sec, nanosec, frame_id, start = layout
    # Python floats where the covariances are only judged (their statuses: the default), an array
    # where the message's covariance or orientation is used: the same numbers either way.
    values = (np.frombuffer(data, dtype="<f8", count=_IMU_DOUBLES, offset=start)
              if use_message_covariance or with_orientation else _IMU_FLOATS.unpack_from(data, start))
    return cv.imu_reading(sec * cv.NANOSECONDS_PER_SECOND + nanosec, frame_id, values[25:28], values[13:16],
                          values[28:37], values[16:25], use_message_covariance, accel_noise_std_m_s2,
                          gyro_noise_std_rad_s, values[0:13].copy() if with_orientation else None)
