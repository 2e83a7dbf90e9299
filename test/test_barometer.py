"""The barometer's model (:mod:`sins_ukf_core.measurements.barometer`) through the core: the ISA
against the standard's own table, the prediction against a closed form, and the filter on the
manoeuvring trajectory (a climb and a descent) with a pressure bias and a drift, through a GNSS
outage over the climb.

The simulated atmosphere is written here, apart from the code under test: a troposphere whose
pressure at the start's height is the weather's (the configured reference plus the bias ``b(t)``,
80 Pa plus 0.2 Pa/s), at the ISA's temperature there, falling 6.5 K/km."""

from __future__ import annotations

import numpy as np
import pytest
from test_aiding import config_for, fixes_as_observations, run, simulated

from sins_ukf_core import earth
from sins_ukf_core.calibration import Calibration, estimates
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.measurements.barometer import (
    PRESSURE_BIAS,
    Barometer,
    PressureReference,
    isa_pressure_altitude_m,
)
from sins_ukf_core.sim.aiding import GnssReceiver
from sins_ukf_core.sim.trajectory import Manoeuvring

DATUM_PRESSURE_PA = 98_000.0
BIAS_PA, DRIFT_PA_S = 80.0, 0.2
NOISE_PA = 3.0
DURATION_S, OUTAGE_S = 95.0, (55.0, 95.0)


def test_the_isa_matches_the_standard_atmosphere_table() -> None:
    """ISO 2533 / US Standard Atmosphere 1976, geopotential altitude: 1000 m 89 875 Pa, the
    tropopause's 11 000 m 22 632 Pa (the table's rounding: within 0.02 %)."""
    for height_m, table_pa in ((1000.0, 89_875.0), (11_000.0, 22_632.0)):
        assert isa_pressure_altitude_m(table_pa) == pytest.approx(height_m, abs=2.0)
        sea_level = PressureReference.isa(101_325.0, 0.0)
        assert sea_level.pressure_at(height_m) == pytest.approx(table_pa, rel=2e-4)
    assert sea_level.temperature_k == 288.15


def test_the_prediction_is_the_layer_between_the_reference_and_the_sensor() -> None:
    """At 100.5 m above a reference of 95 000 Pa at 300 m (the ISA's temperature there: 95 000 Pa is
    a pressure altitude of about 540 m), a bias state of 20 Pa and the port 0.5 m up: (95 020 Pa)
    (1 - 0.0065 x 100.5 / T) ^ 5.25588, written out here; the model with no bias state reads none."""
    row = Calibration("barometer", PRESSURE_BIAS, 1, "Pa", "test", 50.0, 0.0)
    est_b = Estimator(calibration=(row,))
    level = np.array([1.0, 0.0, 0.0, 0.0])
    est_b.initialize_at_pose(0.0, np.array([0.0, 0.0, 400.0 - est_b.origin_lla[2]]), level, np.zeros(3),
                             np.array([0.0, 0.0, 9.81]), np.zeros(3))
    x = est_b.x.copy()
    x[est_b.model.layout.state["barometer.pressure_bias"]] = 20.0
    reference = PressureReference.isa(95_000.0, 300.0)
    temperature_k = 288.15 - 0.0065 * 44_330.77 * (1.0 - (95_000.0 / 101_325.0) ** 0.190263)
    assert reference.temperature_k == pytest.approx(temperature_k, abs=0.01)
    height_m = earth.ecef_to_geodetic(x[:3])[2] + 0.5
    by_hand = 95_020.0 * (1.0 - 0.0065 * (height_m - 300.0) / temperature_k) ** 5.25588
    model = Barometer(np.array([0.0, 0.0, 0.5]), bias_state="barometer.pressure_bias")
    obs = model.observation(1.0, 93_900.0, 4.0, reference)
    assert obs.predict(est_b.model, x[None, :])[0, 0] == pytest.approx(by_hand, abs=0.05)
    assert obs.y.tolist() == [93_900.0] and obs.r.tolist() == [[4.0]]
    unbiased = Barometer(np.array([0.0, 0.0, 0.5])).observation(1.0, 93_900.0, 4.0, reference)
    predicted = unbiased.predict(est_b.model, x[None, :])[0, 0]
    assert predicted == pytest.approx(by_hand * 95_000 / 95_020, abs=0.05)


def true_pressure(h_m: np.ndarray, t_s: np.ndarray, datum_height_m: float) -> np.ndarray:
    """The simulated atmosphere (the module docstring), Pa, at ellipsoidal heights ``h_m``."""
    surface_pa = DATUM_PRESSURE_PA + BIAS_PA + DRIFT_PA_S * t_s
    temperature_k = 288.15 - 0.0065 * 44_330.77 * (1.0 - (surface_pa / 101_325.0) ** 0.190263)
    return surface_pa * (1.0 - 0.0065 * (h_m - datum_height_m) / temperature_k) ** 5.25588


def _run(with_barometer: bool):
    """The trajectory, 1 Hz fixes (1.5 m, 3 m vertical) but for the outage, and with the barometer,
    readings at 10 Hz of 3 Pa noise; the reference the datum's configured pressure (80 Pa off)."""
    trajectory = Manoeuvring(duration_s=DURATION_S)
    imu_data, _ = simulated(trajectory, DURATION_S)
    row = Calibration("barometer", PRESSURE_BIAS, 1, "Pa", "test", 100.0, 0.5)
    est = Estimator(config_for(trajectory, imu_data), calibration=(row,) if with_barometer else ())
    fixes = GnssReceiver(outages_s=[OUTAGE_S]).fixes(trajectory, DURATION_S, seed=4)
    observations = fixes_as_observations(est, fixes)
    if with_barometer:
        datum_height_m = float(est.origin_lla[2])
        reference = PressureReference.isa(DATUM_PRESSURE_PA, datum_height_m)
        model = Barometer(bias_state=row.name)
        truth, rng = imu_data.truth, np.random.default_rng(7)
        for k in range(5, len(truth.t), 10):
            h_m = earth.ecef_to_geodetic(truth.r_e[k])[2]
            p = true_pressure(h_m, truth.t[k], datum_height_m) + rng.normal(0.0, NOISE_PA)
            observations.append(model.observation(float(truth.t[k]), float(p), NOISE_PA**2, reference))
    samples = run(est, imu_data, observations)
    return est, imu_data, samples


@pytest.fixture(scope="module")
def runs():
    return _run(True), _run(False)


def _vertical_errors(est: Estimator, imu_data, samples) -> tuple[np.ndarray, np.ndarray]:
    t = np.array([sol.t for _, sol in samples])
    up = np.array([(sol.r_e - imu_data.truth.r_e[k]) @ est.c_en[:, 2] for k, sol in samples])
    return t, up


def test_the_pressure_bias_is_found_within_three_sigma(runs) -> None:
    """At the end (the outage's 40 s included, over which only the random walk follows the drift):
    the bias state within 3 sigma of the truth's, 80 Pa plus the drift, 99 Pa (measured 85.8 +- 5.9),
    its sigma well below its 100 Pa prior; every reading applied."""
    (est, _, _), _ = runs
    counts = est.aiding_counters["barometer"]
    assert counts["applied"] >= counts["received"] - 3 and counts["received"] > 900, counts
    [(name, value, std, unit)] = estimates(est.model, est.x, est.p)
    truth = BIAS_PA + DRIFT_PA_S * DURATION_S
    assert (name, unit) == ("barometer.pressure_bias", "Pa")
    print(f"bias {value[0]:.1f} +- {std[0]:.1f} Pa, truth {truth:.1f} Pa")
    assert abs(value[0] - truth) < 3.0 * std[0] and std[0] < 30.0, (value, std)


def test_the_barometer_holds_the_height_through_the_gnss_outage(runs) -> None:
    """Over the 40 s outage, through a climb and a descent: the vertical error within 3 m with the
    barometer, where without it the INS's vertical channel drifts beyond twice that."""
    (est, imu_data, samples), (est_alone, imu_alone, samples_alone) = runs
    t, up = _vertical_errors(est, imu_data, samples)
    t_alone, up_alone = _vertical_errors(est_alone, imu_alone, samples_alone)
    outage, outage_alone = t >= OUTAGE_S[0], t_alone >= OUTAGE_S[0]
    worst, worst_alone = np.max(np.abs(up[outage])), np.max(np.abs(up_alone[outage_alone]))
    print(f"vertical error over the outage: {worst:.2f} m with the barometer, {worst_alone:.2f} m without")
    assert worst < 3.0 and worst_alone > 2.0 * worst, (worst, worst_alone)
