"""The estimator node's aiding inputs through real rclpy publishers and subscriptions (launch-free):
which inputs it takes and how (use_*, QoS, relative names), fixes and wheel odometry fused amid the
IMU stream (the counters move, the estimate follows the fixes, nothing non-finite is published),
bad aiding messages refused and counted in /diagnostics, each input's counts under its topic.

Isolated as test_ros_nodes.py is (:mod:`ros_helpers`: the module's own ROS domain, localhost
discovery, a private context per test).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import domain_id, ros_context, spin_until
from sensor_msgs.msg import Imu, NavSatFix

from sins_ukf_core import earth
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.estimator_node import EstimatorNode
from sins_ukf_ros.params import NodeOptions

pytestmark = pytest.mark.ros

DOMAIN = domain_id()
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
T0_NS = 1_700_000_000 * 1_000_000_000
DT_NS = 20_000_000  # IMU at 50 Hz
LAT_DEG, LON_DEG, H_M = 55.0, 37.0, 200.0  # the node's default origin


@pytest.fixture
def ros():
    with ros_context(DOMAIN) as (context, executor):
        yield context, executor


class AidedHarness:
    """An estimator node with a peer that publishes IMU, fix and wheel odometry messages to it (all
    reliable) and records its odometry and diagnostics."""

    def __init__(self, context, executor, /, **parameters) -> None:
        self.executor = executor
        parameters = {"qos": "reliable", "fix_qos": "reliable", "wheel_odometry_qos": "reliable",
                      "diagnostics_period_s": 0.2} | parameters
        self.node = EstimatorNode(context=context, parameter_overrides=[
            Parameter(name, value=value) for name, value in parameters.items()])
        self.peer = rclpy.create_node("peer", context=context)
        self.odometry: list[Odometry] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.peer.create_subscription(Odometry, "odometry/filtered", self.odometry.append, RELIABLE)
        self.peer.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, 100)
        self.pubs = {"imu": self.peer.create_publisher(Imu, "imu/data", RELIABLE),
                     "fix": self.peer.create_publisher(NavSatFix, "fix", RELIABLE),
                     "wheel_odometry": self.peer.create_publisher(Odometry, "wheel/odometry", RELIABLE)}
        executor.add_node(self.node)
        executor.add_node(self.peer)
        taken = [pub for name, pub in self.pubs.items() if name == "imu" or name in self.node.aiding_subs]
        assert spin_until(executor, lambda: all(pub.get_subscription_count() == 1 for pub in taken)
                          and self.node.odometry_pub.get_subscription_count() == 1)

    def imu(self, k: int) -> None:
        published = len(self.odometry)
        self.pubs["imu"].publish(cv.fill_imu(Imu(), (0.0, 0.0, 9.81), (0.0, 0.0, 0.0),
                                             *cv.nanoseconds_to_stamp(T0_NS + k * DT_NS), "imu_link"))
        assert spin_until(self.executor, lambda: len(self.odometry) > published)

    def aiding(self, kind: str, msg) -> None:
        """Publish an aiding message and spin until the node has taken it."""
        received = self.node.runner.aiding_counters[kind]["received"]
        self.pubs[kind].publish(msg)
        counts = self.node.runner.aiding_counters[kind]
        assert spin_until(self.executor, lambda: counts["received"] > received)

    def inputs(self, after: int) -> dict[str, dict[str, str]]:
        """Each aiding input's values in the first /diagnostics after ``after`` arrays (its one
        status, the filter's: ``<topic>: <key>``), by topic."""
        assert spin_until(self.executor, lambda: len(self.diagnostics) > after, timeout_s=3.0)
        (status,) = self.diagnostics[-1].status
        values: dict[str, dict[str, str]] = {}
        for kv in status.values:
            topic, _, key = kv.key.partition(": ")
            if topic in ("fix", "gnss/vel", "wheel/odometry"):
                values.setdefault(topic, {})[key] = kv.value
        return values


def _fix(k: int, east_m: float, north_m: float, std_m: float = 0.5, status: int = 0) -> NavSatFix:
    """A fix stamped with IMU message ``k``'s stamp, ``east_m``, ``north_m`` from the origin (ENU)."""
    lat0, lon0 = math.radians(LAT_DEG), math.radians(LON_DEG)
    c_en = earth.dcm_ecef_from_enu(lat0, lon0)
    r_e = earth.geodetic_to_ecef(lat0, lon0, H_M) + c_en @ [east_m, north_m, 0.0]
    lat, lon, h = earth.ecef_to_geodetic(r_e)
    msg = NavSatFix()
    msg.header.stamp.sec, msg.header.stamp.nanosec = cv.nanoseconds_to_stamp(T0_NS + k * DT_NS)
    msg.header.frame_id = "gnss_antenna"
    msg.status.status = status
    msg.latitude, msg.longitude, msg.altitude = math.degrees(lat), math.degrees(lon), float(h)
    msg.position_covariance = [std_m**2, 0.0, 0.0, 0.0, std_m**2, 0.0, 0.0, 0.0, std_m**2]
    msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
    return msg


def _wheel(k: int, speed_m_s: float = 0.0, child: str = "base_link") -> Odometry:
    """A wheel odometry at IMU message ``k``'s stamp: forward speed measured, the rest not (1e6)."""
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = cv.nanoseconds_to_stamp(T0_NS + k * DT_NS)
    msg.header.frame_id, msg.child_frame_id = "odom", child
    msg.twist.twist.linear.x = speed_m_s
    msg.twist.covariance = np.diag([1e-4, 1e6, 1e6, 1e6, 1e6, 1e3]).reshape(-1)
    return msg


def _finite(msg: Odometry) -> bool:
    return all(np.isfinite(v).all() for v in cv.odometry_from_msg(msg).values())


def test_the_node_takes_the_aiding_inputs_its_parameters_name_on_relative_topics(ros, capfd):
    context, _ = ros
    capfd.readouterr()
    default = EstimatorNode(context=context, node_name="default")
    assert set(default.aiding_subs) == {"fix"}  # use_fix by default, the others asked for
    assert default.aiding_subs["fix"].qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    started = capfd.readouterr().err
    # the resolved name (namespace and remapping applied: issue 28)
    assert "aiding: /fix (QoS sensor_data); world frame origin: 55.0000000 deg, 37.0000000 deg" in started
    default.destroy_node()
    node = EstimatorNode(context=context, node_name="ins", namespace="/robot1", parameter_overrides=[
        Parameter("use_fix", value=False), Parameter("use_gnss_velocity", value=True),
        Parameter("gnss_velocity_qos", value="reliable"), Parameter("use_wheel_odometry", value=True)])
    taken = {kind: (sub.topic_name, sub.qos_profile.reliability) for kind, sub in node.aiding_subs.items()}
    assert taken == {
        "gnss_velocity": ("/robot1/gnss/vel", ReliabilityPolicy.RELIABLE),
        "wheel_odometry": ("/robot1/wheel/odometry", ReliabilityPolicy.BEST_EFFORT)}
    node.destroy_node()


def _count_steps_per_callback(runner) -> dict[str, float]:
    """The most filter steps (live or re-run) one aiding message's processing ran, and one IMU
    batch's (its steps and the catch-up after them) per message of the batch, filled in as the
    node calls the runner."""
    most, calls = {"aiding": 0, "imu": 0}, {"steps": 0, "batch": 1}
    run_step, process_input = runner.estimator._run_step, runner.process_input
    batch, catch_up = runner.process_serialized_batch, runner.catch_up

    def counted(*args, **kwargs):
        calls["steps"] += 1
        return run_step(*args, **kwargs)

    def aiding(*args, **kwargs):
        calls["steps"] = 0
        result = process_input(*args, **kwargs)
        most["aiding"] = max(most["aiding"], calls["steps"])
        return result

    def imu(messages, *args, **kwargs):
        calls["steps"], calls["batch"] = 0, len(messages)
        return batch(messages, *args, **kwargs)

    def after(messages, counted=None):
        run = catch_up(messages, counted)
        most["imu"] = max(most["imu"], calls["steps"] / calls["batch"])
        return run

    runner.estimator._run_step, runner.process_input = counted, aiding
    runner.process_serialized_batch, runner.catch_up = imu, after
    return most


def test_fixes_and_wheel_odometry_fused_amid_the_imu_stream(ros):
    """At rest at the origin, fixes 3 m East and 2 m South (std 0.5 m) at 5 Hz and a standing wheel
    odometer at 10 Hz, each a little late: the estimate goes where the fixes are, the velocity stays
    near zero, every fix and odometry applied, and /diagnostics says so per input. Two IMU messages
    after the last fix: the node catches a late one up over the IMU messages that follow it
    (``late_catch_up_steps``), and none would follow the last one otherwise."""
    h = AidedHarness(*ros, use_wheel_odometry=True, initial_position_std_m=10.0)
    most = _count_steps_per_callback(h.node.runner)
    for k in range(152):  # 3 s
        h.imu(k)
        if k % 5 == 4 and k < 150:
            h.aiding("wheel_odometry", _wheel(k - 2))
        if k % 10 == 9 and k < 150:
            h.aiding("fix", _fix(k - 3, 3.0, -2.0))
    runner = h.node.runner
    fix_counts = runner.estimator.aiding_counters["gnss_position"]
    wheel_counts = runner.estimator.aiding_counters["wheel_velocity"]
    assert fix_counts["received"] == fix_counts["applied"] == fix_counts["applied_late"] == 15
    assert wheel_counts["received"] == wheel_counts["applied"] == 30
    assert not runner.estimator.catching_up and runner.estimator.catch_up_counts["forked"] > 0
    # No re-run inside an aiding callback; re-runs after IMU messages, at most 1 + late_catch_up_steps
    # steps per message (the fixes are 3 readings late: fewer than the budget to re-run).
    assert most["aiding"] == 0 and 1 < most["imu"] <= 1 + NodeOptions().late_catch_up_steps
    assert len(h.odometry) == 152 and all(_finite(m) for m in h.odometry)
    last = cv.odometry_from_msg(h.odometry[-1])
    np.testing.assert_allclose(last["position"][:2], [3.0, -2.0], atol=0.3)
    assert np.all(np.sqrt(np.diag(last["pose_covariance"])[:2]) < 0.5)  # the fixes' std, averaged down
    assert np.all(np.abs(last["linear"]) < 0.2)
    inputs = h.inputs(len(h.diagnostics))
    fix, wheel = inputs["fix"], inputs["wheel/odometry"]
    assert fix["messages received"] == fix["applied"] == "15" and fix["frame_id"] == "gnss_antenna"
    assert wheel["messages received"] == wheel["applied"] == "30"
    assert float(fix["age of the last message (s)"]) == pytest.approx(0.10, abs=1e-6)  # 5 readings behind
    assert "gnss/vel" not in inputs


def test_bad_aiding_messages_are_refused_counted_in_diagnostics_and_never_published(ros):
    h = AidedHarness(*ros, use_wheel_odometry=True)
    for k in range(20):
        h.imu(k)
    nan_fix = _fix(19, 0.0, 0.0)
    nan_fix.latitude = math.nan
    h.aiding("fix", nan_fix)                         # the core: non_finite
    h.aiding("fix", _fix(19, 0.0, 0.0, status=-1))   # NO_FIX
    h.aiding("fix", _fix(19, 10_000.0, 0.0))         # 10 km away: gated
    h.aiding("fix", _fix(18, 0.0, 0.0))              # time backwards on that sensor
    h.aiding("wheel_odometry", _wheel(19, child="odom"))
    h.aiding("wheel_odometry", _wheel(19))
    for k in range(20, 30):
        h.imu(k)
    inputs = h.inputs(len(h.diagnostics))
    fix, wheel = inputs["fix"], inputs["wheel/odometry"]
    refused = ("refused: non_finite", "refused: no_fix", "gated", "refused: stale_stamp")
    assert [fix[key] for key in refused] == ["1"] * 4
    assert fix["messages received"] == "4" and fix["applied"] == "0"
    assert (wheel["refused: unexpected_frame"], wheel["applied"]) == ("1", "1")
    assert len(h.odometry) == 30 and all(_finite(m) for m in h.odometry)
    assert np.all(np.abs(cv.odometry_from_msg(h.odometry[-1])["position"]) < 1.0)  # the 10 km fix refused
