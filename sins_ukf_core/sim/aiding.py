"""Simulated aiding sensors on exact truth trajectories: a GNSS receiver and a wheel odometer.

Each sensor is a frozen dataclass of its parameters (units in the names) with one method that
reads a trajectory (anything with ``truth(t) -> Truth``, see :mod:`.trajectory`) over
``(0, duration_s]`` and returns the readings with the truth they came from.

Frames: ECEF ``e``; the local East-North-Up frame ``n`` at the sensor's true position; body
``b`` = FLU (base_link, x forward, y left, z up). A lever arm ``l_b`` (m, body axes) places the
sensor relative to the IMU; the sensor point moves with

- ``r_e + C_eb l_b`` (position) and ``v_e + C_eb (w_eb_b x l_b)`` (velocity, ECEF);
- ``C_be v_e + w_eb_b x l_b`` (the same velocity in body axes).

Epochs: reading ``k`` is at ``k / rate_hz`` s for ``k >= 1`` up to ``duration_s``; epochs inside an
outage ``[start_s, end_s]`` (closed) are dropped. Every error is drawn on the full grid before the
drop, so an outage removes readings without changing the others.

Random streams, as :class:`.imu.SimulatedImu`: run ``i`` of seed ``seed`` uses
``SeedSequence(SeedSequence(seed).entropy, spawn_key=(i, source))`` with one source per error, and
numbers distinct from the IMU's and each other's, so one seed can drive every sensor of a run
without correlating them. ``runs=None`` gives run 0 without a run axis; ``runs=R`` gives runs
``0..R-1`` on a leading axis, run 0 equal to the ``runs=None`` data.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from scipy.signal import lfilter

from .. import earth
from .. import quaternion as quat
from .trajectory import Truth

__all__ = ["GnssFixes", "GnssReceiver", "WheelOdometer", "WheelSpeeds"]

_GNSS_WHITE, _GNSS_MARKOV, _GNSS_OUTLIER, _GNSS_VELOCITY = 10, 11, 12, 13
_ODOMETER_NOISE, _ODOMETER_SCALE, _ODOMETER_SLIP = 20, 21, 22


class _HasTruth(Protocol):
    def truth(self, t: np.ndarray) -> Truth: ...


# --- shared helpers ---------------------------------------------------------------------------


def _spans(name: str, spans: Sequence[Any], width: int) -> tuple[tuple[Any, ...], ...]:
    """``spans`` as a tuple of tuples ``(start_s, end_s, ...)`` of ``width`` items, start <= end."""
    out = []
    for span in spans:
        items = tuple(span)
        if len(items) != width:
            raise ValueError(f"{name}: expected {width} items per span, got {span!r}")
        start, end = float(items[0]), float(items[1])
        if not (math.isfinite(start) and math.isfinite(end) and start <= end):
            raise ValueError(f"{name}: {span!r} needs finite start_s <= end_s")
        out.append((start, end, *items[2:]))
    return tuple(out)


def _vector3(name: str, value: Any) -> tuple[float, float, float]:
    array = np.asarray(value, dtype=float)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: expected 3 finite numbers, got {value!r}")
    return tuple(float(v) for v in array)


def _check_non_negative(owner: Any, names: Sequence[str]) -> None:
    for name in names:
        value = getattr(owner, name)
        if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name}: {value!r} must be a finite number >= 0")


def _check_rate_and_probability(rate_hz: float, probability_name: str, probability: float) -> None:
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ValueError(f"rate_hz: {rate_hz!r} must be > 0")
    if not 0.0 <= probability <= 1.0:
        raise ValueError(f"{probability_name}: {probability!r} must be in [0, 1]")


def _epochs(rate_hz: float, duration_s: float | None, trajectory: Any,
            outages_s: Sequence[tuple[float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """All epochs ``k / rate_hz`` (k >= 1) up to the duration (s) and the mask of those outside
    every outage; the duration defaults to ``trajectory.duration_s``."""
    if duration_s is None:
        duration_s = getattr(trajectory, "duration_s", None)
        if duration_s is None:
            raise ValueError("duration_s: not given and the trajectory has none")
    if not (isinstance(duration_s, int | float) and math.isfinite(duration_s) and duration_s >= 0.0):
        raise ValueError(f"duration_s: {duration_s!r} must be a non-negative number")
    # The small tolerance keeps an epoch exactly at duration_s despite rounding.
    t = np.arange(1, math.floor(duration_s * rate_hz + 1e-9) + 1) / rate_hz
    kept = np.ones(t.shape, dtype=bool)
    for start, end in outages_s:
        kept &= ~((t >= start) & (t <= end))
    return t, kept


def _run_list(runs: int | None) -> list[int]:
    if runs is None:
        return [0]
    if isinstance(runs, bool) or not isinstance(runs, int | np.integer) or runs < 1:
        raise ValueError(f"runs: {runs!r} must be a positive integer or None")
    return list(range(int(runs)))


def _entropy(seed: int | None) -> int:
    """The root entropy of ``seed`` (None: fresh entropy), drawn once per call of a sensor."""
    return np.random.SeedSequence(seed).entropy


def _streams(entropy: int, runs: list[int], source: int) -> list[np.random.Generator]:
    """One generator per run for one error source."""
    return [np.random.default_rng(np.random.SeedSequence(entropy, spawn_key=(run, source))) for run in runs]


def _normal(rngs: list[np.random.Generator], shape: tuple[int, ...]) -> np.ndarray:
    """Standard normal draws, (runs, *shape), one generator per run."""
    return np.stack([rng.standard_normal(shape) for rng in rngs])


def _sensor_point(truth: Truth, lever_arm_b_m: Sequence[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ECEF position (N, 3) m and velocity (N, 3) m/s of the point at ``lever_arm_b_m`` (body axes,
    m), and its velocity in body axes (N, 3) m/s."""
    lever = np.asarray(lever_arm_b_m, dtype=float)
    rotation_velocity_b = np.cross(truth.w_eb_b, lever)
    r_e = truth.r_e + quat.rotate(truth.q_eb, lever)
    v_e = truth.v_e + quat.rotate(truth.q_eb, rotation_velocity_b)
    v_b = quat.rotate(quat.conjugate(truth.q_eb), truth.v_e) + rotation_velocity_b
    return r_e, v_e, v_b


# --- GNSS -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GnssFixes:
    """GNSS fixes of one run (arrays ``(N, ...)``) or a batch (``(R, N, ...)``, marked ``(R,)``).

    ``t`` (N,) s; ``lla`` ((R,) N, 3) antenna ``[lat rad, lon rad, h m]``; ``covariance_enu_m2``
    (N, 3, 3) the declared position covariance, ENU at the fix, m^2; ``v_enu_m_s`` ((R,) N, 3) the
    antenna velocity in ENU at the fix, m/s; ``velocity_covariance_enu`` (N, 3, 3) its declared
    covariance, m^2/s^2; ``outlier`` ((R,) N) bool, the fixes with an outlier jump (random or a
    span); truth: ``antenna_r_e_m`` (N, 3) ECEF m and ``antenna_v_e_m_s`` (N, 3) ECEF m/s of the
    antenna, and the IMU's ``truth`` at ``t``.
    """

    t: np.ndarray
    lla: np.ndarray
    covariance_enu_m2: np.ndarray
    v_enu_m_s: np.ndarray
    velocity_covariance_enu: np.ndarray
    outlier: np.ndarray
    antenna_r_e_m: np.ndarray
    antenna_v_e_m_s: np.ndarray
    truth: Truth


@dataclass(frozen=True)
class GnssReceiver:
    """A GNSS receiver's position and velocity fixes of an antenna at ``lever_arm_b_m``.

    Position error, per ENU axis at the fix (m): white noise (``horizontal_std_m`` on East and on
    North each, ``vertical_std_m`` on Up) plus a first-order Gauss-Markov error (steady-state stds
    ``correlated_horizontal_std_m``, ``correlated_vertical_std_m``, correlation time
    ``correlation_time_s`` > 0 when either std is; started in steady state; 0 = off: multipath,
    atmosphere) plus outliers: each fix, with ``outlier_probability``, jumps by
    ``N(0, outlier_std_m^2)`` on each ENU axis, and every fix in an ``outlier_spans_s`` item
    ``(start_s, end_s, offset_enu_m[3])`` (closed interval) is shifted by exactly that offset.
    Velocity: white noise ``velocity_std_m_s`` per ENU axis, no outliers. No fixes in an
    ``outages_s`` item ``(start_s, end_s)``.

    The receiver declares ``diag(declared_std_m^2)`` (ENU, ``[h, h, v]`` m; default: the white
    stds, as a receiver that knows nothing of its correlated errors or outliers) and
    ``velocity_std_m_s^2 I``.
    """

    rate_hz: float = 1.0
    horizontal_std_m: float = 1.5
    vertical_std_m: float = 3.0
    correlated_horizontal_std_m: float = 0.0
    correlated_vertical_std_m: float = 0.0
    correlation_time_s: float = 0.0
    outages_s: Sequence[tuple[float, float]] = ()
    outlier_probability: float = 0.0
    outlier_std_m: float = 30.0
    outlier_spans_s: Sequence[tuple[float, float, Sequence[float]]] = ()
    lever_arm_b_m: Sequence[float] = (0.0, 0.0, 0.0)
    declared_std_m: Sequence[float] | None = None
    velocity_std_m_s: float = 0.1

    def __post_init__(self) -> None:
        _check_non_negative(self, ("horizontal_std_m", "vertical_std_m", "correlated_horizontal_std_m",
                                   "correlated_vertical_std_m", "correlation_time_s", "outlier_std_m",
                                   "velocity_std_m_s"))
        _check_rate_and_probability(self.rate_hz, "outlier_probability", self.outlier_probability)
        correlated = self.correlated_horizontal_std_m > 0.0 or self.correlated_vertical_std_m > 0.0
        if correlated and not self.correlation_time_s > 0.0:
            raise ValueError("correlation_time_s: must be > 0 when a correlated std is")
        spans = tuple((start, end, _vector3("outlier_spans_s", offset))
                      for start, end, offset in _spans("outlier_spans_s", self.outlier_spans_s, 3))
        declared = (self.horizontal_std_m, self.horizontal_std_m, self.vertical_std_m)
        if self.declared_std_m is not None:
            declared = _vector3("declared_std_m", self.declared_std_m)
        # Frozen: the sequences become tuples through object.__setattr__ (hashable, immutable).
        for name, value in (("outages_s", _spans("outages_s", self.outages_s, 2)), ("outlier_spans_s", spans),
                            ("lever_arm_b_m", _vector3("lever_arm_b_m", self.lever_arm_b_m)),
                            ("declared_std_m", declared)):
            object.__setattr__(self, name, value)

    def fixes(self, trajectory: _HasTruth, duration_s: float | None = None, seed: int | None = None,
              runs: int | None = None) -> GnssFixes:
        """Fixes over ``(0, duration_s]`` (default ``trajectory.duration_s``); ``seed`` an int (None:
        fresh entropy, not reproducible); ``runs`` None or a count, see the module docstring."""
        t_all, kept = _epochs(self.rate_hz, duration_s, trajectory, self.outages_s)
        run_ids, entropy = _run_list(runs), _entropy(seed)
        error_n = self._position_errors(t_all, entropy, run_ids)
        random_outlier, error_n = self._random_outliers(len(t_all), entropy, run_ids, error_n)
        span_outlier = np.zeros(t_all.shape, dtype=bool)
        for start, end, offset_enu_m in self.outlier_spans_s:
            inside = (t_all >= start) & (t_all <= end)
            error_n[:, inside] += np.asarray(offset_enu_m)
            span_outlier |= inside
        velocity_error_n = self.velocity_std_m_s * _normal(_streams(entropy, run_ids, _GNSS_VELOCITY),
                                                           (len(t_all), 3))

        t = t_all[kept]
        truth = trajectory.truth(t)
        r_e, v_e, _ = _sensor_point(truth, self.lever_arm_b_m)
        lat, lon, _ = np.moveaxis(earth.ecef_to_geodetic(r_e), -1, 0)
        c_en = earth.dcm_ecef_from_enu(lat, lon)
        # Errors in ENU at the true antenna position to ECEF: r_e + C_en e_n, row form e_n @ C_en^T.
        measured_r_e = r_e + np.einsum("nij,rnj->rni", c_en, error_n[:, kept])
        v_enu = np.einsum("nji,nj->ni", c_en, v_e) + velocity_error_n[:, kept]
        n = len(t)
        single = runs is None
        return GnssFixes(
            t=t, lla=_squeeze(earth.ecef_to_geodetic(measured_r_e), single),
            covariance_enu_m2=np.broadcast_to(np.diag(np.square(self.declared_std_m)), (n, 3, 3)).copy(),
            v_enu_m_s=_squeeze(v_enu, single),
            velocity_covariance_enu=np.broadcast_to(self.velocity_std_m_s**2 * np.eye(3), (n, 3, 3)).copy(),
            outlier=_squeeze((random_outlier | span_outlier)[:, kept], single),
            antenna_r_e_m=r_e, antenna_v_e_m_s=v_e, truth=truth)

    def _position_errors(self, t: np.ndarray, entropy: int, runs: list[int]) -> np.ndarray:
        """White plus Gauss-Markov ENU errors on every epoch, (runs, N, 3) m."""
        white_std = np.array([self.horizontal_std_m, self.horizontal_std_m, self.vertical_std_m])
        error = white_std * _normal(_streams(entropy, runs, _GNSS_WHITE), (len(t), 3))
        markov_std = np.array([self.correlated_horizontal_std_m, self.correlated_horizontal_std_m,
                               self.correlated_vertical_std_m])
        if np.any(markov_std > 0.0) and len(t):
            phi = math.exp(-1.0 / (self.rate_hz * self.correlation_time_s))
            drive = _normal(_streams(entropy, runs, _GNSS_MARKOV), (len(t), 3))
            # Steady state from the first epoch; the innovation keeps the variance at std^2.
            drive[:, 1:] *= math.sqrt(1.0 - phi**2)
            error += markov_std * lfilter([1.0], [1.0, -phi], drive, axis=1)
        return error

    def _random_outliers(self, n: int, entropy: int, runs: list[int],
                         error_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Which epochs jump (runs, N) and the errors with the jumps added (runs, N, 3) m."""
        if self.outlier_probability == 0.0:
            return np.zeros(error_n.shape[:2], dtype=bool), error_n
        rngs = _streams(entropy, runs, _GNSS_OUTLIER)
        # Fixed draw order per run: the Bernoulli uniforms, then the jumps.
        hit = np.stack([rng.random(n) < self.outlier_probability for rng in rngs])
        jump = np.stack([self.outlier_std_m * rng.standard_normal((n, 3)) for rng in rngs])
        return hit, error_n + np.where(hit[:, :, None], jump, 0.0)


def _squeeze(array: np.ndarray, single: bool) -> np.ndarray:
    """Drop the leading run axis of a single run."""
    return array[0] if single else array


# --- wheel odometer ---------------------------------------------------------------------------


@dataclass(frozen=True)
class WheelSpeeds:
    """Wheel-odometer readings of one run or a batch (``(R,)`` marks the run axis).

    ``t`` (N,) s; ``speed_m_s`` ((R,) N) the measured forward speed, m/s; ``std_m_s`` the declared
    white-noise std, m/s; ``scale_error`` ((R,) or a float) the realised scale error, fraction;
    ``slip`` ((R,) N) bool, the readings with a slip jump; truth: ``velocity_b_m_s`` (N, 3) the
    velocity of the odometer point in body axes, m/s, and the IMU's ``truth`` at ``t``.
    """

    t: np.ndarray
    speed_m_s: np.ndarray
    std_m_s: float
    scale_error: np.ndarray | float
    slip: np.ndarray
    velocity_b_m_s: np.ndarray
    truth: Truth


@dataclass(frozen=True)
class WheelOdometer:
    """A wheel odometer: the forward (body x) speed of the point at ``lever_arm_b_m`` (body axes,
    m; e.g. the rear-axle centre, whose velocity a car keeps along its x axis).

    Reading = ``(1 + scale) v_x + n + slip``: ``scale`` fixed per run, ``scale_error +
    N(0, scale_error_std^2)`` (fractions: tyre radius error); ``n`` white, ``speed_std_m_s``;
    with ``slip_probability`` per reading a jump ``N(0, slip_std_m_s^2)`` (wheel slip or skid);
    no readings in an ``outages_s`` item ``(start_s, end_s)``.
    """

    rate_hz: float = 50.0
    speed_std_m_s: float = 0.05
    scale_error: float = 0.0
    scale_error_std: float = 0.0
    slip_probability: float = 0.0
    slip_std_m_s: float = 1.0
    lever_arm_b_m: Sequence[float] = (0.0, 0.0, 0.0)
    outages_s: Sequence[tuple[float, float]] = ()

    def __post_init__(self) -> None:
        _check_non_negative(self, ("speed_std_m_s", "scale_error_std", "slip_std_m_s"))
        _check_rate_and_probability(self.rate_hz, "slip_probability", self.slip_probability)
        if not math.isfinite(self.scale_error):
            raise ValueError(f"scale_error: {self.scale_error!r} must be finite")
        object.__setattr__(self, "outages_s", _spans("outages_s", self.outages_s, 2))
        object.__setattr__(self, "lever_arm_b_m", _vector3("lever_arm_b_m", self.lever_arm_b_m))

    def speeds(self, trajectory: _HasTruth, duration_s: float | None = None, seed: int | None = None,
               runs: int | None = None) -> WheelSpeeds:
        """Readings over ``(0, duration_s]`` (default ``trajectory.duration_s``); ``seed`` and
        ``runs`` as :meth:`GnssReceiver.fixes`."""
        t_all, kept = _epochs(self.rate_hz, duration_s, trajectory, self.outages_s)
        run_ids, entropy = _run_list(runs), _entropy(seed)
        n_all = len(t_all)
        scale = self.scale_error + self.scale_error_std * np.array(
            [rng.standard_normal() for rng in _streams(entropy, run_ids, _ODOMETER_SCALE)])
        noise = self.speed_std_m_s * _normal(_streams(entropy, run_ids, _ODOMETER_NOISE), (n_all,))
        rngs = _streams(entropy, run_ids, _ODOMETER_SLIP)
        slip = np.stack([rng.random(n_all) < self.slip_probability for rng in rngs])
        jump = np.stack([self.slip_std_m_s * rng.standard_normal(n_all) for rng in rngs])

        t = t_all[kept]
        truth = trajectory.truth(t)
        _, _, v_b = _sensor_point(truth, self.lever_arm_b_m)
        speed = ((1.0 + scale[:, None]) * v_b[:, 0] + noise[:, kept]
                 + np.where(slip[:, kept], jump[:, kept], 0.0))
        single = runs is None
        return WheelSpeeds(t=t, speed_m_s=_squeeze(speed, single), std_m_s=self.speed_std_m_s,
                           scale_error=float(scale[0]) if single else scale,
                           slip=_squeeze(slip[:, kept], single), velocity_b_m_s=v_b, truth=truth)
