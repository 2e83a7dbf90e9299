"""The repository's parameter files, and edited copies of them for tests of bad parameters."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sins_ukf_core.state import STATES_BY_IMU_ROLE

PARAMS = Path(__file__).resolve().parents[1] / "params"
FILTERS: tuple[dict[str, Any], ...] = tuple(
    {"imu_role": role, "states": states} for role, counts in STATES_BY_IMU_ROLE.items() for states in counts)
"""Every filter, as the estimator parameters that select it: each formulation (the IMU readings
as measurements, or as the mechanization's input) with each of its state counts."""


def edited_params(tmp_path: Path, name: str, old: str, new: str) -> Path:
    """``params/<name>`` copied into ``tmp_path`` with its one occurrence of ``old`` replaced by ``new``."""
    text = (PARAMS / name).read_text(encoding="utf-8")
    assert text.count(old) == 1, old
    path = tmp_path / name
    path.write_text(text.replace(old, new), encoding="utf-8")
    return path
