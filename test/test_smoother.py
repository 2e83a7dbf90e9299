"""The forward-backward smoother (:mod:`sins_ukf_core.smoother`): the unscented RTS pass equals the
closed-form Rauch-Tung-Striebel smoother on a linear-Gaussian model; the transitions' store on disk
and its replay rewriting; a simulated aided drive with a 60 s GNSS outage (RMSE inside the outage,
covariance never above the forward one, NEES inside its interval)."""

from __future__ import annotations

import numpy as np
import pytest

from sins_ukf_core.smoother import (
    CrossCovarianceFilter,
    Smoothed,
    Transition,
    TransitionStore,
    smooth,
)

DT_S = 0.1


def _constant_velocity() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 2-D constant-velocity model ``[x, y, vx, vy]`` (m, m/s): ``F``, ``Q`` (white
    acceleration of 0.5 m/s^2/sqrt(Hz)) over ``DT_S``, and ``H`` (the position)."""
    f = np.eye(4)
    f[0, 2] = f[1, 3] = DT_S
    q_1d = 0.25 * np.array([[DT_S**3 / 3.0, DT_S**2 / 2.0], [DT_S**2 / 2.0, DT_S]])
    q = np.kron(q_1d, np.eye(2))
    return f, q, np.eye(2, 4)


def _closed_form(f, q, h, r, x0, p0, ys):
    """The textbook Kalman filter (predict, then update with ``ys[k]`` at step ``k >= 1``) and
    RTS smoother: the smoothed means and covariances at every step."""
    xs, ps, xp, pp = [x0], [p0], [], []
    for y in ys:
        x_pred, p_pred = f @ xs[-1], f @ ps[-1] @ f.T + q
        k = p_pred @ h.T @ np.linalg.inv(h @ p_pred @ h.T + r)
        xp.append(x_pred), pp.append(p_pred)
        xs.append(x_pred + k @ (y - h @ x_pred)), ps.append((np.eye(4) - k @ h) @ p_pred)
    x_s, p_s = [xs[-1]], [ps[-1]]
    for k in range(len(ys) - 1, -1, -1):
        g = ps[k] @ f.T @ np.linalg.inv(pp[k])
        x_s.insert(0, xs[k] + g @ (x_s[0] - xp[k]))
        p_s.insert(0, ps[k] + g @ (p_s[0] - pp[k]) @ g.T)
    return np.array(x_s), np.array(p_s), np.array(xs), np.array(ps)


@pytest.mark.parametrize("about_centre", [False, True])
def test_unscented_rts_equals_the_closed_form_on_a_linear_model(about_centre, tmp_path):
    """Through the generic sigma-point filter (vector space: retract is +, local is -), the stored
    transitions (on disk in chunks of 7) smoothed backwards equal the closed-form RTS smoother to
    rounding: the unscented transform is exact for a linear model, and so is its cross covariance.
    The smoothed covariance is at or below the filtered one and strictly below it before the end."""
    f, q, h = _constant_velocity()
    r = np.diag([4.0, 1.0])
    rng = np.random.default_rng(3)
    x0, p0 = np.array([0.0, 0.0, 1.0, -0.5]), np.diag([1.0, 1.0, 0.5, 0.5])
    truth, ys = rng.multivariate_normal(x0, p0), []
    for _ in range(60):
        truth = f @ truth + rng.multivariate_normal(np.zeros(4), q)
        ys.append(h @ truth + rng.multivariate_normal(np.zeros(2), r))
    filt = CrossCovarianceFilter(4, lambda x, dx: x + dx, lambda ref, x: x - ref[..., None, :],
                                 alpha=0.5, beta=2.0, kappa=0.0)

    def propagate_errors(x, offsets):
        return f @ x, offsets @ f.T

    store = TransitionStore(tmp_path / "chunks", chunk=7, keep_s=0.0)
    x, p = x0, p0
    for k, y in enumerate(ys):
        filt.begin()
        x_pred, p_pred = filt.predict_errors(x, p, propagate_errors, q, about_centre=about_centre)
        store.add(Transition(k * DT_S, (k + 1) * DT_S, x, p, x_pred, p_pred, filt.cross))
        x, p = filt.update_unscented(x_pred, p_pred, y, lambda pts: pts[..., :2], r)[:2]
    assert len(store.files) >= 6  # the chunks did go to disk
    out = list(smooth(filt, store, Smoothed(len(ys) * DT_S, x, p)))[::-1]
    x_cf, p_cf, x_f, p_f = _closed_form(f, q, h, r, x0, p0, ys)
    np.testing.assert_allclose([s.x for s in out], x_cf, rtol=0, atol=1e-9)
    np.testing.assert_allclose([s.p for s in out], p_cf, rtol=0, atol=1e-10)
    np.testing.assert_allclose([s.t for s in out], DT_S * np.arange(61), atol=1e-12)
    reduction = [np.linalg.eigvalsh(pf - s.p).min() for pf, s in zip(p_f, out, strict=True)]
    assert min(reduction) > -1e-12 and max(np.trace(pf - s.p) for pf, s in zip(p_f[:-1], out[:-1],
                                                                              strict=True)) > 0.1
    store.close()
    assert not list((tmp_path / "chunks").glob("*.npz"))


def test_a_replay_rewrites_the_transitions_it_re_runs(tmp_path):
    """A transition that starts before the newest one's end (a late measurement's re-run) drops the
    ones from its start on, counted; one reaching what is already on disk is a clear error."""
    store = TransitionStore(tmp_path, chunk=2, keep_s=0.25)
    eye, zero = np.eye(2), np.zeros(2)

    def step(t0, t1, value=0.0):
        return Transition(t0, t1, zero + value, eye, zero, eye, eye)
    for k in range(10):
        store.add(step(0.1 * k, 0.1 * (k + 1)))
    assert len(store.files) == 3 and len(store.recent) == 4
    store.add(step(store.recent[2].t_from, 0.95, 1.0))
    assert store.rewritten == 2 and [s.x[0] for s in store.recent] == [0.0, 0.0, 1.0]
    with pytest.raises(RuntimeError, match="already on disk"):
        store.add(step(0.05, 0.1))
