"""The estimator runner's aiding inputs: :class:`AidingInputs` is the part of
:class:`~sins_ukf_ros.runner.EstimatorRunner` that takes the aiding messages (a base class, for the
one job, as the core's ``Initialisation`` is ``Estimator``'s; the attributes are the runner's).

Per input instance (:mod:`sins_ukf_ros.inputs`: the registered kinds, each on where its parameters
turn it on; the kinds declare what their messages are): the message converted by its kind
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

from sins_ukf_core.measurements import AidingSensors, Observation
from sins_ukf_core.parameters import ConfigError

from . import inputs
from .conversions import ImuReading
from .inputs import FILTER_ROWS, InputInstance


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


class AidingInputs:
    """The aiding messages of :class:`~sins_ukf_ros.runner.EstimatorRunner` (the module docstring)."""

    def _start_aiding(self) -> None:
        self.aiding_counters: defaultdict[str, Counter[str]] = defaultdict(Counter)
        """Per aiding input: received, and the refusals before the core; the core counts the rest per
        sensor (``Estimator.aiding_counters``, keyed by the input kind's sensor)."""
        self.aiding_frame_ids: dict[str, str] = {}
        """Per aiding input, the last message's frame (a fix's ``header.frame_id``, an odometry's
        ``child_frame_id``)."""
        self._aiding_stamps_ns: dict[str, int] = {}  # the last stamp of each input the core took
        self._aiding_seen_ns: dict[str, int] = {}  # the last stamp received on each input
        self.input_memory: dict[str, Any] = {}
        """Per input instance, what its kind keeps from one message to the next (a differential
        pose's previous pose); forgotten at a reset, as the stamps are."""
        self._origin_from_fix = False
        self._instances: dict[str, InputInstance] = {}
        self._instances_of: Any = None  # the options _instances were built from
        self._imu_fed: list[InputInstance] = []  # those of _instances on and without a topic
        self._instance_aiding: dict[str, tuple[AidingSensors, AidingSensors]] = {}
        """Per instance with its own filter parameters: the estimator's models it was made beside, its own."""
        self._refuse_shared_receiver_states(self.input_instances())  # an unknown kind fails here too

    def _refuse_shared_receiver_states(self, found: dict[str, InputInstance]) -> None:
        """ConfigError where two sources on feed a sensor whose model reads one receiver's
        calibration states (:meth:`AidingSensors.receiver_states`: a second GNSS receiver with the
        antenna's lever arm, time offset or position error estimated), rather than fit one error
        to both."""
        for sensor in {i.kind.sensor for i in found.values() if i.enabled}:
            sources = [i.name for i in found.values() if i.enabled and i.kind.sensor == sensor]
            shared = self.estimator.aiding.receiver_states(sensor)
            if len(sources) > 1 and shared:
                raise ConfigError(f"{', '.join(sources)}: {len(sources)} sources of {sensor} would share "
                                  f"one receiver's calibration states ({', '.join(shared)}): turn those "
                                  f"off (calibrate_gnss_*) or fuse one of them")

    def _reset_aiding(self) -> None:
        """At a reset: the stamps may start again (a bag played once more), the datum is the next fix's."""
        self._aiding_stamps_ns.clear()
        self._aiding_seen_ns.clear()
        self.input_memory.clear()
        self._origin_from_fix = False

    def input_instances(self) -> dict[str, InputInstance]:
        """The configured input instances by name (:func:`sins_ukf_ros.inputs.instances` of the
        current options; built again when the options are replaced)."""
        if self._instances_of is not self.options:
            self._instances = inputs.instances(self.options)
            self._instances_of = self.options
            self._imu_fed = [i for i in self._instances.values() if i.enabled and i.kind.msgtype is None]
        return self._instances

    def aiding_for(self, instance: InputInstance) -> AidingSensors:
        """The aiding models an observation of ``instance`` is built with: the estimator's, or, for an
        instance that sets filter parameters for itself (:attr:`InputInstance.overrides`: a second
        receiver's lever arm, noise, gating probability), models of the configuration with its values
        in their place, counting in the estimator's counters, whose observations carry the
        instance's gating probability (``own_gating``); made again when the estimator's are."""
        e = self.estimator
        if not instance.overrides:  # the usual instance: no comprehension for every message
            return e.aiding
        changes = {row: value for row, value in instance.overrides.items() if row in FILTER_ROWS}
        if not changes:
            return e.aiding
        made = self._instance_aiding.get(instance.name)
        if made is None or made[0] is not e.aiding:
            made = (e.aiding, AidingSensors(e.config.replace(**changes), e.aiding.counters,
                                              e.aiding.mean_gyro, own_gating=True))
            self._instance_aiding[instance.name] = made
        return made[1]

    def instance_option(self, instance: InputInstance, row: str) -> Any:
        """The single-input parameter ``row`` (the filter's or the node's) as ``instance`` has it: its
        own value where it sets one (:attr:`InputInstance.overrides`), else the configured one."""
        if row in instance.overrides:
            return instance.overrides[row]
        return getattr(self.config if row in FILTER_ROWS else self.options, row)

    def process_input(self, name: str, msg: Any) -> AidingResult | None:
        """A message of input instance ``name`` (its kind's ``process``: converted, refused with a
        counted reason or fused at its stamp); KeyError for an instance not configured."""
        instance = self.input_instances()[name]
        return instance.kind.process(self, msg, instance)

    def process_imu_inputs(self, reading: ImuReading) -> None:
        """The inputs without a topic of their own that are on (the Imu messages' own orientation),
        given an Imu reading just stepped."""
        self.input_instances()
        for instance in self._imu_fed:
            instance.kind.process(self, reading, instance)

    def last_fused_stamp_ns(self, name: str) -> int | None:
        """The stamp (ns) of the last message of input ``name`` the core took, or None."""
        return self._aiding_stamps_ns.get(name)

    def enu_axes_at(self) -> tuple[float, float]:
        """Latitude and longitude (rad) of the ENU axes a velocity or a yaw is measured in: the
        estimated position's, or the origin's before the filter starts."""
        e = self.estimator
        lat, lon = (e.solution().lla if e.initialised else e.origin_lla)[:2]
        return float(lat), float(lon)

    def fuse_input(self, kind: str, stamp_ns: int, frame_id: str, refusal: str | None,
                   observation: Callable[[float], Observation]) -> AidingResult:
        """For an input kind's ``process``: count an aiding message of input instance ``kind``,
        refuse it (a zero stamp, one at or up to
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
