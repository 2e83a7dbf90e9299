"""Self-aiding that never fires in motion (issue 24, item 1): the stationarity detector sized from the
IMU's noise, and zero-motion updates gated, a contradicted detector decision withheld for the rest of
its interval and counted.

The scene: an IMU that turns in place, slowly (a handheld device panned, a robot turning on the spot),
with short pauses between the turns. Its velocity is zero throughout (a ZUPT is right everywhere); its
rate is not (a ZARU during a turn tells the gyro bias states the turn is a bias)."""

from __future__ import annotations

import functools
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import chi2

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.detectors import StationarityDetector
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.imu_grades import IMU_GRADES
from sins_ukf_core.measurements.schedule import detector_sizing
from sins_ukf_core.sim.faults import start_config
from sins_ukf_core.sim.imu import SimulatedImu
from sins_ukf_core.sim.trajectory import stationary
from sins_ukf_core.sim.trajectory_aided import StopAndGo

RATE_HZ = 200.0


def _turning_in_place(seed: int = 3, duration_s: float = 20.0):
    """2 s at rest, then turns of 20 deg over 4 s (5 deg/s on average, about 9 at the peak) with
    0.5 s pauses between, the IMU's position fixed; real ADIS16354 readings at 200 Hz."""
    trajectory = StopAndGo(duration_s=duration_s, initial_rest_s=2.0, stance_s=0.5, swing_s=4.0, stride_m=0.0,
                           lift_m=0.0, pitch_deg=0.0, turn_deg_per_stride=20.0)
    imu_data = SimulatedImu(mode="real", seed=seed).generate(trajectory, duration_s, output_rate_hz=RATE_HZ)
    return trajectory, imu_data


def _config(trajectory, imu_data, **overrides) -> EstimatorConfig:
    values = dict(zupt_enabled=True, zaru_enabled=True, imu_role="input", filter_states=15,
                  init_mode="static_levelling", levelling_samples=200)
    return start_config(trajectory, imu_data, **(values | overrides))


def _true_rate_rad_s(imu_data) -> np.ndarray:
    """|w_eb_b| per reading (rad/s): the body's rate relative to the Earth, less its rate."""
    truth = imu_data.truth
    earth_rate_b = quat.rotate(quat.conjugate(truth.q_eb), np.array([0.0, 0.0, 7.292115e-5]))
    return np.linalg.norm(truth.w_ib_b - earth_rate_b, axis=-1)


def _zaru_applied(est: Estimator, imu_data) -> np.ndarray:
    """Per reading, whether a zero-rate update was applied at it (the counter's step)."""
    counts = est.aiding_counters["zero_angular_rate"]
    applied = np.zeros(len(imu_data.t), dtype=bool)
    for k, t in enumerate(imu_data.t):
        before = counts["applied"]
        est.step(t, imu_data.accel_b[k], imu_data.gyro_b[k])
        applied[k] = counts["applied"] > before
    return applied


def test_the_detector_sized_from_the_noise_passes_rest_at_its_probability():
    """White noise of the reading stds and biases within the profile's turn-on stds: the share of
    still windows called still is at least ``stationary_probability`` (less a sampling margin); the
    old fixed default (3e5 on 0.01 m/s^2 and 0.0017 rad/s), sized for no sensor in particular, calls
    the same IMU turning at 0.5 rad/s (28 deg/s) still, which the noise-sized one calls moving."""
    config = EstimatorConfig(imu_profile="adis16354", stationary_window=10)
    threshold, sigma_a, sigma_w = detector_sizing(config)
    assert (sigma_a, sigma_w) == (config.accel_noise_std_m_s2, config.gyro_noise_std_rad_s)
    biases = (chi2.ppf(0.999, 1) * (config.initial_accel_bias_std_m_s2 / sigma_a) ** 2
              + chi2.ppf(0.999, 3) * (config.initial_gyro_bias_std_rad_s / sigma_w) ** 2)
    expected = chi2.ppf(0.999, 58) / 10 + biases
    assert threshold == pytest.approx(expected)
    rng = np.random.default_rng(5)
    n = 20_000
    still_share = {}
    for sizing in ("noise", "given"):
        for turn_rad_s in (0.0, 0.5):
            threshold, sigma_a, sigma_w = detector_sizing(config.replace(stationary_sizing=sizing))
            detector = StationarityDetector(10, threshold, sigma_a, sigma_w)
            bias_a = rng.normal(0.0, config.initial_accel_bias_std_m_s2, 3)
            bias_w = rng.normal(0.0, config.initial_gyro_bias_std_rad_s, 3) + [0.0, 0.0, turn_rad_s]
            noise_a = rng.normal(0.0, config.accel_noise_std_m_s2, (n, 3))
            accel = np.array([0.0, 0.0, 9.80665]) + bias_a + noise_a
            gyro = bias_w + rng.normal(0.0, config.gyro_noise_std_rad_s, (n, 3))
            decisions = [detector.update(a, w) for a, w in zip(accel, gyro, strict=True)]
            still_share[sizing, turn_rad_s] = np.mean(decisions[9:])
    assert still_share["noise", 0.0] >= 0.995, still_share
    assert still_share["noise", 0.5] <= 0.01, still_share
    assert still_share["given", 0.5] >= 0.99, still_share


def test_no_zero_rate_update_while_the_rate_exceeds_what_the_noise_explains():
    """Turning in place with pauses, the default detector and gate: no ZARU is applied at a reading
    whose window holds a rate beyond what the update's own noise and the bias prior explain (the
    gate's quantile of ``sigma_g^2 / W + zaru_std^2 + sigma_bg^2``), while the pauses' real rest
    passes (ZARUs applied in them). With the old fixed detector and no gate (``stationary_sizing``
    given, ``zero_motion_gating_probability`` 1) ZARUs land in the turns and the gyro z bias takes
    them: its error ends several times the default's (the test can fail). What neither sees, rates
    of 0.01-0.03 rad/s at a turn's start, moves the bias a little (measured 0.004 rad/s here)."""
    trajectory, imu_data = _turning_in_place()
    rate = _true_rate_rad_s(imu_data)
    window = EstimatorConfig().stationary_window
    # The largest true rate in each reading's trailing window (what a ZARU at that reading averages).
    peak = np.array([rate[max(0, k - window + 1):k + 1].max() for k in range(len(rate))])
    applied_in_turns, bias_errors = {}, {}
    for gate in (None, 1.0):
        overrides = ({} if gate is None
                     else {"zero_motion_gating_probability": gate, "stationary_sizing": "given"})
        config = _config(trajectory, imu_data, **overrides)
        est = Estimator(config)
        applied = _zaru_applied(est, imu_data)
        explained = np.sqrt(chi2.ppf(config.zero_motion_gating_probability if gate is None else 0.99999, 3)
                            * (config.gyro_noise_std_rad_s**2 / window + config.zaru_std_rad_s**2
                               + config.initial_gyro_bias_std_rad_s**2))
        applied_in_turns[gate] = int(np.count_nonzero(applied & (peak > explained)))
        started = np.arange(len(peak)) >= config.levelling_samples + window
        at_rest = (peak < 1e-9) & started
        # One ZARU per window of a still run (disjoint windows): at most 1 / W of the rest readings;
        # levelled (gate None), none in the last zaru_confirm_windows windows of each rest.
        rests = np.count_nonzero(np.diff(at_rest.astype(int)) == 1)
        unconfirmed = config.zaru_confirm_windows * rests if gate is None else 0
        windows = np.count_nonzero(at_rest) / window - unconfirmed
        assert windows > 10 and np.count_nonzero(applied & at_rest) > 0.5 * windows, gate
        bias_errors[gate] = abs(est.solution().sensor_errors[-1] - imu_data.gyro_bias_b[-1, 2])
        if gate is None:
            assert applied_in_turns[gate] == 0
            counts = est.aiding_counters["zero_angular_rate"]
            # Refused at a turn's start by the rate test against the levelled rest rate (counted turning),
            # before the gate sees them; the detector calls the turn moving within the next W readings.
            assert counts["turning"] > 0
    assert applied_in_turns[1.0] > 100, applied_in_turns
    assert bias_errors[1.0] > 3.0 * bias_errors[None], bias_errors


@functools.cache
def _slow_turns_zaru(rate_test: bool, seed: int = 3, **overrides) -> tuple[np.ndarray, float, float, float]:
    """Turns of 3 deg in 4 s (0.75 deg/s on average, 1.4 at the peak: below what the noise-sized
    detector sees, about 2.5 of the 200 Hz reading noise's stds) with 0.5 s pauses, levelled over 1 s;
    per reading the true mean rate of each ZARU's window (NaN where none was applied), the bound the
    noise explains (rad/s), the z gyro bias error at the end and its published std (rad/s).
    ``rate_test`` False: the rest rate forgotten after levelling (the old behaviour: no rate test, and
    each window's ZARU made at once, not ``zaru_confirm_windows`` windows later). Cached: the two
    slow-turns tests both read the default run of seed 3 (a 30 s drive, the filter's whole cost);
    callers only read what it returns."""
    trajectory = StopAndGo(duration_s=30.0, initial_rest_s=2.0, stance_s=0.5, swing_s=4.0, stride_m=0.0,
                           lift_m=0.0, pitch_deg=0.0, turn_deg_per_stride=3.0)
    imu_data = SimulatedImu(mode="real", seed=seed).generate(trajectory, 30.0, output_rate_hz=RATE_HZ)
    config = _config(trajectory, imu_data, **overrides)
    est = Estimator(config)
    if not rate_test:
        levelled = est.self_aiding.levelled

        def levelled_without_the_rest_rate(*args):
            levelled(*args)
            est.self_aiding._rest_rate = None  # the detector still referred to the rest, as before

        est.self_aiding.levelled = levelled_without_the_rest_rate
    applied = _zaru_applied(est, imu_data)
    w = config.stationary_window
    rate = _true_rate_rad_s(imu_data)
    mean = np.convolve(rate, np.ones(w) / w)[:len(rate)]
    # A ZARU made at a reading takes the window zaru_confirm_windows windows back.
    delay = config.zaru_confirm_windows * w if rate_test else 0
    mean = np.concatenate((np.full(delay, np.nan), mean[:len(mean) - delay]))
    bound = np.sqrt(chi2.ppf(config.stationary_probability, 3)
                    * config.gyro_noise_std_rad_s**2 * (1.0 / w + 1.0 / config.levelling_samples))
    z = est.model.layout.error.b_g.start + 2
    window_mean = np.where(applied, mean, np.nan)
    window_mean.flags.writeable = False  # shared by the cache's callers
    return (window_mean, float(bound),
            abs(est.solution().sensor_errors[-1] - imu_data.gyro_bias_b[-1, 2]), float(np.sqrt(est.p[z, z])))


def test_slow_turns_below_the_detector_get_no_zero_rate_update_the_noise_does_not_explain():
    """Issue 24 item 1: no zero-rate update while the rate exceeds what the noise explains. A steady
    turn adds ``r^2 / sigma_g^2`` per reading to a SHOE statistic of about 6, so the detector calls
    turns up to about 2.5 reading stds still; a ZARU's window mean has sqrt(W) less noise. Levelled,
    the window's mean rate is tested against the rest rate static levelling measured: no ZARU falls
    where the true mean rate is 1.5 times the noise's bound (the chi-square quantile of the window
    mean's and the rest mean's noise) and the z bias error is smaller than without the test, which
    (the rest rate not kept: the old code's behaviour) lets dozens in and the bias take the turns."""
    window_rate, bound, bias_error, _ = _slow_turns_zaru(True, 3)
    old_rate, _, old_bias_error, _ = _slow_turns_zaru(False, 3)
    # Measured: 3 of 132 above the bound (what the noise lets through at its quantile), none above 1.5
    # times it; the old behaviour 94 of 451 and 9; the z bias error 0.0024 against 0.0073 rad/s.
    assert np.count_nonzero(window_rate > bound) <= 6
    assert np.count_nonzero(window_rate > 1.5 * bound) == 0
    assert np.count_nonzero(old_rate > bound) > 50
    assert np.count_nonzero(np.isfinite(window_rate)) > 60  # the pauses still get theirs
    assert bias_error < 0.5 * old_bias_error, (bias_error, old_bias_error)


def test_slow_turns_leave_the_gyro_bias_error_within_its_published_sigma():
    """Issue 24 item 3 on the slow turns above: the z gyro bias error at the end of the drive is
    within 3 of its published sigmas, and over six seeds its NEES (one dof) lies in its two-sided
    95 % interval on at least five. Each ZARU made at once (``zaru_confirm_windows`` 0), the windows
    of a turn's slow start, below what any test sees, move the bias the same way one after another,
    each fused as independent white noise: measured 5.3 sigmas on seed 3 (the test can fail; before
    the trailing scales too, 0.0024 rad/s against a sigma of 0.00036, 6.6; on seeds 0-5 6.6 to 11.3).
    Made eight windows later (the default), measured: 1.86, 0.58, 0.53, -0.35, 0.44, 0.35 sigma."""
    _, _, at_once, std = _slow_turns_zaru(True, 3, zaru_confirm_windows=0)
    assert at_once > 3.0 * std, (at_once, std)
    low, high = chi2.ppf(0.025, 1), chi2.ppf(0.975, 1)
    nees = []
    for seed in range(6):
        _, _, bias_error, std = _slow_turns_zaru(True, seed)
        if seed == 3:
            assert bias_error < 3.0 * std, (bias_error, std)
        nees.append((bias_error / std) ** 2)
    assert np.count_nonzero((np.array(nees) > low) & (np.array(nees) < high)) >= 5, nees


def test_a_contradicted_stance_is_counted_and_withheld_for_its_interval():
    """A detector too loose for this IMU (the old fixed default: ``stationary_sizing`` given) calls
    the slow turns still. Gated, each such decision the ZARU's innovation contradicts is counted
    (``contradicted``) and the update withheld for the rest of that interval (``withheld``, one
    per update it would have made, every W readings; here the detector never says moving, so that
    is the rest of the run: the cost of a detector blind to the motion), never forced in. Ungated,
    the turns go into the bias: its error is several times larger. (Gated, the first turn's start,
    before the gate refuses, still moves it: 0.0015 rad/s here, several of its sigmas; measured,
    not hidden.)"""
    trajectory, imu_data = _turning_in_place(seed=4)
    errors = {}
    for gate in (None, 1.0):
        ungated = {} if gate is None else {"zero_motion_gating_probability": gate}
        overrides = {"stationary_sizing": "given"} | ungated
        est = Estimator(_config(trajectory, imu_data, **overrides))
        for k, t in enumerate(imu_data.t):
            est.step(t, imu_data.accel_b[k], imu_data.gyro_b[k])
        sol = est.solution()
        errors[gate] = sol.sensor_errors[-1] - imu_data.gyro_bias_b[-1, 2], np.sqrt(sol.covariance[-1, -1])
        counts = est.aiding_counters["zero_angular_rate"]
        if gate is None:
            # The loose detector never calls these turns moving: one interval, contradicted at its
            # first turn, the ZARU withheld from then on.
            assert counts["contradicted"] >= 1
            # One ZARU falls every W readings of a still run: so does each withheld one.
            assert counts["withheld"] > 0.5 * len(imu_data.t) / est.config.stationary_window
            assert counts["recovered"] == 0
        else:
            assert counts["contradicted"] == counts["withheld"] == 0
    assert abs(errors[1.0][0]) > 3.0 * abs(errors[None][0]), errors


def test_a_zupt_does_not_steer_the_gyro_bias_about_the_vertical():
    """Turning in place, level, ZUPT alone (right everywhere: the position is fixed): the bias about
    the vertical reaches the velocity only through the heading (the Earth's rate, the horizontal
    specific force it turns), unobservable at a MEMS gyro's level, so the ZUPTs must leave it where
    levelling put it (measured 1e-5 rad/s, the projection's vertical being the estimate's). Before
    the ZUPT's gain was projected off it, they moved it by 0.004 rad/s (0.23 deg/s: 4 deg of
    heading a minute), with or without the continuous gravity update."""
    trajectory, imu_data = _turning_in_place()
    for gravity in ("never", "auto"):
        est = Estimator(_config(trajectory, imu_data, zaru_enabled=False, filter_states=21,
                                gravity_continuous_mode=gravity))
        levelled = None
        for k, t in enumerate(imu_data.t):
            est.step(t, imu_data.accel_b[k], imu_data.gyro_b[k])
            if levelled is None and est.initialised:
                levelled = est.solution().sensor_errors[-1]
        assert est.aiding_counters["zero_velocity"]["applied"] > 1000
        assert abs(est.solution().sensor_errors[-1] - levelled) < 1e-4, gravity


def test_the_zero_rate_updates_publish_the_gyro_bias_std_their_readings_support():
    """At rest, tilted, ZARU alone, six seeds of the real ADIS16354 at 200 Hz for 20 s: the gyro
    bias error over its published std has an RMS near 1 (measured 1.04). Made at every reading on
    overlapping windows, each reading counted W = 10 times, it was 2.17: a std too small by about
    sqrt(W) for the same error (the test can fail)."""
    from sins_ukf_core.sim.faults import start_config as start
    from sins_ukf_core.sim.trajectory import stationary
    ratios = []
    for seed in range(6):
        trajectory = stationary(rpy0_deg=(20.0, -30.0, 40.0), duration_s=20.0)
        imu_data = SimulatedImu(mode="real", seed=seed).generate(trajectory, 20.0, output_rate_hz=RATE_HZ)
        est = Estimator(start(trajectory, imu_data, zaru_enabled=True, imu_role="input", filter_states=15,
                              init_mode="static_levelling", levelling_samples=200,
                              gravity_continuous_mode="never"))
        for k, t in enumerate(imu_data.t):
            est.step(t, imu_data.accel_b[k], imu_data.gyro_b[k])
        sol = est.solution()
        # 15 states: the gyro biases are the last three, of the state and of its covariance.
        error = sol.sensor_errors[-3:] - imu_data.gyro_bias_b[-1]
        ratios.append(error / np.sqrt(np.diag(sol.covariance)[-3:]))
    rms = float(np.sqrt(np.mean(np.square(ratios))))
    assert 0.6 < rms < 1.5, rms


def test_the_profiles_give_a_detector_each():
    """Every profile sizes a finite detector whose threshold is at least the rest quantile."""
    for name in IMU_GRADES:
        threshold, sigma_a, sigma_w = detector_sizing(EstimatorConfig(imu_profile=name))
        assert np.isfinite(threshold) and threshold >= chi2.ppf(0.999, 58) / 10
        assert sigma_a > 0 and sigma_w > 0


# --- the foot (issue 24, item 5): an adaptive threshold, the levelled gyro bias, saturation ------------
def _shoe_readings(rng, n: int, gyro_std_rad_s: float) -> tuple[np.ndarray, np.ndarray]:
    accel = np.array([0.0, 0.0, 9.80665]) + rng.normal(0.0, 0.01, (n, 3))
    return accel, rng.normal(0.0, gyro_std_rad_s, (n, 3))


def test_an_adaptive_threshold_finds_a_fast_gaits_stances_and_not_continuous_motion():
    """Strides of a swing (rates of 3 rad/s) and a stance that never gets still (0.05 rad/s of
    roll, T about 25 times the fixed threshold): the fixed threshold finds no stance; adapted to
    10 times the last 300 readings' least T it finds most of every stance and no swing. Continuous
    motion at the stance's level with no swing between: the ceiling keeps it moving."""
    rng = np.random.default_rng(8)
    sigma_a, sigma_w = 0.01, 0.01
    accel, gyro, stance = [], [], []
    for _ in range(6):
        for n, std, still in ((100, 3.0, False), (40, 0.05, True)):
            a, w = _shoe_readings(rng, n, std)
            accel.append(a), gyro.append(w), stance.append(np.full(n, still))
    accel, gyro, stance = np.concatenate(accel), np.concatenate(gyro), np.concatenate(stance)
    decisions = {}
    for ratio in (0.0, 10.0):
        detector = StationarityDetector(5, 1.0, sigma_a, sigma_w)
        detector.adapt(ratio, 300, 200.0)
        decisions[ratio] = np.array([detector.update(a, w) for a, w in zip(accel, gyro, strict=True)])
    assert not decisions[0.0].any()
    assert decisions[10.0][stance].mean() > 0.6 and not decisions[10.0][~stance].any()
    detector = StationarityDetector(5, 1.0, sigma_a, sigma_w)
    detector.adapt(10.0, 300, 20.0)
    a, w = _shoe_readings(rng, 2000, 0.05)
    assert not any(detector.update(x, y) for x, y in zip(a, w, strict=True))


def _levelled(**overrides) -> Estimator:
    """Levelled, then one reading on: no other aiding (the continuous gravity, on by default after
    static levelling, would move the biases at that reading)."""
    config = EstimatorConfig(init_mode="static_levelling", levelling_samples=20, imu_role="input",
                             filter_states=15, gravity_continuous_mode="never", **overrides)
    est = Estimator(config)
    rng = np.random.default_rng(2)
    for k in range(21):
        est.step(0.005 * k, np.array([0.0, 0.0, 9.81]) + rng.normal(0.0, 0.01, 3),
                 np.array([0.0, 0.0, 0.008]) + rng.normal(0.0, 0.007, 3))
    return est


def test_levelling_may_leave_the_gyro_bias_to_its_prior():
    """A 0.1 s levelling window whose z rate reads 0.008 rad/s (a foot moving a little: pyshoe
    2017-11-22-11-49-29 read that, where its still periods read below 0.002): by default the bias
    starts there; ``levelling_gyro_bias`` false starts it at zero with its prior std."""
    taken = _levelled()
    layout = taken.model.layout
    assert taken.x[layout.state.b_g][2] == pytest.approx(0.008, abs=0.005)
    prior = _levelled(levelling_gyro_bias=False, initial_gyro_bias_std_rad_s=0.002)
    assert np.all(prior.x[prior.model.layout.state.b_g] == 0.0)
    b_g = prior.model.layout.error.b_g
    assert np.sqrt(np.diag(prior.p[b_g, b_g])) == pytest.approx([0.002] * 3, rel=0.05)


def test_a_clipped_reading_is_counted_and_inflates_its_step():
    """An accelerometer axis at its range: ``hold`` predicts with the last good reading; ``inflate``
    uses the reading with that axis's variance raised by the range squared: the velocity variance
    grows by about (range dt)^2 on it, counted ``saturated`` either way."""
    grown = {}
    for policy in ("hold", "inflate"):
        est = _levelled(accel_range_m_s2=63.6, saturation_policy=policy)
        v = est.model.layout.error.v_e
        before = np.trace(est.p[v, v])
        est.step(0.105, np.array([63.6, 0.0, 9.81]), np.zeros(3))
        grown[policy] = np.trace(est.p[v, v]) - before
        assert est.counters["saturated"] == 1
    assert grown["inflate"] == pytest.approx((63.6 * 0.005) ** 2, rel=0.2)
    assert grown["hold"] < 1e-3 * grown["inflate"]


@pytest.mark.parametrize("glitch", [1e8, 1e30])
def test_a_clipped_reading_far_past_the_range_is_taken_at_the_range(glitch):
    """``inflate`` takes a clipped axis at its range: a garbled value far past it (a 1e30 used as it
    came left the position 1e259 m off at a 0.01 m std and every later reading refused) moves the
    velocity by at most the range for one reading, inside the inflated variance, and the filter
    goes on stepping."""
    est = _levelled(accel_range_m_s2=63.6, saturation_policy="inflate")
    est.step(0.105, np.array([glitch, 0.0, 9.81]), np.zeros(3))
    v = est.model.layout.error.v_e
    speed, std = np.linalg.norm(est.x[est.model.layout.state.v_e]), np.sqrt(np.trace(est.p[v, v]))
    assert speed <= 63.6 * 0.005 * 1.01 and speed <= 3.0 * std, (speed, std)
    for k in range(22, 60):
        assert est.step(0.005 * k, np.array([0.0, 0.0, 9.81]), np.zeros(3)).status == "updated"
    assert est.counters["saturated"] == 1 and np.isfinite(est.p).all()


@pytest.mark.parametrize("policy", ["hold", "inflate"])
def test_a_clipped_reading_is_left_out_of_static_levelling(policy):
    """A still, level IMU whose levelling window holds one clipped reading (100 m/s^2 on x past a
    63.6 range): levelled level either way (averaged in, inflate's tilted the window by 27 deg at a
    0.5 deg std), the reading counted ``saturated``."""
    config = EstimatorConfig(init_mode="static_levelling", levelling_samples=20, accel_range_m_s2=63.6,
                             saturation_policy=policy)
    est = Estimator(config)
    k = 0
    while est.x is None:
        est.step(0.005 * k, np.array([100.0 if k == 3 else 0.0, 0.0, 9.81]), np.zeros(3))
        k += 1
    assert k == 21 and est.counters["saturated"] == 1
    roll, pitch, _ = quat.to_rpy(est.solution().q_nb)
    assert abs(roll) < 1e-9 and abs(pitch) < 1e-9


def _rolled_reading(roll_rad: float) -> np.ndarray:
    """A still IMU's specific force, rolled by ``roll_rad`` about x, at the default site's gravity."""
    return G_SITE * np.array([0.0, np.sin(roll_rad), np.cos(roll_rad)])


G_SITE = float(earth.normal_gravity_magnitude(np.radians(55.0), 0.0))  # the default site's, m/s^2
HANDHELD = {"init_mode": "static_levelling", "levelling_samples": 100, "zupt_enabled": True,
            "zaru_enabled": True}


def test_a_window_that_turns_while_it_levels_is_counted_and_the_rest_after_it_is_found():
    """Turning about x at a varying 0.5-1.5 rad/s through the 0.5 s window, then still for 10 s: the
    window is counted ``levelled_in_motion``, its roll published with a std that covers the turn,
    the gyro bias not taken from its 1 rad/s mean, and the rest after it detected (taken as the
    reference of rest, it made no ZUPT in 60 s and left the roll 7.8 deg off at a 0.4 deg std)."""
    est, dt, roll = Estimator(EstimatorConfig(**HANDHELD)), 0.005, 0.0
    for k in range(100):
        rate = 1.0 + 0.5 * np.sin(2.0 * np.pi * k * dt)
        est.step(k * dt, _rolled_reading(roll), np.array([rate, 0.0, 0.0]))
        roll += rate * dt if k < 99 else 0.0
    assert est.counters["levelled_in_motion"] == 1
    error = quat.to_rpy(est.solution().q_nb)[0] - roll
    assert abs(error) > np.radians(5.0) and abs(error) < 3.0 * np.sqrt(est.solution().cov_pose_n[3, 3])
    assert np.all(est.x[est.model.layout.state.b_g] == 0.0)
    for k in range(100, 2100):
        est.step(k * dt, _rolled_reading(roll), np.zeros(3))
    assert est.aiding_counters["zero_velocity"]["applied"] > 1000
    assert abs(quat.to_rpy(est.solution().q_nb)[0] - roll) < np.radians(0.5)


@pytest.mark.parametrize("seed", range(4))
def test_a_still_noisy_window_with_turn_on_biases_levels_as_still(seed):
    """The stillness test's false alarms: a simulated ADIS16354 at rest (its white noise and turn-on
    biases drawn from the profile the test is sized by), four seeds, none called moving."""
    data = SimulatedImu(mode="real", seed=seed).generate(stationary(duration_s=1.0), 1.0,
                                                         output_rate_hz=200.0)
    est = Estimator(EstimatorConfig(**HANDHELD, accel_noise_std_m_s2=data.accel_noise_std_m_s2,
                                    gyro_noise_std_rad_s=data.gyro_noise_std_rad_s))
    for t, a, w in zip(data.t[:101], data.accel_b, data.gyro_b, strict=False):
        est.step(t, a, w)
    assert est.initialised and est.counters["levelled_in_motion"] == 0


def test_a_gap_inside_the_levelling_window_starts_it_again():
    """Half a window level, a gap longer than ``max_gap_s``, then the IMU set down rolled by 30 deg:
    the window starts again after the gap (counted ``levelling_restarted``), so the roll is 30 deg
    (averaged across the gap it was 15 deg, at 15 of its stds)."""
    est = Estimator(EstimatorConfig(**HANDHELD))
    for k in range(50):
        est.step(0.005 * k, _rolled_reading(0.0), np.zeros(3))
    k = 0
    while not est.initialised:
        est.step(300.0 + 0.005 * k, _rolled_reading(np.radians(30.0)), np.zeros(3))
        k += 1
    assert k == 100 and est.counters["levelling_restarted"] == 1
    assert np.degrees(quat.to_rpy(est.solution().q_nb)[0]) == pytest.approx(30.0, abs=1e-6)


def _zaru_in_a_rolling_then_held_stance(held: int) -> tuple[np.ndarray, np.ndarray]:
    """Levelled (20 readings), then 200 readings rolling at 0.05 rad/s about x (a foot's stance: the
    foot's detector calls it still), 20 turning at 2 rad/s (moving), 300 at rest; 200 Hz, the
    3DM-GX3-25's noise. Per reading: whether a ZARU was applied, and the segment (1 rolling, 2
    moving, 3 at rest)."""
    config = EstimatorConfig(init_mode="static_levelling", levelling_samples=20, imu_role="input",
                             filter_states=15, gravity_continuous_mode="never",
                             imu_profile="microstrain_3dm_gx3_25", zupt_enabled=True, zaru_enabled=True,
                             zaru_held_readings=held, zaru_std_rad_s=0.01,
                             stationary_sizing="given", stationary_threshold=1e7, stationary_window=5,
                             stationary_accel_std_m_s2=0.00098, stationary_gyro_std_rad_s=8.7266463e-5,
                             zero_motion_gating_probability=1.0, initial_gyro_bias_std_rad_s=0.002)
    est = Estimator(config)
    segment = np.repeat([0, 1, 2, 3], [20, 200, 20, 300])
    rate = np.array([0.0, 0.05, 2.0, 0.0])[segment]
    rng = np.random.default_rng(7)
    applied = np.zeros(len(segment), dtype=bool)
    counts = est.aiding_counters["zero_angular_rate"]
    for k, w_x in enumerate(rate):
        before = counts["applied"]
        est.step(0.005 * k, np.array([0.0, 0.0, 9.80]) + rng.normal(0.0, 0.011, 3),
                 np.array([w_x, 0.0, 0.0]) + rng.normal(0.0, config.gyro_noise_std_rad_s, 3))
        applied[k] = counts["applied"] > before
    return applied, segment


def test_a_zero_rate_update_waits_for_a_held_stance_whose_rate_the_noise_explains():
    """``zaru_held_readings`` 100: no ZARU while a stance rolls at 0.05 rad/s (above the 0.016 rad/s
    that the 3DM-GX3-25's noise over a 5-reading window and a 0.002 rad/s bias std explain at
    ``stationary_probability``), none in the first 100 readings of the rest that follows, and then
    one per disjoint window on nearly every one. At 0 (every still window) the rolling stance gets
    ZARUs: what the foot's rate would teach the bias (the test can fail)."""
    applied, segment = _zaru_in_a_rolling_then_held_stance(100)
    rest = np.nonzero(segment == 3)[0]
    assert not applied[segment == 1].any()
    assert not applied[rest[:99]].any()
    assert np.count_nonzero(applied[rest]) >= 0.9 * (len(rest) - 100) / 5
    everywhere, _ = _zaru_in_a_rolling_then_held_stance(0)
    assert np.count_nonzero(everywhere[segment == 1]) > 20


def test_a_walk_with_held_stances_learns_the_gyro_z_bias_the_zupts_cannot():
    """A foot walking 20 s in 1 s stances and 0.7 s swings, turning 10 deg a stride (real ADIS16354
    at 200 Hz, its z bias 0.016 rad/s), the foot file's kind of filter (SHOE given, ZUPT ungated,
    the bias starting at zero): with ZUPT alone the z bias keeps its start, its error the whole bias
    (the heading integrates it: 0.3 rad over the walk) inside the prior's 3 sigma; with the
    held-stance ZARU it is learnt, the error under 1e-3 rad/s (measured 5.6e-4; 1.6e-2 without), covered by
    its published std."""
    trajectory = StopAndGo(duration_s=20.0, initial_rest_s=1.0, stance_s=1.0, swing_s=0.7,
                           turn_deg_per_stride=10.0)
    imu_data = SimulatedImu(mode="real", seed=2).generate(trajectory, 20.0, output_rate_hz=RATE_HZ)
    errors = {}
    for held in (0, 100):
        config = start_config(trajectory, imu_data, imu_role="input", filter_states=15,
                              init_mode="static_levelling", levelling_samples=100, levelling_gyro_bias=False,
                              zupt_enabled=True, zaru_enabled=held > 0, zaru_held_readings=held,
                              zaru_std_rad_s=0.01, stationary_sizing="given", stationary_threshold=1e7,
                              stationary_window=5, stationary_accel_std_m_s2=0.00098,
                              stationary_gyro_std_rad_s=8.7266463e-5, zero_motion_gating_probability=1.0)
        est = Estimator(config)
        for k, t in enumerate(imu_data.t):
            est.step(t, imu_data.accel_b[k], imu_data.gyro_b[k])
        sol = est.solution()
        error = abs(sol.sensor_errors[-1] - imu_data.gyro_bias_b[-1, 2])
        assert error < 3.0 * np.sqrt(sol.covariance[-1, -1]), held
        errors[held] = error
    assert abs(imu_data.gyro_bias_b[-1, 2]) > 0.01
    assert errors[0] > 0.5 * abs(imu_data.gyro_bias_b[-1, 2])
    assert errors[100] < 1e-3, errors


def test_a_levelled_reference_takes_the_biases_out_of_the_statistic():
    """``refer_to``: the streaming statistic against a measured gravity magnitude and gyro offset is
    the paper's statistic (:func:`shoe_statistic`) of the readings less that offset, at that
    magnitude, to rounding."""
    from sins_ukf_core.detectors import shoe_statistic
    rng = np.random.default_rng(9)
    accel = np.array([0.1, -0.2, 9.9]) + rng.normal(0.0, 0.02, (50, 3))
    offset = np.array([0.01, -0.02, 0.015])
    gyro = offset + rng.normal(0.0, 0.005, (50, 3))
    detector = StationarityDetector(10, 50.0, 0.02, 0.005)
    detector.refer_to(9.902, offset, 12.0)
    for a, w in zip(accel, gyro, strict=True):
        detector.update(a, w)
    expected = shoe_statistic(accel[-10:], gyro[-10:] - offset, 0.02, 0.005, 9.902)
    assert detector.statistic == pytest.approx(float(expected), rel=1e-9)
    assert detector.threshold == 12.0


PYSHOE = Path(__file__).resolve().parents[2] / "shared" / "data" / "pyshoe"
TRIALS = {"2017-11-22-11-22-03": 0.032, "2017-11-22-11-49-29": 0.047, "2017-11-27-11-24-07": 0.085}
"""The trials and the authors' best figure on each (META.yaml, baselines.authors_best_rmse_m), m."""


_MISSED: dict[str, str] = {}
"""Trials the file does not meet (none since ZARU waits for a held stance: docs/results.md)."""


@pytest.mark.skipif(not PYSHOE.is_dir(), reason="the pyshoe recordings (../shared/data/pyshoe) are not here")
@pytest.mark.parametrize("trial", [pytest.param(name, marks=[pytest.mark.xfail(strict=True, reason=why)]
                                                if (why := _MISSED.get(name)) else [])
                                   for name in TRIALS])
def test_the_foot_file_meets_the_authors_figure(trial):
    """params/foot_pyshoe.yaml, one configuration, on each shared trial: the authors' recipe
    (bench/score_pyshoe.py) at or below their best figure (measured 0.027 / 0.034 / 0.075 m against
    0.032 / 0.047 / 0.085, docs/results.md)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
    from score_pyshoe import pyshoe_error
    from test_detectors import load_pyshoe

    from sins_ukf_core.parameters import load_parameter_mapping
    t, accel, gyro, truth = load_pyshoe(PYSHOE / trial)
    values = load_parameter_mapping(Path(__file__).resolve().parents[1] / "params" / "foot_pyshoe.yaml")
    est = Estimator(EstimatorConfig.from_dict({k: v for k, v in values.items()
                                               if k in EstimatorConfig.field_names()}))
    estimate, kept = [], []
    for k in range(len(t)):
        est.step(t[k], accel[k], gyro[k])
        if est.initialised:
            estimate.append(est.solution().p_n)
            kept.append(k)
    assert est.counters["saturated"] == (2 if trial == "2017-11-27-11-24-07" else 0)
    assert pyshoe_error(np.array(estimate), truth[kept]) <= TRIALS[trial]
