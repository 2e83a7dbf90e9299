"""Measurements stamped behind the newest reading (late), applied at their own stamps from the
history (:mod:`.timeline`), in one of two ways; either runs the same arithmetic in the same order
as in-order arrival, so the filter ends with the in-order state and covariance, to the bit:

- **At once** (``catch_up_steps`` 0, the default, what ``process_bag`` and the study do):
  :meth:`LateMeasurements._replay` re-runs the readings since the late stamp inside the
  ``Estimator.fuse`` call that brings it. At 819.2 Hz a fix 100 ms late re-runs about 82 readings
  there, and a caller that steps the IMU under the same lock (the estimator node) waits for them.
- **Caught up over the following readings** (``catch_up_steps`` n > 0, the estimator node's
  policy: its IMU callback must publish within a bound). ``fuse`` forks a *shadow*: the state,
  covariance, gate state and gravity linearisation kept before the step whose interval holds the
  stamp, with the kept steps from there on as its queue, the measurement among the first one's
  observations; it returns at once (``catching_up``), no step run. The live filter goes on
  stepping and publishing without the measurement (its covariance does not claim the update), and
  each step it records joins the queue. :meth:`catch_up`, which the caller runs after publishing,
  advances the shadow by at most the steps it is given; when the shadow has run the newest live
  step it *is* the filter: its state, covariance, gate, gravity linearisation and history replace
  the live ones, which are dropped (the observations waiting for a reading stay). Another late
  measurement during a catch-up merges into it in stamp order: into the queued step whose interval
  holds its stamp if the shadow has not reached it, else the shadow rewinds its own history to it
  (as :meth:`_replay` rewinds the live one). Each late measurement's outcome is counted once, when
  the shadow first applies it (``applied_late`` as the replay counts it).

Faults: a re-run step that overflows drops the shadow (the live filter, which never had the
measurements, goes on), each late measurement not yet counted is counted ``numerical``; a live
filter that restarts, re-bases its clock or is reset under a catch-up drops it too (the history it
was to join is gone), its measurements counted ``too_old``. Both in :attr:`catch_up_counts`
(``abandoned``) beside ``forked``, ``merged``, ``completed`` and ``steps``.
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass, field

from .measurements import Observation
from .results import Counting, FuseResult, StepRun
from .timeline import Step, Timeline

CATCH_UP_EVENTS = ("forked", "merged", "completed", "abandoned", "steps")
"""What :attr:`LateMeasurements.catch_up_counts` counts."""


@dataclass
class CatchUp:
    """A catch-up in progress: the shadow's ``state`` (``x``, ``P``, ``t``, gate state, gravity
    linearisation), its ``history`` (the live one's up to the late stamp, then the steps it has
    run), the ``queue`` of steps still to run, the late measurements not yet counted, and the newest
    live step it follows (identity: a live filter that restarted records a step that does not follow
    it)."""

    state: tuple
    history: Timeline
    queue: deque[Step]
    last_live: Step
    uncounted: list[Observation] = field(default_factory=list)


class LateMeasurements:
    """The :class:`~sins_ukf_core.estimator.Estimator`'s late measurements (the module docstring)."""

    catch_up_steps: int = 0
    """Steps a catch-up may run per IMU reading (the caller's budget, :meth:`catch_up`); 0: replay at once."""

    def _late_state(self) -> tuple:
        return self.x, self.p, self.t, self.gate.state, self.model.cloud_gravity.saved

    def _load(self, state: tuple, steps: deque[Step]) -> tuple[tuple, deque[Step]]:
        """Put a filter's ``state`` (:meth:`_late_state`'s) and history in place; returns those replaced."""
        replaced = self._late_state(), self.timeline.steps
        self.x, self.p, self.t, self.gate.state, saved = state
        self.model.cloud_gravity.restore(saved)
        self.timeline.steps = steps
        return replaced

    def _replay(self, obs: Observation) -> FuseResult | None:
        """Run the readings since ``obs.t`` again from the state kept before them, with ``obs`` at its
        stamp: its own update outcome. None where a re-run step overflowed: everything as it was, its
        count by the re-run too."""
        counts = self.aiding_counters[obs.key]
        kept, now = deque(self.timeline.steps), self._late_state()
        counted, innovations = counts.copy(), dict(self.last_innovation)
        redo = self.timeline.rewind(obs)
        first = redo[0]
        self._load((first.x, first.p, first.t_start, first.gate, first.gravity), self.timeline.steps)
        counting, outcome = Counting((obs,)), None
        for step in redo:
            run = self._run_step(step.t, step.y, step.r, step.use_reading, step.aids, counting)
            if not run.advanced:
                self._load(now, kept)
                counts -= counts - counted
                self.last_innovation.clear()
                self.last_innovation.update(innovations)
                return None
            outcome = run.late[0][1] if run.late else outcome
        return outcome

    # --- caught up over the following readings ---------------------------------------------
    def _catch_up_with(self, obs: Observation) -> FuseResult:
        """A late ``obs`` (passed its refusals) into a catch-up: a new one, or merged into the one
        in progress."""
        cu = self._catch_up
        if cu is None:
            history = Timeline()
            history.steps = deque(self.timeline.steps)
            queue = deque(history.rewind(obs))
            first = queue[0]
            state = first.x, first.p, first.t_start, first.gate, first.gravity
            self._catch_up = CatchUp(state, history, queue, self.timeline.steps[-1], [obs])
            self.catch_up_counts["forked"] += 1
            return FuseResult("catching_up")
        cu.uncounted.append(obs)
        self.catch_up_counts["merged"] += 1
        if cu.queue and obs.t > cu.queue[0].t_start:  # ahead of the shadow: into its queued step
            index = next(k for k, step in enumerate(cu.queue) if step.t >= obs.t)
            aids = cu.queue[index].aids  # in place: a live step's, which may still take one applied now
            aids.insert(next((k for k, o in enumerate(aids) if o.t > obs.t), len(aids)), obs)
            return FuseResult("catching_up")
        redo = cu.history.rewind(obs)  # the shadow has passed it: back to it in its own history
        first = redo[0]
        cu.state = first.x, first.p, first.t_start, first.gate, first.gravity
        cu.queue.extendleft(reversed(redo))
        return FuseResult("catching_up")

    def _applied_now(self, obs: Observation) -> None:
        """``obs`` applied at the newest reading's stamp: into the history, and into a catch-up's last
        queued step where that is a copy of the live one (a late stamp in the newest interval)."""
        self.timeline.applied_now(obs)
        cu = self._catch_up
        if cu is not None and cu.queue and cu.queue[-1] is not cu.last_live:
            cu.queue[-1].aids.append(obs)

    def _follow_live(self) -> None:
        """The live filter recorded a step: the shadow must run it too."""
        cu, steps = self._catch_up, self.timeline.steps
        if len(steps) >= 2 and steps[-2] is cu.last_live:
            cu.queue.append(steps[-1])
            cu.last_live = steps[-1]
        else:
            self._abandon("too_old")

    def catch_up(self, max_steps: int) -> int:
        """Advance a catch-up in progress by at most ``max_steps`` steps (the caller's budget: the
        node's ``late_catch_up_steps`` per IMU message it has just published); when the shadow has
        run the newest live step it becomes the filter. Returns the steps run (0: none in progress)."""
        cu = self._catch_up
        if cu is None:
            return 0
        if not (self.timeline.steps and self.timeline.steps[-1] is cu.last_live):
            self._abandon("too_old")  # reset, restarted or re-based since: nothing to join
            return 0
        live = self._load(cu.state, cu.history.steps)
        run = 0
        while cu.queue and run < max_steps:
            step = cu.queue.popleft()
            run += 1
            done = self._run_step(step.t, step.y, step.r, step.use_reading, step.aids,
                                  Counting(tuple(cu.uncounted)))
            if not done.advanced:
                self.catch_up_counts["steps"] += run
                self._load(*live)
                self._abandon("numerical")
                return run
            self._count_caught_up(cu, done)
        self.catch_up_counts["steps"] += run
        if cu.queue:
            cu.state, cu.history.steps = self._load(*live)
            return run
        self._catch_up = None  # the shadow, in place, is the filter; the live one is dropped
        self.catch_up_counts["completed"] += 1
        self._health_check()
        return run

    def _count_caught_up(self, cu: CatchUp, done: StepRun) -> None:
        """Count the late measurements the step just run (``done``) has applied (each once, as the
        replay does)."""
        for obs, outcome in done.late:
            cu.uncounted = [o for o in cu.uncounted if o is not obs]
            if outcome.status in ("applied", "recovered"):
                self.aiding_counters[obs.key]["applied_late"] += 1

    def _abandon(self, reason: str) -> None:
        """Drop the catch-up: the live filter goes on; the late measurements it had not yet applied
        are counted ``reason``."""
        for obs in self._catch_up.uncounted:
            self.aiding_counters[obs.key][reason] += 1
        self._catch_up = None
        self.catch_up_counts["abandoned"] += 1

    @property
    def catching_up(self) -> bool:
        """Whether a catch-up is in progress (the published solution lacks a late measurement)."""
        return self._catch_up is not None

    def _forget_late(self) -> None:
        """At a reset: no catch-up (its counts kept)."""
        if getattr(self, "_catch_up", None) is not None:
            self._abandon("too_old")
        self._catch_up: CatchUp | None = None
        if not hasattr(self, "catch_up_counts"):
            self.catch_up_counts: Counter[str] = Counter()
