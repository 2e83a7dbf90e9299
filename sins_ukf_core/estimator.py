"""``Estimator``: the one API the study, the ROS nodes and the bag tools use.

It owns a model of :mod:`~sins_ukf_core.mechanization` and a
:class:`~sins_ukf_core.ukf.SigmaPointFilter`, turns time-stamped IMU readings into
filter steps (``dt`` from the stamps, sub-steps across gaps, re-initialisation across
long ones; a stamp off the timeline held as a suspected clock jump, :mod:`.clock`), refuses
bad input with a counted reason while leaving the state untouched, and reports the solution
(:class:`~sins_ukf_core.solution.NavSolution`) in ECEF, in a local ENU frame anchored at the
start point (REP 103/105 ``odom``-style world frame) and as geodetic coordinates, each with its
covariance.

Readings are the IMU's, in body axes: ``accel_b`` specific force in m/s^2 (gravity
included, REP 145), ``gyro_b`` angular rate relative to inertial space in rad/s.
Everything broadcasts over an optional leading batch shape (the study runs many
independent filters as one array); a rejection then applies to the whole batch.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

from . import compiled
from . import quaternion as quat
from .calibration import Calibration, calibrations_of, estimates, with_gauss_markov
from .clock import ClockWatch, Held
from .config import EstimatorConfig
from .constants import DEG
from .gate import Gate
from .health import CovarianceCeilings
from .initialisation import Initialisation
from .late import LateMeasurements
from .measurements import AidingSensors, Observation, Role
from .measurements.heading import yaw_enu
from .measurements.schedule import SelfAiding
from .mechanization import ProcessNoise, make_model
from .results import Counting, FuseResult, StepResult, StepRun
from .solution import NavSolution
from .startup import Startup
from .timeline import Timeline
from .ukf import SigmaPointFilter
from .validation import (
    IMU_STD_CEILING,
    IMU_STD_FLOOR,
    Checked,
    check_covariance,
    checked_observation,
    largest_magnitude,
)
from .world import WorldFrame

REJECTION_REASONS = ("non_finite", "stale_stamp", "duplicate_stamp", "bad_covariance", "numerical",
                     "clock_jump")
"""Reasons a reading is refused (state and stamp untouched; ``clock_jump``: :mod:`.clock`)."""
EVENTS = ("saturated", "sub_stepped", "reinitialised", "clamped", "clock_rebased", "missed_readings",
          "levelled_in_motion", "levelling_restarted", "levelling_refused")
"""Things that happen to accepted readings and are counted too (``clamped``: :mod:`.validation`;
``clock_rebased``, ``missed_readings``: :mod:`.clock`; the levelling window's: :mod:`.levelling`)."""
_UPDATED, _PREDICTED = StepResult("updated"), StepResult("predicted")
"""The two results of an accepted step (frozen: one of each serves every step)."""
_FIRST_RUN, _OVERFLOWED, _ADVANCED = Counting(), StepRun(False), StepRun(True)
"""A reading's first run (counts everything); a step that overflowed; one with no outcome to report."""

class Estimator(Initialisation, ClockWatch, LateMeasurements):
    """Quaternion sigma-point INS filter, with the IMU readings as the mechanization's input or as
    the filter's measurements (``imu_role``, :mod:`sins_ukf_core.mechanization`).

    ``config`` is an :class:`EstimatorConfig`; ``batch_shape`` the leading shape of a
    batch of independent filters (``()`` for one); ``calibration`` calibration states beyond those
    the config turns on (:mod:`.calibration`: an input instance's own, a barometer's bias), after them
    in the layout.
    """

    def __init__(self, config: EstimatorConfig | None = None, batch_shape: tuple[int, ...] = (),
                 calibration: tuple[Calibration, ...] = ()) -> None:
        self.batch_shape = tuple(batch_shape)
        self.input_calibration = tuple(calibration)
        self.counters: Counter[str] = Counter()
        self.gate = Gate(self.batch_shape)
        # Per sensor: ``received`` and each of ``AIDING_REFUSALS`` and ``AIDING_OUTCOMES``; the last
        # innovation's normalised size.
        self.aiding_counters = self.gate.counters
        self.last_innovation = self.gate.last_innovation
        self.configure(config or EstimatorConfig())
        self.reset()

    # --- configuration -----------------------------------------------------------------
    def configure(self, config: EstimatorConfig) -> None:
        """Apply a config (valid: an ``EstimatorConfig`` is checked when it is built, so a change
        is checked once, where it is made). Structural changes (states, attitude, integrator,
        UKF weights, initialisation) take effect at the next :meth:`reset`; noise, ranges and
        timing at once."""
        self.config = config
        noise = ProcessNoise(
            velocity_m_s_per_sqrt_s=config.velocity_random_walk_m_s_per_sqrt_s,
            attitude_rad_per_sqrt_s=config.attitude_random_walk_rad_per_sqrt_s,
            specific_force_m_s2_per_sqrt_s=config.specific_force_random_walk_m_s2_per_sqrt_s,
            angular_rate_rad_s_per_sqrt_s=config.angular_rate_random_walk_rad_s_per_sqrt_s,
            scale_factor_per_sqrt_s=config.scale_factor_random_walk_per_sqrt_s,
            accel_bias_m_s2_per_sqrt_s=config.accel_bias_random_walk_m_s2_per_sqrt_s,
            gyro_bias_rad_s_per_sqrt_s=config.gyro_bias_random_walk_rad_s_per_sqrt_s,
        )
        structure = (config.imu_role, config.filter_states, config.attitude, config.integrator,
                     config.sensor_errors_from_imu, config.step_backend, config.imu_output,
                     calibrations_of(config) + self.input_calibration)
        role, states, attitude, integrator, from_imu, _, output, calibration = structure
        model = make_model(role, states, attitude, integrator, noise, sensor_errors_from_imu=from_imu,
                           imu_output=output, calibration=calibration)
        if getattr(self, "model", None) is None or structure != self._structure:
            self._pending_model = model
        else:
            self._pending_model = None
            self.model = model
            self._bind_step()
        self._structure_next = structure
        self._set_ceilings()
        self._ranges = np.array([config.accel_range_m_s2] * 3 + [config.gyro_range_rad_s] * 3)
        self._smallest_range = min(config.accel_range_m_s2, config.gyro_range_rad_s)
        self._r_default = np.diag([config.accel_noise_std_m_s2**2] * 3 + [config.gyro_noise_std_rad_s**2] * 3)
        rotation = np.asarray(config.imu_rotation_rpy_deg) * DEG
        # Readings to base_link axes: f_b = C_bi f_i (None for the identity, the common case).
        self._c_bi = None if not rotation.any() else quat.to_dcm(quat.from_rpy(*rotation))
        lever = np.array(config.imu_lever_arm_m, dtype=float)
        # The IMU's point from base_link's origin (None: the same point): the state is the IMU's,
        # every output base_link's (:mod:`.solution`).
        self.imu_lever_arm_b = lever if lever.any() else None
        self.aiding = AidingSensors(config, self.gate.counters,
                                    lambda t, window_s: self.timeline.mean_gyro(t, window_s))
        self.gate.configure(config)
        if hasattr(self, "self_aiding"):  # a run-time change: the schedule's settings apply at once
            self.self_aiding = self.self_aiding.reconfigured(config, self.aiding)

    def reset(self) -> None:
        """Forget the state; the next readings initialise the filter as the config says."""
        if self._pending_model is not None:
            self.model = self._pending_model
            self._pending_model = None
        self._structure = self._structure_next
        self.filter = SigmaPointFilter(self.model.error_dim, self.model.retract, self.model.local,
                                       self.config.ukf_alpha, self.config.ukf_beta, self.config.ukf_kappa,
                                       project=self.model.project)
        self._bind_step()
        self._set_ceilings()
        self.x: np.ndarray | None = None
        self.p: np.ndarray | None = None
        self.t: float | None = None
        self._levelling: list[tuple[np.ndarray, np.ndarray]] = []
        self._restart_from: tuple[np.ndarray, np.ndarray, float] | None = None
        c = self.config
        self.set_origin(c.initial_latitude_deg * DEG, c.initial_longitude_deg * DEG, c.initial_height_m)
        self.startup = Startup.of(c, self.origin_r_e)
        self.timeline = Timeline()
        self._reset_clock()
        self.gate.reset()
        self.self_aiding = SelfAiding(c, self.batch_shape, self.aiding, self.gate)
        self._forget_late()

    def _set_ceilings(self) -> None:
        """The covariance ceilings of the model in use (:class:`~sins_ukf_core.health.CovarianceCeilings`),
        for the step and the gate's recovery."""
        if getattr(self, "model", None) is not None:
            self.ceilings = self.gate.ceilings = CovarianceCeilings(self.model, self.config)

    def _bind_step(self) -> None:
        """The model's step, compiled where the config and the install allow (:mod:`.compiled`)."""
        self._advance = self.model.advance_finite
        self._updates = self.filter  # the aiding's innovate and correct: the gate's (compiled.update)
        self.step_backend, self.step_backend_reason = "numpy", "step_backend: numpy"
        if self.config.step_backend == "auto":
            gap = compiled.coverage_gap(self.model)
            kernel = compiled.load() if gap is None else None
            if kernel is not None:
                self._advance = compiled.CompiledStep(self.model, self.filter, kernel).advance
                self._updates = compiled.CompiledUpdate(compiled.make_spec(self.model), self.filter,
                                                        kernel, compiled.models())
                self.step_backend, self.step_backend_reason = "compiled", "numba"
            else:
                self.step_backend_reason = gap or compiled.unavailable_reason()
        self._advance = with_gauss_markov(self._advance, self.model)  # the GNSS position error's decay

    def set_origin(self, lat_rad: float, lon_rad: float, h_m: float) -> None:
        """Anchor the ENU output frame (:attr:`world`; its parts as the filter reads them) at a point."""
        self.world = WorldFrame.at(lat_rad, lon_rad, h_m)
        w = self.world
        self.origin_lla, self.origin_r_e, self.c_en, self.q_en = w.origin_lla, w.origin_r_e, w.c_en, w.q_en

    @property
    def initialised(self) -> bool:
        return self.x is not None

    @property
    def covariance_repairs(self) -> int:
        return self.filter.repairs

    @property
    def imu_role(self) -> str:
        """The IMU's role in the model in use (a change of ``imu_role`` waits for :meth:`reset`)."""
        return self.model.imu_role

    @property
    def filter_states(self) -> int:
        """The state count of the model in use (``filter_states``; a change waits for :meth:`reset`)."""
        return self.model.states

    def calibration_estimates(self) -> list[tuple[str, np.ndarray, np.ndarray, str]]:
        """Each calibration state's ``(name, value, std, unit)`` now (:func:`.calibration.estimates`)."""
        return estimates(self.model, self.x, self.p)

    # --- the step ----------------------------------------------------------------------
    def step(self, t: float, accel_b: np.ndarray, gyro_b: np.ndarray,
             r: np.ndarray | None = None, *, arrival_s: float | None = None) -> StepResult:
        """Process one reading stamped ``t`` (s): accel (m/s^2) and gyro (rad/s), shape ``(B, 3)``,
        in the IMU's axes (turned into base_link's by ``imu_rotation_rpy_deg``).

        ``r`` optionally replaces the configured measurement-noise covariance ``(B, 6, 6)``
        for this reading (``[accel, gyro]`` order, m^2/s^4 and rad^2/s^2). Aiding measurements
        stamped inside the reading's interval are applied at their stamps on the way (the
        interval is split there), and the readings' own aiding (zero velocity, gravity, the
        vehicle constraint) at its end. ``arrival_s``: its receive time, s, monotonic (:mod:`.clock`).
        """
        accel_b = np.asarray(accel_b, dtype=float)
        gyro_b = np.asarray(gyro_b, dtype=float)
        y = np.concatenate((accel_b, gyro_b), axis=-1)
        magnitude = largest_magnitude(y)
        refusal, checked = self._refusal(t, magnitude, r)
        if refusal is not None:
            self._refused_on_timeline(t)
            return self._reject(refusal)
        if checked is not None:
            r = checked.covariance
            if checked.clamped:
                self.counters["clamped"] += 1
        # The stamp: on the timeline (ahead by up to clock_jump_s), or for :mod:`.clock` to decide.
        if self.t is not None and (self._held or not 0.0 < t - self.t <= self.config.clock_jump_s):
            # copies: held until the clock is decided, and a caller may refill its buffers meanwhile
            return self._off_timeline(Held(t, accel_b.copy(), gyro_b.copy(), y, magnitude, r, arrival_s))
        return self._step_on_timeline(t, accel_b, gyro_b, y, magnitude, r, arrival_s)

    def _step_on_timeline(self, t: float, accel_b: np.ndarray, gyro_b: np.ndarray, y: np.ndarray,
                          magnitude: float, r: np.ndarray | None, arrival_s: float | None) -> StepResult:
        self._on_timeline(t, arrival_s)
        # Saturation is the sensor's, per axis of the sensor: checked before the mounting rotation.
        clipped = magnitude >= self._smallest_range and bool(np.any(np.abs(y) >= self._ranges))
        saturated = clipped and self.config.saturation_policy != "inflate"  # predicted through
        if clipped:
            self.counters["saturated"] += 1
            if not saturated:
                r, y = self._inflated(y, r), np.clip(y, -self._ranges, self._ranges)
                accel_b, gyro_b = y[..., :3], y[..., 3:]
        if self._c_bi is not None:
            accel_b, gyro_b = self.base_link_axes(accel_b, gyro_b)
            y = np.concatenate((accel_b, gyro_b), axis=-1)
            if r is not None:
                turn = np.kron(np.eye(2), self._c_bi)
                r = turn @ r @ turn.T
        if self.x is not None and t - self.t > self.config.max_gap_s:
            # Keep what the restart needs; it happens at the first unsaturated reading.
            # Position leads both error coordinates: its covariance is the leading block.
            size = self.model.multiplicative_layout.error.r_e.stop
            self._restart_from = self.x, self.model.error_covariance(self.x, self.p, size=size), t - self.t
            self.x = self.p = None
        if self.x is None:
            # Waiting for the first fix (only ever before the first start), or starting.
            if self.startup.awaiting_fix:
                return StepResult("initialising")
            return self._start(t, accel_b, gyro_b, clipped)
        substeps = self._substeps(t - self.t)
        if substeps > 1:
            self.counters["sub_stepped"] += 1
        aids = self.timeline.due(t)
        waited = len(aids)
        if self.self_aiding.active and not saturated:
            aids = aids + self.self_aiding.observations(t, accel_b, gyro_b)
        if not self._run_step(t, y, self._r_default if r is None else r, not saturated, aids, _FIRST_RUN,
                              substeps).advanced:
            # Finite input overflowed somewhere: keep the last good state.
            self._refused_on_timeline(t)
            return self._reject("numerical")
        if waited:
            self.timeline.consume(waited)
            self._health_check()
        return _PREDICTED if saturated else _UPDATED

    def _inflated(self, y: np.ndarray, r: np.ndarray | None) -> np.ndarray:
        """``saturation_policy`` inflate: the reading's covariance (sensor axes), each clipped axis's
        variance raised by its range squared (a heel strike past a 63.6 m/s^2 accelerometer); its value
        the range (the caller's clip: a garbled 1e30 as it came left the position 1e259 m off)."""
        base = self._r_default if r is None else np.asarray(r, dtype=float)
        clipped = np.abs(y) >= self._ranges
        return base + (clipped * self._ranges**2)[..., None] * np.eye(6)

    def _substeps(self, dt: float) -> int:
        """Equal sub-steps of an interval of ``dt`` (s), none longer than ``max_step_s``."""
        return max(1, math.ceil(dt / self.config.max_step_s - 1e-9))

    def base_link_axes(self, accel: np.ndarray, gyro: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A reading ``(B, 3)`` in the IMU's axes turned into base_link's (``imu_rotation_rpy_deg``)."""
        if self._c_bi is None:
            return np.asarray(accel, dtype=float), np.asarray(gyro, dtype=float)
        return np.asarray(accel, dtype=float) @ self._c_bi.T, np.asarray(gyro, dtype=float) @ self._c_bi.T

    def base_link_yaw(self, q_n_imu: np.ndarray) -> float:
        """base_link's yaw (ENU, rad, REP 103) of an attitude of the IMU's axes in a local ENU frame
        (``q_n_imu``, Hamilton, scalar first: an AHRS's orientation): ``yaw(C_ni C_bi^T)``."""
        c_ni = quat.to_dcm(np.asarray(q_n_imu, dtype=float))
        return float(yaw_enu(c_ni if self._c_bi is None else c_ni @ self._c_bi.T))

    def _run_step(self, t: float, y: np.ndarray, r: np.ndarray, use_reading: bool, aids: list[Observation],
                  counting: Counting, substeps: int | None = None) -> StepRun:
        """Advance from the state at ``self.t`` to the reading ``y`` at ``t``, applying ``aids``
        (stamped in ``(self.t, t]``, in order) at their stamps on the way; kept in the history.
        ``counting``: whose outcomes to count (a re-run counts each late observation once, the first
        time: :mod:`.late`), and so which outcomes the result carries. ``substeps``: the whole
        interval's, where known. Not ``advanced`` (nothing changed) where finite input overflowed."""
        x, p, t_now, t_start = self.x, self.p, self.t, self.t
        gate_before, gravity_before = self.gate.state, self.model.cloud_gravity.saved
        y_given = y  # the history keeps the reading as it came (a replay begins the interval again)
        if use_reading:  # interval means: the interval's bound samples (the model's begin_interval)
            x, y = self.model.begin_interval(x, y)
        if not aids:
            # Most readings: the whole interval in one call, as _advance_part would make it.
            advanced = self._advance(self.filter, x, p, t - t_start, y, r, use_reading,
                                     substeps or self._substeps(t - t_start))
            if advanced is None:
                return _OVERFLOWED
            x, p = advanced
            t_now = t
        reached, late = None, []  # the last part advanced: (its start, its end, x, P there)
        gravity = self.model.cloud_gravity
        for obs in aids:
            x_at, p_at, linearised = x, p, gravity.saved
            if obs.t > t_now:
                advanced = self._advance_part(x, p, t_now, obs.t, t_start, t, y, r, use_reading)
                if advanced is None:
                    return _OVERFLOWED
                x_at, p_at = advanced
                reached = t_now, obs.t, x_at, p_at
            counted = counting.counts(obs)
            x_new, p_new, applied = self.gate.apply(self._updates, self.model, obs, x_at, p_at, counted)
            if counted and not counting.everything:
                late.append((obs, self.gate.last_outcome))
            if applied:
                # The interval is split only where an update is made: a refused one leaves the state
                # as if it had never come (in a batch, a filter that refused what others took is split),
                # gravity's linearisation included.
                x, p, t_now = x_new, p_new, obs.t
            else:
                gravity.restore(linearised)
        if t_now < t:
            if reached is not None and reached[:2] == (t_now, t):
                x, p = reached[2:]
            else:
                advanced = self._advance_part(x, p, t_now, t, t_start, t, y, r, use_reading)
                if advanced is None:
                    return _OVERFLOWED
                x, p = advanced
        # Kept for the GNSS velocity's mean rate too: the window behind a stamp history_s late.
        keep_s = self.config.history_s and self.config.history_s + self.config.gnss_velocity_rate_window_s
        self.timeline.record(t_start, self.x, self.p, t, y_given, r, use_reading, aids, gate_before,
                             gravity_before, keep_s)
        if counting.everything and self._catch_up is not None:
            self._follow_live()
        if use_reading:
            x = self.model.end_interval(x, y_given)
        self.x, self.p, self.t = x, self.ceilings.bound(p, counting.everything), float(t)
        return StepRun(True, tuple(late)) if late else _ADVANCED

    def _advance_part(self, x: np.ndarray, p: np.ndarray, t_from: float, t_to: float, t_start: float,
                      t_end: float, y: np.ndarray, r: np.ndarray,
                      use_reading: bool) -> tuple[np.ndarray, np.ndarray] | None:
        """``(x, P)`` from ``t_from`` to ``t_to``: the whole of the reading interval
        ``[t_start, t_end]`` of ``y`` (covariance ``r``), or a part of it split at a measurement.

        A part of the input formulation integrates to the reading interpolated at ``t_to`` (the
        integration takes the readings as linear across the interval), with ``r`` scaled by
        ``interval / part`` so the parts' reading noise sums to the whole interval's (``R T h``
        per part). A part of the measurement formulation before the reading's stamp predicts
        only: the reading is used once, at its stamp.
        """
        dt = t_to - t_from
        substeps = self._substeps(dt)
        final = t_to == t_end
        if t_from == t_start and final:
            return self._advance(self.filter, x, p, dt, y, r, use_reading, substeps)
        if self.model.imu_role == "measurement":
            return self._advance(self.filter, x, p, dt, y, r, use_reading and final, substeps)
        reading = self.model.layout.state.reading
        y_part = y if final else x[..., reading] + (y - x[..., reading]) * (dt / (t_end - t_from))
        advanced = self._advance(self.filter, x, p, dt, y_part, r * ((t_end - t_start) / dt), use_reading,
                                 substeps)
        if advanced is not None and use_reading:
            x, p = advanced
            x = x.copy()
            x[..., self.model.layout.state.reading_variance] = np.diagonal(r, 0, -2, -1)
            advanced = x, p
        return advanced

    # --- aiding ------------------------------------------------------------------------
    def fuse(self, obs: Observation) -> FuseResult:
        """Apply an aiding measurement (:mod:`sins_ukf_core.measurements`; ``self.aiding`` builds
        them from the configuration) at its own stamp.

        At the newest reading's stamp: at once. Ahead of it: kept until a reading passes it, then
        applied inside that reading's interval (pending). Behind it by up to ``history_s``: the
        state kept before the reading whose interval holds the stamp is restored and the readings
        since are run again with the measurement in its place (applied late), which gives what
        in-order arrival would have. Every update is gated (``gating_probability``) and a refused
        one leaves the state exactly as it was. Stamps far off the timeline: :mod:`.clock`.
        """
        counts = self.aiding_counters[obs.key]
        counts["received"] += 1
        if Role.ABSOLUTE in obs.role:
            self.self_aiding.absolute_aiding()
        obs, refusal, clamped = checked_observation(obs, self.batch_shape, self.config.covariance_policy)
        if clamped:
            counts["clamped"] += 1
        if refusal is None and self.x is None:
            refusal = "not_initialised"
            datum = self.startup.first_fix(obs)
            if datum is not None:
                self.set_origin(*datum)
        obs, refusal = self._source_time(obs, refusal)
        wait_s = max(self.config.history_s, self.config.max_gap_s)
        if refusal is None and obs.t > self.t and obs.t - self.t > wait_s:
            refusal = "too_new"
        if refusal is None and obs.t < self.t and not self.timeline.covers(obs.t, self.t,
                                                                         self.config.history_s):
            refusal = "too_old"
        if refusal is not None:
            counts[refusal] += 1
            return FuseResult("rejected", refusal)
        alignment = self.startup.alignment(obs, self.t, self.config)
        if alignment == "course":
            return self._fuse_aligning(obs)
        if alignment == "yaw":
            return self._align_to(obs)
        return self._fuse_checked(obs)

    def _fuse_checked(self, obs: Observation) -> FuseResult:
        """:meth:`fuse` of an observation that passed its refusals: at once, pending, or late."""
        counts = self.aiding_counters[obs.key]
        if obs.t > self.t:
            self.timeline.wait(obs)
            counts["pending"] += 1
            return FuseResult("pending")
        if obs.t == self.t:
            self.x, self.p, _ = self.gate.apply(self._updates, self.model, obs, self.x, self.p, counting=True)
            self._applied_now(obs)
            outcome = self.gate.last_outcome
        elif self.catch_up_steps > 0:
            return self._catch_up_with(obs)
        else:
            # Its own outcome: the replay has applied later observations since.
            outcome = self._replay(obs)
            if outcome is None:
                counts["numerical"] += 1
                return FuseResult("rejected", "numerical")
            if outcome.status in ("applied", "recovered"):
                counts["applied_late"] += 1
        if outcome.status in ("applied", "recovered"):
            self._health_check()
        return outcome

    def _refusal(self, t: float, magnitude: float, r: np.ndarray | None) -> tuple[str | None, Checked | None]:
        """Why a reading is refused for itself (``non_finite``, ``bad_covariance``; the stamp next), or
        None, and the verdict on its own covariance (:mod:`.validation`: the covariance to use), None
        where it has none.

        ``magnitude`` is the largest absolute reading (NaN or inf if any is), ``r`` its own
        measurement-noise covariance if it has one (array-like, read only once the reading is
        known finite).
        """
        if not (math.isfinite(t) and math.isfinite(magnitude)):
            return "non_finite", None
        if r is None:
            return None, None
        # A copy: the history keeps the covariance for replays, and a caller may refill its buffer.
        r = np.array(r, dtype=float)
        if r.shape[-2:] != (6, 6):
            return "bad_covariance", None
        checked = check_covariance(r, IMU_STD_FLOOR, IMU_STD_CEILING, self.config.covariance_policy)
        return checked.refusal, checked

    def _reject(self, reason: str) -> StepResult:
        self.counters[reason] += 1
        return StepResult("rejected", reason)

    # --- the solution ------------------------------------------------------------------
    def solution(self) -> NavSolution:
        """The current solution; raises ``RuntimeError`` before initialisation."""
        if self.x is None:
            raise RuntimeError("the estimator is not initialised yet")
        return self.solution_of(self.t, self.x, self.p)

    def solution_of(self, t: float, x: np.ndarray, p: np.ndarray) -> NavSolution:
        """The solution of a state ``x`` and covariance ``p`` of this estimator's model (one it had
        at ``t``, kept by a caller), in its frames and at base_link's origin."""
        return NavSolution(t, x, self.model, p, self.origin_r_e, self.c_en, self.q_en, self.imu_lever_arm_b)
