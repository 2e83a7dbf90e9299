"""Scaled unscented (sigma-point) Kalman filter on a manifold, with additive noise.

The mechanics only: the filter knows nothing of navigation. A model supplies

- ``retract(x, dx)``: the state ``x`` ``(..., n_x)`` moved by error vectors ``dx``
  ``(..., k, m)`` (or ``(..., m)``), returning ``(..., k, n_x)`` (or ``(..., n_x)``);
- ``local(x_ref, X)``: the inverse, error vectors ``(..., k, m)`` of states
  ``X`` ``(..., k, n_x)`` about ``x_ref`` ``(..., n_x)``.

The covariance ``P`` ``(..., m, m)`` lives in those error coordinates (``m`` may be
smaller than ``n_x``, as for a quaternion with a 3-parameter attitude error). Every
operation broadcasts over leading batch axes, so a batch of independent filters runs
as one array. Weights follow the scaled unscented transform (Julier 2002; Wan and van
der Merwe 2000): ``lambda = alpha^2 (m + kappa) - m``, ``2 m + 1`` points.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .linalg import robust_cholesky, solve_positive_definite, symmetrize

Retract = Callable[[np.ndarray, np.ndarray], np.ndarray]
Local = Callable[[np.ndarray, np.ndarray], np.ndarray]
PropagateErrors = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class SigmaWeights:
    """Weights of the scaled unscented transform for an ``m``-dimensional error state."""

    scale: float
    """``sqrt(m + lambda)``: sigma points sit at ``+-scale`` columns of ``chol(P)``."""
    mean: np.ndarray
    """``(2m+1,)`` weights of the mean."""
    cov: np.ndarray
    """``(2m+1,)`` weights of the covariance."""

    @classmethod
    def scaled(cls, m: int, alpha: float, beta: float, kappa: float) -> SigmaWeights:
        lam = alpha**2 * (m + kappa) - m
        if m + lam <= 0.0:
            raise ValueError(f"unscented transform: m + lambda = {m + lam} must be positive "
                             f"(alpha={alpha}, kappa={kappa}, m={m})")
        w = np.full(2 * m + 1, 0.5 / (m + lam))
        w_mean = w.copy()
        w_mean[0] = lam / (m + lam)
        w_cov = w.copy()
        w_cov[0] = lam / (m + lam) + 1.0 - alpha**2 + beta
        return cls(scale=float(np.sqrt(m + lam)), mean=w_mean, cov=w_cov)


class SigmaPointFilter:
    """Unscented predict and update steps for a state on a manifold.

    ``retract`` and ``local`` define the manifold (see the module docstring); ``alpha``,
    ``beta``, ``kappa`` the scaled unscented transform; ``project`` (default none) maps every
    mean the filter returns back onto the manifold, for a state embedded in a larger space (a
    quaternion in R^4). Sigma points are never projected: that would shrink their spread, and
    with it the covariance, at every step. ``repairs`` counts covariance
    matrices that needed the Cholesky repair path since construction.
    """

    def __init__(self, error_dim: int, retract: Retract, local: Local,
                 alpha: float = 1.0, beta: float = 2.0, kappa: float = 0.0,
                 project: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        self.error_dim = error_dim
        self.retract = retract
        self.local = local
        self.project = project or (lambda x: x)
        self.weights = SigmaWeights.scaled(error_dim, alpha, beta, kappa)
        # Rows [0; I; -I] times the scale: the sigma offsets are this times chol(P)^T.
        eye = np.eye(error_dim)
        self._pattern = self.weights.scale * np.vstack((np.zeros(error_dim), eye, -eye))
        self.repairs = 0

    def sigma_offsets(self, p: np.ndarray) -> np.ndarray:
        """Error-space offsets ``(..., 2m+1, m)`` of the sigma points of covariance ``P``."""
        chol, repaired = robust_cholesky(p)
        self.repairs += repaired
        return self._pattern @ np.swapaxes(chol, -1, -2)

    def predict(self, x: np.ndarray, p: np.ndarray, propagate: Callable[[np.ndarray], np.ndarray],
                q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Propagate ``(x, P)`` through ``propagate`` (acting on ``(..., k, n_x)``), adding noise ``Q``."""
        def through_states(x: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            points = propagate(self.retract(x, offsets))
            centre = points[..., 0, :]
            return centre, self.local(centre, points)
        return self.predict_errors(x, p, through_states, q)

    def predict_errors(self, x: np.ndarray, p: np.ndarray, propagate_errors: PropagateErrors,
                       q: np.ndarray, about_centre: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`predict` for a model that propagates sigma points in error coordinates.

        ``propagate_errors(x, offsets)`` takes the mean ``(..., n_x)`` and the sigma offsets
        ``(..., k, m)`` (the first one zero) and returns the propagated central point
        ``c`` ``(..., n_x)`` and every propagated point's error about it ``(..., k, m)``:
        ``local(c, f(retract(x, offsets)))``, which a model can often compute with fewer
        operations, or with exact cancellations, than through the states.

        The mean is taken in the tangent space at the central point (the USQUE
        construction), which is exact for a vector space and second-order accurate on
        the rotation group. ``about_centre``: the error-state filter's prediction instead: the
        mean is the propagated central point itself (the nominal the model integrates) and the
        covariance the points' second moment about it, which holds the weighted mean's offset
        from it as spread rather than moving the estimate by it.
        """
        centre, offsets = propagate_errors(x, self.sigma_offsets(p))
        return self._predicted(centre, offsets, q, about_centre)[:2]

    def predict_errors_cross(self, x: np.ndarray, p: np.ndarray, propagate_errors: PropagateErrors,
                             q: np.ndarray, about_centre: bool = False
                             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`predict_errors` and the cross covariance ``C`` ``(..., m, m)`` of the error before
        (about ``x``) and the predicted error (about the predicted mean), from the same sigma points:
        ``sum_i w_i s_i e_i^T`` with ``s_i`` the offsets (their weighted mean is zero) and ``e_i`` the
        propagated points' errors about the predicted mean (the unscented Rauch-Tung-Striebel
        smoother's ``C_k``, Saerkkae 2008)."""
        offsets = self.sigma_offsets(p)
        centre, errors = propagate_errors(x, offsets)
        x_new, p_new, spread = self._predicted(centre, errors, q, about_centre)
        return x_new, p_new, np.swapaxes(offsets, -1, -2) @ (self.weights.cov[:, None] * spread)

    def _predicted(self, centre: np.ndarray, offsets: np.ndarray, q: np.ndarray,
                   about_centre: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The predicted mean and covariance of propagated points (``centre`` and their errors about
        it, ``offsets``), and the points' errors about that mean (:meth:`predict_errors`)."""
        if about_centre:
            weighted = self.weights.cov[:, None] * offsets
            return self.project(centre), np.swapaxes(offsets, -1, -2) @ weighted + q, offsets
        mean_offset = self.weights.mean @ offsets
        spread = offsets - mean_offset[..., None, :]
        # Not symmetrised here: Cholesky reads one triangle, and the update symmetrises.
        return (self.project(self.retract(centre, mean_offset)),
                np.swapaxes(spread, -1, -2) @ (self.weights.cov[:, None] * spread) + q, spread)

    def update_direct(self, x: np.ndarray, p: np.ndarray, innovation: np.ndarray, observed: slice,
                      r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Kalman update for a measurement of error components, ``y = h(x) + dx[observed] + v``.

        The linear case ``H = [0 I 0]`` written as a slice, which saves the products with
        ``H``. ``innovation`` is ``y - h(x)`` ``(..., p)``, ``r`` the noise covariance
        ``(..., p, p)``. Returns the updated ``x``, ``P`` and the innovation covariance ``S``.
        """
        hp = p[..., observed, :]
        s = hp[..., observed] + r
        gain_t = solve_positive_definite(s, hp)
        dx = innovation @ gain_t if innovation.ndim == 1 else (innovation[..., None, :] @ gain_t)[..., 0, :]
        p_new = p - np.swapaxes(gain_t, -1, -2) @ hp
        return self.project(self.retract(x, dx)), symmetrize(p_new), s

    def innovate(self, x: np.ndarray, p: np.ndarray, y: np.ndarray,
                 measure: Callable[[np.ndarray], np.ndarray], r: np.ndarray, *,
                 consider: np.ndarray | None = None, projection: np.ndarray | None = None) -> Innovation:
        """The unscented transform of a measurement ``y = measure(x) + v``, ``v ~ N(0, R)``, before
        any gain: the innovation, its covariance and the cross covariance (:class:`Innovation`).
        ``measure`` acts on sigma points ``(..., k, n_x)`` and returns ``(..., k, p)``. ``consider``
        and ``projection``: the :meth:`correct` to come's, for a filter that forms the correction
        with the innovation (the compiled update's fused kernels); this one forms none before it."""
        offsets = self.sigma_offsets(p)
        z = measure(self.retract(x, offsets))
        z_mean = self.weights.mean @ z
        dz = z - z_mean[..., None, :]
        weighted = self.weights.cov[:, None] * dz
        s = np.swapaxes(dz, -1, -2) @ weighted + r
        pxz = np.swapaxes(offsets, -1, -2) @ weighted
        return Innovation(y - z_mean, s, pxz, r)

    def update_unscented(self, x: np.ndarray, p: np.ndarray, y: np.ndarray,
                         measure: Callable[[np.ndarray], np.ndarray], r: np.ndarray,
                         consider: slice | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unscented update for ``y = measure(x) + v`` (``measure`` on ``(..., k, n_x)``, ``v ~ N(0, R)``).

        ``consider``: error components this measurement must not move (Schmidt's consider
        states): their rows of the gain are zero, so their estimate and covariance stay as they
        are, and the covariance takes the form that holds for any gain,
        ``P - K Pxz^T - Pxz K^T + K S K^T``, which keeps their correlations with the rest right.
        Returns the updated ``x``, ``P`` and the innovation covariance ``S``.
        """
        nu = self.innovate(x, p, y, measure, r)
        s, pxz = nu.s, nu.pxz
        gain = np.swapaxes(solve_positive_definite(s, np.swapaxes(pxz, -1, -2)), -1, -2)
        if consider is None:
            p_new = p - gain @ s @ np.swapaxes(gain, -1, -2)
        else:
            gain[..., consider, :] = 0.0
            p_new = _any_gain_update(p, gain, nu)
        dx = (gain @ nu.innovation[..., None])[..., 0]
        return self.project(self.retract(x, dx)), symmetrize(p_new), s

    def correct(self, x: np.ndarray, p: np.ndarray, nu: Innovation, accept: np.ndarray | bool = True,
                consider: np.ndarray | None = None,
                projection: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(x, P)`` corrected by an :meth:`innovate` d measurement, where ``accept`` (the batch's
        shape, or one bool) holds; elsewhere left exactly as they were (a gated measurement).
        ``consider`` ``(..., m)`` bool (None: none): error components this update must not move, as
        :meth:`update_unscented`'s, chosen per filter of a batch. ``projection`` ``(..., m, m)``
        (None: none): the gain becomes ``projection K``, so the update moves the error only within
        the projection's range (consider directions rather than components: an idempotent ``I - u
        u^T`` leaves the error along ``u`` alone), the covariance again the any-gain form."""
        gain = np.swapaxes(solve_positive_definite(nu.s, np.swapaxes(nu.pxz, -1, -2)), -1, -2)
        if consider is None and projection is None:
            p_new = symmetrize(p - gain @ nu.s @ np.swapaxes(gain, -1, -2))
        else:
            if consider is not None:
                gain = np.where(consider[..., :, None], 0.0, gain)
            if projection is not None:
                gain = projection @ gain
            p_new = symmetrize(_any_gain_update(p, gain, nu))
        # P - K S K^T cancels where the measurement is far more precise than the state (R << P):
        # what rounding leaves not positive definite is repaired as the prediction's is, and counted.
        factor, repaired = robust_cholesky(p_new)
        if repaired:
            self.repairs += repaired
            p_new = symmetrize(factor @ np.swapaxes(factor, -1, -2))
        x_new = self.project(self.retract(x, (gain @ nu.innovation[..., None])[..., 0]))
        if np.ndim(accept) == 0:
            return (x_new, p_new) if accept else (x, p)
        return (np.where(accept[..., None], x_new, x), np.where(accept[..., None, None], p_new, p))


def _any_gain_update(p: np.ndarray, gain: np.ndarray, nu: Innovation) -> np.ndarray:
    """``P - K Pxz^T - Pxz K^T + K S K^T``: the updated covariance for any gain ``K`` (the optimal
    one's ``P - K S K^T`` holds only for it), as Schmidt's consider states need."""
    k_pzx = gain @ np.swapaxes(nu.pxz, -1, -2)
    return p - k_pzx - np.swapaxes(k_pzx, -1, -2) + gain @ nu.s @ np.swapaxes(gain, -1, -2)


@dataclass(frozen=True)
class Innovation:
    """A measurement's unscented transform (:meth:`SigmaPointFilter.innovate`), shapes ``(..., p)``."""

    innovation: np.ndarray
    """``y - z_mean``: the measurement less the points' weighted mean prediction."""
    s: np.ndarray
    """``(..., p, p)`` its covariance, ``R`` included."""
    pxz: np.ndarray
    """``(..., m, p)`` the cross covariance of the state's errors and the prediction."""
    r: np.ndarray
    """``(..., p, p)`` the measurement's noise covariance."""

    def mahalanobis_squared(self) -> np.ndarray:
        """``nu^T S^-1 nu`` ``(...,)``: chi-square distributed with ``p`` degrees of freedom when the
        filter's covariance and ``R`` are right."""
        nu = self.innovation[..., None]
        return (np.swapaxes(nu, -1, -2) @ solve_positive_definite(self.s, nu))[..., 0, 0]

    def explaining_error(self, p: np.ndarray) -> np.ndarray | None:
        """``(..., m)`` the state error that explains the innovation with the least change, each
        component weighted by its own variance: ``D H^T (H D H^T)^-1 nu`` with ``D = diag(P)`` and
        ``H = Pxz^T P^-1`` the points' linearisation of the prediction. Not the regression of the
        state on the prediction (``P`` in place of ``D``): that would move every state correlated
        with the measured ones, a velocity by the correlation it built during an outage, when the
        measurement is all that says anything. None where ``P`` or ``H D H^T`` is singular."""
        try:
            h = np.swapaxes(np.linalg.solve(p, self.pxz), -1, -2)
            d = np.diagonal(p, 0, -2, -1)
            dh_t = d[..., :, None] * np.swapaxes(h, -1, -2)
            return (dh_t @ np.linalg.solve(h @ dh_t, self.innovation[..., None]))[..., 0]
        except np.linalg.LinAlgError:
            return None
