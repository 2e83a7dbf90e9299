"""What aiding costs: one GNSS position update, and a fix that arrives 100 ms late at 819.2 Hz
(the readings since its stamp run again from the history), for each filter.

    .venv/bin/python bench/bench_aiding.py [--repeats 50]

The data: the manoeuvring trajectory seen by a real ADIS16354 at 819.2 Hz, the filter started at
the truth and run for 1.5 s (the history full). Then, as a node would see them, the readings go on
and every 50 readings come a fix stamped at the newest reading (applied at once: the innovation,
the gate, the correction: the GNSS update) and a fix stamped 82 readings back (applied at its
stamp, the readings since run again: the late fix), each timed as its ``Estimator.fuse`` call.
Figures are medians over ``--repeats`` of each.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from sins_ukf_core import earth
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.sim.imu import SimulatedImu
from sins_ukf_core.sim.trajectory import Manoeuvring

RATE_HZ, LATE_S = 819.2, 0.1
FILTERS = (("input", 15), ("input", 21), ("measurement", 16), ("measurement", 28))


def started(role: str, states: int, data, readings: int) -> Estimator:
    est = Estimator(EstimatorConfig(imu_role=role, filter_states=states,
                                    accel_noise_std_m_s2=data.accel_noise_std_m_s2,
                                    gyro_noise_std_rad_s=data.gyro_noise_std_rad_s))
    truth = data.truth
    est.initialize(truth.t[0], truth.r_e[0], truth.v_e[0], truth.q_eb[0], data.accel_b[0], data.gyro_b[0])
    for k in range(1, readings):
        est.step(data.t[k], data.accel_b[k], data.gyro_b[k])
    return est


def fix_at(est: Estimator, data, k: int, stamp_s: float):
    """A fix of the truth at reading ``k`` plus 1 m on each ECEF axis, stamped ``stamp_s``."""
    return est.aiding.fix(stamp_s, *earth.ecef_to_geodetic(data.truth.r_e[k] + 1.0), np.eye(3))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
    every, late = 50, round(LATE_S * RATE_HZ)
    warm = round(1.5 * RATE_HZ)
    duration = (warm + every * (args.repeats + 1)) / RATE_HZ
    trajectory = Manoeuvring(duration_s=max(10.0, duration))
    data = SimulatedImu(mode="real", seed=1).generate(trajectory, duration, output_rate_hz=RATE_HZ)
    print(f"median of {args.repeats} (ms):")
    print(f"  {'filter':24s} {'GNSS update':>12s} {'fix 100 ms late':>16s}  backend")
    for role, states in FILTERS:
        est = started(role, states, data, warm)
        update, replay = [], []
        for k in range(warm, warm + every * args.repeats):
            est.step(data.t[k], data.accel_b[k], data.gyro_b[k])
            if (k - warm) % every == every - 1:
                for obs, times in ((fix_at(est, data, k, data.t[k]), update),
                                   (fix_at(est, data, k - late, data.t[k - late] - 1e-4), replay)):
                    tic = time.perf_counter()
                    result = est.fuse(obs)
                    times.append(time.perf_counter() - tic)
                    assert result.status in ("applied", "gated"), result
        print(f"  {role + ', ' + str(states) + ' states':24s} {1e3 * np.median(update):12.3f} "
              f"{1e3 * np.median(replay):16.2f}  {est.step_backend}")


if __name__ == "__main__":
    main()
