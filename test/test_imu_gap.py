"""sins_ukf_ros.imu_gap: the estimator node's other threads wait for the end of an IMU batch before
they take the runner lock, and never for a stream that is slow or stopped; the node puts the counts
of those waits on /diagnostics."""

from __future__ import annotations

import threading
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from load_helpers import scaled
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from ros_helpers import domain_id, ros_context, spin_until
from sensor_msgs.msg import Imu

from sins_ukf_ros import conversions as cv
from sins_ukf_ros import imu_gap
from sins_ukf_ros.imu_gap import ImuGap


def test_no_wait_before_any_batch_or_after_the_stream_stopped(monkeypatch):
    """Neither wait waits: each ends well inside MAX_WAIT_S (a wait that waited would last it out,
    no batch ending meanwhile) and none is counted. MAX_WAIT_S 0.2 s, not 10 ms: a loaded machine's
    scheduling delays (25 ms once in CI beside two busy processes) must not decide it."""
    monkeypatch.setattr(imu_gap, "MAX_WAIT_S", 0.2)
    gap = ImuGap()
    start = time.monotonic()
    gap.wait()  # no batch ever: an aiding message before the first Imu message
    before_any_s = time.monotonic() - start
    gap.batch_done()
    time.sleep(2 * imu_gap.MAX_WAIT_S)  # the stream stopped
    start = time.monotonic()
    gap.wait()
    after_the_stream_s = time.monotonic() - start
    assert before_any_s < 0.5 * imu_gap.MAX_WAIT_S and after_the_stream_s < 0.5 * imu_gap.MAX_WAIT_S
    assert (gap.at_once, gap.waits, gap.timeouts) == (0, 0, 0)


def test_a_wait_ends_at_the_next_batch_s_end_not_before(monkeypatch):
    """The batch that ended just before a wait does not end it; the next one does. MAX_WAIT_S 0.5
    s, not 10 ms, and that batch ended in the waiter's thread right before its wait: started from
    here 10 ms after it (a fresh clone's CI beside two busy processes), the wait found the stream
    stopped and went at once. The next batch ends 0.1 s later, once the waiter is in its wait."""
    monkeypatch.setattr(imu_gap, "MAX_WAIT_S", 0.5)
    gap = ImuGap()
    ended, waiting = [], threading.Event()
    started_s, joined_s = scaled(5.0), scaled(2.0)  # the load factor measured now, not in the wait

    def waiter() -> None:
        gap.batch_done()  # a stream running: the last batch just ended (the IMU thread's call)
        waiting.set()
        gap.wait()
        ended.append(time.monotonic())

    thread = threading.Thread(target=waiter)
    thread.start()
    assert waiting.wait(started_s)
    time.sleep(0.1)
    assert not ended  # the batch that ended before the wait does not count
    done_at = time.monotonic()
    gap.batch_done()
    thread.join(joined_s)
    assert ended and ended[0] >= done_at
    assert (gap.waits, gap.timeouts) == (1, 0)


def test_a_wait_gives_up_after_max_wait_s_when_no_batch_ends():
    gap = ImuGap()
    gap.batch_done()
    start = time.monotonic()
    gap.wait()  # the stream stops just now: counted, bounded
    waited = time.monotonic() - start
    # at least MAX_WAIT_S; the upper bound is the condition's wake-up, which a loaded machine delays
    assert imu_gap.MAX_WAIT_S <= waited < imu_gap.MAX_WAIT_S + scaled(0.05)
    assert (gap.waits, gap.timeouts) == (0, 1)


def _running_at(period_s: float) -> ImuGap:
    """A gap whose IMU stream has ended two batches ``period_s`` apart, the second just now."""
    gap = ImuGap()
    gap.batch_done()
    time.sleep(period_s)
    gap.batch_done()
    return gap


def test_work_in_the_young_gap_goes_at_once_several_callbacks_a_batch(monkeypatch):
    """The executor runs its callbacks one at a time: come within GAP_SHARE of the period after a
    batch's end, each goes at once, so several run in one gap (one wait each would cap the aiding at
    the IMU's batch rate: a 200 Hz odometer beside a 125 Hz IMU queued without bound). Slowed down
    (a 0.2 s period, MAX_WAIT_S 1 s) so that a loaded machine's wake-ups do not decide it."""
    monkeypatch.setattr(imu_gap, "MAX_WAIT_S", 1.0)
    gap = _running_at(0.2)
    start = time.monotonic()
    for _ in range(5):
        gap.wait()
    assert time.monotonic() - start < imu_gap.GAP_SHARE * 0.2
    assert (gap.at_once, gap.waits, gap.timeouts) == (5, 0, 0)


def test_work_late_in_the_period_waits_for_the_next_batch(monkeypatch):
    monkeypatch.setattr(imu_gap, "MAX_WAIT_S", 1.0)
    gap = _running_at(0.2)
    time.sleep(0.6 * 0.2)  # past GAP_SHARE of the period: the next Imu message is near
    threading.Timer(0.05, gap.batch_done).start()
    start = time.monotonic()
    gap.wait()
    assert time.monotonic() - start >= 0.04
    assert (gap.at_once, gap.waits, gap.timeouts) == (0, 1, 0)


def test_diagnostics_give_both_counts():
    gap = ImuGap()
    gap.at_once, gap.waits, gap.timeouts = 11, 7, 3
    assert gap.diagnostics() == [("IMU gap: went at once (in the gap)", "11"),
                                 ("IMU gap waits (ended at a batch's end)", "7"),
                                 ("IMU gap waits timed out (after MAX_WAIT_S)", "3")]


@pytest.mark.ros
def test_the_node_publishes_its_gap_counts_on_diagnostics():
    """A 250 Hz IMU stream for 1.5 s, diagnostics every 0.2 s: each report during the stream waits
    for a batch's end (its own wait is in its counts); after the stream, the counts on /diagnostics
    are the gap's own."""
    from sins_ukf_ros.estimator_node import EstimatorNode  # rclpy's world: only in this test
    with ros_context(domain_id()) as (context, executor):
        node = EstimatorNode(context=context, parameter_overrides=[
            Parameter("diagnostics_period_s", value=0.2), Parameter("imu_thread", value=True)])
        peer = rclpy.create_node("peer", context=context)
        diagnostics = []
        peer.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, 10)
        imu_pub = peer.create_publisher(Imu, "imu/data", QoSProfile(depth=50))
        executor.add_node(node)
        executor.add_node(peer)
        assert spin_until(executor, lambda: imu_pub.get_subscription_count() == 1)

        def stream() -> None:
            for k in range(375):
                imu_pub.publish(cv.fill_imu(Imu(), (0.0, 0.0, 9.81), (0.0, 0.0, 0.0),
                                            *cv.nanoseconds_to_stamp(1_700_000_000 * 10**9 + k * 4_000_000),
                                            "imu_link"))
                time.sleep(0.004)
        publisher = threading.Thread(target=stream)
        publisher.start()
        assert spin_until(executor, lambda: not publisher.is_alive(), timeout_s=10.0)
        seen = len(diagnostics)  # two reports after the stream: the second waits for nothing
        assert spin_until(executor, lambda: len(diagnostics) >= seen + 2, timeout_s=3.0)
        values = {kv.key: kv.value for kv in diagnostics[-1].status[0].values}
        gap = node.imu_gap
        assert values["IMU gap: went at once (in the gap)"] == str(gap.at_once)
        assert values["IMU gap waits (ended at a batch's end)"] == str(gap.waits)
        assert values["IMU gap waits timed out (after MAX_WAIT_S)"] == str(gap.timeouts)
        # about seven reports inside the stream, each at once in the gap or after a wait
        assert gap.at_once + gap.waits >= 3, (gap.at_once, gap.waits, gap.timeouts)
