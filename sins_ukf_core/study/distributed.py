"""The study's Monte Carlo batches as tasks on Dask distributed (``sins-ukf-study --scheduler ADDR``
or ``--workers N``): every batch the asked experiments run (:meth:`Study.experiment_specs`), each
once, submitted to the cluster; their results put into the study's cache, so that
:meth:`Study.run` then only assembles them (and computes E4's noise-free rows, which are not
batches) and the report is made as in a serial run.

Why a batch is the task, not a run: a batch's per-epoch statistics are means over its runs; split
over tasks they would be summed in another order, and the figures would differ from the serial
run's in their last bits. A batch's result depends only on its spec and the config: run ``i``'s
data and start come from streams seeded by ``(seed, i, purpose)`` (:mod:`..sim.imu`,
:mod:`.initial`), not by the process or the order, so a worker computes what the serial run
computes, bit for bit.

Imported by the command line only when asked for a cluster; the caller gives the client
(:func:`sins_ukf_core.cluster.dask_client`).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from tqdm import tqdm

from .config import BatchSpec, StudyConfig
from .runner import BatchResult, Study

__all__ = ["run_batches"]


def run_batches(study: Study, names: Sequence[str], client: Any) -> int:
    """Run every batch of the experiments ``names`` on ``client``'s cluster into ``study``'s cache;
    returns the number of batches."""
    from distributed import as_completed

    specs = list({repr(spec): spec for name in names for spec in study.experiment_specs(name)}.values())
    futures = {client.submit(_batch, study.config, spec, pure=False): spec for spec in specs}
    bar = tqdm(total=len(specs), desc="batches", unit="batch", disable=not study.progress, file=sys.stderr)
    with bar:
        for future in as_completed(futures):
            study.results[repr(futures[future])] = future.result()
            bar.update(1)
    return len(specs)


_WORKER_STUDY: dict[str, Study] = {}
"""A worker's study (one at a time, by the config's repr): the batches it runs share its simulated
data as the serial run's share theirs (E2, E3 and E3_uncalibrated one data set)."""


def _batch(config: StudyConfig, spec: BatchSpec) -> BatchResult:
    """One batch on a worker, as :meth:`Study.run_batch` runs it in the serial study."""
    key = repr(config)
    if key not in _WORKER_STUDY:
        _WORKER_STUDY.clear()
        _WORKER_STUDY[key] = Study(config, progress=False)
    return _WORKER_STUDY[key].run_batch(spec)
