"""Compiled (numba) filter step: a model's ``advance`` (prediction through the sigma points, the
random walks' and the readings' noise, the IMU update) for a batch of filters, one at a time.

The arithmetic of :class:`~sins_ukf_core.ukf.SigmaPointFilter` and of the models'
``advance`` (:mod:`sins_ukf_core.mechanization.measurement`, :mod:`~sins_ukf_core.mechanization.input`)
in the same order; the matrix products go through numpy's ``@`` (BLAS), the rest is scalar code.
What the numpy reference does that is rare and costly stays there: a step whose covariance needs
the positive-definite repair returns :data:`CHOLESKY_FAILED` untouched, for the caller to run the
reference. Gravity is linearised about a reference the caller keeps
(:class:`~sins_ukf_core.earth.LinearisedGravity`); a step that would move it returns
:data:`REFERENCE_MOVED` with the positions to move it to, and is run again.
"""

from __future__ import annotations

import math

import numpy as np

from .cloud import (
    CONSIDER_START,
    CONSIDER_STOP,
    DIRECT,
    ERROR_DIM,
    F_B,
    INPUT,
    INTERVAL_MEAN,
    MULTIPLICATIVE,
    READING,
    S_A,
    SECOND_ORDER,
    STATE_DIM,
    cholesky,
    inline,
    kernel,
    process_noise,
    propagate_cloud,
    qexp,
    qlog,
    qmul,
    solve_positive_definite,
    vec3,
    vec4,
)

SOURCES_SHA256 = "6f35171cad9a4cd4"
""":func:`sins_ukf_core.compiled.sources_sha256` of the files whose code and constants the
functions here compile in (``cloud.py``, ``../constants.py``). numba's cache sees only changes to
the file a cached function is in, so this line changes with them and takes this file's cache
along. Written by the build, never by hand: ``python -m sins_ukf_core.compiled`` (which
scripts/env.sh runs) rewrites it when it is stale, before compiling; test/test_compiled.py fails
while it is."""
OK, CHOLESKY_FAILED, REFERENCE_MOVED, NOT_FINITE = 0, 1, 2, 3
"""What :func:`advance_batch` returns."""


@kernel
def sigma_offsets(p, scale, offsets):
    """The sigma offsets ``(2m+1, m)``: zero, then ``+-scale`` times the columns of ``chol(P)``
    (LAPACK's, as the numpy step's); False if ``P`` is not numerically positive definite."""
    m = p.shape[0]
    try:
        factor = np.linalg.cholesky(p)
    except Exception:  # numba's LinAlgError: not positive definite, or not finite
        return False
    offsets[0, :] = 0.0
    for i in range(m):
        for j in range(m):
            offsets[1 + i, j] = scale * factor[j, i]
            offsets[1 + m + i, j] = -scale * factor[j, i]
    return True


@kernel
def project(x):
    """The quaternion of ``x`` made unit, in place."""
    norm = math.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
    for i in range(6, 10):
        x[i] = x[i] / norm


@kernel
def symmetrize(p):
    """``linalg.symmetrize`` in place: each pair ``0.5 p_ij + 0.5 p_ji``, the same sum either way
    round (bit for bit numpy's ``half + half.T``). Returns ``p``."""
    n = p.shape[0]
    for i in range(n):
        for j in range(i):
            value = 0.5 * p[i, j] + 0.5 * p[j, i]
            p[i, j] = value
            p[j, i] = value
    return p


@inline
def retract(spec, x, dx, out):
    """``StrapdownModel.retract`` of one error vector ``dx`` into ``out`` (not projected)."""
    n, m = spec[STATE_DIM], spec[ERROR_DIM]
    a = 3 if spec[MULTIPLICATIVE] else 4
    for i in range(n):
        out[i] = x[i]
    for i in range(6):
        out[i] = x[i] + dx[i]
    if a == 3:
        q = qmul(vec4(x, 6), qexp(vec3(dx, 6)))
        for i in range(4):
            out[6 + i] = q[i]
    else:
        for i in range(4):
            out[6 + i] = x[6 + i] + dx[6 + i]
    for j in range(6 + a, m):
        out[j + 4 - a] = x[j + 4 - a] + dx[j]


@kernel
def retract_projected(spec, x, dx):
    out = np.empty(spec[STATE_DIM])
    retract(spec, x, dx, out)
    project(out)
    return out


@kernel
def predict(spec, weights, x, p, h, start, end, q, about_centre, reference, refresh_m, moved_to, cross):
    """``SigmaPointFilter.predict_errors`` through :func:`propagate_cloud`: ``(status, x, P)``; where
    ``cross`` is ``(m, m)`` (not empty) it receives ``predict_errors_cross``'s cross covariance of
    the offsets and the predicted errors (the smoother's, :mod:`sins_ukf_core.smoother`).

    ``weights`` ``(3, 2m+1)``: the sigma scale (its first entry), the mean weights, the covariance
    weights. ``reference``: ``(r_ref, g_ref, gradient, known)`` of the linearised gravity; the
    position it must be near is the centre's start (or, additive ``second_order``, its
    mid-interval point, where the numpy path evaluates it first); farther than ``refresh_m``, or
    not ``known``, the step stops with :data:`REFERENCE_MOVED` and that position in ``moved_to``.
    """
    r_ref, g_ref, gradient, known = reference
    half = 0.5 * h if spec[MULTIPLICATIVE] == 0 and spec[SECOND_ORDER] == 1 else 0.0
    far = not known
    for i in range(3):
        moved_to[i] = x[i] + half * x[3 + i]
        far = far or abs(moved_to[i] - r_ref[i]) > refresh_m
    if far:
        return REFERENCE_MOVED, x, p
    m, n = spec[ERROR_DIM], spec[STATE_DIM]
    offsets = np.empty((2 * m + 1, m))
    if not sigma_offsets(p, weights[0, 0], offsets):
        return CHOLESKY_FAILED, x, p
    centre, errors = np.empty(n), np.empty((2 * m + 1, m))
    propagate_cloud(spec, x, offsets, h, start, end, r_ref, g_ref, gradient, centre, errors)
    w_cov = weights[2]
    if about_centre:
        weighted = errors * w_cov.reshape(-1, 1)
        if cross.shape[0] > 0:
            cross[:, :] = offsets.T @ weighted
        project(centre)
        return OK, centre, errors.T @ weighted + q
    mean_offset = weights[1] @ errors
    spread = errors - mean_offset.reshape(1, -1)
    weighted = spread * w_cov.reshape(-1, 1)
    if cross.shape[0] > 0:
        cross[:, :] = offsets.T @ weighted
    return OK, retract_projected(spec, centre, mean_offset), spread.T @ weighted + q


@kernel
def update_direct(spec, x, p, y, r):
    """``SigmaPointFilter.update_direct`` for the readings measuring ``f_b``, ``w_ib_b`` (16 states)."""
    first = spec[F_B] - 4 + (3 if spec[MULTIPLICATIVE] else 4)  # f_b's error index
    hp = p[first:first + 6, :].copy()
    s = hp[:, first:first + 6] + r
    gain = solve_positive_definite(s, hp.T.copy())  # (m, 6): the transpose of S^-1 hp
    if gain is None:
        return CHOLESKY_FAILED, x, p
    innovation = np.empty(6)
    for i in range(6):
        innovation[i] = y[i] - x[spec[F_B] + i]
    return OK, retract_projected(spec, x, gain @ innovation), symmetrize(p - gain @ hp)


@kernel
def measure(spec, x, offsets, z):
    """``MeasurementModel.measure`` of the 28-state points ``retract(x, offsets[k])`` into ``z[k]``:
    ``(1 + s) f + b`` for both sensors (the components it reads are additive in either treatment;
    the arrays read by index, see :func:`.cloud.propagate_cloud`)."""
    f, s = spec[F_B], spec[S_A]
    shift = 4 - (3 if spec[MULTIPLICATIVE] else 4)  # state index less error index past the attitude
    for k in range(offsets.shape[0]):
        for i in range(6):
            scale = 1.0 + (x[s + i] + offsets[k, s + i - shift])
            bias = x[s + 6 + i] + offsets[k, s + 6 + i - shift]
            z[k, i] = scale * (x[f + i] + offsets[k, f + i - shift]) + bias


@kernel
def update_unscented(spec, weights, x, p, y, r):
    """``SigmaPointFilter.update_unscented`` with eq. 8 (28 states), the consider states' gain zero."""
    m = spec[ERROR_DIM]
    offsets = np.empty((2 * m + 1, m))
    if not sigma_offsets(p, weights[0, 0], offsets):
        return CHOLESKY_FAILED, x, p
    z = np.empty((2 * m + 1, 6))
    measure(spec, x, offsets, z)
    z_mean = weights[1] @ z
    dz = z - z_mean.reshape(1, -1)
    weighted = dz * weights[2].reshape(-1, 1)
    s = dz.T @ weighted + r
    pxz = offsets.T @ weighted
    gain = solve_positive_definite(s, pxz)
    if gain is None:
        return CHOLESKY_FAILED, x, p
    if spec[CONSIDER_START] < 0:
        p_new = p - gain @ s @ gain.T
    else:
        gain[spec[CONSIDER_START]:spec[CONSIDER_STOP], :] = 0.0
        k_pzx = gain @ pxz.T
        p_new = p - k_pzx - k_pzx.T + gain @ s @ gain.T
    return OK, retract_projected(spec, x, gain @ (y - z_mean)), symmetrize(p_new)


@kernel
def predict_chained(spec, weights, x, p, h, start, end, q, about_centre, reference, refresh_m, moved_to,
                    cross, first):
    """:func:`predict`, its cross covariance (``cross`` not empty) chained onto ``cross`` unless
    ``first``, as ``CrossCovarianceFilter`` does: ``C_1 (P^-_1)^-1 C_2 ...`` (``p``: the last ``P^-``)."""
    if first or cross.shape[0] == 0:
        return predict(spec, weights, x, p, h, start, end, q, about_centre, reference, refresh_m, moved_to,
                       cross)
    step_cross = np.empty_like(cross)
    status, x_new, p_new = predict(spec, weights, x, p, h, start, end, q, about_centre, reference, refresh_m,
                                   moved_to, step_cross)
    if status == OK:
        chained = solve_positive_definite(p, step_cross.T.copy())  # ((P^-)^-1 C_j)^T
        if chained is None:
            return CHOLESKY_FAILED, x_new, p_new
        cross[:, :] = cross @ chained.T
    return status, x_new, p_new


@kernel
def advance_measurement(spec, weights, noise, x, p, dt, y, r, use_reading, substeps, reference,
                        refresh_m, moved_to, cross, inner_x, inner_p):
    """``MeasurementModel.advance`` of one filter: ``(status, x, P)``; ``noise`` ``(m + 1,)`` is the
    per-second process-noise diagonal and the attitude random walk's density.

    Where ``cross`` is ``(m, m)`` (not empty), the smoother's transitions
    (:meth:`sins_ukf_core.smoother.SmoothingEstimator._measurement_transitions`): ``cross`` the
    predictions' cross covariance, chained (:func:`predict_chained`); ``inner_x``, ``inner_p[0]``
    the state the predictions start from (``second_order``: after the IMU update) or, ``study``,
    the prediction before it; ``inner_p[1]`` (``second_order``) ``P + Q``."""
    h = dt / substeps
    zero = np.zeros(6)
    q_per_s, density = noise[:-1], noise[-1]
    status = OK
    smoothing = cross.shape[0] > 0
    if spec[SECOND_ORDER] == 0:
        for j in range(substeps):
            q = process_noise(spec, x, q_per_s, density, h, r, 0.0)
            status, x, p = predict_chained(spec, weights, x, p, h, zero, zero, q, False, reference, refresh_m,
                                           moved_to, cross, j == 0)
            if status != OK:
                return status, x, p
        if smoothing:
            inner_x[:] = x
            inner_p[0] = p
        if not use_reading:
            return OK, x, symmetrize(p)
        if spec[DIRECT]:
            return update_direct(spec, x, p, y, r)
        return update_unscented(spec, weights, x, p, y, r)
    p = p + process_noise(spec, x, q_per_s, density, dt, r, 0.0)
    if smoothing:
        inner_p[1] = p
    change = np.zeros(6)
    shift = 0.0
    if use_reading:
        shift = 0.5 if spec[INTERVAL_MEAN] else 0.0
        before = x[spec[F_B]:spec[F_B] + 6].copy()
        if spec[DIRECT]:
            status, x, p = update_direct(spec, x, p, y, r)
        else:
            status, x, p = update_unscented(spec, weights, x, p, y, r)
        if status != OK:
            return status, x, p
        change = x[spec[F_B]:spec[F_B] + 6] - before
    if smoothing:
        inner_x[:] = x
        inner_p[0] = p
    no_noise = np.zeros((spec[ERROR_DIM], spec[ERROR_DIM]))
    for j in range(substeps):
        start = change * ((j - substeps) / substeps + shift)
        end = change * ((j + 1 - substeps) / substeps + shift)
        status, x, p = predict_chained(spec, weights, x, p, h, start, end, no_noise, True, reference,
                                       refresh_m, moved_to, cross, j == 0)
        if status != OK:
            return status, x, p
    return OK, x, symmetrize(p)


@kernel
def advance_input(spec, weights, noise, x, p, dt, y, r, use_reading, substeps, reference, refresh_m,
                  moved_to, cross):
    """``InputModel.advance`` of one filter: ``(status, x, P)``; ``cross`` as :func:`predict`'s,
    over the sub-steps chained (:func:`predict_chained`)."""
    h = dt / substeps
    reading = spec[READING]
    y_start = x[reading:reading + 6].copy()
    y_end = y.copy() if use_reading else y_start
    q_per_s, density = noise[:-1], noise[-1]
    for j in range(substeps):
        start = y_start if j == 0 else y_start + (y_end - y_start) * (j / substeps)
        end = y_end if j == substeps - 1 else y_start + (y_end - y_start) * ((j + 1) / substeps)
        q = process_noise(spec, x, q_per_s, density, h, r, dt)
        status, x, p = predict_chained(spec, weights, x, p, h, start, end, q, True, reference, refresh_m,
                                       moved_to, cross, j == 0)
        if status != OK:
            return status, x, p
    if use_reading:
        for i in range(6):
            x[reading + 6 + i] = r[i, i]
    return OK, x, symmetrize(p)


@kernel
def advance_batch(spec, params, x, p, dt, y, r, use_reading, substeps, gravity, known, x_out, p_out,
                  moved_to, cross_out, inner_x_out, inner_p_out):
    """Every filter of a batch (``x`` ``(B, n_x)``, ``P`` ``(B, m, m)``, ``y`` ``(B, 6)``, ``r``
    ``(B, 6, 6)``) advanced into ``x_out``, ``p_out``.

    ``params``: the gravity reference's refresh distance (m), the ``noise`` of
    :func:`advance_measurement` and the ``weights`` of :func:`predict`, flattened (few arguments:
    numba's dispatch checks each one's type at every call). ``gravity`` ``(B, 15)``: each filter's
    reference point, gravity there and gradient (row-major), ``known`` whether there is one.
    ``cross_out`` ``(B, m, m)``: the smoother's cross covariances (:func:`advance_input`,
    :func:`advance_measurement`), or ``(B, 0, 0)`` for none; ``inner_x_out`` ``(B, n_x)`` and
    ``inner_p_out`` ``(B, 2, m, m)``: the measurement role's inner node and ``P + Q``
    (:func:`advance_measurement`; ``(B, 0)``, ``(B, 0, 0, 0)`` with no cross covariance).

    Returns :data:`OK`, :data:`NOT_FINITE` (finite input overflowed somewhere: the outputs hold inf
    or NaN), or the first other status met (the outputs then incomplete). For
    :data:`REFERENCE_MOVED` every filter is run (through its first check at least), so that
    ``moved_to`` ``(B, 3)`` holds the positions the whole batch's reference moves to, as the numpy
    path moves it: at once, for all filters, when one of them is too far.
    """
    m = p.shape[-1]
    refresh_m, noise, weights = params[0], params[1:m + 2], params[m + 2:].reshape(3, 2 * m + 1)
    moved = False
    for b in range(x.shape[0]):
        reference = (gravity[b, 0:3], gravity[b, 3:6], gravity[b, 6:15].reshape(3, 3), known)
        if spec[INPUT]:
            status, xb, pb = advance_input(spec, weights, noise, x[b].copy(), p[b], dt, y[b], r[b],
                                           use_reading, substeps, reference, refresh_m, moved_to[b],
                                           cross_out[b])
        else:
            status, xb, pb = advance_measurement(spec, weights, noise, x[b].copy(), p[b], dt, y[b], r[b],
                                                 use_reading, substeps, reference, refresh_m, moved_to[b],
                                                 cross_out[b], inner_x_out[b], inner_p_out[b])
        if status == CHOLESKY_FAILED:
            return status
        if status == REFERENCE_MOVED:
            moved = True
        elif not moved:
            x_out[b] = xb
            p_out[b] = pb
    if moved:
        return REFERENCE_MOVED
    # The estimator's check of the result, here where it costs a loop instead of two numpy sums.
    return OK if np.isfinite(x_out).all() and np.isfinite(p_out).all() else NOT_FINITE


# --- The aiding's measurement updates (sins_ukf_core.compiled.update drives them) --------------


@kernel
def sigma_points(spec, scale, x, p, offsets, points):
    """Each filter's sigma offsets ``offsets[b]`` ``(2m+1, m)`` (:func:`sigma_offsets`) and points
    ``points[b]`` ``(2m+1, n_x)``, ``retract(x[b], offsets[b, k])`` (not projected, as
    ``SigmaPointFilter.innovate``'s); False if a covariance is not numerically positive definite."""
    for b in range(x.shape[0]):
        if not sigma_offsets(p[b], scale, offsets[b]):
            return False
        for k in range(offsets.shape[1]):
            retract(spec, x[b], offsets[b, k], points[b, k])
    return True


@kernel
def moments(weights, offsets, z, y, r, innovation, s, pxz, d2):
    """``SigmaPointFilter.innovate`` after the model: from the points' predictions ``z[b]``
    ``(2m+1, p)``, the innovation ``y - z_mean``, its covariance ``S`` (``R`` included), the cross
    covariance ``Pxz`` ``(m, p)`` and ``d^2 = nu^T S^-1 nu`` (``Innovation.mahalanobis_squared``,
    through ``S``'s Cholesky factor); False if an ``S`` is not numerically positive definite."""
    w_mean, w_cov = weights[1], weights[2]
    size = z.shape[2]
    factor = np.empty((size, size))
    for b in range(z.shape[0]):
        z_mean = w_mean @ z[b]
        dz = z[b] - z_mean.reshape(1, -1)
        weighted = dz * w_cov.reshape(-1, 1)
        s[b] = dz.T @ weighted + r[b]
        pxz[b] = offsets[b].T @ weighted
        if not cholesky(s[b], factor):
            return False
        # The forward substitution L w = nu, then d^2 = |w|^2.
        w = np.empty(size)
        total = 0.0
        for i in range(size):
            innovation[b, i] = y[b, i] - z_mean[i]
            t = innovation[b, i]
            for j in range(i):
                t -= factor[i, j] * w[j]
            w[i] = t / factor[i, i]
            total += w[i] * w[i]
        d2[b] = total
    return True


@kernel
def correct(spec, x, p, innovation, s, pxz, accept, any_gain, consider, projection, x_out, p_out):
    """``SigmaPointFilter.correct`` of each filter where ``accept[b]`` (elsewhere ``x``, ``P`` copied
    as they were): the gain ``K = Pxz S^-1``, its rows zero where ``consider[b]`` (``(B, m)`` bool)
    and projected by ``projection[b]`` (``(B, m, m)``; an empty first axis: none), the covariance
    ``P - K S K^T`` or, ``any_gain`` (the reference's choice for the whole batch where it was given
    consider states or a projection), ``P - K Pxz^T - Pxz K^T + K S K^T``, symmetrised. Returns
    :data:`OK`, or :data:`CHOLESKY_FAILED` where an ``S`` or an updated ``P`` is not numerically
    positive definite (the reference repairs and counts that: the caller runs it)."""
    m = p.shape[1]
    for b in range(x.shape[0]):
        gain = solve_positive_definite(s[b], pxz[b])  # (m, p): the transpose of S^-1 Pxz^T
        if gain is None:
            return CHOLESKY_FAILED
        for i in range(m):
            if consider[b, i]:
                gain[i, :] = 0.0
        if projection.shape[0] > 0:
            gain = projection[b] @ gain
        if any_gain:
            k_pzx = gain @ pxz[b].T
            p_new = p[b] - k_pzx - k_pzx.T + gain @ s[b] @ gain.T
        else:
            p_new = p[b] - gain @ s[b] @ gain.T
        symmetrize(p_new)
        try:
            np.linalg.cholesky(p_new)
        except Exception:  # numba's LinAlgError: the reference repairs it
            return CHOLESKY_FAILED
        if accept[b]:
            x_out[b] = retract_projected(spec, x[b], gain @ innovation[b])
            p_out[b] = p_new
        else:
            x_out[b] = x[b]
            p_out[b] = p[b]
    return OK


# --- The smoother's backward recursion (sins_ukf_core.smoother) --------------------------------


@inline
def local(spec, ref, x, out):
    """``StrapdownModel.local`` of one state ``x`` about ``ref`` into ``out`` ``(m,)``: the inverse
    of :func:`retract` (the multiplicative attitude error ``log(q_ref^* q)``, body axes)."""
    a = 3 if spec[MULTIPLICATIVE] else 4
    for i in range(6):
        out[i] = x[i] - ref[i]
    if a == 3:
        v = qlog(qmul((ref[6], -ref[7], -ref[8], -ref[9]), vec4(x, 6)))
        for i in range(3):
            out[6 + i] = v[i]
    else:
        for i in range(4):
            out[6 + i] = x[6 + i] - ref[6 + i]
    for j in range(6 + a, spec[ERROR_DIM]):
        out[j] = x[j + 4 - a] - ref[j + 4 - a]
