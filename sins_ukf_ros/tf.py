"""The estimator's pose on ``/tf``: ``world_frame -> base_link_frame`` as tf2_msgs/TFMessage, the
transform a localization node broadcasts for a navigation stack (REP 105: ``odom -> base_link``).

The transform is the ENU odometry's pose, :class:`~sins_ukf_ros.conversions.OdometryFields` as
:mod:`~sins_ukf_ros.conversions` makes it from a :class:`~sins_ukf_core.solution.NavSolution`
(one, or a batch row by row): ``header.frame_id`` the world
frame (ENU at the initial geodetic position), ``child_frame_id`` the body frame (FLU), the
translation the body origin in world axes (``p_n``, m), the rotation body to world (``q_nb``,
Hamilton, scalar first, as ROS ``x, y, z, w``, unit), ``header.stamp`` the odometry's (the IMU
message's). So a tf lookup at that stamp and ``odometry/filtered`` give the same pose, to the bit.

Serialised as the odometry is (:func:`sins_ukf_ros.cdr.tf_message_cdr`, which the bag tools
write too): filling a Python TFMessage and
publishing it took 27 us a transform (measured here), more than a batched odometry's whole output (24 us with
21 states, :data:`~sins_ukf_ros.estimator_node.IMU_BATCH`); these bytes took 6 us, published.

tf2_msgs comes with every ROS 2 install (geometry2), not with the ROS wheels on PyPI: where it
cannot be imported, :class:`TfBroadcaster` says so in one log line and counts the transforms it
did not send.
"""

from __future__ import annotations

from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from . import cdr
from . import conversions as cv

TF_TOPIC = "/tf"
TF_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
"""The QoS of tf2_ros's TransformBroadcaster (rclcpp's DynamicBroadcasterQoS, rclpy's
``QoSProfile(depth=100)``), which its TransformListener subscribes with."""

TF_STATIC_TOPIC = "/tf_static"
TF_STATIC_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""The QoS of tf2_ros's static transform listener (and of its StaticTransformBroadcaster, latched):
a subscriber that comes late still gets what was published."""


def tf_message_type() -> type | None:
    """``tf2_msgs.msg.TFMessage``, or None where tf2_msgs cannot be imported."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        return None
    return TFMessage


class TfBroadcaster:
    """``world_frame -> base_link_frame`` on ``/tf`` (:data:`TF_QOS`) for a node, one transform a
    call of :meth:`publish`.

    Without tf2_msgs there is no publisher: the constructor logs one warning through the node, and
    :meth:`publish` counts what it could not send (``not_sent``; :attr:`status` says both, for the
    diagnostics). ``sent`` counts the transforms published.
    """

    def __init__(self, node: Any, world_frame: str, base_link_frame: str) -> None:
        self.world_frame, self.base_link_frame = str(world_frame), str(base_link_frame)
        self.sent = 0
        self.not_sent = 0
        message_type = tf_message_type()
        self.publisher = (None if message_type is None
                          else node.create_publisher(message_type, TF_TOPIC, TF_QOS))
        if self.publisher is None:
            node.get_logger().warning(
                f"publish_tf: tf2_msgs cannot be imported (on a ROS 2 system: apt install "
                f"ros-jazzy-tf2-msgs, or source an install that has it): {self.world_frame} -> "
                f"{self.base_link_frame} is not broadcast on {TF_TOPIC}")

    def publish(self, pose: cv.OdometryFields, stamp_sec: int, stamp_nanosec: int,
                frames: tuple[str, str] | None = None) -> bool:
        """Broadcast ``pose`` (the odometry's, world frame; or of ``frames`` = (parent, child)) at
        that stamp; False if there is no publisher (counted)."""
        if self.publisher is None:
            self.not_sent += 1
            return False
        parent, child = frames or (self.world_frame, self.base_link_frame)
        self.publisher.publish(cdr.tf_message_cdr(pose, stamp_sec, stamp_nanosec, parent, child))
        self.sent += 1
        return True

    @property
    def status(self) -> str:
        """One line for the diagnostics: what was broadcast, or why nothing is."""
        if self.publisher is None:
            return f"not broadcast: tf2_msgs cannot be imported ({self.not_sent} transforms not sent)"
        return f"{self.sent} transforms broadcast on {TF_TOPIC}"
