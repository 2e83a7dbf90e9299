"""Compiled (numba) propagation of a sigma-point cloud over one interval: the arithmetic of
:meth:`~sins_ukf_core.mechanization.common.StrapdownModel.propagate_errors` for one filter, point by
point, in scalar code.

The formulas are those of :mod:`sins_ukf_core.mechanization.integrate` and
:mod:`sins_ukf_core.quaternion` (Hamilton, scalar first), written again without numpy's per-call
cost; test/test_compiled.py checks every configuration against the numpy reference. Vectors are
tuples of floats (numba keeps them in registers); a model's constants come as a ``spec`` row
(:data:`SPEC_FIELDS`, built by :func:`sins_ukf_core.compiled.make_spec`).

The state is always ``[r_e, v_e, q_eb, estimated..., carried...]`` (:mod:`sins_ukf_core.state`):
the estimated blocks start at 10 in the state and at ``6 + a`` in the error coordinates (``a`` the
attitude error's size, 3 or 4), so past the attitude a state index is its error index plus
``4 - a``.

At its end, the small dense algebra the steps in :mod:`.step` share (a Cholesky factor and a
solve through it, for the small innovation covariances and the smoother's chained cross
covariance).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..constants import OMEGA_IE_RAD_S, QUATERNION_NORM_VARIANCE

SPEC_FIELDS = ("input", "second_order", "multiplicative", "state_dim", "error_dim", "f_b", "s_a", "b_a",
               "reading", "consider_start", "consider_stop", "direct", "interval_mean")
"""The integer spec, by position: the IMU as input (1) or measurement (0); the scheme (1
``second_order``, 0 ``study``); the attitude treatment; the dimensions; the state index of ``f_b``
(measurement role), ``s_a`` and ``b_a`` and of the carried reading (-1 where absent; ``w_ib_b``,
``s_g``, ``b_g`` follow 3 later, the reading's variance 6 later); the error slice of the consider
states (-1, -1 for none); whether the IMU update is the direct one (16 states); whether the
readings are interval means (``imu_output``; the measurement role's interval shifts by half the
update's change, the input role's readings come converted)."""
(INPUT, SECOND_ORDER, MULTIPLICATIVE, STATE_DIM, ERROR_DIM, F_B, S_A, B_A, READING, CONSIDER_START,
 CONSIDER_STOP, DIRECT, INTERVAL_MEAN) = range(len(SPEC_FIELDS))
kernel = njit(cache=True, error_model="numpy")
"""How every function here is compiled: cached on disk, and numpy's floating-point semantics (a
division by zero gives inf or NaN, which the estimator then refuses as ``numerical``, where
Python's would raise)."""
inline = njit(cache=True, error_model="numpy", inline="always")
"""The same, inlined where it is called: a call that passes arrays costs reference counting (atomic
operations, ~5 ns an array each way), more than these helpers' arithmetic."""
_TINY = np.finfo(np.float64).tiny
_CORIOLIS = 2.0 * OMEGA_IE_RAD_S


@kernel
def qmul(a, b):
    """Hamilton product ``a o b`` of two 4-tuples."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@kernel
def qexp(v):
    """Unit quaternion of a rotation vector (rad) 3-tuple."""
    x, y, z = v
    angle = math.sqrt(x * x + y * y + z * z)
    half = 0.5 * angle
    k = math.sin(half) / max(angle, _TINY)
    return (math.cos(half), k * x, k * y, k * z)


@kernel
def qlog(q):
    """Rotation vector (rad, angle in [0, pi]) of a unit quaternion 4-tuple."""
    w, x, y, z = q
    sin_half = math.sqrt(x * x + y * y + z * z)
    angle = 2.0 * math.atan2(sin_half, abs(w))
    k = math.copysign(angle / max(sin_half, _TINY), w)
    return (k * x, k * y, k * z)


@kernel
def rotate(q, v):
    """``C(q) v`` for a 4-tuple ``q`` (``|q|^2`` times the rotation if ``q`` is not unit)."""
    w, x, y, z = q
    v0, v1, v2 = v
    return ((w * w + x * x - y * y - z * z) * v0 + 2.0 * (x * y - w * z) * v1 + 2.0 * (x * z + w * y) * v2,
            2.0 * (x * y + w * z) * v0 + (w * w - x * x + y * y - z * z) * v1 + 2.0 * (y * z - w * x) * v2,
            2.0 * (x * z - w * y) * v0 + 2.0 * (y * z + w * x) * v1 + (w * w - x * x - y * y + z * z) * v2)


@kernel
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel
def coriolis(v):
    """``-2 omega_ie x v_e`` (m/s^2) of an ECEF velocity 3-tuple."""
    return (_CORIOLIS * v[1], -_CORIOLIS * v[0], 0.0)


@kernel
def earth_turn(h):
    """``exp(-omega_ie h)``: the Earth's turn over ``h`` seconds, a left factor (about ECEF z)."""
    half = -0.5 * OMEGA_IE_RAD_S * h
    return (math.cos(half), 0.0, 0.0, math.sin(half))


@kernel
def gravity(r, reference):
    """The linearised normal gravity ``g_ref + (r - r_ref) G`` (m/s^2) at ECEF ``r`` (m);
    ``reference`` is ``(r_ref, g_ref, (G_0, G_1, G_2))``, ``G_i`` the gradient's rows."""
    r_ref, g_ref, (g0, g1, g2) = reference
    d0, d1, d2 = r[0] - r_ref[0], r[1] - r_ref[1], r[2] - r_ref[2]
    return (g_ref[0] + d0 * g0[0] + d1 * g1[0] + d2 * g2[0], g_ref[1] + d0 * g0[1] + d1 * g1[1] + d2 * g2[1],
            g_ref[2] + d0 * g0[2] + d1 * g1[2] + d2 * g2[2])


@inline
def vec3(a, i):
    return (a[i], a[i + 1], a[i + 2])


@kernel
def add(a, b, k):
    """``a + k b`` of two 3-tuples."""
    return (a[0] + k * b[0], a[1] + k * b[1], a[2] + k * b[2])


@kernel
def body_increments(f0, f1, w0, w1, h):
    """``integrate.body_increments``: the rotation vector, the velocity increment (body axes of the
    interval's start) and the change of the specific force over the interval."""
    half = 0.5 * h
    dtheta = ((w0[0] + w1[0]) * half, (w0[1] + w1[1]) * half, (w0[2] + w1[2]) * half)
    nu = ((f0[0] + f1[0]) * half, (f0[1] + f1[1]) * half, (f0[2] + f1[2]) * half)
    delta_a = ((w1[0] - w0[0]) * h, (w1[1] - w0[1]) * h, (w1[2] - w0[2]) * h)
    coning, turn_nu = cross(dtheta, delta_a), cross(dtheta, nu)
    turn_f1, turn_f0 = cross(dtheta, f1), cross(dtheta, f0)
    twice, a_x_nu = cross(dtheta, turn_nu), cross(delta_a, nu)
    phi = add(dtheta, coning, 1.0 / 12.0)
    sculling = (
        (h / 12.0) * (turn_f1[0] - turn_f0[0]) - a_x_nu[0] * (1.0 / 12.0),
        (h / 12.0) * (turn_f1[1] - turn_f0[1]) - a_x_nu[1] * (1.0 / 12.0),
        (h / 12.0) * (turn_f1[2] - turn_f0[2]) - a_x_nu[2] * (1.0 / 12.0))
    dv = (nu[0] + 0.5 * turn_nu[0] + sculling[0] + twice[0] * (1.0 / 6.0),
          nu[1] + 0.5 * turn_nu[1] + sculling[1] + twice[1] * (1.0 / 6.0),
          nu[2] + 0.5 * turn_nu[2] + sculling[2] + twice[2] * (1.0 / 6.0))
    change = (f1[0] - f0[0] + turn_f1[0], f1[1] - f0[1] + turn_f1[1], f1[2] - f0[2] + turn_f1[2])
    return phi, dv, change


@kernel
def translation(r, v, dv_e, change_e, h, reference):
    """``integrate.second_order_translation`` under the linearised gravity: ``(r_e, v_e)`` at the
    interval's end from the increments already in ECEF axes."""
    dv_e = add(dv_e, coriolis(dv_e), 0.25 * h)
    g_mid = gravity(add(r, v, 0.5 * h), reference)
    cor_v = coriolis(v)
    v_mid = (v[0] + 0.5 * (dv_e[0] + h * (g_mid[0] + cor_v[0])),
             v[1] + 0.5 * (dv_e[1] + h * (g_mid[1] + cor_v[1])),
             v[2] + 0.5 * (dv_e[2] + h * (g_mid[2] + cor_v[2])))
    cor_mid = coriolis(v_mid)
    v_new = (v[0] + dv_e[0] + h * (g_mid[0] + cor_mid[0]), v[1] + dv_e[1] + h * (g_mid[1] + cor_mid[1]),
             v[2] + dv_e[2] + h * (g_mid[2] + cor_mid[2]))
    k = h * h / 12.0
    r_new = (r[0] + (0.5 * h) * (v[0] + v_new[0]) - k * change_e[0],
             r[1] + (0.5 * h) * (v[1] + v_new[1]) - k * change_e[1],
             r[2] + (0.5 * h) * (v[2] + v_new[2]) - k * change_e[2])
    return r_new, v_new


@kernel
def rk4_body_factor(w, h):
    """``integrate.rk4_body_factor``: the RK4 step of ``dq/dt = 1/2 q o w`` as a right factor."""
    hx, hy, hz = w[0] * (0.5 * h), w[1] * (0.5 * h), w[2] * (0.5 * h)
    a2 = hx * hx + hy * hy + hz * hz
    k = 1.0 - a2 * (1.0 / 6.0)
    return (a2 * (a2 * (1.0 / 24.0) - 0.5) + 1.0, hx * k, hy * k, hz * k)


@kernel
def corrected(raw, sensor, scale, has_scale):
    """Raw readings ``raw`` (6-tuple) corrected by biases ``sensor`` and, ``has_scale``, scale factors
    ``scale``: ``(y - b) / (1 + s)``, as ``(f_b, w_ib_b)``."""
    f = (raw[0] - sensor[0], raw[1] - sensor[1], raw[2] - sensor[2])
    w = (raw[3] - sensor[3], raw[4] - sensor[4], raw[5] - sensor[5])
    if has_scale:
        f = (f[0] / (1.0 + scale[0]), f[1] / (1.0 + scale[1]), f[2] / (1.0 + scale[2]))
        w = (w[0] / (1.0 + scale[3]), w[1] / (1.0 + scale[4]), w[2] / (1.0 + scale[5]))
    return f, w


@kernel
def readings(input_role, sensor, scale, has_scale, bound):
    """An interval bound's ``(f_b, w_ib_b)`` of a point: its own ``f_b``, ``w_ib_b`` (``sensor``)
    plus the offsets ``bound`` (measurement role), or the raw readings ``bound`` corrected by its
    sensor errors (input role: ``sensor`` the biases, ``scale`` the scale factors)."""
    if input_role:
        return corrected(bound, sensor, scale, has_scale)
    return ((sensor[0] + bound[0], sensor[1] + bound[1], sensor[2] + bound[2]),
            (sensor[3] + bound[3], sensor[4] + bound[4], sensor[5] + bound[5]))


@kernel
def propagate_point(second_order, unit, r, v, q_start, f0, w0, f1, w1, h, reference):
    """One point's ``(r_e, v_e)`` at the interval's end and the attitude's right factor ``d`` over
    it (``q_eb' = E q_start d``, ``E`` the Earth's turn): the ``study`` or ``second_order`` step.

    ``q_start`` is the point's attitude; ``unit`` says it is unit (multiplicative treatment), else
    the rotation of the specific force divides its norm out as ``integrate.rotated_specific_force``.
    """
    norm2 = 1.0 if unit else q_start[0] ** 2 + q_start[1] ** 2 + q_start[2] ** 2 + q_start[3] ** 2
    if not second_order:
        f_e = rotate(q_start, f0)
        f_e = (f_e[0] / norm2, f_e[1] / norm2, f_e[2] / norm2)
        g = gravity(r, reference)
        cor = coriolis(v)
        v_new = (v[0] + h * (f_e[0] + cor[0] + g[0]), v[1] + h * (f_e[1] + cor[1] + g[1]),
                 v[2] + h * (f_e[2] + cor[2] + g[2]))
        return add(r, v, h), v_new, rk4_body_factor(w0, h)
    phi, dv_b, change_b = body_increments(f0, f1, w0, w1, h)
    dv_e, change_e = rotate(q_start, dv_b), rotate(q_start, change_b)
    dv_e = (dv_e[0] / norm2, dv_e[1] / norm2, dv_e[2] / norm2)
    change_e = (change_e[0] / norm2, change_e[1] / norm2, change_e[2] / norm2)
    r_new, v_new = translation(r, v, dv_e, change_e, h, reference)
    return r_new, v_new, qexp(phi)


@inline
def vec4(a, i):
    return (a[i], a[i + 1], a[i + 2], a[i + 3])


@inline
def six(a, i):
    return (a[i], a[i + 1], a[i + 2], a[i + 3], a[i + 4], a[i + 5])


@inline
def moved6(x, offsets, k, i, shift):
    """``x[i:i+6] + offsets[k, i-shift:i-shift+6]`` as a tuple: six estimated components of a point."""
    j = i - shift
    return (x[i] + offsets[k, j], x[i + 1] + offsets[k, j + 1], x[i + 2] + offsets[k, j + 2],
            x[i + 3] + offsets[k, j + 3], x[i + 4] + offsets[k, j + 4], x[i + 5] + offsets[k, j + 5])


@kernel
def propagate_cloud(spec, x, offsets, h, start, end, r_ref, g_ref, gradient, centre, errors):
    """``propagate_errors`` of one filter: the sigma points ``retract(x, offsets)`` (``offsets``
    ``(k, m)``, the first zero) advanced by ``h`` seconds; writes the central point into ``centre``
    ``(n_x,)`` and every point's error about it into ``errors`` ``(k, m)``.

    Multiplicative: with ``e_i = exp(dtheta_i)`` and ``d_i`` the point's right factor, the error
    about the centre is ``log(d_0^* e_i d_i)`` (the Earth's turn and ``q_hat`` cancel exactly, as
    in the numpy fast path). Additive: each point's quaternion propagates itself and the error is
    the difference of states. The loop reads the arrays by index and passes only tuples on: an
    array passed to a function, or a row taken as a view, costs two atomic reference-count
    operations, more than a point's arithmetic. Longer than 60 lines because of that: the
    loop's reads and writes stay here, in one function, around the scalar helpers it calls.
    """
    m = spec[ERROR_DIM]
    a = 3 if spec[MULTIPLICATIVE] else 4
    shift = 4 - a  # a state index less its error index, past the attitude
    input_role, second_order, unit = spec[INPUT] == 1, spec[SECOND_ORDER] == 1, a == 3
    first = spec[B_A] if input_role else spec[F_B]  # the six components the readings depend on
    has_scale = input_role and spec[S_A] >= 0
    rows = ((gradient[0, 0], gradient[0, 1], gradient[0, 2]),
            (gradient[1, 0], gradient[1, 1], gradient[1, 2]),
            (gradient[2, 0], gradient[2, 1], gradient[2, 2]))
    reference = (vec3(r_ref, 0), vec3(g_ref, 0), rows)
    bound0, bound1 = six(start, 0), six(end, 0)
    q_hat = vec4(x, 6)
    turn = earth_turn(h)
    e, d_0 = (1.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)
    r_0, v_0 = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    no_scale = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for k in range(offsets.shape[0]):
        r = (x[0] + offsets[k, 0], x[1] + offsets[k, 1], x[2] + offsets[k, 2])
        v = (x[3] + offsets[k, 3], x[4] + offsets[k, 4], x[5] + offsets[k, 5])
        sensor = moved6(x, offsets, k, first, shift)
        scale = moved6(x, offsets, k, spec[S_A], shift) if has_scale else no_scale
        if unit:
            e = qexp((offsets[k, 6], offsets[k, 7], offsets[k, 8]))
            q_start = qmul(q_hat, e)
        else:
            q_start = (q_hat[0] + offsets[k, 6], q_hat[1] + offsets[k, 7], q_hat[2] + offsets[k, 8],
                       q_hat[3] + offsets[k, 9])
        f0, w0 = readings(input_role, sensor, scale, has_scale, bound0)
        f1, w1 = readings(input_role, sensor, scale, has_scale, bound1)
        r_new, v_new, d = propagate_point(second_order, unit, r, v, q_start, f0, w0, f1, w1, h, reference)
        if k == 0:
            r_0, v_0, d_0 = r_new, v_new, d
            centre[:] = x  # the estimated blocks of the first point are x's own, the carried ones too
            for i in range(3):
                centre[i], centre[3 + i] = r_new[i], v_new[i]
            q_c = qmul(turn, qmul(q_start, d))
            for i in range(4):
                centre[6 + i] = q_c[i]
            if spec[READING] >= 0:
                for i in range(6):
                    centre[spec[READING] + i] = end[i]
        for i in range(3):
            errors[k, i], errors[k, 3 + i] = r_new[i] - r_0[i], v_new[i] - v_0[i]
        if unit:
            theta = qlog(qmul((d_0[0], -d_0[1], -d_0[2], -d_0[3]), qmul(e, d)))
            for i in range(3):
                errors[k, 6 + i] = theta[i]
        else:
            q_new = qmul(turn, qmul(q_start, d))
            for i in range(4):
                errors[k, 6 + i] = q_new[i] - centre[6 + i]
        for j in range(6 + a, m):
            # Not offsets[k, j]: the numpy path rounds the point's component first, as here.
            errors[k, j] = (x[j + shift] + offsets[k, j]) - x[j + shift]


@kernel
def process_noise(spec, x, q_per_s, attitude_density, h, reading_r, interval_s):
    """Process noise over ``h`` (s) at the mean ``x``: ``StrapdownModel.process_noise``, plus the
    readings' noise ``reading_r`` ``(6, 6)`` as density ``R interval_s`` (input role,
    ``InputModel.reading_noise``)."""
    m = spec[ERROR_DIM]
    q = np.zeros((m, m))
    for i in range(m):
        q[i, i] = q_per_s[i] * h
    q_eb = vec4(x, 6)
    if spec[MULTIPLICATIVE] == 0:
        a = 0.25 * attitude_density * attitude_density * h
        for i in range(4):
            for j in range(4):
                q[6 + i, 6 + j] = (QUATERNION_NORM_VARIANCE - a) * q_eb[i] * q_eb[j] + (a if i == j else 0.0)
    if spec[INPUT] == 0:
        return q
    density_h = interval_s * h
    accel = reading_r[:3, :3].copy()
    if not (accel[0, 0] == accel[1, 1] == accel[2, 2] and accel[0, 1] == accel[0, 2] == accel[1, 0] == 0.0
            and accel[1, 2] == accel[2, 0] == accel[2, 1] == 0.0):
        c = np.empty((3, 3))
        for j in range(3):
            column = rotate(q_eb, (1.0 if j == 0 else 0.0, 1.0 if j == 1 else 0.0, 1.0 if j == 2 else 0.0))
            for i in range(3):
                c[i, j] = column[i]
        accel = c @ accel @ c.T
    for i in range(3):
        for j in range(3):
            q[3 + i, 3 + j] += density_h * accel[i, j]
    gyro = density_h * reading_r[3:, 3:]
    if spec[MULTIPLICATIVE]:
        for i in range(3):
            for j in range(3):
                q[6 + i, 6 + j] += gyro[i, j]
    else:
        # dq = 1/2 q o [0, dtheta]: the columns of L(q) after the first, halved.
        w, qx, qy, qz = q_eb
        jac = 0.5 * np.array([[-qx, -qy, -qz], [w, -qz, qy], [qz, w, -qx], [-qy, qx, w]])
        block = jac @ gyro @ jac.T
        for i in range(4):
            for j in range(4):
                q[6 + i, 6 + j] += block[i, j]
    return q


# --- Small dense algebra (the updates' innovation covariances, the smoother's chaining) -----


@kernel
def cholesky(p, out):
    """Lower Cholesky factor of ``p`` (its lower triangle read) into ``out``; False if ``p`` is not
    numerically positive definite (a pivot not positive, or not finite). For the small innovation
    covariance, where LAPACK's call costs more than the loop."""
    n = p.shape[0]
    for j in range(n):
        s = p[j, j]
        for k in range(j):
            s -= out[j, k] * out[j, k]
        if not s > 0.0 or not math.isfinite(s):
            return False
        d = math.sqrt(s)
        out[j, j] = d
        for i in range(j + 1, n):
            t = p[i, j]
            for k in range(j):
                t -= out[i, k] * out[j, k]
            out[i, j] = t / d
        for i in range(j):
            out[i, j] = 0.0
    return True


@kernel
def solve_positive_definite(s, b_t):
    """``(S^-1 B)^T`` for ``B^T`` ``b_t`` ``(k, n)`` (one right-hand side a row) through the Cholesky
    factor of ``S``; None where ``S`` is not positive definite. Rows in, rows out: neither the
    update's cross-covariance nor its gain is transposed or copied for it."""
    k, n = b_t.shape
    factor = np.zeros((n, n))
    if not cholesky(s, factor):
        return None
    out = b_t.copy()
    for c in range(k):
        for i in range(n):
            t = out[c, i]
            for j in range(i):
                t -= factor[i, j] * out[c, j]
            out[c, i] = t / factor[i, i]
        for i in range(n - 1, -1, -1):
            t = out[c, i]
            for j in range(i + 1, n):
                t -= factor[j, i] * out[c, j]
            out[c, i] = t / factor[i, i]
    return out
