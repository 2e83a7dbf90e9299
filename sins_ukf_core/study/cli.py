"""The command line ``sins-ukf-study`` (also ``python -m sins_ukf_core.study``): options over the
YAML, then run the experiments and write the report (see ``docs/study.md``).
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from ..parameters import ConfigError
from .config import StudyConfig, StudyConfigError, default_config_path
from .report import Reporter
from .runner import Study

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sins-ukf-study", description=(
        "Reproduce the paper's Monte Carlo study (E1-E5) and compare the formulations (E6): CSVs, "
        "figures and report.md in --out."))
    parser.add_argument("--config", type=Path, default=None,
                        help="study YAML (default: params/study_paper.yaml)")
    parser.add_argument("--experiments", default=None,
                        help="comma-separated experiment names (default: all in the YAML, in its order)")
    parser.add_argument("--runs", type=int, default=None, help="Monte Carlo runs (YAML: study.runs)")
    parser.add_argument("--duration", type=float, default=None, help="run length, s (YAML: study.duration_s)")
    parser.add_argument("--seed", type=int, default=None, help="seed (YAML: study.seed)")
    parser.add_argument("--out", type=Path, default=Path("out/study"),
                        help="output folder (default out/study)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--list", action="store_true", help="list the experiments and exit")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run the Monte Carlo batches as tasks on this Dask scheduler (tcp://HOST:8786)")
    parser.add_argument("--workers", type=int, metavar="N",
                        help="run them on an embedded Dask cluster of N worker processes (docs/fleet.md)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``sins-ukf-study``; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    try:
        config = StudyConfig.from_yaml(args.config or default_config_path())
        changes = {k: v for k, v in (("runs", args.runs), ("duration_s", args.duration), ("seed", args.seed))
                   if v is not None}
        config = config.replace(**changes) if changes else config
        if args.list:
            for name, exp in config.experiments.items():
                print(f"{name}: {exp.get('description', '')}")
            return 0
        names = ([n.strip() for n in args.experiments.split(",") if n.strip()] if args.experiments
                 else list(config.experiments))
        unknown = [n for n in names if n not in config.experiments]
        if unknown:
            raise StudyConfigError(f"unknown experiment(s) {', '.join(unknown)} "
                                   f"(known: {', '.join(config.experiments)})")
    except StudyConfigError as error:
        print(f"sins-ukf-study: {error}", file=sys.stderr)
        return 2
    tic = time.perf_counter()
    study = Study(config, progress=not args.no_progress)
    if args.scheduler is not None or args.workers is not None:
        try:
            _run_on_cluster(study, names, args.scheduler, args.workers)
        except ConfigError as error:  # the scheduler's address, or nothing answering there
            print(f"sins-ukf-study: {error}", file=sys.stderr)
            return 2
    results = study.run(names)
    wall = time.perf_counter() - tic
    command = shlex.join(["sins-ukf-study", *argv])
    text = Reporter(study, results, args.out, command, wall).write()
    print(text)
    print(f"wrote {args.out}/report.md ({wall:.1f} s)")
    return 0


def _run_on_cluster(study: Study, names: Sequence[str], scheduler: str | None, workers: int | None) -> None:
    """Every batch of ``names`` as a task on Dask (:mod:`.distributed`), imported only here: a
    serial study does not import Dask."""
    from ..cluster import dask_client
    from .distributed import run_batches

    with dask_client(scheduler, workers) as client:
        run_batches(study, names, client)
