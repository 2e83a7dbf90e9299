"""The estimator's short memory: the readings of the last ``history_s`` with the state before
each, so that a measurement stamped in the past is applied at its own time, and the measurements
stamped ahead of the newest reading, waiting for it.

Each reading is kept as a :class:`Step`: the state and covariance before it (references, not
copies: the filter never changes an array in place once it is the state), the reading and its
covariance, the gate's state and the gravity linearisation before it (a replay must decide and
integrate as in-order arrival did, not with what the gate learnt later or a gravity reference
moved since), and the observations applied
inside its interval ``(t_start, t]`` in order (the
readings' own, zero velocity and the like, included: a replay applies them again without asking
the detectors twice). A replay restores the state before the step whose interval holds the late
stamp and runs the steps again, the late observation in its place: the same arithmetic in the
same order as if it had arrived in time, so the result is the same to the bit.
"""

from __future__ import annotations

import bisect
from collections import deque
from typing import NamedTuple

import numpy as np

from .measurements import Observation


class Step(NamedTuple):
    """One reading as the history keeps it (the module docstring)."""

    t_start: float
    x: np.ndarray
    p: np.ndarray
    t: float
    y: np.ndarray
    r: np.ndarray
    use_reading: bool
    aids: list[Observation]
    gate: dict
    """The gate's state before the step (:attr:`~sins_ukf_core.gate.Gate.state`, by reference)."""
    gravity: tuple | None
    """The clouds' gravity linearisation before it (:attr:`~sins_ukf_core.earth.LinearisedGravity.saved`)."""


def _stamp(step: Step) -> float:
    return step.t


_new_step = tuple.__new__
"""Builds a :class:`Step` from a tuple of its fields in one C call: the named constructor is Python
code, and a step is kept at every reading."""


class Timeline:
    """The kept steps (oldest first) and the waiting observations (in stamp order)."""

    def __init__(self) -> None:
        self.steps: deque[Step] = deque()
        self.pending: list[Observation] = []
        self._mean_gyro_kept: tuple | None = None
        """:meth:`mean_gyro`'s last answer, with what it was the answer for."""

    def record(self, t_start: float, x: np.ndarray, p: np.ndarray, t: float, y: np.ndarray, r: np.ndarray,
               use_reading: bool, aids: list[Observation], gate: dict, gravity: tuple | None,
               history_s: float) -> None:
        """Keep a reading as a :class:`Step` (its arguments), and forget the steps that ended more than
        ``history_s`` before it; nothing at all where ``history_s`` is 0."""
        if history_s <= 0.0:
            return
        self.steps.append(_new_step(Step, (t_start, x, p, t, y, r, use_reading, list(aids), gate, gravity)))
        oldest = t - history_s
        while self.steps[0].t < oldest:
            self.steps.popleft()

    def mean_gyro(self, t: float, window_s: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The mean gyro reading ``(..., 3)`` (rad/s, base_link axes, as the filter takes it) of the
        kept readings stamped in ``(t - window_s, t)``, and the variance ``(..., 3)`` of its noise
        (rad^2/s^2: the readings' own, over their count squared, white noise assumed); None where
        no kept reading falls there. Not a reading stamped at ``t``: an observation there is applied
        after it at once but before it (unrecorded yet) when pending or re-run, and all three must
        agree (:mod:`.late`). Nor a reading the step did not use (saturated, ``saturation_policy``
        hold: clipped). Only what the history keeps can enter (the estimator keeps
        ``history_s`` plus the window, so a stamp as late as ``history_s`` still has its window).

        The window's steps are found by bisection on the stamps (the steps are in stamp order), not
        by a scan of the whole history; and the last answer is kept for the same window of the same
        steps: a GNSS velocity's model and its noise both ask (:mod:`.measurements.gnss`; the second
        ask costs 2-3 us kept against 120-150 us computed, 19 readings, under load). "The same
        steps" is the window's first and last :class:`Step` objects (by identity) and their count:
        the history only ever gains or loses steps at its ends (a replay pops and records again,
        a new object; a reset or :mod:`.late` swaps in another deque, other objects), so a window
        whose end steps are the same objects holds the same readings. Sound because the kept answer
        holds those two steps (``is``, not ``id()``: a step freed and replaced by one that CPython
        puts at its address is no match) and a step does not change: a tuple, its reading the
        estimator's own array (``step`` concatenates the caller's), written in place by nothing
        here; its covariance the estimator's copy of the caller's ``r`` (``Estimator._refusal``)."""
        steps = self.steps
        lo = bisect.bisect_right(steps, t - window_s, key=_stamp)
        hi = bisect.bisect_left(steps, t, lo=lo, key=_stamp)
        if lo >= hi:
            return None
        key = (t, window_s, hi - lo)
        first, last = steps[lo], steps[hi - 1]
        kept = self._mean_gyro_kept
        if kept is not None and kept[0] == key and kept[1] is first and kept[2] is last:
            return kept[3]
        readings = [(step.y, step.r) for step in map(steps.__getitem__, range(lo, hi))
                    if step.use_reading]
        if not readings:
            mean_rate = None
        else:
            mean = np.mean([y[..., 3:] for y, _ in readings], axis=0)
            variance = np.sum([np.diagonal(r, 0, -2, -1)[..., 3:] for _, r in readings], axis=0)
            mean_rate = mean, variance / len(readings) ** 2
        self._mean_gyro_kept = key, first, last, mean_rate
        return mean_rate

    def covers(self, t: float, now: float, history_s: float) -> bool:
        """Whether a stamp ``t`` behind the newest reading (``now``) falls in a kept step's interval."""
        return bool(self.steps) and now - t <= history_s and t > self.steps[0].t_start

    def rewind(self, obs: Observation) -> list[Step]:
        """Take off the steps from the one whose interval holds ``obs.t`` on, and return them to be
        run again, ``obs`` among the first one's observations."""
        index = bisect.bisect_left([step.t for step in self.steps], obs.t)
        redo = [self.steps.pop() for _ in range(len(self.steps) - index)][::-1]
        first = redo[0]
        aids = list(first.aids)
        bisect.insort(aids, obs, key=lambda o: o.t)
        redo[0] = first._replace(aids=aids)
        return redo

    def applied_now(self, obs: Observation) -> None:
        """``obs`` was applied at the newest reading's stamp: a replay must apply it there again."""
        if self.steps:
            self.steps[-1].aids.append(obs)

    def wait(self, obs: Observation) -> None:
        bisect.insort(self.pending, obs, key=lambda o: o.t)

    def due(self, t: float) -> list[Observation]:
        """The waiting observations stamped at or before ``t`` (s), in order (still waiting)."""
        if not self.pending or self.pending[0].t > t:
            return []
        count = 0
        while count < len(self.pending) and self.pending[count].t <= t:
            count += 1
        return self.pending[:count] if count else []

    def consume(self, count: int) -> None:
        """The first ``count`` waiting observations have been applied."""
        del self.pending[:count]

    def restart(self, t: float) -> list[Observation]:
        """The filter (re)started at ``t``: nothing before can be replayed, nothing stamped before
        applies; the waiting observations it drops are returned (to be counted)."""
        self.steps.clear()
        dropped = [obs for obs in self.pending if obs.t <= t]
        self.pending = [obs for obs in self.pending if obs.t > t]
        return dropped
