"""Trajectories for aided navigation: a walking foot's stop-and-go and a car's drive.

Expected values are derived here from the parameters (stance times, stride chords, the turn's
bank, the body velocity of a car), never taken from the code under test; the kinematics are
checked by finite differences whose error must fall as h^2 when h is halved.
"""

from __future__ import annotations

import numpy as np
import pytest

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.constants import DEG, STANDARD_GRAVITY_M_S2
from sins_ukf_core.sim.trajectories import TRAJECTORY_TYPES, trajectory_from_config
from sins_ukf_core.sim.trajectory import Manoeuvring, Truth
from sins_ukf_core.sim.trajectory_aided import GroundVehicle, StopAndGo

LAT_DEG, LON_DEG, H_M = 48.0, 11.0, 520.0


def start_enu(traj) -> tuple[np.ndarray, np.ndarray]:
    """``r0_e`` and ``C_en`` of the start point, from the parameters."""
    lat, lon = traj.lat_deg * DEG, traj.lon_deg * DEG
    return earth.geodetic_to_ecef(lat, lon, traj.h_m), earth.dcm_ecef_from_enu(lat, lon)


def position_n(traj, truth: Truth) -> np.ndarray:
    r0_e, c_en = start_enu(traj)
    return (truth.r_e - r0_e) @ c_en


def rpy_n(traj, truth: Truth) -> np.ndarray:
    _, c_en = start_enu(traj)
    return quat.to_rpy(quat.multiply(quat.conjugate(quat.from_dcm(c_en)), truth.q_eb))


def model_acceleration_e(truth: Truth) -> np.ndarray:
    """The filter's model: dv_e/dt = C_eb f_b - 2 omega_ie x v_e + g_e."""
    return (quat.rotate(truth.q_eb, truth.f_b) - 2.0 * np.cross(earth.OMEGA_IE_E, truth.v_e)
            + earth.gravity_ecef(truth.r_e))


def derivative_errors(traj, t: np.ndarray, h: float) -> np.ndarray:
    """Max over ``t`` of |central difference - the truth's own derivative| for r_e -> v_e,
    v_e -> a_e (from f_b) and q_eb -> 1/2 q o w_eb_b, at step h."""
    truth, before, after = traj.truth(t), traj.truth(t - h), traj.truth(t + h)
    v_fd = (after.r_e - before.r_e) / (2.0 * h)
    a_fd = (after.v_e - before.v_e) / (2.0 * h)

    def aligned(q: np.ndarray) -> np.ndarray:
        return q * np.sign(np.sum(q * truth.q_eb, axis=1, keepdims=True))

    q_dot_fd = (aligned(after.q_eb) - aligned(before.q_eb)) / (2.0 * h)
    w_quat = np.concatenate((np.zeros((len(t), 1)), truth.w_eb_b), axis=1)
    return np.array([np.max(np.linalg.norm(v_fd - truth.v_e, axis=1)),
                     np.max(np.linalg.norm(a_fd - model_acceleration_e(truth), axis=1)),
                     np.max(np.linalg.norm(q_dot_fd - 0.5 * quat.multiply(truth.q_eb, w_quat), axis=1))])


def assert_second_order(traj, t: np.ndarray, h: float, tolerance: np.ndarray) -> None:
    """The central differences agree to ``tolerance`` at h and their error falls ~4x at h / 2."""
    coarse, fine = derivative_errors(traj, t, h), derivative_errors(traj, t, h / 2.0)
    assert np.all(coarse < tolerance), coarse
    ratio = coarse / fine
    assert np.all((ratio > 3.0) & (ratio < 5.0)), (coarse, fine, ratio)


# --- stop and go ------------------------------------------------------------------------------

WALK = StopAndGo(LAT_DEG, LON_DEG, H_M, duration_s=30.0, initial_heading_deg=30.0, initial_rest_s=2.0,
                 stance_s=0.5, swing_s=0.7, stride_m=1.4, lift_m=0.1, pitch_deg=20.0,
                 turn_deg_per_stride=10.0)
PERIOD_S = 1.2
STRIDE_STARTS_S = 2.0 + PERIOD_S * np.arange(24)
"""Stride k starts at initial_rest_s + k (stance_s + swing_s), each with a stance of 0.5 s."""


def test_stop_and_go_every_stance_is_exactly_at_rest() -> None:
    fractions = np.linspace(0.0, 1.0, 11)
    t = np.concatenate([np.linspace(0.0, 2.5, 26)]
                       + [start + 0.5 * fractions for start in STRIDE_STARTS_S[STRIDE_STARTS_S < 29.0]])
    truth = WALK.truth(t)
    np.testing.assert_allclose(truth.v_e, 0.0, atol=1e-12)
    np.testing.assert_allclose(truth.w_eb_b, 0.0, atol=1e-12)
    # Level at rest: the accelerometers read gravity, straight up but for the local vertical's tilt
    # from the start's (distance / Earth radius: ~2e-6 rad, 2e-5 m/s^2, a few metres away).
    gamma = earth.normal_gravity_magnitude(earth.ecef_to_geodetic(truth.r_e)[:, 0], H_M)
    np.testing.assert_allclose(np.linalg.norm(truth.f_b, axis=1), gamma, atol=1e-6)
    np.testing.assert_allclose(truth.f_b, np.column_stack((0.0 * gamma, 0.0 * gamma, gamma)), atol=1e-4)
    # And it moves in between.
    swing = WALK.truth(STRIDE_STARTS_S[:20] + 0.5 + 0.35)
    assert np.all(np.linalg.norm(swing.v_e, axis=1) > 1.0)
    np.testing.assert_allclose(WALK.stance_intervals_s()[:3], [[0.0, 2.5], [3.2, 3.7], [4.4, 4.9]],
                               atol=1e-12)


def test_stop_and_go_strides_follow_a_turning_path() -> None:
    stances = WALK.truth(STRIDE_STARTS_S[:20] + 0.25)
    p_n = position_n(WALK, stances)
    yaw = rpy_n(WALK, stances)[:, 2]
    # The heading turns 10 deg per stride from 30 deg; each stride's chord is an arc of 1.4 m that
    # turns 10 deg: 2 R sin(10 deg / 2) long with R = 1.4 m / 10 deg, along the mean heading.
    headings = (30.0 + 10.0 * np.arange(20)) * DEG
    np.testing.assert_allclose(np.unwrap(yaw), headings, atol=1e-12)
    chord_m = 2.0 * (1.4 / (10.0 * DEG)) * np.sin(5.0 * DEG)
    steps = np.diff(p_n, axis=0)
    mean_heading = headings[:-1] + 5.0 * DEG
    np.testing.assert_allclose(steps[:, :2], chord_m * np.column_stack((np.cos(mean_heading),
                                                                       np.sin(mean_heading))), atol=1e-9)
    np.testing.assert_allclose(p_n[:, 2], 0.0, atol=1e-9)


def test_stop_and_go_straight_stride_lift_and_pitch() -> None:
    walk = StopAndGo(LAT_DEG, LON_DEG, H_M, initial_heading_deg=90.0, stride_m=0.8, lift_m=0.15,
                     pitch_deg=25.0, turn_deg_per_stride=0.0)
    # Stride 3 swings over 3.6 + [0.5, 1.2] s: a third, half and two thirds into it.
    truth = walk.truth(3.6 + 0.5 + 0.7 * np.array([0.0, 1.0 / 3.0, 0.5, 2.0 / 3.0, 1.0]))
    p_n, rpy = position_n(walk, truth), rpy_n(walk, truth)
    # Heading 90 deg: 0.8 m north per stride; the swing is symmetric, half way at mid-swing.
    np.testing.assert_allclose(p_n[[0, 2, 4]], [[0.0, 2.4, 0.0], [0.0, 2.8, 0.15], [0.0, 3.2, 0.0]],
                               atol=1e-9)
    # Nose (toe) down first, pitch positive in REP 103; up by the same before landing.
    np.testing.assert_allclose(rpy[:, 1], np.array([0.0, 25.0, 0.0, -25.0, 0.0]) * DEG, atol=1e-12)
    np.testing.assert_allclose(rpy[:, 0], 0.0, atol=1e-12)


def test_stop_and_go_kinematics_are_consistent() -> None:
    # Inside the swings, away from their ends by more than the steps.
    u = np.linspace(0.02, 0.98, 41)
    t = (STRIDE_STARTS_S[:6, None] + 0.5 + 0.7 * u).ravel()
    assert_second_order(WALK, t, 4e-3, tolerance=np.array([1e-3, 1e-2, 3e-3]))


def test_stop_and_go_truth_does_not_depend_on_query_set() -> None:
    t = np.array([27.77, 3.3, 14.15])
    together = WALK.truth(np.concatenate((np.linspace(0.0, 30.0, 777), t)))
    for i, ti in enumerate(t):
        np.testing.assert_array_equal(WALK.truth(np.array([ti])).r_e[0], together.r_e[777 + i])


def test_stop_and_go_rejects_bad_values() -> None:
    for key, value in (("stance_s", 0.0), ("swing_s", -1.0), ("stride_m", -0.1), ("pitch_deg", 95.0),
                       ("lift_m", np.nan), ("duration_s", 0.0)):
        with pytest.raises(ValueError, match=key):
            StopAndGo(**{key: value})


# --- ground vehicle ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def car() -> GroundVehicle:
    return GroundVehicle(LAT_DEG, LON_DEG, H_M, initial_heading_deg=-40.0)


def body_velocity(truth: Truth) -> np.ndarray:
    return quat.rotate(quat.conjugate(truth.q_eb), truth.v_e)


def test_ground_vehicle_velocity_is_along_body_x(car: GroundVehicle) -> None:
    truth = car.truth(np.arange(0.0, 240.0, 0.05))
    v_b = body_velocity(truth)
    # The non-holonomic constraint: no sideslip, no vertical velocity.
    np.testing.assert_allclose(v_b[:, 1:], 0.0, atol=1e-12)
    assert v_b[:, 0].min() >= 0.0 and v_b[:, 0].max() > 24.0
    # Level road in the start ENU frame, level attitude, heading = course.
    np.testing.assert_allclose(position_n(car, truth)[:, 2], 0.0, atol=1e-6)
    rpy = rpy_n(car, truth)
    np.testing.assert_allclose(rpy[:, :2], 0.0, atol=1e-12)
    v_n = truth.v_e @ start_enu(car)[1]
    moving = v_b[:, 0] > 0.1
    course = np.arctan2(v_n[moving, 1], v_n[moving, 0])
    np.testing.assert_allclose(np.angle(np.exp(1j * (course - rpy[moving, 2]))), 0.0, atol=1e-9)
    # It turns both ways.
    assert truth.w_eb_b[:, 2].max() > 0.1 and truth.w_eb_b[:, 2].min() < -0.1


def test_ground_vehicle_rests_at_start_mid_run_and_end(car: GroundVehicle) -> None:
    # Default drive: rest 0-10 s, stopped 79.5-90 s, at rest from 234.5 s.
    t = np.concatenate((np.linspace(0.0, 10.0, 11), np.linspace(79.6, 89.9, 11),
                        np.linspace(234.6, 240.0, 6)))
    truth = car.truth(t)
    np.testing.assert_allclose(truth.v_e, 0.0, atol=1e-12)
    np.testing.assert_allclose(truth.w_eb_b, 0.0, atol=1e-15)
    assert np.all(np.linalg.norm(car.truth(np.array([20.0, 70.0, 95.0, 230.0])).v_e, axis=1) > 1.0)
    # Cruise speeds after the ramps: 15, 20, 10 and 25 m/s.
    np.testing.assert_allclose(body_velocity(car.truth(np.array([25.0, 105.0, 150.0, 197.0])))[:, 0],
                               [15.0, 20.0, 10.0, 25.0], atol=1e-9)


def test_ground_vehicle_kinematics_are_consistent(car: GroundVehicle) -> None:
    t = np.random.default_rng(5).uniform(10.0, 235.0, 1500)
    # Raised-cosine ramps: the jerk jumps at a ramp's ends, where a central difference is first
    # order, so the order check uses ramp interiors only.
    coarse = derivative_errors(car, t, 1e-3)
    assert np.all(coarse < [2e-5, 2e-4, 1e-7]), coarse
    ramps = [(p.start_s, p.start_s + p.ramp_s) for p in car.drive.accel_pulses + car.drive.turn_rate_pulses]
    t_ramp = np.concatenate([np.linspace(a + 0.1, b - 0.1, 15) for a, b in ramps])
    assert_second_order(car, t_ramp, 1e-2, tolerance=np.array([1e-4, 1e-3, 1e-5]))


def test_ground_vehicle_rest_shifts_the_drive(car: GroundVehicle) -> None:
    later = GroundVehicle(LAT_DEG, LON_DEG, H_M, duration_s=250.0, initial_rest_s=20.0,
                          initial_heading_deg=-40.0)
    t = np.linspace(0.0, 230.0, 47)
    np.testing.assert_allclose(position_n(later, later.truth(t + 20.0)), position_n(car, car.truth(t + 10.0)),
                               rtol=0.0, atol=1e-6)


def test_ground_vehicle_optional_lean_into_turns() -> None:
    bike = GroundVehicle(LAT_DEG, LON_DEG, H_M, turn_lean_fraction=1.0)
    # 25-37 s from the start of the rest: a held 9 deg/s left turn at 15 m/s.
    truth = bike.truth(np.array([30.0, 34.0]))
    roll = rpy_n(bike, truth)[:, 0]
    np.testing.assert_allclose(roll, -np.arctan(15.0 * 9.0 * DEG / STANDARD_GRAVITY_M_S2), atol=1e-9)
    np.testing.assert_allclose(body_velocity(truth)[:, 1:], 0.0, atol=1e-12)
    # Leaning fully: no side force (Earth-model terms aside).
    assert np.all(np.abs(truth.f_b[:, 1]) < 0.01)


def test_ground_vehicle_rejects_bad_values() -> None:
    with pytest.raises(ValueError, match="initial rest"):
        GroundVehicle(accel_pulses_m_s2=[(-1.0, 1.0, 1.0, 1.0)])
    with pytest.raises(ValueError, match="turn_lean_fraction"):
        GroundVehicle(turn_lean_fraction=1.5)
    with pytest.raises(ValueError, match="accel_pulses_m_s2"):
        GroundVehicle(accel_pulses_m_s2=[(5.0, 1.0, 1.0, -1.0)])


# --- config -----------------------------------------------------------------------------------


def test_new_types_from_config() -> None:
    assert {"stop_and_go", "ground_vehicle"} <= set(TRAJECTORY_TYPES)
    walk = trajectory_from_config({"type": "stop_and_go", "stride_m": 1.0, "turn_deg_per_stride": 0,
                                   "duration_s": 10.0})
    assert isinstance(walk, StopAndGo) and walk.stride_m == 1.0 and walk.duration_s == 10.0
    drive = trajectory_from_config({"type": "ground_vehicle", "initial_rest_s": 5.0,
                                    "accel_pulses_m_s2": [[0.0, 1.0, 2.0, 1.0]],
                                    "turn_rate_pulses_deg_s": []})
    assert isinstance(drive, GroundVehicle) and isinstance(drive.drive, Manoeuvring)
    # 3 m/s after 5 s of rest and a 1 m/s^2 pulse of area 3 m/s.
    np.testing.assert_allclose(np.linalg.norm(drive.truth(np.array([20.0])).v_e), 3.0, rtol=1e-12)
    with pytest.raises(ValueError, match="stride_m"):
        trajectory_from_config({"type": "stop_and_go", "stride_m": [1.0]})
    with pytest.raises(ValueError, match="flight_path_pulses_deg"):
        trajectory_from_config({"type": "ground_vehicle", "flight_path_pulses_deg": []})
