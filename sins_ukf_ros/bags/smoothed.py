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

import math
from pathlib import Path
from typing import Any

import numpy as np

from sins_ukf_core.smoother import SmoothingEstimator
from sins_ukf_ros import cdr
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.bags.report import SeriesRecorder, error_statistics
from sins_ukf_ros.bags.truth import TruthTopic, error_fields

SMOOTHED_TOPIC = "/odometry/smoothed"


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
        self.errors_m: list[np.ndarray] = []
        self.sigmas_m: list[np.ndarray] = []
        self.receive_ns: list[int] = []
        self.backward_s = 0.0

    def note(self, runner: Any, t_ns: int, stamp_ns: int) -> None:
        """A forward odometry published for the reading stamped ``stamp_ns`` (received ``t_ns``): its
        filter time, as the runner made it, keyed to both."""
        self._published[(stamp_ns - runner.epoch_ns) * 1e-9] = (t_ns, stamp_ns)

    def write(self, estimator: SmoothingEstimator) -> None:
        """The backward pass, oldest state first, each published reading's into the bag (and the
        series, and the truth comparison)."""
        import time

        started = time.perf_counter()
        for s in estimator.smoothed_in_order():
            times = self._published.get(s.t)
            if times is None:
                continue
            try:
                fields = cv.odometry_fields(estimator.solution_of(s.t, s.x, s.p), "enu")
            except ValueError:
                self.non_finite += 1
                continue
            self._write_one(estimator, *times, fields)
        self.backward_s = time.perf_counter() - started
        estimator.store.close()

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
        self.series.add(stamp_ns, "smoothed", None, fields, sigma, None if sample is None else sample[0], err,
                        None if sample is None else sample[1])

    def text(self, estimator: SmoothingEstimator, drops: list[tuple[str, float, float]], start_ns: int) -> str:
        """The summary's lines: what was written, the store's size, the smoothed error and, per
        ``--drop`` window, its middle and end."""
        store = estimator.store
        per_step = 0 if not store.count else estimator.store.bytes_per_transition
        lines = [f"smoothed:   {SMOOTHED_TOPIC} {self.written} messages ({self.non_finite} not finite); "
                 f"{store.count} transitions of {per_step / 1e3:.1f} kB ({store.rewritten} rewritten by "
                 f"replays), {len(store.files)} chunks on disk; backward pass {self.backward_s:.2f} s\n"]
        if self.errors_m:
            e, sig = np.array(self.errors_m), np.array(self.sigmas_m)
            stats = error_statistics(e, sig)
            lines.append(f"smoothed error: horizontal RMSE {stats['horizontal_rmse_m']:.3f} m, 3D RMSE "
                         f"{stats['rmse_3d_m']:.3f} m, largest {stats['max_3d_m']:.3f} m; truth inside 3 sigma "
                         f"on every axis {stats['inside_3_sigma_percent']:.1f} % of epochs\n")
            t = (np.array(self.receive_ns, dtype=np.int64) - start_ns) * 1e-9
            for topic, start, end in drops:
                lines += [_at(topic, start, end, label, when, t, e, sig)
                          for label, when in (("middle", 0.5 * (start + end)), ("end", end))]
        return "".join(line for line in lines if line)


def _at(topic: str, start: float, end: float, label: str, when: float, t: np.ndarray, e: np.ndarray,
        sig: np.ndarray) -> str:
    """The smoothed horizontal error at the last compared epoch at or before ``when`` inside a window."""
    inside = np.nonzero((t >= start) & (t <= when))[0]
    if not len(inside):
        return ""
    k = int(inside[-1])
    return (f"smoothed outage: {topic} {start:g}-{end:g} s: at its {label} (t = {t[k]:.2f} s) horizontal "
            f"error {math.hypot(e[k, 0], e[k, 1]):.3f} m (sigma E, N {sig[k, 0]:.3f}, {sig[k, 1]:.3f} m)\n")
