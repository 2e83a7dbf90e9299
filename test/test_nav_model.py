"""Error-coordinate maps of the navigation model: additive <-> multiplicative covariances, and the
sigma-point propagation in error coordinates against the same through the states."""

import numpy as np
import pytest

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.nav_model import INTEGRATORS, QUATERNION_NORM_VARIANCE, NavModel, ProcessNoise
from sins_ukf_core.ukf import SigmaPointFilter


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


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize(("states", "attitude", "batch"),
                         [(16, "multiplicative", ()), (28, "multiplicative", (3,)), (16, "additive", (2,))])
def test_propagation_in_error_coordinates_equals_propagation_through_the_states(integrator, states, attitude,
                                                                               batch):
    # A wide cloud (attitude errors of radians, 300 m/s, 2 rad/s) so that a wrong cancellation
    # or a dropped term shows far above rounding.
    rng = np.random.default_rng(5)
    model = NavModel(states, attitude, integrator)
    x = np.zeros(batch + (states,))
    x[..., 0:3] = earth.geodetic_to_ecef(0.7, 0.2, 100.0) + 100.0 * rng.standard_normal(batch + (3,))
    x[..., 3:6] = 50.0 * rng.standard_normal(batch + (3,))
    x[..., 6:10] = quat.normalize(rng.standard_normal(batch + (4,)))
    x[..., 10:] = rng.standard_normal(batch + (states - 10,))
    sigma = SigmaPointFilter(model.error_dim, model.retract, model.local)
    offsets = sigma.sigma_offsets(0.3 * random_covariance(rng, model.error_dim, batch))
    dt = 0.05
    centre, errors = model.propagate_errors(x, offsets, dt)
    points = model.propagate_sigma_points(model.retract(x, offsets), dt)
    # ECEF positions are ~6.4e6 m: differences of them round at ~1e-9 m
    np.testing.assert_allclose(centre, points[..., 0, :], rtol=0, atol=2e-9)
    np.testing.assert_allclose(errors, model.local(points[..., 0, :], points), rtol=0, atol=2e-9)


def test_additive_process_noise_is_the_multiplicative_one_mapped_onto_the_quaternion():
    rng = np.random.default_rng(6)
    noise = ProcessNoise(velocity_m_s_per_sqrt_s=0.1, attitude_rad_per_sqrt_s=0.02)
    additive = NavModel(28, "additive", noise=noise)
    multiplicative = NavModel(28, "multiplicative", noise=noise)
    x = random_states(rng, 28, 3)
    dt = 0.01
    expected = additive.filter_covariance(x, multiplicative.process_noise(x, dt))
    np.testing.assert_allclose(additive.process_noise(x, dt), expected, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(additive.process_noise(x[0], dt), expected[0], rtol=1e-12, atol=1e-18)
