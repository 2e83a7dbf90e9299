"""sins-ukf-allan: the noise terms fitted to still recordings of IMUs whose terms are known, the
estimator fragment it writes, and the command on a bag and on a CSV file.

Two known IMUs: the project's simulator (:class:`SimulatedImu`, the ADIS16354 profile: white noise
plus quantisation, a first-order Gauss-Markov in-run bias of the profile's sigma and correlation
time) and, for the terms that simulator has not (a flicker floor, a rate random walk),
:func:`sins_ukf_core.sim.power_law.power_law_rate_noise` with the ADIS16354 gyro's density and bias
instability. The records are long (100 h, 12 days) at reduced rates so that the terms are known
to a few percent (the Allan deviation's relative error at tau is about 1 / sqrt(2 (T / tau - 1))).
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from bag_helpers import IMU, imu_msg, write_bag

from sins_ukf_core import allan
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.constants import DEG
from sins_ukf_core.imu_grades import ADIS16354
from sins_ukf_core.parameters import load_parameter_mapping
from sins_ukf_core.sim.imu import SimulatedImu
from sins_ukf_core.sim.imu_profile import ImuProfile
from sins_ukf_core.sim.power_law import power_law_rate_noise
from sins_ukf_core.sim.trajectory import stationary
from sins_ukf_ros import allan as allan_cli
from sins_ukf_ros.allan_io import CSV_COLUMNS, Recording, write_csv

WITHIN = 0.10


def _close(value: float, expected: float, what: str) -> None:
    assert abs(value / expected - 1.0) <= WITHIN, f"{what}: {value:.4g}, simulated {expected:.4g}"


@pytest.fixture(scope="module")
def simulated_adis16354():
    """300 h of the simulated ADIS16354 at rest, 1 Hz, and its triads' analyses (at 100 h the
    correlation time came out 0.84-1.10 of the simulated one over 36 axes, at 300 h 0.95-1.04 over
    24: the 10 % asks for the longer record)."""
    data = SimulatedImu(mode="real", seed=3).generate(stationary(), 300 * 3600.0, output_rate_hz=1.0)
    return data, allan.analyse_triad(data.gyro_b, 1.0), allan.analyse_triad(data.accel_b, 1.0)


def test_the_simulated_adis16354s_white_noise_and_gauss_markov_bias_are_recovered(simulated_adis16354):
    data, gyro, accel = simulated_adis16354
    profile = ImuProfile()
    # The readings' white noise includes the quantisation (LSB / sqrt(12) a reading, 8.6 % and 13 %
    # of the variance at 1 Hz): the simulator's own per-reading std says how much.
    for triad, std, sigma, name in ((gyro, data.gyro_noise_std_rad_s, profile.gyro_bias_stability_rad_s,
                                     "gyro"),
                                    (accel, data.accel_noise_std_m_s2, profile.accel_bias_stability_m_s2,
                                     "accel")):
        for axis_name, axis in zip("xyz", triad.axes, strict=True):
            what = f"{name} {axis_name}"
            _close(axis.coefficients["white"], std / math.sqrt(1.0), f"{what} white noise density")  # 1 Hz
            assert axis.resolved("white") and axis.resolved("gauss_markov"), axis.regions
            _close(axis.coefficients["gauss_markov"], sigma, f"{what} Gauss-Markov sigma")
            _close(axis.correlation_time_s, profile.bias_correlation_time_s, f"{what} correlation time")
            # No flat floor where the simulator has none (a small rate random walk may show at the
            # longest taus, within their statistics: the bias random walk test bounds it).
            assert not axis.resolved("bias_instability")


def test_white_noise_flicker_floor_and_rate_random_walk_are_recovered():
    rate_hz, duration_s = 0.5, 1.0e6
    n = int(rate_hz * duration_s)
    white = ADIS16354.gyro_noise_density_dps_per_rt_hz * DEG
    floor = ADIS16354.gyro_bias_instability_dps * DEG
    # The random walk meets the 0.664 B floor at 200 s: the floor spans 25-200 s, the walk beyond.
    walk = allan.BIAS_INSTABILITY_FACTOR * floor * math.sqrt(3.0 / 200.0)
    rng = np.random.default_rng(7)
    y = np.stack([power_law_rate_noise(rng, n, rate_hz, white, floor, walk) for _ in range(3)], axis=1)
    triad = allan.analyse_triad(y, rate_hz)
    for axis_name, axis in zip("xyz", triad.axes, strict=True):
        for term, expected in (("white", white), ("bias_instability", floor), ("rate_random_walk", walk)):
            assert axis.resolved(term), (term, axis.regions)
            _close(axis.coefficients[term], expected, f"gyro {axis_name} {term}")
        assert not axis.resolved("gauss_markov")
    # Navigation units: 0.05 deg/s/sqrt(Hz) is 3 deg/sqrt(h); 0.015 deg/s is 54 deg/h.
    assert allan.navigation_units("white", white, gyro=True) == pytest.approx((3.0, "deg/sqrt(h)"))
    assert allan.navigation_units("bias_instability", floor, gyro=True) == pytest.approx((54.0, "deg/h"))
    # The filter's bias random walk: the walk and the floor's Gauss-Markov equivalent at tau_c.
    expected_walk = math.hypot(walk, floor * math.sqrt(2.0 / 100.0))
    _close(allan.bias_random_walk(triad, 100.0), expected_walk, "bias random walk")


def test_the_fragment_loads_as_estimator_parameters_and_matches_the_profile(simulated_adis16354, tmp_path):
    data, gyro, accel = simulated_adis16354
    from sins_ukf_ros.allan_outputs import write_params

    fragment = allan.estimator_fragment(gyro, accel, 100.0)
    write_params(tmp_path / "p.yaml", fragment, "test", 100.0)
    config = EstimatorConfig.from_dict(load_parameter_mapping(tmp_path / "p.yaml", "estimator"))
    for key, value in fragment.items():
        assert getattr(config, key) == pytest.approx(value, rel=1e-5), key
    # The reading noises are those of 1 Hz readings (the recording's rate), quantisation included.
    _close(config.gyro_noise_std_rad_s, data.gyro_noise_std_rad_s, "gyro_noise_std_rad_s")
    _close(config.accel_noise_std_m_s2, data.accel_noise_std_m_s2, "accel_noise_std_m_s2")
    # The bias random walks: what the ADIS16354 profile derives from the same Gauss-Markov figures.
    defaults = ADIS16354.estimator_defaults()
    for key in ("gyro_bias_random_walk_rad_s_per_sqrt_s", "accel_bias_random_walk_m_s2_per_sqrt_s"):
        _close(getattr(config, key), defaults[key], key)
    entry = allan.profile_entry(gyro, accel, ADIS16354, "test")
    _close(entry.gyro_bias_instability_dps, ADIS16354.gyro_bias_instability_dps, "profile gyro instability")
    _close(entry.accel_bias_instability_mg, ADIS16354.accel_bias_instability_mg, "profile accel instability")


def test_a_short_record_resolves_no_random_walk_and_the_fragment_leaves_it_out():
    data = SimulatedImu(mode="ideal", seed=2).generate(stationary(), 600.0, output_rate_hz=50.0)
    gyro, accel = allan.analyse_triad(data.gyro_b, 50.0), allan.analyse_triad(data.accel_b, 50.0)
    fragment = allan.estimator_fragment(gyro, accel, 100.0)
    assert set(fragment) == {"gyro_noise_std_rad_s", "accel_noise_std_m_s2"}
    _close(fragment["gyro_noise_std_rad_s"], data.gyro_noise_std_rad_s, "gyro noise")


def test_a_rate_random_walk_alone_gives_its_walk_and_no_reading_noise():
    # No white noise to resolve (the curve rises from the first tau): the fragment must not claim
    # a reading noise of 0, which the estimator would refuse; the walk is the random walk itself.
    rate_hz, n, walk = 10.0, 36_000, 1e-4
    rng = np.random.default_rng(4)
    y = np.stack([power_law_rate_noise(rng, n, rate_hz, 0.0, 0.0, walk) for _ in range(3)], axis=1)
    triad = allan.analyse_triad(y, rate_hz)
    assert all(axis.resolved("rate_random_walk") and not axis.resolved("white") for axis in triad.axes)
    fragment = allan.estimator_fragment(triad, triad, 100.0)
    assert set(fragment) == {"gyro_bias_random_walk_rad_s_per_sqrt_s",
                             "accel_bias_random_walk_m_s2_per_sqrt_s"}
    _close(fragment["gyro_bias_random_walk_rad_s_per_sqrt_s"], walk, "random walk")
    EstimatorConfig.from_dict(fragment)
    entry = allan.profile_entry(triad, triad, ADIS16354, "test")
    assert entry.gyro_noise_density_dps_per_rt_hz == ADIS16354.gyro_noise_density_dps_per_rt_hz


def test_relative_error_and_sampling_checks():
    assert allan.relative_error(np.array([1.0]), 51.0)[0] == pytest.approx(0.1)
    t = np.arange(1000) * 0.01
    timing = allan.sampling(np.delete(t, [100, 101, 500]))
    assert (timing.rate_hz, timing.gaps, timing.missing) == (pytest.approx(100.0), 2, 3)
    with pytest.raises(ValueError, match="gaps miss 20 readings"):
        allan.sampling(np.delete(t, range(100, 120)))
    with pytest.raises(ValueError, match="do not increase"):
        allan.sampling(np.concatenate([t[:500], t[499:]]))
    with pytest.raises(ValueError, match="not finite"):
        allan.analyse_triad(np.where(np.arange(300)[:, None] == 7, np.nan, 1.0) * np.ones((300, 3)), 10.0)
    with pytest.raises(ValueError, match="do not vary"):
        allan.analyse_axis(np.ones(300), 10.0)


def _still_recording(seconds: float, rate_hz: float) -> Recording:
    data = SimulatedImu(mode="real", seed=5).generate(stationary(), seconds, output_rate_hz=rate_hz)
    return Recording(data.t, data.accel_b, data.gyro_b)


def test_the_command_on_a_bag_writes_the_plot_and_loadable_yaml(tmp_path, capsys):
    rec = _still_recording(60.0, 50.0)
    start_ns = 1_700_000_000_000_000_000
    items = [(start_ns + round(t * 1e9), imu_msg("sqlite3", start_ns + round(t * 1e9), a, g))
             for t, a, g in zip(rec.t_s, rec.accel_b, rec.gyro_b, strict=True)]
    bag = write_bag(tmp_path / "still", "sqlite3", {"/imu/raw": (IMU, items)})
    out = tmp_path / "out"
    code = allan_cli.main([str(bag), "--imu-topic", "/imu/raw", "--from", "10", "--to", "50",
                           "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "2001 readings over 40.0 s at 50 Hz; 0 gaps" in printed and "gyro x: ARW" in printed
    assert (out / "allan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    config = EstimatorConfig.from_dict(load_parameter_mapping(out / "allan_params.yaml", "estimator"))
    expected = ImuProfile().gyro_noise_density_rad_s_per_rt_hz * math.sqrt(50.0)
    assert config.gyro_noise_std_rad_s == pytest.approx(expected, rel=0.15)  # 40 s of data: a rough figure
    profile = load_parameter_mapping(out / "allan_profile.yaml")
    assert profile["output_rate_hz"] == pytest.approx(50.0) and profile["gyro_turn_on_bias_dps"] == 0.5
    assert allan_cli.main([str(bag), "--imu-topic", "/imu/data", "--out", str(tmp_path / "none")]) == 1
    assert "topic /imu/data is not in the bag (topics: /imu/raw" in capsys.readouterr().err
    assert not (tmp_path / "none").exists()


def test_the_command_on_a_csv_file_and_its_errors(tmp_path, capsys):
    csv = tmp_path / "still.csv"
    write_csv(csv, _still_recording(30.0, 20.0))
    assert csv.read_text().splitlines()[0] == ",".join(CSV_COLUMNS)
    assert allan_cli.main([str(csv), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert capsys.readouterr() == ("", "")
    assert (tmp_path / "out" / "allan_params.yaml").exists()
    broken = tmp_path / "broken.csv"
    broken.write_text("t_s,gyro_x_rad_s\n0,1\n")
    assert allan_cli.main([str(broken), "--out", str(tmp_path / "x")]) == 1
    stderr = capsys.readouterr().err
    assert stderr.startswith("sins-ukf-allan: error: ") and len(stderr.splitlines()) == 1
    assert "lacks column(s) accel_x_m_s2" in stderr
    assert not (tmp_path / "x").exists()
    # A directory that is no bag: one line, nothing written.
    assert allan_cli.main([str(tmp_path / "out"), "--out", str(tmp_path / "y")]) == 1
    assert "not a ROS 2 bag directory" in capsys.readouterr().err
    assert not (tmp_path / "y").exists()


def test_figures_the_estimator_refuses_are_an_error_not_a_file(tmp_path, capsys):
    # A "still" recording of an IMU shaken by 20 m/s^2 steps each second: its bias random walk is
    # beyond the estimator's range (10 m/s^2/sqrt(s)).
    rec = _still_recording(300.0, 20.0)
    steps = 20.0 * np.repeat(np.random.default_rng(1).integers(-1, 2, (300, 3)), 20, axis=0)
    csv = tmp_path / "shaken.csv"
    write_csv(csv, Recording(rec.t_s, rec.accel_b + np.vstack([steps, steps[:1]]), rec.gyro_b))
    assert allan_cli.main([str(csv), "--out", str(tmp_path / "out")]) == 1
    stderr = capsys.readouterr().err
    assert "was the IMU still?" in stderr and "accel_bias_random_walk_m_s2_per_sqrt_s" in stderr, stderr
    assert not (tmp_path / "out").exists()


def test_the_module_runs_as_a_script():
    done = subprocess.run([sys.executable, "-m", "sins_ukf_ros.allan", "--help"], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0 and "--imu-topic" in done.stdout
