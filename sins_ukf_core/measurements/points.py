"""The models' arithmetic on the sigma points, written once, run by numpy or compiled by numba.

A model's prediction (:mod:`.base`, :mod:`.velocity`) is numpy over the sigma points ``(..., k,
n_x)``; what costs in it is a handful of numpy calls on ``(k, 3)`` arrays, microseconds each for
nanoseconds of arithmetic. The functions here are that arithmetic, in the subset of numpy numba
compiles (``...`` indexing, elementwise expressions, ``np.stack``; no ``@`` on stacks of matrices,
no ``partial``, no layout: the caller slices the state), so that one source serves both:

- numpy calls them as they are (the reference, and the path without numba): :func:`run` outside a
  compiled update;
- :mod:`sins_ukf_core.compiled.model_kernels` compiles each of :data:`COMPILED` with ``numba.njit``
  (cached on disk like the step), and :class:`~sins_ukf_core.compiled.update.CompiledUpdate`
  makes :func:`run` call those while it evaluates a model at its sigma points
  (:func:`compiled_models`).

``@compilable`` (:mod:`sins_ukf_core.compilable`: numba's ``register_jitable``, without importing
numba here) marks a function numba may compile where a compiled one calls it; to Python it is the
function itself. One primitive has a numpy form and a compiled form: :func:`rotated_to_body` is
``quat.rotate(quat.conjugate(q), v)`` to numpy (the quaternion module's, bit for bit what the
models did before) and the rotation's nine products written out to numba, which has no stacked
``@`` (``@compiled_form``: numba's ``overload``); test/test_compiled_models.py compares the two.
"""

from __future__ import annotations

from collections.abc import Callable
from contextvars import ContextVar

import numpy as np

from .. import earth
from .. import quaternion as quat
from ..compilable import compilable, compiled_form
from ..linalg import solve_positive_definite

_ACTIVE: ContextVar[dict | None] = ContextVar("compiled_models", default=None)
"""The compiled forms :func:`run` calls (None: numpy's), set by :func:`compiled_models`."""


def run(function: Callable, *arrays: np.ndarray) -> np.ndarray:
    """``function(*arrays)``: its compiled form inside :func:`compiled_models` where it has one for
    arrays of these dimensions (its first argument's: one filter's sigma points ``(k, 3)``, a batch's
    estimates ``(B, 3)``, one estimate ``(3,)``), numpy's otherwise. A call the compiled form
    refuses (another array type: numba compiles no new signature mid-run) is numpy's, counted
    (:class:`~sins_ukf_core.compiled.model_kernels.CompiledModels`)."""
    compiled = _ACTIVE.get()
    if compiled is not None:
        kernel = compiled.get(function)
        if kernel is not None and arrays[0].ndim == compiled.first_ndim[function]:
            try:
                return kernel(*arrays)
            except TypeError:
                compiled.refused += 1
    return function(*arrays)


class compiled_models:  # noqa: N801 - a context manager, named for the block it opens
    """``with compiled_models(kernels):`` :func:`run` calls ``kernels`` (function -> compiled form;
    None: numpy's) inside the block; blocks of one instance nest (the gate's holds the update's).
    One thread at a time per instance, as the estimator that owns it (the node steps it under one
    lock); the value set is the thread's own (a context variable). A class: a generator's context
    manager cost 1-2 us an update."""

    __slots__ = ("_kernels", "_tokens")

    def __init__(self, kernels: dict | None) -> None:
        self._kernels = kernels
        self._tokens: list = []

    @property
    def kernels(self) -> dict | None:
        """The compiled forms the block's :func:`run` calls (None: numpy's)."""
        return self._kernels

    def __enter__(self) -> None:
        self._tokens.append(_ACTIVE.set(self._kernels))

    def __exit__(self, *_exc) -> None:
        _ACTIVE.reset(self._tokens.pop())


@compilable
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of 3-vectors ``(..., 3)`` (broadcast): ``np.cross``'s products and differences in its
    order, so bit for bit its result, without its per-call cost (about 8 us on 43 sigma points,
    three times the arithmetic's)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def rotated_to_body(q_eb: np.ndarray, v_e: np.ndarray) -> np.ndarray:
    """``C_be v_e`` ``(..., 3)``: ECEF-axes vectors ``v_e`` ``(..., 3)`` in the body axes of unit
    attitudes ``q_eb`` ``(..., 4)`` (broadcast)."""
    return quat.rotate(quat.conjugate(q_eb), v_e)


@compiled_form(rotated_to_body)
def _rotated_to_body_compiled(q_eb, v_e):
    """:func:`rotated_to_body` to numba: ``C_be = C_eb^T``, each component of ``C_be v`` one
    elementwise expression of the quaternion's (``quat.to_dcm``'s quadratic form), which numba
    fuses into one loop."""
    def rotated(q_eb, v_e):
        w, x, y, z = q_eb[..., 0], q_eb[..., 1], q_eb[..., 2], q_eb[..., 3]
        v0, v1, v2 = v_e[..., 0], v_e[..., 1], v_e[..., 2]
        return np.stack((
            (w * w + x * x - y * y - z * z) * v0 + 2.0 * (x * y + w * z) * v1 + 2.0 * (x * z - w * y) * v2,
            2.0 * (x * y - w * z) * v0 + (w * w - x * x + y * y - z * z) * v1 + 2.0 * (y * z + w * x) * v2,
            2.0 * (x * z + w * y) * v0 + 2.0 * (y * z - w * x) * v1 + (w * w - x * x - y * y + z * z) * v2),
            axis=-1)
    return rotated


@compilable
def body_velocity(q_eb: np.ndarray, v_e: np.ndarray) -> np.ndarray:
    """``C_be v_e`` ``(..., 3)``, m/s: the velocity relative to the Earth ``v_e`` (ECEF axes) in body
    axes (:func:`~.base.lever_arm_velocity_b` without a lever arm)."""
    return rotated_to_body(q_eb, v_e)


@compilable
def lever_arm_velocity(q_eb: np.ndarray, v_e: np.ndarray, w_ib_b: np.ndarray, omega_ie_e: np.ndarray,
                       lever_arm_b_m: np.ndarray) -> np.ndarray:
    """``C_be v_e + w_eb_b x l`` ``(..., 3)``, m/s, body axes: the velocity of the point ``l`` (m, body
    axes) from the IMU, ``w_eb_b = w_ib_b - C_be omega_ie`` (rad/s; :func:`~.base.rate_eb_b`)."""
    w_eb_b = w_ib_b - rotated_to_body(q_eb, omega_ie_e)
    return rotated_to_body(q_eb, v_e) + cross(w_eb_b, lever_arm_b_m)


def to_enu(offset_e: np.ndarray, c_ne: np.ndarray) -> np.ndarray:
    """``C_ne d_e`` ``(..., k, 3)``: ECEF-axes vectors ``offset_e`` ``(..., k, 3)`` (m) in the ENU
    axes of ``C_ne`` ``(..., 3, 3)`` (ECEF to ENU), as rows times its transpose (numpy's ``@``:
    BLAS's ``dgemm``); to numba one filter's rows ``(k, 3)`` and one ``C_ne``."""
    return offset_e @ np.swapaxes(c_ne, -1, -2)


@compiled_form(to_enu)
def _to_enu_compiled(offset_e, c_ne):
    """:func:`to_enu` to numba: its ``@`` of 2-d arrays is BLAS's ``dgemm`` too (numba's, through
    scipy's BLAS), for rows and a 3 x 3 the same products in the same order as numpy's (measured
    here: the same bits on 2000 random cases and the fixes of test/test_compiled_models.py; the
    test holds them to the step's rounding tolerance, as every compiled model)."""
    def rotated(offset_e, c_ne):
        return offset_e @ c_ne.T
    return rotated


@compilable
def fix_offset(r_e: np.ndarray, fix_e: np.ndarray, c_ne: np.ndarray) -> np.ndarray:
    """``C_ne (r_e - r_fix_e)`` ``(..., k, 3)``, m: points' ECEF positions ``r_e`` ``(..., k, 3)``
    from a fix's ``fix_e`` ``(..., 1, 3)`` (ECEF, m; subtracted first, so the coordinates' 6e6 m
    never meet the centimetres), in ENU at the fix (:class:`~.gnss.GnssPosition` without a lever
    arm or calibration states)."""
    return to_enu(r_e - fix_e, c_ne)


@compilable
def vertical_projection(q_eb: np.ndarray, r_e: np.ndarray) -> np.ndarray:
    """``I - u u^T`` ``(..., 3, 3)``: the projection off the vertical ``u`` in body axes, gravity's
    direction ``C_be g_e / |g_e|`` at ``r_e`` (m, ECEF; :func:`~sins_ukf_core.earth.gravity_ecef`) for
    attitudes ``q_eb`` ``(..., 4)``, one filter's or a batch's estimates ``(B, 4)``, ``(B, 3)``
    (:func:`~.gravity.off_the_vertical`)."""
    g_b = rotated_to_body(q_eb, earth.gravity_ecef(r_e))
    # |g_b| as np.linalg.norm sums the squares (in order: three terms), bit for bit.
    g0, g1, g2 = g_b[..., 0], g_b[..., 1], g_b[..., 2]
    u = g_b / np.sqrt(g0 * g0 + g1 * g1 + g2 * g2)[..., None]
    return np.eye(3) - u[..., :, None] * u[..., None, :]


@compilable
def accel_at_rest(q_eb: np.ndarray, r_e: np.ndarray) -> np.ndarray:
    """``-C_be g_e(r_e)`` ``(..., 3)``, m/s^2, body axes: what an accelerometer at rest reads, the
    reaction to gravity at ``r_e`` (m, ECEF; :func:`~sins_ukf_core.earth.gravity_ecef`) for attitudes
    ``q_eb`` ``(..., 4)`` (:func:`~.gravity.gravity_tilt`'s model before the sensor errors). Compiled:
    numpy's geodetic conversion on a filter's 43 sigma points took 100 of the continuous gravity
    update's 330 us."""
    return -rotated_to_body(q_eb, earth.gravity_ecef(r_e))


def solved(s: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``S^-1 B`` of symmetric positive definite ``S`` ``(..., p, p)``, ``B`` ``(..., p, k)``:
    :func:`~sins_ukf_core.linalg.solve_positive_definite` to numpy (LAPACK's Cholesky solver, an LU
    solve where ``S`` is not positive definite); to numba one ``S`` only, through the step's own
    Cholesky solve (:mod:`sins_ukf_core.compiled.model_kernels` registers it), NaN where ``S`` is
    not positive definite."""
    return solve_positive_definite(s, b)


def quadratic(v: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``v^T w`` ``(...)`` of vectors ``(..., p)``, ``@`` of a row by a column; to numba one pair only."""
    return (v[..., None, :] @ w[..., :, None])[..., 0, 0]


@compiled_form(quadratic)
def _quadratic_compiled(v, w):
    """:func:`quadratic` to numba: the same products summed in the same order."""
    def product(v, w):
        total = 0.0
        for i in range(v.shape[0]):
            total += v[i] * w[i]
        return total
    return product


@compilable
def velocity_distance(v_e: np.ndarray, p_vv: np.ndarray) -> float:
    """``v_e^T P_vv^-1 v_e`` ``(...)``: the squared Mahalanobis distance from zero of estimates'
    velocities ``v_e`` ``(..., 3)`` (m/s) with their covariances ``(..., 3, 3)``
    (:func:`~.velocity.attitude_observable`); compiled for one estimate's."""
    return quadratic(v_e, solved(p_vv, v_e[..., :, None])[..., 0])


def multiplied(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a @ b`` of matrices ``(..., p, q)`` and ``(..., q, r)``; to numba one pair only."""
    return a @ b


@compiled_form(multiplied)
def _multiplied_compiled(a, b):
    """:func:`multiplied` to numba: each entry's products summed in a loop (numba's ``@`` is BLAS's
    ``dgemm``, whose copies and call cost more than these 3 x 3 and 2 x 6 products); the same to
    rounding."""
    def product(a, b):
        rows, inner = a.shape
        columns = b.shape[1]
        out = np.empty((rows, columns))
        for i in range(rows):
            for j in range(columns):
                total = 0.0
                for k in range(inner):
                    total += a[i, k] * b[k, j]
                out[i, j] = total
        return out
    return product


def transposed(a: np.ndarray) -> np.ndarray:
    """Matrices ``(..., p, q)`` transposed, ``(..., q, p)``; to numba one matrix only."""
    return np.swapaxes(a, -1, -2)


@compiled_form(transposed)
def _transposed_compiled(a):
    def transpose(a):
        return a.T
    return transpose


@compilable
def considered_distance(q_eb: np.ndarray, v_e: np.ndarray, p_v_theta: np.ndarray,
                        others: np.ndarray) -> np.ndarray:
    """``v^T C^-1 v`` ``(...)`` of the components ``others`` (int array) of ``v_b = C_be v_e`` (m/s,
    body axes) of estimates ``q_eb`` ``(..., 4)``, ``v_e`` ``(..., 3)``, ``C`` their covariance from
    the velocity's and the attitude's ``p_v_theta`` ``(..., 6, 6)`` through ``dv_b = C_be dv_e + v_b x
    dtheta_b`` (:func:`~.velocity.attitude_considered`); compiled for one estimate's."""
    c_be = quat.to_dcm(quat.conjugate(q_eb))
    v_b = multiplied(c_be, v_e[..., :, None])[..., 0]
    jacobian = np.concatenate((c_be, quat.skew(v_b)), axis=-1)[..., others, :]
    cov = multiplied(multiplied(jacobian, p_v_theta), transposed(jacobian))
    v = v_b[..., others]
    return quadratic(v, solved(cov, v[..., :, None])[..., 0])


COMPILED = (body_velocity, lever_arm_velocity, fix_offset, vertical_projection, accel_at_rest,
            velocity_distance, considered_distance)
"""What :mod:`sins_ukf_core.compiled.model_kernels` compiles, one filter's ``(k, 3)`` rows each
(:data:`~sins_ukf_core.compiled.model_kernels.SIGNATURES`)."""
