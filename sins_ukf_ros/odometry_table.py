"""The ENU odometry of many filters at once as arrays: the checked numbers of a batched solution
(:func:`odometry_flat`, behind :func:`sins_ukf_ros.conversions.odometry_fields_batch`) and, for
``process_bag``'s chunks, the same numbers as a table in the order of a ``nav_msgs/Odometry``'s
doubles (:func:`odometry_table`), which :func:`sins_ukf_ros.cdr.odometry_cdr_rows` serialises
without a Python float per number.

Part of :mod:`sins_ukf_ros.conversions` (the swap of the core's scalar-first quaternion to the
message's ``x, y, z, w`` order is the one it makes, here for a table), in a module of its own
for its size.
"""

from __future__ import annotations

import numpy as np

from sins_ukf_core.linalg import cholesky_or_none, symmetrize

ODOMETRY_DOUBLES = 85
"""A table row: position (3, m), orientation (x, y, z, w), pose covariance (36), linear (3, m/s),
angular (3, rad/s), twist covariance (36): a ``nav_msgs/Odometry``'s doubles, in its order."""
POSITION, ORIENTATION, POSE_COVARIANCE = slice(0, 3), slice(3, 7), slice(7, 43)
LINEAR, ANGULAR, TWIST_COVARIANCE = slice(43, 46), slice(46, 49), slice(49, 85)


def odometry_flat(p_n: np.ndarray, v_b: np.ndarray, w_eb_b: np.ndarray, q_nb: np.ndarray,
                  pose: np.ndarray, twist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``(B, ...)`` of ENU odometry numbers side by side, ``(B, 85)``: ``p_n``, ``v_b``,
    ``w_eb_b``, ``q_nb`` (scalar first, not normalised), the covariances symmetrised; and which
    rows are fit to publish as they are, ``(B,)``: finite, both covariances positive definite (one
    factorisation of each stack of the finite rows; a failure sends the whole batch to the checked
    path, a row that is not finite only itself: its neighbours' covariances are checked still)."""
    count = pose.shape[0]
    flat = np.concatenate((p_n, v_b, w_eb_b, q_nb, symmetrize(pose).reshape(count, 36),
                           symmetrize(twist).reshape(count, 36)), axis=1)
    ok = np.isfinite(flat).all(axis=1)
    finite = flat if ok.all() else flat[ok]
    for block in (finite[:, 13:49], finite[:, 49:85]):
        if not len(block):
            break
        matrices = block.reshape(-1, 6, 6)
        factor = cholesky_or_none(matrices[0] if len(matrices) == 1 else matrices)
        if factor is None or not np.isfinite(factor).all():
            ok[:] = False
            break
    return flat, ok


def unit_rows(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each row of ``q`` ``(B, 4)`` (finite) normalised as
    :func:`sins_ukf_ros.conversions._unit_or_none` normalises one: divided by its largest
    magnitude, then by the square root of ``((w^2 + x^2) + y^2) + z^2``, the same IEEE operations
    in the same order (so the same bits); and which rows are not all zero (the others' numbers
    are not used)."""
    scale = np.abs(q).max(axis=1)
    nonzero = scale > 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        s = q / scale[:, None]
        w, x, y, z = s.T
        norm = np.sqrt(w * w + x * x + y * y + z * z)
        return s / norm[:, None], nonzero


def odometry_table(solution: object) -> tuple[np.ndarray, np.ndarray]:
    """The ENU odometry of a batched ``NavSolution`` ``(B, ...)`` as a table ``(B, 85)`` in the
    message's order (:data:`ODOMETRY_DOUBLES`; the orientation normalised, ``x, y, z, w``), and
    which rows hold an odometry: the rows of
    :func:`sins_ukf_ros.conversions.odometry_fields_batch`, number for number."""
    s = solution
    flat, ok = odometry_flat(s.p_n, s.v_b, s.w_eb_b, s.q_nb, s.cov_pose_n, s.cov_twist_b)  # type: ignore[attr-defined]
    unit, nonzero = unit_rows(flat[:, 9:13])
    table = np.empty((flat.shape[0], ODOMETRY_DOUBLES))
    table[:, POSITION] = flat[:, 0:3]
    table[:, 3:6], table[:, 6] = unit[:, 1:4], unit[:, 0]
    table[:, POSE_COVARIANCE] = flat[:, 13:49]
    table[:, LINEAR], table[:, ANGULAR] = flat[:, 3:6], flat[:, 6:9]
    table[:, TWIST_COVARIANCE] = flat[:, 49:85]
    return table, ok & nonzero
