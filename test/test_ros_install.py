"""The package as users get it: ``colcon build`` into a temporary prefix, the executables found
through ``ament_index_python`` exactly as ``ros2 run`` finds them, and the installed ``replay``
and ``estimator`` started as processes the way ``ros2 run`` starts them
(``<prefix>/lib/sins_ukf_ros/<exe> --ros-args --params-file ...``), importing the code from the
install prefix only.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from load_helpers import load_factor, scaled
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import domain_id, isolate_environment, ros_context, spin_until
from sensor_msgs.msg import Imu

from sins_ukf_ros import conversions as cv
from sins_ukf_ros.params import load_estimator_file

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
DOMAIN = domain_id()
PACKAGE = "sins_ukf_ros"
SKIP = ("build", "install", "log", "out", "__pycache__", "*.egg-info")
COMPILE_TIMEOUT_S = 600.0
"""The step's first compile: 30 s on an idle 2-core machine, 69 s measured beside two other helpers'
jobs; this leaves a factor of 8 for a slower or busier machine."""


def _copy_ignore(directory: str, names: list[str]) -> set[str]:
    """The source tree without virtual environments, VCS data, build products and caches."""
    ignored = shutil.ignore_patterns(*SKIP)(directory, names)
    return ignored | {n for n in names if n.startswith(".")}


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """Build a copy of the package with colcon; returns (install prefix, environment for its processes)."""
    workspace = tmp_path_factory.mktemp("colcon_ws")
    shutil.copytree(ROOT, workspace / "src" / PACKAGE, ignore=_copy_ignore)
    env = dict(os.environ, PATH=f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}")
    env.pop("PYTHONPATH", None)
    result = subprocess.run(
        [str(VENV_BIN / "colcon"), "--log-base", str(workspace / "log"), "build", "--base-paths",
         str(workspace / "src"), "--build-base", str(workspace / "build"), "--install-base",
         str(workspace / "install")],
        cwd=workspace, env=env, capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    prefix = workspace / "install" / PACKAGE
    site = prefix / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"
    assert (site / "sins_ukf_core").is_dir() and (site / "sins_ukf_ros").is_dir()
    # What sourcing install/setup.bash does for this package: the prefix on AMENT_PREFIX_PATH,
    # its site-packages on PYTHONPATH. Nothing from the source tree.
    run_env = isolate_environment(DOMAIN) | {"AMENT_PREFIX_PATH": str(prefix), "PYTHONPATH": str(site),
                                             "PYTHONUNBUFFERED": "1"}
    # The compile a user's scripts/env.sh (or a first node start) does: numba's cache lives beside
    # the installed sources, so a fresh prefix has none, and its nodes would run the numpy step
    # while a child compiles (seen: 2 656 of 4 097 readings answered on a loaded machine). Done
    # here, the nodes under test run the step users run, and none leaves a compile behind. The
    # working tree's cache comes along (_numba_cache_along): the same sources, so a load of a second
    # instead of a compile of 30 s (up to 3 min on a loaded machine).
    _numba_cache_along(site)
    compiled = subprocess.run([sys.executable, "-m", "sins_ukf_core.compiled"], cwd=workspace, env=run_env,
                              capture_output=True, text=True, timeout=COMPILE_TIMEOUT_S, check=False)
    assert "compiled filter step ready" in compiled.stdout, compiled.stdout + compiled.stderr
    return prefix, run_env, workspace


def _numba_cache_along(site: Path) -> None:
    """Copy the working tree's numba cache (``__pycache__/*.nbi``, ``*.nbc``, which scripts/env.sh
    wrote) beside the installed copies of the sources it was compiled from. numba keys each entry
    by its source file's modification time and size (colcon's install keeps both) and by the
    function's bytecode and this machine's CPU: an entry the installed sources do not match is
    ignored and compiled again, so the copy can only save time, never run other code."""
    for index in ROOT.glob("sins_ukf_*/**/__pycache__/*.nb[ic]"):
        relative = index.relative_to(ROOT)
        if (site / relative.parent.parent).is_dir():
            (site / relative.parent).mkdir(exist_ok=True)
            shutil.copy2(index, site / relative)


def _ros2_run_path(prefix: Path, executable: str) -> Path:
    """Where ``ros2 run sins_ukf_ros <executable>`` looks: the package's prefix from the ament index."""
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    saved = os.environ.get("AMENT_PREFIX_PATH")
    os.environ["AMENT_PREFIX_PATH"] = str(prefix)
    try:
        found = Path(get_package_prefix(PACKAGE))
        share = Path(get_package_share_directory(PACKAGE))
    finally:
        if saved is None:
            os.environ.pop("AMENT_PREFIX_PATH")
        else:
            os.environ["AMENT_PREFIX_PATH"] = saved
    assert found == prefix
    assert (share / "package.xml").is_file()
    assert (found / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file()
    path = found / "lib" / PACKAGE / executable
    assert path.is_file() and os.access(path, os.X_OK), path
    return path


def test_colcon_build_installs_both_executables_and_the_parameter_files(installed):
    prefix, env, workspace = installed
    for executable in ("estimator", "replay"):
        _ros2_run_path(prefix, executable)
    for name in ("estimator.yaml", "paper_16.yaml", "paper_28.yaml", "replay.yaml", "adis16354.yaml"):
        assert (prefix / "share" / PACKAGE / "params" / name).is_file()
    for name in ("estimator.launch.py", "replay_demo.launch.py"):  # where `ros2 launch` looks
        assert (prefix / "share" / PACKAGE / "launch" / name).is_file()
    assert (prefix / "share" / PACKAGE / "rviz" / "sins_ukf.rviz").is_file()  # docs/ros.md's rviz2 -d
    # The installed code is what runs, not the source tree.
    probe = subprocess.run([sys.executable, "-c", "import sins_ukf_core, sins_ukf_ros.estimator_node as m; "
                            "print(sins_ukf_core.__file__); print(m.__file__)"],
                           cwd=workspace, env=env, capture_output=True, text=True, timeout=60, check=True)
    for line in probe.stdout.split():
        assert line.startswith(str(prefix)), probe.stdout


def test_installed_estimator_refuses_a_bad_parameter(installed):
    prefix, env, workspace = installed
    exe = _ros2_run_path(prefix, "estimator")
    result = subprocess.run([str(exe), "--ros-args", "-p", "integrator:=euler"], cwd=workspace, env=env,
                            capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode != 0
    assert "integrator" in result.stderr and "euler" in result.stderr


@pytest.mark.parametrize("name", ["estimator.yaml", "paper_16.yaml", "paper_28.yaml"])
def test_replay_into_estimator_as_ros2_run_starts_them(installed, name):
    """The installed parameter files' filters: the default (the IMU as the mechanization's input)
    and the paper's two (the IMU as measurements), each through the two installed processes."""
    share = installed[0] / "share" / PACKAGE / "params"
    reliable = ["-p", "qos:=reliable", "-p", "queue_depth:=2000"]
    duration_s = 2.0
    # The replay waits for two subscribers of imu/data, the estimator and the listener (which
    # subscribes there only for this), so that it publishes nothing before the listener's
    # participant is discovered: the truth is reliable, but only towards a matched reader.
    run = _run_as_a_user_does(
        installed, ["--ros-args", "--params-file", str(share / name), *reliable],
        ["--ros-args", "--params-file", str(share / "replay.yaml"), *reliable,
         "-p", f"duration_s:={duration_s}", "-p", f"start_delay_s:={scaled(1.0):.2f}",
         "-p", "rate_factor:=1.0", "-p", "wait_for_subscribers:=2"], hold_replay=True)
    expected = round(819.2 * duration_s) + 1
    assert run["published"] == expected
    # Reliable QoS end to end: every Imu message gave its odometry, stamped as the Imu message
    # (= as the truth), in the frames of estimator.yaml.
    stamps = sorted(run["estimates"])
    assert len(stamps) == expected, run["log"]
    # The truth reaches the listener from the replay's first message only if their match was made
    # by then: the replay waits for the listener's participant (on imu/data, above), then
    # start_delay_s for the reader's side of the match (1 s, scaled by the load factor). Before
    # it waited for the estimator alone the listener was seen matched only at the 994th of 1639
    # messages (load factor 1.8), and at the 858th (781 of 1639) at load factor 1.0: a
    # participant's discovery, not the machine's speed. From the first truth it got, it got every
    # one, to the last (the replay exits only when reliable subscribers have acknowledged everything).
    truth = run["truth"]
    first = next(k for k, stamp in enumerate(stamps) if stamp in truth)
    assert len(truth) >= expected // 2 and all(stamp in truth for stamp in stamps[first:]), (
        len(truth), first)
    assert run["frames"] == {("odom", "base_link")}
    config, _ = load_estimator_file(share / name)  # the file's filter is the one that ran
    diagnostics = run["diagnostics"]
    assert (diagnostics["imu_role"], diagnostics["states"]) == (config.imu_role, str(config.filter_states))
    last = run["estimates"][stamps[-1]]
    assert np.all(np.isfinite(last["pose_covariance"]))
    # 2 s of 20 m/s^2: 40 m; real sensors drift, but not by the whole distance
    assert np.linalg.norm(truth[stamps[-1]]) > 35.0
    assert np.linalg.norm(last["position"] - truth[stamps[-1]]) < 10.0


def _run_as_a_user_does(installed, estimator_args: list[str], replay_args: list[str],
                        hold_replay: bool = False) -> dict:
    """Start ``estimator``, then ``replay``, as two ``ros2 run`` processes with these arguments
    (nothing else: the nodes' own QoS, queue depths and waiting), and listen as a third process
    would (with ``hold_replay``, also to imu/data, best effort, so that a replay told
    ``wait_for_subscribers:=2`` waits for this listener too); returns what the replay published,
    the estimator's last diagnostics, the odometry (by stamp, ns) and its frames, the truth
    positions (by stamp), and the share of paired epochs with the truth inside 3 sigma on every
    position axis."""
    prefix, env, workspace = installed
    estimator_cmd = [str(_ros2_run_path(prefix, "estimator")), *estimator_args]
    replay_cmd = [str(_ros2_run_path(prefix, "replay")), *replay_args]
    with ros_context(DOMAIN) as (context, executor):
        listener = rclpy.create_node("listener", context=context)
        executor.add_node(listener)
        estimates: dict[int, dict] = {}
        frames: set[tuple[str, str]] = set()
        truth: dict[int, np.ndarray] = {}
        diagnostics: list[dict[str, str]] = []

        def on_estimate(msg: Odometry) -> None:
            values = cv.odometry_from_msg(msg)
            estimates[int(values["stamp_ns"])] = values
            frames.add((msg.header.frame_id, msg.child_frame_id))

        def on_truth(msg: Odometry) -> None:
            values = cv.odometry_from_msg(msg)
            truth[int(values["stamp_ns"])] = values["position"]

        qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        listener.create_subscription(Odometry, "odometry/filtered", on_estimate, qos)
        listener.create_subscription(Odometry, "ground_truth/odometry", on_truth, qos)
        if hold_replay:  # counted by the replay's wait_for_subscribers; its messages are not needed
            listener.create_subscription(Imu, "imu/data", lambda data: None, 10, raw=True)
        listener.create_subscription(
            DiagnosticArray, "/diagnostics",
            lambda m: diagnostics.extend({kv.key: kv.value for kv in s.values} for s in m.status), 10)
        estimator = subprocess.Popen(estimator_cmd, cwd=workspace, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        replay = None
        try:
            # The listener is the instrument, not the user's path: it hears the estimator before the
            # replay starts (the replay itself waits for the estimator alone).
            assert spin_until(executor, lambda: listener.count_publishers("odometry/filtered") == 1,
                              timeout_s=20.0)
            replay = subprocess.Popen(replay_cmd, cwd=workspace, env=env, stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, text=True)
            deadline = time.monotonic() + scaled(60.0)  # 5 s of data in real time; a hang guard
            while replay.poll() is None and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            replay_log = replay.communicate(timeout=10)[0]
            assert replay.returncode == 0, replay_log  # exit_when_done
            published = int(re.search(r"published (\d+) Imu messages", replay_log).group(1))
            ended = len(diagnostics)

            def answered() -> bool:
                """Every odometry the estimator says it published heard here, and every reading
                received by it, or none more for two diagnostics periods since the replay's end:
                a best-effort reading lost on a loaded machine never comes, and waiting the whole
                timeout for it (10 s times the load factor) changes nothing asserted."""
                if not diagnostics or len(estimates) < int(diagnostics[-1]["odometry published"]):
                    return False
                # The truth, reliable and in order, up to the last estimate's reading: DDS has
                # acknowledged what waits in the listener's queue, so the replay may have exited
                # while the executor had not taken it yet (a fresh clone's CI beside two busy
                # processes: 1638 of 1639 heard when the spin stopped at the estimates alone).
                if truth and estimates and max(estimates) not in truth:
                    return False
                received = [d["messages received"] for d in diagnostics[ended:]]
                idle = len(received) >= 3 and received[-1] == received[-2] == received[-3]
                return idle or int(diagnostics[-1]["messages received"]) >= published
            spin_until(executor, answered, timeout_s=10.0)
        finally:
            for process in (replay, estimator):
                if process is not None and process.poll() is None:
                    process.terminate()
            estimator_log = estimator.communicate(timeout=20)[0]
    paired = sorted(set(estimates) & set(truth))
    assert paired, estimator_log
    inside = [np.all(np.abs(estimates[t]["position"] - truth[t])
                     <= 3 * np.sqrt(np.diag(estimates[t]["pose_covariance"])[:3])) for t in paired]
    return {"published": published, "diagnostics": diagnostics[-1], "paired": len(paired),
            "inside": float(np.mean(inside)), "log": estimator_log, "estimates": estimates,
            "frames": frames, "truth": truth}


def _compiles_started_in(workspace: Path) -> list[int]:
    """Pids of running compiles a node started (``sins_ukf_core.compiled --nice``) from ``workspace``."""
    pids = []
    for entry in Path("/proc").iterdir():
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
            cwd = (entry / "cwd").resolve()
        except OSError:
            continue
        if b"sins_ukf_core.compiled" in argv and b"--nice" in argv and cwd == workspace.resolve():
            pids.append(int(entry.name))
    return pids


DURATION = ["-p", "duration_s:=5.0"]
"""The one argument added to the documented commands: 5 s of the scenario's 60 (a test's budget)."""


@pytest.mark.parametrize("with_files", [False, True], ids=["bare", "readme_params_files"])
def test_the_two_nodes_as_the_readme_starts_them_agree(installed, with_files):
    """The documented two commands (``ros2 run ... estimator --params-file estimator.yaml``,
    the README's, then docs/nodes.md's ``... replay --params-file replay.yaml``), and the same
    two with no parameter file at all: the built-in defaults agree (one world frame, the replay's
    sensor, a filter whose covariance holds on it), the replay waits for the estimator, so every
    reading is answered and the truth stays inside 3 sigma."""
    share = installed[0] / "share" / PACKAGE / "params"
    estimator_args = ["--ros-args", "--params-file", str(share / "estimator.yaml")] if with_files else []
    replay_args = (["--ros-args", "--params-file", str(share / "replay.yaml"), *DURATION] if with_files
                   else ["--ros-args", *DURATION])
    run = _run_as_a_user_does(installed, estimator_args, replay_args)
    assert run["published"] == round(819.2 * 5.0) + 1
    diagnostics = run["diagnostics"]
    # Sensor-data QoS (best effort) end to end: on an idle machine every reading arrives (measured:
    # all of them in every run); a loaded one drops more the busier it is (measured: 3293 of 4097
    # beside two busy processes), never the start of the run (the replay waits for the
    # estimator), which is what wrecked the estimate: the truth's 3-sigma check below.
    received = int(diagnostics["messages received"])
    assert received >= 0.99 / load_factor() * run["published"], run["log"]
    assert int(diagnostics["messages rejected"]) == 0
    # the default filter, with the file or without: 21 states, the IMU as the mechanization's input
    assert (diagnostics["imu_role"], diagnostics["states"]) == ("input", "21")
    assert diagnostics["filter step"] == "compiled (numba)"  # compiled by the fixture: not left to chance
    assert not _compiles_started_in(installed[2]), "a node left a background compile running"
    # The truth and the odometry the listener paired (it matches the replay's truth publisher a
    # moment after the replay starts, so it may miss the first few): all inside 3 sigma.
    assert run["paired"] >= 0.5 * run["published"]
    assert run["inside"] == 1.0, run["inside"]
