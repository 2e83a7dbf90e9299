"""The strapdown navigation model of the study, as the sigma-point filter sees it.

State (paper.md, "The 16-state filter"; "Real sensors and the 28-state filter"),
``x`` of shape ``(..., n_x)``:

=========  ========  ===============================================  =========
slice      symbol    meaning                                          unit
=========  ========  ===============================================  =========
0:3        r_e       position, ECEF                                   m
3:6        v_e       velocity relative to the Earth, ECEF axes        m/s
6:10       q_eb      attitude, body to ECEF (Hamilton, scalar first)  -
10:13      f_b       specific force, body axes                        m/s^2
13:16      w_ib_b    angular rate of the body relative to inertial    rad/s
16:19      s_a       accelerometer scale-factor errors (28 states)    -
19:22      s_g       gyro scale-factor errors (28 states)             -
22:25      b_a       accelerometer biases (28 states)                 m/s^2
25:28      b_g       gyro biases (28 states)                          rad/s
=========  ========  ===============================================  =========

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
from .ukf import symmetrize

ATTITUDE_TREATMENTS = ("multiplicative", "additive")
INTEGRATORS = ("study", "second_order", "rk4")
STATE_SIZES = (16, 28)

QUATERNION_NORM_VARIANCE = 1e-12
"""Variance given to the (unphysical) quaternion-norm direction in ``additive`` mode."""

_EYE_4 = np.eye(4)

R_E, V_E, Q_EB, F_B, W_IB_B = slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13), slice(13, 16)
S_A, S_G, B_A, B_G = slice(16, 19), slice(19, 22), slice(22, 25), slice(25, 28)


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


def _acceleration_e(r_e: np.ndarray, v_e: np.ndarray, q_eb: np.ndarray, f_b: np.ndarray,
                    gravity: Gravity) -> np.ndarray:
    """``dv_e/dt = C(q_eb) f_b - 2 omega_ie x v_e + g_e(r_e)``, m/s^2, ``(..., 3)``.

    ``q_eb`` need not be a unit quaternion (sigma points of the additive treatment, RK4
    stages): the rotation's quadratic form scales with ``|q|^2``, which is divided out.
    """
    norm2 = (q_eb * q_eb).sum(axis=-1, keepdims=True)
    return quat.rotate(q_eb, f_b) / norm2 + earth.coriolis_ecef(v_e) + gravity(r_e)


def _rk4(r_e: np.ndarray, v_e: np.ndarray, q_eb: np.ndarray, f_b: np.ndarray, w_ib_b: np.ndarray,
         dt: float, gravity: Gravity) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Classical RK4 of eq. 6 for ``(r_e, v_e, q_eb)`` with ``f_b``, ``w_ib_b`` held over the step."""
    w_quat = np.concatenate((np.zeros(w_ib_b.shape[:-1] + (1,)), w_ib_b), axis=-1)
    earth_quat = np.array([0.0, 0.0, 0.0, OMEGA_IE_RAD_S])

    def derivative(r: np.ndarray, v: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, ...]:
        q_dot = 0.5 * (quat.multiply(q, w_quat) - quat.multiply(earth_quat, q))
        return v, _acceleration_e(r, v, q, f_b, gravity), q_dot

    k1 = derivative(r_e, v_e, q_eb)
    k2 = derivative(r_e + 0.5 * dt * k1[0], v_e + 0.5 * dt * k1[1], q_eb + 0.5 * dt * k1[2])
    k3 = derivative(r_e + 0.5 * dt * k2[0], v_e + 0.5 * dt * k2[1], q_eb + 0.5 * dt * k2[2])
    k4 = derivative(r_e + dt * k3[0], v_e + dt * k3[1], q_eb + dt * k3[2])
    return tuple(state + dt / 6.0 * (a + 2.0 * b + 2.0 * c + d)
                 for state, a, b, c, d in zip((r_e, v_e, q_eb), k1, k2, k3, k4, strict=True))


class NavModel:
    """Process and measurement model of the 16- or 28-state filter.

    ``states`` is 16 or 28, ``attitude`` one of ``ATTITUDE_TREATMENTS``, ``integrator``
    one of ``INTEGRATORS``, ``noise`` the process-noise densities.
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
        self.multiplicative = attitude == "multiplicative"
        self.error_dim = states - 1 if self.multiplicative else states
        # Index of the first error component after the attitude block.
        self._after_attitude = 9 if self.multiplicative else 10
        # 16 states measure the specific-force and rate components directly (H = [0 I]).
        self.measured_components = slice(self._after_attitude, self._after_attitude + 6)
        # Multiplicative: error components to state components, but for the attitude.
        self._scatter = np.zeros((states - 1, states))
        self._scatter[:6, :6] = np.eye(6)
        self._scatter[9:, 10:] = np.eye(states - 10)
        per_s = self._process_noise_diagonal()
        if not self.multiplicative:  # the quaternion block is filled per step (process_noise)
            per_s = np.concatenate((per_s[:6], np.zeros(4), per_s[9:]))
        self._q_per_s = np.diag(per_s)
        self._cloud_gravity = earth.LinearisedGravity()

    # --- the manifold ------------------------------------------------------------------
    def retract(self, x: np.ndarray, dx: np.ndarray) -> np.ndarray:
        """State ``x`` ``(..., n_x)`` moved by error vectors ``dx`` ``(..., [k,] m)``."""
        if dx.ndim > x.ndim:
            x = x[..., None, :]
        if not self.multiplicative:
            return x + dx
        # Additive components through a constant scatter matrix, then the attitude.
        out = x + dx @ self._scatter
        out[..., Q_EB] = quat.multiply(x[..., Q_EB], quat.exp(dx[..., 6:9]))
        return out

    def local(self, x_ref: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Error vectors ``(..., k, m)`` of states ``x`` ``(..., k, n_x)`` about ``x_ref`` ``(..., n_x)``."""
        x_ref = x_ref[..., None, :]
        if not self.multiplicative:
            return x - x_ref
        out = (x - x_ref) @ self._scatter.T
        out[..., 6:9] = quat.log(quat.multiply(quat.conjugate(x_ref[..., Q_EB]), x[..., Q_EB]))
        return out

    # --- process -----------------------------------------------------------------------
    def propagate(self, x: np.ndarray, dt: float, gravity: Gravity = earth.gravity_ecef) -> np.ndarray:
        """States ``(..., n_x)`` advanced by ``dt`` seconds through eq. 6 (noise-free)."""
        r_e, v_e, q_eb, f_b, w_ib_b = x[..., R_E], x[..., V_E], x[..., Q_EB], x[..., F_B], x[..., W_IB_B]
        if self.integrator == "rk4":
            r_new, v_new, q_new = _rk4(r_e, v_e, q_eb, f_b, w_ib_b, dt, gravity)
        else:
            dv_e = dt * _acceleration_e(r_e, v_e, q_eb, f_b, gravity)
            q_new = _earth_rate_left(quat.multiply(q_eb, _rk4_body_factor(w_ib_b, dt)), dt)
            v_new = v_e + dv_e
            r_new = r_e + dt * (v_e + 0.5 * dv_e if self.integrator == "second_order" else v_e)
        return np.concatenate((r_new, v_new, q_new, x[..., 10:]), axis=-1)

    def project(self, x: np.ndarray) -> np.ndarray:
        """``x`` ``(..., n_x)`` with a unit quaternion: the filter applies it to every mean."""
        out = x.copy()
        out[..., Q_EB] = quat.normalize(x[..., Q_EB])
        return out

    def propagate_sigma_points(self, points: np.ndarray, dt: float) -> np.ndarray:
        """:meth:`propagate` for a cloud of sigma points ``(..., k, n_x)``, with gravity
        linearised about the cloud (:class:`earth.LinearisedGravity`)."""
        return self.propagate(points, dt, self._cloud_gravity)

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
        centre is ``log(d_0^* e_i d_i)``, and ``C(q_i) f_i = C(q_hat) C(e_i) f_i``.
        """
        if not self.multiplicative or self.integrator == "rk4":
            points = self.propagate_sigma_points(self.retract(x, offsets), dt)
            centre = points[..., 0, :]
            return centre, self.local(centre, points)
        # Every point's additive components; the attitude slot holds q_hat for all.
        rows = x[..., None, :] + offsets @ self._scatter
        e = quat.exp(offsets[..., 6:9])
        q_eb = quat.multiply(x[..., None, Q_EB], e)  # unit: C(q_eb) f = C(q_hat) C(e) f
        a_dt = dt * (quat.rotate(q_eb, rows[..., F_B]) + earth.coriolis_ecef(rows[..., V_E])
                     + self._cloud_gravity(rows[..., R_E]))
        body = _rk4_body_factor(rows[..., W_IB_B], dt)
        # log is blind to the norm, so the RK4 factors need not be unit here.
        theta = quat.log(quat.multiply(quat.conjugate(body[..., :1, :]), quat.multiply(e, body)))
        if self.integrator == "second_order":
            rows[..., R_E] += dt * (rows[..., V_E] + 0.5 * a_dt)
        else:
            rows[..., R_E] += dt * rows[..., V_E]
        rows[..., V_E] += a_dt
        errors = (rows - rows[..., :1, :]) @ self._scatter.T
        errors[..., 6:9] = theta
        centre = rows[..., 0, :].copy()
        centre[..., Q_EB] = _earth_rate_left(quat.multiply(x[..., Q_EB], body[..., 0, :]), dt)
        return centre, errors

    def _process_noise_diagonal(self) -> np.ndarray:
        n = self.noise
        per_block = [
            (3, 0.0),
            (3, n.velocity_m_s_per_sqrt_s**2),
            (3, n.attitude_rad_per_sqrt_s**2),
            (3, n.specific_force_m_s2_per_sqrt_s**2),
            (3, n.angular_rate_rad_s_per_sqrt_s**2),
        ]
        if self.states == 28:
            per_block += [(6, n.scale_factor_per_sqrt_s**2), (3, n.accel_bias_m_s2_per_sqrt_s**2),
                          (3, n.gyro_bias_rad_s_per_sqrt_s**2)]
        return np.concatenate([np.full(size, value) for size, value in per_block])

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
        q_eb = x[..., Q_EB]
        a = 0.25 * self.noise.attitude_rad_per_sqrt_s**2 * dt
        outer = q_eb[..., :, None] * q_eb[..., None, :]
        full[..., 6:10, 6:10] = (QUATERNION_NORM_VARIANCE - a) * outer + a * _EYE_4
        return full

    # --- measurement -------------------------------------------------------------------
    def measure(self, x: np.ndarray) -> np.ndarray:
        """Noise-free IMU readings ``[accel m/s^2, gyro rad/s]`` ``(..., 6)`` of states ``(..., n_x)``."""
        if self.states == 16:
            return x[..., 10:16]
        return np.concatenate(((1.0 + x[..., S_A]) * x[..., F_B] + x[..., B_A],
                               (1.0 + x[..., S_G]) * x[..., W_IB_B] + x[..., B_G]), axis=-1)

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
        size = self.states - 1 if size is None else size
        if self.multiplicative:
            return p[..., :size, :size]
        jac = self._to_multiplicative(x)[..., :size, :p.shape[-1]]
        return symmetrize(jac @ p @ np.swapaxes(jac, -1, -2))

    def filter_covariance(self, x: np.ndarray, p_error: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`error_covariance`: a covariance ``(..., n_x - 1, n_x - 1)`` in the
        multiplicative error coordinates, in the filter's own (any correlations kept)."""
        p_error = np.broadcast_to(np.asarray(p_error, dtype=float), x.shape[:-1] + (self.states - 1,) * 2)
        if self.multiplicative:
            return np.array(p_error)
        q_eb = x[..., Q_EB]
        # dq = 1/2 q_hat o [0, dtheta_b]: the right inverse of the map in error_covariance.
        jac = np.zeros(x.shape[:-1] + (self.states, self.states - 1))
        jac[..., :6, :6] = np.eye(6)
        jac[..., 6:10, 6:9] = 0.5 * quat.left_matrix(q_eb)[..., :, 1:]
        jac[..., 10:, 9:] = np.eye(self.states - 10)
        full = jac @ p_error @ np.swapaxes(jac, -1, -2)
        full[..., 6:10, 6:10] += QUATERNION_NORM_VARIANCE * q_eb[..., :, None] * q_eb[..., None, :]
        return symmetrize(full)

    def _to_multiplicative(self, x: np.ndarray) -> np.ndarray:
        """Jacobian ``(..., n_x - 1, n_x)`` from additive to multiplicative error coordinates."""
        jac = np.zeros(x.shape[:-1] + (self.states - 1, self.states))
        jac[..., :6, :6] = np.eye(6)
        jac[..., 6:9, 6:10] = 2.0 * quat.left_matrix(quat.conjugate(x[..., Q_EB]))[..., 1:, :]
        jac[..., 9:, 10:] = np.eye(self.states - 10)
        return jac
