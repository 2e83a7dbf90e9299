"""``process_bag``: run the estimator over the IMU topic of a bag, offline, and write the result as a bag.

::

    process_bag INPUT --imu-topic /imu/data --params params/estimator.yaml --output OUT
                [--storage sqlite3|mcap] [--truth-topic T] [--csv F] [--plots DIR]
                [--overwrite] [--quiet]

``INPUT`` is a ROS 2 bag (directory with ``metadata.yaml``, sqlite3 or mcap; or a bare ``.db3`` /
``.mcap`` file) or a ROS 1 ``.bag`` file. Each IMU message goes through the same per-message logic
as the estimator node (:mod:`sins_ukf_ros.estimator_core`), configured from the same parameter
file, and the output bag ``OUT`` (ROS 2; storage ``--storage``, default the input's, sqlite3 for a
ROS 1 input) holds, at the input's receive times:

- the input IMU topic (copied; a ROS 1 message re-encoded as ROS 2);
- ``/odometry/filtered`` (nav_msgs/Odometry): what the node publishes for that message;
- with ``--truth-topic T`` (nav_msgs/Odometry, in the same world frame as the estimate): ``T``
  copied, and ``/odometry/error`` (nav_msgs/Odometry) at each estimate: position = estimate minus
  truth (world axes, m), orientation = ``q_est * conj(q_truth)`` (the rotation error about the
  world axes), twist = estimate minus truth (body axes), covariances those of the estimate, so the
  error and its own sigma travel together. Truth is interpolated linearly (orientation: nlerp) to
  the estimate's stamp; stamps outside the truth's span, or in a truth gap longer than
  ``--truth-max-gap`` seconds, get no error message.

The run is deterministic (same bag, same parameters: byte-identical messages). Every output (bag,
CSV, plots) is written to a temporary sibling and renamed into place only when the whole run
succeeds. Exit codes: 0 success, 1 a bad input or option (one line on stderr, ``process_bag:
error: ...``), 130 interrupted.
"""

from __future__ import annotations

import argparse
import collections
import gc
import io
import itertools
import math
import multiprocessing
import queue
import sys
import time
import typing
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import ConfigError, EstimatorConfig, load_parameter_mapping
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.bag_io import (
    IMU_TYPE,
    ODOMETRY_TYPE,
    ROS1,
    STORAGES,
    BagError,
    InputBag,
    OutputBag,
    atomic_write_bytes,
    check_output_path,
    imu_ros2,
    jazzy_typestore,
)
from sins_ukf_ros.estimator_core import (
    NODE_PARAMETERS,
    EstimatorRunner,
    ProcessResult,
    RunnerOptions,
    Snapshot,
    check_node_parameters,
    runner_options_from_parameters,
)

PROG = "process_bag"
ODOMETRY_TOPIC = "/odometry/filtered"
ERROR_TOPIC = "/odometry/error"


@dataclass
class NodeSetup:
    """What the estimator node takes from its parameter file (see ``EstimatorNode.__init__``)."""

    config: EstimatorConfig
    options: RunnerOptions
    world_frame: str
    base_link_frame: str


def load_node_setup(path: str | Path, section: str = "estimator") -> NodeSetup:
    """The estimator config, the runner options and the frames from the node's parameter file.

    The file is the node's own (``/**: ros__parameters: {...}`` or any key that applies to a node
    named ``section``, a file with one node of another name, or a flat mapping); the
    node-only keys are the node's :data:`~sins_ukf_ros.estimator_core.NODE_PARAMETERS`, with the
    node's defaults, and are checked with the node's own checks. Raises ``ConfigError``.
    """
    try:
        data = load_parameter_mapping(path, section)
    except ConfigError as error:
        if "no node" not in str(error):
            raise
        data = load_parameter_mapping(path, None)  # a file written for a node of another name
    try:
        config = EstimatorConfig.from_dict({k: v for k, v in data.items() if k not in NODE_PARAMETERS})
    except ConfigError as error:
        raise ConfigError(f"{path}: {error}") from None
    values = {name: data.get(name, default) for name, (default, _, _) in NODE_PARAMETERS.items()}
    try:
        check_node_parameters(values)
    except ConfigError as error:
        raise ConfigError(f"{path}: {error}") from None
    options = runner_options_from_parameters(values)
    return NodeSetup(config, options, values["world_frame"], values["base_link_frame"])


@dataclass
class TruthTrack:
    """A truth Odometry topic as arrays (header stamps ascending)."""

    t_ns: np.ndarray
    position: np.ndarray
    q: np.ndarray
    linear: np.ndarray
    angular: np.ndarray

    def at(self, t_ns: int, max_gap_ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """Truth interpolated to ``t_ns``; None outside the span or inside a long gap."""
        t = self.t_ns
        k = int(np.searchsorted(t, t_ns))
        if k < len(t) and t[k] == t_ns:
            return self.position[k], self.q[k], self.linear[k], self.angular[k]
        if k == 0 or k == len(t) or t[k] - t[k - 1] > max_gap_ns:
            return None
        a = (t_ns - t[k - 1]) / (t[k] - t[k - 1])
        q0, q1 = self.q[k - 1], self.q[k]
        if np.dot(q0, q1) < 0.0:
            q1 = -q1
        lerp = lambda x: (1.0 - a) * x[k - 1] + a * x[k]  # noqa: E731
        q = quat.normalize((1.0 - a) * q0 + a * q1)
        return lerp(self.position), q, lerp(self.linear), lerp(self.angular)


@dataclass
class Summary:
    """What a run did (printed by :meth:`text`)."""

    input: str
    input_format: str
    output: str
    storage: str
    imu_topic: str
    messages: int = 0
    published: int = 0
    status: Counter[str] = field(default_factory=Counter)
    rejected: Counter[str] = field(default_factory=Counter)
    events: Counter[str] = field(default_factory=Counter)
    first_stamp_ns: int | None = None
    last_stamp_ns: int | None = None
    final: cv.OdometryFields | None = None
    final_lla_deg: tuple[float, float, float] | None = None
    path_length_m: float = 0.0
    truth_topic: str | None = None
    truth_messages: int = 0
    errors_m: list[np.ndarray] = field(default_factory=list, repr=False)
    sigmas_m: list[np.ndarray] = field(default_factory=list, repr=False)
    elapsed_s: float = 0.0

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def text(self) -> str:
        out = io.StringIO()
        w = out.write
        w(f"input:      {self.input} ({self.input_format}), IMU topic {self.imu_topic}\n")
        w(f"output:     {self.output} ({self.storage})\n")
        duration = ((self.last_stamp_ns - self.first_stamp_ns) * 1e-9
                    if self.first_stamp_ns is not None and self.last_stamp_ns is not None else 0.0)
        rate = self.messages / self.elapsed_s if self.elapsed_s > 0 else float("nan")
        w(f"messages:   {self.messages} IMU messages over {duration:.3f} s of stamps, processed in "
          f"{self.elapsed_s:.2f} s ({rate:.0f} msg/s)\n")
        statuses = ", ".join(f"{k} {v}" for k, v in sorted(self.status.items()))
        w(f"answered:   {statuses or 'none'}; {self.published} odometry messages published\n")
        rejected = ", ".join(f"{k} {v}" for k, v in sorted(self.rejected.items())) or "none"
        w(f"rejected:   {self.rejected_total} ({rejected})\n")
        events = ", ".join(f"{k} {v}" for k, v in sorted(self.events.items()) if v) or "none"
        w(f"events:     {events}\n")
        if self.final is None:
            w("final:      no solution (the filter never initialised)\n")
        else:
            p = self.final.position
            cov = np.asarray(self.final.pose_covariance).reshape(6, 6)
            s = np.sqrt(np.diag(cov)[:3])
            w(f"final:      position ENU [{p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}] m, "
              f"sigma [{s[0]:.3f}, {s[1]:.3f}, {s[2]:.3f}] m; path length {self.path_length_m:.3f} m\n")
            if self.final_lla_deg is not None:
                lat, lon, h = self.final_lla_deg
                w(f"            lat {lat:.9f} deg, lon {lon:.9f} deg, h {h:.3f} m\n")
        if self.truth_topic is not None:
            w(f"truth:      {self.truth_topic}, {self.truth_messages} messages")
            if self.errors_m:
                e = np.array(self.errors_m)
                sig = np.array(self.sigmas_m)
                norm = np.linalg.norm(e, axis=1)
                inside = float(np.mean(np.all(np.abs(e) <= 3.0 * sig, axis=1))) * 100.0
                w(f", {len(e)} compared\n")
                w(f"error:      final [{e[-1, 0]:.3f}, {e[-1, 1]:.3f}, {e[-1, 2]:.3f}] m "
                  f"(|e| {norm[-1]:.3f} m), "
                  f"RMS {math.sqrt(float(np.mean(norm**2))):.3f} m, max {norm.max():.3f} m; "
                  f"within 3 sigma on all axes {inside:.1f} % of the time\n")
            else:
                w(", no estimate within its span\n")
        return out.getvalue()


class _Recorder:
    """Rows for the CSV and series for the plots."""

    COLUMNS = ("stamp_s", "status", "reason", "x_enu_m", "y_enu_m", "z_enu_m", "sigma_x_m", "sigma_y_m",
               "sigma_z_m", "qx", "qy", "qz", "qw", "vx_b_m_s", "vy_b_m_s", "vz_b_m_s",
               "truth_x_enu_m", "truth_y_enu_m", "truth_z_enu_m", "err_x_m", "err_y_m", "err_z_m")

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.rows: list[str] = []
        self.t: list[float] = []
        self.p: list[tuple[float, ...]] = []
        self.sigma: list[np.ndarray] = []
        self.truth_t: list[float] = []
        self.truth_p: list[np.ndarray] = []
        self.err: list[np.ndarray] = []
        self.err_sigma: list[np.ndarray] = []

    def add(self, stamp_ns: int, status: str, reason: str | None, fields: cv.OdometryFields | None,
            sigma: np.ndarray | None, truth_p: np.ndarray | None, err: np.ndarray | None) -> None:
        if not self.enabled:
            return
        t = stamp_ns * 1e-9
        cells = [f"{t:.9f}", status, reason or ""]
        if fields is not None and sigma is not None:
            cells += [repr(v) for v in fields.position] + [repr(float(v)) for v in sigma]
            cells += [repr(v) for v in fields.orientation] + [repr(v) for v in fields.linear]
            self.t.append(t)
            self.p.append(fields.position)
            self.sigma.append(sigma)
        else:
            cells += [""] * 13
        if truth_p is not None and err is not None and sigma is not None:
            cells += [repr(float(v)) for v in truth_p] + [repr(float(v)) for v in err]
            self.truth_t.append(t)
            self.truth_p.append(truth_p)
            self.err.append(err)
            self.err_sigma.append(sigma)
        else:
            cells += [""] * 6
        self.rows.append(",".join(cells))

    def csv_bytes(self) -> bytes:
        return ("\n".join((",".join(self.COLUMNS), *self.rows)) + "\n").encode()


def _plots(recorder: _Recorder, directory: Path, title: str) -> list[Path]:
    """PNG plots into ``directory`` (each written to a temporary name and renamed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory.mkdir(parents=True, exist_ok=True)
    written = []
    t = np.array(recorder.t)
    p = np.array(recorder.p).reshape(-1, 3)
    sigma = np.array(recorder.sigma).reshape(-1, 3)
    t0 = t[0] if len(t) else 0.0

    fig, (ax_xy, ax_z) = plt.subplots(1, 2, figsize=(12, 5))
    ax_xy.plot(p[:, 0], p[:, 1], label="estimate")
    if recorder.truth_p:
        tp = np.array(recorder.truth_p)
        ax_xy.plot(tp[:, 0], tp[:, 1], "--", label="truth")
        ax_z.plot(np.array(recorder.truth_t) - t0, tp[:, 2], "--", label="truth")
    ax_xy.set_xlabel("East x, m")
    ax_xy.set_ylabel("North y, m")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_title("trajectory, ENU (plan view)")
    ax_xy.legend()
    ax_z.plot(t - t0, p[:, 2], label="estimate")
    ax_z.fill_between(t - t0, p[:, 2] - 3 * sigma[:, 2], p[:, 2] + 3 * sigma[:, 2], alpha=0.25,
                      label="estimate +- 3 sigma")
    ax_z.set_xlabel(f"time since {t0:.3f} s, s")
    ax_z.set_ylabel("Up z, m")
    ax_z.set_title("height")
    ax_z.legend()
    fig.suptitle(title)
    fig.tight_layout()
    written.append(_save(fig, directory / "trajectory_enu.png"))
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    if recorder.err:
        te = np.array(recorder.truth_t) - t0
        e = np.array(recorder.err)
        s = np.array(recorder.err_sigma)
        name = "position_error.png"
        for i, axis in enumerate("xyz"):
            axes[i].plot(te, e[:, i], label="error (estimate - truth)")
            axes[i].fill_between(te, -3 * s[:, i], 3 * s[:, i], alpha=0.25, label="+- 3 sigma")
            axes[i].set_ylabel(f"{axis} (ENU), m")
        axes[0].set_title("position error with its 3-sigma band")
    else:
        name = "position_sigma.png"
        for i, axis in enumerate("xyz"):
            axes[i].fill_between(t - t0, -3 * sigma[:, i], 3 * sigma[:, i], alpha=0.25, label="+- 3 sigma")
            axes[i].set_ylabel(f"{axis} (ENU), m")
        axes[0].set_title("position 3-sigma band (no truth topic given)")
    axes[0].legend(loc="upper left")
    axes[-1].set_xlabel(f"time since {t0:.3f} s, s")
    fig.suptitle(title)
    fig.tight_layout()
    written.append(_save(fig, directory / name))
    plt.close(fig)
    return written


def _save(fig: Any, path: Path) -> Path:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100, metadata={"Software": None})
    atomic_write_bytes(path, buffer.getvalue())
    return path


def _read_truth(bag: InputBag, info: Any,
                world_frame: str) -> tuple[TruthTrack, list[tuple[Any, int, bytes]]]:
    """The truth topic ``info`` of ``bag`` as a track, and its raw messages to copy; raises
    :class:`BagError` if a pose is in another frame than ``world_frame``."""
    raws = list(bag.raw_messages([info]))
    stamps, pos, qs, lin, ang = [], [], [], [], []
    frames: set[str] = set()
    for conn, t_ns, raw in raws:
        msg = bag.decode(conn, raw, t_ns)
        values = cv.odometry_from_msg(msg)
        numbers = np.concatenate((values["position"], values["q"], values["linear"], values["angular"]))
        if not np.isfinite(numbers).all() or np.linalg.norm(values["q"]) == 0.0:
            continue  # a truth sample that cannot be compared with
        frames.add(str(msg.header.frame_id))
        stamps.append(int(values["stamp_ns"]))
        pos.append(values["position"])
        qs.append(quat.normalize(values["q"]))
        lin.append(values["linear"])
        ang.append(values["angular"])
    order = np.argsort(np.array(stamps, dtype=np.int64), kind="stable")
    arr = lambda x, n: np.array(x, dtype=float).reshape(-1, n)[order]  # noqa: E731
    if frames - {world_frame}:
        # Another frame (a robot's wheel odometry, a map): the difference would be reported as an
        # "error" that measures nothing.
        raise BagError(f"--truth-topic {info.name}: its poses are in frame(s) "
                       f"{', '.join(repr(f) for f in sorted(frames))}, the estimate's in {world_frame!r} "
                       f"(world_frame of --params): a truth must be in the estimator's world frame")
    track = TruthTrack(np.array(stamps, dtype=np.int64)[order], arr(pos, 3), arr(qs, 4), arr(lin, 3),
                       arr(ang, 3))
    return track, raws


PIPELINE_MIN_MESSAGES = 20_000
"""Below this many IMU messages, starting a second process costs more than it saves."""
PIPELINE_CHUNK = 500
"""Readings per exchange with the stepping process: large enough to amortise the exchange, small
enough that both processes stay busy."""
PIPELINE_AHEAD = 3
"""Chunks sent to the stepping process before the first answer is awaited (measured: see _chunks)."""

Item = tuple[int, bytes, Any, cv.ImuReading]
"""``(receive time ns, raw bytes, decoded message or None, reading)`` of one IMU message; the
message is kept only when it cannot be copied raw (a ROS 1 bag)."""


def _readings(bag: InputBag, info: Any, setup: NodeSetup) -> Iterator[Item]:
    """The IMU messages of ``info`` as readings: CDR read in place where the bag holds Jazzy CDR,
    else decoded by rosbags (a corrupt message raises as rosbags does)."""
    options, config = setup.options, setup.config
    args = (options.use_message_covariance, config.accel_noise_std_m_s2, config.gyro_noise_std_rad_s)
    for conn, t_ns, raw in bag.raw_messages([info]):
        copies_raw = bag.copies_raw_cdr(conn)
        reading = cv.imu_reading_from_cdr(raw, *args) if copies_raw else None
        msg = None
        if reading is None:
            msg = bag.decode(conn, raw, t_ns)
            reading = cv.imu_reading_from_msg(msg, *args)
        yield t_ns, raw, (None if copies_raw else msg), reading


@dataclass
class Totals:
    """What the stepping runner counted, once all messages went through."""

    rejected: dict[str, int]
    events: dict[str, int]
    final_lla: tuple[float, float, float] | None

    @classmethod
    def of(cls, runner: EstimatorRunner) -> Totals:
        e = runner.estimator
        lla = tuple(float(v) for v in e.solution().lla) if e.initialised else None
        return cls(runner.rejection_counts(), runner.event_counts(), lla)  # type: ignore[arg-type]


def _answered(chunks: Iterator[tuple[list[Item], list[ProcessResult]]],
              runner: EstimatorRunner) -> Iterator[tuple[Item, ProcessResult]]:
    """Each message with its answer, the outputs of a chunk's snapshots made at once (``runner``)."""
    for items, results in chunks:
        outputs = iter(runner.outputs_of([r.snapshot for r in results if r.snapshot is not None]))
        for item, result in zip(items, results, strict=True):
            if result.snapshot is not None:
                result.output = next(outputs)
            yield item, result


class _Steps:
    """Filter steps in this process, a chunk at a time."""

    def __init__(self, runner: EstimatorRunner) -> None:
        self._runner = runner
        self.totals: Totals | None = None

    def __enter__(self) -> _Steps:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def answers(self, items: Iterator[Item]) -> Iterator[tuple[Item, ProcessResult]]:
        return _answered(self._chunks(items), self._runner)

    def _chunks(self, items: Iterator[Item]) -> Iterator[tuple[list[Item], list[ProcessResult]]]:
        while chunk := list(itertools.islice(items, PIPELINE_CHUNK)):
            yield chunk, [self._runner.process_reading(item[3]) for item in chunk]
        self.totals = Totals.of(self._runner)


# Chunks cross between the processes as a few arrays and lists, not as objects per message:
# pickling a dataclass holding small arrays costs several microseconds a message.
def _pack_readings(readings: list[cv.ImuReading]) -> tuple[Any, ...]:
    return (np.array([r.t for r in readings]), np.array([r.stamp_ns for r in readings], dtype=np.int64),
            np.array([r.accel_b for r in readings]), np.array([r.gyro_b for r in readings]),
            [r.r for r in readings], [r.frame_id for r in readings], [r.absent for r in readings],
            [r.accel_covariance_status for r in readings], [r.gyro_covariance_status for r in readings])


def _unpack_readings(packed: tuple[Any, ...]) -> list[cv.ImuReading]:
    t, stamps, accel, gyro, *rest = packed
    return [cv.ImuReading(t_s, a, g, r, frame, stamp, absent, accel_status, gyro_status)
            for t_s, stamp, a, g, r, frame, absent, accel_status, gyro_status
            in zip(t.tolist(), stamps.tolist(), accel, gyro, *rest, strict=True)]


def _pack_results(results: list[ProcessResult]) -> tuple[Any, ...]:
    snapshots = [r.snapshot for r in results if r.snapshot is not None]
    return ([(r.status, r.reason, r.step_time_s) for r in results],
            [r.snapshot is not None for r in results],
            [(s.stamp_ns, s.t) for s in snapshots],
            np.array([s.x for s in snapshots]), np.array([s.p for s in snapshots]))


def _unpack_results(packed: tuple[Any, ...]) -> list[ProcessResult]:
    answers, has_snapshot, stamps, xs, ps = packed
    snapshots = iter([Snapshot(stamp, t, x, p) for (stamp, t), x, p in zip(stamps, xs, ps, strict=True)])
    return [ProcessResult(status, reason, None, step_time, next(snapshots) if has else None)
            for (status, reason, step_time), has in zip(answers, has_snapshot, strict=True)]


def _step_worker(setup: NodeSetup, tasks: Any, results: Any) -> None:
    """The stepping process: chunks of readings in, their results out, ``Totals`` at the end."""
    gc.freeze()  # what the fork inherited stays: full collections need not walk it (see main)
    runner = EstimatorRunner(setup.config, setup.options, defer_output=True)
    try:
        while (chunk := tasks.get()) is not None:
            readings = _unpack_readings(chunk)
            results.put(_pack_results([runner.process_reading(reading) for reading in readings]))
        results.put(Totals.of(runner))
    except Exception as error:  # reported by the parent, which owns the terminal
        results.put(BagError(f"estimator process failed: {type(error).__name__}: {error}"))
    except KeyboardInterrupt:
        pass


class _PipelinedSteps:
    """Filter steps in a second process, chunk ``k + 1`` stepping there while this process writes
    the outputs of chunk ``k``: the filter is sequential, the bag work beside it is not. Queues,
    not a pipe: each side's sends go out from a feeder thread, so neither blocks the other."""

    def __init__(self, setup: NodeSetup, runner: EstimatorRunner) -> None:
        self._setup = setup
        self._runner = runner
        self.totals: Totals | None = None

    def __enter__(self) -> _PipelinedSteps:
        methods = multiprocessing.get_all_start_methods()
        context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        self._tasks, self._results = context.Queue(), context.Queue()
        self._process = context.Process(target=_step_worker, args=(self._setup, self._tasks, self._results),
                                        daemon=True)
        self._process.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._tasks.cancel_join_thread()  # nothing left to deliver if the worker is gone
        self._process.join(timeout=5.0)
        if self._process.is_alive():
            self._process.kill()
            self._process.join()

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

    def answers(self, items: Iterator[Item]) -> Iterator[tuple[Item, ProcessResult]]:
        return _answered(self._chunks(items), self._runner)

    def _chunks(self, items: Iterator[Item]) -> Iterator[tuple[list[Item], list[ProcessResult]]]:
        pending: collections.deque[list[Item]] = collections.deque()
        while True:
            # Chunks queued ahead, so the worker does not wait while this process is slow on one
            # (2 ahead: 5100 msg/s, 3: 5350-5530, 4: 5330 on the 100 000-message benchmark).
            while len(pending) < PIPELINE_AHEAD and (chunk := list(itertools.islice(items, PIPELINE_CHUNK))):
                self._tasks.put(_pack_readings([item[3] for item in chunk]))
                pending.append(chunk)
            if not pending:
                break
            yield pending.popleft(), _unpack_results(self._receive())
        self._tasks.put(None)
        self.totals = self._receive()


def _progress(total: int, quiet: bool) -> Any:
    from tqdm import tqdm

    disable = quiet or not sys.stderr.isatty()
    return tqdm(total=total, unit="msg", file=sys.stderr, disable=disable, desc=PROG, mininterval=0.5)


def process(input_path: str | Path, imu_topic: str, params: str | Path, output: str | Path,
            storage: str | None = None, truth_topic: str | None = None, csv: str | Path | None = None,
            plots: str | Path | None = None, overwrite: bool = False, quiet: bool = False,
            truth_max_gap_s: float = 0.5, pipelined: bool = True) -> Summary:
    """Process a bag (see the module docstring); raises :class:`BagError` / ``ConfigError``.

    ``pipelined``: filter steps in a second process while this one reads and writes (for bags of
    at least ``PIPELINE_MIN_MESSAGES``); the output is the same either way."""
    started = time.perf_counter()
    output = Path(output)
    if storage is not None and storage not in STORAGES:
        raise BagError(f"--storage: unknown storage format {storage!r} (supported: {', '.join(STORAGES)})")
    setup: NodeSetup = load_node_setup(params)  # before touching any bag: a bad file fails fast
    with InputBag(input_path) as bag:
        imu_info = bag.topic(imu_topic, (IMU_TYPE,))
        truth_info = bag.topic(truth_topic, (ODOMETRY_TYPE,)) if truth_topic is not None else None
        if storage is None:
            storage = "sqlite3" if bag.format == ROS1 else bag.format
        check_output_path(output, overwrite)
        for extra in (csv, plots):
            if extra is not None and not Path(extra).parent.is_dir():
                raise BagError(f"{extra}: parent directory {Path(extra).parent} does not exist")
        summary = Summary(str(input_path), bag.format, str(output), storage, imu_info.name,
                          truth_topic=truth_info.name if truth_info else None)
        # Outputs are made here from the steps' snapshots, wherever the steps run.
        runner = EstimatorRunner(setup.config, setup.options, defer_output=True)
        recorder = _Recorder(csv is not None or plots is not None)
        truth: TruthTrack | None = None
        truth_raws: list[tuple[Any, int, bytes]] = []
        if truth_info is not None:
            truth, truth_raws = _read_truth(bag, truth_info, setup.world_frame)
            summary.truth_messages = len(truth_raws)
        max_gap_ns = round(truth_max_gap_s * 1e9)
        world_frame, child = setup.world_frame, setup.base_link_frame
        with OutputBag(output, storage, overwrite) as out:
            c_imu = out.add_topic(imu_info.name, IMU_TYPE)
            c_odom = out.add_topic(ODOMETRY_TOPIC, ODOMETRY_TYPE)
            c_truth = c_err = None
            if truth_info is not None:
                c_truth = out.add_topic(truth_info.name, ODOMETRY_TYPE)
                c_err = out.add_topic(ERROR_TOPIC, ODOMETRY_TYPE)
            truth_next = 0
            previous_position: np.ndarray | None = None
            readings = _readings(bag, imu_info, setup)
            stepper = (_PipelinedSteps(setup, runner) if pipelined and imu_info.count >= PIPELINE_MIN_MESSAGES
                       else _Steps(runner))
            with _progress(imu_info.count, quiet) as bar, stepper:
                for (t_ns, raw, msg, reading), answer in stepper.answers(readings):
                    while truth_next < len(truth_raws) and truth_raws[truth_next][1] <= t_ns:
                        t_conn, t_t, t_raw = truth_raws[truth_next]
                        _copy(bag, out, c_truth, t_conn, t_t, t_raw)
                        truth_next += 1
                    if msg is None:
                        out.write_raw(c_imu, t_ns, raw)
                    else:
                        out.write(c_imu, t_ns, imu_ros2(msg))
                    summary.messages += 1
                    summary.status[answer.status] += 1
                    stamp_ns = reading.stamp_ns
                    if stamp_ns and not answer.rejected:
                        summary.first_stamp_ns = stamp_ns if summary.first_stamp_ns is None else min(
                            summary.first_stamp_ns, stamp_ns)
                        summary.last_stamp_ns = stamp_ns if summary.last_stamp_ns is None else max(
                            summary.last_stamp_ns, stamp_ns)
                    fields = answer.output.odometry if answer.output is not None else None
                    sigma = truth_p = err = None
                    if answer.output is not None and fields is not None:
                        sec, nsec = answer.output.stamp_sec, answer.output.stamp_nanosec
                        out.write_raw(c_odom, t_ns, cv.odometry_cdr(fields, sec, nsec, world_frame, child))
                        summary.published += 1
                        summary.final = fields
                        position = np.array(fields.position)
                        if previous_position is not None:
                            summary.path_length_m += float(np.linalg.norm(position - previous_position))
                        previous_position = position
                        sigma = np.sqrt(np.diag(np.asarray(fields.pose_covariance).reshape(6, 6))[:3])
                        if truth is not None and c_err is not None:
                            sample = truth.at(stamp_ns, max_gap_ns)
                            if sample is not None:
                                truth_p = sample[0]
                                err_fields = _error_fields(fields, *sample)
                                err = np.array(err_fields.position)
                                out.write_raw(c_err, t_ns,
                                              cv.odometry_cdr(err_fields, sec, nsec, world_frame, child))
                                summary.errors_m.append(err)
                                summary.sigmas_m.append(sigma)
                    recorder.add(stamp_ns, answer.status, answer.reason, fields, sigma, truth_p, err)
                    bar.update(1)
            while truth_next < len(truth_raws):
                t_conn, t_t, t_raw = truth_raws[truth_next]
                _copy(bag, out, c_truth, t_conn, t_t, t_raw)
                truth_next += 1
            totals = stepper.totals
            summary.rejected = Counter({k: v for k, v in totals.rejected.items() if v})
            summary.events = Counter({k: v for k, v in totals.events.items() if v})
            if totals.final_lla is not None:
                lat, lon, h = totals.final_lla
                summary.final_lla_deg = (math.degrees(lat), math.degrees(lon), h)
            # Everything else first: the bag is renamed into place last, only if all succeeded.
            if csv is not None:
                atomic_write_bytes(Path(csv), recorder.csv_bytes())
            if plots is not None and recorder.t:
                _plots(recorder, Path(plots), f"{Path(input_path).name}: {imu_info.name}")
            out.commit()
    summary.elapsed_s = time.perf_counter() - started
    return summary


def _copy(bag: InputBag, out: OutputBag, connection: Any, src_conn: Any, t_ns: int, raw: bytes) -> None:
    if bag.copies_raw_cdr(src_conn):
        out.write_raw(connection, t_ns, raw)
    else:  # ROS 1 Odometry: the same fields in the ROS 2 form
        from rosbags.convert.converter import default_message

        msg = bag.decode(src_conn, raw, t_ns)
        values = cv.odometry_from_msg(msg)
        fields = cv.OdometryFields(
            position=tuple(values["position"]), orientation=cv.quaternion_to_xyzw(values["q"]),
            pose_covariance=tuple(values["pose_covariance"].reshape(36)), linear=tuple(values["linear"]),
            angular=tuple(values["angular"]), twist_covariance=tuple(values["twist_covariance"].reshape(36)))
        sec, nsec = cv.nanoseconds_to_stamp(int(values["stamp_ns"]))
        new = cv.fill_odometry(default_message(jazzy_typestore(), ODOMETRY_TYPE), fields, sec, nsec,
                               msg.header.frame_id, msg.child_frame_id)
        out.write(connection, t_ns, new)


def _error_fields(est: cv.OdometryFields, p_truth: np.ndarray, q_truth: np.ndarray, v_truth: np.ndarray,
                  w_truth: np.ndarray) -> cv.OdometryFields:
    """Estimate minus truth, as Odometry numbers (see the module docstring)."""
    q_est = cv.quaternion_from_xyzw(*est.orientation)
    dq = quat.normalize(quat.multiply(q_est, quat.conjugate(q_truth)))
    if dq[0] < 0.0:
        dq = -dq
    return cv.OdometryFields(
        position=tuple(float(v) for v in np.array(est.position) - p_truth),  # type: ignore[arg-type]
        orientation=cv.quaternion_to_xyzw(dq),
        pose_covariance=est.pose_covariance,
        linear=tuple(float(v) for v in np.array(est.linear) - v_truth),  # type: ignore[arg-type]
        angular=tuple(float(v) for v in np.array(est.angular) - w_truth),  # type: ignore[arg-type]
        twist_covariance=est.twist_covariance,
    )


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line (``prog: error: ...``, exit 2)."""

    def error(self, message: str) -> typing.NoReturn:
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog=PROG,
        description="Run the sins_ukf estimator over the IMU topic of a ROS 1 or ROS 2 bag and write a ROS 2 "
                    "bag with the IMU topic, /odometry/filtered and (with --truth-topic) the truth and "
                    "/odometry/error.")
    parser.add_argument("input", help="ROS 2 bag (directory, .db3 or .mcap) or ROS 1 .bag file")
    parser.add_argument("--imu-topic", default="/imu/data", help="sensor_msgs/Imu topic (default /imu/data)")
    parser.add_argument("--params", required=True,
                        help="the estimator node's parameter file (e.g. params/estimator.yaml)")
    parser.add_argument("--output", "-o", required=True, help="output ROS 2 bag directory (must not exist)")
    parser.add_argument("--storage", choices=STORAGES,
                        help="output storage (default: the input's; sqlite3 for a ROS 1 input)")
    parser.add_argument("--truth-topic", help="nav_msgs/Odometry ground truth in the estimate's world frame")
    parser.add_argument("--truth-max-gap", type=float, default=0.5, metavar="S",
                        help="no error across truth gaps longer than this, s (default 0.5)")
    parser.add_argument("--csv", help="also write one CSV row per IMU message here")
    parser.add_argument("--plots", help="also write PNG plots into this directory")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing output bag")
    parser.add_argument("--quiet", "-q", action="store_true", help="no progress bar, no summary")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    # The modules, the typestore and the parameters live as long as the run; frozen, the garbage
    # collector's full collections no longer walk them, which cost a third of the run time.
    gc.freeze()
    try:
        if not (math.isfinite(args.truth_max_gap) and args.truth_max_gap > 0):
            raise BagError(f"--truth-max-gap: {args.truth_max_gap!r} must be a positive number of seconds")
        summary = process(args.input, args.imu_topic, args.params, args.output, args.storage,
                          args.truth_topic, args.csv, args.plots, args.overwrite, args.quiet,
                          args.truth_max_gap)
    except (BagError, ConfigError) as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; no output written", file=sys.stderr)
        return 130
    except OSError as error:
        print(f"{PROG}: error: {error.filename or ''}: {error.strerror or error}", file=sys.stderr)
        return 1
    if not args.quiet:
        sys.stdout.write(summary.text())
        if summary.messages and summary.published == 0:
            sys.stdout.write("warning: no odometry was published (see 'answered' and 'rejected')\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
