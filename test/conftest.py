"""Shared test settings: hypothesis profiles (HYPOTHESIS_PROFILE=nightly for the long fuzz run)."""

import os

from hypothesis import settings

# The normal suite runs the same examples every time (CI must not flake); nightly explores anew.
settings.register_profile("default", max_examples=1500, derandomize=True)
settings.register_profile("nightly", max_examples=50_000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))
