"""``process_bag --smooth``: the forward-backward smoother's outputs (:mod:`sins_ukf_core.smoother`).

The forward pass runs in this process (not the pipelined worker: the smoother's store is the
estimator's), through a :class:`~sins_ukf_core.smoother.SmoothingEstimator` in place of the
runner's estimator; its outputs are the ones ``process_bag`` writes without ``--smooth``, bit for
bit. After the last message the backward pass gives the smoothed state at every IMU reading; at
each reading whose forward odometry was published it is written as ``/odometry/smoothed``
(nav_msgs/Odometry, the same frames, stamp and receive time as that ``/odometry/filtered`` message,
its covariances the smoothed ones), compared with the truth as the forward one is, and into the
smoothed TUM file (``--tum F``: ``F``'s stem with ``_smoothed``) and the plots.
"""

from __future__ import annotations

import contextlib
import math
from array import array
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from sins_ukf_core.smoother import Smoothed, SmoothingEstimator
from sins_ukf_ros import cdr
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.bags.outputs import OutputRows, RowOutput, compared, prepare
from sins_ukf_ros.bags.report import Rows, SeriesRecorder, error_statistics
from sins_ukf_ros.bags.truth import TruthTopic, error_fields
from sins_ukf_ros.odometry_table import odometry_table
from sins_ukf_ros.runner import EstimatorRunner

SMOOTHED_TOPIC = "/odometry/smoothed"


def deferring_runner(config: Any, options: Any, smooth: bool) -> EstimatorRunner:
    """The runner ``process_bag`` steps with (outputs deferred); with ``smooth`` its estimator a
    :class:`SmoothingEstimator` (either formulation)."""
    if not smooth:
        return EstimatorRunner(config, options, defer_output=True)
    runner = EstimatorRunner(config, options, defer_output=True)
    runner.estimator = SmoothingEstimator(config, calibration=runner.estimator.input_calibration)
    return runner


@contextlib.contextmanager
def store_removed(runner: EstimatorRunner) -> Iterator[None]:
    """The smoother's transition store (chunks on disk, in its own temporary folder) removed when the
    run ends, finished or not: only a finished run's backward pass removed it, and Ctrl-C, SIGTERM
    or a bag found corrupt part-way left 4-81 MB in /tmp a run (an hour would leave gigabytes)."""
    try:
        yield
    finally:
        store = getattr(runner.estimator, "store", None)
        if store is not None:
            store.close()


def smoothed_tum_path(tum: str | Path) -> Path:
    """``--tum FILE``: the smoothed trajectory's file, FILE's stem with ``_smoothed``."""
    path = Path(tum)
    return path.with_name(f"{path.stem}_smoothed{path.suffix}")


class SmoothedOutputs:
    """The smoothed odometry of one run: which forward outputs there were (:meth:`note`), then the
    backward pass written (:meth:`write`)."""

    def __init__(self, out: Any, topic_type: str, frames: tuple[str, str], truth: TruthTopic | None,
                 truth_max_gap_ns: int, series: bool) -> None:
        self._out, self._frames, self._truth, self._max_gap_ns = out, frames, truth, truth_max_gap_ns
        self._topic = out.add_topic(SMOOTHED_TOPIC, topic_type)
        self.series = SeriesRecorder(series)
        self._published: dict[float, tuple[int, int]] = {}
        self.written = self.non_finite = 0
        self.errors_m, self.sigmas_m, self.receive_ns = Rows(3), Rows(3), array("q")
        self.backward_s = 0.0

    def note(self, runner: Any, t_ns: int, stamp_ns: int) -> None:
        """A forward odometry published for the reading stamped ``stamp_ns`` (received ``t_ns``): its
        filter time, as the runner made it, keyed to both."""
        self._published[(stamp_ns - runner.epoch_ns) * 1e-9] = (t_ns, stamp_ns)

    def write(self, estimator: SmoothingEstimator, batch: int = 1024) -> None:
        """The backward pass, oldest state first, each published reading's into the bag (and the
        series, and the truth comparison); the odometry made ``batch`` states at a time as the
        runner's ``outputs_of`` makes it (one that fails the batch's checks through the checked path)."""
        import time

        started = time.perf_counter()
        kept: list[Smoothed] = []
        for s in estimator.smoothed_in_order():
            if s.t in self._published:
                kept.append(s)
            if len(kept) == batch:
                self._write_batch(estimator, kept)
                kept = []
        self._write_batch(estimator, kept)
        self.backward_s = time.perf_counter() - started
        estimator.store.close()

    def _write_batch(self, estimator: SmoothingEstimator, kept: list[Smoothed]) -> None:
        if not kept:
            return
        solution = estimator.solution_of(0.0, np.array([s.x for s in kept]), np.array([s.p for s in kept]))
        table, ok = odometry_table(solution)
        if ok.all():  # the forward outputs' way (bags.outputs), the same numbers
            self._write_rows(estimator, table, [self._published[s.t] for s in kept])
            return
        for s, fields in zip(kept, cv.odometry_fields_batch(solution), strict=True):
            if fields is None:
                try:
                    fields = cv.odometry_fields(estimator.solution_of(s.t, s.x, s.p), "enu")
                except ValueError:
                    self.non_finite += 1
                    continue
            self._write_one(estimator, *self._published[s.t], fields)

    def _write_rows(self, estimator: SmoothingEstimator, table: np.ndarray, published: list[tuple[int, int]]
                    ) -> None:
        """:meth:`_write_one` of each row of an odometry table, the readings' ``(receive time,
        stamp)`` (ns) ``published``, made as the forward outputs' chunks are
        (:mod:`sins_ukf_ros.bags.outputs`)."""
        receive, stamps = (list(column) for column in zip(*published, strict=True))
        rows = OutputRows.of(table, stamps, receive)
        prepared = prepare(rows, self._frames, self._truth, self._max_gap_ns, estimator)
        for i, (t_ns, stamp_ns) in enumerate(published):
            self._out.write_raw(self._topic, t_ns, prepared.odometry_cdr[i])
            self.written += 1
            truth_p, err, truth_q = compared(prepared, i)
            if err is not None:
                self.errors_m.append(err)
                self.sigmas_m.append(prepared.sigma[i])
                self.receive_ns.append(t_ns)
            if self.series.enabled:
                fields = RowOutput(rows, i).odometry
                self.series.add(stamp_ns, "smoothed", None, fields, prepared.sigma[i], truth_p, err, truth_q)

    def _write_one(self, estimator: SmoothingEstimator, t_ns: int, stamp_ns: int,
                   fields: cv.OdometryFields) -> None:
        sec, nsec = cv.nanoseconds_to_stamp(stamp_ns)
        self._out.write_raw(self._topic, t_ns, cdr.odometry_cdr(fields, sec, nsec, *self._frames))
        self.written += 1
        sigma = np.sqrt(np.diag(np.asarray(fields.pose_covariance).reshape(6, 6))[:3])
        sample = (None if self._truth is None else
                  self._truth.at(stamp_ns, self._max_gap_ns, estimator, np.array(fields.position)))
        err = None
        if sample is not None:
            err = np.array(error_fields(fields, sample).position)
            self.errors_m.append(err)
            self.sigmas_m.append(sigma)
            self.receive_ns.append(t_ns)
        truth_p, truth_q = (None, None) if sample is None else (sample[0], sample[1])
        self.series.add(stamp_ns, "smoothed", None, fields, sigma, truth_p, err, truth_q)

    def text(self, estimator: SmoothingEstimator, summary: Any) -> str:
        """The summary's lines: what was written, the store's size, the smoothed error and, per
        ``--drop`` window, the forward and smoothed horizontal errors at its middle and end (the last
        compared epoch at or before each, receive time from the bag's start as ``--drop``'s)."""
        store = estimator.store
        lines = [f"smoothed:   {SMOOTHED_TOPIC} {self.written} messages ({self.non_finite} not finite); "
                 f"{store.count} transitions of {store.bytes_per_transition / 1e3:.1f} kB "
                 f"({store.rewritten} rewritten by replays, {store.widened} predictions widened), "
                 f"{len(store.files)} chunks on disk; backward pass {self.backward_s:.2f} s\n"]
        if self.errors_m:
            e, sig = np.array(self.errors_m), np.array(self.sigmas_m)
            stats = error_statistics(e, sig)
            lines.append(f"smoothed error: horizontal RMSE {stats['horizontal_rmse_m']:.3f} m, 3D RMSE "
                         f"{stats['rmse_3d_m']:.3f} m, largest {stats['max_3d_m']:.3f} m; truth inside 3 "
                         f"sigma on every axis {stats['inside_3_sigma_percent']:.1f} % of epochs\n")
            both = {"forward": (summary.error_receive_ns, summary.errors_m, summary.sigmas_m),
                    "smoothed": (self.receive_ns, e, sig)}
            for topic, start, end in summary.drops:
                for label, when in (("middle", 0.5 * (start + end)), ("end", end)):
                    parts = [_at(name, when, start, summary.start_ns, *series)
                             for name, series in both.items()]
                    if all(parts):
                        lines.append(f"smoothed outage: {topic} {start:g}-{end:g} s, its {label}: "
                                     f"{'; '.join(parts)}\n")
        return "".join(lines)


def _at(name: str, when: float, start: float, start_ns: int, receive_ns: Any, errors: Any,
        sigmas: Any) -> str:
    """``name``'s horizontal error at its last compared epoch in ``[start, when]`` (s from the bag's
    start), or "" where there is none."""
    t = (np.array(receive_ns, dtype=np.int64) - start_ns) * 1e-9
    inside = np.nonzero((t >= start) & (t <= when))[0]
    if not len(inside):
        return ""
    k = int(inside[-1])
    e, sig = np.asarray(errors[k]), np.asarray(sigmas[k])
    return (f"{name} {math.hypot(e[0], e[1]):.3f} m at t = {t[k]:.2f} s (sigma E, N {sig[0]:.3f}, "
            f"{sig[1]:.3f} m)")
