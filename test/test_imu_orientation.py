"""The Imu messages' own orientation as a heading (``use_imu_orientation``, no ROS graph): base_link's
yaw read through the mounting against a closed form, the first one aligning the heading, a turning
IMU's yaw held to its AHRS's through a wrong start, the refusals and the interval counted, the CDR
path equal to the message's, and the diagnostics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sensor_msgs.msg import Imu

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.measurements.heading import yaw_enu
from sins_ukf_ros import cdr
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.diagnostics import DiagnosticsReport
from sins_ukf_ros.params import NodeOptions
from sins_ukf_ros.runner import EstimatorRunner

G = 9.81
NS = 1_000_000_000
T0_NS = 1000 * NS
DT_NS = 10_000_000  # 100 Hz
YAW_VARIANCE = 1e-4  # (0.01 rad)^2, the messages' stated yaw variance


def _q_zyx(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """``q = q_z(yaw) q_y(pitch) q_x(roll)`` (scalar first), written out here, not the core's."""
    cy, sy, cp, sp = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(pitch / 2), math.sin(pitch / 2)
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    return np.array([cy * cp * cr + sy * sp * sr, cy * cp * sr - sy * sp * cr,
                     cy * sp * cr + sy * cp * sr, sy * cp * cr - cy * sp * sr])


def _c_zyx(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """``R_z(yaw) R_y(pitch) R_x(roll)``, the rotation ``_q_zyx`` is, as matrices."""
    cy, sy, cp, sp, cr, sr = (f(a) for a in (yaw, pitch, roll) for f in (math.cos, math.sin))
    r_z = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    r_y = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    r_x = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return r_z @ r_y @ r_x


def _imu(k: int, q_n_imu=(1.0, 0.0, 0.0, 0.0), gyro=(0.0, 0.0, 0.0), covariance=None,
         accel=(0.0, 0.0, G)) -> Imu:
    msg = cv.fill_imu(Imu(), accel, gyro, *cv.nanoseconds_to_stamp(T0_NS + k * DT_NS), "imu_link")
    w, x, y, z = (float(c) for c in q_n_imu)
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = x, y, z, w
    cov = [0.0] * 8 + [YAW_VARIANCE] if covariance is None else covariance
    msg.orientation_covariance = [float(c) for c in cov]
    return msg


def _runner(options=None, **config) -> EstimatorRunner:
    opts = {"use_imu_orientation": True, "imu_orientation_interval_s": 0.0, **(options or {})}
    return EstimatorRunner(EstimatorConfig(**config), NodeOptions(**opts))


def _yaw(runner: EstimatorRunner) -> float:
    """The estimate's base_link yaw in ENU at its position, rad."""
    solution = runner.estimator.solution()
    lat, lon = solution.lla[:2]
    c_ne = earth.dcm_ecef_from_enu(lat, lon).T
    return float(yaw_enu(c_ne @ quat.to_dcm(runner.estimator.x[runner.estimator.model.layout.state.q_eb])))


def _wrapped(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


@pytest.mark.parametrize(("mount_yaw_deg", "offset_deg"), [(0.0, 0.0), (90.0, 0.0), (-30.0, 12.5)])
def test_the_first_orientation_sets_base_links_yaw_through_the_mounting(mount_yaw_deg, offset_deg):
    # A tilted IMU (roll 20, pitch -10 deg, yaw 130 deg). base_link's x axis is the IMU axes'
    # direction (cos m, -sin m, 0) for a mounting yaw m (imu_rotation_rpy_deg turns the IMU's axes into
    # base_link's); its yaw in ENU, plus the offset, is base_link's heading (for m = 0: 130 deg).
    roll, pitch, imu_yaw = math.radians(20.0), math.radians(-10.0), math.radians(130.0)
    runner = _runner({"imu_yaw_offset_deg": offset_deg}, imu_rotation_rpy_deg=[0.0, 0.0, mount_yaw_deg],
                     initial_rpy_deg=[0.0, 0.0, -70.0])
    msg = _imu(0, _q_zyx(imu_yaw, pitch, roll))
    assert runner.process(msg).status == "initialised"
    mount = math.radians(mount_yaw_deg)
    x_n = _c_zyx(imu_yaw, pitch, roll) @ np.array([math.cos(mount), -math.sin(mount), 0.0])
    expected = _wrapped(math.atan2(x_n[1], x_n[0]) + math.radians(offset_deg))
    if mount_yaw_deg == 0.0:
        assert expected == pytest.approx(imu_yaw, abs=1e-12)
    assert _wrapped(_yaw(runner) - expected) == pytest.approx(0.0, abs=1e-9)
    core = runner.estimator.aiding_counters["heading"]
    assert core["aligned"] == 1 and core["applied"] == 0
    # the yaw's variance is the message's: the multiplicative error about the vertical (body axes)
    e = runner.estimator
    p_error = e.model.error_covariance(e.x, e.p)[e.model.multiplicative_layout.error.q_eb][
        :, e.model.multiplicative_layout.error.q_eb]
    up_e = earth.dcm_ecef_from_enu(*e.solution().lla[:2])[:, 2]
    up_b = quat.rotate(quat.conjugate(e.x[e.model.layout.state.q_eb]), up_e)
    assert up_b @ p_error @ up_b == pytest.approx(YAW_VARIANCE, rel=1e-9)
    # the next one is an update
    assert runner.process(_imu(1, _q_zyx(imu_yaw, pitch, roll))).status == "updated"
    assert core["applied"] == 1


def _turning(k: int) -> tuple[float, float]:
    """A turn in place, yaw rate 0.6 sin(0.4 t) rad/s: (rate, yaw - its start), rad/s and rad."""
    t = k * DT_NS * 1e-9
    return 0.6 * math.sin(0.4 * t), 1.5 * (1.0 - math.cos(0.4 * t))


@pytest.mark.parametrize("use_imu_orientation", [True, False])
def test_a_turning_imus_yaw_follows_its_ahrs_from_a_wrong_start(use_imu_orientation):
    # Rest at 55 deg N (the configured start), turning about the vertical at a varying rate; the
    # configured yaw is 40 deg off the AHRS's. The gyro reads the turn plus the Earth's rate.
    yaw0 = math.radians(40.0)
    runner = _runner({"use_imu_orientation": use_imu_orientation, "imu_orientation_interval_s": 0.1},
                     initial_rpy_deg=[0.0, 0.0, 0.0], initial_attitude_std_deg=[1.0, 1.0, 5.0])
    lat = math.radians(runner.config.initial_latitude_deg)
    errors = []
    for k in range(1500):
        rate, turned = _turning(k)
        yaw = yaw0 + turned
        # the Earth's rate in ENU (0, W cos lat, W sin lat) in the turning body's axes
        w_ie_n = earth.OMEGA_IE_RAD_S * np.array([0.0, math.cos(lat), math.sin(lat)])
        c_nb = quat.to_dcm(_q_zyx(yaw, 0.0, 0.0))
        gyro = c_nb.T @ w_ie_n + np.array([0.0, 0.0, rate])
        result = runner.process(_imu(k, _q_zyx(yaw, 0.0, 0.0), gyro))
        assert not result.rejected
        errors.append(abs(_wrapped(_yaw(runner) - yaw)))
    received = runner.aiding_counters["imu_orientation"]["received"]
    if use_imu_orientation:
        assert max(errors) < 1e-6 + 0.02 and errors[-1] < 0.01  # aligned at once, then held
        assert received == 150  # one per 0.1 s of 15 s
        assert runner.estimator.aiding_counters["heading"]["applied"] == 149
    else:
        assert min(errors) > math.radians(39.0) and received == 0  # integrated from the wrong start


@pytest.mark.parametrize(("orientation", "covariance", "reason"), [
    ((1.0, 0.0, 0.0, 0.0), [-1.0] + [0.0] * 8, "no_orientation"),  # REP 145: no orientation
    ((0.0, 0.0, 0.0, 0.0), None, "no_orientation"),  # the field's default: never filled
    ((2.0, 0.0, 0.0, 0.0), None, "not_a_rotation"),
    ((math.inf, 0.0, 0.0, 0.0), None, "not_a_rotation"),
    # a yaw not measured (an IMU without a magnetometer): float32's largest, as drivers mark it
    ((1.0, 0.0, 0.0, 0.0), [0.0] * 8 + [3.4028234663852886e38], "unmeasured"),
    ((1.0, 0.0, 0.0, 0.0), [0.0] * 8 + [1e6], "unmeasured"),
])
def test_an_orientation_that_is_none_is_refused_before_the_core(orientation, covariance, reason):
    runner = _runner()
    runner.process(_imu(0))
    x = runner.estimator.x
    assert runner.process(_imu(1, orientation, covariance=covariance)).status == "updated"
    assert runner.aiding_counters["imu_orientation"][reason] == 1
    assert runner.estimator.aiding_counters["heading"]["received"] == 1  # the first one only
    assert x is not runner.estimator.x  # the reading itself was stepped


@pytest.mark.parametrize(("orientation", "covariance", "reason"), [
    ((math.nan, 0.0, 0.0, 1.0), None, "non_finite"),
    ((1.0, 0.0, 0.0, 0.0), [0.0] * 8 + [-1e-4], "bad_covariance"),
])
def test_a_non_finite_orientation_or_a_negative_variance_is_refused_by_the_core(orientation, covariance,
                                                                                  reason):
    runner = _runner()
    runner.process(_imu(0))
    runner.process(_imu(1, orientation, covariance=covariance))
    assert runner.estimator.aiding_counters["heading"][reason] == 1
    assert np.isfinite(runner.estimator.x).all()


def test_an_unknown_covariance_gets_the_configured_heading_std_and_a_near_unit_one_is_normalised():
    runner = _runner(heading_default_std_deg=3.0, heading_align_first=False)
    runner.process(_imu(0))
    seen, fuse = [], runner.estimator.fuse
    runner.estimator.fuse = lambda obs: (seen.append((obs, runner.estimator.x)), fuse(obs))[1]
    q = 1.005 * _q_zyx(math.radians(1.0), 0.0, 0.0)  # float32 rounding and worse: within 1 %
    runner.process(_imu(1, q, covariance=[0.0] * 9))
    ((obs, x),) = seen
    assert obs.r[0, 0] == pytest.approx(math.radians(3.0) ** 2, rel=1e-12)
    assert runner.estimator.aiding_counters["heading"]["substituted"] == 1
    # its prediction at the state it met: the estimate's yaw less the measured 1 deg; the yaw is 0 but
    # for the 6e-7 rad the Earth turned under a gyro that reads zero for 10 ms (W sin(55 deg) dt)
    difference = obs.predict(runner.estimator.model, x[None])[0, 0]
    assert difference == pytest.approx(-math.radians(1.0), abs=1e-6)


def test_the_interval_thins_the_orientations_and_a_refused_one_leaves_the_next_due():
    runner = _runner({"imu_orientation_interval_s": 0.05})  # every 5th reading at 100 Hz
    for k in range(21):
        runner.process(_imu(k, covariance=[-1.0] + [0.0] * 8 if k == 5 else None))
    counts = runner.aiding_counters["imu_orientation"]
    # due at 0, 5 (refused), 6 (the next after a refusal), 11, 16: received counts the due ones
    assert counts["received"] == 5 and counts["no_orientation"] == 1
    assert runner.estimator.aiding_counters["heading"]["received"] == 4


def test_the_orientation_is_not_read_unless_asked_for_and_cdr_equals_the_message():
    from rclpy.serialization import serialize_message

    msg = _imu(3, _q_zyx(0.3, 0.1, -0.2), covariance=[float(i) for i in range(9)])
    data = serialize_message(msg)
    for asked in (False, True):
        expected = cv.imu_reading_from_msg(msg, False, None, None, asked)
        got = cdr.imu_reading_from_cdr(data, False, None, None, asked)
        if not asked:
            assert expected.orientation is None and got.orientation is None
            continue
        o = msg.orientation
        np.testing.assert_array_equal(expected.orientation, [o.x, o.y, o.z, o.w, *range(9)])
        np.testing.assert_array_equal(got.orientation, expected.orientation)
    # off: a runner fuses no orientation
    runner = _runner({"use_imu_orientation": False})
    runner.process(msg)
    assert runner.estimator.aiding_counters["heading"]["received"] == 0


def test_diagnostics_report_the_orientation_input():
    runner = _runner()
    report = DiagnosticsReport(runner, clock=iter(range(100)).__next__)
    for k in range(3):
        runner.process(_imu(k))
    _, _, values = report.report()
    values = dict(values)
    assert values["imu/data orientation: messages received"] == "3"
    assert values["imu/data orientation: aligned the heading (the first after initialisation)"] == "1"
    assert values["imu/data orientation: applied"] == "2"
    assert values["imu/data orientation: refused: no_orientation"] == "0"
