"""The module that converts between ROS messages and the core's numbers: the IMU in, the
odometry and NavSatFix out (the aiding messages in: :mod:`sins_ukf_ros.aiding_conversions`).

Everything here is duck-typed on attribute names, so it works alike for rclpy messages
and for the message dataclasses ``rosbags`` deserialises (same field names); nothing
imports rclpy or a message package.

Conventions (the project's, stated once):

- The core's quaternions are Hamilton, scalar first ``[w, x, y, z]``
  (:mod:`sins_ukf_core.quaternion`); ROS messages carry ``x, y, z, w``. The swap happens
  here and nowhere else (:func:`quaternion_to_xyzw`, :func:`quaternion_from_xyzw`).
- ``nav_msgs/Odometry``: pose in the world frame (``header.frame_id``), twist in the child
  frame (``child_frame_id``, the body), both 6x6 covariances row-major in REP 103 order
  ``x, y, z, rotation about X, Y, Z``.
- ``sensor_msgs/Imu`` (REP 145): ``linear_acceleration`` is the specific force including
  gravity, m/s^2; ``angular_velocity`` rad/s; a covariance whose element 0 is -1 means
  that field is absent; all zeros means its covariance is unknown. The ``orientation``
  field is read only when asked (``use_imu_orientation``: an AHRS's yaw as a heading,
  :mod:`sins_ukf_ros.aiding_conversions`; the filter estimates attitude itself from the rates
  and specific force) and published as absent (``orientation_covariance[0] = -1``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.linalg import nearest_positive_semidefinite
from sins_ukf_ros.odometry_table import odometry_flat

NANOSECONDS_PER_SECOND = 1_000_000_000

ACCEL_FIELD = "linear_acceleration"
GYRO_FIELD = "angular_velocity"

COVARIANCE_ABSENT = "absent"
"""REP 145: element 0 of the covariance is -1, the field itself carries no data."""
COVARIANCE_UNKNOWN = "unknown"
"""REP 145: all zeros, the covariance is not known (the configured noise applies)."""
COVARIANCE_GIVEN = "given"
"""A covariance the message states."""

NAVSAT_STATUS_FIX = 0
"""``sensor_msgs/NavSatStatus.STATUS_FIX``."""
NAVSAT_COVARIANCE_TYPE_KNOWN = 3
"""``sensor_msgs/NavSatFix.COVARIANCE_TYPE_KNOWN``."""


# --- stamps ------------------------------------------------------------------------------------
def stamp_to_nanoseconds(stamp: Any) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time``-like object (``sec``, ``nanosec``)."""
    return int(stamp.sec) * NANOSECONDS_PER_SECOND + int(stamp.nanosec)


def stamp_to_seconds(stamp: Any) -> float:
    """Seconds (float) of a ``builtin_interfaces/Time``-like object (``sec``, ``nanosec``)."""
    return int(stamp.sec) + int(stamp.nanosec) * 1e-9


def nanoseconds_to_stamp(t_ns: int) -> tuple[int, int]:
    """``(sec, nanosec)`` of integer nanoseconds, ``0 <= nanosec < 1e9`` (negative times floor)."""
    sec, nanosec = divmod(int(t_ns), NANOSECONDS_PER_SECOND)
    return int(sec), int(nanosec)


def seconds_to_stamp(t_s: float) -> tuple[int, int]:
    """``(sec, nanosec)`` of a time in seconds, rounded to the nearest nanosecond.

    Raises ``ValueError`` for a non-finite time.
    """
    if not math.isfinite(t_s):
        raise ValueError(f"cannot stamp a non-finite time {t_s!r}")
    sec = math.floor(t_s)
    nanosec = round((t_s - sec) * NANOSECONDS_PER_SECOND)
    if nanosec >= NANOSECONDS_PER_SECOND:
        sec, nanosec = sec + 1, nanosec - NANOSECONDS_PER_SECOND
    return int(sec), int(nanosec)


def set_stamp(stamp: Any, sec: int, nanosec: int) -> None:
    """Set a ``builtin_interfaces/Time``-like object in place."""
    stamp.sec = int(sec)
    stamp.nanosec = int(nanosec)


# --- quaternions ---------------------------------------------------------------------------------
def quaternion_to_xyzw(q_wxyz: Sequence[float]) -> tuple[float, float, float, float]:
    """ROS order ``(x, y, z, w)`` of a core (Hamilton, scalar-first) quaternion."""
    w, x, y, z = np.asarray(q_wxyz, dtype=float).reshape(4).tolist()  # Python floats, the same values
    return x, y, z, w


def quaternion_from_xyzw(x: float, y: float, z: float, w: float) -> np.ndarray:
    """Core (Hamilton, scalar-first) quaternion ``[w, x, y, z]`` of ROS components."""
    return np.array([w, x, y, z], dtype=float)


def quaternion_from_msg(q: Any) -> np.ndarray:
    """Core quaternion ``[w, x, y, z]`` of a ``geometry_msgs/Quaternion``-like object."""
    return quaternion_from_xyzw(q.x, q.y, q.z, q.w)


# --- covariances ---------------------------------------------------------------------------------
def covariance_status(covariance: Sequence[float]) -> str:
    """REP 145 meaning of a 9-element covariance: absent, unknown or given. Judged on Python floats
    (a tuple of them is taken as it is: :func:`sins_ukf_ros.cdr.imu_reading_from_cdr`'s): ``any``
    is true of a float that is not zero, NaN included, -0.0 not, as ``np.count_nonzero`` counts."""
    c = covariance if type(covariance) is tuple else np.asarray(covariance, dtype=float).reshape(-1).tolist()
    if not c:
        return COVARIANCE_UNKNOWN
    if c[0] == -1.0:
        return COVARIANCE_ABSENT
    return COVARIANCE_GIVEN if any(c) else COVARIANCE_UNKNOWN


# --- sensor_msgs/Imu in ----------------------------------------------------------------------------
@dataclass
class ImuReading:
    """One IMU reading as the filter takes it.

    ``t`` seconds of the stamp; ``accel_b`` specific force m/s^2 (gravity included) and
    ``gyro_b`` rad/s, body (IMU) axes; ``r`` the 6x6 measurement-noise covariance
    ``[accel, gyro]`` (m^2/s^4, rad^2/s^2) to use for this reading, or None for the
    configured noise; ``frame_id`` of the header. ``stamp_ns`` the exact stamp in integer
    nanoseconds; ``absent`` names the fields the message marks absent (REP 145 element 0
    of their covariance is -1: such a reading cannot be used); ``accel_covariance_status``
    and ``gyro_covariance_status`` are ``absent``, ``unknown`` or ``given``; ``orientation``
    the message's orientation ``x, y, z, w`` and its 9 covariance values, when asked for;
    ``receive_s`` when it was received, on a monotonic clock (s; a bag's log time), if known.
    """

    t: float
    accel_b: np.ndarray
    gyro_b: np.ndarray
    r: np.ndarray | None = None
    frame_id: str = ""
    stamp_ns: int = 0
    absent: tuple[str, ...] = ()
    accel_covariance_status: str = COVARIANCE_UNKNOWN
    gyro_covariance_status: str = COVARIANCE_UNKNOWN
    orientation: np.ndarray | None = None
    receive_s: float | None = None


def _vector3(v: Any) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def imu_reading_from_msg(msg: Any, use_message_covariance: bool = False,
                         accel_noise_std_m_s2: float | None = None,
                         gyro_noise_std_rad_s: float | None = None, with_orientation: bool = False
                         ) -> ImuReading:
    """An :class:`ImuReading` of a ``sensor_msgs/Imu``-like message (REP 145).

    ``r`` is set only when ``use_message_covariance`` is true and at least one of the two
    covariances is given; a block that is unknown is then filled from
    ``accel_noise_std_m_s2`` / ``gyro_noise_std_rad_s`` (the configured noise), and if that
    is not passed ``r`` stays None (the configured noise for both). The ``orientation``
    field and its covariance are read with ``with_orientation`` alone. Values are not checked
    here (NaN passes through for the estimator to reject and count).
    """
    orientation = None
    if with_orientation:
        o = msg.orientation
        orientation = np.array([o.x, o.y, o.z, o.w, *np.ravel(msg.orientation_covariance)], dtype=float)
    return imu_reading(stamp_to_nanoseconds(msg.header.stamp), str(msg.header.frame_id),
                        _vector3(msg.linear_acceleration), _vector3(msg.angular_velocity),
                        np.asarray(msg.linear_acceleration_covariance, dtype=float).reshape(-1),
                        np.asarray(msg.angular_velocity_covariance, dtype=float).reshape(-1),
                        use_message_covariance, accel_noise_std_m_s2, gyro_noise_std_rad_s, orientation)


def imu_reading(stamp_ns: int, frame_id: str, accel_b: np.ndarray, gyro_b: np.ndarray, accel_cov: np.ndarray,
                 gyro_cov: np.ndarray, use_message_covariance: bool, accel_noise_std_m_s2: float | None,
                 gyro_noise_std_rad_s: float | None, orientation: np.ndarray | None = None) -> ImuReading:
    """The :class:`ImuReading` of an Imu's numbers, however they were read (a message here, CDR
    bytes in :mod:`sins_ukf_ros.cdr`): covariances 9 row-major values each, REP 145 statuses, the
    noise ``r`` as :func:`imu_reading_from_msg` says; ``orientation`` passed on as it is."""
    accel_status = covariance_status(accel_cov)
    gyro_status = covariance_status(gyro_cov)
    # the fields marked absent, in this order (written out, not a generator: every IMU message)
    absent = (((ACCEL_FIELD,) if accel_status == COVARIANCE_ABSENT else ())
              + ((GYRO_FIELD,) if gyro_status == COVARIANCE_ABSENT else ()))
    r = None
    if use_message_covariance and not absent and COVARIANCE_GIVEN in (accel_status, gyro_status):
        blocks = []
        for status, cov, std in ((accel_status, accel_cov, accel_noise_std_m_s2),
                                 (gyro_status, gyro_cov, gyro_noise_std_rad_s)):
            if status == COVARIANCE_GIVEN and cov.size == 9:
                block = cov.reshape(3, 3)
                blocks.append(0.5 * (block + block.T))
            elif std is not None:
                blocks.append(np.eye(3) * float(std) ** 2)
            else:
                blocks = []
                break
        if blocks:
            r = np.zeros((6, 6))
            r[0:3, 0:3] = blocks[0]
            r[3:6, 3:6] = blocks[1]
    return ImuReading(
        t=stamp_ns * 1e-9,
        accel_b=np.array(accel_b, dtype=float),
        gyro_b=np.array(gyro_b, dtype=float),
        r=r,
        frame_id=frame_id,
        stamp_ns=stamp_ns,
        absent=absent,
        accel_covariance_status=accel_status,
        gyro_covariance_status=gyro_status,
        orientation=orientation,
    )


# --- sensor_msgs/Imu out ---------------------------------------------------------------------------
def imu_covariance(std: float | Sequence[float]) -> np.ndarray:
    """A 9-element row-major diagonal covariance of a per-axis std (scalar or 3 values)."""
    s = np.broadcast_to(np.asarray(std, dtype=float), (3,))
    return np.diag(s**2).reshape(9)


def fill_imu(msg: Any, accel_b: Sequence[float], gyro_b: Sequence[float], stamp_sec: int, stamp_nanosec: int,
             frame_id: str, accel_covariance: Sequence[float] | None = None,
             gyro_covariance: Sequence[float] | None = None) -> Any:
    """Fill an existing ``sensor_msgs/Imu``-like message in place and return it.

    ``accel_b`` m/s^2 (specific force, gravity included), ``gyro_b`` rad/s; covariances 9
    row-major values each (None: unknown, all zeros). Orientation is marked absent.
    """
    set_stamp(msg.header.stamp, stamp_sec, stamp_nanosec)
    msg.header.frame_id = str(frame_id)
    a = np.asarray(accel_b, dtype=float).reshape(3)
    g = np.asarray(gyro_b, dtype=float).reshape(3)
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = (float(v) for v in a)
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = (float(v) for v in g)
    msg.orientation.x = msg.orientation.y = msg.orientation.z = 0.0
    msg.orientation.w = 1.0
    orientation_cov = np.zeros(9)
    orientation_cov[0] = -1.0
    msg.orientation_covariance = orientation_cov
    msg.linear_acceleration_covariance = (np.zeros(9) if accel_covariance is None
                                          else np.asarray(accel_covariance, dtype=float).reshape(9).copy())
    msg.angular_velocity_covariance = (np.zeros(9) if gyro_covariance is None
                                       else np.asarray(gyro_covariance, dtype=float).reshape(9).copy())
    return msg


# --- nav_msgs/Odometry out -------------------------------------------------------------------------
@dataclass
class OdometryFields:
    """The numbers of a ``nav_msgs/Odometry`` (all finite; covariances symmetric PSD).

    ``position`` m and ``orientation`` (x, y, z, w) of the child frame in the world frame;
    ``pose_covariance`` 36 values row-major over (x, y, z, rot X, Y, Z) about the world
    axes; ``linear`` m/s and ``angular`` rad/s in the child (body) frame, relative to the
    Earth; ``twist_covariance`` 36 values over (vx, vy, vz, wx, wy, wz), body axes.
    """

    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    pose_covariance: tuple[float, ...] = field(repr=False)
    linear: tuple[float, float, float]
    angular: tuple[float, float, float]
    twist_covariance: tuple[float, ...] = field(repr=False)


def _sized(name: str, values: Any, size: int) -> np.ndarray:
    a = np.asarray(values, dtype=float).reshape(-1)
    if a.size != size:
        raise ValueError(f"{name}: expected {size} values, got {a.size} (a batched solution?)")
    return a


def _finite_tuple(name: str, values: Any, size: int) -> tuple[float, ...]:
    a = _sized(name, values, size)
    if not np.isfinite(a).all():
        raise ValueError(f"{name} is not finite")
    return tuple(a.tolist())


def _unit_quaternion(name: str, q: Any) -> tuple[float, float, float, float]:
    """``q`` (scalar first) normalised, as floats (:func:`_unit_or_none`); ``ValueError`` naming
    ``name`` if not 4 finite values or all zero."""
    values = q if isinstance(q, list) else np.asarray(q, dtype=float).reshape(-1).tolist()
    unit = _unit_or_none(values) if len(values) == 4 else None
    if unit is None:
        raise ValueError(f"{name} is not a finite non-zero quaternion")
    return unit


def _unit_or_none(values: list[float]) -> tuple[float, float, float, float] | None:
    """Four floats (scalar first) normalised, scaled by their largest component first so that
    components near the float maximum (whose norm overflows) still give their rotation; None if
    one is not finite or all are zero. Plain floats: for one quaternion a dozen numpy calls cost
    several times this."""
    if not all(map(math.isfinite, values)):
        return None
    scale = max(map(abs, values))
    if not scale > 0.0:
        return None
    w, x, y, z = (c / scale for c in values)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    return w / norm, x / norm, y / norm, z / norm


def odometry_fields(solution: Any, frame: str = "enu") -> OdometryFields:
    """The Odometry numbers of a :class:`~sins_ukf_core.solution.NavSolution` (unbatched).

    ``frame`` ``enu``: pose in the ENU frame at the estimator's origin (``p_n``, ``q_nb``,
    ``cov_pose_n``); ``ecef``: pose in ECEF (``r_e``, ``q_eb``, covariance of position and
    rotation error about the ECEF axes, cross terms included). The twist is in body axes
    either way (``v_b``, ``w_eb_b``, ``cov_twist_b``). A covariance that is not numerically
    positive definite is repaired to the nearest positive-semidefinite one. Raises
    ``ValueError`` if anything is not finite, so a NaN can never be published.

    The ENU odometry is the one-row case of :func:`odometry_fields_batch` (the same arithmetic);
    a row that fails its checks, and the ECEF odometry, take the checked path here.
    """
    if frame == "enu":
        (fields,) = _odometry_rows(*(np.asarray(a)[None] for a in (
            solution.p_n, solution.v_b, solution.w_eb_b, solution.q_nb, solution.cov_pose_n,
            solution.cov_twist_b)))
        if fields is not None:
            return fields
        position, q = solution.p_n, solution.q_nb
        pose_cov = np.asarray(solution.cov_pose_n, dtype=float).reshape(6, 6)
    elif frame == "ecef":
        position, q = solution.r_e, solution.q_eb
        q_unit = _unit_quaternion("q_eb", q)
        cov = np.asarray(solution.covariance, dtype=float)
        cov = cov.reshape(cov.shape[-2:])
        # Error coordinates [dr_e, dv_e, dtheta_b, ...]: rotation about ECEF = C_eb dtheta_b.
        jac = np.zeros((6, cov.shape[-1]))
        jac[0:3, 0:3] = np.eye(3)
        jac[3:6, 6:9] = quat.to_dcm(np.array(q_unit))
        pose_cov = jac @ cov @ jac.T
    else:
        raise ValueError(f"frame must be 'enu' or 'ecef', not {frame!r}")
    return _checked_odometry_fields(position, q, pose_cov, solution.v_b, solution.w_eb_b,
                                    np.asarray(solution.cov_twist_b, dtype=float).reshape(6, 6))


def _checked_odometry_fields(position: Any, q: Any, pose_cov: np.ndarray, v_b: Any, w_eb_b: Any,
                             twist_cov: np.ndarray) -> OdometryFields:
    """:class:`OdometryFields` of one solution, every number checked and the covariances repaired
    where they are not numerically positive definite; ``ValueError`` names what is not finite."""
    vectors = (("position", position, 3), ("linear velocity", v_b, 3), ("angular velocity", w_eb_b, 3),
               ("orientation", q, 4))
    arrays = [_sized(name, values, size) for name, values, size in vectors]
    for name, cov in (("pose", pose_cov), ("twist", twist_cov)):
        if not np.isfinite(cov).all():
            raise ValueError(f"{name} covariance is not finite")
        arrays.append(nearest_positive_semidefinite(cov).reshape(-1))
    # One finiteness test and one tolist for the whole message.
    flat = np.concatenate(arrays)
    if not np.isfinite(flat).all():
        bad = next((v[0] for v, a in zip(vectors, arrays, strict=False) if not np.isfinite(a).all()),
                   "covariance")
        raise ValueError(f"{bad} is not finite")
    v = flat.tolist()
    w, x, y, z = _unit_quaternion("orientation", v[9:13])
    return OdometryFields(position=(v[0], v[1], v[2]), orientation=(x, y, z, w),
                          pose_covariance=tuple(v[13:49]), linear=(v[3], v[4], v[5]),
                          angular=(v[6], v[7], v[8]), twist_covariance=tuple(v[49:85]))


def odometry_fields_batch(solution: Any) -> list[OdometryFields | None]:
    """:func:`odometry_fields` (``enu``) of every filter of a batched ``NavSolution`` ``(B, ...)``,
    vectorised: one entry per filter, or None for one that needs the checked path (not finite, a
    covariance not positive definite, a degenerate quaternion), which the caller then makes one
    by one."""
    return _odometry_rows(solution.p_n, solution.v_b, solution.w_eb_b, solution.q_nb, solution.cov_pose_n,
                          solution.cov_twist_b)


def _odometry_rows(p_n: np.ndarray, v_b: np.ndarray, w_eb_b: np.ndarray, q_nb: np.ndarray,
                   pose: np.ndarray, twist: np.ndarray) -> list[OdometryFields | None]:
    """Rows ``(B, ...)`` of ENU odometry numbers as :class:`OdometryFields`: covariances
    symmetrised, a row whose covariance is not positive definite, whose numbers are not finite or
    whose quaternion is zero None (the checked path makes those)."""
    flat, ok = odometry_flat(p_n, v_b, w_eb_b, q_nb, pose, twist)
    out: list[OdometryFields | None] = []
    for good, v in zip(ok.tolist(), flat.tolist(), strict=True):
        unit = _unit_or_none(v[9:13]) if good else None
        out.append(None if unit is None else OdometryFields(
            position=(v[0], v[1], v[2]), orientation=(unit[1], unit[2], unit[3], unit[0]),
            pose_covariance=tuple(v[13:49]), linear=(v[3], v[4], v[5]), angular=(v[6], v[7], v[8]),
            twist_covariance=tuple(v[49:85])))
    return out


def odometry_fields_of_row(v: list[float]) -> OdometryFields:
    """The :class:`OdometryFields` of a row of :func:`sins_ukf_ros.odometry_table.odometry_table`."""
    return OdometryFields(position=(v[0], v[1], v[2]), orientation=(v[3], v[4], v[5], v[6]),
                          pose_covariance=tuple(v[7:43]), linear=(v[43], v[44], v[45]),
                          angular=(v[46], v[47], v[48]), twist_covariance=tuple(v[49:85]))


def fill_odometry(msg: Any, fields: OdometryFields, stamp_sec: int, stamp_nanosec: int, frame_id: str,
                  child_frame_id: str) -> Any:
    """Set the attributes of an existing ``nav_msgs/Odometry``-like message; returns it."""
    set_stamp(msg.header.stamp, stamp_sec, stamp_nanosec)
    msg.header.frame_id = str(frame_id)
    msg.child_frame_id = str(child_frame_id)
    pose = msg.pose.pose
    pose.position.x, pose.position.y, pose.position.z = fields.position
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = fields.orientation
    msg.pose.covariance = np.array(fields.pose_covariance, dtype=float)
    twist = msg.twist.twist
    twist.linear.x, twist.linear.y, twist.linear.z = fields.linear
    twist.angular.x, twist.angular.y, twist.angular.z = fields.angular
    msg.twist.covariance = np.array(fields.twist_covariance, dtype=float)
    return msg


def odometry_from_msg(msg: Any) -> dict[str, np.ndarray]:
    """The numbers of a ``nav_msgs/Odometry``-like message, core conventions.

    Keys: ``t`` (s), ``stamp_ns``, ``position``, ``q`` (``[w, x, y, z]``), ``pose_covariance``
    (6, 6), ``linear``, ``angular``, ``twist_covariance`` (6, 6).
    """
    pose, twist = msg.pose.pose, msg.twist.twist
    stamp_ns = stamp_to_nanoseconds(msg.header.stamp)
    return {
        "t": np.float64(stamp_ns * 1e-9),
        "stamp_ns": np.int64(stamp_ns),
        "position": _vector3(pose.position),
        "q": quaternion_from_msg(pose.orientation),
        "pose_covariance": np.asarray(msg.pose.covariance, dtype=float).reshape(6, 6),
        "linear": _vector3(twist.linear),
        "angular": _vector3(twist.angular),
        "twist_covariance": np.asarray(msg.twist.covariance, dtype=float).reshape(6, 6),
    }


def truth_odometry_fields(p_n: Sequence[float], q_nb: Sequence[float], v_b: Sequence[float],
                          w_eb_b: Sequence[float]) -> OdometryFields:
    """Odometry numbers of a ground-truth state (ENU position m, ``q_nb`` scalar first, body
    velocity m/s and rate rad/s); covariances zero (exact)."""
    return OdometryFields(
        position=_finite_tuple("position", p_n, 3),  # type: ignore[arg-type]
        orientation=quaternion_to_xyzw(_unit_quaternion("q_nb", q_nb)),
        pose_covariance=(0.0,) * 36,
        linear=_finite_tuple("linear velocity", v_b, 3),  # type: ignore[arg-type]
        angular=_finite_tuple("angular velocity", w_eb_b, 3),  # type: ignore[arg-type]
        twist_covariance=(0.0,) * 36,
    )


# --- sensor_msgs/NavSatFix out ---------------------------------------------------------------------
@dataclass
class NavSatFixFields:
    """The numbers of a ``sensor_msgs/NavSatFix``: latitude, longitude deg, ellipsoidal
    altitude m, position covariance 9 values m^2 in ENU at the reported position."""

    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    position_covariance: tuple[float, ...] = field(repr=False)
    position_covariance_type: int = NAVSAT_COVARIANCE_TYPE_KNOWN
    status: int = NAVSAT_STATUS_FIX
    service: int = 0


def navsatfix_fields(solution: Any) -> NavSatFixFields:
    """NavSatFix numbers of a NavSolution (unbatched): ``lla`` and ``cov_r_e`` rotated into the
    ENU frame at the solution's own position, as NavSatFix defines it. ``service`` is 0: the
    position is inertial, no satellite system. Raises ``ValueError`` if not finite."""
    lat, lon, h = _finite_tuple("lla", solution.lla, 3)
    c_en = earth.dcm_ecef_from_enu(lat, lon)
    cov_r_e = np.asarray(solution.cov_r_e, dtype=float).reshape(3, 3)
    cov_n = c_en.T @ cov_r_e @ c_en
    return NavSatFixFields(
        latitude_deg=math.degrees(lat),
        longitude_deg=math.degrees(lon),
        altitude_m=h,
        position_covariance=_finite_tuple("position covariance", nearest_positive_semidefinite(cov_n), 9),
    )


def fill_navsatfix(msg: Any, fields: NavSatFixFields, stamp_sec: int, stamp_nanosec: int,
                   frame_id: str) -> Any:
    """Set the attributes of an existing ``sensor_msgs/NavSatFix``-like message; returns it."""
    set_stamp(msg.header.stamp, stamp_sec, stamp_nanosec)
    msg.header.frame_id = str(frame_id)
    msg.status.status = int(fields.status)
    msg.status.service = int(fields.service)
    msg.latitude = float(fields.latitude_deg)
    msg.longitude = float(fields.longitude_deg)
    msg.altitude = float(fields.altitude_m)
    msg.position_covariance = np.array(fields.position_covariance, dtype=float)
    msg.position_covariance_type = int(fields.position_covariance_type)
    return msg
