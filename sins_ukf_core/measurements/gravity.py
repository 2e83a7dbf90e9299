"""Gravity as the tilt reference: the accelerometers read the reaction to gravity, ``f_b = -C_be
g_e(r_e)`` (m/s^2, body axes; up for a level IMU), when the IMU does not accelerate. Two uses:
while quasi-static (:class:`sins_ukf_core.detectors.QuasiStaticDetector` decides), below, and all
the time with a noise that grows with the motion (:class:`ContinuousGravity`, an AHRS's tilt
reference inside the filter).

The window's mean accelerometer reading ``y_a`` is predicted through the state's sensor errors,
``reading_of(-C_be g_e)`` (eq. 8), so it corrects roll and pitch (yaw leaves gravity unchanged)
and, with the tilt known from elsewhere, the accelerometer bias. Its noise: the reading's white
noise averaged over the window plus ``std`` for the accelerations the detector lets through
(the dominant term: at a tolerance of 0.1 m/s^2 the tilt is good to about 0.6 deg).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from ..constants import STANDARD_GRAVITY_M_S2
from ..mechanization import StrapdownModel
from ..validation import GRAVITY_CONTINUOUS_MAX_STD_M_S2, std_range
from . import points
from .base import Observation, Role, attitude_eb, per_axis, position_e


def gravity_tilt(t: float, mean_accel_b: np.ndarray, variance_m2_s4: np.ndarray) -> Observation:
    """The gravity update at ``t``: the window's mean accelerometer reading ``(..., 3)`` m/s^2 with
    its variance per axis ``(...)`` or ``(..., 3)`` (m/s^2)^2."""
    y = np.asarray(mean_accel_b, float)
    r = per_axis(variance_m2_s4, y.shape)[..., None] * np.eye(3)
    # a constraint of the readings' own: the constraint gating probability, not health-monitored
    return Observation("gravity_tilt", float(t), y, r, _predict_accel_at_rest,
                       gating="constraint_gating_probability", role=Role.UNMONITORED,
                       std_bounds=std_range("gravity_tilt_std_m_s2"))


def _predict_accel_at_rest(nav: StrapdownModel, rows: np.ndarray) -> np.ndarray:
    f_b = points.run(points.accel_at_rest, attitude_eb(nav, rows), position_e(nav, rows))
    return nav.reading_of(rows, f_b, np.zeros_like(f_b))[..., :3]


def gravity_continuous(t: float, mean_accel_b: np.ndarray, variance_m2_s4: np.ndarray) -> Observation:
    """The continuous gravity update at ``t`` (:class:`ContinuousGravity`): the interval's mean
    accelerometer reading ``(..., 3)`` m/s^2 (body axes at ``t``) with its variance per axis
    ``(...)`` (m/s^2)^2; predicted as :func:`gravity_tilt` predicts it."""
    return dataclasses.replace(gravity_tilt(t, mean_accel_b, variance_m2_s4), sensor="gravity_continuous",
                               projection_at=off_the_vertical, consider_at=velocity_and_position,
                               std_bounds=(0.0, GRAVITY_CONTINUOUS_MAX_STD_M_S2))


def velocity_and_position(nav: StrapdownModel, x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``(..., m)`` bool: the error components a continuous gravity update does not move, the
    velocity's and the position's (consider states: their covariance kept in the any-gain form).
    Why (:class:`ContinuousGravity`, "What it moves")."""
    considered = np.zeros(p.shape[:-1], dtype=bool)
    considered[..., nav.layout.error.v_e] = True
    considered[..., nav.layout.error.r_e] = True
    return considered


_LEVELLED_BLOCKS = ("q_eb", "w_ib_b", "b_g")
"""The error blocks (body axes) a continuous gravity update moves only off the vertical: the
attitude (3-D in multiplicative coordinates; the additive treatment's 4 quaternion components are
not a rotation vector and are left unprojected), the rate state of the measurement formulation, the
gyro biases."""


def off_the_vertical(nav: StrapdownModel, x: np.ndarray, p: np.ndarray,
                      blocks: tuple[str, ...] = _LEVELLED_BLOCKS) -> np.ndarray:
    """``(..., m, m)``: the gain projection of a continuous gravity update (:class:`ContinuousGravity`):
    identity but for ``I - u u^T`` on each of ``blocks`` (:data:`_LEVELLED_BLOCKS`; a
    zero-velocity update's: the gyro biases alone, :mod:`.zero_motion`), ``u`` the vertical in body axes
    (gravity's direction at the estimate)."""
    rows = x if x.ndim > 1 else x[None]  # the compiled form's rows (points.run): one filter's a row
    off = points.run(points.vertical_projection, attitude_eb(nav, rows), position_e(nav, rows))
    off = off if x.ndim > 1 else off[0]
    # one filter's identity without np.broadcast_to's copy (4-5 us, a ZUPT's every update); a copy
    # of a kept one, not np.eye's making (2 us)
    identity = _identity(p.shape[-1])
    projection = identity.copy() if p.ndim == 2 else np.array(np.broadcast_to(identity, p.shape))
    for name in blocks:
        if name in nav.layout.error:
            block = nav.layout.error[name]
            if block.stop - block.start == 3:
                projection[..., block, block] = off
    return projection


@functools.lru_cache(maxsize=8)
def _identity(size: int) -> np.ndarray:
    """The ``size`` x ``size`` identity, read-only (:func:`off_the_vertical` copies it)."""
    identity = np.eye(size)
    identity.flags.writeable = False
    return identity


class ContinuousGravity:
    """Gravity as a tilt reference in motion: the accelerometer's reading, averaged over each
    update interval, as a measurement of ``-C_be g_e`` with a noise that grows with the motion.

    Frame and units: readings in body axes (after the mounting rotation), m/s^2 and rad/s; stamps
    in s. The measurement is :func:`gravity_continuous` (the quasi-static update's model), so the
    same prediction carries the accelerometer's bias and scale factor in either formulation.

    The mean: each reading since the last update turned into the body axes of the newest one by the
    gyro's rotation since (``S <- S - dt w x S + f``: first order in ``w dt``, below 1e-4 rad per
    reading at 2 rad/s and 285 Hz), so a turning device does not smear it (the plain mean lags by
    half the interval: 1 deg at 1.7 rad/s over 20 ms).

    The noise, per axis: an adaptive weighting from what the readings themselves say of the
    non-gravitational acceleration ``a`` (the measurement's true error is ``a`` plus white noise):

    - ``s^2 / n``: the scatter of the interval's ``n`` turned readings about their mean (a third of
      the total, per axis), measured (white noise, vibration and any acceleration that varies within
      the interval: the jerk);
    - ``(|f_mean| - g)^2``: ``|f| - g`` is the component of ``a`` along gravity to first order, taken
      as the size of each component (isotropic motion), held as a peak that decays with ``memory_s``
      (a horizontal acceleration leaves ``|f|`` near ``g`` for a moment; the vertical one before and
      after it does not);
    - ``(speed_m_s |w|)^2``: a point moving at ``speed_m_s`` on a path turning at ``|w|`` accelerates
      by ``speed |w|`` (a hand turning a device moves it), held likewise;
    - ``floor_std_m_s2^2``: what none of them sees.

    The held terms and the floor are correlated over ``memory_s``: updates every ``interval_s``
    share the same acceleration, so their variance is multiplied by ``memory_s / interval_s`` (at
    least 1), which gives one independent measurement's information per ``memory_s``; the
    measured scatter is white and is not. Why adaptive and not a robust (innovation-driven)
    weighting: the innovation mixes the disturbance with the filter's own tilt error, which is
    largest exactly after an unaided stretch, when the update is most needed; a robust weight would
    refuse it then. The readings' own evidence does not depend on the estimate. The filter's gate
    (``constraint_gating_probability``) still applies on top.

    What it moves (:func:`off_the_vertical`): gravity says nothing of the heading nor of the gyro
    bias about the vertical (whose effect is a heading drift); an update moves them only through the
    correlations an unaided stretch builds from the priors (a 0.5 deg/s turn-on gyro bias), and so
    lets each acceleration it mistakes for gravity turn the heading. Its gain is projected off the
    vertical for the attitude and the gyro rates and biases (Schmidt's consider along a direction, the
    covariance in the form that holds for any gain, so what it does not move keeps its honest
    variance). Measured on BROAD's fast-translation trial (bench/attitude_broad.py): heading RMS
    19 deg with the full gain, 0.5 deg projected (unaided 0.5); the tilt 2.1 and 2.8 deg (unaided 3.9).

    Nor does it move the velocity or the position (:func:`velocity_and_position`, consider states):
    gravity's direction measures the tilt, and reaches the velocity only through the correlation
    the tilt error built by tipping gravity into it (``g dtheta`` integrated), so each acceleration
    the update takes for gravity would leave a velocity error, and the correlations of the velocity
    with the heading and the gyro errors that come with it; the next stance's zero velocity (after
    minutes of hand motion, a velocity error of m/s) then turns the heading through them. Without a
    velocity reference the velocity is no output worth that; a ZUPT corrects it directly. Measured
    with ZUPT and ZARU on (bench/attitude_broad.py, trials 02 / 16): heading RMS 1.23 / 0.73 ->
    1.08 / 0.71 deg; the default's tilt 0.51 / 2.78 -> 0.50 / 2.70 deg, heading 0.67 / 0.50 -> 0.67
    / 0.46; on simulated hand motion, a stance after 50 s turned the heading 11.65 -> 16.78 deg at
    3.35 sigma, now within 3 sigma (test_stance_heading.py); the foot trials (params/foot_pyshoe.yaml,
    continuous gravity on) 0.0283 / 0.0558 / 0.0886 -> 0.0282 / 0.0535 / 0.0888 m.
    """

    def __init__(self, interval_s: float, memory_s: float, speed_m_s: float, floor_std_m_s2: float,
                 gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> None:
        self.interval_s, self.memory_s, self.speed_m_s = interval_s, memory_s, speed_m_s
        self.floor_std_m_s2, self.gravity_m_s2 = floor_std_m_s2, gravity_m_s2
        self.reset()

    def reset(self) -> None:
        """Forget the interval's readings and the held motion (after a gap, at a start)."""
        self._sum = self._square = 0.0
        self._count = 0
        self._held = 0.0
        self._t_last: float | None = None
        self._t_update = -np.inf

    def shift(self, delta_s: float) -> None:
        """The clock stepped by ``delta_s`` (s): the schedule with it."""
        self._t_update += delta_s
        if self._t_last is not None:
            self._t_last += delta_s

    def update(self, t: float, accel_b: np.ndarray,
               gyro_b: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Take the reading at ``t``; at the end of an interval, ``(mean_accel_b (..., 3), variance
        (...))`` for :func:`gravity_continuous`, else None."""
        f_b, w_b = np.asarray(accel_b, float), np.asarray(gyro_b, float)
        dt = 0.0 if self._t_last is None else t - self._t_last
        self._t_last = t
        if dt > self.memory_s:
            # After a gap (or a saturated stretch, which the filter predicts through): start over.
            self.reset()
            self._t_last, dt = t, 0.0
        if f_b.ndim == 1:
            self._add_one(dt, f_b.tolist(), w_b.tolist())
        else:
            if self._count == 0:
                self._sum = np.zeros_like(f_b)
            # points.cross: np.cross's bits at half its per-call cost (7 against 15 us)
            self._sum = self._sum - points.cross(dt * w_b, self._sum) + f_b
            self._square = self._square + (f_b[..., 0] * f_b[..., 0] + f_b[..., 1] * f_b[..., 1]
                                           + f_b[..., 2] * f_b[..., 2])
        self._count += 1
        # Relative slack: stamps k / rate differ by a rounding from the interval's multiple of 1 / rate.
        if t - self._t_update < self.interval_s * (1.0 - 1e-9):
            return None
        return self._close(t, w_b)

    def _add_one(self, dt: float, f_b: list, w_b: list) -> None:
        """One filter's reading into the sums: :meth:`update`'s arithmetic on Python floats, the
        same IEEE operations in the same order as the batch's numpy (:func:`points.cross`'s
        products and differences), so the same bits, at a fifth of the cost (numpy's calls on
        3-vectors, 20-25 us a reading)."""
        sx, sy, sz = (0.0, 0.0, 0.0) if self._count == 0 else self._sum
        ax, ay, az = dt * w_b[0], dt * w_b[1], dt * w_b[2]
        fx, fy, fz = f_b
        self._sum = ((sx - (ay * sz - az * sy)) + fx, (sy - (az * sx - ax * sz)) + fy,
                     (sz - (ax * sy - ay * sx)) + fz)
        self._square = self._square + (fx * fx + fy * fy + fz * fz)

    def _close(self, t: float, w_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = self._count
        mean = np.asarray(self._sum) / n
        # Turning keeps norms, so sum |f|^2 - n |mean|^2 is the turned readings' scatter; a third per axis.
        spread = np.maximum(self._square / n - np.einsum("...i,...i->...", mean, mean), 0.0)
        scatter = spread / (3 * max(n - 1, 1))
        elapsed = self.interval_s if not np.isfinite(self._t_update) else t - self._t_update
        motion = ((np.linalg.norm(mean, axis=-1) - self.gravity_m_s2) ** 2
                  + (self.speed_m_s * np.linalg.norm(w_b, axis=-1)) ** 2)
        self._held = np.maximum(motion, self._held * np.exp(-elapsed / self.memory_s))
        correlated = (self._held + self.floor_std_m_s2**2) * max(1.0, self.memory_s / self.interval_s)
        variance = np.minimum(scatter + correlated, GRAVITY_CONTINUOUS_MAX_STD_M_S2**2)
        self._sum = self._square = 0.0
        self._count, self._t_update = 0, t
        return mean, variance
