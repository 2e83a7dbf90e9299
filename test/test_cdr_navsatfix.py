"""``cdr_navsatfix.navsatfix_from_cdr`` (the fixes' fast path into process_bag, issue 26 item 4)
against rosbags' deserialiser: every field bit for bit (``==`` on ints and strings,
``assert_array_equal`` and the sign bits on floats), over every frame-id length modulo 8 (which
moves the doubles' alignment), NaN, infinities, signed zeros, the statuses -2, -1, 0, 2 and 127
and the covariance types 0-3 and 255, trailing padding; and each malformed message left to
rosbags (None), which refuses it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from cdr_cases import malformed
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore

from sins_ukf_ros.cdr_navsatfix import navsatfix_from_cdr

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
NAVSATFIX = "sensor_msgs/msg/NavSatFix"
FRAME_IDS = ["", "a", "ab", "gps", "gnss", "gnss_", "gnss_l", "gnss_li", "gnss_lin", "gnss_link", "ünïcode_ø"]


def _fix_bytes(rng: np.random.Generator, frame_id: str, values: np.ndarray | None = None,
               status: int = 0, service: int = 1, kind: int = 2) -> bytes:
    """A NavSatFix of 12 random doubles (or ``values``: latitude, longitude, altitude, then the
    covariance) serialised by rosbags."""
    v = rng.standard_normal(12) * 100.0 if values is None else values
    t = TYPESTORE.types
    msg = t[NAVSATFIX](
        header=t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](
            sec=int(rng.integers(-2**31, 2**31)), nanosec=int(rng.integers(0, 2**32))), frame_id=frame_id),
        status=t["sensor_msgs/msg/NavSatStatus"](status=status, service=service),
        latitude=float(v[0]), longitude=float(v[1]), altitude=float(v[2]), position_covariance=v[3:12].copy(),
        position_covariance_type=kind)
    return bytes(TYPESTORE.serialize_cdr(msg, NAVSATFIX))


def _same_float(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1.0, a) == math.copysign(1.0, b))


def _assert_same_fix(got: object, want: object) -> None:
    assert got is not None
    assert tuple(got.header.stamp) == (want.header.stamp.sec, want.header.stamp.nanosec)
    assert got.header.frame_id == want.header.frame_id
    assert (got.status.status, got.status.service) == (want.status.status, want.status.service)
    assert got.position_covariance_type == want.position_covariance_type
    assert all(type(x) is int for x in (*got.header.stamp, *got.status, got.position_covariance_type))
    for name in ("latitude", "longitude", "altitude"):
        assert type(getattr(got, name)) is float
        assert _same_float(getattr(got, name), getattr(want, name)), name
    g, w = got.position_covariance, want.position_covariance
    assert g.dtype == w.dtype and g.shape == w.shape == (9,) and g.flags.writeable == w.flags.writeable
    np.testing.assert_array_equal(g, w)
    assert np.signbit(g).tolist() == np.signbit(w).tolist()


@pytest.mark.parametrize("frame_id", FRAME_IDS)
def test_navsatfix_from_cdr_equals_rosbags(frame_id):
    rng = np.random.default_rng(len(frame_id))
    for status, service, kind in ((0, 1, 2), (-1, 0, 0), (2, 15, 3), (-2, 65535, 1), (127, 8, 255)):
        data = _fix_bytes(rng, frame_id, status=status, service=service, kind=kind)
        _assert_same_fix(navsatfix_from_cdr(data), TYPESTORE.deserialize_cdr(data, NAVSATFIX))
        for pad in (1, 2, 3):  # as rosbags, up to 3 bytes of final padding are accepted
            padded = data + b"\x00" * pad
            _assert_same_fix(navsatfix_from_cdr(padded), TYPESTORE.deserialize_cdr(padded, NAVSATFIX))


def test_navsatfix_from_cdr_keeps_nan_infinities_and_signed_zero():
    v = np.array([math.nan, -0.0, math.inf, -math.inf, -0.0, 0.0, 1e-310, math.nan, -1e308, 5.0, 6.0, 7.0])
    data = _fix_bytes(np.random.default_rng(3), "gnss_link", v)
    got = navsatfix_from_cdr(data)
    assert math.isnan(got.latitude) and math.copysign(1.0, got.longitude) == -1.0 and got.altitude == math.inf
    _assert_same_fix(got, TYPESTORE.deserialize_cdr(data, NAVSATFIX))


def test_navsatfix_from_cdr_reads_a_memoryview_as_rosbags_reads_the_bytes():
    data = _fix_bytes(np.random.default_rng(4), "gnss")
    _assert_same_fix(navsatfix_from_cdr(memoryview(data)), TYPESTORE.deserialize_cdr(data, NAVSATFIX))


def test_navsatfix_from_cdr_leaves_what_it_does_not_read_to_rosbags():
    data = _fix_bytes(np.random.default_rng(5), "gnss_link")
    name_at = data.index(b"gnss_link")
    refused = {"truncated": data[:-1], "truncated in the string": data[:name_at + 3],
               **malformed(data, b"gnss_link")}
    for what, bad in refused.items():
        assert navsatfix_from_cdr(bad) is None, what
        if what != "big-endian CDR":  # rosbags reads big-endian CDR (as garbage here)
            with pytest.raises((SerdeError, UnicodeDecodeError)):
                TYPESTORE.deserialize_cdr(bad, NAVSATFIX)
    zero_length = data[:name_at - 4] + (0).to_bytes(4, "little") + data[name_at:]
    assert navsatfix_from_cdr(zero_length) is None  # rosbags reads it (another layout): left to it
