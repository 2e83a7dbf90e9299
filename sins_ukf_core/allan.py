"""Allan deviation of a still IMU recording and the noise terms a navigation engineer reads from it.

:func:`analyse_triad` takes one triad's readings (``(N, 3)``: rad/s for a gyro, m/s^2 for an
accelerometer) sampled at ``rate_hz`` and returns, per axis, the overlapping Allan deviation
(allantools' ``oadev`` on the readings as frequency data) and the fitted noise terms of IEEE Std
952-1997 (annex C), each an asymptote of its own slope on the log-log Allan deviation plot:

==================  =====================  =====  ===========================  =================
term                coefficient (SI)       slope  Allan variance               gyro / accel name
==================  =====================  =====  ===========================  =================
quantisation        Q, unit s              -1     3 Q^2 / tau^2
white noise         N, unit / sqrt(Hz)     -1/2   N^2 / tau                    ARW / VRW
bias instability    B, unit                0      (2 ln 2 / pi) B^2            (0.664 B)^2
rate random walk    K, unit / sqrt(s)      +1/2   K^2 tau / 3
rate ramp           R, unit / s            +1     R^2 tau^2 / 2
==================  =====================  =====  ===========================  =================

0.664 = sqrt(2 ln 2 / pi): the flat level of flicker noise's Allan deviation relative to B.

A sixth term is a **first-order Gauss-Markov** bias of steady-state std ``sigma`` and correlation
time ``T_c``, Allan variance ``sigma^2 (2 / x) (1 - (3 - 4 e^-x + e^-2x) / (2 x))`` with
``x = tau / T_c`` (a hump, peak ``0.617 sigma`` at ``tau = 1.89 T_c``): the project's own bias
model (:mod:`sins_ukf_core.sim.imu`, :mod:`sins_ukf_core.imu_grades`: the data sheet's in-run
bias instability as such a process), and what many MEMS parts show in place of a flat floor. A
flat floor fitted to a hump misses it both ways (on the simulated ADIS16354 the flicker-only fit
put the accelerometer's floor at a quarter of its sigma, its white noise 4 % low). It enters the
fit only where the five power laws cannot follow the curve (GAUSS_MARKOV_MISFIT).

The fit: the terms are independent, so the Allan variance is their sum and linear in the squared
coefficients. The five power laws are found by non-negative least squares on the relative residual
``(model - measured) / measured`` (to first order the residual of the log-log curve, so every
decade counts alike), each point weighted by the inverse of its relative error
``1 / sqrt(2 (T / tau - 1))`` (the usual equivalent-degrees-of-freedom approximation; the
correlation between overlapping estimates is ignored). Where they leave the curve unexplained
(GAUSS_MARKOV_MISFIT), the six are fitted the same way for each ``T_c`` of a log grid
(TC_PER_DECADE a decade, from the shortest tau to a tenth of the longest, so that the hump's peak
and its fall are inside the record; then refined between the best one's neighbours), and the
``T_c`` of the least residual is kept. This is least squares on the log-log curve with each term
held to its slope, all regions at once. Why not a straight line per region: the regions overlap,
so a line fitted where white noise meets the floor takes the neighbour's share and comes out high,
and the region edges must be chosen by hand. Why not the IEEE-952 tangents (a line of the term's
slope touching the curve, read at one tau): one point carries that tau's statistical error, the
lowest of them picks a low fluctuation, and the other terms lift the curve where the tangent
touches. A term's **region** is where it carries at least half the fitted
variance; a term without one inside the measured taus, or that the fit does without at almost no
cost (RESOLVED_DELTA), is **not resolved** by this recording (its coefficient is reported but is
not evidence: the record is too short or the term too small).

What the estimator takes (:func:`estimator_fragment`): the per-reading noise std is the white
noise density times the square root of the sample rate (``accel_noise_std_m_s2``,
``gyro_noise_std_rad_s``: the filter integrates each reading over its interval, so this std is the
one that gives the measured random walk of angle and velocity, even when the readings themselves
are filtered inside the sensor and vary less than that from one to the next); the bias random
walk is the rate random walk ``K`` with the Gauss-Markov bias's driving noise
``sigma sqrt(2 / T_c)`` and the flicker floor's equivalent ``B sqrt(2 / tau_c)`` added in quadrature
(the convention of :mod:`sins_ukf_core.imu_grades`; a flat floor has no correlation time of its
own: ``tau_c`` is the profile's): the filter's bias is a random walk, which must grow as fast as the
bias wanders over its correlation time and keep up with the rate random walk beyond. Each triad's
figure is its largest axis' (the filter has one value per triad).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import allantools
import numpy as np
from scipy.optimize import minimize_scalar, nnls

from .constants import DEG
from .imu_grades import MG_M_S2 as _MG
from .imu_grades import ImuGrade, gauss_markov_random_walk

TERMS = ("quantisation", "white", "bias_instability", "rate_random_walk", "rate_ramp", "gauss_markov")
"""The noise terms: the five power laws in the order of their slopes (-1 to +1), then the
Gauss-Markov bias."""
TC_PER_DECADE = 20
RESOLVED_DELTA = 25.0
"""A term is resolved only if the fit without it is worse by this much in weighted squared residual
(each point weighted by its own error). Were the points independent, 9 would be a three-sigma
change for one parameter; at TAUS_PER_DECADE they are not (neighbours share most of their
averages: about three independent a decade), and on white noise alone (21 axes, 10 min and 1 h at
50 Hz) terms that are not there took up to 20 (a flicker floor at the last two taus of 10 min,
quantisation at the first of 1 h). The Gauss-Markov biases of the simulated ADIS16354 over 4 h
took 88-1900."""
PRECISE_ERROR = 0.1
GAUSS_MARKOV_MISFIT = 2.5
GAUSS_MARKOV_GAIN = 0.25
"""The Gauss-Markov term is tried only when the five power laws leave a weighted squared residual
over GAUSS_MARKOV_MISFIT per point on the precise points (relative error at most PRECISE_ERROR:
about 1 per point where the model holds, each point weighted by its own error), and kept only if it
brings that below GAUSS_MARKOV_GAIN of it. The longer taus are left out of the test: their few,
correlated averages wander, and a Gauss-Markov hump fitted to the wander took (judged on all
points) up to a third of the rate random walk of white + flicker + random-walk records. Measured
(probes made while choosing these; bench/allan_record_length.py gives the resulting spread): such
records left 0.06-1.73 per precise point (54 axes, 11 h
and 12 days), white noise alone 0.16-1.31 (18 axes, 1 h); the simulated ADIS16354 over 4 h left
1.65-5.0 on the gyro (7 of 9 axes kept the term, the other two were fitted as floor and random
walk) and 43-56 on the accelerometer, cut to 0.16 of that or less by the term."""
BIAS_INSTABILITY_FACTOR = math.sqrt(2.0 * math.log(2.0) / math.pi)
"""0.664: flicker noise's flat Allan deviation is this times its bias instability B."""
MIN_SAMPLES = 64
MAX_TAU_FRACTION = 0.1
"""The longest tau computed, a fraction of the record (relative error there about 0.24: beyond it
the points say little)."""
TAUS_PER_DECADE = 10


def relative_error(tau_s: np.ndarray, duration_s: float) -> np.ndarray:
    """About the relative error (1 sigma) of an overlapping Allan deviation at ``tau_s`` from a
    record of ``duration_s``: ``1 / sqrt(2 (T / tau - 1))`` (dimensionless)."""
    return 1.0 / np.sqrt(2.0 * (duration_s / np.asarray(tau_s, dtype=float) - 1.0))


def gauss_markov_avar(tau_s: np.ndarray, correlation_time_s: float) -> np.ndarray:
    """Allan variance of a first-order Gauss-Markov process of unit steady-state std and correlation
    time ``correlation_time_s`` at ``tau_s`` (dimensionless; module docstring)."""
    x = np.asarray(tau_s, dtype=float) / correlation_time_s
    # 3 - 4 e^-x + e^-2x through expm1: for x << 1 the bracket is about x^2 / 3, and a plain
    # exp would leave it no digits.
    bracket = 1.0 - (-4.0 * np.expm1(-x) + np.expm1(-2.0 * x)) / (2.0 * x)
    return 2.0 / x * bracket


def _columns(tau_s: np.ndarray, correlation_time_s: float | None) -> np.ndarray:
    """Each term's Allan variance per unit squared coefficient at ``tau_s``, (len(tau), 6); the
    Gauss-Markov column zero when ``correlation_time_s`` is None."""
    tau = np.asarray(tau_s, dtype=float)
    gauss_markov = (np.zeros_like(tau) if correlation_time_s is None
                    else gauss_markov_avar(tau, correlation_time_s))
    return np.stack([3.0 / tau**2, 1.0 / tau, np.full_like(tau, BIAS_INSTABILITY_FACTOR**2), tau / 3.0,
                     tau**2 / 2.0, gauss_markov], axis=-1)


def term_adev(term: str, coefficient: float, correlation_time_s: float | None,
              tau_s: np.ndarray) -> np.ndarray:
    """The Allan deviation of ``term`` alone at ``tau_s``: a power law's straight line on the log-log
    plot (its asymptote), the Gauss-Markov bias's hump."""
    return coefficient * np.sqrt(_columns(tau_s, correlation_time_s)[:, TERMS.index(term)])


@dataclass(frozen=True)
class AxisNoise:
    """One axis: ``tau_s`` (s), its Allan deviation ``adev`` (the readings' unit), the relative
    error of each point, the fitted ``coefficients`` (term -> SI value, see the module table; the
    Gauss-Markov one its steady-state std), the Gauss-Markov ``correlation_time_s`` (None when the
    fit has no such term) and each term's
    ``regions`` (term -> (first, last) tau in s where it dominates, or None)."""

    tau_s: np.ndarray
    adev: np.ndarray
    relative_error: np.ndarray
    coefficients: dict[str, float]
    correlation_time_s: float | None
    regions: dict[str, tuple[float, float] | None]

    def resolved(self, term: str) -> bool:
        return self.regions[term] is not None

    def model(self, tau_s: np.ndarray | None = None) -> np.ndarray:
        """The fitted Allan deviation (all terms) at ``tau_s`` (default: the measured taus)."""
        tau = self.tau_s if tau_s is None else tau_s
        squared = np.array([self.coefficients[t] ** 2 for t in TERMS])
        return np.sqrt(_columns(tau, self.correlation_time_s) @ squared)


@dataclass(frozen=True)
class TriadNoise:
    """A triad's three :class:`AxisNoise` (x, y, z), its sample rate (Hz), record length (s) and
    sample count."""

    axes: tuple[AxisNoise, AxisNoise, AxisNoise]
    rate_hz: float
    duration_s: float
    samples: int

    def largest(self, term: str, resolved_only: bool = True) -> float | None:
        """The largest axis' coefficient of ``term``; None if no axis resolves it (and
        ``resolved_only``)."""
        axis = self.largest_axis(term, resolved_only)
        return None if axis is None else axis.coefficients[term]

    def largest_axis(self, term: str, resolved_only: bool = True) -> AxisNoise | None:
        """The axis of the largest coefficient of ``term`` (among those resolving it if
        ``resolved_only``), None if there is none."""
        axes = [a for a in self.axes if a.resolved(term) or not resolved_only]
        return max(axes, key=lambda a: a.coefficients[term]) if axes else None


def _taus(samples: int, rate_hz: float) -> np.ndarray:
    """Averaging times: whole multiples of the sample period, log-spaced, up to MAX_TAU_FRACTION of
    the record."""
    top = max(1.0, MAX_TAU_FRACTION * samples)
    m = np.unique(np.round(np.logspace(0.0, math.log10(top), int(TAUS_PER_DECADE * math.log10(top)) + 2)))
    return m / rate_hz


def _weight(tau_s: np.ndarray, avar: np.ndarray, duration_s: float) -> np.ndarray:
    """Each point's weight in the fit: the inverse of its Allan variance's relative error (twice the
    deviation's), over the variance (so the residual is relative)."""
    return 1.0 / (avar * 2.0 * relative_error(tau_s, duration_s))


def _nnls_fit(tau_s: np.ndarray, avar: np.ndarray, weight: np.ndarray, correlation_time_s: float | None,
              without: str | None = None) -> tuple[np.ndarray, float]:
    """The six squared coefficients for one ``correlation_time_s`` (None: no Gauss-Markov term),
    with the term ``without`` left out if given, and the sum of the squared weighted residuals."""
    design = _columns(tau_s, correlation_time_s) * weight[:, None]
    if without is not None:
        design[:, TERMS.index(without)] = 0.0
    keep = np.flatnonzero(design.any(axis=0))
    scale = np.linalg.norm(design[:, keep], axis=0)  # columns span dozens of decades: solve at unit size
    solution, residual = nnls(design[:, keep] / scale, avar * weight)
    squared = np.zeros(len(TERMS))
    squared[keep] = solution / scale
    return squared, float(residual) ** 2


def _gauss_markov_fit(tau: np.ndarray, avar: np.ndarray,
                      weight: np.ndarray) -> tuple[np.ndarray, float, float]:
    """The six squared coefficients with the Gauss-Markov term, its correlation time (s) and the
    squared residual: a log grid of T_c (module docstring), then a bounded search between the best
    point's neighbours (the grid's step alone is 12 % in T_c)."""
    low, high = math.log10(tau[0]), math.log10(max(tau[0], 0.1 * tau[-1]))
    grid = np.linspace(low, high, max(2, int(TC_PER_DECADE * (high - low)) + 1))
    residuals = [_nnls_fit(tau, avar, weight, 10.0**g)[1] for g in grid]
    best = int(np.argmin(residuals))
    bounds = (grid[max(best - 1, 0)], grid[min(best + 1, len(grid) - 1)])
    found = minimize_scalar(lambda g: _nnls_fit(tau, avar, weight, 10.0**g)[1], bounds=bounds,
                            method="bounded", options={"xatol": 1e-3})
    correlation_time_s = 10.0 ** (found.x if found.fun < residuals[best] else grid[best])
    squared, residual = _nnls_fit(tau, avar, weight, correlation_time_s)
    return squared, correlation_time_s, residual


def fit_terms(tau_s: np.ndarray, adev: np.ndarray,
              duration_s: float) -> tuple[dict[str, float], float | None]:
    """The six coefficients (term -> SI) and the Gauss-Markov correlation time (s, None without that
    term) of the Allan deviation ``adev`` at ``tau_s`` of a record of ``duration_s`` (the fit of the
    module docstring, the Gauss-Markov term only where GAUSS_MARKOV_MISFIT says)."""
    tau = np.asarray(tau_s, dtype=float)
    avar = np.asarray(adev, dtype=float) ** 2
    weight = _weight(tau, avar, duration_s)
    precise = relative_error(tau, duration_s) <= PRECISE_ERROR

    def misfit(squared: np.ndarray, tc: float | None) -> float:
        return float(np.sum(((_columns(tau, tc) @ squared - avar) * weight)[precise] ** 2))

    squared, _ = _nnls_fit(tau, avar, weight, None)
    correlation_time_s = None
    power_laws = misfit(squared, None)
    if precise.any() and power_laws > GAUSS_MARKOV_MISFIT * np.count_nonzero(precise):
        with_gm, tc, _ = _gauss_markov_fit(tau, avar, weight)
        if misfit(with_gm, tc) < GAUSS_MARKOV_GAIN * power_laws:
            squared, correlation_time_s = with_gm, float(tc)
    return {term: float(math.sqrt(c)) for term, c in zip(TERMS, squared, strict=True)}, correlation_time_s


def dominant_regions(tau_s: np.ndarray, adev: np.ndarray, duration_s: float,
                     coefficients: dict[str, float],
                     correlation_time_s: float | None) -> dict[str, tuple[float, float] | None]:
    """Per term, the first and last of ``tau_s`` where it carries at least half the fitted Allan
    variance; None where it never does, or where leaving it out of the fit raises the weighted
    squared residual by less than RESOLVED_DELTA (the measurement cannot tell it is there)."""
    avar = np.asarray(adev, dtype=float) ** 2
    weight = _weight(tau_s, avar, duration_s)
    squared = np.array([coefficients[t] ** 2 for t in TERMS])
    residual = float(np.sum(((_columns(tau_s, correlation_time_s) @ squared - avar) * weight) ** 2))
    parts = _columns(tau_s, correlation_time_s) * np.array([coefficients[t] ** 2 for t in TERMS])
    total = parts.sum(axis=1)
    regions: dict[str, tuple[float, float] | None] = {}
    for j, term in enumerate(TERMS):
        where = np.flatnonzero(parts[:, j] >= 0.5 * total)
        if where.size and term != "gauss_markov":  # that one has passed GAUSS_MARKOV_GAIN already
            _, without = _nnls_fit(tau_s, avar, weight, correlation_time_s, without=term)
            if without - residual < RESOLVED_DELTA:
                where = where[:0]
        regions[term] = (float(tau_s[where[0]]), float(tau_s[where[-1]])) if where.size else None
    return regions


def analyse_axis(y: np.ndarray, rate_hz: float) -> AxisNoise:
    """One axis' readings ``y`` (N,) at ``rate_hz``: Allan deviation and fitted terms."""
    samples = len(y)
    duration_s = samples / rate_hz
    tau, adev, _, _ = allantools.oadev(np.asarray(y, dtype=float), rate=rate_hz, data_type="freq",
                                       taus=_taus(samples, rate_hz))
    keep = adev > 0  # a constant axis (a quantised reading that never changes) has no deviation
    tau, adev = np.asarray(tau)[keep], np.asarray(adev)[keep]
    if tau.size == 0:
        raise ValueError("the readings do not vary: no Allan deviation (a constant or saturated axis?)")
    coefficients, correlation_time_s = fit_terms(tau, adev, duration_s)
    return AxisNoise(tau, adev, relative_error(tau, duration_s), coefficients, correlation_time_s,
                     dominant_regions(tau, adev, duration_s, coefficients, correlation_time_s))


def analyse_triad(y: np.ndarray, rate_hz: float) -> TriadNoise:
    """A triad's readings ``y`` (N, 3) at ``rate_hz`` (Hz), equally spaced: per-axis analysis.

    A :class:`ValueError` names what is wrong with the input: fewer than MIN_SAMPLES readings, a
    non-finite reading (counted), a rate that is not a positive number.
    """
    y = np.asarray(y, dtype=float)
    if y.ndim != 2 or y.shape[1] != 3:
        raise ValueError(f"readings: shape {y.shape}, expected (N, 3)")
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz: {rate_hz!r} must be a positive number")
    if len(y) < MIN_SAMPLES:
        raise ValueError(f"{len(y)} readings: at least {MIN_SAMPLES} are needed")
    bad = int(np.count_nonzero(~np.isfinite(y).all(axis=1)))
    if bad:
        raise ValueError(f"{bad} readings are not finite (NaN or inf): select a clean part of the record")
    axes = tuple(analyse_axis(y[:, i], rate_hz) for i in range(3))
    return TriadNoise(axes, float(rate_hz), len(y) / rate_hz, len(y))


# What the estimator and the profiles take ---------------------------------------------------------


def bias_random_walk(triad: TriadNoise, correlation_time_s: float) -> float | None:
    """The filter's bias random walk (unit/sqrt(s)) for ``triad``: per axis
    ``sqrt(K^2 + 2 sigma^2 / T_c + 2 B^2 / tau_c)`` of the terms it resolves (rate random walk K,
    Gauss-Markov sigma and its T_c, flicker floor B with ``correlation_time_s``), the largest
    axis'; None if no axis resolves any of them (the recording is too short to say: keep the
    profile's)."""
    walks = []
    for axis in triad.axes:
        c = axis.coefficients
        parts = []
        if axis.resolved("rate_random_walk"):
            parts.append(c["rate_random_walk"])
        if axis.resolved("gauss_markov"):
            parts.append(gauss_markov_random_walk(c["gauss_markov"], axis.correlation_time_s))
        if axis.resolved("bias_instability"):
            parts.append(gauss_markov_random_walk(c["bias_instability"], correlation_time_s))
        if parts:
            walks.append(math.sqrt(sum(value**2 for value in parts)))
    return max(walks) if walks else None


def estimator_fragment(gyro: TriadNoise, accel: TriadNoise, correlation_time_s: float) -> dict[str, float]:
    """The estimator parameters (``EstimatorConfig`` names, SI) the recording gives: the reading
    noises at the recording's rate and the bias random walks, each left out where no axis resolves
    its terms (a reading noise of 0 is no figure: on readings filtered inside the sensor, or an IMU
    that moved, the white noise may not show at all)."""
    fragment = {}
    keys = ((accel, "accel_noise_std_m_s2", "accel_bias_random_walk_m_s2_per_sqrt_s"),
            (gyro, "gyro_noise_std_rad_s", "gyro_bias_random_walk_rad_s_per_sqrt_s"))
    for triad, noise_key, walk_key in keys:
        white = triad.largest("white")
        if white is not None:
            fragment[noise_key] = white * math.sqrt(triad.rate_hz)
        walk = bias_random_walk(triad, correlation_time_s)
        if walk is not None:
            fragment[walk_key] = walk
    return fragment


def _instability(triad: TriadNoise) -> float | None:
    """The in-run bias instability of the profiles' convention: the Gauss-Markov sigma where an
    axis resolves one, else the flicker floor B, the largest axis'; None if neither."""
    gauss_markov = triad.largest("gauss_markov")
    return triad.largest("bias_instability") if gauss_markov is None else gauss_markov


def profile_entry(gyro: TriadNoise, accel: TriadNoise, base: ImuGrade, source: str) -> ImuGrade:
    """An :class:`ImuGrade` with the recording's rate, noise densities and bias instabilities
    (:func:`_instability`; each ``base``'s where no axis resolves it) and correlation time (the gyro's
    Gauss-Markov one, else the accelerometer's, else ``base``'s: a profile has one for both), and
    ``base``'s turn-on biases and scale factors (a still recording cannot give those)."""
    gyro_b, accel_b = _instability(gyro), _instability(accel)
    gyro_n, accel_n = gyro.largest("white"), accel.largest("white")
    timed = gyro.largest_axis("gauss_markov") or accel.largest_axis("gauss_markov")
    return replace(
        base, output_rate_hz=gyro.rate_hz,
        gyro_noise_density_dps_per_rt_hz=(base.gyro_noise_density_dps_per_rt_hz if gyro_n is None
                                          else gyro_n / DEG),
        accel_noise_density_mg_per_rt_hz=(base.accel_noise_density_mg_per_rt_hz if accel_n is None
                                          else accel_n / _MG),
        gyro_bias_instability_dps=base.gyro_bias_instability_dps if gyro_b is None else gyro_b / DEG,
        accel_bias_instability_mg=base.accel_bias_instability_mg if accel_b is None else accel_b / _MG,
        bias_correlation_time_s=base.bias_correlation_time_s if timed is None else timed.correlation_time_s,
        source=source)


def navigation_units(term: str, coefficient: float, gyro: bool) -> tuple[float, str]:
    """``coefficient`` (SI) in the unit engineers quote it in: deg/sqrt(h) (ARW), m/s/sqrt(h)
    (VRW), deg/h or mg (bias instability, Gauss-Markov sigma), deg/h/sqrt(h) or m/s/h/sqrt(h) (rate
    random walk)."""
    if term == "white":
        return (coefficient / DEG * 60.0, "deg/sqrt(h)") if gyro else (coefficient * 60.0, "m/s/sqrt(h)")
    if term in ("bias_instability", "gauss_markov"):
        return (coefficient / DEG * 3600.0, "deg/h") if gyro else (coefficient / _MG, "mg")
    if term == "rate_random_walk":
        return ((coefficient / DEG * 3600.0 * 60.0, "deg/h/sqrt(h)") if gyro
                else (coefficient * 3600.0 * 60.0, "m/s/h/sqrt(h)"))
    raise ValueError(f"term: {term!r} has no navigation unit here")


@dataclass(frozen=True)
class Sampling:
    """The timing of a recording: ``rate_hz`` (1 / the median interval), the count of ``gaps``
    (intervals over 1.5 median ones) and of the readings they miss, ``missing``."""

    rate_hz: float
    gaps: int
    missing: int


MAX_MISSING_FRACTION = 0.01
"""The Allan deviation takes the readings as equally spaced: a record that misses more than this
fraction of its readings is refused (a few missed ones barely move it; they are counted)."""


def sampling(t_s: np.ndarray) -> Sampling:
    """Check the reading times ``t_s`` (s, increasing) and return their :class:`Sampling`; a
    :class:`ValueError` names a time that does not increase or too many missed readings."""
    t = np.asarray(t_s, dtype=float)
    if t.size < MIN_SAMPLES:
        raise ValueError(f"{t.size} readings: at least {MIN_SAMPLES} are needed")
    dt = np.diff(t)
    backwards = int(np.count_nonzero(~(dt > 0)))
    if backwards:
        raise ValueError(f"{backwards} reading times do not increase (repeated or out of order)")
    period = float(np.median(dt))
    long = dt > 1.5 * period
    missing = int(np.sum(np.round(dt[long] / period) - 1))
    if missing > MAX_MISSING_FRACTION * t.size:
        raise ValueError(f"{int(np.count_nonzero(long))} gaps miss {missing} readings of {t.size} (more than "
                         f"{MAX_MISSING_FRACTION:.0%}): select a part without them (--from, --to)")
    return Sampling(1.0 / period, int(np.count_nonzero(long)), missing)
