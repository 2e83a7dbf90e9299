"""Validation at the boundary: every covariance a message or a caller hands the estimator, and every
geodetic fix, checked here, in one place, before anything uses it.

A covariance ``(..., p, p)`` (a batch is judged whole: one bad matrix refuses it all) passes, in order:

1. **Structure**, never repaired: every entry finite; symmetric to :data:`SYMMETRY_TOLERANCE` of its
   largest entry (a covariance computed as ``A A^T`` is exactly symmetric; one that is not, beyond
   rounding, is garbled); every variance above zero and the correlation matrix
   ``D^-1/2 R D^-1/2`` positive definite (its Cholesky factor exists and is finite: the factor of the
   correlation, entries within [-1, 1], cannot overflow as a raw matrix of 1e158 did, which numpy
   passed without raising). Otherwise refused as ``bad_covariance``.
2. **Size**: each std within its sensor kind's ``[floor, ceiling]`` (an observation's
   ``std_bounds``, which its model declares with :func:`std_range`; :data:`IMU_STD_FLOOR`,
   :data:`IMU_STD_CEILING`). Outside, by ``covariance_policy``: ``reject``
   (the default) refuses it as ``bad_covariance``; ``clamp`` sets each std outside to the bound it
   crossed, keeping the correlations (``R' = S R S``, ``S`` diagonal and positive: still positive
   definite), and counts ``clamped``.

The bounds are the range the configuration allows its sensor's *configured* std (the default std
used when a source gives none, or the reading noise): a message may state what a configuration may
state, and no more. They are validity bounds: far beyond any real sensor either way, and inside what
double precision resolves next to the state (the floor: a gyro variance of 3e-24 made the
covariance numerically singular; the ceiling: a GNSS position std of 1e4 m is useless but finite,
one of 1e8 m next to an ECEF position of 6.4e6 m resolved to 1e-9 m left the covariance indefinite,
and a reading covariance of 1e20 put 7e8 m into the position's sigma within 2 s). They are not the
modelling floors ``gnss_std_floor_m``, ``gnss_velocity_std_floor_m_s`` and ``wheel_std_floor_m_s``
(default 0): those raise a declared covariance the user does not believe (the builders in
:mod:`.measurements` apply them, before this check sees the result), these refuse one nobody should.

A std is never taken by its absolute value: :func:`variance_of_std` makes a negative (or non-finite)
std a NaN variance, refused as ``bad_covariance``.

A geodetic fix (:func:`geodetic_refusal`): ``|latitude| <= 90 deg``, ``|longitude| <= 180 deg``,
the ellipsoidal height within ``fix_height_range_m``; otherwise ``out_of_range`` (a wrong unit or a
garbled message would wrap onto another place on Earth). It is checked before the fix may be fused,
become the datum or the start position; a refused first fix leaves both untouched. A wheel
odometer's velocity likewise (:data:`WHEEL_SPEED_MAX_M_S`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np

from .config import COVARIANCE_POLICIES, MIN_ACCEL_NOISE_STD_M_S2, MIN_GYRO_NOISE_STD_RAD_S, EstimatorConfig
from .constants import DEG
from .linalg import cholesky_or_none

if TYPE_CHECKING:
    from .measurements import Observation

__all__ = ["COVARIANCE_POLICIES", "Checked", "check_covariance", "checked_observation",
           "checked_pose_variances", "geodetic_refusal", "largest_magnitude", "variance_of_std"]
WHEEL_SPEED_MAX_M_S = 3000.0
"""The fastest a wheel odometer's velocity component may read (m/s); beyond, ``out_of_range``: no
wheel turns that fast (a rocket sled's record on rails is 2 885 m/s), and the project's own
simulated odometer on the paper's 20 m/s^2 scenario reaches 1 200 m/s in its 60 s. Believed as it
came, a garbled 1e6 m/s was gated for ``gate_recovery_s`` and then recovered as a sensor the
estimate disagreed with, the filter 3e7 m away 40 s later at a velocity std of 7-78 m/s."""


def speed_refusal(components: Iterable[float], limit_m_s: float = WHEEL_SPEED_MAX_M_S) -> str | None:
    """``out_of_range`` where a finite velocity component (m/s, Python floats) is past ``limit_m_s``,
    else None (one that is not finite is refused ``non_finite`` where the numbers are checked)."""
    fast = any(math.isfinite(c) and abs(c) > limit_m_s for c in components)
    return "out_of_range" if fast else None


SYMMETRY_TOLERANCE = 1e-9
"""A covariance is symmetric when ``|R - R^T| <= SYMMETRY_TOLERANCE * max|R|`` entrywise."""


GRAVITY_CONTINUOUS_MAX_STD_M_S2 = 100.0
"""The largest std a continuous gravity update states per axis, m/s^2 (about 10 g: beyond it an
update says nothing of the tilt; the adaptive std is capped here, so a violent shake gives a
harmless update instead of a refused one)."""


@functools.cache
def std_range(name: str, unit: float = 1.0) -> tuple[float, float]:
    """The range ``(low, high)`` the configuration allows the std parameter ``name``, times ``unit``:
    the bounds a model declares for the stds its observations' covariances may state
    (``Observation.std_bounds``: a GNSS fix's ``gnss_default_std_m``'s, 1e-3 to 1e4 m). Cached: a
    ZUPT's, ZARU's and gravity update's observation asks for it at every update, and the
    configuration's specs are built anew at each call (10.7 us, a quarter of an IMU step)."""
    spec = EstimatorConfig.specs()[name]
    return float(spec.low) * unit, float(spec.high) * unit


IMU_STD_FLOOR = np.array([MIN_ACCEL_NOISE_STD_M_S2] * 3 + [MIN_GYRO_NOISE_STD_RAD_S] * 3)
IMU_STD_CEILING = np.array([std_range("accel_noise_std_m_s2")[1]] * 3
                           + [std_range("gyro_noise_std_rad_s")[1]] * 3)
"""A reading's own covariance ``[accel, gyro]``: stds between ``accel_noise_std_m_s2``'s and
``gyro_noise_std_rad_s``'s bounds (1e-6 to 1e3 m/s^2, 1e-8 to 1e2 rad/s)."""
POSE_STD_CEILING = np.array([std_range("initial_position_std_m")[1]] * 3
                            + [std_range("initial_attitude_std_deg", DEG)[1]] * 3)
"""``set_pose``'s variances (position m, rotation rad): at most the initial stds' ceilings."""


@dataclasses.dataclass(frozen=True)
class Checked:
    """The verdict on a covariance: ``refusal`` (``bad_covariance``) or None, and the covariance to
    use (the one given, or clamped: ``clamped``)."""

    covariance: np.ndarray | None
    refusal: str | None = None
    clamped: bool = False


_BAD = Checked(None, "bad_covariance")


def check_covariance(r: np.ndarray, floor_std: np.ndarray | float, ceiling_std: np.ndarray | float | None,
                     policy: str) -> Checked:
    """The verdict on a covariance ``r`` ``(..., p, p)`` (the module docstring), its stds bounded by
    ``floor_std`` and ``ceiling_std`` (per axis ``(p,)`` or one for all; None: size unchecked),
    ``policy`` one of :data:`COVARIANCE_POLICIES`. The covariance returned is ``r`` itself unless
    clamped (a valid covariance is passed on bit for bit)."""
    r = np.asarray(r, dtype=float)
    if (r.ndim == 2 and 0 < r.shape[0] == r.shape[1] <= 6 and type(floor_std) is float
            and (ceiling_std is None or type(ceiling_std) is float)):
        checked = _check_diagonal(r, floor_std, ceiling_std, policy)
        if checked is not None:
            return checked
    if r.ndim < 2 or r.size == 0 or not np.isfinite(r).all():
        return _BAD
    if np.abs(r - np.swapaxes(r, -1, -2)).max() > SYMMETRY_TOLERANCE * np.abs(r).max():
        return _BAD
    variance = np.diagonal(r, 0, -2, -1)
    if not (variance > 0.0).all():
        return _BAD
    std = np.sqrt(variance)
    correlation = r / (std[..., :, None] * std[..., None, :])
    factor = cholesky_or_none(correlation)  # one matrix: LAPACK directly, a third of numpy's wrapper
    if factor is None or not np.isfinite(factor).all():
        return _BAD
    if ceiling_std is None:
        return Checked(r)
    floor, ceiling = np.asarray(floor_std, dtype=float), np.asarray(ceiling_std, dtype=float)
    # np.count_nonzero, not np.any: a few stds, where np.any's reduction costs 20 times the count
    if not (np.count_nonzero(variance < floor**2) or np.count_nonzero(variance > ceiling**2)):
        return Checked(r)
    if policy != "clamp":
        return _BAD
    bounded = np.clip(std, floor, ceiling)
    return Checked(correlation * (bounded[..., :, None] * bounded[..., None, :]), clamped=True)


def _check_diagonal(r: np.ndarray, floor_std: float, ceiling_std: float | None,
                    policy: str) -> Checked | None:
    """:func:`check_covariance` of one filter's diagonal covariance of up to 6 rows with plain-float
    bounds (a wheel speed's, the constraints' and ZUPTs': every update), in plain floats: its
    variances alone decide (symmetric; its correlation the identity, whose Cholesky factor is the
    identity, wherever every variance is finite and positive), the bounds squared as numpy squares
    them (``x * x``). None where an off-diagonal entry is not zero (NaN included) or a variance is
    to be clamped: the general path judges those. The same verdict as the general path, tested
    (test_validation.py), at a fifth to a seventh of its cost (5.1-5.5 against 24-36 us for one to
    three variances, timeit, one run at load 9.7)."""
    entries = r.ravel().tolist()
    variances = entries[::r.shape[0] + 1]
    del entries[::r.shape[0] + 1]  # the off-diagonal entries left: any() is ``!= 0.0`` (NaN is true)
    if any(entries):
        return None
    if not (all(map(math.isfinite, variances)) and min(variances) > 0.0):
        return _BAD
    # every variance finite and positive: the least and the largest decide the bounds
    if (ceiling_std is None
            or (floor_std * floor_std <= min(variances) and max(variances) <= ceiling_std * ceiling_std)):
        return Checked(r)
    return _BAD if policy != "clamp" else None


def checked_observation(obs: Observation, batch_shape: tuple[int, ...],
                        policy: str) -> tuple[Observation, str | None, bool]:
    """``(observation, refusal, clamped)``: why an aiding observation is refused before any update
    (``non_finite``, ``out_of_range``, ``bad_covariance``) or None, for a batch of ``batch_shape``
    filters (``y`` ``(p,)`` or ``batch_shape + (p,)``, ``r`` likewise with ``(p, p)``), and the
    observation to use (its covariance clamped where ``policy`` says so)."""
    y, r = np.asarray(obs.y), np.asarray(obs.r)
    # one filter's few values judged in Python (0.2 us; np.isfinite's reduction 1.3 us), the same test
    finite = all(map(math.isfinite, y.tolist())) if y.ndim == 1 else np.isfinite(y).all()
    if not (math.isfinite(obs.t) and finite):
        return obs, "non_finite", False
    if obs.refusal is not None:
        return obs, obs.refusal, False
    size = y.shape[-1] if y.ndim else 0
    if (not 1 <= size <= 6 or y.shape[:-1] not in ((), batch_shape) or r.shape[-2:] != (size, size)
            or r.shape[:-2] not in ((), batch_shape)):
        return obs, "bad_covariance", False
    floor, ceiling = obs.std_bounds
    checked = check_covariance(r, floor, ceiling, policy)
    if checked.refusal is not None:
        return obs, checked.refusal, False
    if checked.clamped:
        obs = dataclasses.replace(obs, r=checked.covariance)
    return obs, None, checked.clamped


def variance_of_std(std: np.ndarray | float) -> np.ndarray | float:
    """``std**2`` of a std (``(...)``), NaN where it is negative or NaN (refused as a bad covariance,
    never taken by its absolute value); an infinite std gives an infinite variance (refused too).
    A Python float gives a Python float, by the same rule in Python's arithmetic (one filter's wheel
    speed, at every wheel message: numpy's on a 0-d array costs several us)."""
    if type(std) is float:
        return std * std if std >= 0.0 else math.nan
    std = np.asarray(std, dtype=np.float64)
    return np.where(std >= 0.0, np.square(std), np.nan)


def geodetic_refusal(lat_rad: np.ndarray | float, lon_rad: np.ndarray | float, h_m: np.ndarray | float,
                     height_range_m: tuple[float, float] | list[float] | None) -> str | None:
    """``out_of_range`` where a finite latitude is beyond +-90 deg, a longitude beyond +-180 deg or a
    height (m) outside ``height_range_m`` (None: not checked), else None (one that is not finite is
    ``non_finite``, judged where the fix's numbers are)."""
    lat, lon, h = (np.asarray(v, dtype=float) for v in (lat_rad, lon_rad, h_m))
    outside = (np.abs(lat) > math.pi / 2) | (np.abs(lon) > math.pi)
    if height_range_m is not None:
        outside = outside | (h < height_range_m[0]) | (h > height_range_m[1])
    return "out_of_range" if np.any(outside) else None


def checked_pose_variances(diagonal: np.ndarray, policy: str) -> np.ndarray:
    """``set_pose``'s 6 variances (position m^2, rotation rad^2; zero: the configured initial std):
    finite, not negative and at most :data:`POSE_STD_CEILING` squared, or clamped to it (``clamp``);
    raises ``ValueError`` otherwise."""
    diagonal = np.asarray(diagonal, dtype=float)
    if not np.isfinite(diagonal).all() or np.any(diagonal < 0):
        raise ValueError("set_pose: covariance diagonal must be finite and non-negative")
    ceiling = POSE_STD_CEILING**2
    if np.any(diagonal > ceiling):
        if policy == "clamp":
            return np.minimum(diagonal, ceiling)
        # a variance of 9e307 rad^2 overflowed the sigma points: a non-finite output
        raise ValueError(f"set_pose: covariance diagonal beyond ({POSE_STD_CEILING[0]:g} m)^2 for position "
                         f"or ({POSE_STD_CEILING[3]:g} rad)^2 for rotation")
    return diagonal


def largest_magnitude(y: np.ndarray) -> float:
    """The largest ``|y|`` of a reading, NaN if any component is NaN, inf if any is inf.

    One filter's six numbers as Python floats cost a third of numpy's reductions on so small an
    array; ``sum`` is finite exactly when they all are (but for an overflow of huge finite ones,
    which numpy then settles). A batch takes numpy's two reductions (NaN if any is: both are then
    NaN), which beat ``np.abs(y).max()`` and its copy.
    """
    if y.ndim == 1:
        values = y.tolist()
        if math.isfinite(sum(values)) or np.isfinite(y).all():
            return max(map(abs, values))
        return math.nan if np.isnan(y).any() else math.inf
    return float(max(y.max(), -y.min()))
