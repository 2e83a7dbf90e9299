"""Time as a sensor: the IMU's and the aiding sources' stamps checked against the filter's timeline.

A stamp is a measurement of when, and a clock can jump: an NTP step, a driver that stamps one
message wrong, two recordings played one after the other. :class:`ClockWatch` is the part of
:class:`~sins_ukf_core.estimator.Estimator` that decides what a stamp off the timeline means (a base
class, for the one job; the attributes are the estimator's).

**IMU readings.** A reading stamped more than ``clock_jump_s`` ahead of the newest one, or more
than ``clock_jump_s`` behind it, is *held* as a suspected clock jump: not applied, nothing changed.
The next ``clock_confirm_readings`` readings decide:

- they continue the old timeline (each stamped up to ``clock_jump_s`` after the newest): they are
  stepped as they come, and once there are ``clock_confirm_readings`` of them the held one is
  refused as ``clock_jump`` (counted; nothing lost but the outlier, and the state is what it would
  have been without it, to the bit);
- they continue the held one's timeline: the jump stays, and is one of two things.
  A *clock step* is re-based (``clock_rebased``, an event): the state (x, P) is kept, the filter's
  time is moved to the new clock so that the held reading's interval is one nominal period (nothing
  is propagated over the jump), the stamps the filter keeps move with it (the observations waiting
  for the IMU, the gate's, the readings' own aiding schedule, static levelling's start), the
  history of past readings is forgotten (a late observation from before the step is refused as
  too_old), then the held readings are stepped. A *true gap* (nothing arrived for that long; the
  vehicle may have moved) is stepped as any gap is: sub-stepped, or re-initialised beyond
  ``max_gap_s`` (``reinitialised``).
- a reading off both timelines refuses the held ones (``clock_jump``) and is held in their place,
  so no sequence of stamps can hold the filter for good.

Stamps alone cannot tell a forward clock step from a true gap; the receive clock can
(``arrival_s`` of :meth:`Estimator.step`: a monotonic clock, the node's receive time or a bag's log
time). With it, a forward jump across which the arrival clock advanced more than half of the jump
(or of ``max_gap_s``, whichever is less) is a true gap, stepped at once (a clock step's readings
arrive one period apart, a gap's a jump apart: half is the midpoint); one across which it did not is
held, and re-based if it stays; unless the stamps have been running more than twice as fast as
the arrivals (a burst, a recording played fast, where a true gap arrives too soon to show): a gap
then, as without arrival times. Without them a forward jump that stays is a gap (so a stamp-only
caller keeps the filter's former gap behaviour), and a backward one that stays is a clock step, with
or without it (time does not go back). A stamp behind the newest by at most ``clock_jump_s`` is
refused as ``stale_stamp``, as before: a message out of order, or a small backward step that heals
itself within ``clock_jump_s``. ``clock_jump_s`` defaults to ``max_gap_s``'s default (1 s): every
interval the filter stepped across before it still steps across at once; a jump shorter than it is
taken as a short gap, and the readings after an outlier that close ahead are ``stale_stamp`` until
the stamps pass it, as before (at most ``clock_jump_s`` of them).

**Aiding sources.** An observation whose stamp is far off the IMU's timeline (ahead by more than
the wait, ``max(history_s, max_gap_s)``, plus ``clock_jump_s``; behind by more than ``history_s``
plus ``clock_jump_s``, so that an honest late fix, up to ``history_s`` old, is never taken for a
jump) is refused as ``clock_jump``, counted per sensor, and its offset from the IMU's newest stamp
noted. ``clock_confirm_readings`` such observations in a row whose offsets agree to within
``clock_jump_s`` re-base that source (``clock_rebased`` per sensor): the offset learnt, less the lag
its stamps had before, is subtracted from its stamps from then on (the last of them is applied so);
a source whose clock comes back re-bases again. An observation back on the timeline forgets the
offsets noted.

**Missed readings.** The IMU's nominal period is its sample clock's, from the stamps
(:class:`ImuPeriod`); an interval of ``k`` periods (rounded) between two readings on the timeline
holds ``k - 1`` missing ones, less those that arrived and were refused (counted by their reason),
counted as ``missed_readings``: a transport drop (a queue that sheds a flood) shows there. A gap
beyond ``max_gap_s`` counts its readings too (and re-initialises); a clock step counts none.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from .measurements import Observation
from .results import StepResult


class Held(NamedTuple):
    """A reading held as a suspected clock jump: ``step``'s arguments, checked."""

    t: float
    accel_b: np.ndarray
    gyro_b: np.ndarray
    y: np.ndarray
    magnitude: float
    r: np.ndarray | None
    arrival_s: float | None


class ImuPeriod:
    """The IMU's nominal period, s (None until ``WINDOW`` intervals were seen), estimated again
    after each ``WINDOW`` intervals (a fraction of a microsecond a reading). The first time it is
    the window's median (the readings missing in the window are counted then); after that, the
    stamps' span since then over the periods it holds (each interval rounded to whole periods,
    missing readings included): the sample clock's own period, jitter averaged over the whole
    span, unmoved by drops however many (a flood the transport sheds leaves few intervals of one
    period), exact enough for a run of many missing readings. A window with no interval of about
    one period is a new rate (its median, a new span); so is a gap or a clock step (a new span)."""

    WINDOW = 31

    def __init__(self) -> None:
        self.period_s: float | None = None
        self.intervals: list[float] = []
        self.missing_above_s = math.inf
        """1.5 periods: an interval longer holds missing readings."""
        self.refused_inside = 0
        """Readings refused since the last one stepped, stamped inside the interval it ends."""
        self.refused_before = 0
        """Readings refused inside the intervals before the first estimate."""
        self.span_start_s: float | None = None
        self.spanned = 0
        """Periods since ``span_start_s`` (s)."""

    def estimate(self, t: float) -> int:
        """The period from the intervals noted up to the reading at ``t`` (s); the readings missing
        in them if it is the first estimate (none were counted yet)."""
        intervals, period = self.intervals, self.period_s
        if period is None or min(intervals) > self.missing_above_s or self.span_start_s is None:
            if period is None or min(intervals) > self.missing_above_s:
                self.period_s = statistics.median(intervals)
            self.span_start_s, self.spanned = t, 0
        elif t > self.span_start_s and self.spanned > 0:
            self.period_s = (t - self.span_start_s) / self.spanned
        self.missing_above_s = 1.5 * self.period_s
        missed = 0
        if period is None:
            spans = sum(int(dt / self.period_s + 0.5) - 1 for dt in intervals if dt > self.missing_above_s)
            missed = max(0, spans - self.refused_before)
        intervals.clear()
        return missed

    def missed(self, dt: float) -> int:
        """The readings missing in an interval of ``dt`` (s), longer than ``missing_above_s``, that
        ends at a reading stepped (those refused inside it, which came, not counted)."""
        refused, self.refused_inside = self.refused_inside, 0
        assert self.period_s is not None
        periods = int(dt / self.period_s + 0.5)
        self.spanned += periods
        return max(0, periods - 1 - refused)


@dataclass
class SourceClock:
    """One aiding source's clock against the IMU's: the offset subtracted from its stamps (s), the
    lag of its last stamp on the timeline behind the IMU's newest (s), and the offsets of the
    observations off the timeline since."""

    offset_s: float = 0.0
    lag_s: float = 0.0
    off: list[float] = field(default_factory=list)


_HELD = StepResult("held")


class ClockWatch:
    """The stamps' checks (the module docstring); the attributes are the estimator's."""

    def _reset_clock(self) -> None:
        self._held: list[Held] = []
        self._old_votes = 0
        self._arrival_s: float | None = None
        # (stamp, arrival) of two readings up to ImuPeriod.WINDOW apart (the first with an arrival
        # time, then every WINDOW-th)
        self._paces: tuple[tuple[float, float] | None, tuple[float, float] | None] = (None, None)
        self.imu_period = ImuPeriod()
        self.source_clocks: dict[str, SourceClock] = {}

    @property
    def held_readings(self) -> int:
        """Readings held as a suspected clock jump, waiting for the next ones to decide."""
        return len(self._held)

    def _on_timeline(self, t: float, arrival_s: float | None) -> None:
        """A reading stamped ``t`` (s) reaches the timeline: its arrival kept (and every
        ``ImuPeriod.WINDOW`` readings as the pace's reference), the interval noted, the readings
        missing in it counted (a gap's too: it is taken to be one). Every reading passes here: a
        few comparisons."""
        self._arrival_s = arrival_s
        if arrival_s is not None and self._paces[1] is None:
            self._paces = None, (t, arrival_s)
        last, period = self.t, self.imu_period
        if last is None:
            return
        if t - last > period.missing_above_s:
            self.counters["missed_readings"] += period.missed(t - last)
            if t - last > self.config.max_gap_s:
                period.span_start_s = None  # a gap: the sample clock may have started again
        else:
            period.spanned += 1
            if period.refused_inside:
                if period.period_s is None:
                    period.refused_before += period.refused_inside
                period.refused_inside = 0
        intervals = period.intervals
        intervals.append(t - last)
        if len(intervals) == ImuPeriod.WINDOW:
            missed = period.estimate(t)
            if missed:
                self.counters["missed_readings"] += missed
            self._paces = self._paces[1], (None if arrival_s is None else (t, arrival_s))

    def _refused_on_timeline(self, t: float) -> None:
        """A reading stamped ``t`` (s) was refused for itself: it came, so is not missed."""
        if self.t is not None and 0.0 < t - self.t <= self.config.clock_jump_s:
            self.imu_period.refused_inside += 1

    def _off_timeline(self, reading: Held) -> StepResult:
        """A reading not ahead of the newest by up to ``clock_jump_s``, or any while one is held
        (the module docstring)."""
        jump = self.config.clock_jump_s
        if not self._held:
            dt = reading.t - self.t
            if -jump <= dt <= 0.0:  # out of order, or a small step back that heals within clock_jump_s
                return self._reject("stale_stamp" if dt < 0.0 else "duplicate_stamp")
            if self._true_gap(dt, reading.arrival_s):
                return self._step_on_timeline(*reading)
            self._held, self._old_votes = [reading], 0
            self.imu_period.refused_inside += 1  # it came: if refused, its slot is not missed
            return _HELD
        t, last = reading.t, self._held[-1].t
        if 0.0 < t - self.t <= jump:
            result = self._step_on_timeline(*reading)
            self._old_votes += 1
            if self._old_votes < self.config.clock_confirm_readings:
                return result
            return replace(result, refused=self._refuse_held())
        if 0.0 < t - last <= jump:
            self._held.append(reading)
            self.imu_period.refused_inside += 1
            if len(self._held) <= self.config.clock_confirm_readings:
                return _HELD
            return self._release()
        if t in (last, self.t):
            return self._reject("duplicate_stamp")
        if -jump <= t - last < 0.0 or -jump <= t - self.t < 0.0:
            return self._reject("stale_stamp")
        refused = self._refuse_held()
        self._held, self._old_votes = [reading], 0
        self.imu_period.refused_inside += 1
        return replace(_HELD, refused=refused)

    def _true_gap(self, dt: float, arrival_s: float | None) -> bool:
        """Whether a forward jump of ``dt`` (s) is a gap the receive clock saw too, or one it cannot
        tell from a clock step: the stamps ran more than twice as fast as the arrivals over the last
        ``ImuPeriod.WINDOW`` to twice that readings, or since the first (a burst, a recording played
        fast, messages received together: a true gap there arrives too soon to show), so it is taken
        as a gap, which admits what it does not know (a re-initialisation beyond ``max_gap_s``)."""
        if dt <= 0.0 or arrival_s is None or self._arrival_s is None:
            return False
        pace = self._paces[0] or self._paces[1]
        if pace is not None and self.t - pace[0] > 2.0 * (self._arrival_s - pace[1]):
            return True
        return arrival_s - self._arrival_s > 0.5 * min(dt, self.config.max_gap_s)

    def _refuse_held(self) -> int:
        """The held readings were outliers: refused, counted; how many."""
        refused = len(self._held)
        self.counters["clock_jump"] += refused
        self._held, self._old_votes = [], 0
        return refused

    def _release(self) -> StepResult:
        """The held readings' timeline went on: re-base onto it (a clock step) or step across (a
        gap), then step them; this call's result, with the others' fates in ``released`` and
        ``refused`` and the event in its status."""
        held, self._held = self._held, []
        # Stepped after all: not among the readings that came and were refused.
        self.imu_period.refused_inside = max(0, self.imu_period.refused_inside - len(held))
        first = held[0]
        dt = first.t - self.t
        event = "reinitialised" if dt > self.config.max_gap_s else None
        if dt < 0.0 or (first.arrival_s is not None and self._arrival_s is not None):
            period = self.imu_period.period_s or (held[-1].t - first.t) / (len(held) - 1)
            self._rebase(first.t - period - self.t)
            event = "rebased"
        results = [self._step_on_timeline(*reading) for reading in held]
        released = sum(result.accepted for result in results[:-1])
        result = results[-1]
        if event is not None and result.status in ("updated", "predicted"):
            result = StepResult(event)
        return replace(result, released=released, refused=len(held) - 1 - released)

    def _rebase(self, delta_s: float) -> None:
        """Move the filter's time by ``delta_s`` (s) onto a new clock, keeping the state."""
        self.counters["clock_rebased"] += 1
        self.t += delta_s
        self.timeline.steps.clear()
        self.timeline.pending = [replace(obs, t=obs.t + delta_s) for obs in self.timeline.pending]
        self.gate.shift(delta_s)
        self.self_aiding.shift(delta_s)
        if self._levelling:
            self._levelling_start_s += delta_s
        self.imu_period.refused_inside = 0
        self.imu_period.span_start_s = None
        self._paces = (None, None)

    # --- aiding sources -------------------------------------------------------------------
    def _source_time(self, obs: Observation, refusal: str | None) -> tuple[Observation, str | None]:
        """``obs`` with its source's offset taken off its stamp, and ``clock_jump`` if the stamp is
        far off the IMU's timeline (the module docstring), or None; as they are if already
        refused (``refusal``)."""
        if refusal is not None:
            return obs, refusal
        clock = self.source_clocks.get(obs.key)
        if clock is None:
            clock = self.source_clocks[obs.key] = SourceClock()
        if clock.offset_s:
            obs = replace(obs, t=obs.t - clock.offset_s)
        c = self.config
        off = obs.t - self.t
        if -(c.history_s + c.clock_jump_s) <= off <= max(c.history_s, c.max_gap_s) + c.clock_jump_s:
            clock.off.clear()
            # Kept within half the history: stamps re-based to it land well inside it.
            clock.lag_s = max(min(off, 0.0), -0.5 * c.history_s)
            return obs, None
        clock.off.append(off)
        if len(clock.off) < c.clock_confirm_readings:
            return obs, "clock_jump"
        if max(clock.off) - min(clock.off) > c.clock_jump_s:
            del clock.off[0]
            return obs, "clock_jump"
        shift = statistics.median(clock.off) - clock.lag_s
        clock.offset_s += shift
        clock.off.clear()
        self.aiding_counters[obs.key]["clock_rebased"] += 1
        return replace(obs, t=obs.t - shift), None
