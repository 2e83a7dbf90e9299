"""ROS 2 node ``replay``: simulated ADIS16354 readings as sensor_msgs/Imu, with the truth.

Publishes ``imu/data`` (sensor_msgs/Imu, REP 145: specific force including gravity, m/s^2;
rate rad/s; covariances from the simulator's per-sample noise; orientation absent) and
``ground_truth/odometry`` (nav_msgs/Odometry in ``world_frame``: ENU at the trajectory's
start point, which is what the estimator's ``initial_latitude_deg`` etc. must be set to for
both to share the frame). With ``publish_fix``, ``publish_gnss_velocity``,
``publish_wheel_odometry`` also the simulated aiding of the same truth (``fix``,
sensor_msgs/NavSatFix; ``gnss/vel``, geometry_msgs/TwistWithCovarianceStamped in ENU;
``wheel/odometry``, nav_msgs/Odometry, the twist in ``child_frame_id``), among the Imu messages in
stamp order. Stamps are ``start_stamp_s + simulated time``. Pacing: real time
(``rate_factor`` 1), faster or slower, or as fast as possible (0). With ``exit_when_done``
the process ends after the last message.

The data source and the publishing loop are separate: :meth:`ReplayNode.publish_item`
publishes any :class:`~sins_ukf_ros.replay_core.ReplayItem`, :meth:`ReplayNode.run` paces
an iterator of them; the simulator is one source (:func:`replay_core.simulated_source`).
"""

from __future__ import annotations

import gc
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator
from typing import Any

import rclpy
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterUninitializedException,
)
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from sins_ukf_core.sim.imu_profile import ImuProfile

from . import conversions as cv
from . import stop_signal
from .bags.io import BagError
from .bags.source import BagImuSource
from .node_parameters import conform_number_override, declare, message_class, qos_profile
from .params import ReplayOptions, with_parameter_overlays
from .replay_core import (
    TRAJECTORY_KEYS,
    AidingItem,
    Pacer,
    ReplayItem,
    fill_aiding,
    parse_trajectory,
    simulated_source,
)

__all__ = ["ReplayNode", "main"]



class ReplayNode(Node):
    """The replay node; ``kwargs`` go to ``Node`` (tests pass a private ``context``).

    ``autostart`` False: nothing is published until :meth:`start` (in a thread) or
    :meth:`publish_item` (lockstep, for tests) is called.
    """

    def __init__(self, node_name: str = "replay", autostart: bool = True, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        trajectory_values = self._declare_trajectory()
        (p,) = declare(self, "replay", (ReplayOptions,))
        try:
            profile = ImuProfile.from_yaml(p.imu_profile_file) if p.imu_profile_file else ImuProfile()
            if p.bag:
                self.source = BagImuSource(p.bag, p.bag_topic)
            else:
                self.source = simulated_source(parse_trajectory(trajectory_values), profile, p.mode, p.seed,
                                               p.run, p.output_rate_hz or None, p.duration_s or None,
                                               p.publish_covariance, aiding=p)
        except (ValueError, TypeError, OSError, BagError) as error:
            raise SystemExit(f"replay: bad parameter: {error}") from None
        self.params = p
        depth = p.queue_depth
        imu_qos = qos_profile(p.qos, depth)
        self.imu_pub = self.create_publisher(Imu, "imu/data", imu_qos)
        self.truth_pub = (self.create_publisher(Odometry, "ground_truth/odometry", depth)
                          if p.publish_truth else None)
        # The aiding topics, each where the source has messages for it (the simulator, as asked).
        aiding = getattr(self.source, "aiding", None)
        simulated = aiding.kinds() if aiding is not None else []
        self.aiding_topics = {k.name: k.topic for k in simulated}
        self.aiding_msgs = {k.name: message_class(k.msgtype)() for k in simulated}
        self.aiding_pubs = {k.name: self.create_publisher(type(self.aiding_msgs[k.name]), k.topic, imu_qos)
                            for k in simulated}
        self.aiding_published: Counter[str] = Counter()
        self.frame_id = p.frame_id
        self.world_frame, self.base_link_frame = p.world_frame, p.base_link_frame
        self.start_stamp_ns: int | None = round(p.start_stamp_s * 1e9) if p.start_stamp_s > 0 else None
        self.published = 0
        self.done = threading.Event()
        self._stop = threading.Event()
        self._imu_msg = Imu()
        self._truth_msg = Odometry()
        self._thread: threading.Thread | None = None
        self._reset_client: Any = None
        if isinstance(self.source, BagImuSource):
            if p.loop:
                self._reset_client = self.create_client(Trigger, p.reset_service)
            self.get_logger().info(
                f"{len(self.source)} Imu messages from {self.source.path} ({self.source.format}, "
                f"{self.source.topic}, {self.source.duration_s:.3f} s); rate factor {p.rate_factor}"
                f"{', looping' if p.loop else ''}")
            if autostart:
                self.start()
            return
        lat, lon, h = self.source.origin_lla_deg
        aiding_topics = ", ".join(self.aiding_topics.values())
        self.get_logger().info(
            f"{len(self.source)} readings ({p.mode}, {self.source.data.output_rate_hz:g} Hz, "
            f"{trajectory_values['type']}), start point {lat} deg, {lon} deg, {h} m; rate factor "
            f"{p.rate_factor}{'; aiding on ' + aiding_topics if aiding_topics else ''}")
        if autostart:
            self.start()

    def _declare_trajectory(self) -> dict[str, Any]:
        """Declare ``trajectory.type`` and the ``trajectory.<key>`` parameters (unset: the
        trajectory's own default, so they are declared without one); returns those given."""
        types = {"double": Parameter.Type.DOUBLE, "double_array": Parameter.Type.DOUBLE_ARRAY,
                 "pulses": Parameter.Type.DOUBLE_ARRAY}
        name = "trajectory.type"
        try:
            self.declare_parameter(name, "uniform_acceleration", ParameterDescriptor(
                description="trajectory: uniform_acceleration (the paper's scenario), stationary or "
                            "manoeuvring", read_only=True))
            for key, kind in TRAJECTORY_KEYS.items():
                description = ("trajectory parameter (sins_ukf_core.sim.trajectories); unset: the "
                               "trajectory's default")
                if kind == "pulses":
                    description += "; 4 numbers per pulse: start_s, ramp_s, hold_s, amplitude"
                name = f"trajectory.{key}"
                conform_number_override(self, name, types[kind])
                self.declare_parameter(name, types[kind],
                                       ParameterDescriptor(description=description, read_only=True))
        except (InvalidParameterTypeException, InvalidParameterValueException) as error:
            raise SystemExit(f"replay: bad parameter {name}: {' '.join(str(error).split())}") from None
        values = {"type": self.get_parameter("trajectory.type").value}
        for key in TRAJECTORY_KEYS:
            try:
                values[key] = self.get_parameter(f"trajectory.{key}").value
            except ParameterUninitializedException:
                pass  # unset: the trajectory's default
        return values

    def items(self) -> Iterator[ReplayItem | AidingItem]:
        """The data source (the simulator, or the bag)."""
        if isinstance(self.source, BagImuSource):
            return self.source.items(self.params.loop)
        return self.source.items(self.params.truth_divider)

    def publish_item(self, item: ReplayItem | AidingItem,
                     on_send: Callable[[], None] | None = None) -> tuple[int, int]:
        """Publish one item now; returns its stamp ``(sec, nanosec)``. ``on_send``: called for an IMU
        message once it is filled, just before it is published (a benchmark's instant of publication,
        which then leaves out the filling of the message)."""
        if getattr(item, "stamp_ns", None) is not None:
            stamp_ns = item.stamp_ns
        else:
            if self.start_stamp_ns is None:
                self.start_stamp_ns = self.get_clock().now().nanoseconds - round(item.t_s * 1e9)
            stamp_ns = self.start_stamp_ns + round(item.t_s * 1e9)
        sec, nanosec = cv.nanoseconds_to_stamp(stamp_ns)
        if isinstance(item, AidingItem):
            self._publish_aiding(item, sec, nanosec)
            return sec, nanosec
        cv.fill_imu(self._imu_msg, item.accel_b, item.gyro_b, sec, nanosec, item.frame_id or self.frame_id,
                    item.accel_covariance, item.gyro_covariance)
        if on_send is not None:
            on_send()
        self.imu_pub.publish(self._imu_msg)
        if item.truth is not None and self.truth_pub is not None:
            cv.fill_odometry(self._truth_msg, item.truth, sec, nanosec, self.world_frame,
                             self.base_link_frame)
            self.truth_pub.publish(self._truth_msg)
        self.published += 1
        return sec, nanosec

    def _publish_aiding(self, item: AidingItem, sec: int, nanosec: int) -> None:
        msg = fill_aiding(self.aiding_msgs[item.kind], item, sec, nanosec, self.params)
        self.aiding_pubs[item.kind].publish(msg)
        self.aiding_published[item.kind] += 1

    def run(self, items: Iterator[ReplayItem] | None = None) -> None:
        """Wait for subscribers as configured, then publish ``items`` (default :meth:`items`) paced."""
        p = self.params
        wanted = p.wait_for_subscribers
        deadline = time.monotonic() + p.wait_timeout_s
        while wanted and self.imu_pub.get_subscription_count() < wanted and not self._stop.is_set():
            if time.monotonic() > deadline:
                self.get_logger().warning(f"only {self.imu_pub.get_subscription_count()} of {wanted} "
                                          "subscribers after wait_timeout_s: starting anyway")
                break
            time.sleep(0.02)
        if p.start_delay_s > 0:
            self._stop.wait(p.start_delay_s)
        pacer = Pacer(p.rate_factor)
        start = time.monotonic()
        try:
            for item in items if items is not None else self.items():
                if self._stop.is_set() or not rclpy.ok(context=self.context):
                    break
                if getattr(item, "reset_before", False):  # bag loop: a new pass, a clean estimator
                    if not self._reset_estimator():
                        break
                    pacer = Pacer(p.rate_factor)
                pacer.wait(item.t_s)
                self.publish_item(item)
        except BagError as error:  # a bag that turns out corrupt part-way: stop, say why
            self.get_logger().error(f"bag: {error}; stopped")
        elapsed = time.monotonic() - start
        aiding = "".join(f", {n} {self.aiding_topics[kind]}" for kind, n in self.aiding_published.items())
        if rclpy.ok(context=self.context):  # else a stop signal, which main() reports (no /rosout now)
            self.get_logger().info(f"published {self.published} Imu messages{aiding} in {elapsed:.2f} s "
                                   f"({pacer.late} more than 1 ms late)")
        self.done.set()

    def _reset_estimator(self) -> bool:
        """Bag loop: let the estimator handle the last pass (all acknowledged, then ``loop_pause_s``:
        topic and service are separate channels, so a reset must not overtake IMU messages still
        queued), then call its reset service and wait for the answer; False: give up."""
        self.imu_pub.wait_for_all_acked(Duration(seconds=5.0))
        self._stop.wait(self.params.loop_pause_s)
        if not self._reset_client.wait_for_service(timeout_sec=10.0):
            self.get_logger().error(f"loop: no reset service {self.params.reset_service!r}; stopping")
            return False
        future = self._reset_client.call_async(Trigger.Request())
        deadline = time.monotonic() + 10.0
        while not future.done() and not self._stop.is_set() and time.monotonic() < deadline:
            time.sleep(0.005)  # the node is spun by main() (or the test's executor)
        if not future.done() or future.result() is None or not future.result().success:
            self.get_logger().error("loop: the estimator reset failed; stopping")
            return False
        self.get_logger().info(f"loop: estimator reset ({future.result().message})")
        return True

    def start(self, items: Iterator[ReplayItem | AidingItem] | None = None) -> None:
        """Run :meth:`run` of ``items`` (default :meth:`items`) in a background thread (publishing
        is thread-safe in rclpy)."""
        self._thread = threading.Thread(target=self._run_in_thread, args=(items,), name="replay", daemon=True)
        self._thread.start()

    def _run_in_thread(self, items: Iterator[ReplayItem | AidingItem] | None) -> None:
        try:
            self.run(items)
        except Exception:
            if rclpy.ok(context=self.context):
                raise
            # the context was shut down under it (a stop signal): an end, not a failure
            self.done.set()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def destroy_node(self) -> None:
        self.stop()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run sins_ukf_ros replay``; SIGINT and SIGTERM as the estimator's."""
    stop = stop_signal.install()
    rclpy.init(args=with_parameter_overlays(sys.argv if args is None else args))
    node = None
    try:
        node = ReplayNode()
        gc.freeze()  # as the estimator does: no full collection pausing the stream (see its main)
        exit_when_done = node.params.exit_when_done
        while rclpy.ok() and stop.received is None:
            rclpy.spin_once(node, timeout_sec=0.1)
            if exit_when_done and node.done.is_set():
                # Unacknowledged messages die with the process: let reliable subscribers take
                # everything first (a slow one had lost a third of the truth after a fixed 0.5 s).
                for publisher in (node.imu_pub, node.truth_pub, *node.aiding_pubs.values()):
                    if publisher is not None:
                        publisher.wait_for_all_acked(Duration(seconds=10.0))
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if stop.received is None:
            raise
        # the signal shut the context down under rclpy (an executor made just then): a stop
    finally:
        if node is not None:
            node.destroy_node()  # first: its thread stopped, the count is final
            if stop.received is not None:  # on stderr: the node's logger would try the dead /rosout
                print(f"replay: stopped by {stop.received}: published {node.published} Imu messages",
                      file=sys.stderr, flush=True)
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
