"""The ADIS16354's parameters: :class:`ImuProfile`, 1:1 with ``params/adis16354.yaml``.

Datasheet units in the fields (deg/s, mg, %, mrad), SI in the properties; the per-sample noise
std of each sampling path follows the white-noise convention and the FIR of
:mod:`sins_ukf_core.sim.imu`, which turns a profile into readings.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..constants import DEG, STANDARD_GRAVITY_M_S2

__all__ = ["ImuProfile", "check_output_rate"]

_MG = 1e-3 * STANDARD_GRAVITY_M_S2
"""One milli-g in m/s^2 (datasheet convention, standard gravity)."""


@dataclass(frozen=True)
class ImuProfile:
    """ADIS16354 parameters, 1:1 with ``params/adis16354.yaml`` (documented there; datasheet units).

    Values are typical figures of the part or, for scale factors and biases, of a MEMS datasheet
    of its class; SI values are the properties below.
    """

    gyro_rate_noise_density_dps_per_rt_hz: float = 0.05
    accel_noise_density_mg_per_rt_hz: float = 0.26
    gyro_in_run_bias_stability_dps: float = 0.015
    accel_in_run_bias_stability_mg: float = 0.7
    bias_correlation_time_s: float = 100.0
    gyro_turn_on_bias_std_dps: float = 0.5
    accel_turn_on_bias_std_mg: float = 10.0
    gyro_scale_factor_std_pct: float = 0.5
    accel_scale_factor_std_pct: float = 0.5
    misalignment_std_mrad: float = 0.0
    gyro_lsb_dps: float = 0.07326
    accel_lsb_mg: float = 0.4672
    adc_bits: int = 14
    gyro_range_dps: float = 300.0
    accel_range_g: float = 1.7
    internal_sample_rate_hz: float = 819.2
    fir_taps: int = 1
    decimation: int = 1
    quantisation: bool = True
    saturation: bool = True

    def __post_init__(self) -> None:
        for f in fields(self):
            _check_type(f.name, getattr(self, f.name), f.type)
        non_negative = ("gyro_rate_noise_density_dps_per_rt_hz", "accel_noise_density_mg_per_rt_hz",
                        "gyro_in_run_bias_stability_dps", "accel_in_run_bias_stability_mg",
                        "gyro_turn_on_bias_std_dps", "accel_turn_on_bias_std_mg")
        for name in non_negative:
            _check_range(name, getattr(self, name), 0.0, 1e6)
        _check_range("bias_correlation_time_s", self.bias_correlation_time_s, 1e-6, 1e9, low_open=True)
        for name in ("gyro_scale_factor_std_pct", "accel_scale_factor_std_pct"):
            _check_range(name, getattr(self, name), 0.0, 50.0)
        _check_range("misalignment_std_mrad", self.misalignment_std_mrad, 0.0, 100.0)
        for name in ("gyro_lsb_dps", "accel_lsb_mg", "gyro_range_dps", "accel_range_g",
                     "internal_sample_rate_hz"):
            _check_range(name, getattr(self, name), 0.0, 1e6, low_open=True)
        _check_range("adc_bits", self.adc_bits, 2, 32)
        if self.fir_taps not in (1, 2, 4, 8, 16, 32, 64):
            raise ValueError(f"fir_taps: {self.fir_taps!r} is not a power of 2 in [1, 64]")
        _check_range("decimation", self.decimation, 1, 1_000_000)
        codes = 2 ** (self.adc_bits - 1)
        for name, range_value, lsb in (("gyro_range_dps", self.gyro_range_dps, self.gyro_lsb_dps),
                                       ("accel_range_g", self.accel_range_g, 1e-3 * self.accel_lsb_mg)):
            if range_value / lsb > codes:
                raise ValueError(f"{name}: {range_value!r} needs {range_value / lsb:.0f} LSB, more than "
                                 f"the {self.adc_bits}-bit code range ({codes})")

    # Construction ------------------------------------------------------------------------

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> ImuProfile:
        """Profile from a flat mapping; omitted keys keep their defaults, unknown keys are an error."""
        if not isinstance(values, Mapping):
            raise TypeError(f"IMU profile: expected a mapping, got {type(values).__name__}")
        known = [f.name for f in fields(cls)]
        unknown = sorted(set(values) - set(known))
        if unknown:
            raise ValueError(f"{', '.join(unknown)}: unknown IMU profile key(s) (known: {', '.join(known)})")
        types = {f.name: f.type for f in fields(cls)}
        coerced = {}
        for key, value in values.items():
            # YAML writes 100 for 100.0 and 4.0 for 4: accept those, nothing looser.
            if types[key] == "float" and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            elif types[key] == "int" and isinstance(value, float) and value.is_integer():
                value = int(value)
            coerced[key] = value
        return cls(**coerced)

    @classmethod
    def from_yaml(cls, path: str | Path) -> ImuProfile:
        """Profile from a YAML file holding a flat mapping (see ``params/adis16354.yaml``)."""
        path = Path(path)
        with path.open(encoding="utf-8") as stream:
            data = yaml.safe_load(stream)
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise ValueError(f"{path}: expected a mapping at the top level")
        try:
            return cls.from_dict(data)
        except ValueError as error:
            raise ValueError(f"{path}: {error}") from None

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    # SI views ----------------------------------------------------------------------------

    @property
    def gyro_noise_density_rad_s_per_rt_hz(self) -> float:
        return self.gyro_rate_noise_density_dps_per_rt_hz * DEG

    @property
    def accel_noise_density_m_s2_per_rt_hz(self) -> float:
        return self.accel_noise_density_mg_per_rt_hz * _MG

    @property
    def gyro_bias_stability_rad_s(self) -> float:
        return self.gyro_in_run_bias_stability_dps * DEG

    @property
    def accel_bias_stability_m_s2(self) -> float:
        return self.accel_in_run_bias_stability_mg * _MG

    @property
    def gyro_turn_on_bias_std_rad_s(self) -> float:
        return self.gyro_turn_on_bias_std_dps * DEG

    @property
    def accel_turn_on_bias_std_m_s2(self) -> float:
        return self.accel_turn_on_bias_std_mg * _MG

    @property
    def gyro_scale_factor_std(self) -> float:
        """Fraction (0.005 = 0.5 %)."""
        return self.gyro_scale_factor_std_pct * 1e-2

    @property
    def accel_scale_factor_std(self) -> float:
        """Fraction (0.005 = 0.5 %)."""
        return self.accel_scale_factor_std_pct * 1e-2

    @property
    def misalignment_std_rad(self) -> float:
        return self.misalignment_std_mrad * 1e-3

    @property
    def gyro_lsb_rad_s(self) -> float:
        return self.gyro_lsb_dps * DEG

    @property
    def accel_lsb_m_s2(self) -> float:
        return self.accel_lsb_mg * _MG

    @property
    def gyro_range_rad_s(self) -> float:
        return self.gyro_range_dps * DEG

    @property
    def accel_range_m_s2(self) -> float:
        return self.accel_range_g * STANDARD_GRAVITY_M_S2

    @property
    def device_output_rate_hz(self) -> float:
        """Output rate of the device path, Hz: internal rate / decimation."""
        return self.internal_sample_rate_hz / self.decimation

    @property
    def fir_weights(self) -> np.ndarray:
        """Bartlett (triangular) FIR weights, (fir_taps,), summing to 1."""
        n = self.fir_taps
        # Triangle with non-zero end taps (scipy's ``triang`` for even n): every tap averages a sample.
        k = np.arange(1, n + 1)
        w = 1.0 - np.abs(2 * k - (n + 1)) / n
        return w / np.sum(w)

    @property
    def fir_noise_factor(self) -> float:
        """``sqrt(sum w^2)``: white-noise std after the FIR relative to before, dimensionless."""
        return float(np.sqrt(np.sum(self.fir_weights**2)))

    @property
    def fir_delay_s(self) -> float:
        """Group delay of the FIR on the device path, s."""
        return (self.fir_taps - 1) / (2.0 * self.internal_sample_rate_hz)

    def accel_noise_std_m_s2(self, output_rate_hz: float | None = None) -> float:
        """Per-sample accelerometer white-noise std (m/s^2) at the output: device path if
        ``output_rate_hz`` is None (density x sqrt(internal rate) x FIR factor), else direct."""
        return self.accel_noise_density_m_s2_per_rt_hz * self._noise_rate_factor(output_rate_hz)

    def gyro_noise_std_rad_s(self, output_rate_hz: float | None = None) -> float:
        """Per-sample gyro white-noise std (rad/s) at the output, as :meth:`accel_noise_std_m_s2`."""
        return self.gyro_noise_density_rad_s_per_rt_hz * self._noise_rate_factor(output_rate_hz)

    def _noise_rate_factor(self, output_rate_hz: float | None) -> float:
        if output_rate_hz is None:
            return math.sqrt(self.internal_sample_rate_hz) * self.fir_noise_factor
        check_output_rate(output_rate_hz)
        return math.sqrt(output_rate_hz)


def _check_type(name: str, value: Any, type_name: Any) -> None:
    type_name = getattr(type_name, "__name__", type_name)
    if type_name == "bool":
        ok = isinstance(value, bool | np.bool_)
    elif type_name == "int":
        ok = isinstance(value, int | np.integer) and not isinstance(value, bool)
    else:
        ok = (isinstance(value, int | float | np.floating | np.integer) and not isinstance(value, bool)
              and math.isfinite(value))
    if not ok:
        raise ValueError(f"{name}: expected {'a finite number' if type_name == 'float' else type_name}, "
                         f"got {value!r}")


def _check_range(name: str, value: float, low: float, high: float, low_open: bool = False) -> None:
    if value < low or value > high or (low_open and value <= low):
        interval = f"({low}, {high}]" if low_open else f"[{low}, {high}]"
        raise ValueError(f"{name}: {value!r} is outside {interval}")


def check_output_rate(output_rate_hz: float) -> None:
    """A direct-path output rate must be a positive finite number (Hz)."""
    if not (isinstance(output_rate_hz, int | float) and math.isfinite(output_rate_hz) and output_rate_hz > 0):
        raise ValueError(f"output_rate_hz: {output_rate_hz!r} must be a positive number")

