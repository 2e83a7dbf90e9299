"""sins_ukf_ros.imu_gap: the estimator node's other threads wait for the end of an IMU batch before
they take the runner lock, and never for a stream that is slow or stopped."""

from __future__ import annotations

import threading
import time

from sins_ukf_ros import imu_gap
from sins_ukf_ros.imu_gap import ImuGap


def test_no_wait_before_any_batch_or_after_the_stream_stopped():
    gap = ImuGap()
    start = time.monotonic()
    gap.wait()  # no batch ever: an aiding message before the first Imu message
    gap.batch_done()
    time.sleep(2 * imu_gap.MAX_WAIT_S)  # the stream stopped
    gap.wait()
    assert time.monotonic() - start < 2 * imu_gap.MAX_WAIT_S + 0.5 * imu_gap.MAX_WAIT_S
    assert (gap.waits, gap.timeouts) == (0, 0)


def test_a_wait_ends_at_the_next_batch_s_end_not_before():
    gap = ImuGap()
    gap.batch_done()  # a stream running: the last batch just ended
    ended = []

    def waiter() -> None:
        gap.wait()
        ended.append(time.monotonic())

    thread = threading.Thread(target=waiter)
    thread.start()
    time.sleep(0.002)
    assert not ended  # the batch that ended before the wait does not count
    done_at = time.monotonic()
    gap.batch_done()
    thread.join(1.0)
    assert ended and ended[0] >= done_at
    assert (gap.waits, gap.timeouts) == (1, 0)


def test_a_wait_gives_up_after_max_wait_s_when_no_batch_ends():
    gap = ImuGap()
    gap.batch_done()
    start = time.monotonic()
    gap.wait()  # the stream stops just now: counted, bounded
    waited = time.monotonic() - start
    assert imu_gap.MAX_WAIT_S <= waited < imu_gap.MAX_WAIT_S + 0.05
    assert (gap.waits, gap.timeouts) == (0, 1)
