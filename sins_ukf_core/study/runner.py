"""Running the study: :class:`Study` simulates the data, starts the filters and runs the batches.

Each *batch* experiment runs ``runs`` independent filters as one
:class:`~sins_ukf_core.estimator.Estimator` batch (leading axis ``B = runs``) on data from
:class:`~sins_ukf_core.sim.imu.SimulatedImu`, and keeps per-epoch statistics over the runs
(:func:`~sins_ukf_core.study.statistics.epoch_statistics`).

Per-epoch bookkeeping is buffered: the step loop only copies ``x`` and the needed parts of
``P`` into chunk buffers; statistics are computed vectorised per chunk.

Random streams: the simulator's (seed, see :mod:`sins_ukf_core.sim.imu`), plus the study's own
for the start (:mod:`.initial`), so run ``i`` is the same whatever the number of runs, and
E1/E2/E3/E6 share noise, initial errors and (E2/E3/E6 real) sensor errors.
"""

from __future__ import annotations

import math
import sys
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from .. import quaternion as quat
from ..config import EstimatorConfig
from ..estimator import Estimator
from ..sim.imu import ImuData, SimulatedImu
from ..sim.imu_profile import ImuProfile
from ..sim.trajectories import trajectory_from_config
from ..state import strapdown_layout
from .config import PAPER_SCENARIO, SENSOR_ERROR_PRIORS, BatchSpec, StudyConfig, StudyConfigError
from .initial import initial_state
from .noise_free import integration_errors_m
from .statistics import STAT_COLUMNS, STAT_COLUMNS_SENSOR_ERRORS, epoch_statistics

__all__ = ["BatchResult", "Study", "SweepResult", "source_version"]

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

    def mean_error_along_f(self) -> tuple[float, float]:
        """Mean over the runs of the last epoch's position error along the specific force (m), and
        its standard error. Attitude errors move the position only across the specific force
        (``e x f``), so along it the noise is small and a deterministic integration error (the
        Euler lag, along the acceleration) shows."""
        values = self.final_pos_err_e_m @ (self.final_f_e_m_s2 / np.linalg.norm(self.final_f_e_m_s2))
        se = float(np.std(values, ddof=1)) / math.sqrt(len(values)) if len(values) > 1 else math.nan
        return float(np.mean(values)), se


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


@dataclass
class SweepResult:
    """E4: the Monte Carlo batches by integrator and ``dt``, and the noise-free integration errors.

    ``batches`` integrator -> dt (s) -> batch (the filter's own integrator first, over the whole
    sweep); ``noise_free_m`` scenario -> integrator -> end position error (m) of the integration
    alone at each of ``noise_free_dt_s`` (:func:`.noise_free.integration_errors_m`), which took
    ``noise_free_wall_s``.
    """

    batches: dict[str, dict[float, BatchResult]]
    noise_free_dt_s: list[float]
    noise_free_m: dict[str, dict[str, list[float]]]
    noise_free_wall_s: float


class Study:
    """Runs the experiments of a :class:`StudyConfig`, caching batches and data by spec."""

    def __init__(self, config: StudyConfig, progress: bool = True) -> None:
        self.config = config
        self.progress = progress
        self.trajectories = {name: trajectory_from_config(config.scenario_trajectory(name))
                             for name in (PAPER_SCENARIO, *config.scenarios)}
        self.trajectory = self.trajectories[PAPER_SCENARIO]
        self.results: dict[str, BatchResult] = {}
        self.experiment_wall_s: dict[str, float] = {}
        # Taken now: the filter's modules are imported by then, so a commit made while the study
        # runs does not change what it runs (and must not change what the report says it ran).
        self.source_version = source_version()
        self._data: dict[tuple[str, str, float, int], tuple[ImuData, float]] = {}

    # Specs -----------------------------------------------------------------------------------
    def batch_spec(self, name: str, attitude: str | None = None, dt_s: float | None = None,
                   integrator: str | None = None) -> BatchSpec:
        """The batch of experiment ``name`` (optionally with another attitude treatment, dt or
        integrator)."""
        c = self.config
        exp = c.experiments[name]
        filt = dict(c.filter) | dict(exp.get("filter", {}))
        if "states" in exp:  # the experiment's shorthand for its filter's filter_states
            filt["filter_states"] = exp["states"]
        if attitude is not None:
            filt["attitude"] = attitude
        if integrator is not None:
            filt["integrator"] = integrator
        return self._spec(name, filt, str(exp.get("sensors", "ideal")), exp.get("sensor_error_prior", "none"),
                          float(dt_s or exp.get("dt_s", c.dt_s)), c.runs, PAPER_SCENARIO)

    def comparison_specs(self, name: str) -> dict[tuple[str, str, str], BatchSpec]:
        """E6's batches, ``(scenario, sensors, formulation) -> spec``: each formulation's keys over
        the scenario's filter keys, over the experiment's, over ``study.filter``."""
        c = self.config
        exp = c.experiments[name]
        # An experiment's runs are at most the study's (so --runs makes every experiment smaller).
        runs = min(int(exp.get("runs", c.runs)), c.runs)
        specs = {}
        for scenario in exp["scenarios"]:
            for sensors in exp["sensors"]:
                for formulation, keys in exp["formulations"].items():
                    filt = (dict(c.filter) | dict(exp.get("filter", {})) | c.scenario_filter(scenario)
                            | dict(keys))
                    specs[scenario, sensors, formulation] = self._spec(
                        f"{name} {scenario}/{sensors}/{formulation}", filt, str(sensors),
                        exp.get("sensor_error_prior", "none"), float(exp.get("dt_s", c.dt_s)), runs, scenario)
        return specs

    @staticmethod
    def _spec(name: str, filt: dict[str, Any], sensors: str, prior: str, dt_s: float, runs: int,
              scenario: str) -> BatchSpec:
        """A :class:`BatchSpec` from resolved filter keys; where a structural key is missing, the
        paper's (measurement, 16 states, additive, study)."""
        if prior not in SENSOR_ERROR_PRIORS:
            raise StudyConfigError(f"{name}: sensor_error_prior {prior!r} is not one of "
                                   f"{SENSOR_ERROR_PRIORS}")
        filt = dict(filt)
        structure = {key: filt.pop(key, default) for key, default in (
            ("imu_role", "measurement"), ("filter_states", 16), ("attitude", "additive"),
            ("integrator", "study"))}
        return BatchSpec(name=name, sensors=sensors, states=int(structure["filter_states"]),
                         attitude=structure["attitude"], integrator=structure["integrator"], dt_s=dt_s,
                         runs=runs, sensor_error_prior=prior, filter_overrides=tuple(sorted(filt.items())),
                         imu_role=structure["imu_role"], scenario=scenario)

    def estimator_config(self, spec: BatchSpec, sim: SimulatedImu) -> EstimatorConfig:
        """The batch's filter: its spec's keys, R from the simulator's per-sample noise at ``1/dt``,
        and the ENU origin at the scenario's start."""
        rate = 1.0 / spec.dt_s
        t = self.config.scenario_trajectory(spec.scenario)
        # The paper's filter has no gravity aiding (its experiments are INS-only error growth): continuous
        # gravity, on by default without absolute aiding, only where a batch's keys ask for it.
        values = {"gravity_continuous_mode": "never"} | dict(spec.filter_overrides) | {
            "imu_role": spec.imu_role, "filter_states": spec.states, "attitude": spec.attitude,
            "integrator": spec.integrator,
            "accel_noise_std_m_s2": sim.accel_noise_std_m_s2(rate),
            "gyro_noise_std_rad_s": sim.gyro_noise_std_rad_s(rate),
            # One filter step per reading: no sub-steps at any of the study's dt.
            "max_step_s": max(spec.dt_s, 1e-5), "max_gap_s": max(1.0, 10.0 * spec.dt_s),
            "initial_latitude_deg": float(t.get("lat_deg", 55.0)),
            "initial_longitude_deg": float(t.get("lon_deg", 37.0)),
            "initial_height_m": float(t.get("h_m", 200.0)),
        }
        return EstimatorConfig.from_dict(values)

    def data(self, sensors: str, dt_s: float, scenario: str = PAPER_SCENARIO,
             runs: int | None = None) -> tuple[ImuData, float]:
        """Simulated readings of ``runs`` runs (default the study's) of a scenario (direct path at
        ``1/dt``) and the time it took, cached while small (E2 and E3 share one data set). Run
        ``i`` is the same whatever the number of runs (the simulator's streams)."""
        c = self.config
        runs = c.runs if runs is None else runs
        key = (scenario, sensors, dt_s, runs)
        if key in self._data:
            return self._data[key][0], 0.0
        tic = time.perf_counter()
        data = SimulatedImu(c.profile, sensors, c.seed).generate_batch(
            self.trajectories[scenario], c.duration_s, runs, output_rate_hz=1.0 / dt_s)
        wall = time.perf_counter() - tic
        if data.accel_b.size <= 3 * 2_000_000:
            self._data[key] = (data, wall)
        return data, wall

    # The batch -------------------------------------------------------------------------------
    def run_batch(self, spec: BatchSpec) -> BatchResult:
        """Run (or fetch) one batch: all runs through one batched :class:`Estimator`."""
        # Every field of the spec: two batches share a result only if they are the same batch.
        key = repr(spec)
        if key in self.results:
            return self.results[key]
        data, data_wall = self.data(spec.sensors, spec.dt_s, spec.scenario, spec.runs)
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

    def _started_estimator(self, spec: BatchSpec, data: ImuData,
                           est_config: EstimatorConfig | None = None) -> Estimator:
        """The batch's filters, initialised at the first epoch from :func:`initial_state`;
        ``est_config`` replaces :meth:`estimator_config`'s (E7 adds its aiding keys to it)."""
        c = self.config
        if est_config is None:
            est_config = self.estimator_config(spec, SimulatedImu(c.profile, spec.sensors, c.seed))
        est = Estimator(est_config, batch_shape=(data.accel_b.shape[0],))
        x0, p0_err = initial_state(c, spec, data, est_config.accel_noise_std_m_s2**2,
                                   est_config.gyro_noise_std_rad_s**2)
        state = strapdown_layout(spec.states, spec.attitude).state
        sensor_errors = x0[:, state.sensor_errors] if "sensor_errors" in state else None
        # The input formulation's f_b, w_ib_b arguments are the raw first reading it carries.
        rates = x0[:, state.reading] if "reading" in state else x0[:, state.measured]
        est.initialize(data.t[0], x0[:, state.r_e], x0[:, state.v_e], x0[:, state.q_eb], rates[:, :3],
                       rates[:, 3:], sensor_errors=sensor_errors, covariance=p0_err)
        return est

    def _filter_loop(self, spec: BatchSpec, est: Estimator, data: ImuData) -> _LoopOutcome:
        """Step the filters through every reading, chunk by chunk: the steps only copy ``x`` and
        the needed parts of ``P`` into the chunk buffers; each chunk's statistics follow at once."""
        model = est.model
        runs, n = data.accel_b.shape[0], data.t.shape[0]
        accel = np.ascontiguousarray(np.swapaxes(data.accel_b, 0, 1))
        gyro = np.ascontiguousarray(np.swapaxes(data.gyro_b, 0, 1))
        t, truth = data.t, data.truth
        bias_a = np.swapaxes(data.accel_bias_b, 0, 1) if spec.has_sensor_errors else None
        bias_g = np.swapaxes(data.gyro_bias_b, 0, 1) if spec.has_sensor_errors else None
        # The position, velocity and attitude block of P, in the filter's own error coordinates.
        k_nav = strapdown_layout(model.states, model.attitude).error.q_eb.stop
        chunk = self.config.chunk_epochs
        x_buf = np.empty((chunk, runs, model.layout.state_dim))
        p_buf = np.empty((chunk, runs, k_nav, k_nav))
        d_buf = np.empty((chunk, runs, model.error_dim))
        columns = STAT_COLUMNS + (STAT_COLUMNS_SENSOR_ERRORS if spec.has_sensor_errors else ())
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
        """Run experiments by name, in the given order; returns ``name -> result``: a
        :class:`BatchResult` for a batch experiment, a :class:`SweepResult` for a sampling-time
        one, and ``key -> BatchResult`` for the others (``(experiment, attitude)`` for
        consistency, ``(scenario, sensors, formulation)`` for comparison)."""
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
                out[name] = self.run_sweep(name)
            elif exp["kind"] == "comparison":
                out[name] = {key: self.run_batch(spec) for key, spec in self.comparison_specs(name).items()}
            else:
                out[name] = {key: self.run_batch(spec) for key, spec in self._consistency_specs(name).items()}
            self.experiment_wall_s[name] = time.perf_counter() - tic
        return out

    def experiment_specs(self, name: str) -> list[BatchSpec]:
        """Every batch experiment ``name`` runs (:meth:`run`), in its order: what a cluster can run
        beforehand as independent tasks (``sins-ukf-study --scheduler``), each batch's result
        depending only on its spec and the config (the runs' streams are seeded by run index)."""
        kind = self.config.experiments[name]["kind"]
        if kind == "batch":
            return [self.batch_spec(name)]
        if kind == "sampling_time":
            return [spec for by_dt in self._sweep_specs(name).values() for spec in by_dt.values()]
        if kind == "comparison":
            return list(self.comparison_specs(name).values())
        return list(self._consistency_specs(name).values())

    def _consistency_specs(self, name: str) -> dict[tuple[str, str], BatchSpec]:
        """E5's batches, ``(experiment, attitude) -> spec``: each referenced experiment with each
        attitude treatment."""
        exp = self.config.experiments[name]
        treatments = exp.get("attitude_treatments", ["additive", "multiplicative"])
        return {(ref, att): self.batch_spec(ref, attitude=att)
                for ref in exp["experiments"] for att in treatments}

    def _sweep_specs(self, name: str) -> dict[str, dict[float, BatchSpec]]:
        """E4's batches, ``integrator -> dt -> spec``: the filter's own integrator over
        ``dt_values_s`` first, then each of ``other_integrators`` over its own dt list."""
        exp = self.config.experiments[name]
        others = exp.get("other_integrators", {})
        sweeps = {self.batch_spec(name).integrator: [float(v) for v in exp["dt_values_s"]]} | {
            integrator: [float(v) for v in values] for integrator, values in others.items()}
        return {integrator: {dt: self.batch_spec(name, dt_s=dt, integrator=integrator) for dt in values}
                for integrator, values in sweeps.items()}

    def run_sweep(self, name: str) -> SweepResult:
        """E4: the batches over ``dt_values_s`` with the filter's integrator, over each of
        ``other_integrators``' own dt list with that one, then the noise-free integration error of
        every integrator at each ``noise_free_dt_values_s`` (default ``dt_values_s``) on each of
        ``noise_free_scenarios``."""
        exp = self.config.experiments[name]
        dts = [float(v) for v in exp["dt_values_s"]]
        sweeps = self._sweep_specs(name)
        batches = {integrator: {dt: self.run_batch(spec) for dt, spec in by_dt.items()}
                   for integrator, by_dt in sweeps.items()}
        # One rate's data is not needed again (E1's is regenerated if E5 needs it): free the memory.
        sensors = self.batch_spec(name).sensors
        for dt in {dt for values in sweeps.values() for dt in values}:
            self._data.pop((PAPER_SCENARIO, sensors, dt, self.config.runs), None)
        tic = time.perf_counter()
        noise_free_dts = [float(v) for v in exp.get("noise_free_dt_values_s", dts)]
        scenarios = list(exp.get("noise_free_scenarios", []))
        noise_free: dict[str, dict[str, list[float]]] = {scenario: {} for scenario in scenarios}
        if scenarios:
            for integrator in sweeps:
                errors = np.array([integration_errors_m([self.trajectories[s] for s in scenarios], integrator,
                                                        dt, self.config.duration_s) for dt in noise_free_dts])
                for j, scenario in enumerate(scenarios):
                    noise_free[scenario][integrator] = [float(v) for v in errors[:, j]]
        return SweepResult(batches=batches, noise_free_dt_s=noise_free_dts, noise_free_m=noise_free,
                           noise_free_wall_s=time.perf_counter() - tic)


def source_version() -> str:
    """``git`` commit of the source tree and the locally changed files of ``sins_ukf_core``, or ''."""
    import subprocess

    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--", "sins_ukf_core"],
                               capture_output=True, text=True, timeout=5, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return ""
    modified = sorted(line[3:] for line in dirty.splitlines() if line.strip())
    return f"{head}{' + local changes to ' + ', '.join(modified) if modified else ''}"


def _readings_at_range(profile: ImuProfile, data: ImuData) -> int:
    """Readings (axis samples) at or beyond the part's range: saturation would have clipped them."""
    return int(np.count_nonzero(np.abs(data.accel_b) >= profile.accel_range_m_s2)
               + np.count_nonzero(np.abs(data.gyro_b) >= profile.gyro_range_rad_s))

