"""Gravity as the tilt reference while quasi-static: the accelerometers read the reaction to
gravity, ``f_b = -C_be g_e(r_e)`` (m/s^2, body axes; up for a level IMU), when the IMU neither
accelerates nor turns much (:class:`sins_ukf_core.detectors.QuasiStaticDetector` decides).

The window's mean accelerometer reading ``y_a`` is predicted through the state's sensor errors,
``reading_of(-C_be g_e)`` (eq. 8), so it corrects roll and pitch (yaw leaves gravity unchanged)
and, with the tilt known from elsewhere, the accelerometer bias. Its noise: the reading's white
noise averaged over the window plus ``std`` for the accelerations the detector lets through
(the dominant term: at a tolerance of 0.1 m/s^2 the tilt is good to about 0.6 deg).
"""

from __future__ import annotations

import numpy as np

from .. import earth
from .. import quaternion as quat
from ..mechanization import StrapdownModel
from .base import Observation, attitude_eb, per_axis, position_e


def gravity_tilt(t: float, mean_accel_b: np.ndarray, variance_m2_s4: np.ndarray) -> Observation:
    """The gravity update at ``t``: the window's mean accelerometer reading ``(..., 3)`` m/s^2 with
    its variance per axis ``(...)`` or ``(..., 3)`` (m/s^2)^2."""
    y = np.asarray(mean_accel_b, float)
    r = per_axis(variance_m2_s4, y.shape)[..., None] * np.eye(3)
    return Observation("gravity_tilt", float(t), y, r, _predict_accel_at_rest)


def _predict_accel_at_rest(nav: StrapdownModel, rows: np.ndarray) -> np.ndarray:
    f_b = -quat.rotate(quat.conjugate(attitude_eb(nav, rows)), earth.gravity_ecef(position_e(nav, rows)))
    return nav.reading_of(rows, f_b, np.zeros_like(f_b))[..., :3]
