"""The Estimator against closed forms of strapdown physics, and its handling of bad input."""

import numpy as np
import pytest

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import ConfigError, EstimatorConfig
from sins_ukf_core.constants import DEG, OMEGA_IE_RAD_S
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.sim.imu import SimulatedImu
from sins_ukf_core.sim.imu_profile import ImuProfile
from sins_ukf_core.sim.trajectory import Manoeuvring, UniformAcceleration, stationary
from sins_ukf_core.state import strapdown_layout

LAT_DEG, LON_DEG, H_M = 45.0, 10.0, 100.0
START = {"initial_latitude_deg": LAT_DEG, "initial_longitude_deg": LON_DEG, "initial_height_m": H_M}
# Noise-free data: the filter is told the readings are almost exact and the start is known.
NOISE_FREE = START | {"accel_noise_std_m_s2": 1e-4, "gyro_noise_std_rad_s": 1e-6,
                      "initial_position_std_m": 1e-3, "initial_velocity_std_m_s": 1e-3,
                      "initial_attitude_std_deg": [1e-3] * 3, "initial_scale_factor_std": 1e-6,
                      "initial_accel_bias_std_m_s2": 1e-5, "initial_gyro_bias_std_rad_s": 1e-7}


def start_at_truth(estimator, truth):
    estimator.initialize(truth.t[0], truth.r_e[0], truth.v_e[0], truth.q_eb[0], truth.f_b[0], truth.w_ib_b[0])


def attitude_error_rad(q_true, q_est):
    return np.linalg.norm(quat.log(quat.multiply(quat.conjugate(q_true), q_est)), axis=-1)


@pytest.mark.parametrize(("states", "attitude", "integrator"), [
    (16, "multiplicative", "second_order"), (16, "additive", "second_order"), (16, "multiplicative", "study"),
    (16, "multiplicative", "rk4"), (28, "multiplicative", "second_order"), (28, "additive", "study"),
])
def test_stationary_noise_free_imu_keeps_position_within_centimetres(states, attitude, integrator):
    dt, duration = 0.01, 60.0
    trajectory = stationary(LAT_DEG, LON_DEG, H_M, rpy0_deg=(5.0, -3.0, 40.0))
    truth = trajectory.truth(np.arange(0, duration + dt / 2, dt))
    est = Estimator(EstimatorConfig(states=states, attitude=attitude, integrator=integrator, **NOISE_FREE))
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


def run_noise_free(truth, **config):
    est = Estimator(EstimatorConfig(**NOISE_FREE, **config))
    start_at_truth(est, truth)
    for k in range(1, len(truth.t)):
        est.step(truth.t[k], truth.f_b[k], truth.w_ib_b[k])
    s = est.solution()
    return (float(np.linalg.norm(s.r_e - truth.r_e[-1])), float(np.linalg.norm(s.v_e - truth.v_e[-1])),
            float(attitude_error_rad(truth.q_eb[-1], s.q_eb)))


@pytest.mark.parametrize("attitude", ["multiplicative", "additive"])
def test_study_integrator_lags_by_the_euler_position_term(accelerated_truth, attitude):
    # Euler position under constant Earth-frame acceleration a: r_k = r0 + sum v_j dt misses
    # a dt^2 / 2 per step, so |e_r(T)| = |a| T dt / 2, while the velocity step is exact.
    dt, duration, truth = accelerated_truth
    e_r, e_v, _ = run_noise_free(truth, attitude=attitude, integrator="study")
    bound = 0.5 * np.linalg.norm(A_ENU) * duration * dt
    assert 0.97 * bound < e_r < 1.03 * bound
    assert e_v < 0.01


@pytest.mark.parametrize("attitude", ["multiplicative", "additive"])
def test_second_order_integrator_is_exact_but_for_the_earth_rate_hold(accelerated_truth, attitude):
    # Exact for constant Earth-frame acceleration. What remains: the gyro state holds w_ib_b over
    # a step, but its Earth-rate part C_be omega_ie turns at |w_eb| in body axes, an attitude
    # error growing at omega_ie |w_eb| dt / 2 per second; through |f| it gives a position error
    # |f| omega_ie |w_eb| dt T^3 / 12 (theta = c t, v = |f| c t^2 / 2, r = |f| c t^3 / 6, halved
    # because the tilt turns with the body). Bounds below are twice those.
    dt, duration, truth = accelerated_truth
    e_r, _, e_att = run_noise_free(truth, attitude=attitude, integrator="second_order")
    rate = OMEGA_IE_RAD_S * np.linalg.norm(W_EB_B) * dt / 2
    f_max = np.linalg.norm(truth.f_b, axis=1).max()
    assert e_att < 2 * rate * duration
    assert e_r < 2 * f_max * rate * duration**3 / 6


@pytest.mark.parametrize("attitude", ["multiplicative", "additive"])
def test_rk4_pays_the_body_frame_hold_of_specific_force(accelerated_truth, attitude):
    # RK4 integrates eq. 6 with f_b held in body axes over a step; the body turns at w while the
    # Earth-frame specific force is steady, so each step misses C (w x f_b) dt / 2 of acceleration,
    # a constant Earth-frame vector here: |e_v| = |w x f| T dt / 2, |e_r| = |w x f| T^2 dt / 4.
    dt, duration, truth = accelerated_truth
    e_r, e_v, _ = run_noise_free(truth, attitude=attitude, integrator="rk4")
    w_cross_f = np.linalg.norm(np.cross(W_EB_B, truth.f_b[0]))
    assert 0.9 < e_v / (w_cross_f * duration * dt / 2) < 1.1
    assert 0.9 < e_r / (w_cross_f * duration**2 * dt / 4) < 1.1


def profile_config(profile, rate_hz, **extra):
    return EstimatorConfig(**START, accel_noise_std_m_s2=profile.accel_noise_std_m_s2(rate_hz),
                           gyro_noise_std_rad_s=profile.gyro_noise_std_rad_s(rate_hz),
                           initial_position_std_m=0.5, initial_velocity_std_m_s=0.05,
                           initial_attitude_std_deg=[0.2, 0.2, 0.5], **extra)


def perturbed_start(est, truth, rng):
    """Start from truth plus an error drawn from the filter's own initial covariance."""
    std = est.default_std()
    err = rng.normal(size=std.shape) * std
    e = est.model.multiplicative_layout.error
    est.initialize(truth.t[0], truth.r_e[0] + err[e.r_e], truth.v_e[0] + err[e.v_e],
                   quat.multiply(truth.q_eb[0], quat.exp(err[e.q_eb])), truth.f_b[0] + err[e.f_b],
                   truth.w_ib_b[0] + err[e.w_ib_b])


@pytest.mark.parametrize("attitude", ["multiplicative", "additive"])
def test_noisy_truth_inside_three_sigma_in_97_percent_of_epochs(attitude):
    rate, duration = 100.0, 60.0
    profile = ImuProfile()
    trajectory = UniformAcceleration(LAT_DEG, LON_DEG, H_M, w_eb_b_rad_s=(0.0, 0.0, 0.02),
                                     duration_s=duration)
    data = SimulatedImu(profile, mode="ideal", seed=11).generate(trajectory, duration, output_rate_hz=rate)
    est = Estimator(profile_config(profile, rate, attitude=attitude))
    perturbed_start(est, data.truth, np.random.default_rng(5))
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
    """On the manoeuvring trajectory with eq. 7 sensors.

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
    config = profile_config(profile, rate, states=28, attitude=attitude, init_mode="static_levelling",
                            levelling_samples=levelling,
                            initial_scale_factor_std=profile.accel_scale_factor_std,
                            initial_accel_bias_std_m_s2=profile.accel_turn_on_bias_std_m_s2,
                            initial_gyro_bias_std_rad_s=profile.gyro_turn_on_bias_std_rad_s,
                            specific_force_random_walk_m_s2_per_sqrt_s=5.0,
                            angular_rate_random_walk_rad_s_per_sqrt_s=1.0)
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
    assert np.all(gyro_bias_sigma < 3 * levelling_accuracy)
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
    for k, accel in enumerate(([0.0, 0.0, 16.67], [1e300, 0.0, 0.0], [-1e300, 1e300, 0.0])):
        assert est.step(1.02 + 0.01 * k, accel, w_b).status == "predicted"
    assert est.counters["saturated"] == 3
    assert np.isfinite(est.x).all() and np.isfinite(est.p).all()


def test_gaps_are_sub_stepped_and_long_ones_reinitialise_at_the_last_position():
    est, f_b, w_b = started_estimator(max_step_s=0.02, max_gap_s=1.0)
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
    assert EstimatorConfig.from_dict({"states": 28, "max_gap_s": 2}).max_gap_s == 2.0
    # Each in range, together too costly: one gap would take 360 000 sub-steps.
    with pytest.raises(ConfigError, match=r"max_gap_s.*max_step_s"):
        EstimatorConfig.from_dict({"max_gap_s": 3600.0, "max_step_s": 0.01})


# Regressions found by test/test_fuzz_estimator.py.

def test_a_saturated_reading_after_a_long_gap_does_not_restart_the_filter():
    est, f_b, w_b = started_estimator()
    assert est.step(3.0, [0.0, 0.0, 3.5e11], w_b).status == "initialising"
    assert est.counters["saturated"] == 1 and est.counters["reinitialised"] == 0
    assert est.step(3.01, f_b, w_b).status == "reinitialised"
    assert np.abs(est.x[est.model.layout.state.f_b] - f_b).max() < 1e-12
    assert np.linalg.eigvalsh(est.p).min() > 0


def test_additive_covariance_is_exactly_symmetric_after_a_restart():
    est, f_b, w_b = started_estimator(attitude="additive")
    est.step(3.0, f_b, w_b)
    np.testing.assert_array_equal(est.p, est.p.T)


@pytest.mark.parametrize("attitude", ["multiplicative", "additive"])
def test_attitude_covariance_keeps_its_size_when_nothing_informs_it(attitude):
    # Regression: the additive treatment renormalised every sigma point, which projected the
    # cloud onto the unit sphere and shrank a 10 deg attitude sigma to 1 deg in 10 s of a
    # stationary IMU. Now only the mean is projected. Nothing observes the attitude here and
    # the gyro noise adds to it, so sigma must not fall (and grows only by the gyro noise).
    est, f_b, w_b = started_estimator(states=16, attitude=attitude, initial_attitude_std_deg=[10.0] * 3,
                                      gyro_noise_std_rad_s=1e-4)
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


@pytest.mark.parametrize("states", [16, 28])
@pytest.mark.parametrize("attitude", ["multiplicative", "additive"])
def test_each_block_goes_in_and_comes_out_where_the_layout_says(states, attitude):
    # Distinct values per block: a wrong slice anywhere (initialize, default_std, the solution's
    # accessors and covariance blocks) mixes two of them and fails here.
    est = Estimator(EstimatorConfig(**START, states=states, attitude=attitude, initial_position_std_m=2.0,
                                    initial_velocity_std_m_s=3.0, initial_attitude_std_deg=[4.0, 5.0, 6.0],
                                    accel_noise_std_m_s2=0.07, gyro_noise_std_rad_s=0.08,
                                    initial_scale_factor_std=0.09, initial_accel_bias_std_m_s2=0.11,
                                    initial_gyro_bias_std_rad_s=0.12))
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
