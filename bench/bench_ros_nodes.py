"""Benchmark (not a test): simulated ADIS16354 data at increasing IMU rates into the estimator node.

Three processes, so that none of them measures another's Python: the estimator, started as
``ros2 run`` would (``python -m sins_ukf_ros.estimator_node --ros-args ...``) with its default QoS
(sensor data, best effort, depth 50: a node that cannot keep up drops messages); for each rate a
publisher process running the replay node (:class:`sins_ukf_ros.replay_node.ReplayNode`, paced
in real time) that records the instant it published each Imu message (the message filled, its
publish call next: ``ReplayNode.publish_item``'s ``on_send``); and this process, which receives the
odometry and takes its arrival from the middleware's reception stamp (``received_timestamp``,
stamped by Fast DDS's receive thread), not from when its own Python thread woke. Both are ns of the
system clock (``time.time_ns``, one clock for every process on the machine); messages are matched
by stamp (the system clock can be stepped by NTP, which ``perf_counter`` could not: a step inside
a stream shows as one outlier). The latency is the publisher's publish call (rclpy's serialisation
and the DDS write, inside the figure: a user's IMU driver makes the same call), the node and the
middleware: neither the filling of a message nor a late wake-up of the receiver's thread is
counted (a message without a reception stamp takes its take instant, and is counted:
``no reception stamp`` in the row), and with a real-time priority
(``-p realtime_priority:=N``) the publisher's and the receiver's threads and receive threads run at
the same ``SCHED_FIFO`` priority (``--bench-priority``, default that N), with their garbage
collector off during a stream, so that a busy process preempting the instrument is not charged to
the node (docs/performance.md: before, the publisher's publish call and the receiver's wake-up
made most of the p99 on a loaded machine). The receiver takes
the odometry as raw CDR in a thread of its own and reads only the stamp, so its own cost stays
far below the node's (about 13 % of a core at 2 kHz, where through the executor it took half a
core that the node under test then lacked on this 2-core machine). A
rate is sustained when every Imu message produced its odometry. Each rate's stream starts with
``--warmup`` seconds that are published but not counted: a new publisher joining the graph costs
the estimator a few hundred milliseconds of discovery work, once, which is not its rate.

    .venv/bin/python bench/bench_ros_nodes.py [--states 21 15 28 16] [--duration 5] [--rates ...]
                                              [--aided [--fix-delay S]] [-p NAME:=VALUE]
                                              [--bench-priority N] [--probe DIR]

``--aided``: the replay drives a car (``ground_vehicle``) and also publishes GNSS fixes at 10 Hz
and wheel odometry at 50 Hz among the Imu messages (its ``publish_fix``,
``publish_wheel_odometry``), which the estimator fuses (``use_fix``, ``use_wheel_odometry``); the
latency is still the Imu messages' (an aiding message publishes no odometry), and the counts of
applied aiding messages are printed from the estimator's ``/diagnostics``. ``--fix-delay S``: each
fix is published S seconds after its stamp (a receiver's latency; the stamp kept), so that the node
applies it late, from its history (``late_catch_up_steps``: caught up over the following IMU
messages, counted in /diagnostics' "late catch-ups"). Each row also gives the 1-minute load average
at its end (the machine's other jobs).

``-p realtime_priority:=50``: the estimator's IMU path under SCHED_FIFO 50 (docs/performance.md);
each row is then followed by the node's own account from /diagnostics (the threads it put under
the priority, or how many were refused), so a run without the privilege does not pass for one with,
and by the benchmark's own (``--bench-priority``: its publisher's and receiver's threads).

``--probe DIR``: the estimator runs under ``bench/latency_probe.py`` (its own timeline), beside
a recorder of the host's stalls, and after each state count the slow messages are put to their
causes (docs/performance.md, "What the tail is made of"); the recordings stay in ``DIR/states_N``.

Each ``--states`` runs with the ``imu_role`` that count belongs to (15, 21: the readings as the
mechanization's input, 21 the default; 16, 28: as the filter's measurements). Prints, per states
and rate: messages, odometry received, drops, latency p50/p99/max (ms), how late the publisher
itself ran at worst against its real-time schedule (ms), and the highest rate sustained.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import heapq
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import latency_probe  # noqa: E402  - bench/, this file's own directory

from sins_ukf_core.state import STATE_SIZES  # noqa: E402
from sins_ukf_ros import cdr  # noqa: E402
from sins_ukf_ros.inputs.simulated import AidingItem  # noqa: E402
from sins_ukf_ros.params import filter_parameters  # noqa: E402
from sins_ukf_ros.realtime import RealtimeThreads  # noqa: E402
from sins_ukf_ros.replay_core import Pacer, ReplayItem  # noqa: E402
from sins_ukf_ros.replay_node import ReplayNode  # noqa: E402
from sins_ukf_ros.ros_domain import domain_for_run  # noqa: E402
from sins_ukf_ros.subscription_thread import SubscriptionThread  # noqa: E402

# The input formulation's step costs about what the 16-state one does (both ~0.2 ms here), the
# 28-state one half as much again: the sweeps start lower and stop sooner for the dearer filters.
DEFAULT_RATES = {16: [400.0, 819.2, 1000.0, 1500.0, 2000.0, 2500.0, 3000.0],
                 28: [200.0, 400.0, 819.2, 1000.0, 1500.0, 2000.0],
                 15: [400.0, 819.2, 1000.0, 1500.0, 2000.0, 2500.0, 3000.0],
                 21: [200.0, 400.0, 819.2, 1000.0, 1500.0, 2000.0, 2500.0]}
AIDED_REPLAY = {"trajectory.type": "ground_vehicle", "trajectory.initial_rest_s": 0.5, "publish_fix": True,
                "fix_rate_hz": 10.0, "publish_wheel_odometry": True, "wheel_rate_hz": 50.0}
"""The replay's parameters of ``--aided``: a car that starts moving at once, fixes and odometry."""
AIDED_ESTIMATOR = ("use_fix:=true", "use_wheel_odometry:=true")


@dataclasses.dataclass
class DelayedAiding(AidingItem):
    """An aiding item published ``delay_s`` after its stamp ``stamp_ns`` (the replay node publishes an
    item's own ``stamp_ns`` where it has one)."""

    stamp_ns: int | None = None


def delayed_fixes(items: list, start_stamp_ns: int, delay_s: float) -> list:
    """``items`` with each fix moved ``delay_s`` later in the publishing order, its stamp kept."""
    if delay_s <= 0.0:
        return items
    fixes = [DelayedAiding(item.t_s + delay_s, item.kind, item.fields, item.child_frame_id,
                           start_stamp_ns + round(item.t_s * 1e9))
             for item in items if isinstance(item, AidingItem) and item.kind == "fix"]
    rest = [item for item in items if not (isinstance(item, AidingItem) and item.kind == "fix")]
    return list(heapq.merge(rest, fixes, key=lambda item: item.t_s))


def _spin_until(executor, condition, timeout_s):
    deadline = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    return condition()


def publish(rate_hz: float, duration_s: float, start_stamp_s: float, out: Path, aided: bool,
            fix_delay_s: float = 0.0, priority: int = 0) -> None:
    """The publisher process: replay at ``rate_hz`` (with the aiding of ``--aided``, each fix
    ``fix_delay_s`` after its stamp), paced, its thread and its middleware's receive threads under
    ``SCHED_FIFO`` ``priority`` (0: normal); saves the Imu messages' stamps, their publish times
    (``perf_counter``, for the schedule) and their instants of publication (``time_ns``, the
    system clock the middleware's reception stamps use) to ``out``."""
    context = Context()
    rclpy.init(context=context)
    values = {"mode": "ideal", "output_rate_hz": float(rate_hz), "duration_s": float(duration_s),
              "publish_truth": False, "start_stamp_s": float(start_stamp_s)} | (AIDED_REPLAY if aided else {})
    replay = ReplayNode(f"bench_replay_{int(rate_hz * 10)}", autostart=False, context=context,
                        parameter_overrides=[Parameter(name, value=value) for name, value in values.items()])
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(replay)
    assert _spin_until(executor, lambda: replay.imu_pub.get_subscription_count() >= 1, 20.0), \
        "estimator not discovered"
    time.sleep(0.5)  # the subscriber's side of the match (best effort: nothing is resent)
    realtime = bench_priority(priority, "publisher thread")
    items = delayed_fixes(list(replay.items()), replay.start_stamp_ns, fix_delay_s)
    imu = sum(isinstance(item, ReplayItem) for item in items)
    stamps = np.empty((imu, 2), dtype=np.int64)
    times = np.empty(imu)
    sent_ns = np.zeros(imu, dtype=np.int64)
    k = 0

    def on_send() -> None:  # the message filled, its publish call next
        sent_ns[k] = time.time_ns()

    # As the nodes do (see estimator_node.main), and no collection at all inside the stream: the
    # instrument's own pauses are not the node's latency.
    gc.freeze()
    gc.disable()
    pacer = Pacer(1.0)
    for item in items:
        pacer.wait(item.t_s)
        now = time.perf_counter()
        stamp = replay.publish_item(item, on_send)
        if isinstance(item, ReplayItem):  # the aiding messages answer with no odometry
            times[k], stamps[k] = now, stamp
            k += 1
    gc.enable()
    np.savez(out, stamps=stamps, times=times, sent_ns=sent_ns, realtime=realtime.status)
    replay.destroy_node()
    rclpy.try_shutdown(context=context)


def bench_priority(priority: int, role: str, tid: int | None = None) -> RealtimeThreads:
    """This benchmark process's thread ``tid`` (default: the calling one, as ``role``) and its
    middleware's receive threads under ``SCHED_FIFO`` ``priority`` (0: left alone), as the node's
    ``realtime_priority`` puts its IMU path (:mod:`sins_ukf_ros.realtime`): at the node's priority
    the publisher and the receiver are not the ones preempted, so their scheduling is not counted
    as the node's latency. A refusal is counted in the returned status, never raised."""
    realtime = RealtimeThreads(priority)
    realtime.enter(threading.get_native_id() if tid is None else tid, role)
    realtime.enter_receive_threads()
    return realtime


class Receiver:
    """Arrival times of ``odometry/filtered`` by stamp (ns of the system clock), from raw CDR, taken
    in a thread of its own (the estimator node's
    :class:`~sins_ukf_ros.subscription_thread.SubscriptionThread`): through rclpy's executor,
    receiving alone cost half a core at 2 kHz, which this machine's two cores then lacked for the
    node under test. The arrival is the middleware's reception stamp (Fast DDS stamps a sample in
    its receive thread), not the instant this thread woke to take it: this process's Python is not
    the node's latency. Where the middleware gives none (0), the instant of the take, counted
    (:attr:`unstamped`).

    ``priority``: this thread and the process's receive threads under ``SCHED_FIFO``
    (:func:`bench_priority`; :attr:`realtime` says what was granted)."""

    def __init__(self, node, priority: int = 0) -> None:
        self.arrivals: dict[tuple[int, int], int] = {}
        self.unstamped: set[tuple[int, int]] = set()
        """The stamps whose arrival is the take's instant: the middleware gave no reception stamp."""
        self.thread = SubscriptionThread(node, Odometry, "odometry/filtered",
                                         QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE),
                                         self._on_raw, 10_000, with_info=True)
        self.thread.start()
        self.realtime = bench_priority(priority, "receiver thread", self.thread.native_id)
        self.diagnostics: dict[str, str] = {}
        """The estimator's last /diagnostics values (through the executor: 1 Hz)."""
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        self.diagnostics.update({kv.key: kv.value for status in msg.status for kv in status.values})

    def aiding_counts(self) -> str:
        """Received and applied of the fixes and the wheel odometry, as /diagnostics counts them."""
        d = self.diagnostics
        counts = "; ".join(f"{topic}: received {d.get(topic + ': messages received', '?')}, applied "
                           f"{d.get(topic + ': applied', '?')}" for topic in ("fix", "wheel/odometry"))
        late = "late catch-ups (forked, merged, completed, abandoned)"
        return f"{counts}; {late}: {d.get(late, '?')}"

    def _on_raw(self, messages: list[tuple[bytes, dict]]) -> None:
        now = time.time_ns()
        for data, info in messages:
            stamp, received = cdr.cdr_stamp(data), info.get("received_timestamp")
            if not received:
                self.unstamped.add(stamp)
            self.arrivals[stamp] = received or now


def run_rate(executor, receiver: Receiver, reset_client, rate_hz: float, duration_s: float,
             start_stamp_s: float, env: dict, warmup_s: float, aided: bool, fix_delay_s: float,
             priority: int, probe: Path | None = None) -> dict:
    """One rate: the publisher process, the latencies (each Imu message's instant of publication to
    its odometry's reception, both ns of the system clock), the drops, the publisher's lateness;
    with ``probe``, the counted messages' stamps, publications and arrivals saved there for
    :func:`latency_probe.analyse`."""
    future = reset_client.call_async(Trigger.Request())
    assert _spin_until(executor, future.done, 10.0)
    receiver.arrivals.clear()
    receiver.unstamped.clear()
    gc.disable()  # the receiver's collections are not the node's latency
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "published.npz"
        publisher = subprocess.Popen([sys.executable, __file__, "--publish", str(rate_hz),
                                      str(warmup_s + duration_s), str(start_stamp_s), str(out),
                                      *(["--aided"] if aided else []), "--fix-delay", str(fix_delay_s),
                                      "--bench-priority", str(priority)], env=env, cwd=ROOT)
        publisher.wait()
        assert publisher.returncode == 0, f"publisher failed ({publisher.returncode})"
        published = np.load(out)
        counted = slice(round(warmup_s * rate_hz), None)
        stamps = [tuple(s) for s in published["stamps"][counted].tolist()]
        sent_ns = published["sent_ns"][counted]
        # How far the publisher itself fell behind its schedule (the pacer's clock starts at the
        # first message): a publisher stall is followed by a burst, which a best-effort queue of
        # depth 50 may not hold however fast the node is.
        scheduled = published["times"][0] + np.arange(len(published["times"])) / rate_hz
        publisher_late_ms = float((published["times"] - scheduled)[counted].max()) * 1e3
        publisher_realtime = str(published["realtime"])
    _spin_until(executor, lambda: len(receiver.arrivals) >= len(stamps), 2.0)
    gc.enable()
    if probe is not None:
        matched = [(s, t) for s, t in zip(stamps, sent_ns.tolist(), strict=True) if s in receiver.arrivals]
        np.savez(probe / f"rate_{rate_hz:07.1f}.npz",
                 stamp_ns=[sec * 1_000_000_000 + nanosec for (sec, nanosec), _ in matched],
                 sent_ns=[t for _, t in matched], arrival_ns=[receiver.arrivals[s] for s, _ in matched])
    latencies = np.array([receiver.arrivals[s] - t for s, t in zip(stamps, sent_ns.tolist(), strict=True)
                          if s in receiver.arrivals]) / 1e6
    return {"rate_hz": rate_hz, "sent": len(stamps), "received": len(latencies),
            "drops": len(stamps) - len(latencies),
            "p50_ms": float(np.percentile(latencies, 50)) if len(latencies) else float("nan"),
            "p99_ms": float(np.percentile(latencies, 99)) if len(latencies) else float("nan"),
            "max_ms": float(latencies.max()) if len(latencies) else float("nan"),
            "publisher_late_ms": publisher_late_ms, "load_1min": os.getloadavg()[0],
            "publisher_realtime": publisher_realtime,
            "unstamped": sum(s in receiver.unstamped for s in stamps)}


def main() -> None:
    """The sweep. Longer than 60 lines because it is one measurement read top to bottom: options,
    then per state count and rate the estimator process, the publisher process, the receiver, and
    the table row they make together."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--states", type=int, nargs="+", default=[21, 15, 28, 16], choices=STATE_SIZES,
                        help="state counts, each with its imu_role (default: all four, the default 21 first)")
    parser.add_argument("--duration", type=float, default=5.0, help="seconds of data per rate")
    parser.add_argument("--rates", type=float, nargs="+", help="IMU rates, Hz (default: per states)")
    parser.add_argument("--warmup", type=float, default=1.0, help="seconds published first, not counted")
    parser.add_argument("--aided", action="store_true",
                        help="a car, with GNSS fixes at 10 Hz and wheel odometry at 50 Hz among the Imu "
                             "messages")
    parser.add_argument("--fix-delay", type=float, default=0.0, metavar="S",
                        help="with --aided: publish each fix S seconds after its stamp (applied late)")
    parser.add_argument("--domain", type=int, help="ROS domain id (default: ROS_DOMAIN_ID, else a free one "
                        "reserved for this run: sins_ukf_ros.ros_domain)")
    parser.add_argument("-p", dest="estimator_parameters", action="append", default=[], metavar="NAME:=VALUE",
                        help="an estimator parameter, as ros2 run's -p (repeatable), e.g. imu_thread:=false")
    parser.add_argument("--bench-priority", type=int, metavar="N",
                        help="SCHED_FIFO priority of the benchmark's publisher and receiver threads "
                             "(default: the estimator's realtime_priority given with -p, else 0: normal)")
    parser.add_argument("--probe", type=Path, metavar="DIR",
                        help="record the node's timeline and the host's stalls into DIR and put each slow "
                             "message to a cause (bench/latency_probe.py)")
    parser.add_argument("--publish", nargs=4, metavar=("RATE", "DURATION", "START", "OUT"),
                        help=argparse.SUPPRESS)  # the publisher process's role
    args = parser.parse_args()
    if args.publish:
        rate, duration, start, out = args.publish
        publish(float(rate), float(duration), float(start), Path(out), args.aided, args.fix_delay,
                args.bench_priority or 0)
        return
    if args.domain is None:
        args.domain = domain_for_run()
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONPATH=str(ROOT))
    os.environ.update(ROS_DOMAIN_ID=str(args.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    summary = []
    node_priority = next((int(value.split(":=", 1)[1]) for value in reversed(args.estimator_parameters)
                          if value.startswith("realtime_priority:=")), 0)
    realtime = node_priority != 0
    bench_rt = node_priority if args.bench_priority is None else args.bench_priority
    for states in args.states:
        role = filter_parameters(states)["imu_role"]
        probe = args.probe / f"states_{states}" if args.probe else None
        if probe is not None:
            probe.mkdir(parents=True, exist_ok=True)
            stalls = subprocess.Popen([sys.executable, str(ROOT / "bench" / "latency_probe.py"), "stalls",
                                       str(probe)], env=env, cwd=ROOT)
        node_command = (["-m", "sins_ukf_ros.estimator_node"] if probe is None else
                        [str(ROOT / "bench" / "latency_probe.py"), "node", str(probe)])
        estimator = subprocess.Popen(
            [sys.executable, *node_command, "--ros-args", "--params-file",
             str(ROOT / "params" / "estimator.yaml"), "-p", f"imu_role:={role}", "-p",
             f"filter_states:={states}", "-p", "max_gap_s:=500.0",
             *(arg for value in (*(AIDED_ESTIMATOR if args.aided else ()), *args.estimator_parameters)
               for arg in ("-p", value)),
             "--log-level", "warn"], env=env, cwd=ROOT)
        context = Context()
        rclpy.init(args=[], context=context, domain_id=args.domain)
        executor = SingleThreadedExecutor(context=context)
        listener = rclpy.create_node("bench_listener", context=context)
        executor.add_node(listener)
        receiver = Receiver(listener, bench_rt)
        gc.freeze()
        reset_client = listener.create_client(Trigger, "reset")
        assert _spin_until(executor, reset_client.service_is_ready, 30.0), "estimator did not start"
        best = 0.0
        print(f"\n{states} states, imu_role {role} (estimator process: params/estimator.yaml, QoS "
              f"sensor_data depth 50{''.join(', ' + value for value in args.estimator_parameters)})"
              f"{'; aided: fix 10 Hz, wheel/odometry 50 Hz' if args.aided else ''}"
              f"{f', fixes {args.fix_delay * 1e3:g} ms late' if args.aided and args.fix_delay else ''}")
        print(f"{'rate Hz':>8} {'sent':>6} {'recv':>6} {'drops':>6} {'p50 ms':>8} {'p99 ms':>8} "
              f"{'max ms':>8} {'pub late ms':>11} {'load':>5}")
        try:
            for index, rate in enumerate(args.rates or DEFAULT_RATES[states]):
                r = run_rate(executor, receiver, reset_client, rate, args.duration,
                             1_800_000_000.0 + 1000.0 * index, env, args.warmup, args.aided, args.fix_delay,
                             bench_rt, probe)
                print(f"{r['rate_hz']:8.1f} {r['sent']:6d} {r['received']:6d} {r['drops']:6d} "
                      f"{r['p50_ms']:8.2f} {r['p99_ms']:8.2f} {r['max_ms']:8.2f} "
                      f"{r['publisher_late_ms']:11.2f} {r['load_1min']:5.2f}", flush=True)
                if r["unstamped"]:
                    print(f"         no reception stamp: {r['unstamped']} (their take's instant)")
                if args.aided or realtime:  # the counts so far (they survive resets), after one more report
                    _spin_until(executor, lambda: False, 1.2)
                if args.aided:
                    print(f"         {receiver.aiding_counts()}")
                if realtime:
                    print(f"         realtime priority: {receiver.diagnostics.get('realtime priority', '?')}")
                if bench_rt:  # the benchmark's own, that a refusal does not pass for a grant
                    print(f"         benchmark's publisher: {r['publisher_realtime']}; receiver: "
                          f"{receiver.realtime.status}")
                summary.append((states, r))
                if r["drops"] == 0:
                    best = max(best, rate)
                elif r["drops"] > 0.05 * r["sent"]:
                    break
        finally:
            receiver.thread.stop()
            executor.shutdown()
            listener.destroy_node()
            rclpy.try_shutdown(context=context)
            estimator.terminate()
            estimator.wait(timeout=20)
            if probe is not None:
                stalls.terminate()
                stalls.wait(timeout=20)
        if probe is not None:
            latency_probe.analyse(probe)
        print(f"highest rate sustained with no drops, {states} states: {best:g} Hz")
    print("\nsummary: states, rate Hz, drops, p50 ms, p99 ms")
    for states, r in summary:
        print(f"  {states:2d} {r['rate_hz']:8.1f} {r['drops']:6d} {r['p50_ms']:7.2f} {r['p99_ms']:7.2f}")


if __name__ == "__main__":
    main()
