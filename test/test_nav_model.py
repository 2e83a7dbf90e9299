"""Error-coordinate maps of the navigation model: additive <-> multiplicative covariances."""

import numpy as np
import pytest

from sins_ukf_core import quaternion as quat
from sins_ukf_core.nav_model import QUATERNION_NORM_VARIANCE, NavModel


def random_covariance(rng, n, batch=()):
    a = rng.standard_normal(batch + (n, n))
    return a @ np.swapaxes(a, -1, -2) + n * np.eye(n)


def random_states(rng, states, batch):
    x = rng.standard_normal((batch, states))
    x[:, 6:10] = quat.normalize(x[:, 6:10])
    return x


@pytest.mark.parametrize("states", [16, 28])
def test_error_covariance_of_a_leading_block_equals_the_full_map(states):
    rng = np.random.default_rng(1)
    model = NavModel(states, "additive")
    x = random_states(rng, states, 5)
    p = random_covariance(rng, states, (5,))
    full = model.error_covariance(x, p)
    np.testing.assert_allclose(model.error_covariance(x, p[..., :10, :10], size=9), full[..., :9, :9],
                               rtol=1e-12, atol=1e-12)
    multiplicative = NavModel(states, "multiplicative")
    leading = multiplicative.error_covariance(x, p[..., 1:, 1:], size=9)
    np.testing.assert_array_equal(leading, p[..., 1:10, 1:10])


@pytest.mark.parametrize("attitude", ["additive", "multiplicative"])
def test_filter_covariance_inverts_error_covariance_correlations_included(attitude):
    rng = np.random.default_rng(2)
    model = NavModel(28, attitude)
    x = random_states(rng, 28, 4)
    p_err = random_covariance(rng, 27, (4,))
    np.testing.assert_allclose(model.error_covariance(x, model.filter_covariance(x, p_err)), p_err,
                               rtol=1e-9, atol=1e-9)


def test_additive_filter_covariance_maps_attitude_onto_the_quaternion_tangent():
    # dtheta = 0.1 rad about body z: dq = 1/2 q o [0, 0, 0, 0.1]; its variance lies along that direction.
    model = NavModel(16, "additive")
    x = np.zeros(16)
    x[6:10] = quat.exp(np.array([0.3, -0.2, 0.5]))
    p_err = np.diag([1.0] * 6 + [0.0, 0.0, 0.01] + [1.0] * 6)
    p_q = model.filter_covariance(x, p_err)[6:10, 6:10]
    direction = quat.multiply(x[6:10], np.array([0.0, 0.0, 0.0, 1.0])) * 0.5
    norm_part = QUATERNION_NORM_VARIANCE * np.outer(x[6:10], x[6:10])
    np.testing.assert_allclose(p_q, 0.01 * np.outer(direction, direction) + norm_part, atol=1e-15)
