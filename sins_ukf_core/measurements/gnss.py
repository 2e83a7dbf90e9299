"""GNSS: the antenna's position (a geodetic fix) and its velocity (ENU).

Both are predicted at the antenna, ``lever_arm_b_m`` from the IMU in body axes, and compared in
the ENU frame at the fix, the frame of a NavSatFix's covariance (m^2, East-North-Up):

- position: ``C_ne(fix) (r_e + C_eb l - r_fix_e)``, measured as zero (the fix's own ECEF position
  is subtracted before anything else, so the ECEF coordinates' 6e6 m never meet the centimetres);
- velocity: ``C_ne(fix) (v_e + C_eb (w_eb_b x l))``, in m/s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial

import numpy as np

from .. import earth
from .. import quaternion as quat
from ..mechanization import StrapdownModel
from ..validation import geodetic_refusal
from .base import Observation, Role, attitude_eb, cross, position_e, rate_eb_b, velocity_e


@dataclass(frozen=True)
class GnssPosition:
    """Antenna position fixes; ``lever_arm_b_m`` from the IMU to the antenna, body axes, m."""

    lever_arm_b_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    sensor: str = "gnss_position"

    def observation(self, t: float, lat_rad: np.ndarray, lon_rad: np.ndarray, h_m: np.ndarray,
                    covariance_enu_m2: np.ndarray,
                    height_range_m: tuple[float, float] | list[float] | None = None) -> Observation:
        """A fix at ``t`` (s): geodetic latitude, longitude (rad), ellipsoidal height (m), each
        ``(...)`` for a batch, and its covariance ``(..., 3, 3)`` in ENU at the fix, m^2. One beyond
        the Earth's latitudes and longitudes, or outside ``height_range_m`` (m, None: any height),
        is marked ``out_of_range`` (:func:`~sins_ukf_core.validation.geodetic_refusal`)."""
        refusal = geodetic_refusal(lat_rad, lon_rad, h_m, height_range_m)
        fix_e = earth.geodetic_to_ecef(lat_rad, lon_rad, h_m)
        c_ne = np.swapaxes(earth.dcm_ecef_from_enu(lat_rad, lon_rad), -1, -2)
        predict = partial(self.predict, fix_e=fix_e[..., None, :], c_ne=c_ne)
        # The measurement is the fix itself, carried by predict: a fix that is not finite shows in y.
        y = np.where(np.isfinite(fix_e), 0.0, np.nan)
        return Observation(self.sensor, float(t), y, np.asarray(covariance_enu_m2, float), predict,
                           refusal=refusal, role=Role.ABSOLUTE | Role.FIX)

    def predict(self, nav: StrapdownModel, rows: np.ndarray, fix_e: np.ndarray,
                c_ne: np.ndarray) -> np.ndarray:
        """``(..., k, 3)`` the antenna's offset from the fix, ENU at the fix, m."""
        offset_e = position_e(nav, rows) - fix_e
        if np.count_nonzero(self.lever_arm_b_m):
            offset_e = offset_e + quat.rotate(attitude_eb(nav, rows), self.lever_arm_b_m)
        return offset_e @ np.swapaxes(c_ne, -1, -2)


def fix_of(obs: Observation) -> tuple[np.ndarray, np.ndarray]:
    """The fix an observation of :class:`GnssPosition` compares with: its ECEF position ``(..., 3)``
    m and ``C_ne`` at it ``(..., 3, 3)`` (a start or a datum is taken from it)."""
    keywords = obs.predict.keywords
    return keywords["fix_e"][..., 0, :], keywords["c_ne"]


@dataclass(frozen=True)
class GnssVelocity:
    """Antenna velocity relative to the Earth, ENU axes; ``lever_arm_b_m`` as :class:`GnssPosition`."""

    lever_arm_b_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    sensor: str = "gnss_velocity"

    def observation(self, t: float, v_enu_m_s: np.ndarray, covariance_enu: np.ndarray, lat_rad: np.ndarray,
                    lon_rad: np.ndarray) -> Observation:
        """A velocity ``(..., 3)`` m/s in ENU at ``lat_rad``, ``lon_rad`` (the receiver's position,
        or the estimate's: the axes turn 1.6e-4 rad per km), covariance ``(..., 3, 3)`` (m/s)^2."""
        c_ne = np.swapaxes(earth.dcm_ecef_from_enu(lat_rad, lon_rad), -1, -2)
        return Observation(self.sensor, float(t), np.asarray(v_enu_m_s, float),
                           np.asarray(covariance_enu, float), partial(self.predict, c_ne=c_ne),
                           role=Role.ABSOLUTE | Role.COURSE)

    def predict(self, nav: StrapdownModel, rows: np.ndarray, c_ne: np.ndarray) -> np.ndarray:
        """``(..., k, 3)`` the antenna's velocity, ENU, m/s."""
        v_e = velocity_e(nav, rows)
        if np.count_nonzero(self.lever_arm_b_m):
            arm_b = cross(rate_eb_b(nav, rows), self.lever_arm_b_m)
            v_e = v_e + quat.rotate(attitude_eb(nav, rows), arm_b)
        return v_e @ np.swapaxes(c_ne, -1, -2)
