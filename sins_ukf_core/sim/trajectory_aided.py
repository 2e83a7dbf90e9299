"""Truth trajectories for aided navigation: a walking foot's stop-and-go and a car's drive.

Both are exact, in the fixed East-North-Up frame ``n`` at the start point like the flight of
:mod:`.trajectory`, and give a :class:`~.trajectory.Truth` under the filter's Earth model:

- :class:`StopAndGo`: a foot-mounted IMU while walking; every stride begins with a stance in which
  the foot is exactly at rest on the Earth (zero velocity, zero Earth-relative angular rate: what
  a zero-velocity update assumes);
- :class:`GroundVehicle`: a car on a level road, starting at rest, with a stop mid-run; its
  velocity is along the body x axis at every instant (no sideslip, no vertical velocity: what a
  non-holonomic constraint assumes).

Both build on :mod:`.trajectory`'s start-point checks, ENU frame, pulses and ideal IMU readings;
:mod:`.trajectories` registers them by name.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .. import quaternion as quat
from ..constants import DEG, STANDARD_GRAVITY_M_S2
from . import trajectory as base
from .trajectory import Truth

__all__ = ["CONFIG_SCALAR_KEYS", "CONFIG_TYPES", "DEFAULT_DRIVE_ACCEL_PULSES_M_S2",
           "DEFAULT_DRIVE_TURN_RATE_PULSES_DEG_S", "GroundVehicle", "StopAndGo"]


def _finite(name: str, value: float, low: float = -math.inf, low_open: bool = False) -> float:
    """``value`` as a float; ValueError unless finite and ``>= low`` (``> low`` if ``low_open``)."""
    value = float(value)
    if not math.isfinite(value) or value < low or (low_open and value == low):
        bound = "" if low == -math.inf else f" and {'>' if low_open else '>='} {low}"
        raise ValueError(f"{name}: {value!r} must be finite{bound}")
    return value


# --- walking foot -----------------------------------------------------------------------------

_PITCH_NORM = 16.0 / (3.0 * math.sqrt(3.0))
"""Makes ``sin^3(pi u) cos(pi u)`` peak at exactly +-1 (at u = 1/3 and 2/3)."""


def _swing_profiles(u: np.ndarray) -> tuple[np.ndarray, ...]:
    """Shapes of a swing at its fraction ``u`` in [0, 1], each with its derivatives in ``u``:

    - ``S`` the quintic smooth step 0 -> 1 (progress along the stride and of the turn), ``S'``,
      ``S''``: both derivatives vanish at either end, so speed and acceleration start and end at 0;
    - ``L = 64 u^3 (1 - u)^3`` the lift, 0 -> 1 (at u = 1/2) -> 0, ``L'``, ``L''`` likewise 0 at
      the ends;
    - ``P`` the pitch excursion, 0 -> +1 (u = 1/3) -> -1 (u = 2/3) -> 0, and ``P'``; ``P'`` and
      ``P''`` are 0 at the ends.
    """
    w = 1.0 - u
    s_step = u**3 * (10.0 - 15.0 * u + 6.0 * u**2)
    s_step1 = 30.0 * u**2 * w**2
    s_step2 = 60.0 * u * w * (1.0 - 2.0 * u)
    lift = 64.0 * u**3 * w**3
    lift1 = 192.0 * u**2 * w**2 * (1.0 - 2.0 * u)
    lift2 = 384.0 * u * w * (1.0 - 5.0 * u + 5.0 * u**2)
    sn, cs = np.sin(np.pi * u), np.cos(np.pi * u)
    pitch = _PITCH_NORM * sn**3 * cs
    pitch1 = _PITCH_NORM * np.pi * (3.0 * sn**2 * cs**2 - sn**4)
    return s_step, s_step1, s_step2, lift, lift1, lift2, pitch, pitch1


class StopAndGo:
    """A foot-mounted IMU while walking: strides of a stance (exact rest) then a swing.

    After ``initial_rest_s`` at rest, stride ``k`` starts at ``initial_rest_s + k (stance_s +
    swing_s)``: the foot rests for ``stance_s``, then swings for ``swing_s``. During a swing of
    fraction ``u`` (see :func:`_swing_profiles`) the foot

    - travels ``stride_m S(u)`` along a circular arc that starts along the current heading, while
      the heading turns by ``turn_deg_per_stride S(u)`` (anticlockwise positive, a left turn), so
      the walked path curves; the position on the arc is its chord, in closed form;
    - rises ``lift_m L(u)`` and comes back down to the ground level of the start;
    - pitches by ``pitch_deg P(u)`` (pitch positive nose down, :func:`quaternion.from_rpy`: toe
      down after the push-off, toe up before the heel strike) and is level again at the end.

    The attitude is roll 0, pitch as above, yaw the heading (body x along the walk, z up). Position
    is C2 in time, attitude C2, so velocity, acceleration and body rate are continuous and vanish
    at the ends of every swing. Before ``t = 0`` the foot is at rest at the start.

    Parameters (units in the names): start point ``lat_deg``, ``lon_deg``, ``h_m``;
    ``duration_s``; ``initial_heading_deg`` (from East, anticlockwise); ``initial_rest_s``;
    ``stance_s`` (> 0), ``swing_s`` (> 0); ``stride_m``, ``lift_m`` (>= 0); ``pitch_deg`` (the
    excursion's amplitude, |.| < 90); ``turn_deg_per_stride``.
    """

    def __init__(self, lat_deg: float = 55.0, lon_deg: float = 37.0, h_m: float = 200.0,
                 duration_s: float = 120.0, initial_heading_deg: float = 0.0, initial_rest_s: float = 0.0,
                 stance_s: float = 0.5, swing_s: float = 0.7, stride_m: float = 1.4, lift_m: float = 0.1,
                 pitch_deg: float = 20.0, turn_deg_per_stride: float = 10.0) -> None:
        base._check_start(lat_deg, lon_deg, h_m)
        self.lat_deg, self.lon_deg, self.h_m = float(lat_deg), float(lon_deg), float(h_m)
        self.duration_s = _finite("duration_s", duration_s, 0.0, low_open=True)
        self.initial_heading_rad = _finite("initial_heading_deg", initial_heading_deg) * DEG
        self.initial_rest_s = _finite("initial_rest_s", initial_rest_s, 0.0)
        self.stance_s = _finite("stance_s", stance_s, 0.0, low_open=True)
        self.swing_s = _finite("swing_s", swing_s, 0.0, low_open=True)
        self.stride_m = _finite("stride_m", stride_m, 0.0)
        self.lift_m = _finite("lift_m", lift_m, 0.0)
        self.pitch_rad = _finite("pitch_deg", pitch_deg) * DEG
        if not abs(pitch_deg) < 90.0:
            raise ValueError(f"pitch_deg: {pitch_deg!r} must be inside (-90, 90)")
        self.turn_rad_per_stride = _finite("turn_deg_per_stride", turn_deg_per_stride) * DEG
        self.r0_e, self.c_en, self.q_en = base._start_frame(lat_deg, lon_deg, h_m)

    @property
    def stride_period_s(self) -> float:
        """One stance plus one swing, s."""
        return self.stance_s + self.swing_s

    def stance_intervals_s(self, duration_s: float | None = None) -> np.ndarray:
        """``(start, end)`` (s) of the rest intervals up to ``duration_s`` (default the trajectory's),
        (K, 2); the first also holds the initial rest."""
        end = self.duration_s if duration_s is None else float(duration_s)
        starts = self.initial_rest_s + self.stride_period_s * np.arange(
            max(0, math.floor((end - self.initial_rest_s) / self.stride_period_s)) + 1)
        intervals = np.stack((starts, starts + self.stance_s), axis=-1)
        intervals[0, 0] = 0.0
        return intervals[intervals[:, 0] <= end]

    def _chord_n(self, heading0: np.ndarray, progress: np.ndarray) -> np.ndarray:
        """Horizontal displacement (N, 2) m along the arc of length ``stride_m progress`` that starts
        at ``heading0`` (rad) and turns by ``a = turn progress``: its chord, ``2 R sin(a / 2) =
        stride_m progress sinc(a / 2)`` long (``R`` the arc's radius; no division when a = 0), in
        the direction ``heading0 + a / 2``."""
        half = 0.5 * self.turn_rad_per_stride * progress
        length = self.stride_m * progress * np.sinc(half / np.pi)
        direction = heading0 + half
        return length[:, None] * np.stack((np.cos(direction), np.sin(direction)), axis=-1)

    def truth(self, t: np.ndarray) -> Truth:
        """Truth at times ``t`` (N,) s (any order, any values)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        tau = t - self.initial_rest_s
        stride = np.maximum(np.floor(tau / self.stride_period_s), 0.0)
        u = np.clip((tau - stride * self.stride_period_s - self.stance_s) / self.swing_s, 0.0, 1.0)
        # In a stance u = 0, where every profile and derivative is exactly 0: exact rest.
        s_step, s_step1, s_step2, lift, lift1, lift2, pitch_shape, pitch_shape1 = _swing_profiles(u)

        # Where each stride starts: the sum of the chords of all earlier strides.
        n_strides = int(stride.max()) if stride.size else 0
        first_headings = self.initial_heading_rad + self.turn_rad_per_stride * np.arange(n_strides + 1)
        full = self._chord_n(first_headings[:-1], np.ones(n_strides))
        starts_n = np.concatenate((np.zeros((1, 2)), np.cumsum(full, axis=0)))
        index = stride.astype(int)
        heading0 = first_headings[index]

        heading = heading0 + self.turn_rad_per_stride * s_step
        heading_dot = self.turn_rad_per_stride * s_step1 / self.swing_s
        cos_h, sin_h = np.cos(heading), np.sin(heading)
        speed = self.stride_m * s_step1 / self.swing_s
        accel = self.stride_m * s_step2 / self.swing_s**2
        p_n = np.column_stack((starts_n[index] + self._chord_n(heading0, s_step), self.lift_m * lift))
        v_n = np.column_stack((speed * cos_h, speed * sin_h, self.lift_m * lift1 / self.swing_s))
        a_n = np.column_stack((accel * cos_h - speed * heading_dot * sin_h,
                               accel * sin_h + speed * heading_dot * cos_h,
                               self.lift_m * lift2 / self.swing_s**2))

        pitch = self.pitch_rad * pitch_shape
        pitch_dot = self.pitch_rad * pitch_shape1 / self.swing_s
        # w_nb_b of C_nb = Rz(yaw) Ry(pitch) (roll 0): Ry^T [0, 0, yaw_dot] + [0, pitch_dot, 0].
        w_nb_b = np.column_stack((-np.sin(pitch) * heading_dot, pitch_dot, np.cos(pitch) * heading_dot))
        q_nb = quat.from_rpy(np.zeros_like(pitch), pitch, heading)
        return base._truth_from_kinematics(t, self.r0_e + p_n @ self.c_en.T, v_n @ self.c_en.T,
                                              a_n @ self.c_en.T, quat.multiply(self.q_en, q_nb), w_nb_b)


# --- car --------------------------------------------------------------------------------------

# The default drive (times from the end of the initial rest, 230 s): accelerate to 15 m/s, left
# and right 90 deg turns, brake to a stop (69.5-80 s), accelerate to 20 m/s, a 180 deg left turn,
# slow to 10 m/s, a tight right turn, an S-bend, accelerate to 25 m/s, a 90 deg left turn, brake
# to rest (224.5 s). Speed areas sum to zero: it ends at rest.
DEFAULT_DRIVE_ACCEL_PULSES_M_S2 = ((0.0, 2.0, 5.5, 2.0), (60.0, 2.0, 5.5, -2.0), (80.0, 2.0, 8.0, 2.0),
                                   (130.0, 2.0, 3.0, -2.0), (175.0, 2.0, 5.5, 2.0), (210.0, 2.0, 10.5, -2.0))
DEFAULT_DRIVE_TURN_RATE_PULSES_DEG_S = ((15.0, 2.0, 8.0, 9.0), (40.0, 2.0, 8.0, -9.0),
                                        (100.0, 3.0, 17.0, 9.0), (140.0, 2.0, 4.0, -15.0),
                                        (155.0, 2.0, 2.0, 10.0), (165.0, 2.0, 2.0, -10.0),
                                        (190.0, 3.0, 12.0, 6.0))


class GroundVehicle:
    """A car on a level road: a :class:`~.trajectory.Manoeuvring` with speed and heading only.

    At rest for ``initial_rest_s``; then the along-track acceleration and heading-rate pulses
    (``[start_s, ramp_s, hold_s, amplitude]``, ``start_s`` counted from the end of the initial
    rest, >= 0) drive it. The flight-path angle is 0 (the road is the plane of the start ENU
    frame) and the heading is the course, so the velocity is ``speed`` along body x: in body,
    ``C_be v_e = [speed, 0, 0]`` (the non-holonomic constraint holds at the IMU). The pitch is 0;
    the roll is ``-atan(turn_lean_fraction speed heading_rate / g)``: 0 by default (a car),
    1 leans fully into the turns (a two-wheeler). Roll is about the velocity, so it keeps the
    constraint at the IMU; a point off the IMU sees the roll rate times its lever arm.

    Parameters (units in the names): start point ``lat_deg``, ``lon_deg``, ``h_m``;
    ``duration_s``; ``initial_rest_s``; ``initial_heading_deg`` (from East, anticlockwise);
    ``accel_pulses_m_s2``, ``turn_rate_pulses_deg_s``; ``turn_lean_fraction`` in [0, 1]. The
    speed must stay >= 0 (checked). ``drive`` is the underlying :class:`~.trajectory.Manoeuvring`.
    """

    def __init__(self, lat_deg: float = 55.0, lon_deg: float = 37.0, h_m: float = 200.0,
                 duration_s: float = 240.0, initial_rest_s: float = 10.0, initial_heading_deg: float = 0.0,
                 accel_pulses_m_s2: Sequence[Any] = DEFAULT_DRIVE_ACCEL_PULSES_M_S2,
                 turn_rate_pulses_deg_s: Sequence[Any] = DEFAULT_DRIVE_TURN_RATE_PULSES_DEG_S,
                 turn_lean_fraction: float = 0.0) -> None:
        self.initial_rest_s = _finite("initial_rest_s", initial_rest_s, 0.0)
        lean = _finite("turn_lean_fraction", turn_lean_fraction, 0.0)
        if lean > 1.0:
            raise ValueError(f"turn_lean_fraction: {turn_lean_fraction!r} must be in [0, 1]")
        pulses = {}
        for name, items in (("accel_pulses_m_s2", accel_pulses_m_s2),
                            ("turn_rate_pulses_deg_s", turn_rate_pulses_deg_s)):
            relative = base._as_pulses(name, items)
            if any(p.start_s < 0.0 for p in relative):
                raise ValueError(f"{name}: a pulse starts before the end of the initial rest (start_s < 0)")
            pulses[name] = [base.Pulse(p.start_s + self.initial_rest_s, p.ramp_s, p.hold_s, p.amplitude)
                            for p in relative]
        # An infinite g in the coordinated-bank formula makes the roll exactly 0.
        gravity = STANDARD_GRAVITY_M_S2 / lean if lean > 0.0 else math.inf
        self.turn_lean_fraction = lean
        self.drive = base.Manoeuvring(lat_deg, lon_deg, h_m, duration_s, 0.0, initial_heading_deg,
                                      flight_path_pulses_deg=(), roll_pulses_deg=(), pitch_pulses_deg=(),
                                      turn_gravity_m_s2=gravity, **pulses)
        self.lat_deg, self.lon_deg, self.h_m = self.drive.lat_deg, self.drive.lon_deg, self.drive.h_m
        self.duration_s = self.drive.duration_s
        self.r0_e, self.c_en, self.q_en = self.drive.r0_e, self.drive.c_en, self.drive.q_en

    def position_n(self, t: np.ndarray) -> np.ndarray:
        """Position in the start ENU frame relative to the start point, (N, 3) m, at ``t`` (N,) s."""
        return self.drive.position_n(t)

    def truth(self, t: np.ndarray) -> Truth:
        """Truth at times ``t`` (N,) s (any order; at rest before the first pulse and after the last,
        for the default drive)."""
        return self.drive.truth(t)


CONFIG_TYPES = {
    "stop_and_go": (StopAndGo, ("lat_deg", "lon_deg", "h_m", "duration_s", "initial_heading_deg",
                                "initial_rest_s", "stance_s", "swing_s", "stride_m", "lift_m", "pitch_deg",
                                "turn_deg_per_stride")),
    "ground_vehicle": (GroundVehicle, ("lat_deg", "lon_deg", "h_m", "duration_s", "initial_rest_s",
                                       "initial_heading_deg", "accel_pulses_m_s2", "turn_rate_pulses_deg_s",
                                       "turn_lean_fraction")),
}
"""Config ``type`` -> (constructor, accepted keys), merged into :data:`.trajectories.TRAJECTORY_TYPES`."""

CONFIG_SCALAR_KEYS = frozenset(("initial_rest_s", "stance_s", "swing_s", "stride_m", "lift_m", "pitch_deg",
                                "turn_deg_per_stride", "turn_lean_fraction"))
"""The keys of :data:`CONFIG_TYPES` that take a number (the others shared with :mod:`.trajectory`)."""
