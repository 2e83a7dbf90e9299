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
    est = _filter(imu_role="input" if states in (15, 21) else "measurement", filter_states=states)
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
    est = _filter(imu_role=imu_role, filter_states=states, attitude=attitude, integrator=integrator)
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
    est = _filter(imu_role="measurement", filter_states=16)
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
    est = _filter(imu_role="measurement", filter_states=28, sensor_errors_from_imu=sensor_errors_from_imu)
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


# --- The aiding's measurement updates (sins_ukf_core.compiled.update) ------------------------------
# Tolerances as above (rounding only): the innovation, S and Pxz within 1e-7 of their scales
# (sqrt(S_ii S_jj), sqrt(P_ii S_jj)), d^2 within 1e-9 relative (measured: at most 1e-12 here).


def _updates(est: Estimator):
    from sins_ukf_core.compiled.update import CompiledUpdate
    # With the models' compiled arithmetic (sins_ukf_core.measurements.points), as an estimator's.
    return CompiledUpdate(compiled.make_spec(est.model), est.filter, compiled.load(), compiled.models())


def _observations(est: Estimator) -> dict:
    """One of each kind of input, each away from the estimate (a 1 m / 0.3 m/s disagreement)."""
    import dataclasses

    from sins_ukf_core import earth
    from sins_ukf_core.measurements import AidingSensors
    from sins_ukf_core.measurements.zero_motion import zero_velocity
    sensors = AidingSensors(est.config.replace(gnss_lever_arm_m=(0.4, -0.2, 1.1),
                                               wheel_lever_arm_m=(-0.8, 0.3, -0.2)))
    t = est.t
    wheel = sensors.wheel_speed(t, float(np.linalg.norm(est.x[3:6])) + 0.3, 0.05)
    nhc = sensors.non_holonomic(t)
    v_enu = est.c_en.T @ est.x[3:6] + np.array([0.3, -0.2, 0.1])
    fix = earth.ecef_to_geodetic(est.x[:3] + 1.0)
    observations = {"fix": sensors.fix(t, *fix, np.diag([1.0, 2.0, 4.0])),
                    # at the IMU's point: GnssPosition.sigma_point_form's, a fused kernel's
                    "fix without lever arm": AidingSensors(est.config).fix(t, *fix, np.diag([1.0, 2.0, 4.0])),
                    "gnss velocity": sensors.velocity_enu(t, v_enu, 0.1, 0.2, np.eye(3) * 0.01),
                    "wheel speed": wheel, "NHC": nhc, "ZUPT": zero_velocity(t, 5.0)}
    return {kind: dataclasses.replace(obs, predict=obs.predict_at(est.model, est.x, est.p), predict_at=None)
            if obs.predict_at is not None else obs for kind, obs in observations.items()}


KINDS = ("fix", "fix without lever arm", "gnss velocity", "wheel speed", "NHC", "ZUPT")


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize(("imu_role", "states", "attitude"), [("input", 21, "multiplicative"),
                                                                ("input", 15, "additive"),
                                                                ("measurement", 28, "multiplicative")])
def test_the_compiled_innovation_is_the_filters(kind, imu_role, states, attitude):
    """The sigma points, the model's predictions on them (the model's own numpy code, lever arms
    and all), the innovation, ``S``, ``Pxz`` and ``d^2``, against ``SigmaPointFilter.innovate``."""
    from functools import partial
    est = _filter(imu_role=imu_role, filter_states=states, attitude=attitude)
    obs = _observations(est)[kind]
    measure = partial(obs.predict, est.model)
    reference = est.filter.innovate(est.x, est.p, obs.y, measure, obs.r)
    fast = _updates(est).innovate(est.x, est.p, obs.y, measure, obs.r)
    s_scale = np.sqrt(np.diag(reference.s))
    _assert_within(fast.innovation - reference.innovation, 1e-7 * s_scale)
    _assert_within(fast.s - reference.s, 1e-7 * s_scale[:, None] * s_scale[None, :])
    p_scale = np.sqrt(np.diag(est.p))
    _assert_within(fast.pxz - reference.pxz, 1e-7 * p_scale[:, None] * s_scale[None, :])
    np.testing.assert_allclose(fast.mahalanobis_squared(), reference.mahalanobis_squared(), rtol=1e-9)
    assert np.abs(reference.innovation).max() > 0.05  # a disagreement: the comparison means something


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("constrained", [None, "consider", "projection"])
def test_the_compiled_correction_is_the_filters(kind, constrained):
    """The gain, its consider rows or projection, the covariance update and the retraction, against
    ``SigmaPointFilter.correct``; a refused update leaves the state as it was, bit for bit."""
    from functools import partial
    est = _filter(imu_role="input", filter_states=21)
    obs = _observations(est)[kind]
    m = est.p.shape[0]
    consider = projection = None
    if constrained == "consider":
        consider = np.zeros(m, dtype=bool)
        consider[6:9] = True
    elif constrained == "projection":
        u = np.zeros(m)
        u[2], u[8] = 0.6, 0.8
        projection = np.eye(m) - np.outer(u, u)
    updates = _updates(est)
    measure = partial(obs.predict, est.model)
    reference = est.filter.innovate(est.x, est.p, obs.y, measure, obs.r)
    fast = updates.innovate(est.x, est.p, obs.y, measure, obs.r)
    x_ref, p_ref = est.filter.correct(est.x, est.p, reference, True, consider, projection)
    x_fast, p_fast = updates.correct(est.x, est.p, fast, True, consider, projection)
    assert updates.numpy_updates == 0
    _assert_state_close(x_fast, x_ref)
    _assert_covariance_close(p_fast, p_ref)
    assert not np.allclose(x_fast, est.x)
    if consider is not None:
        assert np.array_equal(x_fast[6:10], est.x[6:10])  # the consider states unmoved
    x_kept, p_kept = updates.correct(est.x, est.p, fast, False, consider, projection)
    assert np.array_equal(x_kept, est.x) and np.array_equal(p_kept, est.p)


def test_a_batch_is_corrected_filter_by_filter():
    """Two filters, the second's covariance four times the first's and only the first accepted:
    each as the numpy reference updates it."""
    from functools import partial
    est = _filter(imu_role="input", filter_states=21)
    obs = _observations(est)["fix"]
    x = np.stack((est.x, est.x))
    p = np.stack((est.p, 4.0 * est.p))
    y, r = np.broadcast_to(obs.y, (2, 3)), np.broadcast_to(obs.r, (2, 3, 3))
    fix_e, c_ne = obs.predict.keywords["fix_e"], obs.predict.keywords["c_ne"]
    measure = partial(obs.predict.func, est.model, fix_e=fix_e[None], c_ne=c_ne[None])
    accept = np.array([True, False])
    updates = _updates(est)
    reference = est.filter.innovate(x, p, y, measure, r)
    fast = updates.innovate(x, p, y, measure, r)
    np.testing.assert_allclose(fast.mahalanobis_squared(), reference.mahalanobis_squared(), rtol=1e-9)
    x_ref, p_ref = est.filter.correct(x, p, reference, accept)
    x_fast, p_fast = updates.correct(x, p, fast, accept)
    for b in range(2):
        _assert_state_close(x_fast[b], x_ref[b])
        _assert_covariance_close(p_fast[b], p_ref[b])
    assert np.array_equal(x_fast[1], x[1]) and not np.allclose(x_fast[0], x[0])


def test_what_the_kernels_refuse_the_reference_repairs_and_counts():
    """A covariance that is not positive definite: the kernels refuse it, the numpy reference
    repairs it (``repairs`` counted) and ``numpy_updates`` counts the hand-over."""
    from functools import partial
    est = _filter(imu_role="input", filter_states=21)
    obs = _observations(est)["fix"]
    p = est.p.copy()
    p[4, 4] = -p[4, 4]
    updates = _updates(est)
    repairs = est.filter.repairs
    nu = updates.innovate(est.x, p, obs.y, partial(obs.predict, est.model), obs.r)
    assert updates.numpy_updates == 1 and est.filter.repairs == repairs + 1
    assert type(nu).__name__ == "Innovation"
    x_new, p_new = updates.correct(est.x, p, nu)
    assert np.isfinite(x_new).all() and np.all(np.linalg.eigvalsh(p_new) > 0.0)


@pytest.mark.parametrize("substeps", [1, 3])
@pytest.mark.parametrize("integrator", ["study", "second_order"])
@pytest.mark.parametrize("states", [16, 28])
def test_the_measurement_steps_smoother_outputs_are_the_filters(states, integrator, substeps):
    """The measurement formulation's step with the smoother's outputs (``advance_measurement``'s
    ``cross``, ``inner_x``, ``inner_p``) against the numpy step through ``CrossCovarianceFilter``:
    the step's result, the predictions' chained cross covariance, the node they start from
    (``second_order``: after the IMU update; ``study``: the prediction before it) and ``P + Q``;
    the cross covariance far from zero and, ``second_order``, the update far from the prior."""
    from sins_ukf_core.smoother import CrossCovarianceFilter
    est = _filter(imu_role="measurement", filter_states=states, integrator=integrator)
    model, x, p = est.model, est.x.copy(), est.p.copy()
    m, config = model.error_dim, est.config
    filt = CrossCovarianceFilter(m, model.retract, model.local, config.ukf_alpha, config.ukf_beta,
                                 config.ukf_kappa, project=model.project)
    y = model.measure(x) + np.array([0.05, -0.03, 0.02, 1e-3, -2e-3, 5e-4])
    r = np.diag([0.0025, 0.0025, 0.0025, 2.5e-5, 2.5e-5, 2.5e-5])
    cross, inner = np.full((m, m), np.nan), (np.full(len(x), np.nan), np.full((2, m, m), np.nan))
    step = compiled.CompiledStep(model, filt, compiled.load())
    fast = step.advance(filt, x, p, STEP_S, y, r, True, substeps, cross, inner)
    filt.begin()
    reference = model.advance(filt, x, p, STEP_S, y, r, True, substeps)
    _assert_state_close(fast[0], reference[0])
    _assert_covariance_close(fast[1], reference[1])
    node = filt.predicted if integrator == "study" else filt.start
    _assert_state_close(inner[0], node[0])
    _assert_covariance_close(inner[1][0], node[1])
    before, after = np.sqrt(np.diag(filt.start[1])), np.sqrt(np.diag(filt.predicted[1]))
    _assert_within(cross - filt.cross, 1e-7 * np.outer(before, after))
    assert np.abs(filt.cross / np.outer(before, after)).max() > 0.5  # correlations, not rounding
    if integrator == "second_order":
        _assert_covariance_close(inner[1][1], filt.prior[1])
        assert np.abs(inner[1][0] - inner[1][1]).max() > 1e-3 * np.abs(inner[1][1]).max()
