"""Shared test settings: hypothesis profiles (HYPOTHESIS_PROFILE=nightly for the long fuzz run), and
the load factor the wall-clock bounds are scaled by (load_helpers), measured at the session's start
and shown in its header; the test modules' byte code written whatever PYTHONDONTWRITEBYTECODE says.
"""

import sys

from fuzz_budget import DEFAULT_EXAMPLES, PROFILE
from hypothesis import settings
from load_helpers import load_factor

# The normal suite runs the same examples every time (CI must not flake); nightly explores anew.
settings.register_profile("default", max_examples=DEFAULT_EXAMPLES, derandomize=True)
settings.register_profile("nightly", max_examples=50_000)
settings.load_profile(PROFILE)

# pytest caches each test module rewritten for its asserts (test/__pycache__/*-pytest-*.pyc) unless
# PYTHONDONTWRITEBYTECODE is set, which it is on some machines (this one's shell): then every
# pytest process rewrites the hundred modules anew, 5 of the 9.5 s of CPU a collection of the
# suite takes here, in each of the README command's workers and each documented pytest command.
# Written as scripts/env.sh writes the package's byte code, and for the same reason; what this
# process imports after this line is only test/'s own modules (the venv's and the package's byte
# code is there already).
sys.dont_write_bytecode = False


def pytest_report_header(config) -> str:
    return f"load factor {load_factor():.2f} (wall-clock bounds scaled by it: test/load_helpers.py)"
