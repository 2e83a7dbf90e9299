"""A serialised ``sensor_msgs/NavSatFix`` read in place: the fixes' fast path into process_bag,
beside rosbags' deserialiser it must equal (test/test_cdr_navsatfix.py compares every field on
every string length modulo 8, NaN, signed zeros and malformed messages).

Why: rosbags builds a message class with its constants and a nested status for each fix; the
fields the fix input and the writer read (:func:`~sins_ukf_ros.aiding_conversions.fix_reading_from_msg`,
:func:`sins_ukf_ros.inputs.fix.world_position`) are a stamp, a frame, one status byte, twelve
doubles and one covariance type, read here with four ``struct`` unpacks and one ``frombuffer``.
Only this layout is known here; anything it does not read goes to rosbags (None), which reads it
or raises its own error.
"""

from __future__ import annotations

import struct
from collections import namedtuple

import numpy as np

from .cdr import Header, Time

_CDR_LITTLE_ENDIAN = b"\x00\x01"
_HEAD = struct.Struct("<iII")
"""After the 4-byte encapsulation header: ``header.stamp`` (sec, nanosec) and the length of
``header.frame_id`` (its NUL terminator included)."""
_STATUS = struct.Struct("<b")
"""``status.status`` (int8, right after the string: no alignment)."""
_SERVICE = struct.Struct("<H")
"""``status.service`` (uint16, 2-aligned in the payload)."""
_DOUBLES = struct.Struct("<12dB")
"""latitude, longitude, altitude (8-aligned), the 9 of ``position_covariance``, then
``position_covariance_type`` (uint8)."""

NavSatStatus = namedtuple("NavSatStatus", "status service")
NavSatFix = namedtuple("NavSatFix", "header status latitude longitude altitude position_covariance "
                                    "position_covariance_type")
"""A read-only ``sensor_msgs/NavSatFix`` of :func:`navsatfix_from_cdr`: the message's field names
(``header.stamp.sec``, ``status.status``, ``position_covariance``, ...), without the message
class's constants (``STATUS_FIX`` ...: :mod:`sins_ukf_ros.aiding_conversions` has its own)."""


def navsatfix_from_cdr(data: bytes | memoryview) -> NavSatFix | None:
    """The ``sensor_msgs/NavSatFix`` serialised in ``data`` (little-endian CDR), read in place:
    the numbers rosbags' deserialiser gives (Python ints and floats; the covariance a float64
    array over ``data``, read-only for bytes, as rosbags' is). None for what this does not read or
    what rosbags would refuse (not little-endian CDR, a string of length 0 (which rosbags reads),
    longer than the message, without its NUL terminator or not UTF-8, too short, more than 3 bytes
    left over): the caller deserialises that with rosbags."""
    if len(data) < 4 + _HEAD.size or bytes(data[:2]) != _CDR_LITTLE_ENDIAN:
        return None
    sec, nanosec, length = _HEAD.unpack_from(data, 4)
    status_at = 4 + _HEAD.size + length  # the string ends; status.status needs no alignment
    service_at = status_at + 1 + (status_at + 1 - 4) % 2
    if length == 0 or service_at + _SERVICE.size > len(data) or data[status_at - 1] != 0:
        return None
    try:
        frame_id = bytes(data[4 + _HEAD.size:status_at - 1]).decode()
    except UnicodeDecodeError:
        return None
    (status,), (service,) = _STATUS.unpack_from(data, status_at), _SERVICE.unpack_from(data, service_at)
    start = service_at + _SERVICE.size
    start += (-(start - 4)) % 8  # the doubles are 8-aligned in the payload (after the header)
    end = start + _DOUBLES.size
    if not end <= len(data) <= end + 3:  # rosbags refuses more than the padding left over
        return None
    *v, kind = _DOUBLES.unpack_from(data, start)
    return NavSatFix(Header(Time(sec, nanosec), frame_id), NavSatStatus(status, service), v[0], v[1], v[2],
                     np.frombuffer(data, dtype="<f8", count=9, offset=start + 24), kind)
