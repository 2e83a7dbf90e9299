"""The navigation models' state layouts (both formulations: the IMU as measurement, 16 and 28
states; as input, 15 and 21), their error-coordinate maps (additive <-> multiplicative
covariances), and the sigma-point propagation in error coordinates against the same through the
states."""

import dataclasses
import re

import numpy as np
import pytest

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core import state as state_module
from sins_ukf_core.mechanization import (
    INTEGRATORS,
    QUATERNION_NORM_VARIANCE,
    InputModel,
    MeasurementModel,
    ProcessNoise,
)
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
# The IMU-as-input layouts: the carried blocks (the last reading and its variance) have no error
# components, so their error slices are empty, at the end of the error vector.
_NAVIGATION = {"r_e": ((0, 3), (0, 3)), "v_e": ((3, 6), (3, 6)), "q_eb": ((6, 10), (6, 9))}
STRAPDOWN_15 = _NAVIGATION | {"b_a": ((10, 13), (9, 12)), "b_g": ((13, 16), (12, 15)),
                              "sensor_errors": ((10, 16), (9, 15)),
                              "accel_b": ((16, 19), (15, 15)), "gyro_b": ((19, 22), (15, 15)),
                              "accel_var": ((22, 25), (15, 15)), "gyro_var": ((25, 28), (15, 15)),
                              "reading": ((16, 22), (15, 15)), "reading_variance": ((22, 28), (15, 15))}
STRAPDOWN_21 = _NAVIGATION | {"s_a": ((10, 13), (9, 12)), "s_g": ((13, 16), (12, 15)),
                              "b_a": ((16, 19), (15, 18)), "b_g": ((19, 22), (18, 21)),
                              "sensor_errors": ((10, 22), (9, 21)),
                              "accel_b": ((22, 25), (21, 21)), "gyro_b": ((25, 28), (21, 21)),
                              "accel_var": ((28, 31), (21, 21)), "gyro_var": ((31, 34), (21, 21)),
                              "reading": ((22, 28), (21, 21)), "reading_variance": ((28, 34), (21, 21))}
CARRIED = ("accel_b", "gyro_b", "accel_var", "gyro_var", "reading", "reading_variance")
# (state dim, multiplicative error dim) of each count: the input formulation counts error states.
DIMENSIONS = {16: (16, 15), 28: (28, 27), 15: (28, 15), 21: (34, 21)}


def make_model(states, attitude="multiplicative", integrator="second_order", noise=None):
    """The formulation that has ``states``: the IMU as measurement (16, 28) or as input (15, 21)."""
    model = MeasurementModel if states in (16, 28) else InputModel
    return model(states, attitude, integrator, noise)


def random_covariance(rng, n, batch=()):
    a = rng.standard_normal(batch + (n, n))
    return a @ np.swapaxes(a, -1, -2) + n * np.eye(n)


def random_states(rng, states, batch):
    layout = strapdown_layout(states, "additive")
    x = rng.standard_normal((batch, layout.state_dim))
    q_eb = layout.state.q_eb
    x[:, q_eb] = quat.normalize(x[:, q_eb])
    return x


def as_pair(s):
    return (s.start, s.stop)


def test_strapdown_layouts_put_every_block_where_the_table_says():
    for states, table in ((16, STRAPDOWN_16), (28, STRAPDOWN_28), (15, STRAPDOWN_15), (21, STRAPDOWN_21)):
        multiplicative = strapdown_layout(states, "multiplicative")
        additive = strapdown_layout(states, "additive")
        state_dim, error_dim = DIMENSIONS[states]
        for name, (state, error) in table.items():
            assert as_pair(multiplicative.state[name]) == state, name
            assert as_pair(multiplicative.error[name]) == error, name
            assert as_pair(additive.state[name]) == state, name
            if name in CARRIED:  # no error components in either treatment
                assert as_pair(additive.error[name]) == (error_dim + 1, error_dim + 1), name
            else:  # additive: the error coordinates are the state's own
                assert as_pair(additive.error[name]) == state, name
        assert (multiplicative.state_dim, multiplicative.error_dim) == (state_dim, error_dim)
        assert (additive.state_dim, additive.error_dim) == (state_dim, error_dim + 1)
    assert "sensor_errors" not in strapdown_layout(16, "multiplicative")
    assert "s_a" not in strapdown_layout(15, "multiplicative")
    assert "f_b" not in strapdown_layout(21, "additive")
    assert strapdown_layout(28, "additive") is strapdown_layout(28, "additive")  # built once


def documented_tables():
    """The simple tables of state.py's docstring, each a list of ``(block, state, error, width)``
    rows (``error`` "-" for a carried block), in order."""
    lines = state_module.__doc__.splitlines()
    borders = [i for i, line in enumerate(lines) if re.fullmatch(r"=+( +=+)+", line.strip())]
    assert len(borders) % 3 == 0, "a table is a top border, a header, a border, rows, a bottom border"
    tables = []
    for top, header, bottom in zip(borders[::3], borders[1::3], borders[2::3], strict=True):
        assert header - top == 2, "one header line"
        tables.append([tuple(line.split()[:3]) for line in lines[header + 1:bottom]])
    return tables


def test_the_documented_tables_are_the_layouts():
    # Each table in the docstring lists the blocks of one layout (the largest of its formulation)
    # with their slices; the smaller layout of the same formulation has a subset of those blocks,
    # in the same order and of the same sizes (its slices then follow from the tiling, checked in
    # test_blocks_tile_the_state_and_the_error_vector_in_order).
    documented = {}
    for rows in documented_tables():
        names = [row[0] for row in rows]
        matches = [n for n in STATE_SIZES
                   if [b.name for b in strapdown_layout(n, "multiplicative").blocks] == names]
        assert len(matches) == 1, f"a table lists the blocks of no layout, or of several: {names}"
        layout = strapdown_layout(matches[0], "multiplicative")
        for name, state, error in rows:
            assert state == f"{layout.state[name].start}:{layout.state[name].stop}", name
            empty = layout.error[name].start == layout.error[name].stop
            assert error == ("-" if empty else f"{layout.error[name].start}:{layout.error[name].stop}"), name
        documented[matches[0]] = rows
    assert set(documented) == {28, 21}, "one table per formulation, of its largest layout"
    for small, large in ((16, 28), (15, 21)):
        widths = {}
        for name, state, error in documented[large]:
            begin, end = state.split(":")
            error_width = 0 if error == "-" else int(error.split(":")[1]) - int(error.split(":")[0])
            widths[name] = (int(end) - int(begin), error_width)
        layout = strapdown_layout(small, "multiplicative")
        names = [b.name for b in layout.blocks]
        assert names == [name for name, *_ in documented[large] if name in names], small
        for block in layout.blocks:
            assert widths[block.name] == (block.size, block.error_size("multiplicative")), block.name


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
                "b_g": np.array([7e-3, 8e-3, 9e-3]), "accel_b": np.array([0.3, -0.2, 9.7]),
                "gyro_b": np.array([0.2, 0.1, -0.3]), "accel_var": np.array([1e-2, 2e-2, 3e-2]),
                "gyro_var": np.array([1e-4, 2e-4, 3e-4])}
NOISE_DENSITIES = {"v_e": 0.1, "q_eb": 0.2, "f_b": 0.3, "w_ib_b": 0.4, "s_a": 0.5, "s_g": 0.5, "b_a": 0.6,
                   "b_g": 0.7}
# Interval bounds: offsets of the rates from the state's (the measurement formulation), raw
# readings (the input one).
START, END = np.array([0.5, -0.4, 0.3, 0.02, -0.01, 0.03]), np.array([-0.2, 0.6, 0.1, -0.03, 0.04, 0.01])
READING_START = np.array([0.4, -0.1, 9.6, 0.3, -0.2, 0.1])
READING_END = np.array([0.5, 0.2, 9.9, 0.25, -0.1, 0.2])


def distinct_noise():
    d = NOISE_DENSITIES
    return ProcessNoise(velocity_m_s_per_sqrt_s=d["v_e"], attitude_rad_per_sqrt_s=d["q_eb"],
                        specific_force_m_s2_per_sqrt_s=d["f_b"], angular_rate_rad_s_per_sqrt_s=d["w_ib_b"],
                        scale_factor_per_sqrt_s=d["s_a"], accel_bias_m_s2_per_sqrt_s=d["b_a"],
                        gyro_bias_rad_s_per_sqrt_s=d["b_g"])


def state_of_block_values(model):
    x = np.zeros(model.layout.state_dim)
    for block in model.layout.blocks:
        x[model.layout.state[block.name]] = BLOCK_VALUES[block.name]
    return x


def check_process_noise_by_block(model, x):
    q = np.diag(model.process_noise(x, 1.0))
    for block in model.layout.blocks:
        if not block.rotation:
            variance = NOISE_DENSITIES.get(block.name, 0.0) ** 2  # no position noise
            np.testing.assert_allclose(q[model.layout.error[block.name]], variance, rtol=1e-15)


@pytest.mark.parametrize("attitude", ATTITUDE_TREATMENTS)
@pytest.mark.parametrize("states", [16, 28])
def test_the_measurement_model_reads_and_writes_each_block_by_its_name(states, attitude):
    model = MeasurementModel(states, attitude, noise=distinct_noise())
    s, v = model.layout.state, BLOCK_VALUES
    x = state_of_block_values(model)
    if states == 16:
        expected = np.concatenate((v["f_b"], v["w_ib_b"]))
    else:  # eq. 8 without the noise
        expected = np.concatenate(((1.0 + v["s_a"]) * v["f_b"] + v["b_a"],
                                   (1.0 + v["s_g"]) * v["w_ib_b"] + v["b_g"]))
    np.testing.assert_array_equal(model.measure(x), expected)
    # The interval's rates: the state's plus the offsets at its bounds.
    f0, f1, w0, w1 = model.interval_readings(x, START, END)
    np.testing.assert_array_equal(np.concatenate((f0, w0)), np.concatenate((v["f_b"], v["w_ib_b"])) + START)
    np.testing.assert_array_equal(np.concatenate((f1, w1)), np.concatenate((v["f_b"], v["w_ib_b"])) + END)
    moved = model.propagate(x, 0.01, START, END)
    for block in model.layout.blocks[3:]:  # random walks: held over a step
        np.testing.assert_array_equal(moved[s[block.name]], v[block.name])
    np.testing.assert_allclose(moved[s.r_e], v["r_e"] + 0.01 * v["v_e"], rtol=0, atol=1e-3)
    check_process_noise_by_block(model, x)


@pytest.mark.parametrize("attitude", ATTITUDE_TREATMENTS)
@pytest.mark.parametrize("states", [15, 21])
def test_the_input_model_reads_and_writes_each_block_by_its_name(states, attitude):
    model = InputModel(states, attitude, noise=distinct_noise())
    s, v = model.layout.state, BLOCK_VALUES
    x = state_of_block_values(model)
    # Eq. 8 without the noise, inverted: f = (y_a - b_a) / (1 + s_a), w = (y_g - b_g) / (1 + s_g).
    scale_a, scale_g = (1.0 + v["s_a"], 1.0 + v["s_g"]) if states == 21 else (1.0, 1.0)

    def corrected(y):
        return np.concatenate(((y[:3] - v["b_a"]) / scale_a, (y[3:] - v["b_g"]) / scale_g))

    f0, f1, w0, w1 = model.interval_readings(x, READING_START, READING_END)
    np.testing.assert_allclose(np.concatenate((f0, w0)), corrected(READING_START), rtol=1e-15)
    np.testing.assert_allclose(np.concatenate((f1, w1)), corrected(READING_END), rtol=1e-15)
    reading = np.concatenate((v["accel_b"], v["gyro_b"]))
    sensor_errors = np.concatenate([v[name] for name in ("s_a", "s_g", "b_a", "b_g") if name in model.layout])
    out = model.output_state(x)
    np.testing.assert_array_equal(out[:10], x[:10])
    np.testing.assert_allclose(out[10:16], corrected(reading), rtol=1e-15)
    np.testing.assert_array_equal(out[16:], sensor_errors)
    moved = model.propagate(x, 0.01, READING_START, READING_END)
    np.testing.assert_array_equal(moved[s.reading], READING_END)  # the next interval starts there
    for block in model.layout.blocks[3:]:  # random walks held, the reading's variance kept
        if block.name not in ("accel_b", "gyro_b"):
            np.testing.assert_array_equal(moved[s[block.name]], v[block.name])
    np.testing.assert_allclose(moved[s.r_e], v["r_e"] + 0.01 * v["v_e"], rtol=0, atol=1e-3)
    check_process_noise_by_block(model, x)
    # The readings' noise, R T per axis, is a random walk of velocity (ECEF axes) and attitude
    # (body axes): a body-axis accelerometer noise that is not isotropic turns with C_eb; an
    # isotropic one (the configured noise; one filter, multiplicative: a cached pattern) does not.
    dt, interval = 0.01, 0.005
    for r in (np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]) * 2e-4, np.diag([3.0, 3.0, 3.0, 4.0, 5.0, 6.0]) * 2e-4):
        density = r * interval
        for _ in range(2):  # the second call of the same covariance is the cached one
            added = model.reading_noise(x, dt, r, interval) - model.process_noise(x, dt)
        error = model.multiplicative_layout.error
        if attitude == "additive":
            added = model.error_covariance(x, added, size=error.q_eb.stop)
        c_eb = quat.to_dcm(v["q_eb"])
        # The process noise subtracted above is ~1e-4 (0.2^2 dt): its rounding, ~1e-20, stays in the
        # difference (and in the additive treatment goes through the quaternion and back).
        np.testing.assert_allclose(added[error.v_e, error.v_e], dt * c_eb @ density[:3, :3] @ c_eb.T,
                                   rtol=1e-12, atol=1e-19)
        np.testing.assert_allclose(added[error.q_eb, error.q_eb], dt * density[3:, 3:], rtol=1e-9, atol=1e-19)
        assert np.abs(added[error.r_e]).max() == 0.0


@pytest.mark.parametrize("states", STATE_SIZES)
def test_error_covariance_of_a_leading_block_equals_the_full_map(states):
    rng = np.random.default_rng(1)
    model = make_model(states, "additive")
    x = random_states(rng, states, 5)
    p = random_covariance(rng, model.error_dim, (5,))
    full = model.error_covariance(x, p)
    # Position, velocity and attitude: 9 multiplicative error components from 10 additive ones.
    nav, nav_additive = model.multiplicative_layout.error.q_eb.stop, model.layout.error.q_eb.stop
    np.testing.assert_allclose(model.error_covariance(x, p[..., :nav_additive, :nav_additive], size=nav),
                               full[..., :nav, :nav], rtol=1e-12, atol=1e-12)
    multiplicative = make_model(states, "multiplicative")
    leading = multiplicative.error_covariance(x, p[..., 1:, 1:], size=nav)
    np.testing.assert_array_equal(leading, p[..., 1:nav + 1, 1:nav + 1])


@pytest.mark.parametrize("states", [28, 21])
@pytest.mark.parametrize("attitude", ["additive", "multiplicative"])
def test_filter_covariance_inverts_error_covariance_correlations_included(attitude, states):
    rng = np.random.default_rng(2)
    model = make_model(states, attitude)
    x = random_states(rng, states, 4)
    p_err = random_covariance(rng, model.multiplicative_layout.error_dim, (4,))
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


# Spread of the test cloud per block (1 where the spread is the wide default): the input
# formulation divides the readings by 1 + s, so its scale factors and biases keep to percent-level
# errors; everything else spreads wide.
CLOUD_SCALE = {"s_a": 0.002, "s_g": 0.002, "b_a": 0.02, "b_g": 0.002}
PROPAGATION_BATCHES = {(16, "multiplicative"): (), (16, "additive"): (2,), (28, "multiplicative"): (3,),
                       (28, "additive"): (), (15, "multiplicative"): (2,), (15, "additive"): (),
                       (21, "multiplicative"): (), (21, "additive"): (3,)}


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("attitude", ATTITUDE_TREATMENTS)
@pytest.mark.parametrize("states", STATE_SIZES)
def test_propagation_in_error_coordinates_equals_propagation_through_the_states(integrator, states, attitude):
    # A wide cloud (attitude errors of radians, 300 m/s, 2 rad/s) so that a wrong cancellation
    # or a dropped term shows far above rounding; bounds of the interval that differ from each
    # other and from the state's rates, so that a reading taken from the wrong bound shows too.
    rng = np.random.default_rng(5)
    batch = PROPAGATION_BATCHES[states, attitude]
    model = make_model(states, attitude, integrator)
    s, e = model.layout.state, model.layout.error
    x = np.zeros(batch + (model.layout.state_dim,))
    x[..., s.r_e] = earth.geodetic_to_ecef(0.7, 0.2, 100.0) + 100.0 * rng.standard_normal(batch + (3,))
    x[..., s.v_e] = 50.0 * rng.standard_normal(batch + (3,))
    x[..., s.q_eb] = quat.normalize(rng.standard_normal(batch + (4,)))
    reading_scale = np.array([3.0] * 3 + [2.0] * 3)
    gravity_up = np.array([0.0, 0.0, 9.8, 0.0, 0.0, 0.0])
    for name, scale in (("measured", reading_scale), ("reading", reading_scale), ("s_a", 0.01), ("s_g", 0.01),
                        ("b_a", 0.1), ("b_g", 0.01)):
        if name in s:
            x[..., s[name]] = scale * rng.standard_normal(batch + (s[name].stop - s[name].start,))
    if "measured" in s:
        x[..., s.measured] += gravity_up
        start, end = rng.normal(0.0, 0.5, batch + (6,)), rng.normal(0.0, 0.5, batch + (6,))
    else:
        x[..., s.reading] += gravity_up
        x[..., s.reading_variance] = 1e-3
        start = gravity_up + reading_scale * rng.standard_normal(batch + (6,))
        end = gravity_up + reading_scale * rng.standard_normal(batch + (6,))
    scale = np.ones(model.error_dim)
    for name, value in CLOUD_SCALE.items():
        if name in e:
            scale[e[name]] = value
    p = scale[:, None] * (0.3 * random_covariance(rng, model.error_dim, batch)) * scale
    sigma = SigmaPointFilter(model.error_dim, model.retract, model.local)
    offsets = sigma.sigma_offsets(p)
    dt = 0.05
    centre, errors = model.propagate_errors(x, offsets, dt, start, end)
    points = model.propagate_sigma_points(model.retract(x, offsets), dt, start, end)
    # ECEF positions are ~6.4e6 m: differences of them round at ~1e-9 m
    np.testing.assert_allclose(centre, points[..., 0, :], rtol=0, atol=2e-9)
    np.testing.assert_allclose(errors, model.local(points[..., 0, :], points), rtol=0, atol=2e-9)
    # The bounds matter: the same cloud over other bounds ends elsewhere.
    moved_centre, _ = model.propagate_errors(x, offsets, dt, end, start)
    assert np.abs(moved_centre[..., s.v_e] - centre[..., s.v_e]).max() > 1e-3


@pytest.mark.parametrize("states", [28, 21])
def test_additive_process_noise_is_the_multiplicative_one_mapped_onto_the_quaternion(states):
    rng = np.random.default_rng(6)
    noise = ProcessNoise(velocity_m_s_per_sqrt_s=0.1, attitude_rad_per_sqrt_s=0.02)
    additive = make_model(states, "additive", noise=noise)
    multiplicative = make_model(states, "multiplicative", noise=noise)
    x = random_states(rng, states, 3)
    dt = 0.01
    expected = additive.filter_covariance(x, multiplicative.process_noise(x, dt))
    np.testing.assert_allclose(additive.process_noise(x, dt), expected, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(additive.process_noise(x[0], dt), expected[0], rtol=1e-12, atol=1e-18)
