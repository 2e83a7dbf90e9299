"""The estimator node's part in a robot's tf tree (REP 105), kept out of the node's own module: the
IMU's mounting from ``/tf_static`` (``mounting_source: tf``, :mod:`.tf_mounting`), the continuous
``odom`` frame and ``map -> odom`` (``odom_frame``, :mod:`.map_frame`), and the ``fromLL`` /
``toLL`` services (:mod:`.geo_service`).

The node calls :meth:`NodeFrames.publish` with each output; it returns False when there is no
``odom_frame`` and the node broadcasts ``world_frame -> base_link_frame`` itself, as before.
"""

from __future__ import annotations

import threading
from typing import Any

from nav_msgs.msg import Odometry

from . import cdr
from .geo_service import GeoServices
from .map_frame import OdomFrame
from .params import NodeOptions
from .tf import TF_STATIC_QOS, TF_STATIC_TOPIC, TfBroadcaster, tf_message_type
from .tf_mounting import transforms_of

LOCAL_TOPIC = "odometry/local"


class NodeFrames:
    """Made by the node after its runner; ``lock`` is the runner's."""

    def __init__(self, node: Any, runner: Any, lock: threading.Lock, options: NodeOptions) -> None:
        self._node, self._runner, self._lock = node, runner, lock
        self.odom_frame = options.odom_frame
        if self.odom_frame and self.odom_frame in (options.world_frame, options.base_link_frame):
            raise SystemExit(f"estimator: odom_frame {self.odom_frame!r} must differ from world_frame "
                             f"{options.world_frame!r} and base_link_frame {options.base_link_frame!r}")
        self.tf_static_sub = None
        self._mounting_told = runner.mounting is None
        if runner.mounting is not None:
            message_type = tf_message_type()
            if message_type is None:
                raise SystemExit("estimator: mounting_source tf: tf2_msgs cannot be imported (on a ROS 2 "
                                 "system: apt install ros-jazzy-tf2-msgs), so /tf_static cannot be read")
            self.tf_static_sub = node.create_subscription(message_type, TF_STATIC_TOPIC, self._on_tf_static,
                                                          TF_STATIC_QOS)
        self.odom = OdomFrame() if self.odom_frame else None
        self.local_pub = (node.create_publisher(Odometry, LOCAL_TOPIC, options.queue_depth)
                          if self.odom_frame else None)
        self.geo = GeoServices(node, runner, lock)

    def _on_tf_static(self, msg: Any) -> None:
        with self._lock:
            self._runner.mounting.tree.add(transforms_of(msg))

    def mounting_news(self) -> str | None:
        """Once, when the mounting from /tf_static has been taken: the line saying what it is."""
        mounting = self._runner.mounting
        if self._mounting_told or mounting.resolved is None:
            return None
        self._mounting_told = True
        rpy, lever = mounting.resolved
        return (f"mounting from /tf_static {mounting.base_link_frame} -> {self._runner.frame_id}: "
                f"imu_rotation_rpy_deg [{', '.join(f'{v:.4f}' for v in rpy)}], imu_lever_arm_m "
                f"[{', '.join(f'{v:.4f}' for v in lever)}] "
                f"({self._runner.counters['waiting_for_mounting']} IMU message(s) waited for it)")

    def publish(self, out: Any, tf_broadcaster: TfBroadcaster | None) -> bool:
        """With an ``odom_frame``: base_link in odom on odometry/local and, with ``tf_broadcaster``,
        ``world -> odom`` and ``odom -> base_link`` at the output's stamp; False without one."""
        if self.odom is None or self.local_pub is None:
            return False
        sec, nanosec = out.stamp_sec, out.stamp_nanosec
        local = self.odom.update(out.odometry, sec * 1_000_000_000 + nanosec)
        base = self._node.base_link_frame
        self.local_pub.publish(cdr.odometry_cdr(local, sec, nanosec, self.odom_frame, base))
        if tf_broadcaster is not None:
            tf_broadcaster.publish(self.odom.map_to_odom(), sec, nanosec,
                                   (self._node.world_frame, self.odom_frame))
            tf_broadcaster.publish(local, sec, nanosec, (self.odom_frame, base))
        return True

    def names(self) -> list[str]:
        """What this adds to the node's start-up line of topics and services."""
        names = [self.tf_static_sub.topic_name + " (mounting)"] if self.tf_static_sub is not None else []
        if self.local_pub is not None:
            names.append(f"{self.local_pub.topic_name} ({self.odom_frame} -> {self._node.base_link_frame})")
        names.extend(self._node.resolve_service_name(s.srv_name) for s in self.geo.services)
        return names

    def diagnostics(self) -> list[tuple[str, str]]:
        values = [("fromLL/toLL", self.geo.status)]
        mounting = self._runner.mounting
        if mounting is not None:
            values.append(("mounting", "from /tf_static" if mounting.resolved else
                           mounting.waiting_text(self._runner.frame_id,
                                                 self._runner.counters["waiting_for_mounting"])))
        if self.odom is not None:
            values.append(("map -> odom",
                           f"{self.odom.t_mo.round(3).tolist()} m, yaw {self.odom.yaw_mo:.6f} rad"))
        return values
