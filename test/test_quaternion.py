"""Quaternion convention (Hamilton, scalar first, q_ab maps b to a) on hand-computed cases."""

import numpy as np
import pytest

from sins_ukf_core import quaternion as quat

H = np.sqrt(0.5)
# 90 degrees about x, y, z: [cos 45, sin 45 * axis].
Q90 = {"x": np.array([H, H, 0, 0]), "y": np.array([H, 0, H, 0]), "z": np.array([H, 0, 0, H])}
# Where each rotation sends the unit vectors, by the right-hand rule.
IMAGES = {
    "x": {(1, 0, 0): (1, 0, 0), (0, 1, 0): (0, 0, 1), (0, 0, 1): (0, -1, 0)},
    "y": {(1, 0, 0): (0, 0, -1), (0, 1, 0): (0, 1, 0), (0, 0, 1): (1, 0, 0)},
    "z": {(1, 0, 0): (0, 1, 0), (0, 1, 0): (-1, 0, 0), (0, 0, 1): (0, 0, 1)},
}


@pytest.mark.parametrize("axis", "xyz")
def test_ninety_degrees_about_each_axis(axis):
    q = Q90[axis]
    for v, image in IMAGES[axis].items():
        np.testing.assert_allclose(quat.rotate(q, np.array(v, float)), image, atol=1e-15)
        np.testing.assert_allclose(quat.to_dcm(q) @ np.array(v, float), image, atol=1e-15)
    rotvec = {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}[axis]
    np.testing.assert_allclose(quat.exp(np.pi / 2 * np.array(rotvec, float)), q, atol=1e-15)
    np.testing.assert_allclose(quat.log(q), np.pi / 2 * np.array(rotvec, float), atol=1e-15)


def test_hamilton_units():
    one, i, j, k = np.eye(4)
    np.testing.assert_array_equal(quat.multiply(i, j), k)
    np.testing.assert_array_equal(quat.multiply(j, k), i)
    np.testing.assert_array_equal(quat.multiply(k, i), j)
    np.testing.assert_array_equal(quat.multiply(j, i), -k)
    for unit in (i, j, k):
        np.testing.assert_array_equal(quat.multiply(unit, unit), -one)


def test_composition_order():
    # q_ac = q_ab o q_bc: first z (c to b), then x (b to a). x_c -> y_b (by z) -> z_a (by x).
    q_ab, q_bc = Q90["x"], Q90["z"]
    q_ac = quat.multiply(q_ab, q_bc)
    np.testing.assert_allclose(quat.rotate(q_ac, [1.0, 0, 0]), [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(quat.rotate(q_ab, quat.rotate(q_bc, [1.0, 0, 0])), [0, 0, 1], atol=1e-15)
    # The other order gives a different image: x_c -> x_b (by x) -> y_a (by z).
    np.testing.assert_allclose(quat.rotate(quat.multiply(q_bc, q_ab), [1.0, 0, 0]), [0, 1, 0], atol=1e-15)


def test_conjugate_inverts_and_dcm_round_trip():
    rng = np.random.default_rng(3)
    q = quat.exp(rng.normal(size=(50, 3)))
    np.testing.assert_allclose(quat.multiply(q, quat.conjugate(q)), np.tile([1.0, 0, 0, 0], (50, 1)),
                               atol=1e-15)
    np.testing.assert_allclose(quat.from_dcm(quat.to_dcm(q)), quat.canonical(q), atol=1e-14)
    c = quat.to_dcm(q)
    np.testing.assert_allclose(c @ np.swapaxes(c, -1, -2), np.broadcast_to(np.eye(3), c.shape), atol=1e-14)


def test_exp_log_inverse_including_small_and_near_pi():
    for angle in (0.0, 1e-12, 1e-7, 0.3, 3.0, np.pi - 1e-9):
        v = angle * np.array([2.0, -1.0, 0.5]) / np.linalg.norm([2.0, -1.0, 0.5])
        np.testing.assert_allclose(quat.log(quat.exp(v)), v, atol=1e-12)
    # -q is the same rotation as q.
    q = quat.exp(np.array([0.1, 0.2, -0.3]))
    np.testing.assert_allclose(quat.log(-q), quat.log(q), atol=1e-15)


def test_rpy_convention_matches_rep103():
    # Yaw 90 deg: body x (forward) points North (ENU y).
    x_b, y_b = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    np.testing.assert_allclose(quat.rotate(quat.from_rpy(0, 0, np.pi / 2), x_b), [0, 1, 0], atol=1e-15)
    # Pitch +90 deg: nose down, body x points to -Up.
    np.testing.assert_allclose(quat.rotate(quat.from_rpy(0, np.pi / 2, 0), x_b), [0, 0, -1], atol=1e-15)
    # Roll +90 deg: body y (left) points Up.
    np.testing.assert_allclose(quat.rotate(quat.from_rpy(np.pi / 2, 0, 0), y_b), [0, 0, 1], atol=1e-15)
    rpy = np.array([0.3, -0.4, 2.5])
    np.testing.assert_allclose(quat.to_rpy(quat.from_rpy(*rpy)), rpy, atol=1e-14)


def test_vectorised_broadcast():
    q = quat.exp(np.random.default_rng(0).normal(size=(4, 5, 3)))
    v = np.random.default_rng(1).normal(size=(5, 3))
    out = quat.rotate(q, v)
    assert out.shape == (4, 5, 3)
    np.testing.assert_allclose(out[2, 3], quat.to_dcm(q[2, 3]) @ v[3], atol=1e-14)
    assert quat.multiply(q[0, 0], q).shape == (4, 5, 4)


def test_skew_is_the_cross_product_matrix_and_generates_the_rotation():
    rng = np.random.default_rng(2)
    v, u = rng.normal(size=(4, 3)), rng.normal(size=(4, 3))
    k = quat.skew(v)
    assert k.shape == (4, 3, 3)
    np.testing.assert_allclose((k @ u[..., None])[..., 0], np.cross(v, u), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(k, -np.swapaxes(k, -1, -2))
    # For a small rotation vector, C(exp(v)) = I + [v x] to first order.
    small = 1e-7 * v[0]
    np.testing.assert_allclose(quat.to_dcm(quat.exp(small)), np.eye(3) + quat.skew(small), rtol=0, atol=1e-13)
