"""The strapdown mechanization against exact truth: how accurate each formulation integrates
noise-free readings, the order of that accuracy in the sampling interval, the integration kernel
on fast rotation, and that unaided nothing moves where the readings say nothing.

Truth: the project's manoeuvring trajectory (:class:`Manoeuvring`) and a closed-form fast
rotation written out here (:class:`Spinning`), both with the readings of
``sins_ukf_core/sim/trajectory.py``'s conventions: ``f_b = C_be (a_e + 2 omega_ie x v_e - g_e)``,
``w_ib_b = w_eb_b + C_be omega_ie``, so a filter fed them has no model error but its integration.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import pytest

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.constants import DEG
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.mechanization import integrate
from sins_ukf_core.sim.trajectory import Manoeuvring, Truth

LAT_DEG, LON_DEG, H_M = 45.0, 10.0, 100.0
_E_Z = np.array([0.0, 0.0, 1.0])


def attitude_error_rad(q_true, q_est):
    return np.linalg.norm(quat.log(quat.multiply(quat.conjugate(q_true), q_est)), axis=-1)


class Spinning:
    """A body spinning fast about an axis that precesses, its centre on a horizontal circle.

    Attitude in the ENU frame ``n`` at the start (fixed to the Earth): ``q_nb(t) =
    exp(w_p t z) o exp(beta x) o exp(w_s t z)``, a spin ``w_s`` about the body's z axis, tilted
    by the nutation ``beta`` from the vertical, about which it precesses at ``w_p``. With
    ``dq/dt = 1/2 q o w`` for each factor, ``w_nb_b = Rz(w_s t)^T Rx(beta)^T [0, 0, w_p]
    + [0, 0, w_s]``: a rate of ``w_s`` along z plus ``w_p`` whose transverse part
    ``w_p sin(beta)`` turns at ``w_s`` in body axes (a coning motion). Position: a circle of
    radius ``R`` at ``W`` rad/s, ``p_n = R [cos Wt - 1, sin Wt, 0]``, and its derivatives. The
    readings then follow from the conventions of ``trajectory.py`` (module docstring).
    """

    def __init__(self, spin_rad_s, precession_rad_s, nutation_deg, radius_m=0.0, circle_rad_s=0.0):
        lat, lon = LAT_DEG * DEG, LON_DEG * DEG
        self.r0_e = earth.geodetic_to_ecef(lat, lon, H_M)
        self.c_en = earth.dcm_ecef_from_enu(lat, lon)
        self.q_en = quat.from_dcm(self.c_en)
        self.spin, self.precession, self.nutation = spin_rad_s, precession_rad_s, nutation_deg * DEG
        self.radius, self.circle = radius_m, circle_rad_s

    def truth(self, t):
        t = np.asarray(t, dtype=float)
        tc = t[:, None]
        q_nb = quat.multiply(quat.multiply(quat.exp(self.precession * tc * _E_Z),
                                           quat.exp(np.array([self.nutation, 0.0, 0.0]))),
                             quat.exp(self.spin * tc * _E_Z))
        # Rx(beta)^T [0, 0, w_p], then Rz(w_s t)^T of it.
        tilted = self.precession * np.array([0.0, np.sin(self.nutation), np.cos(self.nutation)])
        c, s = np.cos(self.spin * t), np.sin(self.spin * t)
        w_nb_b = np.stack((s * tilted[1], c * tilted[1], np.full_like(t, tilted[2] + self.spin)), axis=-1)
        c, s, z = np.cos(self.circle * t), np.sin(self.circle * t), np.zeros_like(t)
        p_n = self.radius * np.stack((c - 1.0, s, z), axis=-1)
        v_n = self.radius * self.circle * np.stack((-s, c, z), axis=-1)
        a_n = -self.radius * self.circle**2 * np.stack((c, s, z), axis=-1)
        r_e, v_e, a_e = self.r0_e + p_n @ self.c_en.T, v_n @ self.c_en.T, a_n @ self.c_en.T
        q_eb = quat.multiply(self.q_en, q_nb)
        q_be = quat.conjugate(q_eb)
        f_b = quat.rotate(q_be, a_e + 2.0 * np.cross(earth.OMEGA_IE_E, v_e) - earth.gravity_ecef(r_e))
        w_ib_b = w_nb_b + quat.rotate(q_be, earth.OMEGA_IE_E)
        return Truth(t=t, r_e=r_e, v_e=v_e, q_eb=q_eb, f_b=f_b, w_ib_b=w_ib_b)


SPIN_8 = Spinning(8.0, 1.0, 30.0)
"""8 rad/s about an axis 30 deg off the vertical that precesses at 1 rad/s (|w| up to 8.9 rad/s)."""
SPIN_8_CIRCLING = Spinning(8.0, 1.0, 30.0, radius_m=50.0, circle_rad_s=0.5)
"""The same while circling: an acceleration of 12.5 m/s^2 turning at 0.5 rad/s."""
SPIN_20_WOBBLING = Spinning(20.0, 2.0, 20.0, radius_m=50.0, circle_rad_s=0.5)
"""20 rad/s about an axis 20 deg off the vertical precessing at 2 rad/s: 0.68 rad/s of coning."""


def test_the_spinning_truth_is_its_own_derivative():
    # The closed-form rates and velocity against central differences of the closed-form attitude
    # (step 1e-5 s: error h^2 |w|^3 / 6 ~ 1e-7 rad/s at 20 rad/s) and position (step 1e-3 s: the
    # 6.4e6 m ECEF coordinates round at 1e-9 m, 5e-7 m/s over the step).
    for t in (0.3, 1.234, 7.9):
        truth = SPIN_20_WOBBLING.truth(np.array([t - 1e-5, t, t + 1e-5]))
        turn = quat.multiply(quat.conjugate(truth.q_eb[0]), truth.q_eb[2])
        np.testing.assert_allclose(quat.log(turn) / 2e-5, truth.w_eb_b[1], rtol=0, atol=1e-5)
        truth = SPIN_20_WOBBLING.truth(np.array([t - 1e-3, t, t + 1e-3]))
        np.testing.assert_allclose((truth.r_e[2] - truth.r_e[0]) / 2e-3, truth.v_e[1], rtol=0, atol=1e-5)
    # Without the circle the accelerometers read gravity's reaction alone: up in ENU axes.
    still = SPIN_8.truth(np.array([2.0]))
    g = np.linalg.norm(earth.gravity_ecef(SPIN_8.r0_e))
    np.testing.assert_allclose(quat.rotate(still.q_eb, still.f_b)[0] @ SPIN_8.c_en, [0.0, 0.0, g], atol=1e-9)
    assert np.linalg.norm(still.w_eb_b) > 8.0


# --- the kernel ------------------------------------------------------------------------

def kernel_errors(trajectory, scheme, rate_hz, duration_s):
    """Final (position m, velocity m/s, attitude rad) errors of ``integrate.integrate`` started at
    the truth and fed the truth's readings at ``rate_hz``."""
    dt = 1.0 / rate_hz
    truth = trajectory.truth(np.arange(round(duration_s * rate_hz) + 1) * dt)
    r, v, q = truth.r_e[0], truth.v_e[0], truth.q_eb[0]
    f, w = truth.f_b, truth.w_ib_b
    for k in range(len(truth) - 1):
        r, v, q = integrate.integrate(scheme, r, v, q, f[k], f[k + 1], w[k], w[k + 1], dt)
    return np.array([np.linalg.norm(r - truth.r_e[-1]), np.linalg.norm(v - truth.v_e[-1]),
                     float(attitude_error_rad(truth.q_eb[-1], quat.normalize(q)))])


@pytest.mark.parametrize("trajectory", [SPIN_8_CIRCLING, SPIN_20_WOBBLING], ids=["8_rad_s", "20_rad_s"])
def test_the_kernel_is_second_order_on_fast_coning_and_study_first_order(trajectory):
    """5 s at 100, 200 and 400 Hz (|w| dt up to 0.2 rad).

    ``second_order`` and ``rk4`` take the readings linear between samples, whose error is
    O(dt^2) per unit time: each halving divides every error by 4. ``study`` holds the start's
    readings over each interval, a lag of half a sample: its errors halve. Bounds: 10 % about
    4 and 2, the next order's share at |w| dt = 0.2 (measured within 2.1 %).
    """
    errors = {scheme: np.array([kernel_errors(trajectory, scheme, rate, 5.0) for rate in (100, 200, 400)])
              for scheme in integrate.SCHEMES}
    for scheme, expected in (("second_order", 4.0), ("rk4", 4.0), ("study", 2.0)):
        ratios = errors[scheme][:-1] / errors[scheme][1:]
        assert np.all(np.abs(ratios / expected - 1.0) < 0.1), (scheme, ratios)
    # Both second-order schemes pay the same leading error, the interpolation's: equal errors,
    # which the order alone would not show (without the coning or the sculling term second_order
    # stays second order with twice the attitude or position error). Bound: 5 %, the schemes'
    # difference at the next order (measured at most 2.5 %, attitude at 20 rad/s and 100 Hz).
    np.testing.assert_allclose(errors["second_order"], errors["rk4"], rtol=0.05)
    # Far below the study's, and further with every halving (measured at 100, 200, 400 Hz: 15,
    # 30, 60 times below in attitude at 20 rad/s, 33, 66, 133 at 8 rad/s; 14 to 54 in position).
    attitude = {scheme: e[:, 2] for scheme, e in errors.items()}
    assert np.all(attitude["second_order"] < attitude["study"] / np.array([10.0, 20.0, 40.0]))
    assert np.all(errors["second_order"][:, 0] < errors["study"][:, 0] / np.array([10.0, 20.0, 40.0]))


# --- the filters on noise-free readings ----------------------------------------------------

MANOEUVRING = Manoeuvring(duration_s=60.0)
# The filter is told the readings are nearly exact and the start known: reading noise of
# 1e-4 m/s^2 and 1e-6 rad/s, position to 1 mm, velocity to 0.1 mm/s, attitude to 2e-5 deg, sensors
# near perfect (priors and random walks of 1e-8 in scale, 1e-6 m/s^2 and 1e-9 rad/s in bias).
# Tight so that the sigma-point cloud stays where the motion is linear and its mean is the
# integration of the readings (a wide attitude spread has an unscented mean of its own, which is
# no integration error); and so that the 3-sigma check means something: the position sigma ends
# at 1.6 cm (the tilt prior's 6 mm after 60 s, the readings' noise), and the study integrator's
# 27 cm then lies 30 sigma out. A gyro-bias prior of 1e-7 rad/s alone would give 3.5 cm
# (g b T^3 / 6).
TIGHT = {"accel_noise_std_m_s2": 1e-4, "gyro_noise_std_rad_s": 1e-6, "initial_position_std_m": 1e-3,
         "initial_velocity_std_m_s": 1e-4, "initial_attitude_std_deg": [2e-5] * 3,
         "initial_scale_factor_std": 1e-8, "initial_accel_bias_std_m_s2": 1e-6,
         "initial_gyro_bias_std_rad_s": 1e-9, "scale_factor_random_walk_per_sqrt_s": 1e-10,
         "accel_bias_random_walk_m_s2_per_sqrt_s": 1e-7, "gyro_bias_random_walk_rad_s_per_sqrt_s": 1e-9}
FORMULATIONS = [("input", 21), ("input", 15), ("measurement", 16), ("measurement", 28)]


@dataclass(frozen=True)
class Run:
    final_error_m: float
    worst_sigmas: float
    """Largest |error| / sigma of any ECEF position axis at the epochs checked (every second)."""
    final_sigma_m: float
    repairs: int


@functools.cache
def manoeuvring_run(imu_role, states, integrator, rate_hz):
    """The tight filter over the manoeuvring trajectory's first 60 s (cached: several tests
    read the same runs)."""
    dt = 1.0 / rate_hz
    truth = MANOEUVRING.truth(np.arange(round(60.0 * rate_hz) + 1) * dt)
    est = Estimator(EstimatorConfig(imu_role=imu_role, filter_states=states, integrator=integrator, **TIGHT))
    est.initialize(truth.t[0], truth.r_e[0], truth.v_e[0], truth.q_eb[0], truth.f_b[0], truth.w_ib_b[0])
    worst = 0.0
    for k in range(1, len(truth)):
        assert est.step(truth.t[k], truth.f_b[k], truth.w_ib_b[k]).status == "updated"
        if k % rate_hz == 0:
            s = est.solution()
            worst = max(worst, float(np.max(np.abs(s.r_e - truth.r_e[k]) / np.sqrt(np.diag(s.cov_r_e)))))
    s = est.solution()
    return Run(float(np.linalg.norm(s.r_e - truth.r_e[-1])), worst, float(np.sqrt(np.trace(s.cov_r_e))),
               est.covariance_repairs)


@pytest.mark.parametrize(("imu_role", "states"), FORMULATIONS)
def test_every_formulation_integrates_the_manoeuvring_trajectory_to_a_centimetre(imu_role, states):
    # 200 Hz, 60 s: rest, a 2.5 m/s^2 acceleration to 30 m/s, a left turn at 8 deg/s. The
    # default configuration of each formulation (second_order) but for the tight priors.
    run = manoeuvring_run(imu_role, states, "second_order", 200)
    assert run.final_error_m < 0.01
    assert run.worst_sigmas <= 3.0  # at every second, the end included
    assert run.final_sigma_m < 0.03  # the check above is not vacuous (study's error: 30 sigma)
    assert run.repairs == 0


@pytest.mark.parametrize(("imu_role", "states"), [("input", 15), ("measurement", 16)])
@pytest.mark.parametrize(("integrator", "low", "high"), [("second_order", 3.5, 4.5), ("rk4", 3.5, 4.5),
                                                         ("study", 1.8, 2.2)])
def test_halving_dt_quarters_the_position_error_but_the_study_integrators_halves(integrator, low, high,
                                                                                  imu_role, states):
    # 100 -> 200 Hz. second_order and rk4 are second order (the linear interpolation of the
    # readings is): the error falls 4x. study holds each reading over the interval after it, a
    # lag of half a sample, first order: 2x. Bounds: the next order's share at 100 Hz (measured
    # 4.00 and 2.01) is far inside them; the other formulations (21, 28) measure the same.
    ratio = (manoeuvring_run(imu_role, states, integrator, 100).final_error_m
             / manoeuvring_run(imu_role, states, integrator, 200).final_error_m)
    assert low <= ratio <= high


def test_the_centimetre_and_three_sigma_checks_catch_a_first_order_integrator():
    # The same checks on the study integrator's run of the test above (27 cm at 200 Hz): both fail.
    run = manoeuvring_run("input", 15, "study", 200)
    assert run.final_error_m > 0.1
    assert run.worst_sigmas > 10.0


# --- nothing drifts where it is unobservable ------------------------------------------------

UNAIDED_CASES = {"spin_8_rad_s": (SPIN_8, 10.0, 200), "manoeuvring": (MANOEUVRING, 60.0, 100)}
"""Trajectory, duration (s) and rate (Hz) of each unaided case."""


@dataclass(frozen=True)
class Unaided:
    attitude_rad: np.ndarray
    """Attitude error at every second."""
    sensor_sigmas: np.ndarray | None
    """Sensor-error estimates over their prior sigmas at every second (rows), None without them."""
    gyro_scale: slice | None
    """Where the gyro scale factors sit in a row of ``sensor_sigmas``."""
    repairs: int


@functools.cache
def unaided_run(case, imu_role, states, sensor_errors_from_imu=False):
    """A filter of the default configuration (priors, noise) started at the truth of ``case`` and
    fed its readings: a perfect sensor (eq. 8 with zero scale-factor error and zero bias), no
    aiding (cached: two tests read each run)."""
    trajectory, duration_s, rate_hz = UNAIDED_CASES[case]
    dt = 1.0 / rate_hz
    truth = trajectory.truth(np.arange(round(duration_s * rate_hz) + 1) * dt)
    start = {"initial_latitude_deg": LAT_DEG, "initial_longitude_deg": LON_DEG, "initial_height_m": H_M}
    est = Estimator(EstimatorConfig(imu_role=imu_role, filter_states=states,
                                    sensor_errors_from_imu=sensor_errors_from_imu, **start))
    est.initialize(truth.t[0], truth.r_e[0], truth.v_e[0], truth.q_eb[0], truth.f_b[0], truth.w_ib_b[0])
    error = est.model.multiplicative_layout.error
    has_sensor_errors = "sensor_errors" in error
    prior_sigma = est.default_std()[error.sensor_errors] if has_sensor_errors else None
    attitude, sensor_sigmas = [], []
    for k in range(1, len(truth)):
        est.step(truth.t[k], truth.f_b[k], truth.w_ib_b[k])
        if k % rate_hz == 0:
            s = est.solution()
            attitude.append(float(attitude_error_rad(truth.q_eb[k], s.q_eb)))
            if has_sensor_errors:
                sensor_sigmas.append(s.sensor_errors / prior_sigma)
    gyro_scale = None
    if "s_g" in error:
        first = error.sensor_errors.start
        gyro_scale = slice(error.s_g.start - first, error.s_g.stop - first)
    return Unaided(np.array(attitude), np.array(sensor_sigmas) if has_sensor_errors else None, gyro_scale,
                   est.covariance_repairs)


# (imu_role, the count without scale factors, the count with them): the filters compared.
UNAIDED_PAIRS = [("input", 15, 21), ("measurement", 16, 28)]


@pytest.mark.parametrize(("imu_role", "small", "large"), UNAIDED_PAIRS)
@pytest.mark.parametrize("case", UNAIDED_CASES)
def test_unaided_sensor_error_estimates_stay_at_their_prior(case, imu_role, small, large):
    # Perfect readings, no aiding, the default priors (1 % scale factors, 0.1 m/s^2 and
    # 0.01 rad/s biases): the readings cannot tell a sensor error from the motion, so every
    # scale-factor and bias estimate stays within 1 sigma of its prior mean (zero), at every second.
    for states in (small, large):
        run = unaided_run(case, imu_role, states)
        if run.sensor_sigmas is not None:  # all but the 16-state filter
            assert np.all(np.abs(run.sensor_sigmas) <= 1.0), states
        assert run.repairs == 0


# A limit of the paper's formulation, not a defect to hide (docs/mechanization.md, "What the
# readings cannot tell"): its 28-state filter with consider sensor errors ends 1.7 rad off on
# SPIN_8 (the 16-state one: 0.21 rad) and 2.3e-3 rad off on the manoeuvring run (16 states:
# 1.5e-4 rad), its sensor-error estimates at zero all along. The scale factors do it: with their
# prior at 1e-8 instead of 1 % the 28-state attitude is the 16-state one. Its rates are estimated
# through them: the unscented IMU update of y = (1 + s) w with s uncertain does not return w = y.
# The input formulation, which meets this (the other parameter), is the default; strict, so that
# a change making the measurement formulation meet it shows.
MEASUREMENT_28_DRIFTS = pytest.mark.xfail(
    strict=True, reason="the 28-state measurement filter estimates its rates through uncertain scale factors "
    "(docs/mechanization.md)")


@pytest.mark.parametrize(("imu_role", "small", "large"), [
    UNAIDED_PAIRS[0], pytest.param(*UNAIDED_PAIRS[1], marks=MEASUREMENT_28_DRIFTS)])
@pytest.mark.parametrize("case", UNAIDED_CASES)
def test_unaided_sensor_errors_cost_no_attitude(case, imu_role, small, large):
    """Carrying the unobservable sensor errors costs the attitude nothing: the 28-state
    (21-state) filter's attitude error stays within 1.5x the 16-state (15-state) one, at every
    second. Errors below 1e-6 rad (the integration's own: 3.5e-4 rad after 10 s at 8 rad/s and
    200 Hz, 6e-6 rad on the manoeuvring run, but ~1e-9 rad in its first seconds of rest) are
    compared as 1e-6 rad: the ratio of two roundings says nothing."""
    floor = 1e-6
    small_error = np.maximum(unaided_run(case, imu_role, small).attitude_rad, floor)
    large_error = np.maximum(unaided_run(case, imu_role, large).attitude_rad, floor)
    assert np.all(large_error <= 1.5 * small_error)


def test_the_papers_filter_moves_its_sensor_errors_under_fast_rotation():
    # Why sensor_errors_from_imu is false by default: with it (the paper's filter) the IMU update
    # explains the motion the rates' random walk does not expect by scale factors and biases, and
    # with perfect readings at 8 rad/s they leave their prior within 10 s (measured: accelerometer
    # and gyro scale factors of +0.7, some 70 sigma; the issue measured +0.036 to +0.045 gyro
    # scale after 10 s at 8 rad/s). The consider default keeps them at zero (the test above).
    run = unaided_run("spin_8_rad_s", "measurement", 28, sensor_errors_from_imu=True)
    assert np.max(np.abs(run.sensor_sigmas[-1, run.gyro_scale])) > 1.0
