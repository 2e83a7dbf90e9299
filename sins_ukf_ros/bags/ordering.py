"""Offline means ordered: a bag's messages merged by header stamp within a bounded window.

A live node takes each message as it arrives; one stamped before the newest IMU reading is applied
late (the estimator restores the state kept before its stamp and runs the readings since again),
one stamped ahead waits as pending. A bag holds every stamp in advance, so ``process_bag`` need
not pay for the receive order: :class:`StampOrder` releases the messages in header-stamp order
wherever a message's stamp is at most ``window_ns`` before its receive time, so a bag whose
messages are only out of receive order (a receiver's fixes logged 0.2 s after their stamp) is
filtered as if they had arrived in order, and costs no replay.

The rule, each message given a sort key:

- an aiding message stamped inside ``[receive - window, receive]`` sorts at its stamp; stamped
  outside it (later than the window: really late; ahead of its receive time; a clock jump) at its
  receive time, so it meets the filter in receive order exactly as a live node's would (applied
  late from the history, pending, or refused as ``too_old`` / ``clock_jump``: :mod:`sins_ukf_core.clock`);
- an IMU reading sorts by the same rule, but never before the IMU reading received before it:
  the readings keep their own receive order, so the clock checks see the IMU's stamps and
  arrival times (``arrival_s``, the bag's log time) as a node does;
- equal keys: the IMU reading first (an aiding message at a reading's own stamp is then applied at
  once, as at the reading), then receive order.

Every key lies in ``[receive - window, receive]``, so once a message received at ``R`` has been
read, no later one can sort before ``R - window``: the messages with smaller keys are released,
and none is held longer than ``window`` of receive time. A message released before one received
earlier is counted as reordered (per topic).
"""

from __future__ import annotations

import heapq
from collections import Counter
from collections.abc import Iterator
from typing import Any


class StampOrder:
    """Messages in, pushed in receive order; out in the module's order (:meth:`push`, :meth:`flush`)."""

    def __init__(self, window_ns: int) -> None:
        if window_ns < 0:
            raise ValueError(f"reorder window {window_ns} ns: must be >= 0")
        self.window_ns = window_ns
        self.reordered: Counter[str] = Counter()
        """Messages released before one received earlier, by topic."""
        self._heap: list[tuple[int, int, int, str, Any]] = []
        self._imu_key: int | None = None
        self._received = 0
        self._released: set[int] = set()
        self._oldest_held = 0
        """The smallest receive index not released yet (all below it are)."""

    def push(self, receive_ns: int, stamp_ns: int, imu: bool, topic: str, item: Any) -> Iterator[Any]:
        """Take one message (receive order), yield those it lets go (sorted order)."""
        key = stamp_ns if receive_ns - self.window_ns <= stamp_ns <= receive_ns else receive_ns
        if imu:
            key = key if self._imu_key is None else max(key, self._imu_key)
            self._imu_key = key
        heapq.heappush(self._heap, (key, 0 if imu else 1, self._received, topic, item))
        self._received += 1
        yield from self._release(receive_ns - self.window_ns)

    def flush(self) -> Iterator[Any]:
        """The messages still held, once the bag has no more."""
        yield from self._release(None)

    def _release(self, below: int | None) -> Iterator[Any]:
        heap = self._heap
        while heap and (below is None or heap[0][0] < below):
            _, _, index, topic, item = heapq.heappop(heap)
            if index > self._oldest_held:
                self.reordered[topic] += 1
            self._released.add(index)
            while self._oldest_held in self._released:
                self._released.remove(self._oldest_held)
                self._oldest_held += 1
            yield item
