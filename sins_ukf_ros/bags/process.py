"""``process()``: the estimator over the IMU and aiding topics of a bag, offline, into a ROS 2 bag,
a CSV, plots and TUM trajectories (what they hold: :mod:`sins_ukf_ros.process_bag`, the command).

The order of the work, each step failing before anything is written where it can:

1. the options and the parameter file, before any bag is opened (a bad file fails fast);
2. the input's topics (:func:`aiding_topics`, :func:`_check_drops`) and the outputs' paths
   (:func:`~sins_ukf_ros.bags.files.check_output_paths`);
3. the truth topic, read whole (:func:`~sins_ukf_ros.bags.truth.read_truth`);
4. the IMU readings and the aiding messages, in the bag's receive order, through the filter
   (:func:`~sins_ukf_ros.bags.pipeline.answers`), each answer written as it comes
   (:class:`_AnswerWriter`): the truth received up to then, the input message, the node's outputs,
   the error; counted in the :class:`~sins_ukf_ros.bags.report.Summary`;
5. the CSV and TUM files staged, the plots, the bag renamed into place, then the files
   (:func:`~sins_ukf_ros.bags.files.finish_outputs`): only a run that succeeded leaves outputs.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.convert.converter import default_message

from sins_ukf_ros import cdr
from sins_ukf_ros import conversions as cv
from sins_ukf_ros import inputs as input_registry
from sins_ukf_ros.bags.collection import bulk_collection
from sins_ukf_ros.bags.files import check_output_paths, finish_outputs
from sins_ukf_ros.bags.io import (
    IMU_TYPE,
    NAVSATFIX_TYPE,
    ODOMETRY_TYPE,
    ROS1,
    STORAGES,
    TF_TYPE,
    BagError,
    InputBag,
    OutputBag,
    TopicInfo,
    imu_ros2,
    jazzy_typestore,
)
from sins_ukf_ros.bags.ordering import StampOrder
from sins_ukf_ros.bags.outputs import RowOutput, compared, count, prepare
from sins_ukf_ros.bags.pipeline import (
    AidingAnswer,
    AidingItem,
    Answer,
    Input,
    Totals,
    answers,
    inputs,
    steps_for,
)
from sins_ukf_ros.bags.report import SeriesRecorder, Summary
from sins_ukf_ros.bags.setup import NodeSetup, load_node_setup
from sins_ukf_ros.bags.smoothed import SmoothedOutputs, deferring_runner, store_removed
from sins_ukf_ros.bags.truth import TruthTopic, copy_truth_message, error_fields, read_truth
from sins_ukf_ros.bags.window import MAX_SECONDS, PlaybackWindow, opened, seconds
from sins_ukf_ros.runner import EstimatorRunner, Output, ProcessResult

PROG = "process_bag"
"""The command's name: its error lines' prefix and the progress bar's label."""
ODOMETRY_TOPIC = "/odometry/filtered"
ECEF_TOPIC = "/odometry/ecef"
NAVSATFIX_TOPIC = "/fix/filtered"
TF_TOPIC = "/tf"
ERROR_TOPIC = "/odometry/error"
"""The node's outputs (its relative topic names made absolute) and the error against the truth."""

Drop = tuple[str, float, float]
"""``--drop``: a topic and a window, start and end in seconds from the bag's first receive time."""


def process(input_path: str | Path, imu_topic: str, params: str | Path, output: str | Path,
            storage: str | None = None, truth_topic: str | None = None, csv: str | Path | None = None,
            plots: str | Path | None = None, overwrite: bool = False, quiet: bool = False,
            truth_max_gap_s: float = 0.5, pipelined: bool = True, *,
            topics: Mapping[str, str] | None = None, drops: Sequence[Drop] = (),
            tum: str | Path | None = None, truth_local_frame: str | None = None, smooth: bool = False,
            reorder_window_s: float | None = None, command_started: float | None = None,
            window: PlaybackWindow | None = None) -> Summary:
    """Process a bag (see :mod:`sins_ukf_ros.process_bag`); raises :class:`BagError` / ``ConfigError``.

    ``pipelined``: filter steps in a second process while this one reads and writes (for bags of
    at least ``PIPELINE_MIN_MESSAGES`` messages); the output is the same either way. ``topics``:
    the bag topic of an input instance (``fix``, ``gnss_velocity``, ``wheel_odometry``), instead of
    the node's topic made absolute. ``drops``: messages of a topic withheld in a window.
    ``reorder_window_s``: the stamp merge's window (:mod:`~sins_ukf_ros.bags.ordering`; None: the
    file's ``history_s``, 0: receive order, as a node). ``command_started``: the command's
    ``time.perf_counter()`` at its first line (a start-up counting the imports). ``smooth``: also the
    forward-backward smoother's ``/odometry/smoothed`` (:mod:`~sins_ukf_ros.bags.smoothed`).
    ``window``: only the messages received in it are read (:mod:`~sins_ukf_ros.bags.window`)."""
    started = time.perf_counter()
    output = Path(output)
    if storage is not None and storage not in STORAGES:
        raise BagError(f"--storage: unknown storage format {storage!r} (supported: {', '.join(STORAGES)})")
    setup = load_node_setup(params)  # before touching any bag: a bad file fails fast
    order = _stamp_order(setup, reorder_window_s)
    with opened(input_path, window) as bag:
        imu_info = bag.topic(imu_topic, (IMU_TYPE,))
        aiding, absent = aiding_topics(bag, setup, topics or {})
        _check_drops(bag, [imu_info, *aiding.values()], drops)
        truth_info = _truth_topic(bag, truth_topic, aiding)
        storage = storage or ("sqlite3" if bag.format == ROS1 else bag.format)
        check_output_paths(output, overwrite, csv, plots, tum, input_path=input_path)
        summary = _new_summary(input_path, bag, output, storage, imu_info, truth_info, drops)
        _name_inputs(summary, setup, aiding, absent, imu_info)
        # Outputs are made here from the steps' snapshots, wherever the steps run.
        runner = deferring_runner(setup.config, setup.options, smooth)
        series = SeriesRecorder(csv is not None or plots is not None or tum is not None)
        truth = _read_truth(bag, truth_info, setup, truth_local_frame, summary)
        with OutputBag(output, storage, overwrite) as out, store_removed(runner):
            writer = _AnswerWriter(bag, out, runner, imu_info, aiding, truth, setup, summary, series,
                                   round(truth_max_gap_s * 1e9), smooth)
            count = imu_info.count + sum(info.count for info in aiding.values())
            steps = steps_for(count, setup, runner, pipelined and not smooth)
            items = inputs(bag, imu_info, aiding, setup, _withholder(drops, bag.start_ns, summary), order)
            with _progress(None if window else count, quiet) as bar, steps, bulk_collection():
                summary.startup_s = (ready := time.perf_counter()) - (started if command_started is None
                                                                       else command_started)
                for item, answer in answers(items, steps, runner):
                    writer.write(item, answer)
                    bar.update(1)
                totals = steps.totals()
            summary.processing_s = (done := time.perf_counter()) - ready
            writer.copy_truth_until(math.inf)  # what was received after the last IMU message
            _count(summary, order, totals, window, bag, [imu_info, *aiding.values(), truth_info])
            writer.finish_smoothing()
            finish_outputs(out, series, csv, plots, tum, f"{Path(input_path).name}: {imu_info.name}",
                           writer.smoothed)
    summary.finishing_s = time.perf_counter() - done
    return summary


def _read_truth(bag: InputBag, info: TopicInfo | None, setup: NodeSetup, local_frame: str | None,
                summary: Summary) -> TruthTopic | None:
    """The truth topic read whole (None without one), its count and kind into the summary."""
    if info is None:
        return None
    truth = read_truth(bag, info, setup, local_frame)
    summary.truth_messages, summary.truth_kind = len(truth.messages), truth.kind
    return truth


def _name_inputs(summary: Summary, setup: Any, aiding: Mapping[str, Any], absent: Mapping[str, str],
                 imu_info: Any) -> None:
    """The summary's name of each input instance (its bag topic, or the IMU topic's orientation for
    one without a topic of its own) and the core sensor each feeds."""
    summary.aiding_topics = {kind: info.name for kind, info in aiding.items()} | dict(absent) | {
        name: f"{imu_info.name} orientation" for name, instance in runner_instances(setup).items()
        if instance.enabled and instance.topic is None}
    summary.aiding_sensor_of = {name: i.sensor for name, i in runner_instances(setup).items()}


def _count(summary: Summary, order: StampOrder | None, totals: Totals, window: PlaybackWindow | None,
           bag: InputBag, read: Sequence[TopicInfo | None]) -> None:
    """What the merge, the stepping runner and (with a window) the bag reader counted, into the
    summary; ``read``: the topics read (None: no truth)."""
    if window is not None:
        summary.window_text = window.text({info.name: info.count for info in read if info is not None},
                                          bag.read_counts)
    summary.count_order(order)
    summary.count_totals(totals.rejected, totals.events, totals.final_lla, totals.aiding_inputs,
                         totals.aiding_sensors, totals.health)
    summary.calibration = list(totals.calibration)


def _new_summary(input_path: str | Path, bag: InputBag, output: Path, storage: str, imu_info: TopicInfo,
                 truth_info: TopicInfo | None, drops: Sequence[Drop]) -> Summary:
    """The run's summary before any message: what is read, where it goes, the drop windows."""
    summary = Summary(str(input_path), bag.format, str(output), storage, imu_info.name,
                      truth_topic=truth_info.name if truth_info else None)
    summary.drops, summary.start_ns = list(drops), bag.start_ns
    return summary


def _stamp_order(setup: NodeSetup, window_s: float | None) -> StampOrder | None:
    """The merge of ``--reorder-window`` (None: the file's ``history_s``: what a node would apply
    late from its history is taken in order, what it would refuse as too old stays in receive order
    and is refused the same; 0: none, receive order)."""
    window_s = setup.config.history_s if window_s is None else window_s
    if not seconds(window_s, positive=False):
        raise BagError(f"--reorder-window: {window_s!r} must be a number of seconds >= 0 "
                       f"(at most {MAX_SECONDS:g})")
    return StampOrder(round(window_s * 1e9)) if window_s > 0 else None


def runner_instances(setup: NodeSetup) -> dict[str, input_registry.InputInstance]:
    """The input instances of the parameter file (:func:`sins_ukf_ros.inputs.instances`)."""
    return input_registry.instances(setup.options)


def aiding_topics(bag: InputBag, setup: NodeSetup, topics: Mapping[str, str]
                  ) -> tuple[dict[str, TopicInfo], dict[str, str]]:
    """The input instances with a topic to fuse (:mod:`sins_ukf_ros.inputs`): those the parameter
    file turns on (``use_<input>``), each on ``topics[input]`` or else the node's topic made absolute
    (``/fix``, ``/gnss/vel``, ``/wheel/odometry``); and those that are on but whose default topic the
    bag has not (or holds no message on), as a live node would subscribe and hear nothing: ``{input:
    "topic (not in the bag)"}``. A topic named in ``topics`` must be there, of the input's type."""
    fused, absent = {}, {}
    for name, instance in runner_instances(setup).items():
        if instance.topic is None:
            continue
        if not instance.enabled:
            if name in topics:
                flag = instance.kind.flag or name
                raise BagError(f"{flag} {topics[name]}: {instance.kind.enable_parameter} is false in the "
                               f"parameter file, so that input is not fused")
            continue
        topic = topics.get(name) or "/" + instance.topic
        if name not in topics and (topic not in bag.topics() or bag.topics()[topic].count == 0):
            absent[name] = f"{topic} (not in the bag)"
            continue
        fused[name] = bag.topic(topic, (instance.kind.msgtype,))
    return fused, absent


def _truth_topic(bag: InputBag, truth_topic: str | None, aiding: Mapping[str, TopicInfo]) -> TopicInfo | None:
    """The truth's topic (None: none). :class:`BagError` for two input instances on one topic, or
    the truth's topic fused as an input: process_bag hands each topic's messages to one input and
    copies each topic once."""
    truth = bag.topic(truth_topic, (ODOMETRY_TYPE, NAVSATFIX_TYPE)) if truth_topic is not None else None
    taken: dict[str, str] = {} if truth is None else {truth.name: "--truth-topic"}
    for name, info in aiding.items():
        if info.name in taken:
            raise BagError(f"{name} and {taken[info.name]} are both on {info.name}: process_bag fuses a "
                           f"topic as one input (copy it to a topic of its own)")
        taken[info.name] = name
    return truth


def _check_drops(bag: InputBag, fused: list[TopicInfo], drops: Sequence[Drop]) -> None:
    """:class:`BagError` for a ``--drop`` window that is not on a fused topic or is empty."""
    names = [info.name for info in fused]
    for topic, start, end in drops:
        if topic not in names:
            raise BagError(f"--drop {topic}:{start:g}-{end:g}: {topic} is not a topic being fused "
                           f"({', '.join(names)})")
        if not (seconds(start, positive=False) and seconds(end, positive=True) and start < end):
            raise BagError(f"--drop {topic}:{start:g}-{end:g}: the window must be START-END with "
                           f"0 <= START < END (at most {MAX_SECONDS:g})")


def _withholder(drops: Sequence[Drop], start_ns: int, summary: Summary) -> Any:
    """``withheld(topic, t_ns)`` for :func:`~sins_ukf_ros.bags.pipeline.inputs`: true (and counted)
    for a message received inside one of ``drops``' windows, ``[start, end)`` s from ``start_ns``."""
    if not drops:
        return None
    windows = [(topic, start_ns + round(start * 1e9), start_ns + round(end * 1e9))
               for topic, start, end in drops]

    def withheld(topic: str, t_ns: int) -> bool:
        hit = any(topic == name and lo <= t_ns < hi for name, lo, hi in windows)
        if hit:
            summary.withheld[topic] += 1
        return hit

    return withheld


def _progress(total: int | None, quiet: bool) -> Any:
    """Progress on stderr: a tqdm bar on a terminal; elsewhere (a log, a pipe, CI) a plain line every
    ``PROGRESS_INTERVAL_S`` and one at the end (:class:`_ProgressLines`); nothing when ``quiet``.
    ``total`` None (a ``--playback-duration`` window: the bag's index counts the whole bag): a count
    without a share."""
    if quiet or not sys.stderr.isatty():
        return _ProgressLines(total, None if quiet else sys.stderr)
    from tqdm import tqdm

    try:
        size = os.get_terminal_size(sys.stderr.fileno())
    except (OSError, ValueError):
        size = os.terminal_size((0, 0))
    # A terminal that reports no size (a fresh pseudo-terminal, `script`, some CI runners) gets from
    # tqdm a bar of width 0 on row 0 of 0, which it never prints: 80 x 24 there.
    return tqdm(total=total, unit="msg", file=sys.stderr, desc=PROG, mininterval=0.5,
                ncols=None if size.columns > 0 else 80, nrows=None if size.lines > 0 else 24)


PROGRESS_INTERVAL_S = 10.0
"""Seconds between two plain progress lines off a terminal."""


class _ProgressLines:
    """tqdm's ``update`` and context, as ``process_bag: N of TOTAL messages (P %), R msg/s`` lines
    on ``stream`` (None: silent)."""

    def __init__(self, total: int | None, stream: Any) -> None:
        self._total, self._stream, self._done = total, stream, 0
        self._start = self._last = time.perf_counter()

    def __enter__(self) -> _ProgressLines:
        return self

    def __exit__(self, *exc: object) -> None:
        if exc[0] is None:
            self._line(time.perf_counter())

    def update(self, n: int) -> None:
        self._done += n
        if self._stream is not None and (now := time.perf_counter()) - self._last >= PROGRESS_INTERVAL_S:
            self._line(now)

    def _line(self, now: float) -> None:
        if self._stream is None:
            return
        self._last = now
        rate = self._done / (now - self._start) if now > self._start else 0.0
        if self._total is None:
            self._stream.write(f"{PROG}: {self._done} messages, {rate:.0f} msg/s\n")
        else:
            share = 100.0 * self._done / self._total if self._total else 100.0
            self._stream.write(f"{PROG}: {self._done} of {self._total} messages ({share:.0f} %), "
                               f"{rate:.0f} msg/s\n")
        self._stream.flush()


class _AnswerWriter:
    """Where each answer goes: into the output bag the truth received up to its receive time, the
    input message itself, the node's outputs for it and the error against the truth; into the
    summary its counts; into the series its CSV row, innovation, raw fix."""

    def __init__(self, bag: InputBag, out: OutputBag, runner: EstimatorRunner, imu_info: TopicInfo,
                 aiding: dict[str, TopicInfo], truth: TruthTopic | None, setup: NodeSetup, summary: Summary,
                 series: SeriesRecorder, truth_max_gap_ns: int, smooth: bool = False) -> None:
        self._bag, self._out, self._runner, self._summary, self._series = bag, out, runner, summary, series
        self._frames = (setup.world_frame, setup.base_link_frame)
        self._earth_frame = setup.options.earth_frame
        self._max_gap_ns = truth_max_gap_ns
        self._truth = truth
        self._truth_copied = 0
        self._next_truth_ns: float = -math.inf
        """The receive time of the first truth message not copied yet (ns; inf: none left)."""
        self.smoothed = (SmoothedOutputs(out, ODOMETRY_TYPE, self._frames, truth, truth_max_gap_ns,
                                         series.enabled) if smooth else None)
        """``--smooth``: where the published readings are noted for the smoothed outputs."""
        self._imu_topic = out.add_topic(imu_info.name, IMU_TYPE)
        self._aiding_topics = {info.name: out.add_topic(info.name, info.msgtype) for info in aiding.values()}
        self._odometry_topic = out.add_topic(ODOMETRY_TOPIC, ODOMETRY_TYPE)
        options = setup.options
        self._ecef_topic = out.add_topic(ECEF_TOPIC, ODOMETRY_TYPE) if options.publish_ecef_odometry else None
        self._fix_topic = (out.add_topic(NAVSATFIX_TOPIC, NAVSATFIX_TYPE) if options.publish_navsatfix
                           else None)
        self._fix_msg = default_message(jazzy_typestore(), NAVSATFIX_TYPE) if self._fix_topic else None
        self._tf_topic = out.add_topic(TF_TOPIC, TF_TYPE) if options.publish_tf else None
        self._truth_topic = self._error_topic = None
        if truth is not None:
            self._truth_topic = out.add_topic(truth.name, truth.msgtype)
            self._error_topic = out.add_topic(ERROR_TOPIC, ODOMETRY_TYPE)

    def finish_smoothing(self) -> None:
        """``--smooth``: the backward pass's outputs written, its lines into the summary."""
        if self.smoothed is not None:
            self.smoothed.write(self._runner.estimator)
            self._summary.smoothed_text = self.smoothed.text(self._runner.estimator, self._summary)

    def copy_truth_until(self, t_ns: float) -> None:
        """The truth messages received up to ``t_ns`` not copied yet, in receive order; each one let go
        once copied (the output bag has it): a truth at 200 Hz is 0.6 GB of raw messages an hour."""
        if t_ns < self._next_truth_ns:  # the usual answer, without the loop's look-ups (every message)
            return
        messages = self._truth.messages if self._truth is not None else []
        while self._truth_copied < len(messages) and messages[self._truth_copied][1] <= t_ns:
            copy_truth_message(self._bag, self._out, self._truth_topic, messages[self._truth_copied])
            messages[self._truth_copied] = None
            self._truth_copied += 1
        self._next_truth_ns = (messages[self._truth_copied][1] if self._truth_copied < len(messages)  # type: ignore[index]
                               else math.inf)

    def write(self, item: Input, answer: Answer) -> None:
        if isinstance(item, AidingItem):
            assert isinstance(answer, AidingAnswer)
            self._write_aiding(item, answer)
            return
        assert not isinstance(answer, AidingAnswer)
        t_ns, raw, msg, reading = item
        self.copy_truth_until(t_ns)
        if msg is None:
            self._out.write_raw(self._imu_topic, t_ns, raw)
        else:
            self._out.write(self._imu_topic, t_ns, imu_ros2(msg))
        self._summary.count_answer(answer.status, answer.rejected, reading.stamp_ns)
        if isinstance(answer.output, RowOutput):
            self._write_row(t_ns, reading.stamp_ns, answer, answer.output)
            return
        fields = answer.output.odometry if answer.output is not None else None
        if fields is not None and self.smoothed is not None:
            self.smoothed.note(self._runner, t_ns, reading.stamp_ns)
        sigma = truth = err = None
        if answer.output is not None and fields is not None:
            sigma, truth, err = self._write_outputs(t_ns, reading.stamp_ns, answer.output, fields)
        self._series.add(reading.stamp_ns, answer.status, answer.reason, fields, sigma,
                         None if truth is None else truth[0], err, None if truth is None else truth[1])

    def _write_row(self, t_ns: int, stamp_ns: int, answer: ProcessResult, output: RowOutput) -> None:
        """:meth:`write`'s outputs of a reading whose chunk's outputs are one table
        (:mod:`~sins_ukf_ros.bags.outputs`): what :meth:`_write_outputs` writes, made for the chunk."""
        rows, i = output.rows, output.index
        if rows.prepared is None:
            truth = self._truth if self._error_topic is not None else None
            rows.prepared = prepare(rows, self._frames, truth, self._max_gap_ns, self._runner.estimator)
            count(self._summary, rows, rows.prepared)
        prepared = rows.prepared
        if self.smoothed is not None:
            self.smoothed.note(self._runner, t_ns, stamp_ns)
        self._out.write_raw(self._odometry_topic, t_ns, prepared.odometry_cdr[i])
        fields = output.odometry if self._tf_topic is not None or self._series.enabled else None
        if self._tf_topic is not None and fields is not None:
            self._out.write_raw(self._tf_topic, t_ns, cdr.tf_message_cdr(fields, output.stamp_sec,
                                                                         output.stamp_nanosec, *self._frames))
        j = prepared.error_index[i]
        if j >= 0 and prepared.error_cdr is not None:
            self._out.write_raw(self._error_topic, t_ns, prepared.error_cdr[j])  # type: ignore[arg-type]
        if self._series.enabled:
            truth_p, err, truth_q = compared(prepared, i)
            self._series.add(stamp_ns, answer.status, answer.reason, fields, prepared.sigma[i], truth_p, err,
                             truth_q)

    def _write_aiding(self, item: AidingItem, answer: AidingAnswer) -> None:
        """The aiding message copied at its receive time; its innovation and (a fix) its place kept."""
        self.copy_truth_until(item.t_ns)
        self._out.write_raw(self._aiding_topics[item.topic], item.t_ns, item.data)
        if not self._series.enabled:
            return
        msg = item.message()
        stamp_ns = cv.stamp_to_nanoseconds(msg.header.stamp)
        result = answer.result
        self._series.add_innovation(item.kind, stamp_ns, result.normalised_innovation, result.status)
        position = self._runner.input_instances()[item.kind].kind.world_position
        if position is not None and not result.rejected:
            self._series.add_fix(stamp_ns, position(self._runner, msg))

    def _write_outputs(self, t_ns: int, stamp_ns: int, output: Output, fields: cv.OdometryFields
                       ) -> tuple[np.ndarray, tuple[np.ndarray, Any] | None, np.ndarray | None]:
        """What the node publishes for one output and, where the truth spans ``stamp_ns``, the
        error; returns the position sigma, the truth position and ``q_nb`` (or None) and the
        position error (None without a truth there)."""
        sec, nsec = output.stamp_sec, output.stamp_nanosec
        self._out.write_raw(self._odometry_topic, t_ns, cdr.odometry_cdr(fields, sec, nsec, *self._frames))
        if self._tf_topic is not None:
            self._out.write_raw(self._tf_topic, t_ns, cdr.tf_message_cdr(fields, sec, nsec, *self._frames))
        if self._ecef_topic is not None and output.odometry_ecef is not None:
            self._out.write_raw(self._ecef_topic, t_ns, cdr.odometry_cdr(output.odometry_ecef, sec, nsec,
                                                                        self._earth_frame, self._frames[1]))
        if self._fix_topic is not None and output.navsatfix is not None:
            msg = cv.fill_navsatfix(self._fix_msg, output.navsatfix, sec, nsec, self._frames[1])
            self._out.write(self._fix_topic, t_ns, msg)
        self._summary.count_published(fields)
        c = fields.pose_covariance  # 6x6 row-major: the position's variances are entries 0, 7, 14
        sigma = np.sqrt(np.array((c[0], c[7], c[14])))
        if self._truth is None or self._error_topic is None:
            return sigma, None, None
        sample = self._truth.at(stamp_ns, self._max_gap_ns, self._runner.estimator, fields.position)
        if sample is None:
            return sigma, None, None
        err_fields = error_fields(fields, sample)
        err = np.array(err_fields.position)
        self._out.write_raw(self._error_topic, t_ns, cdr.odometry_cdr(err_fields, sec, nsec, *self._frames))
        self._summary.count_error(t_ns, err, sigma)
        return sigma, (sample[0], sample[1]), err
