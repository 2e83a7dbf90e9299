"""What a kind's simulator yields for the replay node and ``record_sim``: :class:`AidingItem` s, the
numbers of one message each (:mod:`sins_ukf_ros.replay_core` merges every kind's among the IMU
readings; each kind's module says how its items are made from the simulated sensors and how its
message is filled from one)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .. import conversions as cv

UNMEASURED_VARIANCE = 1e6
"""Variance of a component a sensor does not measure (the drivers' convention: a differential
drive's lateral and vertical speed, a twist's rates): the estimator leaves it out
(``wheel_unmeasured_variance_m2_s2``)."""
NAVSAT_SERVICE_GPS = 1
"""``sensor_msgs/NavSatStatus.SERVICE_GPS``."""
_NO_POSE_COVARIANCE = tuple(np.diag([UNMEASURED_VARIANCE] * 6).reshape(-1).tolist())


@dataclass
class AidingItem:
    """One simulated aiding message to publish: ``t_s`` data time (s, as
    :class:`~sins_ukf_ros.replay_core.ReplayItem`'s), ``kind`` the input kind
    (:mod:`sins_ukf_ros.inputs`), ``fields`` its numbers: for ``fix`` a
    :class:`~sins_ukf_ros.conversions.NavSatFixFields` (the antenna, DIAGONAL_KNOWN); for
    ``gnss_velocity`` an :class:`~sins_ukf_ros.conversions.OdometryFields` whose twist is the
    message's (the antenna's velocity in ENU at the fix, m/s; its pose is not published); for
    ``wheel_odometry`` the Odometry's (the odometer point's velocity in base_link axes, forward only:
    ``vy``, ``vz`` and the rates at :data:`UNMEASURED_VARIANCE`; no pose: zero with that variance).
    ``child_frame_id`` the wheel odometry's, else None."""

    t_s: float
    kind: str
    fields: cv.NavSatFixFields | cv.OdometryFields
    child_frame_id: str | None = None


def twist_covariance(linear_variances: Sequence[float]) -> tuple[float, ...]:
    """36 values row-major over (vx, vy, vz, wx, wy, wz): diagonal, the three linear variances
    given ((m/s)^2), the rates not measured (:data:`UNMEASURED_VARIANCE`)."""
    return tuple(np.diag([*map(float, linear_variances), *(UNMEASURED_VARIANCE,) * 3]).reshape(-1).tolist())


def twist_fields(linear_m_s: Sequence[float], linear_variances: Sequence[float]) -> cv.OdometryFields:
    """Odometry numbers of a measured velocity: no pose (zero, :data:`UNMEASURED_VARIANCE`), the
    linear twist with those variances, the rates zero and not measured."""
    return cv.OdometryFields((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), _NO_POSE_COVARIANCE,
                             tuple(float(v) for v in linear_m_s), (0.0, 0.0, 0.0),  # type: ignore[arg-type]
                             twist_covariance(linear_variances))
