"""Aided navigation in the estimator: measurements at their own stamps (in order, pending, late
from the history), the gate and its recovery, refusals that leave the state untouched, the IMU
mounting, initialisation from the first fix, heading from the course, and whole aided runs on
the simulator (GNSS; wheel speed and the vehicle constraint through an outage)."""

from __future__ import annotations

import numpy as np
import pytest
from param_helpers import FILTERS

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.constants import DEG
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.sim.aiding import GnssReceiver, WheelOdometer
from sins_ukf_core.sim.faults import start_config
from sins_ukf_core.sim.imu import SimulatedImu
from sins_ukf_core.sim.trajectory import Manoeuvring
from sins_ukf_core.sim.trajectory_aided import GroundVehicle

RATE_HZ = 100.0


def simulated(trajectory, duration_s: float, seed: int = 1, mode: str = "real"):
    imu = SimulatedImu(mode=mode, seed=seed)
    return imu.generate(trajectory, duration_s, output_rate_hz=RATE_HZ), imu


def config_for(trajectory, imu_data, **overrides) -> EstimatorConfig:
    """The filter started at the truth's first epoch, with the simulated readings' noise
    (:func:`~sins_ukf_core.sim.faults.start_config`) and random walks that cover the manoeuvres
    (E6's)."""
    manoeuvres = {"specific_force_random_walk_m_s2_per_sqrt_s": 5.0,
                  "angular_rate_random_walk_rad_s_per_sqrt_s": 1.0}
    return start_config(trajectory, imu_data, **(manoeuvres | overrides))


def run(est: Estimator, imu_data, observations, delay_s: float = 0.0, every: int = 10):
    """Feed the readings and the observations, each ``delay_s`` after its stamp (0: before the first
    reading past it); returns the truth indices and solutions sampled every ``every`` readings."""
    pending = sorted(observations, key=lambda o: o.t)
    samples = []
    for k, t in enumerate(imu_data.t):
        while pending and pending[0].t + delay_s <= t and (delay_s > 0.0 or pending[0].t <= t):
            est.fuse(pending.pop(0))
        est.step(t, imu_data.accel_b[k], imu_data.gyro_b[k])
        if est.initialised and k % every == 0:
            samples.append((k, est.solution()))
    return samples


def fixes_as_observations(est: Estimator, fixes):
    return [est.aiding.fix(t, *lla, cov) for t, lla, cov in zip(fixes.t, fixes.lla, fixes.covariance_enu_m2,
                                                                 strict=True)]


def horizontal_errors(est: Estimator, imu_data, samples):
    """Horizontal error (m) and whether the truth is inside 3 sigma on every ENU axis, per sample."""
    errors, inside = [], []
    for k, sol in samples:
        error_n = (sol.r_e - imu_data.truth.r_e[k]) @ est.c_en
        std_n = np.sqrt(np.diag(est.c_en.T @ sol.cov_r_e @ est.c_en))
        errors.append(np.hypot(error_n[0], error_n[1]))
        inside.append(bool(np.all(np.abs(error_n) <= 3.0 * std_n)))
    return np.array(errors), np.array(inside)


# --- stamps -------------------------------------------------------------------------------


@pytest.mark.parametrize("filter_", FILTERS, ids=lambda f: f"{f['imu_role']}-{f['filter_states']}")
def test_late_measurement_equals_in_order_arrival(filter_):
    """A fix and a wheel speed fused 0.25 s late (history) leave exactly the state and covariance
    that their in-order arrival gives: the same readings, split at the same stamps, in the same order."""
    trajectory = Manoeuvring(duration_s=10.0)
    imu_data, _ = simulated(trajectory, 4.0)
    config = config_for(trajectory, imu_data, **filter_)
    # Stamps up to 3.5 s: each reaches the filter 0.25 s later within the 4 s of readings.
    fixes = GnssReceiver(rate_hz=2.0).fixes(trajectory, 3.5, seed=3)
    wheel = WheelOdometer(rate_hz=5.0).speeds(trajectory, 3.5, seed=4)
    results = []
    for delay in (0.0, 0.25):
        est = Estimator(config)
        observations = fixes_as_observations(est, fixes)
        observations += [est.aiding.wheel_speed(t, v, 0.1)
                         for t, v in zip(wheel.t, wheel.speed_m_s, strict=True)]
        run(est, imu_data, observations, delay)
        counts = est.aiding_counters
        assert counts["gnss_position"]["applied"] == len(fixes.t)
        assert counts["wheel_velocity"]["applied"] > 0
        results.append((est.x, est.p, dict(counts["gnss_position"])))
    (x0, p0, c0), (x1, p1, c1) = results
    assert c0.get("applied_late", 0) == 0 and c1["applied_late"] == c1["received"]
    np.testing.assert_array_equal(x1, x0)
    np.testing.assert_array_equal(p1, p0)


def test_stamps_outside_the_history_are_refused_and_change_nothing():
    trajectory = Manoeuvring(duration_s=10.0)
    imu_data, _ = simulated(trajectory, 3.0)
    est = Estimator(config_for(trajectory, imu_data, history_s=0.5))
    run(est, imu_data, [])
    lla = earth.ecef_to_geodetic(imu_data.truth.r_e[-1])
    x, p, t = est.x, est.p, est.t
    cov = np.eye(3)
    assert est.fuse(est.aiding.fix(t - 0.6, *lla, cov)).reason == "too_old"
    # Ahead of the IMU a measurement waits up to history_s or max_gap_s (1 s), whichever is longer.
    assert est.fuse(est.aiding.fix(t + 1.1, *lla, cov)).reason == "too_new"
    pending = est.fuse(est.aiding.fix(t + 0.3, *lla, cov))
    assert pending.status == "pending"
    assert est.x is x and est.p is p and est.t == t
    counts = est.aiding_counters["gnss_position"]
    assert (counts["too_old"], counts["too_new"], counts["pending"], counts["applied"]) == (1, 1, 1, 0)
    # The pending fix waits for the reading that passes it.
    step = 1.0 / RATE_HZ
    est.step(t + step, imu_data.accel_b[-1], imu_data.gyro_b[-1])
    assert counts["applied"] == 0
    for k in range(2, 40):
        est.step(t + k * step, imu_data.accel_b[-1], imu_data.gyro_b[-1])
    assert counts["applied"] == 1


def test_bad_observations_are_refused_and_leave_the_state_untouched():
    trajectory = Manoeuvring(duration_s=10.0)
    imu_data, _ = simulated(trajectory, 1.0)
    est = Estimator(config_for(trajectory, imu_data))
    assert est.fuse(est.aiding.fix(0.5, 0.9, 0.6, 200.0, np.eye(3))).reason == "not_initialised"
    run(est, imu_data, [])
    lla = earth.ecef_to_geodetic(imu_data.truth.r_e[-1])
    x, p = est.x.copy(), est.p.copy()
    t = est.t
    bad = [
        (est.aiding.fix(t, np.nan, lla[1], lla[2], np.eye(3)), "non_finite"),
        (est.aiding.fix(t, *lla, np.full((3, 3), np.nan)), "bad_covariance"),
        (est.aiding.fix(t, *lla, -np.eye(3)), "bad_covariance"),
        (est.aiding.fix(t, *lla, np.zeros((3, 3))), "bad_covariance"),
        (est.aiding.fix(float("nan"), *lla, np.eye(3)), "non_finite"),
        (est.aiding.wheel_velocity(t, [np.inf, 0.0, 0.0]), "non_finite"),
    ]
    for obs, reason in bad:
        result = est.fuse(obs)
        assert (result.status, result.reason) == ("rejected", reason)
        np.testing.assert_array_equal(est.x, x)
        np.testing.assert_array_equal(est.p, p)


@pytest.mark.parametrize("filter_", FILTERS, ids=lambda f: f"{f['imu_role']}-{f['filter_states']}")
def test_a_gated_measurement_inside_an_interval_leaves_the_state_as_if_it_had_not_come(filter_):
    """A fix 1 km off, stamped between two readings (waiting for the second, or late from the
    history), is gated; the interval is then not split at its stamp, so the state is the one the
    run without it has, to the bit. Late, it is counted gated, not applied late."""
    trajectory = Manoeuvring(duration_s=10.0)
    imu_data, _ = simulated(trajectory, 2.0)
    runs = {}
    for case in ("absent", "pending", "late"):
        est = Estimator(config_for(trajectory, imu_data, **filter_))
        half = len(imu_data.t) // 2
        for k in range(len(imu_data.t)):
            est.step(imu_data.t[k], imu_data.accel_b[k], imu_data.gyro_b[k])
            stamp = 0.5 * (imu_data.t[half] + imu_data.t[half + 1])
            far = earth.ecef_to_geodetic(imu_data.truth.r_e[half] + 1000.0)
            if (case, k) in (("pending", half), ("late", half + 5)):
                result = est.fuse(est.aiding.fix(stamp, *far, np.eye(3)))
                assert result.status == ("pending" if case == "pending" else "gated"), result
        counts = est.aiding_counters["gnss_position"]
        assert counts["gated"] == (case != "absent") and counts["applied"] == counts["applied_late"] == 0
        runs[case] = est.x, est.p
    for case in ("pending", "late"):
        np.testing.assert_array_equal(runs[case][0], runs["absent"][0])
        np.testing.assert_array_equal(runs[case][1], runs["absent"][1])


# --- the gate -----------------------------------------------------------------------------


def gated_run(receiver: GnssReceiver, recovery_s: float = 10.0):
    trajectory = Manoeuvring(duration_s=60.0)
    imu_data, _ = simulated(trajectory, 40.0)
    est = Estimator(config_for(trajectory, imu_data, gate_recovery_s=recovery_s))
    fixes = receiver.fixes(trajectory, 40.0, seed=5)
    samples = run(est, imu_data, fixes_as_observations(est, fixes), every=int(RATE_HZ))
    errors, _ = horizontal_errors(est, imu_data, samples)
    return est, fixes, errors, np.array([sol.t for _, sol in samples])


def test_a_run_of_outliers_is_gated_and_does_not_pull():
    """A 50 m jump of the fixes for 5 s (shorter than gate_recovery_s) is refused throughout: the
    run is exactly the one in which those fixes never came."""
    est, fixes, errors, _ = gated_run(GnssReceiver(outlier_spans_s=[(15.0, 20.0, (50.0, 0.0, 0.0))]))
    counts = est.aiding_counters["gnss_position"]
    assert counts["gated"] == int(fixes.outlier.sum()) == 6
    assert counts["recovered"] == 0
    _, _, errors_without, _ = gated_run(GnssReceiver(outages_s=[(15.0, 20.0)]))
    np.testing.assert_array_equal(errors, errors_without)


def test_a_lasting_change_is_accepted_after_the_recovery_time():
    """Fixes 50 m off from 15 s on (the receiver is right, say): refused until gate_recovery_s
    (10 s) after the sensor began to disagree, then believed; from 30 s the estimate is within a
    few metres of the new fixes."""
    est, _, errors, times = gated_run(GnssReceiver(outlier_spans_s=[(15.0, 40.0, (50.0, 0.0, 0.0))]))
    counts = est.aiding_counters["gnss_position"]
    assert counts["recovered"] == 1
    assert counts["gated"] + counts["applied"] + counts["recovered"] == 40 and counts["gated"] <= 10
    assert np.abs(errors[times >= 30.0] - 50.0).max() < 5.0


def test_out_of_order_arrival_through_the_gate_and_its_recovery_equals_in_order():
    """The lasting change again, every other fix 1.5 s late, so it reaches the filter after the one
    stamped after it: its replay decides with the gate as it was at its stamp (not with what the gate
    learnt from the fix after it) and integrates with the gravity linearisation of then (the clouds'
    reference moves every 100 m), so the run is the in-order one to the bit, the recovery included."""
    trajectory = Manoeuvring(duration_s=60.0)
    imu_data, _ = simulated(trajectory, 40.0)
    config = config_for(trajectory, imu_data, history_s=2.0)
    fixes = GnssReceiver(outlier_spans_s=[(15.0, 40.0, (50.0, 0.0, 0.0))]).fixes(trajectory, 38.0, seed=5)
    runs = []
    for late_s in (0.0, 1.5):
        est = Estimator(config)
        observations = fixes_as_observations(est, fixes)
        arrivals = sorted((obs.t + (late_s if k % 2 else 0.0), k) for k, obs in enumerate(observations))
        for k, t in enumerate(imu_data.t):
            while arrivals and arrivals[0][0] <= t:
                est.fuse(observations[arrivals.pop(0)[1]])
            est.step(t, imu_data.accel_b[k], imu_data.gyro_b[k])
        runs.append(est)
    in_order, shuffled = runs
    counts = in_order.aiding_counters["gnss_position"]
    shuffled_counts = shuffled.aiding_counters["gnss_position"]
    assert counts["recovered"] == 1 and counts["gated"] > 2
    for key in ("gated", "recovered", "applied"):
        assert shuffled_counts[key] == counts[key], key
    assert 0 < shuffled_counts["applied_late"] < counts["applied"]
    np.testing.assert_array_equal(shuffled.x, in_order.x)
    np.testing.assert_array_equal(shuffled.p, in_order.p)


# --- whole runs ---------------------------------------------------------------------------


@pytest.mark.parametrize("filter_", [{"imu_role": "input", "filter_states": 21},
                                     {"imu_role": "input", "filter_states": 15},
                                     {"imu_role": "measurement", "filter_states": 28}],
                         ids=["input-21", "input-15", "measurement-28"])
def test_gnss_aided_run_beats_the_fixes_and_is_honest(filter_):
    """120 s of the manoeuvring trajectory, real ADIS16354 readings, fixes at 1 Hz (1.5 m horizontal,
    3 m vertical): the horizontal RMSE is below the fixes' own (2.12 m) and the truth is inside
    3 sigma on every axis in >= 95 % of epochs."""
    trajectory = Manoeuvring(duration_s=120.0)
    imu_data, _ = simulated(trajectory, 120.0)
    est = Estimator(config_for(trajectory, imu_data, **filter_))
    receiver = GnssReceiver()
    fixes = receiver.fixes(trajectory, 120.0, seed=6)
    samples = run(est, imu_data, fixes_as_observations(est, fixes))
    errors, inside = horizontal_errors(est, imu_data, samples)
    rmse = float(np.sqrt(np.mean(errors**2)))
    assert rmse < np.hypot(receiver.horizontal_std_m, receiver.horizontal_std_m)
    assert inside.mean() >= 0.95, inside.mean()


def test_wheel_speed_and_constraint_bound_a_gnss_outage():
    """A ground vehicle loses GNSS for 30 s (90 to 120 s, about 400 m driven): with wheel speed and
    the non-holonomic constraint the horizontal error at the end of the outage is a few metres, a
    small part of the unaided one, and the truth stays inside 3 sigma."""
    trajectory = GroundVehicle()
    duration = 125.0
    imu_data, _ = simulated(trajectory, duration)
    fixes = GnssReceiver(outages_s=[(90.0, 120.0)]).fixes(trajectory, duration, seed=7)
    wheel = WheelOdometer(rate_hz=20.0).speeds(trajectory, duration, seed=8)
    end_errors = {}
    for aided in (False, True):
        est = Estimator(config_for(trajectory, imu_data, nhc_enabled=aided))
        observations = fixes_as_observations(est, fixes)
        if aided:
            observations += [est.aiding.wheel_speed(t, v, wheel.std_m_s)
                             for t, v in zip(wheel.t, wheel.speed_m_s, strict=True)]
        samples = run(est, imu_data, observations)
        errors, inside = horizontal_errors(est, imu_data, samples)
        times = np.array([sol.t for _, sol in samples])
        end_errors[aided] = errors[np.argmin(np.abs(times - 119.9))]
        if aided:
            assert inside.mean() >= 0.95
            assert est.aiding_counters["non_holonomic"]["applied"] > 1000
    assert end_errors[True] < 8.0 and end_errors[True] < 0.2 * end_errors[False], end_errors


# --- mounting and initialisation ----------------------------------------------------------


def test_imu_mounting_rotation_gives_base_link_attitude():
    """An IMU mounted upside down and turned 90 deg (z down, x to base_link's left) reads
    ``C_ib`` times base_link's readings; with that rotation configured the estimate is the one the
    base_link-aligned IMU gives, to rounding."""
    trajectory = Manoeuvring(duration_s=10.0)
    imu_data, _ = simulated(trajectory, 3.0)
    rpy = (180.0, 0.0, 90.0)
    c_bi = quat.to_dcm(quat.from_rpy(*(np.array(rpy) * DEG)))
    aligned = Estimator(config_for(trajectory, imu_data))
    mounted = Estimator(config_for(trajectory, imu_data, imu_rotation_rpy_deg=list(rpy)))
    for k, t in enumerate(imu_data.t):
        aligned.step(t, imu_data.accel_b[k], imu_data.gyro_b[k])
        mounted.step(t, imu_data.accel_b[k] @ c_bi, imu_data.gyro_b[k] @ c_bi)
    np.testing.assert_allclose(mounted.solution().r_e, aligned.solution().r_e, rtol=0, atol=1e-6)
    np.testing.assert_allclose(mounted.solution().q_eb, aligned.solution().q_eb, rtol=0, atol=1e-9)


def test_first_fix_starts_the_filter_and_anchors_the_world_frame():
    trajectory = Manoeuvring(duration_s=10.0, lat_deg=43.0, lon_deg=-79.0, h_m=100.0)
    imu_data, _ = simulated(trajectory, 2.0)
    est = Estimator(config_for(trajectory, imu_data, init_position="first_fix", datum="first_fix",
                               initial_latitude_deg=0.0, initial_longitude_deg=0.0, initial_height_m=0.0))
    assert est.step(0.0, imu_data.accel_b[0], imu_data.gyro_b[0]).status == "initialising"
    fix_e = imu_data.truth.r_e[0] + np.array([1.0, 2.0, 3.0])
    lat, lon, h = earth.ecef_to_geodetic(fix_e)
    cov_enu = np.diag([4.0, 4.0, 16.0])
    assert est.fuse(est.aiding.fix(0.0, lat, lon, h, cov_enu)).reason == "not_initialised"
    np.testing.assert_allclose(est.origin_lla, [lat, lon, h], rtol=0, atol=1e-12)
    assert est.step(imu_data.t[1], imu_data.accel_b[1], imu_data.gyro_b[1]).status == "initialised"
    np.testing.assert_allclose(est.solution().r_e, fix_e, rtol=0, atol=1e-6)
    np.testing.assert_allclose(est.solution().p_n, 0.0, atol=1e-6)
    c_en = earth.dcm_ecef_from_enu(lat, lon)
    np.testing.assert_allclose(c_en.T @ est.solution().cov_r_e @ c_en, cov_enu, rtol=0, atol=1e-9)


def test_heading_aligns_to_the_course_over_ground():
    """Started 60 deg off in yaw, the filter turns attitude and velocity to the course of the first
    GNSS velocity above course_min_speed_m_s."""
    trajectory = GroundVehicle()
    imu_data, _ = simulated(trajectory, 40.0)
    config = config_for(trajectory, imu_data, heading_from_course=True, course_min_speed_m_s=3.0)
    true_yaw = config.initial_rpy_deg[2]
    est = Estimator(config.replace(initial_rpy_deg=[*config.initial_rpy_deg[:2], true_yaw + 60.0],
                                   initial_attitude_std_deg=[1.0, 1.0, 90.0]))
    fixes = GnssReceiver(velocity_std_m_s=0.05).fixes(trajectory, 40.0, seed=9)
    velocities = [est.aiding.velocity_enu(t, v, lla[0], lla[1], cov)
                  for t, v, lla, cov in zip(fixes.t, fixes.v_enu_m_s, fixes.lla,
                                            fixes.velocity_covariance_enu, strict=True)]
    samples = run(est, imu_data, velocities)
    k, sol = samples[-1]
    yaw_error = quat.to_rpy(quat.multiply(quat.conjugate(sol.q_eb[None]), imu_data.truth.q_eb[k][None]))[0, 2]
    assert abs(yaw_error) < 2.0 * DEG, yaw_error / DEG


def test_a_late_velocity_aligns_the_heading_once():
    """A GNSS velocity stamped behind the newest reading (a node's usual case) turns the heading to
    its course; the turn clears the history, so that velocity itself cannot follow it (``aligned``,
    no crash), and the next one late is applied from the refilled history."""
    est = Estimator(EstimatorConfig(heading_from_course=True, initial_velocity_std_m_s=10.0))
    for k in range(30):
        est.step(0.01 * k, [0.0, 0.0, 9.81], [0.0, 0.0, 0.0])
        if k == 20:
            lat, lon = est.origin_lla[:2]
            first = est.fuse(est.aiding.velocity_enu(0.105, [0.0, 4.0, 0.0], lat, lon, 0.01 * np.eye(3)))
            assert first.status == "aligned"
            yaw = quat.to_rpy(quat.multiply(quat.conjugate(est.q_en), est.x[est.model.layout.state.q_eb]))[2]
            assert yaw == pytest.approx(90.0 * DEG, abs=1e-9)  # the course, North
    second = est.fuse(est.aiding.velocity_enu(0.285, [0.0, 4.0, 0.0], lat, lon, 0.01 * np.eye(3)))
    assert second.status == "applied"
    counts = est.aiding_counters["gnss_velocity"]
    assert (counts["aligned"], counts["applied_late"], counts["too_old"]) == (1, 1, 0)


def test_zero_velocity_updates_bound_a_walk():
    """120 s of walking-like stop-and-go (0.5 s stances, 1.4 m strides), real ADIS16354 readings at
    200 Hz and no other aiding: with the stationarity detector's ZUPT and ZARU the horizontal error
    stays within a few metres over the walk; without them it grows to hundreds.

    With the old fixed detector (``stationary_sizing`` given: 3e5 on 0.01 m/s^2 and 0.0017 rad/s)
    and no gate (``zero_motion_gating_probability`` 1) the detector alone decides: its false
    detections at the stances' edges, where the foot still moves, cost a little, and the error
    stays under 3 % of the distance walked (foot-mounted MEMS INS are quoted at 0.3-3 %); taken
    for true zero velocity, they also make the filter overconfident (85 % of epochs inside 3 sigma
    when measured). Gated, as the filter is honest here, those are refused (about a hundred
    stances contradicted, each withheld for the rest of its interval): the error stays under 3 m
    and the truth inside 3 sigma in >= 90 % of epochs. (The default, the detector sized from the
    noise: 1.1 m and 100 %, measured; test/test_stance.py.)"""
    from sins_ukf_core.sim.trajectory_aided import StopAndGo
    trajectory = StopAndGo(duration_s=120.0, pitch_deg=10.0)
    imu = SimulatedImu(mode="real", seed=11)
    imu_data = imu.generate(trajectory, 120.0, output_rate_hz=200.0)
    walked_m = np.sum(np.linalg.norm(np.diff(imu_data.truth.r_e, axis=0), axis=1))
    final = {}
    for zupt, gate in ((False, 1.0), (True, 1.0), (True, 0.9995)):
        est = Estimator(config_for(trajectory, imu_data, zupt_enabled=zupt, zaru_enabled=zupt,
                                   stationary_window=10, imu_role="input", filter_states=15,
                                   stationary_sizing="given", zero_motion_gating_probability=gate))
        samples = run(est, imu_data, [], every=200)
        errors, inside = horizontal_errors(est, imu_data, samples)
        final[zupt] = errors[-1]
        if zupt:
            assert errors.max() < (3.0 if gate < 1.0 else 0.03 * walked_m), (gate, errors.max(), walked_m)
            if gate < 1.0:
                assert inside.mean() >= 0.9, inside.mean()
            assert est.self_aiding.stationary.stationary_count > 0.3 * len(imu_data.t)
            assert (est.aiding_counters["zero_velocity"]["contradicted"] > 50) == (gate < 1.0)
    assert final[False] > 50.0, final


def test_an_observation_owns_its_values_and_covariance():
    """What a caller passes to the aiding builders is copied: an observation waits (stamped ahead,
    pending) or is kept for replays, and a driver may refill its buffers before then."""
    est = Estimator(EstimatorConfig())
    v_enu, cov = np.array([1.0, 2.0, 0.0]), 0.01 * np.eye(3)
    observations = [est.aiding.velocity_enu(1.0, v_enu, 0.8, 0.2, cov),
                    est.aiding.fix(1.0, 0.8, 0.2, 10.0, cov), est.aiding.wheel_velocity(1.0, v_enu, cov)]
    kept = [(obs.y.copy(), obs.r.copy()) for obs in observations]
    v_enu[:], cov[:] = np.nan, np.nan
    for obs, (y, r) in zip(observations, kept, strict=True):
        np.testing.assert_array_equal(obs.y, y)
        np.testing.assert_array_equal(obs.r, r)
