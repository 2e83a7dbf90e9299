"""``sins-ukf-fleet``: many bags through the estimator, each as ``process_bag`` would process it
alone, as tasks on Dask distributed (docs/fleet.md).

::

    sins-ukf-fleet INPUTS... --params P --output DIR [--scheduler tcp://HOST:8786] [--workers N]
                   [--imu-topic T] [--fix-topic T] [--gnss-velocity-topic T] [--wheel-topic T]
                   [--truth-topic T [--truth-local-frame FRAME]] [--reorder-window S]
                   [--start-offset S] [--playback-duration D]
                   [--storage sqlite3|mcap] [--csv] [--tum] [--bag-timeout S] [--quiet]

``INPUTS``: bags (a ``.bag``, ``.mcap`` or ``.db3`` file, a ROS 2 bag folder), folders of bags
(searched below), globs (quoted). By default an embedded ``LocalCluster`` of ``--workers`` worker
processes (default one per core), one thread each; ``--scheduler`` runs the tasks on an existing
cluster, unchanged (its workers must see the same paths). Per bag and in the table, what
:mod:`sins_ukf_ros.bags.fleet` describes: ``DIR/<name>/bag`` and (``--csv``, ``--tum``) its CSV
and TUM files, byte for byte what ``process_bag`` writes for it; ``DIR/manifest.json`` (a re-run
skips the bags it records unchanged); ``DIR/fleet.csv``, one row per bag.

A bad bag fails alone: its error on stderr (``sins-ukf-fleet: error: NAME (INPUT): ...``) and in
its row, the others go on; so does one still running after ``--bag-timeout`` seconds (its worker
restarted), and a worker lost mid-bag loses nothing (the scheduler runs its bag again;
:func:`run`). Exit code 0 when every bag was processed or skipped, 1 when one failed or on a bad
input or option (no bag found, an unreadable parameter file: before any task), 130 /
143 interrupted / terminated (the bags finished by then stay in the manifest).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from sins_ukf_core.cluster import dask_client
from sins_ukf_core.parameters import ConfigError
from sins_ukf_ros import inputs
from sins_ukf_ros.bags.cli import OneLineParser, reporting_failure
from sins_ukf_ros.bags.fleet import (
    MANIFEST,
    TABLE,
    BagJob,
    BagResult,
    Manifest,
    bag_name,
    expand_inputs,
    run_bag,
    write_table,
)
from sins_ukf_ros.bags.io import STORAGES, BagError
from sins_ukf_ros.bags.setup import load_node_setup
from sins_ukf_ros.bags.window import add_window_arguments, window_from_arguments

PROG = "sins-ukf-fleet"


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog=PROG, description="Process many bags as process_bag would each alone, as "
                           "tasks on Dask distributed; a manifest makes a re-run skip the finished ones.")
    parser.add_argument("inputs", nargs="+", metavar="INPUT", help="bag, folder of bags, or (quoted) glob")
    parser.add_argument("--params", required=True, help="the estimator node's parameter file")
    parser.add_argument("--output", "-o", required=True, help="output folder (created; reused by a re-run)")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://HOST:8786")
    parser.add_argument("--workers", type=_positive,
                        help="embedded cluster's worker processes (default: one per core)")
    parser.add_argument("--imu-topic", default="/imu/data", help="sensor_msgs/Imu topic (default /imu/data)")
    for kind in inputs.kinds().values():
        if kind.flag is not None:
            parser.add_argument(kind.flag, dest=f"topic_of_{kind.name}", metavar="TOPIC",
                                help=f"as process_bag {kind.flag}")
    parser.add_argument("--truth-topic", help="as process_bag --truth-topic")
    parser.add_argument("--truth-local-frame", metavar="FRAME", help="as process_bag --truth-local-frame")
    parser.add_argument("--reorder-window", type=float, metavar="S", help="as process_bag --reorder-window")
    add_window_arguments(parser)  # process_bag's own, applied to each bag
    parser.add_argument("--storage", choices=STORAGES, help="output storage (default: each input's)")
    parser.add_argument("--csv", action="store_true", help="also DIR/<name>/<name>.csv per bag")
    parser.add_argument("--tum", action="store_true", help="also DIR/<name>/<name>.tum (and _truth) per bag")
    parser.add_argument("--bag-timeout", type=_seconds, metavar="S",
                        help="a bag still running S s after it started fails as timed out (default: none)")
    parser.add_argument("--quiet", "-q", action="store_true", help="no progress bar, no summary line")
    return parser


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number of worker processes, at least 1")
    return value


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not value > 0.0 or not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a time in seconds, more than 0")
    return value


def jobs(args: argparse.Namespace, manifest: Manifest) -> list[BagJob]:
    """One job per bag the inputs name; :class:`BagError` for two bags of one name, or for a
    playback window no bag could have (:meth:`PlaybackWindow.check`; an offset past a bag's end
    fails that bag alone)."""
    topics = {kind: topic for kind in inputs.kinds() if (topic := getattr(args, f"topic_of_{kind}", None))}
    options = {"imu_topic": args.imu_topic, "storage": args.storage, "truth_topic": args.truth_topic,
               "truth_local_frame": args.truth_local_frame, "reorder_window_s": args.reorder_window,
               "topics": topics}
    out, params = str(Path(args.output).resolve()), str(Path(args.params).resolve())
    window = window_from_arguments(args)
    if window is not None:
        window.check()
    named: dict[str, Path] = {}
    for bag in expand_inputs(args.inputs):
        name = bag_name(bag)
        if name in named:
            raise BagError(f"{bag} and {named[name]}: two bags named {name!r} would share "
                           f"{args.output}/{name}")
        named[name] = bag
    return [BagJob(name, str(bag), params, out, options, args.csv, args.tum, manifest.recorded(name), window)
            for name, bag in named.items()]


def run(client: Any, todo: Sequence[BagJob], manifest: Manifest, quiet: bool,
        bag_timeout_s: float | None = None) -> list[BagResult]:
    """Every job as a task; each finished bag into the manifest as it comes; a task that raised (a
    bug, or ``KilledWorker``: its bag was running on more workers that died than
    ``distributed.scheduler.allowed-failures``, 3 by default) a failed result with its error.
    A worker that dies mid-bag is the scheduler's to handle: it runs the bag again on another
    worker, and any finished result the dead worker held is computed again, so nothing is lost;
    the workers lost (those there at the start and not at the end) are said on stderr. A bag
    still executing ``bag_timeout_s`` after it started (:func:`_finished`) fails as timed out.
    Results in the jobs' order."""
    from tqdm import tqdm

    # pure=False: a key of its own per submission, never another client's result for the same bag.
    futures = {client.submit(run_bag, job, pure=False): job for job in todo}
    workers, restarted = set(client.scheduler_info()["workers"]), set()
    done: dict[str, BagResult] = {}
    with tqdm(total=len(todo), unit="bag", desc=PROG, file=sys.stderr, disable=quiet) as bar:
        for job, result in _finished(client, futures, bag_timeout_s, restarted):
            if result.status == "processed":
                manifest.record(result)
            done[job.name] = result
            bar.update(1)
    lost = workers - restarted - set(client.scheduler_info()["workers"])
    if lost:
        print(f"{PROG}: {len(lost)} of {len(workers)} workers lost during the run (the scheduler ran their "
              f"bags again on the others): {', '.join(sorted(lost))}", file=sys.stderr)
    return [done[job.name] for job in todo]


POLL_S = 1.0
"""With ``--bag-timeout``: how often the client asks the workers which bags they are executing."""


def _finished(client: Any, futures: dict[Any, BagJob], timeout_s: float | None,
              restarted: set[str]) -> Iterator[tuple[BagJob, BagResult]]:
    """Each job with its result as its task ends. With ``timeout_s``: a bag a worker has been
    executing for longer (measured from when the client first saw it executing, every
    :data:`POLL_S`; a bag queued behind another is not counted) fails as timed out, its task is
    cancelled and its worker restarted by its nanny (a thread stuck in a read cannot be stopped
    otherwise; its address into ``restarted``), which sends the bags queued on it to the others."""
    from distributed import wait

    pending, started = set(futures), {}
    while pending:
        try:
            ended, pending = wait(pending, POLL_S if timeout_s else None, return_when="FIRST_COMPLETED")
        except TimeoutError:
            ended = set()
        for future in ended:
            yield futures[future], _result(future, futures[future])
        if not timeout_s or not pending:
            continue
        now = time.monotonic()
        executing = {key: worker for worker, keys in client.run(_executing).items() for key in keys}
        for future in [f for f in pending if f.key in executing]:
            if now - started.setdefault(future.key, now) > timeout_s:
                pending.discard(future)
                future.cancel()
                client.restart_workers([executing[future.key]], raise_for_error=False)
                restarted.add(executing[future.key])
                job = futures[future]
                yield job, BagResult(job.name, job.input, "failed", error=f"timed out: still running after "
                                     f"{timeout_s:g} s (--bag-timeout); its worker restarted")


def _executing(dask_worker: Any) -> list[str]:
    """The keys of the tasks a worker is executing (run there by ``client.run``)."""
    return [task.key for task in dask_worker.state.executing]


def _result(future: Any, job: BagJob) -> BagResult:
    try:
        return future.result()
    except Exception as error:  # any task failure is that bag's, reported
        return BagResult(job.name, job.input, "failed", error=f"{type(error).__name__}: {error}")


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point; returns the exit code."""
    args = build_parser().parse_args(argv)
    results: list[BagResult] = []
    kept = f"the bags finished are in {Path(args.output) / MANIFEST}; a re-run skips them"
    with reporting_failure(PROG, (BagError, ConfigError), one_line=True, kept=kept) as failure:
        load_node_setup(args.params)  # a bad parameter file fails here, not once per bag
        out = Path(args.output)
        manifest = Manifest(out)
        todo = jobs(args, manifest)  # every input found before DIR is made
        out.mkdir(parents=True, exist_ok=True)
        with dask_client(args.scheduler, args.workers) as client:
            results = run(client, todo, manifest, args.quiet, args.bag_timeout)
        write_table(out / TABLE, results, manifest)
    if failure.exit_code:
        return failure.exit_code
    for result in results:
        if result.status == "failed":
            print(f"{PROG}: error: {result.name} ({result.input}): {result.error}", file=sys.stderr)
    counts = {status: sum(r.status == status for r in results)
              for status in ("processed", "skipped", "failed")}
    if not args.quiet:
        print(f"{PROG}: {len(results)} bags: " + ", ".join(f"{n} {s}" for s, n in counts.items())
              + f"; table {out / TABLE}")
    return 1 if counts["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
