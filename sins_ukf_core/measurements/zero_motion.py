"""Zero velocity (ZUPT) and zero angular rate (ZARU), applied while a stationarity detector
(:mod:`sins_ukf_core.detectors`) says the IMU is at rest.

- ZUPT: the IMU point's velocity relative to the Earth is zero: ``v_e = 0`` (m/s, ECEF; at rest
  every point of the body is still, so no lever arm).
- ZARU: the body does not turn relative to the Earth, so the gyros read the Earth's rate through
  their errors: the window's mean gyro reading ``y_g`` is predicted as
  ``reading_of(C_be omega_ie)`` (eq. 8 with the state's scale factor and bias), which is what
  makes the gyro bias observable at rest. Its noise: the reading's white noise averaged over the
  window, ``sigma_g^2 / W``, plus ``zaru_std`` for what the detector lets through.
"""

from __future__ import annotations

import numpy as np

from .. import earth
from .. import quaternion as quat
from ..mechanization import StrapdownModel
from .base import Observation, attitude_eb, per_axis, velocity_e


def zero_velocity(t: float, std_m_s: float, batch_shape: tuple[int, ...] = ()) -> Observation:
    """ZUPT at ``t`` with this std per axis, m/s."""
    r = np.broadcast_to(std_m_s**2 * np.eye(3), batch_shape + (3, 3))
    return Observation("zero_velocity", float(t), np.zeros(batch_shape + (3,)), r, _predict_velocity)


def _predict_velocity(nav: StrapdownModel, rows: np.ndarray) -> np.ndarray:
    return velocity_e(nav, rows)


def zero_angular_rate(t: float, mean_gyro_b: np.ndarray, variance_rad2_s2: np.ndarray) -> Observation:
    """ZARU at ``t``: the window's mean gyro reading ``(..., 3)`` rad/s (body axes, after the
    mounting rotation), with its variance per axis ``(...)`` or ``(..., 3)`` rad^2/s^2."""
    y = np.asarray(mean_gyro_b, float)
    r = per_axis(variance_rad2_s2, y.shape)[..., None] * np.eye(3)
    return Observation("zero_angular_rate", float(t), y, r, _predict_gyro_at_rest)


def _predict_gyro_at_rest(nav: StrapdownModel, rows: np.ndarray) -> np.ndarray:
    earth_rate_b = quat.rotate(quat.conjugate(attitude_eb(nav, rows)), earth.OMEGA_IE_E)
    return nav.reading_of(rows, np.zeros_like(earth_rate_b), earth_rate_b)[..., 3:]
