"""The study YAML: :class:`StudyConfig` with its key checks, and :class:`BatchSpec`, one batch.

Every key's meaning and the reason for its value are in ``params/study_paper.yaml``; an unknown
key, a missing one or a bad value is a :class:`StudyConfigError` naming it.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ..config import EstimatorConfig
from ..sim.imu_profile import ImuProfile
from ..sim.trajectories import trajectory_from_config
from ..state import strapdown_layout

__all__ = ["PAPER_SCENARIO", "SENSOR_ERROR_PRIORS", "BatchSpec", "StudyConfig", "StudyConfigError",
           "default_config_path"]

SENSOR_ERROR_PRIORS = ("none", "calibrated")
KINDS = ("batch", "sampling_time", "consistency", "comparison")
PAPER_SCENARIO = "paper"
"""The name of the study's own motion (``study.trajectory``) among the scenarios."""

STUDY_KEYS = ("runs", "duration_s", "seed", "dt_s", "csv_interval_s", "chunk_epochs", "imu_profile",
              "imu_profile_overrides", "trajectory", "scenarios", "initial_std",
              "calibration_residual_fraction", "filter", "powerlaw_fit_start_s", "knee_tolerance")
_OPTIONAL_STUDY_KEYS = ("imu_profile_overrides", "scenarios")
EXPERIMENT_KEYS = ("description", "kind", "sensors", "states", "sensor_error_prior", "dt_s", "filter",
                   "dt_values_s", "other_integrators", "noise_free_scenarios", "noise_free_dt_values_s",
                   "experiments",
                   "attitude_treatments", "runs", "scenarios", "formulations", "pairs")
SCENARIO_KEYS = ("trajectory", "filter")
FORMULATION_KEYS = ("imu_role", "filter_states")
INITIAL_STD_KEYS = ("position_m", "velocity_m_s", "attitude_deg")
# Set by the study itself from the profile, dt and the experiment: not YAML filter keys.
_FILTER_KEYS_OWNED = ("accel_noise_std_m_s2", "gyro_noise_std_rad_s", "max_step_s")


class StudyConfigError(ValueError):
    """The study YAML has an unknown key, a missing one or a bad value; the message names it."""


def default_config_path() -> Path:
    """``params/study_paper.yaml`` of the source tree, else of the installed package share."""
    candidates = [Path(__file__).resolve().parents[2] / "params" / "study_paper.yaml"]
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
    scenarios: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    """Motions besides the study's own (``paper``), by name: ``trajectory`` and ``filter`` each."""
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
        missing = sorted(set(STUDY_KEYS) - set(study) - set(_OPTIONAL_STUDY_KEYS))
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
        scenarios = _scenarios(f"{path}: study.scenarios", study.get("scenarios") or {})
        experiments = _experiments(str(path), top.get("experiments") or {}, scenarios)
        config = cls(runs=int(study["runs"]), duration_s=float(study["duration_s"]), seed=int(study["seed"]),
                     dt_s=float(study["dt_s"]), csv_interval_s=float(study["csv_interval_s"]),
                     chunk_epochs=int(study["chunk_epochs"]), profile=profile,
                     trajectory=dict(study["trajectory"]), scenarios=scenarios,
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
        for name in (PAPER_SCENARIO, *self.scenarios):
            try:
                trajectory_from_config(self.scenario_trajectory(name))
            except (TypeError, ValueError) as error:
                where = "study.trajectory" if name == PAPER_SCENARIO else f"study.scenarios.{name}.trajectory"
                raise StudyConfigError(f"{where}: {error}") from None

    def scenario_trajectory(self, name: str) -> dict[str, Any]:
        """The trajectory config of scenario ``name`` over the study's run length."""
        base = self.trajectory if name == PAPER_SCENARIO else self.scenarios[name]["trajectory"]
        return dict(base) | {"duration_s": self.duration_s}

    def scenario_filter(self, name: str) -> dict[str, Any]:
        """The filter keys scenario ``name`` sets over ``study.filter`` (none for ``paper``)."""
        return {} if name == PAPER_SCENARIO else dict(self.scenarios[name].get("filter") or {})


def _mapping(where: str, value: Any) -> dict[str, Any]:
    """``value`` as a dict of any keys (a missing one is empty), or a :class:`StudyConfigError`."""
    value = {} if value is None else value
    return _check_keys(where, value, tuple(value) if isinstance(value, Mapping) else ())


def _scenarios(where: str, raw: Any) -> dict[str, dict[str, Any]]:
    """``study.scenarios``, keys checked (the trajectories are built in :meth:`StudyConfig.validate`)."""
    out = {}
    for name, spec in _mapping(where, raw).items():
        spec = _check_keys(f"{where}.{name}", spec, SCENARIO_KEYS)
        if str(name) == PAPER_SCENARIO or "trajectory" not in spec:
            raise StudyConfigError(f"{where}.{name}: needs a trajectory ({PAPER_SCENARIO!r} is the name of "
                                   "study.trajectory)")
        _check_keys(f"{where}.{name}.filter", _mapping(f"{where}.{name}.filter", spec.get("filter")),
                    EstimatorConfig.field_names())
        out[str(name)] = spec
    return out


def _experiments(path: str, raw: Any, scenarios: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """``experiments``, each checked: its keys, kind, filter keys, and what it refers to."""
    experiments = {}
    for name, spec in _mapping(f"{path}: experiments", raw).items():
        where = f"{path}: experiments.{name}"
        spec = _check_keys(where, spec, EXPERIMENT_KEYS)
        kind = spec.setdefault("kind", "batch")
        if kind not in KINDS:
            raise StudyConfigError(f"{where}.kind: {kind!r} is not one of {KINDS}")
        _check_keys(f"{where}.filter", _mapping(f"{where}.filter", spec.get("filter")),
                    EstimatorConfig.field_names())
        for formulation, keys in _mapping(f"{where}.formulations", spec.get("formulations")).items():
            keys = _check_keys(f"{where}.formulations.{formulation}", keys, EstimatorConfig.field_names())
            if not set(FORMULATION_KEYS) <= set(keys):
                raise StudyConfigError(f"{where}.formulations.{formulation}: needs "
                                       f"{' and '.join(FORMULATION_KEYS)}")
        if kind == "comparison" and not {"scenarios", "sensors", "formulations"} <= set(spec):
            raise StudyConfigError(f"{where}: a comparison needs scenarios, sensors and formulations")
        # E4's other sweeps are rows of its dt table: their dt must be its columns.
        columns = {float(v) for v in spec.get("dt_values_s", [])}
        sweeps = {f"other_integrators.{k}": v
                  for k, v in _mapping(f"{where}.other_integrators", spec.get("other_integrators")).items()}
        sweeps["noise_free_dt_values_s"] = spec.get("noise_free_dt_values_s", [])
        for key, values in sweeps.items():
            if not {float(v) for v in values} <= columns:
                raise StudyConfigError(f"{where}.{key}: {values!r} are not all in dt_values_s")
        for pair in spec.get("pairs", []):
            if len(pair) != 2 or not set(pair) <= set(spec.get("formulations") or ()):
                raise StudyConfigError(f"{where}.pairs: {pair!r} is not two of its formulations")
        for ref in [*spec.get("scenarios", []), *spec.get("noise_free_scenarios", [])]:
            if ref != PAPER_SCENARIO and ref not in scenarios:
                raise StudyConfigError(f"{where}: scenario {ref!r} is neither {PAPER_SCENARIO!r} nor one of "
                                       "study.scenarios")
        experiments[str(name)] = spec
    for name, spec in experiments.items():
        for ref in spec.get("experiments", []):
            if ref not in experiments or experiments[ref]["kind"] != "batch":
                raise StudyConfigError(f"{path}: experiments.{name}.experiments: {ref!r} is not a "
                                       "batch experiment of this file")
    return experiments


@dataclass(frozen=True)
class BatchSpec:
    """One Monte Carlo batch: what runs through the filter (resolved from an experiment).

    ``runs`` filters on the data of ``scenario`` (``paper``: the study's trajectory) with
    ``sensors`` at ``dt_s``; the filter is ``imu_role`` with ``states``, ``attitude`` and
    ``integrator`` and the other EstimatorConfig keys of ``filter_overrides``.
    """

    name: str
    sensors: str
    states: int
    attitude: str
    integrator: str
    dt_s: float
    runs: int
    sensor_error_prior: str = "none"
    filter_overrides: tuple[tuple[str, Any], ...] = ()
    imu_role: str = "measurement"
    scenario: str = PAPER_SCENARIO

    @property
    def has_sensor_errors(self) -> bool:
        """Whether the filter estimates sensor errors (and so has a prior on them): 15, 21, 28 states."""
        return "sensor_errors" in strapdown_layout(self.states, "multiplicative")

    @property
    def label(self) -> str:
        prior = f", prior {self.sensor_error_prior}" if self.has_sensor_errors else ""
        scenario = f", {self.scenario} scenario" if self.scenario != PAPER_SCENARIO else ""
        return (f"{self.name}: {self.states} states ({self.imu_role}), {self.sensors} sensors, "
                f"{self.attitude}, {self.integrator}, dt {self.dt_s:g} s{prior}{scenario}")
