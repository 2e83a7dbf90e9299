"""Every console script setup.py declares points at a callable that exists."""

import importlib
import re
from pathlib import Path

SETUP = Path(__file__).resolve().parents[1] / "setup.py"


def test_console_scripts_resolve():
    entries = re.findall(r'"([\w-]+) = ([\w.]+):(\w+)"', SETUP.read_text())
    assert {name for name, _, _ in entries} >= {"estimator", "replay", "process_bag", "record_sim"}
    for name, module, function in entries:
        assert callable(getattr(importlib.import_module(module), function)), name
