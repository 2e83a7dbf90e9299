"""Integrating the strapdown equations over one interval between two IMU readings.

The continuous model (the study's eq. 6, ECEF mechanization)::

    dr_e/dt = v_e
    dv_e/dt = C(q_eb) f_b - 2 Omega_ie v_e + g_e(r_e)
    dq_eb/dt = 1/2 (q_eb o w_ib_b - omega_ie o q_eb)

with ``f_b`` (m/s^2) and ``w_ib_b`` (rad/s) the specific force and inertial rate in body axes.
Both formulations integrate it over ``[t0, t0 + dt]`` with one of three schemes:

- ``study``: the paper's: ``f_b``, ``w_ib_b`` held at their start values over the interval
  (a forward hold: the reading that ends the interval does not act until the next one), RK4
  for the quaternion's body factor, Euler for velocity and position. First order in ``dt``
  on manoeuvring motion: a sample of latency.
- ``second_order`` (the default): ``f_b`` and ``w_ib_b`` linear between the readings that
  bound the interval (``f0, w0`` at ``t0``, ``f1, w1`` at ``t0 + dt``), as a production
  strapdown does with rate-type samples: the rotation vector with its coning term, the
  velocity increment with rotation compensation and sculling, the Earth's turn during the
  interval, gravity and Coriolis at the interval's middle, and position from the velocity
  with the curvature of the acceleration. Local errors are ``O(dt^3)``: second order.
- ``rk4``: classical RK4 on the whole equation with the same linear readings (their values
  at the start, middle and end): a reference for ``second_order`` with different arithmetic.
  Its order is also two, because the linear interpolation of sampled readings is.

Increments of the linear readings (``a = w dt``, ``g = f dt`` at each end, body axes of
``t0``), to first order in the rotation, with ``alpha(t) = int w`` and ``nu(t) = int f``:

- rotation vector ``phi = (a0 + a1) / 2 + a0 x a1 / 12`` (Bortz's equation, coning term);
- ``dv_b = int C_b0b(t) f dt = nu + dtheta x nu / 2 + (a0 x g1 + g0 x a1) / 12
  + dtheta x (dtheta x nu) / 6`` (rotation compensation, sculling, and the second-order
  rotation term that keeps a steady turn at 3rd-order local error), ``dtheta = (a0 + a1) / 2``,
  ``nu = (g0 + g1) / 2``; the sculling term is also ``(dtheta x dg - da x nu) / 12`` with
  ``da = a1 - a0``, ``dg = g1 - g0``, and the coning term ``dtheta x da / 12``;
- the specific force turns with the Earth during the interval: ``dv_e = (I - dt/2 [omega_ie x])
  C(q0) dv_b``;
- position ``r1 = r0 + dt (v0 + v1) / 2 - dt^2 (a_e1 - a_e0) / 12``: the trapezoid, exact for
  a linearly varying acceleration once the change of the acceleration over the interval
  (``C(q0) (f1 - f0 + dtheta x f1)``, to first order) is accounted for.

Every function broadcasts over leading axes (batches of filters, sigma-point clouds) and takes
gravity as a function of position, so a cloud can use a linearised field.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np

from .. import earth
from .. import quaternion as quat
from ..constants import OMEGA_IE_RAD_S

SCHEMES = ("study", "second_order", "rk4")
"""The interval integrations, by their parameter value (``integrator``)."""
IMU_OUTPUTS = ("sampled", "interval_mean")
"""What a reading is, by its parameter value (``imu_output``): the rate and specific force at its
stamp, or their means over the interval that ends there (:func:`interval_mean_bounds`)."""

Gravity = Callable[[np.ndarray], np.ndarray]


def interval_mean_bounds(y_before: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rates and specific forces ``(x0, x1)`` ``(..., k)`` at the bounds of an interval whose
    reading ``y`` is their mean over it, ``y_before`` the mean over the interval before (of the same
    length): the line through both means at their intervals' middles, ``x0 = (y_before + y) / 2``,
    ``x1 = (3 y - y_before) / 2``.

    Its mean over the interval is ``y`` exactly, so the ``second_order`` scheme's ``dtheta`` and
    ``nu`` are the measured increments ``y dt``, and its coning term ``dtheta x da / 12`` the
    classic two-sample ``a_before x a / 12`` (``a = y dt``). The slope, ``(y - y_before) / dt``, is
    that of the rate at the bound ``t0`` (an error ``O(dt)``), which enters only the coning, sculling
    and curvature terms, each already ``O(dt^2)`` per unit time: the local error stays ``O(dt^3)``,
    second order. Taken as point samples, the means act half an interval late: first order.
    Unequal intervals keep the exact mean; the slope then has a relative error of the intervals'
    relative difference (their lengths are not in the state). Measured on the manoeuvring
    trajectory with stamps jittered by +-5 % of dt: four to five orders of magnitude below the
    means taken as samples, and the slope from the true lengths changes it by at most a third;
    but the error stops falling with dt at 3 to 5 um, source not found (docs/mechanization.md).
    """
    x0 = 0.5 * (y_before + y)
    return x0, y + (y - x0)


def rk4_body_factor(w: np.ndarray, dt: float) -> np.ndarray:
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


def earth_turn_left(q_eb: np.ndarray, dt: float) -> np.ndarray:
    """``exp(-omega_ie dt) o q_eb``: the exact Earth-rate factor (a rotation about ECEF z).

    The Earth-rate and body-rate maps of the quaternion equation commute, so this left factor
    and a body factor on the right compose the step exactly.
    """
    return q_eb @ _earth_turn_matrix_t(dt)


def rotated_specific_force(q_eb: np.ndarray, f_b: np.ndarray) -> np.ndarray:
    """``C(q_eb) f_b`` (m/s^2, ECEF axes) for a quaternion ``q_eb`` that need not be unit.

    Sigma points of the additive treatment and RK4 stages are not unit: the rotation's
    quadratic form scales with ``|q|^2``, which is divided out.
    """
    return quat.rotate(q_eb, f_b) / (q_eb * q_eb).sum(axis=-1, keepdims=True)


def acceleration_e(r_e: np.ndarray, v_e: np.ndarray, f_e: np.ndarray, gravity: Gravity) -> np.ndarray:
    """``dv_e/dt`` (m/s^2, ``(..., 3)``) of the specific force already rotated into ECEF axes."""
    return f_e + earth.coriolis_ecef(v_e) + gravity(r_e)


def held_step(r_e: np.ndarray, v_e: np.ndarray, f_e: np.ndarray, w0_ib_b: np.ndarray, dt: float,
              gravity: Gravity) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``study`` step but for composing the attitude: Euler velocity and position with the
    start's specific force ``f_e`` (ECEF axes, m/s^2), and the RK4 body factor of the start's rate.

    Returns the new position (m), velocity (m/s) and the body factor (the attitude's right
    factor); the Earth-rate left factor (:func:`earth_turn_left`) is the caller's.
    """
    dv_e = dt * acceleration_e(r_e, v_e, f_e, gravity)
    return r_e + dt * v_e, v_e + dv_e, rk4_body_factor(w0_ib_b, dt)


def body_increments(f0_b: np.ndarray, f1_b: np.ndarray, w0_ib_b: np.ndarray, w1_ib_b: np.ndarray,
                    dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The ``second_order`` scheme's body-axis quantities of one interval, ``(..., 3)`` each.

    Returns the rotation vector ``phi`` (rad) from the body at ``t0`` to the body at
    ``t0 + dt`` and, stacked ``(..., 2, 3)``, the velocity increment ``dv_b`` (m/s) and the change
    of the specific force over the interval seen in the start's axes (m/s^2), the module
    docstring's formulas. Written with ``dtheta``, ``nu`` and the differences ``da = a1 - a0``,
    ``dg = g1 - g0``, in which the coning term is ``dtheta x da / 12`` and the sculling term
    ``(dtheta x dg - da x nu) / 12``; every product with ``[dtheta x]`` is one matrix product.
    """
    half = 0.5 * dt
    dtheta = (w0_ib_b + w1_ib_b) * half
    nu = (f0_b + f1_b) * half
    delta_a = (w1_ib_b - w0_ib_b) * dt
    skew = quat.skew(dtheta)
    # [dtheta x] times the columns [da, nu, f1, f0] (filled in place: np.stack costs several
    # times these four copies on arrays this small); then times its own nu column.
    columns = np.empty(dtheta.shape + (4,))
    columns[..., 0], columns[..., 1], columns[..., 2], columns[..., 3] = delta_a, nu, f1_b, f0_b
    products = skew @ columns
    skew_nu = products[..., 1:2]
    twice = (skew @ skew_nu)[..., 0]
    products = np.swapaxes(products, -1, -2)
    phi = dtheta + products[..., 0, :] * (1.0 / 12.0)
    # da x nu: da is the rates' change over the interval, nu the mean specific force.
    a_x_nu = quat.skew(delta_a) @ nu[..., None]
    out = np.empty(phi.shape[:-1] + (2, 3))
    sculling = (dt / 12.0) * (products[..., 2, :] - products[..., 3, :]) - a_x_nu[..., 0] * (1.0 / 12.0)
    out[..., 0, :] = nu + 0.5 * products[..., 1, :] + sculling + twice * (1.0 / 6.0)
    out[..., 1, :] = f1_b - f0_b + products[..., 2, :]
    return phi, out


def second_order_translation(r_e: np.ndarray, v_e: np.ndarray, increments_e: np.ndarray, dt: float,
                             gravity: Gravity) -> tuple[np.ndarray, np.ndarray]:
    """Position (m) and velocity (m/s) at ``t0 + dt`` of the ``second_order`` scheme.

    ``increments_e`` ``(..., 2, 3)``: :func:`body_increments`'s ``[dv_b, change]`` already rotated
    into ECEF axes by the attitude at ``t0`` (how is the caller's: through the states or about a
    sigma-point cloud's centre).
    """
    dv_e = increments_e[..., 0, :]
    # The specific force turns with the Earth during the interval: -dt/2 omega_ie x dv_e,
    # which is dt/4 of the Coriolis map (-2 omega_ie x).
    dv_e = dv_e + (0.25 * dt) * earth.coriolis_ecef(dv_e)
    g_mid = gravity(r_e + (0.5 * dt) * v_e)
    # The velocity at the interval's middle, Coriolis's own half step included (without it the
    # Coriolis term is first order: (2 omega_ie)^2 |v| dt^2 / 2 per step).
    v_mid = v_e + 0.5 * (dv_e + dt * (g_mid + earth.coriolis_ecef(v_e)))
    v_new = v_e + dv_e + dt * (g_mid + earth.coriolis_ecef(v_mid))
    r_new = r_e + (0.5 * dt) * (v_e + v_new) - (dt * dt / 12.0) * increments_e[..., 1, :]
    return r_new, v_new


@functools.lru_cache(maxsize=4)
def _translation_polynomial(shape: tuple[int, ...], gradient_key: bytes) -> np.ndarray:
    """:func:`linear_translation`'s matrix as a polynomial in the step length, for one gradient or
    a stack of them (their bytes and ``shape``, ``(..., 3, 3)`` row-form gradients ``G``):
    coefficients ``(5, ..., 12, 6)``, lowest power first.

    :func:`second_order_translation` with ``g(r) = g_ref + (r - r_ref) G`` and the Coriolis map
    ``x -> x Ct`` is linear: with ``K = dt I + dt^2/2 Ct``,
    ``v1 = (r - r_ref) G K + v (I + dt Ct + dt^2/2 Ct^2 + dt/2 G K)
    + dv (I + dt/4 Ct)(I + dt/2 Ct) + g_ref K`` and ``r1 - r = dt/2 (v + v1) - dt^2/12 change``.
    Expanded in powers of ``dt`` (exactly: nothing is truncated), so that a step length that
    changes from reading to reading (time-stamp jitter) costs one product, not a rebuild.
    """
    g = np.frombuffer(gradient_key).reshape(shape)
    ct = earth.CORIOLIS_MATRIX_T
    eye, zero = np.broadcast_to(np.eye(3), shape), np.zeros(shape)
    # Velocity blocks (rows r - r_ref, v, dv, change) by power of dt.
    velocity = [(zero, eye, eye, zero), (g, ct + zero, 0.75 * ct + zero, zero),
                (0.5 * g @ ct, 0.5 * (ct @ ct + g), 0.125 * ct @ ct + zero, zero),
                (zero, 0.25 * g @ ct, zero, zero), (zero, zero, zero, zero)]
    # Position blocks: dt/2 (v + v1) - dt^2/12 change, one power of dt up.
    position = [(zero, zero, zero, zero), tuple(0.5 * (b + (eye if i == 1 else zero))
                                                for i, b in enumerate(velocity[0]))]
    position += [tuple(0.5 * block for block in velocity[n]) for n in (1, 2, 3)]
    position[2] = position[2][:3] + (-eye / 12.0,)
    return np.array([np.concatenate([np.concatenate(pair, axis=-1) for pair in zip(position[n], velocity[n],
                                                                                    strict=True)], axis=-2)
                     for n in range(5)])


_GRAVITY_COEFFICIENTS = np.array([
    np.zeros((3, 6)), np.hstack((np.zeros((3, 3)), np.eye(3))),
    np.hstack((0.5 * np.eye(3), 0.5 * earth.CORIOLIS_MATRIX_T)),
    np.hstack((0.25 * earth.CORIOLIS_MATRIX_T, np.zeros((3, 3)))),
]).reshape(4, -1)
"""``[dt/2 K, K]``, the map of the reference's gravity, by power of dt (``K = dt I + dt^2/2 Ct``),
each power's ``(3, 6)`` flattened."""


class LinearTranslation:
    """:func:`second_order_translation` for sigma-point clouds ``(..., k, 3)`` under a gravity
    linear in position: the same arithmetic folded into one matrix product.

    Called with a :meth:`earth.LinearisedGravity.refer_to` reference (points ``(..., 1, 3)``,
    gravity there ``(..., 1, 3)``, gradients ``(..., 3, 3)``), whose arrays are replaced, never
    changed, when it moves: the polynomial coefficients are kept while the gradient array stays
    the same, and the matrix while the step length does too; a new step length (time stamps
    jitter) costs one product of its powers with the coefficients. Checked against
    :func:`second_order_translation` in test/test_nav_model.py.
    """

    def __init__(self) -> None:
        self._gradient: np.ndarray | None = None
        self._dt: float | None = None

    def __call__(self, r_e: np.ndarray, v_e: np.ndarray, increments_e: np.ndarray, dt: float,
                 reference: tuple[np.ndarray, np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        r_ref, g_ref, gradient = reference
        if gradient is not self._gradient:
            self._gradient, self._dt = gradient, None
            self._coefficients = _translation_polynomial(gradient.shape, gradient.tobytes()).reshape(5, -1)
        if dt != self._dt:
            self._dt = dt
            powers = np.array([1.0, dt, dt * dt, dt * dt * dt, dt * dt * dt * dt])
            self._matrix = (powers @ self._coefficients).reshape(gradient.shape[:-2] + (12, 6))
            self._gravity_map = (powers[:4] @ _GRAVITY_COEFFICIENTS).reshape(3, 6)
        stacked = np.empty(r_e.shape[:-1] + (12,))
        stacked[..., :3] = r_e - r_ref
        stacked[..., 3:6] = v_e
        stacked[..., 6:9] = increments_e[..., 0, :]
        stacked[..., 9:] = increments_e[..., 1, :]
        out = stacked @ self._matrix + g_ref @ self._gravity_map
        return r_e + out[..., :3], out[..., 3:]


def second_order_step(r_e: np.ndarray, v_e: np.ndarray, q_eb: np.ndarray, f0_b: np.ndarray, f1_b: np.ndarray,
                      w0_ib_b: np.ndarray, w1_ib_b: np.ndarray, dt: float,
                      gravity: Gravity) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(r_e, v_e, q_eb)`` at ``t0 + dt`` by the ``second_order`` scheme (``q_eb`` need not be unit:
    the rotation of the increments divides its norm out, and the attitude keeps it)."""
    phi, increments_b = body_increments(f0_b, f1_b, w0_ib_b, w1_ib_b, dt)
    increments_e = rotated_specific_force(q_eb[..., None, :], increments_b)
    r_new, v_new = second_order_translation(r_e, v_e, increments_e, dt, gravity)
    return r_new, v_new, earth_turn_left(quat.multiply(q_eb, quat.exp(phi)), dt)


def rk4_step(r_e: np.ndarray, v_e: np.ndarray, q_eb: np.ndarray, f0_b: np.ndarray, f1_b: np.ndarray,
             w0_ib_b: np.ndarray, w1_ib_b: np.ndarray, dt: float,
             gravity: Gravity) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Classical RK4 of the whole equation for ``(r_e, v_e, q_eb)`` with readings linear in time
    between ``(f0, w0)`` at ``t0`` and ``(f1, w1)`` at ``t0 + dt``."""
    earth_quat = np.array([0.0, 0.0, 0.0, OMEGA_IE_RAD_S])
    zero = np.zeros(w0_ib_b.shape[:-1] + (1,))

    def derivative(r: np.ndarray, v: np.ndarray, q: np.ndarray, f_b: np.ndarray,
                   w_b: np.ndarray) -> tuple[np.ndarray, ...]:
        w_quat = np.concatenate((zero, w_b), axis=-1)
        q_dot = 0.5 * (quat.multiply(q, w_quat) - quat.multiply(earth_quat, q))
        return v, acceleration_e(r, v, rotated_specific_force(q, f_b), gravity), q_dot

    f_mid, w_mid = 0.5 * (f0_b + f1_b), 0.5 * (w0_ib_b + w1_ib_b)
    k1 = derivative(r_e, v_e, q_eb, f0_b, w0_ib_b)
    k2 = derivative(r_e + 0.5 * dt * k1[0], v_e + 0.5 * dt * k1[1], q_eb + 0.5 * dt * k1[2], f_mid, w_mid)
    k3 = derivative(r_e + 0.5 * dt * k2[0], v_e + 0.5 * dt * k2[1], q_eb + 0.5 * dt * k2[2], f_mid, w_mid)
    k4 = derivative(r_e + dt * k3[0], v_e + dt * k3[1], q_eb + dt * k3[2], f1_b, w1_ib_b)
    return tuple(state + dt / 6.0 * (a + 2.0 * b + 2.0 * c + d)
                 for state, a, b, c, d in zip((r_e, v_e, q_eb), k1, k2, k3, k4, strict=True))


def integrate(scheme: str, r_e: np.ndarray, v_e: np.ndarray, q_eb: np.ndarray, f0_b: np.ndarray,
              f1_b: np.ndarray, w0_ib_b: np.ndarray, w1_ib_b: np.ndarray, dt: float,
              gravity: Gravity = earth.gravity_ecef) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(r_e, v_e, q_eb)`` at ``t0 + dt`` by ``scheme`` (one of :data:`SCHEMES`); ``study`` reads
    only the start's readings. The reference each model's fast path is checked against."""
    if scheme == "study":
        r_new, v_new, body = held_step(r_e, v_e, rotated_specific_force(q_eb, f0_b), w0_ib_b, dt, gravity)
        return r_new, v_new, earth_turn_left(quat.multiply(q_eb, body), dt)
    if scheme == "second_order":
        return second_order_step(r_e, v_e, q_eb, f0_b, f1_b, w0_ib_b, w1_ib_b, dt, gravity)
    if scheme == "rk4":
        return rk4_step(r_e, v_e, q_eb, f0_b, f1_b, w0_ib_b, w1_ib_b, dt, gravity)
    raise ValueError(f"integrator must be one of {SCHEMES}, got {scheme!r}")
