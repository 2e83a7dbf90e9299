"""ADIS16354 simulator: the profile, eq. 7, noise statistics, quantisation, saturation, seeds.

Statistical checks use two-sided chi-square bounds at a false-alarm probability of 1e-6 per
check, so a correct simulator fails one of them about once in a million runs while a wrong
noise level of a few percent fails reliably (the samples are many thousands).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.stats import chi2

from sins_ukf_core.constants import DEG, STANDARD_GRAVITY_M_S2
from sins_ukf_core.sim.imu import SimulatedImu
from sins_ukf_core.sim.imu_profile import ImuProfile
from sins_ukf_core.sim.trajectory import Manoeuvring, UniformAcceleration, stationary

YAML_PATH = Path(__file__).resolve().parents[1] / "params" / "adis16354.yaml"
ALPHA = 1e-6
MG = 1e-3 * STANDARD_GRAVITY_M_S2


def assert_std(samples: np.ndarray, sigma: float, name: str = "") -> None:
    """Zero-mean independent Gaussian samples have std ``sigma`` (chi-square test, known mean)."""
    x = np.ravel(samples)
    n = x.size
    statistic = np.sum(x**2) / sigma**2
    low, high = chi2.ppf(ALPHA / 2, n), chi2.ppf(1 - ALPHA / 2, n)
    assert low <= statistic <= high, (f"{name}: std {math.sqrt(statistic / n) * sigma:.6g} vs {sigma:.6g} "
                                      f"(ratio {math.sqrt(statistic / n):.4f}, n = {n})")


def assert_zero_mean(samples: np.ndarray, sigma: float) -> None:
    x = np.ravel(samples)
    assert abs(np.mean(x)) < 5.0 * sigma / math.sqrt(x.size)


def quiet(**changes: object) -> ImuProfile:
    """The default profile without white noise (and other changes)."""
    return dataclasses.replace(ImuProfile(), gyro_rate_noise_density_dps_per_rt_hz=0.0,
                               accel_noise_density_mg_per_rt_hz=0.0, **changes)


@pytest.fixture(scope="module")
def short_manoeuvre() -> Manoeuvring:
    """Ten seconds exciting all axes: accelerate, turn, roll and pitch swings."""
    return Manoeuvring(duration_s=10.0, accel_pulses_m_s2=[(0.5, 1.0, 2.0, 3.0)],
                       turn_rate_pulses_deg_s=[(2.0, 1.0, 2.0, 20.0)],
                       flight_path_pulses_deg=[(1.0, 1.0, 1.0, 10.0)],
                       roll_pulses_deg=[(5.0, 1.0, 0.5, 30.0)], pitch_pulses_deg=[(6.0, 1.0, 0.5, -15.0)])


# --- the profile ----------------------------------------------------------------------------


def test_yaml_maps_one_to_one_onto_profile() -> None:
    with YAML_PATH.open(encoding="utf-8") as stream:
        raw = yaml.safe_load(stream)
    assert set(raw) == {f.name for f in dataclasses.fields(ImuProfile)}
    assert ImuProfile.from_yaml(YAML_PATH) == ImuProfile()
    text = YAML_PATH.read_text(encoding="utf-8")
    # Every key is documented by a comment line right above it.
    lines = text.splitlines()
    for key in raw:
        index = next(i for i, line in enumerate(lines) if line.startswith(f"{key}:"))
        assert lines[index - 1].startswith("#"), key


def test_profile_datasheet_values_in_si() -> None:
    p = ImuProfile()
    assert p.gyro_lsb_rad_s == pytest.approx(0.07326 * DEG)
    assert p.accel_lsb_m_s2 == pytest.approx(0.4672e-3 * 9.80665)
    assert p.accel_range_m_s2 == pytest.approx(1.7 * 9.80665)
    assert p.gyro_range_rad_s == pytest.approx(300.0 * DEG)
    assert p.device_output_rate_hz == pytest.approx(819.2)
    assert p.gyro_noise_std_rad_s(100.0) == pytest.approx(0.05 * DEG * 10.0)
    assert p.accel_noise_std_m_s2() == pytest.approx(0.26 * MG * math.sqrt(819.2))
    filtered = ImuProfile(fir_taps=4, decimation=4)
    np.testing.assert_allclose(filtered.fir_weights, [1 / 8, 3 / 8, 3 / 8, 1 / 8])
    assert filtered.fir_noise_factor == pytest.approx(math.sqrt(20.0 / 64.0))
    assert filtered.gyro_noise_std_rad_s() == pytest.approx(0.05 * DEG * math.sqrt(819.2 * 20.0 / 64.0))
    assert filtered.device_output_rate_hz == pytest.approx(204.8)
    for taps in (1, 2, 8, 64):
        w = ImuProfile(fir_taps=taps).fir_weights
        assert w.shape == (taps,) and np.all(w > 0) and np.isclose(w.sum(), 1.0)
        np.testing.assert_allclose(w, w[::-1])


@pytest.mark.parametrize(("key", "value"), [
    ("fir_taps", 3), ("fir_taps", 128), ("decimation", 0), ("bias_correlation_time_s", 0.0),
    ("gyro_rate_noise_density_dps_per_rt_hz", -1.0), ("quantisation", "yes"), ("adc_bits", 12.5),
    ("accel_range_g", 10.0), ("gyro_lsb_dps", float("nan")), ("accel_scale_factor_std_pct", 60.0),
])
def test_profile_rejects_bad_values_naming_the_key(key: str, value: object) -> None:
    with pytest.raises(ValueError, match=key):
        ImuProfile.from_dict({key: value})


def test_profile_rejects_unknown_keys(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="gyro_noise_density"):
        ImuProfile.from_dict({"gyro_noise_density": 0.05})
    path = tmp_path / "imu.yaml"
    path.write_text("accel_lsb_mg: 0.4672\naccel_bias_mg: 3\n", encoding="utf-8")
    with pytest.raises(ValueError, match="accel_bias_mg"):
        ImuProfile.from_yaml(path)
    # Integers for floats (as YAML writes them) are fine.
    assert ImuProfile.from_dict({"bias_correlation_time_s": 50, "fir_taps": 8.0}).fir_taps == 8


def test_simulator_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError, match="mode"):
        SimulatedImu(mode="noisy")
    imu = SimulatedImu(seed=1)
    with pytest.raises(ValueError, match="output_rate_hz"):
        imu.generate(stationary(), 1.0, output_rate_hz=-5.0)
    with pytest.raises(ValueError, match="runs"):
        imu.generate_batch(stationary(), 1.0, runs=0)


# --- modes and sampling --------------------------------------------------------------------


def test_perfect_mode_returns_the_truth_on_both_paths(short_manoeuvre: Manoeuvring) -> None:
    imu = SimulatedImu(ImuProfile(fir_taps=16, decimation=8), mode="perfect", seed=3)
    for rate in (None, 250.0):
        data = imu.generate(short_manoeuvre, 4.0, output_rate_hz=rate)
        truth = short_manoeuvre.truth(data.t)
        # The same truth, evaluated over differently shaped arrays: equal to within a couple of
        # ULP (BLAS kernels may sum in another order), not necessarily bit for bit.
        np.testing.assert_array_max_ulp(data.accel_b, truth.f_b, maxulp=4)
        np.testing.assert_array_max_ulp(data.gyro_b, truth.w_ib_b, maxulp=4)
        np.testing.assert_array_max_ulp(data.truth.f_b, truth.f_b, maxulp=4)
        assert data.accel_noise_std_m_s2 == 0.0 and data.gyro_noise_std_rad_s == 0.0
    assert data.t.shape == (1001,) and data.accel_b.shape == (1001, 3)
    np.testing.assert_allclose(np.diff(data.t), 1 / 250.0, rtol=1e-9)
    data = imu.generate(short_manoeuvre, 4.0)
    np.testing.assert_allclose(np.diff(data.t), 8 / 819.2, rtol=1e-9)
    assert data.output_rate_hz == pytest.approx(102.4) and data.path == "device"
    assert data.t[0] == 0.0 and data.t[-1] <= 4.0 < data.t[-1] + 8 / 819.2


def test_ideal_mode_direct_path_white_noise() -> None:
    rate = 1000.0
    profile = ImuProfile()
    imu = SimulatedImu(profile, mode="ideal", seed=11)
    data = imu.generate(stationary(duration_s=10.0), output_rate_hz=rate)
    accel_residual = data.accel_b - data.truth.f_b
    gyro_residual = data.gyro_b - data.truth.w_ib_b
    accel_sigma = 0.26 * MG * math.sqrt(rate)
    gyro_sigma = 0.05 * DEG * math.sqrt(rate)
    assert imu.accel_noise_std_m_s2(rate) == pytest.approx(accel_sigma)
    assert data.gyro_noise_std_rad_s == pytest.approx(gyro_sigma)
    for axis in range(3):
        assert_std(accel_residual[:, axis], accel_sigma, f"accel axis {axis}")
        assert_std(gyro_residual[:, axis], gyro_sigma, f"gyro axis {axis}")
        assert_zero_mean(accel_residual[:, axis], accel_sigma)
        assert_zero_mean(gyro_residual[:, axis], gyro_sigma)
    # White: neighbouring samples uncorrelated.
    lag1 = np.sum(accel_residual[1:] * accel_residual[:-1]) / np.sum(accel_residual**2)
    assert abs(lag1) < 5.0 / math.sqrt(accel_residual.size)
    for error in (data.accel_bias_b, data.gyro_bias_b, data.accel_scale, data.gyro_scale,
                  data.accel_turn_on_bias_b, data.accel_misalignment):
        assert not np.any(error)
    # No quantisation in ideal mode.
    codes = data.accel_b / profile.accel_lsb_m_s2
    assert np.max(np.abs(codes - np.rint(codes))) > 0.4


def test_device_path_noise_includes_the_fir_factor() -> None:
    # Decimation = taps: the FIR windows do not overlap, so the outputs are independent.
    profile = ImuProfile(fir_taps=4, decimation=4)
    imu = SimulatedImu(profile, mode="ideal", seed=12)
    data = imu.generate(stationary(rpy0_deg=(10.0, -5.0, 40.0)), 40.0)
    assert data.output_rate_hz == pytest.approx(204.8) and len(data.t) == 8193
    sigma_a = profile.accel_noise_std_m_s2()
    sigma_g = profile.gyro_noise_std_rad_s()
    assert sigma_a == pytest.approx(0.26 * MG * math.sqrt(819.2) * math.sqrt(20.0 / 64.0))
    assert_std(data.accel_b - data.truth.f_b, sigma_a, "accel")
    assert_std(data.gyro_b - data.truth.w_ib_b, sigma_g, "gyro")
    # The unfiltered noise would be 1.8 times larger: the check above has teeth.
    assert sigma_a * 1.5 < 0.26 * MG * math.sqrt(819.2)


def test_device_path_fir_is_a_causal_triangle() -> None:
    traj = Manoeuvring(duration_s=4.0, accel_pulses_m_s2=[], turn_rate_pulses_deg_s=[],
                       flight_path_pulses_deg=[], roll_pulses_deg=[(1.0, 1.0, 0.5, 30.0)],
                       pitch_pulses_deg=[])
    profile = quiet(fir_taps=8, decimation=2)
    data = SimulatedImu(profile, mode="ideal", seed=0).generate(traj)
    delayed = traj.truth(data.t - profile.fir_delay_s)
    assert profile.fir_delay_s == pytest.approx(3.5 / 819.2)
    # Matches the truth one group delay earlier (to the curvature of the signal over the window,
    # away from the ramp ends where the roll acceleration jumps) ...
    window_s = 8 / 819.2
    ramp_ends_s = np.array([1.0, 2.0, 2.5, 3.5])
    smooth = np.all(np.abs(data.t[:, None] - window_s / 2 - ramp_ends_s) > window_s, axis=1)
    assert np.mean(smooth) > 0.9
    np.testing.assert_allclose(data.gyro_b[smooth], delayed.w_ib_b[smooth], atol=2e-5)
    # ... and not the truth at the output instants.
    assert np.max(np.abs(data.gyro_b - data.truth.w_ib_b)) > 1e-3


def test_real_mode_is_eq7_exactly_without_noise(short_manoeuvre: Manoeuvring) -> None:
    profile = quiet(misalignment_std_mrad=2.0, quantisation=False, saturation=False)
    data = SimulatedImu(profile, mode="real", seed=5).generate_batch(short_manoeuvre, runs=3,
                                                                     output_rate_hz=200.0)
    assert data.accel_b.shape == (3, 2001, 3) and data.accel_scale.shape == (3, 3)
    assert data.accel_misalignment.shape == (3, 3, 3)
    eye = np.eye(3)
    for run in range(3):
        one = data.run(run)
        accel_gain = eye + np.diag(one.accel_scale) + one.accel_misalignment
        gyro_gain = eye + np.diag(one.gyro_scale) + one.gyro_misalignment
        np.testing.assert_allclose(one.accel_b, data.truth.f_b @ accel_gain.T + one.accel_bias_b, atol=1e-12)
        np.testing.assert_allclose(one.gyro_b, data.truth.w_ib_b @ gyro_gain.T + one.gyro_bias_b, atol=1e-14)
        assert np.all(np.diag(one.accel_misalignment) == 0.0) and np.any(one.accel_misalignment)
        # The bias is the turn-on part plus a slowly varying in-run part.
        in_run = one.accel_bias_b - one.accel_turn_on_bias_b
        assert 0.0 < np.max(np.abs(in_run)) < 6.0 * profile.accel_bias_stability_m_s2


def test_real_mode_white_noise_is_the_ideal_modes(short_manoeuvre: Manoeuvring) -> None:
    profile = ImuProfile(quantisation=False, saturation=False)
    real = SimulatedImu(profile, mode="real", seed=21).generate(short_manoeuvre, output_rate_hz=500.0)
    ideal = SimulatedImu(profile, mode="ideal", seed=21).generate(short_manoeuvre, output_rate_hz=500.0)
    noise = ideal.accel_b - ideal.truth.f_b
    model = real.truth.f_b * (1.0 + real.accel_scale) + real.accel_bias_b
    np.testing.assert_allclose(real.accel_b - model, noise, atol=1e-12)
    assert_std(noise, profile.accel_noise_std_m_s2(500.0), "accel")


def test_turn_on_bias_scale_factor_and_misalignment_statistics() -> None:
    profile = ImuProfile(misalignment_std_mrad=1.0)
    runs = 2000
    data = SimulatedImu(profile, mode="real", seed=31).generate_batch(stationary(), 0.0, runs=runs,
                                                                      output_rate_hz=100.0)
    assert data.accel_scale.shape == (runs, 3) and data.t.shape == (1,)
    checks = [
        (data.accel_scale, 0.005), (data.gyro_scale, 0.005),
        (data.accel_turn_on_bias_b, 10.0 * MG), (data.gyro_turn_on_bias_b, 0.5 * DEG),
        (data.accel_misalignment[:, ~np.eye(3, dtype=bool)], 1e-3),
        (data.gyro_misalignment[:, ~np.eye(3, dtype=bool)], 1e-3),
    ]
    for values, sigma in checks:
        assert_std(values, sigma)
        assert_zero_mean(values, sigma)
    # Independent axes and independent sensors.
    assert abs(np.corrcoef(data.accel_scale[:, 0], data.gyro_scale[:, 0])[0, 1]) < 5.0 / math.sqrt(runs)
    assert abs(np.corrcoef(data.accel_scale[:, 0], data.accel_scale[:, 1])[0, 1]) < 5.0 / math.sqrt(runs)


def test_gauss_markov_in_run_bias() -> None:
    profile = ImuProfile(bias_correlation_time_s=50.0)
    runs, rate, duration = 400, 2.0, 200.0
    data = SimulatedImu(profile, mode="real", seed=41).generate_batch(stationary(), duration, runs=runs,
                                                                      output_rate_hz=rate)
    phi_expected = math.exp(-1.0 / (rate * 50.0))
    for bias, turn_on, sigma in ((data.accel_bias_b, data.accel_turn_on_bias_b, 0.7 * MG),
                                 (data.gyro_bias_b, data.gyro_turn_on_bias_b, 0.015 * DEG)):
        in_run = bias - turn_on[:, None, :]
        # Stationary from the start: the steady-state std at the first and at the last instant.
        assert_std(in_run[:, 0], sigma, "first sample")
        assert_std(in_run[:, -1], sigma, "last sample")
        # First-order: the one-step regression coefficient is exp(-dt / tau) ...
        phi = np.sum(in_run[:, 1:] * in_run[:, :-1]) / np.sum(in_run[:, :-1] ** 2)
        n = in_run[:, 1:].size
        assert abs(phi - phi_expected) < 5.0 * math.sqrt((1.0 - phi_expected**2) / n)
        # ... and the innovations are white with std sigma sqrt(1 - phi^2).
        innovation = in_run[:, 1:] - phi_expected * in_run[:, :-1]
        assert_std(innovation, sigma * math.sqrt(1.0 - phi_expected**2), "innovation")


def test_quantisation_to_the_lsb(short_manoeuvre: Manoeuvring) -> None:
    profile = ImuProfile()
    for rate in (100.0, None):
        data = SimulatedImu(profile, mode="real", seed=51).generate(short_manoeuvre, output_rate_hz=rate)
        for reading, lsb in ((data.accel_b, profile.accel_lsb_m_s2), (data.gyro_b, profile.gyro_lsb_rad_s)):
            codes = reading / lsb
            np.testing.assert_allclose(codes, np.rint(codes), atol=1e-9)
            assert len(np.unique(codes)) > 100
    # Rounded to the nearest code: within half an LSB of the same data unquantised (same streams).
    exact = SimulatedImu(ImuProfile(quantisation=False), mode="real", seed=51).generate(short_manoeuvre)
    error = (data.accel_b - exact.accel_b) / profile.accel_lsb_m_s2
    assert np.max(np.abs(error)) <= 0.5 + 1e-9
    assert abs(np.mean(error)) < 0.02
    imu = SimulatedImu(profile, mode="real", seed=51)
    assert imu.gyro_noise_std_rad_s(100.0) == pytest.approx(
        math.sqrt((0.5 * DEG) ** 2 + profile.gyro_lsb_rad_s**2 / 12.0))


@pytest.mark.parametrize("quantise", [True, False])
def test_saturation_at_the_range(quantise: bool) -> None:
    profile = ImuProfile(quantisation=quantise)
    lsb_a, lsb_g = profile.accel_lsb_m_s2, profile.gyro_lsb_rad_s
    range_a, range_g = profile.accel_range_m_s2, profile.gyro_range_rad_s
    imu = SimulatedImu(profile, mode="real", seed=61)
    # 30 m/s^2 East on a level body with x East: beyond the 16.7 m/s^2 range on x only.
    for sign in (1.0, -1.0):
        push = UniformAcceleration(a_enu_m_s2=(30.0 * sign, 0.0, 0.0))
        data = imu.generate(push, 2.0, output_rate_hz=100.0)
        expected = sign * (math.ceil(range_a / lsb_a - 1e-9) * lsb_a if quantise else range_a)
        np.testing.assert_allclose(data.accel_b[:, 0], expected, rtol=1e-12)
        assert np.all(np.abs(data.accel_b[:, 0]) >= range_a)
        assert np.all(np.abs(data.accel_b[:, 1:]) < range_a)
    # 400 deg/s about the vertical body axis: the z gyro saturates.
    spin = UniformAcceleration(a_enu_m_s2=(0.0, 0.0, 0.0), w_eb_b_rad_s=(0.0, 0.0, 400.0 * DEG))
    data = imu.generate(spin, 1.0)
    expected = math.ceil(range_g / lsb_g - 1e-9) * lsb_g if quantise else range_g
    np.testing.assert_allclose(data.gyro_b[:, 2], expected, rtol=1e-12)
    assert np.all(np.abs(data.gyro_b[:, :2]) < 0.1)
    # Ideal mode never saturates.
    ideal = SimulatedImu(profile, mode="ideal", seed=61).generate(spin, 1.0)
    assert np.mean(ideal.gyro_b[:, 2]) > 390.0 * DEG


def test_seeds_reproduce_and_differ(short_manoeuvre: Manoeuvring) -> None:
    def make(seed: int, runs: int = 3) -> object:
        return SimulatedImu(mode="real", seed=seed).generate_batch(short_manoeuvre, 2.0, runs=runs,
                                                                   output_rate_hz=100.0)

    a, b, c = make(7), make(7), make(8)
    np.testing.assert_array_equal(a.accel_b, b.accel_b)
    np.testing.assert_array_equal(a.gyro_b, b.gyro_b)
    np.testing.assert_array_equal(a.gyro_bias_b, b.gyro_bias_b)
    assert not np.any(a.accel_b == c.accel_b) or np.mean(a.accel_b == c.accel_b) < 0.2
    assert np.all(a.accel_scale != c.accel_scale)
    # Runs are independent streams, and run i of a batch is generate(run=i).
    assert np.all(a.accel_scale[0] != a.accel_scale[1])
    single = SimulatedImu(mode="real", seed=7).generate(short_manoeuvre, 2.0, output_rate_hz=100.0, run=2)
    np.testing.assert_array_equal(single.accel_b, a.accel_b[2])
    np.testing.assert_array_equal(single.gyro_scale, a.gyro_scale[2])
    # A longer batch starts with the same runs.
    np.testing.assert_array_equal(make(7, runs=5).gyro_b[:3], a.gyro_b)
    np.testing.assert_allclose(a.truth.f_b, short_manoeuvre.truth(a.t).f_b, rtol=1e-12, atol=1e-12)
