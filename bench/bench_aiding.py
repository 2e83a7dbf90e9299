"""What aiding costs: one GNSS position update, and a fix that arrives 100 ms late at 819.2 Hz
(the readings since its stamp run again from the history), for each filter.

    .venv/bin/python bench/bench_aiding.py [--repeats 50]

The data: the manoeuvring trajectory seen by a real ADIS16354 at 819.2 Hz, 3 s of it, the filter
started at the truth. The GNSS update is timed as ``Estimator.fuse`` of a fix stamped at the
newest reading (applied at once: the innovation, the gate and the correction), on a copy of the
same state each time; the late fix as ``Estimator.fuse`` of a fix stamped 82 readings back (the
whole replay). Figures are medians over ``--repeats``.
"""

from __future__ import annotations

import argparse
import copy
import time

import numpy as np

from sins_ukf_core import earth
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.sim.imu import SimulatedImu
from sins_ukf_core.sim.trajectory import Manoeuvring

RATE_HZ, LATE_S = 819.2, 0.1
FILTERS = (("input", 15), ("input", 21), ("measurement", 16), ("measurement", 28))


def started(role: str, states: int, data) -> Estimator:
    est = Estimator(EstimatorConfig(imu_role=role, states=states,
                                    accel_noise_std_m_s2=data.accel_noise_std_m_s2,
                                    gyro_noise_std_rad_s=data.gyro_noise_std_rad_s))
    truth = data.truth
    est.initialize(truth.t[0], truth.r_e[0], truth.v_e[0], truth.q_eb[0], data.accel_b[0], data.gyro_b[0])
    for k in range(1, len(data.t)):
        est.step(data.t[k], data.accel_b[k], data.gyro_b[k])
    return est


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
    trajectory = Manoeuvring(duration_s=10.0)
    data = SimulatedImu(mode="real", seed=1).generate(trajectory, 3.0, output_rate_hz=RATE_HZ)
    late_index = len(data.t) - 1 - round(LATE_S * RATE_HZ)
    print(f"median of {args.repeats} (ms):")
    print(f"  {'filter':24s} {'GNSS update':>12s} {'fix 100 ms late':>16s}  backend")
    for role, states in FILTERS:
        est = started(role, states, data)
        fix_now = est.aiding.fix(data.t[-1], *earth.ecef_to_geodetic(data.truth.r_e[-1] + 1.0), np.eye(3))
        fix_late = est.aiding.fix(data.t[late_index] - 1e-4,
                                  *earth.ecef_to_geodetic(data.truth.r_e[late_index] + 1.0), np.eye(3))
        update, late = [], []
        for _ in range(args.repeats):
            for obs, times in ((fix_now, update), (fix_late, late)):
                trial = copy.copy(est)
                trial.timeline = copy.deepcopy(est.timeline)
                tic = time.perf_counter()
                result = trial.fuse(obs)
                times.append(time.perf_counter() - tic)
                assert result.status == "applied", result
        print(f"  {role + ', ' + str(states) + ' states':24s} {1e3 * np.median(update):12.3f} "
              f"{1e3 * np.median(late):16.2f}  {est.step_backend}")


if __name__ == "__main__":
    main()
