"""Benchmark of the study runner: E1 (16 states, ideal) with 50 runs of 100 s at dt = 0.01 s.

Target (issue 3): at most 20 s wall for the experiment. Measures, per repeat, the whole E1 batch as
the study runs it (simulation + filter loop + per-epoch bookkeeping) and, from the same repeats,
the bare filter loop; prints medians and the bookkeeping overhead ratio measured in the same run.

    .venv/bin/python bench/bench_study.py [--repeats 3] [--runs 50] [--duration 100]

Not a test: timings depend on the machine and its load (2 shared cores here).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sins_ukf_core.study.config import StudyConfig, default_config_path
from sins_ukf_core.study.runner import Study

TARGET_S = 20.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--duration", type=float, default=100.0)
    parser.add_argument("--config", type=Path, default=default_config_path())
    args = parser.parse_args()
    config = StudyConfig.from_yaml(args.config).replace(runs=args.runs, duration_s=args.duration, dt_s=0.01)
    totals, loops, books, sims = [], [], [], []
    for repeat in range(args.repeats):
        study = Study(config, progress=False)
        tic = time.perf_counter()
        result = study.run(["E1"])["E1"]
        total = time.perf_counter() - tic
        totals.append(total)
        loops.append(result.step_wall_s)
        books.append(result.bookkeeping_wall_s)
        sims.append(result.data_wall_s)
        print(f"repeat {repeat + 1}: E1 total {total:.2f} s (simulation {result.data_wall_s:.2f} s, "
              f"filter loop {result.step_wall_s:.2f} s, bookkeeping {result.bookkeeping_wall_s:.2f} s, "
              f"median step "
              f"{1e3 * result.median_step_s:.3f} ms); final position RMSE {result.final('pos_rmse_m'):.4g} m",
              flush=True)
    median_total = statistics.median(totals)
    overhead = statistics.median(b / s for b, s in zip(books, loops, strict=True))
    print(f"E1, {args.runs} runs x {args.duration:g} s at dt = 0.01 s ({int(args.duration / 0.01)} steps), "
          f"{args.repeats} repeats: median total {median_total:.2f} s, median filter loop "
          f"{statistics.median(loops):.2f} s, median bookkeeping {statistics.median(books):.2f} s "
          f"(bookkeeping / filter loop {overhead:.3f}), "
          f"median simulation {statistics.median(sims):.2f} s; target <= {TARGET_S:g} s: "
          f"{'met' if median_total <= TARGET_S else 'NOT met'}")
    return 0 if median_total <= TARGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
