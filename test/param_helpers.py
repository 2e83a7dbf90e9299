"""The repository's parameter files, and edited copies of them for tests of bad parameters."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from sins_ukf_core.parameters import load_parameter_mapping
from sins_ukf_core.state import STATES_BY_IMU_ROLE

PARAMS = Path(__file__).resolve().parents[1] / "params"
FILTERS: tuple[dict[str, Any], ...] = tuple(
    {"imu_role": role, "filter_states": states}
    for role, counts in STATES_BY_IMU_ROLE.items() for states in counts)
"""Every filter, as the estimator parameters that select it: each formulation (the IMU readings
as measurements, or as the mechanization's input) with each of its state counts."""


def edited_params(tmp_path: Path, name: str, old: str, new: str) -> Path:
    """``params/<name>`` copied into ``tmp_path`` with its one occurrence of ``old`` replaced by ``new``."""
    text = (PARAMS / name).read_text(encoding="utf-8")
    assert text.count(old) == 1, old
    path = tmp_path / name
    path.write_text(text.replace(old, new), encoding="utf-8")
    return path


def estimator_params_with(directory: Path, name: str, **options: Any) -> Path:
    """params/estimator.yaml with ``options`` set (the node's options and the filter's), written as
    ``directory / name``."""
    values = dict(load_parameter_mapping(PARAMS / "estimator.yaml", "estimator"))
    values.update(options)
    path = directory / name
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": values}}))
    return path
