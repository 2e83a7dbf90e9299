"""Input kinds ``pose`` and ``odometry_pose``: a pose source (VSLAM, a lidar localiser, motion
capture), ``geometry_msgs/PoseWithCovarianceStamped`` or the pose part of ``nav_msgs/Odometry`` (the
same fields: ``header``, ``pose.pose``, ``pose.covariance``; the twist of an Odometry is not read),
fused as the core's ``pose`` (:mod:`sins_ukf_core.measurements.pose`) in one of two modes, an
instance's ``mode``:

- ``absolute``: the pose of the point ``lever_arm_m`` (from base_link's origin, base_link axes, m;
  its axes base_link's) in the world frame, which must be the message's ``header.frame_id``
  (``world_frame``: ENU at the datum; another frame is ``unexpected_frame``; before a ``datum:
  first_fix`` has its fix, ``no_datum``);
- ``differential``: each pose after the first, with the one before it (the same frame, at most
  ``max_interval_s`` earlier), as the point's mean body velocity over the interval, stamped at its
  midpoint, in whatever frame the source keeps (its ``odom``, which may drift); the first pose, one
  after a longer gap or a change of frame starts the differencing again: ``no_previous_pose``.

The covariance is the message's (6x6 row-major, position m^2, then the rotation about the header
frame's x, y, z, rad^2), times ``covariance_scale``, its diagonal raised to the floors; all zeros
(unknown): the instance's default stds, counted ``substituted``. A component whose variance exceeds
``unmeasured_variance`` (the drivers' 1e6: a planar localiser's z, roll and pitch) is left out;
none left: ``unmeasured``. A quaternion off unit norm by more than 1 %: ``not_a_rotation``.

Only instances named in ``inputs`` use these kinds (``<name>.kind: pose``): no ``use_pose``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from sins_ukf_core.constants import DEG
from sins_ukf_core.measurements import BodyVelocity, Observation, PoseSample, WorldPose, pose_change_velocity
from sins_ukf_core.measurements.base import covariance_with_floor
from sins_ukf_core.parameters import ParameterSet, parameter

from .. import conversions as cv
from ..aiding_conversions import QUATERNION_NORM_TOLERANCE
from .kind import InputInstance, InputKind

MODES = ("absolute", "differential")


@dataclass(frozen=True)
class PoseSettings(ParameterSet):
    """An instance's settings (``<name>.<setting>``) of a pose kind (the module docstring)."""

    family: ClassVar[str] = "pose input"

    mode: str = parameter("absolute", "absolute: the pose in world_frame (ENU at the datum); differential: "
                          "consecutive poses as a body velocity, in any frame", choices=MODES, when="startup")
    lever_arm_m: list = parameter([0.0, 0.0, 0.0], "the measured point from base_link's origin, base_link "
                                  "axes, m (its axes base_link's)", -100.0, 100.0, length=3, when="startup")
    covariance_scale: float = parameter(1.0, "factor on the message's covariance", 0.0, 1e6, above_low=True,
                                        when="startup")
    position_std_floor_m: float = parameter(0.0, "least position std, m", 0.0, 1e3, when="startup")
    attitude_std_floor_deg: float = parameter(0.0, "least attitude std, deg", 0.0, 180.0, when="startup")
    default_position_std_m: float = parameter(0.1, "position std where the message's covariance is all "
                                              "zeros (unknown), m", 0.0, 1e3, above_low=True, when="startup")
    default_attitude_std_deg: float = parameter(2.0, "attitude std where the message's covariance is all "
                                                "zeros, deg", 0.0, 180.0, above_low=True, when="startup")
    unmeasured_variance: float = parameter(1e3, "a component whose variance (m^2, rad^2) exceeds this is "
                                           "not measured and left out", 0.0, 1e12, above_low=True,
                                           when="startup")
    max_interval_s: float = parameter(1.0, "differential: two poses further apart start the differencing "
                                      "again, s", 0.0, 60.0, above_low=True, when="startup")


@dataclass(frozen=True)
class PoseReading:
    """One message's pose: stamp (ns), ``header.frame_id``, position (m), attitude (scalar first,
    unit), the 6x6 covariance (None: unknown), the measured components, a refusal or None."""

    stamp_ns: int
    frame_id: str
    p_m: np.ndarray
    q: np.ndarray
    covariance: np.ndarray | None
    components: tuple[int, ...]
    refusal: str | None = None


def pose_reading(msg: Any, unmeasured_variance: float) -> PoseReading:
    """The :class:`PoseReading` of a PoseWithCovarianceStamped- or Odometry-like message, the
    node's or rosbags' deserialised CDR (the module docstring)."""
    pose = msg.pose.pose
    p = np.array([pose.position.x, pose.position.y, pose.position.z], dtype=float)
    q = cv.quaternion_from_msg(pose.orientation)
    c = np.asarray(msg.pose.covariance, dtype=float).reshape(-1)
    covariance, components, refusal = None, (0, 1, 2, 3, 4, 5), None
    norm = float(np.linalg.norm(q))
    if not abs(norm - 1.0) <= QUATERNION_NORM_TOLERANCE:
        refusal = "not_a_rotation"
    elif c.size != 36:
        refusal = "bad_covariance_type"
    elif np.any(c):
        matrix = c.reshape(6, 6)
        covariance = 0.5 * (matrix + matrix.T)
        # NaN counts as measured: the core refuses it as a bad covariance rather than this hiding it
        components = tuple(int(i) for i in np.flatnonzero(~(np.diag(covariance) > unmeasured_variance)))
        refusal = None if components else "unmeasured"
    return PoseReading(cv.stamp_to_nanoseconds(msg.header.stamp), str(msg.header.frame_id), p,
                       q / norm if norm > 0 else q, covariance, components, refusal)


def _covariance(runner: Any, instance: InputInstance, reading: PoseReading) -> np.ndarray:
    """The reading's 6x6 covariance, scaled and floored, or the default where unknown (counted)."""
    s = instance.settings
    if reading.covariance is None:
        runner.estimator.aiding.counters[instance.sensor]["substituted"] += 1
        return np.diag([s.default_position_std_m**2] * 3 + [(s.default_attitude_std_deg * DEG) ** 2] * 3)
    floor = np.array([s.position_std_floor_m] * 3 + [s.attitude_std_floor_deg * DEG] * 3)
    return covariance_with_floor(reading.covariance, s.covariance_scale, floor)


def process(runner: Any, msg: Any, instance: InputInstance) -> Any:
    """A pose message (the module docstring), fused at its stamp (absolute) or with the one before
    it at their midpoint (differential)."""
    settings, e = instance.settings, runner.estimator
    reading = pose_reading(msg, settings.unmeasured_variance)
    if settings.mode == "differential":
        return _differential(runner, reading, instance)
    refusal = reading.refusal
    if refusal is None and reading.frame_id != runner.options.world_frame:
        refusal = "unexpected_frame"
    if refusal is None and not runner.origin_known:
        refusal = "no_datum"
    covariance = _covariance(runner, instance, reading) if refusal is None else None

    def observation(t: float) -> Observation:
        model = WorldPose(e.aiding.lever_arm_from_imu(settings.lever_arm_m), KIND.sensor)
        obs = model.observation(t, reading.p_m, reading.q, covariance, e.world,
                                reading.components)
        return dataclasses.replace(obs, source=instance.source)
    return runner.fuse_input(instance.name, reading.stamp_ns, reading.frame_id, refusal, observation)


def _differential(runner: Any, reading: PoseReading, instance: InputInstance) -> Any:
    """The differential mode: the reading with the instance's previous one (``runner.input_memory``)."""
    settings, e = instance.settings, runner.estimator
    before = runner.input_memory.get(instance.name)
    refusal, stamp_ns = reading.refusal, reading.stamp_ns
    if refusal is None and before is not None and before[0].frame_id == reading.frame_id and (
            stamp_ns <= before[0].stamp_ns):
        refusal = "stale_stamp"  # the previous pose is kept: an out-of-order one does not restart
    if refusal is None:
        runner.input_memory[instance.name] = reading, _covariance(runner, instance, reading)
        if before is None or before[0].frame_id != reading.frame_id or (
                stamp_ns - before[0].stamp_ns > settings.max_interval_s * 1e9):
            refusal = "no_previous_pose"
    if refusal is not None:
        return runner.fuse_input(instance.name, stamp_ns, reading.frame_id, refusal, None)
    (previous, previous_covariance), (_, covariance) = before, runner.input_memory[instance.name]
    dt_s = (stamp_ns - previous.stamp_ns) * 1e-9

    def observation(t: float) -> Observation:
        point = BodyVelocity(e.aiding.lever_arm_from_imu(settings.lever_arm_m), KIND.sensor)
        obs = pose_change_velocity(point, PoseSample(0.0, previous.p_m, previous.q, previous_covariance),
                                   PoseSample(dt_s, reading.p_m, reading.q, covariance))
        return dataclasses.replace(obs, t=t, source=instance.source)
    return runner.fuse_input(instance.name, (previous.stamp_ns + stamp_ns) // 2, reading.frame_id, None,
                             observation)


KIND = InputKind("pose", "pose", process, msgtype="geometry_msgs/msg/PoseWithCovarianceStamped",
                 topic="pose", settings=PoseSettings, refusals=("no_datum", "no_previous_pose"),
                 summary="a pose (PoseWithCovarianceStamped): absolute in world_frame, or differential")
ODOMETRY_KIND = dataclasses.replace(KIND, name="odometry_pose", msgtype="nav_msgs/msg/Odometry",
                                    topic="odometry/pose",
                                    summary="the pose part of an Odometry, as the kind pose")
