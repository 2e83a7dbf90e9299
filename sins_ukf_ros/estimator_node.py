"""ROS 2 node ``estimator``: IMU messages in, one filter step each, odometry out.

A thin adapter: ROS in, :class:`~sins_ukf_ros.estimator_core.EstimatorRunner` (plain Python,
all the per-message logic), ROS out. Conversions live in :mod:`sins_ukf_ros.conversions`.

Topics (relative names, remap as usual):

- ``imu/data`` (sub, sensor_msgs/Imu): QoS ``sensor_data`` (best effort) or ``reliable``.
- ``odometry/filtered`` (pub, nav_msgs/Odometry): pose in ``world_frame`` (ENU at the
  initial geodetic position), twist in ``base_link_frame``, both covariances, every
  ``publish_divider``-th processed message, stamped with the IMU message's stamp.
- ``odometry/ecef`` (pub, nav_msgs/Odometry, when ``publish_ecef_odometry``): the same in
  ``earth_frame`` (ECEF, REP 105 ``earth``).
- ``fix/filtered`` (pub, sensor_msgs/NavSatFix, when ``publish_navsatfix``).
- ``/diagnostics`` (pub, diagnostic_msgs/DiagnosticArray, every ``diagnostics_period_s``).
- ``set_pose`` (sub, geometry_msgs/PoseWithCovarianceStamped, as robot_localization):
  re-initialise at that pose in ``world_frame`` at the next IMU message.

Services: ``reset`` (std_srvs/Trigger): forget the state, apply parameters that wait for a
reset (structure, initialisation, the geodetic origin) and re-initialise from the
parameters at the next IMU message. To move the origin at run time: set
``initial_latitude_deg`` etc. (accepted, pending) and call ``reset``.

Threads: by default (``imu_thread``) ``imu/data`` is taken in a thread of the node's own, which
waits on that subscription alone; the executor runs everything else. rclpy's executor rebuilds
its wait set over all of the node's entities (a dozen: parameter services, ``reset``, the
timer, ...) at every wake-up, in Python. A lock keeps the IMU steps, the parameter callback,
``reset``, ``set_pose`` and the diagnostics from running at once. With ``imu_thread`` false the
IMU callback runs in the executor like any other. Either way, messages found queued are stepped
together, up to :data:`IMU_BATCH`, and their odometry made from one batched solution, so a node
that fell behind (a scheduling stall) catches up at several times its input rate.

Parameters: every :class:`~sins_ukf_core.config.EstimatorConfig` field (description and
range from its metadata; ``params/estimator.yaml`` documents them all) plus the node's own
(:data:`~sins_ukf_ros.estimator_core.NODE_PARAMETERS`). A parameter given that the node does
not have (a typo) or a bad value ends start-up with a message naming it. Run-time changes are
validated and refused with a reason, keeping the old values; fields the core marks run-time
take effect at once, the others are accepted and take effect at the next ``reset``: the node
logs that, lists them under "pending reset for" in /diagnostics and the ``reset`` response
names them (rclpy drops the reason of a successful set, so ``ros2 param set`` itself only says
"successful").
"""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import gc
import threading
import typing
import weakref
from collections.abc import Callable, Iterator
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import CallbackGroup
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu, NavSatFix
from std_srvs.srv import Trigger

from sins_ukf_core.config import ConfigError, EstimatorConfig, field_metadata

from . import conversions as cv
from .estimator_core import (
    NODE_PARAMETERS,
    RUNNER_OPTION_CHECKS,
    DiagnosticsReport,
    EstimatorRunner,
    ProcessResult,
    Throttle,
    check_node_parameters,
    runner_options_from_parameters,
)
from .node_parameters import refuse_undeclared_overrides

__all__ = ["NODE_PARAMETERS", "EstimatorNode", "SubscriptionThread", "config_parameter_types", "main",
           "take_queued"]

IMU_BATCH = 10
"""Most IMU messages stepped before their odometry is made and published. The outputs of a
batch of ten cost about a quarter of ten made one by one (14 against 62 us a message, 16
states); bounded so that the first of a batch waits at most nine more steps (about 1.5 ms with
16 states, 2 ms with 28) for its odometry, and only when ten were already queued."""


def _descriptor(name: str, meta: Any | None = None, description: str = "", read_only: bool = False,
                type_: Parameter.Type | None = None) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(name=name, description=description, read_only=read_only)
    if type_ is not None:
        descriptor.type = type_.value
    if meta is None:
        return descriptor
    descriptor.description = meta["description"]
    if meta["runtime"]:
        descriptor.additional_constraints = "changes at run time"
    else:
        descriptor.additional_constraints = "takes effect at the next reset"
    if meta["choices"] is not None:
        descriptor.additional_constraints += f"; one of {', '.join(str(c) for c in meta['choices'])}"
        return descriptor
    if meta["low"] is None or meta["high"] is None:
        return descriptor
    if type_ == Parameter.Type.INTEGER:
        descriptor.integer_range = [IntegerRange(from_value=int(meta["low"]), to_value=int(meta["high"]),
                                                 step=1)]
    elif type_ == Parameter.Type.DOUBLE:
        descriptor.floating_point_range = [FloatingPointRange(from_value=float(meta["low"]),
                                                              to_value=float(meta["high"]), step=0.0)]
    else:
        descriptor.additional_constraints += (f"; {meta['length']} values, each in "
                                              f"[{meta['low']}, {meta['high']}]")
    return descriptor


_FIELD_TYPES = {"int": Parameter.Type.INTEGER, "float": Parameter.Type.DOUBLE, "str": Parameter.Type.STRING,
                "list[float]": Parameter.Type.DOUBLE_ARRAY, "bool": Parameter.Type.BOOL}


def config_parameter_types() -> dict[str, Parameter.Type]:
    """ROS parameter type of each EstimatorConfig field."""
    hints = typing.get_type_hints(EstimatorConfig)
    out = {}
    for f in dataclasses.fields(EstimatorConfig):
        hint = hints[f.name]
        key = {int: "int", float: "float", str: "str", bool: "bool"}.get(hint, "list[float]")
        out[f.name] = _FIELD_TYPES[key]
    return out


def _python_value(value: Any) -> Any:
    if isinstance(value, list | tuple) or hasattr(value, "tolist"):
        return [float(v) for v in value]
    return value


class EstimatorNode(Node):
    """The estimator node; ``kwargs`` go to ``Node`` (tests pass a private ``context``)."""

    def __init__(self, node_name: str = "estimator", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        defaults = EstimatorConfig().to_dict()
        self._config_types = config_parameter_types()
        try:
            for name, type_ in self._config_types.items():
                self.declare_parameter(name, defaults[name],
                                       _descriptor(name, field_metadata(name), type_=type_))
            for name, (default, description, read_only) in NODE_PARAMETERS.items():
                self.declare_parameter(name, default,
                                       _descriptor(name, description=description, read_only=read_only))
        except (InvalidParameterTypeException, InvalidParameterValueException) as error:
            raise SystemExit(f"estimator: bad parameter {name}: {' '.join(str(error).split())}") from None
        refuse_undeclared_overrides(self, "estimator", "params/estimator.yaml")
        values = {name: _python_value(self.get_parameter(name).value) for name in self._config_types}
        p = {name: self.get_parameter(name).value for name in NODE_PARAMETERS}
        try:
            config = EstimatorConfig.from_dict(values)
            check_node_parameters(p)
        except ConfigError as error:
            raise SystemExit(f"estimator: bad parameter: {error}") from None
        options = runner_options_from_parameters(p)
        self.runner = EstimatorRunner(config, options)
        self.diagnostics = DiagnosticsReport(self.runner)
        self.world_frame, self.base_link_frame = p["world_frame"], p["base_link_frame"]
        self.earth_frame = p["earth_frame"]
        self._throttle = Throttle(float(p["log_throttle_s"]))

        depth = int(p["queue_depth"])
        if p["qos"] == "sensor_data":
            imu_qos = QoSProfile(depth=depth, reliability=qos_profile_sensor_data.reliability,
                                 durability=qos_profile_sensor_data.durability,
                                 history=qos_profile_sensor_data.history)
        else:
            imu_qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        self._depth = depth
        self.odometry_pub = self.create_publisher(Odometry, "odometry/filtered", depth)
        self.ecef_pub = None
        self.fix_pub = None
        self._ensure_optional_publishers()
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # One lock around the runner: the IMU step may run in a thread of its own (imu_thread).
        self._runner_lock = threading.Lock()
        self.imu_thread: SubscriptionThread | None = None
        if p["imu_thread"]:
            self.imu_thread = SubscriptionThread(self, Imu, "imu/data", imu_qos, self._process_imu_batch,
                                                 IMU_BATCH)
            self.imu_sub = self.imu_thread.subscription
        else:
            self.imu_sub = self.create_subscription(Imu, "imu/data", self._on_imu, imu_qos, raw=True)
        self.set_pose_sub = self.create_subscription(PoseWithCovarianceStamped, "set_pose",
                                                     self._on_set_pose, 10)
        self.reset_srv = self.create_service(Trigger, "reset", self._on_reset)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.diagnostics_timer = self.create_timer(float(p["diagnostics_period_s"]),
                                                   self._publish_diagnostics)
        self._fix_msg = NavSatFix()
        c = config
        self.get_logger().info(
            f"{c.states} states ({c.attitude}, {c.integrator}), origin {c.initial_latitude_deg} deg, "
            f"{c.initial_longitude_deg} deg, {c.initial_height_m} m; imu/data QoS {p['qos']} depth {depth}"
            f"{', own thread' if self.imu_thread else ''}; "
            f"odometry/filtered in {self.world_frame} -> {self.base_link_frame}")
        if self.imu_thread is not None:
            self.imu_thread.start()

    def destroy_node(self) -> None:
        if self.imu_thread is not None:
            self.imu_thread.stop()
        super().destroy_node()

    def _ensure_optional_publishers(self) -> None:
        if self.runner.options.publish_ecef_odometry and self.ecef_pub is None:
            self.ecef_pub = self.create_publisher(Odometry, "odometry/ecef", self._depth)
        if self.runner.options.publish_navsatfix and self.fix_pub is None:
            self.fix_pub = self.create_publisher(NavSatFix, "fix/filtered", self._depth)

    # --- IMU in, odometry out ---------------------------------------------------------
    def _on_imu(self, data: bytes) -> None:
        # The executor path (imu_thread false): what is already queued is taken here, one take
        # each, rather than through another wait on the node's whole wait set.
        self._process_imu_batch([data, *take_queued(self.imu_sub, IMU_BATCH - 1)])

    def _process_imu_batch(self, messages: list[bytes]) -> None:
        # Serialised in and out: building the Python messages would cost more than the filter step.
        with self._runner_lock:
            results = self.runner.process_serialized_batch(messages, _deserialize_imu)
            for result in results:
                self._publish(result)

    def _publish(self, result: ProcessResult) -> None:
        if result.rejected:
            self._log_problem(result.reason or "rejected", f"rejected an IMU message: {result.reason}")
        elif result.status == "predicted":
            self._log_problem("saturated", "saturated IMU reading: prediction only")
        elif result.status == "reinitialised":
            self._log_problem("reinitialised", f"gap longer than max_gap_s "
                              f"({self.runner.config.max_gap_s} s): re-initialised at the last position")
        out = result.output
        if out is None:
            return
        self.odometry_pub.publish(cv.odometry_cdr(out.odometry, out.stamp_sec, out.stamp_nanosec,
                                                  self.world_frame, self.base_link_frame))
        if out.odometry_ecef is not None and self.ecef_pub is not None:
            self.ecef_pub.publish(cv.odometry_cdr(out.odometry_ecef, out.stamp_sec, out.stamp_nanosec,
                                                  self.earth_frame, self.base_link_frame))
        if out.navsatfix is not None and self.fix_pub is not None:
            cv.fill_navsatfix(self._fix_msg, out.navsatfix, out.stamp_sec, out.stamp_nanosec,
                              self.base_link_frame)
            self.fix_pub.publish(self._fix_msg)

    def _log_problem(self, key: str, text: str) -> None:
        if self._throttle.allow(key):
            suppressed = self._throttle.take_suppressed(key)
            if suppressed:
                text += f" ({suppressed} more since the last report)"
            self.get_logger().warning(text)

    # --- diagnostics ----------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        with self._runner_lock:
            level, message, values = self.diagnostics.report()
            hardware_id = self.runner.frame_id or "imu"
        status = DiagnosticStatus(level=bytes([level]), name=f"{self.get_name()}: sins_ukf estimator",
                                  message=message, hardware_id=hardware_id)
        status.values = [KeyValue(key=k, value=v) for k, v in values]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_pub.publish(array)

    # --- services and set_pose ----------------------------------------------------------------
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._runner_lock:
            response.message = self.runner.reset()
        response.success = True
        self.get_logger().info(response.message)
        return response

    def _on_set_pose(self, msg: PoseWithCovarianceStamped) -> None:
        if msg.header.frame_id not in ("", self.world_frame):
            self.get_logger().warning(f"set_pose ignored: frame_id {msg.header.frame_id!r} is not the world "
                                      f"frame {self.world_frame!r}")
            return
        pose = msg.pose.pose
        try:
            with self._runner_lock:
                text = self.runner.set_pose([pose.position.x, pose.position.y, pose.position.z],
                                            cv.quaternion_from_msg(pose.orientation), msg.pose.covariance)
        except ValueError as error:
            self.get_logger().warning(f"set_pose ignored: {error}")
            return
        self.get_logger().info(text)

    # --- parameters ---------------------------------------------------------------------------
    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        changes = {}
        for parameter in parameters:
            if parameter.name in NODE_PARAMETERS and parameter.name not in RUNNER_OPTION_CHECKS:
                return SetParametersResult(successful=False,
                                           reason=f"{parameter.name}: read-only (set it at start-up)")
            changes[parameter.name] = _python_value(parameter.value)
        with self._runner_lock:
            check = self.runner.check_changes(changes)
            if not check.ok:
                self.get_logger().warning(f"parameter change refused: {check.reason}")
                return SetParametersResult(successful=False, reason=check.reason)
            self.runner.apply_changes(check)
            self._ensure_optional_publishers()
        if check.deferred:
            self.get_logger().info(f"parameter change {check.reason}")
        return SetParametersResult(successful=True, reason=check.reason)


def take_queued(subscription: Any, limit: int) -> Iterator[Any]:
    """The messages already queued on ``subscription`` (raw bytes for a raw one), at most ``limit``,
    taken as the executor takes them but without a wait on the whole node for each."""
    for _ in range(limit):
        with subscription.handle:
            taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
        if taken is None:
            return
        yield taken[0]


class NoExecutorGroup(CallbackGroup):
    """The callback group of an entity that a thread of the node waits on itself: an executor
    never waits on it nor runs its callback (rclpy leaves out of its wait set whatever
    ``can_execute`` refuses)."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        pass


class SubscriptionThread:
    """A raw subscription of ``node`` to ``topic`` (``msg_type``, ``qos``) whose messages a thread
    takes, waiting on that subscription alone, and hands to ``handle`` as lists of what was
    queued (CDR bytes), at most ``limit`` at a time.

    The subscription (:attr:`subscription`) is in a :class:`NoExecutorGroup`, so no executor
    takes its messages too. The wait is the one ``rclpy.wait_for_message`` does (the subscription and a
    guard condition in an rcl wait set), kept for the thread's life, with the subscription's QoS
    events (incompatible QoS, ...), whose callbacks this thread runs: with Fast DDS a
    subscription notifies one wait set at a time, so an executor waiting on its events would
    leave this wait deaf to its messages (seen: 30-150 ms per message). An exception raised by
    ``handle`` is logged and raised again in whatever spins ``node``.

    An executor must support guard conditions and callback groups: rclpy's experimental
    ``EventsExecutor`` supports neither (run such a node with ``imu_thread`` false).
    """

    WAIT_TIMEOUT_NS = 200_000_000
    """Longest wait, ns: the thread notices a shut-down context within this even if no wake-up
    reaches it."""

    def __init__(self, node: Node, msg_type: Any, topic: str, qos: QoSProfile | int,
                 handle: Callable[[list[bytes]], None], limit: int) -> None:
        # The callback only runs if an executor ignores callback groups: then it still gets there.
        self.subscription = node.create_subscription(msg_type, topic, lambda data: handle([data]), qos,
                                                     raw=True, callback_group=NoExecutorGroup())
        self._node, self._handle, self._limit = node, handle, limit
        self._stopping = threading.Event()
        self._failure: BaseException | None = None
        self._events = list(self.subscription.event_handlers)  # in its NoExecutorGroup too
        self._wake = node.create_guard_condition(lambda: None, callback_group=NoExecutorGroup())
        self._report_failure = node.create_guard_condition(self._raise_failure)
        self._thread = threading.Thread(target=self._run, daemon=True,
                                        name=f"{node.get_name()}:{self.subscription.topic_name}")
        node.context.on_shutdown(self._on_context_shutdown)

    def start(self) -> None:
        self._thread.start()
        _RUNNING_THREADS.add(self)

    def stop(self) -> None:
        """Stop and join the thread (idempotent)."""
        self._stopping.set()
        if self._thread.is_alive():
            self._wake_up()
            self._thread.join()

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def join(self, timeout_s: float) -> None:
        """Wait up to ``timeout_s`` for the thread to end by itself (after a failure, say)."""
        self._thread.join(timeout_s)

    def _on_context_shutdown(self) -> None:
        self._stopping.set()
        self._wake_up()

    def _wake_up(self) -> None:
        try:
            self._wake.trigger()
        except Exception:  # a guard condition gone with its node or context: the wait times out
            pass

    def _run(self) -> None:
        context = self._node.context
        try:
            wait_set = _rclpy.WaitSet(1, 1, 0, 0, 0, len(self._events), context.handle)
            while not self._stopping.is_set() and context.ok():
                # As the executor does: no handle is destroyed while it is waited on.
                with contextlib.ExitStack() as in_use:
                    for entity in (self.subscription.handle, self._wake.handle, *self._events):
                        in_use.enter_context(entity)
                    wait_set.clear_entities()
                    wait_set.add_subscription(self.subscription.handle)
                    wait_set.add_guard_condition(self._wake.handle)
                    for event in self._events:
                        event.add_to_wait_set(wait_set)
                    wait_set.wait(self.WAIT_TIMEOUT_NS)
                    if self._stopping.is_set():
                        return
                    for event in self._events:
                        taken = event.take_data() if event.is_ready(wait_set) else None
                        if taken:
                            event.callback(taken)
                taken = list(take_queued(self.subscription, self._limit))
                if taken:
                    self._handle(taken)
        except Exception as error:  # handed to the spinning thread below
            if self._stopping.is_set() or not context.ok():
                return  # shutting down: the handles went away under the wait
            self._failure = error
            self._node.get_logger().error(f"the {self.subscription.topic_name} thread failed: {error!r}")
            self._report_failure.trigger()

    def _raise_failure(self) -> None:
        if self._failure is not None:
            raise RuntimeError(f"the {self.subscription.topic_name} thread failed") from self._failure


_RUNNING_THREADS: weakref.WeakSet[SubscriptionThread] = weakref.WeakSet()


@atexit.register
def _stop_running_threads() -> None:
    # A daemon thread still inside rcl's wait when the interpreter finalises aborts the process
    # ("terminate called without an active exception"): stop what a program left running.
    for thread in list(_RUNNING_THREADS):
        thread.stop()


def _deserialize_imu(data: bytes) -> Imu:
    return deserialize_message(data, Imu)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run sins_ukf_ros estimator``."""
    rclpy.init(args=args)
    node = None
    try:
        node = EstimatorNode()
        # Everything allocated so far (rclpy, numpy, scipy, the node) lives as long as the process:
        # out of the collector's sight, a full collection no longer stalls the IMU stream for ~20 ms.
        gc.freeze()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
