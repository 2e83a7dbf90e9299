"""Faults on the ROS graph, launch-free: each scenario runs, then prints what it observed.

    .venv/bin/python bench/faults.py [--scenario NAME ...] [--burst 10000] [--domain N]

Scenarios (each returns a dict of observations; ``test/test_ros_faults.py`` runs the same
functions with smaller sizes and asserts on them):

- ``publisher_restart``: the IMU publisher (its node) is destroyed and a new one comes back,
  once after a 0.3 s stamp gap (sub-stepped: max_step_s 0.05) and once after 5 s (> max_gap_s 1:
  re-initialised at the last position). What /diagnostics said during and after the outage.
- ``estimator_restart``: the estimator runs as its own process (``python -m
  sins_ukf_ros.estimator_node``, as ``ros2 run`` would); it is killed (SIGKILL) mid-stream and
  started again; does the new one re-initialise cleanly from its parameters?
- ``burst``: ``--burst`` Imu messages published at once (no pacing) into an estimator process with
  its default QoS (sensor_data, best effort, depth 50), then paced messages again: messages sent,
  received by the node (its /diagnostics count), odometry received here; latency before and
  after. DDS drops are invisible to the node: the difference sent - received is the count.
- ``invalid_parameters``: invalid values set through the parameter service while messages flow:
  refused with a reason, old values kept, no message lost.

Everything runs on one ROS domain with localhost discovery (``--domain``; default ROS_DOMAIN_ID, else
one reserved for this run, :mod:`sins_ukf_ros.ros_domain`).

``--table``: the filter's faults instead (no ROS; :mod:`sins_ukf_core.sim.faults`, about 20 s), one
row each: the fault, what the filter did (the counts it made that the clean run did not), the
recovery time, and the share of epochs with the truth inside the published 3 sigma from the fault on
beside the clean run's over the same epochs; ``--write`` puts the table into docs/reliability.md.
"""

from __future__ import annotations

import argparse
import math
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "test")]

from ros_helpers import isolate_environment, ros_context, spin_until  # noqa: E402

from sins_ukf_core.sim.faults import Fault, FaultRun, fault_run  # noqa: E402
from sins_ukf_ros import conversions as cv  # noqa: E402
from sins_ukf_ros.estimator_node import EstimatorNode  # noqa: E402
from sins_ukf_ros.ros_domain import domain_for_run  # noqa: E402

RELIABLE = QoSProfile(depth=20_000, reliability=ReliabilityPolicy.RELIABLE)
START_NS = 1_700_000_000 * 10**9
DT_NS = 10_000_000  # 100 Hz stamps
MATCH_SETTLE_S = 0.5  # after our side of discovery matched, for the other side (see _matched)


def _imu(stamp_ns: int, accel=(0.5, 0.0, 9.81)) -> Imu:
    return cv.fill_imu(Imu(), accel, (0.0, 0.0, 0.01), *cv.nanoseconds_to_stamp(stamp_ns), "imu_link")


class Listener:
    """A peer node: records odometry (with its arrival time) and the latest /diagnostics values."""

    def __init__(self, context: Any, executor: Any, name: str = "fault_listener") -> None:
        self.node = rclpy.create_node(name, context=context)
        self.executor = executor
        self.odometry: list[tuple[float, Odometry]] = []
        self.diagnostics: list[dict[str, str]] = []
        self.levels: list[tuple[int, str]] = []
        self.odometry_subscription = self.node.create_subscription(
            Odometry, "odometry/filtered", lambda m: self.odometry.append((time.perf_counter(), m)), RELIABLE)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 100)
        executor.add_node(self.node)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        status = msg.status[0]
        self.diagnostics.append({kv.key: kv.value for kv in status.values})
        self.levels.append((status.level[0] if isinstance(status.level, bytes) else int(status.level),
                            status.message))

    def spin(self, seconds: float) -> None:
        spin_until(self.executor, lambda: False, timeout_s=seconds)

    def diagnostics_after(self, count: int, timeout_s: float = 5.0) -> dict[str, str]:
        spin_until(self.executor, lambda: len(self.diagnostics) > count, timeout_s=timeout_s)
        return self.diagnostics[-1] if self.diagnostics else {}


def _position(msg: Odometry) -> np.ndarray:
    p = msg.pose.pose.position
    return np.array([p.x, p.y, p.z])


def _all_finite(messages: list[Odometry]) -> bool:
    return all(all(np.isfinite(v).all() for v in cv.odometry_from_msg(m).values()) for m in messages)


# --- publisher dies and comes back --------------------------------------------------------------
def publisher_restart(domain: int, per_segment: int = 50) -> dict[str, Any]:
    """Three publisher lives: stamps continue after gaps of 0.3 s, then 5 s."""
    with ros_context(domain) as (context, executor):
        node = EstimatorNode(context=context, parameter_overrides=[
            Parameter("qos", value="reliable"), Parameter("diagnostics_period_s", value=0.2)])
        executor.add_node(node)
        listener = Listener(context, executor)
        stamp = START_NS
        sent = 0
        out: dict[str, Any] = {}
        levels_before_outage = 0
        for life, gap_s in enumerate((0.0, 0.3, 5.0)):
            publisher_node = rclpy.create_node(f"imu_publisher_{life}", context=context)
            executor.add_node(publisher_node)
            pub = publisher_node.create_publisher(Imu, "imu/data", RELIABLE)
            if not spin_until(executor, lambda pub=pub: pub.get_subscription_count() == 1, timeout_s=10.0):
                raise RuntimeError("estimator did not match the new publisher")
            stamp += round(gap_s * 1e9) if life else 0
            before = len(listener.odometry)
            last_before = _position(listener.odometry[-1][1]) if listener.odometry else None
            for k in range(per_segment):
                pub.publish(_imu(stamp + k * DT_NS))
                sent += 1
                spin_until(executor, lambda n=sent: node.runner.counters["received"] >= n, timeout_s=2.0)
            stamp += (per_segment - 1) * DT_NS
            spin_until(executor, lambda n=sent: len(listener.odometry) >= n, timeout_s=5.0)
            if life:
                first_after = _position(listener.odometry[before][1])
                out[f"gap {gap_s:g} s: status"] = ("reinitialised" if gap_s > node.runner.config.max_gap_s
                                                   else "sub-stepped")
                out[f"gap {gap_s:g} s: position jump at resume (m)"] = float(np.linalg.norm(first_after
                                                                                            - last_before))
            # the publisher dies (its node is destroyed) and the graph notices
            executor.remove_node(publisher_node)
            publisher_node.destroy_node()
            spin_until(executor, lambda: node.imu_sub.get_publisher_count() == 0, timeout_s=10.0)
            levels_before_outage = len(listener.levels)
            listener.spin(0.5)  # an outage of 0.5 s wall time: /diagnostics goes stale
            out.setdefault("diagnostics during an outage", sorted({m for _, m in
                                                                   listener.levels[levels_before_outage:]}))
        values = listener.diagnostics_after(len(listener.diagnostics))
        odometry = [m for _, m in listener.odometry]
        out.update({
            "messages sent": sent, "received by the node": node.runner.counters["received"],
            "odometry received": len(odometry), "all odometry finite": _all_finite(odometry),
            "diagnostics: sub-stepped intervals": int(values.get("sub-stepped intervals", -1)),
            "diagnostics: reinitialisations": int(values.get("reinitialisations", -1)),
            "diagnostics: messages rejected": int(values.get("messages rejected", -1)),
        })
        return out


# --- the estimator process is killed and restarted ----------------------------------------------
def _start_estimator(domain: int, *ros_args: str) -> subprocess.Popen:
    env = dict(isolate_environment(domain), PYTHONPATH=str(ROOT))
    command = [sys.executable, "-m", "sins_ukf_ros.estimator_node", "--ros-args", "--params-file",
               str(ROOT / "params" / "estimator.yaml"), *ros_args, "--log-level", "warn"]
    return subprocess.Popen(command, env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


def _endpoints(listener: Listener) -> set[bytes]:
    node = listener.node
    return ({bytes(i.endpoint_gid) for i in node.get_subscriptions_info_by_topic("imu/data")}
            | {bytes(i.endpoint_gid) for i in node.get_publishers_info_by_topic("odometry/filtered")})


def _matched(listener: Listener, pub: Any, old: set[bytes] | frozenset[bytes] = frozenset(),
             timeout_s: float = 30.0) -> bool:
    """A new estimator process is up: its imu/data reader and odometry writer are in the graph (endpoints
    not in ``old``: a killed process stays in the graph until its DDS lease ends), our publisher has
    matched every imu/data reader the graph shows and our odometry reader every odometry writer.

    Matching is per side: the estimator's odometry writer matches our reader when *it* receives our
    discovery data, which we cannot observe. A reliable writer keeps only what it wrote after it
    matched, so a first odometry published before that is lost (seen once in CI, 39 of 40). The
    settle time after our side matched covers the other side's discovery, which arrives in the same
    exchange, usually within milliseconds."""
    def ready() -> bool:
        new = _endpoints(listener) - old
        readers = listener.node.count_subscribers("imu/data")
        writers = listener.node.count_publishers("odometry/filtered")
        return (len(new) >= 2 and pub.get_subscription_count() == readers
                and listener.odometry_subscription.get_publisher_count() == writers)
    if not spin_until(listener.executor, ready, timeout_s=timeout_s):
        return False
    listener.spin(MATCH_SETTLE_S)
    return True


def estimator_restart(domain: int, per_life: int = 100, wait_for_death: bool = True) -> dict[str, Any]:
    with ros_context(domain) as (context, executor):
        listener = Listener(context, executor)
        pub = listener.node.create_publisher(Imu, "imu/data", RELIABLE)
        out: dict[str, Any] = {}
        stamp = START_NS
        old: set[bytes] = set()
        for life in range(2):
            started = time.perf_counter()
            process = _start_estimator(domain, "-p", "qos:=reliable", "-p", "queue_depth:=1000")
            try:
                if not _matched(listener, pub, old):
                    raise RuntimeError("estimator process did not come up")
                out[f"life {life}: start-up to matched (s)"] = round(time.perf_counter() - started, 2)
                before = len(listener.odometry)
                for _ in range(per_life):
                    pub.publish(_imu(stamp))
                    stamp += DT_NS
                    listener.spin(0.002)
                spin_until(executor, lambda b=before: len(listener.odometry) >= b + per_life, timeout_s=10.0)
                mine = [m for _, m in listener.odometry[before:]]
                out[f"life {life}: odometry / sent"] = f"{len(mine)} / {per_life}"
                if mine:
                    out[f"life {life}: first position (m)"] = np.round(_position(mine[0]), 9).tolist()
                    out[f"life {life}: last position (m)"] = np.round(_position(mine[-1]), 4).tolist()
                out[f"life {life}: finite"] = _all_finite(mine)
                if life == 0:  # messages sent while the estimator is dead: nobody takes them
                    old = _endpoints(listener)
                    process.send_signal(signal.SIGKILL)
                    process.wait(timeout=10)
                    out["killed: exit code"] = process.returncode
                    if wait_for_death:  # DDS notices a killed participant only when its lease ends
                        killed = time.perf_counter()
                        gone = spin_until(executor, lambda: pub.get_subscription_count() == 0, timeout_s=60.0)
                        out["graph noticed the death after (s)"] = (round(time.perf_counter() - killed, 1)
                                                                    if gone else "not within 60 s")
                    for _ in range(20):
                        pub.publish(_imu(stamp))
                        stamp += DT_NS
                    out["sent while dead"] = 20
            finally:
                if process.poll() is None:
                    process.terminate()
                    process.wait(timeout=20)
        return out


# --- a burst of messages at once ------------------------------------------------------------------
def _latencies(listener: Listener, pub: Any, stamp: int, count: int) -> tuple[list[float], int]:
    """Publish ``count`` messages one by one (waiting for each odometry); returns the latencies (s)."""
    out = []
    for _ in range(count):
        before = len(listener.odometry)
        sent = time.perf_counter()
        pub.publish(_imu(stamp))
        stamp += DT_NS
        if spin_until(listener.executor, lambda b=before: len(listener.odometry) > b, timeout_s=2.0):
            out.append(listener.odometry[-1][0] - sent)
    return out, stamp


def burst(domain: int, size: int = 10_000, probes: int = 50) -> dict[str, Any]:
    with ros_context(domain) as (context, executor):
        listener = Listener(context, executor)
        pub = listener.node.create_publisher(Imu, "imu/data", RELIABLE)
        process = _start_estimator(domain, "-p", "diagnostics_period_s:=0.5")  # default QoS: sensor_data, 50
        try:
            if not _matched(listener, pub):
                raise RuntimeError("estimator process did not come up")
            stamp = START_NS
            before, stamp = _latencies(listener, pub, stamp, probes)
            odometry_before = len(listener.odometry)
            started = time.perf_counter()
            for _ in range(size):
                pub.publish(_imu(stamp))
                stamp += DT_NS
            publish_s = time.perf_counter() - started
            # let the node drain what it got: quiet for 1 s
            while True:
                count = len(listener.odometry)
                listener.spin(1.0)
                if len(listener.odometry) == count:
                    break
            drained_s = time.perf_counter() - started
            burst_odometry = len(listener.odometry) - odometry_before
            after, stamp = _latencies(listener, pub, stamp, probes)
            values = listener.diagnostics_after(len(listener.diagnostics), timeout_s=3.0)
            alive = process.poll() is None
        finally:
            if process.poll() is None:
                process.terminate()
            output = process.communicate(timeout=20)[0]
        received = int(values.get("messages received", -1))
        sent = 2 * probes + size
        return {
            "burst size": size, "published in (s)": round(publish_s, 3),
            "drained after (s)": round(drained_s, 2), "estimator alive after the burst": alive,
            "sent in total (probes + burst)": sent, "received by the node (its diagnostics)": received,
            "dropped before the node (DDS)": sent - received,
            "odometry published (its diagnostics)": int(values.get("odometry published", -1)),
            "stepped after a hold (its diagnostics)": int(
                values.get("stepped after a hold (no odometry of their own)", -1)),
            "odometry of the burst received here": burst_odometry,
            "messages rejected by the node": int(values.get("messages rejected", -1)),
            "reinitialisations": int(values.get("reinitialisations", -1)),
            # the drops the node can see: readings missing between those it got
            "missed readings (its diagnostics)": int(values.get("missed readings", -1)),
            "latency before, median (ms)": round(1e3 * statistics.median(before), 2) if before else math.nan,
            "latency after, median (ms)": round(1e3 * statistics.median(after), 2) if after else math.nan,
            "probes answered before / after": f"{len(before)} / {len(after)} of {probes}",
            "estimator output tail": output.strip().splitlines()[-3:],
        }


# --- invalid parameters at run time ----------------------------------------------------------------
INVALID_CHANGES = [
    ("max_gap_s", 7200.0), ("max_gap_s", 3600.0), ("accel_noise_std_m_s2", -1.0), ("integrator", "euler"),
    ("initial_rpy_deg", [0.0, 1.0]), ("publish_divider", 0), ("qos", "reliable"), ("max_gap_s", math.nan),
    ("gyro_noise_std_rad_s", math.inf), ("filter_states", 17),
    # half of a change of formulation: each count belongs to one imu_role, so alone either is refused
    ("filter_states", 28), ("imu_role", "measurement"),
]
"""Changes ``invalid_parameters`` sets one at a time, every fifth message (12 in its 60)."""


def invalid_parameters(domain: int, messages: int = 60) -> dict[str, Any]:
    with ros_context(domain) as (context, executor):
        node = EstimatorNode(context=context, parameter_overrides=[Parameter("qos", value="reliable")])
        executor.add_node(node)
        listener = Listener(context, executor)
        pub = listener.node.create_publisher(Imu, "imu/data", RELIABLE)
        client = listener.node.create_client(SetParameters, "/estimator/set_parameters")
        spin_until(executor, lambda: pub.get_subscription_count() == 1 and client.service_is_ready(), 10.0)
        before = {n: node.get_parameter(n).value for n, _ in INVALID_CHANGES}
        config_before = node.runner.config.to_dict()
        refused: dict[str, str] = {}
        changes = iter(INVALID_CHANGES)
        for k in range(messages):
            pub.publish(_imu(START_NS + k * DT_NS))
            if k % 5 == 2:
                change = next(changes, None)
                if change is not None:
                    name, value = change
                    message = Parameter(name, value=value).to_parameter_msg()
                    request = SetParameters.Request(parameters=[message])
                    future = client.call_async(request)
                    spin_until(executor, future.done, 5.0)
                    result = future.result().results[0]
                    refused[f"{name}={value!r}"] = ("ACCEPTED" if result.successful
                                                    else f"refused: {result.reason[:90]}")
            spin_until(executor, lambda n=k + 1: len(listener.odometry) >= n, 2.0)
        after = {n: node.get_parameter(n).value for n, _ in INVALID_CHANGES}
        out: dict[str, Any] = dict(refused)
        out.update({"parameters unchanged": before == after,
                    "config unchanged": node.runner.config.to_dict() == config_before,
                    "odometry / sent": f"{len(listener.odometry)} / {messages}",
                    "all finite": _all_finite([m for _, m in listener.odometry])})
        return out


GV = "gnss_velocity"
FILTER_FAULTS = (
    # (what, motion, aid, fault); still faults from 20 s, driving ones from 30 s (the drive under way)
    ("gyro burst 3 rad/s, 1 s", "still", GV, Fault("gyro_burst", 20.0, 1.0, 3.0)),
    ("gyro burst 3 rad/s, 1 s", "driving", GV, Fault("gyro_burst", 30.0, 1.0, 3.0)),
    ("gyro burst 3 rad/s, 1 s", "driving", "wheel", Fault("gyro_burst", 30.0, 1.0, 3.0)),
    ("accelerometer burst 150 m/s^2, 1 s", "still", GV, Fault("accel_burst", 20.0, 1.0, 150.0)),
    ("accelerometer burst 150 m/s^2, 1 s", "driving", GV, Fault("accel_burst", 30.0, 1.0, 150.0)),
    ("accelerometer burst 150 m/s^2, 1 s", "driving", "wheel", Fault("accel_burst", 30.0, 1.0, 150.0)),
    ("one IMU stamp 2 s ahead", "still", GV, Fault("stamp_outlier", 20.0, 0.0, 2.0)),
    ("one IMU stamp 1e6 s ahead", "still", GV, Fault("stamp_outlier", 20.0, 0.0, 1e6)),
    ("one IMU stamp 5 s behind", "still", GV, Fault("stamp_outlier", 20.0, 0.0, -5.0)),
    ("clock step +30 s that stays (all stamps)", "driving", GV, Fault("clock_step", 30.0, 0.0, 30.0)),
    ("clock step -1 h that stays (recordings joined)", "still", GV,
     Fault("clock_step", 20.0, 0.0, -3600.0)),
    ("readings' covariance 1e20 I for 1 s", "still", GV, Fault("reading_covariance", 20.0, 1.0, 1e20)),
    ("fixes 50 m east for 5 s (in range)", "still", GV, Fault("fix_glitch", 20.0, 5.0, 50.0)),
    ("fixes 50 m east for 5 s (in range)", "driving", GV, Fault("fix_glitch", 30.0, 5.0, 50.0)),
    ("fixes declaring 1e16 I m^2 for 5 s", "still", GV, Fault("fix_covariance", 20.0, 5.0, 1e16)),
    ("fixes declaring an indefinite covariance for 5 s", "still", GV,
     Fault("fix_indefinite", 20.0, 5.0, 1.0)),
    ("wheel speeds declaring a std of -0.05 m/s for 5 s", "driving", "wheel",
     Fault("wheel_negative_std", 30.0, 5.0, 0.05)),
    ("first fix at latitude 91 deg (datum and start: first_fix)", "still", GV,
     Fault("first_fix_latitude", 0.0, 0.0, 91.0)),
)
"""The filter's fault scenarios of ``--table`` (:mod:`sins_ukf_core.sim.faults`)."""


def _counts(run: FaultRun) -> dict[str, int]:
    """Every count of a run's estimator (its own, per aiding sensor, the health monitor's) by name."""
    e = run.estimator
    counts = dict(e.counters)
    counts |= {f"{sensor} {name}": n for sensor, c in e.aiding_counters.items() for name, n in c.items()}
    return counts | {f"health {name}": n for name, n in e.health_counters.items()}


def _recovery_s(run: FaultRun, clean: FaultRun, end_s: float) -> float:
    """Seconds from the fault's end until the position error stays within twice the clean run's largest
    (0: it never left; inf: it never came back)."""
    envelope = 2.0 * np.linalg.norm(clean.position_error_m, axis=-1).max()
    off = np.linalg.norm(run.position_error_m, axis=-1) > envelope
    return max(0.0, float(run.t[off].max()) - end_s) if off.any() else 0.0


def filter_fault_table(seed: int = 1, duration_s: float = 90.0) -> list[str]:
    """The rows of ``--table`` (markdown), each scenario beside its clean run (same seed, motion, aid)."""
    rows = ["| fault | motion, aiding | what the filter did | recovery time (s after the fault) "
            "| truth inside 3 sigma from the fault on (clean run) | horizontal error at the end, m (clean) |",
            "|---|---|---|---|---|---|"]
    clean: dict[tuple[str, str], FaultRun] = {}
    for what, motion, aid, fault in FILTER_FAULTS:
        if (motion, aid) not in clean:
            clean[(motion, aid)] = fault_run(Fault(), motion, duration_s, seed=seed, aid=aid)
        reference, run = clean[(motion, aid)], fault_run(fault, motion, duration_s, seed=seed, aid=aid)
        before = _counts(reference)
        made = {name: n - before.get(name, 0) for name, n in _counts(run).items()
                if n != before.get(name, 0) and not name.endswith((" received", " applied", " pending"))}
        made = ", ".join(f"{name} {n:+d}" for name, n in sorted(made.items())) or "nothing counted"
        if fault.kind == "first_fix_latitude":
            made += f"; datum {run.datum_offset_m():.1f} m from the start (fix noise)"
        after = run.t >= fault.start_s
        inside = 100.0 * run.inside_3_sigma()[after].mean()
        inside_clean = 100.0 * reference.inside_3_sigma()[reference.t >= fault.start_s].mean()
        aids = "fixes" + (f" + {aid.replace('_', ' ')}" if motion == "driving" else "")
        rows.append(f"| {what} | {motion}, {aids} "
                    f"| {made} | {_recovery_s(run, reference, fault.start_s + fault.duration_s):.1f} "
                    f"| {inside:.1f} % ({inside_clean:.1f} %) "
                    f"| {run.horizontal_error_m()[-1]:.2f} ({reference.horizontal_error_m()[-1]:.2f}) |")
    return rows


TABLE_START, TABLE_END = "<!-- bench/faults.py --table: start -->", "<!-- bench/faults.py --table: end -->"


def write_table(rows: list[str], path: Path = ROOT / "docs" / "reliability.md") -> None:
    """Put ``rows`` between the table's markers in ``path``."""
    text = path.read_text()
    start, end = text.index(TABLE_START) + len(TABLE_START), text.index(TABLE_END)
    path.write_text(text[:start] + "\n" + "\n".join(rows) + "\n" + text[end:])


SCENARIOS = {"publisher_restart": publisher_restart, "estimator_restart": estimator_restart, "burst": burst,
             "invalid_parameters": invalid_parameters}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", nargs="+", choices=sorted(SCENARIOS), default=list(SCENARIOS))
    parser.add_argument("--burst", type=int, default=10_000, help="messages in the burst")
    parser.add_argument("--domain", type=int, help="ROS domain id (default: ROS_DOMAIN_ID, else a free one "
                        "reserved for this run: sins_ukf_ros.ros_domain)")
    parser.add_argument("--table", action="store_true", help="the filter's faults (no ROS)")
    parser.add_argument("--seed", type=int, default=1, help="--table: the simulation's seed")
    parser.add_argument("--duration", type=float, default=90.0, help="--table: each run's length, s")
    parser.add_argument("--write", action="store_true", help="--table: into docs/reliability.md")
    args = parser.parse_args()
    if args.table:
        rows = filter_fault_table(args.seed, args.duration)
        print("\n".join(rows))
        if args.write:
            write_table(rows)
        return
    if args.domain is None:
        args.domain = domain_for_run()
    for name in args.scenario:
        started = time.perf_counter()
        kwargs = {"size": args.burst} if name == "burst" else {}
        result = SCENARIOS[name](args.domain, **kwargs)
        print(f"\n== {name} ({time.perf_counter() - started:.1f} s)")
        for key, value in result.items():
            print(f"  {key}: {value}")


if __name__ == "__main__":
    main()
