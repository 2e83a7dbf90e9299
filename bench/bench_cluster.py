"""Where the study's time goes on Dask (issue 29 item 4): the same batches serially and on an
embedded cluster of 1 and 2 workers, with the cluster's start, each task's compute time in its
worker (Dask's task stream), the time from the first submission to the last result, and the
load average before and after.

    .venv/bin/python bench/bench_cluster.py [--experiments E1,E2,E3,E5,E6] [--runs 20] [--duration 20]

Per mode: ``start`` (the cluster up, its workers' imports), ``tasks`` (submission to the last
result), ``compute`` (the tasks' compute time summed over workers, from the task stream),
``first`` (the slowest worker's first task: it loads the compiled step, the others' do not) and
``idle`` (workers x tasks - compute: the scheduler, the transfers, the load imbalance at the end),
the workers' CPU time (the busiest one's: the wall time on cores of their own) and the data
simulation (each worker simulates the data sets its batches need; the serial run once).
Not a test: timings depend on the machine and its load (2 shared cores here).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sins_ukf_core.cluster import dask_client
from sins_ukf_core.study.config import StudyConfig, default_config_path
from sins_ukf_core.study.distributed import run_batches
from sins_ukf_core.study.runner import Study


def _cluster(config: StudyConfig, names: list[str], workers: int) -> str:
    from distributed import get_task_stream

    tic = time.perf_counter()
    with dask_client(workers=workers) as client:
        client.wait_for_workers(workers)
        started = time.perf_counter()
        study = Study(config, progress=False)
        with get_task_stream(client) as stream:
            batches = run_batches(study, names, client)
        tasks = time.perf_counter() - started
        cpus = list(client.run(_process_cpu_s).values())
    computes = [(t["worker"], s["stop"] - s["start"], s["start"])
                for t in stream.data for s in t["startstops"] if s["action"] == "compute"]
    compute = sum(c for _, c, _ in computes)
    first = max(min(((start, c) for w, c, start in computes if w == worker))[1]
                for worker in {w for w, _, _ in computes})
    return (f"{workers} worker(s): start {started - tic:.1f} s, {batches} tasks {tasks:.1f} s, compute "
            f"{compute:.1f} s (largest {max(c for _, c, _ in computes):.1f} s, first {first:.1f} s), "
            f"idle {workers * tasks - compute:.1f} worker-s; workers' CPU {sum(cpus):.1f} s (the busiest "
            f"{max(cpus):.1f} s), simulation "
            f"{_simulation_s(study):.1f} s")


def _process_cpu_s() -> float:
    """A worker process's CPU time so far (its imports, the compiled step's load, Dask's threads)."""
    return time.process_time()


def _simulation_s(study: Study) -> float:
    """The batches' data simulation, s (a batch that found its data in its process's cache: 0)."""
    return sum(result.data_wall_s for result in study.results.values())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiments", default="E1,E2,E3,E5,E6")
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--workers", default="1,2")
    args = parser.parse_args()
    config = StudyConfig.from_yaml(default_config_path()).replace(runs=args.runs, duration_s=args.duration)
    names = args.experiments.split(",")
    load = os.getloadavg()[0]
    tic, cpu = time.perf_counter(), time.process_time()
    study = Study(config, progress=False)
    study.run(names)
    print(f"serial: {time.perf_counter() - tic:.1f} s wall, {time.process_time() - cpu:.1f} s CPU, "
          f"simulation "
          f"{_simulation_s(study):.1f} s (load {load:.1f} -> {os.getloadavg()[0]:.1f})", flush=True)
    for workers in (int(n) for n in args.workers.split(",")):
        load = os.getloadavg()[0]
        line = _cluster(config, names, workers)
        print(f"{line} (load {load:.1f} -> {os.getloadavg()[0]:.1f})", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
