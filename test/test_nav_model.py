"""The navigation model's state layout, its error-coordinate maps (additive <-> multiplicative
covariances), and the sigma-point propagation in error coordinates against the same through the
states."""

import dataclasses

import numpy as np
import pytest

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core import state as state_module
from sins_ukf_core.mechanization import INTEGRATORS, QUATERNION_NORM_VARIANCE, MeasurementModel, ProcessNoise
from sins_ukf_core.state import (
    ACCEL_BIAS,
    ACCEL_SCALE_FACTOR,
    ATTITUDE,
    ATTITUDE_TREATMENTS,
    GYRO_BIAS,
    GYRO_SCALE_FACTOR,
    POSITION,
    STATE_SIZES,
    VELOCITY,
    StateLayout,
    strapdown_layout,
)
from sins_ukf_core.ukf import SigmaPointFilter

# Where each block sits, written out apart from the code: (state, multiplicative error) slices.
STRAPDOWN_16 = {"r_e": ((0, 3), (0, 3)), "v_e": ((3, 6), (3, 6)), "q_eb": ((6, 10), (6, 9)),
                "f_b": ((10, 13), (9, 12)), "w_ib_b": ((13, 16), (12, 15)), "measured": ((10, 16), (9, 15))}
STRAPDOWN_28 = STRAPDOWN_16 | {"s_a": ((16, 19), (15, 18)), "s_g": ((19, 22), (18, 21)),
                               "b_a": ((22, 25), (21, 24)), "b_g": ((25, 28), (24, 27)),
                               "sensor_errors": ((16, 28), (15, 27))}


def random_covariance(rng, n, batch=()):
    a = rng.standard_normal(batch + (n, n))
    return a @ np.swapaxes(a, -1, -2) + n * np.eye(n)


def random_states(rng, states, batch):
    x = rng.standard_normal((batch, states))
    q_eb = strapdown_layout(states, "additive").state.q_eb
    x[:, q_eb] = quat.normalize(x[:, q_eb])
    return x


def as_pair(s):
    return (s.start, s.stop)


def test_strapdown_layouts_put_every_block_where_the_table_says():
    for states, table in ((16, STRAPDOWN_16), (28, STRAPDOWN_28)):
        multiplicative = strapdown_layout(states, "multiplicative")
        additive = strapdown_layout(states, "additive")
        for name, (state, error) in table.items():
            assert as_pair(multiplicative.state[name]) == state, name
            assert as_pair(multiplicative.error[name]) == error, name
            # Additive: the error coordinates are the state's own.
            assert as_pair(additive.state[name]) == as_pair(additive.error[name]) == state, name
        assert (multiplicative.state_dim, multiplicative.error_dim) == (states, states - 1)
        assert (additive.state_dim, additive.error_dim) == (states, states)
    assert "sensor_errors" not in strapdown_layout(16, "multiplicative")
    assert strapdown_layout(28, "additive") is strapdown_layout(28, "additive")  # built once


def test_the_documented_table_is_the_layout():
    layout = strapdown_layout(28, "multiplicative")
    rows = [line.split() for line in state_module.__doc__.splitlines()]
    rows = [row for row in rows if row and row[0] in layout.state and len(row) > 2]
    assert [row[0] for row in rows] == [block.name for block in layout.blocks]
    for name, state, error, *_ in rows:
        assert state == f"{layout.state[name].start}:{layout.state[name].stop}", name
        assert error == f"{layout.error[name].start}:{layout.error[name].stop}", name


@pytest.mark.parametrize("attitude", ATTITUDE_TREATMENTS)
@pytest.mark.parametrize("states", STATE_SIZES)
def test_blocks_tile_the_state_and_the_error_vector_in_order(states, attitude):
    layout = strapdown_layout(states, attitude)
    state_stop = error_stop = 0
    for block in layout.blocks:
        assert layout.state[block.name] == slice(state_stop, state_stop + block.size)
        assert layout.error[block.name] == slice(error_stop, error_stop + block.error_size(attitude))
        state_stop, error_stop = layout.state[block.name].stop, layout.error[block.name].stop
    assert (state_stop, error_stop) == (layout.state_dim, layout.error_dim)
    for group, first, last in layout.groups:
        assert layout.error[group] == slice(layout.error[first].start, layout.error[last].stop)


def test_a_layout_is_any_list_of_named_blocks():
    # The IMU-as-input mechanization: error [dr, dv, dtheta, b_a, b_g], 15; with scale factors, 21.
    imu_as_input = StateLayout((POSITION, VELOCITY, ATTITUDE, ACCEL_BIAS, GYRO_BIAS), "multiplicative",
                               (("biases", "b_a", "b_g"),))
    assert (imu_as_input.state_dim, imu_as_input.error_dim) == (16, 15)
    assert imu_as_input.error.q_eb == slice(6, 9) and imu_as_input.error.biases == slice(9, 15)
    assert imu_as_input.state.b_g == slice(13, 16)
    with_scale = StateLayout(imu_as_input.blocks + (ACCEL_SCALE_FACTOR, GYRO_SCALE_FACTOR), "multiplicative")
    assert with_scale.error_dim == 21 and with_scale.error.s_g == slice(18, 21)
    scatter = with_scale.vector_scatter()
    assert scatter.shape == (21, 22) and scatter[with_scale.error.q_eb].sum() == 0.0
    assert scatter[:, with_scale.state.q_eb].sum() == 0.0 and scatter.sum() == 18.0


def test_a_layout_refuses_what_it_cannot_place_and_cannot_be_changed():
    with pytest.raises(ValueError, match="repeat"):
        StateLayout((POSITION, POSITION), "multiplicative")
    with pytest.raises(ValueError, match="attitude"):
        StateLayout((POSITION,), "euler")
    for group in (("g", "b_g", "b_a"), ("g", "r_e", "s_a"), ("r_e", "r_e", "v_e")):
        with pytest.raises(ValueError, match="group"):
            StateLayout((POSITION, VELOCITY, ACCEL_BIAS, GYRO_BIAS), "additive", (group,))
    layout = strapdown_layout(16, "multiplicative")
    with pytest.raises(AttributeError):
        layout.state.r_e = slice(1, 4)
    with pytest.raises(dataclasses.FrozenInstanceError):
        layout.attitude = "additive"


# Distinct values per block, so that a wrong slice mixes two of them.
BLOCK_VALUES = {"r_e": earth.geodetic_to_ecef(0.7, 0.2, 100.0), "v_e": np.array([1.0, 2.0, 3.0]),
                "q_eb": quat.exp(np.array([0.3, -0.2, 0.5])), "f_b": np.array([0.1, 0.2, 9.8]),
                "w_ib_b": np.array([0.01, 0.02, 0.03]), "s_a": np.array([1e-3, 2e-3, 3e-3]),
                "s_g": np.array([4e-3, 5e-3, 6e-3]), "b_a": np.array([0.04, 0.05, 0.06]),
                "b_g": np.array([7e-3, 8e-3, 9e-3])}
NOISE_DENSITIES = {"v_e": 0.1, "q_eb": 0.2, "f_b": 0.3, "w_ib_b": 0.4, "s_a": 0.5, "s_g": 0.5, "b_a": 0.6,
                   "b_g": 0.7}


@pytest.mark.parametrize("attitude", ATTITUDE_TREATMENTS)
@pytest.mark.parametrize("states", STATE_SIZES)
def test_the_model_reads_and_writes_each_block_by_its_name(states, attitude):
    d = NOISE_DENSITIES
    noise = ProcessNoise(velocity_m_s_per_sqrt_s=d["v_e"], attitude_rad_per_sqrt_s=d["q_eb"],
                         specific_force_m_s2_per_sqrt_s=d["f_b"], angular_rate_rad_s_per_sqrt_s=d["w_ib_b"],
                         scale_factor_per_sqrt_s=d["s_a"], accel_bias_m_s2_per_sqrt_s=d["b_a"],
                         gyro_bias_rad_s_per_sqrt_s=d["b_g"])
    model = MeasurementModel(states, attitude, noise=noise)
    s, v = model.layout.state, BLOCK_VALUES
    x = np.zeros(states)
    for block in model.layout.blocks:
        x[s[block.name]] = v[block.name]
    if states == 16:
        expected = np.concatenate((v["f_b"], v["w_ib_b"]))
    else:
        expected = np.concatenate(((1.0 + v["s_a"]) * v["f_b"] + v["b_a"],
                                   (1.0 + v["s_g"]) * v["w_ib_b"] + v["b_g"]))
    np.testing.assert_array_equal(model.measure(x), expected)
    moved = model.propagate(x, 0.01)
    for block in model.layout.blocks[3:]:  # random walks: held over a step
        np.testing.assert_array_equal(moved[s[block.name]], v[block.name])
    np.testing.assert_allclose(moved[s.r_e], v["r_e"] + 0.01 * v["v_e"], rtol=0, atol=1e-3)
    q = np.diag(model.process_noise(x, 1.0))
    for block in model.layout.blocks:
        if not block.rotation:
            variance = d.get(block.name, 0.0) ** 2  # no position noise
            np.testing.assert_allclose(q[model.layout.error[block.name]], variance, rtol=1e-15)


@pytest.mark.parametrize("states", [16, 28])
def test_error_covariance_of_a_leading_block_equals_the_full_map(states):
    rng = np.random.default_rng(1)
    model = MeasurementModel(states, "additive")
    x = random_states(rng, states, 5)
    p = random_covariance(rng, states, (5,))
    full = model.error_covariance(x, p)
    # Position, velocity and attitude: 9 multiplicative error components from 10 additive ones.
    nav, nav_additive = model.multiplicative_layout.error.q_eb.stop, model.layout.error.q_eb.stop
    np.testing.assert_allclose(model.error_covariance(x, p[..., :nav_additive, :nav_additive], size=nav),
                               full[..., :nav, :nav], rtol=1e-12, atol=1e-12)
    multiplicative = MeasurementModel(states, "multiplicative")
    leading = multiplicative.error_covariance(x, p[..., 1:, 1:], size=nav)
    np.testing.assert_array_equal(leading, p[..., 1:nav + 1, 1:nav + 1])


@pytest.mark.parametrize("attitude", ["additive", "multiplicative"])
def test_filter_covariance_inverts_error_covariance_correlations_included(attitude):
    rng = np.random.default_rng(2)
    model = MeasurementModel(28, attitude)
    x = random_states(rng, 28, 4)
    p_err = random_covariance(rng, 27, (4,))
    np.testing.assert_allclose(model.error_covariance(x, model.filter_covariance(x, p_err)), p_err,
                               rtol=1e-9, atol=1e-9)


def test_additive_filter_covariance_maps_attitude_onto_the_quaternion_tangent():
    # dtheta = 0.1 rad about body z: dq = 1/2 q o [0, 0, 0, 0.1]; its variance lies along that direction.
    model = MeasurementModel(16, "additive")
    q_eb, theta = model.layout.state.q_eb, model.multiplicative_layout.error.q_eb
    x = np.zeros(16)
    x[q_eb] = quat.exp(np.array([0.3, -0.2, 0.5]))
    p_err = np.eye(15)
    p_err[theta, theta] = np.diag([0.0, 0.0, 0.01])
    p_q = model.filter_covariance(x, p_err)[q_eb, q_eb]
    direction = quat.multiply(x[q_eb], np.array([0.0, 0.0, 0.0, 1.0])) * 0.5
    norm_part = QUATERNION_NORM_VARIANCE * np.outer(x[q_eb], x[q_eb])
    np.testing.assert_allclose(p_q, 0.01 * np.outer(direction, direction) + norm_part, atol=1e-15)


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize(("states", "attitude", "batch"),
                         [(16, "multiplicative", ()), (28, "multiplicative", (3,)), (16, "additive", (2,))])
def test_propagation_in_error_coordinates_equals_propagation_through_the_states(integrator, states, attitude,
                                                                               batch):
    # A wide cloud (attitude errors of radians, 300 m/s, 2 rad/s) so that a wrong cancellation
    # or a dropped term shows far above rounding.
    rng = np.random.default_rng(5)
    model = MeasurementModel(states, attitude, integrator)
    s = model.layout.state
    x = np.zeros(batch + (states,))
    x[..., s.r_e] = earth.geodetic_to_ecef(0.7, 0.2, 100.0) + 100.0 * rng.standard_normal(batch + (3,))
    x[..., s.v_e] = 50.0 * rng.standard_normal(batch + (3,))
    x[..., s.q_eb] = quat.normalize(rng.standard_normal(batch + (4,)))
    x[..., s.q_eb.stop:] = rng.standard_normal(batch + (states - s.q_eb.stop,))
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
    additive = MeasurementModel(28, "additive", noise=noise)
    multiplicative = MeasurementModel(28, "multiplicative", noise=noise)
    x = random_states(rng, 28, 3)
    dt = 0.01
    expected = additive.filter_covariance(x, multiplicative.process_noise(x, dt))
    np.testing.assert_allclose(additive.process_noise(x, dt), expected, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(additive.process_noise(x[0], dt), expected[0], rtol=1e-12, atol=1e-18)
