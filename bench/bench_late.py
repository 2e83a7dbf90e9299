"""Benchmark (not a test): where a late fix's re-run is paid, in one process without ROS.

A car (``GroundVehicle``) at 819.2 Hz with the default filter (21 states) and GNSS fixes at 10 Hz,
each fused ``--delay`` seconds after its stamp (applied late, from the history). For each
``late_catch_up_steps`` budget (0: the replay at once, inside ``fuse``; n: the node's catch-up,
``sins_ukf_core.late``, n re-run steps after each reading) it prints the time of each ``fuse``
call and of each reading's work (its step and, with a budget, the catch-up after it), p50 / p99 /
max in ms, the total of both (s: what the catch-up costs in all, its re-run of the live readings
since the fork included), and the catch-up counts. The node's IMU callback does the reading's work; the fix's
callback, under the same lock, the ``fuse``: either delays the next odometry by its time.

    .venv/bin/python bench/bench_late.py [--duration 10] [--delay 0.1] [--budgets 0 8]
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sins_ukf_core.estimator import Estimator
from sins_ukf_core.sim.aiding import GnssReceiver
from sins_ukf_core.sim.faults import start_config
from sins_ukf_core.sim.imu import SimulatedImu
from sins_ukf_core.sim.trajectory_aided import GroundVehicle


def run(budget: int, imu, config, fixes, delay_s: float) -> tuple[np.ndarray, np.ndarray, Estimator]:
    """The readings and the late fixes through one estimator; (reading work, fuse) times in ms."""
    # every reading timed (the first 10 % too: the totals); the percentiles skip the first 10 %
    est = Estimator(config)
    est.catch_up_steps = budget
    pending = [est.aiding.fix(t, *lla, cov)
               for t, lla, cov in zip(fixes.t, fixes.lla, fixes.covariance_enu_m2, strict=True)]
    readings, fuses = [], []
    for k, t in enumerate(imu.t):
        while pending and pending[0].t + delay_s <= t:
            start = time.perf_counter()
            est.fuse(pending.pop(0))
            fuses.append(time.perf_counter() - start)
        start = time.perf_counter()
        est.step(t, imu.accel_b[k], imu.gyro_b[k])
        est.catch_up(budget)
        readings.append(time.perf_counter() - start)
    return np.array(readings) * 1e3, np.array(fuses) * 1e3, est


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=float, default=10.0, help="seconds of data")
    parser.add_argument("--delay", type=float, default=0.1, help="fix fused this long after its stamp, s")
    parser.add_argument("--budgets", type=int, nargs="+", default=[0, 8], help="late_catch_up_steps values")
    args = parser.parse_args()
    trajectory = GroundVehicle()
    imu = SimulatedImu(mode="real", seed=1).generate(trajectory, args.duration, output_rate_hz=819.2)
    config = start_config(trajectory, imu)
    fixes = GnssReceiver(rate_hz=10.0).fixes(trajectory, args.duration - args.delay - 0.1, seed=3)
    run(args.budgets[0], imu, config, fixes, args.delay)  # warm-up: the compiled kernels' first calls
    gc.freeze()
    print(f"{len(imu.t)} readings at 819.2 Hz, {len(fixes.t)} fixes {args.delay * 1e3:g} ms late, 21 states")
    print(f"{'budget':>6} {'reading p50':>11} {'p99':>7} {'max':>7} {'fuse p50':>9} {'p99':>7} {'max':>7} "
          f"{'total s':>7}  counts")
    for budget in args.budgets:
        all_readings, fuses, est = run(budget, imu, config, fixes, args.delay)
        readings = all_readings[len(all_readings) // 10:]
        r, f = np.percentile(readings, [50, 99]), np.percentile(fuses, [50, 99])
        total_s = (all_readings.sum() + fuses.sum()) * 1e-3
        print(f"{budget:6d} {r[0]:11.3f} {r[1]:7.3f} {readings.max():7.2f} {f[0]:9.3f} {f[1]:7.3f} "
              f"{fuses.max():7.2f} {total_s:7.3f}  {dict(est.catch_up_counts)}, applied late "
              f"{est.aiding_counters['gnss_position']['applied_late']}", flush=True)


if __name__ == "__main__":
    main()
