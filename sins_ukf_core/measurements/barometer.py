"""Barometer: a static pressure (Pa) as a relative altitude through the standard atmosphere, with a
slowly varying pressure bias.

The atmosphere is the ICAO/ISA troposphere (ISO 2533, below 11 km): temperature falling linearly
with height at ``ISA_LAPSE_K_M`` from ``ISA_T0_K`` (15 degC) at ``ISA_P0_PA``, hydrostatic, dry
air. Between two heights in such a layer

    p(h) = p_ref (1 - L (h - h_ref) / T_ref) ^ (g0 M / (R L))

with ``T_ref`` the air's temperature at ``h_ref``. The barometer is not given a sea level: it
measures height *relative* to a reference, the pressure ``p_ref`` at the ellipsoidal height
``h_ref`` (the filter's own height of the sensor at the instance's first reading, or the datum's
height with a configured reference pressure). So the geoid never enters: the heights are the
filter's (WGS84 ellipsoid), and only their differences from ``h_ref`` are read through the formula
(the geoid's slope across a run, centimetres per kilometre, is not modelled).

The temperature assumption: ``T_ref`` is the ISA's at the reference's pressure altitude,
``T0 - L H(p_ref)``, plus a configured deviation (``temperature_offset_k``). A real air ``dT``
warmer than assumed stretches height differences by ``dT / T`` (3.5 % for 10 K): a scale error
the bias does not take up, small over the tens of metres of a vehicle's run.

Measured is the pressure itself (``y`` in Pa, its variance in Pa^2, as a
``sensor_msgs/FluidPressure`` gives them), predicted per sigma point from the sensor point's
height: ``(p_ref + b) (1 - L (h - h_ref) / T_ref) ^ (g0 M / (R L))``, ``h`` the geodetic height of
``r_e + C_eb l`` (``l`` the lever arm from the IMU, body axes). ``b`` (Pa) is the pressure bias
state where the layout has it (:mod:`sins_ukf_core.calibration`, owner the instance's key,
quantity ``pressure_bias``): the change of the pressure at the reference height since the
reference was taken (the weather, the sensor's drift), a multiplier of the whole column as a
change of sea-level pressure is. Without it the reference holds for good.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial

import numpy as np

from .. import earth
from .. import quaternion as quat
from ..calibration import state_of
from ..constants import STANDARD_GRAVITY_M_S2
from ..mechanization import StrapdownModel
from .base import Observation, attitude_eb, position_e

ISA_P0_PA = 101_325.0
"""ISA sea-level pressure, Pa."""
ISA_T0_K = 288.15
"""ISA sea-level temperature, K (15 degC)."""
ISA_LAPSE_K_M = 0.0065
"""ISA tropospheric lapse rate, K/m (up to 11 km)."""
MOLAR_MASS_AIR_KG_MOL = 0.0289644
"""Molar mass of dry air, kg/mol (the US Standard Atmosphere 1976's)."""
GAS_CONSTANT_J_MOL_K = 8.3144598
"""Universal gas constant, J/(mol K)."""
ISA_EXPONENT = STANDARD_GRAVITY_M_S2 * MOLAR_MASS_AIR_KG_MOL / (GAS_CONSTANT_J_MOL_K * ISA_LAPSE_K_M)
"""``g0 M / (R L)``, about 5.2559."""
PRESSURE_BIAS = "pressure_bias"
"""The calibration quantity of a barometer's bias state (Pa)."""


def isa_pressure_altitude_m(pressure_pa: np.ndarray | float) -> np.ndarray:
    """The ISA pressure altitude (m above the 101325 Pa level) of a pressure (Pa, > 0)."""
    ratio = np.asarray(pressure_pa, float) / ISA_P0_PA
    return ISA_T0_K / ISA_LAPSE_K_M * (1.0 - ratio ** (1.0 / ISA_EXPONENT))


@dataclass(frozen=True)
class PressureReference:
    """The pressure ``pressure_pa`` (Pa) at the ellipsoidal height ``height_m`` (m) and the air's
    temperature there, ``temperature_k`` (K): what heights are read relative to (the module
    docstring)."""

    pressure_pa: float
    height_m: float
    temperature_k: float

    @classmethod
    def isa(cls, pressure_pa: float, height_m: float, temperature_offset_k: float = 0.0) -> PressureReference:
        """A reference whose temperature is the ISA's at the pressure's pressure altitude, plus
        ``temperature_offset_k``."""
        temperature = ISA_T0_K - ISA_LAPSE_K_M * float(isa_pressure_altitude_m(pressure_pa))
        return cls(float(pressure_pa), float(height_m), temperature + temperature_offset_k)

    def pressure_at(self, height_m: np.ndarray, bias_pa: np.ndarray | float = 0.0) -> np.ndarray:
        """The pressure (Pa) at ellipsoidal heights ``height_m``, the reference's own moved by
        ``bias_pa``. Past the height where the layer's temperature reaches zero (44 km above sea
        level: no sigma point of a vehicle's filter) it is held at a tiny positive value, finite."""
        ratio = 1.0 - ISA_LAPSE_K_M * (np.asarray(height_m, float) - self.height_m) / self.temperature_k
        return (self.pressure_pa + bias_pa) * np.maximum(ratio, 1e-9) ** ISA_EXPONENT


@dataclass(frozen=True)
class Barometer:
    """Static pressure at the point ``lever_arm_b_m`` from the IMU (body axes, m), read through the
    ISA relative to a :class:`PressureReference`, with the bias state ``bias_state`` (None: none)."""

    lever_arm_b_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    sensor: str = "barometer"
    bias_state: str | None = None

    def observation(self, t: float, pressure_pa: float, variance_pa2: float,
                    reference: PressureReference) -> Observation:
        """A pressure at ``t`` (s), Pa, with its variance (Pa^2), relative to ``reference``."""
        return Observation(self.sensor, float(t), np.array([float(pressure_pa)]),
                           np.array([[float(variance_pa2)]]), partial(self.predict, reference=reference))

    def height_m(self, nav: StrapdownModel, rows: np.ndarray) -> np.ndarray:
        """``(..., k)`` the sensor point's ellipsoidal height, m."""
        return point_height_m(position_e(nav, rows), attitude_eb(nav, rows), self.lever_arm_b_m)

    def predict(self, nav: StrapdownModel, rows: np.ndarray, reference: PressureReference) -> np.ndarray:
        """``(..., k, 1)`` the pressure each point predicts, Pa."""
        bias = state_of(nav, rows, self.bias_state)
        bias_pa = 0.0 if bias is None else bias[..., 0]
        return reference.pressure_at(self.height_m(nav, rows), bias_pa)[..., None]


def point_height_m(r_e: np.ndarray, q_eb: np.ndarray, lever_arm_b_m: np.ndarray) -> np.ndarray:
    """The ellipsoidal height (m) of the point ``lever_arm_b_m`` (body axes, m) from a body at
    ``r_e`` (ECEF, m) with attitude ``q_eb``: ``(...)`` for ``(..., 3)`` and ``(..., 4)``."""
    point_e = r_e
    if np.count_nonzero(lever_arm_b_m):
        point_e = point_e + quat.rotate(q_eb, lever_arm_b_m)
    return earth.ecef_to_geodetic(point_e)[..., 2]
