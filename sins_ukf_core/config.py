"""The estimator's configuration: one flat dataclass that YAML files and ROS parameters map onto 1:1.

Every field carries its unit in its name. ``EstimatorConfig.from_dict`` refuses unknown
keys (a typo is an error naming the key, never a silent default) and ``validate``
refuses out-of-range values with a message naming the field and its range.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from .nav_model import ATTITUDE_TREATMENTS, INTEGRATORS, STATE_SIZES

INIT_MODES = ("explicit", "static_levelling")
MIN_ACCEL_NOISE_STD_M_S2 = 1e-6
MIN_GYRO_NOISE_STD_RAD_S = 1e-8
"""The most precise readings the filter accepts (std per reading): far below any MEMS or tactical
IMU, and far enough above zero that the state's variance stays resolvable beside the others in
double precision (a gyro variance of 3e-24 made the covariance numerically singular)."""
MAX_SUBSTEPS_PER_GAP = 10_000
"""Most sub-steps one reading may cost (``max_gap_s / max_step_s``): the filter sub-steps every gap
up to ``max_gap_s`` in steps of ``max_step_s``, about 0.2 ms each, so a gap just under 3600 s at
``max_step_s`` = 0.01 s held one reading for 64 s (measured); a node must not stall like that."""


class ConfigError(ValueError):
    """A configuration value is unknown, of the wrong type or out of range; the message names it."""


def _meta(description: str, low: float | None = None, high: float | None = None,
          choices: tuple | None = None, runtime: bool = False, length: int | None = None) -> dict:
    return {"description": description, "low": low, "high": high, "choices": choices,
            "runtime": runtime, "length": length}


@dataclass
class EstimatorConfig:
    """Configuration of :class:`sins_ukf_core.estimator.Estimator` (see ``params/estimator.yaml``)."""

    # Filter structure
    states: int = field(default=28, metadata=_meta(
        "16: [r, v, q, f, w] (ideal sensors: overconfident on a real one, whose biases it cannot "
        "represent); 28: adds accelerometer/gyro scale factors and biases", choices=STATE_SIZES))
    attitude: str = field(default="multiplicative", metadata=_meta(
        "attitude treatment in the sigma points: multiplicative (3-parameter error) or additive "
        "(the paper's quaternion components)", choices=ATTITUDE_TREATMENTS))
    integrator: str = field(default="second_order", metadata=_meta(
        "study: RK4 quaternion, Euler velocity and position (the paper's); second_order: adds "
        "a dt^2/2 to position (exact for constant acceleration); rk4: classical RK4 on all",
        choices=INTEGRATORS))
    ukf_alpha: float = field(default=1.0, metadata=_meta("unscented transform spread alpha", 1e-4, 10.0))
    ukf_beta: float = field(default=2.0, metadata=_meta(
        "unscented transform prior-knowledge beta", 0.0, 10.0))
    ukf_kappa: float = field(default=0.0, metadata=_meta("unscented transform secondary scaling kappa",
                                                         -10.0, 100.0))

    # Initialisation
    init_mode: str = field(default="explicit", metadata=_meta(
        "explicit: from the initial_* values; static_levelling: roll and pitch from the mean of "
        "the first levelling_samples accelerometer readings (the IMU must be still), yaw from "
        "initial_rpy_deg", choices=INIT_MODES))
    levelling_samples: int = field(default=100, metadata=_meta(
        "readings averaged by static levelling", 1, 1_000_000))
    initial_latitude_deg: float = field(default=55.0, metadata=_meta(
        "geodetic latitude of the start point, deg (also the ENU frame origin; the default is the "
        "replay node's default start point)", -90.0, 90.0))
    initial_longitude_deg: float = field(default=37.0, metadata=_meta(
        "longitude of the start point, deg", -180.0, 180.0))
    initial_height_m: float = field(default=200.0, metadata=_meta(
        "ellipsoidal height of the start point, m", -1e4, 1e7))
    initial_velocity_enu_m_s: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0], metadata=_meta(
        "initial velocity in the ENU frame, m/s", -1e4, 1e4, length=3))
    initial_rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0], metadata=_meta(
        "initial roll, pitch, yaw of the body in ENU, deg (REP 103: yaw anticlockwise from East)",
        -360.0, 360.0, length=3))
    initial_position_std_m: float = field(default=1.0, metadata=_meta(
        "initial position std per axis, m", 0.0, 1e7))
    initial_velocity_std_m_s: float = field(default=0.1, metadata=_meta(
        "initial velocity std per axis, m/s", 0.0, 1e4))
    initial_attitude_std_deg: list[float] = field(default_factory=lambda: [1.0, 1.0, 5.0], metadata=_meta(
        "initial attitude error std about body x, y, z, deg", 0.0, 180.0, length=3))
    initial_scale_factor_std: float = field(default=0.01, metadata=_meta(
        "28 states: initial scale-factor error std (fraction, 0.01 = 1 %)", 0.0, 1.0))
    initial_accel_bias_std_m_s2: float = field(default=0.1, metadata=_meta(
        "28 states: initial accelerometer bias std, m/s^2", 0.0, 100.0))
    initial_gyro_bias_std_rad_s: float = field(default=0.01, metadata=_meta(
        "28 states: initial gyro bias std, rad/s", 0.0, 10.0))

    # Process noise (continuous densities)
    specific_force_random_walk_m_s2_per_sqrt_s: float = field(default=0.5, metadata=_meta(
        "random walk of the specific-force state (how fast true f_b may change), m/s^2/sqrt(s)",
        0.0, 1e4, runtime=True))
    angular_rate_random_walk_rad_s_per_sqrt_s: float = field(default=0.05, metadata=_meta(
        "random walk of the angular-rate state, rad/s/sqrt(s)", 0.0, 1e3, runtime=True))
    velocity_random_walk_m_s_per_sqrt_s: float = field(default=0.0, metadata=_meta(
        "extra velocity noise for unmodelled effects, m/s/sqrt(s)", 0.0, 1e3, runtime=True))
    attitude_random_walk_rad_per_sqrt_s: float = field(default=0.0, metadata=_meta(
        "extra attitude noise for unmodelled effects, rad/sqrt(s)", 0.0, 1.0, runtime=True))
    scale_factor_random_walk_per_sqrt_s: float = field(default=1e-6, metadata=_meta(
        "28 states: scale-factor random walk, 1/sqrt(s)", 0.0, 1.0, runtime=True))
    accel_bias_random_walk_m_s2_per_sqrt_s: float = field(default=1e-4, metadata=_meta(
        "28 states: accelerometer bias random walk, m/s^2/sqrt(s)", 0.0, 10.0, runtime=True))
    gyro_bias_random_walk_rad_s_per_sqrt_s: float = field(default=1e-5, metadata=_meta(
        "28 states: gyro bias random walk, rad/s/sqrt(s)", 0.0, 1.0, runtime=True))

    # Measurement noise
    accel_noise_std_m_s2: float = field(default=0.073, metadata=_meta(
        "std of one accelerometer reading at the IMU output rate (density x sqrt(rate)), m/s^2 "
        "(the default: the ADIS16354 at 819.2 Hz)",
        MIN_ACCEL_NOISE_STD_M_S2, 1e3, runtime=True))
    gyro_noise_std_rad_s: float = field(default=0.025, metadata=_meta(
        "std of one gyro reading at the IMU output rate, rad/s (the default: the ADIS16354 at 819.2 Hz)",
        MIN_GYRO_NOISE_STD_RAD_S, 1e2,
        runtime=True))
    accel_range_m_s2: float = field(default=160.0, metadata=_meta(
        "a reading with any accelerometer axis at or beyond this is saturated: predict only, m/s^2",
        1e-3, 1e6, runtime=True))
    gyro_range_rad_s: float = field(default=35.0, metadata=_meta(
        "a reading with any gyro axis at or beyond this is saturated: predict only, rad/s",
        1e-3, 1e4, runtime=True))

    # Timing
    max_step_s: float = field(default=0.05, metadata=_meta(
        "longer intervals are predicted in equal sub-steps no longer than this, s", 1e-5, 10.0, runtime=True))
    max_gap_s: float = field(default=1.0, metadata=_meta(
        "a gap longer than this re-initialises the filter at its last position, s", 1e-4, 3600.0,
        runtime=True))

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> EstimatorConfig:
        """Build and validate from a mapping; unknown keys are an error naming them."""
        known = set(cls.field_names())
        unknown = sorted(set(values) - known)
        if unknown:
            raise ConfigError(f"unknown estimator parameter(s): {', '.join(unknown)} "
                              f"(known: {', '.join(sorted(known))})")
        config = cls(**{key: _coerce(key, value) for key, value in values.items()})
        config.validate()
        return config

    @classmethod
    def from_yaml(cls, path: str | Path, section: str | None = None,
                  other_keys: Collection[str] = ()) -> EstimatorConfig:
        """Load from a YAML file: a flat mapping, or the ROS form ``node: {ros__parameters: {...}}``.

        ``section`` names the node in the ROS form (by default the file's only node);
        ``other_keys`` are parameters that belong to the caller (a node's topics, say) and
        are skipped here. Any other unknown key is an error naming it.
        """
        data = load_parameter_mapping(path, section)
        try:
            return cls.from_dict({k: v for k, v in data.items() if k not in set(other_keys)})
        except ConfigError as error:
            raise ConfigError(f"{path}: {error}") from None

    def replace(self, **changes: Any) -> EstimatorConfig:
        """A validated copy with ``changes`` applied (unknown names are an error)."""
        merged = dataclasses.asdict(self) | changes
        return type(self).from_dict(merged)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first field that is out of range, or a pair
        of fields that together are (one message may cost at most ``MAX_SUBSTEPS_PER_GAP``
        sub-steps)."""
        for f in fields(self):
            check_value(f.name, getattr(self, f.name))
        substeps = self.max_gap_s / self.max_step_s
        if substeps > MAX_SUBSTEPS_PER_GAP:
            raise ConfigError(f"max_gap_s: {self.max_gap_s!r} with max_step_s {self.max_step_s!r} lets one "
                              f"message cost {substeps:.0f} filter sub-steps (at most "
                              f"{MAX_SUBSTEPS_PER_GAP}): lower max_gap_s or raise max_step_s")


def field_metadata(name: str) -> Mapping[str, Any]:
    """Description, range, choices and run-time changeability of a config field."""
    for f in fields(EstimatorConfig):
        if f.name == name:
            return f.metadata
    raise ConfigError(f"unknown estimator parameter: {name}")


def check_value(name: str, value: Any) -> None:
    """Raise :class:`ConfigError` if ``value`` is not valid for field ``name``."""
    meta = field_metadata(name)
    if meta["choices"] is not None:
        if value not in meta["choices"]:
            raise ConfigError(f"{name}: {value!r} is not one of {list(meta['choices'])}")
        return
    items = value if meta["length"] is not None else [value]
    if meta["length"] is not None and (not isinstance(value, list | tuple) or len(value) != meta["length"]):
        raise ConfigError(f"{name}: expected a list of {meta['length']} numbers, got {value!r}")
    for item in items:
        if isinstance(item, bool) or not isinstance(item, int | float) or not math.isfinite(item):
            raise ConfigError(f"{name}: expected a finite number, got {item!r}")
        low, high = meta["low"], meta["high"]
        if (low is not None and item < low) or (high is not None and item > high):
            raise ConfigError(f"{name}: {item!r} is outside [{meta['low']}, {meta['high']}]")


def _coerce(name: str, value: Any) -> Any:
    """Accept ints for float fields and tuples for lists, as YAML and ROS hand them over."""
    default = next(f for f in fields(EstimatorConfig) if f.name == name)
    if isinstance(value, tuple):
        value = list(value)
    if isinstance(value, list):
        return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
    if default.type == "float" and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if default.type == "int" and isinstance(value, float) and value.is_integer():
        return int(value)
    return value


def load_parameter_mapping(path: str | Path, section: str | None = None) -> dict[str, Any]:
    """The parameters of a YAML file: a flat mapping, or one node's ``ros__parameters``.

    In the ROS form the top-level keys are node names as ROS 2 reads them (rcl's parameter-file
    rules): a fully qualified name (``/ns/estimator``), a bare one (``estimator``: rcl puts it
    in the root namespace), or a pattern with wildcards, ``/**`` for any number of namespace
    levels and ``*`` for one name token (``/**:`` is every node: the convention for a file
    meant for one node whatever it is named or wherever it runs).
    ``section`` is the node's name, fully qualified or bare (bare: the root namespace); every key
    that matches it contributes, later keys overriding earlier ones, as rcl merges them. Without
    ``section`` the file must hold exactly one key.
    """
    path = Path(path)
    try:
        with open(path, encoding="utf-8") as stream:
            raw = yaml.safe_load(stream)
    except OSError as error:
        raise ConfigError(f"{path}: cannot read ({error.strerror})") from None
    except yaml.YAMLError as error:
        raise ConfigError(f"{path}: not valid YAML ({error})") from None
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    nodes = {k: v for k, v in raw.items() if isinstance(v, dict) and "ros__parameters" in v}
    if not nodes:
        return raw
    if section is None:
        if len(nodes) != 1:
            raise ConfigError(f"{path}: several nodes ({', '.join(nodes)}); name one")
        return dict(next(iter(nodes.values()))["ros__parameters"] or {})
    matching = [key for key in nodes if node_name_matches(key, section)]
    if not matching:
        raise ConfigError(f"{path}: no node {section!r} (has {', '.join(nodes)})")
    merged: dict[str, Any] = {}
    for key in matching:
        merged.update(nodes[key]["ros__parameters"] or {})
    return merged


def node_name_matches(pattern: str, node: str) -> bool:
    """Whether a parameter file's node key ``pattern`` applies to the node ``node`` (fully
    qualified, or bare for the root namespace), by rcl's rules: ``/**`` stands for any number of
    ``/token`` levels (none included), ``*`` for one token; a key without a leading ``/`` is in
    the root namespace."""
    def qualified(name: str) -> str:
        return name if name.startswith("/") else "/" + name
    regex = ""
    rest = qualified(pattern)
    while rest:
        if rest.startswith("/**"):
            regex, rest = regex + "(/[^/]+)*", rest[3:]
        elif rest[0] == "*":
            regex, rest = regex + "[^/]+", rest[1:]
        else:
            regex, rest = regex + re.escape(rest[0]), rest[1:]
    return re.fullmatch(regex, qualified(node)) is not None
