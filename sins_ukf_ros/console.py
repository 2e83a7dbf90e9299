"""What the estimator node says on the console beyond its start-up lines, without ROS: the node
calls :meth:`ConsoleWatch.check` from a timer and logs what it returns.

A node whose input is missing, thinning or wrong must say so where a user looks first (the console),
not only on ``/diagnostics``:

- no IMU message within ``imu_timeout_s`` of start-up, or none for that long after some arrived
  (naming the resolved topic, after remapping), repeated at doubling intervals (up to
  :data:`MAX_REPEAT_S`) while it lasts, and once when messages come again;
- the IMU rate, from the messages' stamps (the sensor's own clock: the arrival times of a node that
  catches up in batches would jitter by far more than a real change) over windows of
  :data:`RATE_WINDOW_S`, moving by more than ``imu_rate_tolerance`` (a fraction) from the rate it had,
  in two windows in a row that agree (one may straddle the change):
  a rate that falls (a driver that drops readings, a best-effort link that loses them) or jumps (a
  second publisher on the topic, a driver reconfigured); the new rate is then the reference, so one
  change is one warning;
- each decision of the health monitor (:data:`~sins_ukf_core.health.HEALTH_EVENTS`: inconsistent, its
  covariance inflated, re-initialised by it, consistent again, a covariance ceiling applied) and each
  re-initialisation across a gap, as counted since the last check, a static levelling whose
  window was not still (``levelled_in_motion``, :mod:`sins_ukf_core.levelling`) and one refused
  (``levelling_refused``: no gravity an IMU reads, an error);
- every ``status_period_s`` (0: never) one line: the rate, what was received and rejected, the health,
  and the published covariance's position and attitude standard deviations.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from sins_ukf_core.health import HEALTH_EVENTS
from sins_ukf_core.levelling import GRAVITY_BOUNDS

from . import conversions as cv
from .runner import EstimatorRunner

CHECK_PERIOD_S = 0.5
"""How often the node calls :meth:`ConsoleWatch.check`, s."""
RATE_WINDOW_S = 2.0
"""The wall-clock window the IMU rate is measured over, s (1 600 readings at 819.2 Hz)."""
MAX_REPEAT_S = 300.0
"""The longest interval between two warnings of one silence, s."""

INFO, WARNING = "info", "warning"

_HEALTH_TEXT = {
    "inconsistent": ("warning", "health monitor: the filter is inconsistent with its aiding ({n} "
                     "time(s))"),
    "inflated": ("warning", "health monitor: covariance inflated to bounded priors ({n} time(s))"),
    "reinitialised_by_health": ("warning", "health monitor: the filter diverged and was re-initialised "
                                "from the aiding ({n} time(s))"),
    "consistent_again": ("info", "health monitor: the filter is consistent again ({n} time(s))"),
    "ceiling_applied": ("warning", "covariance ceiling applied: a variance reached its ceiling_* ({n} "
                        "time(s))"),
}
"""What each of the health monitor's decisions says, ``{n}``: how many since the last check."""


class ConsoleWatch:
    """The checks of the module docstring over ``runner``'s counters (``imu_topic``: the resolved
    name, for the messages). Parameters: ``imu_timeout_s`` (0: no silence warnings),
    ``imu_rate_tolerance`` (fraction), ``status_period_s`` (0: no status line)."""

    def __init__(self, runner: EstimatorRunner, imu_topic: str, imu_timeout_s: float,
                 imu_rate_tolerance: float, status_period_s: float,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.runner, self.imu_topic = runner, imu_topic
        self.imu_timeout_s, self.tolerance = imu_timeout_s, imu_rate_tolerance
        self.status_period_s = status_period_s
        self._clock = clock
        now = clock()
        self._last_arrival = now  # start-up counts as the last sign of life
        self._received = 0
        self._next_silence_warning = now + imu_timeout_s
        self._silence_interval = imu_timeout_s
        self._silent = False
        self._window_start: tuple[float, int, int | None, int] | None = None
        self.rate_hz: float | None = None
        """The IMU rate of the last complete window, Hz (None: none measured yet)."""
        self._reference_hz: float | None = None
        self._candidate_hz: float | None = None
        self._events = self._event_counts()
        self._next_status = now + status_period_s
        self._status_received, self._status_rejected = 0, 0

    def check(self) -> list[tuple[str, str]]:
        """What to log now: ``(level, text)`` pairs, level :data:`INFO` or :data:`WARNING`."""
        now = self._clock()
        lines = self._silence(now) + self._rate(now) + self._decisions()
        if self.status_period_s > 0 and now >= self._next_status:
            self._next_status = now + self.status_period_s
            lines.append((INFO, self.status()))
        return lines

    # --- silence ---------------------------------------------------------------------------------
    def _silence(self, now: float) -> list[tuple[str, str]]:
        received = self.runner.counters["received"]
        if received != self._received:
            self._received, self._last_arrival = received, now
            self._silence_interval = self.imu_timeout_s
            self._next_silence_warning = now + self.imu_timeout_s
            if self._silent:
                self._silent = False
                return [(INFO, f"IMU messages on {self.imu_topic} again")]
            return []
        if self.imu_timeout_s <= 0 or now < self._next_silence_warning:
            return []
        self._silent = True
        quiet_s = now - self._last_arrival
        self._silence_interval = min(2 * self._silence_interval, MAX_REPEAT_S)
        self._next_silence_warning = now + self._silence_interval
        if received == 0:
            qos = self.runner.options.qos
            hint = ", and its QoS reliable (this node's qos is reliable)" if qos == "reliable" else ""
            return [(WARNING, f"no IMU message on {self.imu_topic} in {quiet_s:.1f} s since start-up: "
                              "nothing to estimate from. Is the IMU driver publishing there (or remap it: "
                              f"-r imu/data:=<its topic>){hint}?")]
        return [(WARNING, f"no IMU message on {self.imu_topic} for {quiet_s:.1f} s (after {received} "
                          "received): no odometry either")]

    # --- rate ------------------------------------------------------------------------------------
    def _rate(self, now: float) -> list[tuple[str, str]]:
        """The rate over the window just completed, from the stamps; a change beyond the tolerance
        warns once and becomes the reference. Windows across a reset or a re-initialisation are
        skipped (the stamps restart or jump)."""
        r = self.runner
        sample = (now, r.counters["received"], r.last_stamp_ns, self._restarts())
        if self._window_start is None:
            self._window_start = sample
            return []
        start_s, start_received, start_stamp, start_restarts = self._window_start
        if now - start_s < RATE_WINDOW_S:
            return []
        self._window_start = sample
        count = sample[1] - start_received
        if (count < 2 or start_stamp is None or sample[2] is None or sample[3] != start_restarts
                or sample[2] <= start_stamp):
            return []
        rate = self.rate_hz = count / ((sample[2] - start_stamp) * 1e-9)
        reference, candidate = self._reference_hz, self._candidate_hz
        if reference is None:
            self._reference_hz = rate
            return []
        self._candidate_hz = None
        if abs(rate - reference) <= self.tolerance * reference:
            return []
        if candidate is None or abs(rate - candidate) > self.tolerance * candidate:
            self._candidate_hz = rate  # the window may straddle the change: the next one confirms
            return []
        self._reference_hz = rate
        change = "fell" if rate < reference else "jumped"
        return [(WARNING, f"IMU rate on {self.imu_topic} {change} from {reference:.1f} Hz to {rate:.1f} Hz "
                          f"(from the stamps, over {RATE_WINDOW_S:g} s)")]

    def _restarts(self) -> int:
        r = self.runner
        core = r.estimator.counters
        return r.counters["resets"] + core["reinitialised"] + core["clock_rebased"]

    # --- decisions -------------------------------------------------------------------------------
    def _event_counts(self) -> dict[str, int]:
        counts = dict(self.runner.estimator.health_counters)
        core = self.runner.estimator.counters
        starts = ("reinitialised", "levelled_in_motion", "levelling_refused")
        counts |= {key: core[key] for key in starts}
        return {key: int(counts.get(key, 0)) for key in (*HEALTH_EVENTS, *starts)}

    def _decisions(self) -> list[tuple[str, str]]:
        counts, before = self._event_counts(), self._events
        self._events = counts
        lines = []
        for event in HEALTH_EVENTS:
            new = counts[event] - before[event]
            if new > 0:
                level, text = _HEALTH_TEXT[event]
                lines.append((level, text.format(n=new)))
        new = counts["reinitialised"] - before["reinitialised"]
        if new > 0:
            lines.append((WARNING, f"re-initialised across a gap in the IMU stamps longer than max_gap_s "
                                   f"({self.runner.config.max_gap_s:g} s) ({new} time(s))"))
        if counts["levelled_in_motion"] > before["levelled_in_motion"]:
            lines.append((WARNING, "static levelling: the IMU was not still (its mean rate or |f| - g past "
                                   "the noise and the turn-on biases: a turn or a push while it levelled, "
                                   "initial_gyro_bias_std_rad_s too small, or readings not in m/s^2 and "
                                   "rad/s); levelled with its tilt's std widened"))
        if counts["levelling_refused"] and not before["levelling_refused"]:  # once: each window is refused
            low, high = GRAVITY_BOUNDS
            lines.append((WARNING, f"static levelling refused: the IMU's mean |f| is outside "
                                   f"{low:g}-{high:g} g, no gravity an IMU on the Earth reads (an "
                                   "accelerometer not in m/s^2, in g?, a broken one, or a fall); refused at "
                                   "each window (levelling_refused), nothing published, until one is"))
        return lines

    # --- status ----------------------------------------------------------------------------------
    def status(self) -> str:
        """The one-line status: rate, counts (in all and since the last status), health, stds."""
        r = self.runner
        received = r.counters["received"]
        rejected = sum(r.rejection_counts().values())
        new_received, new_rejected = received - self._status_received, rejected - self._status_rejected
        self._status_received, self._status_rejected = received, rejected
        rate = "no rate yet" if self.rate_hz is None else f"{self.rate_hz:.1f} Hz"
        return (f"status: {self.imu_topic} {rate}, {received} received (+{new_received}), {rejected} "
                f"rejected (+{new_rejected}), {r.counters['published']} odometry published; "
                f"{self._filter_status()}")

    def _filter_status(self) -> str:
        e = self.runner.estimator
        if not e.initialised:
            return "not initialised"
        try:
            covariance = np.asarray(cv.odometry_fields(e.solution(), "enu").pose_covariance).reshape(6, 6)
        except ValueError:  # a solution that is not finite: counted where it is published
            return f"health {e.health}, covariance not finite"
        std = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
        position = ", ".join(f"{s:.3g}" for s in std[:3])
        attitude = ", ".join(f"{math.degrees(s):.3g}" for s in std[3:])
        return f"health {e.health}; 1-sigma position [{position}] m, roll/pitch/yaw [{attitude}] deg"
