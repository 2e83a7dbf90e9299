"""The study runner (issue 3) on a reduced configuration: few runs, short runs.

Properties checked are the physics and statistics the study is about, each able to fail on a
wrong implementation: reproducibility from the seed, E2 worse than E1, E3 (calibrated) closer to
E1 than E2, the uncalibrated 28-state filter no better than the 16-state one (b_a and f are not
separable without aiding), a coarser dt costs accuracy, E1's NEES inside its chi-square
interval while E2's (biases ignored) is far above it; plus the helpers against the library's
own definitions and closed forms.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from sins_ukf_core import quaternion as quat
from sins_ukf_core.constants import DEG
from sins_ukf_core.study.cli import main
from sins_ukf_core.study.config import StudyConfig
from sins_ukf_core.study.paper import PAPER
from sins_ukf_core.study.report import Reporter
from sins_ukf_core.study.runner import Study, initial_state
from sins_ukf_core.study.statistics import attitude_error_b, fit_power_law, knee_dt, nees_interval

PARAMS = Path(__file__).resolve().parents[1] / "params"
PAPER_YAML = PARAMS / "study_paper.yaml"
RUNS, DURATION_S = 8, 20.0


def reduced_yaml(tmp_path: Path, dt_values_s: list[float] | None = None) -> Path:
    """The paper's YAML with E4 reduced to a few dt (the profile path made absolute)."""
    raw = yaml.safe_load(PAPER_YAML.read_text(encoding="utf-8"))
    raw["study"]["imu_profile"] = str(PARAMS / raw["study"]["imu_profile"])
    raw["experiments"]["E4"]["dt_values_s"] = dt_values_s or [0.01, 0.1]
    raw["study"]["csv_interval_s"] = 0.01  # every epoch
    path = tmp_path / "study_reduced.yaml"
    path.write_text(yaml.safe_dump(raw), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def reduced(tmp_path_factory):
    """All experiments of the reduced configuration, run once, with their written outputs."""
    tmp = tmp_path_factory.mktemp("study")
    config = StudyConfig.from_yaml(reduced_yaml(tmp)).replace(runs=RUNS, duration_s=DURATION_S)
    study = Study(config, progress=False)
    results = study.run(list(config.experiments))
    out = tmp / "out"
    text = Reporter(study, results, out, "test", 0.0).write()
    return study, results, out, text


# --- the study's claims ---------------------------------------------------------------------------
def test_same_seed_reproduces_the_csv_and_another_seed_does_not(tmp_path):
    config = reduced_yaml(tmp_path)
    common = ["--config", str(config), "--experiments", "E1,E2", "--runs", "3", "--duration", "3",
              "--no-progress"]
    for folder, seed in (("a", "7"), ("b", "7"), ("c", "8")):
        assert main([*common, "--seed", seed, "--out", str(tmp_path / folder)]) == 0
    for name in ("E1", "E2"):
        first = (tmp_path / "a" / name / "stats.csv").read_bytes()
        assert first == (tmp_path / "b" / name / "stats.csv").read_bytes()
        assert first != (tmp_path / "c" / name / "stats.csv").read_bytes()
    rows = np.loadtxt(tmp_path / "a" / "E1" / "stats.csv", delimiter=",", skiprows=1)
    assert rows.shape[0] == 301  # every epoch of 3 s at 0.01 s (csv_interval_s = dt)
    assert np.allclose(np.diff(rows[:, 0]), 0.01)


def test_real_sensors_are_worse_than_ideal(reduced):
    _, results, _, _ = reduced
    e1, e2 = results["E1"], results["E2"]
    # Eq. 7 errors ignored by the 16-state filter: a gyro turn-on bias of 0.5 deg/s alone gives
    # ~ |f| b t^3 / 6 ~ 400 m at 20 s against tens of metres from noise.
    assert e2.final("pos_rmse_m") > 3.0 * e1.final("pos_rmse_m")
    # Same white noise and initial errors: at the first epochs the two agree.
    assert e2.stats["pos_rmse_m"][0] == pytest.approx(e1.stats["pos_rmse_m"][0], rel=1e-12)


def test_calibrated_28_states_is_closer_to_ideal_than_16_states_on_real_sensors(reduced):
    _, results, _, _ = reduced
    e1, e2, e3 = (results[n].final("pos_rmse_m") for n in ("E1", "E2", "E3"))
    assert abs(e3 - e1) < abs(e2 - e1)
    assert e3 < 0.5 * e2


def test_uncalibrated_28_states_cannot_separate_biases_without_aiding(reduced):
    _, results, _, _ = reduced
    e2, e3u = results["E2"], results["E3_uncalibrated"]
    # Only f + b_a (and w + b_g) is measured: the position error stays that of E2 ...
    assert e3u.final("pos_rmse_m") == pytest.approx(e2.final("pos_rmse_m"), rel=0.1)
    # ... and the bias estimates stay at their prior, error and sigma alike.
    for column in ("accel_bias_err_rms_m_s2", "gyro_bias_err_rms_deg_s", "gyro_bias_sigma_deg_s"):
        assert e3u.final(column) == pytest.approx(e3u.stats[column][0], rel=0.1)


def test_coarse_sampling_costs_accuracy(reduced):
    _, results, _, _ = reduced
    by_dt = results["E4"]
    fine, coarse = by_dt[0.01].final("pos_rmse_m"), by_dt[0.1].final("pos_rmse_m")
    assert coarse > fine
    # The study integrator's Euler position lags |a| t dt / 2 (20 m at 20 s, dt 0.1): most of it.
    lag = 20.0 * DURATION_S * (0.1 - 0.01) / 2.0
    assert coarse - fine > 0.5 * lag


def test_e1_nees_inside_its_chi_square_interval_and_e2_far_above(reduced):
    _, results, _, _ = reduced
    low, high = nees_interval(RUNS)
    e1 = results["E1"]
    for column in ("nees_pos", "nees_vel", "nees_att"):
        values = e1.stats[column]
        assert low <= float(np.mean(values)) <= high, column
        # Epochs are correlated, so no exact rate applies; a consistent filter stays mostly inside.
        assert np.mean((values >= low) & (values <= high)) > 0.75, column
    assert results["E2"].final("nees_pos") > 10.0 * high


def test_outputs_are_written_with_the_papers_numbers_beside_ours(reduced):
    _, results, out, text = reduced
    for png in ("rmse_e1_e2_e3.png", "E1/rmse.png", "E4/e4_sampling_time.png", "E5/nees.png"):
        assert (out / png).stat().st_size > 10_000, png
    assert (out / "report.md").read_text(encoding="utf-8") == text
    for number in ("5.38", "2.64", "8.3345", "73.556", "13.692"):
        assert number in text
    assert "E1 power law" in text and "Knee rule" in text
    # The E5 table covers both attitude treatments of E1-E3.
    assert set(results["E5"]) == {(n, a) for n in ("E1", "E2", "E3", "E3_uncalibrated")
                                  for a in ("additive", "multiplicative")}
    nees_rows = (out / "E5" / "nees.csv").read_text(encoding="utf-8").strip().splitlines()
    assert len(nees_rows) == 1 + 8 * 3
    assert (out / "E5" / "stats_E3_multiplicative.csv").is_file()
    # The CSV holds what the batch computed.
    rows = np.loadtxt(out / "E2" / "stats.csv", delimiter=",", skiprows=1)
    assert rows[-1, 1] == pytest.approx(results["E2"].final("pos_rmse_m"), rel=1e-8)


def test_the_command_line_lists_and_refuses_unknown_experiments(capsys):
    assert main(["--list"]) == 0
    listed = capsys.readouterr().out
    assert all(name in listed for name in ("E1", "E2", "E3", "E3_uncalibrated", "E4", "E5"))
    assert main(["--experiments", "E9", "--no-progress"]) == 2


def test_the_yaml_refuses_unknown_keys(tmp_path):
    raw = yaml.safe_load(PAPER_YAML.read_text(encoding="utf-8"))
    raw["study"]["imu_profile"] = str(PARAMS / "adis16354.yaml")
    bad = copy.deepcopy(raw)
    bad["study"]["filter"]["not_a_key"] = 1
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(bad), encoding="utf-8")
    with pytest.raises(ValueError, match="not_a_key"):
        StudyConfig.from_yaml(path)
    bad = copy.deepcopy(raw)
    bad["study"]["filter"]["accel_noise_std_m_s2"] = 1.0
    path.write_text(yaml.safe_dump(bad), encoding="utf-8")
    with pytest.raises(ValueError, match="set by the study"):
        StudyConfig.from_yaml(path)


# --- helpers against definitions ------------------------------------------------------------------
def random_covariance(rng, n, batch=()):
    a = rng.standard_normal(batch + (n, n))
    return a @ np.swapaxes(a, -1, -2) + n * np.eye(n)


def test_attitude_error_follows_the_library_convention():
    rng = np.random.default_rng(3)
    q_hat = quat.normalize(rng.standard_normal((10, 4)))
    dtheta = 0.3 * rng.standard_normal((10, 3))
    q_true = quat.multiply(q_hat, quat.exp(dtheta))
    assert np.allclose(attitude_error_b(q_hat, q_true), dtheta, atol=1e-12)


@pytest.mark.parametrize("prior", ["calibrated", "none"])
def test_initial_errors_are_distributed_as_the_p0_the_filter_is_given(tmp_path, prior):
    """truth - estimate at t = 0 over many runs has the covariance P0, correlations included."""
    runs = 4000
    config = StudyConfig.from_yaml(reduced_yaml(tmp_path)).replace(runs=runs, duration_s=0.02)
    study = Study(config, progress=False)
    spec = study.batch_spec("E3")
    spec = type(spec)(**{**spec.__dict__, "sensor_error_prior": prior})
    data, _ = study.data("real", spec.dt_s)
    r_a = study.estimator_config(spec, data_sim(config)).accel_noise_std_m_s2 ** 2
    r_g = study.estimator_config(spec, data_sim(config)).gyro_noise_std_rad_s ** 2
    x0, p0 = initial_state(config, spec, data, r_a, r_g)
    truth = data.truth
    errors = np.concatenate([
        truth.r_e[0] - x0[:, 0:3], truth.v_e[0] - x0[:, 3:6], attitude_error_b(x0[:, 6:10], truth.q_eb[0]),
        truth.f_b[0] - x0[:, 10:13], truth.w_ib_b[0] - x0[:, 13:16],
        data.accel_scale - x0[:, 16:19], data.gyro_scale - x0[:, 19:22],
        data.accel_bias_b[:, 0] - x0[:, 22:25], data.gyro_bias_b[:, 0] - x0[:, 25:28]], axis=-1)
    sample = errors.T @ errors / runs
    expected = p0.mean(axis=0)
    scale = np.sqrt(np.outer(np.diag(expected), np.diag(expected)))
    # Sampling error of a (co)variance over 4000 runs: ~ sqrt(2 / 4000) = 2.2 % of the scale.
    assert np.all(np.abs(sample - expected) < 0.12 * scale)
    # The correlation that matters: f from the first reading less the bias estimate, so
    # e_f = -(e_s f + e_b + n) / (1 + s_hat) is anti-correlated with e_b (and e_s).
    for f_index, other in ((9, 21), (10, 22), (9, 15), (10, 16)):
        corr = sample[f_index, other] / math.sqrt(sample[f_index, f_index] * sample[other, other])
        corr_p0 = expected[f_index, other] / math.sqrt(expected[f_index, f_index] * expected[other, other])
        assert corr_p0 < -0.2
        assert corr == pytest.approx(corr_p0, abs=0.05)
    assert np.allclose(np.diag(sample)[6:9], (0.1 * DEG) ** 2, rtol=0.12)


def data_sim(config):
    from sins_ukf_core.sim.imu import SimulatedImu

    return SimulatedImu(config.profile, "real", config.seed)


def test_power_law_fit_recovers_a_known_exponent():
    t = np.linspace(0.0, 100.0, 10001)
    exponent, coefficient = fit_power_law(t, 0.37 * t**2.3, 1.0)
    assert exponent == pytest.approx(2.3, abs=1e-4)  # linear interpolation of the samples
    assert coefficient == pytest.approx(0.37, rel=1e-3)
    # A constant plus a parabola is not a parabola over 1-100 s: the fit says so.
    assert fit_power_law(t, 50.0 + t**2, 1.0)[0] < 1.9


def test_knee_rule_gives_the_papers_ten_milliseconds_on_the_papers_row():
    assert knee_dt(PAPER["e4_dt_s"], PAPER["e4_rmse_m"], 0.05) == PAPER["knee_dt_s"] == 0.01
    # Contiguous from the smallest dt: a later dip back under the tolerance does not count.
    assert knee_dt([0.001, 0.01, 0.1], [1.0, 1.2, 1.01], 0.05) == 0.001
