"""Input kind ``barometer``: a static pressure, ``sensor_msgs/FluidPressure`` (``header``,
``fluid_pressure`` in Pa, ``variance`` in Pa^2; 0: unknown), read as a relative altitude through
the standard atmosphere (:mod:`sins_ukf_core.measurements.barometer`: the ISA troposphere, the
constants, the temperature assumption), with a pressure bias estimated as a calibration state
(``<key>.pressure_bias``, Pa, owner the instance's key ``barometer:<name>``;
:mod:`sins_ukf_core.calibration`) where ``bias_prior_std_pa`` is above zero.

The reference, what heights are relative to, is one of:

- ``reference_pressure_pa`` 0 (the default): the instance's first reading once the filter runs,
  paired with the filter's own ellipsoidal height of the sensor then. That reading is the
  reference and is not fused (``reference``, counted); before the filter runs: ``no_reference``.
  The bias's prior must then cover the filter's height error at that moment (12 Pa per metre near
  sea level) and the reading's noise. It is taken again after a reset of the runner;
- ``reference_pressure_pa`` above zero: the pressure at the datum's ellipsoidal height (the world
  frame's origin: a station's QFE, or a pressure measured there), the bias then the weather's change
  since; with ``datum: first_fix``, a reading before that fix is ``no_datum``.

Refused with a count (nothing fused, no reference taken): a pressure that is not finite
(``non_finite_pressure``) or not above zero (``non_positive_pressure``), a variance that is not
finite, negative or above ``max_variance_pa2`` (``absurd_variance``). A variance of 0 (unknown) is
replaced by ``default_std_pa`` squared, counted ``substituted`` by the core; others are raised to
``std_floor_pa`` squared.

Only instances named in ``inputs`` use this kind (``<name>.kind: barometer``): no ``use_barometer``.
The bias state needs ``imu_role: input`` (a ConfigError at start-up otherwise).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from sins_ukf_core.calibration import Calibration
from sins_ukf_core.measurements import Observation
from sins_ukf_core.measurements.barometer import PRESSURE_BIAS, Barometer, PressureReference, point_height_m
from sins_ukf_core.parameters import ParameterSet, parameter

from .. import conversions as cv
from .kind import InputInstance, InputKind


@dataclass(frozen=True)
class BarometerSettings(ParameterSet):
    """An instance's settings (``<name>.<setting>``) of the barometer kind (the module docstring)."""

    family: ClassVar[str] = "barometer input"

    lever_arm_m: list = parameter([0.0, 0.0, 0.0], "the pressure port from base_link's origin, base_link "
                                  "axes, m", -100.0, 100.0, length=3, when="startup")
    reference_pressure_pa: float = parameter(0.0, "the pressure at the datum's height, Pa; 0: the first "
                                             "reading, at the filter's height then", 0.0, 2e5, when="startup")
    temperature_offset_k: float = parameter(0.0, "the air's temperature at the reference less the ISA's "
                                            "at its pressure altitude, K", -80.0, 80.0, when="startup")
    bias_prior_std_pa: float = parameter(100.0, "prior std of the pressure bias state, Pa; 0: no bias state "
                                         "(the reference holds for good)", 0.0, 1e4, when="startup")
    bias_random_walk_pa_per_sqrt_s: float = parameter(1.0, "random walk of the pressure bias state (the "
                                                      "weather, the sensor's drift), Pa/sqrt(s)", 0.0, 1e3,
                                                      when="startup")
    default_std_pa: float = parameter(10.0, "pressure std where the message's variance is 0 (unknown), Pa",
                                      0.0, 1e4, above_low=True, when="startup")
    std_floor_pa: float = parameter(0.0, "least pressure std, Pa", 0.0, 1e4, when="startup")
    max_variance_pa2: float = parameter(1e6, "a variance above this is absurd and the reading refused, "
                                        "Pa^2", 0.0, 1e12, above_low=True, when="startup")


def _bias_state(instance: InputInstance) -> str | None:
    return f"{instance.sensor}.{PRESSURE_BIAS}" if instance.settings.bias_prior_std_pa > 0.0 else None


def calibrations(instance: InputInstance) -> tuple[Calibration, ...]:
    """The instance's pressure bias state, where ``bias_prior_std_pa`` is above zero."""
    s = instance.settings
    if _bias_state(instance) is None:
        return ()
    return (Calibration(instance.sensor, PRESSURE_BIAS, 1, "Pa",
                        "barometer pressure bias: the pressure at the reference height less the reference's",
                        s.bias_prior_std_pa, s.bias_random_walk_pa_per_sqrt_s),)


def reading_refusal(pressure_pa: float, variance_pa2: float, max_variance_pa2: float) -> str | None:
    """Why a reading is refused before the core (the module docstring), or None."""
    if not math.isfinite(pressure_pa):
        return "non_finite_pressure"
    if pressure_pa <= 0.0:
        return "non_positive_pressure"
    if not 0.0 <= variance_pa2 <= max_variance_pa2:  # NaN fails too
        return "absurd_variance"
    return None


def _reference(runner: Any, instance: InputInstance, pressure_pa: float,
               stamp_ns: int) -> tuple[PressureReference | None, str | None]:
    """The instance's reference and, where this reading is taken as it or none can be had, why it
    is not fused."""
    s, e = instance.settings, runner.estimator
    if s.reference_pressure_pa > 0.0:
        if not runner.origin_known:
            return None, "no_datum"
        datum_height_m = float(e.origin_lla[2])
        return PressureReference.isa(s.reference_pressure_pa, datum_height_m, s.temperature_offset_k), None
    taken = runner.input_memory.get(instance.name)
    if taken is not None:
        return taken, None
    if not e.initialised:
        return None, "no_reference"
    if stamp_ns == 0:  # refused by the runner: not a reading to refer to
        return None, None
    now = e.solution()  # base_link's origin and attitude: the port from there (lever_arm_m, base_link)
    height_m = float(point_height_m(now.r_e, now.q_eb, np.asarray(s.lever_arm_m, float)))
    runner.input_memory[instance.name] = PressureReference.isa(pressure_pa, height_m, s.temperature_offset_k)
    return runner.input_memory[instance.name], "reference"


def process(runner: Any, msg: Any, instance: InputInstance) -> Any:
    """A FluidPressure message (the module docstring), fused at its stamp."""
    s, e = instance.settings, runner.estimator
    stamp_ns = cv.stamp_to_nanoseconds(msg.header.stamp)
    pressure_pa, variance_pa2 = float(msg.fluid_pressure), float(msg.variance)
    model = Barometer(e.aiding.lever_arm_from_imu(s.lever_arm_m), KIND.sensor, _bias_state(instance))
    refusal = reading_refusal(pressure_pa, variance_pa2, s.max_variance_pa2)
    reference = None
    if refusal is None:
        reference, refusal = _reference(runner, instance, pressure_pa, stamp_ns)
    if refusal is None and stamp_ns != 0:
        if variance_pa2 == 0.0:
            e.aiding.counters[instance.sensor]["substituted"] += 1
            variance_pa2 = s.default_std_pa**2
        variance_pa2 = max(variance_pa2, s.std_floor_pa**2)

    def observation(t: float) -> Observation:
        return dataclasses.replace(model.observation(t, pressure_pa, variance_pa2, reference),
                                   source=instance.source)
    return runner.fuse_input(instance.name, stamp_ns, str(msg.header.frame_id), refusal, observation)


KIND = InputKind("barometer", "barometer", process, msgtype="sensor_msgs/msg/FluidPressure", topic="pressure",
                 settings=BarometerSettings, calibrations=calibrations,
                 refusals=("non_finite_pressure", "non_positive_pressure", "absurd_variance", "reference",
                           "no_reference", "no_datum"),
                 summary="a static pressure (FluidPressure): a relative altitude, ISA, with a pressure bias")
