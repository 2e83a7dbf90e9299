"""Static levelling's window judged: whether its readings are what a still IMU reads, and what its
motion leaves of the tilt (:meth:`~sins_ukf_core.initialisation.Initialisation._level`); a gap
inside the window starts it again (``levelling_restarted``, ``Initialisation._start``), and so
does a window whose specific force no IMU on the Earth's surface reads (:func:`implausible_gravity`,
``levelling_refused``)."""

from __future__ import annotations

import numpy as np

from . import earth
from .chi2 import chi2_quantile
from .config import EstimatorConfig
from .measurements.schedule import site_gravity_m_s2


def window_motion(config: EstimatorConfig, accel: np.ndarray, gyro: np.ndarray, samples: int,
                  window_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Per filter, whether static levelling's window was still, and the tilt std (rad) its
    motion leaves: the window's means (``accel`` m/s^2, ``gyro`` rad/s, body axes) over
    ``samples`` readings spanning ``window_s`` (s).

    Still: ``|f| - g`` within what the accelerometer's noise and turn-on bias explain along
    gravity, and the mean rate within what the gyro's noise, turn-on bias and the Earth's rate
    explain (chi-square with 1 and 3 dof at ``stationary_probability``), the tests of
    :func:`~sins_ukf_core.measurements.schedule.detector_sizing`. A turn or an acceleration
    during the window leaves a mean that is neither gravity's direction nor the gyro bias: taken
    as they were (an IMU turning at 1 rad/s while it levelled, then still), the roll stayed 7.8 deg
    off at a 0.4 deg std, the 1 rad/s taken as the bias, and the zero-motion detector, referred
    to that window as its rest, called the rest that followed moving (no ZUPT in 60 s). Not
    still (counted ``levelled_in_motion``: in motion, or a turn-on bias past its configured
    std, which a gyro cannot tell from a steady turn): the tilt std grows by the turn across the
    window (the mean rate times the window) and the angle ``|f| - g`` makes with gravity; the
    gyro bias starts at zero with a std per axis of the larger of its prior's and the window's
    mean rate (either explanation inside it); the detector keeps its configured sizing."""
    c, p = config, config.stationary_probability
    g = site_gravity_m_s2(c)
    off_g = np.linalg.norm(accel, axis=-1) - g
    rate = np.linalg.norm(gyro, axis=-1)
    accel_variance = c.accel_noise_std_m_s2**2 / samples + c.initial_accel_bias_std_m_s2**2
    gyro_variance = (c.gyro_noise_std_rad_s**2 / samples + c.initial_gyro_bias_std_rad_s**2
                     + earth.OMEGA_IE_RAD_S**2)
    still = ((off_g**2 <= chi2_quantile(p, 1) * accel_variance)
             & (rate**2 <= chi2_quantile(p, 3) * gyro_variance))
    tilt_off_g = np.arcsin(np.minimum(np.abs(off_g) / g, 1.0))
    tilt_std = np.minimum(np.hypot(rate * window_s, tilt_off_g), np.pi / 2)
    return np.asarray(still), np.where(still, 0.0, tilt_std)


GRAVITY_BOUNDS = (0.5, 2.0)
"""The window's mean ``|f|`` over the site's gravity outside which static levelling refuses it: a
vehicle braking or turning at 0.5 g reads 1.12 g, a bump's mean over the window less; below half
or beyond twice is an accelerometer in other units (g: 0.10; ft/s^2: 3.28), a broken one, or a fall."""


def implausible_gravity(config: EstimatorConfig, accel: np.ndarray) -> float | None:
    """The window's mean ``|f|`` (m/s^2; ``accel`` its mean reading, body axes, ``(..., 3)``) where
    it is outside :data:`GRAVITY_BOUNDS` times the site's gravity (in a batch: the first filter's
    that is), else None. Levelled on, an accelerometer in g left a still IMU falling 397 m in 10 s
    at 88 sigma: the filter cannot know the unit is wrong, so it must not start on it."""
    g = site_gravity_m_s2(config)
    magnitude = np.atleast_1d(np.linalg.norm(accel, axis=-1))
    outside = (magnitude < GRAVITY_BOUNDS[0] * g) | (magnitude > GRAVITY_BOUNDS[1] * g)
    return float(magnitude[outside][0]) if np.any(outside) else None
