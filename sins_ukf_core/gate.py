"""The aiding updates' gate: each innovation's Mahalanobis distance against a chi-square quantile,
per sensor, with a bounded recovery for a sensor that keeps disagreeing, and the counters.

A sensor whose update the gate refuses is *disagreeing* from that stamp on, until an innovation
falls inside the 95 % quantile of its chi-square distribution; while it disagrees it must be inside
that quantile to pass (a marginal acceptance after seconds of gating, the covariance grown
meanwhile, would pull every correlated state by a jump the motion model cannot explain). An
accepted update, however unusual, starts no disagreement: one in twenty honest ones falls beyond
the 95 % quantile, and a filter a little overconfident on real sensors would otherwise shut its
sensors out after the first of them. The probability is per kind of sensor (``gating_probability``,
``wheel_gating_probability``, ``constraint_gating_probability``, ``zero_motion_gating_probability``:
the observation's model names its row, ``Observation.gating``) or per source where an input instance
sets its own (``Observation.gating_probability``); 1 turns all of it off. Once it
has disagreed for ``gate_recovery_s`` the estimate, not the sensor, is taken to be wrong: its
measurements widen the covariance along the least state error that explains them
(:meth:`~sins_ukf_core.ukf.Innovation.explaining_error`; the innovation's covariance grows by
``nu nu^T``) and are applied, until it agrees. Outliers shorter than ``gate_recovery_s`` are
refused; a lasting change is accepted ``gate_recovery_s`` after it began.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter, defaultdict
from functools import partial

import numpy as np

from .chi2 import chi2_quantile
from .config import EstimatorConfig
from .health import CovarianceCeilings, HealthMonitor
from .masks import decisions_for
from .measurements import Observation
from .measurements.points import compiled_models
from .mechanization import StrapdownModel
from .results import FuseResult
from .ukf import Innovation, SigmaPointFilter

AIDING_REFUSALS = ("non_finite", "out_of_range", "bad_covariance", "not_initialised", "too_old", "too_new",
                   "numerical", "clock_jump")
"""Reasons an aiding measurement is refused before the gate (state untouched; ``out_of_range``: a
fix beyond the Earth's latitudes, longitudes or ``fix_height_range_m``, :mod:`.validation`;
``clock_jump``: its stamp far off the IMU's timeline, :mod:`.clock`)."""
AIDING_OUTCOMES = ("applied", "gated", "recovered", "applied_late", "pending", "aligned",
                   "not_for_this_filter", "substituted", "clamped", "clock_rebased", "contradicted",
                   "withheld", "turning", "unconfirmed")
"""What happens to the others, counted per sensor (``recovered``: applied after ``gate_recovery_s``
of gating; ``applied_late``: applied at its stamp from the history; ``pending``: stamped ahead of
the IMU, waiting for it; ``aligned``: a late GNSS velocity whose course turned the heading;
``not_for_this_filter``: its ``where`` left out every filter; ``substituted``: given no covariance,
the configured default used; ``clamped``: its covariance's stds clamped into their bounds,
``covariance_policy: clamp``; ``clock_rebased``: the source's clock found offset, its stamps
re-based, :mod:`.clock`; ``contradicted``: a zero-motion update refused by its gate, the detector's
decision contradicted; ``withheld``: a zero-motion update not made, its interval contradicted,
:mod:`.measurements.schedule`; ``turning``: a zero-rate update not made, the detector's still window
turning by what its mean rate says against the rest rate, ``SelfAiding._quiet``; ``unconfirmed``: a
zero-rate update not made, its still window not followed by enough quiet ones,
``SelfAiding._confirm``)."""


GATING_PARAMETERS = ("gating_probability", "wheel_gating_probability", "constraint_gating_probability",
                     "zero_motion_gating_probability")
"""The configuration's gating probabilities an observation's ``gating`` may name."""
ZERO_MOTION_GATING = "zero_motion_gating_probability"
"""The zero-motion updates' (:meth:`Gate._zero_motion`: refused, they are withheld, never forced in)."""


_sum = np.add.reduce
"""``ndarray.sum``'s own reduction, without its Python wrapper (a third of its 0.7 us, twice an update)."""

_AGREEING = math.nan
"""``since`` of a sensor that agrees (every filter of a batch: it broadcasts; a Python float, as a
stamp is for one filter: a NumPy scalar here made every mask after it one, 0.1-0.5 us each)."""


# The masks below and the health monitor's are written against self._ops (:mod:`.masks`): numpy's
# over a batch, plain Python for one filter (numpy's dispatch on 0-d masks cost 20-35 us an update).


def _quantiles(probability: float) -> dict[int, float]:
    """The chi-square quantiles of ``probability`` by dimension (1 to 6); inf for 1, no gate."""
    return {size: chi2_quantile(probability, size) for size in range(1, 7)}


class Gate:
    """The gate's thresholds (from the config), its per-sensor state over a batch of ``batch_shape``
    filters, and the per-sensor counters (``received``, each of ``AIDING_REFUSALS`` and
    ``AIDING_OUTCOMES``) and last normalised innovations."""

    def __init__(self, batch_shape: tuple[int, ...]) -> None:
        """Thresholds come with :meth:`configure`, which must be called before :meth:`apply`."""
        self.batch_shape = batch_shape
        self._ops = decisions_for(batch_shape)
        self.counters: defaultdict[str, Counter[str]] = defaultdict(Counter)
        self.last_innovation: dict[str, float] = {}
        """Per sensor: the last innovation's normalised size ``sqrt(d^2 / p)`` (first filter of a batch)."""
        self.last_outcome = FuseResult("rejected", "numerical")
        self.health = HealthMonitor(batch_shape)
        """Fed by every decision (:mod:`.health`); it may inflate an updated covariance."""
        self.ceilings: CovarianceCeilings | None = None
        """The estimator's, for its model: the recovery's widening is bounded by them."""
        self._numpy_models = compiled_models(None)
        """The numpy reference's models (:mod:`.measurements.points`) for an update without compiled
        ones: this gate's own block, as a compiled update's is its estimator's (a block holds the
        tokens of the thread that entered it; one shared by every gate, left by one thread while
        another's estimator was inside it, reset that thread's token: ValueError)."""
        self.reset()

    def configure(self, config: EstimatorConfig) -> None:
        self.health.configure(config)
        self.recovery_s = config.gate_recovery_s
        self._gates = {name: _quantiles(getattr(config, name)) for name in GATING_PARAMETERS}
        self._own_gates: dict[float, dict[int, float]] = {}
        """The quantiles of the sources' own gating probabilities, by probability."""
        # An innovation this typical (the 95 % quantile) means the sensor and the filter agree.
        self._agreements = {size: chi2_quantile(0.95, size) for size in range(1, 7)}

    def reset(self) -> None:
        """Forget every sensor's disagreement and the monitor's evidence (the counters stay)."""
        self._refused: dict[str, np.ndarray] = {}
        """Per zero-motion sensor, the filters whose update was refused since :meth:`take_refused`."""
        self._sensors: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        """Per sensor that has been gated: since when it disagrees (NaN: it does not), per filter of the
        batch, and whether it is recovering. Replaced, never changed in place, so the history keeps
        the state of each moment by reference and a replay restores it (:mod:`.timeline`)."""
        self.health.reset()

    @property
    def state(self) -> tuple[dict, object]:
        """The sensors' disagreement and the monitor's state, both replaced, never changed in place."""
        return self._sensors, self.health.state

    @state.setter
    def state(self, value: tuple[dict, object]) -> None:
        self._sensors, self.health.state = value

    def shift(self, delta_s: float) -> None:
        """The filter's time moved by ``delta_s`` (s) onto a new clock (:mod:`.clock`): the stamps kept
        (since when each sensor disagrees, the monitor's) move with it."""
        self._sensors = {sensor: (since + delta_s, recovering)
                         for sensor, (since, recovering) in self._sensors.items()}
        self.health.shift(delta_s)

    def apply(self, filt: SigmaPointFilter, model: StrapdownModel, obs: Observation, x: np.ndarray,
              p: np.ndarray, counting: bool) -> tuple[np.ndarray, np.ndarray, bool]:
        """``(x, P, applied)``: ``(x, P)`` updated by one observation where its gate passes (or its
        sensor recovers), else as they were, and whether any filter of the batch was updated;
        ``counting`` false when the history is being run again (counted the first time). The models'
        arithmetic compiled throughout where ``filt`` is the compiled update's (its ``models``)."""
        if obs.noise_at is not None:  # the regressor's noise at this estimate, for every use of R
            obs = dataclasses.replace(obs, r=obs.r + obs.noise_at(model, x, p))
        with getattr(filt, "models", self._numpy_models):
            return self._apply(filt, model, obs, x, p, counting)

    def _apply(self, filt: SigmaPointFilter, model: StrapdownModel, obs: Observation, x: np.ndarray,
               p: np.ndarray, counting: bool) -> tuple[np.ndarray, np.ndarray, bool]:
        key, size, ops = obs.key, obs.size, self._ops  # properties: read once
        t = ops.number(obs.t)  # a Python float for one filter (a NumPy stamp made each mask NumPy's)
        counts = self.counters[key]
        # The model at this estimate where it has one, for the gate, the recovery and the update
        # alike (not a copy of obs with it: dataclasses.replace took 5.4 us, timeit).
        measure = partial(obs.predict if obs.predict_at is None else obs.predict_at(model, x, p), model)
        consider, projection = _gain_limits(model, obs, x, p)  # the correction's, for one formed at once
        try:
            nu = filt.innovate(x, p, obs.y, measure, obs.r, consider=consider, projection=projection)
            d2 = ops.number(nu.mahalanobis_squared())
        except (np.linalg.LinAlgError, ValueError):
            d2 = None
        if d2 is None or not ops.finite(d2):
            return self._numerical(counts, x, p, counting)
        wanted = True if obs.where is None else obs.where
        since, recovering = self._sensors.get(key, (_AGREEING, False))
        # A sensor that disagrees must agree to pass: a marginal acceptance after seconds of gating
        # (the covariance grown meanwhile) would pull every correlated state by a jump that the motion
        # model cannot explain, and leave a velocity error for the recovery to undo.
        gates = self._thresholds(obs)
        gate = ops.where(ops.isnan(since), gates[size], self._agreements[size])
        accept = (d2 <= gate) & wanted
        gated = wanted & ops.negated(accept)
        # Once believed again, the sensor stays believed until it agrees with the filter: the first
        # widened update fixes what it measures, the others' errors (a velocity pulled by a marginal
        # acceptance on the way) take a few more.
        zero_motion = self._zero_motion(obs, gated, counting)  # never recovered: withheld instead
        recover = gated & (recovering | (t - since >= self.recovery_s)) & (not zero_motion)
        suspect, refusals, recover, p_forced, nu = self._forced(filt, model, obs, measure, x, p, nu, gated,
                                                                recover, counting)
        accept, gated = accept | recover, gated & ops.negated(recover)
        if p_forced is not p:  # inflated or widened: the consider states and projection at that P
            p = p_forced
            consider, projection = _gain_limits(model, obs, x, p)
        x_new, p_new = filt.correct(x, p, nu, accept, consider, projection)
        if not (math.isfinite(_sum(x_new, None)) and math.isfinite(_sum(p_new, None))):
            return self._numerical(counts, x, p, counting)
        agree = accept & ops.negated(recover) & (d2 <= self._agreements[size])
        p_new = self.health.observe(model, obs, d2, accept, recover, agree, suspect, refusals, p_new,
                                    counting)
        since_now = ops.where(agree | recover, np.nan,
                              ops.where(gated & ops.isnan(since) & (not zero_motion), t, since))
        recovering_now = (recovering | recover) & ops.negated(agree)
        if ops.count(ops.negated(ops.isnan(since_now))) or ops.count(recovering_now):
            self._sensors = self._sensors | {key: (since_now, recovering_now)}
        elif key in self._sensors:
            self._sensors = {sensor: value for sensor, value in self._sensors.items() if sensor != key}
        # math.sqrt: IEEE's correctly rounded square root, as np.sqrt
        self.last_innovation[key] = normalised = math.sqrt(ops.first(d2) / size)
        if counting:
            _count(ops, counts, accept, recover, gated, wanted)
        status = ("recovered" if ops.first(recover) else "applied" if ops.first(accept)
                  else "gated" if ops.first(gated) else "not_for_this_filter")
        self.last_outcome = FuseResult(status, None, normalised)
        return x_new, p_new, bool(ops.count(accept))

    def _numerical(self, counts: dict, x: np.ndarray, p: np.ndarray,
                   counting: bool) -> tuple[np.ndarray, np.ndarray, bool]:
        """A measurement the arithmetic could not take (a failed factorisation, a non-finite
        innovation or result): refused as ``numerical``, ``(x, P)`` left as they were."""
        if counting:
            counts["numerical"] += 1
        self.last_outcome = FuseResult("rejected", "numerical")
        return x, p, False

    def _thresholds(self, obs: Observation) -> dict[int, float]:
        """The gate's quantiles by dimension for ``obs``: its source's own probability's where it has
        one, else its model's configured one (``Observation.gating``)."""
        own = obs.gating_probability
        if own is None:
            return self._gates[obs.gating]
        if own not in self._own_gates:
            self._own_gates[own] = _quantiles(own)
        return self._own_gates[own]

    def _zero_motion(self, obs: Observation, gated: np.ndarray, counting: bool) -> bool:
        """Whether ``obs`` is a zero-motion update; its refusals kept for :meth:`take_refused`. A
        refusal contradicts the detector: the update is withheld for the rest of its interval
        (:class:`~sins_ukf_core.measurements.schedule.SelfAiding`), never forced in, and starts no
        disagreement."""
        if obs.gating != ZERO_MOTION_GATING:
            return False
        if counting:
            self._refused[obs.key] = self._refused.get(obs.key, False) | gated
        return True

    def take_refused(self, sensor: str) -> np.ndarray:
        """The filters (batch shape, bool) whose ``sensor`` update was refused since the last call."""
        return self._ops.over(self._refused.pop(sensor, False), self.batch_shape)

    def _forced(self, filt: SigmaPointFilter, model: StrapdownModel, obs: Observation, measure,
                x: np.ndarray, p: np.ndarray, nu: Innovation, refused: np.ndarray, recover: np.ndarray,
                counting: bool) -> tuple[np.ndarray, tuple | None, np.ndarray, np.ndarray, Innovation]:
        """``(suspect, refusals, recover, P, nu)``: the monitor's evidence before the update (a
        forced recovery, a run of refusals: :meth:`~sins_ukf_core.health.HealthMonitor.suspects`,
        with the sensor's run of refusals ``refused`` makes) inflates the states that can explain
        it, and is forced in with the recoveries (:func:`_widened`); none where no error explains
        the innovation (``P`` and ``nu`` as they came). ``measure``: the observation's model on the
        sigma points, as :meth:`apply` innovated with it."""
        suspect, refusals = self.health.suspects(obs, refused, recover, nu)
        p_in, nu_in = p, nu
        if self._ops.count(suspect):
            p = self.health.inflated(model, p, suspect)
            nu = filt.innovate(x, p, obs.y, measure, obs.r)
            recover = recover | suspect
        if not self._ops.count(recover):
            return suspect, refusals, recover, p, nu
        widened = _widened(filt, model, obs, measure, x, p, nu, recover, self.ceilings, counting)
        if widened is None:
            nothing = self._ops.none(recover)
            return nothing, refusals, nothing, p_in, nu_in
        return suspect, refusals, recover, *widened


def _gain_limits(model: StrapdownModel, obs: Observation, x: np.ndarray,
                 p: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``obs``'s consider states and projection at ``(x, P)`` (None: none), for
    :meth:`~sins_ukf_core.ukf.SigmaPointFilter.correct`; functions of the estimate alone, so the
    innovation may be formed with them (the compiled update's fused kernels correct in the same
    call) and they are formed again only where the gate changed ``P`` before its update."""
    consider = None if obs.consider_at is None else obs.consider_at(model, x, p)
    projection = None if obs.projection_at is None else obs.projection_at(model, x, p)
    return consider, projection


def _count(ops, counts: Counter[str], accept: np.ndarray, recover: np.ndarray, gated: np.ndarray,
           wanted: np.ndarray | bool) -> None:
    """One observation's outcomes over the batch, in its sensor's counters (``ops``: :mod:`.masks`)."""
    counts["applied"] += ops.count(accept & ops.negated(recover))
    counts["recovered"] += ops.count(recover)
    counts["gated"] += ops.count(gated)
    if not ops.count(wanted):
        counts["not_for_this_filter"] += 1


def _widened(filt: SigmaPointFilter, model: StrapdownModel, obs: Observation, measure, x: np.ndarray,
             p: np.ndarray, nu: Innovation, recover: np.ndarray, ceilings: CovarianceCeilings | None,
             counting: bool) -> tuple[np.ndarray, Innovation] | None:
    """The sensor has disagreed for gate_recovery_s: the estimate is what is wrong. ``P`` widened,
    where ``recover``, along the error that explains the innovation, so the update believes it
    (``S`` grows by ``nu nu^T``, ``d^2`` becomes ``d^2 / (1 + d^2)``), no variance past its ceiling
    (:class:`~sins_ukf_core.health.CovarianceCeilings`: a sensor that keeps disagreeing widened P
    to 1e30 before), and the innovation formed again with it; None where no error explains it
    (:meth:`Innovation.explaining_error`)."""
    error = nu.explaining_error(p)
    if error is None:
        return None
    widen = error[..., :, None] * error[..., None, :]
    p = p + (widen if np.ndim(recover) == 0 else np.where(recover[..., None, None], widen, 0.0))
    if ceilings is not None:
        p = ceilings.bound(p, counting)
    return p, filt.innovate(x, p, obs.y, measure, obs.r)
