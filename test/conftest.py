"""Shared test settings: hypothesis profiles (HYPOTHESIS_PROFILE=nightly for the long fuzz run)."""

import os

from hypothesis import settings

settings.register_profile("default", max_examples=1500)
settings.register_profile("nightly", max_examples=50_000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))
