"""The measurement models' compiled arithmetic (sins_ukf_core/measurements/points.py, compiled by
sins_ukf_core/compiled/model_kernels.py) against its numpy form, function by function, on a filter's
real sigma points; and that a compiled update runs it (test_compiled_kernels.py compares whole
innovations, the compiled models in them, with the numpy reference's).

The tolerance is test_compiled.py's for a state (rounding only: the compiled rotation writes out
the nine products numpy's ``@`` sums; 1e-9 relative, and 1e-12 m/s absolute for a component near
zero; measured: at most 4e-16 m/s here, where a sign error in any product moves them by 1e-2)."""

from __future__ import annotations

import subprocess
import sys
from functools import partial

import numpy as np
import pytest
from test_compiled_kernels import _filter, _observations, _updates

from sins_ukf_core import compiled, earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.compiled import model_kernels
from sins_ukf_core.measurements import points, velocity

pytestmark = pytest.mark.skipif(compiled.load() is None, reason=f"no numba: {compiled.unavailable_reason()}")


def _rows():
    """One filter's sigma points part-way along the manoeuvring trajectory (turning, climbing)."""
    est = _filter(imu_role="input", filter_states=21)
    rows = est.filter.retract(est.x, est.filter.sigma_offsets(est.p))
    return est, rows


def _close(fast, reference):
    np.testing.assert_allclose(fast, reference, rtol=1e-9, atol=1e-12)


def test_the_compiled_rotation_is_the_quaternion_modules():
    """``rotated_to_body`` compiled (the written-out products, numba's ``@overload``) against
    ``quat.rotate(quat.conjugate(q), v)`` (its numpy form), per point and with a constant vector."""
    _, rows = _rows()
    kernels = compiled.models()
    q_eb, v_e = rows[:, 6:10], rows[:, 3:6]
    fast = kernels[points.body_velocity](q_eb, v_e)
    _close(fast, quat.rotate(quat.conjugate(q_eb), v_e))
    assert np.abs(fast).max() > 1.0  # a moving vehicle: every component means something
    lever_zero = np.zeros(3)
    w_ib_b = rows[:, 20:23] - rows[:, 13:16]
    # With a zero lever arm only the velocity's rotation is left: the same as the plain rotation.
    _close(kernels[points.lever_arm_velocity](q_eb, v_e, w_ib_b, earth.OMEGA_IE_E, lever_zero), fast)


@pytest.mark.parametrize("function", points.COMPILED, ids=lambda f: f.__name__)
def test_each_compiled_model_function_is_its_numpy_form(function):
    """Each of ``points.COMPILED`` on a filter's 43 sigma points, a lever arm of a car's size."""
    est, rows = _rows()
    _, w_ib_b = est.model.body_rates(rows)
    arguments = {points.body_velocity: (rows[:, 6:10], rows[:, 3:6]),
                 points.lever_arm_velocity: (rows[:, 6:10], rows[:, 3:6], w_ib_b, earth.OMEGA_IE_E,
                                             np.array([-1.7, 0.3, -1.0])),
                 # a fix 1 m off on each ECEF axis, C_ne as GnssPosition makes it (C_en transposed)
                 points.fix_offset: (rows[:, 0:3], est.x[None, 0:3] + 1.0,
                                     np.swapaxes(earth.dcm_ecef_from_enu(0.66, -2.13), -1, -2)),
                 # the projection at the points' estimates, as at a batch's (rows r_e, q_eb)
                 points.vertical_projection: (rows[:, 6:10], rows[:, 0:3]),
                 # what a still accelerometer reads at each point's attitude and position
                 points.accel_at_rest: (rows[:, 6:10], rows[:, 0:3]),
                 # one estimate's (the velocity's block of its covariance, made fully correlated)
                 points.velocity_distance: (est.x[3:6], est.p[3:6, 3:6]),
                 # a wheel speed's other components, lateral and vertical
                 points.considered_distance: (est.x[6:10], est.x[3:6], est.p[3:9, 3:9],
                                              np.array([1, 2]))}[function]
    fast, reference = compiled.models()[function](*arguments), function(*arguments)
    _close(fast, reference)
    if np.ndim(reference) > 1:
        assert np.ptp(reference, axis=0).min() > 1e-9  # the points differ: each one is compared
    else:
        assert reference > 1e-6  # a distance from zero that means something (not a degenerate zero)


def test_the_velocity_distance_is_its_definition():
    """``v^T P^-1 v`` compiled (the Cholesky factor and its solves written out) against the inverse
    written out, and the batch's numpy form (the filters of a batch, one compiled call each)
    against one filter's; an indefinite ``P`` gives NaN compiled (no distance)."""
    est, _ = _rows()
    v, p_vv = est.x[3:6], est.p[3:6, 3:6]
    expected = v @ np.linalg.inv(p_vv) @ v
    distance = compiled.models()[points.velocity_distance]
    np.testing.assert_allclose(distance(v, p_vv), expected, rtol=1e-9)
    assert np.isnan(distance(v, np.diag([1.0, -1.0, 1.0])))
    batch = points.velocity_distance(np.stack((v, 2.0 * v)), np.stack((p_vv, p_vv)))
    np.testing.assert_allclose(batch, [expected, 4.0 * expected], rtol=1e-9)


def test_the_considered_distance_is_its_definition():
    """The other body-velocity components' ``v^T C^-1 v``, compiled, against the Jacobian
    ``[C_be, [v_b x]]`` written out from the DCM and ``np.cross``; a sideslip of 0.5 m/s and a
    vertical 0.2 m/s added to the estimate, so that every term counts."""
    est, _ = _rows()
    c_be = quat.to_dcm(est.x[6:10]).T
    v_e = est.x[3:6] + c_be.T @ np.array([0.0, 0.5, 0.2])
    v_b = c_be @ v_e
    skew = np.array([np.cross(v_b, column) for column in np.eye(3)]).T
    jacobian = np.hstack((c_be, skew))[1:]
    cov = jacobian @ est.p[3:9, 3:9] @ jacobian.T
    expected = v_b[1:] @ np.linalg.inv(cov) @ v_b[1:]
    fast = compiled.models()[points.considered_distance](est.x[6:10], v_e, est.p[3:9, 3:9], np.array([1, 2]))
    np.testing.assert_allclose(fast, expected, rtol=1e-9)
    assert expected > 0.01  # the sideslip shows: 4e-4 without it


def test_no_distance_considers_the_attitude(monkeypatch):
    """A wheel speed's consider test when the compiled distance is NaN (its covariance not positive
    definite): the attitude is considered, as inside the limit, never updated on no evidence; a
    distance far outside the limit leaves it free. Both for one filter's float and a batch's."""
    est, _ = _rows()
    for d2, considered in ((float("nan"), True), (1e9, False)):
        for value in (d2, np.array([d2])):
            monkeypatch.setattr(points, "run", lambda *_, value=value: value)
            mask = velocity.attitude_considered(est.model, est.x, est.p, [0])
            assert (mask is not None and bool(np.any(mask))) is considered


def test_the_vertical_projection_is_the_gravity_directions():
    """The compiled projection off the vertical (a ZUPT's, gravity's updates') against its
    definition from the Earth model: ``I - u u^T``, ``u = C_be g_e / |g_e|`` at the estimate."""
    est, _ = _rows()
    q_eb, r_e = est.x[6:10], est.x[0:3]
    g_b = quat.rotate(quat.conjugate(q_eb), earth.gravity_ecef(r_e))
    u = g_b / np.linalg.norm(g_b)
    fast = compiled.models()[points.vertical_projection](q_eb[None], r_e[None])[0]
    _close(fast, np.eye(3) - np.outer(u, u))
    np.testing.assert_allclose(fast @ u, 0.0, atol=1e-15)  # the vertical projected out


def test_a_compiled_update_runs_the_compiled_models_and_numpy_does_not():
    """Inside ``CompiledUpdate.innovate`` the wheel speed's model runs compiled: through its fused
    kernel (the model's function, its component and the moments in one call), or, without fused
    kernels, its compiled arithmetic between the update's kernels; outside it (the numpy
    reference's ``SigmaPointFilter.innovate``) numpy's."""
    from sins_ukf_core.compiled.update import CompiledUpdate
    est = _filter(imu_role="input", filter_states=21)
    obs = _observations(est)["wheel speed"]
    calls = []
    kernels = type(compiled.models())()  # a fresh registry, its lever-arm kernels counted
    counted, fused = kernels[points.lever_arm_velocity], kernels.fused[points.lever_arm_velocity]
    kernels[points.lever_arm_velocity] = lambda *a: calls.append("model") or counted(*a)
    kernels.fused[points.lever_arm_velocity] = lambda *a: calls.append("fused") or fused(*a)
    updates = CompiledUpdate(compiled.make_spec(est.model), est.filter, compiled.load(), kernels)
    measure = partial(obs.predict, est.model)
    updates.innovate(est.x, est.p, obs.y, measure, obs.r)
    assert calls == ["fused"]
    kernels.fused.clear()
    updates.innovate(est.x, est.p, obs.y, measure, obs.r)
    assert calls == ["fused", "model"]
    est.filter.innovate(est.x, est.p, obs.y, measure, obs.r)
    assert calls == ["fused", "model"] and kernels.refused == 0


@pytest.mark.parametrize("at_rest", [False, True])
@pytest.mark.parametrize("kind", ["wheel speed", "NHC", "full body velocity",
                                  "wheel speed without lever arm", "fix without lever arm"])
def test_a_fused_innovation_is_the_unfused_compiled_ones_bit_for_bit(kind, at_rest):
    """The fused kernel (sins_ukf_core/compiled/model_kernels.py ``FUSED``) runs the same compiled
    functions as the unfused compiled path (the model's function between the sigma points' and the
    moments' kernels), so the innovation, ``S``, ``Pxz`` and ``d^2`` are the same to the bit; and
    within the step's tolerance of the numpy reference's (test_compiled_kernels.py's). At rest too
    (``frozen``: every point takes the centre's attitude, as ``BodyVelocity.predict_at`` asks where
    the velocity is within its 3 sigma of zero), where the innovation differs from the moving one's."""
    from sins_ukf_core.compiled.update import CompiledUpdate
    from sins_ukf_core.measurements.velocity import BodyVelocity
    est = _filter(imu_role="input", filter_states=21)
    observations = _observations(est)
    lever = np.array([-1.7, 0.2, -1.0])
    obs = {"wheel speed": observations["wheel speed"], "NHC": est.aiding.non_holonomic(est.t),
           "full body velocity": BodyVelocity(lever).observation(est.t, np.array([5.0, 0.1, 0.0]),
                                                                0.01 * np.eye(3)),
           "wheel speed without lever arm": BodyVelocity().forward_speed(est.t, 5.0, 0.1),
           "fix without lever arm": observations["fix without lever arm"]}[kind]
    frozen = {"frozen": True} if at_rest else {}
    measure = partial(obs.predict, est.model, **frozen)
    form_of = obs.predict.func.__self__.sigma_point_form
    assert form_of(est.model, est.x[None], **(obs.predict.keywords | frozen))
    kernels = type(compiled.models())()
    updates = CompiledUpdate(compiled.make_spec(est.model), est.filter, compiled.load(), kernels)
    fused = updates.innovate(est.x, est.p, obs.y, measure, obs.r)
    kernels.fused.clear()
    unfused = updates.innovate(est.x, est.p, obs.y, measure, obs.r)
    reference = est.filter.innovate(est.x, est.p, obs.y, measure, obs.r)
    for name in ("innovation", "s", "pxz"):
        np.testing.assert_array_equal(getattr(fused, name), getattr(unfused, name), strict=True)
    assert fused.mahalanobis_squared() == unfused.mahalanobis_squared() and kernels.refused == 0
    np.testing.assert_allclose(fused.innovation, reference.innovation, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fused.mahalanobis_squared(), reference.mahalanobis_squared(), rtol=1e-9)
    # the points' attitudes held: another prediction than moving (a fix without a time offset
    # state holds nothing at rest: the same prediction)
    if at_rest and kind != "fix without lever arm":
        moving = est.filter.innovate(est.x, est.p, obs.y, partial(obs.predict, est.model, frozen=None), obs.r)
        attitude = est.model.layout.error.q_eb
        assert np.all(np.abs(moving.pxz[attitude] - fused.pxz[attitude]) > 1e-9)


def test_a_call_the_compiled_form_refuses_is_numpys_and_counted():
    """Rows of another type (float32: a signature never compiled, and none is compiled mid-run):
    numpy's result, and ``refused`` counts it."""
    _, rows = _rows()
    kernels = type(compiled.models())()
    q_eb, v_e = rows[:, 6:10].astype(np.float32), rows[:, 3:6].astype(np.float32)
    with points.compiled_models(kernels):
        result = points.run(points.body_velocity, q_eb, v_e)
    assert kernels.refused == 1
    np.testing.assert_array_equal(result, points.body_velocity(q_eb, v_e))


def test_a_whole_wheel_update_is_the_numpy_references():
    """A wheel speed with a lever arm, innovated and corrected through the compiled path (its model
    compiled) and through numpy's: the state and covariance within the step's tolerance."""
    est = _filter(imu_role="input", filter_states=21)
    obs = _observations(est)["wheel speed"]
    measure = partial(obs.predict, est.model)
    updates = _updates(est)
    x_fast, p_fast = updates.correct(est.x, est.p, updates.innovate(est.x, est.p, obs.y, measure, obs.r))
    x_ref, p_ref = est.filter.correct(est.x, est.p, est.filter.innovate(est.x, est.p, obs.y, measure, obs.r))
    np.testing.assert_allclose(x_fast, x_ref, rtol=1e-9, atol=1e-12)
    scale = np.sqrt(np.diag(p_ref))
    assert np.all(np.abs(p_fast - p_ref) <= 1e-7 * scale[:, None] * scale[None, :])
    assert not np.allclose(x_fast, est.x)


def test_two_numpy_estimators_update_in_two_threads():
    """Two estimators on numpy's models, each in a thread of its own (each used by one thread, as
    the node's under its lock): the first's update ends while the second's is inside the models'
    block. Each gate's block is its own, so neither pops the other's context token (with one block
    shared by every numpy gate, the first to leave reset the second's token from another thread's
    context: ValueError out of ``Gate.apply``)."""
    import threading

    estimators = [_filter(imu_role="input", filter_states=21) for _ in range(2)]  # numpy's step
    inside, first_done = threading.Event(), threading.Event()

    class Waiting:
        """The estimator's numpy filter, its ``innovate`` (inside the models' block) made to say it
        is there and to wait for the other thread."""

        def __init__(self, filt, entered=None, wait_for=None):
            self._filt, self._entered, self._wait_for = filt, entered, wait_for

        def __getattr__(self, name):
            return getattr(self._filt, name)

        def innovate(self, *args, **keywords):
            if self._entered is not None:
                self._entered.set()
            if self._wait_for is not None:
                assert self._wait_for.wait(10.0)
            return self._filt.innovate(*args, **keywords)

    first, second = estimators
    first._updates = Waiting(first.filter, wait_for=inside)  # leaves its block once the second is in its
    second._updates = Waiting(second.filter, entered=inside, wait_for=first_done)
    errors = []

    def fuse(est, done=None):
        try:
            est.fuse(_observations(est)["wheel speed"])
        except Exception as error:  # what the thread raised is the finding
            errors.append(error)
        finally:
            if done is not None:
                done.set()

    threads = [threading.Thread(target=fuse, args=(first, first_done)),
               threading.Thread(target=fuse, args=(second,))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(20.0)
    assert errors == []
    for est in estimators:
        counts = est.aiding_counters["wheel_velocity"]
        assert counts["received"] == 1 and counts["applied"] + counts["gated"] == 1, dict(counts)


@pytest.mark.parametrize("at_rest", [False, True])
def test_an_estimators_wheel_and_constraint_updates_take_the_fused_kernel(at_rest):
    """Through the estimator's ``fuse`` (the gate, the model at the estimate as the gate makes it,
    the compiled update an estimator makes), a wheel speed with the car's lever arm, the
    constraint and a fix at the IMU's point each run the fused kernel once, none refused: a change
    in how the gate builds the measure cannot leave the fused path unused unnoticed. Moving and at
    rest (the velocity within its 3 sigma of zero: the points' attitude held, ``BodyVelocity.predict_at``)."""
    from sins_ukf_core.measurements.velocity import at_rest as resting
    est = _filter(imu_role="input", filter_states=21, wheel_lever_arm_m=[-1.7, 0.0, -1.0], nhc_enabled=True)
    if at_rest:
        est.x = est.x.copy()
        est.x[est.model.layout.state.v_e] *= 1e-4
    assert (resting(est.model, est.x, est.p) is not None) == at_rest
    est._updates = _updates(est)  # as Estimator._bind_step makes it where the step is compiled
    kernels = est._updates.models.kernels
    calls, saved = [], {function: kernels.fused[function] for function in model_kernels.FUSED}

    def counted(kernel):
        return lambda *a: calls.append(1) or kernel(*a)

    try:
        for function, kernel in saved.items():
            kernels.fused[function] = counted(kernel)
        speed = float(np.linalg.norm(est.x[3:6]))
        assert est.fuse(est.aiding.wheel_speed(est.t, speed + 0.05, 0.05)).status == "applied"
        assert est.fuse(est.aiding.non_holonomic(est.t)).status in ("applied", "gated")
        fix = earth.ecef_to_geodetic(est.x[:3] + 0.5)  # the antenna at the IMU (the car's: no lever arm)
        assert est.fuse(est.aiding.fix(est.t, *fix, np.eye(3))).status == "applied"
    finally:
        kernels.fused.update(saved)
    assert len(calls) == 3 and kernels.refused == 0


LOADED = ("from sins_ukf_core import compiled; {call}; models = compiled.models(); "
          "print(len(dict(models)), len(dict(models.fused)))")


@pytest.mark.parametrize(("call", "loaded"), [
    ("compiled.load()", (0, 0)),
    ("compiled.compile_elsewhere()", (len(points.COMPILED), len(model_kernels.FUSED)))])
def test_a_process_loads_the_model_kernels_at_their_first_use_and_a_node_at_its_start(call, loaded):
    """The step's start reads none of the models' kernels (0.25-0.35 s of every start, for
    kernels an unaided run never calls); a node's (``compile_elsewhere``) reads them all, so that
    no first update of a kind waits 5-80 ms for its kernel in real time. A fresh process each:
    the registry is the process's."""
    done = subprocess.run([sys.executable, "-c", LOADED.format(call=call)], capture_output=True, text=True,
                          timeout=120, check=True)
    assert tuple(int(n) for n in done.stdout.split()) == loaded, done.stderr


def test_a_kernel_is_loaded_once_at_its_first_look_up_and_cleared_none_is():
    """A fresh registry holds nothing until a look-up; each look-up after the first returns the same
    compiled function (numba's dispatcher, its signatures fixed); a function with no kernel is
    None, never loaded; after ``clear`` nothing is loaded again (the tests' way to run the unfused
    path)."""
    kernels = type(compiled.models())()
    assert dict(kernels) == {} and dict(kernels.fused) == {}
    first = kernels.get(points.fix_offset)
    assert first is not None and kernels.get(points.fix_offset) is first
    assert kernels[points.fix_offset] is first
    assert list(dict(kernels)) == [points.fix_offset] and dict(kernels.fused) == {}
    assert kernels.get(points.rotated_to_body) is None and points.rotated_to_body not in dict(kernels)
    kernels.fused.clear()
    assert kernels.fused.get(points.fix_offset) is None and dict(kernels.fused) == {}


def test_a_fresh_registrys_first_wheel_update_loads_and_takes_its_fused_kernel():
    """The fused path at a kernel's first use, not only where every kernel was loaded before (the
    node's start): a fresh registry's wheel-speed innovation loads the lever-arm velocity's fused
    kernel and forms the correction in it. An empty registry read as "no fused kernels" took the
    unfused path in every process but the node's."""
    from sins_ukf_core.compiled.update import CompiledUpdate
    est = _filter(imu_role="input", filter_states=21)
    obs = _observations(est)["wheel speed"]
    kernels = type(compiled.models())()
    updates = CompiledUpdate(compiled.make_spec(est.model), est.filter, compiled.load(), kernels)
    innovation = updates.innovate(est.x, est.p, obs.y, partial(obs.predict, est.model), obs.r)
    assert list(dict(kernels.fused)) == [points.lever_arm_velocity]
    assert innovation.corrected is not None  # formed by the fused kernel
