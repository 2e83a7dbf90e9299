"""Aiding messages in: ``sensor_msgs/NavSatFix``, ``geometry_msgs/TwistWithCovarianceStamped`` (a
receiver's ENU velocity) and ``nav_msgs/Odometry`` (wheel odometry) to the core's numbers.

Duck-typed on attribute names like :mod:`sins_ukf_ros.conversions` (rclpy messages and the
dataclasses ``rosbags`` deserialises alike); nothing imports rclpy. Values are not judged here
where the core judges them (NaN, a covariance that is not positive definite: ``Estimator.fuse``
counts those); what only the message's conventions can say is decided here and named as the
reading's ``refusal`` (one of :data:`AIDING_INPUT_REFUSALS`), which the runner counts.

Conventions:

- NavSatFix: latitude and longitude in deg, altitude in m above the WGS84 ellipsoid, the
  position covariance row-major in m^2 in the ENU frame at the fix (the core's convention, taken
  as it is). ``position_covariance_type`` UNKNOWN: no covariance (the core substitutes
  ``gnss_default_std_m`` and counts ``substituted``), whatever the array holds (a ``-1`` in
  element 0 included); DIAGONAL_KNOWN: the diagonal alone; APPROXIMATED and KNOWN: the matrix.
  ``status`` STATUS_NO_FIX (or anything below STATUS_UNKNOWN) is no fix; STATUS_UNKNOWN, the
  message's default that some drivers never set, is taken as robot_localization takes it. A NaN
  altitude (NavSatFix's "no altitude") makes the fix non-finite for the core, which has no
  horizontal-only fix: refused and counted there, as robot_localization's navsat_transform
  refuses it.
- TwistWithCovarianceStamped from a receiver: ``twist.linear`` the antenna's velocity in ENU,
  m/s; the covariance's linear block (m/s)^2, all zeros meaning none was given.
- Odometry from the wheels: ``twist.twist.linear`` the velocity of ``child_frame_id``'s origin in
  its own axes, m/s (REP 103 FLU), with the linear block of ``twist.covariance`` ((m/s)^2). A
  component whose variance exceeds the ``unmeasured`` threshold is not measured (the drivers'
  convention: 1e6 or more where a wheel odometer says nothing, as for the lateral and vertical
  velocity of a differential drive) and is left out; all zeros means the covariance is unknown
  (every component measured, the configured wheel std substituted). The angular twist is not used.
- Imu ``orientation`` (REP 145), with ``use_imu_orientation``: the IMU axes' attitude in a local
  ENU frame (``x, y, z, w``), its covariance about the fixed axes (rad^2, row-major; element 8 the
  yaw's), element 0 of -1 meaning no orientation. An AHRS's yaw is fused as base_link's heading,
  plus ``imu_yaw_offset_deg`` (for a yaw that is not zero facing East). A zero quaternion (the
  field's default, a driver that never fills it) is no orientation; one whose norm is off by more
  than :data:`QUATERNION_NORM_TOLERANCE` is not a rotation; anything between is normalised
  (drivers publish float32-rounded quaternions); a yaw variance beyond
  :data:`UNMEASURED_YAW_VARIANCE_RAD2` is an unmeasured yaw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sins_ukf_core.validation import geodetic_refusal, speed_refusal

from .conversions import COVARIANCE_ABSENT, covariance_status, quaternion_from_xyzw, stamp_to_nanoseconds

AIDING_INPUT_REFUSALS = ("zero_stamp", "stale_stamp", "no_fix", "out_of_range", "bad_covariance_type",
                         "unexpected_frame", "unmeasured", "no_orientation", "not_a_rotation")
"""Reasons an aiding message is refused before the core (nothing changes): a zero stamp, one at or
before its sensor's last, a NavSatFix without a fix, a latitude, longitude or altitude outside the
Earth's or an odometry twist past any wheel's (``out_of_range``), a covariance type NavSatFix does
not define, an odometry twist in a frame that is not the odometer's, one that measures no component
(an odometry twist, an orientation's yaw), an Imu without an orientation, an orientation quaternion
that is not of unit norm."""
QUATERNION_NORM_TOLERANCE = 0.01
"""An Imu orientation whose quaternion's norm is off 1 by more than this is ``not_a_rotation``."""
UNMEASURED_YAW_VARIANCE_RAD2 = math.pi**2
"""An Imu orientation whose yaw variance exceeds this (a std beyond 180 deg) measures no yaw:
``unmeasured`` (drivers of IMUs without a magnetometer mark it so, with 1e6 or float32's largest)."""

NAVSAT_STATUS_UNKNOWN = -2
NAVSAT_STATUS_NO_FIX = -1
COVARIANCE_TYPE_UNKNOWN = 0
COVARIANCE_TYPE_APPROXIMATED = 1
COVARIANCE_TYPE_DIAGONAL_KNOWN = 2
COVARIANCE_TYPE_KNOWN = 3
"""``sensor_msgs/NavSatStatus`` and ``sensor_msgs/NavSatFix`` constants."""


@dataclass
class FixReading:
    """A NavSatFix as the core takes it: geodetic ``lat_rad``, ``lon_rad`` (rad), ``h_m`` (m),
    ``covariance_enu_m2`` (3, 3) ENU at the fix or None (unknown); ``refusal`` why it cannot be
    used, or None."""

    stamp_ns: int
    frame_id: str
    lat_rad: float
    lon_rad: float
    h_m: float
    covariance_enu_m2: np.ndarray | None
    refusal: str | None = None


@dataclass
class VelocityReading:
    """A velocity with its (3, 3) covariance or None (unknown): ENU at the antenna for a receiver
    (``v_m_s`` all three components, ``axes`` (0, 1, 2)), or base_link axes at ``frame_id``'s origin
    for wheel odometry (``v_m_s`` the components ``axes`` that are measured, 0 forward, 1 left, 2 up;
    the covariance of those). ``refusal`` as :class:`FixReading`."""

    stamp_ns: int
    frame_id: str
    v_m_s: np.ndarray
    covariance: np.ndarray | None
    axes: tuple[int, ...] = (0, 1, 2)
    refusal: str | None = None


def std_of_variance(variance: float) -> float:
    """The std of a message's variance; a negative one becomes NaN, which the core refuses as a bad
    covariance rather than this hiding it."""
    return math.sqrt(variance) if variance >= 0 else math.nan


def _vector3(v: Any) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def _linear_rows(covariance: Any) -> list[list[float]] | None:
    """The linear block of a 6x6 row-major twist covariance as three rows of Python floats
    (symmetrised, ``0.5 * (c_ij + c_ji)``: the core reads one triangle), or None where it is all
    zeros (unknown; NaN counts as not zero) or not 36 values (a malformed bag's message, which
    states nothing). Plain floats: the same IEEE sums as numpy's on the 3x3, at a fraction of the
    cost for nine numbers."""
    c = np.asarray(covariance, dtype=float)
    if c.size != 36:
        return None
    values = c.reshape(-1)[:15].tolist()  # rows 0-2 of the first three columns: 0-2, 6-8, 12-14
    (a, b, c_), (d, e, f), (g, h, i) = values[0:3], values[6:9], values[12:15]
    if not (any(values[0:3]) or any(values[6:9]) or any(values[12:15])):  # bool(NaN) is True, of +-0.0 False
        return None
    # c_ij + c_ji, the operands in that order, written out: the same sums as the loops over i, j
    return [[0.5 * (a + a), 0.5 * (b + d), 0.5 * (c_ + g)],
            [0.5 * (d + b), 0.5 * (e + e), 0.5 * (f + h)],
            [0.5 * (g + c_), 0.5 * (h + f), 0.5 * (i + i)]]


def _linear_block(covariance: Any) -> np.ndarray | None:
    """:func:`_linear_rows` as a (3, 3) array."""
    rows = _linear_rows(covariance)
    return None if rows is None else np.array(rows, dtype=float)


def fix_reading_from_msg(msg: Any, height_range_m: tuple[float, float]) -> FixReading:
    """The :class:`FixReading` of a ``sensor_msgs/NavSatFix``-like message (the module docstring).
    A finite latitude beyond +-90 deg, longitude beyond +-180 deg or altitude outside
    ``height_range_m`` (m, ``fix_height_range_m``) is ``out_of_range``, as the core judges it
    (:func:`sins_ukf_core.validation.geodetic_refusal`: a wrong unit or a garbled message would
    otherwise wrap onto some other place on Earth); one that is not finite is left to the core,
    which counts it (``non_finite``)."""
    lat_deg, lon_deg, h_m = float(msg.latitude), float(msg.longitude), float(msg.altitude)
    kind = int(msg.position_covariance_type)
    cov = np.asarray(msg.position_covariance, dtype=float).reshape(-1)
    status = int(msg.status.status)
    refusal = None
    if status == NAVSAT_STATUS_NO_FIX or status < NAVSAT_STATUS_UNKNOWN:
        refusal = "no_fix"
    elif all(map(math.isfinite, (lat_deg, lon_deg, h_m))) and geodetic_refusal(
            math.radians(lat_deg), math.radians(lon_deg), h_m, height_range_m):
        refusal = "out_of_range"
    elif kind not in (COVARIANCE_TYPE_UNKNOWN, COVARIANCE_TYPE_APPROXIMATED, COVARIANCE_TYPE_DIAGONAL_KNOWN,
                      COVARIANCE_TYPE_KNOWN) or (kind != COVARIANCE_TYPE_UNKNOWN and cov.size != 9):
        refusal = "bad_covariance_type"
    covariance = None
    if refusal is None and kind == COVARIANCE_TYPE_DIAGONAL_KNOWN:
        covariance = np.diag(np.diag(cov.reshape(3, 3)))
    elif refusal is None and kind != COVARIANCE_TYPE_UNKNOWN:
        matrix = cov.reshape(3, 3)
        covariance = 0.5 * (matrix + matrix.T)
    return FixReading(stamp_to_nanoseconds(msg.header.stamp), str(msg.header.frame_id), math.radians(lat_deg),
                      math.radians(lon_deg), h_m, covariance, refusal)


def gnss_velocity_reading_from_msg(msg: Any) -> VelocityReading:
    """The :class:`VelocityReading` of a receiver's ``geometry_msgs/TwistWithCovarianceStamped``:
    ``twist.twist.linear`` ENU (m/s), the covariance's linear block or None (all zeros)."""
    return VelocityReading(stamp_to_nanoseconds(msg.header.stamp), str(msg.header.frame_id),
                           _vector3(msg.twist.twist.linear), _linear_block(msg.twist.covariance))


def wheel_reading_from_msg(msg: Any, unmeasured_variance_m2_s2: float) -> VelocityReading:
    """The :class:`VelocityReading` of a wheel odometer's ``nav_msgs/Odometry`` (the module
    docstring): the components whose variance is at most ``unmeasured_variance_m2_s2`` ((m/s)^2),
    or every one where the covariance is unknown (all zeros); ``unmeasured`` where none is left.
    A variance that is NaN or negative counts as measured: the core refuses it as a bad covariance
    rather than this hiding it. A finite component past ``WHEEL_SPEED_MAX_M_S`` is ``out_of_range``,
    by the core's own test (:func:`~sins_ukf_core.validation.speed_refusal`). ``frame_id`` is the
    ``child_frame_id``."""
    linear = msg.twist.twist.linear
    rows = _linear_rows(msg.twist.covariance)
    stamp_ns, frame_id = stamp_to_nanoseconds(msg.header.stamp), str(msg.child_frame_id)
    if rows is None:
        v = _vector3(linear)
        return VelocityReading(stamp_ns, frame_id, v, None, refusal=speed_refusal(v.tolist()))
    # The selection in Python on the block's nine floats and the three components: the
    # conversion in 4.6 against numpy's 10.5 us (CPU time, timeit), for a wheel message at 100 Hz
    # beside a 30 us filter step.
    axes = tuple(i for i in range(3) if not rows[i][i] > unmeasured_variance_m2_s2)
    v = (linear.x, linear.y, linear.z)
    selected = np.array([[rows[i][j] for j in axes] for i in axes], dtype=float).reshape(len(axes), len(axes))
    return VelocityReading(stamp_ns, frame_id, np.array([v[i] for i in axes], dtype=float), selected, axes,
                           speed_refusal([v[i] for i in axes]) if axes else "unmeasured")


@dataclass
class OrientationReading:
    """An Imu's orientation as the core takes it: ``q_n_imu`` the IMU axes' attitude in a local ENU
    frame (Hamilton, scalar first, unit), ``yaw_variance_rad2`` the message's yaw variance or None
    (unknown: the configured heading std), ``refusal`` as :class:`FixReading`."""

    q_n_imu: np.ndarray
    yaw_variance_rad2: float | None
    refusal: str | None = None


def orientation_reading(orientation: np.ndarray) -> OrientationReading:
    """The :class:`OrientationReading` of an Imu's ``orientation`` and its covariance (13 values:
    ``x, y, z, w``, then 9 row-major; the module docstring). A non-finite quaternion or variance is
    passed on: the core refuses it and counts it."""
    q = quaternion_from_xyzw(*orientation[:4])
    covariance = orientation[4:13]
    norm = math.hypot(*q.tolist())
    refusal = None
    if covariance_status(covariance) == COVARIANCE_ABSENT or norm == 0.0:
        refusal = "no_orientation"
    elif abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        refusal = "not_a_rotation"
    variance = float(covariance[8]) if np.any(covariance) else None
    if refusal is None and variance is not None and variance > UNMEASURED_YAW_VARIANCE_RAD2:
        refusal = "unmeasured"
    return OrientationReading(q / norm if refusal is None else q, variance, refusal)
