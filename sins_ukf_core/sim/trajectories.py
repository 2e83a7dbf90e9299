"""Every truth trajectory by its configuration name: the types of :mod:`.trajectory` (flights)
and :mod:`.trajectory_aided` (a walking foot, a car), and :func:`trajectory_from_config`, which
builds one from a plain mapping (the replay node's ``trajectory.*`` parameters, the study's
files).

This registry is a module of its own so that the imports point one way: :mod:`.trajectory_aided`
builds on :mod:`.trajectory`, and this module on both.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .trajectory import Manoeuvring, UniformAcceleration, stationary
from .trajectory_aided import CONFIG_SCALAR_KEYS, CONFIG_TYPES, GroundVehicle, StopAndGo

__all__ = ["TRAJECTORY_TYPES", "Trajectory", "trajectory_from_config"]


Trajectory = UniformAcceleration | Manoeuvring | StopAndGo | GroundVehicle
"""Every trajectory type: each gives the :class:`Truth` at any times ``t`` (N,) s by ``truth(t)``."""

TRAJECTORY_TYPES = {
    "uniform_acceleration": (UniformAcceleration, ("lat_deg", "lon_deg", "h_m", "v0_enu_m_s", "a_enu_m_s2",
                                                   "rpy0_deg", "w_eb_b_rad_s", "duration_s")),
    "stationary": (stationary, ("lat_deg", "lon_deg", "h_m", "rpy0_deg", "duration_s")),
    "manoeuvring": (Manoeuvring, ("lat_deg", "lon_deg", "h_m", "duration_s", "initial_speed_m_s",
                                  "initial_heading_deg", "accel_pulses_m_s2", "turn_rate_pulses_deg_s",
                                  "flight_path_pulses_deg", "roll_pulses_deg", "pitch_pulses_deg",
                                  "turn_gravity_m_s2")),
    **CONFIG_TYPES,  # stop_and_go, ground_vehicle (trajectory_aided)
}
"""Config ``type`` -> (constructor, accepted keys)."""

_SCALAR_KEYS = frozenset(("lat_deg", "lon_deg", "h_m", "duration_s", "initial_speed_m_s",
                          "initial_heading_deg", "turn_gravity_m_s2")) | CONFIG_SCALAR_KEYS


def trajectory_from_config(config: Mapping[str, Any]) -> Trajectory:
    """Build a trajectory from a plain dict.

    ``type`` (required): one of :data:`TRAJECTORY_TYPES`; the other keys are the constructor's
    keyword parameters (units in their names), any omitted one keeps its default:

    - uniform_acceleration: lat_deg, lon_deg, h_m, v0_enu_m_s [3], a_enu_m_s2 [3], rpy0_deg [3],
      w_eb_b_rad_s [3], duration_s;
    - stationary: lat_deg, lon_deg, h_m, rpy0_deg [3], duration_s;
    - manoeuvring: lat_deg, lon_deg, h_m, duration_s, initial_speed_m_s, initial_heading_deg,
      accel_pulses_m_s2, turn_rate_pulses_deg_s, flight_path_pulses_deg, roll_pulses_deg,
      pitch_pulses_deg (lists of [start_s, ramp_s, hold_s, amplitude] or mappings with those
      keys), turn_gravity_m_s2;
    - stop_and_go, ground_vehicle: see :class:`StopAndGo`, :class:`GroundVehicle`.

    Raises ValueError naming an unknown key, a missing or unknown type, or a bad value.
    """
    if not isinstance(config, Mapping):
        raise TypeError(f"trajectory config: expected a mapping, got {type(config).__name__}")
    if "type" not in config:
        raise ValueError(f"type: missing (one of {', '.join(TRAJECTORY_TYPES)})")
    kind = config["type"]
    if kind not in TRAJECTORY_TYPES:
        raise ValueError(f"type: {kind!r} is not one of {', '.join(TRAJECTORY_TYPES)}")
    constructor, keys = TRAJECTORY_TYPES[kind]
    params = {k: v for k, v in config.items() if k != "type"}
    unknown = sorted(set(params) - set(keys))
    if unknown:
        raise ValueError(f"{', '.join(unknown)}: unknown key(s) for trajectory type {kind!r} "
                         f"(known: {', '.join(keys)})")
    for key, value in params.items():
        if key in _SCALAR_KEYS and (isinstance(value, bool) or not isinstance(value, int | float)):
            raise ValueError(f"{key}: expected a number, got {value!r}")
        if key not in _SCALAR_KEYS and not isinstance(value, list | tuple):
            raise ValueError(f"{key}: expected a list, got {value!r}")
    return constructor(**params)
