"""The IMU's lever arm from base_link's origin (``imu_lever_arm_m``): the state stays the IMU's
point, every output (position, velocity and their covariances) is the origin's, and a start
from the configuration or a pose is the origin's too.

Expected values come from the rigid-body relations written here, not from the code under test:
the origin is at ``r_imu - C_eb l_b`` and moves at ``v_imu - C_eb (w_eb_b x l_b)``.
"""

from __future__ import annotations

import numpy as np
from test_aiding import config_for, simulated

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.constants import DEG
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.sim.trajectory import Manoeuvring

LAT, LON, H = 45.0 * DEG, 7.0 * DEG, 250.0


def origin_of(r_e, v_e, q_eb, w_eb_b, lever_b):
    """base_link's origin from the IMU's point, by the rigid-body relations (one epoch)."""
    return r_e - quat.rotate(q_eb, lever_b), v_e - quat.rotate(q_eb, np.cross(w_eb_b, lever_b))


def test_outputs_are_base_links_origin_in_closed_form():
    """Body yawed 90 deg (x north, y west), turning left at 0.5 rad/s, IMU 1 m ahead of the
    origin and moving east at 1 m/s: the origin is 1 m south of the IMU, and the turn moves the
    IMU 0.5 m/s west relative to it, so the origin moves east at 1.5 m/s."""
    est = Estimator(EstimatorConfig(imu_role="measurement", filter_states=28, imu_lever_arm_m=[1.0, 0.0, 0.0],
                                    initial_latitude_deg=LAT / DEG, initial_longitude_deg=LON / DEG,
                                    initial_height_m=H))
    q_eb = quat.multiply(est.q_en, quat.from_rpy(0.0, 0.0, 90.0 * DEG))
    earth_rate_b = quat.rotate(quat.conjugate(q_eb), earth.OMEGA_IE_E)
    imu_p_n = np.array([10.0, 20.0, 3.0])
    est.initialize(0.0, est.origin_r_e + est.c_en @ imu_p_n, est.c_en @ np.array([1.0, 0.0, 0.0]), q_eb,
                   np.array([0.0, 0.0, 9.8]), earth_rate_b + np.array([0.0, 0.0, 0.5]), point="imu")
    sol = est.solution()
    np.testing.assert_allclose(sol.p_n, [10.0, 19.0, 3.0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(sol.v_n, [1.5, 0.0, 0.0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(sol.v_b, [0.0, -1.5, 0.0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(sol.w_eb_b, [0.0, 0.0, 0.5], rtol=0, atol=1e-12)
    np.testing.assert_allclose(sol.imu_r_e, est.origin_r_e + est.c_en @ imu_p_n, rtol=0, atol=1e-9)


def test_output_covariance_is_the_linearised_map_of_the_state_covariance():
    """The 28-state filter's output is its state, so the origin's covariance must be ``J P J^T`` with
    ``J`` the origin's position and velocity differentiated numerically along each error direction
    (``model.retract``), for a full, correlated ``P`` and a turning, tilted body."""
    lever_b = np.array([0.8, -0.3, 0.5])
    est = Estimator(EstimatorConfig(imu_role="measurement", filter_states=28, imu_lever_arm_m=list(lever_b)))
    q_eb = quat.multiply(est.q_en, quat.from_rpy(0.2, -0.3, 1.1))
    rng = np.random.default_rng(4)
    m = est.model.error_dim
    a = rng.normal(size=(m, m)) * 0.1
    est.initialize(0.0, est.origin_r_e, est.c_en @ np.array([3.0, -1.0, 0.5]), q_eb,
                   np.array([0.5, 0.2, 9.7]), np.array([0.3, -0.4, 0.9]),
                   covariance=a @ a.T + 0.01 * np.eye(m), point="imu")
    x, p = est.x, est.p
    state = est.model.layout.state

    def origin(dx):
        moved = est.model.retract(x, dx)
        q = moved[state.q_eb]
        w_eb_b = moved[state.w_ib_b] - quat.rotate(quat.conjugate(q), earth.OMEGA_IE_E)
        return np.concatenate(origin_of(moved[state.r_e], moved[state.v_e], q, w_eb_b, lever_b))

    step = 1e-3
    jac = np.stack([(origin(step * e) - origin(-step * e)) / (2 * step) for e in np.eye(m)], axis=1)
    expected = jac @ p @ jac.T
    cov = est.solution().covariance
    # Central differences at 1e-3: truncation ~1e-6 (step^2 times third derivatives of order 1);
    # rounding of the ECEF position (6.4e6 m, eps 2.2e-16) over the 2e-3 span ~7e-7.
    tolerance = 1e-5 * np.abs(expected).max()
    np.testing.assert_allclose(cov[:6, :6], expected, rtol=0, atol=tolerance)
    np.testing.assert_allclose(cov[:6, 6:], jac @ p[:, 6:], rtol=0, atol=tolerance)
    np.testing.assert_array_equal(cov[6:, 6:], est.model.output_covariance(x, p)[6:, 6:])


def test_a_lever_arm_start_and_run_follow_base_links_origin():
    """The truth is the IMU's point, 0.6 / -0.4 / 0.3 m from base_link's origin on a manoeuvring
    flight; started from the origin's configured position, velocity and attitude, with perfect
    readings, the estimate is the origin's (and its state the IMU's) throughout."""
    lever_b = np.array([0.6, -0.4, 0.3])
    trajectory = Manoeuvring(duration_s=10.0)
    imu_data, _ = simulated(trajectory, 6.0, mode="perfect")
    truth = imu_data.truth
    r0, v0 = origin_of(truth.r_e[0], truth.v_e[0], truth.q_eb[0], truth.w_eb_b[0], lever_b)
    lat, lon, h = earth.ecef_to_geodetic(r0)
    c_en = earth.dcm_ecef_from_enu(trajectory.lat_deg * DEG, trajectory.lon_deg * DEG)
    config = config_for(trajectory, imu_data, initial_latitude_deg=float(lat / DEG),
                        initial_longitude_deg=float(lon / DEG), initial_height_m=float(h),
                        initial_velocity_enu_m_s=list(c_en.T @ v0), accel_noise_std_m_s2=1e-3,
                        gyro_noise_std_rad_s=1e-4, imu_lever_arm_m=list(lever_b))
    est = Estimator(config)
    est.step(truth.t[0], imu_data.accel_b[0], imu_data.gyro_b[0])
    np.testing.assert_allclose(est.solution().r_e, r0, rtol=0, atol=1e-6)
    np.testing.assert_allclose(est.solution().v_e, v0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(est.solution().imu_r_e, truth.r_e[0], rtol=0, atol=1e-6)
    worst = 0.0
    for k in range(1, len(truth)):
        est.step(truth.t[k], imu_data.accel_b[k], imu_data.gyro_b[k])
        if k % 50 == 0:
            r_k, v_k = origin_of(truth.r_e[k], truth.v_e[k], truth.q_eb[k], truth.w_eb_b[k], lever_b)
            sol = est.solution()
            worst = max(worst, np.linalg.norm(sol.r_e - r_k), 10 * np.linalg.norm(sol.v_e - v_k))
            # Not the IMU's point: that is lever-arm length away.
            assert np.linalg.norm(sol.r_e - truth.r_e[k]) > 0.5
    # The unaided strapdown's own error on perfect readings over 6 s (a few mm) is the budget.
    assert worst < 0.02
