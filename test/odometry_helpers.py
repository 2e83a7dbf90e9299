"""Comparing odometry that two code paths made from the same filter state, within their rounding.

The batched outputs (``EstimatorRunner.outputs_of``: the node's batches, ``process_bag``'s chunks)
and the one-message outputs evaluate the same formulas on the same states, but as matrix products
of other shapes. OpenBLAS picks its kernels by CPU at run time (``OPENBLAS_CORETYPE`` forces
one), and a kernel is free to sum a product's terms in its own order, with or without fused
multiply-adds, and differently for a ``(3,)`` vector than for a ``(10, 3)`` stack. So the two
paths agree to rounding, not bit for bit, and how far apart they may be follows from the
products involved (``u`` = ``eps / 2``, unit roundoff; a sum of ``n`` products is within
``n u`` of exact times the sum of the products' magnitudes):

- position ``p_n = (r_e - origin) @ C_en``: one 3-term product per component of the same
  difference, so each path is within ``3 u |d|_1 <= 3 u sqrt(3) |p_n|`` of exact, and the
  two within twice that: :data:`POSITION_ULPS` ulp of ``|p_n|``;
- orientation ``q_nb = q_ne o q_eb`` and the twist ``v_b = v_e C_eb``, ``w_eb_b``: 3- and
  4-term products of unit quaternions and rotation matrices, within a few ulp of the largest
  component: :data:`VECTOR_ULPS` ulp of the vector's largest magnitude (the rotation matrix
  from the quaternion's outer product adds a 16-term product);
- covariances ``J P J^T`` (12 x 15 x 15): each entry sums 225 products, so each path is within
  ``2 * 15 u`` of exact relative to ``(|J| |P| |J|^T)``, whose entries are at most the largest
  covariance entry times ``|J|^2`` (rotation blocks of norm 1, ``[v_b x]`` of the body velocity,
  small here): :data:`COVARIANCE_ULPS` ulp of the largest entry covers that with a margin
  of about 30 for ``|J|``. A small cross term is a difference of large products, so the
  bound is relative to the matrix, not to the entry. With the IMU as the mechanization's input
  (15, 21 states) the ``P`` here is itself a product ``J_1 P_f J_1^T`` (``output_covariance``:
  the filter's own components, and the corrected readings from their biases and scale
  factors), each row of ``J_1`` with at most two non-zero entries, so at most 4 non-zero
  products an entry: ``2 * 4 u`` more, 38 against 30, which leaves a margin of about 27.

Anything beyond these is a real divergence (another state, another formula), not rounding.
The states behind the outputs are compared bit for bit where both paths step with the same
code (the steps themselves do not depend on the batch).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sins_ukf_ros import conversions as cv

EPS = float(np.finfo(float).eps)
POSITION_ULPS = 8.0
"""Tolerance of the position in ulp of ``|p_n|`` (derived above: ``4 * sqrt(3) = 6.9``)."""
VECTOR_ULPS = 32.0
"""Tolerance of orientation, linear and angular velocity in ulp of the vector's largest entry."""
COVARIANCE_ULPS = 1024.0
"""Tolerance of a 6x6 covariance in ulp of its largest entry (derived above: ``30 * 30``)."""


def odometry_numbers(odometry: Any) -> dict[str, np.ndarray]:
    """The numbers of an ``OdometryFields`` or a ``nav_msgs/Odometry``-like message, as arrays."""
    if isinstance(odometry, cv.OdometryFields):
        x, y, z, w = odometry.orientation
        return {"position": np.array(odometry.position), "q": np.array([w, x, y, z]),
                "linear": np.array(odometry.linear), "angular": np.array(odometry.angular),
                "pose_covariance": np.array(odometry.pose_covariance).reshape(6, 6),
                "twist_covariance": np.array(odometry.twist_covariance).reshape(6, 6)}
    return cv.odometry_from_msg(odometry)


def assert_same_odometry_to_rounding(got: Any, want: Any) -> None:
    """``got`` and ``want`` (``OdometryFields`` or messages) are the same odometry to the rounding
    of the products that make it (module docstring); ``want`` sets the scale."""
    a, b = odometry_numbers(got), odometry_numbers(want)
    scale = np.linalg.norm(b["position"])
    np.testing.assert_allclose(a["position"], b["position"], rtol=0, atol=POSITION_ULPS * EPS * scale,
                               err_msg="position")
    for key in ("q", "linear", "angular"):
        atol = VECTOR_ULPS * EPS * np.abs(b[key]).max()
        np.testing.assert_allclose(a[key], b[key], rtol=0, atol=atol, err_msg=key)
    for key in ("pose_covariance", "twist_covariance"):
        atol = COVARIANCE_ULPS * EPS * np.abs(b[key]).max()
        np.testing.assert_allclose(a[key], b[key], rtol=0, atol=atol, err_msg=key)
