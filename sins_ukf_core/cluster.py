"""A Dask distributed client for the tools that spread work over processes (``sins-ukf-fleet``,
``sins-ukf-study --scheduler/--workers``): an existing cluster by its scheduler's address, or an
embedded :class:`distributed.LocalCluster` for the life of the ``with`` block.

``distributed`` is imported inside :func:`dask_client` only: a module that imports this one (the
study's command line) costs nothing when it runs serially, and nothing on the processing path
imports Dask (test_startup).

Why one worker *process* per core with one thread each: the work (a bag through the filter, a
Monte Carlo batch) is Python and numba code that holds the GIL between numpy calls; threads in
one process would take turns, processes run side by side. Each task is independent and
deterministic, so which worker runs it does not change its result.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from .parameters import ConfigError


def default_workers() -> int:
    """One worker per core this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """A ``distributed.Client``: on ``scheduler`` (``tcp://HOST:8786``, the cluster used unchanged:
    its workers, its threads), else on an embedded ``LocalCluster`` of ``workers`` processes
    (default :func:`default_workers`), one thread each, closed at the end of the block; its
    HTTP server (health checks, the dashboard when bokeh is installed) on a free port, not on
    8787, which another cluster on the machine may hold."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler)
        except (ValueError, OSError) as error:  # no port, an unknown scheme; nothing answering there
            raise ConfigError(f"--scheduler {scheduler}: {error}") from None
        with client:
            yield client
        return
    n = workers if workers is not None else default_workers()
    if n < 1:
        raise ValueError(f"--workers {n}: at least one worker")
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        yield client
