#!/usr/bin/env bash
# Creates .venv (Python 3.11+) with everything the package, its tests and tools need, and the
# project itself installed in it in development mode, unless both are already up to date (two
# stamps, so an unchanged venv costs no pip call). Safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."

# The interpreter the venv is made with (scripts/venv_python.sh says which and why), by its real
# path: the venv's own base interpreter is compared with it below.
base_interpreter() {  # the real path of the interpreter behind $1 (through a venv or pyenv's shim)
  "$1" -c 'import os, sys; print(os.path.realpath(getattr(sys, "_base_executable", sys.executable)))'
}
python=$(bash scripts/venv_python.sh)
interpreter=$(base_interpreter "$python")

requirements_stamp=.venv/.requirements.sha256
project_stamp=.venv/.project.sha256

# The interpreter is part of the stamp: another choice of it makes the venv anew (--clear: a venv
# keeps the interpreter it was made with).
wanted_requirements=$( (cat requirements.txt requirements-ros.txt requirements-dev.txt; echo "$interpreter") |
                      sha256sum | cut -d' ' -f1)
if ! [ -x .venv/bin/python ] || [ "$(cat "$requirements_stamp" 2>/dev/null)" != "$wanted_requirements" ]; then
  echo "scripts/env.sh: making .venv with $interpreter (PYTHON=... picks another: scripts/venv_python.sh)" >&2
  if [ -x .venv/bin/python ] && [ "$(base_interpreter .venv/bin/python)" != "$interpreter" ]; then
    "$python" -m venv --clear .venv
  else
    "$python" -m venv .venv
  fi
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -r requirements-dev.txt
  echo "$wanted_requirements" > "$requirements_stamp"
  # A (re)created venv may have lost the project: install it again below.
  rm -f "$project_stamp"
fi

# The project itself, editable: `import sins_ukf_core` works from any directory with
# .venv/bin/python and the console scripts of setup.py's entry_points land in .venv/bin (pip
# writes them from the PEP 660 wheel's metadata; setup.cfg's [develop] script_dir, which
# ament_python needs, applies only to `setup.py develop` and so does not move them). The code is
# the working tree's, so only setup.py and setup.cfg (entry points, packages) call for a
# re-install. --no-build-isolation: the backend is .venv's setuptools (requirements-dev.txt),
# nothing is fetched; --no-deps: the requirements above already hold the dependencies; -qq:
# errors only (setuptools' notice that folders named like the packages shadow them is what is
# meant here).
# The dist-info test catches an install removed behind the stamp's back (pip uninstall).
wanted_project=$(cat setup.py setup.cfg | sha256sum | cut -d' ' -f1)
if [ "$(cat "$project_stamp" 2>/dev/null)" != "$wanted_project" ] ||
   ! compgen -G ".venv/lib/python*/site-packages/sins_ukf_ros-*.dist-info" > /dev/null; then
  .venv/bin/python -m pip install -qq --no-deps --no-build-isolation --editable .
  echo "$wanted_project" > "$project_stamp"
fi

# The compiled filter step (numba): compiled once here (about 30 s) and cached beside the source,
# so that no test, benchmark or node start pays for it; a second run only loads it (about 1 s).
.venv/bin/python -m sins_ukf_core.compiled

# The project's byte code, as pip writes it for an installed package (an editable install's
# modules are the working tree's, compiled by the first import that may write): with
# PYTHONDONTWRITEBYTECODE set no import writes it, and every interpreter would compile the
# modules it imports from source (0.3-0.7 s of CPU per start: the suite starts hundreds). Only
# what is stale is compiled again (timestamps, as imports check them).
.venv/bin/python -m compileall -q sins_ukf_core sins_ukf_ros > /dev/null
