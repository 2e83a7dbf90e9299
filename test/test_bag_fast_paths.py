"""process_bag's per-message fast paths against what they replace (issue 26 item 4): a wheel
odometer's Odometry read in place (``cdr.odometry_from_cdr``) against rosbags' deserialiser, the
wheel conversion's selection in plain floats against numpy's formulation of it, the error's
differences, the summary's path length, the truth's interpolation, and the MCAP writer's record
against rosbags' own. Each but the path length (to 1e-12: numpy's norm is BLAS's dot, whose
kernel varies by CPU) compares every number bit for bit (``assert_array_equal``, ``==`` on
floats), on cases chosen to differ where a fast path could go wrong: every string length
modulo 8, NaN, signed zeros, an asymmetric block, malformed messages."""

from __future__ import annotations

import math

import numpy as np
import pytest
from cdr_cases import malformed
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore

from sins_ukf_core import quaternion as quat
from sins_ukf_ros import aiding_conversions as acv
from sins_ukf_ros import cdr
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.bags.io import ODOMETRY_TYPE, BagError, OutputBag
from sins_ukf_ros.bags.report import Summary
from sins_ukf_ros.bags.truth import TruthTrack, error_fields

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
ODOMETRY = "nav_msgs/msg/Odometry"
FRAME_IDS = ["", "a", "ab", "odo", "odom", "odom_", "odom_l", "odom_li", "odom_lin", "ünïcode_ø"]


def _odometry_bytes(rng: np.random.Generator, frame_id: str, child: str,
                    v: np.ndarray | None = None) -> bytes:
    """A ``nav_msgs/Odometry`` of 85 random numbers (or ``v``) serialised by rosbags."""
    v = rng.standard_normal(85) if v is None else v
    t = TYPESTORE.types
    vec, quat = t["geometry_msgs/msg/Vector3"], t["geometry_msgs/msg/Quaternion"]
    msg = t[ODOMETRY](
        header=t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](
            sec=int(rng.integers(-2**31, 2**31)), nanosec=int(rng.integers(0, 2**32))), frame_id=frame_id),
        child_frame_id=child,
        pose=t["geometry_msgs/msg/PoseWithCovariance"](
            pose=t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](*v[0:3]),
                                             orientation=quat(*v[3:7])), covariance=v[7:43].copy()),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](
            twist=t["geometry_msgs/msg/Twist"](linear=vec(*v[43:46]), angular=vec(*v[46:49])),
            covariance=v[49:85].copy()))
    return bytes(TYPESTORE.serialize_cdr(msg, ODOMETRY))


def _assert_same_odometry(got: cdr.Odometry, want: object) -> None:
    assert tuple(got.header.stamp) == (want.header.stamp.sec, want.header.stamp.nanosec)
    assert (got.header.frame_id, got.child_frame_id) == (want.header.frame_id, want.child_frame_id)
    for g, w in ((got.pose.pose.position, want.pose.pose.position),
                 (got.twist.twist.linear, want.twist.twist.linear),
                 (got.twist.twist.angular, want.twist.twist.angular)):
        np.testing.assert_array_equal([g.x, g.y, g.z], [w.x, w.y, w.z])
    g, w = got.pose.pose.orientation, want.pose.pose.orientation
    np.testing.assert_array_equal([g.x, g.y, g.z, g.w], [w.x, w.y, w.z, w.w])
    for g, w in ((got.pose.covariance, want.pose.covariance), (got.twist.covariance, want.twist.covariance)):
        assert g.dtype == w.dtype and g.shape == w.shape == (36,)
        np.testing.assert_array_equal(g, w)


@pytest.mark.parametrize("frame_id", FRAME_IDS)
def test_odometry_from_cdr_equals_rosbags(frame_id):
    rng = np.random.default_rng(len(frame_id))
    # the second string's length moves the doubles' alignment too
    for child in (frame_id, frame_id[::-1] + "_c" * len(frame_id), "base_link"):
        data = _odometry_bytes(rng, frame_id, child)
        _assert_same_odometry(cdr.odometry_from_cdr(data), TYPESTORE.deserialize_cdr(data, ODOMETRY))
        # as rosbags, up to 3 bytes of final padding are accepted
        padded = data + b"\x00" * 3
        _assert_same_odometry(cdr.odometry_from_cdr(padded), TYPESTORE.deserialize_cdr(padded, ODOMETRY))


def test_odometry_from_cdr_strings_in_turn_each_its_own():
    """Messages whose strings change from one to the next (the same lengths, other letters; other
    lengths; a memoryview) read as rosbags reads each: the last message's strings are taken only
    for the same bytes."""
    rng = np.random.default_rng(7)
    pairs = [("odom", "base_link"), ("odox", "base_link"), ("odom", "base_lin_"), ("od", "base_link_2"),
             ("odom", "base_link")]
    for frame_id, child in pairs * 3:
        data = _odometry_bytes(rng, frame_id, child)
        for given in (data, memoryview(data)):
            _assert_same_odometry(cdr.odometry_from_cdr(given), TYPESTORE.deserialize_cdr(data, ODOMETRY))


def test_odometry_from_cdr_keeps_nan_and_signed_zero():
    v = np.zeros(85)
    v[[0, 44, 49]] = math.nan
    v[[1, 50]] = -0.0
    data = _odometry_bytes(np.random.default_rng(3), "odom", "base_link", v)
    got = cdr.odometry_from_cdr(data)
    assert math.isnan(got.pose.pose.position.x) and math.copysign(1.0, got.pose.pose.position.y) == -1.0
    assert math.isnan(got.twist.covariance[0]) and math.copysign(1.0, got.twist.covariance[1]) == -1.0
    _assert_same_odometry(got, TYPESTORE.deserialize_cdr(data, ODOMETRY))


def test_odometry_from_cdr_leaves_what_it_does_not_read_to_rosbags():
    data = _odometry_bytes(np.random.default_rng(4), "odom", "base_link")
    refused = {"truncated": data[:-8], **malformed(data, b"odom")}
    for what, bad in refused.items():
        assert cdr.odometry_from_cdr(data) is not None  # each judged after a good one of its strings
        assert cdr.odometry_from_cdr(bad) is None, what
        if what not in ("big-endian CDR",):  # rosbags reads big-endian CDR (as garbage here)
            with pytest.raises(SerdeError):
                TYPESTORE.deserialize_cdr(bad, ODOMETRY)


def _numpy_wheel_reading(msg, unmeasured: float) -> acv.VelocityReading:
    """The wheel conversion as numpy formulates it (its form before the plain-float selection)."""
    v = np.array([msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z], dtype=float)
    c = np.asarray(msg.twist.covariance, dtype=float).reshape(-1)
    block = None
    if c.size == 36:
        block = c.reshape(6, 6)[:3, :3]
        block = None if not np.count_nonzero(block) else 0.5 * (block + block.T)
    axes: tuple[int, ...] = (0, 1, 2)
    if block is not None:
        axes = tuple(int(i) for i in np.flatnonzero(~(np.diag(block) > unmeasured)))
        block = block[np.ix_(axes, axes)]
    return acv.VelocityReading(cv.stamp_to_nanoseconds(msg.header.stamp), str(msg.child_frame_id),
                               v[list(axes)], block, axes, None if axes else "unmeasured")


def _twist_covariances() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(5)
    cases = {"unknown (zeros)": np.zeros(36), "signed zeros only": -np.zeros(36)}
    forward = np.zeros(36)
    forward[[0, 7, 14]] = (0.0256, 1e6, 1e6)
    cases["forward speed only"] = forward
    full = np.abs(rng.standard_normal(36))
    cases["asymmetric, all measured"] = full
    nan = full.copy()
    nan[7] = math.nan
    cases["NaN variance"] = nan
    negative = full.copy()
    negative[14] = -1.0
    cases["negative variance"] = negative
    cases["nothing measured"] = np.full(36, 1e7)
    off = np.zeros(36)
    off[[1, 6, 12]] = (0.3, -0.0, 1e-300)
    cases["off-diagonal only"] = off
    return cases


@pytest.mark.parametrize("case", list(_twist_covariances()))
def test_wheel_reading_equals_numpy_formulation(case):
    covariance = _twist_covariances()[case]
    v = np.random.default_rng(6).standard_normal(85)
    v[49:85] = covariance
    data = _odometry_bytes(np.random.default_rng(7), "odom", "base_link", v)
    for msg in (TYPESTORE.deserialize_cdr(data, ODOMETRY), cdr.odometry_from_cdr(data)):
        got, want = acv.wheel_reading_from_msg(msg, 1000.0), _numpy_wheel_reading(msg, 1000.0)
        assert ((got.stamp_ns, got.frame_id, got.axes, got.refusal)
                == (want.stamp_ns, want.frame_id, want.axes, want.refusal))
        np.testing.assert_array_equal(got.v_m_s, want.v_m_s)
        assert got.v_m_s.dtype == want.v_m_s.dtype and got.v_m_s.shape == want.v_m_s.shape
        assert (got.covariance is None) == (want.covariance is None)
        if want.covariance is not None:
            assert got.covariance.shape == want.covariance.shape and got.covariance.dtype == np.float64
            np.testing.assert_array_equal(got.covariance, want.covariance)
            assert np.signbit(got.covariance).tolist() == np.signbit(want.covariance).tolist()


def test_wheel_reading_of_a_malformed_covariance_measures_every_axis():
    msg = TYPESTORE.deserialize_cdr(_odometry_bytes(np.random.default_rng(8), "odom", "base_link"), ODOMETRY)
    msg.twist.covariance = np.ones(35)  # what a malformed bag's message may hold: it states nothing
    got = acv.wheel_reading_from_msg(msg, 1000.0)
    assert got.axes == (0, 1, 2) and got.covariance is None and got.refusal is None


@pytest.mark.parametrize(("covariance", "speed", "refusal"), [
    (np.zeros(36), 1e6, "out_of_range"), (np.eye(6).ravel(), -3001.0, "out_of_range"),
    (np.eye(6).ravel(), 2999.0, None), (np.eye(6).ravel(), math.nan, None)])
def test_wheel_reading_past_any_wheels_speed_is_refused_before_the_core(covariance, speed, refusal):
    """A twist component past WHEEL_SPEED_MAX_M_S is ``out_of_range`` here, as the core judges it, so
    the core never counts it; a NaN is the core's to refuse (``non_finite``)."""
    msg = TYPESTORE.deserialize_cdr(_odometry_bytes(np.random.default_rng(8), "odom", "base_link"), ODOMETRY)
    msg.twist.covariance = covariance
    msg.twist.twist.linear.y = speed
    assert acv.wheel_reading_from_msg(msg, 1000.0).refusal == refusal


def test_error_differences_equal_numpy():
    rng = np.random.default_rng(9)
    v = rng.standard_normal(85) * 10.0 ** rng.integers(-300, 300, 85)
    est = cv.OdometryFields(position=tuple(v[0:3].tolist()), orientation=(0.0, 0.0, 0.0, 1.0),
                            pose_covariance=tuple(v[7:43]), linear=tuple(v[43:46].tolist()),
                            angular=tuple(v[46:49].tolist()), twist_covariance=tuple(v[49:85]))
    p, w = rng.standard_normal(3) * 1e5, np.array([math.nan, -0.0, 1e-310])
    got = error_fields(est, (p, None, None, w))
    np.testing.assert_array_equal(got.position, np.array(est.position) - p)
    np.testing.assert_array_equal(got.angular, np.array(est.angular) - w)
    assert all(type(x) is float for x in got.position + got.angular)
    assert all(math.isnan(x) for x in got.linear + got.orientation)


def test_direct_mcap_write_writes_rosbags_bytes(tmp_path):
    """The same messages (several topics, times out of order, over three chunks of 1 MiB) through
    rosbags' ``Writer.write`` and through the direct write: the same .mcap and metadata bytes."""
    rng = np.random.default_rng(10)
    messages = [(int(rng.integers(3)), int(t),
                 bytes(rng.integers(0, 256, int(rng.integers(1, 2000)), np.uint8)))
                for t in rng.integers(1, 2**62, 3000)]
    files = []
    for direct in (True, False):
        (tmp_path / str(direct)).mkdir()
        out = OutputBag(tmp_path / str(direct) / "bag", "mcap")  # one name: the metadata holds it
        assert out._write != out._writer.write  # the direct write, for this rosbags
        if not direct:
            out._write = out._writer.write
        connections = [out.add_topic(f"/topic{i}", ODOMETRY_TYPE) for i in range(3)]
        for k, t, data in messages:
            out.write_raw(connections[k], t, data)
        out.commit()
        files.append([(p.name, p.read_bytes()) for p in sorted(out.path.iterdir())])
    assert [name for name, _ in files[0]] == ["bag.mcap", "metadata.yaml"]
    assert files[0] == files[1]


def test_output_bag_refuses_a_foreign_connection(tmp_path):
    one, other = OutputBag(tmp_path / "one", "mcap"), OutputBag(tmp_path / "other", "mcap")
    foreign = other.add_topic("/x", ODOMETRY_TYPE)
    one.add_topic("/x", ODOMETRY_TYPE)
    with pytest.raises(BagError, match="not a topic of this bag"):
        one.write_raw(foreign, 1, b"\x00\x01\x00\x00")
    one.abort()
    other.abort()


def test_path_length_equals_numpy_norms():
    """The summary's path length in Python floats against ``np.linalg.norm`` of each step's
    difference, summed in order, over positions from 1e-3 to 1e7 m. A tolerance, not bit for bit:
    numpy's norm of a 3-vector is BLAS's dot, whose kernel (chosen by CPU at run time) may fuse a
    multiply-add and round each step's length 1 ulp otherwise; 3000 such steps stay inside 1e-12."""
    rng = np.random.default_rng(11)
    positions = rng.standard_normal((3000, 3)) * 10.0 ** rng.integers(-3, 8, (3000, 1))
    summary = Summary("in", "mcap", "out", "mcap", "/imu")
    want = 0.0
    for k, p in enumerate(positions.tolist()):
        summary.count_published(cv.OdometryFields(position=tuple(p), orientation=(0.0, 0.0, 0.0, 1.0),
                                                  pose_covariance=(0.0,) * 36, linear=(0.0,) * 3,
                                                  angular=(0.0,) * 3, twist_covariance=(0.0,) * 36))
        if k:
            want += float(np.linalg.norm(positions[k] - positions[k - 1]))
    assert summary.published == 3000 and summary.path_length_m == pytest.approx(want, rel=1e-12, abs=0)


def test_truth_interpolation_takes_the_nearer_quaternion_as_at_each_call():
    """The truth track's far ends made once (``_after``) against the sign decided at each
    interpolation, as before: the same samples bit for bit, across intervals whose quaternions
    flip sign (``q`` and ``-q``) and ones that do not."""
    rng = np.random.default_rng(12)
    n = 200
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[::3] *= -1.0
    t_ns = np.cumsum(rng.integers(1, 50_000_000, n)).astype(np.int64)
    track = TruthTrack(t_ns, rng.standard_normal((n, 3)), q, rng.standard_normal((n, 3)),
                       rng.standard_normal((n, 3)))
    rows = np.concatenate((track.position, track.q, track.linear, track.angular), axis=-1)
    flips = 0
    for t in rng.integers(int(t_ns[0]) + 1, int(t_ns[-1]), 2000).tolist():
        k = int(np.searchsorted(t_ns, t))
        if t_ns[k] == t:
            continue
        after = rows[k]
        if np.dot(q[k - 1], q[k]) < 0.0:
            after, flips = after * np.array([1.0] * 3 + [-1.0] * 4 + [1.0] * 6), flips + 1
        a = (t - int(t_ns[k - 1])) / (int(t_ns[k]) - int(t_ns[k - 1]))
        row = (1.0 - a) * rows[k - 1] + a * after
        got = track.at(t, 10**9)
        for g, w in zip(got, (row[0:3], quat.normalize(row[3:7]), row[7:10], row[10:13]), strict=True):
            np.testing.assert_array_equal(g, w)
    assert 300 < flips < 1700  # both kinds of interval were met


def test_the_far_ends_are_decided_per_interval_as_np_dot_decides_them():
    """``_after``'s signs, decided for every interval at once, are the loop's over
    ``np.dot(q[k-1], q[k]) < 0`` (written out here), bit for bit: random quaternions with every
    third one negated, pairs at exactly 90 degrees in 4-D (a dot of exactly 0: not flipped) and
    pairs a rounding from it (products that nearly cancel)."""
    rng = np.random.default_rng(13)
    q = rng.standard_normal((3000, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[::3] *= -1.0
    q[1000:1010] = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]] * 5  # dots exactly 0
    tiny = rng.standard_normal((500, 4)) * 1e-17
    q[2000:3000:2] = q[1999:2999:2] @ np.array([[0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 0, -1], [0, 0, 1, 0]])
    q[2000:3000:2] += tiny  # orthogonal to the one before, but for a rounding of either sign
    n = len(q)
    track = TruthTrack(np.arange(n, dtype=np.int64) * 10_000_000, rng.standard_normal((n, 3)), q,
                       rng.standard_normal((n, 3)), rng.standard_normal((n, 3)))
    want = np.concatenate((track.position, q, track.linear, track.angular), axis=-1)
    for k in range(1, n):
        if np.dot(q[k - 1], q[k]) < 0.0:
            want[k] *= np.array([1.0] * 3 + [-1.0] * 4 + [1.0] * 6)
    np.testing.assert_array_equal(track._after, want)
    signs = [np.dot(q[k - 1], q[k]) < 0.0 for k in range(2000, 3000, 2)]
    assert 20 < sum(signs) < 480  # the near-orthogonal pairs fell on both sides (72 negative here)
