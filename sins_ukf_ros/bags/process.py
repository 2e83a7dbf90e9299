"""``process()``: the estimator over the IMU topic of a bag, offline, into a ROS 2 bag, a CSV and
plots (what they hold: :mod:`sins_ukf_ros.process_bag`, the command).

The order of the work, each step failing before anything is written where it can:

1. the options and the parameter file, before any bag is opened (a bad file fails fast);
2. the input's topics and the outputs' paths (:func:`_check_output_paths`);
3. the truth topic, read whole (:func:`~sins_ukf_ros.bags.truth.read_truth`);
4. the IMU readings stepped through the filter (:func:`~sins_ukf_ros.bags.pipeline.answers`), each
   answer written as it comes (:class:`_AnswerWriter`): the truth received up to then, the IMU
   message, the odometry, the error; counted in the :class:`~sins_ukf_ros.bags.report.Summary`;
5. the CSV and the plots, then the bag renamed into place last (:func:`_finish`): only a run that
   succeeded leaves outputs.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from sins_ukf_ros import cdr
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.bags.io import (
    IMU_TYPE,
    ODOMETRY_TYPE,
    ROS1,
    STORAGES,
    BagError,
    InputBag,
    OutputBag,
    TopicInfo,
    atomic_write_bytes,
    check_output_path,
    imu_ros2,
)
from sins_ukf_ros.bags.pipeline import Item, answers, readings, steps_for
from sins_ukf_ros.bags.plots import write_plots
from sins_ukf_ros.bags.report import SeriesRecorder, Summary
from sins_ukf_ros.bags.setup import NodeSetup, load_node_setup
from sins_ukf_ros.bags.truth import TruthTopic, copy_truth_message, error_fields, read_truth
from sins_ukf_ros.runner import EstimatorRunner, Output, ProcessResult

PROG = "process_bag"
"""The command's name: its error lines' prefix and the progress bar's label."""
ODOMETRY_TOPIC = "/odometry/filtered"
ERROR_TOPIC = "/odometry/error"


def process(input_path: str | Path, imu_topic: str, params: str | Path, output: str | Path,
            storage: str | None = None, truth_topic: str | None = None, csv: str | Path | None = None,
            plots: str | Path | None = None, overwrite: bool = False, quiet: bool = False,
            truth_max_gap_s: float = 0.5, pipelined: bool = True) -> Summary:
    """Process a bag (see :mod:`sins_ukf_ros.process_bag`); raises :class:`BagError` / ``ConfigError``.

    ``pipelined``: filter steps in a second process while this one reads and writes (for bags of
    at least ``PIPELINE_MIN_MESSAGES``); the output is the same either way."""
    started = time.perf_counter()
    output = Path(output)
    if storage is not None and storage not in STORAGES:
        raise BagError(f"--storage: unknown storage format {storage!r} (supported: {', '.join(STORAGES)})")
    setup = load_node_setup(params)  # before touching any bag: a bad file fails fast
    with InputBag(input_path) as bag:
        imu_info = bag.topic(imu_topic, (IMU_TYPE,))
        truth_info = bag.topic(truth_topic, (ODOMETRY_TYPE,)) if truth_topic is not None else None
        if storage is None:
            storage = "sqlite3" if bag.format == ROS1 else bag.format
        _check_output_paths(output, overwrite, csv, plots)
        summary = Summary(str(input_path), bag.format, str(output), storage, imu_info.name,
                          truth_topic=truth_info.name if truth_info else None)
        # Outputs are made here from the steps' snapshots, wherever the steps run.
        runner = EstimatorRunner(setup.config, setup.options, defer_output=True)
        series = SeriesRecorder(csv is not None or plots is not None)
        truth = read_truth(bag, truth_info, setup.world_frame) if truth_info is not None else None
        if truth is not None:
            summary.truth_messages = len(truth.messages)
        with OutputBag(output, storage, overwrite) as out:
            writer = _AnswerWriter(bag, out, imu_info, truth, setup, summary, series,
                                   round(truth_max_gap_s * 1e9))
            steps = steps_for(imu_info.count, setup, runner, pipelined)
            with _progress(imu_info.count, quiet) as bar, steps:
                for item, answer in answers(readings(bag, imu_info, setup), steps, runner):
                    writer.write(item, answer)
                    bar.update(1)
                totals = steps.totals()
            writer.copy_truth_until(math.inf)  # what was received after the last IMU message
            summary.count_totals(totals.rejected, totals.events, totals.final_lla)
            _finish(out, series, csv, plots, f"{Path(input_path).name}: {imu_info.name}")
    summary.elapsed_s = time.perf_counter() - started
    return summary


def _check_output_paths(output: Path, overwrite: bool, csv: str | Path | None,
                        plots: str | Path | None) -> None:
    """:class:`BagError` now, before any work, if an output cannot be written where asked."""
    check_output_path(output, overwrite)
    for extra in (csv, plots):
        if extra is not None and not Path(extra).parent.is_dir():
            raise BagError(f"{extra}: parent directory {Path(extra).parent} does not exist")


def _progress(total: int, quiet: bool) -> Any:
    """A progress bar on stderr, only when that is a terminal (and not ``quiet``)."""
    from tqdm import tqdm

    disable = quiet or not sys.stderr.isatty()
    return tqdm(total=total, unit="msg", file=sys.stderr, disable=disable, desc=PROG, mininterval=0.5)


def _finish(out: OutputBag, series: SeriesRecorder, csv: str | Path | None, plots: str | Path | None,
            title: str) -> None:
    """The CSV and the plots, then the bag: renamed into place last, only if all else succeeded."""
    if csv is not None:
        atomic_write_bytes(Path(csv), series.csv_bytes())
    if plots is not None and series.t:
        write_plots(series, Path(plots), title)
    out.commit()


class _AnswerWriter:
    """Where each answered IMU message goes: into the output bag the truth received up to its
    receive time, the IMU message itself, its odometry and its error against the truth; into the
    summary its counts; into the series its CSV row."""

    def __init__(self, bag: InputBag, out: OutputBag, imu_info: TopicInfo, truth: TruthTopic | None,
                 setup: NodeSetup, summary: Summary, series: SeriesRecorder, truth_max_gap_ns: int) -> None:
        self._bag, self._out, self._summary, self._series = bag, out, summary, series
        self._frames = (setup.world_frame, setup.base_link_frame)
        self._max_gap_ns = truth_max_gap_ns
        self._truth = truth.track if truth is not None else None
        self._truth_messages = truth.messages if truth is not None else []
        self._truth_copied = 0
        self._imu_topic = out.add_topic(imu_info.name, IMU_TYPE)
        self._odometry_topic = out.add_topic(ODOMETRY_TOPIC, ODOMETRY_TYPE)
        self._truth_topic = self._error_topic = None
        if truth is not None:
            self._truth_topic = out.add_topic(truth.name, ODOMETRY_TYPE)
            self._error_topic = out.add_topic(ERROR_TOPIC, ODOMETRY_TYPE)

    def copy_truth_until(self, t_ns: float) -> None:
        """The truth messages received up to ``t_ns`` not copied yet, in receive order."""
        messages = self._truth_messages
        while self._truth_copied < len(messages) and messages[self._truth_copied][1] <= t_ns:
            copy_truth_message(self._bag, self._out, self._truth_topic, messages[self._truth_copied])
            self._truth_copied += 1

    def write(self, item: Item, answer: ProcessResult) -> None:
        t_ns, raw, msg, reading = item
        self.copy_truth_until(t_ns)
        if msg is None:
            self._out.write_raw(self._imu_topic, t_ns, raw)
        else:
            self._out.write(self._imu_topic, t_ns, imu_ros2(msg))
        self._summary.count_answer(answer.status, answer.rejected, reading.stamp_ns)
        fields = answer.output.odometry if answer.output is not None else None
        sigma = truth_p = err = None
        if answer.output is not None and fields is not None:
            sigma, truth_p, err = self._write_odometry(t_ns, reading.stamp_ns, answer.output, fields)
        self._series.add(reading.stamp_ns, answer.status, answer.reason, fields, sigma, truth_p, err)

    def _write_odometry(self, t_ns: int, stamp_ns: int, output: Output, fields: cv.OdometryFields
                        ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """The odometry and, where the truth spans ``stamp_ns``, the error; returns the position
        sigma, the truth position and the position error (None without a truth there)."""
        sec, nsec = output.stamp_sec, output.stamp_nanosec
        self._out.write_raw(self._odometry_topic, t_ns, cdr.odometry_cdr(fields, sec, nsec, *self._frames))
        self._summary.count_published(fields)
        sigma = np.sqrt(np.diag(np.asarray(fields.pose_covariance).reshape(6, 6))[:3])
        if self._truth is None or self._error_topic is None:
            return sigma, None, None
        sample = self._truth.at(stamp_ns, self._max_gap_ns)
        if sample is None:
            return sigma, None, None
        err_fields = error_fields(fields, *sample)
        err = np.array(err_fields.position)
        self._out.write_raw(self._error_topic, t_ns, cdr.odometry_cdr(err_fields, sec, nsec, *self._frames))
        self._summary.errors_m.append(err)
        self._summary.sigmas_m.append(sigma)
        return sigma, sample[0], err
