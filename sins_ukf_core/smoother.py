"""Forward-backward smoothing: the unscented Rauch-Tung-Striebel smoother (Saerkkae 2008) over the
error state of the sigma-point filter, for post-processing a whole recording.

The forward pass is the filter as it runs live (:class:`SmoothingEstimator` is an
:class:`~sins_ukf_core.estimator.Estimator`, same steps, same updates, same results). After every
reading interval ``k -> k+1`` (``t_k`` to ``t_{k+1}``, s) it stores one :class:`Transition`:

- the filtered state ``x_k`` and covariance ``P_k``: the state at ``t_k`` after every update at
  that stamp (an aiding update fused at once, a heading alignment, the covariance ceilings);
- the predicted ``x^-_{k+1}``, ``P^-_{k+1}``: ``x_k`` propagated over the interval with the
  interval's reading and no update, from the sigma points of ``P_k`` (the filter's own prediction);
- the cross covariance ``C_k`` of the error at ``k`` and the predicted error at ``k+1``,
  ``sum_i w_i s_i e_i^T`` over the same sigma points
  (:meth:`~sins_ukf_core.ukf.SigmaPointFilter.predict_errors_cross`). An interval of several
  sub-steps chains them, ``C = C_1 (P^-_1)^-1 C_2 ...`` (the composition of their statistical
  linearisations).

Where the cross covariance comes from: the compiled step's kernel writes it from the sigma points
it propagates (:meth:`~sins_ukf_core.compiled.CompiledStep.advance`'s ``cross``, and in the
measurement formulation its ``inner`` node; equal to the numpy ``predict_errors_cross`` to
test/test_compiled.py's tolerance, test/test_smoother.py, test/test_compiled_kernels.py). An interval
the forward step made in one call (no update inside it: most) keeps that call's prediction and
cross covariance; one with an update inside it is predicted once more from its start, without the
update (one more compiled call); where the kernel hands a step to numpy (a covariance that needs
the repair, the ``rk4`` integrator, no numba) the prediction is numpy's
(:class:`CrossCovarianceFilter`), counted in ``SmoothingEstimator.numpy_predictions``.

Error state. The covariances live in the filter's error coordinates about each step's own
nominal (:meth:`~sins_ukf_core.mechanization.StrapdownModel.retract`, multiplicative by default:
``dr_e`` m and ``dv_e`` m/s in ECEF axes, ``dtheta_b`` rad as a rotation vector in body axes with
``q_eb = q_hat_eb o exp(dtheta_b)``, the sensor errors additive in their units). The prediction's
mean is its central point (the error-state filter's nominal, ``about_centre``), so the predicted
error mean is zero about ``x^-_{k+1}``. The backward step, from the smoothed ``x^s_{k+1}``,
``P^s_{k+1}``::

    G_k     = C_k (P^-_{k+1})^-1
    dx      = G_k local(x^-_{k+1}, x^s_{k+1})       (the smoothed state's error about the prediction)
    x^s_k   = retract(x_k, dx)
    P^s_k   = P_k + G_k (P^s_{k+1} - P^-_{k+1}) G_k^T

``P^s_{k+1}`` is held in the coordinates about the filtered nominal at ``k+1`` and ``P^-_{k+1}`` in
those about the predicted one; the two nominals differ by the update at ``k+1`` (a rotation of the
update's size, where there is one), and the Jacobian between the two tangent spaces is taken as
the identity, as the filter's own update does (it retracts its correction without a reset
Jacobian). The attitude correction is a rotation in body axes at ``t_k``, never a sum of quaternions.

Aiding inside an interval: the filtered value at ``k+1`` holds it, the prediction does not; an
update at ``t_a`` inside ``(t_k, t_{k+1}]`` (at most one reading interval, 5 ms at 200 Hz) is thus
taken as if it were at ``t_{k+1}`` by the backward pass only. A late measurement re-runs the kept
history (:meth:`Estimator._replay`): the transitions it re-runs are dropped and stored again.
A restart across a long gap (``max_gap_s``) ends a segment: each is smoothed on its own, its last
state the last prediction (the filtered state before the gap is not kept).

Memory: :class:`TransitionStore` keeps the newest transitions in memory (at least ``history_s``
of them, for a replay) and writes the rest to disk in chunks of ``chunk`` transitions, without the
start of one that starts at the previous one's prediction; the backward pass reads them newest
chunk first, and :meth:`SmoothingEstimator.smoothed_in_order` keeps the last smoothed chunks it
gets in memory (the oldest states) and writes the ones before to disk, to give them all back
oldest first. ``Transition.nbytes`` is the cost of one step in memory (``3 m^2 + 2 n + 2``
doubles: 11.1 kB at 21 states; about 5.4 kB of it on disk: the cross covariance, the prediction,
its covariance's upper triangle). The backward recursion over the intervals without an update is
compiled (:func:`.compiled.smoothing.backward_run`; :func:`backward_run_numpy` without numba).

The measurement formulation (16 and 28 states, ``imu_role: measurement``) is smoothed over the
filter's own sequence of predictions and updates, from what the compiled step writes besides its
result (:func:`.compiled.step.advance_measurement`: the cross covariance, the node its predictions
start from, ``P + Q``; numpy's step where there is none). Its ``study`` step predicts, then
updates with the reading at ``t_{k+1}``: one transition, the IMU update at its end as an aiding
update is. Its ``second_order`` (and ``rk4``) step adds the process noise ``Q``, updates with the
reading, then propagates position, velocity and attitude without noise: two transitions, ``x_k ->
(x_k, P_k + Q)`` (cross covariance ``P_k``) and, from the updated state ``u`` (an *inner* node:
position, velocity and attitude still at ``t_k``, the rates at ``t_{k+1}``; smoothed through, not
given out), its propagation to ``t_{k+1}`` with the sigma points' cross covariance. On a linear
model that is the closed-form RTS smoother over the updated nodes (test/test_smoother.py).

Where the filter adds uncertainty at an update on purpose (a Schmidt consider update: the wheel
speed's ``attitude_considered``, the 28-state IMU update of the sensor errors; the gate's recovery
widening) its covariance there is not below the prediction, which the RTS step assumes; the
backward pass takes the excess as process noise entering at that node
(:func:`widened_predictions`, counted in ``TransitionStore.widened``).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from functools import partial
from itertools import chain
from pathlib import Path

import numpy as np

from . import compiled
from .config import ConfigError, EstimatorConfig
from .estimator import Estimator
from .linalg import solve_positive_definite, symmetrize
from .measurements import Observation
from .results import Counting, StepRun
from .transitions import SCRATCH, Transition, TransitionStore, buffer, small_pages
from .ukf import SigmaPointFilter
from .widening import widened_predictions


class CrossCovarianceFilter(SigmaPointFilter):
    """A :class:`SigmaPointFilter` whose predictions also give the cross covariance, chained over
    the predictions since :meth:`begin` (one reading interval's sub-steps); ``start`` is the first
    prediction's ``(x, P)``, and ``prior`` the ``(x, P)`` an update met before any prediction (the
    measurement formulation's IMU update, which comes first in its ``second_order`` step), None
    where there was none."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.begin()

    def begin(self) -> None:
        self.cross: np.ndarray | None = None
        self.predicted: tuple[np.ndarray, np.ndarray] | None = None
        self.start: tuple[np.ndarray, np.ndarray] | None = None
        self.prior: tuple[np.ndarray, np.ndarray] | None = None

    def update_direct(self, x, p, *args, **kwargs):
        if self.predicted is None and self.prior is None:
            self.prior = x, p
        return super().update_direct(x, p, *args, **kwargs)

    def update_unscented(self, x, p, *args, **kwargs):
        if self.predicted is None and self.prior is None:
            self.prior = x, p
        return super().update_unscented(x, p, *args, **kwargs)

    def predict_errors(self, x, p, propagate_errors, q, about_centre=False):
        x_new, p_new, cross = self.predict_errors_cross(x, p, propagate_errors, q, about_centre)
        if self.cross is None:
            self.start, self.cross = (x, p), cross
        else:  # C_1 (P^-_1)^-1 C_2: the earlier sub-steps' linearisation composed with this one's
            self.cross = self.cross @ solve_positive_definite(self.predicted[1], cross)
        self.predicted = x_new, p_new
        return x_new, p_new


@dataclass(frozen=True)
class Smoothed:
    """A smoothed state ``x`` ``(n,)`` and covariance ``p`` ``(m, m)`` (the filter's error
    coordinates) at ``t`` (s)."""

    t: float
    x: np.ndarray
    p: np.ndarray


def smooth(filt: SigmaPointFilter, store: TransitionStore, final: Smoothed | None,
           spec: np.ndarray | None = None) -> Iterator[Smoothed]:
    """The smoothed states, newest first: from ``final`` (the filter's last state, at the newest
    transition's end), back through every stored transition (:func:`backward_chunk`). A transition
    that does not end where the later one starts ends a segment, which starts again from its own
    prediction. ``spec``: the model's (:func:`.compiled.make_spec`), for the compiled recursion
    (None: numpy's, through ``filt``'s ``local`` and ``retract``)."""
    later = None
    if final is not None:
        yield final
        later = _Later(final.t, final.x, np.zeros(final.p.shape[-1]), final.p, final.p)
    for t, x, p in smooth_chunks(filt, store, later, spec):
        for k in range(len(t)):
            yield Smoothed(float(t[k]), x[k], p[k])


def smooth_chunks(filt: SigmaPointFilter, store: TransitionStore, later: _Later | None,
                  spec: np.ndarray | None = None) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """:func:`smooth`'s states a chunk at a time, as arrays ``(t, x, p)``, newest first (the final
    state not included)."""
    kernels = None if spec is None else compiled.load_smoothing()
    run = partial(backward_run_numpy, filt) if kernels is None else partial(kernels.backward_run, spec)
    store.widened = 0
    chunks, buffers = store.backward(), {}
    while True:
        with small_pages():  # the chunk's reading and arrays (not the caller's between the chunks)
            chunk = next(chunks, None)
            if chunk is None:
                return
            # Memory reused by the chunks from disk, all of one size (the one in memory, up to two
            # chunks' rows, in new arrays: buffers of its size held on raised the peak by 25-70 MB).
            later, arrays, widened = backward_chunk(filt, chunk, later, run, kernels,
                                                    buffers if len(chunk["t_to"]) == store.chunk else None)
        store.widened += widened
        yield arrays


@dataclass(frozen=True)
class _Later:
    """The smoothed state at ``t`` as the backward recursion carries it: the error ``dx`` about the
    filtered state ``x`` there, and the covariance ``p``; ``p_filtered``: the filtered one there."""

    t: float
    x: np.ndarray
    dx: np.ndarray
    p: np.ndarray
    p_filtered: np.ndarray


def backward_run_numpy(filt: SigmaPointFilter, gains: np.ndarray, p: np.ndarray, p_pred: np.ndarray,
                       x: np.ndarray, x_pred: np.ndarray, x_end: np.ndarray, d_end: np.ndarray,
                       p_end: np.ndarray, dx_out: np.ndarray, p_out: np.ndarray) -> None:
    """:func:`sins_ukf_core.compiled.smoothing.backward_run` in numpy, through ``filt``'s ``local`` and
    ``retract`` (the reference, and the fallback without numba or a model)."""
    d, p_next = d_end, p_end
    for k in range(len(gains) - 1, -1, -1):
        x_next = x_end if k == len(gains) - 1 else x[k + 1]
        if not np.array_equal(x_next, x_pred[k]):  # an update at the end: d about the prediction
            d = filt.local(x_pred[k], filt.retract(x_next, d)[None, :])[0]
        g = gains[k]
        dx_out[k] = d = g @ d
        p_out[k] = p_next = symmetrize(p[k] + g @ (p_next - p_pred[k]) @ g.T)


def backward_chunk(filt: SigmaPointFilter, c: dict[str, np.ndarray], later: _Later | None,
                   run=None, kernels=None,
                   buffers: dict | None = None) -> tuple[_Later | None, tuple[np.ndarray, ...], int]:
    """The unscented RTS steps (module docstring) over one chunk of transitions, newest first, from
    the smoothed state at the chunk's end; ``run``: the recursion over a segment's transitions
    (:func:`backward_run_numpy` through ``filt``, or the compiled one; None: numpy's), with the gains
    ``G = C (P^-)^-1`` of the chunk solved at once (LAPACK: numpy's batch LU solve, or compiled,
    :func:`.compiled.smoothing.gains`, by Cholesky). Where a transition ends at another state
    than its prediction (an update there), the smoothed error about the
    prediction is ``local(x^-, retract(x, dx))`` and its ``P^-`` as :func:`widened_predictions`
    makes it (how many returned too); a transition that does not end where the later one starts
    ends a segment, which starts from its prediction. ``kernels``: :mod:`.compiled.smoothing`, the
    widening and the gains compiled, into ``buffers``' arrays (:func:`.transitions.buffer`: the
    same memory chunk after chunk; None: numpy's, into new arrays)."""
    run = run or partial(backward_run_numpy, filt)
    # Whether each transition's end (the next one's start) is its prediction, in time and state.
    joined = np.append((c["t_to"][:-1] == c["t_from"][1:])
                       & np.all(c["x"][1:] == c["x_pred"][:-1], axis=-1), False)
    shape = c["p_pred"].shape
    if kernels is None:
        p_pred, widened = widened_predictions(c, joined, later)
        # G^T = (P^-)^-1 C^T, the widened P^- where there is one: one batch solve (LAPACK per matrix)
        gains = np.swapaxes(np.linalg.solve(p_pred, np.swapaxes(c["cross"], -1, -2)), -1, -2)
    else:
        buffers = {} if buffers is None else buffers
        # A chunk from disk is widened in place (its memory is the store's to overwrite: no copy).
        into = c["p_pred"] if c.get(SCRATCH) else buffer(buffers, "widened", shape, rows=True)
        p_pred, widened = widened_predictions(c, joined, later, kernels.widen, into)
        gains = kernels.gains(p_pred, c["cross"], buffer(buffers, "gains", shape, rows=True))
    n, m = c["p"].shape[:2]
    # The smoothed covariances of a chunk with inner nodes are given out as a gather (a new array):
    # written into reused memory, as the gains are (else given out as they are: new memory).
    inner = buffers is not None and bool(c["inner"].any())
    ps = buffer(buffers, "smoothed", shape, rows=True) if inner else np.empty(shape)
    dx, out = np.empty((n, m)), []
    breaks = np.nonzero(c["t_to"][:-1] != c["t_from"][1:])[0]  # transition k ends where k + 1 does not start
    k_end = n - 1
    while k_end >= 0:
        x_pred = c["x_pred"][k_end]
        if later is None or later.t != c["t_to"][k_end]:
            start = c["p_pred"][k_end]
            later = _Later(float(c["t_to"][k_end]), x_pred, np.zeros(m), start, start)
            out.append((later.t, x_pred, later.p))
        before = breaks[breaks < k_end]
        k0 = int(before[-1]) + 1 if len(before) else 0
        run(gains[k0:k_end + 1], c["p"][k0:k_end + 1], p_pred[k0:k_end + 1], c["x"][k0:k_end + 1],
            c["x_pred"][k0:k_end + 1], *(np.ascontiguousarray(a) for a in (later.x, later.dx, later.p)),
            dx[k0:k_end + 1], ps[k0:k_end + 1])
        out.extend(range(k_end, k0 - 1, -1))
        # Copies: a chunk read from disk is overwritten by the next one (TransitionStore.backward).
        later = _Later(float(c["t_from"][k0]), c["x"][k0].copy(), dx[k0], ps[k0].copy(), c["p"][k0].copy())
        k_end = k0 - 1
    xs = filt.project(filt.retract(c["x"], dx))
    if len(out) == n:  # no segment ends in the chunk: the rows in reverse, inner nodes left out
        given = slice(None, None, -1) if not c["inner"].any() else np.nonzero(~c["inner"])[0][::-1]
        return later, (c["t_from"][given], xs[given], ps[given]), widened
    rows = [item if isinstance(item, tuple) else (c["t_from"][item], xs[item], ps[item])
            for item in out if isinstance(item, tuple) or not c["inner"][item]]
    return later, tuple(np.array(column) for column in zip(*rows, strict=True)), widened


SMOOTHED_IN_MEMORY = 32 * 4096
"""Transitions' smoothed states :meth:`SmoothingEstimator.smoothed_in_order` keeps in memory by
default (32 chunks of 4096, the store's chunk before it was 512: the same memory bound)."""


class SmoothingEstimator(Estimator):
    """An :class:`Estimator` that stores what the backward pass needs after every reading interval
    (:class:`TransitionStore`), and smooths at the end (:meth:`smoothed`). The forward results are
    the estimator's own, unchanged."""

    def __init__(self, config: EstimatorConfig | None = None, store: TransitionStore | None = None,
                 calibration: tuple = ()) -> None:
        config = config or EstimatorConfig()
        super().__init__(config, calibration=calibration)
        self.store = store or TransitionStore(keep_s=max(config.history_s, 0.0) + 1.0)
        self.numpy_predictions = 0
        """Intervals predicted in numpy (the step's backend is, or the kernel handed it over)."""

    def reset(self) -> None:
        super().reset()
        self._cross_filter = CrossCovarianceFilter(self.model.error_dim, self.model.retract, self.model.local,
                                                   self.config.ukf_alpha, self.config.ukf_beta,
                                                   self.config.ukf_kappa, project=self.model.project)

    def _run_step(self, t: float, y: np.ndarray, r: np.ndarray, use_reading: bool, aids: list[Observation],
                  counting: Counting, substeps: int | None = None) -> StepRun:
        x, p, t_from = self.x, self.p, self.t
        run = super()._run_step(t, y, r, use_reading, aids, counting, substeps)
        if run.advanced:
            for step in self._transition(t_from, x, p, t, y, r, use_reading):
                self.store.add(step)
        return run

    def _bind_step(self) -> None:
        """The forward step as the estimator binds it; where it is compiled, through
        :meth:`_advance_keeping`, which asks the kernel for the cross covariance too."""
        super()._bind_step()
        if any(c.correlation_time_s is not None for c in self.model.calibration):
            # Its transitions (the kernel's cross covariance) hold every calibration state: a
            # Gauss-Markov state's decay (calibration.gauss_markov_step) is not in them.
            raise ConfigError("calibrate_gnss_position_error_std_m: the smoother does not model the GNSS "
                              "position error state; turn one of them off")
        self._cross_step, self._last_advance = None, None
        if self.step_backend == "compiled":
            self._cross_step = compiled.CompiledStep(self.model, self.filter, compiled.load())
            compiled.load_smoothing()  # its kernels now, not at the store's first chunk
            self._forward_advance, self._advance = self._advance, self._advance_keeping

    def _advance_keeping(self, filt: SigmaPointFilter, x: np.ndarray, p: np.ndarray, dt: float,
                         y: np.ndarray, r: np.ndarray, use_reading: bool,
                         substeps: int) -> tuple[np.ndarray, np.ndarray] | None:
        """The compiled forward step, its cross covariance kept with its inputs (:meth:`_transition`
        takes it when the call covered the whole interval); where the kernel hands the step over, the
        estimator's own step, as without smoothing."""
        cross, inner = self._smoothing_outputs()
        advanced = self._cross_step.advance(filt, x, p, dt, y, r, use_reading, substeps, cross, inner)
        if advanced is None:
            self._last_advance = None
            return self._forward_advance(filt, x, p, dt, y, r, use_reading, substeps)
        self._last_advance = x, dt, y, advanced, cross, inner
        return advanced

    def _smoothing_outputs(self) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
        """What the compiled step writes for the smoother besides its result: the cross covariance
        ``(m, m)``, and in the measurement formulation the inner node and ``P + Q``
        (:meth:`.compiled.CompiledStep.advance`'s ``inner``)."""
        m = self.model.error_dim
        if self.model.imu_role == "input":
            return np.empty((m, m)), None
        return np.empty((m, m)), (np.empty(self.model.layout.state_dim), np.empty((2, m, m)))

    def _transition(self, t_from: float, x: np.ndarray, p: np.ndarray, t: float, y: np.ndarray,
                    r: np.ndarray, use_reading: bool) -> list[Transition]:
        """The prediction of ``(x, P)`` from ``t_from`` over the reading interval to ``t`` with its
        cross covariance: the forward step's own where it made the interval in one compiled call (no
        update inside it), else a compiled prediction, else (numpy backend, or the kernel handed the
        step over) numpy's; gravity's linearisation left as the forward step left it. The
        measurement formulation's: :meth:`_measurement_transitions`."""
        dt, last = t - t_from, self._last_advance
        self._last_advance = None
        own = last[3] if last is not None and last[0] is x and last[1] == dt and last[2] is y else None
        gravity = self.model.cloud_gravity
        saved = gravity.saved
        if own is not None:
            predicted, cross, inner = own, last[4], last[5]
        else:
            predicted, (cross, inner) = None, self._smoothing_outputs()
            if self._cross_step is not None:
                predicted = self._cross_step.advance(self.filter, x, p, dt, y, r, use_reading,
                                                     self._substeps(dt), cross, inner)
        if self.model.imu_role == "measurement":
            steps = self._measurement_transitions(float(t_from), x, p, float(t), y, r, use_reading,
                                                  None if predicted is None else (predicted, cross, inner))
        elif predicted is None:
            filt = self._numpy_prediction(x, p, dt, y, r, use_reading)
            steps = [Transition(float(t_from), float(t), x, p, *filt.predicted, filt.cross)]
        else:
            steps = [Transition(float(t_from), float(t), x, p, predicted[0], predicted[1], cross)]
        gravity.restore(saved)
        return steps

    def _measurement_transitions(self, t_from: float, x: np.ndarray, p: np.ndarray, t: float, y: np.ndarray,
                                 r: np.ndarray, use_reading: bool,
                                 compiled_step: tuple | None) -> list[Transition]:
        """The measurement formulation's interval as the filter makes it (module docstring):
        ``study`` predicts, then updates with the reading at ``t`` (one transition, the update at its
        end, as an aiding update); ``second_order`` adds the process noise, updates with the reading,
        then propagates without noise: two transitions, ``(x, P) -> (x, P + Q)`` (cross covariance
        ``P``) and, from the updated state (an inner node), its propagation to ``t``.
        ``compiled_step``: the compiled step's ``(result, cross, inner)``
        (:meth:`_smoothing_outputs`); None: the step re-run in numpy."""
        if compiled_step is not None:
            predicted, cross, (inner_x, inner_p) = compiled_step
            if self.model.integrator == "study":
                return [Transition(t_from, t, x, p, inner_x, inner_p[0], cross)]
            # Q diagonal (a multiplicative attitude): P + Q kept as Q's diagonal (the kernel's
            # ``q dt``, the same product), the store's rows and disk a matrix less a reading.
            noise = (self._cross_step.process_noise_per_s * (t - t_from) if self.model.multiplicative
                     else None)
            return [Transition(t_from, t_from, x, p, x, inner_p[1], p, noise=noise),
                    Transition(t_from, t, inner_x, inner_p[0], *predicted, cross, inner=True)]
        filt = self._numpy_prediction(x, p, t - t_from, y, r, use_reading)
        first = filt.prior or filt.start
        if first[1] is p:
            return [Transition(t_from, t, x, p, *filt.predicted, filt.cross)]
        return [Transition(t_from, t_from, x, p, first[0], first[1], p),
                Transition(t_from, t, *filt.start, *filt.predicted, filt.cross, inner=True)]

    def _numpy_prediction(self, x: np.ndarray, p: np.ndarray, dt: float, y: np.ndarray, r: np.ndarray,
                          use_reading: bool) -> CrossCovarianceFilter:
        """The model's step from ``(x, P)`` over ``dt`` (s) in numpy through the cross-covariance
        filter (its repairs counted as the forward filter's), counted in ``numpy_predictions``."""
        filt = self._cross_filter
        repairs = filt.repairs
        filt.begin()
        self.model.advance(filt, x, p, dt, y, r, use_reading, self._substeps(dt))
        self.filter.repairs += filt.repairs - repairs
        self.numpy_predictions += 1
        return filt

    def smoothed(self) -> Iterator[Smoothed]:
        """The smoothed states, newest first (:func:`smooth`), the last one the filter's own."""
        final = None if self.x is None else Smoothed(float(self.t), self.x, self.p)
        return smooth(self.filter, self.store, final, compiled.make_spec(self.model))

    def smoothed_in_order(self, memory_chunks: int | None = None) -> Iterator[Smoothed]:
        """:meth:`smoothed` oldest first. The backward pass gives its chunks newest first: the last
        ``memory_chunks`` it gives (the oldest, given out first; None: ``SMOOTHED_IN_MEMORY``
        transitions' worth of the store's chunks) are kept in memory, the ones before them written
        to the store's folder and read back, newest file first, once those are out. Memory: that
        many smoothed states, 3.9 kB a reading at 21 states (500 MB: ten minutes at 200 Hz never
        written; an hour's first 50 minutes are); writing and reading them back is a third of the
        backward pass's time where they do not fit."""
        if memory_chunks is None:
            memory_chunks = max(1, SMOOTHED_IN_MEMORY // self.store.chunk)
        final = (None if self.x is None else
                 _Later(float(self.t), self.x, np.zeros(self.p.shape[-1]), self.p, self.p))
        chunks, names = [], []
        for arrays in smooth_chunks(self.filter, self.store, final, compiled.make_spec(self.model)):
            chunks.append(arrays)
            if len(chunks) > memory_chunks:
                names.append(self.store.folder / f"smoothed_{len(names):06d}")
                for name, a in zip("txp", chunks.pop(0), strict=True):
                    np.save(f"{names[-1]}_{name}.npy", a)
        for t, x, p in chain(reversed(chunks), _read_back(names)):  # lazily: a file at a time
            for k in range(len(t) - 1, -1, -1):
                yield Smoothed(float(t[k]), x[k], p[k])
        if final is not None:
            yield Smoothed(final.t, final.x, final.p)


def _read_back(names: list[Path]) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The smoothed chunks :meth:`SmoothingEstimator.smoothed_in_order` wrote, newest file first,
    each removed once read."""
    for prefix in reversed(names):
        arrays = tuple(np.load(f"{prefix}_{name}.npy") for name in "txp")
        for name in "txp":
            Path(f"{prefix}_{name}.npy").unlink()
        yield arrays
