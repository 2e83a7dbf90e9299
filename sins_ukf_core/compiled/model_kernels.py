"""The measurement models' arithmetic compiled: ``numba.njit`` of the functions
:mod:`sins_ukf_core.measurements.points` lists in ``COMPILED``, their own source, nothing written again.

Each is compiled through a one-line caller here (:data:`KERNELS`), for the signatures its callers
use (:data:`SIGNATURES`: one filter's sigma points' ``(k, 3)`` rows, strided views of the points;
one estimate's vectors and blocks; a batch's estimates; ``(3,)`` constants), each at its first use
(:class:`Kernels`), and cached on disk like the step: numba's cache follows this file only, so
:data:`SOURCES_SHA256` fingerprints the files whose code the callers compile in
(:data:`sins_ukf_core.compiled.MODEL_SOURCES`; the build rewrites it, as step.py's), and
:func:`sins_ukf_core.compiled.load` reads them where ``python -m sins_ukf_core.compiled``
(``scripts/env.sh``) has compiled them once. No other signature is ever compiled mid-run
(``disable_compile``): a call of another runs numpy's form, counted in :attr:`CompiledModels.refused`.
:data:`FUSED` adds, for the body velocity's two functions and the fix's, a caller that also takes the
components and runs :func:`.step.moments` on them and :func:`.step.correct` after them
(:class:`.update.CompiledUpdate`'s fused innovation and its correction), so step.py and cloud.py
are among the hashed sources too.
"""

from __future__ import annotations

import logging
import threading
import warnings

import numba
import numpy as np
from numba import types
from numba.core.errors import NumbaPerformanceWarning
from numba.extending import register_jitable

from ..compilable import compiled_form, register_with_numba
from ..measurements import points
from . import cloud, step

_LOG = logging.getLogger(__name__)

SOURCES_SHA256 = "cbe9282ea3d42de0"
""":func:`sins_ukf_core.compiled.sources_sha256` of :data:`sins_ukf_core.compiled.MODEL_SOURCES`,
the files whose code and constants the callers here compile in; written by the build (test/test_compiled.py
fails while it is stale)."""


@compiled_form(points.solved)
def _solved(s, b):
    """:func:`points.solved` to numba: the step's Cholesky solve of the innovation covariance
    (:func:`.cloud.solve_positive_definite`, rows in and out), not a second copy; its LAPACK solve
    (``np.linalg.solve``: the copies, ``dgesv`` through a pointer) cost 1-2 us on the 2 x 2 and
    3 x 3 matrices of the two distances at the estimate, most of their time. NaN where ``S`` is not
    positive definite (a pivot not positive or not finite): no distance, which
    :mod:`..measurements.velocity`'s tests read as the safe side."""
    def solve(s, b):
        x_t = cloud.solve_positive_definite(s, np.ascontiguousarray(b.T))
        if x_t is None:
            return np.full(b.shape, np.nan)
        return np.ascontiguousarray(x_t.T)
    return solve


def _body_velocity(q_eb, v_e):
    return points.body_velocity(q_eb, v_e)


def _lever_arm_velocity(q_eb, v_e, w_ib_b, omega_ie_e, lever_arm_b_m):
    return points.lever_arm_velocity(q_eb, v_e, w_ib_b, omega_ie_e, lever_arm_b_m)


def _fix_offset(r_e, fix_e, c_ne):
    return points.fix_offset(r_e, fix_e, c_ne)


def _vertical_projection(q_eb, r_e):
    return points.vertical_projection(q_eb, r_e)


def _accel_at_rest(q_eb, r_e):
    return points.accel_at_rest(q_eb, r_e)


def _velocity_distance(v_e, p_vv):
    return points.velocity_distance(v_e, p_vv)


def _considered_distance(q_eb, v_e, p_v_theta, others):
    return points.considered_distance(q_eb, v_e, p_v_theta, others)


MOMENTS_FAILED, INNOVATED, CORRECTED = 0, 1, 2
"""A fused kernel's outcome: an ``S`` not numerically positive definite (the numpy reference's to
repair); the innovation formed, not its correction (an updated ``P`` not numerically positive
definite: :meth:`.update.CompiledUpdate.correct` runs the step's kernel, and the reference after it,
as for any innovation); both formed."""


@register_jitable
def _corrected(formed, spec, x, p, innovation, s, pxz, accept, any_gain, consider, projection, x_out, p_out):
    """The fused kernels' last part: where the moments were ``formed``, the correction the gate will
    take if it accepts the update, :func:`.step.correct` itself (the same call the compiled update
    makes otherwise, so the same numbers), in the same compiled call."""
    if not formed:
        return MOMENTS_FAILED
    status = step.correct(spec, x, p, innovation, s, pxz, accept, any_gain, consider, projection,
                          x_out, p_out)
    return CORRECTED if status == step.OK else INNOVATED


def _body_velocity_moments(q_eb, v_e, axes, weights, offsets, y, r, innovation, s, pxz, d2,
                           spec, x, p, accept, any_gain, consider, projection, x_out, p_out):
    z = np.ascontiguousarray(points.body_velocity(q_eb, v_e)[:, axes])
    formed = step.moments(weights, offsets, z.reshape((1,) + z.shape), y, r, innovation, s, pxz, d2)
    return _corrected(formed, spec, x, p, innovation, s, pxz, accept, any_gain, consider, projection,
                      x_out, p_out)


def _lever_arm_velocity_moments(q_eb, v_e, w_ib_b, omega_ie_e, lever_arm_b_m, axes, weights, offsets, y, r,
                                innovation, s, pxz, d2, spec, x, p, accept, any_gain, consider, projection,
                                x_out, p_out):
    z = np.ascontiguousarray(points.lever_arm_velocity(q_eb, v_e, w_ib_b, omega_ie_e, lever_arm_b_m)[:, axes])
    formed = step.moments(weights, offsets, z.reshape((1,) + z.shape), y, r, innovation, s, pxz, d2)
    return _corrected(formed, spec, x, p, innovation, s, pxz, accept, any_gain, consider, projection,
                      x_out, p_out)


def _fix_offset_moments(r_e, fix_e, c_ne, axes, weights, offsets, y, r, innovation, s, pxz, d2,
                        spec, x, p, accept, any_gain, consider, projection, x_out, p_out):
    z = np.ascontiguousarray(points.fix_offset(r_e, fix_e, c_ne)[:, axes])
    formed = step.moments(weights, offsets, z.reshape((1,) + z.shape), y, r, innovation, s, pxz, d2)
    return _corrected(formed, spec, x, p, innovation, s, pxz, accept, any_gain, consider, projection,
                      x_out, p_out)


FUSED = {points.body_velocity: _body_velocity_moments, points.lever_arm_velocity: _lever_arm_velocity_moments,
         points.fix_offset: _fix_offset_moments}
"""A model function of ``points.COMPILED`` that a model's ``sigma_point_form`` may name -> its
fused caller: the function on one filter's sigma points, the components taken,
:func:`.step.moments` on them and :func:`.step.correct` after them (the correction an accepted
update takes, :func:`_corrected`), one compiled call for what :class:`.update.CompiledUpdate`
otherwise does in four (the model's Python, the function's kernel, the moments' kernel, the
correction's); the same compiled functions, so the same numbers."""

KERNELS = {points.body_velocity: _body_velocity, points.lever_arm_velocity: _lever_arm_velocity,
           points.fix_offset: _fix_offset, points.vertical_projection: _vertical_projection,
           points.accel_at_rest: _accel_at_rest,
           points.velocity_distance: _velocity_distance,
           points.considered_distance: _considered_distance}
"""Each of ``points.COMPILED`` -> the caller numba compiles it through (in this file, for the cache)."""
_ROWS = types.Array(types.float64, 2, "A")
_CONTIGUOUS_ROWS = types.Array(types.float64, 2, "C")
_VECTOR = types.Array(types.float64, 1, "C")
_BLOCK = types.Array(types.float64, 2, "A")
_ROTATIONS = (types.Array(types.float64, 2, "F"), _CONTIGUOUS_ROWS)
SIGNATURES = {
    # the points' slices (strided); the lever arm's rate made by the model (input role: contiguous)
    # or sliced from the points (measurement role), the Earth's rate and the lever arm constants
    points.body_velocity: [_ROWS(_ROWS, _ROWS)],
    points.lever_arm_velocity: [_ROWS(_ROWS, _ROWS, rate, _VECTOR, _VECTOR)
                                for rate in (_CONTIGUOUS_ROWS, _ROWS)],
    # the points' positions (strided), the fix as a row (contiguous), its C_ne as GnssPosition makes
    # it (C_en's transpose: Fortran-ordered) or contiguous
    points.fix_offset: [_CONTIGUOUS_ROWS(_ROWS, _CONTIGUOUS_ROWS, c_ne) for c_ne in _ROTATIONS],
    # one filter's estimate as a row (contiguous), a batch's (strided)
    points.vertical_projection: [types.Array(types.float64, 3, "C")(rows, rows)
                                 for rows in (_CONTIGUOUS_ROWS, _ROWS)],
    # the points' attitudes and positions (strided)
    points.accel_at_rest: [_ROWS(_ROWS, _ROWS)],
    # one estimate's slices: its velocity and attitude (contiguous), blocks of its covariance (strided)
    points.velocity_distance: [types.float64(_VECTOR, _BLOCK)],
    points.considered_distance: [types.float64(_VECTOR, _VECTOR, _BLOCK, types.Array(types.int64, 1, "C"))],
}
"""Each compiled function's signatures: the exact array types its callers pass (numba's dispatch
finds an exact match at once, a compatible one in about 6 us more); float64 throughout."""
_C1, _C2, _C3 = (types.Array(types.float64, ndim, "C") for ndim in (1, 2, 3))
_MOMENTS = (_C2, _C3, _C2, _C3, _C2, _C3, _C3, _C1)
""":func:`.step.moments`' arguments but the predictions: the weights, the offsets, ``y``, ``R`` and
its four outputs, as :class:`.update.CompiledUpdate` makes them (one filter: a first axis of 1)."""
_AXES = types.Array(types.int64, 1, "C")
_CORRECTION = (types.Array(types.int64, 1, "C"), _C2, _C3, types.Array(types.boolean, 1, "C"), types.boolean,
               types.Array(types.boolean, 2, "C"), _C3, _C2, _C3)
""":func:`.step.correct`'s arguments but the innovation's: the spec, ``x``, ``P``, ``accept``,
``any_gain``, the consider mask, the projection (an empty first axis: none) and the two outputs,
as :class:`.update.CompiledUpdate` makes them for one filter."""
FUSED_SIGNATURES = {
    points.body_velocity: [types.int64(_ROWS, _ROWS, _AXES, *_MOMENTS, *_CORRECTION)],
    points.lever_arm_velocity: [types.int64(_ROWS, _ROWS, rate, _VECTOR, _VECTOR, _AXES, *_MOMENTS,
                                            *_CORRECTION) for rate in (_CONTIGUOUS_ROWS, _ROWS)],
    points.fix_offset: [types.int64(_ROWS, _CONTIGUOUS_ROWS, c_ne, _AXES, *_MOMENTS, *_CORRECTION)
                        for c_ne in _ROTATIONS],
}
""":data:`FUSED`'s signatures: the model function's arguments as in :data:`SIGNATURES`, then the
components, the moments' arguments and the correction's."""


def lazy_dispatchers() -> list:
    """The kernels' dispatchers without a signature: nothing compiled, for a look at the cache."""
    return ([numba.njit(cache=True)(KERNELS[function]) for function in points.COMPILED]
            + [numba.njit(cache=True)(FUSED[function]) for function in FUSED])


class Kernels(dict):
    """A model function -> its compiled form, read from numba's cache (or compiled) at its first
    look-up, not before: a process loads only the kernels its inputs use (all of them at once cost
    0.25-0.35 s of every start, quiet: an unaided run uses none, the car a few of ten). A first
    use costs 5-80 ms once (numba's reading of the cached code), which a node, answering in real
    time, pays at its start instead (:func:`sins_ukf_core.compiled.compile_elsewhere` loads them all).
    One that cannot be had is None (numpy's form), logged once. :meth:`clear` leaves none to load
    (a test's way to disable them)."""

    def __init__(self, callers: dict, signatures: dict) -> None:
        super().__init__()
        self._waiting = {function: (callers[function], signatures[function]) for function in callers}
        self._lock = threading.Lock()

    def __missing__(self, function):
        with self._lock:  # two threads' first look-ups load it once
            if dict.__contains__(self, function):  # loaded by the other meanwhile
                return dict.__getitem__(self, function)
            if function not in self._waiting:
                raise KeyError(function)
            caller, signatures = self._waiting[function]
            try:
                kernel = _compiled(caller, signatures)
            except Exception as error:  # numba's: numpy's form for this function from now on
                _LOG.warning("compiled %s unavailable, using numpy's: %s: %s", function.__name__,
                             type(error).__name__, error)
                kernel = None
            dict.__setitem__(self, function, kernel)
            del self._waiting[function]  # after the kernel is in: a look-up that misses it waits above
        return dict.__getitem__(self, function)

    def get(self, function, default=None):
        if function in self._waiting:
            self[function]  # loaded now (or by another thread meanwhile)
        kernel = dict.get(self, function)
        return default if kernel is None else kernel

    def clear(self) -> None:
        super().clear()
        self._waiting.clear()

    def load_all(self) -> None:
        """Every kernel loaded (or compiled) now: the build's (``python -m sins_ukf_core.compiled``) and
        a node's at its start (:func:`sins_ukf_core.compiled.compile_elsewhere`)."""
        for function in list(self._waiting):
            self.get(function)


class CompiledModels(Kernels):
    """Each of ``points.COMPILED`` -> its compiled form (what :func:`points.run` looks up; loaded
    at first use, :class:`Kernels`), :attr:`fused`, and :attr:`refused`: the calls a compiled form
    refused, run by numpy instead."""

    MOMENTS_FAILED, INNOVATED, CORRECTED = MOMENTS_FAILED, INNOVATED, CORRECTED
    """The fused kernels' outcomes, for their caller (:mod:`.update`, which imports no numba)."""

    def __init__(self) -> None:
        register_with_numba()
        super().__init__({function: KERNELS[function] for function in points.COMPILED}, SIGNATURES)
        self.fused = Kernels(FUSED, FUSED_SIGNATURES)
        """:data:`FUSED`, compiled at first use: a model function -> its fused update kernel."""
        self.first_ndim = {function: SIGNATURES[function][0].args[0].ndim for function in points.COMPILED}
        """Each one's first argument's dimensions: :func:`points.run` hands it only those."""
        self.refused = 0

    def load_all(self) -> None:
        super().load_all()
        self.fused.load_all()


def _compiled(caller, signatures: list):
    """``caller`` compiled for ``signatures`` (or read from the cache), and never compiled again."""
    with warnings.catch_warnings():
        # '@' on a strided block of P: a 3 x 3 product, where numba's advice (contiguous arrays,
        # for BLAS) buys nothing; said at every compile, to every user, otherwise
        warnings.simplefilter("ignore", NumbaPerformanceWarning)
        kernel = numba.njit(signatures, cache=True)(caller)
    kernel.disable_compile()
    return kernel
