"""The estimator runner's aiding inputs: :class:`AidingInputs` is the part of
:class:`~sins_ukf_ros.runner.EstimatorRunner` that takes the aiding messages (a base class, for the
one job, as the core's ``Initialisation`` is ``Estimator``'s; the attributes are the runner's).

Per input (``aiding_conversions.AIDING_SENSORS``: the three aiding topics, and the Imu messages'
own orientation with ``use_imu_orientation``): the message converted
(:mod:`sins_ukf_ros.aiding_conversions`), refused before the core with a counted reason where the
core cannot judge it (:data:`~sins_ukf_ros.aiding_conversions.AIDING_INPUT_REFUSALS`: a zero
stamp; a stamp at or before the last one of that input that the core took, since a sensor's time
does not go back; what the conversion refuses; an odometry frame that is not the odometer's), and
the rest passed to ``Estimator.fuse`` at its stamp, in the runner's seconds from ``epoch_ns``.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sins_ukf_core.measurements import Observation

from . import aiding_conversions as acv
from .conversions import ImuReading


@dataclass
class AidingResult:
    """The fate of one aiding message: ``rejected`` (``reason`` one of :data:`AIDING_INPUT_REFUSALS`
    or the core's ``AIDING_REFUSALS``) or what ``Estimator.fuse`` did (``applied``, ``gated``,
    ``recovered``, ``pending``), with its normalised innovation; ``origin`` describes the world
    frame's origin when this message set it (``datum: first_fix``), else None."""

    status: str
    reason: str | None = None
    normalised_innovation: float | None = None
    origin: str | None = None

    @property
    def rejected(self) -> bool:
        return self.status == "rejected"


def _std(variance: float) -> float:
    """The std of a message's variance; a negative one becomes NaN, which the core refuses as a bad
    covariance rather than this hiding it."""
    return math.sqrt(variance) if variance >= 0 else math.nan


class AidingInputs:
    """The aiding messages of :class:`~sins_ukf_ros.runner.EstimatorRunner` (the module docstring)."""

    def _start_aiding(self) -> None:
        self.aiding_counters: defaultdict[str, Counter[str]] = defaultdict(Counter)
        """Per aiding input: received, and the refusals before the core; the core counts the rest per
        sensor (``Estimator.aiding_counters``, keyed by ``AIDING_SENSORS``' sensor)."""
        self.aiding_frame_ids: dict[str, str] = {}
        """Per aiding input, the last message's frame (a fix's ``header.frame_id``, an odometry's
        ``child_frame_id``)."""
        self._aiding_stamps_ns: dict[str, int] = {}  # the last stamp of each input the core took
        self._aiding_seen_ns: dict[str, int] = {}  # the last stamp received on each input
        self._origin_from_fix = False

    def _reset_aiding(self) -> None:
        """At a reset: the stamps may start again (a bag played once more), the datum is the next fix's."""
        self._aiding_stamps_ns.clear()
        self._aiding_seen_ns.clear()
        self._origin_from_fix = False

    def process_fix(self, msg: Any) -> AidingResult:
        """A ``sensor_msgs/NavSatFix``-like message (input ``fix``), fused at its stamp: the antenna's
        position (``gnss_lever_arm_m``), its covariance as the message's type says."""
        fix = acv.fix_reading_from_msg(msg, self.config.fix_height_range_m)
        def observation(t: float) -> Observation:
            return self.estimator.aiding.fix(t, fix.lat_rad, fix.lon_rad, fix.h_m, fix.covariance_enu_m2)
        return self._fuse(acv.FIX, fix.stamp_ns, fix.frame_id, fix.refusal, observation)

    def process_gnss_velocity(self, msg: Any) -> AidingResult:
        """A receiver's ``geometry_msgs/TwistWithCovarianceStamped`` (input ``gnss_velocity``): the
        antenna's ENU velocity, in the ENU axes at the estimated position."""
        vel = acv.gnss_velocity_reading_from_msg(msg)
        e = self.estimator
        def observation(t: float) -> Observation:
            return e.aiding.velocity_enu(t, vel.v_m_s, *self._enu_axes_at(), vel.covariance)
        return self._fuse(acv.GNSS_VELOCITY, vel.stamp_ns, vel.frame_id, vel.refusal, observation)

    def process_wheel_odometry(self, msg: Any) -> AidingResult:
        """A wheel odometer's ``nav_msgs/Odometry`` (input ``wheel_odometry``): the twist's measured
        components at the odometer's point (``wheel_lever_arm_m``): the forward speed alone as a wheel
        speed, more as a body velocity. ``child_frame_id`` must be ``wheel_frame_id`` (the twist is
        that point's) or ``base_link_frame`` (its origin's twist ``v``, carried to the point ``l`` as
        ``v + w_eb_b x l`` with the estimated rate ``w_eb_b``); another is ``unexpected_frame``."""
        wheel = acv.wheel_reading_from_msg(msg, self.options.wheel_unmeasured_variance_m2_s2)
        refusal = wheel.refusal
        if refusal is None and wheel.frame_id not in self.wheel_frames():
            refusal = "unexpected_frame"
        e = self.estimator
        def observation(t: float) -> Observation:
            v_b, lever_b = wheel.v_m_s, np.asarray(self.config.wheel_lever_arm_m)
            if wheel.frame_id != self.options.wheel_frame_id and lever_b.any() and e.initialised:
                v_b = v_b + np.cross(e.solution().w_eb_b, lever_b)[list(wheel.axes)]
            if wheel.axes != (0,):
                return e.aiding.wheel_velocity(t, v_b, wheel.covariance, wheel.axes)
            # the forward speed alone: its covariance is known (an unknown one measures every axis)
            return e.aiding.wheel_speed(t, float(v_b[0]), _std(float(wheel.covariance[0, 0])))
        return self._fuse(acv.WHEEL_ODOMETRY, wheel.stamp_ns, wheel.frame_id, refusal, observation)

    def process_imu_orientation(self, reading: ImuReading) -> AidingResult | None:
        """The orientation of an Imu reading just stepped (input ``imu_orientation``): its yaw
        (``imu_yaw_offset_deg`` added) fused as base_link's heading at the reading's stamp, with the
        message's yaw variance. At most one per ``imu_orientation_interval_s``: None for one not due
        (not counted; ``received`` counts the due ones)."""
        options, e = self.options, self.estimator
        last = self._aiding_stamps_ns.get(acv.IMU_ORIENTATION)
        if last is not None and reading.stamp_ns - last < options.imu_orientation_interval_s * 1e9:
            return None
        assert reading.orientation is not None
        orientation = acv.orientation_reading(reading.orientation)
        def observation(t: float) -> Observation:
            yaw = e.base_link_yaw(orientation.q_n_imu) + math.radians(options.imu_yaw_offset_deg)
            variance = orientation.yaw_variance_rad2
            std = None if variance is None else _std(variance)
            return e.aiding.heading(t, yaw, *self._enu_axes_at(), std)
        return self._fuse(acv.IMU_ORIENTATION, reading.stamp_ns, reading.frame_id, orientation.refusal,
                          observation)

    def _enu_axes_at(self) -> tuple[float, float]:
        """Latitude and longitude (rad) of the ENU axes a velocity or a yaw is measured in: the
        estimated position's, or the origin's before the filter starts."""
        e = self.estimator
        lat, lon = (e.solution().lla if e.initialised else e.origin_lla)[:2]
        return float(lat), float(lon)

    def wheel_frames(self) -> tuple[str, ...]:
        """The ``child_frame_id`` wheel odometry may have: ``wheel_frame_id`` (where set) and
        ``base_link_frame``."""
        return tuple(frame for frame in (self.options.wheel_frame_id, self.options.base_link_frame) if frame)

    def _fuse(self, kind: str, stamp_ns: int, frame_id: str, refusal: str | None,
              observation: Callable[[float], Observation]) -> AidingResult:
        """Count an aiding message of input ``kind``, refuse it (a zero stamp, one at or up to
        ``clock_jump_s`` before that input's last, ``refusal``) or fuse ``observation(t)``, ``t`` its
        stamp in the runner's seconds (an aiding message may be the first stamp seen)."""
        counts = self.aiding_counters[kind]
        counts["received"] += 1
        self.aiding_frame_ids[kind] = frame_id
        if stamp_ns == 0:
            refusal = "zero_stamp"
        else:
            self._aiding_seen_ns[kind] = stamp_ns
            last_ns = self._aiding_stamps_ns.get(kind, stamp_ns - 1)
            # Further back than clock_jump_s, its clock may have stepped: the core decides (clock_jump).
            if last_ns - self.config.clock_jump_s * 1e9 <= stamp_ns <= last_ns:
                refusal = "stale_stamp"
        if refusal is not None:
            counts[refusal] += 1
            return AidingResult("rejected", refusal)
        if self.epoch_ns is None:
            self.epoch_ns = stamp_ns
        e = self.estimator
        origin = e.origin_lla
        result = e.fuse(observation((stamp_ns - self.epoch_ns) * 1e-9))
        if result.status != "rejected":
            # only a stamp the core took: a refused one far ahead must not hold back the sensor's next
            self._aiding_stamps_ns[kind] = stamp_ns
        moved = e.origin_lla is not origin  # set_origin builds a new array: the first fix set the datum
        self._origin_from_fix |= moved
        return AidingResult(result.status, result.reason, result.normalised_innovation,
                            self.world_origin() if moved else None)

    @property
    def origin_known(self) -> bool:
        """Whether the world frame has its origin (with ``datum: first_fix``, only once a fix set it)."""
        return self.config.datum != "first_fix" or self._origin_from_fix

    def world_origin(self) -> str:
        """The world frame's origin (the ENU frame of the odometry) and what set it."""
        if not self.origin_known:
            return "world frame origin: the first fix (datum first_fix), none yet"
        lat, lon, h = self.estimator.origin_lla
        source = "the first fix" if self._origin_from_fix else "initial_latitude_deg/longitude_deg/height_m"
        return (f"world frame origin: {math.degrees(lat):.7f} deg, {math.degrees(lon):.7f} deg, {h:.3f} m "
                f"({source})")

    def aiding_age_s(self, kind: str) -> float | None:
        """How far the last message of aiding input ``kind`` is behind the newest IMU reading, in the
        stamps' time, s (a sensor that stopped grows old); None before both were seen."""
        seen, t = self._aiding_seen_ns.get(kind), self.estimator.t
        if seen is None or t is None or self.epoch_ns is None:
            return None
        return t - (seen - self.epoch_ns) * 1e-9
