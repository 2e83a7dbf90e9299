"""Shared test settings: hypothesis profiles (HYPOTHESIS_PROFILE=nightly for the long fuzz run), and
the load factor the wall-clock bounds are scaled by (load_helpers), measured at the session's start
and shown in its header."""

from fuzz_budget import DEFAULT_EXAMPLES, PROFILE
from hypothesis import settings
from load_helpers import load_factor

# The normal suite runs the same examples every time (CI must not flake); nightly explores anew.
settings.register_profile("default", max_examples=DEFAULT_EXAMPLES, derandomize=True)
settings.register_profile("nightly", max_examples=50_000)
settings.load_profile(PROFILE)


def pytest_report_header(config) -> str:
    return f"load factor {load_factor():.2f} (wall-clock bounds scaled by it: test/load_helpers.py)"
