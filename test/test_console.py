"""The estimator node talks (issue 28 item 4): what it says on the console beyond its start-up lines
(sins_ukf_ros.console, without ROS: a fake clock and real messages through the runner), then the
node itself in a private rclpy context: resolved topic names at start-up, the silence warning."""

from __future__ import annotations

import threading

import pytest
from sensor_msgs.msg import Imu

from sins_ukf_core.config import EstimatorConfig
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.console import CHECK_PERIOD_S, INFO, RATE_WINDOW_S, WARNING, ConsoleWatch
from sins_ukf_ros.params import NodeOptions
from sins_ukf_ros.runner import EstimatorRunner

G = 9.81
TOPIC = "/robot/imu_raw"


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class Feed:
    """A runner, a watch on it, and IMU messages at a chosen rate (stamps) checked every
    CHECK_PERIOD_S of the fake wall clock, as the node's timer does."""

    def __init__(self, imu_timeout_s=5.0, tolerance=0.2, status_period_s=0.0, config=None,
                 accel_b=(0.0, 0.0, G)) -> None:
        self.clock = Clock()
        self.runner = EstimatorRunner(config or EstimatorConfig(), NodeOptions())
        self.accel_b = accel_b
        self.watch = ConsoleWatch(self.runner, TOPIC, imu_timeout_s, tolerance, status_period_s, self.clock)
        self.stamp_ns = 1_000 * 10**9
        self.said: list[tuple[float, str, str]] = []

    def run(self, seconds: float, rate_hz: float | None) -> list[tuple[str, str]]:
        """``seconds`` of wall time, messages at ``rate_hz`` (None: none), a check every period;
        returns what was said in them."""
        start = len(self.said)
        for _ in range(round(seconds / CHECK_PERIOD_S)):
            if rate_hz:
                for _ in range(round(rate_hz * CHECK_PERIOD_S)):
                    self.stamp_ns += round(1e9 / rate_hz)
                    msg = cv.fill_imu(Imu(), self.accel_b, (0.0, 0.0, 0.0),
                                      *cv.nanoseconds_to_stamp(self.stamp_ns), "imu_link")
                    self.runner.process(msg)
            self.clock.now += CHECK_PERIOD_S
            self.said += [(self.clock.now, level, text) for level, text in self.watch.check()]
        return [(level, text) for _, level, text in self.said[start:]]


def test_no_imu_at_start_up_is_a_warning_naming_the_topic_repeated_at_doubling_intervals():
    feed = Feed(imu_timeout_s=5.0)
    assert feed.run(4.5, None) == []
    said = feed.run(0.5, None)
    assert len(said) == 1 and said[0][0] == WARNING
    assert said[0][1].startswith(f"no IMU message on {TOPIC} in 5.0 s since start-up")
    assert "-r imu/data:=" in said[0][1]
    assert feed.run(9.5, None) == []  # the next one 10 s later, then 20 s
    assert [text[:40] for _, text in feed.run(0.5, None)] == [f"no IMU message on {TOPIC} in 15.0 s"[:40]]
    assert feed.run(19.5, None) == []
    assert len(feed.run(0.5, None)) == 1
    said = feed.run(0.5, 100.0)  # messages at last
    assert said == [(INFO, f"IMU messages on {TOPIC} again")]


def test_a_stream_that_stops_is_a_warning_and_zero_timeout_says_nothing():
    feed = Feed(imu_timeout_s=2.0)
    assert not [s for s in feed.run(6.0, 100.0) if s[0] == WARNING]
    said = feed.run(2.0, None)
    assert said == [(WARNING, f"no IMU message on {TOPIC} for 2.0 s (after 600 received): no odometry "
                              "either")]
    quiet = Feed(imu_timeout_s=0.0)
    assert quiet.run(30.0, None) == []


def test_the_imu_rate_falling_or_jumping_is_one_warning_each():
    feed = Feed(tolerance=0.2)
    assert feed.run(3 * RATE_WINDOW_S, 200.0) == []
    assert feed.watch.rate_hz == pytest.approx(200.0)
    assert feed.run(3 * RATE_WINDOW_S, 180.0) == []  # 10 %: within the tolerance
    # one warning each, though a window straddles each change
    said = feed.run(3 * RATE_WINDOW_S, 100.0)
    assert said == [(WARNING, f"IMU rate on {TOPIC} fell from 200.0 Hz to 100.0 Hz (from the stamps, "
                              "over 2 s)")]
    said = feed.run(3 * RATE_WINDOW_S, 400.0)
    assert said == [(WARNING, f"IMU rate on {TOPIC} jumped from 100.0 Hz to 400.0 Hz (from the stamps, "
                              "over 2 s)")]


def test_the_rate_comes_from_the_stamps_not_the_arrival():
    # The node catching up in bursts: 2 s of readings at the sensor's 5 ms spacing arriving at once,
    # then 2 s of wall time with none: arrival rates of 800 and 0 Hz, the stamps say 200 Hz throughout.
    burst = Feed(tolerance=0.2, imu_timeout_s=0.0)
    burst.run(2 * RATE_WINDOW_S, 200.0)
    said = []
    for _ in range(3):
        for _ in range(400):
            burst.stamp_ns += 5_000_000
            burst.runner.process(cv.fill_imu(Imu(), (0.0, 0.0, G), (0.0, 0.0, 0.0),
                                             *cv.nanoseconds_to_stamp(burst.stamp_ns), "imu_link"))
        for _ in range(4):
            burst.clock.now += CHECK_PERIOD_S
            said += burst.watch.check()
    assert said == []
    assert burst.watch.rate_hz == pytest.approx(200.0)


def test_each_health_decision_and_gap_reinitialisation_is_said():
    feed = Feed()
    feed.run(1.0, 100.0)
    monitor = feed.runner.estimator.gate.health
    monitor.counters["inconsistent"] += 1
    monitor.counters["inflated"] += 2
    said = feed.run(CHECK_PERIOD_S, 100.0)
    assert (WARNING, "health monitor: the filter is inconsistent with its aiding (1 time(s))") in said
    assert (WARNING, "health monitor: covariance inflated to bounded priors (2 time(s))") in said
    monitor.counters["consistent_again"] += 1
    said = feed.run(CHECK_PERIOD_S, 100.0)
    assert said == [(INFO, "health monitor: the filter is consistent again (1 time(s))")]
    feed.stamp_ns += 3 * 10**9  # a 3 s gap, beyond max_gap_s (1 s): re-initialised at the next message
    said = feed.run(CHECK_PERIOD_S, 100.0)
    assert any(level == WARNING and text.startswith("re-initialised across a gap") for level, text in said)
    assert feed.run(1.0, 100.0) == []  # each decision once


@pytest.mark.parametrize(("accel_b", "said_once"), [
    ((0.0, 0.0, 1.0), "static levelling refused"),
    ((0.0, 0.0, G - 0.5), "static levelling: the IMU was not still"),
    ((0.0, 0.0, G), None)])
def test_a_levelling_window_that_was_not_still_or_no_gravity_is_said_once(accel_b, said_once):
    """An accelerometer that reads in g (|f| 1 against 9.8 m/s^2) is refused at every window,
    counted ``levelling_refused``, never initialised, said once; one 0.5 m/s^2 off gravity (a push
    while it levels, or its bias) levels with its tilt's std widened, counted
    ``levelled_in_motion``, said once; a still IMU in m/s^2 says nothing."""
    feed = Feed(config=EstimatorConfig(init_mode="static_levelling", levelling_samples=20), accel_b=accel_b)
    said = feed.run(2.0, 100.0)
    warned = [text for level, text in said if level == WARNING and text.startswith("static levelling")]
    counters = feed.runner.estimator.counters
    assert [text.split(":")[0] for text in warned] == ([said_once.split(":")[0]] if said_once else []), said
    assert all("not in m/s^2" in text for text in warned)
    if said_once == "static levelling refused":
        # 200 readings, 20 a window: every window refused, nothing published
        assert not feed.runner.estimator.initialised and counters["levelling_refused"] == 10
        assert feed.runner.counters["published"] == 0 and "in g?" in warned[0]
    else:
        assert feed.runner.estimator.initialised and counters["levelling_refused"] == 0
        assert counters["levelled_in_motion"] == len(warned)


def test_the_status_line_every_period_and_never_at_zero():
    feed = Feed(status_period_s=4.0)
    said = feed.run(8.0, 100.0)
    status = [text for level, text in said if text.startswith("status:")]
    assert len(status) == 2
    assert status[-1].startswith(f"status: {TOPIC} 100.0 Hz, 800 received (+400), 0 rejected (+0), 800 "
                                 "odometry published; health consistent; 1-sigma position [")
    assert "] m, roll/pitch/yaw [" in status[-1]
    silent = Feed(status_period_s=0.0)
    assert not [text for _, text in silent.run(30.0, 100.0) if text.startswith("status:")]


# --- the node --------------------------------------------------------------------------------------
@pytest.mark.ros
def test_the_node_names_its_resolved_topics_and_warns_when_no_imu_comes(monkeypatch):
    from ros_helpers import domain_id, ros_context, spin_until

    from sins_ukf_ros import estimator_node

    lines: list[tuple[str, str]] = []
    lock = threading.Lock()

    class Recorder:
        """The node's logger, kept (rclpy's own goes to the console, not to a test)."""

        def __init__(self, logger):
            self._logger = logger

        def info(self, text, **kwargs):
            with lock:
                lines.append(("info", text))

        def warning(self, text, **kwargs):
            with lock:
                lines.append(("warning", text))

        def __getattr__(self, name):
            return getattr(self._logger, name)

    monkeypatch.setattr(estimator_node.EstimatorNode, "get_logger",
                        lambda self: Recorder(estimator_node.Node.get_logger(self)))
    with ros_context(domain_id()) as (context, executor):
        node = estimator_node.EstimatorNode(context=context, namespace="robot", cli_args=[
            "--ros-args", "-r", "imu/data:=/robot/imu_raw", "-p", "imu_timeout_s:=1.0",
            "-p", "status_period_s:=1.0"])
        executor.add_node(node)
        assert spin_until(executor, lambda: any(t.startswith("status:") for _, t in lines)
                          and any(level == "warning" for level, _ in lines), timeout_s=10.0)
    start = [text for level, text in lines if text.startswith("subscribes to ")]
    assert start == ["subscribes to /robot/imu_raw, /robot/fix, /robot/set_pose; publishes "
                     "/robot/odometry/filtered, /diagnostics; service /robot/reset"]
    first = next(text for level, text in lines if "states, imu_role" in text)
    assert "/robot/imu_raw QoS sensor_data" in first and "/robot/odometry/filtered in odom" in first
    warnings = [text for level, text in lines if level == "warning"]
    assert warnings[0].startswith("no IMU message on /robot/imu_raw in 1.")
