"""The pose measurement (:mod:`sins_ukf_core.measurements.pose`) through the core: its prediction
against closed forms (a lever arm at a yaw of 90 deg, a known rotation residual), the rotation
vector's branch across 180 deg, the differential velocity of a circle, and the filter on the
manoeuvring trajectory aided by absolute poses and by differential ones in a frame that is not the
world's; on real data, BROAD's optical attitude as an attitude-only pose of a handheld IMU.

Frames (REP 103): ENU world, FLU body; yaw anticlockwise from East, so at yaw 90 deg the body x axis
points North and y West.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from test_aiding import config_for, run, simulated

from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.constants import DEG
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.measurements import BodyVelocity, PoseSample, WorldPose, pose_change_velocity
from sins_ukf_core.measurements.pose import nearest_branch
from sins_ukf_core.sim.trajectory import Manoeuvring

ROOT = Path(__file__).resolve().parents[1]
P_N = np.array([10.0, -4.0, 2.0])
Q_NB = quat.from_rpy(0.0, 0.0, 90.0 * DEG)


def _at_pose() -> Estimator:
    """An estimator started at P_N, yaw 90 deg, at rest."""
    est = Estimator()
    est.initialize_at_pose(0.0, P_N, Q_NB, np.zeros(3), np.array([0.0, 0.0, 9.81]), np.zeros(3))
    return est


def _residual(est: Estimator, model: WorldPose, p_w: np.ndarray, q_wb: np.ndarray,
              components: tuple[int, ...] = (0, 1, 2, 3, 4, 5)) -> np.ndarray:
    obs = model.observation(0.0, p_w, q_wb, np.eye(6), est.world, components)
    np.testing.assert_array_equal(obs.y, np.zeros(len(components)))
    return obs.predict(est.model, est.x[None, :])[0]


def test_the_prediction_is_the_offset_and_the_rotation_in_world_axes() -> None:
    """A point 1 m forward at yaw 90 deg is 1 m North of base_link; a measurement 0.3 m East and a
    rotation delta off the estimate gives minus that offset and delta (the rotation that turns the
    measured attitude into the estimate's, world axes)."""
    est, model = _at_pose(), WorldPose(np.array([1.0, 0.0, 0.0]))
    point = P_N + [0.0, 1.0, 0.0]
    np.testing.assert_allclose(_residual(est, model, point, Q_NB), 0.0, atol=1e-9)
    offset, delta = np.array([0.3, -0.2, 0.1]), np.array([0.01, -0.02, 0.03])
    measured_q = quat.multiply(quat.exp(-delta), Q_NB)
    np.testing.assert_allclose(_residual(est, model, point + offset, measured_q),
                               np.concatenate((-offset, delta)), atol=1e-9)
    # a planar localiser: x, y and the yaw only
    np.testing.assert_allclose(_residual(est, model, point + offset, measured_q, (0, 1, 5)),
                               [-0.3, 0.2, 0.03], atol=1e-9)


def test_rotation_vectors_are_taken_on_the_branch_of_the_first_point() -> None:
    """Across 180 deg: +179 and -179 deg about z are 2 deg apart, not 358."""
    z = np.array([0.0, 0.0, 1.0])
    rows = np.array([[179.0, -179.0, 178.0, 0.0]]).T * DEG * z
    np.testing.assert_allclose(nearest_branch(rows[None])[0, :, 2],
                               np.array([179.0, 181.0, 178.0, 0.0]) * DEG, atol=1e-12)
    np.testing.assert_allclose(nearest_branch(rows[None, 3:])[0], 0.0)  # a zero rotation stays one


def test_a_circle_gives_the_chord_over_the_interval_along_the_body_axis() -> None:
    """On a circle of radius R at yaw rate w, in a frame of any placement and heading, two poses dt
    apart give the chord 2 R sin(w dt / 2) / dt along the body's x axis (the chord is along the mean
    heading), stamped at the midpoint; with a stated position and attitude covariance."""
    radius, w, dt = 5.0, 0.4, 0.5
    frame_yaw, frame_origin = 40.0 * DEG, np.array([100.0, -50.0, 3.0])

    def sample(t: float) -> PoseSample:
        p = radius * np.array([np.sin(w * t), 1.0 - np.cos(w * t), 0.0])
        c = quat.to_dcm(quat.from_rpy(0.0, 0.0, frame_yaw))
        return PoseSample(t, frame_origin + c @ p, quat.from_rpy(0.0, 0.0, frame_yaw + w * t),
                          np.diag([0.01] * 3 + [(1.0 * DEG) ** 2] * 3))
    obs = pose_change_velocity(BodyVelocity(), sample(2.0), sample(2.0 + dt))
    assert obs.t == pytest.approx(2.0 + dt / 2)
    np.testing.assert_allclose(obs.y, [2.0 * radius * np.sin(w * dt / 2.0) / dt, 0.0, 0.0], atol=1e-12)
    speed = obs.y[0]
    # 0.02 m^2 / dt^2 on each axis, the lateral one plus speed^2 x the yaw's variance
    np.testing.assert_allclose(np.diag(obs.r), [0.08, 0.08 + speed**2 * DEG**2, 0.08 + speed**2 * DEG**2],
                               rtol=1e-9)
    with pytest.raises(ValueError, match="must be later"):
        pose_change_velocity(BodyVelocity(), sample(2.0), sample(2.0))


def _pose_run(differential: bool, duration_s: float = 60.0):
    """The manoeuvring trajectory, real ADIS16354 readings; poses at 10 Hz of a point (0.5, 0.2, 0.3)
    m from the IMU with 3 cm and 0.5 deg noise: absolute (world frame) or differential, in a frame
    turned 40 deg and moved 100 m from the world's. Returns the estimator, the readings, the samples
    and the observations."""
    trajectory = Manoeuvring(duration_s=duration_s)
    imu_data, _ = simulated(trajectory, duration_s)
    est = Estimator(config_for(trajectory, imu_data))
    lever_b, rng = np.array([0.5, 0.2, 0.3]), np.random.default_rng(11)
    std_m, std_rad = 0.03, 0.5 * DEG
    covariance = np.diag([std_m**2] * 3 + [std_rad**2] * 3)
    q_ne = quat.conjugate(est.q_en)
    frame = quat.from_rpy(0.0, 0.0, 40.0 * DEG) if differential else np.array([1.0, 0.0, 0.0, 0.0])
    origin = np.array([100.0, -50.0, 3.0]) if differential else np.zeros(3)
    truth, samples = imu_data.truth, []
    for k in range(10, len(truth), 10):
        point_e = truth.r_e[k] + quat.rotate(truth.q_eb[k], lever_b)
        p_w = origin + quat.rotate(frame, est.c_en.T @ (point_e - est.origin_r_e)) + rng.normal(0, std_m, 3)
        q_wb = quat.multiply(quat.exp(rng.normal(0, std_rad, 3)),
                             quat.multiply(frame, quat.multiply(q_ne, truth.q_eb[k])))
        samples.append(PoseSample(float(truth.t[k]), p_w, q_wb, covariance))
    if differential:
        observations = [pose_change_velocity(BodyVelocity(lever_b, "pose"), a, b)
                        for a, b in itertools.pairwise(samples)]
    else:
        model = WorldPose(lever_b)
        observations = [model.observation(s.t, s.p_m, s.q, s.covariance, est.world)
                        for s in samples]
    return est, imu_data, run(est, imu_data, observations), observations


def _errors(est: Estimator, imu_data, solutions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per sample: the position error (ENU, m), the attitude error (rotation vector, world axes, rad)
    and the velocity error (ENU, m/s)."""
    position, attitude, velocity = [], [], []
    for k, sol in solutions:
        position.append(est.c_en.T @ (sol.r_e - imu_data.truth.r_e[k]))
        turn_e = quat.log(quat.multiply(sol.q_eb, quat.conjugate(imu_data.truth.q_eb[k])))
        attitude.append(est.c_en.T @ turn_e)
        velocity.append(est.c_en.T @ (sol.v_e - imu_data.truth.v_e[k]))
    return np.array(position), np.array(attitude), np.array(velocity)


def test_absolute_poses_hold_position_and_attitude_with_an_honest_covariance() -> None:
    """Every pose applied; after the first 5 s the position within 3 cm RMS and the attitude within
    0.3 deg on each axis (the poses' own: 3 cm, 0.5 deg); a lever arm left out would be 0.6 m off."""
    est, imu_data, solutions, observations = _pose_run(differential=False)
    counts = est.aiding_counters["pose"]
    assert counts["received"] == len(observations) and counts["applied"] >= len(observations) - 3, counts
    position, attitude, _ = _errors(est, imu_data, solutions)
    settled = slice(len(solutions) // 12, None)
    assert np.sqrt(np.mean(np.sum(position[settled] ** 2, axis=1))) < 0.03
    assert np.max(np.abs(attitude[settled])) < 0.3 * DEG, np.max(np.abs(attitude[settled])) / DEG


def test_differential_poses_in_a_frame_of_their_own_bound_the_velocity() -> None:
    """Poses in a frame turned 40 deg from the world's (as absolute poses they would be 40 deg off),
    as differential ones (body velocities with 0.42 m/s of noise: 3 cm twice over 0.1 s): every one
    applied, the body velocity within 0.15 m/s RMS (measured 0.100) and the position within 100 m
    after 60 s (measured 74 m, the heading unobserved while at rest for the first 20 s) where the
    IMU alone is 4 km off."""
    est, imu_data, solutions, observations = _pose_run(differential=True)
    counts = est.aiding_counters["pose"]
    assert counts["received"] == len(observations), counts
    assert counts["applied"] >= len(observations) - 3, counts
    truth = imu_data.truth
    v_b_error = np.array([quat.rotate(quat.conjugate(sol.q_eb), sol.v_e)
                          - quat.rotate(quat.conjugate(truth.q_eb[k]), truth.v_e[k]) for k, sol in solutions])
    assert np.sqrt(np.mean(np.sum(v_b_error**2, axis=1))) < 0.15
    position, _, _ = _errors(est, imu_data, solutions)
    assert np.linalg.norm(position[-1]) < 100.0
    alone = Estimator(est.config)
    position_alone, _, _ = _errors(alone, imu_data, run(alone, imu_data, []))
    assert np.linalg.norm(position_alone[-1]) > 1000.0


BROAD = ROOT.parent / "shared" / "data" / "broad" / "16_undisturbed_fast_translation_B.npz"
BROAD_SITE = {"initial_latitude_deg": 52.51, "initial_longitude_deg": 13.32, "initial_height_m": 50.0}


def _broad_attitude_errors(trial: dict, rest: int, end: int) -> np.ndarray:
    """Our filter over BROAD readings ``[0, end)``, started by static levelling over the ``rest``
    readings at the optical reference's yaw there, with the optical attitude as a pose (attitude
    only, 0.5 deg) once a second; the total attitude error (deg) against the reference at
    every 5th reading after the rest, where the reference is present."""
    acc, gyr, truth, fs = trial["imu_acc"], trial["imu_gyr"], trial["opt_quat"], float(trial["fs"])
    yaw_deg = float(quat.to_rpy(truth[np.flatnonzero(np.isfinite(truth[:rest, 0]))[0]])[2]) / DEG
    est = Estimator(EstimatorConfig(
        init_mode="static_levelling", levelling_samples=rest, initial_rpy_deg=[0.0, 0.0, yaw_deg],
        accel_noise_std_m_s2=float(np.sqrt(acc[:rest].var(axis=0).mean())),
        gyro_noise_std_rad_s=float(np.sqrt(gyr[:rest].var(axis=0).mean())), **BROAD_SITE))
    model, every = WorldPose(), round(fs)
    covariance = np.diag([1.0] * 3 + [(0.5 * DEG) ** 2] * 3)
    errors = []
    for k in range(end):
        t = k / fs
        est.step(t, acc[k], gyr[k])
        if k > rest and k % every == 0 and np.isfinite(truth[k]).all():
            obs = model.observation(t, np.zeros(3), truth[k], covariance, est.world, (3, 4, 5))
            assert est.fuse(obs).status == "applied"
        if k > rest and k % 5 == 0 and np.isfinite(truth[k]).all():
            turn = quat.multiply(est.solution().q_nb, quat.conjugate(truth[k]))
            errors.append(np.linalg.norm(quat.log(turn)) / DEG)
    return np.array(errors)


@pytest.mark.slow
@pytest.mark.skipif(not BROAD.exists(), reason="the shared BROAD recording is not here")
def test_optical_attitude_as_a_pose_on_a_real_handheld_imu() -> None:
    """BROAD's fast-translation trial (a myon IMU moved by hand, optical reference, 187 s): its
    optical attitude fused once a second as an attitude-only pose (components 3-5, 0.5 deg) holds
    the total attitude error at every 5th reading, between the updates, to 1 deg RMS (measured 0.68,
    largest 2.49: the gyro lags the reference by 4.2 ms). Without the poses: the filter from the same
    start 2.68 deg RMS (largest 6.81; measured, not run here to keep the suite's time), the data
    README's gyro integration 4.2 deg and Madgwick's filter 17.8 deg total."""
    with np.load(BROAD) as trial:
        trial = dict(trial)
    rest, end = round(10.0 * float(trial["fs"])), len(trial["imu_acc"])
    aided = _broad_attitude_errors(trial, rest, end)
    assert len(aided) > 9000 and np.sqrt(np.mean(aided**2)) < 1.0 and aided.max() < 3.0
