"""SIGTERM is handled as SIGINT is: ``process_bag`` mid-run and the two nodes, each started as a
user starts it, in a process of its own.

``process_bag``: exit code 130 (SIGINT) or 143 (SIGTERM), one line saying so, no output and no
hidden ``.partial`` directory left, its step worker ended. The nodes: a line saying which signal
stopped them, exit code 0, no traceback, no child process left.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from bag_helpers import static_bag
from load_helpers import scaled
from ros_helpers import domain_id, isolate_environment

from sins_ukf_ros.bags.pipeline import PIPELINE_MIN_MESSAGES

ROOT = Path(__file__).resolve().parents[1]
MESSAGES = 2 * PIPELINE_MIN_MESSAGES  # a run with its step worker, long enough to be stopped mid-way
POLL_S = 0.01
DOMAIN = domain_id()


def _children(pid: int) -> set[int]:
    """The live child processes of ``pid`` (Linux /proc)."""
    try:
        return {int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()}
    except OSError:
        return set()


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _wait_for(process: subprocess.Popen, condition) -> None:
    """Poll until ``condition()``; fails if ``process`` ends first (no wall-clock limit: the
    process ending is the bound)."""
    while not condition():
        assert process.poll() is None, f"ended (exit {process.returncode}) before the signal"
        time.sleep(POLL_S)


@pytest.fixture(scope="module")
def long_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return static_bag(tmp_path_factory.mktemp("long"), "sqlite3", MESSAGES, with_truth=False)


@contextmanager
def _interruptible() -> Iterator[None]:
    """Processes started inside take Ctrl-C as a terminal's user meets it, whatever this suite's own
    disposition: a suite started in the background by a shell without job control (``cmd &`` in a
    script) ignores SIGINT, an ignored signal stays ignored across exec, and Python then installs
    no KeyboardInterrupt handler, so process_bag would (rightly, as under ``nohup``) run through a
    SIGINT to its end. The default restored for the start only (the main thread: ``signal`` works
    there alone; pytest runs its tests there)."""
    previous = signal.getsignal(signal.SIGINT)
    if previous is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
    try:
        yield
    finally:
        if previous is signal.SIG_IGN:
            signal.signal(signal.SIGINT, previous)


@pytest.mark.parametrize(("signum", "exit_code", "line"), [
    (signal.SIGTERM, 143, "process_bag: terminated (SIGTERM); no output written"),
    (signal.SIGINT, 130, "process_bag: interrupted; no output written")])
def test_process_bag_stopped_mid_run_leaves_nothing(long_bag, tmp_path, signum, exit_code, line):
    output = tmp_path / "out"
    with _interruptible():
        process = subprocess.Popen(
            [sys.executable, "-m", "sins_ukf_ros.process_bag", str(long_bag), "--params",
             str(ROOT / "params" / "estimator.yaml"), "--output", str(output), "--csv",
             str(tmp_path / "out.csv"), "--quiet"], cwd=tmp_path, env=dict(os.environ, PYTHONPATH=str(ROOT)),
            text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    # Mid-run: the output bag's temporary directory made and the step worker stepping.
    _wait_for(process, lambda: list(tmp_path.glob(".out.*.partial")) and _children(process.pid))
    workers = _children(process.pid)
    process.send_signal(signum)  # to this process alone, as `kill PID` does: the worker is its business
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == exit_code, stderr
    assert stderr.splitlines() == [line] and stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == [], "output or a hidden .partial left behind"
    # Ended by process_bag's clean-up, or (a signal landing where that cannot reach it, as while
    # the worker is being started) by itself within a second of finding its parent gone.
    deadline = time.monotonic() + scaled(5.0)
    while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(POLL_S)
    assert not any(_alive(pid) for pid in workers), "the step worker outlived process_bag"


def _node(module: str, domain: int, *ros_args: str) -> subprocess.Popen:
    env = isolate_environment(domain) | {"PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([sys.executable, "-m", module, "--ros-args", *ros_args], cwd=ROOT, env=env,
                            text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)


@pytest.mark.ros
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
@pytest.mark.parametrize(("module", "started", "stopped"), [
    ("sins_ukf_ros.estimator_node", "aiding: ", "stopped by {}: 0 IMU messages received, 0 odometry"),
    ("sins_ukf_ros.replay_node", "readings (real", "stopped by {}: published 0 Imu messages")])
def test_a_node_stopped_by_a_signal_says_so_and_exits_cleanly(module, started, stopped, signum):
    """The replay waits for a subscriber that never comes (its default), the estimator for IMU
    messages: each is stopped while it waits."""
    process = _node(module, DOMAIN)
    log = []
    try:
        while not any(started in text for text in log):  # its last start-up line: spinning from now on
            text = process.stdout.readline()
            assert text, f"ended before it started: {''.join(log)}"
            log.append(text)
        # rclpy's handlers are in place from before the node was made: a signal now stops it. A
        # moment's wait: a log line reaches the pipe before its copy to /rosout is published, and a
        # signal in between makes rclpy say it could not publish that copy (not what is tested)
        time.sleep(scaled(0.2))
        children = _children(process.pid)
        process.send_signal(signum)
        log.append(process.communicate(timeout=60)[0])
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    text = "".join(log)
    assert process.returncode == 0, text
    assert stopped.format(signal.Signals(signum).name) in text
    assert "Traceback" not in text and "terminate called" not in text, text
    assert "Failed to publish" not in text, text  # the line went to a /rosout already gone
    assert not any(_alive(pid) for pid in children | _children(process.pid)), "a child process left running"
