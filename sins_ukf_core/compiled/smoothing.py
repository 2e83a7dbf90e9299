"""Compiled (numba) kernels of the smoother (:mod:`sins_ukf_core.smoother`): its backward pass's
widening (:func:`widen`), gains (:func:`gains`) and recursion (:func:`backward_run`), and the
store's triangles to and from disk (:func:`upper_triangles`, :func:`symmetric_from`).

Why compiled: the widening of a chunk's predictions (:func:`widen`) is a matrix decomposition at
every transition that ends at a consider update, which at 28 states is every reading
(docs/smoother.md, "Where the filter adds uncertainty at an update"): a Cholesky factor of the
estimated block (15 x 15, :func:`schur_cover`) where the excess vanishes on the considered block,
as a consider update's does, else an eigendecomposition of the ``m x m`` excess. numpy's batch
``eigh`` of such small matrices goes through its OpenBLAS with that library's threads, and on a
machine whose cores are busy their hand-offs cost far more than the arithmetic: 1.7-2.4 ms of CPU
for one 27 x 27 matrix at load 8 on 2 cores, against 36 us for numba's ``eigh`` here (LAPACK's
``syevd`` through scipy, one thread) and 50 us for numpy's with ``OPENBLAS_NUM_THREADS=1``
(measured on this machine; docs/smoother.md, "Speed"). One pass per matrix also replaces the
numpy reference's batch Cholesky that halves the batch where it fails (about ``2 k`` LAPACK calls
from Python when all ``k`` fail, as at 28 states).
"""

from __future__ import annotations

import llvmlite.binding
import numpy as np
from numba import types
from numba.extending import get_cython_function_address

from .cloud import cholesky, kernel, solve_positive_definite
from .step import local, retract, symmetrize

_INT, _DOUBLE = types.CPointer(types.int32), types.CPointer(types.float64)
llvmlite.binding.add_symbol("sins_ukf_dposv",
                            get_cython_function_address("scipy.linalg.cython_lapack", "dposv"))
_dposv = types.ExternalFunction("sins_ukf_dposv", types.void(types.CPointer(types.uint8), _INT, _INT, _DOUBLE,
                                                              _INT, _DOUBLE, _INT, _INT))
"""LAPACK's ``dposv(uplo, n, nrhs, a, lda, b, ldb, info)`` (scipy's OpenBLAS, as numba's own
``np.linalg`` calls), bound by its symbol's name: numba caches a kernel that calls it (a ctypes
function pointer would be a "dynamic global" that no cache keeps); the symbol is added at this
module's import, before any kernel of it is loaded."""

SOURCES_SHA256 = "aa48d978e42170db"
""":func:`sins_ukf_core.compiled.sources_sha256` of :data:`sins_ukf_core.compiled.SMOOTHING_SOURCES`,
the files whose code the kernels here compile in (numba's cache sees only this file); written by
the build (test/test_compiled.py fails while it is stale)."""


@kernel
def widen(p_pred, p, ends, p_last, floor_rel, out):
    """For each transition ``k`` in ``ends``: whether the filtered covariance where it ends (the
    next one's start ``p[k + 1]``; for the chunk's last, ``p_last``) exceeds its prediction
    ``p_pred[k]`` (``(n, m, m)``, symmetric) in some direction by more than the floor
    (``floor_rel`` times the prediction's largest entry), and where it does, the prediction raised
    to cover that excess (:func:`schur_cover` where it applies, else the positive eigen-part of
    ``P - P^-``); a prediction whose excess is not finite is left as it is. Returns
    ``(predictions, how many were raised)``: ``p_pred`` itself
    where none was, else ``out`` (``p_pred``'s shape, memory the backward pass reuses chunk after
    chunk: fresh memory's first touch costs ten times the copy, 2 us a 27 x 27 matrix here), a copy
    of ``p_pred`` made at the first raise with those raised (the chunk's 14-24 MB are not copied
    where nothing grows, the usual case at 16 and 21 states); ``out`` may be ``p_pred`` itself (a
    chunk read from disk, whose memory the next read overwrites): raised in place, no copy.

    :func:`sins_ukf_core.widening.widened_predictions`' arithmetic, in its order, per matrix: the
    Cholesky test of ``P^- - P + floor I`` first (LAPACK's, as numpy's; it passes where no
    eigenvalue of the excess is above the floor), the cover only where it fails (9 us a 28-state
    reading with the Schur cover, 40 us with the eigen-part it replaced there; bench drive, 10 s)."""
    n, m = p_pred.shape[0], p_pred.shape[1]
    test = np.empty((m, m))
    excess = np.empty((m, m))
    scaled = np.empty((m, m))
    raised, count = p_pred, 0
    for k in ends:
        before = p_pred[k]
        after = p_last if k == n - 1 else p[k + 1]
        floor = floor_rel * np.abs(before).max()
        for i in range(m):
            for j in range(m):
                test[i, j] = before[i, j] - after[i, j]
                excess[i, j] = after[i, j] - before[i, j]
            test[i, i] += floor
        try:
            np.linalg.cholesky(test)
            continue
        except Exception:  # numba's LinAlgError: P^- - P + floor I not positive definite
            pass
        if not np.isfinite(excess).all():  # no excess to raise by (eigh would raise): left as it is
            continue
        if not schur_cover(excess, before, floor_rel, scaled):
            w, v = np.linalg.eigh(excess)
            if not w[m - 1] > floor:
                continue
            for i in range(m):
                for j in range(m):
                    test[i, j] = v[i, j] * max(w[j], 0.0)
            np.dot(test, np.ascontiguousarray(v.T), scaled)  # into its memory, as schur_cover writes
        if count == 0:
            if out.ctypes.data != p_pred.ctypes.data:
                out[...] = p_pred
            raised = out
        count += 1
        raised[k] = before + scaled
    return raised, count


@kernel
def schur_cover(excess, before, rel, cover):
    """:func:`sins_ukf_core.widening.schur_cover` into ``cover`` (``(m, m)``); False (``cover``
    as it was) where it does not apply, or its considered block is not below the prior's
    (``P^-_zz + rel diag(P^-_zz) - W_zz`` not positive definite: the bound)."""
    m = excess.shape[0]
    zero = np.empty(m, dtype=np.bool_)
    for i in range(m):
        zero[i] = excess[i, i] == 0.0
    z, s = np.nonzero(zero)[0], np.nonzero(~zero)[0]
    if len(z) == 0 or len(s) == 0:
        return False
    for a in z:
        for b in z:
            if excess[a, b] != 0.0:
                return False
    reduced = np.empty((len(s), len(s)))
    coupling_t = np.empty((len(z), len(s)))
    for i in range(len(s)):
        for j in range(len(s)):
            reduced[i, j] = -excess[s[i], s[j]]
        reduced[i, i] += rel * before[s[i], s[i]]
        for a in range(len(z)):
            coupling_t[a, i] = excess[z[a], s[i]]
    solved = solve_positive_definite(reduced, coupling_t)  # (M^-1 D_sz)^T
    if solved is None:
        return False
    block = symmetrize(solved @ np.ascontiguousarray(coupling_t.T))
    bound = np.empty((len(z), len(z)))  # P^-_zz + rel diag(P^-_zz) - W_zz, positive definite
    for a in range(len(z)):
        for b in range(len(z)):
            bound[a, b] = before[z[a], z[b]] - block[a, b]
        bound[a, a] += rel * before[z[a], z[a]]
    if not cholesky(bound, np.zeros((len(z), len(z)))):
        return False
    cover[...] = 0.0
    for i in range(len(s)):
        cover[s[i], s[i]] = rel * before[s[i], s[i]]
    for a in range(len(z)):
        for b in range(len(z)):
            cover[z[a], z[b]] = block[a, b]
    return True


@kernel
def gains(p_pred, cross, out):
    """The RTS gains ``G_k = C_k (P^-_k)^-1`` of a chunk into ``out`` (``(n, m, m)``, C order, memory
    the backward pass reuses chunk after chunk, as :func:`widen`'s), per matrix through LAPACK's
    Cholesky solver ``dposv`` called directly (:data:`_dposv`): ``C_k``'s rows, read as LAPACK's
    columns, are ``C_k^T``, and the solution ``(P^-)^-1 C^T`` written over them in LAPACK's column
    order is ``G_k`` in C order, no transposed copy either way. 7 against 13 us a 27 x 27 gain
    through numba's ``np.linalg.solve`` (LU, ``gesv``, with its copies; this machine): two a
    28-state reading. Where ``P^-_k`` has no Cholesky factor (LAPACK's ``info > 0``), LU as
    before. Not the numpy reference's bits (:func:`sins_ukf_core.smoother.backward_chunk`'s batch
    LU solve): the two agree to rounding (test/test_smoother.py)."""
    n, m = p_pred.shape[0], p_pred.shape[1]
    factor = np.empty((m, m))
    sizes = np.array([m, m, m, m, 0], dtype=np.int32)  # n, nrhs, lda, ldb, info
    lower = np.array([ord("L")], dtype=np.uint8)  # LAPACK's lower triangle: C order's upper one
    for k in range(n):
        factor[...] = p_pred[k]
        out[k] = cross[k]
        _dposv(lower.ctypes, sizes[0:].ctypes, sizes[1:].ctypes, factor.ctypes, sizes[2:].ctypes,
               out[k].ctypes, sizes[3:].ctypes, sizes[4:].ctypes)
        if sizes[4] != 0:  # not positive definite to LAPACK: the general solver
            out[k] = np.linalg.solve(p_pred[k], np.ascontiguousarray(cross[k].T)).T
            sizes[4] = 0
    return out


@kernel
def upper_triangles(a, out):
    """:func:`sins_ukf_core.transitions.upper_triangles` of ``a`` ``(k, m, m)`` into ``out`` ``(k,
    m (m + 1) / 2)``, row by row: True, or False at the first matrix not symmetric to the bit (then
    ``out`` is partly written and the store keeps ``a`` whole, as numpy's does). One pass without
    index arrays or temporaries: 2.7 against 6.4 ms for numpy's two gathers and comparison, a
    28-state chunk of 4096 (this machine). A copy, so the same numbers bit for bit."""
    m = a.shape[1]
    for k in range(a.shape[0]):
        t = 0
        for i in range(m):
            for j in range(i, m):
                if a[k, i, j] != a[k, j, i]:
                    return False
                out[k, t] = a[k, i, j]
                t += 1
    return True


@kernel
def symmetric_from(stored, out):
    """:func:`sins_ukf_core.transitions.symmetric_from`: the ``(k, m, m)`` matrices ``out`` from
    their upper triangles ``stored`` (:func:`upper_triangles`'), bit for bit; 3.0 against 9.0 ms
    for numpy's gather, a 28-state chunk of 4096 (this machine)."""
    for k in range(out.shape[0]):
        _from_triangle(stored, k, out[k])
    return out


@kernel
def _from_triangle(triangles, row, out):
    """Matrix ``row`` of ``triangles`` (:func:`upper_triangles`' order) into ``out`` ``(m, m)``."""
    m, t = out.shape[0], 0
    for i in range(m):
        for j in range(i, m):
            out[i, j] = out[j, i] = triangles[row, t]
            t += 1


@kernel
def backward_run(spec, gains, p, p_pred, x, x_pred, x_end, d_end, p_end, dx_out, p_out):
    """The Rauch-Tung-Striebel steps over a run of transitions each ending where the next starts
    (in time), from the last down to the first: where a transition's end state (the next one's
    start ``x[k + 1]``, the last's ``x_end``) is not its prediction (an update there), the smoothed
    error ``d`` about it is first taken about the prediction, ``local(x^-_k, retract(x_{k+1}, d))``;
    then ``dx_k = G_k d``, ``P^s_k = P_k + G_k (P^s - P^-_k) G_k^T`` (symmetrized), ``d = dx_k``,
    ``P^s = P^s_k``. ``gains``: the ``G_k`` (C order, as :func:`.smoothing.gains` writes them: no
    transposed copy here, ``G_k^T`` is BLAS's transposed operand); ``d_end``, ``p_end``: the
    smoothed error about ``x_end`` and the covariance there."""
    m = gains.shape[1]
    d, d_next = d_end.copy(), np.empty(m)
    p_next = p_end.copy()
    # Scratch for the products, and P^s_k written where it goes: no array made a step (six a
    # step before, 27 x 27 at 28 states); the same products and sums, so the same bits.
    diff, left, both = np.empty((m, m)), np.empty((m, m)), np.empty((m, m))
    point = np.empty(x.shape[1])
    last = gains.shape[0] - 1
    for k in range(last, -1, -1):
        x_next = x_end if k == last else x[k + 1]
        for i in range(x_next.shape[0]):
            if x_next[i] != x_pred[k, i]:
                retract(spec, x_next, d, point)
                local(spec, x_pred[k], point, d)
                break
        g = gains[k]
        np.dot(g, d, d_next)
        d, d_next = d_next, d
        start, predicted, out = p[k], p_pred[k], p_out[k]
        for i in range(m):
            for j in range(m):
                diff[i, j] = p_next[i, j] - predicted[i, j]
        np.dot(g, diff, left)
        np.dot(left, g.T, both)
        for i in range(m):  # symmetrize(P_k + G (P^s - P^-) G^T), its sums in its order
            out[i, i] = start[i, i] + both[i, i]
            for j in range(i):
                value = 0.5 * (start[i, j] + both[i, j]) + 0.5 * (start[j, i] + both[j, i])
                out[i, j] = value
                out[j, i] = value
        dx_out[k] = d
        p_next = out


@kernel
def chunk_from_disk(x_written, x_pred, p_written, p_pred_written, cross_written, noise, joined, own, noisy,
                    x_out, p_out, p_pred_out, cross_out):
    """A chunk of transitions as :meth:`sins_ukf_core.transitions.TransitionStore._read` gives it,
    from what the store wrote: ``x_out`` ``(n, n_x)``, ``p_out``, ``p_pred_out``, ``cross_out``
    ``(n, m, m)``, row by row in one pass: the start the previous row's prediction where ``joined``
    (never a row whose prediction is ``P + Q``: the store joins none to it), else the next one
    written; the prediction ``P + Q`` from the start and ``noise`` (``Q``'s diagonal) where
    ``noisy``, else the next one written; the cross covariance the start where ``own``, else the
    next one written. ``p_written``, ``p_pred_written``: each a pair, the covariances written as
    upper triangles ``(k, m (m + 1) / 2)`` and whole ``(k, m, m)``, one of them empty (whole
    where the store found one not symmetric to the bit). The numpy reference's copies and sums
    (its gathers, slice copies and :func:`~sins_ukf_core.transitions.noise_added`, whose ``p + 0.0``
    off the diagonal turns a negative zero positive, as here), bit for bit, without its
    intermediate arrays: each matrix written once."""
    n, m = p_out.shape[0], p_out.shape[1]
    written = predicted = crossed = noised = 0
    for k in range(n):
        start, out = p_out[k], p_pred_out[k]
        if joined[k]:
            x_out[k] = x_pred[k - 1]
            start[...] = p_pred_out[k - 1]
        else:
            x_out[k] = x_written[written]
            _unpacked(p_written[0], p_written[1], written, start)
            written += 1
        if noisy[k]:
            for i in range(m):
                for j in range(m):
                    out[i, j] = start[i, j] + 0.0
                out[i, i] = start[i, i] + noise[noised, i]
            noised += 1
        else:
            _unpacked(p_pred_written[0], p_pred_written[1], predicted, out)
            predicted += 1
        if own[k]:
            cross_out[k] = start
        else:
            cross_out[k] = cross_written[crossed]
            crossed += 1


@kernel
def _unpacked(triangles, whole, row, out):
    """Matrix ``row`` into ``out`` ``(m, m)``: copied from ``whole`` where it has rows, else from
    its upper triangle in ``triangles`` (:func:`symmetric_from`'s order)."""
    if whole.shape[0] > 0:
        out[...] = whole[row]
    else:
        _from_triangle(triangles, row, out)
