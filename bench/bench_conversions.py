"""Median time of ``conversions.odometry_fields`` per message (what the node adds to each step).

    .venv/bin/python bench/bench_conversions.py [--messages 2000] [--repeats 7]

Solutions of a running 16- and 28-state filter; each solution's quantities are read once before
timing (``NavSolution`` computes them on first access: that cost is the core's), so the figure
is the conversion alone: finiteness, the PSD test of both covariances, the tuples.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.estimator import Estimator
from sins_ukf_ros import conversions as cv


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--messages", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    accel, gyro = np.array([0.1, 0.0, 9.81]), np.array([0.0, 0.0, 0.01])
    for states in (16, 28):
        est = Estimator(EstimatorConfig(filter_states=states))
        solutions = []
        for k in range(args.messages + 20):
            est.step(k * 0.01, accel, gyro)
            if k >= 20:
                solutions.append(est.solution())
        first = []
        for s in solutions:  # first access: the core computes the quantities (timed apart)
            t0 = time.perf_counter()
            cv.odometry_fields(s)
            first.append(time.perf_counter() - t0)
        repeats = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            for s in solutions:
                cv.odometry_fields(s)
            repeats.append((time.perf_counter() - t0) / len(solutions))
        print(f"{states} states: odometry_fields {1e6 * statistics.median(repeats):.1f} us/message "
              f"(median of {args.repeats} x {len(solutions)}); first call on a fresh solution, including "
              f"the core's lazy quantities, {1e6 * statistics.median(first):.1f} us")


if __name__ == "__main__":
    main()
