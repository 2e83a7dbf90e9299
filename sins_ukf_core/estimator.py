"""``Estimator``: the one API the study, the ROS nodes and the bag tools use.

It owns a model of :mod:`~sins_ukf_core.mechanization` and a
:class:`~sins_ukf_core.ukf.SigmaPointFilter`, turns time-stamped IMU readings into
filter steps (``dt`` from the stamps, sub-steps across gaps, re-initialisation across
long ones), refuses bad input with a counted reason while leaving the state untouched,
and reports the solution (:class:`~sins_ukf_core.solution.NavSolution`) in ECEF, in a local
ENU frame anchored at the start point (REP 103/105 ``odom``-style world frame) and as
geodetic coordinates, each with its covariance.

Readings are the IMU's, in body axes: ``accel_b`` specific force in m/s^2 (gravity
included, REP 145), ``gyro_b`` angular rate relative to inertial space in rad/s.
Everything broadcasts over an optional leading batch shape (the study runs many
independent filters as one array); a rejection then applies to the whole batch.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from . import compiled, earth
from . import quaternion as quat
from .config import MIN_ACCEL_NOISE_STD_M_S2, MIN_GYRO_NOISE_STD_RAD_S, EstimatorConfig
from .constants import DEG
from .mechanization import ProcessNoise, make_model
from .solution import NavSolution
from .ukf import SigmaPointFilter

REJECTION_REASONS = ("non_finite", "stale_stamp", "duplicate_stamp", "bad_covariance", "numerical")
"""Reasons a reading is refused (state and stamp untouched)."""
EVENTS = ("saturated", "sub_stepped", "reinitialised")
"""Things that happen to accepted readings and are counted too."""
_MIN_MEASUREMENT_VARIANCE = np.array([MIN_ACCEL_NOISE_STD_M_S2**2] * 3 + [MIN_GYRO_NOISE_STD_RAD_S**2] * 3)
"""A reading's own covariance below these (``[accel, gyro]``) is refused as ``bad_covariance``."""


@dataclass(frozen=True)
class StepResult:
    """What ``Estimator.step`` did with a reading.

    ``status``: ``updated`` (the reading used in full: integrated by the input formulation,
    predicted and corrected by the measurement one), ``predicted`` (saturated reading: the last
    good reading held, or prediction only), ``initialising`` (static levelling is collecting),
    ``initialised``,
    ``reinitialised`` (after a gap longer than ``max_gap_s``) or ``rejected`` (``reason``
    in ``REJECTION_REASONS``; nothing changed).
    """

    status: str
    reason: str | None = None

    @property
    def accepted(self) -> bool:
        return self.status != "rejected"

    @property
    def has_solution(self) -> bool:
        return self.status not in ("rejected", "initialising")


_UPDATED, _PREDICTED = StepResult("updated"), StepResult("predicted")
"""The two results of an accepted step (frozen: one of each serves every step)."""


class Estimator:
    """Quaternion sigma-point INS filter, with the IMU readings as the mechanization's input or as
    the filter's measurements (``imu_role``, :mod:`sins_ukf_core.mechanization`).

    ``config`` is an :class:`EstimatorConfig`; ``batch_shape`` the leading shape of a
    batch of independent filters (``()`` for one).
    """

    def __init__(self, config: EstimatorConfig | None = None, batch_shape: tuple[int, ...] = ()) -> None:
        self.batch_shape = tuple(batch_shape)
        self.counters: Counter[str] = Counter()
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
        structure = (config.imu_role, config.states, config.attitude, config.integrator,
                     config.sensor_errors_from_imu, config.step_backend)
        role, states, attitude, integrator, from_imu, _ = structure
        model = make_model(role, states, attitude, integrator, noise, sensor_errors_from_imu=from_imu)
        if getattr(self, "model", None) is None or structure != self._structure:
            self._pending_model = model
        else:
            self._pending_model = None
            self.model = model
            self._bind_step()
        self._structure_next = structure
        self._ranges = np.array([config.accel_range_m_s2] * 3 + [config.gyro_range_rad_s] * 3)
        self._smallest_range = min(config.accel_range_m_s2, config.gyro_range_rad_s)
        self._r_default = np.diag([config.accel_noise_std_m_s2**2] * 3 + [config.gyro_noise_std_rad_s**2] * 3)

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
        self.x: np.ndarray | None = None
        self.p: np.ndarray | None = None
        self.t: float | None = None
        self._levelling: list[tuple[np.ndarray, np.ndarray]] = []
        self._restart_from: tuple[np.ndarray, np.ndarray] | None = None
        c = self.config
        self.set_origin(c.initial_latitude_deg * DEG, c.initial_longitude_deg * DEG, c.initial_height_m)
        self._start_r_e = self.origin_r_e

    def _bind_step(self) -> None:
        """The model's step, compiled where the config and the install allow (:mod:`.compiled`)."""
        self._advance = self.model.advance_finite
        self.step_backend, self.step_backend_reason = "numpy", "step_backend: numpy"
        if self.config.step_backend == "auto":
            gap = compiled.coverage_gap(self.model)
            kernel = compiled.load() if gap is None else None
            if kernel is not None:
                self._advance = compiled.CompiledStep(self.model, self.filter, kernel).advance
                self.step_backend, self.step_backend_reason = "compiled", "numba"
            else:
                self.step_backend_reason = gap or compiled.unavailable_reason()

    def set_origin(self, lat_rad: float, lon_rad: float, h_m: float) -> None:
        """Anchor the ENU output frame at a geodetic point."""
        self.origin_lla = np.array([lat_rad, lon_rad, h_m], dtype=float)
        self.origin_r_e = earth.geodetic_to_ecef(lat_rad, lon_rad, h_m)
        self.c_en = earth.dcm_ecef_from_enu(lat_rad, lon_rad)
        self.q_en = quat.from_dcm(self.c_en)

    @property
    def initialised(self) -> bool:
        return self.x is not None

    @property
    def covariance_repairs(self) -> int:
        return self.filter.repairs

    # --- initialisation ----------------------------------------------------------------
    def initialize(self, t: float, r_e: np.ndarray, v_e: np.ndarray, q_eb: np.ndarray, f_b: np.ndarray,
                   w_ib_b: np.ndarray, sensor_errors: np.ndarray | None = None,
                   std_error: np.ndarray | None = None, covariance: np.ndarray | None = None) -> None:
        """Start the filter from an explicit state (arrays broadcast to the batch shape).

        ``f_b``, ``w_ib_b``: the specific force and rate at ``t`` (the readings, for the input
        formulation: they start its first interval). ``sensor_errors``: ``[s_a, s_g, b_a, b_g]``
        (or ``[b_a, b_g]`` for 15 states), zeros by default. ``std_error``: stds ``(m,)`` in the
        multiplicative error coordinates (``[dr_e, dv_e, dtheta_b, df_b, dw_ib_b, ...]``, the
        layout's); by default from the config (``initial_*_std``) and the measurement noise.
        ``covariance``: a full ``(..., m, m)`` covariance in those coordinates instead.
        """
        layout = self.model.layout
        blocks = {"r_e": r_e, "v_e": v_e, "q_eb": quat.normalize(q_eb)}
        if "reading" in layout:
            blocks["reading"] = np.concatenate(np.broadcast_arrays(f_b, w_ib_b), axis=-1)
            blocks["reading_variance"] = np.diagonal(self._r_default)
        else:
            blocks["f_b"], blocks["w_ib_b"] = f_b, w_ib_b
        if sensor_errors is not None and "sensor_errors" in layout:
            blocks["sensor_errors"] = sensor_errors
        x = np.zeros(self.batch_shape + (layout.state_dim,))
        for name, value in blocks.items():
            x[..., layout.state[name]] = value
        if covariance is None:
            std = self.default_std() if std_error is None else np.asarray(std_error, dtype=float)
            covariance = np.diag(std**2)
        self.x = x
        self.p = self.model.filter_covariance(x, covariance)
        self.t = float(t)
        self._levelling = []
        self._restart_from = None

    def default_std(self) -> np.ndarray:
        """Initial stds ``(m,)`` in the multiplicative error coordinates, from the config."""
        c = self.config
        per_axis = {
            "r_e": c.initial_position_std_m, "v_e": c.initial_velocity_std_m_s,
            "q_eb": [a * DEG for a in c.initial_attitude_std_deg],
            "f_b": c.accel_noise_std_m_s2, "w_ib_b": c.gyro_noise_std_rad_s,
            "s_a": c.initial_scale_factor_std, "s_g": c.initial_scale_factor_std,
            "b_a": c.initial_accel_bias_std_m_s2, "b_g": c.initial_gyro_bias_std_rad_s,
        }
        layout = self.model.multiplicative_layout
        std = np.empty(layout.error_dim)
        for block in layout.blocks:
            if not block.carried:
                std[layout.error[block.name]] = per_axis[block.name]
        return std

    def _initialize_from_readings(self, t: float, r_e: np.ndarray, accel_b: np.ndarray,
                                  gyro_b: np.ndarray, v_n: np.ndarray, rpy: np.ndarray) -> None:
        q_eb = quat.multiply(self.q_en, quat.from_rpy(rpy[..., 0], rpy[..., 1], rpy[..., 2]))
        self.initialize(t, r_e, self.c_en @ v_n if v_n.ndim == 1 else v_n @ self.c_en.T, q_eb,
                        accel_b, gyro_b)

    def _initialize_from_config(self, t: float, r_e: np.ndarray, accel_b: np.ndarray,
                                gyro_b: np.ndarray) -> None:
        c = self.config
        self._initialize_from_readings(t, r_e, accel_b, gyro_b, np.asarray(c.initial_velocity_enu_m_s),
                                       np.asarray(c.initial_rpy_deg) * DEG)

    def _level(self, t: float, r_e: np.ndarray) -> None:
        """Static levelling: roll and pitch from the mean specific force, yaw from the config.

        The Earth rate (15 deg/h) is far below a MEMS gyro's bias, so no gyrocompassing:
        yaw must come from outside. With a gyro-bias state (28 states) the mean gyro reading
        less the Earth rate in body axes starts it.
        """
        samples = len(self._levelling)
        accel = np.mean([a for a, _ in self._levelling], axis=0)
        gyro = np.mean([g for _, g in self._levelling], axis=0)
        roll = np.arctan2(accel[..., 1], accel[..., 2])
        pitch = np.arctan2(-accel[..., 0], np.hypot(accel[..., 1], accel[..., 2]))
        yaw = np.broadcast_to(self.config.initial_rpy_deg[2] * DEG, roll.shape)
        rpy = np.stack((roll, pitch, yaw), axis=-1)
        self._initialize_from_readings(t, r_e, accel, gyro, np.zeros(3), rpy)
        state, error = self.model.layout.state, self.model.layout.error
        if "b_g" in state:
            earth_rate_b = quat.rotate(quat.conjugate(self.x[..., state.q_eb]), earth.OMEGA_IE_E)
            self.x[..., state.b_g] = gyro - earth_rate_b
            if "w_ib_b" in state:
                self.x[..., state.w_ib_b] = earth_rate_b
            # The window averages the white noise down and the bias drifts little across it.
            c = self.config
            window_s = t - self._levelling_start_s
            variance = (c.gyro_noise_std_rad_s**2 / samples
                        + c.gyro_bias_random_walk_rad_s_per_sqrt_s**2 * window_s)
            self.p[..., error.b_g, :] = 0.0
            self.p[..., :, error.b_g] = 0.0
            self.p[..., error.b_g, error.b_g] = variance * np.eye(3)

    # --- the step ----------------------------------------------------------------------
    def step(self, t: float, accel_b: np.ndarray, gyro_b: np.ndarray,
             r: np.ndarray | None = None) -> StepResult:
        """Process one reading stamped ``t`` (s): accel (m/s^2) and gyro (rad/s), shape ``(B, 3)``.

        ``r`` optionally replaces the configured measurement-noise covariance ``(B, 6, 6)``
        for this reading (``[accel, gyro]`` order, m^2/s^4 and rad^2/s^2).
        """
        accel_b = np.asarray(accel_b, dtype=float)
        gyro_b = np.asarray(gyro_b, dtype=float)
        y = np.concatenate((accel_b, gyro_b), axis=-1)
        # The largest |reading|, NaN if any is NaN (both reductions are then NaN): two reductions
        # cost half of np.abs(y).max(), which makes a copy first.
        magnitude = max(y.max(), -y.min())
        refusal = self._refusal(t, magnitude, r)
        if refusal is not None:
            return self._reject(refusal)
        r = None if r is None else np.asarray(r, dtype=float)
        saturated = magnitude >= self._smallest_range and bool(np.any(np.abs(y) >= self._ranges))
        if self.x is not None and t - self.t > self.config.max_gap_s:
            # Keep what the restart needs; it happens at the first unsaturated reading.
            # Position leads both error coordinates: its covariance is the leading block.
            position_size = self.model.multiplicative_layout.error.r_e.stop
            self._restart_from = self.x, self.model.error_covariance(self.x, self.p, size=position_size)
            self.x = self.p = None
        if self.x is None:
            return self._start(t, accel_b, gyro_b, saturated)
        dt = t - self.t
        substeps = max(1, math.ceil(dt / self.config.max_step_s - 1e-9))
        if substeps > 1:
            self.counters["sub_stepped"] += 1
        if saturated:
            self.counters["saturated"] += 1
        advanced = self._advance(self.filter, self.x, self.p, dt, y, self._r_default if r is None else r,
                                 not saturated, substeps)
        if advanced is None:
            # Finite input overflowed somewhere: keep the last good state.
            return self._reject("numerical")
        x, p = advanced
        self.x, self.p, self.t = x, p, float(t)
        return _PREDICTED if saturated else _UPDATED

    def _refusal(self, t: float, magnitude: float, r: np.ndarray | None) -> str | None:
        """Why a reading is refused (one of ``REJECTION_REASONS``, checked in this order), or None.

        ``magnitude`` is the largest absolute reading (NaN or inf if any is), ``r`` its own
        measurement-noise covariance if it has one (array-like, read only once the reading is
        known finite).
        """
        if not (math.isfinite(t) and math.isfinite(magnitude)):
            return "non_finite"
        if r is not None:
            r = np.asarray(r, dtype=float)
            if (r.shape[-2:] != (6, 6) or not np.isfinite(r).all()
                    or np.any(np.diagonal(r, 0, -2, -1) < _MIN_MEASUREMENT_VARIANCE)):
                return "bad_covariance"
        if self.t is not None:
            dt = t - self.t
            if dt < 0.0:
                return "stale_stamp"
            if dt == 0.0:
                return "duplicate_stamp"
        return None

    def _start(self, t: float, accel_b: np.ndarray, gyro_b: np.ndarray, saturated: bool) -> StepResult:
        if saturated:
            # A clipped reading says nothing reliable about the attitude or the rates.
            self.counters["saturated"] += 1
            self.t = float(t)
            return StepResult("initialising")
        if self._restart_from is not None:
            self._reinitialise(t, accel_b, gyro_b)
            self.counters["reinitialised"] += 1
            return StepResult("reinitialised")
        if self.config.init_mode == "explicit":
            self._initialize_from_config(t, self._start_r_e, accel_b, gyro_b)
            return StepResult("initialised")
        self._levelling.append((accel_b, gyro_b))
        if len(self._levelling) == 1:
            self._levelling_start_s = float(t)
        self.t = float(t)
        if len(self._levelling) < self.config.levelling_samples:
            return StepResult("initialising")
        self._level(t, self._start_r_e)
        return StepResult("initialised")

    def _reinitialise(self, t: float, accel_b: np.ndarray, gyro_b: np.ndarray) -> None:
        """Restart after a gap longer than ``max_gap_s``, at the last position and attitude.

        Nothing is known of the motion during the gap, so velocity, rates and their
        covariance restart from the config as at start-up, the attitude keeps its last
        value with the initial attitude uncertainty, and the position keeps its value with
        its last covariance plus the initial one. Static levelling is not repeated: the
        IMU may be moving now.
        """
        x_last, p_pos_last = self._restart_from
        c = self.config
        v_e = np.asarray(c.initial_velocity_enu_m_s) @ self.c_en.T
        state, position = self.model.layout.state, self.model.layout.error.r_e
        sensor_errors = x_last[..., state.sensor_errors] if "sensor_errors" in state else None
        self.initialize(t, x_last[..., state.r_e], v_e, x_last[..., state.q_eb], accel_b, gyro_b,
                        sensor_errors)
        self.p[..., position, position] += p_pos_last

    def _reject(self, reason: str) -> StepResult:
        self.counters[reason] += 1
        return StepResult("rejected", reason)

    # --- the solution ------------------------------------------------------------------
    def solution(self) -> NavSolution:
        """The current solution; raises ``RuntimeError`` before initialisation."""
        if self.x is None:
            raise RuntimeError("the estimator is not initialised yet")
        return NavSolution(self.t, self.x, self.model, self.p, self.origin_r_e, self.c_en, self.q_en)
