"""The main job (``python -m sins_ukf_ros.demo``): lossless and loud. Its bookkeeping without ROS
(:mod:`sins_ukf_ros.demo_checks`: the replay held to its consumers' pace, every shortfall named with
its cause), then the demo itself as a user runs it, beside two busy processes, and failing loudly."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from load_helpers import scaled
from ros_helpers import domain_id

from sins_ukf_ros.demo_checks import FlowControl, PartCounts, shortfalls

ROOT = Path(__file__).resolve().parent.parent


class FakeTime:
    """A clock that a sleep advances."""

    def __init__(self) -> None:
        self.now = 0.0

    def clock(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += seconds


def test_flow_control_holds_the_replay_until_the_consumers_catch_up_and_says_so():
    clock, said = FakeTime(), []
    published, answered = [0], [0]

    def sleep(seconds):  # while the replay waits, the consumers answer one message per 10 ms
        clock.sleep(seconds)
        answered[0] = min(published[0], int(clock.now / 0.01))

    flow = FlowControl(lambda: published[0] - answered[0], 5, stall_s=1.0, announce=said.append,
                       clock=clock.clock, sleep=sleep, poll_s=0.001)
    items = ["imu"] * 20 + ["fix"] + ["imu"] * 5
    for item in flow.items(items, lambda i: i == "imu"):
        if item == "imu":  # never more than max_in_flight before publishing one (aiding is not held)
            assert published[0] - answered[0] <= 5
            published[0] += 1
    assert published[0] == 25
    assert flow.waits > 0 and flow.waited_s > 0 and not flow.gave_up
    assert flow.largest_in_flight == 6  # the one that made it wait
    assert len(said) == 1 and "slows down" in said[0]  # announced once
    line = flow.summary(data_s=3.0, wall_s=6.0)
    assert f"held back {flow.waits} times" in line and "0.50x real time" in line


def test_flow_control_gives_up_on_an_estimator_that_stopped_answering():
    clock, said = FakeTime(), []
    flow = FlowControl(lambda: 50, 5, stall_s=2.0, announce=said.append, clock=clock.clock,
                       sleep=clock.sleep, poll_s=0.01)
    flow.wait()
    assert flow.gave_up and 2.0 < clock.now < 2.1
    flow.wait()  # and does not wait again
    assert clock.now < 2.1
    assert "nothing answered for 2 s" in said[-1]


def test_flow_control_that_never_waited_says_nothing():
    flow = FlowControl(lambda: 0, 5, announce=pytest.fail)
    assert list(flow.items([1, 2, 3], lambda i: True)) == [1, 2, 3]
    assert flow.summary(1.0, 1.0) == ""


def _counts(**changes) -> PartCounts:
    values = dict(published=1000, estimator_received=1000, estimator_published=1000, estimator_rejected=0,
                  odometry_received=1000, truth_received=1000, paired=1000)
    values.update(changes)
    return PartCounts(**values)


def test_nothing_short_nothing_said():
    assert shortfalls(_counts(), 5000) == []


@pytest.mark.parametrize(("changes", "expected"), [
    ({"estimator_received": 900, "estimator_published": 900, "odometry_received": 900, "paired": 900},
     ["100 of 1000 IMU messages never reached the estimator (lost on imu/data: a reliable history of "
      "depth 5000 overflowed"]),
    ({"estimator_rejected": 3, "estimator_published": 997, "odometry_received": 997, "paired": 997,
      "rejected_by_reason": {"stale_stamp": "3"}},
     ["the estimator rejected 3 IMU messages {'stale_stamp': '3'}"]),
    ({"estimator_published": 990, "odometry_received": 990, "paired": 990},
     ["10 IMU messages processed without odometry published"]),
    # held as a suspected clock jump, stepped later: no odometry of their own, not "processed
    # without odometry" (the estimator's failing), only the unpaired IMU messages
    ({"estimator_published": 990, "odometry_received": 990, "paired": 990,
      "estimator_released_after_hold": 10}, ["10 IMU messages have no odometry paired with truth"]),
    ({"odometry_received": 700, "paired": 700},
     ["300 of 1000 odometry messages published never reached the scorer"]),
    ({"truth_received": 600, "paired": 600}, ["400 of 1000 truth messages never reached the scorer"]),
    ({"paired": 990}, ["10 odometry messages have no truth of the same stamp"]),
    ({"estimator_received": None, "estimator_published": None, "estimator_rejected": None},
     ["no /diagnostics came from the estimator"]),
    ({"estimator_exit": -9}, ["the estimator process ended (exit code -9) before the part did"]),
])
def test_each_shortfall_is_named_with_its_count_and_cause(changes, expected):
    problems = shortfalls(_counts(**changes), 5000)
    assert len(problems) == len(expected), problems
    for problem, start in zip(problems, expected, strict=True):
        assert problem.startswith(start), problem


# --- the demo as a user runs it ----------------------------------------------------------------
DOMAIN = domain_id()
BUSY = "while True: pass"


def _demo(*args: str, timeout_s: float) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.run([sys.executable, "-m", "sins_ukf_ros.demo", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout_s)


@contextlib.contextmanager
def busy_processes(count: int = 2) -> Iterator[None]:
    """``count`` processes spinning beside the test (two: the issue's 2-core machine fully taken)."""
    busy = [subprocess.Popen([sys.executable, "-c", BUSY]) for _ in range(count)]
    try:
        yield
    finally:
        for process in busy:
            process.kill()
            process.wait()


@pytest.mark.ros
@pytest.mark.slow
def test_the_demo_succeeds_beside_two_busy_processes():
    # Real time, both parts, 3 s of data each (the aided part's outage 1-2 s, inside it): about 20 s
    # on the quiet machine, the two busy processes taking both cores all the while (6 s of data
    # doubled the suite's busy CPU for nothing a loss at this rate would not show in 3); every IMU
    # message answered and scored, or a non-zero exit saying why.
    with busy_processes():
        done = _demo("--duration", "3", "--outage", "1", "2", timeout_s=scaled(90.0))
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    for part in ("unaided", "aided"):
        assert f"{part}: replay -> estimator:" in done.stdout
    published = [int(line.split("),")[1].split()[0]) for line in done.stdout.splitlines()
                 if "replay -> estimator" in line]
    assert published == [2458, 2458]  # 3 s at 819.2 Hz, the first reading at 0
    for n in published:
        assert f"estimator received {n}, published {n}, rejected 0" in done.stdout
        assert f"scorer received {n} odometry, {n} truth; paired {n}" in done.stdout
    assert "truth inside 3 sigma, % of epochs" in done.stdout  # the summary table


@pytest.mark.ros
@pytest.mark.slow
def test_a_demo_whose_estimator_cannot_start_says_why(tmp_path):
    params = tmp_path / "typo.yaml"
    params.write_text("/**:\n  ros__parameters:\n    acel_noise_std_m_s2: 0.01\n")
    done = _demo("--parts", "unaided", "--params", str(params), timeout_s=scaled(60.0))
    assert done.returncode == 1
    assert "demo: the unaided part failed: the estimator process ended at start-up (exit code" in done.stderr
    assert "acel_noise_std_m_s2" in done.stderr  # the estimator's own message, above the demo's
