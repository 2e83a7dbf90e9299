"""The input kind ``barometer`` (:mod:`sins_ukf_ros.inputs.barometer`) through the runner, the
settings, process_bag and the node: FluidPressure readings relative to the first one (or to a
datum's pressure), each refusal counted, the pressure bias a calibration state of the instance's
own (``barometer:<name>.pressure_bias``).

The runner's robot is at rest at the configured origin (the runner's static start)."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import rclpy
from bag_helpers import IMU, ODOM, read_bag, typestore, write_bag
from param_helpers import estimator_params_with
from rclpy.parameter import Parameter
from ros_helpers import domain_id, ros_context, spin_until
from rosbags.convert.converter import default_message
from sensor_msgs.msg import FluidPressure
from test_barometer import true_pressure
from test_runner_aiding import NOW_NS, _imu

from sins_ukf_core import earth
from sins_ukf_core.calibration import estimates
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.constants import DEG
from sins_ukf_core.parameters import ConfigError
from sins_ukf_ros import conversions as cv
from sins_ukf_ros import inputs
from sins_ukf_ros.bags.process import process
from sins_ukf_ros.bags.record import record
from sins_ukf_ros.diagnostics import DiagnosticsReport
from sins_ukf_ros.estimator_node import EstimatorNode
from sins_ukf_ros.params import NodeOptions
from sins_ukf_ros.runner import EstimatorRunner

ROOT = Path(__file__).resolve().parents[1]
FLUID_PRESSURE = "sensor_msgs/msg/FluidPressure"
BIAS = "barometer:baro.pressure_bias"


def _reading(stamp_ns: int, pressure_pa: float = 99_000.0, variance_pa2: float = 4.0, msg=None):
    msg = FluidPressure() if msg is None else msg
    msg.header.stamp.sec, msg.header.stamp.nanosec = cv.nanoseconds_to_stamp(stamp_ns)
    msg.header.frame_id = "baro_link"
    msg.fluid_pressure, msg.variance = float(pressure_pa), float(variance_pa2)
    return msg


def _baro(**settings) -> dict:
    return {"baro": {"kind": "barometer", "topic": "baro/pressure", "qos": "sensor_data", **settings}}


def _runner(settings: dict, config: EstimatorConfig | None = None, steps: int = 50) -> EstimatorRunner:
    runner = EstimatorRunner(config or EstimatorConfig(), NodeOptions().with_input_settings(settings))
    for k in range(steps):
        runner.process(_imu(k))
    return runner


def _height_m(runner: EstimatorRunner) -> float:
    return float(runner.estimator.solution().lla[2])


def test_readings_are_fused_relative_to_the_first_and_each_refusal_is_counted() -> None:
    """The first reading is the reference (``reference``, not fused), at the port's height (0.5 m
    above the IMU); the same pressure again is applied with no innovation to speak of; a variance
    of 0 gets the default std (``substituted``); a NaN, a negative pressure, a negative, a NaN and
    a huge variance are refused and counted; ten readings 5 Pa lower lift the
    estimate (at rest, most of it is taken as a bias) so that the two explain the 5 Pa: the bias
    less 11.8 Pa/m (rho g at 99 kPa, 287 K) times the lift within 2.5 Pa of -5 Pa. The bias state
    is the instance's."""
    runner = _runner(_baro(lever_arm_m=[0.2, 0.0, 0.5]))
    layout = runner.estimator.model.layout
    assert BIAS in layout and layout.state[BIAS].stop - layout.state[BIAS].start == 1
    cases = [(99_000.0, 4.0), (99_000.0, 4.0), (99_000.0, 0.0), (float("nan"), 4.0), (-5.0, 4.0),
             (99_000.0, -1.0), (99_000.0, float("nan")), (99_000.0, 1e7)]
    answers = []
    for k, (pressure_pa, variance_pa2) in enumerate(cases):
        runner.process(_imu(50 + k))
        msg = _reading(NOW_NS + (k + 1) * 10_000_000, pressure_pa, variance_pa2)
        result = runner.process_input("baro", msg)
        answers.append(result.reason or result.status)
        if k == 1:  # the reference's own pressure: predicted at the port's height as the reference was
            assert result.normalised_innovation < 0.01, result
    assert answers == ["reference", "applied", "applied", "non_finite_pressure", "non_positive_pressure",
                       "absurd_variance", "absurd_variance", "absurd_variance"]
    node, core = runner.aiding_counters["baro"], runner.estimator.aiding_counters["barometer:baro"]
    assert (node["received"], node["reference"], node["absurd_variance"]) == (8, 1, 3)
    assert (core["received"], core["applied"], core["substituted"]) == (2, 2, 1)
    _, _, values = DiagnosticsReport(runner).report()
    assert dict(values)["baro/pressure: refused: reference"] == "1"
    assert dict(values)["baro/pressure: refused: no_datum"] == "0"
    assert dict(values)[f"calibration: {BIAS}"].endswith(" Pa")
    before = _height_m(runner)
    for k in range(10):
        runner.process(_imu(60 + k))
        result = runner.process_input("baro", _reading(NOW_NS + (11 + k) * 10_000_000, 99_000.0 - 5.0, 9.0))
        assert result.status == "applied", result
    lifted = _height_m(runner) - before
    [(_, bias_pa, _, _)] = estimates(runner.estimator.model, runner.estimator.x, runner.estimator.p)
    assert lifted > 0.0 and bias_pa[0] < 0.0, (lifted, bias_pa)
    assert abs(bias_pa[0] - 11.8 * lifted + 5.0) < 2.5, (lifted, bias_pa)
    runner.reset()
    assert runner.input_memory == {}


def test_no_reference_before_the_filter_runs_nor_a_datum_before_its_fix() -> None:
    """Before the first IMU reading: ``no_reference``; with ``reference_pressure_pa`` and ``datum:
    first_fix``, before that fix: ``no_datum``; with the datum configured, that pressure at the datum's
    height is the reference and the first reading is fused."""
    runner = _runner(_baro(), steps=0)
    assert runner.process_input("baro", _reading(NOW_NS)).reason == "no_reference"
    runner = _runner(_baro(reference_pressure_pa=99_000.0), EstimatorConfig(datum="first_fix"))
    assert runner.process_input("baro", _reading(NOW_NS)).reason == "no_datum"
    runner = _runner(_baro(reference_pressure_pa=99_000.0))
    assert runner.process_input("baro", _reading(NOW_NS)).status == "applied"


def test_the_settings_are_checked_and_the_bias_state_is_optional() -> None:
    """``bias_prior_std_pa: 0``: no state (the layout as without the barometer); a bias state with
    ``imu_role: measurement`` (at start-up, or a change to it at run time), an unknown setting or a
    value out of range: a ConfigError naming it (the change refused)."""
    plain = EstimatorRunner(EstimatorConfig(), NodeOptions())
    runner = _runner(_baro(bias_prior_std_pa=0.0))
    assert BIAS not in runner.estimator.model.layout
    assert runner.estimator.model.layout.state_dim == plain.estimator.model.layout.state_dim
    with pytest.raises(ConfigError, match=r"baro: its calibration states \(barometer:baro\.pressure_bias\) "
                                          r"need imu_role input"):
        EstimatorRunner(EstimatorConfig(imu_role="measurement", filter_states=16),
                        NodeOptions().with_input_settings(_baro()))
    EstimatorRunner(EstimatorConfig(imu_role="measurement", filter_states=16),
                    NodeOptions().with_input_settings(_baro(bias_prior_std_pa=0.0)))
    check = _runner(_baro(), steps=0).check_changes({"imu_role": "measurement", "filter_states": 16})
    assert not check.ok and "baro: its calibration states" in check.reason, check
    for settings, error in (({"default_std_pa": 0.0}, r"baro\.default_std_pa"),
                            ({"sea_level_pa": 1.0}, r"baro\.sea_level_pa: not a setting")):
        with pytest.raises(ConfigError, match=error):
            inputs.instances(NodeOptions().with_input_settings(_baro(**settings)))


@pytest.fixture(scope="module")
def simulated_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The replay node's simulator through ``record`` (20 s of IMU at 100 Hz and the truth) with
    FluidPressure readings at 10 Hz on ``/baro/pressure`` from the truth's ellipsoidal height (ENU at
    the trajectory's start, 55 deg, 37 deg, 200 m): the test's atmosphere (test_barometer.py: a bias
    of 80 Pa and 0.2 Pa/s), 3 Pa of noise, the variance stated."""
    directory = tmp_path_factory.mktemp("barometer")
    record(directory / "sim", ROOT / "params" / "replay.yaml", "sqlite3",
           {"duration_s": 20.0, "output_rate_hz": 100.0})
    messages = read_bag(directory / "sim")
    origin_e = earth.geodetic_to_ecef(55.0 * DEG, 37.0 * DEG, 200.0)
    c_en = earth.dcm_ecef_from_enu(55.0 * DEG, 37.0 * DEG)
    truth, rng, readings = messages["/ground_truth/odometry"], np.random.default_rng(3), []
    t0_ns = truth[0][0]
    for t_ns, msg in truth[::10]:
        p = msg.pose.pose.position
        h_m = earth.ecef_to_geodetic(origin_e + c_en @ [p.x, p.y, p.z])[2]
        pressure_pa = true_pressure(h_m, (t_ns - t0_ns) * 1e-9, 200.0) + rng.normal(0.0, 3.0)
        reading = default_message(typestore("sqlite3"), FLUID_PRESSURE)
        reading.header = copy.deepcopy(msg.header)
        reading.header.frame_id = "baro_link"
        reading.fluid_pressure, reading.variance = float(pressure_pa), 9.0
        readings.append((t_ns, reading))
    return write_bag(directory / "baro", "sqlite3", {
        "/imu/data": (IMU, messages["/imu/data"]), "/ground_truth/odometry": (ODOM, truth),
        "/baro/pressure": (FLUID_PRESSURE, readings)})


def test_process_bag_fuses_the_barometer_from_the_bag(simulated_bag: Path, tmp_path: Path) -> None:
    """The readings read from the bag's CDR: the first the reference, the rest applied; the bias's
    line in the summary; the vertical error bounded where the IMU alone drifts away."""
    truth = "/ground_truth/odometry"
    params = estimator_params_with(tmp_path, "baro.yaml", use_fix=False, inputs="baro",
                                   baro={"kind": "barometer", "topic": "baro/pressure"})
    summary = process(simulated_bag, "/imu/data", params, tmp_path / "baro", quiet=True, truth_topic=truth)
    node, core = summary.aiding_inputs["baro"], summary.aiding_sensors["barometer:baro"]
    assert node["received"] == 201 and node["reference"] == 1, node
    assert core["applied"] >= 195, core
    assert [name for name, _ in summary.calibration] == [BIAS]
    vertical = np.abs(np.array(summary.errors_m)[:, 2])
    alone = process(simulated_bag, "/imu/data", estimator_params_with(tmp_path, "alone.yaml", use_fix=False),
                    tmp_path / "alone", quiet=True, truth_topic=truth)
    vertical_alone = np.abs(np.array(alone.errors_m)[:, 2])
    print(f"vertical error: max {vertical.max():.2f} m with the barometer, {vertical_alone.max():.2f} m "
          f"alone")
    assert vertical.max() < 5.0 and vertical_alone.max() > 2.0 * vertical.max(), (
        vertical.max(), vertical_alone.max())


@pytest.mark.ros
def test_the_node_declares_the_settings_and_subscribes_to_the_pressure() -> None:
    """``baro.bias_prior_std_pa`` declared as a double; a FluidPressure on ``baro/pressure`` counted
    under ``baro``; a bad value ends the start-up naming it."""
    with ros_context(domain_id()) as (context, executor):
        overrides = {"use_fix": False, "inputs": "baro", "baro.kind": "barometer",
                     "baro.topic": "baro/pressure", "baro.bias_prior_std_pa": 50.0}
        node = EstimatorNode(context=context, parameter_overrides=[
            Parameter(name, value=value) for name, value in overrides.items()])
        peer = rclpy.create_node("peer", context=context)
        executor.add_node(node)
        executor.add_node(peer)
        assert node.get_parameter("baro.bias_prior_std_pa").value == 50.0
        assert node.get_parameter("baro.default_std_pa").value == 10.0
        assert node.runner.input_instances()["baro"].settings.bias_prior_std_pa == 50.0
        assert BIAS in node.runner.estimator.model.layout
        assert node.aiding_subs["baro"].topic_name == "/baro/pressure"
        pub = peer.create_publisher(FluidPressure, "baro/pressure", 10)
        assert spin_until(executor, lambda: pub.get_subscription_count() == 1)
        pub.publish(_reading(NOW_NS))
        counts = node.runner.aiding_counters
        assert spin_until(executor, lambda: counts["baro"]["received"] == 1)
        node.destroy_node()
        with pytest.raises(SystemExit, match=r"baro\.default_std_pa"):
            EstimatorNode("second", context=context, parameter_overrides=[
                Parameter("inputs", value="baro"), Parameter("baro.kind", value="barometer"),
                Parameter("baro.topic", value="t"), Parameter("baro.default_std_pa", value=0.0)])
