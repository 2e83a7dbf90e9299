"""The forward-backward smoother's cost (docs/smoother.md): CPU time of the forward pass alone
(``Estimator``) against the smoothing forward pass plus the backward pass
(``SmoothingEstimator``, ``smoothed_in_order`` consumed), the peak resident memory and what the
transitions' store wrote to disk, on a simulated car (``GroundVehicle``) at ``--rate`` Hz with 1 Hz
fixes, 21 states (the measurement formulation's 16 or 28 with ``--imu-role measurement --states``).

    .venv/bin/python bench/bench_smoother.py --duration 240 --rate 200

CPU time (``time.process_time``), not wall time: the machine is shared. Each pass is run
``--repeat`` times, alternately; the smallest time is printed, and the ratio of each repeat's
forward+backward to its forward alone (the median of those with more than one).
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time

from sins_ukf_core.estimator import Estimator
from sins_ukf_core.sim.aiding import GnssReceiver
from sins_ukf_core.sim.faults import start_config
from sins_ukf_core.sim.imu import SimulatedImu
from sins_ukf_core.sim.trajectory_aided import GroundVehicle
from sins_ukf_core.smoother import SmoothingEstimator


def forward(cls, config, imu_data, observations_of):
    est = cls(config)
    pending = sorted(observations_of(est), key=lambda o: o.t)
    started = time.process_time()
    for k, t in enumerate(imu_data.t):
        while pending and pending[0].t <= t:
            est.fuse(pending.pop(0))
        est.step(t, imu_data.accel_b[k], imu_data.gyro_b[k])
    return est, time.process_time() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=240.0, help="s of simulated drive")
    parser.add_argument("--rate", type=float, default=200.0, help="IMU rate, Hz")
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--imu-role", default="input", choices=("input", "measurement"))
    parser.add_argument("--states", type=int, default=21)
    parser.add_argument("--integrator", default="second_order", choices=("second_order", "study"))
    args = parser.parse_args()
    trajectory = GroundVehicle(duration_s=args.duration + 1.0)
    imu_data = SimulatedImu(mode="real", seed=1).generate(trajectory, args.duration, output_rate_hz=args.rate)
    fixes = GnssReceiver().fixes(trajectory, args.duration, seed=7)
    config = start_config(trajectory, imu_data, specific_force_random_walk_m_s2_per_sqrt_s=5.0,
                          angular_rate_random_walk_rad_s_per_sqrt_s=1.0, imu_role=args.imu_role,
                          filter_states=args.states, integrator=args.integrator)

    def observations_of(est):
        return [est.aiding.fix(t, *lla, cov) for t, lla, cov in
                zip(fixes.t, fixes.lla, fixes.covariance_enu_m2, strict=True)]
    times = {"forward alone": [], "smoothing forward": [], "backward": []}
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    for _ in range(args.repeat):
        times["forward alone"].append(forward(Estimator, config, imu_data, observations_of)[1])
        est, seconds = forward(SmoothingEstimator, config, imu_data, observations_of)
        times["smoothing forward"].append(seconds)
        on_disk = est.store.disk_bytes()
        started = time.process_time()
        count = sum(1 for _ in est.smoothed_in_order())
        times["backward"].append(time.process_time() - started)
        est.store.close()
    best = {name: min(values) for name, values in times.items()}
    steps = len(imu_data.t)
    print(f"{steps} readings ({args.duration:g} s at {args.rate:g} Hz), {args.imu_role} formulation, "
          f"{args.states} states, {args.integrator}, {count} smoothed states")
    for name, seconds in best.items():
        print(f"{name:18s} {seconds:7.2f} s CPU ({1e6 * seconds / steps:6.1f} us a reading)")
    total = best["smoothing forward"] + best["backward"]
    ratios = [(forward_s + backward_s) / alone_s
              for alone_s, forward_s, backward_s in zip(*times.values(), strict=True)]
    print(f"forward+backward / forward alone: {total / best['forward alone']:.2f} (best times); each "
          f"repeat's {', '.join(f'{r:.2f}' for r in ratios)}, median {statistics.median(ratios):.2f}")
    per = est.store.bytes_per_transition
    print(f"store: {per / 1e3:.1f} kB a transition, {on_disk / 1e6:.0f} MB on disk, "
          f"{len(est.store.files)} chunks, at most {est.store.peak_in_memory} in memory "
          f"({est.store.peak_in_memory * per / 1e6:.0f} MB); one hour at this rate: "
          f"{on_disk * 3600.0 / args.duration / 1e9:.2f} GB on disk")
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3:.0f} MB "
          f"(before the runs {rss_before / 1e3:.0f} MB); numpy predictions {est.numpy_predictions}")


if __name__ == "__main__":
    main()
