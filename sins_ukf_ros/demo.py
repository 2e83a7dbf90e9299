"""The main job: the replay node's simulated ADIS16354 feeding the estimator node, scored against truth.

    python -m sins_ukf_ros.demo [--parts unaided aided] [--duration SECONDS] [--params params/estimator.yaml]
                                [--attitude multiplicative] [--replay-params params/replay.yaml]
                                [--rate-factor 1.0] [--outage 15 25]

Two parts, each with an estimator process of its own. Unaided: the paper's scenario, the IMU
alone (20 s by default). Aided: a car (the ``ground_vehicle`` trajectory, 2 s at rest, then
accelerating to 15 m/s and turning) with the replay node also publishing simulated GNSS fixes
(10 Hz), GNSS velocity and wheel odometry (50 Hz), and a GNSS outage (``--outage``, 15-25 s by
default) in its 30 s; the estimator fuses all three (``use_gnss_velocity``,
``use_wheel_odometry``). At the end, a table of both.

The estimator node runs as its own process, started the way ``ros2 run`` starts it
(``python -m sins_ukf_ros.estimator_node --ros-args --params-file ...``); the replay node and a
small scoring node run in this process. All of it in a ROS domain of its own with localhost
discovery (nothing else on the machine sees it or is seen): the user's ``ROS_DOMAIN_ID``, else one
reserved for this run (:mod:`sins_ukf_ros.ros_domain`), reliable QoS so that every message
counts. The replay node publishes ``imu/data`` and ``ground_truth/odometry`` paced by
``--rate-factor`` (1: real time); the estimator answers each IMU message on
``odometry/filtered``; the scorer pairs estimate and truth by stamp and reads the estimator's
``/diagnostics``. At the end of a part it prints what was sent, answered and rejected, and the position
error: final, RMS and largest, and how often the truth lay inside the published 3-sigma bounds;
in the aided part also each aiding input's counts, and the largest error inside the outage.

On a machine too busy for real time the replay waits for the estimator and the scorer rather than
overflow a queue (:class:`~sins_ukf_ros.demo_checks.FlowControl`), and says so. A part that does not
answer and score every IMU message ends the demo with exit code 1 and the causes
(:func:`~sins_ukf_ros.demo_checks.shortfalls`); it never ends silently.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from . import cdr
from .demo_checks import FlowControl, PartCounts, shortfalls
from .replay_core import AidingItem
from .replay_node import ReplayNode
from .ros_domain import domain_for_run

PARAMS = Path(__file__).resolve().parent.parent / "params"
QUEUE_DEPTH = 5000
MAX_IN_FLIGHT = 400
"""IMU messages the replay may be ahead of the odometry and truth the scorer has (0.49 s at 819.2 Hz):
far below every history's depth, so none overflows (:mod:`.demo_checks`), and below the 1 s an
aiding message may be stamped ahead of the estimator's newest IMU reading (``max(history_s,
max_gap_s)``; beyond it, refused as ``too_new``: measured with 1000, 10 of 149 fixes at
``--rate-factor 0`` beside two busy processes)."""
START_TIMEOUT_S = 60.0
"""How long the estimator node may take to come up (a start on a busy machine imports for seconds)."""
_TOO_OLD = (" (too_old: they reached the filter more than history_s after the IMU readings of their "
            "stamps; seen on a busy machine, where the estimator's aiding path falls behind its IMU path)")
SETTLE_S = 5.0
"""At the end, how long to wait for the last answers without any arriving, s."""
DEFAULT_DURATION_S = {"unaided": 20.0, "aided": 30.0}
AIDING_TOPICS = ("fix", "gnss/vel", "wheel/odometry")


@dataclass
class Part:
    """One run: its name, the estimator's and the replay's extra ``--ros-args``, and the GNSS
    outage ``(start_s, end_s)`` in data time (aided part only)."""

    name: str
    estimator_args: list[str]
    replay_args: list[str]
    outage_s: tuple[float, float] | None = None


def unaided_part(replay_params: Path) -> Part:
    return Part("unaided", [], ["--params-file", str(replay_params)])


def aided_part(outage_s: tuple[float, float]) -> Part:
    """A car with GNSS (position, velocity) and wheel odometry, every input reliable as the IMU is
    here; no replay file: params/replay.yaml's trajectory keys are the paper scenario's."""
    reliable_inputs = [arg for kind in ("fix", "gnss_velocity", "wheel_odometry")
                       for arg in ("-p", f"{kind}_qos:=reliable")]
    replay = ["-p", "trajectory.type:=ground_vehicle", "-p", "trajectory.initial_rest_s:=2.0",
              "-p", "publish_fix:=true", "-p", "publish_gnss_velocity:=true",
              "-p", "publish_wheel_odometry:=true",
              "-p", f"fix_outages_s:=[{float(outage_s[0])}, {float(outage_s[1])}]"]
    estimator = ["-p", "use_gnss_velocity:=true", "-p", "use_wheel_odometry:=true", *reliable_inputs]
    return Part("aided", estimator, replay, outage_s)


def _share_params() -> Path:
    """``params/`` of the source tree, or of the installed package (``share/sins_ukf_ros``)."""
    if PARAMS.is_dir():
        return PARAMS
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("sins_ukf_ros")) / "params"


class Scorer(Node):
    """Pairs ``odometry/filtered`` with ``ground_truth/odometry`` by stamp. Raw subscriptions, read
    in place (:func:`~sins_ukf_ros.cdr.odometry_position_from_cdr`): two deserialised Odometry
    messages per IMU reading cost more than the rest of this process under load."""

    def __init__(self, **kwargs) -> None:
        super().__init__("demo_scorer", **kwargs)
        qos = QoSProfile(depth=QUEUE_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        self.estimates: dict[int, tuple[tuple[float, ...], tuple[float, ...]]] = {}
        """Per stamp (ns): ENU position (m) and its variances (m^2)."""
        self.truth: dict[int, tuple[float, ...]] = {}
        self.diagnostics: dict[str, str] = {}
        self.create_subscription(Odometry, "odometry/filtered", self._on_estimate, qos, raw=True)
        self.create_subscription(Odometry, "ground_truth/odometry", self._on_truth, qos, raw=True)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:  # the last report of the estimator
        for status in msg.status:
            if status.name.startswith("estimator"):
                self.diagnostics = {kv.key: kv.value for kv in status.values}

    def _on_estimate(self, data: bytes) -> None:
        stamp_ns, position, variances = cdr.odometry_position_from_cdr(data)
        self.estimates[stamp_ns] = position, variances

    def _on_truth(self, data: bytes) -> None:
        stamp_ns, position, _ = cdr.odometry_position_from_cdr(data)
        self.truth[stamp_ns] = position

    def answered(self) -> int:
        """IMU messages whose odometry and truth have both arrived (at most: they may not pair)."""
        return min(len(self.estimates), len(self.truth))

    def paired(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Stamps (s), position errors (N, 3) m, position stds (N, 3) m, in stamp order."""
        stamps = sorted(set(self.estimates) & set(self.truth))
        t = np.array([s * 1e-9 for s in stamps])
        error = np.array([self.estimates[s][0] for s in stamps]).reshape(-1, 3) - np.array(
            [self.truth[s] for s in stamps]).reshape(-1, 3)
        sigma = np.sqrt(np.array([self.estimates[s][1] for s in stamps]).reshape(-1, 3))
        return t, error, sigma, np.array(stamps)


class PartFailedError(Exception):
    """A part that did not answer and score every IMU message: the message says what and why."""


def run(part: Part, duration_s: float, params: Path, rate_factor: float, mode: str,
        attitude: str) -> dict[str, float]:
    """Run ``part`` (an estimator process; replay, scorer here): its figures; raises
    :class:`PartFailedError` saying what fell short and why."""
    domain = domain_for_run()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    reliable = ["-p", "qos:=reliable", "-p", f"queue_depth:={QUEUE_DEPTH}"]
    estimator = subprocess.Popen(
        [sys.executable, "-m", "sins_ukf_ros.estimator_node", "--ros-args", "--params-file", str(params),
         *reliable, "-p", f"attitude:={attitude}", *part.estimator_args], env=env)
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    executor = SingleThreadedExecutor(context=context)
    nodes = []
    try:
        scorer = Scorer(context=context)
        replay = ReplayNode(context=context, autostart=False, cli_args=[
            "--ros-args", *part.replay_args, *reliable,
            "-p", f"duration_s:={float(duration_s)}", "-p", f"rate_factor:={float(rate_factor)}",
            "-p", f"mode:={mode}", "-p", "wait_for_subscribers:=1"])
        nodes = [scorer, replay]
        for node in nodes:
            executor.add_node(node)
        _wait_for_estimator(executor, replay, scorer, estimator)
        flow = FlowControl(lambda: replay.published - scorer.answered(), MAX_IN_FLIGHT)
        started = time.monotonic()
        replay.start(flow.items(replay.items(), lambda item: not isinstance(item, AidingItem)))
        while not replay.done.is_set() and estimator.poll() is None:
            executor.spin_once(timeout_sec=0.05)
        replay.stop()
        _wait_for_answers(executor, replay, scorer, estimator)
        wall_s = time.monotonic() - started
        return report(part, replay, scorer, wall_s, flow, estimator.poll())
    finally:
        estimator.terminate()
        try:
            estimator.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            estimator.kill()
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)


def _wait_for_estimator(executor: SingleThreadedExecutor, replay: ReplayNode, scorer: Scorer,
                        estimator: subprocess.Popen) -> None:
    """Until the estimator listens to imu/data and the scorer hears its odometry; raises
    :class:`PartFailedError` if it ends or is not there within :data:`START_TIMEOUT_S`."""
    deadline = time.monotonic() + START_TIMEOUT_S
    while (replay.imu_pub.get_subscription_count() < 1
           or scorer.count_publishers("odometry/filtered") < 1):
        if estimator.poll() is not None:
            raise PartFailedError(f"the estimator process ended at start-up (exit code "
                                  f"{estimator.returncode}): its own messages above say why")
        if time.monotonic() > deadline:
            raise PartFailedError(f"the estimator node did not come up within {START_TIMEOUT_S:g} s (no "
                                  "subscriber on imu/data, or no publisher on odometry/filtered)")
        executor.spin_once(timeout_sec=0.05)


def _wait_for_answers(executor: SingleThreadedExecutor, replay: ReplayNode, scorer: Scorer,
                      estimator: subprocess.Popen) -> None:
    """Reliable delivery: until every message is answered and the diagnostics have counted them all,
    the aiding messages too (or :data:`SETTLE_S` without progress, or the estimator ended)."""
    last_change, seen = time.monotonic(), None
    while time.monotonic() - last_change < SETTLE_S and estimator.poll() is None:
        executor.spin_once(timeout_sec=0.05)
        received = int(scorer.diagnostics.get("messages received", -1))
        aiding = [int(scorer.diagnostics.get(f"{replay.aiding_topics[kind]}: messages received", -1)) >= n
                  for kind, n in replay.aiding_published.items()]
        counts = (len(scorer.estimates), len(scorer.truth), received, sum(aiding))
        if counts != seen:
            seen, last_change = counts, time.monotonic()
        if (len(scorer.estimates) >= replay.published and len(scorer.truth) >= replay.published
                and received >= replay.published and all(aiding)):
            break


def _counts(replay: ReplayNode, scorer: Scorer, paired: int, flow: FlowControl,
            estimator_exit: int | None) -> PartCounts:
    diagnostics = scorer.diagnostics

    def count(key: str) -> int | None:
        return int(diagnostics[key]) if key in diagnostics else None

    rejected = {key.split(": ", 1)[1]: value for key, value in diagnostics.items()
                if key.startswith("rejected: ") and value != "0"}
    return PartCounts(replay.published, count("messages received"), count("odometry published"),
                      count("messages rejected"), len(scorer.estimates), len(scorer.truth), paired,
                      estimator_exit, rejected, flow.gave_up,
                      count("stepped after a hold (no odometry of their own)") or 0)


def report(part: Part, replay: ReplayNode, scorer: Scorer, wall_s: float, flow: FlowControl,
           estimator_exit: int | None = None) -> dict[str, float]:
    """Print the part's counts and errors; returns its figures (m, %). Raises :class:`PartFailedError`
    (after the counts) when not every IMU message was answered and paired, saying why."""
    diagnostics = scorer.diagnostics
    t, error, sigma, _ = scorer.paired()
    aiding = "".join(f", {n} {replay.aiding_topics[kind]}" for kind, n in replay.aiding_published.items())
    counts = _counts(replay, scorer, len(t), flow, estimator_exit)
    print(f"{part.name}: replay -> estimator: {diagnostics.get('states', '?')} states (imu_role "
          f"{diagnostics.get('imu_role', '?')}), {replay.published} IMU messages{aiding} "
          f"over {t[-1] - t[0] if len(t) else 0.0:.1f} s of data in {wall_s:.1f} s wall")
    print(f"  estimator received {diagnostics.get('messages received', '?')}, published "
          f"{diagnostics.get('odometry published', '?')}, rejected "
          f"{diagnostics.get('messages rejected', '?')} {counts.rejected_by_reason or ''}".rstrip())
    for topic in AIDING_TOPICS if replay.aiding_published else ():
        refused = {key.rsplit(": ", 1)[1]: int(value) for key, value in diagnostics.items()
                   if key.startswith(f"{topic}: refused: ") and value != "0"}
        print(f"  {topic}: received {diagnostics.get(f'{topic}: messages received', '?')}, applied "
              f"{diagnostics.get(f'{topic}: applied', '?')}, gated {diagnostics.get(f'{topic}: gated', '?')}"
              f"{f', refused {refused}' if refused else ''}{_TOO_OLD if 'too_old' in refused else ''}")
    print(f"  scorer received {len(scorer.estimates)} odometry, {len(scorer.truth)} truth; paired {len(t)}")
    print(f"  median filter step {diagnostics.get('median step time (ms)', '?')} ms, covariance repairs "
          f"{diagnostics.get('covariance repairs', '?')}")
    pacing = flow.summary(t[-1] - t[0] if len(t) else 0.0, wall_s)
    if pacing:
        print(pacing)
    problems = shortfalls(counts, QUEUE_DEPTH)
    if not len(t):
        raise PartFailedError("no odometry paired with truth, nothing to score: " + "; ".join(problems))
    figures = _figures(part, t, error, sigma)
    if problems:
        raise PartFailedError("not every IMU message was answered and scored: " + "; ".join(problems))
    return figures


def _figures(part: Part, t: np.ndarray, error: np.ndarray, sigma: np.ndarray) -> dict[str, float]:
    """Print and return the position errors (m) and how often truth was inside 3 sigma (%)."""
    norm = np.linalg.norm(error, axis=1)
    inside = np.all(np.abs(error) <= 3 * sigma, axis=1)
    figures = {"final": norm[-1], "rms": np.sqrt(np.mean(norm**2)), "largest": norm.max(),
               "inside": 100 * inside.mean()}
    print(f"  position error (ENU, m): final {norm[-1]:.3f} "
          f"[{error[-1, 0]:+.3f}, {error[-1, 1]:+.3f}, {error[-1, 2]:+.3f}], "
          f"RMS {figures['rms']:.3f}, largest {figures['largest']:.3f}")
    print(f"  final 1-sigma (m): [{sigma[-1, 0]:.3f}, {sigma[-1, 1]:.3f}, {sigma[-1, 2]:.3f}]; "
          f"truth inside 3 sigma on every axis in {figures['inside']:.1f} % of epochs")
    if part.outage_s is not None:
        figures.update(_outage_figures(part.outage_s, t - t[0], norm, sigma, inside))
    return figures


def _outage_figures(outage_s: tuple[float, float], t_s: np.ndarray, norm: np.ndarray, sigma: np.ndarray,
                    inside: np.ndarray) -> dict[str, float]:
    """Print and return the errors inside the GNSS outage (``t_s`` data time from the first IMU
    message, s; errors m)."""
    start, end = outage_s
    during = (t_s >= start) & (t_s <= end)
    if not during.any():
        print(f"  no GNSS outage in the data (it is at {start:g}-{end:g} s)")
        return {}
    k = np.flatnonzero(during)[-1]
    print(f"  through the GNSS outage {start:g}-{end:g} s: largest error {norm[during].max():.3f} m, at its "
          f"end {norm[k]:.3f} m (1-sigma [{sigma[k, 0]:.3f}, {sigma[k, 1]:.3f}, {sigma[k, 2]:.3f}]); truth "
          f"inside 3 sigma in {100 * inside[during].mean():.1f} % of its epochs")
    return {"outage_largest": norm[during].max(), "outage_end": norm[k]}


def summary(figures: dict[str, dict[str, float]]) -> None:
    """The parts side by side."""
    rows = (("final position error, m", "final", ".3f"), ("RMS position error, m", "rms", ".3f"),
            ("largest position error, m", "largest", ".3f"),
            ("largest error in the GNSS outage, m", "outage_largest", ".3f"),
            ("truth inside 3 sigma, % of epochs", "inside", ".1f"))
    names = list(figures)
    print(f"{'':36}" + "".join(f"{name:>10}" for name in names))
    for label, key, fmt in rows:
        cells = [format(figures[n][key], fmt) if key in figures[n] else "-" for n in names]
        print(f"{label:36}" + "".join(f"{cell:>10}" for cell in cells))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    params = _share_params()
    parser.add_argument("--parts", nargs="+", choices=("unaided", "aided"), default=["unaided", "aided"],
                        help="which parts to run (default both)")
    parser.add_argument("--duration", type=float,
                        help="seconds of data of each part (default 20 unaided, 30 aided)")
    parser.add_argument("--params", type=Path, default=params / "estimator.yaml",
                        help="estimator parameter file (default params/estimator.yaml, the node's defaults; "
                             "params/paper_28.yaml is the study's 28-state filter)")
    parser.add_argument("--replay-params", type=Path, default=params / "replay.yaml",
                        help="replay parameter file of the unaided part (default params/replay.yaml)")
    parser.add_argument("--rate-factor", type=float, default=1.0,
                        help="1: real time (default); 2: twice as fast; 0: as fast as possible")
    parser.add_argument("--mode", choices=("real", "ideal", "perfect"), default="real",
                        help="sensor model of the simulated ADIS16354 (default real: eq. 7)")
    parser.add_argument("--attitude", choices=("multiplicative", "additive"), default="multiplicative",
                        help="attitude treatment (default multiplicative, the library's; the parameter "
                             "file's own value is the paper's additive one)")
    parser.add_argument("--outage", type=float, nargs=2, default=[15.0, 25.0], metavar=("START", "END"),
                        help="the aided part's GNSS outage, s of data (default 15 25)")
    args = parser.parse_args(argv)
    parts = {"unaided": unaided_part(args.replay_params), "aided": aided_part(tuple(args.outage))}
    figures = {}
    for name in args.parts:
        duration = args.duration if args.duration is not None else DEFAULT_DURATION_S[name]
        try:
            figures[name] = run(parts[name], duration, args.params, args.rate_factor, args.mode,
                                args.attitude)
        except PartFailedError as failure:
            print(f"demo: the {name} part failed: {failure}", file=sys.stderr)
            sys.exit(1)
    if len(figures) > 1:
        summary(figures)


if __name__ == "__main__":
    main()
