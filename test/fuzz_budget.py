"""The normal suite's share of a costly fuzz test's examples (test/conftest.py's profiles).

A test whose examples each build a filter and run it over a drawn sequence, or draw a hundred
floats or more, runs a part of the default profile's examples in the normal suite, whose time the
developers' guide bounds; any other profile (``HYPOTHESIS_PROFILE=nightly``) runs its full count:
the nightly run is where the exploration is."""

from __future__ import annotations

import os

from hypothesis import settings

DEFAULT_EXAMPLES = 1500
"""The default profile's ``max_examples`` (test/conftest.py)."""
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "default")
"""The hypothesis profile this session loads (test/conftest.py)."""


def suite_examples(divisor: int) -> int:
    """``max_examples`` for a costly test: the default profile's divided by ``divisor``, any other
    profile's in full."""
    return max(DEFAULT_EXAMPLES // divisor, 1) if PROFILE == "default" else settings().max_examples
