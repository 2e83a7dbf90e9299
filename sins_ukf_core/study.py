"""The paper's Monte Carlo study from one command: ``sins-ukf-study`` (experiments E1-E5).

Experiments are defined in YAML (``params/study_paper.yaml`` holds the paper's configuration,
documented there) and selected by name. Each *batch* experiment runs ``runs`` independent
filters as one :class:`~sins_ukf_core.estimator.Estimator` batch (leading axis ``B = runs``) on
data from :class:`~sins_ukf_core.imu_sim.SimulatedImu`, and keeps per-epoch statistics over
the runs:

- RMSE of the 3-D position, velocity and attitude error norms, ``sqrt(mean_runs |e|^2)``;
- the spread ``std_runs |e|`` (the +-1 sigma band of the figures);
- the filter's own predicted RMS error, ``sqrt(mean_runs trace P_block)``;
- average NEES per block, ``mean_runs e^T P_block^-1 e`` (3 degrees of freedom each).

Errors are ``truth - estimate`` in the multiplicative coordinates of the library:
``dr_e``, ``dv_e`` (ECEF, m and m/s) and ``dtheta_b = log(q_hat^* o q_true)`` (body axes, rad),
so ``q_true = q_hat o exp(dtheta_b)``; the additive-quaternion covariance is mapped onto
``dtheta_b`` as :meth:`NavModel.error_covariance` does.

Per-epoch bookkeeping is buffered: the step loop only copies ``x`` and the needed parts of
``P`` into chunk buffers; statistics are computed vectorised per chunk.

Random streams: the simulator's (seed, see :mod:`imu_sim`), plus the study's own, run ``i``
drawing from ``SeedSequence(seed, spawn_key=(i, 1000 + purpose))`` (initial errors, calibration
residuals), so run ``i`` is the same whatever the number of runs, and E1/E2/E3 share noise,
initial errors and (E2/E3) sensor errors.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import math
import os
import platform
import shlex
import sys
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy.stats import chi2
from tqdm import tqdm

from . import quaternion as quat
from .config import EstimatorConfig
from .constants import DEG
from .estimator import Estimator
from .imu_sim import ImuData, ImuProfile, SimulatedImu
from .nav_model import NavModel
from .trajectory import trajectory_from_config

__all__ = [
    "PAPER",
    "BatchResult",
    "BatchSpec",
    "Study",
    "StudyConfig",
    "attitude_error_b",
    "fit_power_law",
    "knee_dt",
    "main",
    "nees_interval",
]

# --- the paper's numbers (../shared/docs/paper.md, "What the study reports") -----------------
PAPER: dict[str, Any] = {
    "rmse_ratio_real16_to_ideal16": 5.38,
    "time_ratio_28_to_16": 2.64,
    "e4_dt_s": (0.001, 0.005, 0.0075, 0.01, 0.025, 0.05, 0.075, 0.1),
    "e4_rmse_m": (8.25, 8.27151, 8.2936, 8.3345, 9.2212, 9.3917, 9.9743, 13.692),
    "e4_time_s": (796.997, 145.048, 93.2016, 73.5560, 27.5085, 15.3071, 9.16272, 7.19581),
    "knee_dt_s": 0.01,
    "growth": "quadratic",
}

_PURPOSE_INITIAL_ERROR = 1000
_PURPOSE_CALIBRATION = 1001

SENSOR_ERROR_PRIORS = ("none", "calibrated")
CLOSE_TO_IDEAL = 'close to 1 ("comes close to the ideal accuracy")'
KINDS = ("batch", "sampling_time", "consistency")

STUDY_KEYS = ("runs", "duration_s", "seed", "dt_s", "csv_interval_s", "chunk_epochs", "imu_profile",
              "imu_profile_overrides", "trajectory", "initial_std", "calibration_residual_fraction",
              "filter", "powerlaw_fit_start_s", "knee_tolerance")
EXPERIMENT_KEYS = ("description", "kind", "sensors", "states", "sensor_error_prior", "dt_s", "filter",
                   "dt_values_s", "experiments", "attitude_treatments")
INITIAL_STD_KEYS = ("position_m", "velocity_m_s", "attitude_deg")
# Set by the study itself from the profile, dt and the experiment: not YAML filter keys.
_FILTER_KEYS_OWNED = ("accel_noise_std_m_s2", "gyro_noise_std_rad_s", "max_step_s")


class StudyConfigError(ValueError):
    """The study YAML has an unknown key, a missing one or a bad value; the message names it."""


def _default_config_path() -> Path:
    """``params/study_paper.yaml`` of the source tree, else of the installed package share."""
    candidates = [Path(__file__).resolve().parents[1] / "params" / "study_paper.yaml"]
    for prefix in [sys.prefix, *os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)]:
        if prefix:
            candidates.append(Path(prefix) / "share" / "sins_ukf_ros" / "params" / "study_paper.yaml")
    return next((c for c in candidates if c.is_file()), candidates[0])


def _check_keys(where: str, mapping: Any, known: Sequence[str]) -> dict[str, Any]:
    if not isinstance(mapping, Mapping):
        raise StudyConfigError(f"{where}: expected a mapping, got {type(mapping).__name__}")
    unknown = sorted(set(mapping) - set(known))
    if unknown:
        raise StudyConfigError(f"{where}: unknown key(s) {', '.join(unknown)} (known: {', '.join(known)})")
    return dict(mapping)


@dataclass(frozen=True)
class StudyConfig:
    """The parsed study YAML (see ``params/study_paper.yaml`` for every key's meaning)."""

    runs: int
    duration_s: float
    seed: int
    dt_s: float
    csv_interval_s: float
    chunk_epochs: int
    profile: ImuProfile
    trajectory: dict[str, Any]
    initial_std: dict[str, float]
    calibration_residual_fraction: float
    filter: dict[str, Any]
    powerlaw_fit_start_s: float
    knee_tolerance: float
    experiments: dict[str, dict[str, Any]]
    source: str = ""

    @classmethod
    def from_yaml(cls, path: str | Path) -> StudyConfig:
        path = Path(path)
        try:
            raw = yaml.safe_load(path.read_text(encoding="utf-8"))
        except OSError as error:
            raise StudyConfigError(f"{path}: cannot read ({error.strerror})") from None
        top = _check_keys(str(path), raw, ("study", "experiments"))
        study = _check_keys(f"{path}: study", top.get("study", {}), STUDY_KEYS)
        missing = sorted(set(STUDY_KEYS) - set(study) - {"imu_profile_overrides"})
        if missing:
            raise StudyConfigError(f"{path}: study: missing key(s) {', '.join(missing)}")
        profile_path = (path.parent / study["imu_profile"]).resolve()
        try:
            profile = ImuProfile.from_yaml(profile_path)
            overrides = study.get("imu_profile_overrides") or {}
            profile = ImuProfile.from_dict(profile.to_dict() | dict(overrides))
        except (OSError, ValueError, TypeError) as error:
            raise StudyConfigError(f"{path}: imu profile: {error}") from None
        initial_std = _check_keys(f"{path}: study.initial_std", study["initial_std"], INITIAL_STD_KEYS)
        filter_cfg = _check_keys(f"{path}: study.filter", study["filter"], EstimatorConfig.field_names())
        experiments = {}
        for name, spec in (top.get("experiments") or {}).items():
            spec = _check_keys(f"{path}: experiments.{name}", spec, EXPERIMENT_KEYS)
            kind = spec.setdefault("kind", "batch")
            if kind not in KINDS:
                raise StudyConfigError(f"{path}: experiments.{name}.kind: {kind!r} is not one of {KINDS}")
            _check_keys(f"{path}: experiments.{name}.filter", spec.get("filter", {}),
                        EstimatorConfig.field_names())
            experiments[str(name)] = spec
        for name, spec in experiments.items():
            for ref in spec.get("experiments", []):
                if ref not in experiments or experiments[ref]["kind"] != "batch":
                    raise StudyConfigError(f"{path}: experiments.{name}.experiments: {ref!r} is not a "
                                           "batch experiment of this file")
        config = cls(runs=int(study["runs"]), duration_s=float(study["duration_s"]), seed=int(study["seed"]),
                     dt_s=float(study["dt_s"]), csv_interval_s=float(study["csv_interval_s"]),
                     chunk_epochs=int(study["chunk_epochs"]), profile=profile,
                     trajectory=dict(study["trajectory"]),
                     initial_std={k: float(initial_std[k]) for k in INITIAL_STD_KEYS},
                     calibration_residual_fraction=float(study["calibration_residual_fraction"]),
                     filter=filter_cfg, powerlaw_fit_start_s=float(study["powerlaw_fit_start_s"]),
                     knee_tolerance=float(study["knee_tolerance"]), experiments=experiments,
                     source=str(path))
        config.validate()
        return config

    def replace(self, **changes: Any) -> StudyConfig:
        config = dataclasses.replace(self, **changes)
        config.validate()
        return config

    def validate(self) -> None:
        if self.runs < 1:
            raise StudyConfigError(f"runs: {self.runs} must be >= 1")
        if not self.duration_s > 0:
            raise StudyConfigError(f"duration_s: {self.duration_s} must be > 0")
        if not 0 < self.dt_s <= 10.0:
            raise StudyConfigError(f"dt_s: {self.dt_s} must be in (0, 10]")
        if self.chunk_epochs < 1 or not self.csv_interval_s > 0:
            raise StudyConfigError("chunk_epochs must be >= 1 and csv_interval_s > 0")
        if not 0 <= self.calibration_residual_fraction <= 10:
            raise StudyConfigError("calibration_residual_fraction must be in [0, 10]")
        owned = sorted(set(self.filter) & set(_FILTER_KEYS_OWNED))
        if owned:
            raise StudyConfigError(f"study.filter: {', '.join(owned)} are set by the study (from the "
                                   "profile and dt), not by the YAML")
        try:
            trajectory_from_config(self.trajectory | {"duration_s": self.duration_s})
        except (TypeError, ValueError) as error:
            raise StudyConfigError(f"study.trajectory: {error}") from None


@dataclass(frozen=True)
class BatchSpec:
    """One Monte Carlo batch: what runs through the filter (resolved from an experiment)."""

    name: str
    sensors: str
    states: int
    attitude: str
    integrator: str
    dt_s: float
    sensor_error_prior: str = "none"
    filter_overrides: tuple[tuple[str, Any], ...] = ()

    @property
    def label(self) -> str:
        prior = f", prior {self.sensor_error_prior}" if self.states == 28 else ""
        return (f"{self.name}: {self.states} states, {self.sensors} sensors, {self.attitude}, "
                f"{self.integrator}, dt {self.dt_s:g} s{prior}")


@dataclass
class BatchResult:
    """Per-epoch statistics of one batch and its timings.

    ``t_s`` (N,) epochs; ``stats`` column name -> (N,) array (see :data:`STAT_COLUMNS`);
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


STAT_COLUMNS = ("pos_rmse_m", "pos_err_std_m", "pos_sigma_m", "vel_rmse_m_s", "vel_err_std_m_s",
                "vel_sigma_m_s", "att_rmse_deg", "att_err_std_deg", "att_sigma_deg",
                "nees_pos", "nees_vel", "nees_att")
STAT_COLUMNS_28 = ("accel_bias_err_rms_m_s2", "accel_bias_sigma_m_s2", "gyro_bias_err_rms_deg_s",
                   "gyro_bias_sigma_deg_s")


# --- error coordinates ------------------------------------------------------------------------
def attitude_error_b(q_hat_eb: np.ndarray, q_true_eb: np.ndarray) -> np.ndarray:
    """``dtheta_b = log(q_hat^* o q_true)`` (rad, body axes), ``(..., 4)`` -> ``(..., 3)``."""
    return quat.log(quat.multiply(quat.conjugate(q_hat_eb), q_true_eb))


def nees_interval(runs: int, dof: int = 3, probability: float = 0.95) -> tuple[float, float]:
    """Two-sided interval of the average NEES over ``runs`` runs of a consistent filter."""
    tail = 0.5 * (1.0 - probability)
    return (float(chi2.ppf(tail, dof * runs) / runs), float(chi2.ppf(1.0 - tail, dof * runs) / runs))


def fit_power_law(t_s: np.ndarray, y: np.ndarray, t_start_s: float, t_end_s: float | None = None,
                  samples: int = 60) -> tuple[float, float]:
    """Least-squares fit ``y = c t^p`` in log-log over ``[t_start_s, t_end_s]``: ``(p, c)``.

    ``t_s``, ``y`` (N,) increasing times and positive values; the fit uses ``samples``
    log-spaced points (interpolated), so every decade weighs the same.
    """
    t_end_s = float(t_s[-1]) if t_end_s is None else t_end_s
    if not 0 < t_start_s < t_end_s:
        raise ValueError(f"fit_power_law: need 0 < t_start_s < t_end_s, got {t_start_s}, {t_end_s}")
    tt = np.geomspace(t_start_s, t_end_s, samples)
    yy = np.interp(tt, t_s, y)
    slope, intercept = np.polyfit(np.log(tt), np.log(yy), 1)
    return float(slope), float(math.exp(intercept))


def knee_dt(dt_values_s: Sequence[float], rmse_m: Sequence[float], tolerance: float) -> float:
    """The largest ``dt`` such that every ``dt`` up to it has an RMSE within ``(1 + tolerance)``
    of the RMSE at the smallest ``dt`` (a faster rate buys less than ``tolerance``)."""
    order = np.argsort(dt_values_s)
    dts, values = np.asarray(dt_values_s, float)[order], np.asarray(rmse_m, float)[order]
    knee = dts[0]
    for dt, value in zip(dts, values, strict=True):
        if value > (1.0 + tolerance) * values[0]:
            break
        knee = dt
    return float(knee)


# --- initial state ----------------------------------------------------------------------------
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
    nav_std = np.array([std["position_m"]] * 3 + [std["velocity_m_s"]] * 3 + [std["attitude_deg"] * DEG] * 3)
    e_nav = _study_normal(config.seed, runs, _PURPOSE_INITIAL_ERROR, 9) * nav_std
    r_e = truth.r_e[0] - e_nav[:, 0:3]
    v_e = truth.v_e[0] - e_nav[:, 3:6]
    q_eb = quat.multiply(truth.q_eb[0], quat.exp(-e_nav[:, 6:9]))
    y_a, y_g = data.accel_b[:, 0, :], data.gyro_b[:, 0, :]
    m = spec.states - 1
    p0 = np.zeros((runs, m, m))
    p0[:, np.arange(9), np.arange(9)] = nav_std**2
    if spec.states == 16:
        p0[:, np.arange(9, 12), np.arange(9, 12)] = r_accel
        p0[:, np.arange(12, 15), np.arange(12, 15)] = r_gyro
        return np.concatenate((r_e, v_e, q_eb, y_a, y_g), axis=-1), p0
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
    gain_a, gain_g = 1.0 + estimate["accel_scale"], 1.0 + estimate["gyro_scale"]
    f_b = (y_a - estimate["accel_bias_m_s2"]) / gain_a
    w_ib_b = (y_g - estimate["gyro_bias_rad_s"]) / gain_g
    # Error-coordinate indices: f 9:12, w 12:15, s_a 15:18, s_g 18:21, b_a 21:24, b_g 24:27.
    for rate_hat, gain, r_noise, s_key, b_key, i_rate, i_s, i_b in (
            (f_b, gain_a, r_accel, "accel_scale", "accel_bias_m_s2", 9, 15, 21),
            (w_ib_b, gain_g, r_gyro, "gyro_scale", "gyro_bias_rad_s", 12, 18, 24)):
        var_s, var_b = prior_std[s_key] ** 2, prior_std[b_key] ** 2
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


# --- per-epoch statistics ---------------------------------------------------------------------
def _norm_stats(e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """RMSE over runs and std over runs of the error norm; ``e`` (c, B, 3) -> two (c,)."""
    norm2 = np.einsum("...i,...i->...", e, e)
    return np.sqrt(norm2.mean(axis=-1)), np.sqrt(norm2).std(axis=-1)


def _nees(e: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Average NEES over runs, ``e`` (c, B, 3), ``cov`` (c, B, 3, 3) -> (c,)."""
    solved = np.linalg.solve(cov, e[..., None])[..., 0]
    return np.einsum("...i,...i->...", e, solved).mean(axis=-1)


def epoch_statistics(model: NavModel, x: np.ndarray, p_nav: np.ndarray, p_diag: np.ndarray,
                     truth_r_e: np.ndarray, truth_v_e: np.ndarray, truth_q_eb: np.ndarray,
                     accel_bias_b: np.ndarray | None = None,
                     gyro_bias_b: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Statistics over the runs of ``c`` epochs (columns of :data:`STAT_COLUMNS`, each (c,)).

    ``x`` (c, B, n_x) states; ``p_nav`` (c, B, k, k) leading block of the filter covariance
    (9 x 9 multiplicative, 10 x 10 additive: see :meth:`NavModel.error_covariance`); ``p_diag``
    (c, B, m) its diagonal; truth ``r_e``,
    ``v_e`` (c, 3), ``q_eb`` (c, 4); for 28 states the true total biases (c, B, 3).
    """
    p_err = model.error_covariance(x, p_nav, size=9)
    covs = (p_err[..., 0:3, 0:3], p_err[..., 3:6, 3:6], p_err[..., 6:9, 6:9])
    errors = (truth_r_e[:, None, :] - x[..., 0:3], truth_v_e[:, None, :] - x[..., 3:6],
              attitude_error_b(x[..., 6:10], truth_q_eb[:, None, :]))
    out: dict[str, np.ndarray] = {}
    blocks = (("pos", "m", 1.0), ("vel", "m_s", 1.0), ("att", "deg", 1.0 / DEG))
    for (prefix, unit, scale), e, c_block in zip(blocks, errors, covs, strict=True):
        rmse, spread = _norm_stats(e)
        out[f"{prefix}_rmse_{unit}"] = rmse * scale
        out[f"{prefix}_err_std_{unit}"] = spread * scale
        out[f"{prefix}_sigma_{unit}"] = np.sqrt(np.trace(c_block, axis1=-2, axis2=-1).mean(axis=-1)) * scale
        out[f"nees_{prefix}"] = _nees(e, c_block)
    if model.states == 28:
        offset = 0 if model.multiplicative else 1
        for label, true_bias, x_slice, scale in (("accel_bias", accel_bias_b, slice(22, 25), 1.0),
                                                  ("gyro_bias", gyro_bias_b, slice(25, 28), 1.0 / DEG)):
            unit = "m_s2" if label == "accel_bias" else "deg_s"
            first = x_slice.start - 1 + offset
            e = true_bias - x[..., x_slice]
            out[f"{label}_err_rms_{unit}"] = np.sqrt(np.einsum("...i,...i->...", e, e).mean(axis=-1)) * scale
            out[f"{label}_sigma_{unit}"] = np.sqrt(p_diag[..., first:first + 3].sum(axis=-1)
                                                   .mean(axis=-1)) * scale
    return out


# --- running a batch --------------------------------------------------------------------------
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
        c = self.config
        data, data_wall = self.data(spec.sensors, spec.dt_s)
        sim = SimulatedImu(c.profile, spec.sensors, c.seed)
        est_config = self.estimator_config(spec, sim)
        runs, n = data.accel_b.shape[0], data.t.shape[0]
        est = Estimator(est_config, batch_shape=(runs,))
        model = est.model
        x0, p0_err = initial_state(c, spec, data, est_config.accel_noise_std_m_s2**2,
                                   est_config.gyro_noise_std_rad_s**2)
        sensor_errors = x0[:, 16:28] if spec.states == 28 else None
        est.initialize(data.t[0], x0[:, 0:3], x0[:, 3:6], x0[:, 6:10], x0[:, 10:13], x0[:, 13:16],
                       sensor_errors=sensor_errors, covariance=p0_err)

        accel = np.ascontiguousarray(np.swapaxes(data.accel_b, 0, 1))
        gyro = np.ascontiguousarray(np.swapaxes(data.gyro_b, 0, 1))
        t = data.t
        truth = data.truth
        bias_a = np.swapaxes(data.accel_bias_b, 0, 1) if spec.states == 28 else None
        bias_g = np.swapaxes(data.gyro_bias_b, 0, 1) if spec.states == 28 else None
        k_nav = 9 if model.multiplicative else 10
        chunk = c.chunk_epochs
        x_buf = np.empty((chunk, runs, model.states))
        p_buf = np.empty((chunk, runs, k_nav, k_nav))
        d_buf = np.empty((chunk, runs, model.error_dim))
        columns = STAT_COLUMNS + (STAT_COLUMNS_28 if spec.states == 28 else ())
        stats = {name: np.empty(n) for name in columns}
        statuses: Counter[str] = Counter()
        step_wall = book_wall = 0.0
        per_step: list[float] = []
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
                            statuses[status] += 1
                    x_buf[j] = est.x
                    p = est.p
                    p_buf[j] = p[:, :k_nav, :k_nav]
                    d_buf[j] = np.diagonal(p, 0, -2, -1)
                toc = time.perf_counter()
                steps = (c1 - c0) - (1 if c0 == 0 else 0)
                step_wall += toc - tic
                if steps > 0:
                    per_step.append((toc - tic) / steps)
                chunk_stats = epoch_statistics(
                    model, x_buf[:c1 - c0], p_buf[:c1 - c0], d_buf[:c1 - c0], truth.r_e[c0:c1],
                    truth.v_e[c0:c1], truth.q_eb[c0:c1],
                    None if bias_a is None else bias_a[c0:c1], None if bias_g is None else bias_g[c0:c1])
                for name, values in chunk_stats.items():
                    stats[name][c0:c1] = values
                book_wall += time.perf_counter() - toc
                bar.update(steps)
        e_final = truth.r_e[-1] - est.x[:, 0:3]
        result = BatchResult(
            spec=spec, runs=runs, t_s=t.copy(), stats=stats,
            final_pos_err_sq_m2=np.einsum("bi,bi->b", e_final, e_final), step_wall_s=step_wall,
            bookkeeping_wall_s=book_wall, median_step_s=float(np.median(per_step)) if per_step else 0.0,
            data_wall_s=data_wall, status_counts=dict(statuses),
            readings_at_range=_readings_at_range(c.profile, data), repairs=est.covariance_repairs,
            final_pos_err_e_m=e_final, final_f_e_m_s2=quat.rotate(truth.q_eb[-1], truth.f_b[-1]))
        self.results[key] = result
        return result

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


# --- outputs ----------------------------------------------------------------------------------
def write_csv(result: BatchResult, path: Path, interval_s: float) -> None:
    """Per-epoch statistics, one row every ``interval_s`` (and the last epoch)."""
    stride = max(1, round(interval_s / result.spec.dt_s))
    rows = np.arange(0, len(result.t_s), stride)
    if rows[-1] != len(result.t_s) - 1:
        rows = np.append(rows, len(result.t_s) - 1)
    names = ["t_s", *result.stats]
    table = np.column_stack([result.t_s[rows]] + [result.stats[k][rows] for k in result.stats])
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, table, delimiter=",", header=",".join(names), comments="", fmt="%.9g")


_COLOURS = {"E1": "tab:blue", "E2": "tab:red", "E3": "tab:green", "E3_uncalibrated": "tab:purple"}


def _figure(width: float = 7.0, height: float = 4.5, rows: int = 1, cols: int = 1) -> tuple[Any, Any]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    return fig, fig.subplots(rows, cols, squeeze=False)


def plot_rmse(results: Sequence[BatchResult], path: Path, title: str, log: bool,
              power_law: tuple[float, float, float] | None = None) -> None:
    """Position RMSE against time, shaded +-1 sigma (std over runs of |dr|), dashed the filter's
    own predicted RMS error."""
    fig, axes = _figure()
    ax = axes[0, 0]
    for result in results:
        t, s = result.t_s, result.stats
        colour = _COLOURS.get(result.spec.name, "tab:orange")
        label = f"{result.spec.name} ({result.spec.states} states, {result.spec.sensors})"
        style = ":" if result.spec.name == "E3_uncalibrated" else "-"
        if result.spec.name == "E3_uncalibrated":
            label += ", on top of E2"
        ax.plot(t, s["pos_rmse_m"], color=colour, ls=style, lw=2 if style == ":" else 1.5, label=label)
        low = np.maximum(s["pos_rmse_m"] - s["pos_err_std_m"], 1e-3 if log else 0.0)
        ax.fill_between(t, low, s["pos_rmse_m"] + s["pos_err_std_m"], color=colour, alpha=0.2, lw=0)
        ax.plot(t, s["pos_sigma_m"], color=colour, ls="--", lw=1)
    if power_law is not None:
        exponent, coefficient, t_start = power_law
        tt = np.geomspace(t_start, results[0].t_s[-1], 50)
        ax.plot(tt, coefficient * tt**exponent, "k:", label=f"fit {coefficient:.3g} t^{exponent:.2f}")
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("time, s")
    ax.set_ylabel("position RMSE, m")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.plot([], [], "k--", lw=1, label="filter's predicted RMS (sqrt mean tr P)")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=120)


def plot_e4(dts: Sequence[float], ours_rmse: Sequence[float], ours_se: Sequence[float],
            ours_time: Sequence[float], path: Path) -> None:
    fig, axes = _figure(10.0, 4.2, 1, 2)
    ref = list(dts).index(0.01) if 0.01 in dts else 0
    ax = axes[0, 0]
    ax.errorbar(dts, np.asarray(ours_rmse) / ours_rmse[ref], yerr=np.asarray(ours_se) / ours_rmse[ref],
                marker="o", label="ours", capsize=3)
    paper_ref = PAPER["e4_rmse_m"][PAPER["e4_dt_s"].index(0.01)]
    ax.plot(PAPER["e4_dt_s"], np.asarray(PAPER["e4_rmse_m"]) / paper_ref, "s--", label="paper")
    ax.set_xscale("log")
    ax.set_xlabel("dt, s")
    ax.set_ylabel("end-of-run position RMSE / RMSE at dt = 0.01 s")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    ax.loglog(dts, ours_time, "o-", label="ours (filter loop, whole batch)")
    ax.loglog(PAPER["e4_dt_s"], PAPER["e4_time_s"], "s--", label="paper (Matlab)")
    ax.set_xlabel("dt, s")
    ax.set_ylabel("wall time, s")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=120)


def plot_nees(results: Mapping[tuple[str, str], BatchResult], interval: tuple[float, float],
              path: Path) -> None:
    fig, axes = _figure(12.0, 4.2, 1, 3)
    for ax, (column, title) in zip(axes[0], (("nees_pos", "position"), ("nees_vel", "velocity"),
                                             ("nees_att", "attitude")), strict=True):
        for (name, att), result in results.items():
            ax.plot(result.t_s, result.stats[column], lw=1, ls="-" if att == "additive" else "--",
                    color=_COLOURS.get(name, "tab:orange"), label=f"{name} {att}")
        ax.axhspan(*interval, color="grey", alpha=0.3, label="95 % interval")
        ax.set_yscale("log")
        ax.set_title(f"average NEES, {title} (3 dof)", fontsize=10)
        ax.set_xlabel("time, s")
        ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.savefig(path, dpi=120)


def _source_version() -> str:
    """``git`` commit of the source tree and the locally changed files of ``sins_ukf_core``, or ''."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--", "sins_ukf_core"],
                               capture_output=True, text=True, timeout=5, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return ""
    modified = sorted(line[3:] for line in dirty.splitlines() if line.strip())
    return f"{head}{' + local changes to ' + ', '.join(modified) if modified else ''}"


def _fmt(value: float, digits: int = 4) -> str:
    if value is None or not math.isfinite(value):
        return "n/a"
    return f"{value:.{digits}g}"


class Reporter:
    """Writes CSVs, figures, ``report.md`` and ``summary.json`` of a study run into ``out``."""

    def __init__(self, study: Study, results: Mapping[str, Any], out: Path, command: str,
                 wall_s: float) -> None:
        self.study, self.results, self.out, self.command, self.wall_s = study, results, out, command, wall_s
        self.config = study.config
        self.summary: dict[str, Any] = {}
        self.lines: list[str] = []

    def write(self) -> str:
        self.out.mkdir(parents=True, exist_ok=True)
        c = self.config
        self.lines += [
            "# Study report", "",
            f"Command: `{self.command}`  ",
            f"Config: `{c.source}`; runs {c.runs}, duration {c.duration_s:g} s, seed {c.seed}, "
            f"dt {c.dt_s:g} s (E1-E3, E5).  ",
            f"Machine: {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
            f"numpy {np.__version__}; source {_source_version() or 'unknown'}.  ",
            f"Total wall time: {self.wall_s:.1f} s "
            f"({', '.join(f'{k} {v:.1f} s' for k, v in self.study.experiment_wall_s.items())}).", "",
            "Errors are truth - estimate; RMSE is over the runs of the 3-D error norm at each epoch; "
            "the shaded band of the figures is +-1 std over the runs of that norm, the dashed line "
            "the filter's own predicted RMS error sqrt(mean_runs trace P).", "",
        ]
        batches = {k: v for k, v in self.results.items() if isinstance(v, BatchResult)}
        for name, result in batches.items():
            write_csv(result, self.out / name / "stats.csv", c.csv_interval_s)
            plot_rmse([result], self.out / name / "rmse.png", result.spec.label, log=False,
                      power_law=self._power_law_tuple(name, result))
        self._section_e1_e3(batches)
        for name, value in self.results.items():
            kind = c.experiments[name]["kind"]
            if kind == "sampling_time":
                self._section_e4(name, value)
            elif kind == "consistency":
                self._section_e5(name, value)
        text = "\n".join(self.lines) + "\n"
        (self.out / "report.md").write_text(text, encoding="utf-8")
        self.summary["wall_s"] = self.wall_s
        self.summary["experiment_wall_s"] = self.study.experiment_wall_s
        (self.out / "summary.json").write_text(json.dumps(self.summary, indent=2, default=float) + "\n",
                                               encoding="utf-8")
        return text

    def _power_law_tuple(self, name: str, result: BatchResult) -> tuple[float, float, float] | None:
        start = self.config.powerlaw_fit_start_s
        if result.spec.sensors != "ideal" or result.t_s[-1] <= start * 1.5:
            return None
        exponent, coefficient = fit_power_law(result.t_s, result.stats["pos_rmse_m"], start)
        return exponent, coefficient, start

    def _section_e1_e3(self, batches: Mapping[str, BatchResult]) -> None:
        if not batches:
            return
        c = self.config
        self.lines += ["## E1-E3: position RMSE against time", ""]
        order = [n for n in ("E1", "E2", "E3", "E3_uncalibrated") if n in batches] + \
                [n for n in batches if n not in ("E1", "E2", "E3", "E3_uncalibrated")]
        if len(order) > 1:
            plot_rmse([batches[n] for n in order], self.out / "rmse_e1_e2_e3.png",
                      "position RMSE: E1 ideal/16, E2 real/16, E3 real/28 (paper figs 1-2)", log=True)
            self.lines += ["![RMSE E1-E3](rmse_e1_e2_e3.png)", ""]
        times = sorted({t for t in (0.1 * c.duration_s, 0.3 * c.duration_s, c.duration_s)})
        header = "| experiment | " + " | ".join(f"RMSE at {t:g} s, m" for t in times) + \
                 " | filter sigma at end, m | filter loop, s | median step, ms | notes |"
        self.lines += [header, "|" + "---|" * (len(times) + 5)]
        for name in order:
            r = batches[name]
            notes = []
            if r.status_counts:
                notes.append(", ".join(f"{k}: {v}" for k, v in r.status_counts.items()))
            if r.spec.sensors == "real":
                notes.append(f"{r.readings_at_range} readings at/over the +-range (saturation off)")
            if r.repairs:
                notes.append(f"{r.repairs} covariance repairs")
            self.lines.append(f"| {r.spec.label} | " + " | ".join(_fmt(r.value_at('pos_rmse_m', t))
                                                                for t in times)
                              + f" | {_fmt(r.final('pos_sigma_m'))} | {r.step_wall_s:.2f} | "
                              f"{1e3 * r.median_step_s:.3f} | {'; '.join(notes)} |")
            self.summary.setdefault("batches", {})[name] = {
                "label": r.spec.label, "final_pos_rmse_m": r.final("pos_rmse_m"),
                "final_pos_rmse_se_m": r.final_pos_rmse_se_m(), "final_pos_sigma_m": r.final("pos_sigma_m"),
                "step_wall_s": r.step_wall_s, "median_step_s": r.median_step_s,
                "bookkeeping_wall_s": r.bookkeeping_wall_s, "readings_at_range": r.readings_at_range,
                "status_counts": r.status_counts}
        self.lines.append("")
        if "E1" in batches:
            self._e1_power_law(batches["E1"])
        e1 = batches.get("E1")
        rows = []
        if e1 is not None:
            for name, paper in (("E2", PAPER["rmse_ratio_real16_to_ideal16"]), ("E3", None),
                                ("E3_uncalibrated", None)):
                if name in batches:
                    ratios = [batches[name].value_at("pos_rmse_m", t) / e1.value_at("pos_rmse_m", t)
                              for t in times]
                    rows.append(f"| {name} / E1 | " + " | ".join(_fmt(v, 3) for v in ratios)
                                + f" | {paper if paper else CLOSE_TO_IDEAL} |")
                    self.summary.setdefault("ratios", {})[f"{name}/E1"] = ratios[-1]
        if "E2" in batches and "E3_uncalibrated" in batches:
            e2, e3u = batches["E2"], batches["E3_uncalibrated"]
            ratios = [e3u.value_at("pos_rmse_m", t) / e2.value_at("pos_rmse_m", t) for t in times]
            rows.append("| E3_uncalibrated / E2 | " + " | ".join(_fmt(v, 3) for v in ratios) +
                        " | (observability check: about 1 expected) |")
            self.summary.setdefault("ratios", {})["E3_uncalibrated/E2"] = ratios[-1]
        if rows:
            self.lines += ["### Ratios of position RMSE", "",
                           "| ratio | " + " | ".join(f"at {t:g} s" for t in times) + " | paper |",
                           "|" + "---|" * (len(times) + 2), *rows, ""]
        if "E2" in batches and ("E3" in batches or "E3_uncalibrated" in batches):
            self.lines += ["### Run time 28 / 16 states (same data, same run)", "",
                           "| pair | total filter loop | median per step | paper |", "|---|---|---|---|"]
            for name in ("E3", "E3_uncalibrated"):
                if name in batches:
                    total = batches[name].step_wall_s / batches["E2"].step_wall_s
                    median = batches[name].median_step_s / batches["E2"].median_step_s
                    self.lines.append(f"| {name} / E2 | {total:.2f} | {median:.2f} | "
                                      f"{PAPER['time_ratio_28_to_16']} |")
                    self.summary.setdefault("time_ratio_28_16", {})[name] = {"total": total,
                                                                             "median": median}
            self.lines.append("")
        for name in ("E3", "E3_uncalibrated"):
            if name in batches:
                r = batches[name]
                s = r.stats
                self.lines.append(
                    f"{name} sensor-error states: accel bias error RMS "
                    f"{_fmt(s['accel_bias_err_rms_m_s2'][0])} "
                    f"-> {_fmt(r.final('accel_bias_err_rms_m_s2'))} m/s^2 (filter sigma "
                    f"{_fmt(s['accel_bias_sigma_m_s2'][0])} -> {_fmt(r.final('accel_bias_sigma_m_s2'))}); "
                    f"gyro bias error RMS {_fmt(s['gyro_bias_err_rms_deg_s'][0])} -> "
                    f"{_fmt(r.final('gyro_bias_err_rms_deg_s'))} deg/s (filter sigma "
                    f"{_fmt(s['gyro_bias_sigma_deg_s'][0])} -> {_fmt(r.final('gyro_bias_sigma_deg_s'))}).  ")
        self.lines.append("")

    def _e1_power_law(self, e1: BatchResult) -> None:
        start = self.config.powerlaw_fit_start_s
        t_end = float(e1.t_s[-1])
        if t_end <= 1.5 * start:
            return
        exponent, coefficient = fit_power_law(e1.t_s, e1.stats["pos_rmse_m"], start)
        edges = [start]
        while edges[-1] * 10.0 < t_end * 0.999:
            edges.append(edges[-1] * 10.0)
        edges.append(t_end)
        local = [(a, b, fit_power_law(e1.t_s, e1.stats["pos_rmse_m"], a, b)[0])
                 for a, b in itertools.pairwise(edges) if b > 1.5 * a]
        sigma_exponent = fit_power_law(e1.t_s, e1.stats["pos_sigma_m"], start)[0]
        self.lines += [
            "### E1 power law", "",
            f"Fit of log RMSE against log t over [{start:g}, {t_end:g}] s (log-spaced samples): "
            f"RMSE = {coefficient:.4g} t^**{exponent:.3f}** m (paper: quadratic, exponent 2). "
            f"Local exponents: " + ", ".join(f"{a:g}-{b:g} s: {p:.2f}" for a, b, p in local)
            + f". The filter's own sigma grows with exponent {sigma_exponent:.3f}.", ""]
        self.summary["e1_power_law"] = {"exponent": exponent, "coefficient_m": coefficient,
                                        "local": [[a, b, p] for a, b, p in local],
                                        "sigma_exponent": sigma_exponent}

    def _section_e4(self, name: str, by_dt: Mapping[float, BatchResult]) -> None:
        dts = sorted(by_dt)
        rmse = [by_dt[d].final("pos_rmse_m") for d in dts]
        se = [by_dt[d].final_pos_rmse_se_m() for d in dts]
        wall = [by_dt[d].step_wall_s for d in dts]
        tol = self.config.knee_tolerance
        ours_knee = knee_dt(dts, rmse, tol)
        paper_knee = knee_dt(PAPER["e4_dt_s"], PAPER["e4_rmse_m"], tol)
        accel = getattr(self.study.trajectory, "a_n", None)
        a = float(np.linalg.norm(accel)) if accel is not None else math.nan
        lag = [a * float(by_dt[d].t_s[-1]) * d / 2.0 for d in dts]
        ref = dts.index(0.01) if 0.01 in dts else 0
        paper = dict(zip(PAPER["e4_dt_s"], zip(PAPER["e4_rmse_m"], PAPER["e4_time_s"], strict=True),
                         strict=True))
        # Attitude errors move the position only across the specific force (e x f), so along f the
        # noise is small and the deterministic Euler lag (along the acceleration) shows.
        along_f, along_f_se, lag_along_f = [], [], []
        c_en = getattr(self.study.trajectory, "c_en", None)
        for d, lag_d in zip(dts, lag, strict=True):
            r = by_dt[d]
            u = r.final_f_e_m_s2 / np.linalg.norm(r.final_f_e_m_s2)
            values = r.final_pos_err_e_m @ u
            along_f.append(float(np.mean(values)))
            along_f_se.append(float(np.std(values, ddof=1) / math.sqrt(len(values))) if len(values) > 1
                              else math.nan)
            a_unit = (c_en @ accel) / a if c_en is not None and a > 0 else np.full(3, math.nan)
            lag_along_f.append(lag_d * float(a_unit @ u))
        nan2 = (math.nan, math.nan)
        p_rmse = [paper.get(d, nan2)[0] for d in dts]
        p_time = [paper.get(d, nan2)[1] for d in dts]
        for d in dts:
            write_csv(by_dt[d], self.out / name / f"stats_dt_{d:g}.csv", max(self.config.csv_interval_s, d))
        plot_e4(dts, rmse, se, wall, self.out / name / "e4_sampling_time.png")

        def row(label: str, cells: Sequence[str]) -> str:
            return f"| {label} | " + " | ".join(cells) + " |"

        rows = [row("dt, s", [f"{d:g}" for d in dts]), "|---|" + "---|" * len(dts),
                row("paper: position RMSE, m", [_fmt(v, 6) for v in p_rmse]),
                row("ours: position RMSE at end, m",
                    [f"{v:.4g} +- {e:.2g}" for v, e in zip(rmse, se, strict=True)]),
                row("ours: Euler position lag a T dt / 2, m", [_fmt(v, 3) for v in lag]),
                row("ours: mean error along f at end, m",
                    [f"{v:.3g} +- {e:.2g}" for v, e in zip(along_f, along_f_se, strict=True)]),
                row("ours: Euler lag along f, m", [_fmt(v, 3) for v in lag_along_f]),
                row("paper: RMSE / RMSE(0.01)", [_fmt(v / paper[0.01][0], 4) for v in p_rmse]),
                row("ours: RMSE / RMSE(0.01)", [_fmt(v / rmse[ref], 4) for v in rmse]),
                row("paper: run time, s", [_fmt(v, 6) for v in p_time]),
                row("ours: filter loop wall time, s", [f"{v:.2f}" for v in wall]),
                row("paper: time / time(0.01)", [_fmt(v / paper[0.01][1], 3) for v in p_time]),
                row("ours: time / time(0.01)", [_fmt(v / wall[ref], 3) for v in wall])]
        self.lines += [f"## {name}: sampling time (16 states, ideal sensors, study integrator)", "",
                       f"Statistic: RMSE over the {by_dt[dts[0]].runs} runs of the 3-D position error at "
                       f"the last epoch (t = {by_dt[dts[0]].t_s[-1]:g} s), +- its standard error (delta "
                       "method). Different dt use different noise samples (direct path at 1/dt), so "
                       "differences below about two standard errors are not resolved. Wall time: the "
                       "filter loop of the whole batch (all runs at once).", "", *rows, "",
                       f"Knee rule: the largest dt such that every dt up to it keeps the RMSE within "
                       f"{100 * tol:g} % of the RMSE at the smallest dt. Paper's row: **{paper_knee:g} s**; "
                       f"ours: **{ours_knee:g} s**.", "", f"![E4]({name}/e4_sampling_time.png)", ""]
        self.summary["e4"] = {"dt_s": dts, "final_pos_rmse_m": rmse, "final_pos_rmse_se_m": se,
                              "wall_s": wall, "knee_dt_s": ours_knee, "paper_knee_dt_s": paper_knee,
                              "euler_lag_m": lag, "mean_error_along_f_m": along_f,
                              "mean_error_along_f_se_m": along_f_se, "euler_lag_along_f_m": lag_along_f}

    def _section_e5(self, name: str, results: Mapping[tuple[str, str], BatchResult]) -> None:
        runs = next(iter(results.values())).runs
        low, high = nees_interval(runs)
        (self.out / name).mkdir(parents=True, exist_ok=True)
        plot_nees(results, (low, high), self.out / name / "nees.png")
        for (ref, att), r in results.items():
            write_csv(r, self.out / name / f"stats_{ref}_{att}.csv", self.config.csv_interval_s)
        self.lines += [f"## {name}: consistency (average NEES over {runs} runs, 3 dof per block)", "",
                       f"95 % interval for a consistent filter: [{low:.3f}, {high:.3f}] (chi2(3N)/N). "
                       "Time average over all epochs, the fraction of epochs inside the interval, and the "
                       "value at the last epoch. Below the interval: the filter is pessimistic; above: it "
                       "is overconfident (its covariance cannot be trusted).", "",
                       "| experiment | attitude | pos: mean / inside / end | vel: mean / inside / end | "
                       "att: mean / inside / end |", "|---|---|---|---|---|"]
        rows = []
        table: dict[str, Any] = {}
        for (ref, att), r in results.items():
            cells = []
            for column in ("nees_pos", "nees_vel", "nees_att"):
                values = r.stats[column]
                inside = float(np.mean((values >= low) & (values <= high)))
                cells.append(f"{_fmt(float(np.mean(values)), 3)} / {100 * inside:.0f} % / "
                             f"{_fmt(float(values[-1]), 3)}")
                table.setdefault(f"{ref}/{att}", {})[column] = {"mean": float(np.mean(values)),
                                                                "inside": inside, "end": float(values[-1])}
            rows.append(f"| {ref} | {att} | " + " | ".join(cells) + " |")
        self.lines += [*rows, "", f"![NEES]({name}/nees.png)", ""]
        self.summary["e5"] = {"interval": [low, high], "table": table}
        csv_rows = ["experiment,attitude,block,mean_nees,fraction_inside,end_nees"]
        for key, blocks in table.items():
            ref, att = key.split("/")
            for block, v in blocks.items():
                csv_rows.append(f"{ref},{att},{block},{v['mean']:.9g},{v['inside']:.9g},{v['end']:.9g}")
        (self.out / name / "nees.csv").write_text("\n".join(csv_rows) + "\n", encoding="utf-8")


# --- command line -----------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sins-ukf-study", description=(
        "Reproduce the paper's Monte Carlo study (E1-E5): CSVs, figures and report.md in --out."))
    parser.add_argument("--config", type=Path, default=None,
                        help="study YAML (default: params/study_paper.yaml)")
    parser.add_argument("--experiments", default=None,
                        help="comma-separated experiment names (default: all in the YAML, in its order)")
    parser.add_argument("--runs", type=int, default=None, help="Monte Carlo runs (YAML: study.runs)")
    parser.add_argument("--duration", type=float, default=None, help="run length, s (YAML: study.duration_s)")
    parser.add_argument("--seed", type=int, default=None, help="seed (YAML: study.seed)")
    parser.add_argument("--out", type=Path, default=Path("out/study"),
                        help="output folder (default out/study)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--list", action="store_true", help="list the experiments and exit")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``sins-ukf-study``; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    try:
        config = StudyConfig.from_yaml(args.config or _default_config_path())
        changes = {k: v for k, v in (("runs", args.runs), ("duration_s", args.duration), ("seed", args.seed))
                   if v is not None}
        config = config.replace(**changes) if changes else config
        if args.list:
            for name, exp in config.experiments.items():
                print(f"{name}: {exp.get('description', '')}")
            return 0
        names = ([n.strip() for n in args.experiments.split(",") if n.strip()] if args.experiments
                 else list(config.experiments))
        unknown = [n for n in names if n not in config.experiments]
        if unknown:
            raise StudyConfigError(f"unknown experiment(s) {', '.join(unknown)} "
                                   f"(known: {', '.join(config.experiments)})")
    except StudyConfigError as error:
        print(f"sins-ukf-study: {error}", file=sys.stderr)
        return 2
    tic = time.perf_counter()
    study = Study(config, progress=not args.no_progress)
    results = study.run(names)
    wall = time.perf_counter() - tic
    command = shlex.join(["sins-ukf-study", *argv])
    text = Reporter(study, results, args.out, command, wall).write()
    print(text)
    print(f"wrote {args.out}/report.md ({wall:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
