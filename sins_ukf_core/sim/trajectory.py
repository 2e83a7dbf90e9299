"""Exact truth trajectories: position, velocity, attitude and the ideal IMU readings they imply.

Every trajectory is defined in closed form (or by quadrature accurate to ~1e-9 m) in a fixed
East-North-Up tangent frame ``n`` at the start point; since that frame is fixed to the Earth,
ECEF quantities follow from ``r_e = r0_e + C_en p_n``, ``v_e = C_en v_n``, ``a_e = C_en a_n``,
``q_eb = q_en o q_nb`` and ``w_eb_b = w_nb_b``.

The ideal readings use the filter's own Earth model (``dv_e/dt = C_eb f_b - 2 Omega_ie v_e + g_e``
with ``g_e`` = :func:`earth.gravity_ecef`), so a filter fed noise-free data has no model error:

- specific force ``f_b = C_be (a_e + 2 omega_ie^e x v_e - g_e(r_e))``;
- body rate ``w_ib_b = w_eb_b + C_be omega_ie^e``.

Body frame: FLU (x forward, y left, z up); attitude angles follow :func:`quaternion.from_rpy`
(``C_nb = Rz(yaw) Ry(pitch) Rx(roll)``, yaw anticlockwise from East, pitch positive nose down,
roll positive right side down).

The aided-navigation trajectories are in :mod:`.trajectory_aided` (built on this module's
helpers); every type by its configuration name, in :mod:`.trajectories`.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import earth
from .. import quaternion as quat
from ..constants import DEG, STANDARD_GRAVITY_M_S2

__all__ = ["Manoeuvring", "Pulse", "Truth", "UniformAcceleration", "stationary"]


@dataclass(frozen=True)
class Truth:
    """True navigation state and ideal IMU readings at ``N`` instants.

    ``t`` (N,) s; ``r_e`` (N, 3) m ECEF; ``v_e`` (N, 3) m/s ECEF; ``q_eb`` (N, 4) body to ECEF;
    ``f_b`` (N, 3) specific force in body, m/s^2; ``w_ib_b`` (N, 3) body rate relative to
    inertial space, in body, rad/s.
    """

    t: np.ndarray
    r_e: np.ndarray
    v_e: np.ndarray
    q_eb: np.ndarray
    f_b: np.ndarray
    w_ib_b: np.ndarray

    def __len__(self) -> int:
        return int(np.shape(self.t)[0])

    def __getitem__(self, index: Any) -> Truth:
        """The same instants selected by ``index`` (an int keeps a length-1 time axis)."""
        if isinstance(index, int | np.integer):
            index = slice(int(index), int(index) + 1 if index != -1 else None)
        return Truth(self.t[index], self.r_e[index], self.v_e[index], self.q_eb[index],
                     self.f_b[index], self.w_ib_b[index])

    @property
    def w_eb_b(self) -> np.ndarray:
        """Body rate relative to the Earth, in body, rad/s, (N, 3): ``w_ib_b - C_be omega_ie^e``."""
        return self.w_ib_b - quat.rotate(quat.conjugate(self.q_eb), earth.OMEGA_IE_E)

    @property
    def lla(self) -> np.ndarray:
        """Geodetic ``[lat_rad, lon_rad, h_m]``, (N, 3)."""
        return earth.ecef_to_geodetic(self.r_e)


def interval_means(trajectory: Any, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What an IMU that outputs interval means reads at stamps ``t`` ``(N,)`` (s, increasing): the
    means of the true specific force (m/s^2) and rate (rad/s) over the interval that ends at each
    stamp, from the stamp before (the first: as long as the second), ``(N, 3)`` each: its
    delta-velocity and delta-angle over the interval, divided by it. Of any trajectory with
    ``truth(t)``.

    By 8-point Gauss-Legendre quadrature on each interval: exact for polynomials of degree 15, so
    for these smooth profiles far below the integration errors the means are used to measure, but
    in the few intervals that straddle a pulse's breakpoint (where a higher derivative jumps)."""
    t = np.asarray(t, dtype=float)
    start = np.concatenate(([2.0 * t[0] - t[1]], t[:-1]))
    nodes = (start[:, None] + 0.5 * (t - start)[:, None] * (_GL_NODES + 1.0)).ravel()
    at_nodes = trajectory.truth(nodes)
    weights = 0.5 * _GL_WEIGHTS
    mean = [np.einsum("n,knj->kj", weights, a.reshape(len(t), len(_GL_NODES), 3))
            for a in (at_nodes.f_b, at_nodes.w_ib_b)]
    return mean[0], mean[1]


def _truth_from_kinematics(t: np.ndarray, r_e: np.ndarray, v_e: np.ndarray, a_e: np.ndarray,
                           q_eb: np.ndarray, w_eb_b: np.ndarray) -> Truth:
    """Ideal IMU readings of an exact ECEF motion; all arrays (N, ...) as in :class:`Truth`."""
    q_be = quat.conjugate(q_eb)
    f_e = a_e + 2.0 * np.cross(earth.OMEGA_IE_E, v_e) - earth.gravity_ecef(r_e)
    f_b = quat.rotate(q_be, f_e)
    w_ib_b = w_eb_b + quat.rotate(q_be, earth.OMEGA_IE_E)
    return Truth(t=t, r_e=r_e, v_e=v_e, q_eb=quat.normalize(q_eb), f_b=f_b, w_ib_b=w_ib_b)


def _start_frame(lat_deg: float, lon_deg: float, h_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``r0_e`` (3,) m, ``C_en`` (3, 3) and ``q_en`` (4,) of the ENU frame at the start point."""
    lat, lon = lat_deg * DEG, lon_deg * DEG
    r0_e = earth.geodetic_to_ecef(lat, lon, h_m)
    c_en = earth.dcm_ecef_from_enu(lat, lon)
    return r0_e, c_en, quat.from_dcm(c_en)


def _vector3(name: str, value: Any) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: expected 3 finite numbers, got {value!r}")
    return array


def _check_start(lat_deg: float, lon_deg: float, h_m: float) -> None:
    if not -90.0 <= lat_deg <= 90.0:
        raise ValueError(f"lat_deg: {lat_deg!r} is outside [-90, 90]")
    if not -180.0 <= lon_deg <= 360.0:
        raise ValueError(f"lon_deg: {lon_deg!r} is outside [-180, 360]")
    if not -1e4 <= h_m <= 1e7:
        raise ValueError(f"h_m: {h_m!r} is outside [-1e4, 1e7]")


class UniformAcceleration:
    """The study's "uniformly accelerated motion in space", all in closed form.

    In the fixed ENU frame at the start: ``p_n(t) = v0 t + a t^2 / 2``; attitude
    ``q_eb(t) = q_eb0 o exp(w_eb_b t)`` (constant body rate relative to the Earth).

    Parameters: ``lat_deg``, ``lon_deg`` (deg) and ``h_m`` (m, ellipsoidal) of the start point;
    ``v0_enu_m_s`` initial velocity in ENU (m/s); ``a_enu_m_s2`` constant acceleration in ENU
    (m/s^2; the default [12, 16, 0] has the study's 20 m/s^2 magnitude); ``rpy0_deg`` initial
    roll, pitch, yaw of the FLU body in ENU (deg); ``w_eb_b_rad_s`` constant body rate relative
    to the Earth, in body (rad/s); ``duration_s`` the nominal run length (s).

    Note: with the default level attitude and yaw 0 (body x East) the specific force per axis is
    [12, 16, 9.8] m/s^2, inside the ADIS16354's +-1.7 g; other attitudes can saturate it.
    """

    def __init__(self, lat_deg: float = 55.0, lon_deg: float = 37.0, h_m: float = 200.0,
                 v0_enu_m_s: Sequence[float] = (0.0, 0.0, 0.0),
                 a_enu_m_s2: Sequence[float] = (12.0, 16.0, 0.0),
                 rpy0_deg: Sequence[float] = (0.0, 0.0, 0.0),
                 w_eb_b_rad_s: Sequence[float] = (0.0, 0.0, 0.0),
                 duration_s: float = 60.0) -> None:
        _check_start(lat_deg, lon_deg, h_m)
        if not duration_s > 0.0:
            raise ValueError(f"duration_s: {duration_s!r} must be > 0")
        self.lat_deg, self.lon_deg, self.h_m = float(lat_deg), float(lon_deg), float(h_m)
        self.v0_n = _vector3("v0_enu_m_s", v0_enu_m_s)
        self.a_n = _vector3("a_enu_m_s2", a_enu_m_s2)
        self.rpy0_rad = _vector3("rpy0_deg", rpy0_deg) * DEG
        self.w_eb_b = _vector3("w_eb_b_rad_s", w_eb_b_rad_s)
        self.duration_s = float(duration_s)
        self.r0_e, self.c_en, self.q_en = _start_frame(lat_deg, lon_deg, h_m)
        self.q_nb0 = quat.from_rpy(*self.rpy0_rad)
        self.q_eb0 = quat.multiply(self.q_en, self.q_nb0)

    def truth(self, t: np.ndarray) -> Truth:
        """Truth at times ``t`` (N,) s (any order, any values)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        tc = t[:, None]
        p_n = self.v0_n * tc + 0.5 * self.a_n * tc**2
        v_n = self.v0_n + self.a_n * tc
        a_n = np.broadcast_to(self.a_n, v_n.shape)
        r_e = self.r0_e + p_n @ self.c_en.T
        q_eb = quat.multiply(self.q_eb0, quat.exp(self.w_eb_b * tc))
        w_eb_b = np.broadcast_to(self.w_eb_b, v_n.shape)
        return _truth_from_kinematics(t, r_e, v_n @ self.c_en.T, a_n @ self.c_en.T, q_eb, w_eb_b)


def stationary(lat_deg: float = 55.0, lon_deg: float = 37.0, h_m: float = 200.0,
               rpy0_deg: Sequence[float] = (0.0, 0.0, 0.0), duration_s: float = 60.0) -> UniformAcceleration:
    """An IMU at rest on the Earth: :class:`UniformAcceleration` with zero velocity and acceleration."""
    return UniformAcceleration(lat_deg, lon_deg, h_m, v0_enu_m_s=(0.0, 0.0, 0.0),
                               a_enu_m_s2=(0.0, 0.0, 0.0), rpy0_deg=rpy0_deg, duration_s=duration_s)


@dataclass(frozen=True)
class Pulse:
    """A smoothed boxcar: 0 before ``start_s``, a raised-cosine ramp of ``ramp_s`` up to
    ``amplitude``, held for ``hold_s``, a raised-cosine ramp of ``ramp_s`` back to 0 (times in s;
    the unit of ``amplitude`` is that of the profile it belongs to)."""

    start_s: float
    ramp_s: float
    hold_s: float
    amplitude: float

    def __post_init__(self) -> None:
        values = (self.start_s, self.ramp_s, self.hold_s, self.amplitude)
        if not all(np.isfinite(values)):
            raise ValueError(f"pulse {values}: values must be finite")
        if self.ramp_s <= 0.0 or self.hold_s < 0.0:
            raise ValueError(f"pulse {values}: needs ramp_s > 0 and hold_s >= 0")

    @property
    def end_s(self) -> float:
        return self.start_s + 2.0 * self.ramp_s + self.hold_s

    @property
    def area(self) -> float:
        """Integral of the pulse over all time (amplitude unit times s)."""
        return self.amplitude * (self.ramp_s + self.hold_s)

    @property
    def breakpoints_s(self) -> tuple[float, float, float, float]:
        up = self.start_s + self.ramp_s
        return self.start_s, up, up + self.hold_s, self.end_s


def _step_value(u: np.ndarray) -> np.ndarray:
    """Raised-cosine step at ramp fraction ``u`` in [0, 1]."""
    return 0.5 * (1.0 - np.cos(np.pi * u))


def _step_integral(t: np.ndarray, t0: float, ramp_s: float, u: np.ndarray) -> np.ndarray:
    """Integral from -inf of the step (s); past the ramp it grows linearly from ramp_s / 2."""
    return ramp_s * (0.5 * u - np.sin(np.pi * u) / (2.0 * np.pi)) + np.maximum(t - t0 - ramp_s, 0.0)


def _step(t: np.ndarray, t0: float, ramp_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Raised-cosine step from 0 (t <= t0) to 1 (t >= t0 + ramp): value, integral from -inf
    (s), first and second derivative (1/s, 1/s^2); each shaped like ``t``."""
    u = np.clip((t - t0) / ramp_s, 0.0, 1.0)
    inside = (t > t0) & (t < t0 + ramp_s)
    rate = np.where(inside, 0.5 * np.pi / ramp_s * np.sin(np.pi * u), 0.0)
    rate2 = np.where(inside, 0.5 * (np.pi / ramp_s) ** 2 * np.cos(np.pi * u), 0.0)
    return _step_value(u), _step_integral(t, t0, ramp_s, u), rate, rate2


def _pulse_sum(pulses: Sequence[Pulse],
               t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sum of pulses at ``t``: value, integral from -inf, first and second derivative."""
    total = [np.zeros_like(t) for _ in range(4)]
    for pulse in pulses:
        fall_s = pulse.start_s + pulse.ramp_s + pulse.hold_s
        rise = _step(t, pulse.start_s, pulse.ramp_s)
        fall = _step(t, fall_s, pulse.ramp_s)
        for k in range(4):
            total[k] += pulse.amplitude * (rise[k] - fall[k])
    return total[0], total[1], total[2], total[3]


def _pulse_part(pulses: Sequence[Pulse], t: np.ndarray, integral: bool) -> np.ndarray:
    """Value (or, with ``integral``, the integral from -inf) alone of a sum of pulses: the cheap
    path for the quadrature nodes, which need nothing else."""
    total = np.zeros_like(t)
    for p in pulses:
        fall_s = p.start_s + p.ramp_s + p.hold_s
        for t0, sign in ((p.start_s, 1.0), (fall_s, -1.0)):
            u = np.clip((t - t0) / p.ramp_s, 0.0, 1.0)
            part = _step_integral(t, t0, p.ramp_s, u) if integral else _step_value(u)
            total += sign * p.amplitude * part
    return total


def _as_pulses(name: str, items: Sequence[Any]) -> tuple[Pulse, ...]:
    pulses = []
    for item in items:
        if isinstance(item, Pulse):
            pulses.append(item)
            continue
        if isinstance(item, Mapping):
            unknown = sorted(set(item) - {"start_s", "ramp_s", "hold_s", "amplitude"})
            if unknown:
                raise ValueError(f"{name}: unknown pulse key(s) {', '.join(unknown)}")
            try:
                pulses.append(Pulse(**{k: float(v) for k, v in item.items()}))
            except (TypeError, ValueError) as error:
                raise ValueError(f"{name}: {error}") from None
            continue
        values = list(item) if isinstance(item, list | tuple | np.ndarray) else []
        if len(values) != 4:
            raise ValueError(f"{name}: a pulse is [start_s, ramp_s, hold_s, amplitude], got {item!r}")
        try:
            pulses.append(Pulse(*(float(v) for v in values)))
        except (TypeError, ValueError) as error:
            raise ValueError(f"{name}: {error}") from None
    return tuple(pulses)


# The default manoeuvre (180 s): rest (0-20 s), accelerate to 30 m/s, left turn, climb, descent,
# right turn while accelerating to 42 m/s, uncoordinated roll and pitch swings (gravity on every
# accelerometer axis), a tight left turn with a climb and a pitch swing in it (roll, pitch and yaw
# changing at once), braking to rest (150-166 s), rest. Speed areas sum to zero: it ends at rest.
DEFAULT_ACCEL_PULSES_M_S2 = ((20.0, 2.0, 10.0, 2.5), (96.0, 2.0, 6.0, 1.5), (150.0, 2.0, 12.0, -3.0))
DEFAULT_TURN_RATE_PULSES_DEG_S = ((38.0, 3.0, 12.0, 8.0), (92.0, 3.0, 10.0, -10.0), (136.0, 2.0, 6.0, 10.0))
DEFAULT_FLIGHT_PATH_PULSES_DEG = ((60.0, 3.0, 10.0, 8.0), (78.0, 3.0, 6.0, -6.0), (140.0, 2.0, 4.0, 5.0))
DEFAULT_ROLL_PULSES_DEG = ((110.0, 1.5, 2.0, 20.0), (116.0, 1.5, 2.0, -20.0))
DEFAULT_PITCH_PULSES_DEG = ((122.0, 1.5, 1.0, 10.0), (145.0, 1.0, 1.0, -8.0))

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(8)
_QUADRATURE_CELL_S = 0.25


class Manoeuvring:
    """A manoeuvring flight exciting every IMU axis: turns, climbs, accelerations and stops.

    Built in the fixed ENU frame at the start from smoothed boxcar profiles (:class:`Pulse`,
    raised-cosine ramps) with analytic integrals and derivatives:

    - speed ``s(t) = initial_speed + integral(accel pulses)`` (m/s);
    - heading ``psi(t) = initial_heading + integral(turn-rate pulses)`` (rad, from East,
      anticlockwise); flight-path angle ``gamma(t)`` = flight-path pulses (rad, up positive);
    - ``v_n = s [cos g cos psi, cos g sin psi, sin g]`` and its derivative in closed form; the
      position is the integral of ``v_n``, by 8-point Gauss-Legendre quadrature on cells no longer
      than 0.25 s that never straddle a pulse breakpoint (error ~1e-9 m), so the truth at a time
      does not depend on which other times are asked for;
    - attitude: yaw ``psi``, pitch ``-gamma + pitch pulses`` (nose up when climbing), roll
      ``-atan(s psi_dot / g) + roll pulses`` (coordinated turn, left turn -> left side down), the
      body rate from the analytic Euler-angle rates.

    Parameters (units in the names): start point ``lat_deg``, ``lon_deg``, ``h_m``;
    ``duration_s``; ``initial_speed_m_s``; ``initial_heading_deg``; pulse lists, each pulse
    ``[start_s, ramp_s, hold_s, amplitude]``: ``accel_pulses_m_s2`` (along-track acceleration),
    ``turn_rate_pulses_deg_s`` (heading rate), ``flight_path_pulses_deg`` (flight-path angle),
    ``roll_pulses_deg`` and ``pitch_pulses_deg`` (attitude offsets on top of the coordinated
    attitude); ``turn_gravity_m_s2`` the g of the coordinated-bank formula. The speed must
    stay >= 0 (checked).
    """

    def __init__(self, lat_deg: float = 55.0, lon_deg: float = 37.0, h_m: float = 200.0,
                 duration_s: float = 180.0, initial_speed_m_s: float = 0.0, initial_heading_deg: float = 0.0,
                 accel_pulses_m_s2: Sequence[Any] = DEFAULT_ACCEL_PULSES_M_S2,
                 turn_rate_pulses_deg_s: Sequence[Any] = DEFAULT_TURN_RATE_PULSES_DEG_S,
                 flight_path_pulses_deg: Sequence[Any] = DEFAULT_FLIGHT_PATH_PULSES_DEG,
                 roll_pulses_deg: Sequence[Any] = DEFAULT_ROLL_PULSES_DEG,
                 pitch_pulses_deg: Sequence[Any] = DEFAULT_PITCH_PULSES_DEG,
                 turn_gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> None:
        _check_start(lat_deg, lon_deg, h_m)
        if not duration_s > 0.0:
            raise ValueError(f"duration_s: {duration_s!r} must be > 0")
        if not initial_speed_m_s >= 0.0:
            raise ValueError(f"initial_speed_m_s: {initial_speed_m_s!r} must be >= 0")
        if not turn_gravity_m_s2 > 0.0:
            raise ValueError(f"turn_gravity_m_s2: {turn_gravity_m_s2!r} must be > 0")
        self.lat_deg, self.lon_deg, self.h_m = float(lat_deg), float(lon_deg), float(h_m)
        self.duration_s = float(duration_s)
        self.initial_speed_m_s = float(initial_speed_m_s)
        self.initial_heading_rad = float(initial_heading_deg) * DEG
        self.turn_gravity_m_s2 = float(turn_gravity_m_s2)
        self.accel_pulses = _as_pulses("accel_pulses_m_s2", accel_pulses_m_s2)
        self.turn_rate_pulses = self._scaled(_as_pulses("turn_rate_pulses_deg_s", turn_rate_pulses_deg_s))
        self.flight_path_pulses = self._scaled(_as_pulses("flight_path_pulses_deg", flight_path_pulses_deg))
        self.roll_pulses = self._scaled(_as_pulses("roll_pulses_deg", roll_pulses_deg))
        self.pitch_pulses = self._scaled(_as_pulses("pitch_pulses_deg", pitch_pulses_deg))
        self.r0_e, self.c_en, self.q_en = _start_frame(lat_deg, lon_deg, h_m)
        self._grid_s, self._p_grid_n = self._build_quadrature_grid()

    @staticmethod
    def _scaled(pulses: tuple[Pulse, ...]) -> tuple[Pulse, ...]:
        """Degree amplitudes to radians."""
        return tuple(Pulse(p.start_s, p.ramp_s, p.hold_s, p.amplitude * DEG) for p in pulses)

    def _all_pulses(self) -> tuple[Pulse, ...]:
        return (self.accel_pulses + self.turn_rate_pulses + self.flight_path_pulses
                + self.roll_pulses + self.pitch_pulses)

    def _build_quadrature_grid(self) -> tuple[np.ndarray, np.ndarray]:
        breakpoints = [b for p in self._all_pulses() for b in p.breakpoints_s]
        t_end = max([self.duration_s, *breakpoints])
        t_begin = min([0.0, *breakpoints])
        knots = np.unique(np.concatenate((np.array([*breakpoints, t_begin, t_end]), np.array([0.0]))))
        # Subdivide every knot interval into equal cells no longer than the quadrature cell.
        cells = []
        for a, b in itertools.pairwise(knots):
            n = max(1, int(np.ceil((b - a) / _QUADRATURE_CELL_S)))
            cells.append(np.linspace(a, b, n + 1)[:-1])
        grid = np.concatenate([*cells, knots[-1:]])
        speed = self._profiles(grid)[0]
        if np.min(speed) < -1e-9:
            raise ValueError(f"accel_pulses_m_s2: the speed becomes negative ({np.min(speed):.3g} m/s at "
                             f"t = {grid[np.argmin(speed)]:.3g} s)")
        increments = self._integrate_v_n(grid[:-1], grid[1:])
        p_grid = np.concatenate((np.zeros((1, 3)), np.cumsum(increments, axis=0)))
        # Position is zero at t = 0 by definition.
        p_grid -= p_grid[np.searchsorted(grid, 0.0)]
        return grid, p_grid

    def _profiles(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """speed m/s, its rate m/s^2; heading rad, its rate rad/s and acceleration rad/s^2;
        flight-path angle rad and rate rad/s; roll and pitch offsets rad and rates rad/s."""
        accel, speed_gain, _, _ = _pulse_sum(self.accel_pulses, t)
        turn, heading_gain, turn_rate, _ = _pulse_sum(self.turn_rate_pulses, t)
        gamma, _, gamma_dot, _ = _pulse_sum(self.flight_path_pulses, t)
        roll, _, roll_dot, _ = _pulse_sum(self.roll_pulses, t)
        pitch, _, pitch_dot, _ = _pulse_sum(self.pitch_pulses, t)
        speed = self.initial_speed_m_s + speed_gain
        heading = self.initial_heading_rad + heading_gain
        return speed, accel, heading, turn, turn_rate, gamma, gamma_dot, roll, roll_dot, pitch, pitch_dot

    def _v_n(self, t: np.ndarray) -> np.ndarray:
        # Only the three profiles velocity needs: the quadrature evaluates this at 8 nodes per sample.
        speed = self.initial_speed_m_s + _pulse_part(self.accel_pulses, t, integral=True)
        heading = self.initial_heading_rad + _pulse_part(self.turn_rate_pulses, t, integral=True)
        gamma = _pulse_part(self.flight_path_pulses, t, integral=False)
        return speed[..., None] * _direction(gamma, heading)

    def _integrate_v_n(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Integral of ``v_n`` from ``a`` to ``b`` (N,) s, (N, 3) m, each within one smooth cell."""
        half = 0.5 * (b - a)
        nodes = (0.5 * (a + b))[:, None] + half[:, None] * _GL_NODES
        return half[:, None] * np.einsum("k,nkj->nj", _GL_WEIGHTS, self._v_n(nodes))

    def position_n(self, t: np.ndarray) -> np.ndarray:
        """Position in the start ENU frame relative to the start point, (N, 3) m, at ``t`` (N,) s."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k = np.clip(np.searchsorted(self._grid_s, t, side="right") - 1, 0, len(self._grid_s) - 1)
        return self._p_grid_n[k] + self._integrate_v_n(self._grid_s[k], t)

    def truth(self, t: np.ndarray) -> Truth:
        """Truth at times ``t`` (N,) s (any order; before the first and after the last pulse the
        motion continues at constant velocity, at rest for the default profile)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        (speed, accel, heading, turn, turn_rate, gamma, gamma_dot,
         roll_offset, roll_offset_dot, pitch_offset, pitch_offset_dot) = self._profiles(t)
        u = _direction(gamma, heading)
        cg, sg = np.cos(gamma), np.sin(gamma)
        ch, sh = np.cos(heading), np.sin(heading)
        du_dgamma = np.stack((-sg * ch, -sg * sh, cg), axis=-1)
        du_dheading = np.stack((-cg * sh, cg * ch, np.zeros_like(cg)), axis=-1)
        v_n = speed[:, None] * u
        a_n = (accel[:, None] * u
               + speed[:, None] * (gamma_dot[:, None] * du_dgamma + turn[:, None] * du_dheading))

        g = self.turn_gravity_m_s2
        x = speed * turn / g
        x_dot = (accel * turn + speed * turn_rate) / g
        roll = -np.arctan(x) + roll_offset
        roll_dot = -x_dot / (1.0 + x**2) + roll_offset_dot
        pitch = -gamma + pitch_offset
        pitch_dot = -gamma_dot + pitch_offset_dot
        yaw, yaw_dot = heading, turn
        # w_nb_b = Rx^T Ry^T [0, 0, yaw_dot] + Rx^T [0, pitch_dot, 0] + [roll_dot, 0, 0].
        cr, sr = np.cos(roll), np.sin(roll)
        cp, sp = np.cos(pitch), np.sin(pitch)
        w_nb_b = np.stack((roll_dot - sp * yaw_dot,
                           cr * pitch_dot + sr * cp * yaw_dot,
                           -sr * pitch_dot + cr * cp * yaw_dot), axis=-1)
        q_nb = quat.from_rpy(roll, pitch, yaw)

        r_e = self.r0_e + self.position_n(t) @ self.c_en.T
        return _truth_from_kinematics(t, r_e, v_n @ self.c_en.T, a_n @ self.c_en.T,
                                      quat.multiply(self.q_en, q_nb), w_nb_b)


def _direction(gamma: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Unit ENU vector of flight-path angle and heading (rad), shape ``gamma.shape + (3,)``."""
    cg = np.cos(gamma)
    return np.stack((cg * np.cos(heading), cg * np.sin(heading), np.sin(gamma)), axis=-1)
