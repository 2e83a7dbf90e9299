"""Stepping the filter over a bag's IMU readings and aiding messages, a chunk at a time, in this
process or in a second one.

The filter is sequential (each step needs the one before); the work around it (reading the bag,
CDR to reading, making the odometry, writing) is not. So a long bag's steps run in a second process
while this one does the rest, and a short bag's run here, where starting a process would cost more
than it saves (:func:`steps_for` chooses).

There is one stepping loop, :func:`answers`: it cuts the readings into chunks of
``PIPELINE_CHUNK``, keeps up to ``steps.ahead`` chunks submitted, and makes the odometry outputs of
each chunk at once, in this process, from the snapshots the steps return (as one table,
:mod:`sins_ukf_ros.bags.outputs`, or the runner's batched ``outputs_of``). Where
``runner.process_reading`` runs is the only thing that differs, behind the same three calls
(``submit`` a chunk, the ``results`` of the oldest one, the ``totals`` at the end):

- :class:`InProcessSteps`: here, one chunk at a time;
- :class:`WorkerProcessSteps`: in a worker process, ``PIPELINE_AHEAD`` chunks queued ahead, so the
  worker steps chunk ``k + 1`` while this process writes the outputs of chunk ``k``.

Either way the answers, and so every output, are the same (test_bags.py
``test_pipelined_equals_one_process``, test_bags_aiding.py for the aiding messages).

Aiding messages (:class:`AidingItem`) travel in the same chunks as the IMU readings, in the order
:func:`inputs` gives (header-stamp order within a window, :mod:`sins_ukf_ros.bags.ordering`, or
the bag's receive order, what a live node subscribed to both topics sees), as Jazzy CDR bytes; wherever the
steps run they are deserialised there (rosbags' typestore, to the message's own type) and given to
the runner's ``process_input`` (:mod:`sins_ukf_ros.runner_aiding`; the kind's conversion,
:mod:`sins_ukf_ros.inputs`), as the node gives them.
"""

from __future__ import annotations

import collections
import gc
import itertools
import multiprocessing
import os
import queue
import signal
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from sins_ukf_core.calibration import described
from sins_ukf_ros import cdr
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.bags.collection import bulk_collection
from sins_ukf_ros.bags.io import NAVSATFIX_TYPE, ODOMETRY_TYPE, BagError, InputBag, TopicInfo, jazzy_typestore
from sins_ukf_ros.bags.ordering import StampOrder
from sins_ukf_ros.bags.outputs import chunk_outputs
from sins_ukf_ros.bags.setup import NodeSetup
from sins_ukf_ros.cdr_navsatfix import navsatfix_from_cdr
from sins_ukf_ros.runner import EstimatorRunner, ProcessResult, Snapshot
from sins_ukf_ros.runner_aiding import AidingResult

PIPELINE_MIN_MESSAGES = 20_000
"""Below this many IMU messages, starting a second process costs more than it saves."""
PIPELINE_CHUNK = 500
"""Readings per chunk: large enough to amortise an exchange with the worker process and to batch
the outputs, small enough that both processes stay busy."""
PIPELINE_AHEAD = 3
"""Chunks queued for the worker process before the first answer is awaited, so it does not wait
while this process is slow on one (2 ahead: 5100 msg/s, 3: 5350-5530, 4: 5330 on the 100 000-message
benchmark)."""
STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}

Item = tuple[int, bytes, Any, cv.ImuReading]
"""``(receive time ns, raw bytes, decoded message or None, reading)`` of one IMU message; the
message is kept only when it cannot be copied raw (a ROS 1 bag)."""


@dataclass
class AidingItem:
    """One aiding message: its receive time (ns), bag topic, input instance (``fix``,
    ``gnss_velocity``, ``wheel_odometry``, ...: :func:`sins_ukf_ros.inputs.instances`),
    its bytes as Jazzy CDR and their type."""

    t_ns: int
    topic: str
    kind: str
    data: bytes
    msgtype: str
    _message: Any = field(default=None, init=False, repr=False, compare=False)

    def message(self) -> Any:
        """The message, decoded once (the runner fuses it, the writer then reads its stamp and
        place: an Odometry decodes in about 11 us, measured). An Odometry (a wheel odometer's)
        is read in place where it can be (:func:`~sins_ukf_ros.cdr.odometry_from_cdr`: the same
        numbers), a NavSatFix likewise (:func:`~sins_ukf_ros.cdr_navsatfix.navsatfix_from_cdr`), the
        rest by rosbags. Only the fields above cross to the stepping process
        (``_pack_inputs``), never the decoded message."""
        if self._message is None:
            reader = _IN_PLACE.get(self.msgtype)
            fast = reader(self.data) if reader is not None else None
            self._message = (fast if fast is not None
                             else jazzy_typestore().deserialize_cdr(self.data, self.msgtype))
        return self._message


_IN_PLACE = {ODOMETRY_TYPE: cdr.odometry_from_cdr, NAVSATFIX_TYPE: navsatfix_from_cdr}
"""The aiding messages read in place (each reader's None: rosbags reads it)."""


@dataclass
class AidingAnswer:
    """What the runner did with an :class:`AidingItem`, and the world frame's origin (lat, lon rad,
    h m) when that message set it (``datum: first_fix``), so the runner that makes the outputs takes
    the same origin."""

    result: AidingResult
    origin_lla: tuple[float, float, float] | None = None


Input = Item | AidingItem
Answer = ProcessResult | AidingAnswer


def inputs(bag: InputBag, imu: TopicInfo, aiding: dict[str, TopicInfo], setup: NodeSetup,
           withheld: Any = None, order: StampOrder | None = None) -> Iterator[Input]:
    """The IMU messages of ``imu`` as readings and the messages of each ``aiding`` input (by input
    name), merged in the bag's receive order, or with ``order`` in its stamp order
    (:mod:`sins_ukf_ros.bags.ordering`: out of receive order within its window);
    ``withheld(topic, t_ns)`` true drops a message (an outage made on purpose, by receive time)."""
    received = _received(bag, imu, aiding, setup, withheld)
    if order is None:
        yield from received
        return
    for item in received:
        if isinstance(item, AidingItem):
            sec, nanosec = cdr.cdr_stamp(item.data)
            yield from order.push(item.t_ns, sec * 1_000_000_000 + nanosec, False, item.topic, item)
        else:
            yield from order.push(item[0], item[3].stamp_ns, True, imu.name, item)
    yield from order.flush()


def _received(bag: InputBag, imu: TopicInfo, aiding: dict[str, TopicInfo], setup: NodeSetup,
              withheld: Any) -> Iterator[Input]:
    """:func:`inputs` in receive order. IMU CDR is read in place where the bag holds Jazzy CDR, else
    decoded by rosbags (a corrupt message raises as rosbags does)."""
    options, config = setup.options, setup.config
    args = (options.use_message_covariance, config.accel_noise_std_m_s2, config.gyro_noise_std_rad_s,
            options.use_imu_orientation)
    kinds = {info.name: kind for kind, info in aiding.items()}
    for conn, t_ns, raw in bag.raw_messages([imu, *aiding.values()]):
        if withheld is not None and withheld(conn.topic, t_ns):
            continue
        if conn.topic in kinds:
            data = bag.jazzy_cdr(conn, raw, t_ns)
            yield AidingItem(t_ns, conn.topic, kinds[conn.topic], data, conn.msgtype)
            continue
        copies_raw = bag.copies_raw_cdr(conn)
        reading = cdr.imu_reading_from_cdr(raw, *args) if copies_raw else None
        msg = None
        if reading is None:
            msg = bag.decode(conn, raw, t_ns)
            reading = cv.imu_reading_from_msg(msg, *args)
        reading.receive_s = t_ns * 1e-9  # the log time: the core tells a clock step from a gap by it
        yield t_ns, raw, (None if copies_raw else msg), reading


def fuse_aiding(runner: EstimatorRunner, item: AidingItem) -> AidingAnswer:
    """``item`` through the runner's ``process_input`` (the node's per-message logic)."""
    result = runner.process_input(item.kind, item.message())
    origin = runner.estimator.origin_lla
    return AidingAnswer(result, tuple(float(v) for v in origin) if result.origin is not None else None)


def step_inputs(runner: EstimatorRunner, chunk: list[cv.ImuReading | AidingItem]) -> list[Answer]:
    """Each of ``chunk`` through ``runner``, in order: a reading stepped, an aiding message fused."""
    return [runner.process_reading(x) if isinstance(x, cv.ImuReading) else fuse_aiding(runner, x)
            for x in chunk]


@dataclass
class Totals:
    """What the stepping runner counted, once all messages went through."""

    rejected: dict[str, int]
    events: dict[str, int]
    final_lla: tuple[float, float, float] | None
    aiding_inputs: dict[str, dict[str, int]]
    """Per aiding input: received and the refusals before the core (``runner.aiding_counters``)."""
    aiding_sensors: dict[str, dict[str, int]]
    """Per core sensor: what ``Estimator.fuse`` did (``Estimator.aiding_counters``)."""
    health: tuple[str, dict[str, int]] = ("consistent", {})
    """The health monitor's state at the end and its decisions' counts (``Estimator.health``,
    ``Estimator.health_counters``)."""
    calibration: tuple[tuple[str, str], ...] = ()
    """Each calibration state's final estimate with its sigma, as text
    (:func:`sins_ukf_core.calibration.described`)."""

    @classmethod
    def of(cls, runner: EstimatorRunner) -> Totals:
        e = runner.estimator
        lla = tuple(float(v) for v in e.solution().lla) if e.initialised else None
        inputs = {k: dict(v) for k, v in runner.aiding_counters.items()}
        sensors = {k: dict(v) for k, v in e.aiding_counters.items()}
        health = (e.health, dict(e.health_counters))
        calibration = tuple(described(e.calibration_estimates()))
        return cls(runner.rejection_counts(), runner.event_counts(), lla, inputs, sensors,  # type: ignore[arg-type]
                   health, calibration)


class Steps(Protocol):
    """Where the filter steps run: chunks of readings in, their results out in the same order."""

    ahead: int
    """Chunks submitted before the results of the first are asked for."""

    def submit(self, chunk: list[cv.ImuReading | AidingItem]) -> None:
        """Step ``chunk`` (after every chunk submitted before it)."""

    def results(self) -> list[Answer]:
        """The results of the oldest submitted chunk not yet returned."""

    def totals(self) -> Totals:
        """The runner's counts, after the last chunk's results."""


def answers(items: Iterator[Input], steps: Steps,
            runner: EstimatorRunner) -> Iterator[tuple[Input, Answer]]:
    """Each of ``items`` with its answer, in order; ``steps`` steps them, ``runner`` (configured
    like the stepping one, outputs deferred) makes the outputs of each chunk's snapshots at once."""
    in_flight: collections.deque[list[Input]] = collections.deque()
    while True:
        while len(in_flight) < steps.ahead and (chunk := list(itertools.islice(items, PIPELINE_CHUNK))):
            steps.submit([item if isinstance(item, AidingItem) else item[3] for item in chunk])
            in_flight.append(chunk)
        if not in_flight:
            return
        chunk, results = in_flight.popleft(), steps.results()
        for answer in results:
            if isinstance(answer, AidingAnswer) and answer.origin_lla is not None:
                # the datum of the first fix, set before the filter initialises: no snapshot of
                # this chunk is older than it
                runner.estimator.set_origin(*answer.origin_lla)
        stepped = [(item[0], r.snapshot) for item, r in zip(chunk, results, strict=True)  # type: ignore[index]
                   if isinstance(r, ProcessResult) and r.snapshot is not None]
        outputs = iter(chunk_outputs(runner, [s for _, s in stepped], [t_ns for t_ns, _ in stepped]))
        for item, result in zip(chunk, results, strict=True):
            if isinstance(result, ProcessResult) and result.snapshot is not None:
                result.output = next(outputs)
            yield item, result


def steps_for(messages: int, setup: NodeSetup, runner: EstimatorRunner,
              pipelined: bool) -> InProcessSteps | WorkerProcessSteps:
    """A worker process for ``messages`` >= ``PIPELINE_MIN_MESSAGES`` when ``pipelined``, else
    ``runner`` here (to be entered: a ``with`` block starts and ends the worker)."""
    if pipelined and messages >= PIPELINE_MIN_MESSAGES:
        return WorkerProcessSteps(setup)
    return InProcessSteps(runner)


class InProcessSteps:
    """The steps here, by ``runner``, each chunk as it is submitted."""

    ahead = 1  # nothing runs beside this process: no gain in submitting more

    def __init__(self, runner: EstimatorRunner) -> None:
        self._runner = runner
        self._results: collections.deque[list[Answer]] = collections.deque()

    def __enter__(self) -> InProcessSteps:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def submit(self, chunk: list[cv.ImuReading | AidingItem]) -> None:
        self._results.append(step_inputs(self._runner, chunk))

    def results(self) -> list[Answer]:
        return self._results.popleft()

    def totals(self) -> Totals:
        return Totals.of(self._runner)


class WorkerProcessSteps:
    """The steps in a worker process with a runner of its own (made from ``setup``), chunks queued
    ``PIPELINE_AHEAD`` ahead. Queues, not a pipe: each side's sends go out from a feeder thread, so
    neither blocks the other."""

    ahead = PIPELINE_AHEAD

    def __init__(self, setup: NodeSetup) -> None:
        self._setup = setup

    def __enter__(self) -> WorkerProcessSteps:
        methods = multiprocessing.get_all_start_methods()
        context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        self._tasks, self._results = context.Queue(), context.Queue()
        self._process = context.Process(target=_step_worker, args=(self._setup, self._tasks, self._results),
                                        daemon=True)
        # Stop signals held back across the fork: the interruption one raised inside it was lost
        # (Python ignores an exception in its after-fork handlers) and the run went on to its end.
        held = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
        try:
            self._process.start()
        finally:
            try:
                signal.pthread_sigmask(signal.SIG_SETMASK, held)  # one that came meanwhile raises now
            except BaseException:
                self.__exit__(KeyboardInterrupt)
                raise
        return self

    def __exit__(self, *exc: object) -> None:
        self._tasks.cancel_join_thread()  # nothing left to deliver if the worker is gone
        if exc[0] is not None:
            # Interrupted or failed here (SIGTERM reaches this process alone, unlike a terminal's
            # Ctrl-C): the worker would wait for chunks that never come.
            self._process.terminate()
        self._process.join(timeout=5.0)
        if self._process.is_alive():
            self._process.kill()
            self._process.join()

    def submit(self, chunk: list[cv.ImuReading | AidingItem]) -> None:
        self._tasks.put(_pack_inputs(chunk))

    def results(self) -> list[Answer]:
        return _unpack_results(self._receive())

    def totals(self) -> Totals:
        self._tasks.put(None)
        totals: Totals = self._receive()
        return totals

    def _receive(self) -> Any:
        while True:
            try:
                answer = self._results.get(timeout=1.0)
                break
            except queue.Empty:
                if not self._process.is_alive():
                    raise BagError(f"estimator process ended unexpectedly (exit code "
                                   f"{self._process.exitcode})") from None
        if isinstance(answer, BagError):
            raise answer
        return answer


def _step_worker(setup: NodeSetup, tasks: Any, results: Any) -> None:
    """The worker process: chunks of inputs in, their answers out, ``Totals`` after ``None``; the
    collector set as for process_bag's own loop (:func:`~sins_ukf_ros.bags.collection.bulk_collection`)."""
    gc.freeze()  # what the fork inherited stays: full collections need not walk it (see process_bag.main)
    with bulk_collection():
        _serve(setup, tasks, results)


def _serve(setup: NodeSetup, tasks: Any, results: Any) -> None:
    """:func:`_step_worker`'s loop."""
    parent = os.getppid()
    try:  # a stop that came while the parent held signals back raises at once, here
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
        runner = EstimatorRunner(setup.config, setup.options, defer_output=True)
        while (chunk := _next_task(tasks, parent)) is not None:
            results.put(_pack_results(step_inputs(runner, _unpack_inputs(chunk))))
        if os.getppid() != parent:
            results.cancel_join_thread()  # no one reads them: exit without flushing
            return
        results.put(Totals.of(runner))
    except Exception as error:  # reported by the parent, which owns the terminal
        results.put(BagError(f"estimator process failed: {type(error).__name__}: {error}"))
    except KeyboardInterrupt:
        pass


def _next_task(tasks: Any, parent: int) -> Any:
    """The next chunk, or None at the end or once the parent is gone: a parent killed (SIGKILL), or
    stopped at a moment its clean-up could not reach this process, would leave it waiting for ever
    (seen: workers of stopped runs still waiting an hour later, holding the run's stdout open)."""
    while True:
        try:
            return tasks.get(timeout=1.0)
        except queue.Empty:
            if os.getppid() != parent:
                return None


# Chunks cross between the processes as a few arrays and lists, not as objects per message:
# pickling a dataclass holding small arrays costs several microseconds a message. The aiding
# messages (far fewer) go as a list beside the readings, with their places in the chunk.
def _pack_inputs(chunk: list[cv.ImuReading | AidingItem]) -> tuple[Any, ...]:
    aiding = [(i, x) for i, x in enumerate(chunk) if isinstance(x, AidingItem)]
    return (_pack_readings([x for x in chunk if isinstance(x, cv.ImuReading)]),
            [(i, x.t_ns, x.topic, x.kind, x.data, x.msgtype) for i, x in aiding], len(chunk))


def _unpack_inputs(packed: tuple[Any, ...]) -> list[cv.ImuReading | AidingItem]:
    readings, aiding, n = packed
    return _merge(iter(_unpack_readings(readings)), {i: AidingItem(*rest) for i, *rest in aiding}, n)


def _merge(others: Iterator[Any], placed: dict[int, Any], n: int) -> list[Any]:
    """``n`` items: ``placed[i]`` at each place ``i`` it has, the ``others`` in order elsewhere."""
    return [placed[i] if i in placed else next(others) for i in range(n)]


def _pack_readings(readings: list[cv.ImuReading]) -> tuple[Any, ...]:
    return (np.array([r.t for r in readings]), np.array([r.stamp_ns for r in readings], dtype=np.int64),
            np.array([r.accel_b for r in readings]), np.array([r.gyro_b for r in readings]),
            [r.r for r in readings], [r.frame_id for r in readings], [r.absent for r in readings],
            [r.accel_covariance_status for r in readings], [r.gyro_covariance_status for r in readings],
            [r.receive_s for r in readings])


def _unpack_readings(packed: tuple[Any, ...]) -> list[cv.ImuReading]:
    t, stamps, accel, gyro, *rest = packed
    return [cv.ImuReading(t_s, a, g, r, frame, stamp, absent, accel_status, gyro_status, receive_s=receive)
            for t_s, stamp, a, g, r, frame, absent, accel_status, gyro_status, receive
            in zip(t.tolist(), stamps.tolist(), accel, gyro, *rest, strict=True)]


def _pack_results(answers: list[Answer]) -> tuple[Any, ...]:
    results = [r for r in answers if isinstance(r, ProcessResult)]
    aiding = [(i, a.result.status, a.result.reason, a.result.normalised_innovation, a.result.origin,
               a.origin_lla) for i, a in enumerate(answers) if isinstance(a, AidingAnswer)]
    snapshots = [r.snapshot for r in results if r.snapshot is not None]
    return ([(r.status, r.reason, r.step_time_s) for r in results],
            [r.snapshot is not None for r in results],
            [(s.stamp_ns, s.t) for s in snapshots],
            np.array([s.x for s in snapshots]), np.array([s.p for s in snapshots]), aiding, len(answers))


def _unpack_results(packed: tuple[Any, ...]) -> list[Answer]:
    outcomes, has_snapshot, stamps, xs, ps, aiding, n = packed
    snapshots = iter([Snapshot(stamp, t, x, p) for (stamp, t), x, p in zip(stamps, xs, ps, strict=True)])
    results = [ProcessResult(status, reason, None, step_time, next(snapshots) if has else None)
               for (status, reason, step_time), has in zip(outcomes, has_snapshot, strict=True)]
    placed = {i: AidingAnswer(AidingResult(status, reason, ni, origin), lla)
              for i, status, reason, ni, origin, lla in aiding}
    return _merge(iter(results), placed, n)
