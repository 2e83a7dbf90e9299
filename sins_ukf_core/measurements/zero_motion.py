"""Zero velocity (ZUPT) and zero angular rate (ZARU), applied while a stationarity detector
(:mod:`sins_ukf_core.detectors`) says the IMU is at rest.

- ZUPT: the IMU point's velocity relative to the Earth is zero: ``v_e = 0`` (m/s, ECEF; at rest
  every point of the body is still, so no lever arm).
- ZARU: the body does not turn relative to the Earth, so the gyros read the Earth's rate through
  their errors: the window's mean gyro reading ``y_g`` is predicted as
  ``reading_of(C_be omega_ie)`` (eq. 8 with the state's scale factor and bias), which is what
  makes the gyro bias observable at rest. Its noise: the reading's white noise averaged over the
  window, ``sigma_g^2 / W``, plus ``zaru_std`` for what the detector lets through; one per window
  of a still run, the windows disjoint, and after static levelling only once the windows after
  it have confirmed the rest (``SelfAiding._zaru_due``, :mod:`.schedule`).
"""

from __future__ import annotations

import functools

import numpy as np

from .. import earth
from .. import quaternion as quat
from ..mechanization import StrapdownModel
from ..validation import std_range
from .base import Observation, Role, attitude_eb, per_axis, velocity_e
from .gravity import off_the_vertical

_ZERO_MOTION = {"gating": "zero_motion_gating_probability", "role": Role.UNMONITORED}
"""Both updates' policy: the zero-motion gating probability (a refusal is withheld, never forced in:
:mod:`sins_ukf_core.gate`), and the health monitor does not watch them (their detector decides)."""


def zero_velocity(t: float, std_m_s: float, batch_shape: tuple[int, ...] = ()) -> Observation:
    """ZUPT at ``t`` with this std per axis, m/s.

    It does not move the gyro bias along the vertical (body axes at the estimate: the gain projected
    off it there, as the continuous gravity update's, :func:`~.gravity.off_the_vertical`). A zero
    velocity says how the tilt drifted; a bias about the vertical reaches the tilt only through the
    heading and the Earth's rate (gyrocompassing: 4e-5 rad/s at 52 deg latitude, far below a MEMS
    gyro's bias instability) or the horizontal specific force the heading turns, so the heading and
    that bias are unobservable through it, and a model that takes those couplings as exact lets every
    unmodelled tilt drift (the horizontal biases' wander, the accelerometer's) steer the bias, which
    the heading then integrates. Measured on BROAD's trial 02 (bench/attitude_broad.py's setting,
    ZUPT alone): in its first 40 s at rest the vertical bias moved by 0.05 deg/s and the heading by
    2.7 deg; projected, heading RMS 2.94 -> 0.92 deg (unaided 0.92). The attitude itself is not
    projected: after a foot's swing the ZUPT does observe the heading (the pyshoe trials 0.07 / 0.30 /
    0.27 m with it projected too). What a rotation between stances makes observable along today's
    vertical is given up (a foot's swing pitches it): measured on the three pyshoe trials with
    params/foot_pyshoe.yaml, 0.027 / 0.069 / 0.066 -> 0.028 / 0.056 / 0.089 m (projecting only a
    stance's held ZUPTs, not its first, gave 0.027 / 0.100 / 0.070 m)."""
    y, r = _zero_velocity_arrays(float(std_m_s), batch_shape)
    return Observation("zero_velocity", float(t), y, r, _predict_velocity,
                       projection_at=_gyro_bias_off_the_vertical, std_bounds=std_range("zupt_std_m_s"),
                       **_ZERO_MOTION)


@functools.lru_cache(maxsize=16)
def _zero_velocity_arrays(std_m_s: float, batch_shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """A ZUPT's ``y`` and ``R``, read-only and shared by every ZUPT of that std and batch (made at
    every still reading: 5-8 us of numpy calls each time otherwise)."""
    y = np.zeros(batch_shape + (3,))
    y.flags.writeable = False
    return y, np.broadcast_to(std_m_s**2 * np.eye(3), batch_shape + (3, 3))


def _gyro_bias_off_the_vertical(nav: StrapdownModel, x: np.ndarray, p: np.ndarray) -> np.ndarray:
    return off_the_vertical(nav, x, p, ("b_g",))


def _predict_velocity(nav: StrapdownModel, rows: np.ndarray) -> np.ndarray:
    return velocity_e(nav, rows)


def zero_angular_rate(t: float, mean_gyro_b: np.ndarray, variance_rad2_s2: np.ndarray) -> Observation:
    """ZARU at ``t``: the window's mean gyro reading ``(..., 3)`` rad/s (body axes, after the
    mounting rotation), with its variance per axis ``(...)`` or ``(..., 3)`` rad^2/s^2."""
    y = np.asarray(mean_gyro_b, float)
    r = per_axis(variance_rad2_s2, y.shape)[..., None] * np.eye(3)
    return Observation("zero_angular_rate", float(t), y, r, _predict_gyro_at_rest,
                       std_bounds=std_range("zaru_std_rad_s"), **_ZERO_MOTION)


def _predict_gyro_at_rest(nav: StrapdownModel, rows: np.ndarray) -> np.ndarray:
    earth_rate_b = quat.rotate(quat.conjugate(attitude_eb(nav, rows)), earth.OMEGA_IE_E)
    return nav.reading_of(rows, np.zeros_like(earth_rate_b), earth_rate_b)[..., 3:]
