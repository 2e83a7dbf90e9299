"""Where the IMU-to-odometry tail comes from (not a test): the estimator node's own timeline and the
host's stalls, recorded beside ``bench/bench_ros_nodes.py --probe DIR`` and correlated with its slow
messages (docs/performance.md, "What the tail is made of").

Three roles, all started by the benchmark:

- ``node DIR --ros-args ...``: the estimator node as ``ros2 run`` starts it (its ``main``), with
  recording wrappers around its IMU path, none of which changes what it does: for each Imu message
  its stamp, its reception stamp in the node's middleware (``received_timestamp``, ns of the system
  clock), the instant the IMU thread took it, its batch's entry (before the runner lock), the
  instant its odometry's publish call returned, the batch's end, the catch-up's duration (a late
  fix's re-run after the odometry), and the IMU thread's page faults and involuntary context
  switches over the batch (``getrusage(RUSAGE_THREAD)``); the executor thread's work under the lock
  (aiding messages, diagnostics, console); every garbage collection (``gc.callbacks``). Saved to
  ``DIR/node.npz`` at exit.
- ``stalls DIR``: one thread per CPU, pinned there, at ``SCHED_FIFO`` 60 (above the node's 50, so
  the node does not delay it: what it sees is the host's), each sleeping 1 ms in a loop and
  recording every wake-up more than 0.3 ms late (when, how late); and each CPU's steal time
  (``/proc/stat``) once a second. Saved to ``DIR/stalls.npz`` at SIGTERM.
- :func:`analyse` (called by the benchmark after the node exits): per rate, the end-to-end p50 /
  p99 and its parts, and each message over ``SLOW_MS`` put to the first cause found in its window
  (publication to odometry): a host stall, a collection in the node, the executor thread's work,
  a catch-up before it, a page fault, a preemption (an involuntary context switch of the IMU thread
  in its batch: the stall recorder's own wake-ups count there too), else the node's own.
"""

from __future__ import annotations

import argparse
import gc
import os
import resource
import signal
import sys
import threading
import time
import typing
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

ROWS = 400_000
"""Preallocated rows of each record (a stream's worth at 2 kHz for a few minutes): nothing is
allocated per message, so the recording adds no collection."""
SLOW_MS = 2.0
"""A message slower than this (end to end) is put to a cause."""
STALL_PRIORITY = 60
LATE_NS = 300_000
WORK = ("other input", "fix", "wheel_odometry", "diagnostics", "console", "reset")
"""The kinds of the executor thread's work under the runner lock (``work`` rows), by index."""


class Timeline:
    """The node's records, preallocated ``int64`` rows with a fill count each."""

    COLUMNS: typing.ClassVar = {"take": 4, "publish": 3, "batch": 9, "work": 3, "gc": 3}
    """take: stamp_ns, received_ns, taken_ns, batch; publish: stamp_ns, published_ns, batch;
    batch: entry_ns, locked_ns, end_ns, messages, catch_up_ns, minflt, majflt, nivcsw, nvcsw;
    work (the executor's, under the lock): start_ns, end_ns, kind; gc: ns, phase (0 start, 1 stop),
    generation."""

    def __init__(self) -> None:
        self.rows = {name: np.zeros((ROWS, width), dtype=np.int64) for name, width in self.COLUMNS.items()}
        self.count = dict.fromkeys(self.COLUMNS, 0)

    def add(self, name: str, *values: int) -> None:
        k = self.count[name]
        if k < ROWS:
            self.rows[name][k] = values
            self.count[name] = k + 1

    def save(self, path: Path) -> None:
        np.savez(path, **{name: rows[:self.count[name]] for name, rows in self.rows.items()})


def _stamp_ns(data: bytes) -> int:
    from sins_ukf_ros import cdr
    sec, nanosec = cdr.cdr_stamp(data)
    return sec * 1_000_000_000 + nanosec


class Instruments:
    """The recording wrappers around the estimator node's IMU path, its executor's work under the
    runner lock and the collector (see the module's docstring); :meth:`install` puts them in place
    before the node is made (its threads and timers bind the methods then)."""

    def __init__(self, timeline: Timeline) -> None:
        self.timeline = timeline
        self.batch = 0
        """The number of the IMU batch in progress (its row in ``batch``)."""
        self.locked_ns = self.catch_up_ns = 0

    def install(self) -> None:
        from sins_ukf_ros import console, diagnostics, estimator_node, subscription_thread
        from sins_ukf_ros.runner import EstimatorRunner
        node, wrap = estimator_node.EstimatorNode, self._wrap
        subscription_thread.take_queued = self._take(subscription_thread.take_queued)
        wrap(node, "_process_imu_batch", self._on_batch)
        wrap(node, "_publish", self._on_publish)
        wrap(EstimatorRunner, "process_serialized_batch", self._on_serialized)
        wrap(EstimatorRunner, "catch_up", self._on_catch_up)
        # What the executor's thread does under the runner lock, each timed inside it.
        wrap(EstimatorRunner, "process_input", self._timed(lambda args: WORK.index(args[0])
                                                            if args[0] in WORK else 0))
        wrap(EstimatorRunner, "reset", self._timed(lambda args: WORK.index("reset")))
        wrap(diagnostics.DiagnosticsReport, "report", self._timed(lambda args: WORK.index("diagnostics")))
        wrap(console.ConsoleWatch, "check", self._timed(lambda args: WORK.index("console")))
        gc.callbacks.append(lambda phase, info: self.timeline.add("gc", time.time_ns(), phase == "stop",
                                                                  info["generation"]))

    @staticmethod
    def _wrap(cls: type, name: str, wrapper) -> None:
        method = getattr(cls, name)
        setattr(cls, name, lambda obj, *args: wrapper(method, obj, *args))

    def _take(self, take_queued):
        def take(subscription, limit, with_info=False):
            for data, info in take_queued(subscription, limit, True):
                self.timeline.add("take", _stamp_ns(data), info.get("received_timestamp", 0), time.time_ns(),
                                  self.batch)
                yield (data, info) if with_info else data
        return take

    def _on_batch(self, method, node, messages):
        entry, before = time.time_ns(), resource.getrusage(resource.RUSAGE_THREAD)
        self.locked_ns = self.catch_up_ns = 0
        method(node, messages)
        after = resource.getrusage(resource.RUSAGE_THREAD)
        self.timeline.add("batch", entry, self.locked_ns, time.time_ns(), len(messages), self.catch_up_ns,
                          after.ru_minflt - before.ru_minflt, after.ru_majflt - before.ru_majflt,
                          after.ru_nivcsw - before.ru_nivcsw, after.ru_nvcsw - before.ru_nvcsw)
        self.batch += 1

    def _on_serialized(self, method, runner, *args):
        self.locked_ns = time.time_ns()  # inside the lock: the batch's wait for it ends here
        return method(runner, *args)

    def _on_publish(self, method, node, result):
        method(node, result)
        if result.output is not None:
            stamp_ns = result.output.stamp_sec * 1_000_000_000 + result.output.stamp_nanosec
            self.timeline.add("publish", stamp_ns, time.time_ns(), self.batch)

    def _on_catch_up(self, method, runner, messages, counted=None):
        start = time.perf_counter_ns()
        steps = method(runner, messages, counted)
        self.catch_up_ns = time.perf_counter_ns() - start
        return steps

    def _timed(self, kind):
        def timed(method, obj, *args):
            start = time.time_ns()
            result = method(obj, *args)
            self.timeline.add("work", start, time.time_ns(), kind(args))
            return result
        return timed


def run_node(out: Path, ros_args: list[str]) -> None:
    """The estimator's ``main`` with the recording wrappers; the timeline saved at exit."""
    from sins_ukf_ros import estimator_node, imu_gap
    timeline = Timeline()
    Instruments(timeline).install()
    if os.environ.get("SINS_UKF_PROBE_NO_GAP"):  # the A/B of docs/performance.md: work at any moment
        imu_gap.ImuGap.wait = lambda self: None
    try:
        estimator_node.main(["estimator", *ros_args])
    finally:
        timeline.save(out / "node.npz")


def _stall_thread(cpu: int, records: np.ndarray, count: list, stop: threading.Event) -> None:
    os.sched_setaffinity(0, {cpu})
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(STALL_PRIORITY))
    except OSError:
        records[0] = (-1, cpu, 0)  # refused: the recorder would measure the node too
    period = 1_000_000
    while not stop.is_set():
        due = time.monotonic_ns() + period
        time.sleep(period / 1e9)
        late = time.monotonic_ns() - due
        if late > LATE_NS and count[0] < ROWS:
            records[count[0]] = (time.time_ns(), cpu, late)
            count[0] += 1


def run_stalls(out: Path) -> None:
    """The host-stall recorder (see the module's docstring), until SIGTERM."""
    gc.disable()
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    cpus = sorted(os.sched_getaffinity(0))
    records = {cpu: np.zeros((ROWS, 3), dtype=np.int64) for cpu in cpus}
    counts = {cpu: [0] for cpu in cpus}
    threads = [threading.Thread(target=_stall_thread, args=(cpu, records[cpu], counts[cpu], stop),
                                daemon=True) for cpu in cpus]
    for thread in threads:
        thread.start()
    steal = []
    while not stop.wait(1.0):
        with open("/proc/stat") as stat:
            lines = [line.split() for line in stat if line.startswith("cpu") and line[3] != " "]
        steal.append([time.time_ns(), *(int(fields[8]) for fields in lines)])
    for thread in threads:
        thread.join(1.0)
    np.savez(out / "stalls.npz", stalls=np.concatenate([records[c][:counts[c][0]] for c in cpus]),
             steal=np.array(steal, dtype=np.int64))


def _overlaps(starts: np.ndarray, ends: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """For each window [lo, hi]: whether any interval [starts, ends] meets it."""
    if len(starts) == 0:
        return np.zeros(len(lo), dtype=bool)
    order = np.argsort(starts)
    starts, ends = starts[order], np.maximum.accumulate(ends[order])
    k = np.searchsorted(starts, hi, side="right") - 1
    return (k >= 0) & (ends[np.maximum(k, 0)] >= lo)


def _gc_intervals(gcs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    starts = gcs[gcs[:, 1] == 0]
    stops = gcs[gcs[:, 1] == 1]
    n = min(len(starts), len(stops))
    return starts[:n, 0], stops[:n, 0], starts[:n, 2]


def analyse(directory: Path) -> list[dict]:
    """Per rate (``DIR/rate_*.npz``, saved by the benchmark: stamps, sent_ns, arrival_ns), the
    latency and its parts (ms), and the slow messages' causes; printed and returned."""
    node, host = np.load(directory / "node.npz"), np.load(directory / "stalls.npz")
    take = {int(row[0]): row for row in node["take"]}
    published = {int(row[0]): int(row[1]) for row in node["publish"]}
    batches = node["batch"]
    gc_start, gc_stop, gc_gen = _gc_intervals(node["gc"])
    stalls = host["stalls"][host["stalls"][:, 0] > 0]
    rows = []
    for path in sorted(directory.glob("rate_*.npz")):
        rate = np.load(path)
        keep = [i for i, s in enumerate(rate["stamp_ns"].tolist()) if s in take and s in published]
        stamp = rate["stamp_ns"][keep]
        sent, arrival = rate["sent_ns"][keep], rate["arrival_ns"][keep]
        taken = np.array([take[s] for s in stamp.tolist()])
        pub = np.array([published[s] for s in stamp.tolist()])
        batch = batches[taken[:, 3]]
        rows.append(_rate_row(path.stem, sent, arrival, taken, pub, (batch, batches),
                              (gc_start, gc_stop, gc_gen), node["work"], stalls))
    for row in rows:
        print(_format_row(row))
    return rows


def _rate_row(name, sent, arrival, taken, pub, batches, gcs, work, stalls) -> dict:
    """One rate's figures (ms) and its slow messages' causes, in this order of precedence
    (``batches``: each message's batch row, and all of them)."""
    batch, every = batches
    e2e, node_ms = (arrival - sent) / 1e6, (pub - taken[:, 2]) / 1e6
    slow = e2e > SLOW_MS
    lo, hi = sent[slow], pub[slow]
    gc_start, gc_stop, gc_gen = gcs
    causes = {
        "host stall": _overlaps(stalls[:, 0] - stalls[:, 2], stalls[:, 0], lo, hi),
        "gc gen 2": _overlaps(gc_start[gc_gen == 2], gc_stop[gc_gen == 2], lo, hi),
        "gc gen 0/1": _overlaps(gc_start[gc_gen < 2], gc_stop[gc_gen < 2], lo, hi),
        "executor work": _overlaps(work[:, 0], work[:, 1], lo, hi),
        "catch-up": _overlaps(every[:, 2] - every[:, 4], every[:, 2], lo, hi),
        "page fault": (batch[slow, 5] + batch[slow, 6]) > 0,
        "preempted": batch[slow, 7] > 0,
    }
    first = np.full(slow.sum(), "node's own", dtype=object)
    for cause in reversed(list(causes)):
        first[causes[cause]] = cause
    return {"name": name, "messages": len(e2e), "slow": int(slow.sum()),
            "p50": float(np.percentile(e2e, 50)), "p99": float(np.percentile(e2e, 99)),
            "max": float(e2e.max()),
            "wait p99": float(np.percentile((taken[:, 2] - sent) / 1e6, 99)),
            "node p50": float(np.percentile(node_ms, 50)), "node p99": float(np.percentile(node_ms, 99)),
            "out p99": float(np.percentile((arrival - pub) / 1e6, 99)),
            "in p99": float(np.percentile((taken[:, 1] - sent) / 1e6, 99)),
            "causes": {cause: int((first == cause).sum()) for cause in [*causes, "node's own"]},
            "p99 unstalled": float(np.percentile(e2e[~_overlaps(stalls[:, 0] - stalls[:, 2], stalls[:, 0],
                                                                sent, pub)], 99)),
            "host": _host(stalls, sent[0], sent[-1]),
            "worst": _worst(e2e, sent, arrival, stalls)}


def _host(stalls, start_ns, end_ns) -> str:
    """The host stalls within a stream (either CPU): how many over 1 and 5 ms, the longest."""
    inside = stalls[(stalls[:, 0] >= start_ns) & (stalls[:, 0] <= end_ns), 2] / 1e6
    return (f"{(inside > 1).sum()} over 1 ms, {(inside > 5).sum()} over 5 ms, longest "
            f"{inside.max() if len(inside) else 0:.1f} ms")


def _worst(e2e, sent, arrival, stalls) -> str:
    """The slowest message and the longest host stall inside its window."""
    i = int(np.argmax(e2e))
    inside = stalls[(stalls[:, 0] >= sent[i]) & (stalls[:, 0] - stalls[:, 2] <= arrival[i])]
    longest = inside[np.argmax(inside[:, 2])] if len(inside) else None
    stall = "none" if longest is None else f"{longest[2] / 1e6:.1f} ms on cpu {longest[1]}"
    return f"{e2e[i]:.1f} ms at {sent[i] / 1e9:.3f} s, longest host stall inside: {stall}"


def _format_row(row: dict) -> str:
    causes = ", ".join(f"{cause} {n}" for cause, n in row["causes"].items() if n)
    return (f"{row['name']}: {row['messages']} msgs; e2e p50 {row['p50']:.2f} p99 {row['p99']:.2f} max "
            f"{row['max']:.1f} ms; publication to node's take p99 {row['wait p99']:.2f} (to its middleware "
            f"{row['in p99']:.2f}); node take to odometry p50 {row['node p50']:.2f} p99 "
            f"{row['node p99']:.2f}; "
            f"odometry to receiver p99 {row['out p99']:.2f}\n    over {SLOW_MS:g} ms: {row['slow']} "
            f"({causes}); worst {row['worst']}\n    e2e p99 of the messages no host stall met "
            f"{row['p99 unstalled']:.2f} ms; host stalls: {row['host']}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("role", choices=("node", "stalls", "analyse"),
                        help="node, stalls: the recorders bench_ros_nodes.py --probe starts; analyse: the "
                             "figures of a probe's recordings again")
    parser.add_argument("directory", type=Path, help="the recordings' folder (a states_N of --probe DIR)")
    parser.add_argument("ros_args", nargs=argparse.REMAINDER, help="node: the estimator's --ros-args ...")
    args = parser.parse_args()
    if args.role == "node":
        run_node(args.directory, args.ros_args)
    elif args.role == "stalls":
        run_stalls(args.directory)
    else:
        analyse(args.directory)


if __name__ == "__main__":
    main()
