"""Offline means ordered: a bag's messages merged by header stamp within a bounded window.

A live node takes each message as it arrives; one stamped before the newest IMU reading is applied
late (the estimator restores the state kept before its stamp and runs the readings since again),
one stamped ahead waits as pending. A bag holds every stamp in advance, so ``process_bag`` need
not pay for the receive order: :class:`StampOrder` releases the messages in header-stamp order
wherever a message's stamp is at most ``window_ns`` before its receive time, so a bag whose
messages are only out of receive order (a receiver's fixes logged 0.2 s after their stamp) is
filtered as if they had arrived in order, and costs no replay.

The rule, each message given a sort key:

- a message stamped inside ``[receive - window, receive]`` sorts at its stamp, and its topic's
  latency (receive time less stamp) is noted; one stamped outside it (later than the window:
  really late; ahead of its receive time; a clock jump) sorts at its receive time less its
  topic's last latency (0 before any): where it would have been had it come with its topic's
  usual latency. So it meets the filter as a live node's would, relative to its own topic: still
  late by what it lost beyond the usual (applied late from the history, counted as replayed), or
  refused as ``too_old`` / ``clock_jump`` (:mod:`sins_ukf_core.clock`), whose re-basing learns a
  clock step's offset against the lag the source's stamps had before it: at its receive time
  instead, a fix source 0.25 s late stepping by 5 s was re-based 0.25 s wrong and its fixes gated
  after it (measured on a simulated bag, 53 of 100 gated);
- but never before the message of its own topic received before it: each topic keeps its own
  receive order, as a node's subscription delivers it. So the clock checks see the IMU's stamps
  and arrival times (``arrival_s``, the bag's log time) as a node does, and a source whose clock
  steps (stamps seconds off, kept in receive order by the rule above) is not interleaved with
  its own messages from before or after the step (measured on a simulated bag whose fixes' clock
  is 5 s off for 3 s: without this, 6 ``clock_jump`` refusals instead of a node's 4);
- equal keys: the IMU reading first (an aiding message at a reading's own stamp is then applied at
  once, as at the reading), then receive order.

Every key lies in ``[receive - window, receive]`` (the topic's previous key is at most its own
receive time, earlier than this one's), so once a message received at ``R`` has been
read, no later one can sort before ``R - window``: the messages with smaller keys are released,
and none is held longer than ``window`` of receive time. A message released before one received
earlier is counted as reordered (per topic).
"""

from __future__ import annotations

import heapq
from collections import Counter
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
        self._latency: dict[str, int] = {}
        """Each topic's last latency inside the window (receive time less stamp), ns."""
        self._last_key: dict[str, int] = {}
        """Each topic's last key: none of its messages sorts before the one received before it."""
        self._received = 0
        self._released: set[int] = set()
        self._oldest_held = 0
        """The smallest receive index not released yet (all below it are)."""

    def push(self, receive_ns: int, stamp_ns: int, imu: bool, topic: str, item: Any) -> list[Any]:
        """Take one message (receive order); those it lets go (sorted order): a list, not a
        generator, as most pushes let go one message or none (a generator a message cost more)."""
        if receive_ns - self.window_ns <= stamp_ns <= receive_ns:
            key = stamp_ns
            self._latency[topic] = receive_ns - stamp_ns
        else:
            key = receive_ns - self._latency.get(topic, 0)
        key = self._last_key[topic] = max(key, self._last_key.get(topic, key))
        heapq.heappush(self._heap, (key, 0 if imu else 1, self._received, topic, item))
        self._received += 1
        return self._release(receive_ns - self.window_ns)

    def flush(self) -> list[Any]:
        """The messages still held, once the bag has no more."""
        return self._release(None)

    def _release(self, below: int | None) -> list[Any]:
        heap, released = self._heap, []
        while heap and (below is None or heap[0][0] < below):
            _, _, index, topic, item = heapq.heappop(heap)
            if index > self._oldest_held:
                self.reordered[topic] += 1
            self._released.add(index)
            while self._oldest_held in self._released:
                self._released.remove(self._oldest_held)
                self._oldest_held += 1
            released.append(item)
        return released
