"""Benchmark (not a test): how soon a freshly started estimator node answers, with numba's cache
warm and cold; and how long ``process_bag`` takes before its first message.

``process_bag`` (``--only process_bag``): the command as a user types it on a bag (``--bag``,
default the car recording ``../shared/data/comma2k19_ex1`` with ``params/car_comma2k19.yaml``; a
1 s simulated bag where that is absent), ``--repeats`` times after one warm-up run; printed: the
summary's ``time:`` line (start-up from the command's first line to its first message: imports,
parameters, the bag's index, the truth, the filter with its compiled step loaded; processing;
finishing) and the command's wall time. The children run without ``PYTHONDONTWRITEBYTECODE``
(a user's interpreter writes its bytecode once; with it set every module is compiled from source
at every start, about 0.7 s more here).

The estimator starts as ``ros2 run`` would (``python -m sins_ukf_ros.estimator_node``, the default
filter, 21 states) while this process publishes IMU readings at ``--rate``, the IMU at rest; it
records when the node's IMU subscription matched, when the first odometry arrives and which filter
step the node's first diagnostics report. This process's participant is up ``DRIVER_LEAD_S`` before
the node starts, as a driver that runs already; with ``--together`` both start at the same instant
(a launch file's start), where the first odometry came either at about the node's own start-up or
about 3.6 s after the start (4 of 8 starts here): the two participants' first announcements missed
each other and discovery waited for this one's next periodic announcement (Fast DDS's default
period, 3 s), the middleware's time, not the node's. Warm: the cache that ``scripts/env.sh`` filled
(the node loads the compiled step before it subscribes). Cold: ``NUMBA_CACHE_DIR`` set to an empty
folder, as at the first start after an install: the node runs the numpy step and a child process
compiles the compiled one for the next start; the benchmark waits for that child and reports how
long it took. Readings published before the node's subscription exists reach nobody.

    .venv/bin/python bench/bench_startup.py [--repeats 3] [--rate 819.2] [--timeout 90]
        [--only node|process_bag] [--bag BAG --params YAML] [--together]

Target (the compiled-step issue, issue 26 item 3): the first answer within 2 s of the start; the
same for process_bag's start-up.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Imu
from std_msgs.msg import Header

from sins_ukf_ros.ros_domain import domain_for_run

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 2.0
DRIVER_LEAD_S = 4.0
"""How long this process's participant is up before the node starts, s: past Fast DDS's initial
announcements (five, 0.1 s apart by default), as a driver that has been running."""


def _compiling_children() -> list[int]:
    """Pids of the child processes a node started to compile the step (``--nice``)."""
    pids = []
    for entry in Path("/proc").iterdir():
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"sins_ukf_core.compiled" in argv and b"--nice" in argv:
            pids.append(int(entry.name))
    return pids


def start_once(rate_hz: float, timeout_s: float, cache_dir: str | None, domain: int,
               lead_s: float) -> tuple[float, float, str]:
    """Seconds from the estimator's start to its IMU subscription's match and to its first odometry
    (nan if not within ``timeout_s``), and the filter step its first diagnostics report; this
    process's participant up ``lead_s`` before the start."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}  # as process_bag's
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    context = Context()
    rclpy.init(args=[], context=context, domain_id=domain)
    node = rclpy.create_node("bench_startup", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    publisher = node.create_publisher(Imu, "imu/data", qos_profile_sensor_data)
    seen: dict[str, float | str] = {}
    start = math.inf  # what comes before is another node's (one came in the documented commands' test)

    def on_odometry(_msg: Odometry) -> None:
        if time.perf_counter() >= start:
            seen.setdefault("odometry", time.perf_counter() - start)

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            for pair in status.values:
                if pair.key == "filter step" and time.perf_counter() >= start:
                    seen.setdefault("step", pair.value)

    node.create_subscription(Odometry, "odometry/filtered", on_odometry, 10)
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 10)
    msg = Imu(header=Header(frame_id="imu_link"), linear_acceleration=Vector3(z=9.81))
    lead_end = time.perf_counter() + lead_s
    while time.perf_counter() < lead_end:
        executor.spin_once(timeout_sec=0.05)
    start = time.perf_counter()
    estimator = subprocess.Popen([sys.executable, "-m", "sins_ukf_ros.estimator_node", "--ros-args",
                                  "--log-level", "warn"], env=env, cwd=ROOT)
    try:
        k = 0
        while time.perf_counter() - start < timeout_s and not {"odometry", "step"} <= seen.keys():
            if "matched" not in seen and publisher.get_subscription_count():
                seen["matched"] = time.perf_counter() - start
            stamp_ns = 1_700_000_000_000_000_000 + round(k * 1e9 / rate_hz)
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
            publisher.publish(msg)
            k += 1
            executor.spin_once(timeout_sec=0.0)
            time.sleep(max(0.0, start + k / rate_hz - time.perf_counter()))
    finally:
        estimator.terminate()
        estimator.wait(timeout=20)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return (float(seen.get("matched", float("nan"))), float(seen.get("odometry", float("nan"))),
            str(seen.get("step", "(no diagnostics)")))


CAR = ROOT.parent / "shared" / "data" / "comma2k19_ex1"


def process_bag_startups(bag: Path | None, params: Path | None, repeats: int) -> list[float]:
    """``process_bag``'s start-up (s) in ``repeats`` runs after a warm-up one, each printed."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(ROOT)
    with tempfile.TemporaryDirectory() as directory:
        if bag is None and CAR.is_dir():
            bag, params = CAR, ROOT / "params" / "car_comma2k19.yaml"
        elif bag is None:
            bag, params = Path(directory) / "sim", ROOT / "params" / "estimator.yaml"
            subprocess.run([sys.executable, "-m", "sins_ukf_ros.record_sim", str(bag), "--params",
                            str(ROOT / "params" / "replay.yaml"), "--duration", "1"], check=True, env=env,
                           cwd=ROOT, capture_output=True)
        startups = []
        for k in range(repeats + 1):
            start = time.perf_counter()
            result = subprocess.run([sys.executable, "-m", "sins_ukf_ros.process_bag", str(bag), "--params",
                                     str(params), "--output", str(Path(directory) / "out"), "--overwrite"],
                                    env=env, cwd=ROOT, capture_output=True, text=True, check=True)
            wall = time.perf_counter() - start
            line = re.search(r"^time: .*$", result.stdout, re.M)
            found = re.search(r"start-up ([\d.]+) s", result.stdout)
            if k == 0 or line is None or found is None:
                continue  # the warm-up: bytecode written, files in the page cache
            startups.append(float(found.group(1)))
            print(f"process_bag {bag.name}: {line.group(0)[6:].strip()}; the command {wall:.2f} s in all",
                  flush=True)
    return startups


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--rate", type=float, default=819.2, help="IMU rate, Hz")
    parser.add_argument("--timeout", type=float, default=30.0, help="seconds to wait for each start")
    parser.add_argument("--domain", type=int, help="ROS domain id (default: ROS_DOMAIN_ID, else a free one "
                        "reserved for this run: sins_ukf_ros.ros_domain)")
    parser.add_argument("--only", choices=("node", "process_bag"), help="one of the two (default both)")
    parser.add_argument("--caches", nargs="+", choices=("warm", "cold"), default=["warm", "cold"],
                        help="the node's starts to time (default both; cold waits for a compilation)")
    parser.add_argument("--bag", type=Path, help="process_bag's input (default: the car recording)")
    parser.add_argument("--params", type=Path, help="its parameter file (with --bag)")
    parser.add_argument("--together", action="store_true",
                        help="start this process's IMU publisher with the node, not DRIVER_LEAD_S before")
    args = parser.parse_args()
    met = True
    if args.only != "node":
        startups = process_bag_startups(args.bag, args.params, args.repeats)
        first = statistics.median(startups)
        met = first <= TARGET_S
        print(f"process_bag, {len(startups)} runs: median start-up {first:.2f} s (target <= {TARGET_S:g} s)")
        if args.only == "process_bag":
            return 0 if met else 1
    if args.domain is None:
        args.domain = domain_for_run()
    for cache in args.caches:
        answers = []
        for _ in range(args.repeats):
            with tempfile.TemporaryDirectory() as empty:
                matched, first, step = start_once(args.rate, args.timeout, empty if cache == "cold" else None,
                                                  args.domain, 0.0 if args.together else DRIVER_LEAD_S)
                waited = time.perf_counter()
                while _compiling_children() and time.perf_counter() - waited < 300.0:
                    time.sleep(0.5)
                child = (f", its child compiled for {time.perf_counter() - waited:.0f} s more"
                         if cache == "cold" else "")
            answers.append(first)
            print(f"{cache} cache: IMU subscription matched {matched:.2f} s, first odometry {first:.2f} s "
                  f"after the start, filter step {step}{child}", flush=True)
        first = statistics.median(answers)
        met = met and first <= TARGET_S
        print(f"{cache} cache, {args.repeats} starts: median first odometry {first:.2f} s after the start "
              f"(target <= {TARGET_S:g} s)")
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
