"""The filter's health: is it consistent with its sensors, and what to do when it is not; and the
covariance ceilings that no variance may pass.

:class:`HealthMonitor` is fed by the gate's decisions (:meth:`~sins_ukf_core.gate.Gate.apply`) on
the sensors that measure the world (GNSS position and velocity, heading, pose; not wheel odometry nor
the readings' own constraints: their models mark them ``Role.UNMONITORED``). Evidence of inconsistency, per
filter of a batch:

- a run of refusals: the ``health_refusal_run``-th update in a row refused by the gate's test
  (or any later one) of a sensor that had been accepted, whose innovation has moved since the
  run's first beyond the gate's quantile (:meth:`HealthMonitor.suspects`: a diverging estimate;
  a sensor's own jump that stays keeps its innovation and waits for the recovery path);
- the recovery path: a sensor refused for ``gate_recovery_s`` whose update is then forced in
  (a run of refusals that long: the estimate, not the sensor, is wrong);
- the mean normalised innovation squared of a sensor's last ``health_window`` accepted updates
  beyond the ``health_probability`` quantile of its chi-square distribution (``d^2`` summed over
  the window is chi-square with the summed dimensions when the covariance is right; off by default).

Escalation: (a) at the first evidence the filter is *in doubt*: the covariance of the states that
can explain it (velocity, attitude, the sensor errors) is raised to at least bounded priors
(``health_velocity_std_m_s``, ``health_attitude_std_deg``, the configured initial sensor-error
stds) by adding to the diagonal, before the update (the first two kinds of evidence), which is then
forced in with the gate's recovery; counted ``inflated``, again at each further recovery while in
doubt; (b) the inflation did not restore consistency when, in doubt, an update is forced again or
is accepted without agreeing (beyond the gate's 95 % quantile with the inflated covariance), or the
doubt has lasted ``health_reinit_s``: then the estimator re-initialises from what is there
(:meth:`~sins_ukf_core.estimator.Estimator`, ``reinitialised_by_health``). Consistency returns
(``consistent_again``) when one sensor's last ``health_agreements`` updates were all accepted by the
gate's own test, none forced. Acting only with an update (a refusal that completes a run is forced
in) keeps a refused measurement's promise: the state as it was.

The monitor's state is immutable and replaced, as the gate's: the gate's state includes it, so a
replay from the history (:mod:`.timeline`) decides as in-order arrival did.

:class:`CovarianceCeilings`: no variance past its group's ceiling (``ceiling_*``): a component past
it is set to it and correlated with nothing (:meth:`CovarianceCeilings.bound`).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections import Counter
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from .chi2 import chi2_quantile
from .config import EstimatorConfig
from .constants import DEG
from .linalg import EIGEN_FLOOR, symmetrize
from .masks import decisions_for
from .measurements.base import Role
from .mechanization import StrapdownModel

HEALTH_EVENTS = ("inconsistent", "inflated", "consistent_again", "reinitialised_by_health", "ceiling_applied")
"""The monitor's decisions, counted in :attr:`HealthMonitor.counters`."""
HEALTH_STATES = ("consistent", "in_doubt")


class _Watch(NamedTuple):
    """What the monitor does with an observation of a role: watch it (not ``Role.UNMONITORED``: the
    readings' own constraints, whose detector or vehicle model decides when they hold, and wheel
    odometry, whose slips and spins are its outliers: on a clean simulated drive with wheel speed its
    gate forced 8 to 23 recoveries in 200 s, measured; they say nothing of the inertial solution),
    keep its forward speed (``Role.ODOMETER``), keep it as a fix (``Role.FIX``) or as the velocity
    (``Role.COURSE``) for a restart."""

    monitored: bool
    odometer: bool
    fix: bool
    velocity: bool


_WATCH: dict[Role, _Watch] = {}
"""Per role seen: its :class:`_Watch`, worked out once (a Flag's ``in`` costs 0.66 us, a dict's get
0.29 us, timeit on the loaded machine; four of them an update)."""


def _watch(role: Role) -> _Watch:
    found = _WATCH.get(role)
    if found is None:
        found = _WATCH[role] = _Watch(Role.UNMONITORED not in role, Role.ODOMETER in role, Role.FIX in role,
                                      Role.COURSE in role)
    return found


class HealthState(NamedTuple):
    """Per filter of the batch: since when in doubt (NaN: consistent), whether a re-initialisation
    is due; per sensor the window of accepted ``(d^2, size)`` and the run of agreements; the last
    three fixes and the last GNSS velocity (observations) the re-initialisation takes."""

    doubt_since: np.ndarray
    reinit_due: np.ndarray
    windows: dict
    agreements: dict
    refusals: dict
    """Per sensor: ``(run, innovation, S)``, its run of updates refused by the gate's test per filter
    (counted only once the sensor had been accepted: ``agreed``) and the first refused one's
    innovation and its covariance."""
    agreed: dict
    fixes: tuple = ()
    velocity: object = None
    previous_velocity: object = None
    """The GNSS velocity before ``velocity``: their difference is the acceleration a restart in
    motion takes out of the specific force (:meth:`~sins_ukf_core.estimator.Estimator`)."""
    wheel_speeds: Sequence = ()
    """``(t, speed, variance)`` of the wheel's forward speeds of the last ``history_s`` (s, m/s,
    (m/s)^2): without GNSS velocity, the restart's speed and its change over the kept readings
    (:class:`KeptReadings`; a tuple before the first and after a clock shift)."""


_WHEEL_SPEEDS = HealthState._fields.index("wheel_speeds")


class KeptReadings(Sequence):
    """Kept ``(t, ...)`` readings in the order they came, read as the tuple they replace: the window
    ``[start, stop)`` of a list shared with the windows kept before and after it, which is only ever
    appended to past every window's end and never changed in place, so that a state kept by
    reference (the history's, :mod:`.timeline`) holds the same readings for ever. :meth:`kept`
    adds one and drops the old ones in O(1) (amortised) while in stamp order (``ordered``), where a
    tuple took two copies of all 50-200 kept at every wheel update."""

    __slots__ = ("_log", "_start", "_stop", "ordered")

    def __init__(self, log: list, start: int, stop: int, ordered: bool) -> None:
        self._log, self._start, self._stop = log, start, stop
        self.ordered = ordered
        """Whether the stamps are in non-decreasing order."""

    def __len__(self) -> int:
        return self._stop - self._start

    def __getitem__(self, index):
        if isinstance(index, slice):
            return tuple(self._log[self._start:self._stop][index])
        size = self._stop - self._start
        if not -size <= index < size:
            raise IndexError("kept readings index out of range")
        return self._log[self._start + index % size]

    def __iter__(self):
        return itertools.islice(self._log, self._start, self._stop)

    def __repr__(self) -> str:
        return f"KeptReadings({tuple(self)!r})"


def kept_readings(readings: Sequence, reading: tuple, oldest: float) -> KeptReadings:
    """``readings`` (a :class:`KeptReadings` or a tuple) of stamp ``oldest`` or later, in the order they
    came, and ``reading`` after them. In stamp order (the readings ``ordered``, ``reading`` not older
    than the last) the old ones are a prefix: cut where the first kept one is, ``reading`` appended
    to the shared list where these readings end it (else to a copy of them; a copy too once the
    dropped prefix outgrows the kept ones, so that the list stays within twice them). Otherwise every
    one is tested, as a tuple's always was (a reading out of order, a clock shift's tuple)."""
    t = reading[0]
    if type(readings) is KeptReadings and readings.ordered:
        log, start, stop = readings._log, readings._start, readings._stop  # not its methods: 3.3 -> 2.1 us
        if start == stop or log[stop - 1][0] <= t:
            while start < stop and log[start][0] < oldest:
                start += 1
            if stop != len(log) or start > stop - start:
                log, start, stop = log[start:stop], 0, stop - start
            log.append(reading)
            return KeptReadings(log, start, stop + 1, True)
    kept = [w for w in readings if w[0] >= oldest]
    ordered = all(a[0] <= b[0] for a, b in itertools.pairwise(kept)) and (not kept or kept[-1][0] <= t)
    kept.append(reading)
    return KeptReadings(kept, 0, len(kept), ordered)


class HealthMonitor:
    """The monitor (the module docstring) over a batch of ``batch_shape`` filters."""

    def __init__(self, batch_shape: tuple[int, ...]) -> None:
        self.batch_shape = batch_shape
        self._ops = decisions_for(batch_shape)
        """The decisions' operations (:mod:`.masks`: numpy's over a batch, Python's for one filter)."""
        self.counters: Counter[str] = Counter()
        self._bounds: dict[int, float] = {}
        self.reset()

    def configure(self, config: EstimatorConfig) -> None:
        self.enabled = config.health_enabled
        self.window = config.health_window
        self.probability = config.health_probability
        self.reinit_s = config.health_reinit_s
        self.agreements_needed = config.health_agreements
        self.refusal_run = config.health_refusal_run
        self.history_s = config.history_s
        self._change_bounds = {size: chi2_quantile(config.gating_probability, size) for size in range(1, 7)}
        self._bounds = {}
        self._priors: dict[int, np.ndarray] = {}
        self._config = config

    def reset(self) -> None:
        """Consistent, nothing seen (the counters stay). One filter's doubt and due are a Python float
        and bool (:mod:`.masks`' plain decisions: 0-d arrays made each mask after them NumPy's)."""
        if self.batch_shape == ():
            self.state = HealthState(math.nan, False, {}, {}, {}, {})
        else:
            self.state = HealthState(np.full(self.batch_shape, np.nan),
                                     np.zeros(self.batch_shape, dtype=bool), {}, {}, {}, {})

    @property
    def status(self) -> str:
        """``in_doubt`` when any filter of the batch is, else ``consistent`` (:data:`HEALTH_STATES`)."""
        return "in_doubt" if not np.all(np.isnan(self.state.doubt_since)) else "consistent"

    def _bound(self, dof: int) -> float:
        """The window's ``sum d^2`` beyond which it is inconsistent, for ``dof`` summed dimensions."""
        if dof not in self._bounds:
            self._bounds[dof] = chi2_quantile(self.probability, dof)
        return self._bounds[dof]

    def monitors(self, obs) -> bool:
        """Whether ``obs``'s sensor is watched (enabled, and its model did not mark it
        ``Role.UNMONITORED``)."""
        return self.enabled and _watch(obs.role).monitored

    def _refusals(self, obs, refused: np.ndarray, nu) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(run, innovation, S)`` of ``obs``'s sensor with this decision (``refused`` the gate's
        test over the batch, ``nu`` its innovation): the run zero where it was accepted or has never
        been; the innovation and ``S`` the first refused one's."""
        s, ops = self.state, self._ops
        agreed = s.agreed.get(obs.key, False)
        run_before, first, first_s = s.refusals.get(obs.key, (0, nu.innovation, nu.s))
        run = ops.where(refused & agreed, run_before + 1, 0)
        starts = run == 1
        if not ops.count(starts) and np.shape(first) == np.shape(nu.innovation):
            # No run starts (the usual accepted update): the first refused ones as they were (never
            # changed in place: shared), not copied by np.where.
            return run, first, first_s
        return run, ops.select(starts, nu.innovation, first, 1), ops.select(starts, nu.s, first_s, 2)

    def suspects(self, obs, refused: np.ndarray, recover: np.ndarray, nu) -> tuple[np.ndarray, tuple | None]:
        """Where the estimate, not the sensor, is suspect, before the update (the gate then forces
        it in, :meth:`~sins_ukf_core.gate.Gate.apply`): a forced recovery; or the
        ``health_refusal_run``-th refusal in a row, or any later one, of a sensor that had agreed
        (an honest sensor at the 0.9995 gate: probability ~1e-10 for 3 in a row) whose innovation
        has moved since the run's first beyond the gate's quantile, ``(nu - nu_1)^T (S + S_1)^-1
        (nu - nu_1)`` (``S + S_1`` overstates the change's covariance: the filter's error is shared).
        A sensor's own jump that stays (multipath, a 50 m step) keeps its innovation and is not
        suspect before ``gate_recovery_s``; a diverging estimate moves it (seconds after a 1 s gyro
        burst, standing still: 5, 12, 25 m). False everywhere when not monitored. With it, the
        sensor's run of refusals with this decision (:meth:`_refusals`, for :meth:`observe`; None
        when not monitored)."""
        if not self.monitors(obs):
            return self._ops.none(refused), None
        refusals = run, first, first_s = self._refusals(obs, refused, nu)
        long = run >= self.refusal_run
        if not self._ops.count(long):  # no run long enough: how far the innovation moved is not asked
            return recover | long, refusals
        change = (nu.innovation - first)[..., None]
        moved = (np.swapaxes(change, -1, -2) @ np.linalg.solve(nu.s + first_s, change))[..., 0, 0]
        return recover | (long & (moved > self._change_bounds[obs.size])), refusals

    def observe(self, model: StrapdownModel, obs, d2: np.ndarray, accept: np.ndarray, recover: np.ndarray,
                agree: np.ndarray, suspect: np.ndarray, refusals: tuple | None, p: np.ndarray,
                counting: bool) -> np.ndarray:
        """One gate decision on ``obs`` (``d2`` its squared Mahalanobis distances, ``accept``,
        ``recover``, ``agree`` the gate's masks over the batch; ``suspect`` and ``refusals``
        :meth:`suspects`', ``suspect`` already inflated before the update); returns ``P`` (updated
        where ``accept``), inflated where the window's test says so."""
        if not self.enabled:
            return p
        watch = _watch(obs.role)
        if watch.odometer:
            self._keep_wheel_speed(obs)
        if not watch.monitored:
            return p
        s, ops, key = self.state, self._ops, obs.key
        fixes, velocity, previous = s.fixes, s.velocity, s.previous_velocity
        if watch.fix:
            fixes = (s.fixes + (obs,))[-3:]
        elif watch.velocity:
            velocity, previous = obs, s.velocity
        normal = accept & ops.negated(recover)
        window = s.windows.get(key, ())
        if ops.count(normal):
            # one filter's d^2 a float, not a 0-d array: the window's sum below is the same float64
            # additions in the same order, a tenth of the cost (a batch's stays an array)
            window = (window + ((ops.where(normal, d2, 0.0), obs.size),))[-self.window:]
        # health_probability 1 (the default) is the test off: its bound is inf, the sums not made
        windowed = (len(window) == self.window and self.probability < 1.0
                    and sum(w for w, _ in window) > self._bound(sum(size for _, size in window)))
        run = ops.where(agree & normal, s.agreements.get(key, 0) + 1, 0)
        in_doubt = ops.negated(ops.isnan(s.doubt_since))
        windowed = windowed & normal
        evidence = (suspect & accept) | windowed
        start = evidence & ops.negated(in_doubt)
        refusal_run, first, first_s = refusals
        refusals = (ops.where(suspect, 0, refusal_run), first, first_s)
        agreed = s.agreed.get(key, False) | normal
        consistent_again = in_doubt & (run >= self.agreements_needed) & ops.negated(evidence)
        t = ops.number(obs.t)  # a Python float for one filter, as the masks
        doubt_since = ops.where(start, t, ops.where(consistent_again, np.nan, s.doubt_since))
        # Inflation did not restore consistency when, in doubt, an update is suspect again or is
        # accepted without agreeing (beyond the gate's 95 % quantile with the inflated covariance):
        # escalate at once; else when the doubt has lasted health_reinit_s.
        due = ((ops.negated(ops.isnan(doubt_since)) & (t - doubt_since >= self.reinit_s) & accept)
               | (in_doubt & ((suspect & accept) | (normal & ops.negated(agree)))) | s.reinit_due)
        if ops.count(start):
            window = ()
        self.state = HealthState(doubt_since, due, s.windows | {key: window},
                                 s.agreements | {key: run}, s.refusals | {key: refusals},
                                 s.agreed | {key: agreed}, fixes, velocity, previous,
                                 s.wheel_speeds)
        if counting:
            self.counters["inconsistent"] += ops.count(start)
            self.counters["inflated"] += ops.count(evidence)
            self.counters["consistent_again"] += ops.count(consistent_again)
        if not ops.count(windowed):
            return p
        return self.inflated(model, p, windowed)

    def _keep_wheel_speed(self, obs) -> None:
        """Keep a wheel reading's forward speed (body x, where it measures it) of the last
        ``history_s``: those older than ``obs.t - history_s`` dropped, the rest in the order they came
        (:func:`kept_readings`)."""
        axes = obs.predict.keywords.get("axes", ())
        if 0 not in axes:
            return
        i = axes.index(0)
        state, t = self.state, obs.t
        kept = kept_readings(state.wheel_speeds, (t, np.asarray(obs.y)[..., i], np.asarray(obs.r)[..., i, i]),
                             t - self.history_s)
        # the state with these speeds: _make of its fields (_replace: 1.2 against 0.5 us)
        self.state = state._make(state[:_WHEEL_SPEEDS] + (kept,) + state[_WHEEL_SPEEDS + 1:])

    def priors(self, model: StrapdownModel) -> np.ndarray:
        """``(m,)`` the least variances inflation leaves, in the filter's error coordinates (0 where
        it does not touch: position and the carried or measured blocks)."""
        key = id(model)
        if key not in self._priors:
            c = self._config
            std = {"v_e": c.health_velocity_std_m_s, "q_eb": c.health_attitude_std_deg * DEG,
                   "s_a": c.initial_scale_factor_std, "s_g": c.initial_scale_factor_std,
                   "b_a": c.initial_accel_bias_std_m_s2, "b_g": c.initial_gyro_bias_std_rad_s}
            self._priors[key] = _per_component(model, std, 0.0)
        return self._priors[key]

    def inflated(self, model: StrapdownModel, p: np.ndarray, where: np.ndarray | bool) -> np.ndarray:
        """``P`` with every variance below its prior raised to it by adding the difference on the
        diagonal (positive semi-definite added: ``P`` stays positive definite). Added, not scaled:
        the doubt is new and correlated with nothing; scaled rows and columns kept the correlations
        of before the fault, and the forced fix's position update then took the velocity's
        inflation back (measured, 1 s gyro burst standing still: a velocity std of 4 m/s published
        with the estimate 24 m/s off)."""
        diagonal = np.diagonal(p, 0, -2, -1)
        added = np.where(np.asarray(where)[..., None], np.maximum(self.priors(model) - diagonal, 0.0), 0.0)
        return p + added[..., :, None] * np.eye(diagonal.shape[-1])

    def shift(self, delta_s: float) -> None:
        """The filter's time moved by ``delta_s`` (s) onto a new clock (:mod:`.clock`): the stamps kept
        move with it."""
        s = self.state
        moved = [dataclasses.replace(obs, t=obs.t + delta_s) for obs in s.fixes]
        velocity, previous = (None if v is None else dataclasses.replace(v, t=v.t + delta_s)
                              for v in (s.velocity, s.previous_velocity))
        wheel = tuple((t + delta_s, speed, variance) for t, speed, variance in s.wheel_speeds)
        self.state = s._replace(doubt_since=s.doubt_since + delta_s, fixes=tuple(moved), velocity=velocity,
                                previous_velocity=previous, wheel_speeds=wheel)

    def reinitialised(self) -> None:
        """The estimator re-initialised the filters due: they are in doubt from now, afresh."""
        s = self.state
        due = s.reinit_due
        self.counters["reinitialised_by_health"] += int(np.sum(due))
        self.state = HealthState(self._ops.where(due, np.nan, s.doubt_since), self._ops.none(due), {}, {}, {},
                                 s.agreed, s.fixes, s.velocity, s.previous_velocity, s.wheel_speeds)


def _per_component(model: StrapdownModel, std_by_block: dict, default: float) -> np.ndarray:
    """``(m,)`` variances in the filter's error coordinates from stds per block (additive attitude:
    its quaternion components take half the angle, ``dq = dtheta / 2``)."""
    layout = model.layout
    variance = np.full(layout.error_dim, default)
    for block in layout.blocks:
        if block.carried or block.name not in std_by_block:
            continue
        std = std_by_block[block.name]
        if block.name == "q_eb" and layout.attitude == "additive":
            std = std / 2.0
        variance[layout.error[block.name]] = std**2
    return variance


class CovarianceCeilings:
    """The largest variance of each error component of ``model`` (``ceiling_*`` parameters)."""

    def __init__(self, model: StrapdownModel, config: EstimatorConfig) -> None:
        c = config
        std = {"r_e": c.ceiling_position_std_m, "v_e": c.ceiling_velocity_std_m_s,
               "q_eb": c.ceiling_attitude_std_deg * DEG, "s_a": c.ceiling_scale_factor_std,
               "s_g": c.ceiling_scale_factor_std, "b_a": c.ceiling_accel_bias_std_m_s2,
               "b_g": c.ceiling_gyro_bias_std_rad_s}
        self.variance = _per_component(model, std, math.inf)
        self.applied = 0

    def bound(self, p: np.ndarray, counting: bool) -> np.ndarray:
        """``P`` with each variance past its ceiling brought to it and that component's
        covariances with every other zeroed; the same object where none is (the usual case costs
        one comparison of the diagonal). ``counting`` false when the history is run again
        (counted in ``applied`` the first time).

        A variance at its ceiling says the component is unknown: its correlations, built while it
        grew that far, are worth nothing. Kept (rows and columns scaled, ``D P D``: positive
        definite in exact arithmetic) they left ``P`` conditioned beyond double precision (found
        by fuzzing: a position variance of 2e14 m^2 and a velocity's 1e8 m^2/s^2 correlated by
        the step beside attitude variances of 3e-4: an eigenvalue of -6e-8). Zeroed, ``P`` is the
        ceilings' diagonal beside the other components' block, a principal block of ``P``:
        positive definite, its conditioning theirs."""
        diagonal = np.diagonal(p, 0, -2, -1)
        over = diagonal > self.variance
        if not over.any():
            return p
        self.applied += int(counting)
        kept = np.where(~over[..., :, None] & ~over[..., None, :], p, 0.0)
        bounded = kept + np.where(over, self.variance, 0.0)[..., :, None] * np.eye(p.shape[-1])
        # The others' block keeps P's conditioning, which a fault may have pushed past double
        # precision (fuzzing: a fix 1.7e11 m off accepted, an eigenvalue of -1e-8 beside 1.3e6):
        # the eigenvalues floored at 1e-12 of the others' largest variance (as the filter's own
        # repair, robust_cholesky, floors), on this rare path only.
        values, vectors = np.linalg.eigh(bounded)
        floor = np.maximum(EIGEN_FLOOR * np.max(np.diagonal(kept, 0, -2, -1), axis=-1, keepdims=True), 1e-300)
        if not np.any(values < floor):
            return bounded
        return symmetrize((vectors * np.maximum(values, floor)[..., None, :]) @ np.swapaxes(vectors, -1, -2))
