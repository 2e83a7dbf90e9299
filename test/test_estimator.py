"""The Estimator against closed forms of strapdown physics, and its handling of bad input."""

import numpy as np
import pytest

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import ConfigError, EstimatorConfig
from sins_ukf_core.constants import DEG
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.sim.imu import SimulatedImu
from sins_ukf_core.sim.imu_profile import ImuProfile
from sins_ukf_core.sim.trajectory import Manoeuvring, UniformAcceleration, stationary
from sins_ukf_core.state import strapdown_layout

LAT_DEG, LON_DEG, H_M = 45.0, 10.0, 100.0
START = {"initial_latitude_deg": LAT_DEG, "initial_longitude_deg": LON_DEG, "initial_height_m": H_M}
# Noise-free data: the filter is told the readings are almost exact, the sensors perfect (tiny
# sensor-error priors and random walks) and the start known. Tight, so that the sigma-point cloud
# stays where the motion is nearly linear and the estimate is the integration of the readings:
# with the default sensor-error random walks the 28-state measurement filter's mean moves by
# their spread's nonlinearity, nearly twice the integration error itself on the accelerated run
# below (which is what the tests here measure).
NOISE_FREE = START | {"accel_noise_std_m_s2": 1e-4, "gyro_noise_std_rad_s": 1e-6,
                      "initial_position_std_m": 1e-3, "initial_velocity_std_m_s": 1e-3,
                      "initial_attitude_std_deg": [1e-3] * 3, "initial_scale_factor_std": 1e-6,
                      "initial_accel_bias_std_m_s2": 1e-5, "initial_gyro_bias_std_rad_s": 1e-7,
                      "scale_factor_random_walk_per_sqrt_s": 1e-9,
                      "accel_bias_random_walk_m_s2_per_sqrt_s": 1e-7,
                      "gyro_bias_random_walk_rad_s_per_sqrt_s": 1e-7}


def start_at_truth(estimator, truth):
    estimator.initialize(truth.t[0], truth.r_e[0], truth.v_e[0], truth.q_eb[0], truth.f_b[0], truth.w_ib_b[0])


def attitude_error_rad(q_true, q_est):
    return np.linalg.norm(quat.log(quat.multiply(quat.conjugate(q_true), q_est)), axis=-1)


@pytest.mark.parametrize(("imu_role", "states", "attitude", "integrator"), [
    ("measurement", 16, "multiplicative", "second_order"), ("measurement", 16, "additive", "second_order"),
    ("measurement", 16, "multiplicative", "study"), ("measurement", 16, "multiplicative", "rk4"),
    ("measurement", 28, "multiplicative", "second_order"), ("measurement", 28, "additive", "study"),
    ("input", 21, "multiplicative", "second_order"), ("input", 15, "additive", "study"),
])
def test_stationary_noise_free_imu_keeps_position_within_centimetres(imu_role, states, attitude, integrator):
    dt, duration = 0.01, 60.0
    trajectory = stationary(LAT_DEG, LON_DEG, H_M, rpy0_deg=(5.0, -3.0, 40.0))
    truth = trajectory.truth(np.arange(0, duration + dt / 2, dt))
    est = Estimator(EstimatorConfig(imu_role=imu_role, filter_states=states, attitude=attitude,
                                    integrator=integrator, **NOISE_FREE))
    start_at_truth(est, truth)
    worst = 0.0
    for k in range(1, len(truth.t)):
        assert est.step(truth.t[k], truth.f_b[k], truth.w_ib_b[k]).status == "updated"
        if k % 500 == 0 or k == len(truth.t) - 1:
            worst = max(worst, float(np.linalg.norm(est.solution().r_e - truth.r_e[k])))
    assert worst < 0.02


# Uniformly accelerated motion, 20 m/s^2, with the body turning at a constant rate.
W_EB_B = np.array([0.05, -0.03, 0.1])
A_ENU = np.array([12.0, 16.0, 0.0])


@pytest.fixture(scope="module")
def accelerated_truth():
    dt, duration = 0.01, 30.0
    trajectory = UniformAcceleration(LAT_DEG, LON_DEG, H_M, a_enu_m_s2=A_ENU, w_eb_b_rad_s=W_EB_B,
                                     duration_s=duration)
    return dt, duration, trajectory.truth(np.arange(0, duration + dt / 2, dt))


def run_noise_free(truth, vectors=False, **config):
    """Final position (m), velocity (m/s) and attitude (rad) errors of a filter started at the truth
    (the position and velocity errors as ECEF vectors with ``vectors``, else their norms)."""
    est = Estimator(EstimatorConfig(**NOISE_FREE, **config))
    start_at_truth(est, truth)
    for k in range(1, len(truth.t)):
        est.step(truth.t[k], truth.f_b[k], truth.w_ib_b[k])
    s = est.solution()
    if vectors:
        return s.r_e - truth.r_e[-1], s.v_e - truth.v_e[-1], float(attitude_error_rad(truth.q_eb[-1], s.q_eb))
    return (float(np.linalg.norm(s.r_e - truth.r_e[-1])), float(np.linalg.norm(s.v_e - truth.v_e[-1])),
            float(attitude_error_rad(truth.q_eb[-1], s.q_eb)))


# The old default (the paper's formulation, 28 states) and the new one (the IMU as input, 21).
FORMULATIONS = [("measurement", 28), ("input", 21)]


@pytest.mark.parametrize("attitude", ["multiplicative", "additive"])
@pytest.mark.parametrize(("imu_role", "states"), FORMULATIONS)
def test_study_integrator_lags_by_the_euler_position_term(accelerated_truth, imu_role, states, attitude):
    # Euler position under constant Earth-frame acceleration a: r_k = r0 + sum v_j dt misses
    # a dt^2 / 2 per step, so |e_r(T)| = |a| T dt / 2, while the velocity step is exact.
    dt, duration, truth = accelerated_truth
    e_r, e_v, _ = run_noise_free(truth, imu_role=imu_role, filter_states=states, attitude=attitude,
                                 integrator="study")
    bound = 0.5 * np.linalg.norm(A_ENU) * duration * dt
    assert 0.97 * bound < e_r < 1.03 * bound
    assert e_v < 0.01


@pytest.mark.parametrize(("integrator", "imu_role", "states", "attitude"), [
    ("second_order", "measurement", 28, "multiplicative"), ("second_order", "input", 21, "additive"),
    ("rk4", "measurement", 28, "additive"), ("rk4", "input", 21, "multiplicative"),
])
def test_second_order_and_rk4_pay_only_the_linear_interpolation_of_the_readings(
        accelerated_truth, integrator, imu_role, states, attitude):
    """Both integrate each interval exactly but for taking the readings linear between samples.

    Here the Earth-frame specific force F is nearly steady (the acceleration is; Coriolis and
    gravity change it by under 1 %) and the body turns at a constant rate w, so in body axes
    f_b(t) = exp(-[w x] t) f_b(0): f'' = w x (w x f). Over one interval h the linear
    interpolant misses int (f_lin - f) dt = h^3 f'' / 12 (the trapezoid's error), and the rest of
    both schemes is exact to higher order in h (second_order's rotation vector is exact for a
    constant rate; its velocity increment, expanded in a = w h, is h (f + [a x]^2 f / 12): the
    same term). In ECEF axes that error, C_eb w x (w x f), is constant (C_eb w and F are), so it adds
    up: e_v = T h^2 |w x (w x f)| / 12 along C_eb(0) w x (w x f_b(0)), and its integral
    e_r = T^2 h^2 |w x (w x f)| / 24. Bounds 1 %: what this neglects, F's own change (Coriolis
    grows to 0.09 m/s^2 at 600 m/s and gravity turns by 0.14 m/s^2 over the 9 km run, so w x F'
    is ~0.3 % of w x (w x f)) and the next order in |w| h = 1e-3 (measured: rk4 within 0.12 %).
    """
    dt, duration, truth = accelerated_truth
    e_r, e_v, _ = run_noise_free(truth, imu_role=imu_role, filter_states=states, attitude=attitude,
                                 integrator=integrator, vectors=True)
    w_x_w_x_f = quat.rotate(truth.q_eb[0], np.cross(W_EB_B, np.cross(W_EB_B, truth.f_b[0])))
    np.testing.assert_allclose(e_v, duration * dt**2 / 12 * w_x_w_x_f, rtol=0.01)
    np.testing.assert_allclose(e_r, duration**2 * dt**2 / 24 * w_x_w_x_f, rtol=0.01)


def profile_config(profile, rate_hz, **extra):
    return EstimatorConfig(**START, accel_noise_std_m_s2=profile.accel_noise_std_m_s2(rate_hz),
                           gyro_noise_std_rad_s=profile.gyro_noise_std_rad_s(rate_hz),
                           initial_position_std_m=0.5, initial_velocity_std_m_s=0.05,
                           initial_attitude_std_deg=[0.2, 0.2, 0.5], **extra)


def perturbed_start(est, data, rng):
    """Start from truth plus an error drawn from the filter's own initial covariance.

    The measurement formulation estimates the rates: they start at the truth plus their error.
    The input one integrates the readings: its first interval starts at the first reading.
    """
    truth = data.truth
    std = est.default_std()
    err = rng.normal(size=std.shape) * std
    e = est.model.multiplicative_layout.error
    if "f_b" in e:
        f_b, w_ib_b = truth.f_b[0] + err[e.f_b], truth.w_ib_b[0] + err[e.w_ib_b]
    else:
        f_b, w_ib_b = data.accel_b[0], data.gyro_b[0]
    est.initialize(truth.t[0], truth.r_e[0] + err[e.r_e], truth.v_e[0] + err[e.v_e],
                   quat.multiply(truth.q_eb[0], quat.exp(err[e.q_eb])), f_b, w_ib_b)


@pytest.mark.parametrize("attitude", ["multiplicative", "additive"])
@pytest.mark.parametrize(("imu_role", "states"), FORMULATIONS)
def test_noisy_truth_inside_three_sigma_in_97_percent_of_epochs(imu_role, states, attitude):
    rate, duration = 100.0, 60.0
    profile = ImuProfile()
    trajectory = UniformAcceleration(LAT_DEG, LON_DEG, H_M, w_eb_b_rad_s=(0.0, 0.0, 0.02),
                                     duration_s=duration)
    data = SimulatedImu(profile, mode="ideal", seed=11).generate(trajectory, duration, output_rate_hz=rate)
    est = Estimator(profile_config(profile, rate, imu_role=imu_role, filter_states=states, attitude=attitude))
    perturbed_start(est, data, np.random.default_rng(5))
    inside = []
    for k in range(1, len(data.t)):
        est.step(data.t[k], data.accel_b[k], data.gyro_b[k])
        if k % 10 == 0:
            s = est.solution()
            error_n = (s.r_e - data.truth.r_e[k]) @ est.c_en
            sigma = np.sqrt(np.diag(s.cov_pose_n)[:3])
            inside.append(bool(np.all(np.abs(error_n) <= 3 * sigma)))
    assert np.mean(inside) >= 0.97


@pytest.mark.parametrize("attitude", ["multiplicative", "additive"])
def test_28_states_keep_sensor_errors_within_three_sigma_and_levelling_recovers_gyro_bias(attitude):
    """On the manoeuvring trajectory with eq. 7 sensors, the paper's 28-state filter (the IMU
    readings as measurements, and their update moves the sensor-error estimates too).

    Without aiding (no position or velocity measurement) nothing separates a bias from the
    specific-force or rate state: only their sum is measured. So the scale factors and
    accelerometer biases can only stay consistent with their priors, which is what this checks;
    the gyro biases are recovered by static levelling (the trajectory starts at rest), to the
    accuracy the levelling window allows.

    Consistency needs random walks of f and w that make the manoeuvres typical: the trajectory's
    jerk reaches 4.5 m/s^3 and its angular acceleration 0.9 rad/s^2 over ramps of about 2 s,
    changes of some 9 m/s^2 and 1.8 rad/s, i.e. about q sqrt(2 s) with q = 5 m/s^2/sqrt(s) and
    1 rad/s/sqrt(s). With the gentle defaults (0.5, 0.05) the filter explains the manoeuvres by
    scale-factor errors and ends 6 to 10 sigma off.
    """
    rate = 100.0
    profile = ImuProfile(saturation=False)
    trajectory = Manoeuvring(LAT_DEG, LON_DEG, H_M)
    data = SimulatedImu(profile, mode="real", seed=3).generate(trajectory, trajectory.duration_s,
                                                                output_rate_hz=rate)
    levelling = 1000  # 10 s of the 20 s rest
    config = profile_config(profile, rate, imu_role="measurement", filter_states=28,
                            sensor_errors_from_imu=True, attitude=attitude, init_mode="static_levelling",
                            levelling_samples=levelling,
                            initial_scale_factor_std=profile.accel_scale_factor_std,
                            initial_accel_bias_std_m_s2=profile.accel_turn_on_bias_std_m_s2,
                            initial_gyro_bias_std_rad_s=profile.gyro_turn_on_bias_std_rad_s,
                            specific_force_random_walk_m_s2_per_sqrt_s=5.0,
                            angular_rate_random_walk_rad_s_per_sqrt_s=1.0,
                            # A flight: its turns and accelerations hold the specific force off gravity
                            # for seconds (continuous gravity, auto with static levelling, is for a
                            # handheld device's motion, not a vehicle's); the test is of the readings alone.
                            gravity_continuous_mode="never")
    est = Estimator(config)
    state, error = est.model.layout.state, est.model.multiplicative_layout.error
    for k in range(len(data.t)):
        est.step(data.t[k], data.accel_b[k], data.gyro_b[k])
        if k == levelling - 1:
            gyro_bias_error = est.x[state.b_g] - data.gyro_bias_b[k]
            gyro_bias_sigma = np.sqrt(np.diag(est.solution().covariance)[error.b_g])
    # sigma / sqrt(N) of the white noise; the in-run drift over 10 s is far smaller.
    levelling_accuracy = profile.gyro_noise_std_rad_s(rate) / np.sqrt(levelling)
    assert np.all(np.abs(gyro_bias_error) < 4 * levelling_accuracy)
    assert np.all(np.abs(gyro_bias_error) < 0.1 * profile.gyro_turn_on_bias_std_rad_s)
    # The estimate is the window's; its std is not: no less than initial_gyro_bias_std_rad_s (what a
    # still window cannot see of the bias in motion), here the turn-on bias, far above the window's.
    assert levelling_accuracy < 0.1 * profile.gyro_turn_on_bias_std_rad_s
    np.testing.assert_allclose(gyro_bias_sigma, profile.gyro_turn_on_bias_std_rad_s, rtol=1e-6)
    s = est.solution()
    truth = np.concatenate((data.accel_scale, data.gyro_scale, data.accel_bias_b[-1], data.gyro_bias_b[-1]))
    sigma = np.sqrt(np.diag(s.covariance)[error.sensor_errors])
    assert np.all(np.abs(s.sensor_errors - truth) <= 3 * sigma)
    assert est.covariance_repairs == 0


def test_static_levelling_finds_roll_and_pitch():
    rate = 100.0
    profile = ImuProfile()
    rpy = np.array([4.0, -7.0, 30.0])
    trajectory = stationary(LAT_DEG, LON_DEG, H_M, rpy0_deg=rpy, duration_s=3.0)
    data = SimulatedImu(profile, mode="ideal", seed=2).generate(trajectory, 3.0, output_rate_hz=rate)
    est = Estimator(profile_config(profile, rate, init_mode="static_levelling", levelling_samples=200,
                                   initial_rpy_deg=[0.0, 0.0, 30.0]))
    statuses = [est.step(data.t[k], data.accel_b[k], data.gyro_b[k]).status for k in range(200)]
    assert statuses[:199] == ["initialising"] * 199 and statuses[199] == "initialised"
    found = np.rad2deg(quat.to_rpy(est.solution().q_nb))
    # Tilt noise: accel std / (g sqrt(N)) per axis (0.01 deg here); 4 sigma. Yaw is the config's.
    tilt_sigma_deg = np.rad2deg(profile.accel_noise_std_m_s2(rate) / 9.8 / np.sqrt(200))
    np.testing.assert_allclose(found[:2], rpy[:2], atol=4 * tilt_sigma_deg)
    assert found[2] == pytest.approx(30.0, abs=1e-9)


@pytest.mark.parametrize(("states", "explicit"), [(15, 0.05), (21, None), (28, 0.02)])
def test_static_levelling_leaves_the_gyro_bias_no_surer_than_its_prior(states, explicit):
    """A still window measures the gyro bias at rest (its mean starts the estimate) but not what
    changes it once moving (g-sensitivity, temperature, a slow rotation): the bias's std after
    levelling is the window's (noise / sqrt(n): 2.5e-4 rad/s here) floored at
    initial_gyro_bias_std_rad_s, the profile's turn-on bias unless set (a Jackal's 21-state run
    gated 200 true headings with the window's std alone). The floors are the profile's or above:
    this seed's bias (0.015 rad/s on y) is past a 0.002 prior, which the next test takes."""
    rate, samples = 100.0, 1000
    profile = ImuProfile()
    data = SimulatedImu(profile, mode="real", seed=4).generate(
        stationary(LAT_DEG, LON_DEG, H_M, duration_s=samples / rate + 1.0), samples / rate + 1.0,
        output_rate_hz=rate)
    extra = {} if explicit is None else {"initial_gyro_bias_std_rad_s": explicit}
    config = profile_config(profile, rate, init_mode="static_levelling", levelling_samples=samples,
                            imu_role="measurement" if states == 28 else "input", filter_states=states,
                            **extra)
    est = Estimator(config)
    for k in range(samples):
        est.step(data.t[k], data.accel_b[k], data.gyro_b[k])
    sigma = np.sqrt(np.diag(est.p)[est.model.layout.error.b_g])
    floor = EstimatorConfig().initial_gyro_bias_std_rad_s if explicit is None else explicit
    assert profile.gyro_noise_std_rad_s(rate) / np.sqrt(samples) < 0.2 * floor
    np.testing.assert_allclose(sigma, floor, rtol=1e-6)
    # the estimate is still the window's mean, to its own accuracy
    bias_error = est.x[est.model.layout.state.b_g] - data.gyro_bias_b[samples - 1]
    assert np.all(np.abs(bias_error) < 4 * profile.gyro_noise_std_rad_s(rate) / np.sqrt(samples))


def test_a_levelled_bias_past_its_prior_is_not_taken_for_rest():
    """The same still window with a gyro prior of 0.002 rad/s, a seventh of this seed's bias: a
    mean rate the prior does not explain is a turn or a wrong prior, which the gyro cannot tell
    apart; counted ``levelled_in_motion``, the bias starts at zero with a std per axis of the
    window's mean (each axis's error within 3 of it), not at the mean with the 0.002 std."""
    rate, samples = 100.0, 1000
    profile = ImuProfile()
    data = SimulatedImu(profile, mode="real", seed=4).generate(
        stationary(LAT_DEG, LON_DEG, H_M, duration_s=samples / rate + 1.0), samples / rate + 1.0,
        output_rate_hz=rate)
    est = Estimator(profile_config(profile, rate, init_mode="static_levelling", levelling_samples=samples,
                                   initial_gyro_bias_std_rad_s=0.002))
    for k in range(samples):
        est.step(data.t[k], data.accel_b[k], data.gyro_b[k])
    assert est.counters["levelled_in_motion"] == 1
    b_g = est.model.layout.error.b_g
    sigma = np.sqrt(np.diag(est.p)[b_g])
    assert np.all(est.x[est.model.layout.state.b_g] == 0.0)
    assert np.all(np.abs(data.gyro_bias_b[samples - 1]) <= 3.0 * sigma) and np.all(sigma >= 0.002)
    assert np.abs(data.gyro_bias_b[samples - 1]).max() > 5 * 0.002  # the case: a bias past its prior


def level_imu():
    r0 = earth.geodetic_to_ecef(LAT_DEG * DEG, LON_DEG * DEG, H_M)
    c_en = earth.dcm_ecef_from_enu(LAT_DEG * DEG, LON_DEG * DEG)
    return c_en.T @ -earth.gravity_ecef(r0), c_en.T @ earth.OMEGA_IE_E


def started_estimator(**config):
    est = Estimator(EstimatorConfig(**START, **config))
    f_b, w_b = level_imu()
    assert est.step(1.0, f_b, w_b).status == "initialised"
    assert est.step(1.01, f_b, w_b).status == "updated"
    return est, f_b, w_b


@pytest.mark.parametrize(("accel", "gyro", "t", "reason"), [
    ([np.nan, 0, 9.8], [0, 0, 0], 1.02, "non_finite"),
    ([0, 0, 9.8], [np.inf, 0, 0], 1.02, "non_finite"),
    ([np.inf, -np.inf, 9.8], [0, 0, 0], 1.02, "non_finite"),  # their sum is NaN, no component is
    ([0, 0, 9.8], [0, 0, 0], np.nan, "non_finite"),
    ([0, 0, 9.8], [0, 0, 0], 1.00, "stale_stamp"),
    ([0, 0, 9.8], [0, 0, 0], 1.01, "duplicate_stamp"),
])
def test_bad_readings_are_rejected_with_a_reason_and_leave_the_state_untouched(accel, gyro, t, reason):
    est, _, _ = started_estimator()
    x, p, t_last = est.x.copy(), est.p.copy(), est.t
    result = est.step(t, accel, gyro)
    assert (result.status, result.reason) == ("rejected", reason)
    assert est.counters[reason] == 1
    np.testing.assert_array_equal(est.x, x)
    np.testing.assert_array_equal(est.p, p)
    assert est.t == t_last


def test_bad_measurement_covariance_is_rejected():
    est, f_b, w_b = started_estimator()
    r = np.eye(6)
    r[2, 2] = np.nan
    assert est.step(1.02, f_b, w_b, r=r).reason == "bad_covariance"
    assert est.step(1.02, f_b, w_b, r=-np.eye(6)).reason == "bad_covariance"
    assert est.step(1.02, f_b, w_b, r=1e-4 * np.eye(6)).status == "updated"


def test_saturated_and_absurd_readings_predict_only():
    est, _, w_b = started_estimator(accel_range_m_s2=16.67)
    # The last one's sum overflows to inf: finite all the same.
    absurd = ([0.0, 0.0, 16.67], [1e300, 0.0, 0.0], [-1e300, 1e300, 0.0], [1.7e308, 1.7e308, 0.0])
    for k, accel in enumerate(absurd):
        assert est.step(1.02 + 0.01 * k, accel, w_b).status == "predicted"
    assert est.counters["saturated"] == 4
    assert np.isfinite(est.x).all() and np.isfinite(est.p).all()


def test_gaps_are_sub_stepped_and_long_ones_reinitialise_at_the_last_position():
    # clock_jump_s beyond the gaps: a gap in the stamps alone is held as a suspected clock jump
    # (test_clock.py); this is the gap handling itself.
    est, f_b, w_b = started_estimator(max_step_s=0.02, max_gap_s=1.0, clock_jump_s=10.0)
    assert est.step(1.5, f_b, w_b).status == "updated"
    assert est.counters["sub_stepped"] == 1
    before = est.solution()
    result = est.step(5.0, f_b, w_b)
    assert result.status == "reinitialised" and est.counters["reinitialised"] == 1
    after = est.solution()
    np.testing.assert_allclose(after.r_e, before.r_e)
    np.testing.assert_allclose(after.v_n, 0.0)
    assert np.trace(after.cov_r_e) > np.trace(before.cov_r_e)
    assert est.step(5.01, f_b, w_b).status == "updated"


def test_a_restart_after_a_gap_admits_the_speed_it_had():
    """Driving at the uniform acceleration's 20 m/s^2 (40 m/s at 2 s), then 3 s without readings
    (past max_gap_s): the restart's velocity is the config's (at rest), its std the last speed's
    (the vehicle stopped, or drove on), the position's the distance that speed covers; the truth
    inside 3 sigma on every axis of both (restarted with the initial 0.1 m/s std, a car at 116 m/s
    was 43 sigma off)."""
    trajectory = UniformAcceleration(duration_s=6.0)
    data = SimulatedImu(mode="ideal").generate(trajectory, 6.0, output_rate_hz=100.0)
    est = Estimator(EstimatorConfig(**START, max_gap_s=1.0, clock_jump_s=10.0))
    truth = data.truth
    est.initialize(data.t[0], truth.r_e[0], truth.v_e[0], truth.q_eb[0], data.accel_b[0], data.gyro_b[0])
    for k in range(1, 200):
        est.step(data.t[k], data.accel_b[k], data.gyro_b[k])
    assert est.step(data.t[500], data.accel_b[500], data.gyro_b[500]).status == "reinitialised"
    sol = est.solution()
    for got, wanted, cov in ((sol.v_e, truth.v_e[500], sol.cov_v_e), (sol.r_e, truth.r_e[500], sol.cov_r_e)):
        error, std = got - wanted, np.sqrt(np.diag(cov))
        assert np.all(np.abs(error) <= 3.0 * std), (error, std)
    assert np.linalg.norm(truth.v_e[199]) > 30.0


def test_covariances_symmetric_positive_definite_and_frames_consistent():
    est, f_b, w_b = started_estimator()
    for k in range(200):
        est.step(1.02 + 0.01 * k, f_b + [0.3, 0, 0], w_b + [0, 0, 0.1])
    s = est.solution()
    for cov in (s.covariance, s.cov_pose_n, s.cov_twist_b, s.cov_r_e, s.cov_theta_e):
        np.testing.assert_array_equal(cov, cov.T)
        assert np.linalg.eigvalsh(cov).min() > 0
    c_ne = est.c_en.T
    np.testing.assert_allclose(s.p_n, c_ne @ (s.r_e - est.origin_r_e), atol=1e-9)
    np.testing.assert_allclose(s.cov_pose_n[:3, :3], c_ne @ s.cov_r_e @ c_ne.T, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(quat.to_dcm(s.q_nb), c_ne @ quat.to_dcm(s.q_eb), atol=1e-12)
    np.testing.assert_allclose(s.v_b, quat.rotate(quat.conjugate(s.q_nb), s.v_n), atol=1e-12)
    # Accelerating along body x and turning about z: the solution says so.
    assert s.v_b[0] > 0.4 and s.w_eb_b[2] > 0.05
    np.testing.assert_allclose(s.lla[:2], [LAT_DEG * DEG, LON_DEG * DEG], atol=1e-6)


def test_batch_of_filters_equals_the_same_filters_one_by_one():
    f_b, w_b = level_imu()
    readings = [(1.0 + 0.01 * k, f_b + [0.01 * k, 0, 0], w_b + [0, 0.001 * k, 0]) for k in range(30)]
    batch = Estimator(EstimatorConfig(**START), batch_shape=(2,))
    single = Estimator(EstimatorConfig(**START))
    for t, a, w in readings:
        batch.step(t, np.stack([a, a]), np.stack([w, w]))
        single.step(t, a, w)
    np.testing.assert_allclose(batch.x[1], single.x, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(batch.p[0], single.p, rtol=1e-9, atol=1e-15)


def test_config_errors_name_the_parameter():
    with pytest.raises(ConfigError, match="statse"):
        EstimatorConfig.from_dict({"statse": 16})
    with pytest.raises(ConfigError, match="max_gap_s"):
        EstimatorConfig.from_dict({"max_gap_s": -1.0})
    with pytest.raises(ConfigError, match="attitude"):
        EstimatorConfig.from_dict({"attitude": "euler"})
    with pytest.raises(ConfigError, match="initial_rpy_deg"):
        EstimatorConfig.from_dict({"initial_rpy_deg": [0.0, 1.0]})
    config = EstimatorConfig.from_dict({"imu_role": "measurement", "filter_states": 28, "max_gap_s": 2})
    assert config.max_gap_s == 2.0
    # A count belongs to a formulation: the message says which counts each one takes.
    with pytest.raises(ConfigError, match=r"states: 28 .*'input'.*15 or 21.*measurement takes 16 or 28"):
        EstimatorConfig.from_dict({"filter_states": 28})
    with pytest.raises(ConfigError, match=r"states: 15 .*'measurement'"):
        EstimatorConfig.from_dict({"imu_role": "measurement", "filter_states": 15})
    with pytest.raises(ConfigError, match="imu_role"):
        EstimatorConfig.from_dict({"imu_role": "output"})
    # Each in range, together too costly: one gap would take 360 000 sub-steps.
    with pytest.raises(ConfigError, match=r"max_gap_s.*max_step_s"):
        EstimatorConfig.from_dict({"max_gap_s": 3600.0, "max_step_s": 0.01})


# Regressions found by test/test_fuzz_estimator.py.

@pytest.mark.parametrize(("imu_role", "states"), FORMULATIONS)
def test_a_saturated_reading_after_a_long_gap_does_not_restart_the_filter(imu_role, states):
    est, f_b, w_b = started_estimator(imu_role=imu_role, filter_states=states, clock_jump_s=10.0)  # not held
    assert est.step(3.0, [0.0, 0.0, 3.5e11], w_b).status == "initialising"
    assert est.counters["saturated"] == 1 and est.counters["reinitialised"] == 0
    assert est.step(3.01, f_b, w_b).status == "reinitialised"
    # The restart takes the good reading (the specific-force state, or the reading the input
    # formulation carries, corrected by zero sensor errors), not the saturated one.
    assert np.abs(est.solution().f_b - f_b).max() < 1e-12
    assert np.linalg.eigvalsh(est.p).min() > 0


def test_additive_covariance_is_exactly_symmetric_after_a_restart():
    est, f_b, w_b = started_estimator(attitude="additive")
    est.step(3.0, f_b, w_b)
    np.testing.assert_array_equal(est.p, est.p.T)


@pytest.mark.parametrize("attitude", ["multiplicative", "additive"])
@pytest.mark.parametrize(("imu_role", "states"), [("measurement", 16), ("input", 15)])
def test_attitude_covariance_keeps_its_size_when_nothing_informs_it(imu_role, states, attitude):
    # Regression: the additive treatment renormalised every sigma point, which projected the
    # cloud onto the unit sphere and shrank a 10 deg attitude sigma to 1 deg in 10 s of a
    # stationary IMU. Now only the mean is projected. Nothing observes the attitude here and
    # the gyro noise adds to it, so sigma must not fall (and grows only by the gyro noise).
    # The input formulation's gyro bias would grow it too (0.01 rad/s by default): a tiny prior
    # keeps the check on the cloud's projection.
    est, f_b, w_b = started_estimator(imu_role=imu_role, filter_states=states, attitude=attitude,
                                      initial_attitude_std_deg=[10.0] * 3, gyro_noise_std_rad_s=1e-4,
                                      initial_gyro_bias_std_rad_s=1e-7)
    theta = est.model.multiplicative_layout.error.q_eb
    start = np.sqrt(np.diag(est.solution().covariance)[theta])
    for k in range(1000):
        est.step(1.02 + 0.01 * k, f_b, w_b)
    end = np.sqrt(np.diag(est.solution().covariance)[theta])
    assert np.all(end >= start * (1 - 1e-6))
    assert np.all(end < start * 1.01)


def test_a_reading_claiming_impossible_precision_is_refused():
    # Regression (fuzz): a gyro variance of 2.6e-24 rad^2/s^2 made the covariance numerically
    # singular (an eigenvalue of -3.5e-19 beside variances of order 1).
    est, f_b, w_b = started_estimator()
    r = np.diag([1.0, 1.0, 1.0, 1.0, 0.25, 2.6499658766172047e-24])
    assert est.step(1.02, f_b, w_b, r=r).reason == "bad_covariance"
    r[5, 5] = 2e-16  # just above the floor, (1e-8 rad/s)^2: accepted
    assert est.step(1.02, f_b, w_b, r=r).status == "updated"
    assert np.linalg.eigvalsh(est.p).min() > 0
    with pytest.raises(ConfigError, match="gyro_noise_std_rad_s"):
        EstimatorConfig.from_dict({"gyro_noise_std_rad_s": 1e-12})


# Distinct stds per block (the config's initial_* and noise values).
DISTINCT_STDS = {"initial_position_std_m": 2.0, "initial_velocity_std_m_s": 3.0,
                 "initial_attitude_std_deg": [4.0, 5.0, 6.0], "accel_noise_std_m_s2": 0.07,
                 "gyro_noise_std_rad_s": 0.08, "initial_scale_factor_std": 0.09,
                 "initial_accel_bias_std_m_s2": 0.11, "initial_gyro_bias_std_rad_s": 0.12}


@pytest.mark.parametrize("states", [16, 28])
@pytest.mark.parametrize("attitude", ["multiplicative", "additive"])
def test_each_block_goes_in_and_comes_out_where_the_layout_says(states, attitude):
    # Distinct values per block: a wrong slice anywhere (initialize, default_std, the solution's
    # accessors and covariance blocks) mixes two of them and fails here.
    est = Estimator(EstimatorConfig(**START, imu_role="measurement", filter_states=states, attitude=attitude,
                                    **DISTINCT_STDS))
    r_e = earth.geodetic_to_ecef(0.7, 0.2, 100.0)
    v_e, f_b, w_ib_b = np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.2, 9.8]), np.array([0.01, 0.02, 0.03])
    q_eb = quat.exp(np.array([0.3, -0.2, 0.5]))
    sensor_errors = np.arange(1.0, 13.0) * 1e-3
    est.initialize(5.0, r_e, v_e, q_eb, f_b, w_ib_b, sensor_errors)
    s = est.solution()
    for name, value in (("r_e", r_e), ("v_e", v_e), ("q_eb", q_eb), ("f_b", f_b), ("w_ib_b", w_ib_b)):
        np.testing.assert_array_equal(getattr(s, name), value)
    if states == 28:
        np.testing.assert_array_equal(s.sensor_errors, sensor_errors)
        for name, value in zip(("s_a", "s_g", "b_a", "b_g"), sensor_errors.reshape(4, 3), strict=True):
            np.testing.assert_array_equal(est.x[est.model.layout.state[name]], value)
    else:
        assert s.sensor_errors is None
    variances = np.diag(s.covariance)
    expected = {"r_e": 4.0, "v_e": 9.0, "q_eb": (np.array([4.0, 5.0, 6.0]) * DEG) ** 2, "f_b": 0.07**2,
                "w_ib_b": 0.08**2, "s_a": 0.09**2, "s_g": 0.09**2, "b_a": 0.11**2, "b_g": 0.12**2}
    error = strapdown_layout(states, "multiplicative").error
    for block in est.model.layout.blocks:
        np.testing.assert_allclose(variances[error[block.name]], expected[block.name], rtol=1e-12)
    np.testing.assert_allclose(np.diag(s.cov_r_e), 4.0, rtol=1e-12)
    np.testing.assert_allclose(np.diag(s.cov_v_e), 9.0, rtol=1e-12)
    np.testing.assert_allclose(np.trace(s.cov_theta_e), np.sum(expected["q_eb"]), rtol=1e-12)
    np.testing.assert_allclose(np.diag(s.cov_twist_b)[3:], 0.08**2, rtol=1e-6)


@pytest.mark.parametrize("states", [15, 21])
@pytest.mark.parametrize("attitude", ["multiplicative", "additive"])
def test_each_block_goes_in_and_comes_out_where_the_layout_says_with_the_imu_as_input(states, attitude):
    # The same for the IMU-as-input filters, whose solution reports the carried reading corrected
    # by the sensor-error estimates (eq. 8 inverted: f = (y_a - b_a) / (1 + s_a)) as f_b, w_ib_b,
    # with the variance of that correction: for one axis
    # (sigma_b^2 + f^2 sigma_s^2 + sigma_noise^2) / (1 + s)^2 (the partials of f in b, s and y).
    est = Estimator(EstimatorConfig(**START, imu_role="input", filter_states=states, attitude=attitude,
                                    **DISTINCT_STDS))
    r_e = earth.geodetic_to_ecef(0.7, 0.2, 100.0)
    v_e, accel, gyro = np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.2, 9.8]), np.array([0.01, 0.02, 0.03])
    q_eb = quat.exp(np.array([0.3, -0.2, 0.5]))
    names = ("s_a", "s_g", "b_a", "b_g") if states == 21 else ("b_a", "b_g")
    sensor_errors = np.arange(1.0, 1.0 + 3 * len(names)) * 1e-3
    value = dict(zip(names, sensor_errors.reshape(-1, 3), strict=True))
    est.initialize(5.0, r_e, v_e, q_eb, accel, gyro, sensor_errors)
    state = est.model.layout.state
    np.testing.assert_array_equal(est.x[state.reading], np.concatenate((accel, gyro)))
    np.testing.assert_array_equal(est.x[state.reading_variance], [0.07**2] * 3 + [0.08**2] * 3)
    for name in names:
        np.testing.assert_array_equal(est.x[state[name]], value[name])
    s_a, s_g = value.get("s_a", np.zeros(3)), value.get("s_g", np.zeros(3))
    f_b, w_ib_b = (accel - value["b_a"]) / (1.0 + s_a), (gyro - value["b_g"]) / (1.0 + s_g)
    s = est.solution()
    for name, expected_value in (("r_e", r_e), ("v_e", v_e), ("q_eb", q_eb)):
        np.testing.assert_array_equal(getattr(s, name), expected_value)
    np.testing.assert_allclose(s.f_b, f_b, rtol=1e-15)
    np.testing.assert_allclose(s.w_ib_b, w_ib_b, rtol=1e-15)
    np.testing.assert_array_equal(s.sensor_errors, sensor_errors)
    scale_std = 0.09 if states == 21 else 0.0
    expected = {"r_e": 4.0, "v_e": 9.0, "q_eb": (np.array([4.0, 5.0, 6.0]) * DEG) ** 2,
                "f_b": (0.11**2 + (f_b * scale_std) ** 2 + 0.07**2) / (1.0 + s_a) ** 2,
                "w_ib_b": (0.12**2 + (w_ib_b * scale_std) ** 2 + 0.08**2) / (1.0 + s_g) ** 2,
                "s_a": 0.09**2, "s_g": 0.09**2, "b_a": 0.11**2, "b_g": 0.12**2}
    variances = np.diag(s.covariance)
    error = est.model.output_layout.error
    assert [b.name for b in est.model.output_layout.blocks] == ["r_e", "v_e", "q_eb", "f_b", "w_ib_b", *names]
    for block in est.model.output_layout.blocks:
        np.testing.assert_allclose(variances[error[block.name]], expected[block.name], rtol=1e-12)
    np.testing.assert_allclose(np.diag(s.cov_r_e), 4.0, rtol=1e-12)
    np.testing.assert_allclose(np.trace(s.cov_theta_e), np.sum(expected["q_eb"]), rtol=1e-12)
    np.testing.assert_allclose(np.diag(s.cov_twist_b)[3:], expected["w_ib_b"], rtol=1e-6)


@pytest.mark.parametrize(("unit", "scale", "refused"), [
    ("g", 1.0 / 9.80665, True), ("ft/s^2", 1.0 / 0.3048, True), ("m/s^2", 1.0, False)])
def test_a_levelling_window_reading_no_gravity_is_refused_and_a_right_one_then_levels(unit, scale, refused):
    """A still IMU whose accelerometer reads in g (|f| 1.0) or ft/s^2 (32.2): each levelling window
    refused (``levelling_refused``), nothing started (levelled on, the g one fell 397 m in 10 s at
    88 sigma), until the readings are in m/s^2: then the next window levels. A still IMU in m/s^2,
    and one under a hard brake's 0.5 g along x while it levels (|f| 1.12 g), level at once."""
    rate, samples = 100.0, 100
    profile = ImuProfile()
    data = SimulatedImu(profile, mode="real", seed=4).generate(
        stationary(LAT_DEG, LON_DEG, H_M, duration_s=8.0), 8.0, output_rate_hz=rate)
    config = profile_config(profile, rate, init_mode="static_levelling", levelling_samples=samples)
    est = Estimator(config)
    statuses = [est.step(data.t[k], data.accel_b[k] * scale, data.gyro_b[k]).status
                for k in range(5 * samples)]
    assert est.counters["levelling_refused"] == (5 if refused else 0)
    assert est.initialised != refused and ("initialised" in statuses) != refused
    for k in range(5 * samples, 6 * samples + 1):  # the unit put right: one window and it levels
        est.step(data.t[k], data.accel_b[k], data.gyro_b[k])
    assert est.initialised
    braking = Estimator(config)
    for k in range(samples):
        braking.step(data.t[k], data.accel_b[k] + (0.5 * 9.80665, 0.0, 0.0), data.gyro_b[k])
    assert braking.initialised and braking.counters["levelling_refused"] == 0
    assert braking.counters["levelled_in_motion"] == 1
