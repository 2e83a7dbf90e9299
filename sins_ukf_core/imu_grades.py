"""Named IMU profiles: the data-sheet figures the estimator's noise and sensor-error parameters
default from (``imu_profile``), written once here.

Each :class:`ImuGrade` holds a part's figures in data-sheet units (deg/s, mg, %, per sqrt(Hz));
:meth:`ImuGrade.estimator_defaults` turns them into the estimator's parameters (SI):

- white noise: the std of one reading at the profile's stated output rate, density x sqrt(rate)
  (the convention of ``accel_noise_std_m_s2``); at another rate the parameter is set explicitly;
- bias random walks: the in-run bias instability taken as the steady-state std ``sigma`` of a
  first-order Gauss-Markov process of correlation time ``tau``, whose driving white noise is
  ``sigma sqrt(2 / tau)``; the filter's random walk has that density (it grows as the process does
  over ``tau`` and keeps growing after it: on the safe side for a long run);
- initial bias stds: the turn-on (run-to-run) bias; the initial scale-factor std: the larger of the
  accelerometer's and the gyro's scale-factor errors (one parameter serves both).

The ADIS16354's figures are also the simulator's default sensor (:mod:`sins_ukf_core.sim.imu_profile`
takes them from here). The sources of the other grades, and which figures could not be checked
against a copy of the data sheet, are said in :data:`IMU_GRADES` and ``params/estimator.yaml``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .constants import DEG, STANDARD_GRAVITY_M_S2

MG_M_S2 = 1e-3 * STANDARD_GRAVITY_M_S2
"""One milli-g in m/s^2 (data-sheet convention, standard gravity)."""
_MG = MG_M_S2


def gauss_markov_random_walk(instability: float, correlation_time_s: float) -> float:
    """The driving white noise of a first-order Gauss-Markov process of steady-state std
    ``instability`` and correlation time ``correlation_time_s``: ``sigma sqrt(2 / tau)``, in the
    instability's unit per sqrt(s) (the filter's bias random walk, see the module docstring)."""
    return instability * math.sqrt(2.0 / correlation_time_s)

SIMULATION_MODES = ("perfect", "ideal", "real")
"""Which of a part's errors the simulator applies (:class:`sins_ukf_core.sim.imu.SimulatedImu`'s
``mode``: none, noise only, all). Defined here, beside the figures, so that the nodes' parameter
tables can offer the choice without importing the simulator (and scipy.signal) at start-up."""


@dataclass(frozen=True)
class ImuGrade:
    """One IMU's data-sheet figures (1 sigma; data-sheet units in the names)."""

    output_rate_hz: float
    """The rate at which the per-reading noise defaults are taken, Hz."""
    gyro_noise_density_dps_per_rt_hz: float
    accel_noise_density_mg_per_rt_hz: float
    gyro_bias_instability_dps: float
    accel_bias_instability_mg: float
    bias_correlation_time_s: float
    """Correlation time of the Gauss-Markov bias model (data sheets give none: a modelling choice)."""
    gyro_turn_on_bias_dps: float
    accel_turn_on_bias_mg: float
    gyro_scale_factor_pct: float
    accel_scale_factor_pct: float
    source: str

    def _random_walk(self, instability: float) -> float:
        return gauss_markov_random_walk(instability, self.bias_correlation_time_s)

    def estimator_defaults(self) -> dict[str, float]:
        """The estimator parameters this profile sets (their names in ``EstimatorConfig``, SI)."""
        rate = math.sqrt(self.output_rate_hz)
        return {
            "initial_scale_factor_std": 1e-2 * max(self.gyro_scale_factor_pct, self.accel_scale_factor_pct),
            "initial_accel_bias_std_m_s2": self.accel_turn_on_bias_mg * _MG,
            "initial_gyro_bias_std_rad_s": self.gyro_turn_on_bias_dps * DEG,
            "accel_bias_random_walk_m_s2_per_sqrt_s": self._random_walk(self.accel_bias_instability_mg * _MG),
            "gyro_bias_random_walk_rad_s_per_sqrt_s": self._random_walk(self.gyro_bias_instability_dps * DEG),
            "accel_noise_std_m_s2": self.accel_noise_density_mg_per_rt_hz * _MG * rate,
            "gyro_noise_std_rad_s": self.gyro_noise_density_dps_per_rt_hz * DEG * rate,
        }


_DPH = 1.0 / 3600.0
"""One deg/h in deg/s."""

ADIS16354 = ImuGrade(
    output_rate_hz=819.2, gyro_noise_density_dps_per_rt_hz=0.05, accel_noise_density_mg_per_rt_hz=0.26,
    gyro_bias_instability_dps=0.015, accel_bias_instability_mg=0.7, bias_correlation_time_s=100.0,
    gyro_turn_on_bias_dps=0.5, accel_turn_on_bias_mg=10.0, gyro_scale_factor_pct=0.5,
    accel_scale_factor_pct=0.5,
    source="Analog Devices ADIS16354 typical figures (noise densities, in-run bias stabilities, 819.2 Hz "
           "internal rate); turn-on biases and scale factors of a MEMS data sheet of its class, as the "
           "simulator has them (no copy of the data sheet at hand to check)")
"""The project's reference IMU (the study's, the simulator's default)."""

IMU_GRADES: dict[str, ImuGrade] = {
    "adis16354": ADIS16354,
    "consumer_mems": ImuGrade(
        output_rate_hz=100.0, gyro_noise_density_dps_per_rt_hz=0.015, accel_noise_density_mg_per_rt_hz=0.23,
        gyro_bias_instability_dps=0.25, accel_bias_instability_mg=1.0, bias_correlation_time_s=100.0,
        gyro_turn_on_bias_dps=5.0, accel_turn_on_bias_mg=50.0, gyro_scale_factor_pct=1.5,
        accel_scale_factor_pct=0.5,
        source="TDK InvenSense ICM-20948 data sheet (phone/consumer 9-axis): noise densities 0.015 "
               "deg/s/sqrt(Hz) and 230 ug/sqrt(Hz), initial zero-rate tolerance +-5 deg/s, zero-g +-50 mg, "
               "gyro sensitivity tolerance +-1.5 %, accelerometer +-0.5 %; it states no bias instability: "
               "the in-run figures are its temperature coefficients (about 0.05 deg/s/K, 0.2 mg/K, cf. "
               "Bosch BMI088) over a 5 K warm-up, an assumption; figures recalled, not checked against a "
               "copy here"),
    "industrial_mems": ImuGrade(
        output_rate_hz=2000.0, gyro_noise_density_dps_per_rt_hz=0.008, accel_noise_density_mg_per_rt_hz=0.063,
        gyro_bias_instability_dps=8.0 * _DPH, accel_bias_instability_mg=0.013, bias_correlation_time_s=100.0,
        gyro_turn_on_bias_dps=0.2, accel_turn_on_bias_mg=25.0, gyro_scale_factor_pct=0.5,
        accel_scale_factor_pct=0.5,
        source="Analog Devices ADIS16470 data sheet: in-run bias stability 8 deg/h and 13 ug, angular random "
               "walk 0.34 deg/sqrt(h), rate noise density 0.008 deg/s/sqrt(Hz), velocity random walk 0.037 "
               "m/s/sqrt(h) (= 0.063 mg/sqrt(Hz)), 2000 samples/s; turn-on biases (+-0.2 deg/s, +-25 mg) and "
               "sensitivity errors (0.5 %) recalled, not checked against a copy here"),
    "tactical_mems": ImuGrade(
        output_rate_hz=125.0, gyro_noise_density_dps_per_rt_hz=0.15 / 60.0,
        accel_noise_density_mg_per_rt_hz=0.07 / 60.0 / _MG, gyro_bias_instability_dps=0.5 * _DPH,
        accel_bias_instability_mg=0.05, bias_correlation_time_s=3600.0, gyro_turn_on_bias_dps=4.0 * _DPH,
        accel_turn_on_bias_mg=0.75, gyro_scale_factor_pct=0.05, accel_scale_factor_pct=0.03,
        source="Safran Sensonor STIM300 data sheet figures as tabulated in NAVIGATION (ION) for a "
               "STIM300: angular random walk 0.15 deg/sqrt(h), gyro bias stability 0.5 deg/h, bias "
               "repeatability 4 deg/h; velocity random walk 0.07 m/s/sqrt(h), accelerometer bias "
               "stability 0.05 mg, repeatability 0.75 mg; bias time constant 1 h (that table's choice); "
               "scale factors (500 and 300 ppm) recalled, not checked; per reading at 125 Hz"),
    "microstrain_3dm_gx3_25": ImuGrade(
        output_rate_hz=200.0, gyro_noise_density_dps_per_rt_hz=0.03, accel_noise_density_mg_per_rt_hz=0.08,
        gyro_bias_instability_dps=18.0 * _DPH, accel_bias_instability_mg=0.04, bias_correlation_time_s=100.0,
        gyro_turn_on_bias_dps=0.25, accel_turn_on_bias_mg=2.0, gyro_scale_factor_pct=0.05,
        accel_scale_factor_pct=0.05,
        source="LORD MicroStrain 3DM-GX3-25 data sheet (the pyshoe foot trials' IMU): gyro in-run bias "
               "stability +-18 deg/h, initial bias error +-0.25 deg/s, scale factor stability +-0.05 %, "
               "noise density 0.03 deg/s/sqrt(Hz); accelerometer in-run bias stability +-0.04 mg, initial "
               "bias error +-0.002 g, scale factor stability +-0.05 %, noise density 80 ug/sqrt(Hz); the "
               "bias stabilities, initial biases and scale factors as params/foot_pyshoe.yaml has cited "
               "them, the noise densities recalled: none checked against a copy here; per reading at "
               "200 Hz, the trials' rate"),
}
"""The named profiles of ``imu_profile`` (Groves, Principles of GNSS, Inertial, and Multisensor
Integrated Navigation Systems, 2nd ed., 2013, sec. 4.4, places the grades: gyro bias about 1-100
deg/h tactical, far more for consumer MEMS; accelerometer bias 1-10 mg tactical)."""
