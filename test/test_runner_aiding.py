"""The estimator runner's aiding inputs (no ROS graph): each message kind converted into the core's
observation (its numbers against closed forms), each refusal counted with its reason and leaving the
state untouched, the per-input stamps, the world frame's origin, and the per-input diagnostics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus

from sins_ukf_core.config import EstimatorConfig
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.diagnostics import DiagnosticsReport
from sins_ukf_ros.params import NodeOptions
from sins_ukf_ros.runner import EstimatorRunner

G = 9.81
NS = 1_000_000_000
T0_NS = 1000 * NS
LAT_DEG, LON_DEG, H_M = 55.0, 37.0, 200.0  # the configured origin (EstimatorConfig's defaults)
UNMEASURED = 1e6  # the drivers' "not measured" variance


def _imu(k: int, gyro=(0.0, 0.0, 0.0)) -> Imu:
    stamp = cv.nanoseconds_to_stamp(T0_NS + k * 10_000_000)
    return cv.fill_imu(Imu(), (0.0, 0.0, G), gyro, *stamp, "imu_link")


def _stamp(msg, stamp_ns: int):
    msg.header.stamp.sec, msg.header.stamp.nanosec = cv.nanoseconds_to_stamp(stamp_ns)
    return msg


def _fix(stamp_ns: int, lat=LAT_DEG, lon=LON_DEG, h=H_M, covariance=(1.0, 0, 0, 0, 1.0, 0, 0, 0, 4.0),
         kind=NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN, status=0) -> NavSatFix:
    msg = _stamp(NavSatFix(), stamp_ns)
    msg.header.frame_id = "gnss_antenna"
    msg.status.status = status
    msg.latitude, msg.longitude, msg.altitude = float(lat), float(lon), float(h)
    msg.position_covariance = [float(c) for c in covariance]
    msg.position_covariance_type = kind
    return msg


def _odometry(stamp_ns: int, v_b=(0.0, 0.0, 0.0), variances=(0.01, UNMEASURED, UNMEASURED),
              child="base_link", off_diagonal=0.0) -> Odometry:
    msg = _stamp(Odometry(), stamp_ns)
    msg.header.frame_id, msg.child_frame_id = "odom", child
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z = v_b
    cov = np.diag([*variances, UNMEASURED, UNMEASURED, 1e3])
    cov[0, 1] = cov[1, 0] = off_diagonal
    msg.twist.covariance = cov.reshape(-1)
    return msg


def fuse_fix(runner: EstimatorRunner, msg):
    return runner.process_input("fix", msg)


def fuse_gnss_velocity(runner: EstimatorRunner, msg):
    return runner.process_input("gnss_velocity", msg)


def fuse_wheel_odometry(runner: EstimatorRunner, msg):
    return runner.process_input("wheel_odometry", msg)


def _runner(steps: int = 50, gyro=(0.0, 0.0, 0.0), options=None, **config) -> EstimatorRunner:
    """A runner at rest at the configured origin, ``steps`` IMU readings at 100 Hz from ``T0_NS``."""
    runner = EstimatorRunner(EstimatorConfig(**config), NodeOptions(**(options or {})))
    for k in range(steps):
        runner.process(_imu(k, gyro))
    return runner


def _spy(runner: EstimatorRunner, monkeypatch) -> list:
    """The observations the runner hands ``Estimator.fuse``, recorded."""
    seen, fuse = [], runner.estimator.fuse
    monkeypatch.setattr(runner.estimator, "fuse", lambda obs: (seen.append(obs), fuse(obs))[1])
    return seen


NOW_NS = T0_NS + 49 * 10_000_000  # the newest reading of _runner()


# --- NavSatFix --------------------------------------------------------------------------------------
def _wgs84_ecef(lat_deg: float, lon_deg: float, h_m: float) -> np.ndarray:
    a, f = 6378137.0, 1.0 / 298.257223563
    e2 = f * (2.0 - f)
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    n = a / math.sqrt(1.0 - e2 * math.sin(lat) ** 2)
    return np.array([(n + h_m) * math.cos(lat) * math.cos(lon), (n + h_m) * math.cos(lat) * math.sin(lon),
                     (n * (1.0 - e2) + h_m) * math.sin(lat)])


@pytest.mark.parametrize(("kind", "expected"), [
    # KNOWN and APPROXIMATED: the matrix as NavSatFix states it (ENU, m^2); DIAGONAL_KNOWN: its diagonal
    (NavSatFix.COVARIANCE_TYPE_KNOWN, [[4.0, 1.0, 0.0], [1.0, 9.0, 0.5], [0.0, 0.5, 16.0]]),
    (NavSatFix.COVARIANCE_TYPE_APPROXIMATED, [[4.0, 1.0, 0.0], [1.0, 9.0, 0.5], [0.0, 0.5, 16.0]]),
    (NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN, [[4.0, 0.0, 0.0], [0.0, 9.0, 0.0], [0.0, 0.0, 16.0]]),
])
def test_a_fix_with_a_covariance_is_the_observation_of_that_covariance_in_enu(monkeypatch, kind, expected):
    runner = _runner(gnss_covariance_scale=2.0, initial_position_std_m=30.0)  # the fix 17 m away: inside
    seen, x = _spy(runner, monkeypatch), runner.estimator.x
    lat, lon, h = 55.0001, 37.0002, 201.5
    covariance = (4.0, 1.0, 0.0, 1.0, 9.0, 0.5, 0.0, 0.5, 16.0)
    result = fuse_fix(runner, _fix(NOW_NS, lat, lon, h, covariance, kind))
    assert result.status == "applied"
    (obs,) = seen
    assert obs.sensor == "gnss_position" and obs.t == pytest.approx(0.49, abs=1e-12)
    np.testing.assert_allclose(obs.r, 2.0 * np.array(expected), rtol=1e-15)  # times gnss_covariance_scale
    # The observation compares the state with the fix's own point (degrees read as degrees): its
    # prediction at the configured origin is the offset origin - fix, in ENU at the fix.
    offset_n = obs.predict(runner.estimator.model, x[None])[0]
    lat_r, lon_r = math.radians(lat), math.radians(lon)
    sin_lat, cos_lat, sin_lon, cos_lon = math.sin(lat_r), math.cos(lat_r), math.sin(lon_r), math.cos(lon_r)
    c_ne = np.array([[-sin_lon, cos_lon, 0.0], [-sin_lat * cos_lon, -sin_lat * sin_lon, cos_lat],
                     [cos_lat * cos_lon, cos_lat * sin_lon, sin_lat]])
    expected_n = c_ne @ (_wgs84_ecef(LAT_DEG, LON_DEG, H_M) - _wgs84_ecef(lat, lon, h))
    np.testing.assert_allclose(offset_n, expected_n, atol=0.05)  # the state drifted a little at rest
    assert abs(expected_n[0]) > 10.0 and abs(expected_n[1]) > 10.0  # a fix that is not the origin


@pytest.mark.parametrize("covariance", [[0.0] * 9, [-1.0] + [0.0] * 8, [1.0, 0, 0, 0, 1.0, 0, 0, 0, 4.0]])
def test_a_fix_of_unknown_covariance_gets_the_configured_std_counted_substituted(monkeypatch, covariance):
    # COVARIANCE_TYPE_UNKNOWN, whatever the array holds (a -1 in element 0 included)
    runner = _runner(gnss_default_std_m=[2.0, 3.0, 5.0])
    seen = _spy(runner, monkeypatch)
    result = fuse_fix(runner, _fix(NOW_NS, covariance=covariance, kind=NavSatFix.COVARIANCE_TYPE_UNKNOWN))
    assert result.status == "applied"
    np.testing.assert_array_equal(seen[0].r, np.diag([4.0, 9.0, 25.0]))
    counts = runner.estimator.aiding_counters["gnss_position"]
    assert counts["substituted"] == 1 and counts["bad_covariance"] == 0


def _assert_refused(runner: EstimatorRunner, result, kind: str, reason: str, x_before) -> None:
    assert result.rejected and result.reason == reason
    assert runner.aiding_counters[kind][reason] == 1
    np.testing.assert_array_equal(runner.estimator.x, x_before)


@pytest.mark.parametrize(("change", "reason"), [
    ({"status": NavSatStatus.STATUS_NO_FIX}, "no_fix"),
    ({"status": -5}, "no_fix"),  # below every status NavSatStatus defines
    ({"lat": 91.0}, "out_of_range"),
    ({"lon": -180.5}, "out_of_range"),
    ({"h": 2e7}, "out_of_range"),  # beyond initial_height_m's range
    ({"h": 1e300}, "out_of_range"),
    ({"kind": 7}, "bad_covariance_type"),
])
def test_a_fix_the_core_cannot_judge_is_refused_before_it_and_counted(change, reason):
    runner = _runner()
    x = runner.estimator.x
    _assert_refused(runner, fuse_fix(runner, _fix(NOW_NS, **change)), "fix", reason, x)
    assert runner.estimator.aiding_counters["gnss_position"]["received"] == 0  # never reached the core


def test_status_unknown_is_taken_as_robot_localization_takes_it():
    runner = _runner()
    assert fuse_fix(runner, _fix(NOW_NS, status=NavSatStatus.STATUS_UNKNOWN)).status == "applied"


@pytest.mark.parametrize(("change", "reason"), [
    ({"lat": math.nan}, "non_finite"), ({"lon": math.inf}, "non_finite"), ({"h": math.nan}, "non_finite"),
    ({"covariance": [-1.0] + [0.0] * 8}, "bad_covariance"),
    ({"covariance": [math.nan] * 9}, "bad_covariance")])
@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")  # the core's sin(inf), judged after
def test_what_the_core_judges_reaches_it_and_is_counted_there(change, reason):
    runner = _runner()
    x = runner.estimator.x
    result = fuse_fix(runner, _fix(NOW_NS, **change))
    assert result.rejected and result.reason == reason
    assert runner.estimator.aiding_counters["gnss_position"][reason] == 1
    np.testing.assert_array_equal(runner.estimator.x, x)


def test_stamps_per_sensor_a_zero_or_backward_stamp_is_refused_and_a_far_one_does_not_block():
    runner = _runner()
    x = runner.estimator.x
    _assert_refused(runner, fuse_fix(runner, _fix(0)), "fix", "zero_stamp", x)
    assert fuse_fix(runner, _fix(NOW_NS - 100_000_000)).status == "applied"  # 0.1 s late: from the history
    x = runner.estimator.x
    _assert_refused(runner, fuse_fix(runner, _fix(NOW_NS - 100_000_000)), "fix", "stale_stamp", x)
    assert fuse_fix(runner, _fix(NOW_NS - 200_000_000)).reason == "stale_stamp"
    assert runner.aiding_counters["fix"]["stale_stamp"] == 2
    # another sensor's time is its own: an odometry stamped before the last fix is taken
    assert fuse_wheel_odometry(runner, _odometry(NOW_NS - 150_000_000)).status == "applied"
    # a stamp an hour ahead is refused by the core (a suspected clock jump) and holds back nothing
    assert fuse_fix(runner, _fix(NOW_NS + 3600 * NS)).reason == "clock_jump"
    assert fuse_fix(runner, _fix(NOW_NS)).status == "applied"
    assert runner.aiding_counters["fix"]["received"] == 6
    # a reset starts the stamps again (a bag played once more)
    runner.reset()
    for k in range(5):
        runner.process(_imu(k))
    assert fuse_fix(runner, _fix(T0_NS + 40_000_000)).status == "applied"


# --- wheel odometry --------------------------------------------------------------------------------
def _moving_runner(**config) -> EstimatorRunner:
    # body x East at 1 m/s and y North at 2 m/s (yaw 0): v_b = (1, 2, 0) m/s
    return _runner(initial_velocity_enu_m_s=[1.0, 2.0, 0.0], initial_rpy_deg=[0.0, 0.0, 0.0], **config)


def test_odometry_that_measures_only_the_forward_speed_is_a_wheel_speed(monkeypatch):
    runner = _moving_runner()
    seen, x = _spy(runner, monkeypatch), runner.estimator.x
    assert fuse_wheel_odometry(runner, _odometry(NOW_NS, v_b=(1.05, 7.0, -3.0))).status == "applied"
    (obs,) = seen
    assert obs.sensor == "wheel_velocity"
    np.testing.assert_array_equal(obs.y, [1.05])  # vy, vz (variance 1e6) left out, whatever they say
    np.testing.assert_allclose(obs.r, [[0.01]], rtol=1e-12)
    # it predicts the forward component of the body velocity
    np.testing.assert_allclose(obs.predict(runner.estimator.model, x[None])[0], [1.0], atol=0.01)


def test_odometry_that_measures_more_is_the_body_velocity_of_those_axes(monkeypatch):
    runner = _moving_runner()
    seen, x = _spy(runner, monkeypatch), runner.estimator.x
    msg = _odometry(NOW_NS, v_b=(1.0, 2.0, 9.0), variances=(0.01, 0.04, UNMEASURED), off_diagonal=0.005)
    assert fuse_wheel_odometry(runner, msg).status == "applied"
    (obs,) = seen
    np.testing.assert_array_equal(obs.y, [1.0, 2.0])
    np.testing.assert_allclose(obs.r, [[0.01, 0.005], [0.005, 0.04]], rtol=1e-12)
    np.testing.assert_allclose(obs.predict(runner.estimator.model, x[None])[0], [1.0, 2.0],
                               atol=0.01)


def test_odometry_of_unknown_covariance_measures_every_axis_with_the_configured_std(monkeypatch):
    runner = _moving_runner(wheel_default_std_m_s=0.3)
    seen = _spy(runner, monkeypatch)
    msg = _odometry(NOW_NS, v_b=(1.0, 2.0, 0.0))
    msg.twist.covariance = np.zeros(36)
    assert fuse_wheel_odometry(runner, msg).status == "applied"
    np.testing.assert_array_equal(seen[0].y, [1.0, 2.0, 0.0])
    np.testing.assert_allclose(seen[0].r, 0.09 * np.eye(3), rtol=1e-12)
    assert runner.estimator.aiding_counters["wheel_velocity"]["substituted"] == 1


def test_odometry_in_an_unexpected_frame_or_measuring_nothing_is_refused():
    runner = _runner(options={"wheel_frame_id": "rear_axle"})
    x = runner.estimator.x
    _assert_refused(runner, fuse_wheel_odometry(runner, _odometry(NOW_NS, child="odom")), "wheel_odometry",
                    "unexpected_frame", x)
    unmeasured = _odometry(NOW_NS, variances=(UNMEASURED, UNMEASURED, UNMEASURED))
    _assert_refused(runner, fuse_wheel_odometry(runner, unmeasured), "wheel_odometry", "unmeasured", x)
    assert runner.estimator.aiding_counters["wheel_velocity"]["received"] == 0
    assert fuse_wheel_odometry(runner, _odometry(NOW_NS, child="rear_axle")).status == "applied"
    assert fuse_wheel_odometry(runner, _odometry(NOW_NS + 1, child="base_link")).status == "pending"
    # with no wheel frame configured, an empty child_frame_id is not taken for one
    runner = _runner()
    assert fuse_wheel_odometry(runner, _odometry(NOW_NS, child="")).reason == "unexpected_frame"


def test_base_link_odometry_is_carried_to_the_odometer_point_with_the_estimated_rate(monkeypatch):
    """Turning at 0.5 rad/s about z with the odometer 0.4 m to the left of base_link's origin: the
    odometer's point moves at v - 0.2 m/s forward (w x l = (0, 0, 0.5) x (0, 0.4, 0) = (-0.2, 0, 0));
    a twist in the odometer's own frame is that point's already."""
    runner = _runner(gyro=(0.0, 0.0, 0.5), wheel_lever_arm_m=[0.0, 0.4, 0.0],
                     options={"wheel_frame_id": "rear_axle"})
    seen = _spy(runner, monkeypatch)
    fuse_wheel_odometry(runner, _odometry(NOW_NS, v_b=(1.0, 0.0, 0.0)))
    fuse_wheel_odometry(runner, _odometry(NOW_NS + 1, v_b=(1.0, 0.0, 0.0), child="rear_axle"))
    # the estimated rate: the reading less the Earth's rate (7.3e-5 rad/s) in body axes
    np.testing.assert_allclose(seen[0].y, [0.8], atol=1e-4)
    np.testing.assert_array_equal(seen[1].y, [1.0])


# --- GNSS velocity ------------------------------------------------------------------------------------
def test_a_gnss_velocity_is_the_enu_observation_with_its_covariance(monkeypatch):
    runner = _moving_runner(gnss_velocity_default_std_m_s=0.5)
    seen, x = _spy(runner, monkeypatch), runner.estimator.x
    msg = _stamp(TwistWithCovarianceStamped(), NOW_NS)
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z = 1.0, 2.0, 0.0
    cov = np.zeros((6, 6))
    cov[:3, :3] = [[0.01, 0.002, 0.0], [0.002, 0.02, 0.0], [0.0, 0.0, 0.09]]
    msg.twist.covariance = cov.reshape(-1)
    assert fuse_gnss_velocity(runner, msg).status == "applied"
    msg = _stamp(msg, NOW_NS + 1)
    msg.twist.covariance = np.zeros(36)
    assert fuse_gnss_velocity(runner, msg).status == "pending"
    first, unknown = seen
    assert first.sensor == "gnss_velocity"
    np.testing.assert_array_equal(first.y, [1.0, 2.0, 0.0])
    np.testing.assert_allclose(first.r, cov[:3, :3], rtol=1e-15)
    np.testing.assert_allclose(unknown.r, 0.25 * np.eye(3), rtol=1e-15)
    assert runner.estimator.aiding_counters["gnss_velocity"]["substituted"] == 1
    # predicted as the ENU velocity (the start's, 1 East 2 North)
    np.testing.assert_allclose(first.predict(runner.estimator.model, x[None])[0], [1.0, 2.0, 0.0],
                               atol=0.01)


# --- the world frame's origin, the age, the diagnostics ------------------------------------------------
def test_the_first_fix_sets_the_datum_before_any_imu_message_and_says_so():
    runner = EstimatorRunner(EstimatorConfig(datum="first_fix", init_position="first_fix"), NodeOptions())
    assert "the first fix (datum first_fix), none yet" in runner.world_origin()
    result = fuse_fix(runner, _fix(T0_NS, 45.5, 9.25, 120.0))
    assert result.reason == "not_initialised" and result.origin is not None  # the core waits for the IMU
    assert "45.5000000 deg, 9.2500000 deg, 120.000 m (the first fix)" in result.origin
    np.testing.assert_allclose(runner.estimator.origin_lla, [math.radians(45.5), math.radians(9.25), 120.0])
    assert runner.epoch_ns == T0_NS  # the first stamp seen
    assert fuse_fix(runner, _fix(T0_NS + 1, 46.0, 9.0, 0.0)).origin is None  # once
    out = runner.process(_imu(1)).output
    np.testing.assert_allclose(out.odometry.position, [0.0, 0.0, 0.0], atol=1e-6)  # started at that fix
    assert "initial_latitude_deg" in EstimatorRunner(EstimatorConfig(), NodeOptions()).world_origin()


def test_diagnostics_of_each_aiding_input_the_node_takes():
    now = [0.0]
    runner = _runner(options={"use_wheel_odometry": True})
    report = DiagnosticsReport(runner, clock=lambda: now[0])
    values = dict(report.report()[2])
    # use_fix by default, wheel odometry asked for, gnss/vel not taken
    assert values["fix: messages received"] == values["wheel/odometry: messages received"] == "0"
    assert not any(key.startswith("gnss/vel") for key in values)
    assert values["fix: age of the last message (s)"] == ""
    fuse_fix(runner, _fix(NOW_NS - 200_000_000, kind=NavSatFix.COVARIANCE_TYPE_UNKNOWN))
    fuse_fix(runner, _fix(NOW_NS, status=-1))
    for k in range(50, 150):  # the fixes stop, the IMU runs on for one second
        runner.process(_imu(k))
    now[0] = 1.0
    level, message, values = report.report()
    values = {key[len("fix: "):]: value for key, value in values if key.startswith("fix: ")}
    # a sensor that sends nothing (the wheels) changes no level
    assert (level, message) == (DiagnosticsReport.OK, "running")
    assert values["messages received"] == "2" and values["applied"] == "1"
    assert values["late (decided from the history)"] == "1"
    assert values["covariance substituted"] == "1" and values["refused: no_fix"] == "1"
    assert values["refused: stale_stamp"] == values["gated"] == values["refused: too_old"] == "0"
    assert 0.0 <= float(values["last normalised innovation"]) < 1.0  # a fix where the filter is
    assert float(values["age of the last message (s)"]) == pytest.approx(1.0, abs=1e-9)
    assert values["frame_id"] == "gnss_antenna"
    # a period of nothing but refusals warns
    fuse_fix(runner, _fix(T0_NS + 149 * 10_000_000, status=-1))
    runner.process(_imu(150))
    now[0] = 2.0
    level, message, _ = report.report()
    assert level == DiagnosticsReport.WARN and message.startswith("fix: none applied in the last period")
    runner.process(_imu(151))
    now[0] = 3.0
    assert report.report()[:2] == (DiagnosticsReport.OK, "running")
