"""Validation at the boundary (sins_ukf_core.validation): every covariance from a message or a caller
finite, symmetric, positive definite and within its sensor's bounds, or refused (counted, the state
bitwise untouched) or clamped per ``covariance_policy``; a fix's latitude and height checked before it
may be fused or become the datum or the start; negative stds refused. Through the core API and
through the ROS conversion path (the runner, no ROS graph).

Each attack was used on the code before this module (the issue's item 3): a reading covariance of
1e20 I, an indefinite and an asymmetric one were used; a negative wheel or heading std was taken by
its absolute value; a first fix at latitude 91 deg or 1e7 m moved the world origin; a first fix of
covariance 1e16 I and ``initial_position_std_m`` 1e7 were accepted.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, NavSatFix

from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.constants import DEG
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.parameters import ConfigError
from sins_ukf_core.validation import check_covariance
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.params import NodeOptions
from sins_ukf_ros.runner import EstimatorRunner

G = 9.81
LAT, LON, H = 55.0 * DEG, 37.0 * DEG, 200.0  # the configured origin
NS = 1_000_000_000
T0_NS = 1000 * NS
INDEFINITE = np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]])  # eigenvalues -1, 1, 3
ASYMMETRIC = np.array([[1.0, 0.5, 0.0], [-0.5, 1.0, 0.0], [0.0, 0.0, 1.0]])  # its lower triangle is PD
BAD_3X3 = {"1e20 I": 1e20 * np.eye(3), "indefinite": INDEFINITE, "asymmetric": ASYMMETRIC,
           "nan": np.where(np.eye(3) > 0, np.nan, 0.0), "inf": np.diag([np.inf, 1.0, 1.0]),
           "negative": -2.0 * np.eye(3)}  # (-1 in element 0 is REP 145's absent field)


def _moving(config: EstimatorConfig | None = None, steps: int = 40) -> Estimator:
    """An estimator started and stepped at 200 Hz through a varying rotation and acceleration."""
    est = Estimator(config or EstimatorConfig())
    for k in range(steps):
        est.step(k * 0.005, *_reading(k))
    return est


def _reading(k: int) -> tuple[np.ndarray, np.ndarray]:
    t = k * 0.005
    return (np.array([0.3 * math.sin(3 * t), 0.2 * math.cos(2 * t), G]),
            np.array([0.05 * math.cos(t), -0.04 * math.sin(2 * t), 0.1 * math.sin(t)]))


def _snapshot(est: Estimator) -> tuple:
    return est.x.copy(), est.p.copy(), est.t, est.origin_lla.copy()


def _assert_untouched(est: Estimator, before: tuple) -> None:
    x, p, t, origin = before
    np.testing.assert_array_equal(est.x, x)
    np.testing.assert_array_equal(est.p, p)
    assert est.t == t
    np.testing.assert_array_equal(est.origin_lla, origin)


def _imu_covariance(block: np.ndarray) -> np.ndarray:
    """A 6x6 reading covariance: ``block`` for the accelerometer, a sane gyro block."""
    r = np.zeros((6, 6))
    r[:3, :3], r[3:, 3:] = block, 1e-4 * np.eye(3)
    return r


# --- IMU readings' own covariances ----------------------------------------------------------------
@pytest.mark.parametrize("name", list(BAD_3X3))
def test_a_bad_reading_covariance_is_refused_counted_and_changes_nothing(name):
    est = _moving()
    before = _snapshot(est)
    result = est.step(40 * 0.005, *_reading(40), _imu_covariance(BAD_3X3[name]))
    assert (result.status, result.reason) == ("rejected", "bad_covariance")
    assert est.counters["bad_covariance"] == 1 and sum(est.counters.values()) == 1
    _assert_untouched(est, before)
    assert est.step(40 * 0.005, *_reading(40)).status == "updated"  # the same stamp is still free


def test_a_reading_covariance_beyond_its_ceiling_is_clamped_to_it_under_clamp():
    config = EstimatorConfig(covariance_policy="clamp")
    huge, at_ceiling = _moving(config), _moving(config)
    ceiling = np.diag([1e3**2] * 3 + [1e2**2] * 3)  # accel_noise_std_m_s2's and gyro_noise_std_rad_s's
    assert huge.step(0.2, *_reading(40), 1e20 * np.eye(6)).status == "updated"
    assert at_ceiling.step(0.2, *_reading(40), ceiling).status == "updated"
    assert huge.counters["clamped"] == 1 and at_ceiling.counters["clamped"] == 0
    np.testing.assert_array_equal(huge.p, at_ceiling.p)
    np.testing.assert_array_equal(huge.x, at_ceiling.x)
    # and the structure is never clamped: an indefinite one is refused under clamp too
    before = _snapshot(huge)
    assert huge.step(0.205, *_reading(41), _imu_covariance(INDEFINITE)).reason == "bad_covariance"
    _assert_untouched(huge, before)


def test_a_valid_reading_covariance_is_used_bit_for_bit():
    r = np.diag([0.01] * 3 + [1e-4] * 3)
    r[0, 1] = r[1, 0] = 0.004
    given, same = _moving(), _moving()
    given.step(0.2, *_reading(40), r)
    same.step(0.2, *_reading(40), r.copy())
    np.testing.assert_array_equal(given.p, same.p)
    assert given.counters["clamped"] == 0 and given.counters["bad_covariance"] == 0


# --- aiding covariances, negative stds ----------------------------------------------------------------
@pytest.mark.parametrize("name", list(BAD_3X3))
def test_a_bad_fix_covariance_is_refused_counted_and_changes_nothing(name):
    est = _moving()
    before = _snapshot(est)
    result = est.fuse(est.aiding.fix(est.t, LAT, LON, H, BAD_3X3[name]))
    assert (result.status, result.reason) == ("rejected", "bad_covariance")
    counts = est.aiding_counters["gnss_position"]
    assert counts["received"] == 1 and counts["bad_covariance"] == 1 and counts["applied"] == 0
    _assert_untouched(est, before)


def test_a_fix_covariance_beyond_1e4_m_is_clamped_to_it_under_clamp():
    config = EstimatorConfig(covariance_policy="clamp")
    huge, at_ceiling = _moving(config), _moving(config)
    assert huge.fuse(huge.aiding.fix(huge.t, LAT, LON, H, 1e20 * np.eye(3))).status == "applied"
    ceiling = at_ceiling.aiding.fix(at_ceiling.t, LAT, LON, H, 1e8 * np.eye(3))  # (1e4 m)^2
    assert at_ceiling.fuse(ceiling).status == "applied"
    assert huge.aiding_counters["gnss_position"]["clamped"] == 1
    assert at_ceiling.aiding_counters["gnss_position"]["clamped"] == 0
    np.testing.assert_array_equal(huge.p, at_ceiling.p)


def test_a_negative_floor_raised_variance_is_still_refused():
    # gnss_std_floor_m raises a small variance; it must not turn a negative one into a valid one
    est = _moving(EstimatorConfig(gnss_std_floor_m=1.0))
    before = _snapshot(est)
    assert est.fuse(est.aiding.fix(est.t, LAT, LON, H, np.diag([-4.0, 1.0, 1.0]))).reason == "bad_covariance"
    _assert_untouched(est, before)


@pytest.mark.parametrize("make", [
    lambda est: est.aiding.wheel_speed(est.t, 1.0, -0.1),
    lambda est: est.aiding.heading(est.t, 0.3, LAT, LON, -0.05),
    lambda est: est.aiding.wheel.forward_speed(est.t, 1.0, -0.1),
])
def test_a_negative_std_is_refused_never_taken_by_its_absolute_value(make):
    est = _moving()
    est.startup.heading_aligned = True  # a heading is then an update, not the first alignment
    before = _snapshot(est)
    obs = make(est)
    result = est.fuse(obs)
    assert (result.status, result.reason) == ("rejected", "bad_covariance")
    assert est.aiding_counters[obs.sensor]["bad_covariance"] == 1
    _assert_untouched(est, before)


# --- geodetic ranges, the datum and the start ---------------------------------------------------------
@pytest.mark.parametrize(("lat", "h"), [(91.0 * DEG, H), (-90.5 * DEG, H), (LAT, 1e7), (LAT, -2000.0)])
def test_a_fix_beyond_the_earth_is_refused_and_sets_no_datum_and_no_start(lat, h):
    est = Estimator(EstimatorConfig(datum="first_fix", init_position="first_fix"))
    origin = est.origin_lla.copy()
    result = est.fuse(est.aiding.fix(0.0, lat, LON, h, np.eye(3)))
    assert (result.status, result.reason) == ("rejected", "out_of_range")
    counts = est.aiding_counters["gnss_position"]
    assert counts["out_of_range"] == 1 and counts["not_initialised"] == 0
    np.testing.assert_array_equal(est.origin_lla, origin)
    assert est.startup.awaiting_fix and est.startup.awaiting_datum
    assert est.step(0.0, *_reading(0)).status == "initialising"  # still waiting for a fix
    # the next good fix sets both
    good = est.fuse(est.aiding.fix(0.005, 10.0 * DEG, 20.0 * DEG, 50.0, np.eye(3)))
    assert good.reason == "not_initialised"
    # (through ECEF and back: the height to 1e-9 m)
    np.testing.assert_allclose(est.origin_lla, [10.0 * DEG, 20.0 * DEG, 50.0], rtol=1e-12, atol=1e-8)
    assert est.step(0.01, *_reading(2)).status == "initialised"


def test_a_fix_beyond_the_earth_is_refused_once_running():
    est = _moving()
    before = _snapshot(est)
    assert est.fuse(est.aiding.fix(est.t, 91.0 * DEG, LON, H, np.eye(3))).reason == "out_of_range"
    assert est.fuse(est.aiding.fix(est.t, LAT, LON, 1e7, np.eye(3))).reason == "out_of_range"
    assert est.aiding_counters["gnss_position"]["out_of_range"] == 2
    _assert_untouched(est, before)


@pytest.mark.parametrize("speed", [1e6, -3001.0, math.inf])
def test_a_wheel_speed_past_any_vehicles_is_refused_and_one_below_is_not(speed):
    """A wheel speed (or a velocity component) past WHEEL_SPEED_MAX_M_S, 3000 m/s, is refused
    ``out_of_range`` (``non_finite`` for an infinite one), never gated and then recovered as a
    sensor the estimate disagrees with (a 1e6 m/s stream took the filter 3e7 m away); 2999 m/s is
    judged by the gate as any other."""
    est = _moving()
    before = _snapshot(est)
    wanted = "non_finite" if math.isinf(speed) else "out_of_range"
    assert est.fuse(est.aiding.wheel_speed(est.t, speed, 0.1)).reason == wanted
    assert est.fuse(est.aiding.wheel_velocity(est.t, np.array([1.0, speed, 0.0]), np.eye(3))).reason == wanted
    assert est.aiding_counters["wheel_velocity"][wanted] == 2
    _assert_untouched(est, before)
    assert est.fuse(est.aiding.wheel_speed(est.t, 2999.0, 0.1)).reason not in ("out_of_range", "non_finite")


def test_a_first_fix_of_covariance_1e16_starts_nothing_or_starts_positive_definite():
    refused = Estimator(EstimatorConfig(datum="first_fix", init_position="first_fix"))
    origin = refused.origin_lla.copy()
    assert refused.fuse(refused.aiding.fix(0.0, LAT, LON, H, 1e16 * np.eye(3))).reason == "bad_covariance"
    np.testing.assert_array_equal(refused.origin_lla, origin)
    assert refused.startup.awaiting_fix and refused.startup.awaiting_datum
    clamped = Estimator(EstimatorConfig(init_position="first_fix", covariance_policy="clamp"))
    assert clamped.fuse(clamped.aiding.fix(0.0, LAT, LON, H, 1e16 * np.eye(3))).reason == "not_initialised"
    assert clamped.aiding_counters["gnss_position"]["clamped"] == 1
    for k in range(200):
        clamped.step(k * 0.005, *_reading(k))
    assert np.linalg.eigvalsh(clamped.p).min() > 0.0
    position_std = np.sqrt(np.diag(clamped.p)[:3])
    assert np.all(position_std < 1.01e4) and np.all(position_std > 0.99e4)  # the ceiling's 1e4 m


def test_initial_stds_beyond_their_ceilings_are_configuration_errors():
    with pytest.raises(ConfigError, match="initial_position_std_m"):
        EstimatorConfig(initial_position_std_m=1e7)
    with pytest.raises(ConfigError, match="fix_height_range_m"):
        EstimatorConfig(fix_height_range_m=[20000.0, -1000.0])
    with pytest.raises(ConfigError, match="covariance_policy"):
        EstimatorConfig(covariance_policy="abs")
    # at the ceiling the start is positive definite and stays so through steps and a fix
    est = _moving(EstimatorConfig(initial_position_std_m=1e5), steps=200)
    est.fuse(est.aiding.fix(est.t, LAT, LON, H, np.eye(3)))
    assert np.linalg.eigvalsh(est.p).min() > 0.0 and est.covariance_repairs == 0


# --- the ROS conversion path (the runner) ---------------------------------------------------------
def _imu(k: int, accel_covariance=None) -> Imu:
    stamp = cv.nanoseconds_to_stamp(T0_NS + k * 10_000_000)
    return cv.fill_imu(Imu(), (0.0, 0.0, G), (0.0, 0.0, 0.0), *stamp, "imu_link", accel_covariance)


def _fix(k: int, lat_deg=55.0, h=200.0, covariance=(1.0, 0, 0, 0, 1.0, 0, 0, 0, 4.0)) -> NavSatFix:
    msg = NavSatFix()
    msg.header.stamp.sec, msg.header.stamp.nanosec = cv.nanoseconds_to_stamp(T0_NS + k * 10_000_000)
    msg.header.frame_id = "gnss_antenna"
    msg.latitude, msg.longitude, msg.altitude = float(lat_deg), 37.0, float(h)
    msg.position_covariance = [float(c) for c in covariance]
    msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_KNOWN
    return msg


def _runner(steps: int = 20, options=None, **config) -> EstimatorRunner:
    runner = EstimatorRunner(EstimatorConfig(**config), NodeOptions(**(options or {})))
    for k in range(steps):
        runner.process(_imu(k))
    return runner


ROS_BAD = [name for name in BAD_3X3 if name != "asymmetric"]
"""The conversions symmetrise a message's covariance (``(C + C^T) / 2``, their documented contract,
test_fuzz_node): an asymmetric one reaches the core as its average, judged as any other."""


@pytest.mark.parametrize("name", ROS_BAD)
def test_a_bad_fix_covariance_in_a_navsatfix_is_refused_by_the_core(name):
    runner = _runner()
    before = _snapshot(runner.estimator)
    result = runner.process_input("fix", _fix(19, covariance=BAD_3X3[name].reshape(-1)))
    assert (result.status, result.reason) == ("rejected", "bad_covariance")
    assert runner.estimator.aiding_counters["gnss_position"]["bad_covariance"] == 1
    _assert_untouched(runner.estimator, before)


@pytest.mark.parametrize("name", ROS_BAD)
def test_a_bad_accelerometer_covariance_in_an_imu_message_is_refused(name):
    runner = _runner(options={"use_message_covariance": True})
    before = _snapshot(runner.estimator)
    result = runner.process(_imu(20, BAD_3X3[name].reshape(-1)))
    assert result.reason == "bad_covariance"
    assert runner.rejection_counts()["bad_covariance"] == 1
    _assert_untouched(runner.estimator, before)


def test_an_asymmetric_message_covariance_is_judged_by_its_average():
    runner = _runner()
    before = _snapshot(runner.estimator)
    # upper triangle 3, lower -1: the average has off-diagonals 1 beside variances 1, not positive definite
    garbled = np.eye(3) + 3.0 * np.triu(np.ones((3, 3)), 1) - np.tril(np.ones((3, 3)), -1)
    result = runner.process_input("fix", _fix(19, covariance=garbled.reshape(-1)))
    assert (result.status, result.reason) == ("rejected", "bad_covariance")
    _assert_untouched(runner.estimator, before)


@pytest.mark.parametrize(("lat_deg", "h"), [(91.0, 200.0), (55.0, 1e7)])
def test_a_navsatfix_beyond_the_earth_moves_no_origin(lat_deg, h):
    runner = EstimatorRunner(EstimatorConfig(datum="first_fix"), NodeOptions())
    origin = runner.estimator.origin_lla.copy()
    result = runner.process_input("fix", _fix(0, lat_deg, h))
    assert (result.status, result.reason, result.origin) == ("rejected", "out_of_range", None)
    assert runner.aiding_counters["fix"]["out_of_range"] == 1
    np.testing.assert_array_equal(runner.estimator.origin_lla, origin)
    assert "none yet" in runner.world_origin()


def test_a_negative_wheel_variance_in_an_odometry_message_is_refused():
    runner = _runner()
    before = _snapshot(runner.estimator)
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = cv.nanoseconds_to_stamp(T0_NS + 19 * 10_000_000)
    msg.child_frame_id = "base_link"
    msg.twist.twist.linear.x = 1.0
    msg.twist.covariance = np.diag([-0.01, 1e6, 1e6, 1e6, 1e6, 1e3]).reshape(-1)
    result = runner.process_input("wheel_odometry", msg)
    assert (result.status, result.reason) == ("rejected", "bad_covariance")
    assert runner.estimator.aiding_counters["wheel_velocity"]["bad_covariance"] == 1
    _assert_untouched(runner.estimator, before)


def test_set_pose_refuses_or_clamps_a_position_std_beyond_1e5_m():
    runner = _runner()
    cov = np.diag([1e12, 1e12, 1e12, 0.01, 0.01, 0.01]).reshape(-1)  # 1e6 m
    with pytest.raises(ValueError, match="beyond"):
        runner.set_pose([0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], cov)
    clamping = _runner(covariance_policy="clamp")
    clamping.set_pose([0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], cov)
    np.testing.assert_array_equal(clamping.pending_pose.position_std_m, [1e5] * 3)
    clamping.process(_imu(20))
    assert np.linalg.eigvalsh(clamping.estimator.p).min() > 0.0


def test_a_diagonal_covariance_has_the_general_paths_verdict() -> None:
    """check_covariance's plain-float path for one filter's diagonal covariance
    (validation._check_diagonal, taken with plain-float bounds) against the general path (taken with
    numpy-float bounds, which the fast path does not accept): the same refusal, the same clamping,
    the same covariance, for variances across the whole float range, at and around the bounds, zero,
    negative, NaN, inf, on 1 to 3 axes, and with off-diagonal entries (zero, -0.0, small, NaN)."""
    floor, ceiling = 1e-4, 1e3  # wheel_default_std_m_s's range, m/s
    edges = [floor * floor, ceiling * ceiling]
    variances = [0.0, -0.0, -1.0, math.nan, math.inf, -math.inf, 5e-324, 2.2e-308, 1e-300,
                 1.7976931348623157e308,
                 *edges, *(np.nextafter(e, 0.0) for e in edges), *(np.nextafter(e, math.inf) for e in edges),
                 *np.geomspace(1e-12, 1e9, 60).tolist()]
    rng = np.random.default_rng(3)
    matrices = [np.array([[v]]) for v in variances]
    for size in (2, 3):
        for _ in range(300):
            r = np.diag(rng.choice(np.array(variances), size))
            if rng.random() < 0.3:  # an off-diagonal pair: the general path's to judge
                r[0, 1] = r[1, 0] = rng.choice([-0.0, 1e-3, math.nan])
            matrices.append(r)
    seen = set()
    for r in matrices:
        for bounds in ((floor, ceiling), (floor, None), (0.0, None)):
            for policy in ("refuse", "clamp"):
                fast = check_covariance(r, bounds[0], bounds[1], policy)
                general = check_covariance(r, np.float64(bounds[0]),
                                           None if bounds[1] is None else np.float64(bounds[1]), policy)
                assert (fast.refusal, fast.clamped) == (general.refusal, general.clamped), (r, bounds, policy)
                if general.covariance is None:
                    assert fast.covariance is None
                else:
                    assert fast.covariance.tobytes() == general.covariance.tobytes()
                    assert (fast.covariance is r) == (general.covariance is r)
                seen.add((r.shape[0], general.refusal, general.clamped))
    outcomes = {(None, False), ("bad_covariance", False), (None, True)}
    assert seen == {(size, *outcome) for size in (1, 2, 3) for outcome in outcomes}  # every outcome met
    # an empty matrix is the general path's to refuse (the plain-float path took it for valid)
    for bounds in ((floor, ceiling), (floor, None)):
        assert check_covariance(np.zeros((0, 0)), *bounds, "refuse").refusal == "bad_covariance"
