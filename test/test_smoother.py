"""The forward-backward smoother (:mod:`sins_ukf_core.smoother`): the unscented RTS pass equals the
closed-form Rauch-Tung-Striebel smoother on a linear-Gaussian model; the transitions' store on disk
and its replay rewriting; a simulated aided drive with a 60 s GNSS outage (RMSE inside the outage,
covariance never above the forward one, NEES inside its interval)."""

from __future__ import annotations

import ast
import dataclasses
from functools import partial
from pathlib import Path

import numpy as np
import pytest
from test_aiding import config_for, fixes_as_observations, run, simulated

from sins_ukf_core import compiled, earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.chi2 import chi2_quantile
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.linalg import symmetrize
from sins_ukf_core.mechanization import InputModel, MeasurementModel
from sins_ukf_core.sim.aiding import GnssReceiver
from sins_ukf_core.sim.trajectory import Manoeuvring
from sins_ukf_core.sim.trajectory_aided import GroundVehicle
from sins_ukf_core.smoother import (
    CrossCovarianceFilter,
    Smoothed,
    SmoothingEstimator,
    Transition,
    TransitionStore,
    backward_run_numpy,
    smooth,
)
from sins_ukf_core.transitions import SCRATCH, noise_added, small_pages, symmetric_from, upper_triangles
from sins_ukf_core.widening import schur_cover, widened_predictions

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
    x_cf, p_cf, _, p_f = _closed_form(f, q, h, r, x0, p0, ys)
    np.testing.assert_allclose([s.x for s in out], x_cf, rtol=0, atol=1e-9)
    np.testing.assert_allclose([s.p for s in out], p_cf, rtol=0, atol=1e-10)
    np.testing.assert_allclose([s.t for s in out], DT_S * np.arange(61), atol=1e-12)
    reduction = [np.linalg.eigvalsh(pf - s.p).min() for pf, s in zip(p_f, out, strict=True)]
    assert min(reduction) > -1e-12 and max(np.trace(pf - s.p) for pf, s in zip(p_f[:-1], out[:-1],
                                                                              strict=True)) > 0.1
    store.close()
    assert not list((tmp_path / "chunks").glob("*.npy"))


def test_an_update_before_a_noiseless_propagation_smoothed_through_inner_nodes(tmp_path):
    """The measurement formulation's order (module docstring): the process noise, the update, then a
    propagation without noise, stored as two transitions a step (the second from an inner node,
    through a sigma-point prediction): smoothed, the states given out are one a step and equal the
    closed-form RTS smoother's over the updated nodes propagated (``A_k = F B_k``), to rounding."""
    f, q, h = _constant_velocity()
    r = np.diag([4.0, 1.0])
    rng = np.random.default_rng(8)
    a0, p0 = np.array([0.0, 0.0, 1.0, -0.5]), np.diag([1.0, 1.0, 0.5, 0.5])
    truth, ys = rng.multivariate_normal(a0, p0), []
    for _ in range(40):
        truth = f @ (truth + rng.multivariate_normal(np.zeros(4), q))
        ys.append(h @ np.linalg.solve(f, truth) + rng.multivariate_normal(np.zeros(2), r))
    filt = CrossCovarianceFilter(4, lambda x, dx: x + dx, lambda ref, x: x - ref[..., None, :], alpha=0.5)
    store = TransitionStore(tmp_path, chunk=5, keep_s=0.0)
    a, p = a0, p0
    for k, y in enumerate(ys):
        noisy = p + q
        store.add(Transition(k * DT_S, k * DT_S, a, p, a, noisy, p))
        b, p_b = filt.update_unscented(a, noisy, y, lambda pts: pts[..., :2], r)[:2]
        filt.begin()
        a, p = filt.predict_errors(b, p_b, lambda x, o: (f @ x, o @ f.T), 0.0, about_centre=True)
        store.add(Transition(k * DT_S, (k + 1) * DT_S, b, p_b, a, p, filt.cross, inner=True))
    out = list(smooth(filt, store, Smoothed(len(ys) * DT_S, a, p)))[::-1]
    f_inv = np.linalg.inv(f)
    x_cf, p_cf, _, _ = _closed_form(f, q, h, r, f_inv @ a0, f_inv @ p0 @ f_inv.T, ys)
    np.testing.assert_allclose([s.t for s in out], DT_S * np.arange(41), atol=1e-12)
    np.testing.assert_allclose([s.x for s in out], x_cf @ f.T, rtol=0, atol=1e-9)
    np.testing.assert_allclose([s.p for s in out], f @ p_cf @ f.T, rtol=0, atol=1e-9)
    assert len(store.files) >= 10


def test_a_replay_rewrites_the_transitions_it_re_runs(tmp_path):
    """A transition that starts before the newest one's end (a late measurement's re-run) drops the
    ones from its start on, counted; one reaching what is already on disk is a clear error."""
    store = TransitionStore(tmp_path, chunk=2, keep_s=0.25)
    eye, zero = np.eye(2), np.zeros(2)

    def step(t0, t1, value=0.0):
        return Transition(t0, t1, zero + value, eye, zero, eye, eye)
    for k in range(10):
        store.add(step(0.1 * k, 0.1 * (k + 1)))
    # Full at 0.4 s with the oldest chunk ending at 0.2 s, inside keep_s: more rows; from then on
    # the oldest two go to disk each time the eight rows fill (at 0.8 and 1.0 s).
    assert len(store.files) == 2 and store.in_memory == 6 and store.recent()["t_from"][0] == 0.4
    store.add(step(store.recent()["t_from"][2], 0.95, 1.0))
    assert store.rewritten == 4 and list(store.recent()["x"][:, 0]) == [0.0, 0.0, 1.0]
    with pytest.raises(RuntimeError, match="already on disk"):
        store.add(step(0.05, 0.1))


def test_only_the_predictions_an_update_exceeds_are_widened_and_then_cover_it():
    """Of 39 transitions ending at an update, the two whose filtered covariance exceeds the
    prediction in some direction though in no variance (a consider update's off-diagonal change)
    are widened, each to cover the filtered one and its prediction; the others (below it) are not."""
    n, m = 40, 4
    before = np.tile(2.0 * np.eye(m), (n, 1, 1))
    after = before - 0.5 * np.eye(m)
    consider = np.zeros((m, m))
    consider[0, 0], consider[0, 1], consider[1, 0] = -0.5, 0.6, 0.6  # no variance grows; an eigenvalue does
    for k in (3, 17):
        after[k + 1] = before[k] + consider
    c = {"t_from": 0.1 * np.arange(n), "t_to": 0.1 * np.arange(1, n + 1), "p_pred": before, "p": after}
    raised, count = widened_predictions(c, np.zeros(n, dtype=bool), None)
    assert count == 2 and list(np.nonzero((raised != before).any(axis=(1, 2)))[0]) == [3, 17]
    for k in (3, 17):
        assert np.linalg.eigvalsh(raised[k] - after[k + 1]).min() > -1e-12
        assert np.linalg.eigvalsh(raised[k] - before[k]).min() > -1e-12
        assert np.abs(raised[k] - before[k]).max() > 0.1


def _consider_updates(n: int, m: int = 27, k: int = 6, seed: int = 5):
    """``n`` random ``m x m`` priors, each updated by ``k`` random linear readings twice: a Schmidt
    consider update (the gain's rows from 15 on zero: the 28-state IMU update's shape) and the
    optimal one; returns ``(priors, Schmidt posteriors, optimal posteriors, P_xz, S)``."""
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((n, m, m))
    before = symmetrize(a @ np.swapaxes(a, -1, -2) / m + 0.1 * np.eye(m))
    h = rng.standard_normal((n, k, m))
    pxz = before @ np.swapaxes(h, -1, -2)
    s = h @ pxz + np.eye(k)
    gain = np.swapaxes(np.linalg.solve(s, np.swapaxes(pxz, -1, -2)), -1, -2)
    optimal = before - gain @ s @ np.swapaxes(gain, -1, -2)
    gain[:, 15:] = 0.0  # the consider rows
    k_pzx = gain @ np.swapaxes(pxz, -1, -2)
    schmidt = before - k_pzx - np.swapaxes(k_pzx, -1, -2) + gain @ s @ np.swapaxes(gain, -1, -2)
    return before, symmetrize(schmidt), symmetrize(optimal), pxz, s


def test_a_consider_update_is_covered_by_its_schur_widening():
    """``schur_cover`` of a Schmidt consider update's excess (the considered block of ``P - P^-``
    exactly zero): positive semidefinite, covering the excess (``P^- + W >= P``), and its
    considered block what the optimal update would have taken from it, ``P_cz S^-1 P_zc``; it does
    not apply to an optimal update (no zero block) nor where the estimated block's change is
    not a reduction."""
    before, schmidt, optimal, pxz, s = _consider_updates(8)
    for k in range(8):
        excess = schmidt[k] - before[k]
        assert not excess[15:, 15:].any()  # the considered block unchanged, bit for bit
        cover = schur_cover(excess, before[k])
        scale = np.abs(before[k]).max()
        assert np.linalg.eigvalsh(cover).min() > -1e-12 * scale
        assert np.linalg.eigvalsh(before[k] + cover - (before[k] + excess)).min() > -1e-12 * scale
        assert np.linalg.eigvalsh(excess).max() > 1e-3 * scale  # there was something to cover
        reduction = pxz[k, 15:] @ np.linalg.solve(s[k], pxz[k, 15:].T)
        np.testing.assert_allclose(cover[15:, 15:], reduction, rtol=0.0, atol=1e-8 * scale)
        np.testing.assert_allclose(np.diagonal(cover)[:15], 1e-12 * np.diagonal(before[k])[:15], rtol=1e-12)
        assert schur_cover(optimal[k] - before[k], before[k]) is None
        assert schur_cover(-excess, before[k]) is None


def test_the_compiled_widening_is_the_numpy_one_on_consider_updates():
    """The kernel's widening (``compiled.smoothing.widen``) raises the same predictions as numpy's
    batch ``eigh``, to rounding: 27 x 27 priors through a Schmidt consider update of 6 readings
    (the 28-state IMU update's shape: 12 error components considered, gain rows zero) at every
    other transition, each of which is above its prior in some direction though in no variance,
    and an optimal update (below its prior: not widened) at the rest (the chunk's last transition,
    which ends at no later state, is not widened either)."""
    kernel = compiled.load()
    if kernel is None:
        pytest.skip(f"no compiled step: {compiled.unavailable_reason()}")
    from sins_ukf_core.compiled.smoothing import widen
    n = 12
    before, schmidt, optimal, _, _ = _consider_updates(n)
    after = symmetrize(np.where((np.arange(n) % 2 == 0)[:, None, None], schmidt, optimal))
    assert (np.diagonal(after - before, axis1=1, axis2=2) < 1e-12).all()
    # Transition j ends at after[j + 1] (the last at the later state's): shift them by one.
    c = {"t_from": 0.1 * np.arange(n), "t_to": 0.1 * np.arange(1, n + 1), "p_pred": before,
         "p": np.concatenate((after[-1:], after[:-1]))}
    numpy_raised, numpy_count = widened_predictions(c, np.zeros(n, dtype=bool), None)
    compiled_raised, compiled_count = widened_predictions(c, np.zeros(n, dtype=bool), None, widen)
    assert numpy_count == compiled_count == n // 2
    raised = np.nonzero((numpy_raised != before).any(axis=(1, 2)))[0]
    assert list(raised) == list(np.nonzero((compiled_raised != before).any(axis=(1, 2)))[0]) == \
        list(range(0, n - 1, 2))
    scale = np.abs(numpy_raised).max()
    np.testing.assert_allclose(compiled_raised, numpy_raised, rtol=0.0, atol=1e-12 * scale)
    assert np.abs(numpy_raised[raised] - before[raised]).max(axis=(1, 2)).min() > 1e-3 * scale


def test_a_schur_cover_above_the_considered_prior_is_refused_for_the_eigen_part():
    """An excess with a zero block whose coupling ``D_sz`` is not in the range of ``D_ss`` (not a
    consider update's): ``M^-1`` is of order 1e12 there and the Schur cover's considered block
    2e11 against a prior of 10, so it is refused (``P^-_zz - W_zz`` not positive definite) and the
    prediction is raised by the excess's positive eigen-part instead, in numpy and compiled."""
    before = 10.0 * np.eye(3)
    excess = np.array([[-1.0, -1.0, 1.0], [-1.0, -1.0, -1.0], [1.0, -1.0, 0.0]])  # D_sz = (1, -1)
    assert np.linalg.eigvalsh(before + excess).min() > 0.0  # a valid filtered covariance
    assert schur_cover(excess, before) is None
    w, v = np.linalg.eigh(excess)
    eigen_part = (v * np.maximum(w, 0.0)) @ v.T
    assert w[-1] > 0.5
    c = {"t_from": np.array([0.0, 0.1]), "t_to": np.array([0.1, 0.2]), "p_pred": np.stack((before, before)),
         "p": np.stack((before, before + excess))}
    raised, count = widened_predictions(c, np.zeros(2, dtype=bool), None)
    assert count == 1
    np.testing.assert_allclose(raised[0] - before, eigen_part, rtol=0.0, atol=1e-12)
    if compiled.load() is None:
        pytest.skip(f"no compiled step: {compiled.unavailable_reason()}")
    from sins_ukf_core.compiled.smoothing import widen
    compiled_raised, compiled_count = widened_predictions(c, np.zeros(2, dtype=bool), None, widen)
    assert compiled_count == 1
    np.testing.assert_allclose(compiled_raised[0] - before, eigen_part, rtol=0.0, atol=1e-12)


def test_the_compiled_triangles_are_numpys_bit_for_bit():
    """``compiled.smoothing.upper_triangles`` and ``symmetric_from`` (the store's copies to and from
    disk) give numpy's arrays bit for bit (copies: no arithmetic), and the chunk with a matrix a
    last bit off symmetric is kept whole by both."""
    if compiled.load() is None:
        pytest.skip(f"no compiled step: {compiled.unavailable_reason()}")
    from sins_ukf_core.compiled import smoothing
    rng = np.random.default_rng(12)
    a = rng.standard_normal((6, 27, 27))
    a = symmetrize(a @ np.swapaxes(a, -1, -2))
    kept = upper_triangles(a)
    packed = upper_triangles(a, smoothing)
    assert packed.shape == (6, 378)
    np.testing.assert_array_equal(packed, kept)
    np.testing.assert_array_equal(symmetric_from(packed, 27, None, smoothing), a)
    np.testing.assert_array_equal(symmetric_from(kept, 27, np.empty_like(a), smoothing),
                                  symmetric_from(kept, 27))
    off = a.copy()
    off[5, 26, 3] = np.nextafter(off[5, 26, 3], np.inf)
    assert upper_triangles(off, smoothing) is off and upper_triangles(off) is off


def test_the_compiled_gains_are_numpys_to_rounding_and_lu_where_not_positive_definite():
    """``compiled.smoothing.gains`` (LAPACK's Cholesky solve ``dposv``) gives numpy's batch LU
    gains ``C (P^-)^-1`` to rounding (1e-12 of the largest gain: two factorisations of the same
    well-conditioned 27 x 27 matrices differ in their last bits, not more), in C order, not
    transposed; a ``P^-`` with no Cholesky factor (indefinite) goes through LU, numpy's bit for bit."""
    kernel = compiled.load()
    if kernel is None:
        pytest.skip(f"no compiled step: {compiled.unavailable_reason()}")
    from sins_ukf_core.compiled.smoothing import gains
    rng = np.random.default_rng(11)
    n, m = 20, 27
    a = rng.standard_normal((n, m, m))
    p_pred = symmetrize(a @ np.swapaxes(a, -1, -2) / m + 0.1 * np.eye(m))
    p_pred[7] = symmetrize(a[7] + a[7].T)  # indefinite: LU
    cross = rng.standard_normal((n, m, m))
    expected = np.swapaxes(np.linalg.solve(p_pred, np.swapaxes(cross, -1, -2)), -1, -2)
    got = gains(p_pred, cross, np.empty_like(p_pred))
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-12 * np.abs(expected).max())
    np.testing.assert_array_equal(got[7], expected[7])
    assert np.abs(got - np.swapaxes(got, -1, -2)).max() > 0.1  # the gains, not their transposes


def test_symmetric_covariances_go_to_disk_as_upper_triangles_and_come_back_exactly():
    """A chunk of covariances symmetric to the bit is kept as its upper triangles (231 of 441 entries
    at m = 21) and rebuilt exactly; one a last bit off symmetric keeps the whole chunk as it is."""
    rng = np.random.default_rng(2)
    a = rng.standard_normal((5, 21, 21))
    a = a @ np.swapaxes(a, -1, -2)
    a = 0.5 * a + 0.5 * np.swapaxes(a, -1, -2)
    kept = upper_triangles(a)
    assert kept.shape == (5, 231)
    np.testing.assert_array_equal(kept[2, :21], a[2, 0])  # row 0 of the third, whole
    np.testing.assert_array_equal(kept[2, 21:41], a[2, 1, 1:])
    np.testing.assert_array_equal(symmetric_from(kept, 21), a)
    off = a.copy()
    off[3, 4, 7] = np.nextafter(off[3, 4, 7], np.inf)
    assert upper_triangles(off) is off
    np.testing.assert_array_equal(symmetric_from(off, 21), off)


# --- the cross covariance of the compiled step ----------------------------------------------


@pytest.mark.parametrize("states", [15, 21])
@pytest.mark.parametrize("substeps", [1, 3])
def test_the_compiled_cross_covariance_is_the_numpy_one_to_rounding(states, substeps):
    """The kernel's cross covariance (``advance_batch``'s ``cross_out``) equals the numpy
    prediction's (``predict_errors_cross``, sub-steps chained) from the same ``(x, P)``, turning at
    1 rad/s and accelerating, with correlations in ``P``; both are far from zero."""
    kernel = compiled.load()
    if kernel is None:
        pytest.skip(f"no compiled step: {compiled.unavailable_reason()}")
    model = InputModel(states)
    filt = CrossCovarianceFilter(model.error_dim, model.retract, model.local, project=model.project)
    x = np.zeros(model.layout.state_dim)
    s = model.layout.state
    x[s.r_e], x[s.v_e] = earth.geodetic_to_ecef(0.8, 0.2, 100.0), (10.0, -5.0, 2.0)
    x[s.q_eb] = quat.from_rpy(0.1, -0.2, 0.7)
    x[s.reading] = (0.5, -1.0, 9.9, 0.3, -0.6, 1.0)
    rng = np.random.default_rng(5)
    m = model.error_dim
    root = np.diag(np.linspace(0.01, 1.0, m)) + 0.02 * rng.standard_normal((m, m))
    p = root @ root.T
    y, r = np.array([1.5, 0.5, 9.7, 0.1, 0.2, 1.1]), np.diag([1e-4] * 3 + [1e-6] * 3)
    cross = np.empty_like(p)
    fast = compiled.CompiledStep(model, filt, kernel).advance(filt, x, p, 0.03, y, r, True, substeps, cross)
    filt.begin()
    model.advance(filt, x, p, 0.03, y, r, True, substeps)
    # test_compiled's criterion: within 1e-7 of the scale sqrt(P_ii P_jj) (rows: the error before,
    # columns: the predicted one, for the cross covariance).
    before, after = np.sqrt(np.diag(p)), np.sqrt(np.diag(filt.predicted[1]))
    np.testing.assert_array_less(np.abs(fast[1] - filt.predicted[1]), 1e-7 * np.outer(after, after))
    np.testing.assert_array_less(np.abs(cross - filt.cross), 1e-7 * np.outer(before, after))
    assert np.abs(cross).max() > 0.1


@pytest.mark.parametrize("model", [InputModel(21), MeasurementModel(16, "additive")],
                         ids=["21", "16-additive"])
def test_the_compiled_backward_run_is_the_numpy_one_to_rounding(model):
    """The kernel's recursion (``compiled.smoothing.backward_run``) equals :func:`backward_run_numpy` on
    a run of 50 random transitions (gains, covariances; updates at three ends, the last's among
    them, where the smoothed error is taken about the prediction through ``local`` and ``retract``,
    the attitude multiplicative and additive), and both move the state and covariance (a wrong
    index, transpose or manifold step would not agree; the updates move the result)."""
    kernel = compiled.load()
    if kernel is None:
        pytest.skip(f"no compiled step: {compiled.unavailable_reason()}")
    rng = np.random.default_rng(6)
    n, m = 50, model.error_dim
    a = np.eye(m) + 0.1 * rng.standard_normal((n, m, m))
    p = a @ np.swapaxes(a, -1, -2)
    p_pred = p + 0.1 * np.eye(m)
    gains_t = np.linalg.solve(p_pred, np.swapaxes(0.9 * p @ np.swapaxes(a, -1, -2), -1, -2))
    x = np.zeros((n + 1, model.layout.state_dim))
    x[:, :3] = earth.geodetic_to_ecef(0.8, 0.2, 100.0) + rng.standard_normal((n + 1, 3))
    x[:, 10:] = rng.standard_normal((n + 1, x.shape[1] - 10))
    x[:, 6:10] = [quat.from_rpy(*angles) for angles in rng.uniform(-1.0, 1.0, (n + 1, 3))]
    x_pred = x[1:].copy()
    for k in (10, 25, n - 1):  # an update at these ends: the next start is not the prediction
        x_pred[k] = model.retract(x[k + 1], 0.05 * rng.standard_normal(m))
    filt = CrossCovarianceFilter(m, model.retract, model.local, project=model.project)
    gains = np.ascontiguousarray(np.swapaxes(gains_t, -1, -2))  # G = C (P^-)^-1, C order
    args = (gains, p, p_pred, x[:n], x_pred, x[n], 0.1 * rng.standard_normal(m), 0.5 * p[-1])
    outputs = []
    from sins_ukf_core.compiled.smoothing import backward_run
    for recursion in (partial(backward_run, compiled.make_spec(model)),
                      partial(backward_run_numpy, filt)):
        dx, ps = np.empty((n, m)), np.empty((n, m, m))
        recursion(*args, dx, ps)
        outputs.append((dx, ps))
    (dx_c, ps_c), (dx_n, ps_n) = outputs
    np.testing.assert_allclose(dx_c, dx_n, rtol=0, atol=1e-12 * np.abs(dx_n).max())
    np.testing.assert_allclose(ps_c, ps_n, rtol=0, atol=1e-12 * np.abs(ps_n).max())
    np.testing.assert_array_equal(ps_c, np.swapaxes(ps_c, -1, -2))
    assert np.abs(ps_n - p).max() > 0.01 and np.abs(dx_n[0]).max() > 0.01
    no_updates = np.empty((n, m))
    backward_run_numpy(filt, *args[:4], x[1:], *args[5:], no_updates, np.empty((n, m, m)))
    assert np.abs(no_updates - dx_n).max() > 0.01


def test_smoothed_in_order_through_disk_is_the_smoothed_trajectory_reversed(tmp_path):
    """``smoothed_in_order`` with its chunks written to disk and read back (one kept in memory;
    transitions in chunks of 64 on disk too) gives :meth:`smoothed`'s states, oldest first, bit for
    bit, and leaves no smoothed file behind; the predicted covariances went to disk as upper triangles."""
    trajectory = Manoeuvring(duration_s=10.0)
    imu_data, _ = simulated(trajectory, 4.0)
    fixes = GnssReceiver(rate_hz=2.0).fixes(trajectory, 3.5, seed=3)
    est = SmoothingEstimator(config_for(trajectory, imu_data),
                             store=TransitionStore(tmp_path, chunk=64, keep_s=0.5))
    run(est, imu_data, fixes_as_observations(est, fixes))
    assert len(est.store.files) >= 4
    m = est.p.shape[-1]  # the predicted covariances on disk as their upper triangles
    assert TransitionStore.stored(est.store.files[0])["p_pred"].shape == (64, m * (m + 1) // 2)
    newest_first = list(est.smoothed())
    in_order = list(est.smoothed_in_order(memory_chunks=1))
    assert not list(tmp_path.glob("smoothed_*"))
    assert [s.t for s in in_order] == [s.t for s in newest_first[::-1]]
    for field in ("x", "p"):
        np.testing.assert_array_equal(np.array([getattr(s, field) for s in in_order]),
                                      np.array([getattr(s, field) for s in newest_first[::-1]]))


# --- a simulated aided drive with a GNSS outage ---------------------------------------------


OUTAGE_CASES = {
    # The input formulation's (21 states): 150 s, the readings with the simulated sensor errors.
    "input-21": (150.0, (60.0, 120.0), "real", {}),
    # The measurement formulation's 16 states carry no sensor errors: readings with white noise only
    # ("ideal"). paper_16.yaml's step (study, additive: predict, then the IMU update, one transition a
    # reading) and the default one (second_order: the IMU update before the propagation, two).
    "measurement-16-study": (100.0, (20.0, 80.0), "ideal",
                             {"imu_role": "measurement", "filter_states": 16, "integrator": "study",
                              "attitude": "additive"}),
    "measurement-16-second_order": (100.0, (20.0, 80.0), "ideal",
                                    {"imu_role": "measurement", "filter_states": 16}),
    # 28 states (paper_28.yaml's count, the default step), the same drive and readings: the sensor
    # errors are estimated, their truth zero.
    "measurement-28-second_order": (100.0, (20.0, 80.0), "ideal",
                                    {"imu_role": "measurement", "filter_states": 28}),
    # 28 states on the input formulation's drive (its 40 s of fixes before the outage converge the
    # gyro bias and so the heading; the readings with the simulated sensor errors).
    "measurement-28-converged": (150.0, (60.0, 120.0), "real",
                                 {"imu_role": "measurement", "filter_states": 28}),
    # The input formulation on the 28 states' drive: what fails there is the drive, not the
    # formulation (28 states on the input formulation's drive pass: docs/smoother.md).
    "input-21-early_outage": (100.0, (20.0, 80.0), "ideal", {}),
}
EARLY_OUTAGE = pytest.mark.xfail(strict=True, reason=(
    "open (issue 29, docs/smoother.md 'Why the forward 28-state filter is overconfident after the "
    "outage'): on the 100 s drive with the outage from 20 s the smoothed position NEES is inside its "
    "interval at 57.5 % (28 states) and 68.3 % (21 states, input) of the readings: 20 s of fixes leave "
    "the gyro bias a sigma off, the heading 34 deg off (sigma 30) when the fixes return; the forward "
    "filter's heading and gyro bias then overshoot (28 states: heading 34 -> -22 deg in three fixes, b_g "
    "6.7 sigma off), from the prediction's sigma points at +-sqrt(n) sigma (alpha 1/3: 2.2 sigma off at "
    "the end instead of 11.7; 79.3 %), its accelerometer bias ends 3.1-3.4 sigma off at alpha 1 and 1/3 "
    "(not explained), and the backward pass carries both sensor errors over the whole drive"))
HARD_DRIVE = ("measurement-28-second_order", "input-21-early_outage")


@pytest.mark.parametrize("case", [pytest.param(case, marks=[EARLY_OUTAGE] if case in HARD_DRIVE else [])
                                  for case in OUTAGE_CASES])
def test_a_60_s_gnss_outage_smoothed(case):
    """A ground vehicle (turns, accelerations) aided by 1 Hz fixes that stop for 60 s, in each
    formulation: the smoothed position RMSE inside the outage is at most a third of the
    forward one; the smoothed covariance is nowhere larger than the forward one (``P_f - P_s``
    positive semidefinite at every reading, to rounding); the smoothed position's NEES (3 degrees of
    freedom) is inside its 95 % interval at no fewer than 90 % of the readings (test_consistency's
    rule; 95 % expected). The forward results are the plain estimator's, bit for bit."""
    duration, outage, mode, options = OUTAGE_CASES[case]
    trajectory = GroundVehicle()
    imu_data, _ = simulated(trajectory, duration, mode=mode)
    fixes = GnssReceiver(outages_s=[outage]).fixes(trajectory, duration, seed=7)
    config = config_for(trajectory, imu_data, **options)
    est, plain = SmoothingEstimator(config), Estimator(config)
    forward = {}
    for e in (est, plain):
        pending = sorted(fixes_as_observations(e, fixes), key=lambda o: o.t)
        for k, t in enumerate(imu_data.t):
            while pending and pending[0].t <= t:
                e.fuse(pending.pop(0))
            e.step(t, imu_data.accel_b[k], imu_data.gyro_b[k])
            if e is est and est.initialised:
                forward[float(t)] = (k, est.x, est.p)
    np.testing.assert_array_equal(est.x, plain.x)
    np.testing.assert_array_equal(est.p, plain.p)
    assert est.numpy_predictions == 0 or est.step_backend == "numpy"  # the kernel gave every transition
    low, high = chi2_quantile(0.025, 3), chi2_quantile(0.975, 3)
    squared = {"forward": [], "smoothed": []}
    inside, larger, count = 0, 0, 0
    for s in est.smoothed():
        k, x_f, p_f = forward[s.t]
        errors = {name: est.solution_of(s.t, x, p).r_e - imu_data.truth.r_e[k]
                  for name, x, p in (("forward", x_f, p_f), ("smoothed", s.x, s.p))}
        if outage[0] < s.t < outage[1]:
            for name, error in errors.items():
                squared[name].append(error @ error)
        larger += np.linalg.eigvalsh(p_f - s.p).min() < -1e-9 * np.abs(p_f).max()
        error = errors["smoothed"]
        nees = error @ np.linalg.solve(est.solution_of(s.t, s.x, s.p).cov_r_e, error)
        inside += low <= nees <= high
        count += 1
    assert count == len(forward)  # one smoothed state a reading (the inner nodes not given out)
    rmse = {name: float(np.sqrt(np.mean(v))) for name, v in squared.items()}
    assert rmse["smoothed"] <= rmse["forward"] / 3.0, rmse
    assert larger == 0
    assert inside >= 0.9 * count, inside / count


def test_segments_are_smoothed_each_on_its_own(tmp_path):
    """Transitions that do not join (a restart across a long gap) end a segment: the earlier one is
    smoothed from its last prediction, exactly as alone, and nothing of the later one reaches it."""
    f, q, h = _constant_velocity()
    r = np.diag([4.0, 1.0])
    filt = CrossCovarianceFilter(4, lambda x, dx: x + dx, lambda ref, x: x - ref[..., None, :], alpha=0.5)

    def segment(store, t0, x, p, n, seed):
        rng = np.random.default_rng(seed)
        for k in range(n):
            filt.begin()
            x_pred, p_pred = filt.predict_errors(x, p, lambda x, o: (f @ x, o @ f.T), q)
            store.add(Transition(t0 + k * DT_S, t0 + (k + 1) * DT_S, x, p, x_pred, p_pred, filt.cross))
            y = h @ x_pred + rng.standard_normal(2)
            x, p = filt.update_unscented(x_pred, p_pred, y, lambda pts: pts[..., :2], r)[:2]
        return x, p
    x0, p0 = np.array([0.0, 0.0, 1.0, -0.5]), np.eye(4)
    both, alone = TransitionStore(tmp_path / "both", chunk=8), TransitionStore(tmp_path / "alone", chunk=8)
    for store in (both, alone):
        segment(store, 0.0, x0, p0, 30, 1)
    x, p = segment(both, 100.0, x0 + 5.0, 2.0 * p0, 20, 2)
    smoothed = list(smooth(filt, both, Smoothed(102.0, x, p)))[::-1]
    last = alone.recent()
    reference = list(smooth(filt, alone, Smoothed(3.0, last["x_pred"][-1], last["p_pred"][-1])))[::-1]
    assert [s.t for s in smoothed[:31]] == [s.t for s in reference]
    np.testing.assert_array_equal(np.array([s.x for s in smoothed[:31]]), np.array([s.x for s in reference]))
    np.testing.assert_array_equal(np.array([s.p for s in smoothed[:31]]), np.array([s.p for s in reference]))
    assert len(smoothed) == 31 + 21 and smoothed[31].t == 100.0


def test_late_measurements_rewrite_the_transitions_they_re_run():
    """Fixes fused 0.25 s late (each replays the history since its stamp) give exactly the smoothed
    trajectory of their in-order arrival: the replays drop the transitions they re-run and store
    them again (counted), so nothing of the state before the late fix is left in the store."""
    trajectory = Manoeuvring(duration_s=10.0)
    imu_data, _ = simulated(trajectory, 4.0)
    fixes = GnssReceiver(rate_hz=2.0).fixes(trajectory, 3.5, seed=3)
    smoothed, stores = [], []
    for delay in (0.0, 0.25):
        est = SmoothingEstimator(config_for(trajectory, imu_data))
        run(est, imu_data, fixes_as_observations(est, fixes), delay)
        assert est.aiding_counters["gnss_position"]["applied_late"] == (len(fixes.t) if delay else 0)
        smoothed.append(list(est.smoothed_in_order()))
        stores.append(est.store)
    assert stores[0].rewritten == 0 and stores[1].rewritten >= 20 * len(fixes.t)
    assert stores[1].count == stores[0].count + stores[1].rewritten
    assert [s.t for s in smoothed[1]] == [s.t for s in smoothed[0]]
    np.testing.assert_array_equal(np.array([s.x for s in smoothed[1]]), np.array([s.x for s in smoothed[0]]))
    np.testing.assert_array_equal(np.array([s.p for s in smoothed[1]]), np.array([s.p for s in smoothed[0]]))


def test_starts_that_are_the_previous_prediction_are_not_written_twice(tmp_path):
    """A transition that starts at the previous one's prediction (the same arrays: no update
    between) goes to disk without its start, which is read back from that prediction: smoothed
    through chunks of 4 on disk, the trajectory is the one smoothed all in memory, bit for bit, and
    the chunks are smaller by those starts (and the symmetric covariances by their lower triangles)."""
    f, q, h = _constant_velocity()
    filt = CrossCovarianceFilter(4, lambda x, dx: x + dx, lambda ref, x: x - ref[..., None, :], alpha=0.5)
    stores = TransitionStore(tmp_path / "disk", chunk=4, keep_s=0.0), TransitionStore(tmp_path / "memory")
    rng = np.random.default_rng(4)
    x, p = np.zeros(4), np.eye(4)
    for k in range(40):
        filt.begin()
        x_pred, p_pred = filt.predict_errors(x, p, lambda x, o: (f @ x, o @ f.T), q)
        p_pred = symmetrize(p_pred)  # as the filter's steps end: on disk as upper triangles
        for store in stores:
            store.add(Transition(k * DT_S, (k + 1) * DT_S, x, p, x_pred, p_pred, filt.cross))
        x, p = x_pred, p_pred
        if k % 5 == 4:  # an update every fifth interval
            y = h @ x_pred + rng.standard_normal(2)
            x, p = filt.update_unscented(x_pred, p_pred, y, lambda pts: pts[..., :2], np.eye(2))[:2]
    disk, memory = (list(smooth(filt, store, Smoothed(4.0, x, p))) for store in stores)
    assert len(stores[0].files) == 9 and stores[1].files == []
    np.testing.assert_array_equal(np.array([s.x for s in disk]), np.array([s.x for s in memory]))
    np.testing.assert_array_equal(np.array([s.p for s in disk]), np.array([s.p for s in memory]))
    written = TransitionStore.stored(stores[0].files[1])["x"]
    assert len(written) == 2  # of 4: the chunk's first, and the one after an update
    assert TransitionStore.stored(stores[0].files[1])["p_pred"].shape == (4, 10)
    assert TransitionStore.stored(stores[0].files[1])["p"].shape == (2, 10)


def test_a_cross_covariance_that_is_its_own_start_is_stored_once(tmp_path):
    """The measurement formulation's ``(x, P) -> (x, P + Q)`` (its cross covariance ``P`` itself, the
    same array: every other transition) is stored without it, neither copied nor written, and read
    back from its start: smoothed through chunks of 4 on disk and all in memory, the trajectory is
    the one whose cross covariances were given as copies (stored as any other), bit for bit; the
    chunks' cross covariances hold half their rows."""
    f, q, h = _constant_velocity()
    filt = CrossCovarianceFilter(4, lambda x, dx: x + dx, lambda ref, x: x - ref[..., None, :], alpha=0.5)
    stores = (TransitionStore(tmp_path / "disk", chunk=4, keep_s=0.0), TransitionStore(tmp_path / "memory"),
              TransitionStore(tmp_path / "copies"))
    rng = np.random.default_rng(8)
    x, p = np.zeros(4), np.eye(4)
    for k in range(40):
        p_q = symmetrize(p + q)
        filt.begin()
        x_pred, p_pred = filt.predict_errors(x, p_q, lambda x, o: (f @ x, o @ f.T), np.zeros((4, 4)))
        p_pred = symmetrize(p_pred)
        for store in stores:
            store.add(Transition(k * DT_S, k * DT_S, x, p, x, p_q, p.copy() if store is stores[2] else p))
            store.add(Transition(k * DT_S, (k + 1) * DT_S, x, p_q, x_pred, p_pred, filt.cross, inner=True))
        x, p = x_pred, p_pred
        if k % 5 == 4:  # an update every fifth interval
            y = h @ x_pred + rng.standard_normal(2)
            x, p = filt.update_unscented(x_pred, p_pred, y, lambda pts: pts[..., :2], np.eye(2))[:2]
    disk, memory, copies = (list(smooth(filt, store, Smoothed(4.0, x, p))) for store in stores)
    assert len(stores[0].files) == 19 and stores[1].files == stores[2].files == []
    assert len(disk) == 41 and np.abs(disk[20].x - copies[0].x).max() > 0.1
    for smoothed in (disk, memory):
        np.testing.assert_array_equal(np.array([s.x for s in smoothed]), np.array([s.x for s in copies]))
        np.testing.assert_array_equal(np.array([s.p for s in smoothed]), np.array([s.p for s in copies]))
    assert TransitionStore.stored(stores[0].files[1])["cross"].shape == (2, 4, 4)


def test_rows_grown_for_a_long_history_write_their_old_chunks_at_once(tmp_path):
    """A ``keep_s`` longer than a chunk's rows grows the rows (four chunks of 2 here); once full,
    every whole chunk older than ``keep_s`` goes to disk at once (two here, the rest moved up once),
    the starts that are the previous prediction filled in at each chunk's first row: smoothed, the
    trajectory is the one smoothed all in memory, bit for bit."""
    f, q, h = _constant_velocity()
    filt = CrossCovarianceFilter(4, lambda x, dx: x + dx, lambda ref, x: x - ref[..., None, :], alpha=0.5)
    stores = (TransitionStore(tmp_path / "disk", chunk=2, keep_s=2.5 * DT_S),
              TransitionStore(tmp_path / "memory"))
    rng = np.random.default_rng(5)
    x, p = np.zeros(4), np.eye(4)
    files = []
    for k in range(40):
        filt.begin()
        x_pred, p_pred = filt.predict_errors(x, p, lambda x, o: (f @ x, o @ f.T), q)
        p_pred = symmetrize(p_pred)
        for store in stores:
            store.add(Transition(k * DT_S, (k + 1) * DT_S, x, p, x_pred, p_pred, filt.cross))
        files.append(len(stores[0].files))
        x, p = x_pred, p_pred
        if k % 7 == 6:  # an update every seventh interval: most starts are the previous prediction
            y = h @ x_pred + rng.standard_normal(2)
            x, p = filt.update_unscented(x_pred, p_pred, y, lambda pts: pts[..., :2], np.eye(2))[:2]
    # Grown to 8 rows at the 4th; full at the 8th: 2 chunks out (rows 1-4), 4 kept; then every 4th.
    assert files[:12] == [0] * 7 + [2] * 4 + [4] and stores[0].in_memory == 4
    disk, memory = (list(smooth(filt, store, Smoothed(4.0, x, p))) for store in stores)
    assert len(disk) == 41
    np.testing.assert_array_equal(np.array([s.x for s in disk]), np.array([s.x for s in memory]))
    np.testing.assert_array_equal(np.array([s.p for s in disk]), np.array([s.p for s in memory]))


@pytest.mark.parametrize("states", [16, 28])
def test_p_plus_q_kept_as_its_diagonal_is_the_kernels_to_the_bit(tmp_path, states):
    """The measurement formulation's ``(x, P) -> (x, P + Q)`` from the compiled step (a
    multiplicative attitude: ``Q`` diagonal) is stored as ``Q``'s diagonal and ``P + Q`` made again
    from its start: smoothed through chunks of 64 on disk, the trajectory is the one from a store
    given every ``P + Q`` whole (the same transitions without ``noise``), bit for bit; the chunks
    hold half the predicted covariances (a wrong ``dt`` or diagonal changes the states)."""
    if compiled.load() is None:
        pytest.skip("numba is not installed: the numpy step's transitions keep P + Q whole")

    class Whole(TransitionStore):
        def add(self, step: Transition) -> None:
            super().add(dataclasses.replace(step, noise=None))
    trajectory = Manoeuvring(duration_s=10.0)
    imu_data, _ = simulated(trajectory, 4.0)
    fixes = GnssReceiver(rate_hz=2.0).fixes(trajectory, 3.5, seed=3)
    stores = (TransitionStore(tmp_path / "diagonal", chunk=64, keep_s=0.5),
              Whole(tmp_path / "whole", chunk=64, keep_s=0.5))
    smoothed = []
    for store in stores:
        config = config_for(trajectory, imu_data, imu_role="measurement", filter_states=states)
        est = SmoothingEstimator(config, store=store)
        run(est, imu_data, fixes_as_observations(est, fixes))
        smoothed.append(list(est.smoothed()))
    diagonal, whole = (store.files[1] for store in stores)
    diagonal, whole = TransitionStore.stored(diagonal), TransitionStore.stored(whole)
    assert diagonal["noisy"].sum() == 32 and len(diagonal["p_pred"]) == 32
    assert whole["noisy"].sum() == 0 and len(whole["p_pred"]) == 64
    assert len(smoothed[0]) > 300
    for field in ("x", "p"):
        np.testing.assert_array_equal(np.array([getattr(s, field) for s in smoothed[0]]),
                                      np.array([getattr(s, field) for s in smoothed[1]]))


def test_a_covariance_plus_a_diagonal_is_the_sum_with_the_full_matrix():
    """:func:`noise_added` is ``P + Q`` with ``Q`` whole (zeros off the diagonal) to the bit, a
    negative zero off the diagonal made positive as that sum makes it, in new memory or reused."""
    rng = np.random.default_rng(2)
    p = rng.standard_normal((3, 5, 5))
    p[0, 1, 2] = -0.0
    noise = rng.random((3, 5))
    expected = p + np.stack([np.diag(d) for d in noise])
    got = noise_added(p, noise)
    assert got.tobytes() == expected.tobytes() and np.signbit(got[0, 1, 2]) == np.signbit(expected[0, 1, 2])
    assert not np.signbit(got[0, 1, 2])
    reused = np.full(p.shape, 7.0)  # memory reused chunk after chunk: whatever it held is gone
    assert noise_added(p, noise, reused) is reused and reused.tobytes() == expected.tobytes()


def _anon_huge_pages_kb() -> int:
    """The process's anonymous memory in transparent huge pages, kB (Linux's smaps_rollup)."""
    with open("/proc/self/smaps_rollup", encoding="ascii") as rollup:
        return next(int(line.split()[1]) for line in rollup if line.startswith("AnonHugePages:"))


def test_small_pages_gives_numpys_large_arrays_no_huge_pages_inside_only():
    """A 32 MB array made and written inside ``small_pages`` gets no transparent huge page, one
    made outside (before and after) gets them (numpy advises its arrays of 4 MB and more); the
    process's setting is back as it was after, and after a nested use."""
    thp = Path("/sys/kernel/mm/transparent_hugepage/enabled")
    if not Path("/proc/self/smaps_rollup").is_file() or not thp.is_file() or "[never]" in thp.read_text():
        pytest.skip("no transparent huge pages here (Linux with THP madvise or always)")
    kept = []

    def huge_kb() -> int:
        before = _anon_huge_pages_kb()
        kept.append(np.ones(4 << 20))  # 32 MB, every page written
        return _anon_huge_pages_kb() - before

    outside = huge_kb()
    if outside == 0:
        pytest.skip("no huge page free for a 32 MB array even outside (memory fragmented)")
    with small_pages():
        with small_pages():
            assert huge_kb() == 0
        assert huge_kb() == 0  # the nested one left it off
    assert huge_kb() > 0


def test_the_core_uses_no_private_numpy_module():
    """numpy's private modules (``numpy._core``, ``numpy.core``: its switch of huge pages among
    them) change without notice between versions: the core imports none."""
    core = Path(__file__).resolve().parents[1] / "sins_ukf_core"
    for path in sorted(core.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            assert not [n for n in names if n.split(".")[:2] in (["numpy", "_core"], ["numpy", "core"])], path


def test_a_chunk_made_whole_compiled_is_numpys_to_the_bit(tmp_path):
    """``compiled.smoothing.chunk_from_disk`` (the chunk read back in one pass) gives what the numpy
    reference (``transitions._made_whole``) gives, bit for bit, for chunks with every kind of row:
    starts joined to the previous prediction and written, cross covariances that are their starts,
    ``P + Q`` kept as ``Q``'s diagonal over starts with negative zeros (``p + 0.0`` makes them
    positive), and a chunk whose predictions are not all symmetric (written whole)."""
    if compiled.load() is None:
        pytest.skip("numba is not installed")
    from sins_ukf_core.compiled import smoothing
    from sins_ukf_core.transitions import _kernels, _made_whole
    assert _kernels() is smoothing  # the store reads its chunks back through the kernel
    rng = np.random.default_rng(11)
    m, n_x = 5, 6
    store = TransitionStore(tmp_path, chunk=8, keep_s=0.0)
    x, p = rng.standard_normal(n_x), np.eye(m)
    p[0, 1] = p[1, 0] = -0.0
    for k in range(40):
        noise = rng.random(m)
        store.add(Transition(k * DT_S, k * DT_S, x, p, x, p + np.diag(noise), p, noise=noise))
        a = rng.standard_normal((m, m))
        x_inner, p_inner = rng.standard_normal(n_x), a @ a.T
        b = rng.standard_normal((m, m))
        p_pred = b @ b.T + (1e-3 * a if k == 13 else 0.0)  # not symmetric: its chunk written whole
        x_pred = rng.standard_normal(n_x)
        store.add(Transition(k * DT_S, (k + 1) * DT_S, x_inner, p_inner, x_pred, p_pred,
                             rng.standard_normal((m, m)), inner=True))
        x, p = (x_pred, p_pred) if k % 3 else (rng.standard_normal(n_x), p_inner.copy())  # an update
    assert len(store.files) >= 8
    shapes = {TransitionStore.stored(path)["p_pred"].ndim for path in store.files}
    assert shapes == {2, 3}  # triangles, and the chunk written whole
    chunks = store.backward()
    next(chunks)  # the one in memory
    signs = []
    for path, chunk in zip(reversed(store.files), chunks, strict=True):  # each valid until the next
        reference = _made_whole(TransitionStore.stored(path), {})
        assert chunk[SCRATCH] and reference[SCRATCH]
        for field in ("x", "p", "x_pred", "p_pred", "cross", "t_from", "t_to", "inner"):
            assert chunk[field].shape == reference[field].shape
            assert chunk[field].tobytes() == reference[field].tobytes(), field
        signs.append((np.signbit(chunk["p"][0, 0, 1]), np.signbit(chunk["p_pred"][0, 0, 1])))
    assert signs[-1] == (True, False)  # the first start's negative zero kept, its P + Q's made positive
