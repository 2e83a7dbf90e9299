"""Truth trajectories: closed forms, kinematic consistency and the filter's Earth model."""

from __future__ import annotations

import numpy as np
import pytest

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.constants import DEG, OMEGA_IE_RAD_S
from sins_ukf_core.sim.trajectories import trajectory_from_config
from sins_ukf_core.sim.trajectory import (
    Manoeuvring,
    Truth,
    UniformAcceleration,
    stationary,
)

LAT_DEG, LON_DEG, H_M = 55.0, 37.0, 200.0


def central_difference(f, t: np.ndarray, h: float) -> np.ndarray:
    return (f(t + h) - f(t - h)) / (2.0 * h)


def model_acceleration_e(truth: Truth) -> np.ndarray:
    """The filter's eq. 6: dv_e/dt = C(q) f_b - 2 Omega_ie v_e + g_e."""
    return (quat.rotate(truth.q_eb, truth.f_b) + earth.coriolis_ecef(truth.v_e)
            + earth.gravity_ecef(truth.r_e))


def quaternion_rate_error(traj, t: np.ndarray, h: float) -> np.ndarray:
    """|dq/dt (finite difference) - 1/2 q o w_eb_b|, (N,)."""
    truth = traj.truth(t)

    def aligned(s: np.ndarray) -> np.ndarray:
        # q and -q are one attitude: take the sign nearest the centre sample's for the difference.
        q = traj.truth(s).q_eb
        return q * np.sign(np.sum(q * truth.q_eb, axis=1, keepdims=True))

    q_dot_fd = central_difference(aligned, t, h)
    w_quat = np.concatenate((np.zeros((len(t), 1)), truth.w_eb_b), axis=1)
    return np.linalg.norm(q_dot_fd - 0.5 * quat.multiply(truth.q_eb, w_quat), axis=1)


def prefix_product(dq: np.ndarray) -> np.ndarray:
    """Cumulative quaternion products dq_0 o dq_1 o ... o dq_k, (N, 4), by a parallel scan."""
    out = dq.copy()
    shift = 1
    while shift < len(out):
        out[shift:] = quat.multiply(out[:-shift], out[shift:])
        shift *= 2
    return out


def angle_between(q_a: np.ndarray, q_b: np.ndarray) -> np.ndarray:
    return np.linalg.norm(quat.log(quat.multiply(quat.conjugate(q_a), q_b)), axis=-1)


# --- uniform acceleration -------------------------------------------------------------------


def test_uniform_acceleration_closed_form_and_derivatives() -> None:
    traj = UniformAcceleration(LAT_DEG, LON_DEG, H_M, v0_enu_m_s=(3.0, -2.0, 1.0),
                               a_enu_m_s2=(12.0, 16.0, 0.0), rpy0_deg=(5.0, -3.0, 30.0))
    t = np.linspace(0.0, 60.0, 41)
    truth = traj.truth(t)
    assert truth.r_e.shape == (41, 3) and truth.q_eb.shape == (41, 4) and truth.t.shape == (41,)
    # Displacement in the start ENU frame, written out independently of the implementation.
    c_en = earth.dcm_ecef_from_enu(LAT_DEG * DEG, LON_DEG * DEG)
    r0_e = earth.geodetic_to_ecef(LAT_DEG * DEG, LON_DEG * DEG, H_M)
    p_n = (truth.r_e - r0_e) @ c_en
    expected = np.outer(t, [3.0, -2.0, 1.0]) + 0.5 * np.outer(t**2, [12.0, 16.0, 0.0])
    np.testing.assert_allclose(p_n, expected, atol=1e-6)
    np.testing.assert_allclose(truth.v_e @ c_en, np.array([3.0, -2.0, 1.0]) + np.outer(t, [12.0, 16.0, 0.0]),
                               atol=1e-9)
    np.testing.assert_allclose(truth.v_e, central_difference(lambda s: traj.truth(s).r_e, t, 1e-2),
                               atol=1e-5)
    dv_dt = central_difference(lambda s: traj.truth(s).v_e, t, 1e-2)
    np.testing.assert_allclose(model_acceleration_e(truth), dv_dt, atol=1e-9)
    # Fixed attitude: roll, pitch, yaw relative to the start ENU frame stay the initial ones.
    q_nb = quat.multiply(quat.conjugate(quat.from_dcm(c_en)), truth.q_eb)
    np.testing.assert_allclose(quat.to_rpy(q_nb), np.tile(np.array([5.0, -3.0, 30.0]) * DEG, (41, 1)),
                               atol=1e-12)


def test_uniform_acceleration_body_rate_kinematics() -> None:
    w_eb_b = np.array([0.3, -0.2, 0.5])
    traj = UniformAcceleration(LAT_DEG, LON_DEG, H_M, rpy0_deg=(10.0, 20.0, 30.0), w_eb_b_rad_s=w_eb_b)
    t = np.linspace(0.0, 5.0, 26)
    truth = traj.truth(t)
    np.testing.assert_allclose(truth.w_eb_b, np.tile(w_eb_b, (26, 1)), atol=1e-15)
    assert np.max(quaternion_rate_error(traj, t[1:-1], 1e-4)) < 1e-7
    # After a full turn about the rate axis the attitude is back to the start.
    period = 2.0 * np.pi / np.linalg.norm(w_eb_b)
    assert angle_between(traj.truth(np.array([period])).q_eb, traj.truth(np.array([0.0])).q_eb)[0] < 1e-12


@pytest.mark.parametrize("lat_deg", [0.0, 55.0, -33.0, 89.0])
def test_stationary_level_imu_reads_gravity_up_and_earth_rate(lat_deg: float) -> None:
    h_m = 500.0
    gamma = earth.normal_gravity_magnitude(lat_deg * DEG, h_m)
    w_ie = OMEGA_IE_RAD_S
    c, s = np.cos(lat_deg * DEG), np.sin(lat_deg * DEG)
    # Yaw 0: body x East, y North, z Up; yaw 90 deg: x North, y West, z Up.
    for yaw_deg, earth_rate_b in ((0.0, [0.0, w_ie * c, w_ie * s]), (90.0, [w_ie * c, 0.0, w_ie * s])):
        traj = stationary(lat_deg, 10.0, h_m, rpy0_deg=(0.0, 0.0, yaw_deg))
        truth = traj.truth(np.array([0.0, 7.0, 100.0]))
        np.testing.assert_allclose(truth.f_b, np.tile([0.0, 0.0, gamma], (3, 1)), atol=1e-9)
        np.testing.assert_allclose(truth.w_ib_b, np.tile(earth_rate_b, (3, 1)), atol=1e-15)
        np.testing.assert_allclose(truth.w_eb_b, 0.0, atol=1e-18)
        np.testing.assert_allclose(truth.v_e, 0.0, atol=0.0)
        assert 9.77 < gamma < 9.84


def test_stationary_tilted_imu() -> None:
    truth = stationary(LAT_DEG, LON_DEG, H_M, rpy0_deg=(30.0, -20.0, 123.0)).truth(np.array([1.0]))
    gamma = earth.normal_gravity_magnitude(LAT_DEG * DEG, H_M)
    np.testing.assert_allclose(np.linalg.norm(truth.f_b), gamma, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(truth.w_ib_b), OMEGA_IE_RAD_S, rtol=1e-12)
    # f_b = C_bn [0, 0, g] = g [-sin p, cos p sin r, cos p cos r]: nose up (p < 0) gives f_x > 0.
    r, p = 30.0 * DEG, -20.0 * DEG
    np.testing.assert_allclose(truth.f_b[0], gamma * np.array([-np.sin(p), np.cos(p) * np.sin(r),
                                                               np.cos(p) * np.cos(r)]), atol=1e-9)


# --- manoeuvring ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def manoeuvre() -> Manoeuvring:
    return Manoeuvring(LAT_DEG, LON_DEG, H_M)


OVERLAPPING = Manoeuvring(-20.0, 150.0, 1000.0, duration_s=20.0, initial_speed_m_s=5.0,
                          initial_heading_deg=70.0,
                          accel_pulses_m_s2=[(1.0, 2.0, 3.0, 4.0), (9.0, 1.5, 1.0, -3.0)],
                          turn_rate_pulses_deg_s=[(2.0, 1.0, 4.0, -25.0), (6.0, 2.0, 2.0, 30.0)],
                          flight_path_pulses_deg=[(1.5, 2.0, 3.0, 20.0), (8.0, 1.0, 1.0, -30.0)],
                          roll_pulses_deg=[(2.5, 1.0, 1.0, 40.0), (7.0, 0.7, 2.0, -35.0)],
                          pitch_pulses_deg=[(3.0, 1.5, 0.5, -25.0), (7.5, 1.0, 1.0, 30.0)])
"""Every profile changing at once, with large angles: exercises all terms of the rate formula."""


@pytest.mark.parametrize("traj", [OVERLAPPING], ids=["overlapping"])
def test_overlapping_manoeuvre_consistency(traj: Manoeuvring) -> None:
    t = np.linspace(0.5, 15.0, 1500)
    truth = traj.truth(t)
    np.testing.assert_allclose(truth.v_e, central_difference(lambda s: traj.truth(s).r_e, t, 1e-3), atol=2e-5)
    dv_dt = central_difference(lambda s: traj.truth(s).v_e, t, 1e-4)
    np.testing.assert_allclose(model_acceleration_e(truth), dv_dt, atol=5e-4)
    assert np.max(quaternion_rate_error(traj, t, 1e-4)) < 1e-7
    assert np.max(np.linalg.norm(truth.w_eb_b, axis=1)) > 0.5


def test_manoeuvring_velocity_is_derivative_of_position(manoeuvre: Manoeuvring) -> None:
    t = np.random.default_rng(1).uniform(0.0, manoeuvre.duration_s, 3000)
    truth = manoeuvre.truth(t)
    v_fd = central_difference(lambda s: manoeuvre.truth(s).r_e, t, 1e-3)
    np.testing.assert_allclose(truth.v_e, v_fd, atol=2e-5)
    assert np.max(np.linalg.norm(truth.v_e, axis=1)) > 30.0


def test_manoeuvring_specific_force_reproduces_acceleration(manoeuvre: Manoeuvring) -> None:
    t = np.random.default_rng(2).uniform(0.0, manoeuvre.duration_s, 3000)
    truth = manoeuvre.truth(t)
    # h small: the acceleration has kinks where a flight-path ramp starts (first-order FD error).
    dv_dt = central_difference(lambda s: manoeuvre.truth(s).v_e, t, 1e-4)
    np.testing.assert_allclose(model_acceleration_e(truth), dv_dt, atol=2e-4)


def test_manoeuvring_quaternion_rate(manoeuvre: Manoeuvring) -> None:
    t = np.random.default_rng(3).uniform(0.0, manoeuvre.duration_s, 2000)
    assert np.max(quaternion_rate_error(manoeuvre, t, 1e-4)) < 1e-7


def test_manoeuvring_integrated_body_rate_reproduces_attitude(manoeuvre: Manoeuvring) -> None:
    h = 2e-3
    t = np.arange(0.0, manoeuvre.duration_s + 0.5 * h, h)
    w_mid = manoeuvre.truth(t[:-1] + 0.5 * h).w_eb_b
    q0 = manoeuvre.truth(t[:1]).q_eb
    # q(t + h) = q(t) o exp(w(t + h/2) h): second order, error ~ 1e-6 rad over 180 s here.
    q_int = quat.multiply(q0, prefix_product(quat.exp(w_mid * h)))
    check = np.arange(999, len(w_mid), 1000)
    error = angle_between(q_int[check], manoeuvre.truth(t[check + 1]).q_eb)
    assert np.max(error) < 1e-5
    # The attitude does change a lot, so this is no trivial pass.
    assert np.max(angle_between(q_int[check], q0)) > 1.0


def test_manoeuvring_coordinated_left_turn(manoeuvre: Manoeuvring) -> None:
    # 41 s to 53 s: steady level left turn at 30 m/s and 8 deg/s.
    truth = manoeuvre.truth(np.array([45.0, 50.0]))
    q_nb = quat.multiply(quat.conjugate(manoeuvre.q_en), truth.q_eb)
    roll = quat.to_rpy(q_nb)[:, 0]
    np.testing.assert_allclose(roll, -np.arctan(30.0 * 8.0 * DEG / 9.80665), atol=1e-9)
    left_axis_n = quat.rotate(q_nb, np.array([0.0, 1.0, 0.0]))
    assert np.all(left_axis_n[:, 2] < -0.3)
    # Coordinated: no side force (up to Earth-model terms far below the turn's 4 m/s^2).
    assert np.all(np.abs(truth.f_b[:, 1]) < 0.01)
    np.testing.assert_allclose(truth.w_eb_b[:, 2], np.cos(roll) * 8.0 * DEG, atol=1e-12)


def test_manoeuvring_starts_and_ends_at_rest_and_excites_all_axes(manoeuvre: Manoeuvring) -> None:
    rest = manoeuvre.truth(np.concatenate((np.linspace(0.0, 20.0, 11), np.linspace(166.0, 180.0, 11))))
    np.testing.assert_allclose(rest.v_e, 0.0, atol=1e-12)
    np.testing.assert_allclose(rest.w_eb_b, 0.0, atol=1e-15)
    gamma = earth.normal_gravity_magnitude(LAT_DEG * DEG, H_M)
    np.testing.assert_allclose(rest.f_b[:11], np.tile([0.0, 0.0, gamma], (11, 1)), atol=1e-9)
    moving = manoeuvre.truth(np.arange(0.0, 180.0, 0.05))
    speed = np.linalg.norm(moving.v_e, axis=1)
    assert speed.min() >= -1e-12 and speed.max() > 40.0
    f_dev = np.ptp(moving.f_b, axis=0)
    w_dev = np.ptp(moving.w_eb_b, axis=0)
    assert np.all(f_dev > 2.0) and np.all(w_dev > 0.1)
    # Inside the ADIS16354's ranges (1.7 g, 300 deg/s) with margin for scale, bias and noise.
    assert np.max(np.abs(moving.f_b)) < 0.9 * 1.7 * 9.80665
    assert np.max(np.abs(moving.w_ib_b)) < 0.2 * 300.0 * DEG


def test_manoeuvring_truth_does_not_depend_on_query_set(manoeuvre: Manoeuvring) -> None:
    t = np.array([33.3, 77.7, 133.0])
    alone = manoeuvre.truth(t[1:2])
    together = manoeuvre.truth(np.concatenate((np.linspace(0.0, 180.0, 1001), t)))
    np.testing.assert_array_equal(alone.r_e[0], together.r_e[-2])


def test_manoeuvring_rejects_negative_speed() -> None:
    with pytest.raises(ValueError, match="accel_pulses_m_s2"):
        Manoeuvring(accel_pulses_m_s2=[(10.0, 1.0, 1.0, -1.0)])


# --- Truth container and config -----------------------------------------------------------


def test_truth_indexing() -> None:
    truth = stationary().truth(np.arange(10.0))
    assert len(truth) == 10
    part = truth[2:5]
    assert len(part) == 3 and part.f_b.shape == (3, 3)
    np.testing.assert_array_equal(part.t, [2.0, 3.0, 4.0])
    one = truth[-1]
    assert len(one) == 1 and one.t[0] == 9.0
    assert truth[np.array([0, 9])].r_e.shape == (2, 3)


def test_trajectory_from_config() -> None:
    traj = trajectory_from_config({"type": "uniform_acceleration", "lat_deg": 10.0,
                                   "a_enu_m_s2": [1.0, 2.0, 3.0], "duration_s": 5})
    assert isinstance(traj, UniformAcceleration) and traj.duration_s == 5.0
    np.testing.assert_array_equal(traj.a_n, [1.0, 2.0, 3.0])
    assert isinstance(trajectory_from_config({"type": "stationary"}), UniformAcceleration)
    traj = trajectory_from_config({"type": "manoeuvring", "duration_s": 30.0,
                                   "accel_pulses_m_s2": [[1.0, 1.0, 2.0, 1.0]],
                                   "turn_rate_pulses_deg_s": [{"start_s": 2.0, "ramp_s": 1.0,
                                                               "hold_s": 0.0, "amplitude": 5.0}],
                                   "flight_path_pulses_deg": [], "roll_pulses_deg": [],
                                   "pitch_pulses_deg": []})
    assert isinstance(traj, Manoeuvring)
    np.testing.assert_allclose(np.linalg.norm(traj.truth(np.array([20.0])).v_e), 3.0, rtol=1e-12)

    with pytest.raises(ValueError, match="acceleration_m_s2"):
        trajectory_from_config({"type": "uniform_acceleration", "acceleration_m_s2": [1, 2, 3]})
    with pytest.raises(ValueError, match="type"):
        trajectory_from_config({"type": "circle"})
    with pytest.raises(ValueError, match="type"):
        trajectory_from_config({"lat_deg": 1.0})
    with pytest.raises(ValueError, match="lat_deg"):
        trajectory_from_config({"type": "stationary", "lat_deg": 95.0})
    with pytest.raises(ValueError, match="lat_deg"):
        trajectory_from_config({"type": "stationary", "lat_deg": "north"})
    with pytest.raises(ValueError, match="a_enu_m_s2"):
        trajectory_from_config({"type": "uniform_acceleration", "a_enu_m_s2": [1.0, 2.0]})
    with pytest.raises(ValueError, match="roll_pulses_deg"):
        trajectory_from_config({"type": "manoeuvring", "roll_pulses_deg": [[1.0, 0.0, 1.0, 5.0]]})
    with pytest.raises(ValueError, match="turn_rate_pulses_deg_s"):
        trajectory_from_config({"type": "manoeuvring", "turn_rate_pulses_deg_s": [{"start": 1.0}]})
