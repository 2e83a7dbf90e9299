"""The repository's parameter files, and edited copies of them for tests of bad parameters."""

from __future__ import annotations

from pathlib import Path

PARAMS = Path(__file__).resolve().parents[1] / "params"


def edited_params(tmp_path: Path, name: str, old: str, new: str) -> Path:
    """``params/<name>`` copied into ``tmp_path`` with its one occurrence of ``old`` replaced by ``new``."""
    text = (PARAMS / name).read_text(encoding="utf-8")
    assert text.count(old) == 1, old
    path = tmp_path / name
    path.write_text(text.replace(old, new), encoding="utf-8")
    return path
