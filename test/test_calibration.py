"""Calibration states (:mod:`sins_ukf_core.calibration`) on the simulated drive: each one alone, with
an injected value the configuration does not know, is found within 3 sigma and a stated accuracy,
the calibrated run's position error is below the uncalibrated run's with the wrong value and its
covariance admits it (the truth inside 3 sigma); a state the motion does not excite stays at its
prior. The layout, the compiled step and the
figures of a run without calibration are those of before."""

from __future__ import annotations

import dataclasses
import re
from typing import NamedTuple

import numpy as np
import pytest

from sins_ukf_core import quaternion as quat
from sins_ukf_core.calibration import estimates
from sins_ukf_core.config import ConfigError, EstimatorConfig
from sins_ukf_core.constants import DEG
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.sim.aiding import GnssReceiver, WheelOdometer
from sins_ukf_core.sim.faults import start_config
from sins_ukf_core.sim.imu import SimulatedImu
from sins_ukf_core.sim.trajectory_aided import GroundVehicle
from sins_ukf_core.state import strapdown_layout

RATE_HZ = 100.0
IMU_MODE = "real"
LEVER_ARM_ACCURACY_M = np.array([0.15, 0.05])
"""The stated accuracy of the lever arm's forward and lateral components on the lever-arm drive, m:
the forward one is weakly observable (with the odometer, a forward offset of the antenna looks
like an along-track distance offset, which follows the path through the turns: it ends at
0.234 +- 0.079 m for 0.3 m after 70 s, 0.309 +- 0.073 m after 125 s), the lateral one well
(0.212 +- 0.018 m for 0.2 m)."""
CONSISTENT = 0.95
"""The least share of a calibrated run's epochs with the truth inside 3 sigma on every ENU axis
(measured: 100 % in each calibrated run, 0.3 to 93 % in the uncalibrated ones)."""
MANOEUVRES = {"specific_force_random_walk_m_s2_per_sqrt_s": 5.0,
              "angular_rate_random_walk_rad_s_per_sqrt_s": 1.0}


class Drive(NamedTuple):
    """A :func:`drive`'s outcome."""

    est: Estimator
    errors_m: np.ndarray
    times_s: np.ndarray
    inside_3_sigma: float


def drive(duration_s: float, receiver: GnssReceiver, odometer: WheelOdometer | None, velocity: bool = False,
          mounted_rpy_deg=(0.0, 0.0, 0.0), fix_late_s: float = 0.0, wheel_late_s: float = 0.0, **config):
    """The default ground-vehicle drive (10 s still, up to 15 m/s, turns of 90 deg at 25 s and back
    at 50 s, a stop from 79.5 to 90 s, up to 20 m/s by 102 s),
    real ADIS16354 readings at 100 Hz, the receiver's fixes and the odometer's speeds with the
    constraint; returns the estimator at the end, the horizontal error of base_link (m) and the
    time (s) of every 10th reading, and the share of those where the truth is inside 3 sigma on
    every ENU axis (:class:`Drive`); ``velocity``: the receiver's velocities too. ``mounted_rpy_deg``:
    the IMU's true mounting (its readings are ``C_bi^T`` times base_link's, ``C_bi`` of these
    angles, as ``imu_rotation_rpy_deg`` says it), started at the IMU axes' true attitude.
    ``fix_late_s``, ``wheel_late_s``: each fix, each wheel speed stamped that much before the
    instant it holds."""
    trajectory = GroundVehicle()
    imu_data = SimulatedImu(mode=IMU_MODE, seed=1).generate(trajectory, duration_s, output_rate_hz=RATE_HZ)
    q_bi = quat.from_rpy(*(np.asarray(mounted_rpy_deg) * DEG))
    c_bi = quat.to_dcm(q_bi)
    imu_data = dataclasses.replace(imu_data, accel_b=imu_data.accel_b @ c_bi, gyro_b=imu_data.gyro_b @ c_bi)
    q_ni = quat.multiply(quat.multiply(quat.conjugate(trajectory.q_en), imu_data.truth.q_eb[0]), q_bi)
    start = {"initial_rpy_deg": list(quat.to_rpy(q_ni) / DEG)} if np.any(mounted_rpy_deg) else {}
    est = Estimator(start_config(trajectory, imu_data, nhc_enabled=odometer is not None,
                                 **(MANOEUVRES | start | config)))
    fixes = receiver.fixes(trajectory, duration_s, seed=7)
    observations = [est.aiding.fix(t - fix_late_s, *lla, cov) for t, lla, cov in
                    zip(fixes.t, fixes.lla, fixes.covariance_enu_m2, strict=True)]
    if velocity:
        observations += [est.aiding.velocity_enu(t, v, *lla[:2], cov) for t, v, lla, cov in
                         zip(fixes.t, fixes.v_enu_m_s, fixes.lla, fixes.velocity_covariance_enu, strict=True)]
    if odometer is not None:
        wheel = odometer.speeds(trajectory, duration_s, seed=8)
        observations += [est.aiding.wheel_speed(t - wheel_late_s, v, wheel.std_m_s)
                         for t, v in zip(wheel.t, wheel.speed_m_s, strict=True)]
    observations.sort(key=lambda o: o.t)
    errors, times, inside = [], [], []
    for k, t in enumerate(imu_data.t):
        while observations and observations[0].t <= t:
            est.fuse(observations.pop(0))
        est.step(t, imu_data.accel_b[k], imu_data.gyro_b[k])
        if est.initialised and k % 10 == 0:
            solution = est.solution()
            error_n = (solution.r_e - imu_data.truth.r_e[k]) @ est.c_en
            std_n = np.sqrt(np.diag(est.c_en.T @ solution.cov_r_e @ est.c_en))
            errors.append(np.hypot(error_n[0], error_n[1]))
            times.append(t)
            inside.append(bool(np.all(np.abs(error_n) <= 3.0 * std_n)))
    return Drive(est, np.array(errors), np.array(times), float(np.mean(inside)))


def estimate(est: Estimator, name: str) -> tuple[np.ndarray, np.ndarray]:
    found = {n: (value, std) for n, value, std, _ in estimates(est.model, est.x, est.p)}
    return found[name]


# --- the layout and the configuration -------------------------------------------------------------


def test_calibration_states_follow_the_sensor_errors_and_leave_the_layout_without_them_unchanged():
    est = Estimator(EstimatorConfig(calibrate_wheel_scale_std=0.05, calibrate_gnss_lever_arm_std_m=0.5,
                                    calibrate_mounting_std_deg=3.0, calibrate_gnss_time_offset_std_s=0.2,
                                    calibrate_wheel_time_offset_std_s=0.2))
    layout, plain = est.model.layout, strapdown_layout(21, "multiplicative")
    assert layout.error["wheel_velocity.scale"] == slice(21, 22)
    assert layout.error["gnss.lever_arm_b"] == slice(22, 25)
    assert layout.error["imu.mounting"] == slice(25, 28)
    assert layout.error["gnss.time_offset"] == slice(28, 29)
    assert layout.error["wheel_velocity.time_offset"] == slice(29, 30)
    assert layout.state["wheel_velocity.scale"] == slice(22, 23)
    assert layout.state.reading == slice(plain.state.reading.start + 9, plain.state.reading.stop + 9)
    for name in ("r_e", "v_e", "q_eb", "s_a", "s_g", "b_a", "b_g"):
        assert layout.state[name] == plain.state[name] and layout.error[name] == plain.error[name]
    assert est.model.error_dim == 30 and est.step_backend == "compiled"
    assert Estimator(EstimatorConfig()).model.layout == plain


def test_calibration_needs_the_input_formulation():
    with pytest.raises(ConfigError, match="imu_role input"):
        EstimatorConfig(imu_role="measurement", filter_states=16, calibrate_wheel_scale_std=0.05)


def test_one_scale_state_per_named_wheel_source():
    est = Estimator(EstimatorConfig(calibrate_wheel_scale_std=0.05,
                                    calibrate_wheel_keys="wheel_velocity, wheel_velocity:rear"))
    assert "wheel_velocity.scale" in est.model.layout and "wheel_velocity:rear.scale" in est.model.layout
    front = est.aiding.wheel_speed(1.0, 2.0, 0.1)
    rear = est.aiding.wheel_speed(1.0, 2.0, 0.1, source="rear")
    other = est.aiding.wheel_speed(1.0, 2.0, 0.1, source="left")
    assert front.predict.keywords["scale_state"] == "wheel_velocity.scale"
    assert rear.predict.keywords["scale_state"] == "wheel_velocity:rear.scale"
    assert other.predict.keywords["scale_state"] is None


# --- the odometer's scale factor --------------------------------------------------------------------


def test_the_odometer_scale_factor_is_found_and_bounds_the_outage():
    """A 3 % odometer scale error; fixes (1.5 m) until 100 s, then 25 s on wheel and constraint
    alone: the scale state (prior 5 %) ends within 3 sigma and 0.3 % of 0.03, and the horizontal
    error at the end of the outage is below a third of the uncalibrated run's, which integrates
    the 3 % into the 25 s at up to 15 m/s."""
    receiver = GnssReceiver(outages_s=[(100.0, 130.0)])
    odometer = WheelOdometer(rate_hz=20.0, scale_error=0.03)
    calibrated, errors, times, inside = drive(125.0, receiver, odometer, calibrate_wheel_scale_std=0.05)
    _, errors_wrong, _, _ = drive(125.0, receiver, odometer)
    value, std = estimate(calibrated, "wheel_velocity.scale")
    assert abs(value[0] - 0.03) <= 3.0 * std[0] and abs(value[0] - 0.03) < 0.003, (value, std)
    assert std[0] < 0.003
    end = np.argmin(np.abs(times - 124.9))
    assert errors[end] < errors_wrong[end] / 3.0, (errors[end], errors_wrong[end])
    assert inside >= CONSISTENT, inside


def test_the_scale_factor_stays_at_its_prior_while_still():
    """The first 10 s are still: a zero speed says nothing of a scale, so its estimate and std stay."""
    odometer = WheelOdometer(rate_hz=20.0, scale_error=0.03)
    est, _, _, _ = drive(9.5, GnssReceiver(), odometer, calibrate_wheel_scale_std=0.05)
    value, std = estimate(est, "wheel_velocity.scale")
    assert abs(value[0]) < 1e-3 and std[0] == pytest.approx(0.05, rel=1e-3), (value, std)


# --- the antenna's lever arm ------------------------------------------------------------------------


def lever_arm_drive(duration_s: float, velocity: bool = False, injected=(0.3, 0.2, 0.0), **config):
    """Fixes of 5 cm (RTK-like) at 5 Hz of an antenna ``injected`` (m, base_link axes) off the
    configured lever arm, wheel speeds and the constraint (:func:`drive`)."""
    configured = np.array([0.5, 0.0, 1.0])
    receiver = GnssReceiver(rate_hz=5.0, horizontal_std_m=0.05, vertical_std_m=0.1, velocity_std_m_s=0.02,
                            lever_arm_b_m=tuple(configured + np.asarray(injected)))
    return drive(duration_s, receiver, WheelOdometer(rate_hz=20.0), velocity,
                 gnss_lever_arm_m=list(configured), **config)


def test_the_lever_arm_error_is_found_through_the_turns():
    """The antenna 0.3 m further forward and 0.2 m further left than configured; 70 s with two
    turns of 90 deg: the horizontal components of the lever-arm state (prior 0.5 m) end within
    3 sigma and LEVER_ARM_ACCURACY_M of the injected error, and base_link's horizontal RMSE after
    the first turn is below half the uncalibrated run's (which carries the 0.3 m into the
    position). The vertical component, which a level drive never separates from the height,
    keeps most of its prior std."""
    injected = np.array([0.3, 0.2, 0.0])
    calibrated, errors, times, inside = lever_arm_drive(70.0, calibrate_gnss_lever_arm_std_m=0.5)
    _, errors_wrong, _, _ = lever_arm_drive(70.0)
    value, std = estimate(calibrated, "gnss.lever_arm_b")
    miss = np.abs(value - injected)
    assert np.all(miss[:2] <= 3.0 * std[:2]) and np.all(miss[:2] < LEVER_ARM_ACCURACY_M), (value, std)
    assert std[2] > 0.6 * 0.5 and miss[2] <= 3.0 * std[2], (value, std)
    after = times > 35.0
    rmse, rmse_wrong = (float(np.sqrt(np.mean(e[after] ** 2))) for e in (errors, errors_wrong))
    assert rmse < 0.5 * rmse_wrong, (rmse, rmse_wrong)
    assert inside >= CONSISTENT, inside


def test_gnss_velocity_at_rest_leaves_the_vertical_lever_arm_at_its_prior():
    """10 s still with 0.02 m/s GNSS velocities beside the fixes, the lever arm right: the rate in
    ``w x dl`` is the gyro's noise, and the vertical component (unobservable without a roll or
    pitch rate) stays near zero with most of its prior std (taking ``w x dl`` with the raw rate
    drove it to -0.69 m, std 0.21 m: the fit of the noise shortening the 1 m vertical lever arm)."""
    est, _, _, _ = lever_arm_drive(9.9, velocity=True, injected=(0.0, 0.0, 0.0),
                                calibrate_gnss_lever_arm_std_m=0.5)
    value, std = estimate(est, "gnss.lever_arm_b")
    assert abs(value[2]) < 0.2 and std[2] > 0.6 * 0.5, (value, std)


def test_the_gnss_velocity_takes_the_mean_rate_and_its_noise_through_the_lever_arm():
    """With ``gnss_velocity_rate_window_s``, ``w x l`` takes ``w`` from the mean of the readings of
    the window before the velocity's stamp, and ``R`` gains that mean's noise through the whole
    lever arm. Checked against numbers made apart from the code: the mean of the readings fed, and
    ``J diag(var / N) J^T`` with ``J`` the prediction's finite-difference Jacobian in the mean rate
    (the noise enters the prediction as the rate does)."""
    config = EstimatorConfig(calibrate_gnss_lever_arm_std_m=0.5, gnss_lever_arm_m=[0.5, 0.0, 1.0],
                             gnss_velocity_rate_window_s=0.2, gyro_noise_std_rad_s=0.01)
    est = Estimator(config)
    still = np.array([0.0, 0.0, 9.81])
    est.initialize(0.0, np.array([6378137.0, 0.0, 0.0]), np.zeros(3), quat.from_rpy(0.1, -0.2, 0.7), still,
                   np.zeros(3))
    est.x[est.model.layout.state["gnss.lever_arm_b"]] = (0.3, -0.2, 0.1)
    rates = np.random.default_rng(3).normal(0.0, 0.3, (40, 3))
    for k, w in enumerate(rates, start=1):
        est.step(0.01 * k, still, w)
    obs = est.aiding.velocity_enu(0.4, np.zeros(3), 0.0, 0.0, 0.01 * np.eye(3))
    mean, variance = est.timeline.mean_gyro(0.4, 0.2)
    # (0.2, 0.4): 19, not the reading at the stamp (a pending or re-run update runs before it)
    np.testing.assert_allclose(mean, rates[-20:-1].mean(axis=0), rtol=0, atol=1e-15)
    np.testing.assert_allclose(variance, np.full(3, 0.01**2 / 19), rtol=1e-12)
    rows = est.x[None, :]
    predict = obs.predict_at(est.model, est.x, est.p)
    assert predict.keywords["mean"][0] is not None
    jac = np.empty((3, 3))
    for j in range(3):
        step = np.zeros(3)
        step[j] = 1e-6
        ahead, behind = (obs.predict(est.model, rows, mean=(mean + s, variance))[0]
                         for s in (step, -step))
        jac[:, j] = (ahead - behind) / 2e-6
    np.testing.assert_allclose(obs.noise_at(est.model, est.x, est.p), jac @ np.diag(variance) @ jac.T,
                               rtol=1e-6, atol=1e-14)
    assert obs.noise_at(est.model, est.x, est.p).trace() > 0.5 * 1.0 * 0.01**2 / 19  # |l| > 1 m


def _mean_rate_estimator() -> tuple[Estimator, np.ndarray]:
    """A started estimator with a 0.2 s mean-rate window, a 1 rad/s gyro range (readings at it
    saturate) and 0.01 rad/s gyro noise; and the still specific force it starts at, m/s^2."""
    config = EstimatorConfig(gnss_lever_arm_m=[0.5, 0.0, 1.0], gnss_velocity_rate_window_s=0.2,
                             gyro_noise_std_rad_s=0.01, gyro_range_rad_s=1.0)
    est = Estimator(config)
    still = np.array([0.0, 0.0, 9.81])
    est.initialize(0.0, np.array([6378137.0, 0.0, 0.0]), np.zeros(3), quat.from_rpy(0.1, -0.2, 0.7), still,
                   np.zeros(3))
    return est, still


def test_the_mean_rate_leaves_out_a_saturated_reading():
    """``saturation_policy`` hold: a clipped gyro reading is not used by the step (it predicts with
    the last good one), so the mean rate leaves it out too rather than average a clipped value
    in with its noise as if it were an honest reading."""
    est, still = _mean_rate_estimator()
    rates = np.random.default_rng(3).normal(0.0, 0.2, (40, 3)).clip(-0.9, 0.9)
    rates[30] = (1.0, 0.0, 0.0)  # at the range: saturated
    for k, w in enumerate(rates, start=1):
        est.step(0.01 * k, still, w)
    assert est.counters["saturated"] == 1
    mean, variance = est.timeline.mean_gyro(0.4, 0.2)
    kept = np.delete(rates[-20:-1], 30 - 20, axis=0)  # (0.2, 0.4) but the clipped one: 18
    np.testing.assert_allclose(mean, kept.mean(axis=0), rtol=0, atol=1e-15)
    np.testing.assert_allclose(variance, np.full(3, 0.01**2 / 18), rtol=1e-12)


def test_the_mean_rate_found_by_bisection_is_the_scan_of_the_window():
    """``Timeline.mean_gyro`` finds its window by bisection on the stamps and keeps its last answer:
    the same arrays as the scan of every kept step it replaced (written out here), bit for bit, for
    windows at, between and beyond the readings' stamps, one with a saturated (unused) reading,
    and again after a replay took steps off and recorded them anew with other readings (the kept
    answer must not outlive the steps it was for)."""
    est, still = _mean_rate_estimator()
    rates = np.random.default_rng(5).normal(0.0, 0.2, (60, 3)).clip(-0.9, 0.9)
    rates[35] = (1.0, 0.0, 0.0)  # saturated: not used by the step, nor by the mean

    def scanned(t, window_s):
        readings = [(s.y, s.r) for s in est.timeline.steps if t - window_s < s.t < t and s.use_reading]
        if not readings:
            return None
        variance = np.sum([np.diagonal(r, 0, -2, -1)[..., 3:] for _, r in readings], axis=0)
        return np.mean([y[..., 3:] for y, _ in readings], axis=0), variance / len(readings) ** 2

    def check(t, window_s):
        for _ in range(2):  # the second call is the kept answer
            got, want = est.timeline.mean_gyro(t, window_s), scanned(t, window_s)
            assert (got is None) == (want is None), (t, window_s)
            if want is not None:
                assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1]), (t, window_s)

    for k, w in enumerate(rates, start=1):
        est.step(0.01 * k, still, w)
    assert est.counters["saturated"] == 1
    for t, window_s in ((0.4, 0.2), (0.405, 0.2), (0.4, 0.0101), (0.6, 0.05), (0.6001, 1.0), (0.011, 0.01),
                        (0.01, 0.005), (5.0, 0.2), (0.37, 0.03)):
        check(t, window_s)
    before = est.timeline.mean_gyro(0.6, 0.1)
    # A late fix: the steps from 0.55 on are run again, recorded anew
    fix = est.aiding.fix(0.555, 0.0, 0.0, 0.0, np.eye(3))
    assert est.fuse(fix).status in ("applied", "gated", "recovered")
    check(0.6, 0.1)
    # The same stamps with other readings in place of the last steps (popped and recorded anew, as
    # a replay does): the kept answer is not reused
    timeline = est.timeline
    redo = [timeline.steps.pop() for _ in range(10)][::-1]
    for step in redo:
        y = step.y.copy()
        y[3:] = -y[3:]
        timeline.record(step.t_start, step.x, step.p, step.t, y, step.r, step.use_reading, step.aids,
                        step.gate, step.gravity, 10.0)
    check(0.6, 0.1)
    assert np.array_equal(timeline.mean_gyro(0.6, 0.1)[0], -before[0])


def test_the_kept_mean_rate_is_not_reused_for_new_steps_at_freed_addresses():
    """The kept answer is for the window's end steps as objects, held by the cache (``is``, not
    ``id()``): steps freed and replaced by new ones of other readings, which CPython may place at
    the freed steps' addresses (here it does, for most of them), are never taken for the old ones.
    Each of the last ten steps, newest first, is popped and dropped before its replacement, with
    the opposite gyro reading, is recorded; the rotations put each back in its place. A cache keyed
    on the steps' ``id()`` without holding them fails this (tried: on CPython 3.11 all ten
    replacements took their old steps' addresses and the old mean came back)."""
    est, still = _mean_rate_estimator()
    for k, w in enumerate(np.random.default_rng(5).normal(0.0, 0.2, (60, 3)).clip(-0.9, 0.9), start=1):
        est.step(0.01 * k, still, w)
    timeline = est.timeline
    before = timeline.mean_gyro(0.6, 0.1)
    for _ in range(10):
        fields = list(timeline.steps.pop())
        fields[4] = np.concatenate((fields[4][:3], -fields[4][3:]))
        timeline.record(*fields, history_s=10.0)
        timeline.steps.rotate(1)  # the new step to the front: the next pop takes the one before it
    timeline.steps.rotate(-10)
    assert [step.t for step in timeline.steps] == pytest.approx(0.01 * np.arange(1, 61))
    assert np.array_equal(timeline.mean_gyro(0.6, 0.1)[0], -before[0])


def test_the_mean_rate_makes_the_lever_arm_with_gnss_velocity_consistent():
    """The lever-arm drive with 0.02 m/s GNSS velocities beside the fixes, the lever arm configured
    right: with the last reading in ``w x dl`` the truth is inside 3 sigma at 26 % of epochs (the
    forward component -0.140 +- 0.052 m: the gyro noise fitted as a lever arm); with the mean over
    1 s (100 readings) at 100 % (-0.089 +- 0.056 m). Not yet with an error to find: for 0.3 m forward
    and 0.2 m left the forward component ends at 0.143 +- 0.056 m and the truth is inside 3 sigma at
    83 % (docs/calibration.md)."""
    last = lever_arm_drive(70.0, velocity=True, injected=(0.0, 0.0, 0.0), calibrate_gnss_lever_arm_std_m=0.5)
    mean = lever_arm_drive(70.0, velocity=True, injected=(0.0, 0.0, 0.0), calibrate_gnss_lever_arm_std_m=0.5,
                           gnss_velocity_rate_window_s=1.0)
    value, std = estimate(mean.est, "gnss.lever_arm_b")
    assert mean.inside_3_sigma >= CONSISTENT and last.inside_3_sigma < 0.5, (mean.inside_3_sigma,
                                                                              last.inside_3_sigma)
    assert np.all(np.abs(value[:2]) <= 3.0 * std[:2]), (value, std)


# --- the mounting misalignment ---------------------------------------------------------------------


def test_the_mounting_misalignment_is_found_by_the_constraint_and_the_wheel():
    """The IMU mounted 2 / 1 / 3 deg (roll, pitch, yaw) off base_link, configured as aligned; fixes
    until 100 s, then 25 s of wheel and constraint alone: pitch and yaw of the mounting state
    (prior 3 deg) end within 3 sigma and 0.3 deg of the injected angles (the constraint's vertical
    and lateral zeros see them at speed); the roll, which no forward motion of a level car turns
    into a measured component, stays within 3 sigma of its prior's zero with most of its std;
    the error at the end of the outage is below 0.8 of the uncalibrated run's (measured: 6.2 m
    against 10.2 m, 5.2 m for an aligned IMU)."""
    receiver = GnssReceiver(outages_s=[(100.0, 130.0)])
    injected_deg = np.array([2.0, 1.0, 3.0])
    runs = {cal: drive(125.0, receiver, WheelOdometer(rate_hz=20.0), mounted_rpy_deg=injected_deg,
                       calibrate_mounting_std_deg=cal) for cal in (3.0, 0.0)}
    value, std = (a / DEG for a in estimate(runs[3.0][0], "imu.mounting"))
    miss = np.abs(value - injected_deg)
    assert np.all(miss <= 3.0 * std) and np.all(miss[1:] < 0.3), (value, std)
    assert std[0] > 0.8 * 3.0, (value, std)
    (_, errors, times, inside), (_, errors_wrong, _, _) = runs[3.0], runs[0.0]
    end = np.argmin(np.abs(times - 124.9))
    assert errors[end] < 0.8 * errors_wrong[end], (errors[end], errors_wrong[end])
    assert inside >= CONSISTENT, inside


def test_the_mounting_roll_stays_at_its_prior_on_a_straight_drive():
    """10 s still and 14 s accelerating straight ahead (the first turn starts at 25 s) with an
    aligned IMU: the roll misalignment stays within a tenth of its prior std (3 deg) of zero and
    keeps 95 % of that std (measured: -0.22 +- 2.93 deg), while the yaw, seen by the constraint
    at speed, is known better already (0.66 deg)."""
    est, _, _, _ = drive(24.0, GnssReceiver(), WheelOdometer(rate_hz=20.0), calibrate_mounting_std_deg=3.0)
    value, std = (a / DEG for a in estimate(est, "imu.mounting"))
    assert abs(value[0]) < 0.3 and std[0] > 0.95 * 3.0, (value, std)
    assert std[2] < 0.5 * 3.0, (value, std)


# --- the GNSS time offset --------------------------------------------------------------------------


def test_the_gnss_time_offset_is_found_while_driving():
    """Every fix stamped 80 ms before the instant it holds (0.5 m fixes at 1 Hz, wheel speed and
    the constraint), 70 s: the time offset state (prior 200 ms) ends within 3 sigma and 20 ms of
    80 ms, and base_link's horizontal RMSE while driving is below half the uncalibrated run's
    (measured: 77 +- 11 ms; 0.41 m against 1.28 m, the 80 ms at up to 15 m/s)."""
    receiver = GnssReceiver(horizontal_std_m=0.5, vertical_std_m=1.0)
    runs = {cal: drive(70.0, receiver, WheelOdometer(rate_hz=20.0), fix_late_s=0.08,
                       calibrate_gnss_time_offset_std_s=cal) for cal in (0.2, 0.0)}
    value, std = estimate(runs[0.2][0], "gnss.time_offset")
    miss = abs(value[0] - 0.08)
    assert miss <= 3.0 * std[0] and miss < 0.02, (value, std)
    (_, errors, times, inside), (_, errors_wrong, _, _) = runs[0.2], runs[0.0]
    moving = times > 30.0
    rmse, rmse_wrong = (float(np.sqrt(np.mean(e[moving] ** 2))) for e in (errors, errors_wrong))
    assert rmse < 0.5 * rmse_wrong, (rmse, rmse_wrong)
    assert inside >= CONSISTENT, inside


def test_the_time_offset_stays_at_its_prior_while_still():
    """The first 9.5 s are still, fixes alone: an offset moves no fix of a still antenna, so the
    state keeps its zero and its prior std (read through the velocity estimate's noise, as the
    sigma points would without the freeze at rest, it went to -135 +- 175 ms)."""
    est, _, _, _ = drive(9.5, GnssReceiver(horizontal_std_m=0.5, vertical_std_m=1.0), None, fix_late_s=0.08,
                      calibrate_gnss_time_offset_std_s=0.2)
    value, std = estimate(est, "gnss.time_offset")
    assert abs(value[0]) < 0.01 and std[0] > 0.99 * 0.2, (value, std)


def test_the_wheel_time_offset_is_found_in_the_speed_changes():
    """Every wheel speed stamped 80 ms before the instant it holds; fixes (1.5 m, 1 Hz) but for
    88 to 103 s, the acceleration from the stop to 20 m/s, which the wheel and the constraint
    carry alone: the wheel's time offset state (prior 200 ms) ends within 3 sigma and 20 ms of
    80 ms, and the horizontal error at the end of the outage is below 0.7 of the uncalibrated
    run's (measured: 69 +- 7 ms; 0.68 m against 1.21 m: 80 ms of a 2 m/s^2 acceleration)."""
    receiver = GnssReceiver(outages_s=[(88.0, 103.0)])
    runs = {cal: drive(103.0, receiver, WheelOdometer(rate_hz=20.0), wheel_late_s=0.08,
                       calibrate_wheel_time_offset_std_s=cal) for cal in (0.2, 0.0)}
    value, std = estimate(runs[0.2][0], "wheel_velocity.time_offset")
    miss = abs(value[0] - 0.08)
    assert miss <= 3.0 * std[0] and miss < 0.02, (value, std)
    (_, errors, times, inside), (_, errors_wrong, _, _) = runs[0.2], runs[0.0]
    end = np.argmin(np.abs(times - 102.9))
    assert errors[end] < 0.7 * errors_wrong[end], (errors[end], errors_wrong[end])
    assert inside >= CONSISTENT, inside


def test_the_wheel_time_offset_stays_at_its_prior_while_still():
    """9.5 s still with wheel speeds stamped 80 ms early: a still wheel reads zero whenever it is
    stamped, so the state keeps its zero and its prior std."""
    est, _, _, _ = drive(9.5, GnssReceiver(), WheelOdometer(rate_hz=20.0), wheel_late_s=0.08,
                      calibrate_wheel_time_offset_std_s=0.2)
    value, std = estimate(est, "wheel_velocity.time_offset")
    assert abs(value[0]) < 0.01 and std[0] > 0.99 * 0.2, (value, std)


def test_a_restart_after_a_gap_keeps_the_calibration_with_its_prior_std():
    """A gap past ``max_gap_s`` restarts the filter at its last position: the calibration states keep
    their values (as the sensor errors do) and take their prior stds again."""
    est = Estimator(EstimatorConfig(calibrate_wheel_scale_std=0.05, calibrate_gnss_lever_arm_std_m=0.5,
                                    max_gap_s=1.0, clock_jump_s=10.0))
    still = np.array([0.0, 0.0, 9.81])
    est.initialize(0.0, np.array([6378137.0, 0.0, 0.0]), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]),
                   still, np.zeros(3))
    layout = est.model.layout
    est.x[layout.state["wheel_velocity.scale"]] = 0.03
    est.x[layout.state["gnss.lever_arm_b"]] = (0.3, 0.2, 0.1)
    est.p[layout.error.calibration, layout.error.calibration] *= 0.01
    est.step(0.01, still, np.zeros(3))
    assert est.step(2.01, still, np.zeros(3)).status != "rejected"
    assert est.counters["reinitialised"] == 1
    found = {name: (value, std) for name, value, std, _ in estimates(est.model, est.x, est.p)}
    np.testing.assert_allclose(found["wheel_velocity.scale"][0], [0.03])
    np.testing.assert_allclose(found["gnss.lever_arm_b"][0], [0.3, 0.2, 0.1])
    np.testing.assert_allclose(found["wheel_velocity.scale"][1], [0.05])
    np.testing.assert_allclose(found["gnss.lever_arm_b"][1], [0.5, 0.5, 0.5])


# --- where the estimates are reported -----------------------------------------------------------------


def test_the_summary_and_the_diagnostics_report_each_estimate_with_its_sigma(tmp_path):
    """A still bag through ``process_bag`` with every state on: the summary prints each state's
    estimate and sigma (at rest nothing moves them: zero, with their priors), and the
    node's diagnostics show the same; without calibration neither has a calibration line."""
    from bag_helpers import BAG_PARAMS, PARAMS_FILTER, static_bag

    from sins_ukf_ros.bags.process import process
    from sins_ukf_ros.diagnostics import DiagnosticsReport
    from sins_ukf_ros.params import NodeOptions
    from sins_ukf_ros.runner import EstimatorRunner

    params = tmp_path / "estimator.yaml"
    params.write_text(BAG_PARAMS.format(imu_role="input", filter_states=21)
                      + "    calibrate_wheel_scale_std: 0.05\n"
                      "    calibrate_gnss_lever_arm_std_m: 0.5\n    calibrate_mounting_std_deg: 3.0\n"
                      "    calibrate_gnss_time_offset_std_s: 0.2\n"
                      "    calibrate_wheel_time_offset_std_s: 0.1\n")
    text = process(static_bag(tmp_path, "mcap", 60), "/imu/data", params, tmp_path / "out", quiet=True).text()
    zero = r"[+-]0\.000"  # the rounding of the propagation may leave -1e-12
    assert re.search(rf"\ncalibrated: wheel_velocity\.scale {zero} \+- 5\.000 %\n", text), text
    lever = rf"\[{zero}, {zero}, {zero}\] \+- \[0\.500, 0\.500, 0\.500\] m"
    assert re.search(rf"\ncalibrated: gnss\.lever_arm_b {lever}\n", text), text
    mounting = rf"\[{zero}, {zero}, {zero}\] \+- \[3\.000, 3\.000, 3\.000\] deg"
    assert re.search(rf"\ncalibrated: imu\.mounting {mounting}\n", text), text
    assert re.search(r"\ncalibrated: gnss\.time_offset [+-]0\.0 \+- 200\.0 ms\n", text), text
    assert re.search(r"\ncalibrated: wheel_velocity\.time_offset [+-]0\.0 \+- 100\.0 ms\n", text), text
    plain = tmp_path / "plain.yaml"
    plain.write_text(BAG_PARAMS.format(**PARAMS_FILTER))
    assert "calibrated:" not in process(static_bag(tmp_path, "mcap", 60, name="plain"), "/imu/data", plain,
                                        tmp_path / "plain_out", quiet=True).text()

    config = EstimatorConfig(calibrate_wheel_scale_std=0.05, calibrate_gnss_lever_arm_std_m=0.5)
    runner = EstimatorRunner(config, NodeOptions())
    assert not [key for key, _ in DiagnosticsReport(runner).report()[2] if key.startswith("calibration")]
    runner.estimator.initialize(0.0, np.array([6378137.0, 0.0, 0.0]), np.zeros(3), np.array([1.0, 0, 0, 0]),
                                np.array([0.0, 0.0, 9.8]), np.zeros(3))
    values = dict(DiagnosticsReport(runner).report()[2])
    assert values["calibration: wheel_velocity.scale"] == "+0.000 +- 5.000 %"
    assert values["calibration: gnss.lever_arm_b"] == "[+0.000, +0.000, +0.000] +- [0.500, 0.500, 0.500] m"
