"""The input kinds ``pose`` and ``odometry_pose`` (:mod:`sins_ukf_ros.inputs.pose`) through the
runner, the parameter file, process_bag and the node: absolute poses in world_frame and
differential ones in any frame, each refusal counted, each instance's own settings (its mode, lever
arm, floors) checked and kept apart.

The robot is at rest at the origin, level, heading East (the runner's static start): base_link's
pose in world_frame is the identity there."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import rclpy
from bag_helpers import IMU, ODOM, read_bag, write_bag
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from param_helpers import estimator_params_with
from rclpy.parameter import Parameter
from ros_helpers import domain_id, ros_context, spin_until
from test_runner_aiding import NOW_NS, _imu

from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.constants import DEG
from sins_ukf_core.parameters import ConfigError
from sins_ukf_ros import conversions as cv
from sins_ukf_ros import inputs
from sins_ukf_ros.bags.io import BagError
from sins_ukf_ros.bags.process import process
from sins_ukf_ros.bags.record import record
from sins_ukf_ros.diagnostics import DiagnosticsReport
from sins_ukf_ros.estimator_node import EstimatorNode
from sins_ukf_ros.params import NodeOptions
from sins_ukf_ros.runner import EstimatorRunner

ROOT = Path(__file__).resolve().parents[1]
COVARIANCE = np.diag([0.01] * 3 + [(1.0 * DEG) ** 2] * 3)


def _pose(stamp_ns: int, p=(0.0, 0.0, 0.0), q_wxyz=(1.0, 0.0, 0.0, 0.0), frame: str = "odom",
          covariance: np.ndarray = COVARIANCE, msg_type: type = PoseWithCovarianceStamped):
    msg = msg_type()
    msg.header.stamp.sec, msg.header.stamp.nanosec = cv.nanoseconds_to_stamp(stamp_ns)
    msg.header.frame_id = frame
    pose = msg.pose.pose
    pose.position.x, pose.position.y, pose.position.z = map(float, p)
    pose.orientation.w, pose.orientation.x, pose.orientation.y, pose.orientation.z = map(float, q_wxyz)
    msg.pose.covariance = np.asarray(covariance, dtype=float).reshape(-1)
    return msg


def _runner(settings: dict, config: EstimatorConfig | None = None) -> EstimatorRunner:
    runner = EstimatorRunner(config or EstimatorConfig(), NodeOptions().with_input_settings(settings))
    for k in range(50):  # at rest
        runner.process(_imu(k))
    return runner


def _mocap(**settings) -> dict:
    return {"mocap": {"kind": "pose", "topic": "mocap/pose", "qos": "sensor_data", **settings}}


def test_absolute_poses_are_fused_and_each_refusal_is_counted() -> None:
    """At the estimate: applied, under the core's ``pose:mocap``; in another frame, with a quaternion
    off unit norm or measuring nothing: refused and counted by the instance; with an unknown
    covariance: the default stds, counted as substituted (the lever arm's point, 0.5 m forward, is
    where the poses are); one 0.2 m off with 0.1 m stated pulls the estimate part of the way, one 5 m
    off is gated."""
    runner = _runner(_mocap(lever_arm_m=[0.5, 0.0, 0.0]))
    answers = [runner.process_input("mocap", _pose(NOW_NS, p=(0.5, 0.0, 0.0))).status]
    for k, variant in enumerate(({"frame": "map"}, {"q_wxyz": (0.9, 0.0, 0.0, 0.0)},
                                 {"covariance": np.eye(6) * 1e6}, {"covariance": np.zeros((6, 6))})):
        runner.process(_imu(50 + k))
        msg = _pose(NOW_NS + (k + 1) * 10_000_000, p=(0.5, 0.0, 0.0), **variant)
        result = runner.process_input("mocap", msg)
        answers.append(result.reason or result.status)
    assert answers == ["applied", "unexpected_frame", "not_a_rotation", "unmeasured", "applied"]
    node, core = runner.aiding_counters["mocap"], runner.estimator.aiding_counters["pose:mocap"]
    assert (node["received"], node["unexpected_frame"], node["not_a_rotation"], node["unmeasured"]) == (
        5, 1, 1, 1)
    assert (core["received"], core["applied"], core["substituted"]) == (2, 2, 1)
    _, _, values = DiagnosticsReport(runner).report()
    assert dict(values)["mocap/pose: refused: unexpected_frame"] == "1"
    assert dict(values)["mocap/pose: refused: no_previous_pose"] == "0"  # the kind's own reasons too
    before = runner.estimator.solution().p_n
    runner.process(_imu(60))
    stamp_ns = NOW_NS + 11 * 10_000_000
    result = runner.process_input("mocap", _pose(stamp_ns, p=(0.7, 0.0, 0.0)))
    assert result.status == "applied", result
    moved = runner.estimator.solution().p_n - before
    assert 0.01 < moved[0] < 0.2 and np.all(np.abs(moved[1:]) < 0.01), moved  # toward it, not past it
    runner.process(_imu(61))
    result = runner.process_input("mocap", _pose(stamp_ns + 10_000_000, p=(5.5, 0.0, 0.0)))
    assert result.status == "gated", result  # 5 m off, with 0.1 m stated


def test_garbled_poses_are_refused_and_counted_never_fused() -> None:
    """A NaN position, a NaN in the covariance, a NaN quaternion, a covariance of the wrong size: each
    refused with its reason (the core's ``non_finite`` and ``bad_covariance``, the instance's
    ``not_a_rotation`` and ``bad_covariance_type``), the state finite; in differential mode too."""
    for mode in ("absolute", "differential"):
        runner = _runner(_mocap(mode=mode))
        bad_covariance = COVARIANCE.copy()
        bad_covariance[0, 0] = np.nan
        reasons = []
        garbled = ({}, {"p": (np.nan, 0.0, 0.0)}, {"covariance": bad_covariance},
                   {"q_wxyz": (np.nan, 0.0, 0.0, 0.0)}, {"covariance": np.eye(5)})
        for k, variant in enumerate(garbled):
            runner.process(_imu(50 + k))
            msg = _pose(NOW_NS + (k + 1) * 10_000_000, **variant)
            reasons.append(runner.process_input("mocap", msg).reason)
        assert runner.aiding_counters["mocap"]["received"] == 5
        core = runner.estimator.aiding_counters["pose:mocap"]
        if mode == "absolute":
            assert reasons == [None, "non_finite", "bad_covariance", "not_a_rotation", "bad_covariance_type"]
            assert core["applied"] == 1
        else:  # the first starts; the NaN position spoils its pair and the next; the rest are the instance's
            assert reasons == ["no_previous_pose", "non_finite", "non_finite", "not_a_rotation",
                               "bad_covariance_type"]
            assert core["applied"] == 0
        assert np.all(np.isfinite(runner.estimator.x)) and np.all(np.isfinite(runner.estimator.p))


def test_an_absolute_pose_waits_for_the_datum_of_a_first_fix() -> None:
    runner = _runner(_mocap(), EstimatorConfig(datum="first_fix"))
    assert runner.process_input("mocap", _pose(NOW_NS)).reason == "no_datum"
    assert runner.aiding_counters["mocap"]["no_datum"] == 1


def test_differential_poses_in_a_frame_of_their_own() -> None:
    """In a frame the filter knows nothing of (``vio_odom``, turned 90 deg): the first pose, and the
    first after more than ``max_interval_s``, start the differencing (``no_previous_pose``); one at
    or before the previous is stale and keeps it; the others are fused as a body velocity (zero:
    at rest) at the midpoints, late, from the history."""
    runner = _runner({"vio": {"kind": "odometry_pose", "topic": "vio/odom", "qos": "sensor_data",
                              "mode": "differential", "max_interval_s": 0.05}})
    q = quat.from_rpy(0.0, 0.0, 90.0 * DEG)
    statuses, k = [], 50
    for offset_ms in (0, 20, 20, 40, 200, 220):
        while k <= 49 + offset_ms // 10:  # the readings up to the pose's stamp
            runner.process(_imu(k))
            k += 1
        msg = _pose(NOW_NS + offset_ms * 1_000_000, p=(3.0, 4.0, 0.0), q_wxyz=q, frame="vio_odom",
                    msg_type=Odometry)
        result = runner.process_input("vio", msg)
        statuses.append(result.reason or result.status)
    assert statuses == ["no_previous_pose", "applied", "stale_stamp", "applied", "no_previous_pose",
                        "applied"]
    core = runner.estimator.aiding_counters["pose:vio"]
    assert core["received"] == 3 and core["applied_late"] == 3
    assert runner.aiding_counters["vio"]["no_previous_pose"] == 2
    runner.reset()
    assert runner.input_memory == {}


def test_each_instance_has_its_own_settings_checked() -> None:
    """Two pose instances, one absolute with a lever arm, one differential; a setting a pose has
    not, a bad value or a kind's setting on the kind's own instance: a ConfigError naming it."""
    both = {**_mocap(lever_arm_m=[0.1, 0.2, 0.3]),
            "vslam": {"kind": "pose", "topic": "vslam/pose", "qos": "reliable", "mode": "differential"}}
    found = inputs.instances(NodeOptions().with_input_settings(both))
    mocap, vslam = found["mocap"].settings, found["vslam"].settings
    assert (mocap.mode, mocap.lever_arm_m) == ("absolute", [0.1, 0.2, 0.3])
    assert (vslam.mode, vslam.lever_arm_m) == ("differential", [0.0] * 3)
    assert found["pose"].settings == inputs.kind("pose").settings() and not found["pose"].enabled
    for settings, error in (({"mode": "relative"}, r"mocap\.mode: 'relative' is not one of"),
                            ({"lever_arm_m": [0.0, 0.0]}, r"mocap\.lever_arm_m"),
                            ({"rate_hz": 10.0}, r"mocap\.rate_hz: not a setting of an input instance "
                                                r"of kind pose \(those are kind, topic, qos, mode, lever")):
        with pytest.raises(ConfigError, match=error):
            inputs.instances(NodeOptions().with_input_settings(_mocap(**settings)))


@pytest.fixture(scope="module")
def simulated_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The replay node's simulator through ``record`` (20 s of IMU at 100 Hz and the truth's
    Odometry: base_link's pose in world_frame, ENU at the trajectory's start) with two pose sources
    made of the truth: ``/mocap/odometry`` (a copy) and ``/vio/odometry`` (in ``vio_odom``, a frame
    turned 40 deg and moved 100 m from the world's)."""
    directory = tmp_path_factory.mktemp("pose")
    record(directory / "sim", ROOT / "params" / "replay.yaml", "sqlite3",
           {"duration_s": 20.0, "output_rate_hz": 100.0})
    messages = read_bag(directory / "sim")
    turn = quat.from_rpy(0.0, 0.0, 40.0 * DEG)
    vio = []
    for t_ns, msg in messages["/ground_truth/odometry"]:
        moved = copy.deepcopy(msg)
        pose = moved.pose.pose
        position = [pose.position.x, pose.position.y, pose.position.z]
        p = np.array([100.0, -50.0, 3.0]) + quat.rotate(turn, position)
        q = quat.multiply(turn, cv.quaternion_from_msg(pose.orientation))
        pose.position.x, pose.position.y, pose.position.z = map(float, p)
        pose.orientation.w, pose.orientation.x, pose.orientation.y, pose.orientation.z = map(float, q)
        moved.header.frame_id = "vio_odom"
        vio.append((t_ns, moved))
    truth = messages["/ground_truth/odometry"]
    return write_bag(directory / "poses", "sqlite3", {
        "/imu/data": (IMU, messages["/imu/data"]), "/ground_truth/odometry": (ODOM, truth),
        "/mocap/odometry": (ODOM, truth), "/vio/odometry": (ODOM, vio)})


def _twist_rms_error(output: Path, bag: Path) -> float:
    """The RMS difference (m/s) of the output's base_link velocity from the truth's, both body axes,
    at the truth's stamps."""
    truth = {cv.stamp_to_nanoseconds(m.header.stamp): m.twist.twist.linear
             for _, m in read_bag(bag)["/ground_truth/odometry"]}
    errors = []
    for _, m in read_bag(output)["/odometry/filtered"]:
        true = truth.get(cv.stamp_to_nanoseconds(m.header.stamp))
        if true is not None:
            v = m.twist.twist.linear
            errors.append([v.x - true.x, v.y - true.y, v.z - true.z])
    assert len(errors) > 1000
    return float(np.sqrt(np.mean(np.sum(np.square(errors), axis=1))))


def _bag_params(tmp_path: Path, name: str, **options) -> Path:
    return estimator_params_with(tmp_path, name, use_fix=False, **options)


def test_process_bag_fuses_poses_from_the_bag(simulated_bag: Path, tmp_path: Path) -> None:
    """The truth's pose read from the bag's CDR as ``odometry_pose`` instances (its covariance all
    zeros: the default stds): absolute, every message applied with the default 0.1 m, 2 deg, the
    position within 5 cm of the truth; differential in a frame of its own (1 mm and 0.1 deg, so 0.14
    m/s on each velocity over the 10 ms between two: the poses' errors are taken as independent),
    every one after the first applied, base_link's velocity (the published twist, body axes) within
    1 m/s RMS of the truth's (measured 0.41, up to 300 m/s) where the IMU alone is beyond 10 m/s
    (measured 30.6).
    Not the position: body velocities leave the heading unobserved (every measurement in body axes),
    and at 300 m/s a degree of it is 5 m/s across the track. A topic fused twice or as
    the truth: a clear error."""
    truth = "/ground_truth/odometry"
    mocap = _bag_params(tmp_path, "mocap.yaml", inputs="mocap",
                        mocap={"kind": "odometry_pose", "topic": "mocap/odometry"})
    summary = process(simulated_bag, "/imu/data", mocap, tmp_path / "mocap", quiet=True, truth_topic=truth)
    received = summary.aiding_inputs["mocap"]["received"]
    core = summary.aiding_sensors["pose:mocap"]
    assert received == 2001 and core["substituted"] == received and core["applied"] >= received - 5, core
    assert np.linalg.norm(np.array(summary.errors_m), axis=1).max() < 0.05
    vio = _bag_params(tmp_path, "vio.yaml", inputs="vio",
                      vio={"kind": "odometry_pose", "topic": "vio/odometry", "mode": "differential",
                           "default_position_std_m": 0.001, "default_attitude_std_deg": 0.1})
    summary = process(simulated_bag, "/imu/data", vio, tmp_path / "vio", quiet=True, truth_topic=truth)
    assert summary.aiding_inputs["vio"]["no_previous_pose"] == 1
    assert summary.aiding_sensors["pose:vio"]["applied"] >= received - 5, summary.aiding_sensors["pose:vio"]
    vio_error_m_s = _twist_rms_error(tmp_path / "vio", simulated_bag)
    alone = process(simulated_bag, "/imu/data", _bag_params(tmp_path, "alone.yaml"), tmp_path / "alone",
                    quiet=True, truth_topic=truth)
    assert alone.aiding_sensors == {}
    alone_error_m_s = _twist_rms_error(tmp_path / "alone", simulated_bag)
    assert vio_error_m_s < 1.0 and alone_error_m_s > 10.0, (vio_error_m_s, alone_error_m_s)
    twice = _bag_params(tmp_path, "twice.yaml", inputs="mocap, again",
                        mocap={"kind": "odometry_pose", "topic": "mocap/odometry"},
                        again={"kind": "odometry_pose", "topic": "mocap/odometry"})
    with pytest.raises(BagError, match="again and mocap are both on /mocap/odometry"):
        process(simulated_bag, "/imu/data", twice, tmp_path / "twice", quiet=True)
    with pytest.raises(BagError, match="mocap and --truth-topic are both on /mocap/odometry"):
        process(simulated_bag, "/imu/data", mocap, tmp_path / "same", quiet=True,
                truth_topic="/mocap/odometry")


@pytest.mark.ros
def test_the_node_declares_the_settings_and_subscribes_to_the_pose() -> None:
    """``mocap.mode`` and ``mocap.lever_arm_m`` declared with their types; a PoseWithCovarianceStamped
    on ``mocap/pose`` counted under ``mocap``; a bad mode ends the start-up naming it."""
    with ros_context(domain_id()) as (context, executor):
        overrides = {"use_fix": False, "inputs": "mocap", "mocap.kind": "pose", "mocap.topic": "mocap/pose",
                     "mocap.lever_arm_m": [0.5, 0.0, 0.0]}
        node = EstimatorNode(context=context, parameter_overrides=[
            Parameter(name, value=value) for name, value in overrides.items()])
        peer = rclpy.create_node("peer", context=context)
        executor.add_node(node)
        executor.add_node(peer)
        assert node.get_parameter("mocap.mode").value == "absolute"
        assert list(node.get_parameter("mocap.lever_arm_m").value) == [0.5, 0.0, 0.0]
        assert node.runner.input_instances()["mocap"].settings.lever_arm_m == [0.5, 0.0, 0.0]
        assert node.aiding_subs["mocap"].topic_name == "/mocap/pose"
        pub = peer.create_publisher(PoseWithCovarianceStamped, "mocap/pose", 10)
        assert spin_until(executor, lambda: pub.get_subscription_count() == 1)
        pub.publish(_pose(NOW_NS))
        counts = node.runner.aiding_counters
        assert spin_until(executor, lambda: counts["mocap"]["received"] == 1)
        node.destroy_node()
        with pytest.raises(SystemExit, match=r"mocap\.mode: 'relative' is not one of"):
            EstimatorNode("second", context=context, parameter_overrides=[
                Parameter("inputs", value="mocap"), Parameter("mocap.kind", value="pose"),
                Parameter("mocap.topic", value="t"), Parameter("mocap.mode", value="relative")])
