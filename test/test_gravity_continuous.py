"""Gravity as a continuous tilt reference (issue 24, items 2-3): the adaptive noise, the auto rule,
and the filter on simulated handheld motion (tilt bounded in motion, the sigma covering the error)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.constants import DEG, STANDARD_GRAVITY_M_S2
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.measurements.gravity import ContinuousGravity, gravity_continuous
from sins_ukf_core.sim.imu import SimulatedImu
from sins_ukf_core.sim.trajectory_handheld import Handheld

RATE_HZ = 100.0
G = STANDARD_GRAVITY_M_S2


def _variance(accel_b, gyro_b, readings=40, interval_s=0.02, memory_s=0.2, speed_m_s=0.3, floor=0.05):
    """The variance of the last update of a weighting fed the same reading ``readings`` times."""
    weighting = ContinuousGravity(interval_s, memory_s, speed_m_s, floor)
    out = None
    for k in range(readings):
        due = weighting.update(k / RATE_HZ, np.asarray(accel_b, float), np.asarray(gyro_b, float))
        out = due if due is not None else out
    return out


def test_the_noise_grows_with_the_specific_force_off_g_and_with_the_rate():
    """A constant noise fails this: at rest the update is sure (the floor times memory / interval,
    nothing else: the readings are exact), off g by 2 m/s^2 it adds (2 m/s^2)^2 times the same
    factor, turning at 2 rad/s it adds (0.3 m/s * 2 rad/s)^2 times it."""
    factor = 0.2 / 0.02
    mean, rest = _variance([0.0, 0.0, G], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(mean, [0.0, 0.0, G])
    assert rest == pytest.approx(0.05**2 * factor, rel=1e-9)
    _, heavy = _variance([0.0, 0.0, G + 2.0], [0.0, 0.0, 0.0])
    assert heavy == pytest.approx((0.05**2 + 2.0**2) * factor, rel=1e-9)
    _, turning = _variance([0.0, 0.0, G], [0.0, 0.0, 2.0])
    assert turning - rest > 0.9 * (0.3 * 2.0) ** 2 * factor


def test_the_noise_is_held_after_the_motion_and_decays_with_the_memory():
    """A jolt of 3 m/s^2 at one reading still weighs 0.5 s later, by exp(-0.5 / 0.2) of its size."""
    weighting = ContinuousGravity(0.02, 0.2, 0.3, 0.05)
    last = None
    for k in range(60):
        f_b = [0.0, 0.0, G + (3.0 if k == 10 else 0.0)]
        due = weighting.update(k / RATE_HZ, np.array(f_b), np.zeros(3))
        last = due if due is not None else last
    # The jolt's interval ended at reading 10 (t = 0.10 s) and the last update is at 0.58 s.
    held = (last[1] / 10.0 - 0.05**2)
    assert held == pytest.approx((3.0 / 2.0) ** 2 * np.exp(-0.48 / 0.2), rel=0.05)


def test_the_mean_of_a_turning_device_is_taken_in_its_newest_axes():
    """Gravity seen by a device turning at 2 rad/s about x (``d f_b / dt = -w x f_b``): the readings'
    plain mean over an interval of 10 lags the newest by 5 deg, the turned mean by under 0.1 deg."""
    weighting = ContinuousGravity(0.1, 0.2, 0.3, 0.05)
    updates = []
    readings = []
    for k in range(11):
        angle = 2.0 * k / RATE_HZ
        readings.append(G * np.array([0.0, np.sin(angle), np.cos(angle)]))
        due = weighting.update(k / RATE_HZ, readings[-1], np.array([2.0, 0.0, 0.0]))
        if due is not None:
            updates.append((k, due[0]))
    (first, _), (last, mean) = updates
    assert (first, last) == (0, 10)
    newest = readings[-1] / G

    def angle_deg(v):
        return np.degrees(np.arccos(min(1.0, v @ newest / np.linalg.norm(v))))

    assert angle_deg(np.mean(readings[1:], axis=0)) > 4.0
    assert angle_deg(mean) < 0.1



def test_one_filter_sums_its_readings_as_a_batch_does_bit_for_bit():
    """One filter's readings go into the interval's sums as Python floats (``_add_one``), a batch's as
    numpy arrays: the same IEEE operations in the same order, so every update's mean and variance
    are the same bits. The readings turn fast, vary in size, and stop for a gap longer than the
    memory (a reset); the second filter of the batch reads other values, which must not leak."""
    rng = np.random.default_rng(7)
    one = ContinuousGravity(0.02, 0.2, 0.3, 0.05)
    batch = ContinuousGravity(0.02, 0.2, 0.3, 0.05)
    stamps = np.concatenate((np.arange(300) / 285.7, 2.0 + np.arange(300) / 285.7))
    updates = 0
    for t in stamps:
        f_b = rng.normal(0.0, 3.0, 3) + [0.0, 0.0, G]
        w_b = rng.normal(0.0, 2.0, 3)
        single = one.update(t, f_b, w_b)
        both = batch.update(t, np.stack((f_b, 2.0 * f_b[::-1])), np.stack((w_b, -w_b)))
        assert (single is None) == (both is None)
        if single is not None:
            updates += 1
            for got, wanted in zip(single, both, strict=True):
                assert np.array_equal(got, wanted[0]), (t, got, wanted[0])
    assert updates > 40
LEVELLING = {"init_mode": "static_levelling", "levelling_samples": 10}


def test_auto_is_on_for_a_self_levelled_start_without_absolute_aiding_and_off_otherwise():
    assert Estimator(EstimatorConfig(**LEVELLING)).self_aiding.continuous is not None
    for aided in ({"init_position": "first_fix"}, {"datum": "first_fix"}, {"heading_from_course": True},
                  {"nhc_enabled": True}, {"init_mode": "explicit"},
                  {"imu_role": "measurement", "filter_states": 28}):
        assert Estimator(EstimatorConfig(**LEVELLING | aided)).self_aiding.continuous is None, aided
    never = EstimatorConfig(**LEVELLING, gravity_continuous_mode="never")
    assert Estimator(never).self_aiding.continuous is None
    assert Estimator(EstimatorConfig(nhc_enabled=True, gravity_continuous_mode="always")
                     ).self_aiding.continuous is not None


def test_auto_stops_at_the_first_gnss_fix_and_always_does_not():
    """Updates are made at the still IMU until a fix comes; none after it, with auto."""
    counts = {}
    for mode in ("auto", "always"):
        est = Estimator(EstimatorConfig(**LEVELLING, gravity_continuous_mode=mode))
        level = np.array([0.0, 0.0, G])
        for k in range(50):
            est.step(k / RATE_HZ, level, np.zeros(3))
        before = est.aiding_counters["gravity_continuous"]["applied"]
        est.fuse(est.aiding.fix(49 / RATE_HZ, 55.0 * DEG, 37.0 * DEG, 200.0, np.eye(3)))
        for k in range(50, 100):
            est.step(k / RATE_HZ, level, np.zeros(3))
        counts[mode] = before, est.aiding_counters["gravity_continuous"]["applied"]
    assert counts["auto"][0] >= 20 and counts["auto"][1] == counts["auto"][0]
    assert counts["always"][1] >= counts["always"][0] + 20


def _handheld_run(mode: str, seed: int = 3, duration_s: float = 30.0) -> dict[str, np.ndarray]:
    """Tilt and heading errors and sigmas (deg) every 5th reading after levelling, and the moving flag."""
    trajectory = Handheld(duration_s=duration_s, initial_rest_s=5.0, burst_s=8.0, pause_s=2.0)
    imu = SimulatedImu(mode="real", seed=seed).generate(trajectory, output_rate_hz=RATE_HZ)
    config = EstimatorConfig(init_mode="static_levelling", levelling_samples=400, initial_latitude_deg=52.5,
                             initial_longitude_deg=13.3, initial_height_m=50.0,
                             initial_rpy_deg=[0.0, 0.0, 30.0],
                             accel_noise_std_m_s2=imu.accel_noise_std_m_s2,
                             gyro_noise_std_rad_s=imu.gyro_noise_std_rad_s, gravity_continuous_mode=mode)
    est = Estimator(config)
    out = {key: [] for key in ("tilt", "tilt_sigma", "heading", "heading_sigma", "moving")}
    for k in range(len(imu.t)):
        est.step(imu.t[k], imu.accel_b[k], imu.gyro_b[k])
        if not est.initialised or k % 5:
            continue
        sol = est.solution()
        # The rotation error in ENU axes: e = q_nb_est q_nb_true^-1.
        q_nb_true = quat.multiply(quat.conjugate(est.q_en), imu.truth.q_eb[k])
        e = quat.canonical(quat.multiply(sol.q_nb, quat.conjugate(q_nb_true)))
        theta = sol.cov_pose_n[3:, 3:]
        out["tilt"].append(2.0 * np.arccos(min(1.0, np.hypot(e[0], e[3]))) / DEG)
        out["heading"].append(2.0 * np.arctan(abs(e[3] / e[0])) / DEG)
        out["tilt_sigma"].append(np.sqrt(theta[0, 0] + theta[1, 1]) / DEG)
        out["heading_sigma"].append(np.sqrt(theta[2, 2]) / DEG)
        out["moving"].append(bool(trajectory.moving(imu.t[k])[0]))
    return {key: np.array(value) for key, value in out.items()}


def test_the_handheld_trajectory_moves_and_pauses():
    trajectory = Handheld(duration_s=30.0, initial_rest_s=5.0)
    t = np.arange(0.0, 30.0, 0.01)
    truth = trajectory.truth(t)
    moving = trajectory.moving(t)
    # Off the site's gravity (the reading at rest, t = 0: normal gravity at 52.5 deg, not 9.80665).
    off_g = np.abs(np.linalg.norm(truth.f_b, axis=1) - np.linalg.norm(truth.f_b[0]))
    rate = np.linalg.norm(truth.w_eb_b, axis=1)
    assert 2.0 < off_g[moving].max() < 10.0 and 1.0 < rate[moving].max() < 5.0
    assert off_g[~moving].max() < 1e-6 and rate[~moving].max() < 1e-9
    # Exact kinematics: the attitude's change over a reading is the body rate's.
    q = truth.q_eb
    turn = quat.log(quat.multiply(quat.conjugate(q[:-1]), q[1:]))
    mid_rate = 0.5 * (truth.w_eb_b[:-1] + truth.w_eb_b[1:])
    assert np.abs(turn / 0.01 - mid_rate).max() < 2e-3 * max(1.0, rate.max())


def test_continuous_gravity_bounds_the_tilt_in_motion_and_its_sigma_covers_the_error():
    """Handheld motion (accelerations to 7 m/s^2, rates to 3.6 rad/s) on a simulated ADIS16354: the
    tilt stays within 2 deg in motion (measured 1.4; unaided it drifts to 3.1 deg in 30 s), and the
    reported tilt and heading sigma cover the error on >= 95 % of epochs (3 sigma; measured 100 %)."""
    aided, unaided = _handheld_run("always"), _handheld_run("never")
    moving = aided["moving"]
    assert moving.mean() > 0.5
    assert aided["tilt"][moving].max() < 2.0
    assert unaided["tilt"].max() > 2.5
    assert np.sqrt(np.mean(aided["tilt"] ** 2)) < 0.5 * np.sqrt(np.mean(unaided["tilt"] ** 2))
    assert np.mean(aided["tilt"] <= 3.0 * aided["tilt_sigma"]) >= 0.95
    assert np.mean(aided["heading"] <= 3.0 * aided["heading_sigma"]) >= 0.95
    # Not by a useless sigma: the tilt's stays near its error's size.
    assert np.median(aided["tilt_sigma"]) < 3.0 * np.sqrt(np.mean(aided["tilt"] ** 2))


def _level_estimator() -> Estimator:
    """An estimator started level at rest (explicit start, no continuous gravity of its own)."""
    est = Estimator(EstimatorConfig(init_mode="explicit", gravity_continuous_mode="never"))
    est.step(0.0, np.array([0.0, 0.0, G]), np.zeros(3))
    return est


def _fused_tilted(est: Estimator, x0: np.ndarray, p: np.ndarray, without: str | None) -> None:
    """``est`` set to ``(x0, p)`` and given a gravity update of a reading tilted 1 deg about x
    (std 0.01 m/s^2), its observation's field ``without`` (``projection_at``, ``consider_at``)
    taken away, or none; applied."""
    est.x, est.p = x0.copy(), p.copy()
    obs = gravity_continuous(est.t, G * np.array([0.0, np.sin(DEG), np.cos(DEG)]), 0.01)
    if without is not None:
        obs = dataclasses.replace(obs, **{without: None})
    assert est.fuse(obs).status == "applied"


def test_a_gravity_update_moves_the_tilt_and_not_the_heading_or_the_vertical_gyro_bias():
    """With the heading correlated to the roll (as rotations under a gyro-bias prior make it), a
    reading tilted by 1 deg turns the roll and, through the full gain, the heading and the z gyro
    bias too; the projected update leaves both where they were."""
    est = _level_estimator()
    error = est.model.layout.error
    roll_e, yaw_e = error.q_eb.start, error.q_eb.start + 2
    bias_z = error.b_g.start + 2
    p = est.p.copy()
    p[roll_e, yaw_e] = p[yaw_e, roll_e] = 0.9 * np.sqrt(p[roll_e, roll_e] * p[yaw_e, yaw_e])
    p[bias_z, roll_e] = p[roll_e, bias_z] = 0.5 * np.sqrt(p[bias_z, bias_z] * p[roll_e, roll_e])
    x0, moved = est.x.copy(), {}
    for projected in (True, False):
        _fused_tilted(est, x0, p, None if projected else "projection_at")
        rpy = quat.to_rpy(est.solution().q_nb)
        moved[projected] = rpy, est.x[est.model.layout.state.b_g][2]
    rpy0 = quat.to_rpy(quat.multiply(quat.conjugate(est.q_en), x0[est.model.layout.state.q_eb]))
    (rpy_p, bias_p), (rpy_f, bias_f) = moved[True], moved[False]
    assert abs(rpy_p[0] - rpy0[0]) > 0.5 * DEG and abs(rpy_f[0] - rpy0[0]) > 0.5 * DEG
    assert abs(rpy_p[2] - rpy0[2]) < 1e-3 * DEG and abs(bias_p - x0[est.model.layout.state.b_g][2]) < 1e-9
    assert abs(rpy_f[2] - rpy0[2]) > 0.1 * DEG and abs(bias_f - x0[est.model.layout.state.b_g][2]) > 1e-5


def test_a_gravity_update_leaves_the_velocity_and_its_variance_alone():
    """With the velocity correlated to the roll (a tilt error tips gravity into the velocity), a
    reading tilted by 1 deg turns the roll; the full gain moves the velocity with it, the update as
    made (velocity and position consider states) leaves the velocity and its variance as they were."""
    est = _level_estimator()
    error, state = est.model.layout.error, est.model.layout.state
    roll_e, v_e = error.q_eb.start, error.v_e
    p = est.p.copy()
    for axis in range(v_e.start, v_e.stop):
        p[roll_e, axis] = p[axis, roll_e] = 0.5 * np.sqrt(p[roll_e, roll_e] * p[axis, axis])
    x0, moved = est.x.copy(), {}
    for considered in (True, False):
        _fused_tilted(est, x0, p, None if considered else "consider_at")
        roll = quat.to_rpy(est.solution().q_nb)[0]
        moved[considered] = roll, est.x[state.v_e] - x0[state.v_e], np.diag(est.p)[v_e] / np.diag(p)[v_e]
    roll0 = quat.to_rpy(quat.multiply(quat.conjugate(est.q_en), x0[state.q_eb]))[0]
    (roll_c, dv_c, var_c), (roll_f, dv_f, var_f) = moved[True], moved[False]
    assert abs(roll_c - roll0) > 0.5 * DEG and abs(roll_f - roll0) > 0.5 * DEG
    assert np.abs(dv_c).max() == 0.0 and np.allclose(var_c, 1.0, rtol=1e-9)
    assert np.abs(dv_f).max() > 1e-3 and var_f.min() < 0.99
