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


# The README's command runs the files on three workers, a file to a worker at a time (--dist
# loadfile), in the queue's order. xdist's default queue puts the files with the most tests first,
# which sent test_ros_install.py (7 tests, two minutes of ROS nodes in real time) to the end: one
# worker ran it for 121 s after the others had finished (2026-12-25, the suite 582 s). The files
# that take longest go first instead (their walls in that run, longest first), each file's order
# kept, the rest after them in the order collected; a stale list costs only the balance. Those
# whose wall is mostly real-time waiting (the ROS tests: test_ros_faults.py 20-100 s for 6 s of
# CPU, by the machine's load) go early too, where their waits leave the cores to the others.
LONGEST_FIRST = ("test_documented_commands.py", "test_ros_install.py", "test_bags.py", "test_health.py",
                 "test_ros_faults.py", "test_stance.py", "test_ros2_cli.py", "test_smoother.py",
                 "test_study.py", "test_compiled.py", "test_fleet.py", "test_fuzz_node.py",
                 "test_mechanization.py", "test_estimator.py", "test_ros_nodes.py")


def pytest_configure(config) -> None:
    if getattr(config.option, "dist", "no") == "loadfile":
        config.option.loadscopereorder = False  # the collection's order below, not by test count


def pytest_collection_modifyitems(config, items) -> None:
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: each file's order kept
