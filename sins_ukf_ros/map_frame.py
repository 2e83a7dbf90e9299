"""REP 105's ``map -> odom -> base_link`` for a navigation stack (Nav2) from the one filter, and the
``fromLL`` / ``toLL`` arithmetic between geodetic coordinates and the map frame.

The filter's solution is base_link's pose in the world frame: ENU at the datum (the geodetic
origin, ``initial_*`` or the first fix), which is therefore ``map`` (its origin the datum, as
robot_localization's navsat_transform makes it). Each fused fix moves that pose by its correction:
the jumps REP 105 keeps out of ``odom``.

``odom`` here is dead-reckoned from the filter's own twist (:class:`OdomFrame`): each output
advances the previous odom pose by base_link's velocity and rate over the interval (the filter's,
body axes), and ``map -> odom`` is whatever makes ``map -> odom -> base_link`` the filter's pose.
So ``odom`` is continuous by construction, whatever happened inside the filter between two outputs
(a fix applied at once, pending, or late through a replay of the history; a re-initialisation),
and ``map -> odom`` takes the corrections, plus the residue of integrating the twist where the
filter integrated the IMU (measured: docs/ros.md). The other design, ``odom`` = the pose minus the
corrections summed at each update, needs the pose just before each update, which the outputs do
not show for an update applied late or inside a batch of steps.

``map -> odom`` is a translation and a yaw (a rotation about ``map``'s up axis): ``odom`` keeps the
filter's roll and pitch (gravity's, observable without GNSS), its up axis stays vertical, and a
correction of roll or pitch (small once levelled) shows in odom as it is.

Frames and units: positions m, ``q`` Hamilton scalar first (ROS's x, y, z, w in
:class:`~sins_ukf_ros.conversions.OdometryFields`), the twist in base_link axes.
"""

from __future__ import annotations

import numpy as np

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.constants import DEG

from . import conversions as cv

__all__ = ["OdomFrame", "enu_from_geodetic", "geodetic_from_enu"]


def enu_from_geodetic(origin_r_e: np.ndarray, c_en: np.ndarray, lat_deg: float, lon_deg: float,
                      h_m: float) -> np.ndarray:
    """The ENU (map) point, m, of a geodetic position (deg, deg, ellipsoidal height m), with the
    filter's origin (``Estimator.origin_r_e``, ECEF m, and ``c_en``, ENU axes to ECEF)."""
    lat, lon = float(lat_deg) * DEG, float(lon_deg) * DEG
    r_e = earth.geodetic_to_ecef(np.asarray(lat), np.asarray(lon), np.asarray(float(h_m)))
    return c_en.T @ (r_e - origin_r_e)


def geodetic_from_enu(origin_r_e: np.ndarray, c_en: np.ndarray,
                      p_n: np.ndarray) -> tuple[float, float, float]:
    """The inverse of :func:`enu_from_geodetic`: latitude, longitude (deg), height (m)."""
    lat, lon, h = earth.ecef_to_geodetic(origin_r_e + c_en @ np.asarray(p_n, dtype=float))
    return float(lat) / DEG, float(lon) / DEG, float(h)


def _yaw_quaternion(yaw_rad: float) -> np.ndarray:
    return np.array([np.cos(0.5 * yaw_rad), 0.0, 0.0, np.sin(0.5 * yaw_rad)])


class OdomFrame:
    """``odom``, dead-reckoned from the filter's twist, and ``map -> odom`` (module docstring).

    :meth:`update` takes each output of the filter (base_link in map) in stamp order and returns
    base_link in odom; ``t_mo`` (m) and ``yaw_mo`` (rad) are ``map -> odom`` after it. The first
    output starts odom at map (``map -> odom`` the identity until a correction moves it).
    """

    def __init__(self) -> None:
        self.t_mo = np.zeros(3)
        self.yaw_mo = 0.0
        self._last: tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        """The previous output: stamp (ns), odom position, ``q_ob``, base_link velocity in odom axes,
        base_link's rate (body axes)."""

    def update(self, fields: cv.OdometryFields, stamp_ns: int) -> cv.OdometryFields:
        """base_link in odom at this output (``fields``: base_link in map, the filter's)."""
        p_mb = np.asarray(fields.position, dtype=float)
        x, y, z, w = fields.orientation
        q_mb = np.array([w, x, y, z])
        v_b, w_b = np.asarray(fields.linear, dtype=float), np.asarray(fields.angular, dtype=float)
        if self._last is not None and stamp_ns > self._last[0]:
            stamp0, p0, q0, v0_o, w0_b = self._last
            dt = (stamp_ns - stamp0) * 1e-9
            # the rate over the interval, body axes: the trapezoid, as the filter's own step takes
            # the readings at both ends (the end's alone left map -> odom a yaw jitter of the rate
            # noise times dt, a translation jitter of that times the distance from the datum)
            q_pred = quat.multiply(q0, quat.exp(0.5 * (w0_b + w_b) * dt))
            yaw_mb, yaw_pred = quat.to_rpy(np.stack((q_mb, q_pred)))[:, 2]  # one call: it is most of the cost
            yaw_mo = yaw_mb - yaw_pred
            self.yaw_mo = float(np.arctan2(np.sin(yaw_mo), np.cos(yaw_mo)))
            q_ob = quat.multiply(_yaw_quaternion(-self.yaw_mo), q_mb)
            p_ob = p0 + 0.5 * dt * (v0_o + quat.rotate(q_ob, v_b))  # trapezoid of the velocity
            self.t_mo = p_mb - quat.rotate(_yaw_quaternion(self.yaw_mo), p_ob)
        else:  # the first output, or a stamp not after the last: odom follows map through map -> odom
            q_mo = _yaw_quaternion(self.yaw_mo)
            q_ob = quat.multiply(quat.conjugate(q_mo), q_mb)
            p_ob = quat.rotate(quat.conjugate(q_mo), p_mb - self.t_mo)
        self._last = (stamp_ns, p_ob, q_ob, quat.rotate(q_ob, v_b), w_b)
        return cv.OdometryFields(tuple(float(v) for v in p_ob),
                                 (float(q_ob[1]), float(q_ob[2]), float(q_ob[3]), float(q_ob[0])),
                                 self._pose_covariance_in_odom(fields.pose_covariance),
                                 fields.linear, fields.angular, fields.twist_covariance)

    def _pose_covariance_in_odom(self, pose_covariance: tuple[float, ...]) -> tuple[float, ...]:
        """The filter's pose covariance (map axes) turned into odom's: what the filter does not know of
        base_link's pose. Not a bound on odom's drift from its start (that drift is what ``map ->
        odom`` records); the twist covariance, unchanged, is what a local consumer integrates."""
        c = quat.to_dcm(_yaw_quaternion(-self.yaw_mo))
        rotation = np.zeros((6, 6))
        rotation[:3, :3] = rotation[3:, 3:] = c
        cov = rotation @ np.asarray(pose_covariance, dtype=float).reshape(6, 6) @ rotation.T
        return tuple(float(v) for v in (0.5 * (cov + cov.T)).reshape(-1))

    def map_to_odom(self) -> cv.OdometryFields:
        """``map -> odom`` as a pose (odom's origin and axes in map), for :mod:`.tf`'s message."""
        q = _yaw_quaternion(self.yaw_mo)
        zeros = (0.0,) * 36
        return cv.OdometryFields(tuple(float(v) for v in self.t_mo), (0.0, 0.0, float(q[3]), float(q[0])),
                                 zeros, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), zeros)
