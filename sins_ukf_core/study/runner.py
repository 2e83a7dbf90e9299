"""Running the study: :class:`Study` simulates the data, starts the filters and runs the batches.

Each *batch* experiment runs ``runs`` independent filters as one
:class:`~sins_ukf_core.estimator.Estimator` batch (leading axis ``B = runs``) on data from
:class:`~sins_ukf_core.sim.imu.SimulatedImu`, and keeps per-epoch statistics over the runs
(:func:`~sins_ukf_core.study.statistics.epoch_statistics`).

Per-epoch bookkeeping is buffered: the step loop only copies ``x`` and the needed parts of
``P`` into chunk buffers; statistics are computed vectorised per chunk.

Random streams: the simulator's (seed, see :mod:`sins_ukf_core.sim.imu`), plus the study's own,
run ``i`` drawing from ``SeedSequence(seed, spawn_key=(i, 1000 + purpose))`` (initial errors,
calibration residuals), so run ``i`` is the same whatever the number of runs, and E1/E2/E3 share
noise, initial errors and (E2/E3) sensor errors.
"""

from __future__ import annotations

import math
import sys
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm import tqdm

from .. import quaternion as quat
from ..config import EstimatorConfig
from ..constants import DEG
from ..estimator import Estimator
from ..sim.imu import ImuData, SimulatedImu
from ..sim.imu_profile import ImuProfile
from ..sim.trajectory import trajectory_from_config
from ..state import strapdown_layout
from .config import SENSOR_ERROR_PRIORS, BatchSpec, StudyConfig, StudyConfigError
from .statistics import STAT_COLUMNS, STAT_COLUMNS_28, epoch_statistics

__all__ = ["BatchResult", "Study", "initial_state"]

_PURPOSE_INITIAL_ERROR = 1000
_PURPOSE_CALIBRATION = 1001


@dataclass
class BatchResult:
    """Per-epoch statistics of one batch and its timings.

    ``t_s`` (N,) epochs; ``stats`` column name -> (N,) array (see :data:`.statistics.STAT_COLUMNS`);
    ``final_pos_err_sq_m2`` (runs,) squared 3-D position error per run at the last epoch.
    Times: ``step_wall_s`` the filter loop (``Estimator.step`` plus buffer copies),
    ``bookkeeping_wall_s`` the statistics, ``median_step_s`` the median over chunks of the
    per-step filter time; ``data_wall_s`` the simulation.
    """

    spec: BatchSpec
    runs: int
    t_s: np.ndarray
    stats: dict[str, np.ndarray]
    final_pos_err_sq_m2: np.ndarray
    step_wall_s: float
    bookkeeping_wall_s: float
    median_step_s: float
    data_wall_s: float
    status_counts: dict[str, int] = field(default_factory=dict)
    readings_at_range: int = 0
    repairs: int = 0
    final_pos_err_e_m: np.ndarray | None = None
    """(runs, 3) position error (truth - estimate) at the last epoch, ECEF, m."""
    final_f_e_m_s2: np.ndarray | None = None
    """(3,) true specific force at the last epoch, ECEF axes, m/s^2."""

    def value_at(self, column: str, t_s: float) -> float:
        """A statistic at the epoch nearest ``t_s``."""
        return float(self.stats[column][int(np.argmin(np.abs(self.t_s - t_s)))])

    def final(self, column: str) -> float:
        return float(self.stats[column][-1])

    def final_pos_rmse_se_m(self) -> float:
        """Standard error of the last epoch's position RMSE (delta method over the runs), m."""
        e2 = self.final_pos_err_sq_m2
        if len(e2) < 2:
            return float("nan")
        rmse = math.sqrt(float(np.mean(e2)))
        return float(np.std(e2, ddof=1)) / (2.0 * rmse * math.sqrt(len(e2)))


def _study_normal(seed: int, runs: int, purpose: int, size: int) -> np.ndarray:
    """Standard normals ``(runs, size)``, run ``i`` from ``SeedSequence(seed, spawn_key=(i, purpose))``."""
    return np.stack([np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i, purpose)))
                     .standard_normal(size) for i in range(runs)])


def _sensor_error_spreads(profile: ImuProfile) -> dict[str, float]:
    """Run-to-run spreads of the simulator's eq. 7 errors at t = 0 (1 sigma, SI)."""
    return {
        "accel_scale": profile.accel_scale_factor_std,
        "gyro_scale": profile.gyro_scale_factor_std,
        "accel_bias_m_s2": math.hypot(profile.accel_turn_on_bias_std_m_s2, profile.accel_bias_stability_m_s2),
        "gyro_bias_rad_s": math.hypot(profile.gyro_turn_on_bias_std_rad_s, profile.gyro_bias_stability_rad_s),
    }


def _sensor_error_prior(config: StudyConfig, spec: BatchSpec,
                        data: ImuData) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """The 28-state filter's prior on the eq. 7 errors at t = 0: its std per error (SI) and each
    run's estimate (runs, 3). ``calibrated``: the truth plus a residual of
    ``calibration_residual_fraction`` of the run-to-run spread; ``none``: zero, the whole spread."""
    runs = data.accel_b.shape[0]
    spread = _sensor_error_spreads(config.profile)
    true_errors = {"accel_scale": data.accel_scale, "gyro_scale": data.gyro_scale,
                   "accel_bias_m_s2": data.accel_bias_b[:, 0, :],
                   "gyro_bias_rad_s": data.gyro_bias_b[:, 0, :]}
    if spec.sensor_error_prior == "calibrated":
        fraction = config.calibration_residual_fraction
        residual = _study_normal(config.seed, runs, _PURPOSE_CALIBRATION, 12)
        prior_std = {k: fraction * v for k, v in spread.items()}
        estimate = {k: true_errors[k] + prior_std[k] * residual[:, 3 * i:3 * i + 3]
                    for i, k in enumerate(spread)}
    else:
        prior_std = dict(spread)
        estimate = {k: np.zeros((runs, 3)) for k in spread}
    return prior_std, estimate


def initial_state(config: StudyConfig, spec: BatchSpec, data: ImuData, r_accel: float,
                  r_gyro: float) -> tuple[np.ndarray, np.ndarray]:
    """Start state ``(B, n_x)`` and its covariance ``(B, m, m)`` in multiplicative error coordinates.

    Navigation states: truth minus an error drawn from ``N(0, P0)`` (so ``truth - estimate``
    is that draw). ``f_b``, ``w_ib_b`` from the first reading, corrected by the sensor-error
    prior: ``f = (y - b_hat) / (1 + s_hat)``, whose error ``-(e_s f + e_b + n) / (1 + s_hat)``
    gives the P0 rows and its correlations with the sensor-error states. ``r_accel``,
    ``r_gyro``: the per-sample noise variances of the readings.
    """
    runs = data.accel_b.shape[0]
    truth = data.truth
    std = config.initial_std
    layout = strapdown_layout(spec.states, "multiplicative")
    err = layout.error
    nav = slice(err.r_e.start, err.q_eb.stop)
    nav_std = np.array([std["position_m"]] * 3 + [std["velocity_m_s"]] * 3 + [std["attitude_deg"] * DEG] * 3)
    e_nav = _study_normal(config.seed, runs, _PURPOSE_INITIAL_ERROR, nav.stop - nav.start) * nav_std
    r_e = truth.r_e[0] - e_nav[:, err.r_e]
    v_e = truth.v_e[0] - e_nav[:, err.v_e]
    q_eb = quat.multiply(truth.q_eb[0], quat.exp(-e_nav[:, err.q_eb]))
    y_a, y_g = data.accel_b[:, 0, :], data.gyro_b[:, 0, :]
    m = layout.error_dim
    diagonal = np.arange(m)
    p0 = np.zeros((runs, m, m))
    p0[:, diagonal[nav], diagonal[nav]] = nav_std**2
    if "sensor_errors" not in layout:
        p0[:, diagonal[err.f_b], diagonal[err.f_b]] = r_accel
        p0[:, diagonal[err.w_ib_b], diagonal[err.w_ib_b]] = r_gyro
        return np.concatenate((r_e, v_e, q_eb, y_a, y_g), axis=-1), p0
    prior_std, estimate = _sensor_error_prior(config, spec, data)
    gain_a, gain_g = 1.0 + estimate["accel_scale"], 1.0 + estimate["gyro_scale"]
    f_b = (y_a - estimate["accel_bias_m_s2"]) / gain_a
    w_ib_b = (y_g - estimate["gyro_bias_rad_s"]) / gain_g
    for rate_hat, gain, r_noise, s_key, b_key, blocks in (
            (f_b, gain_a, r_accel, "accel_scale", "accel_bias_m_s2", ("f_b", "s_a", "b_a")),
            (w_ib_b, gain_g, r_gyro, "gyro_scale", "gyro_bias_rad_s", ("w_ib_b", "s_g", "b_g"))):
        var_s, var_b = prior_std[s_key] ** 2, prior_std[b_key] ** 2
        i_rate, i_s, i_b = (err[block].start for block in blocks)
        for axis in range(3):
            a, s, b = i_rate + axis, i_s + axis, i_b + axis
            g = gain[:, axis]
            p0[:, a, a] = (rate_hat[:, axis] ** 2 * var_s + var_b + r_noise) / g**2
            p0[:, a, s] = p0[:, s, a] = -rate_hat[:, axis] * var_s / g
            p0[:, a, b] = p0[:, b, a] = -var_b / g
            p0[:, s, s] = var_s
            p0[:, b, b] = var_b
    sensor = np.concatenate([estimate[k] for k in ("accel_scale", "gyro_scale", "accel_bias_m_s2",
                                                   "gyro_bias_rad_s")], axis=-1)
    return np.concatenate((r_e, v_e, q_eb, f_b, w_ib_b, sensor), axis=-1), p0


@dataclass
class _LoopOutcome:
    """The filter loop of one batch: per-epoch statistics (column -> (N,)), the counts of step
    statuses other than ``updated``, and its timings, s: the steps with their buffer copies, the
    statistics, and each chunk's filter time per step."""

    stats: dict[str, np.ndarray]
    status_counts: Counter[str] = field(default_factory=Counter)
    step_wall_s: float = 0.0
    bookkeeping_wall_s: float = 0.0
    per_step_s: list[float] = field(default_factory=list)


class Study:
    """Runs the experiments of a :class:`StudyConfig`, caching batches and data by spec."""

    def __init__(self, config: StudyConfig, progress: bool = True) -> None:
        self.config = config
        self.progress = progress
        self.trajectory = trajectory_from_config(config.trajectory | {"duration_s": config.duration_s})
        self.results: dict[tuple[str, str], BatchResult] = {}
        self.experiment_wall_s: dict[str, float] = {}
        self._data: dict[tuple[str, float], tuple[ImuData, float]] = {}

    # Specs -----------------------------------------------------------------------------------
    def batch_spec(self, name: str, attitude: str | None = None, dt_s: float | None = None) -> BatchSpec:
        """The batch of experiment ``name`` (optionally with another attitude treatment or dt)."""
        c = self.config
        exp = c.experiments[name]
        filt = dict(c.filter) | dict(exp.get("filter", {}))
        states = int(exp.get("states", filt.pop("states", 16)))
        filt.pop("states", None)
        prior = exp.get("sensor_error_prior", "none")
        if prior not in SENSOR_ERROR_PRIORS:
            raise StudyConfigError(f"experiments.{name}.sensor_error_prior: {prior!r} is not one of "
                                   f"{SENSOR_ERROR_PRIORS}")
        att = attitude or filt.pop("attitude", "additive")
        filt.pop("attitude", None)
        integrator = filt.pop("integrator", "study")
        return BatchSpec(name=name, sensors=str(exp.get("sensors", "ideal")), states=states, attitude=att,
                         integrator=integrator, dt_s=float(dt_s or exp.get("dt_s", c.dt_s)),
                         sensor_error_prior=prior, filter_overrides=tuple(sorted(filt.items())))

    def estimator_config(self, spec: BatchSpec, sim: SimulatedImu) -> EstimatorConfig:
        rate = 1.0 / spec.dt_s
        t = self.config.trajectory
        values = dict(spec.filter_overrides) | {
            "states": spec.states, "attitude": spec.attitude, "integrator": spec.integrator,
            "accel_noise_std_m_s2": sim.accel_noise_std_m_s2(rate),
            "gyro_noise_std_rad_s": sim.gyro_noise_std_rad_s(rate),
            # One filter step per reading: no sub-steps at any of the study's dt.
            "max_step_s": max(spec.dt_s, 1e-5), "max_gap_s": max(1.0, 10.0 * spec.dt_s),
            "initial_latitude_deg": float(t.get("lat_deg", 55.0)),
            "initial_longitude_deg": float(t.get("lon_deg", 37.0)),
            "initial_height_m": float(t.get("h_m", 200.0)),
        }
        return EstimatorConfig.from_dict(values)

    def data(self, sensors: str, dt_s: float) -> tuple[ImuData, float]:
        """Simulated readings of all runs (direct path at ``1/dt``) and the time it took, cached
        while small (E2 and E3 share one data set)."""
        key = (sensors, dt_s)
        if key in self._data:
            return self._data[key][0], 0.0
        c = self.config
        tic = time.perf_counter()
        data = SimulatedImu(c.profile, sensors, c.seed).generate_batch(self.trajectory, c.duration_s, c.runs,
                                                                        output_rate_hz=1.0 / dt_s)
        wall = time.perf_counter() - tic
        if data.accel_b.size <= 3 * 2_000_000:
            self._data[key] = (data, wall)
        return data, wall

    # The batch -------------------------------------------------------------------------------
    def run_batch(self, spec: BatchSpec) -> BatchResult:
        """Run (or fetch) one batch: all runs through one batched :class:`Estimator`."""
        key = (spec.label, spec.attitude)
        if key in self.results:
            return self.results[key]
        data, data_wall = self.data(spec.sensors, spec.dt_s)
        est = self._started_estimator(spec, data)
        loop = self._filter_loop(spec, est, data)
        truth = data.truth
        e_final = truth.r_e[-1] - est.x[:, strapdown_layout(spec.states, spec.attitude).state.r_e]
        result = BatchResult(
            spec=spec, runs=data.accel_b.shape[0], t_s=data.t.copy(), stats=loop.stats,
            final_pos_err_sq_m2=np.einsum("bi,bi->b", e_final, e_final), step_wall_s=loop.step_wall_s,
            bookkeeping_wall_s=loop.bookkeeping_wall_s,
            median_step_s=float(np.median(loop.per_step_s)) if loop.per_step_s else 0.0,
            data_wall_s=data_wall, status_counts=dict(loop.status_counts),
            readings_at_range=_readings_at_range(self.config.profile, data), repairs=est.covariance_repairs,
            final_pos_err_e_m=e_final, final_f_e_m_s2=quat.rotate(truth.q_eb[-1], truth.f_b[-1]))
        self.results[key] = result
        return result

    def _started_estimator(self, spec: BatchSpec, data: ImuData) -> Estimator:
        """The batch's filters, initialised at the first epoch from :func:`initial_state`."""
        c = self.config
        est_config = self.estimator_config(spec, SimulatedImu(c.profile, spec.sensors, c.seed))
        est = Estimator(est_config, batch_shape=(data.accel_b.shape[0],))
        x0, p0_err = initial_state(c, spec, data, est_config.accel_noise_std_m_s2**2,
                                   est_config.gyro_noise_std_rad_s**2)
        state = strapdown_layout(spec.states, spec.attitude).state
        sensor_errors = x0[:, state.sensor_errors] if "sensor_errors" in state else None
        est.initialize(data.t[0], x0[:, state.r_e], x0[:, state.v_e], x0[:, state.q_eb], x0[:, state.f_b],
                       x0[:, state.w_ib_b], sensor_errors=sensor_errors, covariance=p0_err)
        return est

    def _filter_loop(self, spec: BatchSpec, est: Estimator, data: ImuData) -> _LoopOutcome:
        """Step the filters through every reading, chunk by chunk: the steps only copy ``x`` and
        the needed parts of ``P`` into the chunk buffers; each chunk's statistics follow at once."""
        model = est.model
        runs, n = data.accel_b.shape[0], data.t.shape[0]
        accel = np.ascontiguousarray(np.swapaxes(data.accel_b, 0, 1))
        gyro = np.ascontiguousarray(np.swapaxes(data.gyro_b, 0, 1))
        t, truth = data.t, data.truth
        bias_a = np.swapaxes(data.accel_bias_b, 0, 1) if spec.states == 28 else None
        bias_g = np.swapaxes(data.gyro_bias_b, 0, 1) if spec.states == 28 else None
        # The position, velocity and attitude block of P, in the filter's own error coordinates.
        k_nav = strapdown_layout(model.states, model.attitude).error.q_eb.stop
        chunk = self.config.chunk_epochs
        x_buf = np.empty((chunk, runs, model.states))
        p_buf = np.empty((chunk, runs, k_nav, k_nav))
        d_buf = np.empty((chunk, runs, model.error_dim))
        columns = STAT_COLUMNS + (STAT_COLUMNS_28 if spec.states == 28 else ())
        out = _LoopOutcome(stats={name: np.empty(n) for name in columns})
        bar = tqdm(total=n - 1, desc=spec.label, unit="step", disable=not self.progress, leave=True,
                   mininterval=1.0, file=sys.stderr, dynamic_ncols=True)
        with bar:
            for c0 in range(0, n, chunk):
                c1 = min(n, c0 + chunk)
                tic = time.perf_counter()
                for j, k in enumerate(range(c0, c1)):
                    if k > 0:
                        status = est.step(t[k], accel[k], gyro[k]).status
                        if status != "updated":
                            out.status_counts[status] += 1
                    x_buf[j] = est.x
                    p = est.p
                    p_buf[j] = p[:, :k_nav, :k_nav]
                    d_buf[j] = np.diagonal(p, 0, -2, -1)
                toc = time.perf_counter()
                steps = (c1 - c0) - (1 if c0 == 0 else 0)
                out.step_wall_s += toc - tic
                if steps > 0:
                    out.per_step_s.append((toc - tic) / steps)
                chunk_stats = epoch_statistics(
                    model, x_buf[:c1 - c0], p_buf[:c1 - c0], d_buf[:c1 - c0], truth.r_e[c0:c1],
                    truth.v_e[c0:c1], truth.q_eb[c0:c1],
                    None if bias_a is None else bias_a[c0:c1], None if bias_g is None else bias_g[c0:c1])
                for name, values in chunk_stats.items():
                    out.stats[name][c0:c1] = values
                out.bookkeeping_wall_s += time.perf_counter() - toc
                bar.update(steps)
        return out

    # Experiments -----------------------------------------------------------------------------
    def run(self, names: Sequence[str]) -> dict[str, Any]:
        """Run experiments by name, in the given order; returns ``name -> result``
        (a :class:`BatchResult` for batch experiments, a dict for the others)."""
        out: dict[str, Any] = {}
        for name in names:
            if name not in self.config.experiments:
                raise StudyConfigError(f"unknown experiment {name!r} (known: "
                                       f"{', '.join(self.config.experiments)})")
            tic = time.perf_counter()
            exp = self.config.experiments[name]
            if exp["kind"] == "batch":
                out[name] = self.run_batch(self.batch_spec(name))
            elif exp["kind"] == "sampling_time":
                dts = [float(v) for v in exp["dt_values_s"]]
                out[name] = {dt: self.run_batch(self.batch_spec(name, dt_s=dt)) for dt in dts}
                for dt in dts:
                    self._data.pop((self.batch_spec(name, dt_s=dt).sensors, dt), None)
            else:
                treatments = exp.get("attitude_treatments", ["additive", "multiplicative"])
                out[name] = {(ref, att): self.run_batch(self.batch_spec(ref, attitude=att))
                             for ref in exp["experiments"] for att in treatments}
            self.experiment_wall_s[name] = time.perf_counter() - tic
        return out


def _readings_at_range(profile: ImuProfile, data: ImuData) -> int:
    """Readings (axis samples) at or beyond the part's range: saturation would have clipped them."""
    return int(np.count_nonzero(np.abs(data.accel_b) >= profile.accel_range_m_s2)
               + np.count_nonzero(np.abs(data.gyro_b) >= profile.gyro_range_rad_s))

