"""Simulated ADIS16354 IMU: the study's sensor model (eq. 7) on exact truth trajectories.

Sensor model, per triad (accelerometer on ``f_b``, gyro on ``w_ib_b``), mode ``real``::

    y = (I + diag(s) + M) x + b_turn_on + b_in_run(t) + n

- ``s`` scale-factor errors (fractions), drawn once per run, ``N(0, scale_factor_std^2)``;
- ``M`` misalignment: six independent small angles off the diagonal, ``N(0, misalignment_std^2)``
  (the study neglects it: default 0);
- ``b_turn_on`` drawn once per run, ``N(0, turn_on_bias_std^2)``;
- ``b_in_run`` a first-order Gauss-Markov process with correlation time ``tau`` and steady-state
  std equal to the datasheet's in-run bias stability (a modelling choice: the datasheet figure is
  the Allan-deviation floor, which a GM process of that std only approximates), started in
  steady state;
- ``n`` white noise. Convention (Allan variance): a white-noise density ``N`` (unit/sqrt(Hz))
  sampled at ``fs`` has per-sample std ``N sqrt(fs)``;
- then saturation at the part's range and quantisation to its LSB, each when switched on in the
  profile. A saturated reading is reported as the first code at or beyond the range, so a consumer
  testing ``|y| >= range`` finds it.

Modes: ``perfect`` (the truth, exactly, at the output instants), ``ideal`` (truth plus white noise
only), ``real`` (everything above).

Sampling paths:

- device path (``output_rate_hz=None``): truth sampled at the internal rate (819.2 Hz), errors
  added there, saturation, the on-chip Bartlett FIR (``fir_taps`` triangular weights) and
  decimation by ``decimation`` to ``internal_sample_rate_hz / decimation``. An output at ``t_k``
  averages the internal samples up to and including ``t_k`` (causal, like the part), so it lags
  the truth at ``t_k`` by the FIR group delay ``(fir_taps - 1) / (2 internal rate)``.
- direct path (``output_rate_hz`` given): the study's sampling-time sweep needs rates the part
  cannot give (1000 Hz > 819.2 Hz, 10 Hz without the FIR): truth sampled at that rate with
  per-sample noise std ``N sqrt(output_rate_hz)``, no FIR.

Random streams: run ``i`` of seed ``seed`` uses ``SeedSequence(seed, spawn_key=(i, source))``
with one source each for accelerometer noise, gyro noise, the constant errors and the two GM
processes. The same seed reproduces the data; ``generate(..., run=i)`` equals run ``i`` of
``generate_batch``; the white noise of ``ideal`` and ``real`` runs of one seed is the same.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy.signal import lfilter

from .constants import DEG, STANDARD_GRAVITY_M_S2
from .trajectory import Manoeuvring, Truth, UniformAcceleration

__all__ = ["MODES", "ImuData", "ImuProfile", "SimulatedImu"]

MODES = ("perfect", "ideal", "real")

_MG = 1e-3 * STANDARD_GRAVITY_M_S2
"""One milli-g in m/s^2 (datasheet convention, standard gravity)."""

_SOURCE_ACCEL_NOISE, _SOURCE_GYRO_NOISE, _SOURCE_CONSTANT, _SOURCE_ACCEL_GM, _SOURCE_GYRO_GM = range(5)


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
        _check_rate(output_rate_hz)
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


def _check_rate(output_rate_hz: float) -> None:
    if not (isinstance(output_rate_hz, int | float) and math.isfinite(output_rate_hz) and output_rate_hz > 0):
        raise ValueError(f"output_rate_hz: {output_rate_hz!r} must be a positive number")


@dataclass(frozen=True)
class ImuData:
    """Simulated readings and the errors that made them; ``...`` is the run axis of a batch.

    ``t`` (N,) s output instants; ``accel_b`` (..., N, 3) m/s^2 and ``gyro_b`` (..., N, 3) rad/s
    readings; ``truth`` at ``t`` (shared by all runs); the realised errors: total bias
    ``accel_bias_b`` (..., N, 3) m/s^2, ``gyro_bias_b`` (..., N, 3) rad/s (turn-on plus in-run, as
    seen at the output, i.e. after the FIR on the device path), their constant parts
    ``accel_turn_on_bias_b``, ``gyro_turn_on_bias_b`` (..., 3), scale-factor errors
    ``accel_scale``, ``gyro_scale`` (..., 3) fractions, misalignment matrices
    ``accel_misalignment``, ``gyro_misalignment`` (..., 3, 3) rad (zero diagonal); the output rate
    (Hz), mode, path (``device``/``direct``) and the per-sample noise std of the readings.
    """

    t: np.ndarray
    accel_b: np.ndarray
    gyro_b: np.ndarray
    truth: Truth
    accel_bias_b: np.ndarray
    gyro_bias_b: np.ndarray
    accel_turn_on_bias_b: np.ndarray
    gyro_turn_on_bias_b: np.ndarray
    accel_scale: np.ndarray
    gyro_scale: np.ndarray
    accel_misalignment: np.ndarray
    gyro_misalignment: np.ndarray
    output_rate_hz: float
    mode: str
    path: str
    accel_noise_std_m_s2: float
    gyro_noise_std_rad_s: float

    @property
    def runs(self) -> int | None:
        """Number of runs of a batch, None for a single run."""
        return self.accel_b.shape[0] if self.accel_b.ndim == 3 else None

    def run(self, index: int) -> ImuData:
        """One run of a batch."""
        if self.runs is None:
            raise ValueError("run: this ImuData holds a single run")
        return ImuData(self.t, self.accel_b[index], self.gyro_b[index], self.truth,
                       self.accel_bias_b[index], self.gyro_bias_b[index], self.accel_turn_on_bias_b[index],
                       self.gyro_turn_on_bias_b[index], self.accel_scale[index], self.gyro_scale[index],
                       self.accel_misalignment[index], self.gyro_misalignment[index], self.output_rate_hz,
                       self.mode, self.path, self.accel_noise_std_m_s2, self.gyro_noise_std_rad_s)


Trajectory = UniformAcceleration | Manoeuvring


class SimulatedImu:
    """ADIS16354 simulator: ``SimulatedImu(profile, mode, seed).generate(trajectory, duration_s)``.

    ``profile`` defaults to :class:`ImuProfile()` (the typical figures); ``mode`` one of
    :data:`MODES`; ``seed`` an int (None draws fresh entropy, kept in ``seed_entropy``).
    """

    def __init__(self, profile: ImuProfile | None = None, mode: str = "real",
                 seed: int | None = None) -> None:
        if mode not in MODES:
            raise ValueError(f"mode: {mode!r} is not one of {', '.join(MODES)}")
        self.profile = ImuProfile() if profile is None else profile
        self.mode = mode
        self.seed_entropy = np.random.SeedSequence(seed).entropy

    def accel_noise_std_m_s2(self, output_rate_hz: float | None = None) -> float:
        """Per-sample accelerometer noise std (m/s^2) of this simulator's readings: 0 in ``perfect``
        mode, the white noise in ``ideal``, plus the quantisation ``LSB / sqrt(12)`` in ``real``
        when quantising; device path if ``output_rate_hz`` is None."""
        return self._noise_std(self.profile.accel_noise_std_m_s2(output_rate_hz), self.profile.accel_lsb_m_s2)

    def gyro_noise_std_rad_s(self, output_rate_hz: float | None = None) -> float:
        """Per-sample gyro noise std (rad/s), as :meth:`accel_noise_std_m_s2`."""
        return self._noise_std(self.profile.gyro_noise_std_rad_s(output_rate_hz), self.profile.gyro_lsb_rad_s)

    def _noise_std(self, white: float, lsb: float) -> float:
        if self.mode == "perfect":
            return 0.0
        if self.mode == "real" and self.profile.quantisation:
            return math.sqrt(white**2 + lsb**2 / 12.0)
        return white

    def generate(self, trajectory: Trajectory, duration_s: float | None = None,
                 output_rate_hz: float | None = None, run: int = 0) -> ImuData:
        """Readings over ``[0, duration_s]`` (default ``trajectory.duration_s``) for one run.

        ``output_rate_hz`` None: device path at ``profile.device_output_rate_hz``; a number: direct
        path at that rate. ``run`` selects the random stream (run ``i`` of :meth:`generate_batch`).
        Arrays are (N, 3), errors (3,) or (N, 3), see :class:`ImuData`.
        """
        return self._simulate(trajectory, duration_s, output_rate_hz, [run], batch=False)

    def generate_batch(self, trajectory: Trajectory, duration_s: float | None = None, runs: int = 50,
                       output_rate_hz: float | None = None) -> ImuData:
        """``runs`` independent runs on the same truth: arrays (runs, N, 3), errors (runs, 3) etc.

        Memory: about six arrays of ``runs x N x 3`` float64 are alive at the peak.
        """
        if isinstance(runs, bool) or not isinstance(runs, int | np.integer) or runs < 1:
            raise ValueError(f"runs: {runs!r} must be a positive integer")
        return self._simulate(trajectory, duration_s, output_rate_hz, list(range(int(runs))), batch=True)

    # Internals ---------------------------------------------------------------------------

    def _rng(self, run: int, source: int) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence(self.seed_entropy, spawn_key=(run, source)))

    def _simulate(self, trajectory: Trajectory, duration_s: float | None, output_rate_hz: float | None,
                  runs: list[int], batch: bool) -> ImuData:
        p = self.profile
        if duration_s is None:
            duration_s = getattr(trajectory, "duration_s", None)
            if duration_s is None:
                raise ValueError("duration_s: not given and the trajectory has none")
        if not (isinstance(duration_s, int | float) and math.isfinite(duration_s) and duration_s >= 0):
            raise ValueError(f"duration_s: {duration_s!r} must be a non-negative number")
        if any(isinstance(r, bool) or not isinstance(r, int | np.integer) or r < 0 for r in runs):
            raise ValueError(f"run: {runs!r} must be non-negative integers")

        device = output_rate_hz is None
        if device:
            rate_hz, signal_rate_hz = p.device_output_rate_hz, p.internal_sample_rate_hz
            step, taps = p.decimation, (p.fir_taps if self.mode != "perfect" else 1)
        else:
            _check_rate(output_rate_hz)
            rate_hz = signal_rate_hz = float(output_rate_hz)
            step, taps = 1, 1
        # The small tolerance keeps an output exactly at duration_s despite rounding.
        n_out = math.floor(duration_s * rate_hz + 1e-9) + 1
        # Internal samples start taps - 1 earlier so the first output's FIR window is full.
        sample_index = np.arange(-(taps - 1), (n_out - 1) * step + 1)
        out_index = (taps - 1) + step * np.arange(n_out)
        truth_s = trajectory.truth(sample_index / signal_rate_hz)
        truth_out = truth_s[out_index]
        t_out = truth_out.t

        n_runs, n_s = len(runs), len(sample_index)
        zeros3 = np.zeros((n_runs, 3))
        accel_scale, gyro_scale = zeros3.copy(), zeros3.copy()
        accel_b0, gyro_b0 = zeros3.copy(), zeros3.copy()
        accel_m, gyro_m = np.zeros((n_runs, 3, 3)), np.zeros((n_runs, 3, 3))
        if self.mode != "real":
            accel_y = np.broadcast_to(truth_s.f_b, (n_runs, n_s, 3)).copy()
            gyro_y = np.broadcast_to(truth_s.w_ib_b, (n_runs, n_s, 3)).copy()
            accel_bias = np.zeros((n_runs, n_s, 3))
            gyro_bias = np.zeros((n_runs, n_s, 3))
        else:
            off_diagonal = ~np.eye(3, dtype=bool)
            for i, run in enumerate(runs):
                rng = self._rng(run, _SOURCE_CONSTANT)
                # Fixed draw order: changing it would change every seeded data set.
                accel_scale[i] = p.accel_scale_factor_std * rng.standard_normal(3)
                gyro_scale[i] = p.gyro_scale_factor_std * rng.standard_normal(3)
                accel_b0[i] = p.accel_turn_on_bias_std_m_s2 * rng.standard_normal(3)
                gyro_b0[i] = p.gyro_turn_on_bias_std_rad_s * rng.standard_normal(3)
                accel_m[i][off_diagonal] = p.misalignment_std_rad * rng.standard_normal(6)
                gyro_m[i][off_diagonal] = p.misalignment_std_rad * rng.standard_normal(6)
            accel_bias = accel_b0[:, None, :] + self._gauss_markov(
                runs, _SOURCE_ACCEL_GM, n_s, p.accel_bias_stability_m_s2, signal_rate_hz)
            gyro_bias = gyro_b0[:, None, :] + self._gauss_markov(
                runs, _SOURCE_GYRO_GM, n_s, p.gyro_bias_stability_rad_s, signal_rate_hz)
            eye = np.eye(3)
            accel_gain = eye + accel_m + accel_scale[:, :, None] * eye
            gyro_gain = eye + gyro_m + gyro_scale[:, :, None] * eye
            accel_y = np.einsum("rij,nj->rni", accel_gain, truth_s.f_b) + accel_bias
            gyro_y = np.einsum("rij,nj->rni", gyro_gain, truth_s.w_ib_b) + gyro_bias

        if self.mode != "perfect":
            accel_std = p.accel_noise_density_m_s2_per_rt_hz * math.sqrt(signal_rate_hz)
            gyro_std = p.gyro_noise_density_rad_s_per_rt_hz * math.sqrt(signal_rate_hz)
            for i, run in enumerate(runs):
                accel_y[i] += accel_std * self._rng(run, _SOURCE_ACCEL_NOISE).standard_normal((n_s, 3))
                gyro_y[i] += gyro_std * self._rng(run, _SOURCE_GYRO_NOISE).standard_normal((n_s, 3))

        saturate = self.mode == "real" and p.saturation
        if saturate:
            # The sensing element clips before the digital filter.
            np.clip(accel_y, -p.accel_range_m_s2, p.accel_range_m_s2, out=accel_y)
            np.clip(gyro_y, -p.gyro_range_rad_s, p.gyro_range_rad_s, out=gyro_y)

        accel_y, gyro_y, accel_bias, gyro_bias = (self._filter(a, taps, out_index)
                                                  for a in (accel_y, gyro_y, accel_bias, gyro_bias))

        if self.mode == "real" and p.quantisation:
            accel_y = self._quantise(accel_y, p.accel_lsb_m_s2, p.accel_range_m_s2, saturate)
            gyro_y = self._quantise(gyro_y, p.gyro_lsb_rad_s, p.gyro_range_rad_s, saturate)
        elif saturate:
            np.clip(accel_y, -p.accel_range_m_s2, p.accel_range_m_s2, out=accel_y)
            np.clip(gyro_y, -p.gyro_range_rad_s, p.gyro_range_rad_s, out=gyro_y)

        def single(a: np.ndarray) -> np.ndarray:
            return a if batch else a[0]

        return ImuData(
            t=t_out, accel_b=single(accel_y), gyro_b=single(gyro_y), truth=truth_out,
            accel_bias_b=single(accel_bias), gyro_bias_b=single(gyro_bias),
            accel_turn_on_bias_b=single(accel_b0), gyro_turn_on_bias_b=single(gyro_b0),
            accel_scale=single(accel_scale), gyro_scale=single(gyro_scale),
            accel_misalignment=single(accel_m), gyro_misalignment=single(gyro_m),
            output_rate_hz=rate_hz, mode=self.mode, path="device" if device else "direct",
            accel_noise_std_m_s2=self.accel_noise_std_m_s2(output_rate_hz),
            gyro_noise_std_rad_s=self.gyro_noise_std_rad_s(output_rate_hz),
        )

    def _gauss_markov(self, runs: list[int], source: int, n_s: int, std: float, rate_hz: float) -> np.ndarray:
        """First-order GM with steady-state ``std`` and the profile's correlation time, (runs, n_s, 3)."""
        if std == 0.0:
            return np.zeros((len(runs), n_s, 3))
        dt_over_tau = 1.0 / (rate_hz * self.profile.bias_correlation_time_s)
        phi = math.exp(-dt_over_tau)
        drive = np.stack([self._rng(run, source).standard_normal((n_s, 3)) for run in runs])
        # Innovation std keeps the variance at std^2; expm1 keeps it accurate for dt << tau.
        drive[:, 1:, :] *= std * math.sqrt(-math.expm1(-2.0 * dt_over_tau))
        # A steady-state first value makes the process stationary from t = 0.
        drive[:, 0, :] *= std
        return lfilter([1.0], [1.0, -phi], drive, axis=1)

    def _filter(self, y: np.ndarray, taps: int, out_index: np.ndarray) -> np.ndarray:
        """Bartlett FIR along time (axis 1) and decimation to ``out_index``."""
        if taps > 1:
            y = lfilter(self.profile.fir_weights, [1.0], y, axis=1)
        return y[:, out_index]

    def _quantise(self, y: np.ndarray, lsb: float, range_value: float, saturate: bool) -> np.ndarray:
        """Round to the LSB; saturated readings to the first code at or beyond the range."""
        code = np.rint(y / lsb)
        if saturate:
            saturated_code = math.ceil(range_value / lsb - 1e-9)
            # The FIR of clipped samples can land a rounding error below the range.
            clipped = np.abs(y) >= range_value * (1.0 - 1e-12)
            code = np.where(clipped, np.sign(y) * saturated_code, code)
        limit = 2 ** (self.profile.adc_bits - 1)
        return np.clip(code, -limit, limit - 1) * lsb
