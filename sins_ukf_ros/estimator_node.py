"""ROS 2 node ``estimator``: IMU messages in, one filter step each, odometry out.

A thin adapter: ROS in, :class:`~sins_ukf_ros.runner.EstimatorRunner` (plain Python,
all the per-message logic), ROS out. Conversions live in :mod:`sins_ukf_ros.conversions`.

Topics (relative names, remap as usual):

- ``imu/data`` (sub, sensor_msgs/Imu): QoS ``sensor_data`` (best effort) or ``reliable``.
- ``odometry/filtered`` (pub, nav_msgs/Odometry): pose in ``world_frame`` (ENU at the
  initial geodetic position), twist in ``base_link_frame``, both covariances, every
  ``publish_divider``-th processed message, stamped with the IMU message's stamp.
- ``odometry/ecef`` (pub, nav_msgs/Odometry, when ``publish_ecef_odometry``): the same in
  ``earth_frame`` (ECEF, REP 105 ``earth``).
- ``fix/filtered`` (pub, sensor_msgs/NavSatFix, when ``publish_navsatfix``).
- ``/tf`` (pub, tf2_msgs/TFMessage, when ``publish_tf``): ``world_frame -> base_link_frame`` at
  each odometry message's pose and stamp (:mod:`sins_ukf_ros.tf`); without tf2_msgs one warning,
  nothing broadcast, the count in /diagnostics.
- ``/diagnostics`` (pub, diagnostic_msgs/DiagnosticArray, every ``diagnostics_period_s``).
- With ``odom_frame`` (REP 105 for Nav2, :mod:`sins_ukf_ros.frames_node`): ``odometry/local`` (pub,
  nav_msgs/Odometry, continuous, in ``odom_frame``) and, with ``publish_tf``, ``world_frame ->
  odom_frame -> base_link_frame`` on ``/tf``; with ``mounting_source`` tf, ``/tf_static`` (sub) for
  the IMU's mounting; ``fromLL`` / ``toLL`` (robot_localization's services, where importable).
- ``set_pose`` (sub, geometry_msgs/PoseWithCovarianceStamped, as robot_localization):
  re-initialise at that pose in ``world_frame`` at the next IMU message.
- Aiding (sub, one per input instance its parameters turn on, QoS ``<input>_qos``; the kinds,
  their message types and topics in :mod:`sins_ukf_ros.inputs`): ``fix`` (sensor_msgs/NavSatFix,
  ``use_fix``, on by default), ``gnss/vel`` (geometry_msgs/TwistWithCovarianceStamped, ENU,
  ``use_gnss_velocity``) and ``wheel/odometry`` (nav_msgs/Odometry, its twist,
  ``use_wheel_odometry``): each message fused at its stamp (:mod:`sins_ukf_ros.runner_aiding`), or
  refused and counted (in /diagnostics, under the topic's name).

Services: ``reset`` (std_srvs/Trigger): forget the state, apply parameters that wait for a
reset (structure, initialisation, the geodetic origin) and re-initialise from the
parameters at the next IMU message. To move the origin at run time: set
``initial_latitude_deg`` etc. (accepted, pending) and call ``reset``.

Threads: by default (``imu_thread``) ``imu/data`` is taken in a thread of the node's own, which
waits on that subscription alone; the executor runs everything else. rclpy's executor rebuilds
its wait set over all of the node's entities (a dozen: parameter services, ``reset``, the
timer, ...) at every wake-up, in Python. A lock keeps the IMU steps, the aiding messages, the
parameter callback, ``reset``, ``set_pose`` and the diagnostics from running at once; the aiding
messages, the diagnostics and the console check take it in the gap after an IMU batch
(:mod:`sins_ukf_ros.imu_gap`), not at a moment an Imu message would wait for them. An aiding
message applied late does not re-run the IMU steps since its stamp under it: it is caught up over
the following IMU messages, ``late_catch_up_steps`` re-run steps after each batch's odometry is
published (:mod:`sins_ukf_core.late`), so the IMU thread never waits for a whole re-run. With
``imu_thread`` false the
IMU callback runs in the executor like any other. Either way, messages found queued are stepped
together, up to :data:`IMU_BATCH`, and their odometry made from one batched solution, so a node
that fell behind (a scheduling stall) catches up at several times its input rate.
With ``realtime_priority`` (1-99) the threads of the IMU path run under ``SCHED_FIFO``: the
middleware's receive threads (found at start-up by name), the IMU thread at its first batch and
the executor's thread at its first aiding message or diagnostics report (it holds the lock and the
GIL the IMU thread waits for); refused, one warning, a count in /diagnostics, normal priority
(:mod:`sins_ukf_ros.realtime`).

Console: the start-up lines name the resolved topics (namespace and remapping applied); then
:class:`~sins_ukf_ros.console.ConsoleWatch`, on a timer, warns when no IMU message arrives
(``imu_timeout_s``), when the IMU rate moves (``imu_rate_tolerance``) and on each decision of the
health monitor, and logs a one-line status every ``status_period_s``.

Parameters: every :class:`~sins_ukf_core.config.EstimatorConfig` field plus the node's own
(:class:`~sins_ukf_ros.params.NodeOptions`), declared from their specifications
(``params/estimator.yaml`` is their manual). A parameter given that the node does
not have (a typo) or a bad value ends start-up with a message naming it. Run-time changes are
validated and refused with a reason, keeping the old values; fields the core marks run-time
take effect at once, the others are accepted and take effect at the next ``reset``: the node
logs that, lists them under "pending reset for" in /diagnostics and the ``reset`` response
names them (rclpy drops the reason of a successful set, so ``ros2 param set`` itself only says
"successful").
"""

from __future__ import annotations

import gc
import sys
import threading
import time
from functools import partial
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import QoSMessageLostInfo, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu, NavSatFix
from std_srvs.srv import Trigger

from sins_ukf_core import compiled

from . import cdr, stop_signal
from . import conversions as cv
from .console import CHECK_PERIOD_S, WARNING, ConsoleWatch
from .diagnostics import DiagnosticsReport, Throttle
from .frames_node import NodeFrames
from .imu_gap import ImuGap
from .node_parameters import declare, declare_input_instances, message_class, python_value, qos_profile
from .params import ESTIMATOR_FAMILIES, NodeOptions, with_parameter_overlays
from .realtime import RealtimeThreads
from .runner import EstimatorRunner, ProcessResult
from .subscription_thread import SubscriptionThread, take_queued
from .tf import TfBroadcaster

__all__ = ["EstimatorNode", "main"]

IMU_BATCH = 10
"""Most IMU messages stepped before their odometry is made and published. The outputs of a
batch of ten cost about a quarter of ten made one by one (15 against 60 us a message with 16
states, 24 against 108 with the default 21, whose solution maps the covariance once more);
bounded so that the first of a batch waits at most nine more steps (about 1.5 ms with 16 or 21
states, 2.2 ms with 28) for its odometry, and only when ten were already queued."""


CATCH_UP_MESSAGES = 2
"""Most of a batch's messages that count for its catch-up budget (``late_catch_up_steps`` each). A
batch of several is a node that was held up (a host stall: 4-10 ms of a CPU here, seen by
``bench/latency_probe.py``), whose next messages are already waiting: eight messages' budget, 64
re-run steps (2.3-3.1 ms at 21 states), held them up as long again. With the default eight steps
a message, two keep the re-run ahead of the live filter whatever the batch (16 steps against at
most ``IMU_BATCH`` new ones); the runner keeps any budget above the batch (:meth:`catch_up`), so
it completes, a few messages later after a stall."""


class EstimatorNode(Node):
    """The estimator node; ``kwargs`` go to ``Node`` (tests pass a private ``context``)."""

    def __init__(self, node_name: str = "estimator", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        settings = declare_input_instances(self, "estimator")
        options, config = declare(self, "estimator", ESTIMATOR_FAMILIES)
        options = options.with_input_settings(settings)
        self._open_imu_and_odometry(options)
        if config.step_backend == "auto":
            # The first IMU message must not wait for a first compilation: it is done elsewhere.
            compiled.compile_elsewhere()
        self.runner = EstimatorRunner(config, options, catch_up=True)
        self.diagnostics = DiagnosticsReport(self.runner)
        self.world_frame, self.base_link_frame = options.world_frame, options.base_link_frame
        self.earth_frame = options.earth_frame
        self._throttle = Throttle(options.log_throttle_s)
        self.ecef_pub = None
        self.fix_pub = None
        self.tf_broadcaster: TfBroadcaster | None = None
        self._ensure_optional_publishers()
        aiding = self._subscribe_aiding(options)
        self.frames = NodeFrames(self, self.runner, self._runner_lock, options)
        self.reset_srv = self.create_service(Trigger, "reset", self._on_reset)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.diagnostics_timer = self.create_timer(options.diagnostics_period_s, self._publish_diagnostics)
        self._fix_msg = NavSatFix()
        imu_topic = self.imu_sub.topic_name  # resolved: namespace and remapping applied
        self.console = ConsoleWatch(self.runner, imu_topic, options.imu_timeout_s, options.imu_rate_tolerance,
                                    options.status_period_s)
        self.console_timer = self.create_timer(CHECK_PERIOD_S, self._console_check)
        self._log_start(options, aiding)
        # Before the IMU thread starts, which enters itself (its first batch): one thread at a time.
        self.realtime = RealtimeThreads(options.realtime_priority)
        self._warn_realtime(self.realtime.enter_receive_threads())
        if self.realtime.priority and not self.realtime.refused:
            self.get_logger().info(f"{self.realtime.status}; the IMU and executor threads join at their "
                                   "first message")
        if self.imu_thread is not None:
            self.imu_thread.start()

    def _open_imu_and_odometry(self, options: NodeOptions) -> None:
        """The IMU's subscription, the odometry's and the diagnostics' publishers and set_pose's
        subscription, made before the compiled kernels load (0.6-0.7 s): the middleware's discovery
        of them then runs meanwhile, in its own threads. Made after the load, with a driver running,
        the first odometry came a median 2.88 s after the start, against 1.33 s (twelve starts each:
        docs/performance.md, "The node's start"). The messages that arrive meanwhile wait in the
        subscription's history (its depth's newest) until the node spins."""
        depth = options.queue_depth
        self._depth = depth
        self.odometry_pub = self.create_publisher(Odometry, "odometry/filtered", depth)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # One lock around the runner: the IMU step may run in a thread of its own (imu_thread).
        self._runner_lock = threading.Lock()
        # The other threads' work under that lock waits for the gap after an IMU batch (imu_gap).
        self.imu_gap = ImuGap()
        self.imu_thread: SubscriptionThread | None = None
        imu_qos = qos_profile(options.qos, depth)
        lost = SubscriptionEventCallbacks(message_lost=self._on_imu_lost)
        if options.imu_thread:
            self.imu_thread = SubscriptionThread(self, Imu, "imu/data", imu_qos, self._process_imu_batch,
                                                 IMU_BATCH, lost)
            self.imu_sub = self.imu_thread.subscription
        else:
            self.imu_sub = self.create_subscription(Imu, "imu/data", self._on_imu, imu_qos, raw=True,
                                                    event_callbacks=lost)
        self.set_pose_sub = self.create_subscription(PoseWithCovarianceStamped, "set_pose",
                                                     self._on_set_pose, 10)

    def _subscribe_aiding(self, options: NodeOptions) -> str:
        """Subscribe to the topic of each input instance the parameters turn on
        (:mod:`sins_ukf_ros.inputs`; ``aiding_subs``); returns what is fused, for the log (an input
        without a topic, the IMU's orientation, has no subscription: imu/data carries it)."""
        self.aiding_subs = {}
        fused = []
        for name, instance in self.runner.input_instances().items():
            if not instance.enabled:
                continue
            if instance.topic is None:
                fused.append(instance.display())
                continue
            self.aiding_subs[name] = self.create_subscription(
                message_class(instance.kind.msgtype), instance.topic, partial(self._on_aiding, name),
                qos_profile(instance.qos, options.queue_depth))
            fused.append(f"{self.aiding_subs[name].topic_name} (QoS {instance.qos})")
        return ", ".join(fused)

    def _log_start(self, options: NodeOptions, aiding: str) -> None:
        """The start-up lines: the filter, the resolved topics (namespace and remapping applied)."""
        c, e = self.runner.config, self.runner.estimator
        self.get_logger().info(
            f"{c.filter_states} states, imu_role {c.imu_role} ({c.attitude}, {c.integrator}), origin "
            f"{c.initial_latitude_deg} deg, {c.initial_longitude_deg} deg, {c.initial_height_m} m; "
            f"{self.imu_sub.topic_name} QoS {options.qos} depth {self._depth}"
            f"{', own thread' if self.imu_thread else ''}; {self.odometry_pub.topic_name}"
            f"{' and /tf' if self.tf_broadcaster else ''} in {self.world_frame} -> {self.base_link_frame}; "
            f"filter step {e.step_backend} ({e.step_backend_reason})")
        self.get_logger().info(f"aiding: {aiding or 'none'}; {self.runner.world_origin()}")
        self.get_logger().info(self._topics())

    def _topics(self) -> str:
        """The start-up line of the resolved names (namespace and remapping applied) the node
        subscribes to, publishes and serves."""
        subscribed = [self.imu_sub, *self.aiding_subs.values(), self.set_pose_sub]
        published = [self.odometry_pub, self.ecef_pub, self.fix_pub, self.diagnostics_pub]
        names = [f"{p.topic_name}" for p in published if p is not None]
        if self.tf_broadcaster is not None:
            names.append("/tf")
        return (f"subscribes to {', '.join(sub.topic_name for sub in subscribed)}; publishes "
                f"{', '.join(names)}; service {self.resolve_service_name(self.reset_srv.srv_name)}"
                f"{''.join('; ' + name for name in self.frames.names())}")

    def _gap(self) -> None:
        # In the executor's thread, before it takes the runner lock: after the IMU thread's next
        # batch, in the idle part of its period. Not with imu_thread false: the executor is the
        # IMU thread then, so no batch would end meanwhile.
        if self.imu_thread is not None:
            self.imu_gap.wait()

    def _console_check(self) -> None:
        # Under the lock: the counters move in the IMU thread.
        self._gap()
        with self._runner_lock:
            lines = self.console.check()
        logger = self.get_logger()
        for level, text in lines:
            if level == WARNING:  # two call sites: rclpy refuses two severities from one
                logger.warning(text)
            else:
                logger.info(text)

    def destroy_node(self) -> None:
        if self.imu_thread is not None:
            self.imu_thread.stop()
        super().destroy_node()

    def _ensure_optional_publishers(self) -> None:
        if self.runner.options.publish_ecef_odometry and self.ecef_pub is None:
            self.ecef_pub = self.create_publisher(Odometry, "odometry/ecef", self._depth)
        if self.runner.options.publish_navsatfix and self.fix_pub is None:
            self.fix_pub = self.create_publisher(NavSatFix, "fix/filtered", self._depth)
        if self.runner.options.publish_tf and self.tf_broadcaster is None:
            self.tf_broadcaster = TfBroadcaster(self, self.world_frame, self.base_link_frame)

    # --- IMU in, odometry out ---------------------------------------------------------
    def _on_imu(self, data: bytes) -> None:
        # The executor path (imu_thread false): what is already queued is taken here, one take
        # each, rather than through another wait on the node's whole wait set.
        self._process_imu_batch([data, *take_queued(self.imu_sub, IMU_BATCH - 1)])

    def _on_imu_lost(self, info: QoSMessageLostInfo) -> None:
        # What the middleware reports lost on the way (a best-effort writer's sequence gaps, e.g.
        # over a network), in the IMU thread. Not what its own history overwrote under a flood:
        # Fast DDS reports none of that (measured; docs/reliability.md), the IMU timeline's gaps do.
        self.diagnostics.lost_in_transport += info.total_count_change

    def _process_imu_batch(self, messages: list[bytes]) -> None:
        # Serialised in and out: building the Python messages would cost more than the filter step.
        with self._runner_lock:
            # The thread that steps and publishes, at its first batch (a set look-up after that).
            self._enter_realtime("IMU thread" if self.imu_thread else "executor thread")
            # One receive time for the batch (taken together, queued at most IMU_BATCH deep): it tells
            # the core a clock step from a gap in the stamps.
            results = self.runner.process_serialized_batch(messages, _deserialize_imu, time.monotonic())
            for result in results:
                self._publish(result)
            # After their odometry is out: a late aiding message's re-run, a bounded part of it.
            self.runner.catch_up(len(messages), CATCH_UP_MESSAGES)
        self.imu_gap.batch_done()

    def _publish(self, result: ProcessResult) -> None:
        if result.rejected:
            self._log_problem(result.reason or "rejected", f"rejected an IMU message: {result.reason}")
        elif result.status == "predicted":
            self._log_problem("saturated", "saturated IMU reading: prediction only")
        elif result.status == "reinitialised":
            self._log_problem("reinitialised", f"gap longer than max_gap_s "
                              f"({self.runner.config.max_gap_s} s): re-initialised at the last position")
        elif result.status == "rebased":
            self._log_problem("rebased", "the IMU's clock stepped: re-based onto the new clock, state kept")
        elif result.status == "waiting_for_mounting" and self.runner.mounting is not None:
            self._log_problem("mounting", self.runner.mounting.waiting_text(
                self.runner.frame_id, self.runner.counters["waiting_for_mounting"]))
        out = result.output
        if out is None:
            return
        if self.runner.mounting is not None and (news := self.frames.mounting_news()) is not None:
            self.get_logger().info(news)
        self.odometry_pub.publish(cdr.odometry_cdr(out.odometry, out.stamp_sec, out.stamp_nanosec,
                                                  self.world_frame, self.base_link_frame))
        tf = self.tf_broadcaster if self.runner.options.publish_tf else None
        if not self.frames.publish(out, tf) and tf is not None:
            tf.publish(out.odometry, out.stamp_sec, out.stamp_nanosec)
        if out.odometry_ecef is not None and self.ecef_pub is not None:
            self.ecef_pub.publish(cdr.odometry_cdr(out.odometry_ecef, out.stamp_sec, out.stamp_nanosec,
                                                  self.earth_frame, self.base_link_frame))
        if out.navsatfix is not None and self.fix_pub is not None:
            cv.fill_navsatfix(self._fix_msg, out.navsatfix, out.stamp_sec, out.stamp_nanosec,
                              self.base_link_frame)
            self.fix_pub.publish(self._fix_msg)

    # --- aiding in ------------------------------------------------------------------------
    def _on_aiding(self, name: str, msg: Any) -> None:
        # In the executor: under the lock the IMU steps take in their thread, in the gap after one.
        self._gap()
        with self._runner_lock:
            self._enter_realtime("executor thread")
            result = self.runner.process_input(name, msg)
            frame_id = self.runner.aiding_frame_ids.get(name, "")
            instance = self.runner.input_instances()[name]
            expected = instance.kind.frames(self.runner, instance) if instance.kind.frames is not None else ()
        topic = instance.display()
        if result.rejected:
            hint = (f" (child_frame_id {frame_id!r}, expected one of {', '.join(expected)})"
                    if result.reason == "unexpected_frame" else "")
            self._log_problem(f"{name} {result.reason}", f"refused a {topic} message: {result.reason}{hint}")
        elif result.status == "gated":
            self._log_problem(f"{name} gated", f"{topic}: measurement gated (normalised innovation "
                              f"{result.normalised_innovation:.1f})")
        if result.origin is not None:
            self.get_logger().info(result.origin)

    def _enter_realtime(self, role: str) -> None:
        # Under the runner lock (RealtimeThreads is not thread-safe). The executor's thread too: it
        # holds that lock for an aiding update, and the GIL, both of which the IMU thread then waits
        # for; preempted at normal priority, it would hold a real-time IMU thread up (an inversion).
        self._warn_realtime(self.realtime.enter(threading.get_native_id(), role))

    def _warn_realtime(self, warning: str | None) -> None:
        if warning is not None:
            self.get_logger().warning(warning)

    def _log_problem(self, key: str, text: str) -> None:
        if self._throttle.allow(key):
            suppressed = self._throttle.take_suppressed(key)
            if suppressed:
                text += f" ({suppressed} more since the last report)"
            self.get_logger().warning(text)

    # --- diagnostics ----------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        self._gap()
        with self._runner_lock:
            self._enter_realtime("executor thread")  # within a period of start-up, aiding or not
            level, message, values = self.diagnostics.report()
            if self.tf_broadcaster is not None:
                values.append(("tf", self.tf_broadcaster.status))
            values.extend(self.frames.diagnostics())
            values.extend(self.imu_gap.diagnostics())
            values += [("realtime priority", self.realtime.status),
                       ("realtime priority refused (threads)", str(self.realtime.refused))]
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
        changes = {parameter.name: python_value(parameter.value) for parameter in parameters}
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


def _deserialize_imu(data: bytes) -> Imu:
    return deserialize_message(data, Imu)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run sins_ukf_ros estimator``. SIGINT and SIGTERM alike: the node
    stops, says so with its counts, and the process exits with 0 (:mod:`.stop_signal`)."""
    stop = stop_signal.install()
    rclpy.init(args=with_parameter_overlays(sys.argv if args is None else args))
    node = None
    try:
        node = EstimatorNode()
        # Everything allocated so far (rclpy, numpy, scipy, the node) lives as long as the process:
        # out of the collector's sight, a full collection no longer stalls the IMU stream for ~20 ms.
        # Python's thresholds stay: what the stream leaves unfrozen (~3 500 objects) takes under 1 ms
        # to collect, and process_bag's raised one did not move the p99 or the max here
        # (docs/performance.md, "The node's garbage collector in the stream").
        gc.freeze()
        if stop.received is None:  # else a signal came before rclpy's handlers were in place
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if stop.received is None:
            raise
        # the signal shut the context down under rclpy (an executor made just then): a stop
    finally:
        if node is not None:
            if stop.received is not None:  # on stderr: the node's logger would try the dead /rosout
                counters = node.runner.counters
                print(f"{node.get_name()}: stopped by {stop.received}: {counters['received']} IMU messages "
                      f"received, {counters['published']} odometry published", file=sys.stderr, flush=True)
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
