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
from ..sim.trajectory import trajectory_from_config

__all__ = ["SENSOR_ERROR_PRIORS", "BatchSpec", "StudyConfig", "StudyConfigError", "default_config_path"]

SENSOR_ERROR_PRIORS = ("none", "calibrated")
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

