"""The nodes' parameters: the estimator node's and the replay node's own families, their ROS
declarations, and their parameter files, each read once.

Each family is a :class:`~sins_ukf_core.parameters.ParameterSet` (one specification per
parameter: default, description, range or choices, when it takes effect): the filter's is
:class:`~sins_ukf_core.config.EstimatorConfig`, the estimator node's own :class:`NodeOptions`,
the replay node's :class:`ReplayOptions` (``record_sim`` reads the same). From them come the
checks of a start-up value or a run-time change, the loading of a parameter file
(:func:`load_estimator_file`, :func:`load_replay_file`), the manuals in ``params/*.yaml``
(:func:`write_manual`, by :mod:`sins_ukf_ros.param_manuals`; checked by a test) and the ROS
declarations (:mod:`sins_ukf_ros.node_parameters`: the one module here that needs rclpy).

Run with ``python -m sins_ukf_ros.params params/*.yaml`` to rewrite the files' manual comments
from the specifications (values, notes after the generated text and section headers are kept).
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.imu_grades import SIMULATION_MODES
from sins_ukf_core.parameters import (
    ConfigError,
    ParameterSet,
    Spec,
    load_parameter_mapping,
    parameter,
    parameter_file_chain,
    split_families,
)
from sins_ukf_core.state import imu_role_of

from .imu_frame import RELATCH_MESSAGES
from .param_manuals import rewrite_manual

QOS_CHOICES = ("sensor_data", "reliable")
"""Values of the ``qos`` parameter (of the estimator and the replay node)."""
MAX_QUEUE_DEPTH = 1_000_000
TRAJECTORY_PREFIX = "trajectory."


@dataclass(frozen=True)
class NodeOptions(ParameterSet):
    """The estimator node's own parameters (the filter's are :class:`EstimatorConfig`);
    ``process_bag`` reads the same ones from the same file."""

    family: ClassVar[str] = "estimator node"
    world_frame: str = parameter("odom", "frame_id of the odometry pose: ENU at the initial geodetic "
                                 "position", when="startup")
    base_link_frame: str = parameter("base_link", "child_frame_id of the odometry (the IMU body, FLU axes)",
                                     when="startup")
    earth_frame: str = parameter("earth", "frame_id of the ECEF odometry (REP 105)", when="startup")
    imu_frame_id: str = parameter(
        "", "expected header.frame_id of the IMU; empty: the first message's, latched until reset, or "
        f"while it has had fewer than {RELATCH_MESSAGES} messages, until that many in a row come in one "
        "other frame (a stray first message: re-latched, the filter started again, counted "
        "imu_frame_relatched); messages from another frame are rejected (frame_id_changed)", when="startup")
    qos: str = parameter("sensor_data", "QoS of imu/data: sensor_data (best effort) or reliable",
                         choices=QOS_CHOICES, when="startup")
    queue_depth: int = parameter(50, "history depth of the imu/data subscription, the aiding subscriptions "
                                 "and the publishers, messages", 1, MAX_QUEUE_DEPTH, when="startup")
    imu_thread: bool = parameter(
        True, "take imu/data in a thread of the node's own that waits on that subscription alone; false: "
        "in the executor, like the other callbacks (rclpy's executor rebuilds its wait set over all the "
        "node's entities at every wake-up; rclpy's experimental EventsExecutor needs false)", when="startup")
    use_message_covariance: bool = parameter(
        False, "use the Imu message's covariances (REP 145) as the measurement noise when given; unknown "
        "(all zeros) blocks use the configured noise", when="runtime")
    publish_divider: int = parameter(1, "publish odometry every N-th processed message (1: every one)",
                                     1, 100_000, when="runtime")
    publish_ecef_odometry: bool = parameter(False, "also publish the ECEF solution on odometry/ecef",
                                            when="runtime")
    publish_navsatfix: bool = parameter(False, "also publish the geodetic position on fix/filtered",
                                        when="runtime")
    publish_tf: bool = parameter(
        False, "broadcast world_frame -> base_link_frame on /tf (tf2_msgs/TFMessage) with each odometry "
        "message, at its pose and stamp. Off by default: one node only may broadcast that transform, and "
        "a robot's odometry or localization node (robot_localization's publish_tf) often does already",
        when="runtime")
    use_fix: bool = parameter(
        True, "fuse sensor_msgs/NavSatFix on fix (GNSS position; NO_FIX refused, an unknown covariance "
        "replaced by gnss_default_std_m). On by default, as a navsat_transform user expects (it always "
        "subscribes to its fix): fix is the topic GNSS drivers publish (nmea_navsat_driver, ublox_gps), "
        "and a subscription nobody publishes to changes nothing", when="startup")
    fix_qos: str = parameter("sensor_data", "QoS of fix: sensor_data (best effort: matches reliable and "
                             "best-effort publishers) or reliable", choices=QOS_CHOICES, when="startup")
    use_gnss_velocity: bool = parameter(
        False, "fuse geometry_msgs/TwistWithCovarianceStamped on gnss/vel: the receiver's velocity in ENU "
        "(ublox's fix_velocity). Off by default: drivers publish velocity under other types and frames "
        "(nmea_navsat_driver's vel is a TwistStamped), so it is fused only when asked", when="startup")
    gnss_velocity_qos: str = parameter("sensor_data", "QoS of gnss/vel: sensor_data or reliable",
                                       choices=QOS_CHOICES, when="startup")
    use_wheel_odometry: bool = parameter(
        False, "fuse nav_msgs/Odometry on wheel/odometry: its twist, the components it measures. Off by "
        "default, as robot_localization fuses no odometry unless configured: wheel_lever_arm_m (where the "
        "twist is compared) and wheel_frame_id must be set for the robot first", when="startup")
    wheel_odometry_qos: str = parameter("sensor_data", "QoS of wheel/odometry: sensor_data or reliable",
                                        choices=QOS_CHOICES, when="startup")
    wheel_frame_id: str = parameter(
        "", "child_frame_id of wheel odometry whose twist is the odometer point's (wheel_lever_arm_m, "
        "base_link's axes); odometry in base_link_frame is taken too (its origin's twist, carried to that "
        "point with the estimated rate); any other child_frame_id is refused (unexpected_frame); empty: "
        "base_link_frame only", when="startup")
    wheel_unmeasured_variance_m2_s2: float = parameter(
        1e3, "a wheel odometry twist component whose variance exceeds this is taken as not measured and "
        "left out (drivers mark those with 1e6 or more), (m/s)^2", 1e-6, 1e12, when="runtime")
    use_imu_orientation: bool = parameter(
        False, "fuse the yaw of imu/data's own orientation (an AHRS's, ENU per REP 145) as base_link's "
        "heading, with the message's yaw variance (the configured heading_default_std_deg where its "
        "covariance is all zeros); the first one sets the yaw (heading_align_first). Off by default: "
        "many IMUs publish no orientation, or one whose yaw is only integrated rate (relative, drifting: "
        "no heading reference), and a magnetometer's yaw is wrong near steel", when="runtime")
    imu_orientation_interval_s: float = parameter(
        0.1, "the IMU's orientation is fused at most once per this interval (the first due one after "
        "it), s: an AHRS's yaw errors are correlated over seconds (its own filter, magnetic "
        "disturbances), so taken at every reading they would overstate its information; 0: every "
        "message, as robot_localization fuses it", 0.0, 3600.0, when="runtime")
    imu_yaw_offset_deg: float = parameter(
        0.0, "added to the IMU orientation's yaw (anticlockwise) so that it reads 0 facing true East, "
        "deg: 90 for an IMU that reads 0 facing north, minus the magnetic declination (east positive) "
        "for a yaw referenced to magnetic north (robot_localization's navsat_transform yaw_offset and "
        "magnetic_declination_radians together)", -360.0, 360.0, when="runtime")
    diagnostics_period_s: float = parameter(1.0, "period of /diagnostics, s", 1e-3, 3600.0, when="startup")
    log_throttle_s: float = parameter(5.0, "at most one log line per problem kind per this period, s",
                                      0.0, 86_400.0, when="startup")
    imu_timeout_s: float = parameter(
        5.0, "warn on the console when no IMU message has arrived on imu/data (its resolved name) for this "
        "long, at start-up or after a stream stopped, again at doubling intervals while it lasts, s; 0: "
        "never", 0.0, 3600.0, when="startup")
    imu_rate_tolerance: float = parameter(
        0.2, "warn on the console when the IMU rate (from the stamps, over 2 s) moves by more than this "
        "fraction from the rate it had (then the new reference), fraction", 0.01, 100.0, when="startup")
    status_period_s: float = parameter(
        10.0, "period of a one-line status on the console (IMU rate, received and rejected, health, the "
        "published position and attitude 1-sigma), s; 0: no status line", 0.0, 86_400.0, when="startup")
    mounting_source: str = parameter(
        "parameters", "where the IMU's mounting comes from: parameters (imu_rotation_rpy_deg, "
        "imu_lever_arm_m) or tf: the static transform base_link_frame -> the IMU messages' frame_id on "
        "/tf_static (a URDF's), as robot_localization reads it; the filter waits for it (IMU messages "
        "counted as waiting_for_mounting, a console warning) and takes it once, before its first step",
        choices=("parameters", "tf"), when="startup")
    odom_frame: str = parameter(
        "", "for a navigation stack with GNSS fused (REP 105, Nav2): the frame of a continuous pose "
        "(odometry/local; with publish_tf the transforms world_frame -> odom_frame -> base_link_frame "
        "instead of world_frame -> base_link_frame); world_frame is then map, ENU at the datum, and "
        "world_frame -> odom_frame carries the fixes' corrections (docs/ros.md); empty: none",
        when="startup")
    inputs: str = parameter(
        "", "more input instances, beside the single-input ones (use_fix etc.): names separated by commas "
        "(\"vio, gps2\"), each configured by <name>.kind (an input kind: docs/inputs.md lists the "
        "built-in ones, pose among them, and how to register one), <name>.topic (relative: remappable), "
        "optionally <name>.qos (sensor_data or reliable) and its kind's own settings (a pose's "
        "<name>.mode, <name>.lever_arm_m, ...: docs/inputs.md); each is counted, gated and reported on "
        "its own", when="startup")
    late_catch_up_steps: int = parameter(8, "readings a late aiding message re-runs per IMU message "
                                         "(docs/ros.md); 0: all in its callback", 0, 1000, when="startup")
    realtime_priority: int = parameter(
        0, "SCHED_FIFO priority (1-99) of the threads on the IMU path: the middleware's receive threads, "
        "the thread that steps the filter and publishes the odometry, the executor's (it holds the lock "
        "that thread waits for: sins_ukf_ros/realtime.py), as ros2_control's thread_priority; needs "
        "CAP_SYS_NICE or an rtprio limit: refused, a warning, the count in /diagnostics and normal "
        "priority (docs/performance.md); 0: normal priority", 0, 99,
        when="startup")

    def __post_init__(self) -> None:
        super().__post_init__()
        if not hasattr(self, "_input_settings"):
            object.__setattr__(self, "_input_settings", {})

    @property
    def input_settings(self) -> dict[str, dict[str, Any]]:
        """Per instance named in ``inputs``, its ``<name>.*`` settings (``kind``, ``topic``, ``qos``
        and its kind's own)."""
        return self._input_settings  # type: ignore[attr-defined]

    def with_input_settings(self, settings: Mapping[str, Mapping[str, Any]]) -> NodeOptions:
        """A copy with the instances' settings (checked: :func:`input_instance_settings`)."""
        copy = dataclasses.replace(self)
        object.__setattr__(copy, "_input_settings", {name: dict(v) for name, v in settings.items()})
        return copy

    def replace(self, **changes: Any) -> NodeOptions:
        return super().replace(**changes).with_input_settings(self.input_settings)


INPUT_SETTINGS = {"kind": None, "topic": None, "qos": "sensor_data"}
"""The settings every input instance named in ``inputs`` has (``<name>.<setting>``) and their
defaults (None: required); the rest of its ``<name>.*`` are its kind's own, checked by the kind
(:func:`sins_ukf_ros.inputs.kind_settings`)."""


def input_instance_settings(values: Mapping[str, Any], names: str) -> tuple[dict[str, dict[str, Any]],
                                                                           dict[str, Any]]:
    """The ``<name>.<setting>`` entries of ``values`` for each name of ``inputs`` (a nested mapping
    under the name, as a YAML file writes them, or dotted keys), checked, and the rest of ``values``.
    ConfigError for a missing kind or topic, an unknown QoS, a name used twice (a setting of the
    kind's own is checked by the kind, when the instances are made)."""
    listed = [n.strip() for n in names.split(",") if n.strip()]
    if len(set(listed)) != len(listed):
        raise ConfigError(f"inputs: a name is listed twice in {names!r}")
    settings: dict[str, dict[str, Any]] = {name: {} for name in listed}
    rest = {}
    for key, value in values.items():
        name, _, setting = key.partition(".")
        if name in settings and isinstance(value, Mapping) and not setting:
            settings[name].update({str(k): v for k, v in value.items()})
        elif name in settings and setting:
            settings[name][setting] = value
        else:
            rest[key] = value
    for name, given in settings.items():
        for setting, default in INPUT_SETTINGS.items():
            value = given.setdefault(setting, default)
            if not isinstance(value, str) or not value:
                raise ConfigError(f"{name}.{setting}: expected a non-empty string, got {value!r}")
        if given["qos"] not in QOS_CHOICES:
            raise ConfigError(f"{name}.qos: {given['qos']!r} is not one of {list(QOS_CHOICES)}")
    return settings, rest


@dataclass(frozen=True)
class ReplayOptions(ParameterSet):
    """The replay node's parameters (and ``record_sim``'s), all read-only; the trajectory's are
    ``trajectory.<key>`` (:data:`sins_ukf_ros.replay_core.TRAJECTORY_KEYS`), checked by the
    trajectory itself."""

    family: ClassVar[str] = "replay"

    imu_profile_file: str = parameter(
        "", "YAML file of the IMU profile (the keys of params/adis16354.yaml); empty: the built-in "
        "ADIS16354 typical figures, the same as params/adis16354.yaml", when="startup")
    mode: str = parameter(
        "real", "sensor model: perfect (the truth), ideal (white noise only) or real (plus turn-on and "
        "in-run biases, scale factors, quantisation, saturation)", choices=SIMULATION_MODES, when="startup")
    seed: int = parameter(1, "random seed of the simulated errors", 0, when="startup")
    run: int = parameter(0, "run index of the random stream: run i of a Monte Carlo batch with this seed",
                         0, when="startup")
    output_rate_hz: float = parameter(
        0.0, "IMU output rate, Hz; 0: the device path (819.2 Hz internal rate, on-chip FIR, decimation, "
        "as in the profile); other rates sample the truth directly at that rate", 0.0, when="startup")
    duration_s: float = parameter(0.0, "length of the data, s; 0: the trajectory's duration_s", 0.0,
                                  when="startup")
    rate_factor: float = parameter(1.0, "pacing: 1.0 real time, 2.0 twice as fast, 0.0 as fast as possible",
                                   0.0, when="startup")
    start_stamp_s: float = parameter(0.0, "stamp of simulated time 0, s since the epoch; 0: the ROS clock "
                                     "when publishing starts", 0.0, when="startup")
    wait_for_subscribers: int = parameter(
        1, "wait until imu/data has this many subscribers before publishing (0: do not wait: a reading "
        "published before the estimator listens is lost, and the estimator then starts at rest on a "
        "moving vehicle)", 0, when="startup")
    wait_timeout_s: float = parameter(30.0, "give up waiting for subscribers after this long and start "
                                      "anyway, s", 0.0, when="startup")
    start_delay_s: float = parameter(
        0.5, "wait this long before publishing, after the subscribers, s: the subscriber matches the "
        "publisher a moment after the publisher sees it, and best effort resends nothing", 0.0,
        when="startup")
    exit_when_done: bool = parameter(True, "end the process after the last message", when="startup")
    frame_id: str = parameter("imu_link", "header.frame_id of the Imu messages", when="startup")
    world_frame: str = parameter("odom", "frame_id of the ground truth: the ENU frame at the trajectory's "
                                 "start point", when="startup")
    base_link_frame: str = parameter("base_link", "child_frame_id of the ground truth", when="startup")
    qos: str = parameter("sensor_data", "QoS of imu/data and of the simulated fix, gnss/vel and "
                         "wheel/odometry: sensor_data (best effort) or reliable", choices=QOS_CHOICES,
                         when="startup")
    queue_depth: int = parameter(50, "history depth of the publishers, messages", 1, MAX_QUEUE_DEPTH,
                                 when="startup")
    publish_covariance: bool = parameter(
        True, "fill the Imu covariances from the simulator's per-sample noise (false: all zeros, "
        "\"unknown\" in REP 145)", when="startup")
    publish_truth: bool = parameter(True, "publish ground_truth/odometry", when="startup")
    truth_divider: int = parameter(1, "publish the truth with every N-th Imu message (0: never)", 0,
                                   when="startup")
    bag: str = parameter(
        "", "publish the sensor_msgs/Imu topic of this bag (ROS 1 .bag, ROS 2 bag directory, .db3 or .mcap) "
        "instead of the simulator: recorded stamps, frame_id, readings and covariances, recorded timing "
        "scaled by rate_factor; no truth; empty: the simulator", when="startup")
    bag_topic: str = parameter("/imu/data", "bag: its sensor_msgs/Imu topic", when="startup")
    loop: bool = parameter(False, "bag: replay it again and again; before each new pass the estimator is "
                           "reset through reset_service (the recorded stamps repeat, so they jump back)",
                           when="startup")
    reset_service: str = parameter("reset", "bag with loop: the estimator's std_srvs/Trigger reset service",
                                   when="startup")
    loop_pause_s: float = parameter(
        0.5, "bag with loop: pause after a pass before the reset, so the estimator has handled every "
        "message of that pass, s", 0.0, when="startup")
    publish_fix: bool = parameter(
        False, "simulator: also publish GNSS fixes of the antenna (gnss_lever_arm_m) on fix "
        "(sensor_msgs/NavSatFix, STATUS_FIX, COVARIANCE_TYPE_DIAGONAL_KNOWN with fix_std_m squared), from "
        "the truth by sins_ukf_core.sim.aiding.GnssReceiver, interleaved with imu/data by stamp",
        when="startup")
    fix_rate_hz: float = parameter(10.0, "simulator: GNSS fix (and velocity) rate, Hz; fixes at k / rate",
                                   0.0, 100.0, when="startup", above_low=True)
    fix_std_m: list[float] = parameter(
        [1.5, 3.0], "simulator: white GNSS position noise (the declared std): horizontal (East and North "
        "each), vertical, m", 0.0, 1000.0, length=2, when="startup")
    fix_correlated_std_m: list[float] = parameter(
        [0.0, 0.0], "simulator: first-order Gauss-Markov position error (multipath, atmosphere; not "
        "declared in the covariance): steady-state std horizontal, vertical, m; 0: none", 0.0, 1000.0,
        length=2, when="startup")
    fix_correlation_time_s: float = parameter(
        0.0, "simulator: correlation time of fix_correlated_std_m, s (> 0 when that is)", 0.0,
        when="startup")
    fix_outages_s: list[float] = parameter(
        [0.0, 0.0], "simulator: GNSS outages, no fix and no velocity inside [start, end] (closed), s: a flat "
        "list of start, end pairs, e.g. [20.0, 30.0, 50.0, 55.0]; the default [0.0, 0.0] removes nothing "
        "(the first fix is at 1 / fix_rate_hz; a ROS array parameter cannot be empty)", when="startup")
    fix_outlier_probability: float = parameter(
        0.0, "simulator: probability of a fix jumping by N(0, fix_outlier_std_m^2) per ENU axis (not "
        "declared in the covariance)", 0.0, 1.0, when="startup")
    fix_outlier_std_m: float = parameter(30.0, "simulator: std of an outlier's jump, m", 0.0,
                                         when="startup")
    fix_frame_id: str = parameter("gps", "header.frame_id of fix and gnss/vel (the antenna)", when="startup")
    gnss_lever_arm_m: list[float] = parameter(
        [0.0, 0.0, 0.0], "simulator: the antenna in base_link's axes from its origin (the IMU), m: the "
        "estimator's gnss_lever_arm_m", -100.0, 100.0, length=3, when="startup")
    publish_gnss_velocity: bool = parameter(
        False, "simulator: also publish the antenna's velocity on gnss/vel "
        "(geometry_msgs/TwistWithCovarianceStamped, ENU at the fix, linear covariance "
        "gnss_velocity_std_m_s squared, the rates unmeasured at 1e6) at each fix's epoch", when="startup")
    gnss_velocity_std_m_s: float = parameter(0.1, "simulator: white GNSS velocity noise per ENU axis (the "
                                             "declared std), m/s", 0.0, when="startup")
    publish_wheel_odometry: bool = parameter(
        False, "simulator: also publish wheel odometry on wheel/odometry (nav_msgs/Odometry: the forward "
        "speed of the point at wheel_lever_arm_m in twist.linear.x with variance wheel_std_m_s squared; "
        "vy, vz, the rates and the pose not measured, variance 1e6), from the truth by "
        "sins_ukf_core.sim.aiding.WheelOdometer; meaningful on a ground vehicle (trajectory.type "
        "ground_vehicle)", when="startup")
    wheel_rate_hz: float = parameter(50.0, "simulator: wheel odometry rate, Hz", 0.0, 1000.0, when="startup",
                                     above_low=True)
    wheel_std_m_s: float = parameter(0.05, "simulator: white wheel speed noise (the declared std), m/s", 0.0,
                                     when="startup")
    wheel_scale_error: float = parameter(
        0.0, "simulator: wheel speed scale error (a tyre radius error, not declared), fraction: the "
        "reading is (1 + this) times the speed", -0.5, 0.5, when="startup")
    wheel_slip_probability: float = parameter(
        0.0, "simulator: probability of a reading jumping by N(0, wheel_slip_std_m_s^2) (slip or skid)",
        0.0, 1.0, when="startup")
    wheel_slip_std_m_s: float = parameter(1.0, "simulator: std of a slip's jump, m/s", 0.0, when="startup")
    wheel_outages_s: list[float] = parameter(
        [0.0, 0.0], "simulator: wheel odometry outages, flat start, end pairs as fix_outages_s, s; the "
        "default [0.0, 0.0] removes nothing", when="startup")
    wheel_lever_arm_m: list[float] = parameter(
        [0.0, 0.0, 0.0], "simulator: the odometer's point in base_link's axes from its origin, m (the "
        "estimator's wheel_lever_arm_m); off the origin it needs a wheel_frame_id", -100.0, 100.0, length=3,
        when="startup")
    wheel_frame_id: str = parameter(
        "", "child_frame_id of wheel/odometry, the frame at wheel_lever_arm_m whose origin's twist it is "
        "(the estimator's wheel_frame_id); empty: base_link_frame", when="startup")


ESTIMATOR_FAMILIES = (NodeOptions, EstimatorConfig)
"""What the estimator node's parameter file holds, in the order of its manual."""


def filter_parameters(states: int) -> dict[str, Any]:
    """The estimator parameters that select the filter of ``states`` states (one of
    ``STATE_SIZES``): the count and the ``imu_role`` it is a count of
    (:func:`~sins_ukf_core.state.imu_role_of`), which a configuration must both name
    (``EstimatorConfig.validate``); for what names a filter by its count alone (the benchmarks'
    ``--states``, the tests)."""
    try:
        return {"imu_role": imu_role_of(states), "filter_states": states}
    except ValueError as error:
        raise ConfigError(str(error)) from None


# --- parameter files ----------------------------------------------------------------------------
def load_estimator_file(path: str | Path | None, node_name: str = "estimator") -> tuple[EstimatorConfig,
                                                                                         NodeOptions]:
    """The filter's configuration and the node's options from the estimator node's parameter file
    (its ``ros__parameters`` for a node named ``node_name``: ``/**``, the name, or the file's only
    node), read once; None: the defaults. Raises ``ConfigError`` naming the file and parameter."""
    values = load_parameter_mapping(path, node_name) if path is not None else {}
    try:
        settings, values = input_instance_settings(values, values.get("inputs", "") or "")
    except (ConfigError, AttributeError) as error:  # AttributeError: inputs not a string
        raise ConfigError(f"{path}: inputs: {error}") from None
    options, config = split_families(values, ESTIMATOR_FAMILIES, str(path or ""), "estimator")
    return config, options.with_input_settings(settings)


def load_replay_file(path: str | Path | None, node_name: str = "replay") -> tuple[ReplayOptions,
                                                                                 dict[str, Any]]:
    """The replay options and the trajectory's values (``trajectory.<key>``: nested or dotted in
    the file, returned without the prefix; ``type`` included when given) of the replay node's
    parameter file, read once; None: the defaults."""
    values = dict(load_parameter_mapping(path, node_name)) if path is not None else {}
    trajectory: dict[str, Any] = {}
    nested = values.pop("trajectory", None)
    if isinstance(nested, Mapping):
        trajectory.update(nested)
    for key in [k for k in values if k.startswith(TRAJECTORY_PREFIX)]:
        trajectory[key[len(TRAJECTORY_PREFIX):]] = values.pop(key)
    values.pop("use_sim_time", None)  # rclpy's own, allowed in any node's file
    (options,) = split_families(values, (ReplayOptions,), str(path or ""), "replay")
    return options, trajectory


def with_parameter_overlays(args: Sequence[str]) -> list[str]:
    """A node's command line with each ``--params-file`` that is an overlay (one with
    :data:`~sins_ukf_core.parameters.BASE_KEY`) preceded by the files it stands on, deepest base
    first: rcl reads no ``base_file``, but it merges several parameter files in order, a later
    one's values winning, which is what an overlay means. So ``ros2 run ... --params-file
    params/paper_16.yaml`` starts the node with what :func:`load_estimator_file` reads from that
    file, ``-p`` values still winning over both. A file that cannot be read is left to rcl, whose
    message names it."""
    out: list[str] = []
    for index, arg in enumerate(args):
        if index > 0 and args[index - 1] == "--params-file":
            try:
                chain = parameter_file_chain(arg)
            except ConfigError:
                chain = [Path(arg)]
            for base in chain[:-1]:
                out += [str(base), "--params-file"]
        out.append(arg)
    return out


# --- the manuals ------------------------------------------------------------------------------------
def manual_specs(path: str | Path) -> dict[str, tuple[Spec, Any]]:
    """Every parameter a shipped file documents (by the family its name says it holds: a replay
    file's ``replay.yaml``, anything else the estimator's), with its default."""
    families = (ReplayOptions,) if Path(path).name.startswith("replay") else ESTIMATOR_FAMILIES
    return {name: (spec, family.defaults()[name]) for family in families
            for name, spec in family.specs().items()}


def write_manual(path: str | Path) -> bool:
    """Rewrite the generated part of each parameter's comment in a shipped parameter file from the
    specifications of the family it holds (:func:`manual_specs`,
    :func:`sins_ukf_ros.param_manuals.rewrite_manual`); returns whether the file changed."""
    return rewrite_manual(path, manual_specs(path))


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m sins_ukf_ros.params FILE...``: rewrite the files' manual comments."""
    paths = list(sys.argv[1:] if argv is None else argv)
    if not paths:
        print("usage: python -m sins_ukf_ros.params params/FILE.yaml ...", file=sys.stderr)
        return 2
    for path in paths:
        try:
            changed = write_manual(path)
        except (OSError, ConfigError) as error:
            print(f"params: {path}: {error}", file=sys.stderr)
            return 1
        print(f"{path}: {'rewritten' if changed else 'up to date'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
