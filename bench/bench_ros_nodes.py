"""Benchmark (not a test): simulated ADIS16354 data at increasing IMU rates into the estimator node.

The estimator runs as its own process, started as ``ros2 run`` would
(``python -m sins_ukf_ros.estimator_node --ros-args ...``), with its default QoS (sensor data,
best effort, depth 50: a node that cannot keep up drops messages). This process publishes the
replay node's messages (:class:`sins_ukf_ros.replay_node.ReplayNode`, paced in real time at
each rate) and receives the odometry; for every Imu message it records the time from publishing
it to receiving its odometry (matched by stamp). A rate is sustained when every Imu message
produced its odometry.

    .venv/bin/python bench/bench_ros_nodes.py [--states 16 28] [--duration 5] [--rates ...]

Prints, per states and rate: messages, odometry received, drops, latency p50/p99/max (ms),
and the highest rate sustained.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sins_ukf_ros.replay_core import Pacer  # noqa: E402
from sins_ukf_ros.replay_node import ReplayNode  # noqa: E402

DEFAULT_RATES = {16: [400.0, 819.2, 1000.0, 1500.0, 2000.0, 2500.0, 3000.0],
                 28: [200.0, 400.0, 819.2, 1000.0, 1500.0, 2000.0]}


def _spin_until(executor, condition, timeout_s):
    deadline = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    return condition()


def run_rate(context, executor, listener, reset_client, rate_hz: float, duration_s: float,
             start_stamp_s: float) -> dict:
    replay = ReplayNode(f"bench_replay_{int(rate_hz * 10)}", autostart=False, context=context,
                        parameter_overrides=[Parameter("mode", value="ideal"),
                                             Parameter("output_rate_hz", value=float(rate_hz)),
                                             Parameter("duration_s", value=float(duration_s)),
                                             Parameter("publish_truth", value=False),
                                             Parameter("start_stamp_s", value=float(start_stamp_s))])
    executor.add_node(replay)
    received: dict[tuple[int, int], float] = {}
    published: dict[tuple[int, int], float] = {}

    def on_odometry(msg: Odometry) -> None:
        received[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = time.perf_counter()

    sub = listener.create_subscription(Odometry, "odometry/filtered", on_odometry,
                                       QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))
    assert _spin_until(executor, lambda: replay.imu_pub.get_subscription_count() >= 1
                       and sub.get_publisher_count() >= 1, 20.0), "estimator not discovered"
    future = reset_client.call_async(Trigger.Request())
    assert _spin_until(executor, future.done, 10.0)
    items = list(replay.items())

    def publish_all() -> None:
        pacer = Pacer(1.0)
        for item in items:
            pacer.wait(item.t_s)
            t = time.perf_counter()
            stamp = replay.publish_item(item)
            published[stamp] = t

    thread = threading.Thread(target=publish_all)
    thread.start()
    while thread.is_alive():
        executor.spin_once(timeout_sec=0.005)
    _spin_until(executor, lambda: len(received) >= len(items), 2.0)
    executor.remove_node(replay)
    replay.destroy_node()
    listener.destroy_subscription(sub)
    latencies = np.array([received[s] - published[s] for s in published if s in received]) * 1e3
    return {"rate_hz": rate_hz, "sent": len(items), "received": len(latencies),
            "drops": len(items) - len(latencies),
            "p50_ms": float(np.percentile(latencies, 50)) if len(latencies) else float("nan"),
            "p99_ms": float(np.percentile(latencies, 99)) if len(latencies) else float("nan"),
            "max_ms": float(latencies.max()) if len(latencies) else float("nan")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--states", type=int, nargs="+", default=[28, 16], choices=(16, 28))
    parser.add_argument("--duration", type=float, default=5.0, help="seconds of data per rate")
    parser.add_argument("--rates", type=float, nargs="+", help="IMU rates, Hz (default: per states)")
    parser.add_argument("--domain", type=int, default=90 + os.getpid() % 10)
    args = parser.parse_args()
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONPATH=str(ROOT))
    os.environ.update(ROS_DOMAIN_ID=str(args.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    summary = []
    for states in args.states:
        estimator = subprocess.Popen(
            [sys.executable, "-m", "sins_ukf_ros.estimator_node", "--ros-args", "--params-file",
             str(ROOT / "params" / "estimator.yaml"), "-p", f"states:={states}", "-p", "max_gap_s:=500.0",
             "--log-level", "warn"], env=env, cwd=ROOT)
        context = Context()
        rclpy.init(context=context, domain_id=args.domain)
        executor = SingleThreadedExecutor(context=context)
        listener = rclpy.create_node("bench_listener", context=context)
        executor.add_node(listener)
        reset_client = listener.create_client(Trigger, "reset")
        assert _spin_until(executor, reset_client.service_is_ready, 30.0), "estimator did not start"
        best = 0.0
        print(f"\n{states} states (estimator process: params/estimator.yaml, QoS sensor_data depth 50)")
        print(f"{'rate Hz':>8} {'sent':>6} {'recv':>6} {'drops':>6} {'p50 ms':>8} {'p99 ms':>8} "
              f"{'max ms':>8}")
        try:
            for index, rate in enumerate(args.rates or DEFAULT_RATES[states]):
                r = run_rate(context, executor, listener, reset_client, rate, args.duration,
                             1_800_000_000.0 + 1000.0 * index)
                print(f"{r['rate_hz']:8.1f} {r['sent']:6d} {r['received']:6d} {r['drops']:6d} "
                      f"{r['p50_ms']:8.2f} {r['p99_ms']:8.2f} {r['max_ms']:8.2f}", flush=True)
                summary.append((states, r))
                if r["drops"] == 0:
                    best = max(best, rate)
                elif r["drops"] > 0.05 * r["sent"]:
                    break
        finally:
            executor.shutdown()
            listener.destroy_node()
            rclpy.try_shutdown(context=context)
            estimator.terminate()
            estimator.wait(timeout=20)
        print(f"highest rate sustained with no drops, {states} states: {best:g} Hz")
    print("\nsummary: states, rate Hz, drops, p50 ms, p99 ms")
    for states, r in summary:
        print(f"  {states:2d} {r['rate_hz']:8.1f} {r['drops']:6d} {r['p50_ms']:7.2f} {r['p99_ms']:7.2f}")


if __name__ == "__main__":
    main()
