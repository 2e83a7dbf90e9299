"""The replay's simulated aiding: GNSS fixes, GNSS velocity and wheel odometry from the truth
(:mod:`sins_ukf_ros.replay_core`, without ROS: rates, interleaving, outages, covariances, values
against the trajectory's closed forms), and through the nodes: the replay node feeding the
estimator node, which takes and applies them (launch-free, isolated as test_ros_nodes.py is).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import rclpy
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import domain_id, ros_context, spin_until

from sins_ukf_core import earth
from sins_ukf_core.constants import DEG
from sins_ukf_core.sim.trajectories import TRAJECTORY_TYPES
from sins_ukf_ros import aiding_conversions as acv
from sins_ukf_ros import conversions as cv
from sins_ukf_ros import inputs
from sins_ukf_ros.estimator_node import EstimatorNode
from sins_ukf_ros.params import ReplayOptions
from sins_ukf_ros.replay_core import (
    TRAJECTORY_KEYS,
    UNMEASURED_VARIANCE,
    AidingItem,
    ReplayItem,
    parse_trajectory,
    simulated_source,
)
from sins_ukf_ros.replay_node import ReplayNode

DOMAIN = domain_id()
RELIABLE = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
ACCEL_ENU = np.array([12.0, 16.0, 0.0])  # the paper's scenario: p_n = a t^2 / 2 from rest, body x East
ALL_AIDING = {"publish_fix": True, "publish_gnss_velocity": True, "publish_wheel_odometry": True}

TOPIC_INPUTS = {k.name: k.sensor for k in inputs.kinds().values() if k.topic is not None}
"""The input kinds with a topic and the core sensor each feeds."""


def _source(duration_s: float = 3.0, rate_hz: float = 100.0, trajectory: dict | None = None, **options):
    return simulated_source(parse_trajectory(trajectory or {"type": "uniform_acceleration"}), mode="perfect",
                            output_rate_hz=rate_hz, duration_s=duration_s, aiding=ReplayOptions(**options))


def _by_kind(items) -> dict[str, list]:
    kinds: dict[str, list] = {"imu": []}
    for item in items:
        kinds.setdefault(item.kind if isinstance(item, AidingItem) else "imu", []).append(item)
    return kinds


def test_every_trajectory_key_is_a_replay_parameter():
    """The ground vehicle and the walking foot included: a key the replay does not know cannot be set."""
    accepted = {key for _, keys in TRAJECTORY_TYPES.values() for key in keys}
    assert accepted <= set(TRAJECTORY_KEYS)
    config = parse_trajectory({"type": "ground_vehicle", "initial_rest_s": 2.0, "turn_lean_fraction": 0.5})
    assert config == {"type": "ground_vehicle", "initial_rest_s": 2.0, "turn_lean_fraction": 0.5}


def test_no_aiding_by_default():
    items = list(_source(1.0).items())
    assert all(isinstance(item, ReplayItem) for item in items) and len(items) == 101


def test_aiding_comes_at_its_rates_interleaved_in_stamp_order():
    """Epochs k / rate up to the last IMU reading (3 s at 100 Hz: its last at 3.0 s), each after
    the IMU reading of the same time (what the estimator integrates up to it)."""
    items = list(_source(3.0, fix_rate_hz=5.0, wheel_rate_hz=20.0, **ALL_AIDING).items())
    t = [item.t_s for item in items]
    assert t == sorted(t)
    kinds = _by_kind(items)
    for kind, rate_hz in (("fix", 5.0), ("gnss_velocity", 5.0), ("wheel_odometry", 20.0)):
        expected = np.arange(1, round(3.0 * rate_hz) + 1) / rate_hz
        np.testing.assert_allclose([item.t_s for item in kinds[kind]], expected, rtol=0, atol=1e-12)
    for k, item in enumerate(items):
        if isinstance(item, AidingItem):
            previous_imu = next(i for i in reversed(items[:k]) if isinstance(i, ReplayItem))
            assert previous_imu.t_s == pytest.approx(item.t_s, abs=1e-9)  # every epoch is on the 100 Hz grid


def test_outages_remove_exactly_the_epochs_inside():
    """Closed intervals: 29 fixes over 0.1 .. 2.9 s less the 6 in [1.0, 1.5] and the 3 in [2.0, 2.2];
    the receiver's velocity goes with its fixes, the wheel odometry has outages of its own."""
    kinds = _by_kind(_source(2.95, fix_rate_hz=10.0, wheel_rate_hz=10.0, fix_outages_s=[1.0, 1.5, 2.0, 2.2],
                             wheel_outages_s=[0.5, 0.8], **ALL_AIDING).items())
    fix_t = np.array([item.t_s for item in kinds["fix"]])
    assert len(fix_t) == 29 - 6 - 3
    for start, end in ((1.0, 1.5), (2.0, 2.2)):
        assert not np.any((fix_t >= start - 1e-9) & (fix_t <= end + 1e-9))
    np.testing.assert_array_equal([item.t_s for item in kinds["gnss_velocity"]], fix_t)
    assert len(kinds["wheel_odometry"]) == 29 - 4


def test_messages_carry_the_truth_and_the_declared_covariances():
    """Noise-free sensors on the uniformly accelerated trajectory (from rest, body x East): the fix
    is at a t^2 / 2 in the start ENU frame, the velocity a t, the wheel speed (1 + scale) 12 t; the
    covariances are the declared stds squared, the unmeasured components at 1e6."""
    scale, fix_std, velocity_std, wheel_std = 0.02, [1.5, 3.0], 0.1, 0.05
    source = _source(2.0, fix_std_m=fix_std, gnss_velocity_std_m_s=velocity_std, wheel_std_m_s=wheel_std,
                     wheel_scale_error=scale, **ALL_AIDING)
    # the stds above are declared; the draws are zero only with zero stds: the same epochs, noise-free
    exact = _by_kind(_source(2.0, fix_std_m=[0.0, 0.0], gnss_velocity_std_m_s=0.0, wheel_std_m_s=0.0,
                             wheel_scale_error=scale, **ALL_AIDING).items())
    noisy = _by_kind(source.items())
    lat0, lon0, h0 = source.origin_lla_deg[0] * DEG, source.origin_lla_deg[1] * DEG, source.origin_lla_deg[2]
    r0_e, c_en = earth.geodetic_to_ecef(lat0, lon0, h0), earth.dcm_ecef_from_enu(lat0, lon0)
    for item, noisy_item in zip(exact["fix"], noisy["fix"], strict=True):
        f = item.fields
        r_e = earth.geodetic_to_ecef(f.latitude_deg * DEG, f.longitude_deg * DEG, f.altitude_m)
        p_n = (r_e - r0_e) @ c_en
        np.testing.assert_allclose(p_n, 0.5 * ACCEL_ENU * item.t_s**2, atol=1e-6)
        n = noisy_item.fields
        assert (n.position_covariance_type, n.status, n.service) == (acv.COVARIANCE_TYPE_DIAGONAL_KNOWN, 0, 1)
        np.testing.assert_array_equal(np.reshape(n.position_covariance, (3, 3)),
                                      np.diag([fix_std[0]**2, fix_std[0]**2, fix_std[1]**2]))
    for fix, item, noisy_item in zip(exact["fix"], exact["gnss_velocity"], noisy["gnss_velocity"],
                                     strict=True):
        # in ENU at the fix, turned from the start's by the tens of metres travelled (~5e-6 rad)
        c_en_fix = earth.dcm_ecef_from_enu(fix.fields.latitude_deg * DEG, fix.fields.longitude_deg * DEG)
        np.testing.assert_allclose(item.fields.linear, c_en_fix.T @ c_en @ (ACCEL_ENU * item.t_s), atol=1e-9)
        np.testing.assert_array_equal(np.reshape(noisy_item.fields.twist_covariance, (6, 6)),
                                      np.diag([velocity_std**2] * 3 + [UNMEASURED_VARIANCE] * 3))
    for item, noisy_item in zip(exact["wheel_odometry"], noisy["wheel_odometry"], strict=True):
        np.testing.assert_allclose(item.fields.linear, [(1 + scale) * ACCEL_ENU[0] * item.t_s, 0.0, 0.0],
                                   atol=1e-9)
        n = noisy_item.fields
        assert noisy_item.child_frame_id == "base_link" and n.linear[1:] == (0.0, 0.0)
        np.testing.assert_array_equal(np.reshape(n.twist_covariance, (6, 6)),
                                      np.diag([wheel_std**2] + [UNMEASURED_VARIANCE] * 5))
        np.testing.assert_array_equal(np.reshape(n.pose_covariance, (6, 6)), UNMEASURED_VARIANCE * np.eye(6))
    # the noise is there, at about the declared size
    errors = [np.linalg.norm(np.subtract(a.fields.linear, b.fields.linear))
              for a, b in zip(exact["gnss_velocity"], noisy["gnss_velocity"], strict=True)]
    assert 0.0 < np.mean(errors) < 5 * velocity_std


def test_a_run_draws_errors_of_its_own():
    def fixes(run):
        source = simulated_source(parse_trajectory({}), mode="perfect", run=run, output_rate_hz=100.0,
                                  duration_s=1.0, aiding=ReplayOptions(publish_fix=True))
        return [item.fields.latitude_deg for item in _by_kind(source.items())["fix"]]
    assert fixes(0) != fixes(1) and fixes(1) == fixes(1)


@pytest.mark.parametrize(("options", "named"), [
    ({"publish_fix": True, "fix_outages_s": [1.0, 2.0, 3.0]}, "fix_outages_s: 3 numbers"),
    ({"publish_fix": True, "fix_outages_s": [2.0, 1.0]}, "outages_s"),
    ({"publish_wheel_odometry": True, "wheel_lever_arm_m": [-1.0, 0.0, 0.0]}, "wheel_frame_id"),
    ({"publish_fix": True, "fix_correlated_std_m": [1.0, 1.0]}, "correlation_time_s"),
])
def test_a_bad_aiding_option_is_named(options, named):
    with pytest.raises(ValueError, match=named):
        _source(1.0, **options)


# --- through the nodes ------------------------------------------------------------------------------
@pytest.fixture
def ros():
    with ros_context(DOMAIN) as (context, executor):
        yield context, executor


@pytest.mark.ros
def test_the_estimator_takes_and_applies_the_replays_aiding(ros):
    """A car, the IMU at 100 Hz, fixes at 10 Hz with an outage, wheel odometry at 50 Hz, published in
    lockstep: every aiding message arrives and is applied, and the fixes pull an estimator started
    30 m off back to the truth (with the IMU and the odometer alone it would stay off)."""
    context, executor = ros
    outage = (3.0, 4.0)
    replay = ReplayNode(context=context, autostart=False, parameter_overrides=[
        Parameter(name, value=value) for name, value in {
            "mode": "ideal", "output_rate_hz": 100.0, "duration_s": 6.0, "qos": "reliable",
            "start_stamp_s": 1_700_000_000.0, "trajectory.type": "ground_vehicle",
            "trajectory.initial_rest_s": 1.0, "fix_outages_s": list(outage), **ALL_AIDING}.items()])
    executor.add_node(replay)
    off_north_m = 30.0
    estimator = EstimatorNode(context=context, parameter_overrides=[
        Parameter(name, value=value) for name, value in {
            "qos": "reliable", "fix_qos": "reliable", "gnss_velocity_qos": "reliable",
            "wheel_odometry_qos": "reliable", "use_gnss_velocity": True, "use_wheel_odometry": True,
            # north by the WGS84 meridian radius of curvature at 55 deg, 6378368.44 m
            "initial_latitude_deg": 55.0 + math.degrees(off_north_m / 6378368.44),
            "initial_position_std_m": 50.0,
            "accel_noise_std_m_s2": replay.source.data.accel_noise_std_m_s2,
            "gyro_noise_std_rad_s": replay.source.data.gyro_noise_std_rad_s}.items()])
    executor.add_node(estimator)
    peer = rclpy.create_node("peer", context=context)
    executor.add_node(peer)
    odometry: list[Odometry] = []
    truth: dict[tuple[int, int], Odometry] = {}
    peer.create_subscription(Odometry, "odometry/filtered", odometry.append, RELIABLE)
    peer.create_subscription(Odometry, "ground_truth/odometry", lambda m: truth.__setitem__(
        (m.header.stamp.sec, m.header.stamp.nanosec), m), RELIABLE)
    runner = estimator.runner
    assert spin_until(executor, lambda: all(pub.get_subscription_count() == 1 for pub in (
        replay.imu_pub, replay.truth_pub, *replay.aiding_pubs.values())), 10.0)

    def received() -> int:
        return runner.counters["received"] + sum(c["received"] for c in runner.aiding_counters.values())

    for item in replay.items():
        before = received()
        replay.publish_item(item)
        assert spin_until(executor, lambda before=before: received() > before)
    assert spin_until(executor, lambda: len(odometry) == replay.published == len(truth))
    published = replay.aiding_published
    assert published == {"fix": 60 - 11, "gnss_velocity": 60 - 11, "wheel_odometry": 300}
    for kind, sensor in TOPIC_INPUTS.items():
        assert runner.aiding_counters[kind]["received"] == published[kind]
        core = runner.estimator.aiding_counters[sensor]
        assert core["applied"] + core["recovered"] + core["gated"] == published[kind], (kind, dict(core))
        assert core["applied"] >= 0.95 * published[kind], (kind, dict(core))
    # The estimate's world frame is ENU at its own start, 30 m north of the truth's: its origin in the
    # truth's frame (the frames' axes differ by 30 m / 6400 km, 5e-6 rad: 1e-4 m over the drive).
    lat0, lon0 = 55.0 * DEG, 37.0 * DEG
    origin_n = (earth.geodetic_to_ecef(estimator.runner.estimator.origin_lla[0], lon0, 200.0)
                - earth.geodetic_to_ecef(lat0, lon0, 200.0)) @ earth.dcm_ecef_from_enu(lat0, lon0)
    np.testing.assert_allclose(origin_n, [0.0, off_north_m, 0.0], atol=0.01)
    errors = []
    for msg in odometry:
        est = cv.odometry_from_msg(msg)
        assert all(np.all(np.isfinite(v)) for v in est.values())
        errors.append(est["position"] + origin_n - cv.odometry_from_msg(
            truth[(msg.header.stamp.sec, msg.header.stamp.nanosec)])["position"])
    errors = np.array(errors)
    assert np.linalg.norm(errors[0] - [0.0, off_north_m, 0.0]) < 0.1  # started 30 m north of the truth
    assert np.linalg.norm(errors[-1]) < 2.0, errors[-1]


@pytest.mark.ros
def test_on_send_marks_each_imu_message_just_before_it_is_published(ros):
    """``publish_item``'s ``on_send`` (the benchmark's instant of publication): called once per IMU
    message, the message already filled and not yet published; never for an aiding message."""
    context, _ = ros
    replay = ReplayNode(context=context, autostart=False, parameter_overrides=[
        Parameter(name, value=value) for name, value in {
            "mode": "ideal", "output_rate_hz": 100.0, "duration_s": 0.2, "publish_fix": True,
            "fix_rate_hz": 10.0, "trajectory.type": "ground_vehicle"}.items()])
    events = []

    class Recorded:
        """The IMU publisher, noting each publish call in ``events`` before it goes out."""

        def __init__(self, publisher):
            self.publisher = publisher

        def publish(self, msg):
            events.append(("publish", msg.header.stamp.sec, msg.header.stamp.nanosec))
            self.publisher.publish(msg)

    replay.imu_pub = Recorded(replay.imu_pub)
    returned = []
    try:
        for item in replay.items():
            stamp = replay.publish_item(item, lambda: events.append(
                ("on_send", replay._imu_msg.header.stamp.sec, replay._imu_msg.header.stamp.nanosec)))
            if isinstance(item, ReplayItem):
                returned.append(stamp)
    finally:
        replay.destroy_node()
    imu = [item for item in replay.items() if isinstance(item, ReplayItem)]
    assert len(returned) == len(imu) > 1
    # per IMU message: on_send with the message already stamped with this item's stamp (filled,
    # not the previous item's, which the reused message would hold before filling), then publish
    assert events == [(kind, *stamp) for stamp in returned for kind in ("on_send", "publish")]
    assert replay.aiding_published["fix"] > 0
