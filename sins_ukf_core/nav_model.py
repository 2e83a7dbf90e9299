"""The strapdown navigation model of the study, as the sigma-point filter sees it.

State: the blocks ``r_e`` (position, ECEF, m), ``v_e`` (velocity relative to the Earth, ECEF
axes, m/s), ``q_eb`` (attitude, body to ECEF), ``f_b`` (specific force, body, m/s^2), ``w_ib_b``
(angular rate relative to inertial space, body, rad/s) and, for 28 states, the sensor errors
``s_a``, ``s_g``, ``b_a``, ``b_g``: :mod:`sins_ukf_core.state` says where each one sits, in the
state ``x`` ``(..., n_x)`` and in the error coordinates.

Continuous model (the study's eq. 6)::

    dr_e/dt = v_e
    dv_e/dt = C(q_eb) f_b - 2 Omega_ie v_e + g_e(r_e)
    dq_eb/dt = 1/2 q_eb o w_eb_b,   w_eb_b = w_ib_b - C(q_eb)^T omega_ie_e
    df_b/dt = w_f,  dw_ib_b/dt = w_w,  ds/dt = w_s,  db/dt = w_b   (random walks)

``g_e`` is WGS84 normal gravity (gravitation plus centrifugal). The attitude rate uses
``w_eb_b`` as paper.md decides; because ``q o (C^T w) = w o q`` for a pure quaternion
``w``, the quaternion equation splits into ``1/2 (q o w_ib_b - omega_ie o q)``, two
commuting linear maps.

Measurements ``y = [accelerometer (m/s^2), gyro (rad/s)]`` in body axes:
16 states ``y = [f_b, w_ib_b] + v`` (``H = [0 I]``); 28 states eq. 8,
``y_a = (1 + s_a) f_b + b_a + v_a``, ``y_g = (1 + s_g) w_ib_b + b_g + v_g``.

Error coordinates ``dx`` (the covariance lives there), selectable by ``attitude``:

- ``multiplicative`` (default): ``m = n_x - 1``; the attitude error is a rotation vector
  ``dtheta_b`` in body axes, ``q_eb = q_hat_eb o exp(dtheta_b)`` (USQUE-style); every
  other component is additive. The covariance is the honest 15/27-dimensional one, has
  no structural null direction, and maps straight onto the rotation-error covariance ROS
  publishes; hence the default.
- ``additive`` (the paper's): ``m = n_x``; the four quaternion components are ordinary
  state components, sigma points are renormalised. The norm direction has no physical
  variance, so a tiny structural variance ``QUATERNION_NORM_VARIANCE`` along ``q`` keeps
  ``P`` positive definite.

Integrators (``integrator``). The state holds ``f_b`` and ``w_ib_b`` constant over a step
(the random-walk model), so each scheme also decides *what* is constant over the step:

- ``study``: the study's choice: RK4 for the quaternion, Euler for velocity and position.
  Euler position lags by ``|a| t dt / 2`` under constant acceleration ``a``.
- ``second_order`` (the default): the study's quaternion and velocity steps, and position
  ``r + v dt + a dt^2 / 2``: exact whenever the Earth-frame acceleration is constant over a
  step, whatever the body does (the paper's uniformly accelerated motion).
- ``rk4``: classical RK4 on position, velocity and quaternion together (gravity and
  Coriolis at every stage): 4th order for the model as written, which holds ``f_b``
  constant *in body axes*; a body turning at ``w`` while the Earth-frame specific force is
  steady then costs ``|w x f| dt / 2`` of acceleration. Right for coordinated turns.

In all three the quaternion's Earth-rate factor is exact and the body factor is RK4, which
for this linear equation is the 4th-order Taylor polynomial of its exponential.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import earth
from . import quaternion as quat
from .constants import OMEGA_IE_RAD_S
from .linalg import symmetrize
from .state import ATTITUDE_TREATMENTS, STATE_SIZES, strapdown_layout

INTEGRATORS = ("study", "second_order", "rk4")

QUATERNION_NORM_VARIANCE = 1e-12
"""Variance given to the (unphysical) quaternion-norm direction in ``additive`` mode."""

_EYE_4 = np.eye(4)


@dataclass(frozen=True)
class ProcessNoise:
    """Continuous-time noise spectral densities, each as the std of its random walk.

    The discrete covariance of a component over ``dt`` is ``(value)^2 * dt``.
    """

    velocity_m_s_per_sqrt_s: float = 0.0
    attitude_rad_per_sqrt_s: float = 0.0
    specific_force_m_s2_per_sqrt_s: float = 0.5
    angular_rate_rad_s_per_sqrt_s: float = 0.05
    scale_factor_per_sqrt_s: float = 1e-6
    accel_bias_m_s2_per_sqrt_s: float = 1e-4
    gyro_bias_rad_s_per_sqrt_s: float = 1e-5


def _rk4_body_factor(w: np.ndarray, dt: float) -> np.ndarray:
    """RK4 step of ``dq/dt = 1/2 q o w`` for constant ``w`` (rad/s), as the right factor ``(..., 4)``.

    RK4 on this linear equation is exactly the 4th-order Taylor polynomial of
    ``exp(1/2 [w] dt)``; with ``p = [0, w dt / 2]``, ``p^2 = -|p|^2``, it is
    ``[1 - a^2/2 + a^4/24, (1 - a^2/6) w dt / 2]`` with ``a = |w| dt / 2``.
    """
    half = w * (0.5 * dt)
    a2 = (half * half).sum(axis=-1)
    out = np.empty(w.shape[:-1] + (4,))
    out[..., 0] = a2 * (a2 * (1.0 / 24.0) - 0.5) + 1.0
    np.multiply(half, (1.0 - a2 * (1.0 / 6.0))[..., None], out=out[..., 1:])
    return out


@functools.lru_cache(maxsize=8)
def _earth_turn_matrix_t(dt: float) -> np.ndarray:
    """``L(exp(-omega_ie dt))^T``: right-multiplying quaternion rows by it applies the Earth turn."""
    half = -0.5 * OMEGA_IE_RAD_S * dt
    return quat.left_matrix(np.array([math.cos(half), 0.0, 0.0, math.sin(half)])).T


def _earth_rate_left(q_eb: np.ndarray, dt: float) -> np.ndarray:
    """``exp(-omega_ie dt) o q_eb``: the exact Earth-rate factor (a rotation about ECEF z)."""
    return q_eb @ _earth_turn_matrix_t(dt)


Gravity = Callable[[np.ndarray], np.ndarray]


def _rotated_specific_force(q_eb: np.ndarray, f_b: np.ndarray) -> np.ndarray:
    """``C(q_eb) f_b`` (m/s^2, ECEF axes) for a quaternion ``q_eb`` that need not be unit.

    Sigma points of the additive treatment and RK4 stages are not unit: the rotation's
    quadratic form scales with ``|q|^2``, which is divided out.
    """
    return quat.rotate(q_eb, f_b) / (q_eb * q_eb).sum(axis=-1, keepdims=True)


def _acceleration_e(r_e: np.ndarray, v_e: np.ndarray, f_e: np.ndarray, gravity: Gravity) -> np.ndarray:
    """``dv_e/dt = C(q_eb) f_b - 2 omega_ie x v_e + g_e(r_e)``, m/s^2, ``(..., 3)``, of the specific
    force already rotated into ECEF axes, ``f_e = C(q_eb) f_b``."""
    return f_e + earth.coriolis_ecef(v_e) + gravity(r_e)


def _strapdown_step(r_e: np.ndarray, v_e: np.ndarray, f_e: np.ndarray, w_ib_b: np.ndarray, dt: float,
                    gravity: Gravity, second_order: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One ``study`` or ``second_order`` step of eq. 6 but for composing the attitude.

    Takes the specific force rotated into ECEF axes ``f_e`` (m/s^2; how it was rotated is the
    caller's: through the states or about a sigma-point cloud's centre). Returns the new
    position (m), velocity (m/s) and the RK4 body factor of ``w_ib_b`` over ``dt`` (the right
    factor of the attitude, :func:`_rk4_body_factor`); the Earth-rate left factor is the caller's.
    """
    dv_e = dt * _acceleration_e(r_e, v_e, f_e, gravity)
    r_new = r_e + dt * (v_e + 0.5 * dv_e if second_order else v_e)
    return r_new, v_e + dv_e, _rk4_body_factor(w_ib_b, dt)


def _rk4(r_e: np.ndarray, v_e: np.ndarray, q_eb: np.ndarray, f_b: np.ndarray, w_ib_b: np.ndarray,
         dt: float, gravity: Gravity) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Classical RK4 of eq. 6 for ``(r_e, v_e, q_eb)`` with ``f_b``, ``w_ib_b`` held over the step."""
    w_quat = np.concatenate((np.zeros(w_ib_b.shape[:-1] + (1,)), w_ib_b), axis=-1)
    earth_quat = np.array([0.0, 0.0, 0.0, OMEGA_IE_RAD_S])

    def derivative(r: np.ndarray, v: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, ...]:
        q_dot = 0.5 * (quat.multiply(q, w_quat) - quat.multiply(earth_quat, q))
        return v, _acceleration_e(r, v, _rotated_specific_force(q, f_b), gravity), q_dot

    k1 = derivative(r_e, v_e, q_eb)
    k2 = derivative(r_e + 0.5 * dt * k1[0], v_e + 0.5 * dt * k1[1], q_eb + 0.5 * dt * k1[2])
    k3 = derivative(r_e + 0.5 * dt * k2[0], v_e + 0.5 * dt * k2[1], q_eb + 0.5 * dt * k2[2])
    k4 = derivative(r_e + dt * k3[0], v_e + dt * k3[1], q_eb + dt * k3[2])
    return tuple(state + dt / 6.0 * (a + 2.0 * b + 2.0 * c + d)
                 for state, a, b, c, d in zip((r_e, v_e, q_eb), k1, k2, k3, k4, strict=True))


class NavModel:
    """Process and measurement model of the 16- or 28-state filter.

    ``states`` is 16 or 28, ``attitude`` one of ``ATTITUDE_TREATMENTS``, ``integrator``
    one of ``INTEGRATORS``, ``noise`` the process-noise densities. ``layout`` is where each
    block sits in the state and in this treatment's error coordinates; ``multiplicative_layout``
    the same in the multiplicative ones, those of :meth:`error_covariance` whatever the treatment.
    """

    def __init__(self, states: int = 16, attitude: str = "multiplicative", integrator: str = "second_order",
                 noise: ProcessNoise | None = None) -> None:
        if states not in STATE_SIZES:
            raise ValueError(f"states must be one of {STATE_SIZES}, got {states!r}")
        if attitude not in ATTITUDE_TREATMENTS:
            raise ValueError(f"attitude must be one of {ATTITUDE_TREATMENTS}, got {attitude!r}")
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
        self.states = states
        self.attitude = attitude
        self.integrator = integrator
        self.noise = noise or ProcessNoise()
        self.layout = strapdown_layout(states, attitude)
        self.multiplicative_layout = strapdown_layout(states, "multiplicative")
        self.multiplicative = attitude == "multiplicative"
        self.error_dim = self.layout.error_dim
        self._second_order = integrator == "second_order"
        self._sensor_errors = "sensor_errors" in self.layout
        # Without sensor errors the readings measure error components directly (H = [0 I]).
        self.measured_components = None if self._sensor_errors else self.layout.error.measured
        # The blocks after the attitude are random walks: a step holds them.
        self._held = slice(self.layout.state.q_eb.stop, None)
        # Multiplicative error components to state components, but for the attitude; it is also the
        # constant part of the maps between the additive error coordinates (the state's) and those.
        self._scatter = self.multiplicative_layout.vector_scatter()
        self._q_per_s = np.diag(self._process_noise_diagonal())
        self._cloud_gravity = earth.LinearisedGravity()

    # --- the manifold ------------------------------------------------------------------
    def retract(self, x: np.ndarray, dx: np.ndarray) -> np.ndarray:
        """State ``x`` ``(..., n_x)`` moved by error vectors ``dx`` ``(..., [k,] m)``."""
        if dx.ndim > x.ndim:
            x = x[..., None, :]
        if not self.multiplicative:
            return x + dx
        # Additive components through a constant scatter matrix, then the attitude.
        q_eb = self.layout.state.q_eb
        out = x + dx @ self._scatter
        out[..., q_eb] = quat.multiply(x[..., q_eb], quat.exp(dx[..., self.layout.error.q_eb]))
        return out

    def local(self, x_ref: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Error vectors ``(..., k, m)`` of states ``x`` ``(..., k, n_x)`` about ``x_ref`` ``(..., n_x)``."""
        x_ref = x_ref[..., None, :]
        if not self.multiplicative:
            return x - x_ref
        q_eb = self.layout.state.q_eb
        out = (x - x_ref) @ self._scatter.T
        rotation = quat.multiply(quat.conjugate(x_ref[..., q_eb]), x[..., q_eb])
        out[..., self.layout.error.q_eb] = quat.log(rotation)
        return out

    # --- process -----------------------------------------------------------------------
    def propagate(self, x: np.ndarray, dt: float, gravity: Gravity = earth.gravity_ecef) -> np.ndarray:
        """States ``(..., n_x)`` advanced by ``dt`` seconds through eq. 6 (noise-free).

        The reference for :meth:`propagate_errors`, whose fast path shares its arithmetic
        (:func:`_strapdown_step`) and is checked against it in test/test_nav_model.py.
        """
        s = self.layout.state
        r_e, v_e, q_eb = x[..., s.r_e], x[..., s.v_e], x[..., s.q_eb]
        f_b, w_ib_b = x[..., s.f_b], x[..., s.w_ib_b]
        if self.integrator == "rk4":
            r_new, v_new, q_new = _rk4(r_e, v_e, q_eb, f_b, w_ib_b, dt, gravity)
        else:
            r_new, v_new, body = _strapdown_step(r_e, v_e, _rotated_specific_force(q_eb, f_b), w_ib_b, dt,
                                                 gravity, self._second_order)
            q_new = _earth_rate_left(quat.multiply(q_eb, body), dt)
        # r_e, v_e, q_eb lead the state in this order (state.py).
        return np.concatenate((r_new, v_new, q_new, x[..., self._held]), axis=-1)

    def propagate_errors(self, x: np.ndarray, offsets: np.ndarray,
                         dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Sigma points ``retract(x, offsets)`` propagated by ``dt``, as the filter's
        ``predict_errors`` wants them: the central point ``(..., n_x)`` and the others'
        error vectors about it ``(..., k, m)``; ``offsets[..., 0, :]`` must be zero.

        Equal to ``local(c, propagate_sigma_points(retract(x, offsets)))`` with ``c`` the first
        point. In the multiplicative treatment with the ``study`` and ``second_order``
        integrators it is computed without leaving the error coordinates where they cancel:
        with ``e_i = exp(dtheta_i)`` and the body factor ``d_i`` of each point's rate,
        ``q_i' = E q_hat e_i d_i`` (``E`` the Earth turn), so the attitude error about the
        centre is ``log(d_0^* e_i d_i)``, and ``C(q_i) f_i = C(q_hat) C(e_i) f_i``. Position
        and velocity are :meth:`propagate`'s arithmetic (:func:`_strapdown_step`).
        """
        if not self.multiplicative or self.integrator == "rk4":
            points = self.propagate_sigma_points(self.retract(x, offsets), dt)
            centre = points[..., 0, :]
            return centre, self.local(centre, points)
        s, theta_slice = self.layout.state, self.layout.error.q_eb
        # Every point's additive components; the attitude slot holds q_hat for all.
        rows = x[..., None, :] + offsets @ self._scatter
        e = quat.exp(offsets[..., theta_slice])
        # Unit by construction, so C(q_eb) f = C(q_hat) C(e) f needs no division by |q|^2.
        q_eb = quat.multiply(x[..., None, s.q_eb], e)
        f_e = quat.rotate(q_eb, rows[..., s.f_b])
        r_new, v_new, body = _strapdown_step(rows[..., s.r_e], rows[..., s.v_e], f_e, rows[..., s.w_ib_b], dt,
                                             self._cloud_gravity, self._second_order)
        # log is blind to the norm, so the RK4 factors need not be unit here.
        theta = quat.log(quat.multiply(quat.conjugate(body[..., :1, :]), quat.multiply(e, body)))
        rows[..., s.r_e] = r_new
        rows[..., s.v_e] = v_new
        errors = (rows - rows[..., :1, :]) @ self._scatter.T
        errors[..., theta_slice] = theta
        centre = rows[..., 0, :].copy()
        centre[..., s.q_eb] = _earth_rate_left(quat.multiply(x[..., s.q_eb], body[..., 0, :]), dt)
        return centre, errors

    def project(self, x: np.ndarray) -> np.ndarray:
        """``x`` ``(..., n_x)`` with a unit quaternion: the filter applies it to every mean."""
        q_eb = self.layout.state.q_eb
        out = x.copy()
        out[..., q_eb] = quat.normalize(x[..., q_eb])
        return out

    def propagate_sigma_points(self, points: np.ndarray, dt: float) -> np.ndarray:
        """:meth:`propagate` for a cloud of sigma points ``(..., k, n_x)``, with gravity
        linearised about the cloud (:class:`earth.LinearisedGravity`)."""
        return self.propagate(points, dt, self._cloud_gravity)

    def _process_noise_diagonal(self) -> np.ndarray:
        """Process-noise variances per second in the error coordinates. The additive quaternion
        block is zero here: :meth:`process_noise` fills it at every step, at the mean."""
        n = self.noise
        variance = {
            "r_e": 0.0, "v_e": n.velocity_m_s_per_sqrt_s**2,
            "q_eb": n.attitude_rad_per_sqrt_s**2 if self.multiplicative else 0.0,
            "f_b": n.specific_force_m_s2_per_sqrt_s**2, "w_ib_b": n.angular_rate_rad_s_per_sqrt_s**2,
            "s_a": n.scale_factor_per_sqrt_s**2, "s_g": n.scale_factor_per_sqrt_s**2,
            "b_a": n.accel_bias_m_s2_per_sqrt_s**2, "b_g": n.gyro_bias_rad_s_per_sqrt_s**2,
        }
        return np.concatenate([np.full(b.error_size(self.attitude), variance[b.name])
                               for b in self.layout.blocks])

    def process_noise(self, x: np.ndarray, dt: float) -> np.ndarray:
        """Discrete process-noise covariance ``Q`` ``(..., m, m)`` over ``dt`` at the mean ``x``."""
        if self.multiplicative:
            q = self._q_per_s * dt
            return q if x.ndim == 1 else np.broadcast_to(q, x.shape[:-1] + q.shape)
        # Additive: the isotropic attitude noise (variance a per axis) mapped onto the unit
        # quaternion by dq = 1/2 q o [0, dtheta], which gives a (I - q q^T) / 4, plus the norm direction.
        full = self._q_per_s * dt
        if x.ndim > 1:
            full = np.array(np.broadcast_to(full, x.shape[:-1] + full.shape))
        q_eb = x[..., self.layout.state.q_eb]
        a = 0.25 * self.noise.attitude_rad_per_sqrt_s**2 * dt
        outer = q_eb[..., :, None] * q_eb[..., None, :]
        dq = self.layout.error.q_eb
        full[..., dq, dq] = (QUATERNION_NORM_VARIANCE - a) * outer + a * _EYE_4
        return full

    # --- measurement -------------------------------------------------------------------
    def measure(self, x: np.ndarray) -> np.ndarray:
        """Noise-free IMU readings ``[accel m/s^2, gyro rad/s]`` ``(..., 6)`` of states ``(..., n_x)``."""
        s = self.layout.state
        if not self._sensor_errors:
            return x[..., s.measured]
        return np.concatenate(((1.0 + x[..., s.s_a]) * x[..., s.f_b] + x[..., s.b_a],
                               (1.0 + x[..., s.s_g]) * x[..., s.w_ib_b] + x[..., s.b_g]), axis=-1)

    # --- outputs -----------------------------------------------------------------------
    def error_covariance(self, x: np.ndarray, p: np.ndarray, size: int | None = None) -> np.ndarray:
        """Covariance in the multiplicative error coordinates ``[dr_e, dv_e, dtheta_b, ...]``.

        Whatever the filter's own treatment: the additive quaternion covariance is mapped by
        ``dtheta_b = 2 vec(q_hat^* o dq)``. ``size`` keeps only the leading block
        ``(..., size, size)`` (cheaper: ``size=9`` is position, velocity and attitude);
        default all of ``(..., n_x - 1, n_x - 1)``. ``p`` may itself be a leading block of
        the filter's covariance if it covers those components (``size + 1`` rows in
        ``additive`` mode once the attitude is included).
        """
        size = self.multiplicative_layout.error_dim if size is None else size
        if self.multiplicative:
            return p[..., :size, :size]
        jac = self._to_multiplicative(x)[..., :size, :p.shape[-1]]
        return symmetrize(jac @ p @ np.swapaxes(jac, -1, -2))

    def filter_covariance(self, x: np.ndarray, p_error: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`error_covariance`: a covariance ``(..., n_x - 1, n_x - 1)`` in the
        multiplicative error coordinates, in the filter's own (any correlations kept)."""
        m = self.multiplicative_layout.error_dim
        p_error = np.broadcast_to(np.asarray(p_error, dtype=float), x.shape[:-1] + (m, m))
        if self.multiplicative:
            return np.array(p_error)
        q_eb = x[..., self.layout.state.q_eb]
        dq, dtheta = self.layout.error.q_eb, self.multiplicative_layout.error.q_eb
        # dq = 1/2 q_hat o [0, dtheta_b]: the right inverse of the map in error_covariance.
        # In C order like the other Jacobians (a copy of the transpose would be in Fortran order, and
        # the products' rounding depends on the memory order).
        jac = np.array(np.broadcast_to(self._scatter.T, x.shape[:-1] + self._scatter.T.shape), order="C")
        jac[..., dq, dtheta] = 0.5 * quat.left_matrix(q_eb)[..., :, 1:]
        full = jac @ p_error @ np.swapaxes(jac, -1, -2)
        full[..., dq, dq] += QUATERNION_NORM_VARIANCE * q_eb[..., :, None] * q_eb[..., None, :]
        return symmetrize(full)

    def _to_multiplicative(self, x: np.ndarray) -> np.ndarray:
        """Jacobian ``(..., n_x - 1, n_x)`` from additive to multiplicative error coordinates."""
        jac = np.array(np.broadcast_to(self._scatter, x.shape[:-1] + self._scatter.shape))
        q_eb = x[..., self.layout.state.q_eb]
        dtheta, dq = self.multiplicative_layout.error.q_eb, self.layout.error.q_eb
        jac[..., dtheta, dq] = 2.0 * quat.left_matrix(quat.conjugate(q_eb))[..., 1:, :]
        return jac
