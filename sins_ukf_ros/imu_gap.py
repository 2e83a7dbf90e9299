"""The gap after an IMU batch: where the estimator node's other work under the runner lock goes.

An aiding message (a GNSS fix, wheel odometry) or a diagnostics report takes the lock the IMU
thread steps under for 0.25-0.7 ms (21 states, 819.2 Hz, this 2-core machine). Taken whenever the
executor's thread gets to it, it begins at a random moment of the IMU period and an Imu message
arriving meanwhile waits for all of it: with fixes at 10 Hz and wheel odometry at 50 Hz, 2-3 % of
the Imu messages waited, enough to set the p99 (``bench/latency_probe.py``: of the messages over
2 ms, 60 % overlapped such work). Begun just after the IMU thread has published a batch's odometry
(and run its catch-up), the same work falls in the idle part of the period (0.6-0.8 ms of 1.22 at
819.2 Hz), before the next Imu message arrives: the IMU thread signals the end of each batch
(:meth:`ImuGap.batch_done`), the other threads wait for the next such end (:meth:`ImuGap.wait`)
before they take the lock. A thread that comes while the gap is young (within ``GAP_SHARE`` of the
period since the last batch's end) goes at once: otherwise each callback of the executor, which
runs them one at a time, would wait for a batch of its own, and aiding faster than the IMU's batches
(a 200 Hz odometer beside a 125 Hz IMU) would queue without bound and be overwritten unseen. A
stream slower than ``1 / MAX_WAIT_S`` (or none) is not waited for: its period has room, and an
aiding message must not wait for an IMU stream that stopped.
"""

from __future__ import annotations

import threading
import time

MAX_WAIT_S = 0.01
"""Longest wait for a batch's end, s; also how recent the last one must be for a wait at all: an
IMU stream below 100 Hz leaves 10 ms periods, in which a collision is rare and waiting would
delay the aiding for little."""


GAP_SHARE = 0.25
"""The part of the period after a batch's end in which other work starts at once: the idle part is
0.6-0.8 ms of 1.22 at 819.2 Hz (21 states) and such work takes 0.25-0.7 ms, so begun in its first
quarter (0.3 ms) it mostly ends before the next Imu message; at 125 Hz that quarter is 2 ms, room
for several callbacks."""
PERIOD_SMOOTHING = 0.1
"""Weight of each new interval between batch ends in the period's running mean."""


class ImuGap:
    """The ends of the IMU thread's batches, for the threads that share its lock."""

    def __init__(self) -> None:
        self._condition = threading.Condition(threading.Lock())
        self._batches = 0
        self._last_end_s = -float("inf")
        self._period_s: float | None = None
        """Running mean of the intervals between batch ends (those within ``MAX_WAIT_S``), s."""
        self.at_once = 0
        """Threads that came in the young gap and went at once."""
        self.waits = 0
        """Waits that ended at a batch's end (the work then ran in the gap)."""
        self.timeouts = 0
        """Waits that ended at ``MAX_WAIT_S`` without one (the stream stopped meanwhile)."""

    def batch_done(self) -> None:
        """The IMU thread: a batch's odometry is published and its lock released."""
        with self._condition:
            now = time.monotonic()
            interval = now - self._last_end_s
            if interval <= MAX_WAIT_S:
                self._period_s = (interval if self._period_s is None
                                  else self._period_s + PERIOD_SMOOTHING * (interval - self._period_s))
            self._batches += 1
            self._last_end_s = now
            self._condition.notify_all()

    def wait(self) -> None:
        """Another thread, before it takes the lock: at once in the young gap (``GAP_SHARE`` of the
        period since a batch's end), else until the IMU thread's next batch ends, at most
        ``MAX_WAIT_S``; at once when no batch ended within that time (a slow or stopped stream)."""
        with self._condition:
            since = time.monotonic() - self._last_end_s
            if since > MAX_WAIT_S:
                return
            if self._period_s is not None and since <= GAP_SHARE * self._period_s:
                self.at_once += 1
                return
            seen = self._batches
            if self._condition.wait_for(lambda: self._batches != seen, MAX_WAIT_S):
                self.waits += 1
            else:
                self.timeouts += 1

    def diagnostics(self) -> list[tuple[str, str]]:
        """The counts for the node's ``/diagnostics`` (since start-up): how often another thread's
        work went at once in the young gap, how often it waited for a batch's end, and how often
        that wait ran out at ``MAX_WAIT_S`` (10 ms of delay for an aiding message each: an IMU
        stream that stopped, or a batch held up that long)."""
        return [("IMU gap: went at once (in the gap)", str(self.at_once)),
                ("IMU gap waits (ended at a batch's end)", str(self.waits)),
                ("IMU gap waits timed out (after MAX_WAIT_S)", str(self.timeouts))]
