"""Compiled (numba) backward recursion of the smoother (:mod:`sins_ukf_core.smoother`): the
Rauch-Tung-Striebel steps over a run of transitions whose ends are their predictions (no update
between), where the recursion is on the error vector and the covariance only. Python's loop cost
(two small matrix products a step, ~20 us of interpreter for ~2 us of arithmetic) is what it
saves; :func:`sins_ukf_core.smoother.backward_run_numpy` is the same in numpy, the reference and
the fallback without numba."""

from __future__ import annotations

import numpy as np

from .cloud import kernel


@kernel
def backward_run(gains, p, p_pred, d_end, p_end, dx_out, p_out):
    """For ``k`` from the run's last transition down to its first: ``dx_k = G_k d``, ``P^s_k = P_k +
    G_k (P^s - P^-_k) G_k^T``, then ``d = dx_k``, ``P^s = P^s_k``; ``d_end``, ``p_end``: the smoothed
    error about the last transition's prediction and the smoothed covariance there."""
    d = d_end.copy()
    p_next = p_end.copy()
    for k in range(gains.shape[0] - 1, -1, -1):
        g = np.ascontiguousarray(gains[k])  # contiguous operands: numba's @ calls BLAS on those
        d = g @ d
        p_next = p[k] + g @ (p_next - p_pred[k]) @ np.ascontiguousarray(g.T)
        dx_out[k] = d
        p_out[k] = p_next
