"""Soak run (not a test): an hour of simulated ADIS16354 at 819.2 Hz through the default filter.

The default filter: the IMU readings as the mechanization's input, 21 states (the node's
default), its other parameters the defaults; ``--states`` picks another, with the imu_role its
count belongs to (16 or 28: the readings as the filter's measurements, the paper's formulation).

    .venv/bin/python bench/soak.py                    # 3600 s, ~2.9 M steps (about 15 min of CPU)
    .venv/bin/python bench/soak.py --duration 120     # a quick check
    make soak                                         # the full run into docs/soak.txt

The core ``Estimator`` directly (no ROS), fed from the simulator's device path (819.2 Hz,
on-chip FIR and decimation), ``real`` mode (turn-on biases, scale factors, misalignment, in-run
bias, quantisation), a stationary IMU at the paper's start point, initialised from the truth.

Memory: the data are generated one chunk (``--chunk``, 60 s = 49 152 readings) at a time and the
same chunk is replayed with its stamps offset by the chunk length (the stationary truth does not
depend on time, so the chained chunks are a consistent hour; the last reading of a chunk is
dropped so that the stamps stay evenly spaced). What this gives up: the white noise and the
in-run bias walk repeat with the chunk period; the turn-on biases and scale factors stay
constant, as on one device. The filter is not told.

Reported, per ``--block`` (600 s) and at the end: covariance repairs (and the most in any 1000
steps, a "repair storm" detector), the covariance checked every 1000 steps (exactly symmetric,
Cholesky succeeds), VmRSS / VmHWM (``/proc/self/status``), the median step time, the position
sigma and error.
"""

from __future__ import annotations

import argparse
import math
import resource
import statistics
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sins_ukf_core.config import EstimatorConfig  # noqa: E402
from sins_ukf_core.estimator import Estimator  # noqa: E402
from sins_ukf_core.sim.imu import SimulatedImu  # noqa: E402
from sins_ukf_core.sim.imu_profile import ImuProfile  # noqa: E402
from sins_ukf_core.sim.trajectory import stationary  # noqa: E402
from sins_ukf_core.state import STATE_SIZES  # noqa: E402
from sins_ukf_ros.params import filter_parameters  # noqa: E402

CHECK_EVERY = 1000


def memory_kib() -> dict[str, int]:
    """VmRSS and VmHWM of this process (kiB), and ru_maxrss (kiB on Linux)."""
    out = {"ru_maxrss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            key, _, value = line.partition(":")
            if key in ("VmRSS", "VmHWM"):
                out[key] = int(value.split()[0])
    except OSError:
        pass
    return out


def _mib(kib: int | None) -> str:
    return "n/a" if kib is None else f"{kib / 1024:.1f}"


def main(argv: list[str] | None = None) -> int:
    """The soak. Longer than 60 lines because it is one sequential measurement read top to bottom
    (set-up, the stepping loop with its periodic checks, the report), whose parts share a dozen
    counters; split, they would pass them all around."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=float, default=3600.0, help="simulated seconds (default 3600)")
    parser.add_argument("--chunk", type=float, default=60.0, help="seconds generated at a time (default 60)")
    parser.add_argument("--block", type=float, default=600.0, help="report every this many seconds (600)")
    parser.add_argument("--states", type=int, choices=STATE_SIZES, default=21,
                        help="state count, with its imu_role (default 21: the readings as the input)")
    parser.add_argument("--mode", choices=("ideal", "real"), default="real")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    if not (args.duration > 0 and args.chunk > 0 and args.block > 0):
        parser.error("--duration, --chunk and --block must be > 0")

    started = time.perf_counter()
    profile = ImuProfile()
    trajectory = stationary(duration_s=args.chunk)
    sim = SimulatedImu(profile, args.mode, args.seed)
    data = sim.generate(trajectory, args.chunk)  # the device path, 819.2 Hz
    rate = data.output_rate_hz
    n_chunk = len(data.t) - 1  # drop the last: it is the next chunk's first instant
    period_s = n_chunk / rate
    accel, gyro = data.accel_b[:n_chunk].copy(), data.gyro_b[:n_chunk].copy()
    t_chunk = data.t[:n_chunk].copy()
    truth = data.truth
    selected = filter_parameters(args.states)
    config = EstimatorConfig(
        **selected, initial_latitude_deg=trajectory.lat_deg, initial_longitude_deg=trajectory.lon_deg,
        initial_height_m=trajectory.h_m, accel_noise_std_m_s2=data.accel_noise_std_m_s2,
        gyro_noise_std_rad_s=data.gyro_noise_std_rad_s)
    del data
    est = Estimator(config)
    est.initialize(float(t_chunk[0]), truth.r_e[0], truth.v_e[0], truth.q_eb[0], accel[0], gyro[0])
    r0_e = truth.r_e[0].copy()
    total = math.floor(args.duration * rate + 1e-9)  # readings after the initial one
    block_steps = round(args.block * rate)
    print(f"soak: {args.duration:g} s of simulated ADIS16354 ({args.mode} mode, device path {rate:g} Hz, "
          f"seed {args.seed}) through the {args.states}-state filter (imu_role {selected['imu_role']}): "
          f"{total} steps; chunk {period_s:g} s "
          f"({n_chunk} readings) replayed with offset stamps; stationary at {trajectory.lat_deg} deg, "
          f"{trajectory.lon_deg} deg, {trajectory.h_m} m")
    memory_start = memory_kib()
    print(f"memory at start (data generated, filter initialised): VmRSS "
          f"{_mib(memory_start.get('VmRSS'))} MiB, VmHWM {_mib(memory_start.get('VmHWM'))} MiB")
    print(f"{'block':>5} {'t_end s':>8} {'steps':>8} {'median step ms':>15} {'repairs':>8} {'max/1000':>8} "
          f"{'PD checks':>9} {'PD fails':>8} {'pos sigma m':>11} {'pos err m':>10} {'VmRSS MiB':>9} "
          f"{'VmHWM MiB':>9}")

    statuses: Counter[str] = Counter()
    block_times: list[float] = []
    block_medians: list[float] = []
    pd_checks = pd_failures = asymmetric = 0
    repairs_at_check = est.covariance_repairs
    max_repairs_per_window = 0
    block_start_repairs = est.covariance_repairs
    perf = time.perf_counter_ns
    k = 0
    block = 0
    while k < total:
        k += 1
        i = k % n_chunk
        t = (k // n_chunk) * period_s + float(t_chunk[i])
        t0 = perf()
        result = est.step(t, accel[i], gyro[i])
        block_times.append((perf() - t0) * 1e-6)
        statuses[result.status] += 1
        if k % CHECK_EVERY == 0:
            p = est.p
            pd_checks += 1
            if not np.array_equal(p, p.T):
                asymmetric += 1
            try:
                np.linalg.cholesky(p)
            except np.linalg.LinAlgError:
                pd_failures += 1
            repairs = est.covariance_repairs
            max_repairs_per_window = max(max_repairs_per_window, repairs - repairs_at_check)
            repairs_at_check = repairs
        if k % block_steps == 0 or k == total:
            block += 1
            solution = est.solution()
            sigma = float(np.sqrt(np.trace(solution.cov_pose_n[:3, :3])))
            error = float(np.linalg.norm(solution.r_e - r0_e))
            median = statistics.median(block_times)
            block_medians.append(median)
            mem = memory_kib()
            print(f"{block:5d} {t:8.1f} {len(block_times):8d} {median:15.3f} "
                  f"{est.covariance_repairs - block_start_repairs:8d} {max_repairs_per_window:8d} "
                  f"{pd_checks:9d} {pd_failures:8d} {sigma:11.2f} {error:10.2f} {_mib(mem.get('VmRSS')):>9} "
                  f"{_mib(mem.get('VmHWM')):>9}", flush=True)
            block_times = []
            block_start_repairs = est.covariance_repairs
    memory_end = memory_kib()
    solution = est.solution()
    sigma_axes = np.sqrt(np.diag(solution.cov_pose_n[:3, :3]))
    wall = time.perf_counter() - started
    spread = (max(block_medians) / min(block_medians)) if block_medians else math.nan
    print("\nsummary")
    print(f"  steps: {k} ({dict(statuses)}); the core's counters (rejections, events): {dict(est.counters)}")
    print(f"  covariance repairs: {est.covariance_repairs} in total, at most {max_repairs_per_window} in any "
          f"{CHECK_EVERY} steps")
    print(f"  covariance checked every {CHECK_EVERY} steps: {pd_checks} checks, {pd_failures} not positive "
          f"definite (Cholesky), {asymmetric} not exactly symmetric")
    print(f"  memory: VmRSS {_mib(memory_start.get('VmRSS'))} -> {_mib(memory_end.get('VmRSS'))} MiB, "
          f"VmHWM {_mib(memory_start.get('VmHWM'))} -> {_mib(memory_end.get('VmHWM'))} MiB, ru_maxrss "
          f"{_mib(memory_start['ru_maxrss'])} -> {_mib(memory_end['ru_maxrss'])} MiB")
    print(f"  median step time per block (ms): {', '.join(f'{m:.3f}' for m in block_medians)}; "
          f"max/min {spread:.2f}")
    print(f"  final position sigma (m): east {sigma_axes[0]:.1f}, north {sigma_axes[1]:.1f}, up "
          f"{sigma_axes[2]:.1f}; position error {np.linalg.norm(solution.r_e - r0_e):.1f} m "
          f"(the IMU stood still)")
    print(f"  wall time {wall:.0f} s")
    return 0 if pd_failures == 0 and asymmetric == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
