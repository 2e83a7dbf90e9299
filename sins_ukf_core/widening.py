"""Where the filter adds uncertainty at an update on purpose, the smoother's backward pass
(:mod:`sins_ukf_core.smoother`) raises the prediction to cover it: the widened predictions
(docs/smoother.md, "Where the filter adds uncertainty at an update")."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .linalg import cholesky_or_none, cholesky_solve_or_none, symmetrize

if TYPE_CHECKING:
    from .smoother import _Later


GROWTH_FLOOR = 1e-12
"""Excess of a filtered covariance over its prediction taken as rounding, relative to the
prediction's largest entry (dimensionless): below it nothing is widened (:func:`widened_predictions`)."""


def widened_predictions(c: dict[str, np.ndarray], joined: np.ndarray, later: _Later | None,
                        widen=None, out: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """The chunk's predicted covariances ``c["p_pred"]``, those the filtered covariance where they
    end exceeds in some direction each raised to cover that excess (by :func:`schur_cover` where
    the excess vanishes on a block, as a consider update's does; else by its positive
    eigen-part), and how many were (where any was: ``out``, or a new array where it is None; else
    the chunk's own array).

    The RTS step assumes ``P_{k+1} <= P^-_{k+1}`` (an update only removes uncertainty); the filter
    breaks that where it adds uncertainty at an update on purpose: a Schmidt consider update
    (``attitude_considered``, the measurement formulation's IMU update of the sensor errors: its
    covariance is not below the prior in the matrix sense, at every such update by construction,
    docs/smoother.md), the gate's recovery widening. The excess is taken as process noise that
    entered at the node, which is what it is to the filter: with it ``P_{k+1} <= P^-_{k+1}`` holds,
    and the smoothed covariance is never above the filtered one. Only where the transition does
    not end at its prediction (an update). ``widen``: :func:`.compiled.smoothing.widen`, the same
    arithmetic per matrix, its copy into ``out`` (``p_pred``'s shape; None: a new array) (None:
    numpy's, the reference: :func:`schur_cover` per matrix, the batch ``eigh`` for the rest)."""
    n, p_pred = len(c["t_to"]), c["p_pred"]
    follows = np.append(c["t_to"][:-1] == c["t_from"][1:], later is not None and later.t == c["t_to"][-1])
    ends = np.nonzero(~joined & follows)[0]
    if not len(ends):
        return p_pred, 0
    if widen is not None:
        return widen(p_pred, c["p"], ends, later.p_filtered if ends[-1] == n - 1 else p_pred[0],
                     GROWTH_FLOOR, np.empty_like(p_pred) if out is None else out)
    before = p_pred[ends]
    after = c["p"][np.minimum(ends + 1, n - 1)]
    if ends[-1] == n - 1:
        after[-1] = later.p_filtered
    floor = GROWTH_FLOOR * np.abs(before).max(axis=(-2, -1))
    # Above its prediction beyond the floor where P^- - P + floor I is not positive definite: only
    # those few get a cover (the chunk's batch eigh cost 20 us a reading at 16 states).
    suspects = _not_positive_definite(before - after + floor[:, None, None] * np.eye(before.shape[-1]))
    before, floor, ends = before[suspects], floor[suspects], ends[suspects]
    excess = after[suspects] - before
    covers = [schur_cover(e, b) for e, b in zip(excess, before, strict=True)]
    grow = np.array([cover is not None for cover in covers], dtype=bool)
    raise_by = np.zeros_like(before)
    if grow.any():
        raise_by[grow] = [cover for cover in covers if cover is not None]
    if not grow.all():  # the rest by their positive eigen-part
        w, v = np.linalg.eigh(excess[~grow])
        raise_by[~grow] = (v * np.maximum(w, 0.0)[:, None, :]) @ np.swapaxes(v, -1, -2)
        grow[~grow] = w[:, -1] > floor[~grow]
    if not grow.any():
        return p_pred, 0
    raised = p_pred.copy()
    raised[ends[grow]] = before[grow] + raise_by[grow]
    return raised, int(grow.sum())


def schur_cover(excess: np.ndarray, before: np.ndarray, rel: float = GROWTH_FLOOR) -> np.ndarray | None:
    """The widening of a prediction ``before`` (``P^-``, ``(m, m)``) whose excess ``D = P - P^-``
    vanishes on a block: a Schmidt consider update's (the 28-state IMU update's sensor errors,
    ``attitude_considered``'s attitude); None where ``D`` has no such block, is not finite, or ``M``
    below is not positive definite (:func:`widened_predictions` then takes the eigen-part).

    With ``z`` the components where ``D``'s diagonal is zero (the block ``D_zz`` all zero) and ``s``
    the rest, ``D = [[D_ss, D_sz], [D_zs, 0]]`` (for a consider update ``D_ss = -K_s S K_s^T <= 0``
    and ``D_sz = -K_s P_zc``: the considered variances do not change, their correlations do). For
    ``M = -D_ss + rel diag(P^-_ss)`` positive definite, the widening

        W = [[rel diag(P^-_ss), 0], [0, D_zs M^-1 D_sz]]

    is ``>= 0`` and covers the excess, ``W - D = [[M, -D_sz], [-D_zs, D_zs M^-1 D_sz]] >= 0`` (its
    Schur complement in ``M`` is zero), so ``P^- + W >= P`` as with the eigen-part and the smoothed
    covariance stays below the filtered one. For a consider update ``D_zs M^-1 D_sz`` is about
    ``P_cz S^-1 P_zc``, what an optimal update would have taken from the considered block, and the
    estimated block gets ``rel`` (1e-12) of its own variances. It is not the eigen-part, but on
    the 28-state bench drive (10 s, 2000 updates) the two differ by 8e-5 of the eigen-part at the
    median in the prior's metric (6e-3 of it at most; eigen-parts of 3e-6 at the median), the
    eigen-part itself a few millionths of the considered variances (the first update, at t = 0,
    has zero-diagonal components without a zero block: the eigen-part); it takes a Cholesky factor
    of ``M`` (15 x 15 there) instead of an eigendecomposition of ``D`` (27 x 27, 33 us compiled).

    Bounded: accepted only where ``P^-_zz + rel diag(P^-_zz) - W_zz`` is positive definite (``rel``
    of the diagonal as for ``M``; None else). ``W_zz`` has no bound of its own: where ``D_sz`` is not in the
    range of ``D_ss``, ``M^-1`` there is of order ``1 / rel`` and so is ``W_zz`` (an artificial
    excess gave 9901 against an eigen-part of 5e-4). For a consider update it holds:
    ``W_zz <= P_cz S^-1 P_zc <= P^-_zz`` (what an optimal update takes from the considered block is
    below that block's prior, its posterior ``>= 0``); where it fails the excess is not one, and
    the eigen-part covers it as tightly as it can be covered."""
    zero = np.diagonal(excess) == 0.0
    z, s = np.nonzero(zero)[0], np.nonzero(~zero)[0]
    if not len(z) or not len(s) or excess[np.ix_(z, z)].any() or not np.isfinite(excess).all():
        return None
    reduced = -excess[np.ix_(s, s)] + np.diag(rel * np.diagonal(before)[s])
    solved = cholesky_solve_or_none(reduced, excess[np.ix_(s, z)])  # M^-1 D_sz; None: M not positive definite
    if solved is None:
        return None
    block = symmetrize(excess[np.ix_(z, s)] @ solved)
    prior = before[np.ix_(z, z)]
    if cholesky_or_none(prior + np.diag(rel * np.diagonal(prior)) - block) is None:
        return None  # not below the prior's own block: D_sz not (well) in D_ss's range
    cover = np.zeros_like(excess)
    cover[s, s] = rel * np.diagonal(before)[s]
    cover[np.ix_(z, z)] = block
    return cover


def _not_positive_definite(a: np.ndarray) -> np.ndarray:
    """The indices of the symmetric matrices ``a`` ``(k, m, m)`` that have no Cholesky factor: one
    batch factorisation, halving the batch where it fails (numpy does not say which one did)."""
    try:
        np.linalg.cholesky(a)
        return np.empty(0, dtype=np.intp)
    except np.linalg.LinAlgError:
        if len(a) == 1:
            return np.zeros(1, dtype=np.intp)
    half = len(a) // 2
    return np.concatenate((_not_positive_definite(a[:half]), half + _not_positive_definite(a[half:])))
