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
from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from ..imu_grades import SIMULATION_MODES
from .imu_profile import ImuProfile, check_output_rate
from .trajectories import Trajectory
from .trajectory import Truth

__all__ = ["MODES", "ImuData", "SimulatedImu"]

MODES = SIMULATION_MODES

_SOURCE_ACCEL_NOISE, _SOURCE_GYRO_NOISE, _SOURCE_CONSTANT, _SOURCE_ACCEL_GM, _SOURCE_GYRO_GM = range(5)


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


@dataclass(frozen=True)
class _TriadModel:
    """One triad's figures in SI (m/s^2 for the accelerometer, rad/s for the gyro) and its random
    streams: white-noise density (unit/sqrt(Hz)), in-run bias stability, LSB and range."""

    noise_density: float
    bias_stability: float
    lsb: float
    range_value: float
    noise_source: int
    gauss_markov_source: int


def _triad_models(profile: ImuProfile) -> tuple[_TriadModel, _TriadModel]:
    """The accelerometer's and the gyro's :class:`_TriadModel`, in that order."""
    p = profile
    return (_TriadModel(p.accel_noise_density_m_s2_per_rt_hz, p.accel_bias_stability_m_s2, p.accel_lsb_m_s2,
                        p.accel_range_m_s2, _SOURCE_ACCEL_NOISE, _SOURCE_ACCEL_GM),
            _TriadModel(p.gyro_noise_density_rad_s_per_rt_hz, p.gyro_bias_stability_rad_s, p.gyro_lsb_rad_s,
                        p.gyro_range_rad_s, _SOURCE_GYRO_NOISE, _SOURCE_GYRO_GM))


@dataclass(frozen=True)
class _ConstantErrors:
    """One triad's errors drawn once per run: ``scale`` (runs, 3) fractions, ``turn_on_bias``
    (runs, 3) in the triad's unit, ``misalignment`` (runs, 3, 3) rad with a zero diagonal."""

    scale: np.ndarray
    turn_on_bias: np.ndarray
    misalignment: np.ndarray

    @classmethod
    def zero(cls, n_runs: int) -> _ConstantErrors:
        return cls(np.zeros((n_runs, 3)), np.zeros((n_runs, 3)), np.zeros((n_runs, 3, 3)))

    def gain(self) -> np.ndarray:
        """``I + diag(s) + M``, (runs, 3, 3): what multiplies the true signal in eq. 7."""
        eye = np.eye(3)
        return eye + self.misalignment + self.scale[:, :, None] * eye


@dataclass(frozen=True)
class _SamplingGrid:
    """Where the truth is sampled and which samples are output (see "Sampling paths" above).

    Signal sample ``k`` of ``sample_index`` is at ``k / signal_rate_hz`` s (errors and noise are
    generated at that rate); ``out_index`` are the positions in it of the ``output_rate_hz``
    outputs; ``taps`` the FIR taps applied (1: none).
    """

    device: bool
    output_rate_hz: float
    signal_rate_hz: float
    taps: int
    sample_index: np.ndarray
    out_index: np.ndarray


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
        if duration_s is None:
            duration_s = getattr(trajectory, "duration_s", None)
            if duration_s is None:
                raise ValueError("duration_s: not given and the trajectory has none")
        if not (isinstance(duration_s, int | float) and math.isfinite(duration_s) and duration_s >= 0):
            raise ValueError(f"duration_s: {duration_s!r} must be a non-negative number")
        if any(isinstance(r, bool) or not isinstance(r, int | np.integer) or r < 0 for r in runs):
            raise ValueError(f"run: {runs!r} must be non-negative integers")

        grid = self._sampling_grid(duration_s, output_rate_hz)
        truth_s = trajectory.truth(grid.sample_index / grid.signal_rate_hz)
        accel_errors, gyro_errors = self._constant_errors(runs)
        accel_model, gyro_model = _triad_models(self.profile)
        accel_y, accel_bias = self._triad_readings(accel_model, truth_s.f_b, accel_errors, runs, grid)
        gyro_y, gyro_bias = self._triad_readings(gyro_model, truth_s.w_ib_b, gyro_errors, runs, grid)

        def single(a: np.ndarray) -> np.ndarray:
            return a if batch else a[0]

        truth_out = truth_s[grid.out_index]
        return ImuData(
            t=truth_out.t, accel_b=single(accel_y), gyro_b=single(gyro_y), truth=truth_out,
            accel_bias_b=single(accel_bias), gyro_bias_b=single(gyro_bias),
            accel_turn_on_bias_b=single(accel_errors.turn_on_bias),
            gyro_turn_on_bias_b=single(gyro_errors.turn_on_bias),
            accel_scale=single(accel_errors.scale), gyro_scale=single(gyro_errors.scale),
            accel_misalignment=single(accel_errors.misalignment),
            gyro_misalignment=single(gyro_errors.misalignment),
            output_rate_hz=grid.output_rate_hz, mode=self.mode, path="device" if grid.device else "direct",
            accel_noise_std_m_s2=self.accel_noise_std_m_s2(output_rate_hz),
            gyro_noise_std_rad_s=self.gyro_noise_std_rad_s(output_rate_hz),
        )

    def _sampling_grid(self, duration_s: float, output_rate_hz: float | None) -> _SamplingGrid:
        """The device path's grid if ``output_rate_hz`` is None, else the direct path's."""
        p = self.profile
        device = output_rate_hz is None
        if device:
            rate_hz, signal_rate_hz = p.device_output_rate_hz, p.internal_sample_rate_hz
            step, taps = p.decimation, (p.fir_taps if self.mode != "perfect" else 1)
        else:
            check_output_rate(output_rate_hz)
            rate_hz = signal_rate_hz = float(output_rate_hz)
            step, taps = 1, 1
        # The small tolerance keeps an output exactly at duration_s despite rounding.
        n_out = math.floor(duration_s * rate_hz + 1e-9) + 1
        # Internal samples start taps - 1 earlier so the first output's FIR window is full.
        sample_index = np.arange(-(taps - 1), (n_out - 1) * step + 1)
        out_index = (taps - 1) + step * np.arange(n_out)
        return _SamplingGrid(device, rate_hz, signal_rate_hz, taps, sample_index, out_index)

    def _constant_errors(self, runs: list[int]) -> tuple[_ConstantErrors, _ConstantErrors]:
        """The accelerometer's and the gyro's errors drawn once per run (zero unless ``real``)."""
        p = self.profile
        accel, gyro = _ConstantErrors.zero(len(runs)), _ConstantErrors.zero(len(runs))
        if self.mode != "real":
            return accel, gyro
        off_diagonal = ~np.eye(3, dtype=bool)
        for i, run in enumerate(runs):
            rng = self._rng(run, _SOURCE_CONSTANT)
            # Fixed draw order: changing it would change every seeded data set.
            accel.scale[i] = p.accel_scale_factor_std * rng.standard_normal(3)
            gyro.scale[i] = p.gyro_scale_factor_std * rng.standard_normal(3)
            accel.turn_on_bias[i] = p.accel_turn_on_bias_std_m_s2 * rng.standard_normal(3)
            gyro.turn_on_bias[i] = p.gyro_turn_on_bias_std_rad_s * rng.standard_normal(3)
            accel.misalignment[i][off_diagonal] = p.misalignment_std_rad * rng.standard_normal(6)
            gyro.misalignment[i][off_diagonal] = p.misalignment_std_rad * rng.standard_normal(6)
        return accel, gyro

    def _triad_readings(self, model: _TriadModel, x_s: np.ndarray, errors: _ConstantErrors, runs: list[int],
                        grid: _SamplingGrid) -> tuple[np.ndarray, np.ndarray]:
        """One triad from its true signal ``x_s`` (n_s, 3) at the signal rate to the output: eq. 7,
        white noise, saturation, FIR and decimation, quantisation. Returns the readings and the
        total bias (turn-on plus in-run, through the FIR and decimation), each (runs, n_out, 3)."""
        n_runs, n_s = len(runs), len(grid.sample_index)
        if self.mode == "real":
            bias = errors.turn_on_bias[:, None, :] + self._gauss_markov(
                runs, model.gauss_markov_source, n_s, model.bias_stability, grid.signal_rate_hz)
            y = np.einsum("rij,nj->rni", errors.gain(), x_s) + bias
        else:
            y = np.broadcast_to(x_s, (n_runs, n_s, 3)).copy()
            bias = np.zeros((n_runs, n_s, 3))
        if self.mode != "perfect":
            std = model.noise_density * math.sqrt(grid.signal_rate_hz)
            for i, run in enumerate(runs):
                y[i] += std * self._rng(run, model.noise_source).standard_normal((n_s, 3))
        saturate = self.mode == "real" and self.profile.saturation
        if saturate:
            # The sensing element clips before the digital filter.
            np.clip(y, -model.range_value, model.range_value, out=y)
        y, bias = (self._filter(a, grid.taps, grid.out_index) for a in (y, bias))
        if self.mode == "real" and self.profile.quantisation:
            y = self._quantise(y, model.lsb, model.range_value, saturate)
        elif saturate:
            np.clip(y, -model.range_value, model.range_value, out=y)
        return y, bias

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
