"""The estimator node's logic without ROS: one IMU message in, at most one output out; aiding
messages in, fused into the estimate.

:class:`EstimatorRunner` owns an :class:`~sins_ukf_core.estimator.Estimator` and does what
the node does per message, so all of it is testable without rclpy:

- converts the message (:mod:`sins_ukf_ros.conversions`, REP 145; a serialised one is read in
  place), refuses what the core cannot judge itself (a message that does not deserialise,
  zero stamp, absent field, a changed ``frame_id``: :mod:`sins_ukf_ros.imu_frame`) and passes the
  rest to ``Estimator.step``, which refuses NaN, stale and duplicate stamps, bad
  covariances and numerical failures, predicts through saturated readings,
  re-initialises across long gaps and holds a stamp off the timeline as a suspected clock jump
  (``sins_ukf_core.clock``; the message's receive time, where the caller gives it, tells a clock
  step from a gap);
- counts every refusal by reason and every event, and times every step;
- builds the output (ENU odometry, optionally ECEF odometry and NavSatFix) every
  ``publish_divider``-th solution; the output stamp is the IMU message's stamp, exactly.
  Nothing non-finite is ever returned (a solution that is not finite is counted as
  ``non_finite_output`` and not returned);
- validates parameter changes (:meth:`EstimatorRunner.check_changes`) and applies them
  (:meth:`apply_changes`): run-time fields at once, structural ones at the next
  :meth:`reset`;
- holds a pending initial pose (:meth:`set_pose`, :mod:`sins_ukf_ros.runner_pose`) used at the next
  initialisation;
- takes the aiding messages (:meth:`process_input` of an input instance, and those without a topic
  of their own, the IMU messages' own orientation, from each reading stepped, in
  :mod:`sins_ukf_ros.runner_aiding`; each kind declared in :mod:`sins_ukf_ros.inputs`),
  refuses what the core cannot judge (a zero stamp, one
  at or before that sensor's last, no fix, a place off the Earth, an odometry frame that is not
  the odometer's: ``aiding_conversions.AIDING_INPUT_REFUSALS``, counted per input in
  ``aiding_counters``) and passes the rest to ``Estimator.fuse``, which applies, gates, keeps
  or applies late from its history, and counts per sensor.

Stamps: the core works in seconds relative to the first stamp seen (``epoch_ns``, an IMU
message's or an aiding message's), so float64 keeps nanosecond resolution whatever the absolute
time.
"""

from __future__ import annotations

import statistics
import time
from collections import Counter, deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.estimator import EVENTS, REJECTION_REASONS, Estimator
from sins_ukf_core.parameters import ConfigError, current_names
from sins_ukf_core.solution import NavSolution
from sins_ukf_core.state import IMU_ROLES, STATE_SIZES, STATES_BY_IMU_ROLE

from . import cdr, inputs
from . import conversions as cv
from .imu_frame import FrameLatch, Verdict
from .odometry_table import odometry_table
from .params import NodeOptions
from .runner_aiding import AidingInputs
from .runner_pose import PendingPose, PoseInput
from .tf_mounting import TfMounting

NODE_REJECTION_REASONS = ("malformed", "zero_stamp", "absent_field", "frame_id_changed")
"""Refusals decided before the core (the message is dropped, nothing changes)."""
ALL_REJECTION_REASONS = NODE_REJECTION_REASONS + REJECTION_REASONS
FORMULATION_PARAMETERS = frozenset({"imu_role", "filter_states"})
"""The parameters that select the filter together (each count belongs to one ``imu_role``)."""
RUNNER_EVENTS = ("imu_frame_relatched",)
"""What the runner does on its own that the summaries count beside the core's events."""
OUTPUT_FAILURES = ("non_finite_output",)
"""A step whose solution was not finite: not published (never seen so far; counted if it happens)."""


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
class ParameterCheck:
    """Outcome of validating parameter changes: ``ok``, a ``reason`` (also on success: what
    happens when), the new config and node options, and the names that wait for a reset."""

    ok: bool
    reason: str
    config: EstimatorConfig | None = None
    deferred: tuple[str, ...] = ()
    options: NodeOptions | None = None


STEP_TIME_WINDOW = 2000
"""Step times kept for the median in the diagnostics (about 2.4 s at 819.2 Hz)."""

class EstimatorRunner(AidingInputs, PoseInput):
    """Per-message logic of the estimator node (see the module docstring; the aiding messages'
    part is :class:`~sins_ukf_ros.runner_aiding.AidingInputs`)."""

    def __init__(self, config: EstimatorConfig, options: NodeOptions | None = None,
                 clock: Callable[[], float] = time.perf_counter, defer_output: bool = False,
                 catch_up: bool = False) -> None:
        """``defer_output``: results carry a :class:`Snapshot` instead of the output, for a
        pipeline that builds outputs elsewhere (``process_bag`` steps in one process and writes
        in another); ``output_of`` turns a snapshot into exactly the output the runner would
        have returned. ``catch_up`` (the node's): a late aiding message is caught up over the
        following IMU messages, ``late_catch_up_steps`` re-run steps each (:meth:`catch_up`), not
        re-run at once; offline (``process_bag``) every output has all it could, at once."""
        self.options = options or NodeOptions()
        self.defer_output = defer_output
        self.estimator = Estimator(config, calibration=inputs.calibrations(inputs.instances(self.options),
                                                                           config.imu_role))
        self.estimator.catch_up_steps = self.options.late_catch_up_steps if catch_up else 0
        self._clock = clock
        self.counters: Counter[str] = Counter()
        """Node-level counts: received, processed, published, node rejections, resets, output failures,
        readings stepped after a hold (``released_after_hold``: processed, no odometry of their own)."""
        self.step_times_s: deque[float] = deque(maxlen=STEP_TIME_WINDOW)
        self.epoch_ns: int | None = None
        self.last_stamp_ns: int | None = None
        """The stamp of the last IMU message received with one (ns; not reset: the console's rate)."""
        self._frame = FrameLatch(self.options.imu_frame_id)
        self.pending_pose: PendingPose | None = None
        self.deferred: set[str] = set()
        self._solutions = 0
        self.mounting = (TfMounting(self.options.base_link_frame) if self.options.mounting_source == "tf"
                         else None)
        """With ``mounting_source`` tf: the transform from /tf_static, awaited before the first step."""
        self._start_aiding()

    @property
    def frame_id(self) -> str | None:
        """The IMU messages' frame: configured, or latched (:mod:`sins_ukf_ros.imu_frame`)."""
        return self._frame.frame_id

    @property
    def config(self) -> EstimatorConfig:
        return self.estimator.config

    # --- per message -------------------------------------------------------------------
    def process(self, msg: Any, defer: bool | None = None, receive_s: float | None = None) -> ProcessResult:
        """One ``sensor_msgs/Imu``-like message: at most one filter step and one output (or, with
        ``defer``, default ``defer_output``, its snapshot); ``receive_s``: when it was received, on a
        monotonic clock (s), which tells the core a clock step from a gap (``Estimator.step``)."""
        c = self.config
        reading = cv.imu_reading_from_msg(msg, self.options.use_message_covariance, c.accel_noise_std_m_s2,
                                          c.gyro_noise_std_rad_s, self.options.use_imu_orientation)
        return self.process_reading(reading, defer, receive_s)

    def process_serialized(self, data: bytes, deserialize: Callable[[bytes], Any],
                           defer: bool | None = None, receive_s: float | None = None) -> ProcessResult:
        """As :meth:`process`, for a serialised Imu (CDR bytes, as a raw subscription or a bag gives
        it): read in place, or, if it is not little-endian CDR, through ``deserialize``; one that
        does not deserialise is refused as ``malformed``. ``defer`` overrides ``defer_output``."""
        c = self.config
        reading = cdr.imu_reading_from_cdr(data, self.options.use_message_covariance, c.accel_noise_std_m_s2,
                                          c.gyro_noise_std_rad_s, self.options.use_imu_orientation)
        if reading is not None:
            return self.process_reading(reading, defer, receive_s)
        try:
            msg = deserialize(data)
        except Exception:  # whatever the library raises for bytes that are not an Imu
            self.counters["received"] += 1
            return self._reject("malformed")
        return self.process(msg, defer, receive_s)

    def process_serialized_batch(self, messages: Sequence[bytes], deserialize: Callable[[bytes], Any],
                                 receive_s: float | None = None) -> list[ProcessResult]:
        """:meth:`process_serialized` of each message in turn (all received at ``receive_s``), the
        outputs made at the end from one batched solution (:meth:`outputs_of`): the same results,
        and for several messages the outputs at a fraction of the cost (a node behind its input
        catches up faster)."""
        results = [self.process_serialized(data, deserialize, True, receive_s) for data in messages]
        stepped = [result for result in results if result.snapshot is not None]
        for result, output in zip(stepped, self.outputs_of([r.snapshot for r in stepped]), strict=True):
            result.output, result.snapshot = output, None
        return results

    def process_reading(self, reading: cv.ImuReading, defer: bool | None = None,
                        receive_s: float | None = None) -> ProcessResult:
        """As :meth:`process`, for an already converted reading; ``defer`` overrides ``defer_output``,
        ``receive_s`` the reading's own. A reading the core holds as a suspected clock jump
        (``held``) is neither processed nor rejected until a later one decides (counted then)."""
        self.counters["received"] += 1
        if reading.stamp_ns == 0:
            return self._reject("zero_stamp")
        self.last_stamp_ns = reading.stamp_ns
        if reading.absent:
            return self._reject("absent_field")
        verdict = self._frame.admit(reading.frame_id)
        if verdict is Verdict.OTHER:
            return self._reject("frame_id_changed")
        if verdict is Verdict.RELATCHED:
            self._relatch()
        if self.mounting is not None and self.mounting.resolved is None and not self._take_mounting():
            self.counters["waiting_for_mounting"] += 1
            return ProcessResult("waiting_for_mounting")
        if self.epoch_ns is None:
            self.epoch_ns = reading.stamp_ns
        t = (reading.stamp_ns - self.epoch_ns) * 1e-9
        start = self._clock()
        if self.pending_pose is not None and not self.estimator.initialised:
            result = self._initialise_from_pose(t, reading)
        else:
            arrival_s = reading.receive_s if receive_s is None else receive_s
            result = self.estimator.step(t, reading.accel_b, reading.gyro_b, reading.r, arrival_s=arrival_s)
        if result.accepted:
            self.process_imu_inputs(reading)
        step_time = self._clock() - start
        self.step_times_s.append(step_time)
        self.counters["processed"] += result.released
        self.counters["released_after_hold"] += result.released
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

    def catch_up(self, messages: int, counted: int | None = None) -> int:
        """A late aiding message's catch-up in progress (``sins_ukf_core.late``) advanced by its
        budget for ``messages`` IMU messages just processed, of which at most ``counted`` (None:
        all) count (``late_catch_up_steps`` each: the node's cap after a stall); the node runs it
        once their odometry is published, so that no output waits for a re-run. The budget is
        always more than ``messages``: the live filter queues a step for the re-run with each, so a
        smaller one (``late_catch_up_steps`` 1, or 2-4 under the cap) never caught up. Returns the
        steps run."""
        counted = messages if counted is None else min(messages, counted)
        return self.estimator.catch_up(max(self.estimator.catch_up_steps * counted, messages + 1))

    def _take_mounting(self) -> bool:
        """With ``mounting_source`` tf: the mounting from ``base_link_frame -> frame_id`` once the
        static transforms connect them, checked as the two parameters are (a lever arm beyond their
        range is refused, the reason kept for the console) and applied at once: no step has run yet,
        so there is no state it would have to wait for a reset to change. False while it is not known."""
        assert self.mounting is not None
        found = self.mounting.lookup(self.frame_id or "")
        if found is None:
            return False
        check = self.check_changes({"imu_rotation_rpy_deg": found[0], "imu_lever_arm_m": found[1]})
        if not check.ok or check.config is None:
            self.mounting.refused = check.reason
            return False
        self.estimator.configure(check.config)
        self.mounting.resolved = found
        return True

    def _reject(self, reason: str) -> ProcessResult:
        self.counters[reason] += 1
        return ProcessResult("rejected", reason)

    def output_of(self, snapshot: Snapshot) -> Output | None:
        """The output of a deferred :class:`Snapshot` (from this runner or another with the same
        configuration): counted as published (or as a non-finite output) here."""
        e = self.estimator
        return self._output(e.solution_of(snapshot.t, snapshot.x, snapshot.p), snapshot.stamp_ns)

    def outputs_of(self, snapshots: Sequence[Snapshot]) -> list[Output | None]:
        """:meth:`output_of` of many snapshots at once: the ENU odometry of all of them from one
        batched solution (vectorised, the same numbers); any that fails a check, and the ECEF
        odometry and NavSatFix when asked for, go through :meth:`output_of` itself."""
        if not self._batchable(snapshots):
            return [self.output_of(snapshot) for snapshot in snapshots]
        outputs: list[Output | None] = []
        batch = cv.odometry_fields_batch(self._solutions_of(snapshots))
        for snapshot, fields in zip(snapshots, batch, strict=True):
            if fields is None:
                outputs.append(self.output_of(snapshot))
                continue
            self.counters["published"] += 1
            outputs.append(Output(*cv.nanoseconds_to_stamp(snapshot.stamp_ns), fields))
        return outputs

    def odometry_table_of(self, snapshots: Sequence[Snapshot]) -> np.ndarray | None:
        """The ENU odometry of ``snapshots`` as one table (:func:`~.odometry_table.odometry_table`,
        the numbers of :meth:`outputs_of`), counted as published; None where :meth:`outputs_of`
        would not batch every one (one snapshot, ECEF odometry or NavSatFix, a row failing a check)."""
        if not self._batchable(snapshots):
            return None
        table, ok = odometry_table(self._solutions_of(snapshots))
        if not ok.all():
            return None
        self.counters["published"] += len(snapshots)
        return table

    def _batchable(self, snapshots: Sequence[Snapshot]) -> bool:
        options = self.options
        return len(snapshots) >= 2 and not (options.publish_ecef_odometry or options.publish_navsatfix)

    def _solutions_of(self, snapshots: Sequence[Snapshot]) -> NavSolution:
        xs, ps = np.array([s.x for s in snapshots]), np.array([s.p for s in snapshots])
        return self.estimator.solution_of(0.0, xs, ps)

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

    # --- parameters ---------------------------------------------------------------------
    def check_changes(self, changes: Mapping[str, Any]) -> ParameterCheck:
        """Validate parameter changes (estimator fields and node options) without applying them.

        Every estimator field may be set: one marked ``runtime`` takes effect at once, the others
        are accepted and take effect at the next reset (the reason says so). Node options and
        estimator fields (``imu_profile``) marked ``startup`` are read-only; unknown names are
        refused. Each change is checked once, by its specification, where the new parameter sets are
        built."""
        changes = current_names(changes, (EstimatorConfig,))  # an old name, taken as the new one
        config_specs, option_specs = EstimatorConfig.specs(), NodeOptions.specs()
        config_changes = {n: v for n, v in changes.items() if n in config_specs}
        option_changes = {n: v for n, v in changes.items() if n in option_specs}
        for name in changes:
            spec = option_specs.get(name) or config_specs.get(name)
            if spec is not None and spec.when == "startup":  # imu_profile: its noises were declared from it
                return ParameterCheck(False, f"{name}: read-only (set it at start-up)")
            if name not in config_specs and name not in option_specs:
                return ParameterCheck(False, f"{name}: not a parameter that can change at run time")
        try:
            new_config = self.config.replace(**config_changes)
            new_options = self.options.replace(**option_changes)
            inputs.calibrations(self.input_instances(), new_config.imu_role)  # states an instance owns
        except ConfigError as error:
            return ParameterCheck(False, str(error) + self._formulation_hint(config_changes))
        deferred = tuple(sorted(n for n in config_changes if config_specs[n].when != "runtime"
                                and getattr(new_config, n) != getattr(self.config, n)))
        reason = "applied"
        if deferred:
            reason = (f"accepted; {', '.join(deferred)} take(s) effect at the next reset "
                      f"(call the reset service)")
        return ParameterCheck(True, reason, new_config, deferred, new_options)

    def _formulation_hint(self, changes: Mapping[str, Any]) -> str:
        """What to do when a change of ``imu_role`` or ``filter_states`` alone was refused because the
        other no longer matches it (a count belongs to one formulation, ``EstimatorConfig.validate``):
        ``ros2 param set`` sends one parameter per request, and either of the two alone is then
        refused, so moving to the other formulation takes one request with both. Empty otherwise."""
        if len(FORMULATION_PARAMETERS & changes.keys()) != 1:
            return ""
        role = changes.get("imu_role", self.config.imu_role)
        states = changes.get("filter_states", self.config.filter_states)
        # Compared with ==, never hashed: a refused value may be of any type (a list).
        if role not in IMU_ROLES or states not in STATE_SIZES or states in STATES_BY_IMU_ROLE[role]:
            return ""  # refused for another reason
        return ("; imu_role and filter_states change together: set both in one request to the node's "
                "set_parameters_atomically service (ros2 param set sends one at a time), then call reset")

    def apply_changes(self, check: ParameterCheck) -> None:
        """Apply a successful :meth:`check_changes`."""
        if not check.ok or check.config is None or check.options is None:
            raise ValueError("apply_changes: the check failed")
        self.estimator.configure(check.config)
        self.deferred.update(check.deferred)
        self.options = check.options

    # --- reset -------------------------------------------------------------------------
    def reset(self) -> str:
        """Forget the state and re-initialise at the next message from the parameters
        (structural changes take effect now); keeps the counters. Returns a description."""
        self.pending_pose = None
        applied = self._reset_estimator()
        self.epoch_ns = None
        self._frame = FrameLatch(self.options.imu_frame_id)
        self._solutions = 0
        self._reset_aiding()
        c = self.config
        return (f"reset: {c.filter_states} states, imu_role {c.imu_role}, origin "
                f"{c.initial_latitude_deg:.7f} deg, {c.initial_longitude_deg:.7f} deg, "
                f"{c.initial_height_m:.3f} m; initialises at the next IMU message ({c.init_mode}){applied}")

    def _relatch(self) -> None:
        """The first messages' frame was a stray's (:mod:`sins_ukf_ros.imu_frame`): the filter
        started again from this message, in the frame now latched, as :meth:`reset` starts it
        (counted ``resets`` too; the structural changes waiting for a reset applied), but the latch
        and a pose set to start from are kept, and the mounting is looked up again for this frame."""
        self.counters["imu_frame_relatched"] += 1
        pose, frame = self.pending_pose, self._frame
        self.reset()
        self.pending_pose, self._frame = pose, frame
        if self.mounting is not None:
            self.mounting.resolved = self.mounting.refused = None

    def _reset_estimator(self) -> str:
        """``Estimator.reset``, which applies the structural changes that waited for it (``reset`` and
        ``set_pose`` both re-initialise through it): they are no longer pending. Counted; returns
        ``"; applied <names>"``, or the empty string if none waited."""
        applied = sorted(self.deferred)
        self.deferred.clear()
        self.estimator.reset()
        self.counters["resets"] += 1
        return f"; applied {', '.join(applied)}" if applied else ""

    # --- diagnostics --------------------------------------------------------------------
    def rejection_counts(self) -> dict[str, int]:
        """Messages refused so far, by reason (every known reason, zeros included)."""
        core = self.estimator.counters
        return {reason: int(self.counters[reason] + core[reason]) for reason in ALL_REJECTION_REASONS}

    def event_counts(self) -> dict[str, int]:
        """The core's events, and the runner's own (:data:`RUNNER_EVENTS`)."""
        core = self.estimator.counters
        return {event: int(core[event]) for event in EVENTS} | {
            event: self.counters[event] for event in RUNNER_EVENTS}

    def median_step_time_s(self) -> float:
        return statistics.median(self.step_times_s) if self.step_times_s else 0.0
