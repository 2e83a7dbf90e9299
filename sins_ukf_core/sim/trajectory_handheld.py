"""A handheld device: bursts of hand motion (turning and shaking at once) with short pauses.

What an AHRS on a phone or a handheld sensor sees, and what continuous gravity as a tilt
reference is for (:class:`~sins_ukf_core.measurements.gravity.ContinuousGravity`): the device's
position wanders a few decimetres about a point with accelerations of several m/s^2, its attitude
swings by tens of degrees at up to ~2 rad/s, and both stop for the pauses between bursts.
"""

from __future__ import annotations

import numpy as np

from .. import quaternion as quat
from ..constants import DEG
from .trajectory import Pulse, Truth, _check_start, _pulse_sum, _start_frame, _truth_from_kinematics

_POSITION_WAVES = ((0.08, 0.7, 0.0), (0.04, 1.3, 1.0), (0.015, 2.1, 2.0))
"""Per ENU axis the hand's position waves ``(amplitude m, frequency Hz, phase rad)``; each axis
takes them with its own phase offset (peak accelerations about 3-8 m/s^2)."""
_ANGLE_WAVES = ((25.0, 0.35, 0.0), (15.0, 0.8, 1.5))
"""Roll, pitch and yaw waves ``(amplitude deg, frequency Hz, phase rad)`` (rates up to ~2 rad/s)."""


class Handheld:
    """A device held in the hand: after ``initial_rest_s`` at rest, bursts of motion ``burst_s``
    long (raised-cosine ramps of ``ramp_s`` at either end, inside the burst) separated by pauses
    of ``pause_s`` at exact rest, until ``duration_s``.

    With ``E(t)`` the bursts' envelope (0 at rest, 1 inside a burst), the position in the start
    ENU frame is ``E(t) sum_i A_i sin(2 pi f_i t + phi_i + axis)`` (:data:`_POSITION_WAVES`,
    m) and roll, pitch and yaw are ``rpy0 + E(t) sum_j B_j sin(2 pi f_j t + phi_j + angle)``
    (:data:`_ANGLE_WAVES`, deg; REP 103 angles of body FLU in ENU); velocity, acceleration and
    body rate are the exact derivatives (product rule with ``E'``, ``E''``). ``amplitude`` scales
    the position waves (1: the defaults; 0: turning in place).
    """

    def __init__(self, lat_deg: float = 52.5, lon_deg: float = 13.3, h_m: float = 50.0,
                 duration_s: float = 60.0, initial_rest_s: float = 10.0, burst_s: float = 8.0,
                 pause_s: float = 2.0, ramp_s: float = 0.5,
                 rpy0_deg: tuple[float, float, float] = (0.0, 0.0, 30.0), amplitude: float = 1.0) -> None:
        _check_start(lat_deg, lon_deg, h_m)
        if not (duration_s > 0.0 and initial_rest_s >= 0.0 and pause_s >= 0.0
                and 0.0 < 2.0 * ramp_s <= burst_s):
            raise ValueError("needs duration_s > 0, initial_rest_s >= 0, pause_s >= 0 and "
                             "0 < 2 ramp_s <= burst_s")
        self.lat_deg, self.lon_deg, self.h_m = float(lat_deg), float(lon_deg), float(h_m)
        self.duration_s = float(duration_s)
        self.rpy0_rad = np.asarray(rpy0_deg, dtype=float) * DEG
        self.amplitude = float(amplitude)
        starts = np.arange(initial_rest_s, duration_s, burst_s + pause_s)
        self.bursts = tuple(Pulse(float(s), ramp_s, burst_s - 2.0 * ramp_s, 1.0) for s in starts)
        self.r0_e, self.c_en, self.q_en = _start_frame(lat_deg, lon_deg, h_m)

    def moving(self, t: np.ndarray) -> np.ndarray:
        """``(N,)`` bool: inside a burst (the envelope above zero)."""
        return _pulse_sum(self.bursts, np.atleast_1d(np.asarray(t, dtype=float)))[0] > 0.0

    def truth(self, t: np.ndarray) -> Truth:
        """Truth at times ``t`` (N,) s."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        e, _, e1, e2 = _pulse_sum(self.bursts, t)
        shift = np.arange(3.0)[None, :]
        s0, s1, s2 = _waves(_POSITION_WAVES, t, shift, self.amplitude)
        p_n = e[:, None] * s0
        v_n = e1[:, None] * s0 + e[:, None] * s1
        a_n = e2[:, None] * s0 + 2.0 * e1[:, None] * s1 + e[:, None] * s2
        b0, b1, _ = _waves(_ANGLE_WAVES, t, 2.0 * shift, DEG)
        rpy = self.rpy0_rad + e[:, None] * b0
        roll, pitch, yaw = rpy.T
        roll_dot, pitch_dot, yaw_dot = (e1[:, None] * b0 + e[:, None] * b1).T
        # w_nb_b = Rx^T Ry^T [0, 0, yaw_dot] + Rx^T [0, pitch_dot, 0] + [roll_dot, 0, 0] (as Manoeuvring's).
        cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
        w_nb_b = np.stack((roll_dot - sp * yaw_dot, cr * pitch_dot + sr * cp * yaw_dot,
                           -sr * pitch_dot + cr * cp * yaw_dot), axis=-1)
        q_eb = quat.multiply(self.q_en, quat.from_rpy(roll, pitch, yaw))
        return _truth_from_kinematics(t, self.r0_e + p_n @ self.c_en.T, v_n @ self.c_en.T, a_n @ self.c_en.T,
                                      q_eb, w_nb_b)


def _waves(waves: tuple[tuple[float, float, float], ...], t: np.ndarray, shift: np.ndarray,
           scale: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``scale sum A sin(2 pi f t + phi + shift)`` ``(N, 3)`` and its first two time derivatives."""
    out = [np.zeros((len(t), 3)) for _ in range(3)]
    for amplitude, frequency_hz, phase in waves:
        w = 2.0 * np.pi * frequency_hz
        arg = w * t[:, None] + phase + shift
        out[0] += scale * amplitude * np.sin(arg)
        out[1] += scale * amplitude * w * np.cos(arg)
        out[2] -= scale * amplitude * w * w * np.sin(arg)
    return out[0], out[1], out[2]
