"""The estimator and replay nodes in-process (launch-free): topics, stamps, frames, covariances,
accuracy against the truth, parameters through the parameter services, bad input in
/diagnostics, reset and set_pose.

Each test has a private rclpy context on this module's own ROS domain with localhost discovery
(:mod:`ros_helpers`); messages go through the middleware as between separate processes.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from odometry_helpers import assert_same_odometry_to_rounding
from param_helpers import PARAMS, edited_params
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
from rclpy.context import Context
from rclpy.event_handler import QoSSubscriptionEventType
from rclpy.parameter import Parameter
from rclpy.qos import QoSPolicyKind, QoSProfile, ReliabilityPolicy
from ros_helpers import domain_id, isolate_environment, ros_context, spin_until
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from sins_ukf_core import quaternion as quat
from sins_ukf_core.parameters import ConfigError, load_parameter_mapping
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.estimator_node import CATCH_UP_MESSAGES, IMU_BATCH, EstimatorNode
from sins_ukf_ros.params import load_estimator_file, load_replay_file, with_parameter_overlays
from sins_ukf_ros.replay_core import simulated_source
from sins_ukf_ros.replay_node import ReplayNode
from sins_ukf_ros.runner import EstimatorRunner

pytestmark = pytest.mark.ros

DOMAIN = domain_id()
RELIABLE = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)


def _overrides(values: dict) -> list[Parameter]:
    return [Parameter(name, value=value) for name, value in values.items()]


class Harness:
    """An estimator node and a peer node that feeds it and records what it publishes.

    ``context`` and ``executor`` are positional-only, so a node parameter of the same name (a
    parameter file's ``executor``, say) goes to the node with the others instead of colliding."""

    def __init__(self, context, executor, /, **parameters) -> None:
        self.executor = executor
        self.node = EstimatorNode(context=context, parameter_overrides=_overrides(parameters))
        self.peer = rclpy.create_node("peer", context=context)
        self.odometry: list[Odometry] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.truth: dict[tuple[int, int], Odometry] = {}
        self.peer.create_subscription(Odometry, "odometry/filtered", self.odometry.append, RELIABLE)
        self.peer.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, 100)
        self.peer.create_subscription(
            Odometry, "ground_truth/odometry",
            lambda m: self.truth.__setitem__((m.header.stamp.sec, m.header.stamp.nanosec), m), RELIABLE)
        self.imu_pub = self.peer.create_publisher(Imu, "imu/data", RELIABLE)
        self.set_pose_pub = self.peer.create_publisher(PoseWithCovarianceStamped, "set_pose", 10)
        self.set_params = self.peer.create_client(SetParameters, "/estimator/set_parameters")
        self.set_params_atomically = self.peer.create_client(SetParametersAtomically,
                                                             "/estimator/set_parameters_atomically")
        self.get_params = self.peer.create_client(GetParameters, "/estimator/get_parameters")
        self.reset = self.peer.create_client(Trigger, "reset")
        executor.add_node(self.node)
        executor.add_node(self.peer)
        assert spin_until(executor, lambda: self.imu_pub.get_subscription_count() == 1
                          and self.node.odometry_pub.get_subscription_count() == 1
                          and self.set_params.service_is_ready() and self.reset.service_is_ready()
                          and self.set_pose_pub.get_subscription_count() == 1)

    def send(self, msg: Imu, expect_output: bool = True) -> None:
        """Publish one Imu message and spin until the node has handled it (and its odometry arrived)."""
        received, published = self.node.runner.counters["received"], len(self.odometry)
        self.imu_pub.publish(msg)
        assert spin_until(self.executor, lambda: self.node.runner.counters["received"] > received)
        if expect_output:
            assert spin_until(self.executor, lambda: len(self.odometry) > published)

    def call(self, client, request):
        future = client.call_async(request)
        assert spin_until(self.executor, future.done)
        return future.result()

    def set_parameters(self, **values):
        request = SetParameters.Request(parameters=[p.to_parameter_msg() for p in _overrides(values)])
        return self.call(self.set_params, request).results

    def set_parameters_atomically(self, **values):
        request = SetParametersAtomically.Request(
            parameters=[p.to_parameter_msg() for p in _overrides(values)])
        return self.call(self.set_params_atomically, request).result

    def latest_diagnostics(self, after: int) -> dict[str, str]:
        assert spin_until(self.executor, lambda: len(self.diagnostics) > after, timeout_s=3.0)
        status = self.diagnostics[-1].status[0]
        return {kv.key: kv.value for kv in status.values}


def _imu(k: int, accel=(0.0, 0.0, 9.81), gyro=(0.0, 0.0, 0.0), frame="imu_link", dt_ns=10_000_000) -> Imu:
    return cv.fill_imu(Imu(), accel, gyro, *cv.nanoseconds_to_stamp(1_700_000_000 * 10**9 + k * dt_ns), frame)


def _finite(msg: Odometry) -> bool:
    d = cv.odometry_from_msg(msg)
    return all(np.isfinite(v).all() for v in d.values())


@pytest.fixture
def ros():
    with ros_context(DOMAIN) as (context, executor):
        yield context, executor


def test_odometry_for_every_imu_message_with_stamps_frames_and_growing_covariance(ros):
    h = Harness(*ros, base_link_frame="imu_body", world_frame="local_enu")
    source = simulated_source({"type": "stationary", "lat_deg": 45.0, "lon_deg": 0.0, "h_m": 0.0,
                               "duration_s": 3.0}, mode="ideal", output_rate_hz=50.0)
    sent = []
    for item in source.items():
        stamp_ns = 1_700_000_000 * 10**9 + round(item.t_s * 1e9)
        sent.append(cv.nanoseconds_to_stamp(stamp_ns))
        h.send(cv.fill_imu(Imu(), item.accel_b, item.gyro_b, *sent[-1], "imu_link"))
    assert len(h.odometry) == len(sent) == 151
    assert [(m.header.stamp.sec, m.header.stamp.nanosec) for m in h.odometry] == sent
    assert {(m.header.frame_id, m.child_frame_id) for m in h.odometry} == {("local_enu", "imu_body")}
    position_variance = []
    for msg in h.odometry:
        assert _finite(msg)
        for flat in (msg.pose.covariance, msg.twist.covariance):
            cov = np.asarray(flat).reshape(6, 6)
            np.testing.assert_array_equal(cov, cov.T)
            assert np.linalg.eigvalsh(cov).min() >= -1e-12 * np.abs(cov).max()
        position_variance.append(np.trace(np.asarray(msg.pose.covariance).reshape(6, 6)[:3, :3]))
    # Without aiding the position uncertainty only grows.
    assert np.all(np.diff(position_variance) >= -1e-12)
    assert position_variance[-1] > 1.3 * position_variance[0]


def test_harness_passes_parameters_named_like_its_own_arguments(ros):
    # regression: Harness(context, executor, **params) with an ``executor`` parameter raised
    # "got multiple values for argument 'executor'"
    # ("executor" reaches the node as a parameter, which it does not have: refused, named)
    with pytest.raises(SystemExit, match=r"unknown parameter\(s\): context, executor"):
        Harness(*ros, executor="not an executor", context="not a context", publish_divider=2)
    h = Harness(*ros, publish_divider=2)
    assert h.executor is ros[1] and h.node.context is ros[0]
    assert h.node.runner.options.publish_divider == 2


@pytest.mark.parametrize("imu_thread", [True, False])
def test_a_burst_is_answered_in_order_as_one_message_at_a_time(ros, imu_thread, monkeypatch):
    """300 messages published at once reach the node queued, so it steps them in batches and
    makes their odometry together (IMU_BATCH), in its own thread or in the executor: every one
    answered, in order, with the numbers of the same messages stepped one at a time; a batch's
    catch-up budget counts at most CATCH_UP_MESSAGES of its messages."""
    h = Harness(*ros, imu_thread=imu_thread, qos="reliable", queue_depth=1000)
    assert (h.node.imu_thread is not None) == imu_thread
    batch_sizes, budgets = [], []
    step_batch, catch_up = h.node.runner.process_serialized_batch, h.node.runner.catch_up
    def recording(messages, deserialize, *receive_s):
        batch_sizes.append(len(messages))
        return step_batch(messages, deserialize, *receive_s)
    monkeypatch.setattr(h.node.runner, "process_serialized_batch", recording)
    monkeypatch.setattr(h.node.runner, "catch_up",
                        lambda messages, counted: budgets.append((messages, counted))
                        or catch_up(messages, counted))
    messages = [_imu(k, accel=(0.3 * math.sin(0.1 * k), 0.0, 9.81), gyro=(0.0, 0.0, 0.02), dt_ns=2_000_000)
                for k in range(300)]
    for msg in messages:
        h.imu_pub.publish(msg)
    assert spin_until(h.executor, lambda: len(h.odometry) == len(messages), timeout_s=20.0), len(h.odometry)
    assert 1 < max(batch_sizes) <= IMU_BATCH and sum(batch_sizes) == len(messages)
    assert budgets == [(size, CATCH_UP_MESSAGES) for size in batch_sizes]
    assert max(batch_sizes) > CATCH_UP_MESSAGES
    reference = EstimatorRunner(h.node.runner.config, h.node.runner.options)
    expected = [reference.process(msg).output for msg in messages]
    assert [(m.header.stamp.sec, m.header.stamp.nanosec) for m in h.odometry] == \
        [(o.stamp_sec, o.stamp_nanosec) for o in expected]
    # The outputs of a batch come from one batched solution: equal to rounding (odometry_helpers).
    for msg, want in zip(h.odometry, (o.odometry for o in expected), strict=True):
        assert_same_odometry_to_rounding(msg, want)
    # The steps do not depend on the batch: the node's state is the reference's, bit for bit.
    assert np.array_equal(h.node.runner.estimator.x, reference.estimator.x)


def test_the_imu_thread_alone_takes_the_imu_messages_and_its_failure_is_not_lost(ros, monkeypatch):
    context, executor = ros
    h = Harness(context, executor)
    # The executor never runs the subscription's callback: the thread took every message.
    monkeypatch.setattr(h.node.imu_sub, "callback",
                        lambda data: pytest.fail("the executor took an IMU message"))
    for k in range(20):
        h.send(_imu(k))
    assert h.node.runner.counters["published"] == 20
    # An exception inside the thread is raised where the node spins, not swallowed with the thread.
    def broken(messages, deserialize, *receive_s):
        raise ZeroDivisionError("inside the step")
    monkeypatch.setattr(h.node.runner, "process_serialized_batch", broken)
    h.imu_pub.publish(_imu(20))
    with pytest.raises(RuntimeError, match="imu/data thread failed") as failure:
        spin_until(executor, lambda: False, timeout_s=5.0)
    assert isinstance(failure.value.__cause__, ZeroDivisionError)
    h.node.imu_thread.join(5.0)
    assert not h.node.imu_thread.alive
    # and destroying a node stops its thread
    other = EstimatorNode(context=context, node_name="other")
    assert other.imu_thread.alive
    other.destroy_node()
    assert not other.imu_thread.alive


def test_the_imu_subscriptions_qos_events_reach_rclpys_handler_in_the_imu_thread(ros, capfd):
    """The thread takes the messages and runs the QoS event handlers of that subscription too
    (:mod:`sins_ukf_ros.subscription_thread`): a best-effort publisher on a reliable subscription
    reaches rclpy's handler, in that thread, and its warning reaches stderr, as rclpy does it.

    The handler is watched, not polled for through ``capfd``: pytest's ``readouterr`` reads the
    captured file, then truncates it, and a line the thread writes in between is lost (about one
    run in twelve, with a fragment of it left over at times), so the test waited for a line that
    had come and gone. Waiting until rclpy's own handler has returned, then reading once, sees
    every line written before (a line lost then could only be written after it)."""
    context, executor = ros
    node = EstimatorNode(context=context, parameter_overrides=_overrides({"qos": "reliable"}))
    executor.add_node(node)
    (incompatible_qos,) = [handler for handler in node.imu_sub.event_handlers if handler.event_type
                           == QoSSubscriptionEventType.RCL_SUBSCRIPTION_REQUESTED_INCOMPATIBLE_QOS]
    rclpy_handler = incompatible_qos.callback
    handled = []  # (thread, event), appended once rclpy's handler has logged the event

    def watched(event) -> None:
        rclpy_handler(event)
        handled.append((threading.current_thread(), event))
    incompatible_qos.callback = watched  # before the publisher exists: no event can come earlier
    peer = rclpy.create_node("best_effort_peer", context=context)
    executor.add_node(peer)
    peer.create_publisher(Imu, "imu/data", QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    assert spin_until(executor, lambda: handled, timeout_s=10.0)
    thread, event = handled[0]
    # not the executor, which spins in this thread
    assert thread is not threading.current_thread() and node.imu_thread.alive
    assert event.last_policy_kind == QoSPolicyKind.RELIABILITY
    warning = "New publisher discovered on topic 'imu/data', offering incompatible QoS"
    assert warning in capfd.readouterr().err


@pytest.mark.parametrize("ending", ["", "rclpy.shutdown(context=context)"])
def test_a_program_that_leaves_the_node_running_exits_cleanly(ending):
    # A daemon thread still inside rcl's wait at interpreter exit would abort the process (134).
    script = ("import time, rclpy\n"
              "from rclpy.context import Context\n"
              "from sins_ukf_ros.estimator_node import EstimatorNode\n"
              f"context = Context(); rclpy.init(context=context, domain_id={DOMAIN})\n"
              "node = EstimatorNode(context=context)\n"
              "time.sleep(0.3)\n"
              f"{ending}\n")
    env = isolate_environment(DOMAIN) | {"PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]


@pytest.mark.parametrize("name", ["paper_16.yaml", "estimator.yaml"])
def test_truth_inside_three_sigma_on_the_paper_scenario(ros, name):
    """The paper's 16-state filter (the IMU as measurements) and the default (as the
    mechanization's input) through the node on ideal sensors: the truth inside 3 sigma."""
    context, executor = ros
    estimator_params = load_parameter_mapping(PARAMS / name, "estimator")
    rate_hz, duration_s = 100.0, 20.0
    replay = ReplayNode(context=context, autostart=False, parameter_overrides=_overrides(
        {"mode": "ideal", "output_rate_hz": rate_hz, "duration_s": duration_s, "qos": "reliable",
         "start_stamp_s": 1_700_000_000.0}))
    # the measurement noise of the simulated part at this rate
    estimator_params |= {"accel_noise_std_m_s2": replay.source.data.accel_noise_std_m_s2,
                         "gyro_noise_std_rad_s": replay.source.data.gyro_noise_std_rad_s}
    executor.add_node(replay)
    h = Harness(context, executor, **estimator_params)
    assert spin_until(executor, lambda: replay.truth_pub.get_subscription_count() == 1)
    for item in replay.items():
        received = h.node.runner.counters["received"]
        count = len(h.odometry)
        replay.publish_item(item)
        assert spin_until(executor, lambda received=received, count=count: (
            h.node.runner.counters["received"] > received and len(h.odometry) > count))
    assert spin_until(executor, lambda: len(h.truth) == len(h.odometry))
    assert len(h.odometry) == int(rate_hz * duration_s) + 1
    inside_position = inside_attitude = 0
    errors = []
    for msg in h.odometry:
        est = cv.odometry_from_msg(msg)
        true = cv.odometry_from_msg(h.truth[(msg.header.stamp.sec, msg.header.stamp.nanosec)])
        sigma = np.sqrt(np.diag(est["pose_covariance"]))
        error = est["position"] - true["position"]
        # rotation error about the world axes: q_est = exp(theta) o q_true
        theta = quat.log(quat.multiply(est["q"], quat.conjugate(true["q"])))
        inside_position += bool(np.all(np.abs(error) <= 3 * sigma[:3]))
        inside_attitude += bool(np.all(np.abs(theta) <= 3 * sigma[3:]))
        errors.append(np.linalg.norm(error))
    n = len(h.odometry)
    assert inside_position / n >= 0.95, inside_position / n
    assert inside_attitude / n >= 0.95, inside_attitude / n
    # not trivially: the filter did move 4 km and its error is non-zero but small
    assert np.linalg.norm(est["position"]) > 3000.0
    assert 0.0 < errors[-1] < 0.01 * np.linalg.norm(est["position"])


def test_parameters_through_the_parameter_services(ros):
    h = Harness(*ros)
    for k in range(3):
        h.send(_imu(k))
    # a run-time parameter takes effect at once: the divider halves the output
    (result,) = h.set_parameters(publish_divider=2)
    assert result.successful
    before = len(h.odometry)
    for k in range(3, 7):
        h.send(_imu(k), expect_output=False)
    assert spin_until(h.executor, lambda: len(h.odometry) >= before + 2, timeout_s=1.0)
    assert len(h.odometry) == before + 2
    (result,) = h.set_parameters(publish_divider=1, max_gap_s=0.05)[:1]
    assert result.successful and h.node.runner.config.max_gap_s == 0.05
    h.send(_imu(20))  # a 0.13 s gap now re-initialises
    assert h.node.runner.event_counts()["reinitialised"] == 1
    values = h.call(h.get_params, GetParameters.Request(names=["max_gap_s"])).values
    assert values[0].double_value == 0.05
    # refused, with a reason, old value kept
    noise_before = h.node.runner.config.accel_noise_std_m_s2
    for name, value, fragment in (("accel_noise_std_m_s2", -1.0, "accel_noise_std_m_s2"),
                                  ("integrator", "euler", "not one of"),
                                  ("initial_rpy_deg", [0.0, 1.0], "list of 3"),
                                  ("world_frame", "map", "read"),
                                  ("max_gap_s", 3, "type")):
        (result,) = h.set_parameters(**{name: value})
        assert not result.successful and fragment in result.reason, (name, result.reason)
    assert h.node.runner.config.accel_noise_std_m_s2 == noise_before
    assert h.node.get_parameter("integrator").value == h.node.runner.config.integrator
    # structural: accepted, applied by reset
    # (rclpy drops the reason of a successful set; the node logs it and lists it in /diagnostics)
    (result,) = h.set_parameters(filter_states=15)
    assert result.successful and h.node.runner.deferred == {"filter_states"}
    assert h.node.runner.estimator.model.states == 21
    response = h.call(h.reset, Trigger.Request())
    assert response.success and "applied filter_states" in response.message
    h.send(_imu(21))
    assert h.node.runner.estimator.model.states == 15
    # the other formulation: imu_role and states together, in one atomic request (set_parameters
    # applies each parameter on its own, and either alone is refused, saying so)
    for result in h.set_parameters(imu_role="measurement", filter_states=28):
        assert not result.successful and "set_parameters_atomically" in result.reason, result.reason
    result = h.set_parameters_atomically(imu_role="measurement", filter_states=28)
    assert result.successful and h.node.runner.deferred == {"imu_role", "filter_states"}
    response = h.call(h.reset, Trigger.Request())
    assert response.success and "28 states, imu_role measurement" in response.message
    assert "applied filter_states, imu_role" in response.message
    h.send(_imu(22))
    model = h.node.runner.estimator.model
    assert (model.imu_role, model.states) == ("measurement", 28)
    assert [h.node.get_parameter(name).value for name in ("imu_role", "filter_states")] == ["measurement", 28]


def test_nan_and_out_of_order_counted_in_diagnostics_and_never_published(ros):
    h = Harness(*ros, diagnostics_period_s=0.2)
    bad_nan = _imu(3)
    bad_nan.angular_velocity.y = math.nan
    h.send(_imu(0))
    h.send(_imu(1))
    h.send(_imu(2))
    h.send(bad_nan, expect_output=False)
    h.send(_imu(1), expect_output=False)  # older than the last
    h.send(_imu(2), expect_output=False)  # same as the last
    h.send(_imu(4, frame="other_link"), expect_output=False)
    h.send(_imu(5))
    seen = len(h.diagnostics)
    values = h.latest_diagnostics(seen)
    assert values["rejected: non_finite"] == "1"
    assert values["rejected: stale_stamp"] == "1"
    assert values["rejected: duplicate_stamp"] == "1"
    assert values["rejected: frame_id_changed"] == "1"
    assert values["messages rejected"] == "4"
    assert values["messages received"] == "8" and values["odometry published"] == "4"
    assert float(values["median step time (ms)"]) > 0
    assert "input rate (Hz)" in values and "covariance repairs" in values and "reinitialisations" in values
    assert (values["states"], values["imu_role"]) == ("21", "input")  # the running filter: the default
    assert len(h.odometry) == 4 and all(_finite(m) for m in h.odometry)
    status = h.diagnostics[-1].status[0]
    assert status.hardware_id == "imu_link" and "estimator" in status.name


def test_reset_service_and_set_pose(ros):
    h = Harness(*ros)
    for k in range(60):
        h.send(_imu(k, accel=(2.0, 0.0, 9.81)))
    assert h.odometry[-1].pose.pose.position.x > 0.2
    response = h.call(h.reset, Trigger.Request())
    assert response.success and "reset" in response.message
    h.send(_imu(60))
    assert abs(h.odometry[-1].pose.pose.position.x) < 1e-9
    assert h.node.runner.counters["resets"] == 1
    # set_pose, as robot_localization: the next message starts there
    pose = PoseWithCovarianceStamped()
    pose.header.frame_id = "odom"
    pose.pose.pose.position.x, pose.pose.pose.position.y = 100.0, -20.0
    q = quat.from_rpy(0.0, 0.0, math.radians(45.0))
    o = pose.pose.pose.orientation
    o.x, o.y, o.z, o.w = cv.quaternion_to_xyzw(q)
    h.set_pose_pub.publish(pose)
    assert spin_until(h.executor, lambda: h.node.runner.pending_pose is not None)
    h.send(_imu(61))
    out = cv.odometry_from_msg(h.odometry[-1])
    np.testing.assert_allclose(out["position"], [100.0, -20.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(out["q"], q, atol=1e-9)


# --- start-up from a parameter file: a typo or a bad value is named, never a silent default ---------
def _start_with_params_file(node_class, path: Path, *ros_args: str, **kwargs):
    """Start ``node_class`` as ``ros2 run ... --ros-args --params-file path [ros_args]`` would
    (in-process, a private context); returns the node (destroyed) and its fully qualified name,
    or raises what its start-up raised."""
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN,
               args=with_parameter_overlays(["--ros-args", "--params-file", str(path), *ros_args]))
    try:
        node = node_class(context=context, **kwargs)
        name = node.get_fully_qualified_name()
        node.destroy_node()
        return node, name
    finally:
        rclpy.try_shutdown(context=context)


RENAMED = ("-r", "__ns:=/robot1", "-r", "__node:=ins")


def test_a_renamed_node_in_a_namespace_still_reads_its_parameter_file(tmp_path):
    """The shipped files are keyed ``/**`` (every node, whatever its name): a node started renamed
    and in a namespace takes their values (keyed by the node's name, rclpy would skip the whole
    file for it without a word, and the node would run on its defaults)."""
    path = edited_params(tmp_path, "estimator.yaml", "\n    publish_divider: 1\n",
                         "\n    publish_divider: 3\n")
    node, name = _start_with_params_file(EstimatorNode, path, *RENAMED)
    assert name == "/robot1/ins" and node.runner.options.publish_divider == 3
    path = edited_params(tmp_path, "replay.yaml", "\n    seed: 1\n", "\n    seed: 7\n")
    node, name = _start_with_params_file(ReplayNode, path, *RENAMED, autostart=False)
    assert name == "/robot1/ins" and node.params.seed == 7


@pytest.mark.parametrize("name", ["estimator.yaml", "paper_16.yaml", "paper_28.yaml", "jackal_bag.yaml"])
def test_estimator_starts_from_each_parameter_file(name, capfd):
    """And its start-up line says which filter runs: the formulation (imu_role), the state count,
    the attitude treatment and the integrator of the file."""
    capfd.readouterr()
    node, _ = _start_with_params_file(EstimatorNode, PARAMS / name)
    config, _ = load_estimator_file(PARAMS / name)
    assert node.runner.config == config
    filter_ = (f"{config.filter_states} states, imu_role {config.imu_role} ({config.attitude}, "
               f"{config.integrator})")
    assert f"{filter_}, origin " in capfd.readouterr().err


def test_replay_starts_from_its_parameter_file():
    _start_with_params_file(ReplayNode, PARAMS / "replay.yaml", autostart=False)


NODE_START_ERRORS = [
    # (text in params/estimator.yaml, replacement, what the exit message must name)
    ("\n    max_gap_s: 1.0\n", "\n    max_gap_sec: 1.0\n", "unknown parameter(s): max_gap_sec"),
    ("\n    publish_navsatfix: false\n", "\n    publish_navsat_fix: false\n", "publish_navsat_fix"),
    ("\n    max_gap_s: 1.0\n", "\n    max_gap_s: 7200.0\n", "max_gap_s"),          # out of range
    ("\n    max_gap_s: 1.0\n", "\n    max_gap_s: 7200\n", "max_gap_s"),             # out of range, an integer
    ("\n    queue_depth: 50\n", "\n    queue_depth: 50.5\n", "queue_depth"),      # not a whole number
    ("\n    publish_tf: false\n", "\n    publish_tf: 1\n", "publish_tf"),          # a number for a bool
    ("\n    max_step_s: 0.05\n", "\n    max_step_s: 0.00001\n", "sub-steps"),
    ("\n    queue_depth: 50\n", "\n    queue_depth: 0\n", "queue_depth"),
    ("\n    qos: sensor_data\n", "\n    qos: best_effort\n", "qos"),
    ("\n    filter_states: 21\n", "\n    filter_states: 17\n", "filter_states"),
    ("\n    filter_states: 21\n", "\n    filter_states: 16\n", "imu_role 'input'"),  # the other role's
]


@pytest.mark.parametrize(("old", "new", "named"), NODE_START_ERRORS,
                         ids=[c[1].strip() for c in NODE_START_ERRORS])
def test_estimator_start_up_names_a_bad_parameter(tmp_path, old, new, named):
    path = edited_params(tmp_path, "estimator.yaml", old, new)
    with pytest.raises(SystemExit, match=re.escape(named)):
        _start_with_params_file(EstimatorNode, path)


SAME_VERDICT = [
    # (text in params/estimator.yaml, replacement): what process_bag's loader takes, the node takes
    ("\n    max_gap_s: 1.0\n", "\n    max_gap_s: 1.0\n    accel_noise_std_m_s2: 1\n"),  # integer for double
    ("\n    max_gap_s: 1.0\n", "\n    max_gap_s: 2\n"),
    ("\n    queue_depth: 50\n", "\n    queue_depth: 60.0\n"),                    # whole double for integer
    ("\n    imu_lever_arm_m: [0.0, 0.0, 0.0]\n", "\n    imu_lever_arm_m: [0, 1, 0]\n"),  # integers in a list
]


@pytest.mark.parametrize(("old", "new"), SAME_VERDICT, ids=[c[1].strip() for c in SAME_VERDICT])
def test_the_node_takes_what_process_bag_takes_from_the_same_file(tmp_path, old, new):
    """Issue 28: ``accel_noise_std_m_s2: 1`` was taken by process_bag and refused by the node
    (rclpy: INTEGER is not DOUBLE). Both now judge by the specification: the same values."""
    path = edited_params(tmp_path, "estimator.yaml", old, new)
    config, options = load_estimator_file(path)
    node, _ = _start_with_params_file(EstimatorNode, path)
    assert node.runner.config == config and node.runner.options == options
    assert (config, options) != load_estimator_file(PARAMS / "estimator.yaml")  # the edit took effect


@pytest.mark.parametrize(("old", "new", "named"), NODE_START_ERRORS,
                         ids=[c[1].strip() for c in NODE_START_ERRORS])
def test_process_bag_refuses_what_the_node_refuses(tmp_path, old, new, named):
    path = edited_params(tmp_path, "estimator.yaml", old, new)
    with pytest.raises(ConfigError, match=re.escape(named.split("parameter(s): ")[-1])):
        load_estimator_file(path)


def test_the_replay_takes_an_integer_trajectory_value_as_its_file_loader_does(tmp_path):
    path = edited_params(tmp_path, "replay.yaml", "\n      lat_deg: 55.0\n", "\n      lat_deg: 54\n")
    _, trajectory = load_replay_file(path)
    node, _ = _start_with_params_file(ReplayNode, path, autostart=False)
    assert trajectory["lat_deg"] == 54 and node.source.origin_lla_deg[0] == 54.0


def test_an_unknown_parameter_is_told_the_nearest_known_one(tmp_path):
    path = edited_params(tmp_path, "estimator.yaml", "\n    max_gap_s: 1.0\n", "\n    max_gap_sec: 1.0\n")
    with pytest.raises(SystemExit) as stop:
        _start_with_params_file(EstimatorNode, path)
    message = str(stop.value)
    assert "unknown parameter(s): max_gap_sec (did you mean max_gap_s for max_gap_sec?)" in message
    assert len(message) < 200  # not the list of every name (2.2 kB)
    with pytest.raises(ConfigError, match=re.escape("(did you mean max_gap_s for max_gap_sec?)")):
        load_estimator_file(path)


@pytest.mark.parametrize(("old", "new", "named"), [
    ("\n    rate_factor: 1.0\n", "\n    rate_factr: 1.0\n", "unknown parameter(s): rate_factr"),
    ("\n    rate_factor: 1.0\n", "\n    rate_factor: -2.0\n", "rate_factor"),
    ("\n    seed: 1\n", "\n    seed: 1.5\n", "seed"),
    ("\n      type: uniform_acceleration\n", "\n      type: uniform_acceleration\n      lat_degs: 3.0\n",
     "trajectory.lat_degs"),
])
def test_replay_start_up_names_a_bad_parameter(tmp_path, old, new, named):
    path = edited_params(tmp_path, "replay.yaml", old, new)
    with pytest.raises(SystemExit, match=re.escape(named)):
        _start_with_params_file(ReplayNode, path, autostart=False)
