"""``Estimator``: the one API the study, the ROS nodes and the bag tools use.

It owns a :class:`~sins_ukf_core.nav_model.NavModel` and a
:class:`~sins_ukf_core.ukf.SigmaPointFilter`, turns time-stamped IMU readings into
filter steps (``dt`` from the stamps, sub-steps across gaps, re-initialisation across
long ones), refuses bad input with a counted reason while leaving the state untouched,
and reports the solution in ECEF, in a local ENU frame anchored at the start point
(REP 103/105 ``odom``-style world frame) and as geodetic coordinates, each with its
covariance.

Readings are the IMU's, in body axes: ``accel_b`` specific force in m/s^2 (gravity
included, REP 145), ``gyro_b`` angular rate relative to inertial space in rad/s.
Everything broadcasts over an optional leading batch shape (the study runs many
independent filters as one array); a rejection then applies to the whole batch.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np

from . import earth
from . import quaternion as quat
from .config import MIN_ACCEL_NOISE_STD_M_S2, MIN_GYRO_NOISE_STD_RAD_S, EstimatorConfig
from .constants import DEG
from .nav_model import F_B, Q_EB, R_E, V_E, W_IB_B, NavModel, ProcessNoise
from .ukf import SigmaPointFilter, symmetrize

REJECTION_REASONS = ("non_finite", "stale_stamp", "duplicate_stamp", "bad_covariance", "numerical")
"""Reasons a reading is refused (state and stamp untouched)."""
EVENTS = ("saturated", "sub_stepped", "reinitialised")
"""Things that happen to accepted readings and are counted too."""
_MIN_MEASUREMENT_VARIANCE = np.array([MIN_ACCEL_NOISE_STD_M_S2**2] * 3 + [MIN_GYRO_NOISE_STD_RAD_S**2] * 3)
"""A reading's own covariance below these (``[accel, gyro]``) is refused as ``bad_covariance``."""


@dataclass(frozen=True)
class StepResult:
    """What ``Estimator.step`` did with a reading.

    ``status``: ``updated`` (predicted and corrected), ``predicted`` (saturated reading:
    prediction only), ``initialising`` (static levelling is collecting), ``initialised``,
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


class _ComputedOnce:
    """A read-only attribute computed on first access and then kept in the instance.

    ``functools.cached_property`` without its per-access lock (Python 3.11 takes one on every
    first access, which costs more than several of these attributes' arithmetic).
    """

    def __init__(self, compute: Any) -> None:
        self.compute = compute
        self.__doc__ = compute.__doc__

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, instance: Any, owner: type | None = None) -> Any:
        if instance is None:
            return self
        value = instance.__dict__[self.name] = self.compute(instance)
        return value


class NavSolution:
    """The navigation solution at time ``t`` (s); shapes carry the optional batch shape ``B``.

    ``n`` is the ENU frame at the origin (fixed to the Earth), ``e`` ECEF, ``b`` the body.
    Covariances of attitude are of the small rotation error about the named frame's axes.
    Every quantity is computed on first access and kept: a caller pays for what it reads
    (the odometry needs a handful of them, at the IMU rate).
    """

    def __init__(self, t: float, x: np.ndarray, model: NavModel, p: np.ndarray, origin_r_e: np.ndarray,
                 c_en: np.ndarray, q_en: np.ndarray) -> None:
        self.t = t
        self._x, self._model, self._p = x, model, p
        self._origin_r_e, self._c_en, self._q_en = origin_r_e, c_en, q_en

    @_ComputedOnce
    def r_e(self) -> np.ndarray:
        """(B, 3) position, ECEF, m."""
        return self._x[..., R_E]

    @_ComputedOnce
    def v_e(self) -> np.ndarray:
        """(B, 3) velocity, ECEF axes, m/s."""
        return self._x[..., V_E]

    @_ComputedOnce
    def q_eb(self) -> np.ndarray:
        """(B, 4) attitude, body to ECEF."""
        return self._x[..., Q_EB]

    @_ComputedOnce
    def f_b(self) -> np.ndarray:
        """(B, 3) estimated specific force, body, m/s^2."""
        return self._x[..., F_B]

    @_ComputedOnce
    def w_ib_b(self) -> np.ndarray:
        """(B, 3) estimated angular rate relative to inertial space, body, rad/s."""
        return self._x[..., W_IB_B]

    @_ComputedOnce
    def sensor_errors(self) -> np.ndarray | None:
        """28 states: (B, 12) ``[s_a, s_g (fractions), b_a (m/s^2), b_g (rad/s)]``; else None."""
        return self._x[..., 16:28] if self._model.states == 28 else None

    @_ComputedOnce
    def lla(self) -> np.ndarray:
        """(B, 3) geodetic latitude (rad), longitude (rad), ellipsoidal height (m)."""
        return earth.ecef_to_geodetic(self.r_e)

    @_ComputedOnce
    def p_n(self) -> np.ndarray:
        """(B, 3) position in the ENU frame at the origin, m."""
        return (self.r_e - self._origin_r_e) @ self._c_en

    @_ComputedOnce
    def v_n(self) -> np.ndarray:
        """(B, 3) velocity in ENU axes, m/s."""
        return self.v_e @ self._c_en

    @_ComputedOnce
    def q_nb(self) -> np.ndarray:
        """(B, 4) attitude, body to ENU."""
        return quat.normalize(quat.multiply(quat.conjugate(self._q_en), self.q_eb))

    @_ComputedOnce
    def c_eb(self) -> np.ndarray:
        """(B, 3, 3) direction cosines, body to ECEF."""
        return quat.to_dcm(self.q_eb)

    @_ComputedOnce
    def v_b(self) -> np.ndarray:
        """(B, 3) velocity in body axes, m/s (nav_msgs/Odometry twist.linear)."""
        return self.v_e @ self.c_eb if self.v_e.ndim == 1 else (self.v_e[..., None, :] @ self.c_eb)[..., 0, :]

    @_ComputedOnce
    def earth_rate_b(self) -> np.ndarray:
        """(B, 3) Earth rate in body axes, rad/s."""
        return earth.OMEGA_IE_E @ self.c_eb

    @_ComputedOnce
    def w_eb_b(self) -> np.ndarray:
        """(B, 3) angular rate of the body relative to the Earth, body axes, rad/s (twist.angular)."""
        return self.w_ib_b - self.earth_rate_b

    @_ComputedOnce
    def covariance(self) -> np.ndarray:
        """(B, m, m) error covariance in ``[dr_e, dv_e, dtheta_b, df_b, dw_ib_b, ...]``, m = n_x - 1."""
        return self._model.error_covariance(self._x, self._p)

    @_ComputedOnce
    def cov_r_e(self) -> np.ndarray:
        """(B, 3, 3) position covariance, ECEF axes, m^2."""
        return self.covariance[..., 0:3, 0:3]

    @_ComputedOnce
    def cov_v_e(self) -> np.ndarray:
        """(B, 3, 3) velocity covariance, ECEF axes, (m/s)^2."""
        return self.covariance[..., 3:6, 3:6]

    @_ComputedOnce
    def cov_theta_e(self) -> np.ndarray:
        """(B, 3, 3) rotation-error covariance about ECEF axes, rad^2."""
        return symmetrize(self.c_eb @ self.covariance[..., 6:9, 6:9] @ np.swapaxes(self.c_eb, -1, -2))

    @_ComputedOnce
    def cov_v_n(self) -> np.ndarray:
        """(B, 3, 3) velocity covariance, ENU axes, (m/s)^2."""
        return symmetrize(self._c_en.T @ self.cov_v_e @ self._c_en)

    @_ComputedOnce
    def cov_odometry(self) -> np.ndarray:
        """(B, 12, 12) joint covariance of ``[p_n, theta_n, v_b, w_eb_b]``: the odometry's pose (ENU)
        and twist (body), each in REP 103 order, with their cross terms; m, rad, m/s, rad/s."""
        # Linear in [dr_e, dv_e, dtheta_b, df_b, dw_ib_b]: dp_n = C_ne dr_e, dtheta_n = C_nb dtheta_b;
        # v_b = C_be v_e gives dv_b = C_be dv_e + [v_b x] dtheta_b; w_eb_b = w_ib_b - C_be omega_ie
        # gives dw_eb_b = dw_ib_b - [omega_ie_b x] dtheta_b.
        c_be = np.swapaxes(self.c_eb, -1, -2)
        jac = np.array(np.broadcast_to(_ODOMETRY_JACOBIAN, c_be.shape[:-2] + _ODOMETRY_JACOBIAN.shape))
        jac[..., 0:3, 0:3] = self._c_en.T
        jac[..., 3:6, 6:9] = self._c_en.T @ self.c_eb
        jac[..., 6:9, 3:6] = c_be
        jac[..., 6:9, 6:9] = _skew(self.v_b)
        jac[..., 9:12, 6:9] = _skew(-self.earth_rate_b)
        cov = self._model.error_covariance(self._x, self._p, size=15)
        return symmetrize(jac @ cov @ np.swapaxes(jac, -1, -2))

    @_ComputedOnce
    def cov_pose_n(self) -> np.ndarray:
        """(B, 6, 6) ``[p_n, theta_n]`` covariance (REP 103 order x, y, z, rot X, Y, Z), ENU axes."""
        return self.cov_odometry[..., :6, :6]

    @_ComputedOnce
    def cov_twist_b(self) -> np.ndarray:
        """(B, 6, 6) ``[v_b, w_eb_b]`` covariance, body axes."""
        return self.cov_odometry[..., 6:, 6:]


_ODOMETRY_JACOBIAN = np.zeros((12, 15))
"""The constant part of ``NavSolution.cov_odometry``'s Jacobian: ``dw_eb_b`` has ``dw_ib_b``."""
_ODOMETRY_JACOBIAN[9:12, 12:15] = np.eye(3)
_SKEW_FROM_VECTOR = np.zeros((3, 9))
"""``[v x]`` flattened row-major is ``v @ _SKEW_FROM_VECTOR``."""
for _row, _col, _component, _sign in ((0, 1, 2, -1), (0, 2, 1, 1), (1, 2, 0, -1),
                                      (1, 0, 2, 1), (2, 0, 1, -1), (2, 1, 0, 1)):
    _SKEW_FROM_VECTOR[_component, 3 * _row + _col] = _sign


def _skew(v: np.ndarray) -> np.ndarray:
    """``[v x]`` ``(..., 3, 3)`` of ``(..., 3)``."""
    return (v @ _SKEW_FROM_VECTOR).reshape(v.shape + (3,))


class Estimator:
    """Quaternion sigma-point INS filter with the IMU readings as its measurements.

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
        """Apply a validated config. Structural changes (states, attitude, integrator, UKF
        weights, initialisation) take effect at the next :meth:`reset`; noise, ranges and
        timing at once."""
        config.validate()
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
        structure = (config.states, config.attitude, config.integrator)
        if getattr(self, "model", None) is None or structure != self._structure:
            self._pending_model = NavModel(config.states, config.attitude, config.integrator, noise)
        else:
            self._pending_model = None
            self.model = NavModel(*structure, noise)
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
        self.x: np.ndarray | None = None
        self.p: np.ndarray | None = None
        self.t: float | None = None
        self._levelling: list[tuple[np.ndarray, np.ndarray]] = []
        self._restart_from: tuple[np.ndarray, np.ndarray] | None = None
        c = self.config
        self.set_origin(c.initial_latitude_deg * DEG, c.initial_longitude_deg * DEG, c.initial_height_m)
        self._start_r_e = self.origin_r_e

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

        ``sensor_errors`` (28 states): ``[s_a, s_g, b_a, b_g]`` (12,), zeros by default.
        ``std_error``: stds ``(m,)`` in ``[dr_e, dv_e, dtheta_b, df_b, dw_ib_b, ...]``;
        by default from the config (``initial_*_std``) and the measurement noise.
        ``covariance``: a full ``(..., m, m)`` covariance in those coordinates instead.
        """
        parts = [r_e, v_e, quat.normalize(q_eb), f_b, w_ib_b]
        if self.model.states == 28:
            parts.append(np.zeros(12) if sensor_errors is None else sensor_errors)
        shape = self.batch_shape
        x = np.concatenate([np.broadcast_to(np.asarray(p, dtype=float), shape + np.shape(p)[-1:])
                            for p in parts], axis=-1)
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
        std = [c.initial_position_std_m] * 3 + [c.initial_velocity_std_m_s] * 3
        std += [a * DEG for a in c.initial_attitude_std_deg]
        std += [c.accel_noise_std_m_s2] * 3 + [c.gyro_noise_std_rad_s] * 3
        if self.model.states == 28:
            std += [c.initial_scale_factor_std] * 6 + [c.initial_accel_bias_std_m_s2] * 3
            std += [c.initial_gyro_bias_std_rad_s] * 3
        return np.array(std)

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
        yaw must come from outside. With 28 states the mean gyro reading less the Earth
        rate in body axes starts the gyro-bias state.
        """
        samples = len(self._levelling)
        accel = np.mean([a for a, _ in self._levelling], axis=0)
        gyro = np.mean([g for _, g in self._levelling], axis=0)
        roll = np.arctan2(accel[..., 1], accel[..., 2])
        pitch = np.arctan2(-accel[..., 0], np.hypot(accel[..., 1], accel[..., 2]))
        yaw = np.broadcast_to(self.config.initial_rpy_deg[2] * DEG, roll.shape)
        rpy = np.stack((roll, pitch, yaw), axis=-1)
        self._initialize_from_readings(t, r_e, accel, gyro, np.zeros(3), rpy)
        if self.model.states == 28:
            earth_rate_b = quat.rotate(quat.conjugate(self.x[..., Q_EB]), earth.OMEGA_IE_E)
            self.x[..., 25:28] = gyro - earth_rate_b
            self.x[..., W_IB_B] = earth_rate_b
            # The window averages the white noise down and the bias drifts little across it;
            # the gyro-bias block comes last in both error coordinates.
            c = self.config
            window_s = t - self._levelling_start_s
            variance = (c.gyro_noise_std_rad_s**2 / samples
                        + c.gyro_bias_random_walk_rad_s_per_sqrt_s**2 * window_s)
            self.p[..., -3:, :] = 0.0
            self.p[..., :, -3:] = 0.0
            self.p[..., -3:, -3:] = variance * np.eye(3)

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
        magnitude = np.abs(y).max()
        if not (math.isfinite(t) and math.isfinite(magnitude)):
            return self._reject("non_finite")
        if r is not None:
            r = np.asarray(r, dtype=float)
            if (r.shape[-2:] != (6, 6) or not np.isfinite(r).all()
                    or np.any(np.diagonal(r, 0, -2, -1) < _MIN_MEASUREMENT_VARIANCE)):
                return self._reject("bad_covariance")
        if self.t is not None:
            dt = t - self.t
            if dt < 0.0:
                return self._reject("stale_stamp")
            if dt == 0.0:
                return self._reject("duplicate_stamp")
        c = self.config
        saturated = magnitude >= self._smallest_range and bool(np.any(np.abs(y) >= self._ranges))
        if self.x is not None and dt > c.max_gap_s:
            # Keep what the restart needs; it happens at the first unsaturated reading.
            self._restart_from = self.x, self.model.error_covariance(self.x, self.p, size=3)
            self.x = self.p = None
        if self.x is None:
            return self._start(t, accel_b, gyro_b, saturated)
        x, p = self.x, self.p
        substeps = max(1, math.ceil(dt / c.max_step_s - 1e-9))
        if substeps > 1:
            self.counters["sub_stepped"] += 1
        h = dt / substeps
        for _ in range(substeps):
            x, p = self.filter.predict_errors(x, p, partial(self.model.propagate_errors, dt=h),
                                              self.model.process_noise(x, h))
        if saturated:
            self.counters["saturated"] += 1
            p = symmetrize(p)
            status = "predicted"
        else:
            noise = self._r_default if r is None else r
            if self.model.states == 16:
                x, p, _ = self.filter.update_direct(x, p, y - self.model.measure(x),
                                                    self.model.measured_components, noise)
            else:
                x, p, _ = self.filter.update_unscented(x, p, y, self.model.measure, noise)
            status = "updated"
        if not (math.isfinite(x.sum()) and math.isfinite(p.sum())):
            # Finite input overflowed somewhere: keep the last good state.
            return self._reject("numerical")
        self.x, self.p, self.t = x, p, float(t)
        return StepResult(status)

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
        sensor_errors = x_last[..., 16:28] if self.model.states == 28 else None
        self.initialize(t, x_last[..., R_E], v_e, x_last[..., Q_EB], accel_b, gyro_b, sensor_errors)
        # Position comes first in both error coordinates.
        self.p[..., 0:3, 0:3] += p_pos_last

    def _reject(self, reason: str) -> StepResult:
        self.counters[reason] += 1
        return StepResult("rejected", reason)

    # --- the solution ------------------------------------------------------------------
    def solution(self) -> NavSolution:
        """The current solution; raises ``RuntimeError`` before initialisation."""
        if self.x is None:
            raise RuntimeError("the estimator is not initialised yet")
        return NavSolution(self.t, self.x, self.model, self.p, self.origin_r_e, self.c_en, self.q_en)
