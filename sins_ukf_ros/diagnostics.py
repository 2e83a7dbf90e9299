"""The estimator node's diagnostics and log throttling, without ROS: what ``/diagnostics`` says
once a period (:class:`DiagnosticsReport`: the filter's status, with each aiding input's counts
under its topic's name; the node wraps it in a ``diagnostic_msgs/DiagnosticStatus``) and how often
a problem is logged (:class:`Throttle`)."""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable

from sins_ukf_core.calibration import described
from sins_ukf_core.gate import AIDING_REFUSALS
from sins_ukf_core.health import HEALTH_EVENTS

from .aiding_conversions import AIDING_INPUT_REFUSALS
from .runner import EstimatorRunner

AIDING_OUTCOME_LABELS = (
    ("applied", "applied"), ("gated", "gated"),
    ("recovered", "recovered (believed again after gate_recovery_s)"),
    ("applied_late", "late (decided from the history)"),
    ("pending", "waited for the IMU (stamped ahead)"), ("substituted", "covariance substituted"),
    ("aligned", "aligned the heading (the first after initialisation)"),
    ("clock_rebased", "clock re-based (its stamps found offset)"))
"""The core's per-sensor counts an aiding input's status shows (key, what it says)."""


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
    them in a ``diagnostic_msgs/DiagnosticStatus``. Levels: 0 OK, 1 WARN, 2 ERROR, 3 STALE.

    One status, the filter's, which the aiding inputs' counts join as ``<topic>: <key>`` (one
    status per array, as every reader of the node's diagnostics takes them): an input whose
    messages were all refused or gated in the last period makes a running filter's status WARN; one
    that sends nothing changes no level (the node subscribes to ``fix`` whether or not a receiver
    publishes there), its age and counts say so."""

    OK, WARN, ERROR, STALE = 0, 1, 2, 3

    def __init__(self, runner: EstimatorRunner, clock: Callable[[], float] = time.monotonic) -> None:
        self.runner = runner
        self._clock = clock
        self._last_time = clock()
        self._last_received = 0
        self._last_rejected = 0
        self._last_repairs = 0
        self.lost_in_transport = 0
        """IMU messages the middleware reported lost before they reached the node (its message-lost
        QoS event, counted by the node); what the node itself takes it counts in "messages received"."""
        self._last_lost = 0
        self._last_aiding: dict[str, tuple[int, int]] = {}  # per input: received, applied at the last report

    def report(self) -> tuple[int, str, list[tuple[str, str]]]:
        level, message, values = self._filter_report()
        for topic, input_level, input_message, input_values in self._aiding_reports():
            values += [(f"{topic}: {key}", value) for key, value in input_values]
            if input_level == self.WARN and level in (self.OK, self.WARN):
                message = f"{topic}: {input_message}" + ("" if level == self.OK else f"; {message}")
                level = self.WARN
        return level, message, values

    def _filter_report(self) -> tuple[int, str, list[tuple[str, str]]]:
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
        new_lost, self._last_lost = self.lost_in_transport - self._last_lost, self.lost_in_transport
        self._last_time, self._last_received = now, received
        self._last_rejected, self._last_repairs = rejected, repairs
        events, late = r.event_counts(), r.estimator.catch_up_counts
        values = [
            ("input rate (Hz)", f"{rate:.1f}"),
            ("messages received", str(received)),
            ("messages processed", str(r.counters["processed"])),
            ("odometry published", str(r.counters["published"])),
            ("messages rejected", str(rejected)),
            ("messages lost in transport (middleware-reported)", str(self.lost_in_transport)),
        ]
        values += [(f"rejected: {reason}", str(count)) for reason, count in rejections.items()]
        values += [
            ("saturated readings", str(events["saturated"])),
            ("sub-stepped intervals", str(events["sub_stepped"])),
            ("reinitialisations", str(events["reinitialised"])),
            ("levelled in motion", str(events["levelled_in_motion"])),
            ("levelling restarted after a gap", str(events["levelling_restarted"])),
            ("levelling windows refused (no gravity read)", str(events["levelling_refused"])),
            ("clock re-basings", str(events["clock_rebased"])),
            ("missed readings", str(events["missed_readings"])),
            ("held (suspected clock jump)", str(r.estimator.held_readings)),
            ("stepped after a hold (no odometry of their own)", str(r.counters["released_after_hold"])),
            ("covariance repairs", str(repairs)),
            ("late catch-ups (forked, merged, completed, abandoned)",
             ", ".join(str(late[event]) for event in ("forked", "merged", "completed", "abandoned"))),
            ("non-finite outputs", str(r.counters["non_finite_output"])),
            ("resets", str(r.counters["resets"])),
            ("median step time (ms)", f"{1e3 * r.median_step_time_s():.3f}"),
            ("initialised", str(r.estimator.initialised).lower()),
            ("states", str(r.estimator.filter_states)),
            ("imu_role", r.estimator.imu_role),
            ("filter step", f"{r.estimator.step_backend} ({r.estimator.step_backend_reason})"),
            ("imu frame_id", r.frame_id or ""),
            ("imu frame re-latched", str(r.counters["imu_frame_relatched"])),
            ("pending reset for", ", ".join(sorted(r.deferred))),
        ]
        values += _health_values(r.estimator)
        e = r.estimator
        values += [(f"calibration: {name}", text) for name, text in described(e.calibration_estimates())]
        level, message = self._filter_level(received, rate, new_rejected, new_repairs, new_lost)
        return level, message, values

    def _filter_level(self, received: int, rate: float, new_rejected: int, new_repairs: int,
                      new_lost: int) -> tuple[int, str]:
        """The filter status's level and message from this period's counts."""
        e = self.runner.estimator
        if received == 0:
            return self.STALE, "no IMU messages yet"
        if rate == 0.0:
            return self.STALE, "no IMU messages in the last period"
        if not e.initialised:
            return self.WARN, "not initialised"
        problems = []
        if e.health != "consistent":
            problems.append(f"filter {e.health.replace('_', ' ')} (health monitor)")
        if new_rejected:
            problems.append(f"{new_rejected} message(s) rejected in the last period")
        if new_repairs:
            problems.append(f"{new_repairs} covariance repair(s) in the last period")
        if new_lost:
            problems.append(f"{new_lost} message(s) lost in transport in the last period")
        if problems:
            return self.WARN, "; ".join(problems)
        return self.OK, "running"

    def _aiding_reports(self) -> list[tuple[str, int, str, list[tuple[str, str]]]]:
        """Each input instance the node takes (on by its parameters) as (its topic or label, its level,
        message and key/values), for :meth:`report` to join: messages received, what the filter
        did with them (applied, gated, recovered, decided late, waited, covariance substituted), each
        refusal by reason (before the core, then the core's), the last innovation's normalised size
        (about 1 when sensor and filter agree) and the age of the last message (how far its stamp is
        behind the newest IMU reading's, s: a sensor that stopped grows old)."""
        r = self.runner
        reports = []
        for kind, instance in r.input_instances().items():
            if not instance.enabled:
                continue
            sensor = instance.sensor
            node, core = r.aiding_counters[kind], r.estimator.aiding_counters[sensor]
            received, applied = node["received"], core["applied"] + core["recovered"] + core["aligned"]
            innovation, age = r.estimator.last_innovation.get(sensor), r.aiding_age_s(kind)
            values = [("messages received", str(received))]
            values += [(label, str(core[key])) for key, label in AIDING_OUTCOME_LABELS]
            values += [(f"refused: {reason}", str(node[reason]))
                       for reason in (*AIDING_INPUT_REFUSALS, *instance.kind.refusals)]
            values += [(f"refused: {reason}", str(core[reason])) for reason in AIDING_REFUSALS]
            values += [("last normalised innovation", "" if innovation is None else f"{innovation:.3f}"),
                       ("age of the last message (s)", "" if age is None else f"{age:.3f}"),
                       ("frame_id", r.aiding_frame_ids.get(kind, ""))]
            last_received, last_applied = self._last_aiding.get(kind, (0, 0))
            self._last_aiding[kind] = received, applied
            if received == 0:
                level, message = self.STALE, "no messages yet"
            elif received == last_received:
                level, message = self.STALE, "no messages in the last period"
            elif applied == last_applied:
                level, message = self.WARN, "none applied in the last period (see refused and gated)"
            else:
                level, message = self.OK, "fused"
            reports.append((instance.display(), level, message, values))
        return reports


def _health_values(estimator) -> list[tuple[str, str]]:
    """The health monitor's state (``consistent`` or ``in_doubt``) and each of its decisions'
    counts, the covariance ceilings' included (:mod:`sins_ukf_core.health`), as ``health: <event>``."""
    counts = estimator.health_counters
    return [("health", estimator.health)] + [(f"health: {event}", str(counts.get(event, 0)))
                                             for event in HEALTH_EVENTS]
