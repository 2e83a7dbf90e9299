"""Readings that are interval means (``imu_output: interval_mean``): an IMU that outputs the mean
rate and specific force over the interval that ends at each stamp (delta-angle and delta-velocity
over dt, or an internal average).

Truth: the manoeuvring trajectory and test_mechanization's fast coning, with exact interval means
(the truth's readings integrated over each interval: ``sim.trajectory.interval_means``). Processed
as interval means the error is at least second order (measured: third, halving dt divides it by
8); the same means taken as point samples act half an interval late: first order (halving dt
halves it).
"""

from __future__ import annotations

import functools
import itertools

import numpy as np
import pytest
from test_mechanization import (
    FORMULATIONS,
    MANOEUVRING,
    SPIN_8_CIRCLING,
    SPIN_20_WOBBLING,
    TIGHT,
    attitude_error_rad,
)

from sins_ukf_core import quaternion as quat
from sins_ukf_core.chi2 import chi2_quantile
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.mechanization import InputModel, MeasurementModel, integrate
from sins_ukf_core.parameters import ConfigError
from sins_ukf_core.sim.trajectory import interval_means as trajectory_interval_means


def interval_means(trajectory, t):
    """The truth at stamps ``t`` and the readings' means ``(N, 6)`` over the interval ending at each."""
    f_b, w_ib_b = trajectory_interval_means(trajectory, t)
    return trajectory.truth(t), np.concatenate((f_b, w_ib_b), axis=-1)


# --- the kernel -------------------------------------------------------------------------------

def kernel_errors(means_as, rate_hz, duration_s=5.0):
    """Final (position m, velocity m/s, attitude rad) errors of the ``second_order`` kernel over the
    fast coning (20 rad/s wobbling), fed exact interval means as ``means_as``."""
    dt = 1.0 / rate_hz
    truth, y = interval_means(SPIN_20_WOBBLING, np.arange(-1, round(duration_s * rate_hz) + 1) * dt)
    r, v, q = truth.r_e[1], truth.v_e[1], truth.q_eb[1]
    for k in range(2, len(truth)):
        if means_as == "interval_mean":
            x0, x1 = integrate.interval_mean_bounds(y[k - 1], y[k])
        else:
            x0, x1 = y[k - 1], y[k]
        r, v, q = integrate.integrate("second_order", r, v, q, x0[:3], x1[:3], x0[3:], x1[3:], dt)
    return np.array([np.linalg.norm(r - truth.r_e[-1]), np.linalg.norm(v - truth.v_e[-1]),
                     float(attitude_error_rad(truth.q_eb[-1], quat.normalize(q)))])


def test_the_kernel_on_interval_means_is_second_order_and_first_order_fed_them_as_samples():
    """5 s at 100, 200, 400 Hz on 20 rad/s coning: for the means as means each halving of dt
    divides every error by at least 4 less 10 % (second order at least; measured 7.9 to 8.0, third
    order on this motion), for the means as samples by 2 (bounds 10 %, as
    test_mechanization's kernel test), which end far worse (measured 250 to 4400 times)."""
    errors = {how: np.array([kernel_errors(how, rate) for rate in (100, 200, 400)])
              for how in ("interval_mean", "sampled")}
    assert np.all(errors["interval_mean"][:-1] / errors["interval_mean"][1:] > 3.6), errors["interval_mean"]
    ratios = errors["sampled"][:-1] / errors["sampled"][1:]
    assert np.all(np.abs(ratios / 2.0 - 1.0) < 0.1), ratios
    assert np.all(errors["interval_mean"] < errors["sampled"] / 100.0)


def test_the_bounds_integrate_the_mean_exactly_and_give_the_two_sample_coning_term():
    rng = np.random.default_rng(5)
    y_before, y, dt = rng.normal(size=3), rng.normal(size=3), 0.01
    x0, x1 = integrate.interval_mean_bounds(y_before, y)
    phi, _ = integrate.body_increments(np.zeros(3), np.zeros(3), x0, x1, dt)
    a_before, a = y_before * dt, y * dt
    np.testing.assert_allclose(phi, a + np.cross(a_before, a) / 12.0, rtol=1e-13, atol=1e-18)


# --- the filters --------------------------------------------------------------------------------

@functools.cache
def filter_errors(trajectory, imu_role, states, imu_output, rate_hz, duration_s):
    """Final position error (m) and the worst |error| / sigma of any ECEF position axis (at every
    tenth of the run) of test_mechanization's tight filter over ``trajectory``'s first
    ``duration_s``, started at the truth with the mean over the interval before and fed exact
    interval means, processed as ``imu_output``."""
    dt = 1.0 / rate_hz
    truth, y = interval_means(trajectory, np.arange(-1, round(duration_s * rate_hz) + 1) * dt)
    est = Estimator(EstimatorConfig(imu_role=imu_role, filter_states=states, imu_output=imu_output, **TIGHT))
    est.initialize(truth.t[1], truth.r_e[1], truth.v_e[1], truth.q_eb[1], y[1, :3], y[1, 3:])
    worst, every = 0.0, round(duration_s * rate_hz) // 10
    for k in range(2, len(truth)):
        assert est.step(truth.t[k], y[k, :3], y[k, 3:]).status == "updated"
        if (k - 1) % every == 0:
            s = est.solution()
            worst = max(worst, float(np.max(np.abs(s.r_e - truth.r_e[k]) / np.sqrt(np.diag(s.cov_r_e)))))
    return float(np.linalg.norm(est.solution().r_e - truth.r_e[-1])), worst


def test_the_manoeuvring_start_is_at_rest():
    truth = MANOEUVRING.truth(np.array([-0.01, 0.0]))
    np.testing.assert_allclose(truth.f_b[0], truth.f_b[1], atol=1e-12)
    np.testing.assert_allclose(truth.w_ib_b[0], truth.w_ib_b[1], atol=1e-15)


CASES = {"manoeuvring": (MANOEUVRING, 60.0, (25, 50)), "coning": (SPIN_8_CIRCLING, 5.0, (100, 200, 400))}
"""Trajectory, duration (s) and rates (Hz) of each filter case: at higher rates the manoeuvring
run's interval-mean error reaches a floor (1.4 um at 100 Hz, 1.2 at 200 Hz)."""


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize(("imu_role", "states"), FORMULATIONS)
def test_each_formulation_on_interval_means_is_second_order_and_first_order_as_samples(imu_role, states,
                                                                                         case):
    """Processed as interval_mean, each halving of dt divides the final position error by at least
    3.5 (second order at least; measured 7.9 to 8.0, as the kernel's) and the error stays inside 3
    sigma; processed as sampled it halves (1.8 to 2.2: the half-interval lag) and ends far worse."""
    trajectory, duration_s, rates = CASES[case]
    mean = [filter_errors(trajectory, imu_role, states, "interval_mean", rate, duration_s) for rate in rates]
    sampled = [filter_errors(trajectory, imu_role, states, "sampled", rate, duration_s) for rate in rates]
    for coarse, fine in itertools.pairwise(mean):
        assert coarse[0] / fine[0] >= 3.5, mean
    for coarse, fine in itertools.pairwise(sampled):
        assert 1.8 <= coarse[0] / fine[0] <= 2.2, sampled
    assert max(worst for _, worst in mean) <= 3.0, mean
    assert all(m[0] < s[0] / 1000.0 for m, s in zip(mean, sampled, strict=True)), (mean, sampled)


@pytest.mark.parametrize(("imu_role", "states"), [("input", 15), ("measurement", 16)])
def test_the_covariance_admits_the_noise_of_mean_readings(imu_role, states):
    """A mean reading's white noise is a density over its interval (``R T h``, as for samples): 200
    filters through 2 s of the manoeuvres' turn at 100 Hz, each fed exact interval means plus its own
    white noise (0.05 m/s^2, 1e-4 rad/s, as configured): the mean NEES per dimension of velocity
    and of position at the end inside chi-square's two-sided 99.9 % interval for 600 dimensions
    (0.82 to 1.20). Measured: input 1.04 and 1.01, measurement 1.03 and 1.00; told an accelerometer
    noise variance twice the true one, 0.52 both (checked by hand: this test then fails)."""
    count, rate_hz, sigma = 200, 100, np.array([0.05] * 3 + [1e-4] * 3)
    truth, y = interval_means(MANOEUVRING, 38.0 + np.arange(-1, 2 * rate_hz + 1) / rate_hz)
    noisy = y[:, None, :] + sigma * np.random.default_rng(3).standard_normal((len(y), count, 6))
    config = TIGHT | {"accel_noise_std_m_s2": sigma[0], "gyro_noise_std_rad_s": sigma[3]}
    est = Estimator(EstimatorConfig(imu_role=imu_role, filter_states=states, imu_output="interval_mean",
                                    **config), (count,))
    start = [np.broadcast_to(a[1], (count, a.shape[-1])) for a in (truth.r_e, truth.v_e, truth.q_eb)]
    est.initialize(truth.t[1], *start, noisy[1, :, :3], noisy[1, :, 3:])
    for k in range(2, len(y)):
        est.step(truth.t[k], noisy[k, :, :3], noisy[k, :, 3:])
    s = est.solution()
    dof = 3 * count
    low, high = chi2_quantile(0.0005, dof) / dof, chi2_quantile(0.9995, dof) / dof
    for estimate, true, cov in ((s.v_e, truth.v_e[-1], s.cov_v_e), (s.r_e, truth.r_e[-1], s.cov_r_e)):
        error = estimate - true
        nees = float(np.einsum("bi,bij,bj->", error, np.linalg.inv(cov), error)) / dof
        assert low <= nees <= high, (nees, low, high)


def test_an_interval_split_at_a_measurement_follows_the_same_line():
    """Input formulation: a fix inside every interval (0.3 of it before the reading; 100 m std, so
    it barely moves the state) splits each interval in two parts, which must follow the line of the
    interval's bound samples as the unsplit interval does. 5 s of the manoeuvres' turn at 50 Hz:
    the split run within 10 um of the unsplit one (measured 0.37 um; with the bound samples made
    only for unsplit intervals, 14.5 cm). The measurement formulation predicts a part before the
    reading's stamp with the rates held, for samples as for means (measured: 4.1 and 6.1 cm here)."""
    rate_hz = 50
    t = 38.0 + np.arange(-1, 5 * rate_hz + 1) / rate_hz
    truth, y = interval_means(MANOEUVRING, t)
    inside = MANOEUVRING.truth(t - 0.3 / rate_hz)
    finals = []
    for split in (False, True):
        est = Estimator(EstimatorConfig(imu_role="input", filter_states=15, imu_output="interval_mean",
                                        **TIGHT))
        est.initialize(truth.t[1], truth.r_e[1], truth.v_e[1], truth.q_eb[1], y[1, :3], y[1, 3:])
        for k in range(2, len(t)):
            if split:
                est.fuse(est.aiding.fix(inside.t[k], *inside.lla[k], np.eye(3) * 1e4))
            assert est.step(t[k], y[k, :3], y[k, 3:]).status == "updated"
        finals.append(est.solution().r_e)
    assert est.aiding_counters["gnss_position"]["applied"] == len(t) - 2
    assert np.linalg.norm(finals[1] - finals[0]) < 1e-5
    assert np.linalg.norm(finals[0] - truth.r_e[-1]) < 1e-5  # the unsplit run itself: measured 0.96 um


# --- the switch ---------------------------------------------------------------------------------

def test_sampled_readings_pass_the_interval_hooks_untouched():
    """``imu_output: sampled`` (the default): the estimator's hooks return the very arrays given, so
    every sampled run is the one before the option (test_mechanization's figures hold it)."""
    assert EstimatorConfig().imu_output == "sampled"
    for model in (InputModel(15), MeasurementModel(16)):
        x, y = np.zeros(model.layout.state_dim), np.ones(6)
        x_out, y_out = model.begin_interval(x, y)
        assert x_out is x and y_out is y and model.end_interval(x, y) is x


def test_the_input_hooks_carry_the_bound_samples_then_the_mean():
    model = InputModel(15, imu_output="interval_mean")
    reading = model.layout.state.reading
    x = np.zeros(model.layout.state_dim)
    x[reading] = np.arange(6.0)
    y = np.arange(6.0) + 2.0
    x_begun, x1 = model.begin_interval(x, y)
    np.testing.assert_array_equal(x_begun[reading], np.arange(6.0) + 1.0)
    np.testing.assert_array_equal(x1, np.arange(6.0) + 3.0)
    np.testing.assert_array_equal(x[reading], np.arange(6.0))  # the given state unchanged
    np.testing.assert_array_equal(model.end_interval(x_begun, y)[reading], y)


def test_interval_means_need_an_interval_scheme():
    with pytest.raises(ConfigError, match="imu_output"):
        EstimatorConfig(imu_output="interval_mean", integrator="study")
    with pytest.raises(ValueError, match="interval_mean"):
        MeasurementModel(16, integrator="study", imu_output="interval_mean")
    EstimatorConfig(imu_output="interval_mean", integrator="rk4")
