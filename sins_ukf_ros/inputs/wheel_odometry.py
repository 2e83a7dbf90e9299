"""Input kind ``wheel_odometry``: a wheel odometer's ``nav_msgs/Odometry``, its twist's measured
components at the odometer's point (``wheel_lever_arm_m``), fused as the core's ``wheel_velocity``:
the forward speed alone as a wheel speed, more as a body velocity
(:func:`~sins_ukf_ros.aiding_conversions.wheel_reading_from_msg`).

``child_frame_id`` must be ``wheel_frame_id`` (the twist is that point's) or ``base_link_frame`` (its
origin's twist ``v``, carried to the point ``l`` as ``v + w_eb_b x l`` with the estimated rate
``w_eb_b``); another is ``unexpected_frame``.

An odometer named in ``inputs`` (``vio.kind: wheel_odometry``) sets its own point, frame, noise, scale
and gate (:data:`WheelOdometrySettings`: ``vio.lever_arm_m`` for ``wheel_lever_arm_m``, ...) and
shares the rest."""

from __future__ import annotations

from collections.abc import Iterator
from functools import partial
from typing import Any

import numpy as np

from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.measurements import Observation

from .. import aiding_conversions as acv
from .. import conversions as cv
from ..params import NodeOptions
from .kind import InputInstance, InputKind, shared_settings
from .simulated import UNMEASURED_VARIANCE, AidingItem, twist_fields

WheelOdometrySettings = shared_settings("wheel odometry input", {
    "lever_arm_m": (EstimatorConfig, "wheel_lever_arm_m"),
    "frame_id": (NodeOptions, "wheel_frame_id"),
    "default_std_m_s": (EstimatorConfig, "wheel_default_std_m_s"),
    "covariance_scale": (EstimatorConfig, "wheel_covariance_scale"),
    "std_floor_m_s": (EstimatorConfig, "wheel_std_floor_m_s"),
    "unmeasured_variance_m2_s2": (NodeOptions, "wheel_unmeasured_variance_m2_s2"),
    "speed_scale": (EstimatorConfig, "wheel_speed_scale"),
    "gating_probability": (EstimatorConfig, "wheel_gating_probability")})
"""An odometer's settings, each the single-input parameter it stands for (its ``rows``)."""


def frames(runner: Any, instance: InputInstance) -> tuple[str, ...]:
    """The ``child_frame_id`` the odometry of ``instance`` may have: its ``wheel_frame_id`` (where
    set) and ``base_link_frame``."""
    own = runner.instance_option(instance, "wheel_frame_id")
    frames = (own, runner.options.base_link_frame)
    # both set (the usual case) without a generator: every wheel message asks
    return frames if own and frames[1] else tuple(frame for frame in frames if frame)


def process(runner: Any, msg: Any, instance: InputInstance) -> Any:
    """A wheel odometer's Odometry (the module docstring), fused at its stamp."""
    option = partial(runner.instance_option, instance)
    wheel = acv.wheel_reading_from_msg(msg, option("wheel_unmeasured_variance_m2_s2"))
    refusal = wheel.refusal
    if refusal is None and wheel.frame_id not in frames(runner, instance):
        refusal = "unexpected_frame"
    e = runner.estimator

    def observation(t: float) -> Observation:
        v_b, lever_b = wheel.v_m_s, np.asarray(option("wheel_lever_arm_m"))
        if wheel.frame_id != option("wheel_frame_id") and lever_b.any() and e.initialised:
            v_b = v_b + np.cross(e.solution().w_eb_b, lever_b)[list(wheel.axes)]
        aiding = runner.aiding_for(instance)
        if wheel.axes != (0,):
            return aiding.wheel_velocity(t, v_b, wheel.covariance, wheel.axes, instance.source)
        # the forward speed alone: its covariance is known (an unknown one measures every axis)
        std = acv.std_of_variance(float(wheel.covariance[0, 0]))
        return aiding.wheel_speed(t, float(v_b[0]), std, instance.source)
    return runner.fuse_input(instance.name, wheel.stamp_ns, wheel.frame_id, refusal, observation)


def simulate(aiding: Any) -> Iterator[AidingItem] | None:
    """The simulated odometer's forward speeds (where ``publish_wheel_odometry``): the odometer
    point's, ``vy`` and ``vz`` unmeasured, in the run's ``wheel_frame_id``."""
    w = aiding.speeds
    if w is None:
        return None
    variances = (w.std_m_s**2, UNMEASURED_VARIANCE, UNMEASURED_VARIANCE)
    return (AidingItem(float(w.t[k]), KIND.name, twist_fields((float(w.speed_m_s[k]), 0.0, 0.0), variances),
                       aiding.wheel_frame_id) for k in range(len(w.t)))


def fill(msg: Any, item: AidingItem, sec: int, nanosec: int, p: Any) -> Any:
    """A simulated speed's Odometry, in ``world_frame`` with the item's ``child_frame_id``."""
    return cv.fill_odometry(msg, item.fields, sec, nanosec, p.world_frame, item.child_frame_id)


KIND = InputKind("wheel_odometry", "wheel_velocity", process, msgtype="nav_msgs/msg/Odometry",
                 topic="wheel/odometry", flag="--wheel-topic", frames=frames, simulate=simulate, fill=fill,
                 settings=WheelOdometrySettings,
                 summary="wheel odometry: the twist's measured components, body axes (Odometry)")
