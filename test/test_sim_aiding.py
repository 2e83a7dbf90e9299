"""Simulated aiding sensors: GNSS fixes and wheel speeds against closed forms derived here.

Frames (REP 103): ENU world, FLU body; yaw anticlockwise from East, so at yaw 90 deg the body x
axis points North and y West. Statistical checks allow 5 standard deviations of the estimator
for the sample count at hand.
"""

from __future__ import annotations

import numpy as np
import pytest

from sins_ukf_core import earth
from sins_ukf_core.constants import DEG
from sins_ukf_core.sim.aiding import GnssReceiver, WheelOdometer
from sins_ukf_core.sim.imu import SimulatedImu
from sins_ukf_core.sim.trajectory import UniformAcceleration, stationary

LAT_DEG, LON_DEG, H_M = 55.0, 37.0, 200.0
LAT, LON = LAT_DEG * DEG, LON_DEG * DEG
R0_E = earth.geodetic_to_ecef(LAT, LON, H_M)
C_EN = earth.dcm_ecef_from_enu(LAT, LON)
QUIET = {"horizontal_std_m": 0.0, "vertical_std_m": 0.0, "velocity_std_m_s": 0.0}


def enu_from_start(lla: np.ndarray) -> np.ndarray:
    """Fix positions ``(..., 3)`` in the ENU frame at the start point, m."""
    return (earth.geodetic_to_ecef(lla[..., 0], lla[..., 1], lla[..., 2]) - R0_E) @ C_EN


def std_tolerance(std: float, n: int) -> float:
    """5 standard deviations of the sample std of ``n`` Gaussian values: std / sqrt(2 (n - 1))."""
    return 5.0 * std / np.sqrt(2.0 * (n - 1))


# --- GNSS: geometry ---------------------------------------------------------------------------


@pytest.mark.parametrize(("rpy_deg", "lever_arm_b_m", "expected_enu_m"), [
    ((0.0, 0.0, 90.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),  # yaw 90: forward is North
    ((0.0, 0.0, 90.0), (0.0, 1.0, 0.0), (-1.0, 0.0, 0.0)),  # ... and left is West
    ((0.0, 0.0, 0.0), (0.0, 0.0, 2.0), (0.0, 0.0, 2.0)),  # up is up
    ((0.0, 30.0, 0.0), (1.0, 0.0, 0.0), (np.cos(30 * DEG), 0.0, -np.sin(30 * DEG))),  # nose down
    ((30.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, np.cos(30 * DEG), np.sin(30 * DEG))),  # right side down
])
def test_noise_free_fix_is_the_antenna(rpy_deg, lever_arm_b_m, expected_enu_m) -> None:
    traj = stationary(LAT_DEG, LON_DEG, H_M, rpy0_deg=rpy_deg, duration_s=5.0)
    fixes = GnssReceiver(lever_arm_b_m=lever_arm_b_m, **QUIET).fixes(traj, seed=3)
    np.testing.assert_array_equal(fixes.t, [1.0, 2.0, 3.0, 4.0, 5.0])
    np.testing.assert_allclose(enu_from_start(fixes.lla), np.tile(expected_enu_m, (5, 1)), atol=1e-6)
    np.testing.assert_allclose((fixes.antenna_r_e_m - R0_E) @ C_EN, np.tile(expected_enu_m, (5, 1)),
                               atol=1e-9)
    np.testing.assert_allclose(fixes.v_enu_m_s, 0.0, atol=1e-12)
    assert not fixes.outlier.any()


def test_noise_free_fix_of_a_rotating_antenna() -> None:
    # At rest, yawing at w from East: an antenna 1 m forward circles the IMU anticlockwise.
    w = 0.5
    traj = UniformAcceleration(LAT_DEG, LON_DEG, H_M, a_enu_m_s2=(0.0, 0.0, 0.0), w_eb_b_rad_s=(0.0, 0.0, w),
                               duration_s=10.0)
    fixes = GnssReceiver(rate_hz=4.0, lever_arm_b_m=(1.0, 0.0, 0.0), **QUIET).fixes(traj, seed=1)
    angle = w * fixes.t
    np.testing.assert_allclose(enu_from_start(fixes.lla),
                               np.column_stack((np.cos(angle), np.sin(angle), 0.0 * angle)), atol=1e-6)
    # ENU at the antenna, 1 m from the start: its axes differ from the start's by ~1.6e-7 rad.
    expected_v = w * np.column_stack((-np.sin(angle), np.cos(angle), 0.0 * angle))
    np.testing.assert_allclose(fixes.v_enu_m_s, expected_v, atol=1e-6)


def test_errors_are_in_the_enu_frame_at_the_fix() -> None:
    # 200 km east at 2 km/s: the local vertical there is 1.8 deg from the start's. A vertical-only
    # error must move the fix along the local vertical alone.
    traj = UniformAcceleration(LAT_DEG, LON_DEG, H_M, v0_enu_m_s=(2000.0, 0.0, 0.0),
                               a_enu_m_s2=(0.0, 0.0, 0.0), duration_s=100.0)
    fixes = GnssReceiver(rate_hz=0.1, horizontal_std_m=0.0, vertical_std_m=3.0, velocity_std_m_s=0.0).fixes(
        traj, seed=8, runs=3)
    true_lla = earth.ecef_to_geodetic(fixes.truth.r_e)
    np.testing.assert_allclose(fixes.lla[..., :2], np.broadcast_to(true_lla[:, :2], fixes.lla[..., :2].shape),
                               rtol=0.0, atol=1e-11)  # 1e-11 rad is 0.06 mm
    assert np.all(np.abs(fixes.lla[..., 2] - true_lla[:, 2]) > 1e-4)
    c_en = earth.dcm_ecef_from_enu(true_lla[:, 0], true_lla[:, 1])
    v_enu = np.einsum("nji,nj->ni", c_en, traj.truth(fixes.t).v_e)
    np.testing.assert_allclose(fixes.v_enu_m_s, np.broadcast_to(v_enu, fixes.v_enu_m_s.shape), atol=1e-9)
    assert np.abs(v_enu[-1, 2]) > 30.0  # the start's East has a large local Up component there


# --- GNSS: errors -----------------------------------------------------------------------------


def test_white_noise_statistics_and_declared_covariance() -> None:
    receiver = GnssReceiver(rate_hz=10.0)
    fixes = receiver.fixes(stationary(LAT_DEG, LON_DEG, H_M), duration_s=200.0, seed=11, runs=5)
    error = enu_from_start(fixes.lla).reshape(-1, 3)
    velocity = fixes.v_enu_m_s.reshape(-1, 3)
    n = len(error)
    assert n == 10000
    for samples, stds in ((error, (1.5, 1.5, 3.0)), (velocity, (0.1, 0.1, 0.1))):
        np.testing.assert_allclose(samples.std(axis=0), stds, atol=std_tolerance(3.0, n))
        for axis, std in enumerate(stds):
            assert abs(samples[:, axis].std() - std) < std_tolerance(std, n)
            assert abs(samples[:, axis].mean()) < 5.0 * std / np.sqrt(n)
        assert np.all(np.abs(np.corrcoef(samples.T)[np.triu_indices(3, 1)]) < 5.0 / np.sqrt(n))
    np.testing.assert_array_equal(fixes.covariance_enu_m2, np.tile(np.diag([2.25, 2.25, 9.0]), (2000, 1, 1)))
    np.testing.assert_allclose(fixes.velocity_covariance_enu, np.tile(0.01 * np.eye(3), (2000, 1, 1)))
    declared = GnssReceiver(declared_std_m=(2.0, 2.0, 5.0)).fixes(stationary(), duration_s=3.0, seed=1)
    np.testing.assert_array_equal(declared.covariance_enu_m2[0], np.diag([4.0, 4.0, 25.0]))


def test_gauss_markov_error_std_and_correlation() -> None:
    runs, tau_s = 2000, 20.0
    receiver = GnssReceiver(horizontal_std_m=0.0, vertical_std_m=0.0, correlated_horizontal_std_m=2.0,
                            correlated_vertical_std_m=4.0, correlation_time_s=tau_s)
    fixes = receiver.fixes(stationary(LAT_DEG, LON_DEG, H_M), duration_s=12.0, seed=5, runs=runs)
    error = enu_from_start(fixes.lla)  # (runs, 12, 3)
    # Stationary from the first fix: the std across runs is the steady-state one at every epoch.
    for epoch in (0, 11):
        for axis, std in enumerate((2.0, 2.0, 4.0)):
            assert abs(error[:, epoch, axis].std() - std) < std_tolerance(std, runs)
    # Correlation exp(-lag / tau) across runs; sd of the estimate (1 - rho^2) / sqrt(runs).
    for lag in (1, 10):
        rho = np.exp(-lag / tau_s)
        for axis in range(3):
            estimate = np.corrcoef(error[:, 0, axis], error[:, lag, axis])[0, 1]
            assert abs(estimate - rho) < 5.0 * (1.0 - rho**2) / np.sqrt(runs)


def test_outages_drop_fixes_and_keep_the_others() -> None:
    traj = stationary(LAT_DEG, LON_DEG, H_M)
    plain = GnssReceiver(rate_hz=2.0).fixes(traj, duration_s=10.0, seed=4)
    np.testing.assert_allclose(plain.t, 0.5 * np.arange(1, 21))
    cut = GnssReceiver(rate_hz=2.0, outages_s=[(3.0, 4.2), (9.7, 20.0)]).fixes(traj, duration_s=10.0, seed=4)
    expected_t = [t for t in 0.5 * np.arange(1, 21) if not (3.0 <= t <= 4.2 or t >= 9.7)]
    np.testing.assert_allclose(cut.t, expected_t)
    assert len(cut.t) == 16 and len(cut.lla) == len(cut.v_enu_m_s) == len(cut.covariance_enu_m2) == 16
    keep = np.isin(plain.t, cut.t)
    np.testing.assert_array_equal(cut.lla, plain.lla[keep])
    np.testing.assert_array_equal(cut.v_enu_m_s, plain.v_enu_m_s[keep])


def test_outlier_span_shifts_by_exactly_its_offset() -> None:
    traj = stationary(LAT_DEG, LON_DEG, H_M, duration_s=30.0)
    offset = np.array([50.0, -20.0, 5.0])
    plain = GnssReceiver().fixes(traj, seed=9, runs=2)
    jumped = GnssReceiver(outlier_spans_s=[(10.0, 14.0, offset)]).fixes(traj, seed=9, runs=2)
    inside = (plain.t >= 10.0) & (plain.t <= 14.0)
    assert inside.sum() == 5
    shift = enu_from_start(jumped.lla) - enu_from_start(plain.lla)
    np.testing.assert_allclose(shift[:, inside], np.broadcast_to(offset, (2, 5, 3)), atol=1e-6)
    np.testing.assert_allclose(shift[:, ~inside], 0.0, atol=1e-9)
    np.testing.assert_array_equal(jumped.outlier, np.broadcast_to(inside, (2, 30)))
    np.testing.assert_array_equal(jumped.v_enu_m_s, plain.v_enu_m_s)


def test_random_outliers_rate_and_size() -> None:
    traj = stationary(LAT_DEG, LON_DEG, H_M)
    p, runs, n = 0.2, 10, 500
    plain = GnssReceiver().fixes(traj, duration_s=n, seed=2, runs=runs)
    noisy = GnssReceiver(outlier_probability=p, outlier_std_m=40.0).fixes(traj, duration_s=n, seed=2,
                                                                          runs=runs)
    count = runs * n
    assert abs(noisy.outlier.mean() - p) < 5.0 * np.sqrt(p * (1.0 - p) / count)
    jump = enu_from_start(noisy.lla) - enu_from_start(plain.lla)
    # The white noise has its own stream: the difference is the jump alone, only where flagged.
    np.testing.assert_allclose(jump[~noisy.outlier], 0.0, atol=1e-6)
    hits = jump[noisy.outlier]
    assert np.all(np.linalg.norm(hits, axis=1) > 1e-3)
    for axis in range(3):
        assert abs(hits[:, axis].std() - 40.0) < std_tolerance(40.0, len(hits))


def test_reproducible_per_seed_and_different_per_run() -> None:
    traj = stationary(LAT_DEG, LON_DEG, H_M)
    receiver = GnssReceiver(correlated_horizontal_std_m=1.0, correlation_time_s=30.0, outlier_probability=0.1)
    batch = receiver.fixes(traj, duration_s=20.0, seed=42, runs=3)
    again = receiver.fixes(traj, duration_s=20.0, seed=42, runs=3)
    np.testing.assert_array_equal(batch.lla, again.lla)
    np.testing.assert_array_equal(batch.v_enu_m_s, again.v_enu_m_s)
    np.testing.assert_array_equal(batch.outlier, again.outlier)
    single = receiver.fixes(traj, duration_s=20.0, seed=42)
    assert single.lla.shape == (20, 3) and batch.lla.shape == (3, 20, 3) and single.outlier.shape == (20,)
    np.testing.assert_array_equal(single.lla, batch.lla[0])
    assert not np.any(batch.lla[0] == batch.lla[1]) and not np.any(batch.lla[1] == batch.lla[2])
    other = receiver.fixes(traj, duration_s=20.0, seed=43)
    assert not np.any(other.lla[:, 2] == single.lla[:, 2])


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"horizontal_std_m": -1.0}, "horizontal_std_m"), ({"rate_hz": 0.0}, "rate_hz"),
    ({"outages_s": [(5.0, 1.0)]}, "outages_s"), ({"outlier_probability": 1.5}, "outlier_probability"),
    ({"correlated_vertical_std_m": 1.0}, "correlation_time_s"),
    ({"lever_arm_b_m": (1.0, 2.0)}, "lever_arm_b_m"), ({"outlier_spans_s": [(1.0, 2.0)]}, "outlier_spans_s"),
    ({"declared_std_m": (1.0, np.nan, 1.0)}, "declared"),
])
def test_gnss_rejects_bad_parameters(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        GnssReceiver(**kwargs)


# --- wheel odometer ---------------------------------------------------------------------------

SPEED_M_S, YAW_RATE_RAD_S = 10.0, 0.3
TURNING = UniformAcceleration(LAT_DEG, LON_DEG, H_M, v0_enu_m_s=(SPEED_M_S, 0.0, 0.0),
                              a_enu_m_s2=(0.0, 0.0, 0.0), w_eb_b_rad_s=(0.0, 0.0, YAW_RATE_RAD_S),
                              duration_s=4.0)
"""Moving East at 10 m/s while yawing left at 0.3 rad/s from East: body velocity
``[v cos(w t), -v sin(w t), 0]``; a point at ``l`` adds ``[0, 0, w] x l = [-w l_y, w l_x, 0]``."""


@pytest.mark.parametrize("lever_arm_b_m", [(0.0, 0.0, 0.0), (0.0, 0.8, 0.0), (0.0, -0.8, 0.3),
                                           (-1.5, 0.0, 0.0)])
def test_wheel_speed_is_forward_speed_at_the_lever_arm(lever_arm_b_m) -> None:
    odometer = WheelOdometer(speed_std_m_s=0.0, lever_arm_b_m=lever_arm_b_m)
    speeds = odometer.speeds(TURNING, seed=1)
    np.testing.assert_allclose(speeds.t, np.arange(1, 201) / 50.0)
    x, y, _ = lever_arm_b_m
    angle = YAW_RATE_RAD_S * speeds.t
    # A point left of the IMU (y > 0) is inside this left turn: slower by w y.
    expected = SPEED_M_S * np.cos(angle) - YAW_RATE_RAD_S * y
    np.testing.assert_allclose(speeds.speed_m_s, expected, atol=1e-9)
    np.testing.assert_allclose(speeds.velocity_b_m_s[:, 1], -SPEED_M_S * np.sin(angle) + YAW_RATE_RAD_S * x,
                               atol=1e-9)
    assert speeds.std_m_s == 0.0 and not speeds.slip.any()


def test_wheel_scale_error() -> None:
    fixed = WheelOdometer(speed_std_m_s=0.0, scale_error=0.02).speeds(TURNING, seed=1)
    np.testing.assert_allclose(fixed.speed_m_s, 1.02 * SPEED_M_S * np.cos(YAW_RATE_RAD_S * fixed.t),
                               atol=1e-9)
    runs = 1000
    random = WheelOdometer(speed_std_m_s=0.0, scale_error=0.02, scale_error_std=0.01).speeds(
        TURNING, duration_s=0.1, seed=6, runs=runs)
    ratio = random.speed_m_s / (SPEED_M_S * np.cos(YAW_RATE_RAD_S * random.t))
    # One scale per run, the same at every reading of the run.
    np.testing.assert_allclose(ratio, np.broadcast_to(ratio[:, :1], ratio.shape), atol=1e-12)
    scale = ratio[:, 0] - 1.0
    assert abs(scale.mean() - 0.02) < 5.0 * 0.01 / np.sqrt(runs)
    assert abs(scale.std() - 0.01) < std_tolerance(0.01, runs)
    np.testing.assert_allclose(random.scale_error, scale, atol=1e-12)


def test_wheel_noise_slips_outages_and_seeds() -> None:
    traj = stationary(LAT_DEG, LON_DEG, H_M)
    plain = WheelOdometer().speeds(traj, duration_s=100.0, seed=3, runs=4)
    n = plain.speed_m_s.size
    assert plain.speed_m_s.shape == (4, 5000)
    assert abs(plain.speed_m_s.std() - 0.05) < std_tolerance(0.05, n)
    assert abs(plain.speed_m_s.mean()) < 5.0 * 0.05 / np.sqrt(n)
    slipping = WheelOdometer(slip_probability=0.05, slip_std_m_s=2.0).speeds(traj, duration_s=100.0, seed=3,
                                                                             runs=4)
    assert abs(slipping.slip.mean() - 0.05) < 5.0 * np.sqrt(0.05 * 0.95 / n)
    jump = slipping.speed_m_s - plain.speed_m_s
    np.testing.assert_allclose(jump[~slipping.slip], 0.0, atol=1e-15)
    assert abs(jump[slipping.slip].std() - 2.0) < std_tolerance(2.0, int(slipping.slip.sum()))
    cut = WheelOdometer(outages_s=[(10.0, 20.0)]).speeds(traj, duration_s=100.0, seed=3)
    assert not np.any((cut.t >= 10.0) & (cut.t <= 20.0)) and len(cut.t) == 5000 - 501
    np.testing.assert_array_equal(cut.speed_m_s, plain.speed_m_s[0][np.isin(plain.t, cut.t)])


def test_one_seed_drives_every_sensor_with_distinct_streams() -> None:
    # The first standardised draw of each random error, all from seed 3: a shared stream would
    # repeat a value.
    traj, seed = stationary(LAT_DEG, LON_DEG, H_M), 3
    imu = SimulatedImu(mode="ideal", seed=seed)
    imu_data = imu.generate(traj, duration_s=0.1, output_rate_hz=100.0)
    gnss = GnssReceiver(horizontal_std_m=2.0, velocity_std_m_s=0.5).fixes(traj, duration_s=1.0, seed=seed)
    markov = GnssReceiver(horizontal_std_m=0.0, correlated_horizontal_std_m=4.0,
                          correlation_time_s=10.0).fixes(traj, duration_s=1.0, seed=seed)
    noise = WheelOdometer(speed_std_m_s=0.1).speeds(traj, duration_s=0.1, seed=seed)
    scale = WheelOdometer(scale_error_std=0.01).speeds(traj, duration_s=0.1, seed=seed)
    firsts = np.array([
        (imu_data.accel_b[0, 0] - imu_data.truth.f_b[0, 0]) / imu.accel_noise_std_m_s2(100.0),
        (imu_data.gyro_b[0, 0] - imu_data.truth.w_ib_b[0, 0]) / imu.gyro_noise_std_rad_s(100.0),
        enu_from_start(gnss.lla)[0, 0] / 2.0, gnss.v_enu_m_s[0, 0] / 0.5,
        enu_from_start(markov.lla)[0, 0] / 4.0, noise.speed_m_s[0] / 0.1, scale.scale_error / 0.01])
    gaps = np.abs(firsts[:, None] - firsts[None, :])[np.triu_indices(len(firsts), 1)]
    assert np.all(gaps > 1e-6), firsts


def test_odometer_rejects_bad_parameters() -> None:
    for kwargs, match in (({"speed_std_m_s": -0.1}, "speed_std_m_s"), ({"slip_probability": -0.1}, "slip"),
                          ({"rate_hz": -1.0}, "rate_hz"), ({"scale_error": np.inf}, "scale_error")):
        with pytest.raises(ValueError, match=match):
            WheelOdometer(**kwargs)
    with pytest.raises(ValueError, match="runs"):
        WheelOdometer().speeds(stationary(), seed=1, runs=0)
