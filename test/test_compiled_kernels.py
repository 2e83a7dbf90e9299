"""Each numba kernel of sins_ukf_core/compiled/ against its numpy reference, on its own: the
sigma points (``sigma_offsets`` against ``SigmaPointFilter.sigma_offsets``), the propagation of a
cloud (``propagate_cloud`` against ``StrapdownModel.propagate_errors``) in every configuration it
covers, and each IMU update (``update_direct``, 16 states, against ``SigmaPointFilter.update_direct``;
``measure`` and ``update_unscented``, 28 states, with and without consider states, against
``MeasurementModel.measure`` and ``SigmaPointFilter.update_unscented``). test/test_compiled.py
checks them together, as whole steps over a trajectory; here a wrong kernel is named.

The inputs are a filter part-way along the manoeuvring trajectory (real motion: turning,
climbing, accelerating), with a covariance whose every pair of components is correlated. The
tolerance is test_compiled.py's (rounding only: the two do the same arithmetic in another order),
applied per array: 1e-7 of each covariance entry's scale ``sqrt(P_ii P_jj)``, 1e-9 relative for a
state, and for the propagated errors 1e-8 of each component's largest value over the cloud
(measured: at most 4.1e-10, in the multiplicative second-order scheme, where the ECEF positions'
rounding enters every point's error; 3e-15 elsewhere; a wrong reading bound moves them by 3e-4)."""

from __future__ import annotations

import numpy as np
import pytest
from test_compiled import MANOEUVRING, NOISE

from sins_ukf_core import compiled
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.estimator import Estimator

pytestmark = pytest.mark.skipif(compiled.load() is None, reason=f"no numba: {compiled.unavailable_reason()}")

STEP_S = 0.02  # MANOEUVRING's interval (50 Hz)
PROPAGATED = [(role, states, attitude, integrator)
              for role, states in (("input", 15), ("input", 21), ("measurement", 16), ("measurement", 28))
              for attitude in ("multiplicative", "additive") for integrator in ("second_order", "study")]


def _kernels():
    from sins_ukf_core.compiled import cloud, step
    return cloud, step


def _filter(k: int = 100, **settings) -> Estimator:
    """A numpy-step filter run along the manoeuvring trajectory to its ``k``-th reading, its
    covariance then made fully correlated (as a filter's becomes once aided)."""
    est = Estimator(EstimatorConfig(**NOISE, **settings, step_backend="numpy"))
    truth = MANOEUVRING.truth
    est.initialize(truth.t[0], truth.r_e[0], truth.v_e[0], truth.q_eb[0], MANOEUVRING.accel_b[0],
                   MANOEUVRING.gyro_b[0])
    for i in range(1, k + 1):
        est.step(truth.t[i], MANOEUVRING.accel_b[i], MANOEUVRING.gyro_b[i])
    rng = np.random.default_rng(3)
    sigma = np.sqrt(np.diag(est.p))
    mixing = np.eye(len(sigma)) + 0.3 * rng.standard_normal((len(sigma), len(sigma))) / np.sqrt(len(sigma))
    est.p = (sigma[:, None] * (mixing @ mixing.T) * sigma[None, :]).copy()
    return est


def _assert_within(difference, bound):
    """Every ``|difference|`` within ``bound`` (broadcast), the worst ratio named if not."""
    ratio = np.abs(difference) / np.broadcast_to(bound, np.shape(difference))
    worst = np.unravel_index(ratio.argmax(), ratio.shape)
    assert np.all(ratio <= 1.0), f"worst |difference| / bound {ratio.max():.3g} at {worst}"


def _assert_covariance_close(p_fast, p_ref):
    scale = np.sqrt(np.abs(np.diag(p_ref)))
    _assert_within(p_fast - p_ref, 1e-7 * scale[:, None] * scale[None, :] + 1e-300)


def _assert_state_close(x_fast, x_ref):
    np.testing.assert_allclose(x_fast, x_ref, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("states", [15, 16, 21, 28])
def test_sigma_offsets_are_the_filters(states):
    """Zero, then +-scale times chol(P)'s columns: the same LAPACK factor, so to the last bit but
    the product's rounding; and a covariance that is not positive definite is refused (numpy's
    reference repairs it, counted; the kernel leaves that to it)."""
    _, step = _kernels()
    est = _filter(imu_role="input" if states in (15, 21) else "measurement", states=states)
    m = est.p.shape[0]
    offsets = np.empty((2 * m + 1, m))
    assert step.sigma_offsets(est.p, est.filter.weights.scale, offsets)
    reference = est.filter.sigma_offsets(est.p)
    scale = np.sqrt(np.diag(est.p))
    _assert_within(offsets - reference, 1e-12 * est.filter.weights.scale * scale + 1e-300)
    assert np.all(offsets[0] == 0.0)
    indefinite = est.p.copy()
    indefinite[0, 0] = -indefinite[0, 0]
    assert not step.sigma_offsets(indefinite, est.filter.weights.scale, offsets)


@pytest.mark.parametrize(("imu_role", "states", "attitude", "integrator"), PROPAGATED)
def test_propagating_a_cloud_is_the_models_propagate_errors(imu_role, states, attitude, integrator):
    """One interval of every sigma point, the readings' bounds as each formulation gives them
    (the carried reading to the next one for the input role; an update's change for the
    measurement role's second-order scheme), gravity linearised about the same reference."""
    cloud, _ = _kernels()
    est = _filter(imu_role=imu_role, states=states, attitude=attitude, integrator=integrator)
    model, x, p = est.model, est.x.copy(), est.p
    offsets = est.filter.sigma_offsets(p)
    if imu_role == "input":
        start = x[model.layout.state.reading].copy()
        end = np.concatenate((MANOEUVRING.accel_b[101], MANOEUVRING.gyro_b[101]))
    else:
        change = np.array([-0.02, 0.01, 0.03, -1e-3, 2e-3, 5e-4])
        start = change if integrator == "second_order" else np.zeros(6)
        end = 0.5 * start
    centre_ref, errors_ref = model.propagate_errors(x, offsets, STEP_S, start, end)
    r_ref, g_ref, gradient = (np.asarray(a, dtype=float) for a in model.cloud_gravity.current())
    centre, errors = np.empty_like(centre_ref), np.empty_like(errors_ref)
    cloud.propagate_cloud(compiled.make_spec(model), x, offsets, STEP_S, start, end, r_ref.reshape(3),
                          g_ref.reshape(3), gradient.reshape(3, 3), centre, errors)
    if imu_role == "input":  # the carried reading: the kernel's caller writes it (advance_input)
        reading = model.layout.state.reading
        centre[reading] = centre_ref[reading]
    _assert_state_close(centre, centre_ref)
    spread = np.abs(errors_ref).max(axis=0)
    _assert_within(errors - errors_ref, 1e-8 * spread + 1e-300)


def test_the_direct_update_is_the_filters():
    """16 states: the readings measure the f_b and w_ib_b error components (H = [0 I])."""
    _, step = _kernels()
    est = _filter(imu_role="measurement", states=16)
    model, x, p = est.model, est.x.copy(), est.p.copy()
    y = model.measure(x) + np.array([0.05, -0.03, 0.02, 1e-3, -2e-3, 5e-4])
    r = np.diag([0.0025, 0.0025, 0.0025, 2.5e-5, 2.5e-5, 2.5e-5])
    x_ref, p_ref, _ = est.filter.update_direct(x, p, y - model.measure(x), model.measured_components, r)
    status, x_fast, p_fast = step.update_direct(compiled.make_spec(model), x.copy(), p.copy(), y, r)
    assert status == step.OK
    _assert_state_close(x_fast, x_ref)
    _assert_covariance_close(p_fast, p_ref)
    assert not np.allclose(x_ref, x)  # the update moved the estimate: the comparison means something


@pytest.mark.parametrize("sensor_errors_from_imu", [False, True], ids=["consider", "estimated"])
def test_the_unscented_update_and_its_measurement_are_the_filters(sensor_errors_from_imu):
    """28 states, eq. 8's readings ``(1 + s) f + b``: the points' predicted readings, then the
    update, with the sensor errors as consider states (the default) and estimated."""
    _, step = _kernels()
    est = _filter(imu_role="measurement", states=28, sensor_errors_from_imu=sensor_errors_from_imu)
    model, x, p = est.model, est.x.copy(), est.p.copy()
    spec = compiled.make_spec(model)
    offsets = est.filter.sigma_offsets(p)
    z = np.empty((offsets.shape[0], 6))
    step.measure(spec, x, offsets, z)
    np.testing.assert_allclose(z, model.measure(model.retract(x, offsets)), rtol=1e-13, atol=1e-15)
    y = model.measure(x) + np.array([0.05, -0.03, 0.02, 1e-3, -2e-3, 5e-4])
    r = np.diag([0.0025, 0.0025, 0.0025, 2.5e-5, 2.5e-5, 2.5e-5])
    x_ref, p_ref, _ = est.filter.update_unscented(x, p, y, model.measure, r, consider=model.consider)
    w = est.filter.weights
    weights = np.stack((np.full_like(w.mean, w.scale), w.mean, w.cov))
    status, x_fast, p_fast = step.update_unscented(spec, weights, x.copy(), p.copy(), y, r)
    assert status == step.OK
    _assert_state_close(x_fast, x_ref)
    _assert_covariance_close(p_fast, p_ref)
    sensor = model.layout.state.sensor_errors
    assert np.array_equal(x_fast[sensor], x[sensor]) != sensor_errors_from_imu  # consider: unmoved
