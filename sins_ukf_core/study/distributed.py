"""The study's Monte Carlo batches, and E7's (:mod:`.aided`), as tasks on Dask distributed
(``sins-ukf-study --scheduler ADDR`` or ``--workers N``, ``python -m sins_ukf_core.study.aided
--scheduler ADDR`` or ``--workers N``): every batch the asked experiments run
(:meth:`Study.experiment_specs`), each once, submitted to the cluster through :func:`run_tasks`;
their results put into the study's cache, so that :meth:`Study.run` then only assembles them (and
computes E4's noise-free rows, which are not batches) and the report is made as in a serial run.

Why a batch is the task, not a run: a batch's per-epoch statistics are means over its runs; split
over tasks they would be summed in another order, and the figures would differ from the serial
run's in their last bits. A batch's result depends only on its spec and the config: run ``i``'s
data and start come from streams seeded by ``(seed, i, purpose)`` (:mod:`..sim.imu`,
:mod:`.initial`), not by the process or the order, so a worker computes what the serial run
computes, bit for bit.

Imported by the command lines only when asked for a cluster; the caller gives the client
(:func:`sins_ukf_core.cluster.dask_client`).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from tqdm import tqdm

from .config import BatchSpec, StudyConfig
from .runner import BatchResult, Study

__all__ = ["run_batches", "run_tasks", "worker_study"]


def run_tasks(client: Any, function: Callable[..., Any], arguments: Sequence[tuple[Any, ...]],
              progress: bool, desc: str) -> Iterator[tuple[int, Any]]:
    """``function(*arguments[i])`` for every ``i`` as a task on ``client``'s cluster; yields
    ``(i, result)`` as each finishes (a task's exception raised here). ``pure=False``: a key of
    its own per submission, never another client's result. A worker that dies mid-task is the
    scheduler's to handle: it runs the task again on another worker (up to
    ``distributed.scheduler.allowed-failures`` deaths, 3 by default, then ``KilledWorker``)."""
    from distributed import as_completed

    futures = {client.submit(function, *args, pure=False): i for i, args in enumerate(arguments)}
    with tqdm(total=len(futures), desc=desc, unit="task", disable=not progress, file=sys.stderr) as bar:
        for future in as_completed(futures):
            yield futures[future], future.result()
            bar.update(1)


def run_batches(study: Study, names: Sequence[str], client: Any) -> int:
    """Run every batch of the experiments ``names`` on ``client``'s cluster into ``study``'s cache;
    returns the number of batches."""
    specs = list({repr(spec): spec for name in names for spec in study.experiment_specs(name)}.values())
    for i, result in run_tasks(client, _batch, [(study.config, spec) for spec in specs], study.progress,
                               "batches"):
        study.results[repr(specs[i])] = result
    return len(specs)


_WORKER_STUDY: dict[str, Study] = {}
"""A worker's study (one at a time, by the config's repr): the batches it runs share its simulated
data as the serial run's share theirs (E2, E3 and E3_uncalibrated one data set)."""


def worker_study(config: StudyConfig) -> Study:
    """The worker process's :class:`Study` of ``config``, made at its first task."""
    key = repr(config)
    if key not in _WORKER_STUDY:
        _WORKER_STUDY.clear()
        _WORKER_STUDY[key] = Study(config, progress=False)
    return _WORKER_STUDY[key]


def _batch(config: StudyConfig, spec: BatchSpec) -> BatchResult:
    """One batch on a worker, as :meth:`Study.run_batch` runs it in the serial study."""
    return worker_study(config).run_batch(spec)
