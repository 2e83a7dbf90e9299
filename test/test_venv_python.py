"""scripts/venv_python.sh, the interpreter scripts/env.sh makes the venv with: $PYTHON when set,
else the system's Python 3.11 before any python3.11 or python3 on PATH (pyenv's shims come first on
PATH here, and pyenv's default build is the slower one: docs/performance.md)."""

import shutil
import subprocess
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "venv_python.sh"
SYSTEM_PYTHON = Path("/usr/bin/python3.11")
BASH = shutil.which("bash")


def _chosen(env: dict[str, str]) -> str:
    done = subprocess.run([BASH, str(SCRIPT)], env=env, capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def _path_with(tmp_path: Path, *names: str) -> str:
    """A PATH of one folder holding a stub for each of ``names`` (each fails if run)."""
    for name in names:
        stub = tmp_path / name
        stub.write_text("#!/bin/sh\nexit 3\n")
        stub.chmod(0o755)
    return str(tmp_path)


def test_python_set_is_taken_as_given(tmp_path):
    assert _chosen({"PYTHON": "/opt/some/python3.12", "PATH": _path_with(tmp_path, "python3.11")}) == \
        "/opt/some/python3.12"


def _system_python_makes_venvs() -> bool:
    return SYSTEM_PYTHON.exists() and subprocess.run(
        [str(SYSTEM_PYTHON), "-c", "import ensurepip, venv"], capture_output=True).returncode == 0


@pytest.mark.skipif(not _system_python_makes_venvs(), reason="no system Python 3.11 that can make a venv")
def test_the_system_python_comes_before_those_on_path(tmp_path):
    assert _chosen({"PATH": _path_with(tmp_path, "python3.11", "python3")}) == str(SYSTEM_PYTHON)

