"""The estimator node's logic without ROS: one IMU message in, at most one output out.

:class:`EstimatorRunner` owns an :class:`~sins_ukf_core.estimator.Estimator` and does what
the node does per message, so all of it is testable without rclpy:

- converts the message (:mod:`sins_ukf_ros.conversions`, REP 145; a serialised one is read in
  place), refuses what the core cannot judge itself (a message that does not deserialise,
  zero stamp, absent field, a changed ``frame_id``) and passes the
  rest to ``Estimator.step``, which refuses NaN, stale and duplicate stamps, bad
  covariances and numerical failures, predicts through saturated readings and
  re-initialises across long gaps;
- counts every refusal by reason and every event, and times every step;
- builds the output (ENU odometry, optionally ECEF odometry and NavSatFix) every
  ``publish_divider``-th solution; the output stamp is the IMU message's stamp, exactly.
  Nothing non-finite is ever returned (a solution that is not finite is counted as
  ``non_finite_output`` and not returned);
- validates parameter changes (:meth:`EstimatorRunner.check_changes`) and applies them
  (:meth:`apply_changes`): run-time fields at once, structural ones at the next
  :meth:`reset`;
- holds a pending initial pose (:meth:`set_pose`) used at the next initialisation.

Stamps: the core works in seconds relative to the first stamp seen (``epoch_ns``), so
float64 keeps nanosecond resolution whatever the absolute time.
"""

from __future__ import annotations

import math
import statistics
import time
from collections import Counter, deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import ConfigError, EstimatorConfig, check_value, field_metadata
from sins_ukf_core.constants import DEG
from sins_ukf_core.estimator import EVENTS, REJECTION_REASONS, Estimator, NavSolution, StepResult

from . import conversions as cv

NODE_REJECTION_REASONS = ("malformed", "zero_stamp", "absent_field", "frame_id_changed")
"""Refusals decided before the core (the message is dropped, nothing changes)."""
ALL_REJECTION_REASONS = NODE_REJECTION_REASONS + REJECTION_REASONS
OUTPUT_FAILURES = ("non_finite_output",)
"""A step whose solution was not finite: not published (never seen so far; counted if it happens)."""


@dataclass
class RunnerOptions:
    """Node options that are not estimator config (each a ROS parameter of the node)."""

    use_message_covariance: bool = False
    imu_frame_id: str = ""
    """Expected ``header.frame_id`` of the IMU; empty: the first message's, latched until reset."""
    publish_divider: int = 1
    publish_ecef_odometry: bool = False
    publish_navsatfix: bool = False
    step_time_window: int = 2000


@dataclass
class Output:
    """What to publish for one processed message (stamp = the IMU message's stamp)."""

    stamp_sec: int
    stamp_nanosec: int
    odometry: cv.OdometryFields
    odometry_ecef: cv.OdometryFields | None = None
    navsatfix: cv.NavSatFixFields | None = None


@dataclass
class Snapshot:
    """The filter state behind one output, for :meth:`EstimatorRunner.output_of` later or in
    another process: the message stamp (ns), the filter's time ``t`` (s), ``x`` and ``P``."""

    stamp_ns: int
    t: float
    x: np.ndarray
    p: np.ndarray


@dataclass
class ProcessResult:
    """The fate of one message: the core's ``StepResult`` (or a node-level rejection) and the output
    (or, from a runner that defers its outputs, the snapshot to make it from)."""

    status: str
    reason: str | None = None
    output: Output | None = None
    step_time_s: float = 0.0
    snapshot: Snapshot | None = None

    @property
    def rejected(self) -> bool:
        return self.status == "rejected"


@dataclass
class PendingPose:
    """An initial pose for the next initialisation: ENU position (m) and ``q_nb`` (scalar first),
    with optional position and attitude stds (None: from the config)."""

    p_n: np.ndarray
    q_nb: np.ndarray
    position_std_m: np.ndarray | None = None
    attitude_std_rad: np.ndarray | None = None


@dataclass
class ParameterCheck:
    """Outcome of validating parameter changes: ``ok``, a ``reason`` (also on success: what
    happens when), the new config, and the names that wait for a reset."""

    ok: bool
    reason: str
    config: EstimatorConfig | None = None
    deferred: tuple[str, ...] = ()
    options: dict[str, Any] = field(default_factory=dict)


class Throttle:
    """Allow one event per key per ``period_s`` (wall clock by default); counts what it suppressed."""

    def __init__(self, period_s: float, clock: Callable[[], float] = time.monotonic) -> None:
        self.period_s = period_s
        self._clock = clock
        self._last: dict[str, float] = {}
        self.suppressed: Counter[str] = Counter()

    def allow(self, key: str) -> bool:
        now = self._clock()
        last = self._last.get(key)
        if last is not None and now - last < self.period_s:
            self.suppressed[key] += 1
            return False
        self._last[key] = now
        return True

    def take_suppressed(self, key: str) -> int:
        return self.suppressed.pop(key, 0)


RUNNER_OPTION_CHECKS: dict[str, Callable[[Any], str | None]] = {
    "use_message_covariance": lambda v: None if isinstance(v, bool) else "expected a bool",
    "publish_divider": lambda v: (None if isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 100_000
                                  else "expected an integer in [1, 100000]"),
    "publish_ecef_odometry": lambda v: None if isinstance(v, bool) else "expected a bool",
    "publish_navsatfix": lambda v: None if isinstance(v, bool) else "expected a bool",
}
"""Node options that may change at run time, with their checks (None: valid)."""

QOS_CHOICES = ("sensor_data", "reliable")
"""Values of the ``qos`` parameter (of the estimator and the replay node)."""

NODE_PARAMETERS: dict[str, tuple[Any, str, bool]] = {
    # name: (default, description, read_only)
    "world_frame": ("odom", "frame_id of the odometry pose: ENU at the initial geodetic position", True),
    "base_link_frame": ("base_link", "child_frame_id of the odometry (the IMU body, FLU axes)", True),
    "earth_frame": ("earth", "frame_id of the ECEF odometry (REP 105)", True),
    "imu_frame_id": ("", "expected header.frame_id of the IMU; empty: the first message's, latched until "
                     "reset; messages from another frame are rejected (frame_id_changed)", True),
    "qos": ("sensor_data", "QoS of imu/data: sensor_data (best effort) or reliable", True),
    "queue_depth": (50, "history depth of the imu/data subscription and of the publishers, messages", True),
    "imu_thread": (True, "take imu/data in a thread of the node's own that waits on that subscription "
                   "alone; false: in the executor, like the other callbacks (rclpy's executor rebuilds "
                   "its wait set over all the node's entities at every wake-up)", True),
    "use_message_covariance": (False, "use the Imu message's covariances (REP 145) as the measurement "
                               "noise when given; unknown (all zeros) blocks use the configured noise",
                               False),
    "publish_divider": (1, "publish odometry every N-th processed message (1: every one)", False),
    "publish_ecef_odometry": (False, "also publish the ECEF solution on odometry/ecef", False),
    "publish_navsatfix": (False, "also publish the geodetic position on fix/filtered", False),
    "diagnostics_period_s": (1.0, "period of /diagnostics, s", True),
    "log_throttle_s": (5.0, "at most one log line per problem kind per this period, s", True),
}
"""The estimator node's own parameters (the estimator's come from EstimatorConfig); ``process_bag``
reads the same ones from the same file."""

MAX_QUEUE_DEPTH = 1_000_000

MAX_POSE_OFFSET_M = 1e8
"""Largest ``set_pose`` position component (ENU, m): far beyond anything Earth-bound (the Earth's
radius is 6.4e6 m), small enough that the ECEF state stays finite."""

def check_parameter_types(values: Mapping[str, Any], parameters: Mapping[str, tuple[Any, ...]]) -> None:
    """Raise :class:`ConfigError` naming the first name of ``parameters`` (name -> (default, ...))
    in ``values`` whose value is not of its default's type; an int is accepted where the default
    is a float (YAML writes 1 for 1.0), a float must be finite. Other names are not looked at."""
    for name, value in values.items():
        if name not in parameters:
            continue
        default = parameters[name][0]
        if isinstance(default, bool):
            ok = isinstance(value, bool)
        elif isinstance(default, float):
            ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
        else:
            ok = type(value) is type(default)
        if not ok:
            raise ConfigError(f"{name}: expected a {'finite ' * isinstance(default, float)}"
                              f"{type(default).__name__}, got {value!r}")


def check_node_parameters(values: Mapping[str, Any]) -> None:
    """Raise :class:`ConfigError` naming the first of the node's own parameters
    (:data:`NODE_PARAMETERS`) in ``values`` that has the wrong type or is out of range.

    Names not in :data:`NODE_PARAMETERS` are not looked at (the estimator's are checked by
    ``EstimatorConfig``)."""
    check_parameter_types(values, NODE_PARAMETERS)
    for name, value in values.items():
        if name in RUNNER_OPTION_CHECKS:
            problem = RUNNER_OPTION_CHECKS[name](value)
            if problem:
                raise ConfigError(f"{name}: {problem}, got {value!r}")
    if "qos" in values and values["qos"] not in QOS_CHOICES:
        raise ConfigError(f"qos: {values['qos']!r} is not one of {', '.join(QOS_CHOICES)}")
    if "queue_depth" in values and not 1 <= values["queue_depth"] <= MAX_QUEUE_DEPTH:
        raise ConfigError(f"queue_depth: {values['queue_depth']!r} is outside [1, {MAX_QUEUE_DEPTH}]")
    for name in ("diagnostics_period_s", "log_throttle_s"):
        if name in values and not (math.isfinite(values[name]) and values[name] > 0.0):
            raise ConfigError(f"{name}: {values[name]!r} must be finite and > 0")


def runner_options_from_parameters(values: Mapping[str, Any]) -> RunnerOptions:
    """The :class:`RunnerOptions` of the node's parameters (defaults for those missing)."""
    names = [f for f in RunnerOptions.__dataclass_fields__ if f in NODE_PARAMETERS]
    return RunnerOptions(**{name: values.get(name, NODE_PARAMETERS[name][0]) for name in names})


class EstimatorRunner:
    """Per-message logic of the estimator node (see the module docstring)."""

    def __init__(self, config: EstimatorConfig, options: RunnerOptions | None = None,
                 clock: Callable[[], float] = time.perf_counter, defer_output: bool = False) -> None:
        """``defer_output``: results carry a :class:`Snapshot` instead of the output, for a
        pipeline that builds outputs elsewhere (``process_bag`` steps in one process and writes
        in another); ``output_of`` turns a snapshot into exactly the output the runner would
        have returned."""
        self.options = options or RunnerOptions()
        self.defer_output = defer_output
        self.estimator = Estimator(config)
        self._clock = clock
        self.counters: Counter[str] = Counter()
        """Node-level counts: received, processed, published, node rejections, resets, output failures."""
        self.step_times_s: deque[float] = deque(maxlen=self.options.step_time_window)
        self.epoch_ns: int | None = None
        self.frame_id: str | None = self.options.imu_frame_id or None
        self.pending_pose: PendingPose | None = None
        self.deferred: set[str] = set()
        self._solutions = 0

    @property
    def config(self) -> EstimatorConfig:
        return self.estimator.config

    # --- per message -------------------------------------------------------------------
    def process(self, msg: Any, defer: bool | None = None) -> ProcessResult:
        """One ``sensor_msgs/Imu``-like message: at most one filter step and one output (or, with
        ``defer``, default ``defer_output``, its snapshot)."""
        c = self.config
        reading = cv.imu_reading_from_msg(msg, self.options.use_message_covariance,
                                          c.accel_noise_std_m_s2, c.gyro_noise_std_rad_s)
        return self.process_reading(reading, defer)

    def process_serialized(self, data: bytes, deserialize: Callable[[bytes], Any],
                           defer: bool | None = None) -> ProcessResult:
        """As :meth:`process`, for a serialised Imu (CDR bytes, as a raw subscription or a bag gives
        it): read in place, or, if it is not little-endian CDR, through ``deserialize``; one that
        does not deserialise is refused as ``malformed``. ``defer`` overrides ``defer_output``."""
        c = self.config
        reading = cv.imu_reading_from_cdr(data, self.options.use_message_covariance, c.accel_noise_std_m_s2,
                                          c.gyro_noise_std_rad_s)
        if reading is not None:
            return self.process_reading(reading, defer)
        try:
            msg = deserialize(data)
        except Exception:  # whatever the library raises for bytes that are not an Imu
            self.counters["received"] += 1
            return self._reject("malformed")
        return self.process(msg, defer)

    def process_serialized_batch(self, messages: Sequence[bytes],
                                 deserialize: Callable[[bytes], Any]) -> list[ProcessResult]:
        """:meth:`process_serialized` of each message in turn, the outputs made at the end from one
        batched solution (:meth:`outputs_of`): the same results, and for several messages the
        outputs at a fraction of the cost (a node behind its input catches up faster)."""
        results = [self.process_serialized(data, deserialize, defer=True) for data in messages]
        stepped = [result for result in results if result.snapshot is not None]
        for result, output in zip(stepped, self.outputs_of([r.snapshot for r in stepped]), strict=True):
            result.output, result.snapshot = output, None
        return results

    def process_reading(self, reading: cv.ImuReading, defer: bool | None = None) -> ProcessResult:
        """As :meth:`process`, for an already converted reading; ``defer`` overrides ``defer_output``."""
        self.counters["received"] += 1
        if reading.stamp_ns == 0:
            return self._reject("zero_stamp")
        if reading.absent:
            return self._reject("absent_field")
        if self.frame_id is None:
            self.frame_id = reading.frame_id
        elif reading.frame_id != self.frame_id:
            return self._reject("frame_id_changed")
        if self.epoch_ns is None:
            self.epoch_ns = reading.stamp_ns
        t = (reading.stamp_ns - self.epoch_ns) * 1e-9
        start = self._clock()
        if self.pending_pose is not None and not self.estimator.initialised:
            result = self._initialise_from_pose(t, reading)
        else:
            result = self.estimator.step(t, reading.accel_b, reading.gyro_b, reading.r)
        step_time = self._clock() - start
        self.step_times_s.append(step_time)
        if not result.accepted:
            return ProcessResult(result.status, result.reason, step_time_s=step_time)
        self.counters["processed"] += 1
        output = snapshot = None
        if result.has_solution:
            self._solutions += 1
            if (self._solutions - 1) % self.options.publish_divider == 0:
                e = self.estimator
                if self.defer_output if defer is None else defer:
                    snapshot = Snapshot(reading.stamp_ns, float(e.t), e.x, e.p)
                else:
                    output = self._output(e.solution(), reading.stamp_ns)
        return ProcessResult(result.status, result.reason, output, step_time, snapshot)

    def _reject(self, reason: str) -> ProcessResult:
        self.counters[reason] += 1
        return ProcessResult("rejected", reason)

    def output_of(self, snapshot: Snapshot) -> Output | None:
        """The output of a deferred :class:`Snapshot` (from this runner or another with the same
        configuration): counted as published (or as a non-finite output) here."""
        e = self.estimator
        solution = NavSolution(snapshot.t, snapshot.x, e.model, snapshot.p, e.origin_r_e, e.c_en, e.q_en)
        return self._output(solution, snapshot.stamp_ns)

    def outputs_of(self, snapshots: Sequence[Snapshot]) -> list[Output | None]:
        """:meth:`output_of` of many snapshots at once: the ENU odometry of all of them from one
        batched solution (vectorised, the same numbers); any that fails a check, and the ECEF
        odometry and NavSatFix when asked for, go through :meth:`output_of` itself."""
        if len(snapshots) < 2 or self.options.publish_ecef_odometry or self.options.publish_navsatfix:
            return [self.output_of(snapshot) for snapshot in snapshots]
        e = self.estimator
        xs, ps = np.array([s.x for s in snapshots]), np.array([s.p for s in snapshots])
        batch = NavSolution(0.0, xs, e.model, ps, e.origin_r_e, e.c_en, e.q_en)
        outputs: list[Output | None] = []
        for snapshot, fields in zip(snapshots, cv.odometry_fields_batch(batch), strict=True):
            if fields is None:
                outputs.append(self.output_of(snapshot))
                continue
            self.counters["published"] += 1
            outputs.append(Output(*cv.nanoseconds_to_stamp(snapshot.stamp_ns), fields))
        return outputs

    def _output(self, solution: NavSolution, stamp_ns: int) -> Output | None:
        sec, nanosec = cv.nanoseconds_to_stamp(stamp_ns)
        try:
            out = Output(sec, nanosec, cv.odometry_fields(solution, "enu"))
            if self.options.publish_ecef_odometry:
                out.odometry_ecef = cv.odometry_fields(solution, "ecef")
            if self.options.publish_navsatfix:
                out.navsatfix = cv.navsatfix_fields(solution)
        except ValueError:
            self.counters["non_finite_output"] += 1
            return None
        self.counters["published"] += 1
        return out

    # --- initial pose ------------------------------------------------------------------
    def set_pose(self, p_n: Sequence[float], q_nb: Sequence[float],
                 covariance: Sequence[float] | None = None) -> str:
        """Re-initialise at the next message at ENU position ``p_n`` (m, world frame) with attitude
        ``q_nb`` (scalar first); ``covariance`` a REP 103 6x6 (36 values; zeros or None: the
        configured initial stds). The velocity restarts from ``initial_velocity_enu_m_s``.
        Raises ``ValueError`` for a non-finite or degenerate pose, a position beyond
        :data:`MAX_POSE_OFFSET_M` or variances beyond the initial stds the parameters allow.
        Returns a description."""
        p = np.asarray(p_n, dtype=float).reshape(3)
        q = np.asarray(q_nb, dtype=float).reshape(4)
        norm = math.hypot(*q.tolist())  # np.linalg.norm overflows to inf for components above 1.3e154
        if not (np.isfinite(p).all() and np.isfinite(q).all() and math.isfinite(norm) and norm > 1e-6):
            raise ValueError("set_pose: position and orientation must be finite and the quaternion non-zero")
        if np.abs(p).max() > MAX_POSE_OFFSET_M:
            # regression (fuzz): a position of 1.3e308 m overflowed the ECEF state
            raise ValueError(f"set_pose: position beyond {MAX_POSE_OFFSET_M:g} m of the origin")
        pose = PendingPose(p, q / norm)
        if covariance is not None:
            cov = np.asarray(covariance, dtype=float).reshape(6, 6)
            diag = np.diag(cov)
            if not np.isfinite(diag).all() or np.any(diag < 0):
                raise ValueError("set_pose: covariance diagonal must be finite and non-negative")
            # no more than the initial stds the parameters may state (a variance of 9e307 rad^2
            # overflowed the sigma points: a non-finite output)
            position_high = float(field_metadata("initial_position_std_m")["high"])
            attitude_high = float(field_metadata("initial_attitude_std_deg")["high"]) * DEG
            if np.any(diag[:3] > position_high**2) or np.any(diag[3:] > attitude_high**2):
                raise ValueError(f"set_pose: covariance diagonal beyond ({position_high:g} m)^2 for position "
                                 f"or ({attitude_high:g} rad)^2 for rotation")
            if np.any(diag[:3] > 0):
                default_var = self.config.initial_position_std_m**2
                pose.position_std_m = np.sqrt(np.where(diag[:3] > 0, diag[:3], default_var))
            if np.any(diag[3:] > 0):
                # Rotation about the world axes; the core takes body axes: the same stds for a
                # diagonal, isotropic enough for an initial guess.
                default = np.asarray(self.config.initial_attitude_std_deg) * DEG
                pose.attitude_std_rad = np.where(diag[3:] > 0, np.sqrt(diag[3:]), default)
        self.pending_pose = pose
        self.estimator.reset()
        self.counters["resets"] += 1
        rpy = np.degrees(quat.to_rpy(pose.q_nb))
        return (f"pose set: position {np.round(p, 3).tolist()} m, roll/pitch/yaw "
                f"{np.round(rpy, 2).tolist()} deg; the filter re-initialises at the next IMU message")

    def _initialise_from_pose(self, t: float, reading: cv.ImuReading) -> StepResult:
        accel, gyro = np.asarray(reading.accel_b, float), np.asarray(reading.gyro_b, float)
        if not (math.isfinite(t) and np.isfinite(accel).all() and np.isfinite(gyro).all()):
            return self.estimator.step(t, accel, gyro)  # counted as non_finite by the core
        e = self.estimator
        pose = self.pending_pose
        assert pose is not None
        r_e = e.origin_r_e + e.c_en @ pose.p_n
        q_eb = quat.multiply(e.q_en, pose.q_nb)
        v_e = e.c_en @ np.asarray(self.config.initial_velocity_enu_m_s, dtype=float)
        std = None
        if pose.position_std_m is not None or pose.attitude_std_rad is not None:
            std = e.default_std()  # the core's default stds, then overridden
            if pose.position_std_m is not None:
                std[0:3] = pose.position_std_m
            if pose.attitude_std_rad is not None:
                std[6:9] = pose.attitude_std_rad
        e.initialize(t, r_e, v_e, q_eb, accel, gyro, std_error=std)
        self.pending_pose = None
        return StepResult("initialised")

    # --- parameters ---------------------------------------------------------------------
    def check_changes(self, changes: Mapping[str, Any]) -> ParameterCheck:
        """Validate parameter changes (estimator fields and run-time node options) without applying.

        Every estimator field may be set; those whose metadata is not ``runtime`` are accepted
        but take effect at the next reset (the reason says so). Unknown names are refused."""
        config_changes: dict[str, Any] = {}
        options: dict[str, Any] = {}
        for name, value in changes.items():
            if name in RUNNER_OPTION_CHECKS:
                problem = RUNNER_OPTION_CHECKS[name](value)
                if problem:
                    return ParameterCheck(False, f"{name}: {problem}, got {value!r}")
                options[name] = value
                continue
            try:
                field_metadata(name)
            except ConfigError:
                return ParameterCheck(False, f"{name}: not a parameter that can change at run time")
            if isinstance(value, tuple):
                value = list(value)
            if isinstance(value, list):
                value = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
            try:
                check_value(name, value)
            except ConfigError as error:
                return ParameterCheck(False, str(error))
            config_changes[name] = value
        try:
            new_config = self.config.replace(**config_changes)
        except ConfigError as error:
            return ParameterCheck(False, str(error))
        deferred = tuple(sorted(n for n in config_changes
                                if not field_metadata(n)["runtime"] and config_changes[n] != getattr(
                                    self.config, n)))
        reason = "applied"
        if deferred:
            reason = (f"accepted; {', '.join(deferred)} take(s) effect at the next reset "
                      f"(call the reset service)")
        return ParameterCheck(True, reason, new_config, deferred, options)

    def apply_changes(self, check: ParameterCheck) -> None:
        """Apply a successful :meth:`check_changes`."""
        if not check.ok or check.config is None:
            raise ValueError("apply_changes: the check failed")
        self.estimator.configure(check.config)
        self.deferred.update(check.deferred)
        for name, value in check.options.items():
            setattr(self.options, name, value)

    # --- reset -------------------------------------------------------------------------
    def reset(self) -> str:
        """Forget the state and re-initialise at the next message from the parameters
        (structural changes take effect now); keeps the counters. Returns a description."""
        applied = sorted(self.deferred)
        self.deferred.clear()
        self.estimator.reset()
        self.pending_pose = None
        self.epoch_ns = None
        self.frame_id = self.options.imu_frame_id or None
        self._solutions = 0
        self.counters["resets"] += 1
        c = self.config
        text = (f"reset: {c.states} states, origin {c.initial_latitude_deg:.7f} deg, "
                f"{c.initial_longitude_deg:.7f} deg, {c.initial_height_m:.3f} m; initialises at the next IMU "
                f"message ({c.init_mode})")
        if applied:
            text += f"; applied {', '.join(applied)}"
        return text

    # --- diagnostics --------------------------------------------------------------------
    def rejection_counts(self) -> dict[str, int]:
        """Messages refused so far, by reason (every known reason, zeros included)."""
        core = self.estimator.counters
        return {reason: int(self.counters[reason] + core[reason]) for reason in ALL_REJECTION_REASONS}

    def event_counts(self) -> dict[str, int]:
        core = self.estimator.counters
        return {event: int(core[event]) for event in EVENTS}

    def median_step_time_s(self) -> float:
        return statistics.median(self.step_times_s) if self.step_times_s else 0.0


class DiagnosticsReport:
    """The 1 Hz diagnostics of the node as plain (level, message, key/values): the node wraps
    them in a ``diagnostic_msgs/DiagnosticStatus``. Levels: 0 OK, 1 WARN, 2 ERROR, 3 STALE."""

    OK, WARN, ERROR, STALE = 0, 1, 2, 3

    def __init__(self, runner: EstimatorRunner, clock: Callable[[], float] = time.monotonic) -> None:
        self.runner = runner
        self._clock = clock
        self._last_time = clock()
        self._last_received = 0
        self._last_rejected = 0
        self._last_repairs = 0

    def report(self) -> tuple[int, str, list[tuple[str, str]]]:
        r = self.runner
        now = self._clock()
        elapsed = max(now - self._last_time, 1e-9)
        received = r.counters["received"]
        rate = (received - self._last_received) / elapsed
        rejections = r.rejection_counts()
        rejected = sum(rejections.values())
        repairs = r.estimator.covariance_repairs
        new_rejected = rejected - self._last_rejected
        new_repairs = repairs - self._last_repairs
        self._last_time, self._last_received = now, received
        self._last_rejected, self._last_repairs = rejected, repairs
        events = r.event_counts()
        values = [
            ("input rate (Hz)", f"{rate:.1f}"),
            ("messages received", str(received)),
            ("messages processed", str(r.counters["processed"])),
            ("odometry published", str(r.counters["published"])),
            ("messages rejected", str(rejected)),
        ]
        values += [(f"rejected: {reason}", str(count)) for reason, count in rejections.items()]
        values += [
            ("saturated readings", str(events["saturated"])),
            ("sub-stepped intervals", str(events["sub_stepped"])),
            ("reinitialisations", str(events["reinitialised"])),
            ("covariance repairs", str(repairs)),
            ("non-finite outputs", str(r.counters["non_finite_output"])),
            ("resets", str(r.counters["resets"])),
            ("median step time (ms)", f"{1e3 * r.median_step_time_s():.3f}"),
            ("initialised", str(r.estimator.initialised).lower()),
            ("states", str(r.estimator.model.states)),
            ("imu frame_id", r.frame_id or ""),
            ("pending reset for", ", ".join(sorted(r.deferred))),
        ]
        if received == 0:
            return self.STALE, "no IMU messages yet", values
        if rate == 0.0:
            return self.STALE, "no IMU messages in the last period", values
        if not r.estimator.initialised:
            return self.WARN, "not initialised", values
        problems = []
        if new_rejected:
            problems.append(f"{new_rejected} message(s) rejected")
        if new_repairs:
            problems.append(f"{new_repairs} covariance repair(s)")
        if problems:
            return self.WARN, "; ".join(problems) + " in the last period", values
        return self.OK, "running", values
