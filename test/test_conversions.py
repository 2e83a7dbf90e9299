"""sins_ukf_ros.conversions: stamps, REP 145 Imu input, REP 103 Odometry and NavSatFix output.

Runs against rclpy messages and rosbags' message dataclasses alike (no ROS graph needed).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import Imu, NavSatFix

from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.state import STATE_SIZES
from sins_ukf_ros import cdr
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.params import filter_parameters

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def _rosbags(msgtype: str, **fields):
    return TYPESTORE.types[msgtype](**fields)


def _bag_header(sec: int = 0, nanosec: int = 0, frame_id: str = ""):
    stamp = _rosbags("builtin_interfaces/msg/Time", sec=sec, nanosec=nanosec)
    return _rosbags("std_msgs/msg/Header", stamp=stamp, frame_id=frame_id)


def _bag_vector(x=0.0, y=0.0, z=0.0):
    return _rosbags("geometry_msgs/msg/Vector3", x=x, y=y, z=z)


def _bag_imu(accel=(0.0, 0.0, 9.8), gyro=(0.0, 0.0, 0.0), accel_cov=None, gyro_cov=None, sec=5, nanosec=7):
    return _rosbags(
        "sensor_msgs/msg/Imu", header=_bag_header(sec, nanosec, "imu_link"),
        orientation=_rosbags("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=np.zeros(9), angular_velocity=_bag_vector(*gyro),
        angular_velocity_covariance=np.zeros(9) if gyro_cov is None else np.asarray(gyro_cov, dtype=float),
        linear_acceleration=_bag_vector(*accel),
        linear_acceleration_covariance=(np.zeros(9) if accel_cov is None
                                        else np.asarray(accel_cov, dtype=float)),
    )


def _bag_odometry():
    point = _rosbags("geometry_msgs/msg/Point", x=0.0, y=0.0, z=0.0)
    orientation = _rosbags("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=0.0, w=1.0)
    pose = _rosbags("geometry_msgs/msg/PoseWithCovariance",
                    pose=_rosbags("geometry_msgs/msg/Pose", position=point, orientation=orientation),
                    covariance=np.zeros(36))
    twist = _rosbags("geometry_msgs/msg/TwistWithCovariance",
                     twist=_rosbags("geometry_msgs/msg/Twist", linear=_bag_vector(), angular=_bag_vector()),
                     covariance=np.zeros(36))
    return _rosbags("nav_msgs/msg/Odometry", header=_bag_header(), child_frame_id="", pose=pose, twist=twist)


def _solution(yaw_deg: float = 0.0, states: int = 16):
    config = EstimatorConfig(**filter_parameters(states), initial_rpy_deg=[0.0, 0.0, yaw_deg],
                             initial_velocity_enu_m_s=[1.0, 2.0, 0.0])
    estimator = Estimator(config)
    for k in range(20):
        estimator.step(0.01 * k, [0.0, 0.0, 9.81], [0.0, 0.0, 0.0])
    return estimator.solution()


# --- stamps --------------------------------------------------------------------------------------
@pytest.mark.parametrize(("t", "expected"), [
    (0.0, (0, 0)), (1.5, (1, 500_000_000)), (1.9999999999, (2, 0)), (-0.25, (-1, 750_000_000)),
    (1_700_000_000.123456789, (1_700_000_000, 123456716)),
])
def test_seconds_to_stamp(t, expected):
    sec, nanosec = cv.seconds_to_stamp(t)
    assert 0 <= nanosec < 1_000_000_000
    assert sec == expected[0]
    assert abs(nanosec - expected[1]) <= 300  # float64 resolution at 1.7e9 s is ~240 ns


def test_stamp_round_trip_and_non_finite():
    stamp = SimpleNamespace(sec=12, nanosec=345_678_901)
    assert cv.stamp_to_nanoseconds(stamp) == 12_345_678_901
    assert cv.stamp_to_seconds(stamp) == pytest.approx(12.345678901, abs=1e-12)
    assert cv.seconds_to_stamp(cv.stamp_to_seconds(stamp)) == (12, 345_678_901)
    assert cv.nanoseconds_to_stamp(12_345_678_901) == (12, 345_678_901)
    with pytest.raises(ValueError):
        cv.seconds_to_stamp(math.nan)


def test_quaternion_order_is_swapped_only_here():
    q = quat.from_rpy(0.0, 0.0, math.pi / 2)  # scalar first
    x, y, z, w = cv.quaternion_to_xyzw(q)
    assert (x, y) == (0.0, 0.0)
    assert z == pytest.approx(math.sin(math.pi / 4)) and w == pytest.approx(math.cos(math.pi / 4))
    np.testing.assert_allclose(cv.quaternion_from_xyzw(x, y, z, w), q)


# --- Imu in (REP 145) -----------------------------------------------------------------------------
def test_covariance_status():
    assert cv.covariance_status([-1.0] + [0.0] * 8) == cv.COVARIANCE_ABSENT
    assert cv.covariance_status([0.0] * 9) == cv.COVARIANCE_UNKNOWN
    assert cv.covariance_status(cv.imu_covariance(0.1)) == cv.COVARIANCE_GIVEN


@pytest.mark.parametrize("flavour", ["rclpy", "rosbags"])
def test_imu_reading_values_stamp_frame(flavour):
    accel, gyro = (0.1, -0.2, 9.8), (0.01, 0.02, -0.03)
    if flavour == "rclpy":
        msg = cv.fill_imu(Imu(), accel, gyro, 5, 7, "imu_link")
        msg.orientation.x = math.nan  # ignored
    else:
        msg = _bag_imu(accel, gyro)
    reading = cv.imu_reading_from_msg(msg, use_message_covariance=True)
    np.testing.assert_array_equal(reading.accel_b, accel)
    np.testing.assert_array_equal(reading.gyro_b, gyro)
    assert reading.stamp_ns == 5_000_000_007
    assert reading.t == pytest.approx(5.000000007, abs=1e-12)
    assert reading.frame_id == "imu_link"
    assert reading.r is None  # all-zero covariances: unknown, configured noise
    assert reading.absent == ()


def test_imu_message_covariance_used_only_when_asked():
    msg = cv.fill_imu(Imu(), (0, 0, 9.8), (0, 0, 0), 1, 0, "imu_link",
                      cv.imu_covariance([0.1, 0.2, 0.3]), cv.imu_covariance(0.01))
    assert cv.imu_reading_from_msg(msg, use_message_covariance=False).r is None
    r = cv.imu_reading_from_msg(msg, use_message_covariance=True).r
    np.testing.assert_allclose(np.diag(r), [0.01, 0.04, 0.09, 1e-4, 1e-4, 1e-4])
    assert np.count_nonzero(r - np.diag(np.diag(r))) == 0


def test_imu_one_unknown_block_filled_from_configured_noise():
    msg = _bag_imu(accel_cov=cv.imu_covariance(0.1))
    assert cv.imu_reading_from_msg(msg, True).r is None  # no default given: configured noise for all
    r = cv.imu_reading_from_msg(msg, True, accel_noise_std_m_s2=0.5, gyro_noise_std_rad_s=0.02).r
    np.testing.assert_allclose(np.diag(r), [0.01] * 3 + [4e-4] * 3)


def test_imu_absent_field_reported():
    msg = _bag_imu(gyro_cov=[-1.0] + [0.0] * 8)
    reading = cv.imu_reading_from_msg(msg, True)
    assert reading.absent == (cv.GYRO_FIELD,)
    assert reading.r is None
    # each field on its own and both, in the message's order
    assert cv.imu_reading_from_msg(_bag_imu(accel_cov=[-1.0] + [0.0] * 8)).absent == (cv.ACCEL_FIELD,)
    both = _bag_imu(accel_cov=[-1.0] + [0.0] * 8, gyro_cov=[-1.0] + [0.0] * 8)
    assert cv.imu_reading_from_msg(both).absent == (cv.ACCEL_FIELD, cv.GYRO_FIELD)


def test_fill_imu_marks_orientation_absent():
    msg = cv.fill_imu(Imu(), (1, 2, 3), (4, 5, 6), 3, 4, "imu_link", cv.imu_covariance(0.2))
    assert msg.orientation_covariance[0] == -1.0
    assert msg.linear_acceleration_covariance[0] == pytest.approx(0.04)
    assert not np.any(msg.angular_velocity_covariance)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (3, 4, "imu_link")


# --- Odometry out (REP 103) ---------------------------------------------------------------------
def test_odometry_fields_name_what_is_not_finite():
    solution = SimpleNamespace(p_n=np.zeros(3), q_nb=np.array([1.0, 0, 0, 0]),
                               v_b=np.array([0.0, math.inf, 0]), w_eb_b=np.zeros(3), cov_pose_n=np.eye(6),
                               cov_twist_b=np.eye(6))
    with pytest.raises(ValueError, match="linear velocity"):
        cv.odometry_fields(solution)
    solution.v_b, solution.q_nb = np.zeros(3), np.zeros(4)
    with pytest.raises(ValueError, match="orientation"):
        cv.odometry_fields(solution)
    solution.q_nb, solution.cov_pose_n = np.array([1.0, 0, 0, 0]), np.full((6, 6), math.nan)
    with pytest.raises(ValueError, match="pose covariance"):
        cv.odometry_fields(solution)
    # a quaternion with huge components is still a rotation (hypot does not overflow)
    solution.cov_pose_n, solution.q_nb = np.eye(6), np.array([0.0, 0.0, 0.0, 1.3e300])
    assert cv.odometry_fields(solution).orientation == (0.0, 0.0, 1.0, 0.0)
    # regression (nightly fuzz): components whose norm overflows gave the zero quaternion
    solution.q_nb = np.array([0.0, 0.0, 1.2711610061536462e308, 1.2711610061536464e308])
    np.testing.assert_allclose(cv.odometry_fields(solution).orientation, [0.0, 0.7071067811865475,
                                                                          0.7071067811865476, 0.0])


@pytest.mark.parametrize("states", STATE_SIZES)
def test_odometry_fields_from_estimator_solution(states):
    solution = _solution(yaw_deg=90.0, states=states)
    fields = cv.odometry_fields(solution)
    np.testing.assert_allclose(fields.position, solution.p_n)
    assert fields.orientation[2] == pytest.approx(math.sin(math.pi / 4), abs=1e-3)
    assert fields.orientation[3] == pytest.approx(math.cos(math.pi / 4), abs=1e-3)
    np.testing.assert_allclose(fields.linear, solution.v_b)
    np.testing.assert_allclose(fields.angular, solution.w_eb_b)
    for cov in (fields.pose_covariance, fields.twist_covariance):
        c = np.array(cov).reshape(6, 6)
        assert np.isfinite(c).all()
        np.testing.assert_array_equal(c, c.T)
        assert np.linalg.eigvalsh(c).min() >= -1e-12 * np.abs(c).max()
    pose = np.array(fields.pose_covariance).reshape(6, 6)
    np.testing.assert_allclose(pose, solution.cov_pose_n, atol=1e-15)


def test_odometry_covariance_rep103_order():
    """Row-major 6x6 over (x, y, z, rot X, rot Y, rot Z): element [i*6+i] is variance i."""
    diag = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    cov = np.diag(diag)
    cov[0, 5] = cov[5, 0] = 0.5  # x with rotation about Z
    solution = SimpleNamespace(p_n=np.zeros(3), q_nb=np.array([1.0, 0, 0, 0]), v_b=np.zeros(3),
                               w_eb_b=np.zeros(3), cov_pose_n=cov, cov_twist_b=np.diag(diag[::-1]))
    msg = cv.fill_odometry(Odometry(), cv.odometry_fields(solution), 1, 2, "odom", "base_link")
    for i in range(6):
        assert msg.pose.covariance[7 * i] == diag[i]
        assert msg.twist.covariance[7 * i] == diag[5 - i]
    assert msg.pose.covariance[5] == 0.5 and msg.pose.covariance[30] == 0.5
    assert msg.pose.pose.orientation.w == 1.0


def test_odometry_fields_refuse_non_finite():
    solution = SimpleNamespace(p_n=np.array([0.0, math.nan, 0.0]), q_nb=np.array([1.0, 0, 0, 0]),
                               v_b=np.zeros(3), w_eb_b=np.zeros(3), cov_pose_n=np.eye(6),
                               cov_twist_b=np.eye(6))
    with pytest.raises(ValueError):
        cv.odometry_fields(solution)
    solution.p_n = np.zeros(3)
    solution.cov_twist_b = np.full((6, 6), math.inf)
    with pytest.raises(ValueError):
        cv.odometry_fields(solution)


@pytest.mark.parametrize("flavour", ["rclpy", "rosbags"])
def test_fill_odometry_both_message_flavours(flavour):
    solution = _solution(yaw_deg=30.0)
    fields = cv.odometry_fields(solution)
    msg = Odometry() if flavour == "rclpy" else _bag_odometry()
    cv.fill_odometry(msg, fields, 17, 123, "odom", "base_link")
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (17, 123)
    assert (msg.header.frame_id, msg.child_frame_id) == ("odom", "base_link")
    assert msg.pose.pose.position.x == fields.position[0]
    assert msg.pose.pose.orientation.z == fields.orientation[2]
    assert msg.twist.twist.linear.y == fields.linear[1]
    np.testing.assert_array_equal(np.asarray(msg.pose.covariance), fields.pose_covariance)
    np.testing.assert_array_equal(np.asarray(msg.twist.covariance), fields.twist_covariance)
    back = cv.odometry_from_msg(msg)
    np.testing.assert_allclose(back["q"], solution.q_nb, atol=1e-15)
    assert back["stamp_ns"] == 17_000_000_123


def test_odometry_fields_ecef():
    solution = _solution(yaw_deg=10.0, states=28)
    fields = cv.odometry_fields(solution, frame="ecef")
    np.testing.assert_allclose(fields.position, solution.r_e)
    q = cv.quaternion_from_xyzw(*fields.orientation)
    np.testing.assert_allclose(q, solution.q_eb / np.linalg.norm(solution.q_eb), atol=1e-15)
    pose = np.array(fields.pose_covariance).reshape(6, 6)
    np.testing.assert_allclose(pose[:3, :3], solution.cov_r_e, rtol=1e-12)
    np.testing.assert_allclose(pose[3:, 3:], solution.cov_theta_e, rtol=1e-9, atol=1e-18)
    with pytest.raises(ValueError):
        cv.odometry_fields(solution, frame="ned")


def test_truth_odometry_fields():
    fields = cv.truth_odometry_fields([1, 2, 3], quat.from_rpy(0.1, 0.2, 0.3), [4, 5, 6], [0, 0, 0.1])
    assert fields.position == (1.0, 2.0, 3.0)
    assert not any(fields.pose_covariance)


# --- NavSatFix out -------------------------------------------------------------------------------
def test_navsatfix_fields():
    solution = _solution()
    fields = cv.navsatfix_fields(solution)
    config = EstimatorConfig()
    assert fields.latitude_deg == pytest.approx(math.degrees(solution.lla[0]), abs=1e-12)
    assert fields.longitude_deg == pytest.approx(math.degrees(solution.lla[1]), abs=1e-12)
    assert fields.latitude_deg == pytest.approx(config.initial_latitude_deg, abs=1e-4)  # moved < 1 m
    assert fields.altitude_m == pytest.approx(solution.lla[2])
    cov = np.array(fields.position_covariance).reshape(3, 3)
    # Near the origin, ENU at the position is the ENU frame of the pose covariance.
    np.testing.assert_allclose(cov, solution.cov_pose_n[:3, :3], rtol=1e-6, atol=1e-12)
    msg = cv.fill_navsatfix(NavSatFix(), fields, 3, 4, "base_link")
    assert msg.position_covariance_type == NavSatFix.COVARIANCE_TYPE_KNOWN
    assert msg.status.status == msg.status.STATUS_FIX
    assert msg.latitude == fields.latitude_deg and msg.header.frame_id == "base_link"


# --- serialised messages --------------------------------------------------------------------------
def _random_imu(rng, frame_id: str) -> Imu:
    msg = Imu()
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(rng.integers(0, 2**31)), int(rng.integers(0, 10**9))
    msg.header.frame_id = frame_id
    v = rng.standard_normal(37)
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = v[0:4]
    msg.orientation_covariance = v[4:13]
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = v[13:16]
    msg.angular_velocity_covariance = v[16:25]
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = v[25:28]
    msg.linear_acceleration_covariance = v[28:37]
    return msg


# every frame_id length modulo 8: each padding before the first double
FRAME_IDS = ["", "a", "ab", "imu", "imu_", "imu_l", "imu_li", "imu_lin", "imu_link", "ünïcode_ø"]


@pytest.mark.parametrize("frame_id", FRAME_IDS)
def test_imu_read_from_cdr_equals_the_deserialised_message(frame_id):
    from rclpy.serialization import serialize_message

    rng = np.random.default_rng(len(frame_id))
    msg = _random_imu(rng, frame_id)
    data = serialize_message(msg)
    for use_covariance in (False, True):
        expected = cv.imu_reading_from_msg(msg, use_covariance, 0.1, 0.01)
        got = cdr.imu_reading_from_cdr(data, use_covariance, 0.1, 0.01)
        assert ((got.stamp_ns, got.frame_id, got.absent)
                == (expected.stamp_ns, expected.frame_id, expected.absent))
        np.testing.assert_array_equal(got.accel_b, expected.accel_b)
        np.testing.assert_array_equal(got.gyro_b, expected.gyro_b)
        assert (got.r is None) == (expected.r is None) == (not use_covariance)
        if use_covariance:
            np.testing.assert_array_equal(got.r, expected.r)
    # the same bytes through rosbags' own deserialiser (what a bag holds)
    bag_msg = TYPESTORE.deserialize_cdr(data, "sensor_msgs/msg/Imu")
    np.testing.assert_array_equal(cv.imu_reading_from_msg(bag_msg).accel_b, got.accel_b)


COVARIANCE_CASES = {
    "absent": ([-1.0] + [0.0] * 8, cv.COVARIANCE_ABSENT),
    "absent with values": ([-1.0] + [0.5] * 8, cv.COVARIANCE_ABSENT),
    "unknown": ([0.0] * 9, cv.COVARIANCE_UNKNOWN),
    "unknown, signed zeros": ([-0.0, 0.0, -0.0] * 3, cv.COVARIANCE_UNKNOWN),
    "given": ([0.0] * 8 + [1e-300], cv.COVARIANCE_GIVEN),
    "given by a NaN": ([0.0] * 4 + [math.nan] + [0.0] * 4, cv.COVARIANCE_GIVEN),
    "NaN first": ([math.nan] + [0.0] * 8, cv.COVARIANCE_GIVEN),
    "given by an infinity": ([-math.inf] + [0.0] * 8, cv.COVARIANCE_GIVEN),
    "minus one elsewhere": ([0.0, -1.0] + [0.0] * 7, cv.COVARIANCE_GIVEN)}
"""9 covariance values and their REP 145 status (absent: element 0 at -1; unknown: all zero)."""


@pytest.mark.parametrize("accel_case", sorted(COVARIANCE_CASES))
def test_imu_covariance_statuses_from_cdr_equal_the_message_path(accel_case):
    """The CDR path judges the covariances on Python floats where they are not used (the default):
    every status (-1 first, signed zeros, NaN, infinities) as the table says and as the message
    path's, the absent fields likewise, each accelerometer covariance beside every gyro one."""
    from rclpy.serialization import serialize_message

    msg = _random_imu(np.random.default_rng(7), "imu_link")
    accel, accel_status = COVARIANCE_CASES[accel_case]
    for gyro, gyro_status in COVARIANCE_CASES.values():
        msg.linear_acceleration_covariance, msg.angular_velocity_covariance = np.array(accel), np.array(gyro)
        expected = cv.imu_reading_from_msg(msg)
        got = cdr.imu_reading_from_cdr(serialize_message(msg))
        absent = tuple(name for name, status in ((cv.ACCEL_FIELD, accel_status), (cv.GYRO_FIELD, gyro_status))
                       if status == cv.COVARIANCE_ABSENT)
        for reading in (got, expected):
            statuses = (reading.accel_covariance_status, reading.gyro_covariance_status)
            assert statuses == (accel_status, gyro_status)
            assert reading.absent == absent
        assert got.r is None and got.orientation is None
        np.testing.assert_array_equal(got.accel_b, expected.accel_b)
        np.testing.assert_array_equal(got.gyro_b, expected.gyro_b)


def test_imu_from_cdr_leaves_what_it_does_not_read_to_a_library():
    from rclpy.serialization import serialize_message

    data = serialize_message(_random_imu(np.random.default_rng(1), "imu_link"))
    assert cdr.imu_reading_from_cdr(data[:-8]) is None  # truncated
    assert cdr.imu_reading_from_cdr(b"\x00\x00" + data[2:]) is None  # big-endian CDR
    assert cdr.imu_reading_from_cdr(b"") is None


def _random_odometry_fields(seed: int) -> tuple[np.ndarray, cv.OdometryFields]:
    """85 standard-normal numbers and the odometry fields filled from them in order (position,
    orientation, pose covariance, linear and angular velocity, twist covariance)."""
    v = np.random.default_rng(seed).standard_normal(85)
    return v, cv.OdometryFields(position=tuple(v[0:3]), orientation=tuple(v[3:7]),
                                pose_covariance=tuple(v[7:43]), linear=tuple(v[43:46]),
                                angular=tuple(v[46:49]), twist_covariance=tuple(v[49:85]))


@pytest.mark.parametrize("frame_id", FRAME_IDS)
def test_odometry_cdr_deserialises_to_the_filled_message(frame_id):
    from rclpy.serialization import deserialize_message, serialize_message

    v, fields = _random_odometry_fields(7)
    child = frame_id[::-1] + "_child"
    data = cdr.odometry_cdr(fields, 1_700_000_000, 123_456_789, frame_id, child)
    filled = cv.fill_odometry(Odometry(), fields, 1_700_000_000, 123_456_789, frame_id, child)
    # the same size and the same message (padding bytes are unspecified: Fast CDR leaves them dirty)
    assert len(data) == len(serialize_message(filled))
    assert deserialize_message(data, Odometry) == filled
    back = TYPESTORE.deserialize_cdr(data, "nav_msgs/msg/Odometry")
    assert (back.header.frame_id, back.child_frame_id) == (frame_id, child)
    assert back.header.stamp.sec == 1_700_000_000
    np.testing.assert_array_equal(back.pose.covariance, v[7:43])
    np.testing.assert_array_equal(back.twist.covariance, v[49:85])


@pytest.mark.parametrize("frame_id", FRAME_IDS)
def test_odometry_position_from_cdr_reads_what_rclpy_serialised(frame_id):
    from rclpy.serialization import serialize_message

    v, fields = _random_odometry_fields(8)
    child = frame_id + "_c" * len(frame_id)  # the second string's length moves the doubles' alignment
    filled = cv.fill_odometry(Odometry(), fields, 1_700_000_000, 123_456_789, frame_id, child)
    data = serialize_message(filled)
    stamp_ns, position, variances = cdr.odometry_position_from_cdr(data)
    assert stamp_ns == 1_700_000_000_123_456_789
    assert position == tuple(v[0:3])
    assert variances == (v[7], v[7 + 7], v[7 + 14])  # the 6x6's diagonal, x y z
    assert cdr.odometry_position_from_cdr(data[:-8]) is None  # truncated
    assert cdr.odometry_position_from_cdr(b"\x00\x00" + data[2:]) is None  # big-endian CDR
    assert cdr.odometry_position_from_cdr(b"") is None
