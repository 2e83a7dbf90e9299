"""The estimator node's diagnostics and log throttling, without ROS: what ``/diagnostics`` says
once a period (:class:`DiagnosticsReport`; the node wraps it in a
``diagnostic_msgs/DiagnosticStatus``) and how often a problem is logged (:class:`Throttle`)."""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable

from .runner import EstimatorRunner


class Throttle:
    """Allow one event per key per ``period_s`` (wall clock by default); counts what it suppressed."""

    def __init__(self, period_s: float, clock: Callable[[], float] = time.monotonic) -> None:
        self.period_s = period_s
        self._clock = clock
        self._last: dict[str, float] = {}
        self.suppressed: Counter[str] = Counter()

    def allow(self, key: str) -> bool:
        now = self._clock()
        last = self._last.get(key)
        if last is not None and now - last < self.period_s:
            self.suppressed[key] += 1
            return False
        self._last[key] = now
        return True

    def take_suppressed(self, key: str) -> int:
        return self.suppressed.pop(key, 0)


class DiagnosticsReport:
    """The 1 Hz diagnostics of the node as plain (level, message, key/values): the node wraps
    them in a ``diagnostic_msgs/DiagnosticStatus``. Levels: 0 OK, 1 WARN, 2 ERROR, 3 STALE."""

    OK, WARN, ERROR, STALE = 0, 1, 2, 3

    def __init__(self, runner: EstimatorRunner, clock: Callable[[], float] = time.monotonic) -> None:
        self.runner = runner
        self._clock = clock
        self._last_time = clock()
        self._last_received = 0
        self._last_rejected = 0
        self._last_repairs = 0

    def report(self) -> tuple[int, str, list[tuple[str, str]]]:
        r = self.runner
        now = self._clock()
        elapsed = max(now - self._last_time, 1e-9)
        received = r.counters["received"]
        rate = (received - self._last_received) / elapsed
        rejections = r.rejection_counts()
        rejected = sum(rejections.values())
        repairs = r.estimator.covariance_repairs
        new_rejected = rejected - self._last_rejected
        new_repairs = repairs - self._last_repairs
        self._last_time, self._last_received = now, received
        self._last_rejected, self._last_repairs = rejected, repairs
        events = r.event_counts()
        values = [
            ("input rate (Hz)", f"{rate:.1f}"),
            ("messages received", str(received)),
            ("messages processed", str(r.counters["processed"])),
            ("odometry published", str(r.counters["published"])),
            ("messages rejected", str(rejected)),
        ]
        values += [(f"rejected: {reason}", str(count)) for reason, count in rejections.items()]
        values += [
            ("saturated readings", str(events["saturated"])),
            ("sub-stepped intervals", str(events["sub_stepped"])),
            ("reinitialisations", str(events["reinitialised"])),
            ("covariance repairs", str(repairs)),
            ("non-finite outputs", str(r.counters["non_finite_output"])),
            ("resets", str(r.counters["resets"])),
            ("median step time (ms)", f"{1e3 * r.median_step_time_s():.3f}"),
            ("initialised", str(r.estimator.initialised).lower()),
            ("states", str(r.estimator.model.states)),
            ("imu_role", r.estimator.model.imu_role),
            ("filter step", f"{r.estimator.step_backend} ({r.estimator.step_backend_reason})"),
            ("imu frame_id", r.frame_id or ""),
            ("pending reset for", ", ".join(sorted(r.deferred))),
        ]
        if received == 0:
            return self.STALE, "no IMU messages yet", values
        if rate == 0.0:
            return self.STALE, "no IMU messages in the last period", values
        if not r.estimator.initialised:
            return self.WARN, "not initialised", values
        problems = []
        if new_rejected:
            problems.append(f"{new_rejected} message(s) rejected")
        if new_repairs:
            problems.append(f"{new_repairs} covariance repair(s)")
        if problems:
            return self.WARN, "; ".join(problems) + " in the last period", values
        return self.OK, "running", values
