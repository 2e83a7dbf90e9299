"""What one measurement update costs beside the IMU step of the same filter, in the same run: a GNSS
fix, a wheel speed, the non-holonomic constraint and a ZUPT, each applied at the newest reading
(no replay), and the ratio of each to the step.

    .venv/bin/python bench/bench_updates.py [--repeats 200] [--profile]

The data: the manoeuvring trajectory seen by a real ADIS16354 at 200 Hz, the default filter
(``input``, 21 states, or ``--states``) started at the truth and run for 1 s. Then the readings go
on, and after every reading one of the updates comes in turn (a fix of the truth 1 m off on each
ECEF axis; the truth's forward speed; the constraint's zeros; a ZUPT with a std so wide it passes
the gate while moving), each timed as its ``Estimator.fuse`` call, the step as its
``Estimator.step`` call; three times, interleaved reading by reading: with the compiled updates
(:mod:`sins_ukf_core.compiled.update`, the default where the step is compiled, the models'
arithmetic compiled too: :mod:`sins_ukf_core.measurements.points`), with the compiled updates but
the models' arithmetic numpy's (column "numpy models": what the compiled models save), and with the
numpy reference's (``SigmaPointFilter.innovate`` and ``correct``), all three on the compiled step.
The filter timed first after each reading turns in rotation (the first is 3-20 % slower: the
caches). Figures are medians over ``--repeats`` of each; each ratio is to the compiled filter's step in the
same run. ``--profile``: cProfile of the compiled filter's fix updates too, the top entries by own
time. ``--cpu``: each call timed by the thread's CPU time (``time.thread_time``) instead of the wall
clock, so that on a loaded machine the waits for a core are not counted. ``--alone``: the compiled
filter only, as a user runs it (the three filters interleaved share the caches: each update then
costs 15-20 us more, docs/performance.md).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time
from collections import Counter

import numpy as np

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.measurements.points import compiled_models
from sins_ukf_core.measurements.zero_motion import zero_velocity
from sins_ukf_core.sim.imu import SimulatedImu
from sins_ukf_core.sim.trajectory import Manoeuvring

RATE_HZ = 200.0
KINDS = ("fix", "wheel speed", "NHC", "ZUPT")


def observation(est: Estimator, data, kind: str, k: int):
    """The ``kind`` update at reading ``k`` (stamped at it)."""
    t, truth = data.t[k], data.truth
    if kind == "fix":
        return est.aiding.fix(t, *earth.ecef_to_geodetic(truth.r_e[k] + 1.0), np.eye(3))
    if kind == "wheel speed":
        v_b = quat.rotate(quat.conjugate(truth.q_eb[k]), truth.v_e[k])
        return est.aiding.wheel_speed(t, float(v_b[0]), 0.05)
    if kind == "NHC":
        return est.aiding.non_holonomic(t)
    return zero_velocity(t, 10.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--states", type=int, default=21)
    parser.add_argument("--profile", action="store_true")
    parser.add_argument("--cpu", action="store_true", help="time by the thread's CPU time")
    parser.add_argument("--alone", action="store_true", help="the compiled filter only, not interleaved")
    args = parser.parse_args()
    clock = time.thread_time if args.cpu else time.perf_counter
    warm = round(1.0 * RATE_HZ)
    readings = warm + args.repeats * len(KINDS) + 1
    duration = readings / RATE_HZ
    data = SimulatedImu(mode="real", seed=1).generate(Manoeuvring(duration_s=max(10.0, duration)), duration,
                                                      output_rate_hz=RATE_HZ)
    config = EstimatorConfig(imu_role=states_role(args.states), filter_states=args.states,
                             accel_noise_std_m_s2=data.accel_noise_std_m_s2,
                             gyro_noise_std_rad_s=data.gyro_noise_std_rad_s)
    paths = ("compiled",) if args.alone else ("compiled", "numpy models", "numpy")
    filters = {path: started(config, data, warm) for path in paths}
    if not args.alone:
        filters["numpy models"]._updates.models = compiled_models(None)  # the models' arithmetic numpy's
        filters["numpy"]._updates = filters["numpy"].filter  # the reference's updates, the same compiled step
    steps = {path: [] for path in filters}
    updates = {(path, kind): [] for path in filters for kind in KINDS}
    statuses = {key: Counter() for key in updates}
    profiler = cProfile.Profile() if args.profile else None
    for k in range(warm, readings - 1):
        kind = KINDS[(k - warm) % len(KINDS)]
        order = list(filters.items())
        shift = k % len(order)  # interleaved, the first rotated: machine noise and the caches hit all alike
        for path, est in order[shift:] + order[:shift]:
            tic = clock()
            est.step(data.t[k], data.accel_b[k], data.gyro_b[k])
            steps[path].append(clock() - tic)
            obs = observation(est, data, kind, k)
            if profiler is not None and kind == "fix" and path == "compiled":
                profiler.enable()
            tic = clock()
            result = est.fuse(obs)
            updates[path, kind].append(clock() - tic)
            if profiler is not None:
                profiler.disable()
            statuses[path, kind][result.status] += 1
    step = np.median(steps["compiled"])
    print(f"{config.imu_role}, {args.states} states, {filters['compiled'].step_backend} step; "
          f"{'CPU' if args.cpu else 'wall'} time, medians of {args.repeats} (us), "
          "the ratio to the step of the same run:")
    others = "" if args.alone else f"          (numpy updates' filter: {1e6 * np.median(steps['numpy']):.1f})"
    print(f"  {'IMU step':12s} {1e6 * step:8.1f}{others}")
    print(f"  {'update':12s} " + " ".join(f"{path:>{max(8, len(path))}s} {'ratio':>6s}" for path in filters)
          + "   outcomes")
    for kind in KINDS:
        cells = []
        for path in filters:
            cost = np.median(updates[path, kind])
            cells.append(f"{1e6 * cost:{max(8, len(path))}.1f} {cost / step:5.2f}x")
        print(f"  {kind:12s} " + " ".join(cells) + "   "
              + ", ".join(f"{status} {n}" for status, n in sorted(statuses["compiled", kind].items())))
    if profiler is not None:
        pstats.Stats(profiler).sort_stats("tottime").print_stats(25)


def started(config: EstimatorConfig, data, readings: int) -> Estimator:
    est = Estimator(config)
    truth = data.truth
    est.initialize(truth.t[0], truth.r_e[0], truth.v_e[0], truth.q_eb[0], data.accel_b[0], data.gyro_b[0])
    for k in range(1, readings):
        est.step(data.t[k], data.accel_b[k], data.gyro_b[k])
    return est


def states_role(states: int) -> str:
    return "input" if states in (15, 21) else "measurement"


if __name__ == "__main__":
    main()
