"""The demo's bookkeeping, without ROS: holding the replay to the pace of what consumes it
(:class:`FlowControl`) and saying, when a part falls short, what is short and why (:func:`shortfalls`).

Why flow control: every history along the demo's way (the replay's publishers, the estimator's
``imu/data`` subscription, its ``odometry/filtered`` publisher, the scorer's subscriptions) is
reliable *keep last*: a reader that falls more than its depth behind loses the oldest messages, and a
writer whose unacknowledged messages pass its depth drops them. On a 2-core machine with two busy
processes beside it the estimator and the scorer fell behind real time (measured: 24 577 IMU
messages published in 37.6 s instead of 30, the estimator received 19 280, the scorer 14 473 truth
messages, 13 083 paired). The replay now waits whenever more than ``max_in_flight`` of its IMU
messages (far fewer than any depth) have not come back as odometry, so nothing overflows: the demo
runs slower than real time on such a machine, and says so.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any


class FlowControl:
    """Holds a replay's IMU items back while ``in_flight()`` (IMU messages published and not yet
    answered) exceeds ``max_in_flight``; gives up waiting (and says so) once nothing has been
    answered for ``stall_s`` (an estimator that stopped answering: the part's report then says
    what is short). ``announce`` is called once, the first time it holds the replay back."""

    def __init__(self, in_flight: Callable[[], int], max_in_flight: int, stall_s: float = 10.0,
                 announce: Callable[[str], None] = print, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep, poll_s: float = 0.002) -> None:
        self.in_flight, self.max_in_flight, self.stall_s = in_flight, max_in_flight, stall_s
        self._announce, self._clock, self._sleep, self._poll_s = announce, clock, sleep, poll_s
        self.waits = 0
        """Times the replay was held back."""
        self.waited_s = 0.0
        """Wall time it was held back, s."""
        self.largest_in_flight = 0
        self.gave_up = False

    def items(self, items: Iterable[Any], is_imu: Callable[[Any], bool]) -> Iterator[Any]:
        """``items``, each IMU one (``is_imu``) after :meth:`wait`."""
        for item in items:
            if is_imu(item):
                self.wait()
            yield item

    def wait(self) -> None:
        """Return once at most ``max_in_flight`` messages are in flight (or the wait gave up)."""
        pending = self.in_flight()
        self.largest_in_flight = max(self.largest_in_flight, pending)
        if pending <= self.max_in_flight or self.gave_up:
            return
        if self.waits == 0:
            self._announce(f"demo: the estimator and scorer are more than {self.max_in_flight} IMU messages "
                           "behind the replay (a busy machine): the replay slows down to their pace, so that "
                           "no queue overflows; the part's report says by how much")
        self.waits += 1
        start = last_progress = self._clock()
        while pending > self.max_in_flight:
            self._sleep(self._poll_s)
            now, before, pending = self._clock(), pending, self.in_flight()
            if pending < before:
                last_progress = now
            elif now - last_progress > self.stall_s:
                self.gave_up = True
                self._announce(f"demo: nothing answered for {self.stall_s:g} s with {pending} IMU messages "
                               "in flight: the replay goes on without waiting")
                break
        self.waited_s += self._clock() - start

    def summary(self, data_s: float, wall_s: float) -> str:
        """One line on the pacing, for the part's report (empty if the replay was never held back)."""
        if not self.waits:
            return ""
        speed = data_s / wall_s if wall_s > 0 else 0.0
        return (f"  paced by the estimator and scorer (nothing dropped): the replay held back {self.waits} "
                f"times, {self.waited_s:.1f} s in all, at most {self.largest_in_flight} messages in flight; "
                f"{data_s:.1f} s of data in {wall_s:.1f} s ({speed:.2f}x real time)")


@dataclass
class PartCounts:
    """What one part of the demo sent, answered and paired (IMU messages unless said)."""

    published: int
    """IMU messages the replay published (as many truth messages with them)."""
    estimator_received: int | None
    """What the estimator's last /diagnostics counted (None: no /diagnostics came)."""
    estimator_published: int | None
    estimator_rejected: int | None
    odometry_received: int
    truth_received: int
    paired: int
    estimator_exit: int | None = None
    """The estimator process's exit code if it ended before the part did, else None."""
    rejected_by_reason: dict[str, str] = field(default_factory=dict)
    flow_gave_up: bool = False
    estimator_released_after_hold: int = 0
    """Readings held as a suspected clock jump and stepped later: no odometry of their own."""


def shortfalls(c: PartCounts, queue_depth: int) -> list[str]:
    """Why ``c`` falls short of every IMU message answered and paired with its truth, one cause a
    line, in the order the messages travel (empty: nothing is short)."""
    problems = []
    if c.estimator_exit is not None:
        problems.append(f"the estimator process ended (exit code {c.estimator_exit}) before the part did: "
                        "its own messages above say why")
    if c.estimator_received is None:
        problems.append("no /diagnostics came from the estimator: its counts are unknown")
    else:
        lost = c.published - c.estimator_received
        if lost > 0:
            problems.append(f"{lost} of {c.published} IMU messages never reached the estimator (lost on "
                            f"imu/data: a reliable history of depth {queue_depth} overflowed, or the "
                            "estimator stopped taking them)")
        if c.estimator_rejected:
            problems.append(f"the estimator rejected {c.estimator_rejected} IMU messages "
                            f"{c.rejected_by_reason or ''}".rstrip())
        unanswered = (c.estimator_received - (c.estimator_rejected or 0) - (c.estimator_published or 0)
                      - c.estimator_released_after_hold)
        if unanswered > 0:
            problems.append(f"{unanswered} IMU messages processed without odometry published (not "
                            "initialised yet, or a non-finite solution: see the estimator's counts)")
        if c.estimator_published is not None and c.odometry_received < c.estimator_published:
            problems.append(f"{c.estimator_published - c.odometry_received} of {c.estimator_published} "
                            "odometry messages published never reached the scorer (odometry/filtered's "
                            f"histories, depth {queue_depth}, overflowed)")
    if c.truth_received < c.published:
        problems.append(f"{c.published - c.truth_received} of {c.published} truth messages never reached the "
                        f"scorer (ground_truth/odometry's histories, depth {queue_depth}, overflowed)")
    unpaired = min(c.odometry_received, c.truth_received) - c.paired
    if unpaired > 0:
        problems.append(f"{unpaired} odometry messages have no truth of the same stamp")
    if c.flow_gave_up:
        problems.append("the estimator stopped answering for a while, and the replay went on without waiting")
    if not problems and c.paired < c.published:
        problems.append(f"{c.published - c.paired} IMU messages have no odometry paired with truth")
    return problems
