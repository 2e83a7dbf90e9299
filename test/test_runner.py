"""The estimator node's plain-Python layer (no ROS graph): per-message logic, bad input,
parameter changes, reset, set_pose, diagnostics (the parameter files: test_params.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from odometry_helpers import assert_same_odometry_to_rounding
from sensor_msgs.msg import Imu

from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.health import HEALTH_EVENTS
from sins_ukf_core.sim.imu_profile import ImuProfile
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.diagnostics import DiagnosticsReport
from sins_ukf_ros.params import NodeOptions, ReplayOptions, filter_parameters
from sins_ukf_ros.replay_core import parse_trajectory, simulated_source
from sins_ukf_ros.runner import ALL_REJECTION_REASONS, EstimatorRunner

G = 9.81


def _imu(k: int, accel=(0.0, 0.0, G), gyro=(0.0, 0.0, 0.0), frame="imu_link", sec=1000, dt_ns=10_000_000):
    ns = sec * 1_000_000_000 + k * dt_ns
    return cv.fill_imu(Imu(), accel, gyro, *cv.nanoseconds_to_stamp(ns), frame)


def _runner(**options) -> EstimatorRunner:
    return EstimatorRunner(EstimatorConfig(), NodeOptions(**options))


def test_every_accepted_message_gives_an_output_with_its_stamp():
    runner = _runner()
    for k in range(20):
        result = runner.process(_imu(k))
        assert result.status == ("initialised" if k == 0 else "updated")
        assert (result.output.stamp_sec, result.output.stamp_nanosec) == (1000, k * 10_000_000)
    assert runner.counters["published"] == 20
    assert runner.median_step_time_s() > 0


def test_publish_divider():
    runner = _runner(publish_divider=3)
    outputs = [runner.process(_imu(k)).output for k in range(9)]
    assert [o is not None for o in outputs] == [True, False, False] * 3


@pytest.mark.parametrize(("msg_change", "reason"), [
    (lambda m: setattr(m.linear_acceleration, "y", math.nan), "non_finite"),
    (lambda m: setattr(m.angular_velocity, "z", math.inf), "non_finite"),
    (lambda m: setattr(m.header, "frame_id", "other_link"), "frame_id_changed"),
    (lambda m: (setattr(m.header.stamp, "sec", 0), setattr(m.header.stamp, "nanosec", 0)), "zero_stamp"),
    (lambda m: setattr(m.header.stamp, "sec", 999), "stale_stamp"),
    (lambda m: setattr(m.header.stamp, "nanosec", 40_000_000), "duplicate_stamp"),
    (lambda m: m.angular_velocity_covariance.__setitem__(0, -1.0), "absent_field"),
])
def test_bad_input_is_counted_and_changes_nothing(msg_change, reason):
    runner = _runner()
    for k in range(5):
        runner.process(_imu(k))
    before = runner.estimator.solution()
    bad = _imu(5)
    msg_change(bad)
    result = runner.process(bad)
    assert result.rejected and result.reason == reason and result.output is None
    assert runner.rejection_counts()[reason] == 1
    assert sum(runner.rejection_counts().values()) == 1
    np.testing.assert_array_equal(runner.estimator.solution().r_e, before.r_e)
    # and the next good message goes through
    assert runner.process(_imu(6)).output is not None


@pytest.mark.parametrize("msg_change", [None, lambda m: setattr(m.header, "frame_id", "other_link"),
                                        lambda m: setattr(m.linear_acceleration, "y", math.nan)])
def test_a_serialised_message_is_processed_as_the_message(msg_change):
    from rclpy.serialization import deserialize_message, serialize_message

    def deserialize(data):
        return deserialize_message(data, Imu)

    by_message, by_bytes = _runner(), _runner()
    for k in range(6):
        msg = _imu(k, accel=(0.1 * k, 0.0, G))
        if k == 5 and msg_change:
            msg_change(msg)
        a, b = by_message.process(msg), by_bytes.process_serialized(serialize_message(msg), deserialize)
        assert (a.status, a.reason) == (b.status, b.reason)
        assert (a.output is None) == (b.output is None)
        if a.output is not None:
            assert a.output.odometry == b.output.odometry
    assert by_message.counters == by_bytes.counters
    # big-endian CDR goes to the library; bytes that are no Imu are counted, never raised
    data = serialize_message(_imu(6))
    calls = []
    by_bytes.process_serialized(b"\x00\x00" + data[2:], lambda d: calls.append(d) or deserialize(data))
    assert len(calls) == 1
    result = by_bytes.process_serialized(b"\x00\x01\x00\x00garbage", deserialize)
    assert result.rejected and result.reason == "malformed"
    assert by_bytes.rejection_counts()["malformed"] == 1


@pytest.mark.parametrize(("states", "options"), [
    (16, {}), (16, {"publish_divider": 3}), (28, {}),
    (16, {"publish_ecef_odometry": True, "publish_navsatfix": True}),  # outputs one by one
    (21, {}), (21, {"publish_divider": 3}), (15, {}),
    (21, {"publish_ecef_odometry": True, "publish_navsatfix": True}),
])
def test_a_batch_gives_what_one_message_at_a_time_gives(states, options):
    """process_serialized_batch (the node's IMU path) against process_serialized one by one, on
    a stream with rejections, a saturated reading and a gap inside batches of every size; for
    both formulations (16, 28: the readings as measurements; 15, 21: as the mechanization's input,
    whose solution is made from the state through output_state and output_covariance)."""
    from rclpy.serialization import deserialize_message, serialize_message

    def deserialize(data):
        return deserialize_message(data, Imu)

    messages = [_imu(k, accel=(0.2 * math.sin(0.3 * k), 0.1, G), gyro=(0.0, 0.01 * k, 0.0))
                for k in range(60)]
    messages[7].linear_acceleration.y = math.nan  # non_finite
    messages[12].header.frame_id = "other_link"  # frame_id_changed
    messages[20] = _imu(18)  # stale
    messages[33].angular_velocity.x = 1e4  # saturated: prediction only
    data = [serialize_message(m) for m in messages] + [b"\x00\x01\x00\x00garbage"]
    data += [serialize_message(_imu(k, sec=1003)) for k in range(5)]  # after a gap > max_gap_s
    # clock_jump_s beyond the gap: stepped at once, not held as a suspected clock jump (test_clock.py)
    config = EstimatorConfig(**filter_parameters(states), clock_jump_s=3600.0)
    one, batched = (EstimatorRunner(config, NodeOptions(**options))
                    for _ in range(2))
    expected = [one.process_serialized(d, deserialize) for d in data]
    got, start = [], 0
    for size in (1, 2, 3, 5, 7, 10, 1, 40):
        got += batched.process_serialized_batch(data[start:start + size], deserialize)
        start += size
    assert start >= len(data)
    assert one.counters == batched.counters and one.rejection_counts() == batched.rejection_counts()
    # Both step every message with the same single-filter code: the same state, bit for bit.
    assert np.array_equal(one.estimator.x, batched.estimator.x)
    assert np.array_equal(one.estimator.p, batched.estimator.p)
    assert {r.status for r in expected} >= {"rejected", "predicted", "reinitialised", "updated"}
    assert sum(r.output is not None for r in expected) >= 60 // options.get("publish_divider", 1)
    for want, have in zip(expected, got, strict=True):
        assert (want.status, want.reason) == (have.status, have.reason)
        assert have.snapshot is None
        assert (want.output is None) == (have.output is None)
        if want.output is None:
            continue
        assert (want.output.stamp_sec, want.output.stamp_nanosec) == (have.output.stamp_sec,
                                                                      have.output.stamp_nanosec)
        # Outputs of several messages come from one batched solution: the same formulas as
        # products of other shapes, which BLAS may sum in another order (odometry_helpers).
        assert_same_odometry_to_rounding(have.output.odometry, want.output.odometry)
        # With these outputs enabled every message takes the one-message path: bit for bit.
        assert have.output.odometry_ecef == want.output.odometry_ecef
        assert have.output.navsatfix == want.output.navsatfix
        assert (want.output.odometry_ecef is not None) == bool(options.get("publish_ecef_odometry"))


def test_the_bare_estimator_shares_the_bare_replays_frame_and_sensor():
    """Started with no parameter file, the estimator anchors its world frame where the replay's
    default scenario starts and expects the replay's default sensor (the ADIS16354 at its 819.2 Hz
    device rate), so the two nodes started bare agree."""
    config, replay = EstimatorConfig(), ReplayOptions()
    source = simulated_source(parse_trajectory({}), ImuProfile(), replay.mode, duration_s=0.1)
    assert (config.initial_latitude_deg, config.initial_longitude_deg, config.initial_height_m) == \
        source.origin_lla_deg
    assert source.data.output_rate_hz == pytest.approx(819.2)
    assert config.accel_noise_std_m_s2 == pytest.approx(source.data.accel_noise_std_m_s2, rel=0.01)
    assert config.gyro_noise_std_rad_s == pytest.approx(source.data.gyro_noise_std_rad_s, rel=0.01)


@pytest.mark.parametrize("states", [None, 15, 28])
def test_the_bare_estimator_holds_the_truth_of_the_bare_replays_sensor(states):
    """The default filter (None: 21 states, the readings as the mechanization's input), and the
    other filters with sensor-error states (15: biases only; 28: the readings as measurements),
    on the default simulated sensor (real mode: turn-on biases, scale factors, in-run bias,
    quantisation) through the default 60 s scenario: the truth inside 3 sigma at every epoch. The
    16-state filter, which has no states for those errors, holds it in only 32 % of the epochs
    here (30 % at 819.2 Hz, measured); 100 Hz keeps this test short."""
    source = simulated_source(parse_trajectory({}), ImuProfile(), "real", output_rate_hz=100.0)
    config = EstimatorConfig() if states is None else EstimatorConfig(**filter_parameters(states))
    runner = EstimatorRunner(config, NodeOptions())
    inside = []
    for item in source.items(1):
        stamp = cv.nanoseconds_to_stamp(1_700_000_000 * 10**9 + round(item.t_s * 1e9))
        msg = cv.fill_imu(Imu(), item.accel_b, item.gyro_b, *stamp, "imu_link", item.accel_covariance,
                          item.gyro_covariance)
        odometry = runner.process(msg).output.odometry
        sigma = np.sqrt(np.diag(np.reshape(odometry.pose_covariance, (6, 6)))[:3])
        inside.append(np.all(np.abs(np.subtract(odometry.position, item.truth.position)) <= 3 * sigma))
    assert len(inside) == 6001 and np.mean(inside) == 1.0, np.mean(inside)


def test_message_covariance_flag_and_bad_covariance():
    runner = _runner(use_message_covariance=True)
    runner.process(_imu(0))
    msg = _imu(1)
    msg.linear_acceleration_covariance = np.array([-0.5, 0, 0, 0, -0.5, 0, 0, 0, -0.5])
    assert runner.process(msg).reason == "bad_covariance"
    msg = _imu(2)
    msg.linear_acceleration_covariance = cv.imu_covariance(0.02)
    assert runner.process(msg).status == "updated"


def test_no_nan_reaches_the_output_under_hostile_input():
    runner = _runner()
    rng = np.random.default_rng(4)
    for k in range(300):
        accel = rng.normal(0, 3, 3) + np.array([0, 0, G])
        gyro = rng.normal(0, 0.3, 3)
        if k % 7 == 3:
            accel[rng.integers(3)] = rng.choice([math.nan, math.inf, -math.inf, 1e300])
        step = k if k % 11 else k - 3  # some stamps go backwards
        out = runner.process(_imu(step, accel, gyro)).output
        if out is not None:
            for values in (out.odometry.position, out.odometry.orientation, out.odometry.pose_covariance,
                           out.odometry.linear, out.odometry.angular, out.odometry.twist_covariance):
                assert np.isfinite(values).all()
    counts = runner.rejection_counts()
    assert counts["non_finite"] > 0 and counts["stale_stamp"] + counts["duplicate_stamp"] > 0


def test_gap_reinitialises_and_saturation_predicts():
    # clock_jump_s beyond the gap: a gap in the stamps alone is held as a suspected clock jump
    # (test_clock.py); this is the gap handling itself
    runner = EstimatorRunner(EstimatorConfig(clock_jump_s=10.0), NodeOptions())
    runner.process(_imu(0))
    runner.process(_imu(1))
    assert runner.process(_imu(500)).status == "reinitialised"  # 5 s > max_gap_s
    assert runner.process(_imu(501, accel=(200.0, 0.0, G))).status == "predicted"
    events = runner.event_counts()
    assert events["reinitialised"] == 1 and events["saturated"] == 1


def test_parameter_changes_runtime_deferred_and_refused():
    runner = _runner()
    runner.process(_imu(0))
    check = runner.check_changes({"accel_noise_std_m_s2": 0.2})
    assert check.ok and check.deferred == ()
    runner.apply_changes(check)
    assert runner.config.accel_noise_std_m_s2 == 0.2
    # refused, with the reason, old value kept
    for changes, fragment in (({"accel_noise_std_m_s2": -1.0}, "outside"),
                              ({"integrator": "euler"}, "not one of"),
                              ({"initial_rpy_deg": [1.0, 2.0]}, "list of 3"),
                              ({"publish_divider": 0}, "publish_divider"),
                              ({"no_such_parameter": 1}, "no_such_parameter")):
        check = runner.check_changes(changes)
        assert not check.ok and fragment in check.reason, check.reason
    assert runner.config.accel_noise_std_m_s2 == 0.2
    # structural: accepted, waits for reset
    check = runner.check_changes({"filter_states": 15, "initial_latitude_deg": 10.0})
    assert check.ok and set(check.deferred) == {"filter_states", "initial_latitude_deg"}
    assert "reset" in check.reason
    runner.apply_changes(check)
    assert runner.estimator.model.states == 21
    assert runner.process(_imu(1)).status == "updated"
    text = runner.reset()
    assert "15 states, imu_role input" in text and "applied filter_states, initial_latitude_deg" in text
    assert runner.deferred == set()
    assert runner.process(_imu(2)).status == "initialised"
    assert runner.estimator.model.states == 15
    assert math.degrees(runner.estimator.solution().lla[0]) == pytest.approx(10.0)


def test_the_formulation_changes_with_imu_role_and_states_together():
    """A count belongs to one imu_role: either parameter alone is refused (ros2 param set sends
    one at a time), with what to do; both in one change wait for the reset like any structure."""
    runner = _runner()
    runner.process(_imu(0))
    for alone in ({"filter_states": 28}, {"imu_role": "measurement"}):
        check = runner.check_changes(alone)
        assert not check.ok and "is not a count of imu_role" in check.reason
        assert "set both in one request to the node's set_parameters_atomically service" in check.reason
    # refused for another reason: no advice about the pair
    for other in ({"filter_states": 17}, {"filter_states": 28, "imu_role": "input"}, {"imu_role": "paper"}):
        check = runner.check_changes(other)
        assert not check.ok and "set_parameters_atomically" not in check.reason, check.reason
    check = runner.check_changes({"imu_role": "measurement", "filter_states": 28})
    assert check.ok and check.deferred == ("filter_states", "imu_role")
    runner.apply_changes(check)
    assert runner.process(_imu(1)).status == "updated" and runner.estimator.model.imu_role == "input"
    assert "28 states, imu_role measurement" in runner.reset()
    assert runner.process(_imu(2)).status == "initialised"
    assert (runner.estimator.model.imu_role, runner.estimator.model.states) == ("measurement", 28)


def test_reset_restarts_at_the_origin():
    runner = _runner()
    for k in range(100):
        runner.process(_imu(k, accel=(1.0, 0.0, G)))
    assert runner.estimator.solution().p_n[0] > 0.1
    runner.reset()
    assert not runner.estimator.initialised
    out = runner.process(_imu(100)).output
    assert np.linalg.norm(out.odometry.position) < 1e-9
    assert runner.counters["resets"] == 1


@pytest.mark.parametrize(("states", "attitude"), [(15, "multiplicative"), (21, "multiplicative"),
                                                 (21, "additive"), (16, "multiplicative"),
                                                 (28, "multiplicative"), (28, "additive")])
def test_set_pose(states, attitude):
    """The pose and its stds reach the odometry in every formulation: the position and attitude
    stds replace those blocks of the configured ones, in the multiplicative error coordinates the
    input formulation's carried reading has no part of."""
    runner = EstimatorRunner(EstimatorConfig(**filter_parameters(states), attitude=attitude), NodeOptions())
    for k in range(10):
        runner.process(_imu(k))
    q = quat.from_rpy(0.0, 0.0, math.radians(90.0))
    cov = np.zeros(36)
    cov[0] = cov[7] = cov[14] = 4.0
    # the same variance about every axis, so it is the same about the world's and the body's
    cov[21] = cov[28] = cov[35] = math.radians(2.0) ** 2
    runner.set_pose([10.0, -5.0, 2.0], q, cov)
    result = runner.process(_imu(10))
    assert result.status == "initialised"
    np.testing.assert_allclose(result.output.odometry.position, [10.0, -5.0, 2.0], atol=1e-6)
    np.testing.assert_allclose(cv.quaternion_from_xyzw(*result.output.odometry.orientation), q, atol=1e-9)
    pose_cov = np.array(result.output.odometry.pose_covariance).reshape(6, 6)
    np.testing.assert_allclose(np.diag(pose_cov)[:3], 4.0, rtol=1e-6)
    np.testing.assert_allclose(np.diag(pose_cov)[3:], math.radians(2.0) ** 2, rtol=1e-6)
    # the other blocks keep the configured stds: the velocity's, in body axes (at rest, no rotation term)
    twist_cov = np.array(result.output.odometry.twist_covariance).reshape(6, 6)
    np.testing.assert_allclose(np.diag(twist_cov)[:3], runner.config.initial_velocity_std_m_s ** 2, rtol=1e-6)
    with pytest.raises(ValueError):
        runner.set_pose([0.0, math.nan, 0.0], q)
    with pytest.raises(ValueError):
        runner.set_pose([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0])


def test_set_pose_applies_what_waited_for_a_reset():
    """set_pose re-initialises as reset does, so structural changes waiting for a reset take
    effect there too, and are then no longer listed as pending (regression: the diagnostics still
    said "pending reset for: states" of a filter already running with them)."""
    runner = _runner()
    runner.process(_imu(0))
    runner.apply_changes(runner.check_changes({"filter_states": 15}))
    assert runner.deferred == {"filter_states"}
    text = runner.set_pose([0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])
    assert text.endswith("; applied filter_states") and runner.deferred == set()
    assert runner.process(_imu(1)).status == "initialised" and runner.estimator.model.states == 15
    assert dict(DiagnosticsReport(runner).report()[2])["pending reset for"] == ""
    assert runner.counters["resets"] == 1
    assert not runner.reset().endswith("applied filter_states")  # nothing left to apply


def test_set_pose_with_a_huge_quaternion_component():
    # regression (fuzz): np.linalg.norm overflowed to inf, the pose became the zero quaternion and
    # the next output was non-finite (counted, not published)
    runner = _runner()
    runner.process(_imu(0))
    runner.set_pose([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.3407807929942597e154])
    out = runner.process(_imu(1)).output
    assert out is not None and runner.counters["non_finite_output"] == 0
    np.testing.assert_allclose(out.odometry.orientation, [0.0, 0.0, 1.0, 0.0], atol=1e-12)  # x, y, z, w


def test_set_pose_refuses_a_position_or_covariance_beyond_the_limits():
    # regression (nightly fuzz): a rotation variance of 9e307 overflowed the sigma points
    runner = _runner()
    runner.process(_imu(0))
    cov = np.zeros(36)
    cov[35] = 8.98846567431158e307
    with pytest.raises(ValueError, match="beyond"):
        runner.set_pose([0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], cov)
    with pytest.raises(ValueError, match="beyond"):  # regression (fuzz): 1.3e308 m overflowed the state
        runner.set_pose([0.0, 1.2711610061536462e308, 0.0], [1.0, 0.0, 0.0, 0.0])
    cov[35] = math.radians(180.0) ** 2  # the largest initial_attitude_std_deg: accepted
    runner.set_pose([0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], cov)
    assert runner.process(_imu(1)).output is not None and runner.counters["non_finite_output"] == 0


def test_a_gap_that_would_cost_too_many_substeps_is_refused():
    # found by the fuzz run: max_gap_s 3600 with max_step_s 0.01 held one message 64 s
    runner = _runner()
    check = runner.check_changes({"max_gap_s": 3600.0, "max_step_s": 0.01})
    assert not check.ok and "max_gap_s" in check.reason and "sub-steps" in check.reason
    assert runner.config.max_gap_s == 1.0
    assert runner.check_changes({"max_gap_s": 100.0, "max_step_s": 0.01}).ok  # 10 000: the limit


def test_diagnostics_report():
    now = [0.0]
    runner = _runner()
    report = DiagnosticsReport(runner, clock=lambda: now[0])
    level, _, _ = report.report()
    assert level == DiagnosticsReport.STALE
    for k in range(50):
        runner.process(_imu(k))
    bad = _imu(50)
    bad.linear_acceleration.x = math.nan
    runner.process(bad)
    now[0] = 2.0
    level, message, values = report.report()
    values = dict(values)
    assert level == DiagnosticsReport.WARN and "rejected" in message
    assert float(values["input rate (Hz)"]) == pytest.approx(25.5)
    assert values["rejected: non_finite"] == "1" and values["messages rejected"] == "1"
    assert all(f"rejected: {r}" in values for r in ALL_REJECTION_REASONS)
    assert float(values["median step time (ms)"]) > 0
    assert (values["states"], values["imu_role"]) == ("21", "input")  # the default filter
    runner.process(_imu(51))
    now[0] = 3.0
    assert report.report()[0] == DiagnosticsReport.OK


def test_diagnostics_count_static_levellings_decisions():
    """An accelerometer in g under static levelling: each window refused, and the diagnostics say how
    many (the node publishes nothing meanwhile, and "not initialised" alone would not say why)."""
    config = EstimatorConfig(init_mode="static_levelling", levelling_samples=20)
    runner = EstimatorRunner(config, NodeOptions())
    for k in range(60):
        runner.process(_imu(k, accel=(0.0, 0.0, 1.0)))
    values = dict(DiagnosticsReport(runner, clock=lambda: 0.0).report()[2])
    assert values["levelling windows refused (no gravity read)"] == "3"
    assert (values["levelled in motion"], values["levelling restarted after a gap"]) == ("0", "0")
    assert values["initialised"] == "false" and values["imu frame re-latched"] == "0"


def test_diagnostics_report_the_health_monitor():
    """The monitor's state and every decision's count are on the diagnostics (health: <event>); a
    filter in doubt makes a running filter's status WARN and says so. The monitor is put in doubt
    by hand here (its own decisions are test_health.py's)."""
    now = [0.0]
    runner = _runner()
    report = DiagnosticsReport(runner, clock=lambda: now[0])
    for k in range(50):
        runner.process(_imu(k))
    now[0] = 1.0
    level, _, values = report.report()
    values = dict(values)
    assert level == DiagnosticsReport.OK and values["health"] == "consistent"
    assert all(values[f"health: {event}"] == "0" for event in HEALTH_EVENTS)
    monitor = runner.estimator.gate.health
    monitor.state = monitor.state._replace(doubt_since=np.array(0.4))
    monitor.counters["inconsistent"] += 1
    runner.process(_imu(50))
    now[0] = 2.0
    level, message, values = report.report()
    values = dict(values)
    assert level == DiagnosticsReport.WARN and message == "filter in doubt (health monitor)"
    assert values["health"] == "in_doubt" and values["health: inconsistent"] == "1"
