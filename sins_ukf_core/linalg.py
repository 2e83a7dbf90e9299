"""The project's dense linear algebra on covariance matrices, in one place.

Symmetrising, the Cholesky factor (direct from LAPACK for one matrix), its positive-definite
repair by clipping eigenvalues, the nearest positive-semidefinite matrix that a published
covariance must be, and the solve with a positive definite matrix. Every function takes a
matrix ``(n, n)`` or a stack ``(..., n, n)`` and treats each matrix of a stack on its own.

The filter calls these at every step on 6x6 to 28x28 matrices, where numpy's per-call overhead
costs more than the arithmetic: the speed tricks below are for that size, each with its reason.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

EIGEN_FLOOR = 1e-12
"""Smallest eigenvalue kept by :func:`robust_cholesky`, relative to the largest (dimensionless)."""


def symmetrize(p: np.ndarray) -> np.ndarray:
    """``(P + P^T) / 2`` over the last two axes, exactly symmetric.

    Halved first: ``P + P^T`` itself would overflow near the float maximum. Halving is exact
    for every normal number, so this equals ``0.5 * (P + P^T)`` bit for bit wherever that one
    does not overflow, with the same two numpy operations.
    """
    half = 0.5 * p
    return half + np.swapaxes(half, -1, -2)


def cholesky_or_none(p: np.ndarray) -> np.ndarray | None:
    """Lower Cholesky factor of symmetric ``P`` ``(..., n, n)`` (only the lower triangle is read),
    or ``None`` when LAPACK finds a matrix of the stack not positive definite.

    LAPACK does not report a factorisation that overflows: a factor with inf or NaN is returned
    as it is, for the caller to judge (:func:`nearest_positive_semidefinite` does).
    """
    if p.ndim == 2:
        # One matrix: LAPACK directly costs a third of numpy's wrapper, which dominates at this size.
        factor, info = lapack.dpotrf(p, lower=1, clean=1)
        return factor if info == 0 else None
    try:
        return np.linalg.cholesky(p)
    except np.linalg.LinAlgError:
        return None


def _from_eigen(values: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """``V diag(values) V^T`` of ``eigh``'s ``(..., n)`` values and ``(..., n, n)`` vectors."""
    return (vectors * values[..., None, :]) @ np.swapaxes(vectors, -1, -2)


def robust_cholesky(p: np.ndarray) -> tuple[np.ndarray, int]:
    """Lower Cholesky factor of ``P`` ``(..., m, m)`` and how many matrices needed repair.

    A matrix that is not numerically positive definite is repaired by clipping its
    eigenvalues to ``1e-12`` of the largest (and to at least ``1e-300``), which leaves a
    positive definite matrix unchanged up to rounding. Once one matrix of a stack fails, the
    whole stack goes through the eigendecomposition (its healthy members unchanged up to
    rounding); the count is at least 1 then.
    """
    factor = cholesky_or_none(p)
    if factor is not None:
        return factor, 0
    values, vectors = np.linalg.eigh(symmetrize(p))
    floor = np.maximum(EIGEN_FLOOR * np.max(np.abs(values), axis=-1, keepdims=True), 1e-300)
    broken = np.any(values < floor, axis=-1)
    repaired = _from_eigen(np.maximum(values, floor), vectors)
    return np.linalg.cholesky(symmetrize(repaired)), max(int(np.count_nonzero(broken)), 1)


def nearest_positive_semidefinite(covariance: np.ndarray) -> np.ndarray:
    """The nearest symmetric positive-semidefinite matrix (eigenvalues clipped at zero), for a
    covariance ``(n, n)`` or a stack ``(..., n, n)``, each matrix on its own.

    The usual case costs one Cholesky (positive definite: returned symmetrised, unchanged
    otherwise); only when it fails, or its factor overflows, is anything eigen-decomposed. The
    result is exactly symmetric. Non-finite entries raise ``ValueError``, and so does a repair
    that overflows (entries near the float maximum): what this returns is always finite.
    """
    m = np.asarray(covariance, dtype=float)
    if not np.isfinite(m).all():
        raise ValueError("covariance has non-finite entries")
    m = symmetrize(m)
    # A factor with inf/NaN is a failure too: LAPACK does not report a factorisation that
    # overflows (found by fuzzing: [[1e-300, 0, 1.8e158], [0, 1, 0], [1.8e158, 0, 0]]).
    factor = cholesky_or_none(m)
    if factor is not None and np.isfinite(factor).all():
        return m
    # Decompose each matrix scaled to a largest entry of 1, so nothing overflows inside LAPACK.
    scale = np.abs(m).max(axis=(-2, -1), keepdims=True)
    scale = np.where(scale > 0.0, scale, 1.0)
    values, vectors = np.linalg.eigh(m / scale)
    negative = values[..., 0] < 0.0
    if np.any(negative):
        clipped = symmetrize(_from_eigen(np.maximum(values, 0.0), vectors)) * scale
        m = np.where(negative[..., None, None], clipped, m)
    if not np.isfinite(m).all():
        raise ValueError("covariance is not finite after the repair (entries near the float maximum)")
    return m


def solve_positive_definite(s: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``S^-1 B`` for symmetric positive definite ``S`` ``(..., p, p)`` and ``B`` ``(..., p, k)``.

    A single ``S`` goes through LAPACK's Cholesky solver (numpy's wrapper would cost three
    times the arithmetic); one that is not numerically positive definite, and batches, through
    the general LU solver.
    """
    if s.ndim == 2 and b.ndim == 2:
        x = cholesky_solve_or_none(s, b)
        if x is not None:
            return x
    return np.linalg.solve(s, b)


def cholesky_solve_or_none(s: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """``S^-1 B`` for one symmetric ``S`` ``(p, p)`` and ``B`` ``(p, k)`` through LAPACK's Cholesky
    solver (only the lower triangle read), or None where LAPACK finds ``S`` not positive definite:
    the factorisation is the test and the solve at once."""
    _, x, info = lapack.dposv(s, b, lower=1)
    return x if info == 0 else None
