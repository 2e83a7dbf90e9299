"""The world frame the estimator reports in (REP 103/105 ``odom``-style): ENU axes at a geodetic
origin, ``n`` in the names. :class:`WorldFrame` is one origin's, frozen: a caller (the ROS layer,
the bag tools) keeps it and converts with it, ECEF to ENU and back, without reaching into the
estimator (:attr:`Estimator.world`; a datum taken from the first fix makes a new one)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import earth
from . import quaternion as quat


@dataclass(frozen=True)
class WorldFrame:
    """ENU at ``origin_lla`` (latitude, longitude rad, ellipsoidal height m): ``origin_r_e`` its ECEF
    point (m), ``c_en`` the ENU axes to ECEF (``(3, 3)``), ``q_en`` the same rotation (Hamilton,
    scalar first). Arrays are never changed in place."""

    origin_lla: np.ndarray
    origin_r_e: np.ndarray
    c_en: np.ndarray
    q_en: np.ndarray

    @classmethod
    def at(cls, lat_rad: float, lon_rad: float, h_m: float) -> WorldFrame:
        """The frame anchored at a geodetic point."""
        c_en = earth.dcm_ecef_from_enu(lat_rad, lon_rad)
        origin_r_e = earth.geodetic_to_ecef(lat_rad, lon_rad, h_m)
        return cls(np.array([lat_rad, lon_rad, h_m], dtype=float), origin_r_e, c_en, quat.from_dcm(c_en))

    def position_of(self, r_e: np.ndarray) -> np.ndarray:
        """A point ``(3,)`` ECEF (m) in the world frame, m: ``C_ne (r_e - r0_e)``."""
        return self.c_en.T @ (r_e - self.origin_r_e)

    def ecef_of(self, p_n: np.ndarray) -> np.ndarray:
        """A point ``(3,)`` of the world frame (m) in ECEF, m: ``r0_e + C_en p_n``."""
        return self.origin_r_e + self.c_en @ p_n

    def geodetic_position(self, lat_rad: float, lon_rad: float, h_m: float) -> np.ndarray:
        """A geodetic point (rad, m) in the world frame, m."""
        return self.position_of(earth.geodetic_to_ecef(lat_rad, lon_rad, h_m))

    def attitude_of(self, q_eb: np.ndarray) -> np.ndarray:
        """An attitude ``q_eb`` (body to ECEF) as ``q_nb`` (body to the world frame's ENU)."""
        return quat.multiply(quat.conjugate(self.q_en), q_eb)

    def attitude_in_ecef(self, q_nb: np.ndarray) -> np.ndarray:
        """An attitude ``q_nb`` (body to the world frame's ENU) as ``q_eb`` (body to ECEF)."""
        return quat.multiply(self.q_en, q_nb)
