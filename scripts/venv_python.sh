#!/usr/bin/env bash
# Prints the interpreter scripts/env.sh makes the venv with: $PYTHON if set; else the system's
# Python 3.11 (/usr/bin/python3.11: Debian 12's, the version the ROS 2 wheels' compiled parts are
# built for) where it can make a venv; else python3.11 or python3 on PATH.
#
# Not simply the first python3 on PATH: a distribution builds its Python optimised (profile-guided,
# link-time, libpython linked in), a Python built by hand or by pyenv's default is not. On the
# 2-core machine of docs/development.md the python3 first on PATH is pyenv's 3.11.7 (configured
# without --enable-optimizations, with --enable-shared), which ran this project slower than Debian's
# 3.11.2 there: a plain Python loop 1.9x, process_bag's start-up 1.2-1.3x, its processing of the car
# 1.1-1.2x, two numeric tests 1.05-1.17x (docs/performance.md, "The interpreter").
set -euo pipefail
if [ -n "${PYTHON:-}" ]; then
  echo "$PYTHON"
elif [ -x /usr/bin/python3.11 ] && /usr/bin/python3.11 -c 'import ensurepip, venv' 2> /dev/null; then
  echo /usr/bin/python3.11
elif command -v python3.11 > /dev/null; then
  echo python3.11
else
  echo python3
fi
