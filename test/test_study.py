"""The study runner (issue 3) on a reduced configuration: few runs, short runs.

Properties checked are the physics and statistics the study is about, each able to fail on a
wrong implementation: reproducibility from the seed, E2 worse than E1, E3 (calibrated) closer to
E1 than E2, the uncalibrated 28-state filter no better than the 16-state one (b_a and f are not
separable without aiding), a coarser dt costs accuracy and the second-order integrator removes the
Euler lag, E1's NEES inside its chi-square interval while E2's (biases ignored) is far above it,
E6's two formulations alike where their sensor models are (21 and 28 states) and the paper's
filter exactly what E1-E5 run; plus the helpers against the library's own definitions and closed
forms (the noise-free integration's order).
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
from sins_ukf_core.sim.trajectory import Manoeuvring
from sins_ukf_core.state import strapdown_layout
from sins_ukf_core.study.cli import main
from sins_ukf_core.study.config import StudyConfig
from sins_ukf_core.study.initial import initial_state
from sins_ukf_core.study.noise_free import integration_errors_m
from sins_ukf_core.study.paper import PAPER
from sins_ukf_core.study.report import Reporter
from sins_ukf_core.study.runner import Study
from sins_ukf_core.study.statistics import attitude_error_b, fit_power_law, knee_dt, nees_interval

PARAMS = Path(__file__).resolve().parents[1] / "params"
PAPER_YAML = PARAMS / "study_paper.yaml"
RUNS, DURATION_S = 8, 20.0


def reduced_yaml(tmp_path: Path, dt_values_s: list[float] | None = None) -> Path:
    """The paper's YAML with E4 reduced to a few dt and E6 to the paper's scenario with real
    sensors (the profile path made absolute)."""
    raw = yaml.safe_load(PAPER_YAML.read_text(encoding="utf-8"))
    raw["study"]["imu_profile"] = str(PARAMS / raw["study"]["imu_profile"])
    raw["experiments"]["E4"]["dt_values_s"] = dt_values_s or [0.01, 0.05, 0.1]
    raw["experiments"]["E4"]["other_integrators"] = {"second_order": [0.01, 0.1]}
    raw["experiments"]["E4"]["noise_free_dt_values_s"] = [0.05, 0.1]
    raw["experiments"]["E6"] |= {"scenarios": ["paper"], "sensors": ["real"]}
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


def test_coarse_sampling_costs_accuracy_and_the_second_order_integrator_removes_the_lag(reduced):
    _, results, _, text = reduced
    by_dt = results["E4"].batches["study"]
    fine, coarse = by_dt[0.01].final("pos_rmse_m"), by_dt[0.1].final("pos_rmse_m")
    assert coarse > fine
    # The study integrator's Euler position lags |a| t dt / 2 (20 m at 20 s, dt 0.1): most of it.
    lag = 20.0 * DURATION_S * (0.1 - 0.01) / 2.0
    assert coarse - fine > 0.5 * lag
    # Along the specific force (where attitude errors cannot reach) the lag is the mean error; the
    # same sweep with the second-order integrator (only that changed) has next to none.
    second = results["E4"].batches["second_order"]
    assert second[0.1].spec.integrator == "second_order" and second[0.1].spec.attitude == "additive"
    along = {name: batches[0.1].mean_error_along_f()[0] for name, batches in results["E4"].batches.items()}
    assert along["study"] > 0.6 * lag * 0.1 / (0.1 - 0.01)
    assert abs(along["second_order"]) < 0.1 * along["study"]
    assert "ours, second_order: position RMSE at end, m" in text
    # The noise-free rows: the Euler lag alone, |a| T dt / 2 (20 m at dt 0.1), and its order from
    # halving dt, 1 (given where dt / 2 was computed: 0.1 here).
    cells = {row[0]: row[1:] for row in ([c.strip() for c in line.strip("|").split("|")]
                                         for line in text.splitlines() if line.startswith("| noise-free"))}
    error = cells["noise-free, paper, study: end position error, m"]
    assert error[0] == "-" and float(error[2]) == pytest.approx(20.0 * DURATION_S * 0.1 / 2.0, rel=0.01)
    order = cells["noise-free, paper, study: order (halving dt)"]
    assert order[:2] == ["-", "-"] and float(order[2]) == pytest.approx(1.0, abs=0.01)
    assert cells["noise-free, manoeuvring, study: order (halving dt)"][2] == "n/a"  # at rest for 20 s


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


def test_e6_formulations_agree_where_their_sensor_models_do_and_ignoring_biases_costs(reduced):
    _, results, out, text = reduced
    e6 = {formulation: r for (_, _, formulation), r in results["E6"].items()}
    assert set(results["E6"]) == {("paper", "real", f) for f in ("input_15", "input_21", "measurement_16",
                                                                  "measurement_28")}
    low, high = nees_interval(RUNS)
    # Same data, same calibrated prior, same sensor-error model (s_a, s_g, b_a, b_g), nothing to aid
    # either: integrating the corrected readings or measuring them gives the same navigation.
    assert e6["input_21"].final("pos_rmse_m") == pytest.approx(e6["measurement_28"].final("pos_rmse_m"),
                                                               rel=0.1)
    # The 16-state filter ignores the 10 mg / 0.5 deg/s biases the others start calibrated.
    assert e6["measurement_16"].final("pos_rmse_m") > 3.0 * e6["input_21"].final("pos_rmse_m")
    for column in ("nees_pos", "nees_vel", "nees_att"):
        assert low <= float(np.mean(e6["input_21"].stats[column])) <= high, column
    # Without scale-factor states the 0.5 % scale factors (20 m/s^2 on one axis: 0.1 m/s^2) are a
    # model error the 15-state filter does not know: its velocity covariance cannot be trusted.
    assert float(np.mean(e6["input_15"].stats["nees_vel"])) > high
    rows = (out / "E6" / "comparison.csv").read_text(encoding="utf-8").strip().splitlines()
    assert len(rows) == 1 + 4 and rows[1].startswith("paper,real,input_15,input,15,")
    assert (out / "E6" / "e6_formulations.png").stat().st_size > 10_000
    assert (out / "E6" / "stats_paper_real_measurement_28.csv").is_file()
    assert "## E6" in text and "measurement_28 (28 states, measurement)" in text


def test_e1_to_e5_run_the_papers_filter_and_e6_the_recommended_ones(tmp_path):
    """The paper's formulation exactly where the paper's numbers are compared; in E6 each
    formulation's keys over the scenario's over the experiment's over the study's."""
    config = StudyConfig.from_yaml(reduced_yaml(tmp_path)).replace(runs=30)
    study = Study(config, progress=False)
    for name in ("E1", "E2", "E3", "E3_uncalibrated"):
        est = study.estimator_config(study.batch_spec(name), data_sim(config))
        assert (est.imu_role, est.attitude, est.integrator, est.sensor_errors_from_imu) == (
            "measurement", "additive", "study", True), name
    raw = yaml.safe_load(PAPER_YAML.read_text(encoding="utf-8"))
    specs = Study(StudyConfig.from_yaml(PAPER_YAML).replace(runs=30), progress=False).comparison_specs("E6")
    assert set(specs) == {(s, k, f) for s in ("paper", "manoeuvring") for k in ("ideal", "real")
                          for f in raw["experiments"]["E6"]["formulations"]}
    for (scenario, _, formulation), spec in specs.items():
        est = study.estimator_config(spec, data_sim(config))
        expected = raw["experiments"]["E6"]["formulations"][formulation]
        assert (est.imu_role, est.filter_states) == (expected["imu_role"], expected["filter_states"])
        assert (est.attitude, est.integrator, est.sensor_errors_from_imu) == (
            "multiplicative", "second_order", False)
        rate_walk = raw["study"]["scenarios"]["manoeuvring"]["filter"] if scenario == "manoeuvring" \
            else raw["study"]["filter"]
        assert est.specific_force_random_walk_m_s2_per_sqrt_s == \
            rate_walk["specific_force_random_walk_m_s2_per_sqrt_s"]
        assert spec.runs == 20  # E6's own, below the study's 30
    assert Study(config.replace(runs=5), progress=False).comparison_specs("E6")["paper", "real",
                                                                              "input_21"].runs == 5


def test_e7_resolves_its_filter_keys_as_e6_over_the_studys():
    """E7's batches take study.filter's sensor-error random walks (the simulated in-run biases'),
    E6's structural keys and the manoeuvring rate walks; the formulation last."""
    from sins_ukf_core.study.aided import FORMULATIONS, filter_keys
    raw = yaml.safe_load(PAPER_YAML.read_text(encoding="utf-8"))
    config = StudyConfig.from_yaml(PAPER_YAML)
    for formulation, structure in FORMULATIONS.items():
        keys = filter_keys(config, formulation)
        for key in ("accel_bias_random_walk_m_s2_per_sqrt_s", "gyro_bias_random_walk_rad_s_per_sqrt_s",
                    "scale_factor_random_walk_per_sqrt_s"):
            assert keys[key] == raw["study"]["filter"][key], (formulation, key)
        assert keys["specific_force_random_walk_m_s2_per_sqrt_s"] == \
            raw["study"]["scenarios"]["manoeuvring"]["filter"]["specific_force_random_walk_m_s2_per_sqrt_s"]
        assert (keys["attitude"], keys["integrator"], keys["sensor_errors_from_imu"]) == (
            "multiplicative", "second_order", False)
        assert (keys["imu_role"], keys["filter_states"]) == (structure["imu_role"],
                                                             structure["filter_states"])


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
    assert all(name in listed for name in ("E1", "E2", "E3", "E3_uncalibrated", "E4", "E5", "E6"))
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
    for edit, named in ((lambda r: r["experiments"]["E6"]["scenarios"].append("loop"), "loop"),
                        (lambda r: r["experiments"]["E6"]["formulations"]["input_21"].pop("imu_role"),
                         "input_21"),
                        (lambda r: r["study"]["scenarios"]["manoeuvring"]["trajectory"].update(turns=1),
                         "turns"),
                        (lambda r: r["study"]["scenarios"]["manoeuvring"]["filter"].update(q=1), "q"),
                        (lambda r: r["experiments"]["E4"]["noise_free_dt_values_s"].append(0.002),
                         "noise_free_dt_values_s")):
        bad = copy.deepcopy(raw)
        edit(bad)
        path.write_text(yaml.safe_dump(bad), encoding="utf-8")
        with pytest.raises(ValueError, match=named):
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


@pytest.mark.parametrize("states", [15, 21])
def test_the_input_layouts_start_from_the_raw_first_reading_and_the_shared_draws(tmp_path, states):
    """No f_b, w_ib_b states: the first reading is carried raw with its variance; the navigation
    errors and the sensor-error prior are the same draws as the 28-state filter's, distributed as
    the P0 given (uncorrelated: the reading's noise is no state)."""
    runs = 4000
    config = StudyConfig.from_yaml(reduced_yaml(tmp_path)).replace(runs=runs, duration_s=0.02)
    study = Study(config, progress=False)
    spec = study.comparison_specs("E6")["paper", "real", f"input_{states}"]
    reference = study.batch_spec("E3")  # 28 states, calibrated
    data, _ = study.data("real", spec.dt_s, runs=runs)
    x0, p0 = initial_state(config, spec, data, 0.3, 0.2)
    x28, p28 = initial_state(config, reference, data, 0.3, 0.2)
    s, e = strapdown_layout(states, "multiplicative").state, strapdown_layout(states, "multiplicative").error
    s28, e28 = strapdown_layout(28, "multiplicative").state, strapdown_layout(28, "multiplicative").error
    assert np.array_equal(x0[:, s.reading], np.concatenate((data.accel_b[:, 0], data.gyro_b[:, 0]), axis=-1))
    assert np.array_equal(x0[:, s.reading_variance], np.broadcast_to([0.3] * 3 + [0.2] * 3, (runs, 6)))
    assert np.array_equal(x0[:, :10], x28[:, :10])
    blocks = ("s_a", "s_g", "b_a", "b_g") if states == 21 else ("b_a", "b_g")
    for block in blocks:
        assert np.array_equal(x0[:, s[block]], x28[:, s28[block]]), block
        assert np.array_equal(p0[:, e[block], e[block]], p28[:, e28[block], e28[block]]), block
    assert np.count_nonzero(p0 - p0 * np.eye(p0.shape[-1])) == 0
    truth = data.truth
    true_errors = {"s_a": data.accel_scale, "s_g": data.gyro_scale, "b_a": data.accel_bias_b[:, 0],
                   "b_g": data.gyro_bias_b[:, 0]}
    errors = np.concatenate([truth.r_e[0] - x0[:, s.r_e], truth.v_e[0] - x0[:, s.v_e],
                             attitude_error_b(x0[:, s.q_eb], truth.q_eb[0])]
                            + [true_errors[b] - x0[:, s[b]] for b in blocks], axis=-1)
    assert np.allclose(np.var(errors, axis=0), np.diag(p0[0]), rtol=0.12)


def test_the_noise_free_integration_shows_each_schemes_order():
    """Exact readings, true start: halving dt halves the study scheme's error (first order: the
    reading held over the interval) and quarters the second-order scheme's."""
    turning = Manoeuvring(duration_s=8.0, accel_pulses_m_s2=[[0.5, 1.0, 3.0, 2.0]],
                          turn_rate_pulses_deg_s=[[1.0, 1.0, 3.0, 20.0]], flight_path_pulses_deg=[],
                          roll_pulses_deg=[[2.0, 1.0, 1.0, 15.0]], pitch_pulses_deg=[])
    errors = {scheme: [integration_errors_m([turning], scheme, dt, 8.0)[0] for dt in (0.02, 0.01)]
              for scheme in ("study", "second_order")}
    assert errors["study"][0] / errors["study"][1] == pytest.approx(2.0, rel=0.1)
    assert errors["second_order"][0] / errors["second_order"][1] == pytest.approx(4.0, rel=0.15)
    assert errors["second_order"][1] < 0.05 * errors["study"][1]
    # Several trajectories side by side give each one's error.
    pair = integration_errors_m([turning, Manoeuvring(duration_s=8.0)], "study", 0.02, 8.0)
    assert pair[0] == pytest.approx(errors["study"][0], rel=1e-9)
    assert pair[1] == 0.0  # the default manoeuvre rests for its first 20 s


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
