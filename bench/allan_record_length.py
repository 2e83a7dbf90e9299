"""How long a still recording each Allan term needs: the spread of the fitted terms over simulated
records of several lengths (docs/allan.md's table).

    .venv/bin/python bench/allan_record_length.py [--seeds 4] [--max-hours 300]

Each record is analysed by :func:`sins_ukf_core.allan.analyse_triad`, as ``sins-ukf-allan`` does,
and each fitted term divided by the simulated one, over every axis of every seed:

- ``adis16354 ...``: the simulated ADIS16354 (:class:`SimulatedImu`, ``real``, at rest, direct path):
  white noise against the simulator's per-reading std over sqrt(rate) (quantisation included),
  the Gauss-Markov sigma and correlation time against the profile's (axes without a resolved
  Gauss-Markov term are counted apart, "fitted as a floor"), and the parameter file's bias random
  walks (one a triad) against those the ``adis16354`` profile derives from the same figures;
- ``white 10 min``: white noise only (``ideal``), 10 min at 50 Hz;
- ``flicker+walk ...``: :func:`sins_ukf_core.sim.power_law.power_law_rate_noise` with the
  ADIS16354 gyro's density and bias instability and a rate random walk that meets the floor at
  200 s (the floor spans 25-200 s).

Prints one line per record and term: min, max and the standard deviation of the ratio. Seeds 0 to
``--seeds`` - 1; ``--max-hours`` leaves the longer records out. The longest records take a few
seconds each; --seeds 4 about a minute on a quiet two-core machine.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from sins_ukf_core import allan
from sins_ukf_core.constants import DEG
from sins_ukf_core.imu_grades import ADIS16354
from sins_ukf_core.sim.imu import SimulatedImu
from sins_ukf_core.sim.imu_profile import ImuProfile
from sins_ukf_core.sim.power_law import power_law_rate_noise
from sins_ukf_core.sim.trajectory import stationary

ADIS_RECORDS = ((4.0, 10.0), (40.0, 2.0), (100.0, 1.0), (300.0, 1.0))
"""(hours, rate Hz) of the simulated ADIS16354 records."""
FLICKER_RECORDS = ((4.0e4, 2.0), (1.0e6, 0.5))
"""(seconds, rate Hz) of the flicker + random-walk records (11 h, 12 days)."""


def _line(label: str, term: str, ratios: list[float], apart: int = 0) -> str:
    if not ratios:
        return f"{label:28s} {term:18s} none resolved"
    r = np.array(ratios)
    extra = f"; {apart} more axes fitted as a floor" if apart else ""
    return (f"{label:28s} {term:18s} {r.min():.3f} - {r.max():.3f}, std {np.std(r - 1.0):.3f} "
            f"({r.size} fits{extra})")


def adis16354(hours: float, rate_hz: float, seeds: int) -> list[str]:
    """The simulated ADIS16354's white noise, Gauss-Markov sigma and T_c over ``hours``."""
    profile = ImuProfile()
    ratios: dict[str, list[float]] = {"white": [], "gauss_markov": [], "correlation time": [],
                                      "gyro bias walk": [], "accel bias walk": []}
    apart = 0
    profile_walks = ADIS16354.estimator_defaults()
    for seed in range(seeds):
        data = SimulatedImu(profile, "real", seed=seed).generate(stationary(), 3600.0 * hours,
                                                                  output_rate_hz=rate_hz)
        triads = [allan.analyse_triad(data.gyro_b, rate_hz), allan.analyse_triad(data.accel_b, rate_hz)]
        fragment = allan.estimator_fragment(*triads, profile.bias_correlation_time_s)
        for name, key in (("gyro", "gyro_bias_random_walk_rad_s_per_sqrt_s"),
                          ("accel", "accel_bias_random_walk_m_s2_per_sqrt_s")):
            if key in fragment:
                ratios[f"{name} bias walk"].append(fragment[key] / profile_walks[key])
        for triad, std, sigma in ((triads[0], data.gyro_noise_std_rad_s, profile.gyro_bias_stability_rad_s),
                                  (triads[1], data.accel_noise_std_m_s2, profile.accel_bias_stability_m_s2)):
            for axis in triad.axes:
                ratios["white"].append(axis.coefficients["white"] * math.sqrt(rate_hz) / std)
                if not axis.resolved("gauss_markov"):
                    apart += 1
                    continue
                ratios["gauss_markov"].append(axis.coefficients["gauss_markov"] / sigma)
                ratios["correlation time"].append(axis.correlation_time_s / profile.bias_correlation_time_s)
    label = f"adis16354 {hours:g} h at {rate_hz:g} Hz"
    return [_line(label, term, values, apart if term in ("gauss_markov", "correlation time") else 0)
            for term, values in ratios.items()]


def white_only(seeds: int) -> list[str]:
    """10 min of white noise at 50 Hz: the white-noise density."""
    ratios = []
    for seed in range(seeds):
        data = SimulatedImu(mode="ideal", seed=seed).generate(stationary(), 600.0, output_rate_hz=50.0)
        for y, std in ((data.gyro_b, data.gyro_noise_std_rad_s), (data.accel_b, data.accel_noise_std_m_s2)):
            axes = allan.analyse_triad(y, 50.0).axes
            ratios += [a.coefficients["white"] * math.sqrt(50.0) / std for a in axes]
    return [_line("white 10 min at 50 Hz", "white", ratios)]


def flicker_and_walk(seconds: float, rate_hz: float, seeds: int) -> list[str]:
    """White + flicker + rate random walk of known terms over ``seconds``."""
    white = ADIS16354.gyro_noise_density_dps_per_rt_hz * DEG
    floor = ADIS16354.gyro_bias_instability_dps * DEG
    walk = allan.BIAS_INSTABILITY_FACTOR * floor * math.sqrt(3.0 / 200.0)
    n = int(seconds * rate_hz)
    ratios: dict[str, list[float]] = {"white": [], "bias_instability": [], "rate_random_walk": []}
    for seed in range(seeds):
        rng = np.random.default_rng(100 + seed)
        y = np.stack([power_law_rate_noise(rng, n, rate_hz, white, floor, walk) for _ in range(3)], axis=1)
        for axis in allan.analyse_triad(y, rate_hz).axes:
            for term, simulated in zip(ratios, (white, floor, walk), strict=True):
                if axis.resolved(term):
                    ratios[term].append(axis.coefficients[term] / simulated)
    label = f"flicker+walk {seconds / 3600:.0f} h at {rate_hz:g} Hz"
    return [_line(label, term, values) for term, values in ratios.items()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=4, help="seeds per record (default 4)")
    parser.add_argument("--max-hours", type=float, default=300.0,
                        help="leave out records longer than this, h (default 300: none)")
    args = parser.parse_args()
    print("record                       term               fitted / simulated")
    for line in white_only(args.seeds):
        print(line)
    for hours, rate_hz in ADIS_RECORDS:
        if hours <= args.max_hours:
            print("\n".join(adis16354(hours, rate_hz, args.seeds)))
    for seconds, rate_hz in FLICKER_RECORDS:
        if seconds / 3600.0 <= args.max_hours:
            print("\n".join(flicker_and_walk(seconds, rate_hz, args.seeds)))


if __name__ == "__main__":
    main()
