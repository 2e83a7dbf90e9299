"""Input kind ``imu_orientation``: the yaw of the Imu messages' own orientation (an AHRS's, REP 145;
``imu_yaw_offset_deg`` added), fused as base_link's heading (the core's ``heading``) at the reading's
stamp with the message's yaw variance (:func:`~sins_ukf_ros.aiding_conversions.orientation_reading`).
No topic of its own: the runner feeds it each Imu reading it stepped, at most one per
``imu_orientation_interval_s`` (None for one not due, or a reading without an orientation: not
counted, ``received`` counts the due ones)."""

from __future__ import annotations

import math
from typing import Any

from sins_ukf_core.measurements import Observation

from .. import aiding_conversions as acv
from ..aiding_conversions import std_of_variance
from .kind import InputInstance, InputKind


def process(runner: Any, reading: Any, instance: InputInstance) -> Any:
    """The orientation of an :class:`~sins_ukf_ros.conversions.ImuReading` just stepped."""
    options, e = runner.options, runner.estimator
    if reading.orientation is None:
        return None
    last = runner.last_fused_stamp_ns(instance.name)
    if last is not None and reading.stamp_ns - last < options.imu_orientation_interval_s * 1e9:
        return None
    orientation = acv.orientation_reading(reading.orientation)

    def observation(t: float) -> Observation:
        yaw = e.base_link_yaw(orientation.q_n_imu) + math.radians(options.imu_yaw_offset_deg)
        variance = orientation.yaw_variance_rad2
        std = None if variance is None else std_of_variance(variance)
        return e.aiding.heading(t, yaw, *runner.enu_axes_at(), std, instance.source)
    return runner.fuse_input(instance.name, reading.stamp_ns, reading.frame_id, orientation.refusal,
                             observation)


KIND = InputKind("imu_orientation", "heading", process, label="imu/data orientation",
                 summary="the yaw of imu/data's own orientation (an AHRS's), as a heading")
