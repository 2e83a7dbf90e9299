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
it propagates (:meth:`~sins_ukf_core.compiled.CompiledStep.advance`'s ``cross``; equal to the numpy
``predict_errors_cross`` to test/test_compiled.py's tolerance, test/test_smoother.py). An interval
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
chunk first and writes the smoothed states, a chunk at a time, for
:meth:`SmoothingEstimator.smoothed_in_order` to give them back oldest first. ``Transition.nbytes``
is the cost of one step in memory (``3 m^2 + 2 n + 2`` doubles: 11.1 kB at 21 states; about 7 kB
of it on disk). The backward recursion over the intervals without an update is compiled
(:mod:`.compiled.smoothing`; :func:`backward_run_numpy` without numba).

The input formulation (15 and 21 states) only: the measurement formulation's step updates with
the reading *before* it propagates (``imu_role: measurement``, ``second_order``), so its one-step
prediction is not the filter's; :class:`SmoothingEstimator` refuses it with a clear error.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import compiled
from .config import EstimatorConfig
from .estimator import Estimator
from .linalg import solve_positive_definite, symmetrize
from .measurements import Observation
from .ukf import SigmaPointFilter


class CrossCovarianceFilter(SigmaPointFilter):
    """A :class:`SigmaPointFilter` whose predictions also give the cross covariance, chained over
    the predictions since :meth:`begin` (one reading interval's sub-steps)."""

    def begin(self) -> None:
        self.cross: np.ndarray | None = None
        self.predicted: tuple[np.ndarray, np.ndarray] | None = None

    def predict_errors(self, x, p, propagate_errors, q, about_centre=False):
        x_new, p_new, cross = self.predict_errors_cross(x, p, propagate_errors, q, about_centre)
        if self.cross is None:
            self.cross = cross
        else:  # C_1 (P^-_1)^-1 C_2: the earlier sub-steps' linearisation composed with this one's
            self.cross = self.cross @ solve_positive_definite(self.predicted[1], cross)
        self.predicted = x_new, p_new
        return x_new, p_new


@dataclass
class Transition:
    """One reading interval as the backward pass needs it (the module docstring), errors in the
    filter's coordinates (``m``), states ``(n,)``."""

    t_from: float
    t_to: float
    x: np.ndarray
    p: np.ndarray
    x_pred: np.ndarray
    p_pred: np.ndarray
    cross: np.ndarray

    @property
    def nbytes(self) -> int:
        return 16 + sum(a.nbytes for a in (self.x, self.p, self.x_pred, self.p_pred, self.cross))


_FIELDS = ("t_from", "t_to", "x", "p", "x_pred", "p_pred", "cross")


class TransitionStore:
    """The transitions of a forward pass, newest in memory, the rest on disk (module docstring).

    ``folder``: where the chunks go (None: a temporary folder, removed by :meth:`close`);
    ``chunk``: transitions per file; ``keep_s``: how far back (s) a replay may rewrite. In memory
    the transitions are rows of preallocated arrays (``2 chunk`` of them: the oldest ``chunk`` go to
    disk, one ``.npy`` file per field, when they ended more than ``keep_s`` before the newest)."""

    def __init__(self, folder: str | Path | None = None, chunk: int = 4096, keep_s: float = 1.0) -> None:
        self._own = folder is None
        self.folder = Path(tempfile.mkdtemp(prefix="sins_ukf_smoother_") if folder is None else folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.chunk, self.keep_s = int(chunk), float(keep_s)
        self._rows: dict[str, np.ndarray] = {}
        self.in_memory = 0
        """Rows of the arrays in use (the newest transitions, oldest first)."""
        self.files: list[Path] = []
        """Each chunk on disk, as the prefix of its files (``prefix_FIELD.npy``), oldest first."""
        self.count = 0
        """Transitions stored (a replay's rewritten ones once)."""
        self.rewritten = 0
        """Transitions a replay dropped and stored again."""
        self.bytes_per_transition = 0
        self.peak_in_memory = 0
        self._last: Transition | None = None

    def add(self, step: Transition) -> None:
        """Store a transition; one starting before the newest's end (a replay) first drops those it
        re-runs (from its start on)."""
        if not self._rows:
            self._rows = {f: np.empty((2 * self.chunk,) + np.shape(getattr(step, f))) for f in _FIELDS}
            self._rows["joined"] = np.zeros(2 * self.chunk, dtype=bool)
            self.bytes_per_transition = step.nbytes
        n, rows, last = self.in_memory, self._rows, self._last
        if n and step.t_from < rows["t_to"][n - 1]:
            keep = int(np.searchsorted(rows["t_from"][:n], step.t_from, side="left"))
            if keep == 0 and self.files:
                raise RuntimeError(f"smoother: a replay from t={step.t_from} s reaches transitions already "
                                   f"on disk (keep_s={self.keep_s} s is shorter than the history)")
            self.rewritten += n - keep
            n, last = keep, None
        for f in _FIELDS:
            rows[f][n] = getattr(step, f)
        # Its start the previous transition's prediction, the very arrays (no update between): the
        # start need not go to disk (:meth:`_write_oldest`).
        rows["joined"][n] = last is not None and step.x is last.x_pred and step.p is last.p_pred and \
            step.t_from == last.t_to
        self._last = step
        self.in_memory = n = n + 1
        self.count += 1
        self.peak_in_memory = max(self.peak_in_memory, n)
        if n == len(rows["t_to"]):
            if rows["t_to"][self.chunk - 1] < step.t_to - self.keep_s:
                self._write_oldest()
            else:  # a history longer than a chunk: more rows rather than a replay that cannot run
                self._rows = {f: np.concatenate((a, np.empty_like(a))) for f, a in rows.items()}

    def _write_oldest(self) -> None:
        """The oldest chunk to disk: every field, but the start (``x``, ``p``) only of the transitions
        that do not start at the previous one's prediction (a third less: most intervals have no
        update), the chunk's first always; then the rows moved up."""
        prefix, rows, c = self.folder / f"forward_{len(self.files):06d}", self._rows, self.chunk
        joined = rows["joined"][:c].copy()
        joined[0] = False
        for f, a in rows.items():
            kept = a[:c][~joined] if f in ("x", "p") else joined if f == "joined" else a[:c]
            np.save(f"{prefix}_{f}.npy", kept)
        for a in rows.values():
            a[:len(a) - c] = a[c:].copy()
        self.files.append(prefix)
        self.in_memory -= c

    def recent(self) -> dict[str, np.ndarray]:
        """The transitions in memory, as arrays (views), oldest first."""
        return {f: self._rows[f][:self.in_memory] for f in _FIELDS}

    def backward(self) -> Iterator[dict[str, np.ndarray]]:
        """The stored transitions in chunks, newest chunk first, each as arrays (``_FIELDS``, a
        leading axis of transitions, oldest first)."""
        if self.in_memory:
            yield self.recent()
        for prefix in reversed(self.files):
            chunk = {f: np.load(f"{prefix}_{f}.npy") for f in (*_FIELDS, "joined")}
            joined = chunk.pop("joined")
            for start, predicted in (("x", "x_pred"), ("p", "p_pred")):
                full = np.empty_like(chunk[predicted])
                full[~joined] = chunk[start]
                full[joined] = chunk[predicted][np.nonzero(joined)[0] - 1]
                chunk[start] = full
            yield chunk

    def disk_bytes(self) -> int:
        """What the store's folder holds on disk (the chunks, and smoothed chunks being read back)."""
        return sum(path.stat().st_size for path in self.folder.glob("*.npy"))

    def close(self) -> None:
        """Remove the chunks (and the folder, when it was made here)."""
        if self._own:
            shutil.rmtree(self.folder, ignore_errors=True)
        else:
            for path in self.folder.glob("*.npy"):
                path.unlink()


@dataclass(frozen=True)
class Smoothed:
    """A smoothed state ``x`` ``(n,)`` and covariance ``p`` ``(m, m)`` (the filter's error
    coordinates) at ``t`` (s)."""

    t: float
    x: np.ndarray
    p: np.ndarray


def smooth(filt: SigmaPointFilter, store: TransitionStore, final: Smoothed | None) -> Iterator[Smoothed]:
    """The smoothed states, newest first: from ``final`` (the filter's last state, at the newest
    transition's end), back through every stored transition (:func:`backward_chunk`). A transition
    that does not end where the later one starts ends a segment, which starts again from its own
    prediction."""
    later = None
    if final is not None:
        yield final
        later = _Later(final.t, final.x, np.zeros(final.p.shape[-1]), final.p)
    for t, x, p in smooth_chunks(filt, store, later):
        for k in range(len(t)):
            yield Smoothed(float(t[k]), x[k], p[k])


def smooth_chunks(filt: SigmaPointFilter, store: TransitionStore,
                  later: _Later | None) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """:func:`smooth`'s states a chunk at a time, as arrays ``(t, x, p)``, newest first (the final
    state not included)."""
    run = _compiled_run() or backward_run_numpy
    for chunk in store.backward():
        later, arrays = backward_chunk(filt, chunk, later, run)
        yield arrays


@dataclass(frozen=True)
class _Later:
    """The smoothed state at ``t`` as the backward recursion carries it: the error ``dx`` about the
    filtered state ``x`` there, and the covariance ``p``."""

    t: float
    x: np.ndarray
    dx: np.ndarray
    p: np.ndarray


def backward_run_numpy(gains: np.ndarray, p: np.ndarray, p_pred: np.ndarray, d_end: np.ndarray,
                       p_end: np.ndarray, dx_out: np.ndarray, p_out: np.ndarray) -> None:
    """:func:`sins_ukf_core.compiled.smoothing.backward_run` in numpy (the reference, and the
    fallback without numba)."""
    d, p_next = d_end, p_end
    for k in range(len(gains) - 1, -1, -1):
        dx_out[k] = d = gains[k] @ d
        p_out[k] = p_next = p[k] + gains[k] @ (p_next - p_pred[k]) @ gains[k].T


def _compiled_run():
    """The compiled backward run, or None where numba is missing or broken (the numpy one runs):
    tried on a one-step run first, so that a kernel that cannot compile falls back here too."""
    try:
        from .compiled.smoothing import backward_run

        eye = np.eye(2)[None]
        backward_run(eye, eye, eye, np.zeros(2), np.eye(2), np.empty((1, 2)), np.empty((1, 2, 2)))
    except Exception:
        return None
    return backward_run


def backward_chunk(filt: SigmaPointFilter, c: dict[str, np.ndarray], later: _Later | None,
                   run=backward_run_numpy) -> tuple[_Later | None, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The unscented RTS steps (module docstring) over one chunk of transitions, newest first, from
    the smoothed state at the chunk's end; ``run``: the recursion over a run of transitions whose
    ends are their predictions (:func:`backward_run_numpy` or the compiled one). The gains ``G = C
    (P^-)^-1`` of the chunk are solved at once (``P^-`` positive definite: the filter's Cholesky
    factored it). Where a transition ends at another state than its prediction (an update there),
    the smoothed error about the prediction is ``local(x^-, retract(x, dx))``; a transition that
    does not end where the later one starts ends a segment, which starts from its prediction."""
    gains = np.ascontiguousarray(np.swapaxes(np.linalg.solve(c["p_pred"], np.swapaxes(c["cross"], -1, -2)),
                                             -1, -2))
    n = len(gains)
    dx, ps, out = np.empty((n, gains.shape[-1])), np.empty(gains.shape), []
    # Whether each transition's end (the next one's start) is its prediction, in time and state.
    joined = np.append((c["t_to"][:-1] == c["t_from"][1:])
                       & np.all(c["x"][1:] == c["x_pred"][:-1], axis=-1), False)
    k_end = n - 1
    while k_end >= 0:
        x_pred = c["x_pred"][k_end]
        if later is None or later.t != c["t_to"][k_end]:
            later = _Later(float(c["t_to"][k_end]), x_pred, np.zeros(dx.shape[-1]), c["p_pred"][k_end])
            out.append((later.t, x_pred, later.p))
        d = (later.dx if np.array_equal(later.x, x_pred) else
             filt.local(x_pred, filt.retract(later.x, later.dx)[None, :])[0])
        k0 = k_end
        while k0 > 0 and joined[k0 - 1]:
            k0 -= 1
        run(gains[k0:k_end + 1], c["p"][k0:k_end + 1], c["p_pred"][k0:k_end + 1], np.ascontiguousarray(d),
            np.ascontiguousarray(later.p), dx[k0:k_end + 1], ps[k0:k_end + 1])
        out.extend(range(k_end, k0 - 1, -1))
        later = _Later(float(c["t_from"][k0]), c["x"][k0], dx[k0], ps[k0])
        k_end = k0 - 1
    xs, ps = filt.project(filt.retract(c["x"], dx)), symmetrize(ps)
    if len(out) == n:  # no segment ends in the chunk: the rows in reverse
        return later, (c["t_from"][::-1], xs[::-1], ps[::-1])
    rows = [(c["t_from"][item], xs[item], ps[item]) if not isinstance(item, tuple) else item for item in out]
    return later, tuple(np.array(column) for column in zip(*rows, strict=True))


class SmoothingEstimator(Estimator):
    """An :class:`Estimator` that stores what the backward pass needs after every reading interval
    (:class:`TransitionStore`), and smooths at the end (:meth:`smoothed`). The forward results are
    the estimator's own, unchanged."""

    def __init__(self, config: EstimatorConfig | None = None, store: TransitionStore | None = None) -> None:
        config = config or EstimatorConfig()
        if config.imu_role != "input":
            raise ValueError("smoother: the input formulation only (imu_role: input, 15 or 21 states); the "
                             "measurement formulation updates before it propagates (sins_ukf_core.smoother)")
        super().__init__(config)
        self.store = store or TransitionStore(keep_s=max(config.history_s, 0.0) + 1.0)
        self.numpy_predictions = 0
        """Transitions predicted in numpy (the step's backend is, or the kernel handed it over)."""

    def reset(self) -> None:
        super().reset()
        self._cross_filter = CrossCovarianceFilter(self.model.error_dim, self.model.retract, self.model.local,
                                                   self.config.ukf_alpha, self.config.ukf_beta,
                                                   self.config.ukf_kappa, project=self.model.project)

    def _run_step(self, t: float, y: np.ndarray, r: np.ndarray, use_reading: bool, aids: list[Observation],
                  counting: bool | tuple[Observation, ...], substeps: int | None = None) -> bool:
        x, p, t_from = self.x, self.p, self.t
        if not super()._run_step(t, y, r, use_reading, aids, counting, substeps):
            return False
        self.store.add(self._transition(t_from, x, p, t, y, r, use_reading))
        return True

    def _bind_step(self) -> None:
        """The forward step as the estimator binds it; where it is compiled, through
        :meth:`_advance_keeping`, which asks the kernel for the cross covariance too."""
        super()._bind_step()
        self._cross_step, self._last_advance = None, None
        if self.step_backend == "compiled":
            self._cross_step = compiled.CompiledStep(self.model, self.filter, compiled.load())
            self._forward_advance, self._advance = self._advance, self._advance_keeping

    def _advance_keeping(self, filt: SigmaPointFilter, x: np.ndarray, p: np.ndarray, dt: float,
                         y: np.ndarray, r: np.ndarray, use_reading: bool,
                         substeps: int) -> tuple[np.ndarray, np.ndarray] | None:
        """The compiled forward step, its cross covariance kept with its inputs (:meth:`_transition`
        takes it when the call covered the whole interval); where the kernel hands the step over, the
        estimator's own step, as without smoothing."""
        cross = np.empty((self.model.error_dim,) * 2)
        advanced = self._cross_step.advance(filt, x, p, dt, y, r, use_reading, substeps, cross)
        if advanced is None:
            self._last_advance = None
            return self._forward_advance(filt, x, p, dt, y, r, use_reading, substeps)
        self._last_advance = x, dt, y, advanced, cross
        return advanced

    def _transition(self, t_from: float, x: np.ndarray, p: np.ndarray, t: float, y: np.ndarray,
                    r: np.ndarray, use_reading: bool) -> Transition:
        """The prediction of ``(x, P)`` from ``t_from`` over the reading interval to ``t`` with its
        cross covariance: the forward step's own where it made the interval in one compiled call (no
        update inside it), else a compiled prediction, else (numpy backend, or the kernel handed the
        step over) numpy's; gravity's linearisation left as the forward step left it."""
        dt, last = t - t_from, self._last_advance
        self._last_advance = None
        if last is not None and last[0] is x and last[1] == dt and last[2] is y:
            return Transition(float(t_from), float(t), x, p, last[3][0], last[3][1], last[4])
        gravity, substeps = self.model.cloud_gravity, self._substeps(dt)
        saved, predicted = gravity.saved, None
        cross = np.empty((self.model.error_dim,) * 2)
        if self._cross_step is not None:
            predicted = self._cross_step.advance(self.filter, x, p, dt, y, r, use_reading, substeps, cross)
        if predicted is None:
            filt = self._cross_filter
            repairs = filt.repairs
            filt.begin()
            self.model.advance(filt, x, p, dt, y, r, use_reading, substeps)
            self.filter.repairs += filt.repairs - repairs
            self.numpy_predictions += 1
            predicted, cross = filt.predicted, filt.cross
        gravity.restore(saved)
        return Transition(float(t_from), float(t), x, p, predicted[0], predicted[1], cross)

    def smoothed(self) -> Iterator[Smoothed]:
        """The smoothed states, newest first (:func:`smooth`), the last one the filter's own."""
        final = None if self.x is None else Smoothed(float(self.t), self.x, self.p)
        return smooth(self.filter, self.store, final)

    def smoothed_in_order(self) -> Iterator[Smoothed]:
        """:meth:`smoothed` oldest first: the backward pass's chunks written to the store's folder,
        then read back newest file first (memory: a chunk or two)."""
        final = None if self.x is None else _Later(float(self.t), self.x, np.zeros(self.p.shape[-1]), self.p)
        names = []
        for index, arrays in enumerate(smooth_chunks(self.filter, self.store, final)):
            names.append(self.store.folder / f"smoothed_{index:06d}")
            for name, a in zip("txp", arrays, strict=True):
                np.save(f"{names[-1]}_{name}.npy", a)
        for prefix in reversed(names):
            t, x, p = (np.load(f"{prefix}_{name}.npy") for name in "txp")
            for k in range(len(t) - 1, -1, -1):
                yield Smoothed(float(t[k]), x[k], p[k])
            for name in "txp":
                Path(f"{prefix}_{name}.npy").unlink()
        if final is not None:
            yield Smoothed(final.t, final.x, final.p)
