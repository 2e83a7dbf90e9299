"""The package through the real ROS 2 command line, the user's commands as docs/ros.md gives them:
``ros2 run``, ``ros2 launch`` of the installed launch files, ``ros2 param get/set/dump``,
``ros2 topic echo/hz``.

The command line is Jazzy's own, from the vendored sources beside the repository, installed once
into a cached test prefix (:mod:`ros2cli_build`), and the package is laid out as colcon installs it
(``<workspace>/install/sins_ukf_ros``, from setup.py's data_files and console scripts), so the
commands run from the workspace as a user types them. Where ``../shared`` is absent (a user's
clone) the module skips and says why. One started estimator (fed by the replay) serves the
param and topic tests, the module's last; the launch tests, first, start their own. Each command
is run as typed (split as the shell splits it), and stopped, where it runs until stopped, with
SIGINT to its process group: a Ctrl-C.
"""

from __future__ import annotations

import itertools
import os
import re
import selectors
import shlex
import signal
import statistics
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
import rclpy
import ros2cli_build
import yaml
from doc_commands import COMMANDS as DOCUMENTED
from load_helpers import load_factor, scaled
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import domain_id, isolate_environment, ros_context, spin_until
from tf2_msgs_build import build_cache

from sins_ukf_ros import conversions as cv

UNAVAILABLE = ros2cli_build.unavailable()
pytestmark = [pytest.mark.ros, pytest.mark.slow,
              pytest.mark.skipif(UNAVAILABLE is not None, reason=UNAVAILABLE or "")]

ROOT = Path(__file__).resolve().parents[1]
DOMAIN = domain_id()
"""The shared estimator's domain (its param and topic tests)."""
LAUNCH_DOMAIN = domain_id()
"""The launch tests' domain: their nodes, named as the shared one is, must not meet it."""
INSTALLED = "install/sins_ukf_ros/share/sins_ukf_ros"
ESTIMATOR = f"ros2 run sins_ukf_ros estimator --ros-args --params-file {INSTALLED}/params/estimator.yaml"
FEED = ("ros2 run sins_ukf_ros replay --ros-args -p trajectory.type:=stationary "
        "-p trajectory.duration_s:=600.0")
"""The shared estimator's input: the replay at rest for 10 min, data for as long as the tests last."""
COPY_PARAMS = f"cp {INSTALLED}/params/estimator.yaml my_robot.yaml"
ROBOT_EDIT = ("publish_divider: 1", "publish_divider: 2")
"""The test's edit of the robot's copy, as a user edits it: seen in the node, the file applies."""
QUICK_START = ("ros2 launch sins_ukf_ros estimator.launch.py params_file:=my_robot.yaml "
               "imu_topic:=/imu/data_raw fix_topic:=/gps/fix")
NAMESPACED = ("ros2 launch sins_ukf_ros estimator.launch.py params_file:=my_robot.yaml namespace:=robot1 "
              "imu_topic:=imu_raw fix_topic:=/gnss/fix use_sim_time:=true log_level:=warn")
DEMO_LAUNCH = "ros2 launch sins_ukf_ros replay_demo.launch.py"
SHORTER = " duration_s:=5.0"
"""Added to the documented demo: 5 s of the scenario's 60."""
RATE_HZ = 819.2
"""The replay's IMU rate (the ADIS16354 device path), and so the estimator's odometry's."""


@dataclass(frozen=True)
class Workspace:
    """The user's workspace (``install/sins_ukf_ros`` in it) and the environment a sourced Jazzy
    install and workspace give; commands run from it as typed (split as the shell splits them)."""

    path: Path
    env: dict[str, str]

    def in_domain(self, domain: int) -> Workspace:
        return Workspace(self.path, self.env | {"ROS_DOMAIN_ID": str(domain)})

    def run(self, command: str, timeout_s: float = 30.0) -> subprocess.CompletedProcess:
        """``command`` to its end."""
        return subprocess.run(shlex.split(command), cwd=self.path, env=self.env, capture_output=True,
                              text=True, timeout=scaled(timeout_s), check=False)

    def run_together(self, *commands: str, timeout_s: float = 30.0) -> list[subprocess.CompletedProcess]:
        """``commands``, each to its end, started at once: independent queries (``ros2 param get``
        of two parameters), whose start-ups (an interpreter and a node each, a second or more)
        need not wait for each other."""
        started = [subprocess.Popen(shlex.split(command), cwd=self.path, env=self.env, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True) for command in commands]
        try:
            return [subprocess.CompletedProcess(process.args, process.returncode, *outputs)
                    for process, outputs in ((p, p.communicate(timeout=scaled(timeout_s))) for p in started)]
        finally:
            for process in started:
                if process.poll() is None:
                    process.kill()
                    process.wait()

    def start(self, command: str) -> subprocess.Popen:
        """``command`` started in a process group of its own (for :func:`_interrupt`)."""
        return subprocess.Popen(shlex.split(command), cwd=self.path, env=self.env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, start_new_session=True)


@pytest.fixture(scope="module")
def workspace(pytestconfig, tmp_path_factory):
    """The workspace, with the vendored command line built or taken from the cache; the daemons
    the commands start (one per domain) are stopped after."""
    cli = ros2cli_build.build(build_cache(pytestconfig, tmp_path_factory, "ros2cli"))
    work = tmp_path_factory.mktemp("ros2_ws")
    package = ros2cli_build.package_prefix(work / "install" / "sins_ukf_ros")
    ws = Workspace(work, ros2cli_build.environment(cli, package, isolate_environment(DOMAIN) | {
        "ROS_LOG_DIR": str(work / "log")}))
    yield ws
    for domain in (DOMAIN, LAUNCH_DOMAIN):
        ws.in_domain(domain).run("ros2 daemon stop", 60.0)


def _interrupt(process: subprocess.Popen, timeout_s: float = 20.0) -> str:
    """Ctrl-C ``process`` (SIGINT to its process group, as a terminal sends it) and return what
    it printed; it must end on its own."""
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGINT)
    return process.communicate(timeout=scaled(timeout_s))[0]


def _lines_until(process: subprocess.Popen, pattern: str, count: int, timeout_s: float) -> list[str]:
    """The lines ``process`` prints until ``count`` of them match ``pattern`` (or its end, or the
    timeout): the matching ones."""
    found: list[str] = []
    deadline = time.monotonic() + scaled(timeout_s)
    with selectors.DefaultSelector() as selector:
        selector.register(process.stdout, selectors.EVENT_READ)
        while len(found) < count and time.monotonic() < deadline:
            if selector.select(timeout=0.1):
                line = process.stdout.readline()
                if not line:
                    break
                if re.search(pattern, line):
                    found.append(line)
    return found


def _wait_listed(ws: Workspace, command: str, name: str, running: tuple[subprocess.Popen, ...]) -> None:
    """Run ``command`` (``ros2 topic list``, ``ros2 node list``) until it lists ``name``, as a
    user waits for the nodes to come up: the verbs ask the ROS 2 daemon, which the first of them
    starts and which discovers the graph afresh, and until it has they see nothing ("Node not
    found")."""
    deadline = time.monotonic() + scaled(30.0)
    while name not in ws.run(command).stdout.split():
        assert time.monotonic() < deadline, f"{command}: no {name}"
        assert all(process.poll() is None for process in running), [_interrupt(p) for p in running]
        time.sleep(0.2)


ECHO_ONCE = "ros2 topic echo --once /odometry/filtered"


def _echo_once(ws: Workspace) -> subprocess.CompletedProcess:
    """``ros2 topic echo --once`` of the odometry, run again (as a user would) while it cannot yet
    determine the topic's type: echo's own node discovers the graph afresh, and on a loaded machine
    it may not have seen the publisher by the time it looks, although the daemon lists the topic
    (measured: a fresh clone's CI beside two busy processes)."""
    deadline = time.monotonic() + scaled(30.0)
    while True:
        echo = ws.run(ECHO_ONCE, 60.0)
        if echo.returncode == 0 or "Could not determine the type" not in echo.stderr \
                or time.monotonic() > deadline:
            return echo
        time.sleep(0.5)


def test_ros2_run_finds_the_package_s_executables(workspace):
    listed = workspace.run("ros2 pkg executables sins_ukf_ros")
    assert listed.returncode == 0, listed.stderr
    assert {"sins_ukf_ros estimator", "sins_ukf_ros replay", "sins_ukf_ros process_bag"} <= set(
        listed.stdout.splitlines())


def test_launch_show_args_lists_the_estimator_s_arguments(workspace):
    shown = workspace.run("ros2 launch sins_ukf_ros estimator.launch.py --show-args")
    assert shown.returncode == 0, shown.stderr
    listed = set(re.findall(r"^    '(\w+)':", shown.stdout, re.MULTILINE))
    assert listed == {"params_file", "namespace", "imu_topic", "fix_topic", "gnss_vel_topic",
                      "wheel_odom_topic", "odom_topic", "use_sim_time", "log_level"}


def _node_graph(name: str, namespace: str, expected: set[str], timeout_s: float) -> tuple[dict, dict]:
    """(subscribed topics, published topics) of the node in the launch tests' domain, each name ->
    types, as the graph shows them to a third process, once the ``expected`` topics are among them
    (or the timeout)."""
    with ros_context(LAUNCH_DOMAIN) as (context, executor):
        probe = rclpy.create_node("probe", context=context)
        executor.add_node(probe)

        def graph() -> tuple[dict, dict]:
            if (name, namespace) not in probe.get_node_names_and_namespaces():
                return {}, {}
            return (dict(probe.get_subscriber_names_and_types_by_node(name, namespace)),
                    dict(probe.get_publisher_names_and_types_by_node(name, namespace)))

        spin_until(executor, lambda: expected <= set().union(*graph()), timeout_s=timeout_s)
        return graph()


@pytest.mark.parametrize(("command", "node", "topics", "sim_time", "info_logged"), [
    # absolute topic names, taken as given
    (QUICK_START, "/estimator", ("/imu/data_raw", "/gps/fix", "/odometry/filtered"), "False", True),
    # in a namespace: a relative name resolves in it, an absolute one does not; /clock's time;
    # log_level:=warn, so none of the node's INFO lines (its start-up lines)
    (NAMESPACED, "/robot1/estimator", ("/robot1/imu_raw", "/gnss/fix", "/robot1/odometry/filtered"),
     "True", False),
], ids=["quick_start", "namespaced"])
def test_estimator_launch_with_the_robot_s_file_and_topics(workspace, command, node, topics, sim_time,
                                                           info_logged):
    """The quick start for a robot: its own copy of the parameter file (edited: the edit is seen
    in the node), the launch with its topics; the node subscribes to them and to nothing else."""
    ws = workspace.in_domain(LAUNCH_DOMAIN)
    assert ws.run(COPY_PARAMS).returncode == 0
    robot_file = ws.path / "my_robot.yaml"
    robot_file.write_text(robot_file.read_text(encoding="utf-8").replace(*ROBOT_EDIT), encoding="utf-8")
    imu, fix, odometry = topics
    namespace, _, name = node.rpartition("/")
    launch = ws.start(command)
    try:
        _wait_listed(ws, "ros2 node list", node, (launch,))
        subscribed, published = _node_graph(name, namespace or "/", {imu, fix, odometry}, 30.0)
        # the test's own looks wait for the node's discovery up to 10 s (the CLI's default 1 s:
        # "Node not found" beside two busy loops, once, after the node was listed)
        divider, use_sim_time = ws.run_together(f"ros2 param get --timeout 10 {node} publish_divider",
                                                f"ros2 param get --timeout 10 {node} use_sim_time")
    finally:
        output = _interrupt(launch)
    assert launch.returncode == 0, output
    assert subscribed.get(imu) == ["sensor_msgs/msg/Imu"], (subscribed, published)
    assert subscribed.get(fix) == ["sensor_msgs/msg/NavSatFix"], subscribed
    assert not {f"{namespace}/imu/data", f"{namespace}/fix"} & set(subscribed), subscribed
    assert published.get(odometry) == ["nav_msgs/msg/Odometry"], published
    assert divider.stdout.strip() == "Integer value is: 2", divider.stdout + divider.stderr
    assert use_sim_time.stdout.strip() == f"Boolean value is: {sim_time}"
    assert ("[estimator-1] [INFO]" in output) == info_logged and "process started" in output, output


def test_replay_demo_launch_publishes_the_estimate_while_the_replay_runs(workspace):
    """The demo's launch: the estimator answers the replay's readings on /odometry/filtered, and
    the launch ends by itself once the replay is done."""
    with ros_context(LAUNCH_DOMAIN) as (context, executor):
        listener = rclpy.create_node("listener", context=context)
        executor.add_node(listener)
        estimates: dict[int, dict] = {}
        truth: dict[int, object] = {}
        qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        listener.create_subscription(Odometry, "/odometry/filtered", lambda m: estimates.setdefault(
            cv.odometry_from_msg(m)["stamp_ns"], cv.odometry_from_msg(m)), qos)
        listener.create_subscription(Odometry, "/ground_truth/odometry", lambda m: truth.setdefault(
            cv.odometry_from_msg(m)["stamp_ns"], cv.odometry_from_msg(m)["position"]), qos)
        launch = workspace.in_domain(LAUNCH_DOMAIN).start(DEMO_LAUNCH + SHORTER)
        deadline = time.monotonic() + scaled(60.0)
        while launch.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        spin_until(executor, lambda: False, timeout_s=0.5)  # what is still on the way
        output = _interrupt(launch)
    assert launch.returncode == 0, output
    published = int(re.search(r"published (\d+) Imu messages", output).group(1))
    assert published == round(RATE_HZ * 5.0) + 1
    received, answered = map(int, re.search(r"(\d+) IMU messages received, (\d+) odometry published",
                                            output).groups())
    # The wiring: the estimator got the replay's readings and answered each. How many a busy
    # machine loses on the way (sensor-data QoS, best effort) is not this test's subject but
    # test_ros_install's and test_ros_losses': 3963 of 4097 arrived here at a load average of 16 on
    # 2 cores, every one of 4097 on a quieter one.
    assert received >= 0.5 * published and answered == received, output
    assert "[estimator-1] [INFO]" in output  # the default log level: its start-up lines
    # The listener matches the estimator a moment after it starts (a participant's discovery,
    # which a loaded machine delays: a fresh clone's CI beside two busy processes heard 1139 of
    # 4097, its first after 72 % of the replay): from its first estimate to its last, most of the
    # readings' (stamps 1 / RATE_HZ apart), over a tenth of the replay at least.
    heard = sorted(estimates)
    assert heard, output
    from_first = round((heard[-1] - heard[0]) * RATE_HZ / 1e9) + 1
    assert len(heard) >= 0.5 * from_first and from_first >= 0.1 * published, (len(heard), from_first)
    last = max(set(estimates) & set(truth))
    error_m = sum((a - b) ** 2 for a, b in zip(estimates[last]["position"], truth[last], strict=True)) ** 0.5
    assert error_m < 10.0  # 5 s of 20 m/s^2 (250 m travelled), as test_ros_install's bound


def test_the_docs_ros2_commands_are_the_ones_run_here():
    """Each ``ros2`` / ``cp`` command docs/ros.md gives is one these tests run (the demo with
    ``SHORTER`` added, as said there)."""
    run_here = {ESTIMATOR, COPY_PARAMS, QUICK_START, NAMESPACED, DEMO_LAUNCH,
                "ros2 pkg executables sins_ukf_ros",
                "ros2 launch sins_ukf_ros estimator.launch.py --show-args",
                "ros2 topic echo --once /odometry/filtered", "ros2 topic hz /odometry/filtered",
                "ros2 param get /estimator filter_states", "ros2 param set /estimator publish_divider 8",
                "ros2 param dump /estimator"}
    documented = {c.text for c in DOCUMENTED if c.where.startswith("docs/ros.md")
                  and c.text.startswith(("ros2 ", "cp "))}
    assert documented and documented <= run_here, documented - run_here


@pytest.fixture(scope="module")
def estimator(workspace):
    """The documented estimator, fed by the replay (``FEED``), both through ``ros2 run``; yields,
    once its odometry flows, what ``ros2 topic echo --once`` gave then (the first message a user
    sees: test_topic_echo_once_... reads it rather than running the command a second time).

    The tests that use it are this module's last: a module's fixture lives until the module's end,
    and the node with its 819.2 Hz replay takes over half a core (measured: 41 s of CPU while the
    launch tests, which need neither, ran after them for 38 s)."""
    node = workspace.start(ESTIMATOR)
    replay = workspace.start(FEED)
    try:
        # ``topic echo`` of a topic not seen yet ends at once ("Could not determine the type")
        _wait_listed(workspace, "ros2 topic list", "/odometry/filtered", (node, replay))
        echo = _echo_once(workspace)
        assert echo.returncode == 0 and replay.poll() is None, (echo.stdout, echo.stderr, replay.poll())
        yield echo
    finally:
        replay_log = _interrupt(replay)
        estimator_log = _interrupt(node)
    assert node.returncode == 0, estimator_log
    assert replay.returncode == 0, replay_log


def test_topic_echo_once_gives_one_odometry_message_in_the_file_s_frames(estimator):
    echo = estimator  # the fixture's ``ros2 topic echo --once``, run once the odometry flowed
    assert echo.returncode == 0, echo.stderr
    # echo reports the middleware's lost messages (a busy machine) on stdout too: not the message's
    text = re.sub(r"^(A message was lost!!!|\t.*)\n", "", echo.stdout, flags=re.MULTILINE)
    message = yaml.safe_load(text.split("\n---")[0])
    # estimator.yaml's frames (world_frame, base_link_frame)
    assert (message["header"]["frame_id"], message["child_frame_id"]) == ("odom", "base_link")
    covariance = message["pose"]["covariance"]
    assert len(covariance) == 36 and all(covariance[7 * k] > 0 for k in range(6))


def _rate(workspace, topic: str) -> float:
    """The last of two ``average rate`` lines ``ros2 topic hz`` prints (one a second), Hz."""
    return _hz_lines(workspace.start(f"ros2 topic hz {topic}"), 2)[-1]


def _hz_lines(hz: subprocess.Popen, count: int) -> list[float]:
    """The rates of the first ``count`` ``average rate`` lines of ``hz`` (a started ``ros2 topic
    hz``), Hz; ``hz`` is interrupted after."""
    try:
        lines = _lines_until(hz, r"average rate:", count, 30.0 + count)
    finally:
        output = _interrupt(hz)
    assert len(lines) == count, output
    return [float(line.split(":")[1]) for line in lines]


def _windowed_rate(hz: subprocess.Popen, readings: int = 5) -> float:
    """The median of ``readings`` rates ``hz`` (a started ``ros2 topic hz --window``) gives (each
    over its last window of messages: about a second's), the first line (hz's own first second)
    left out, Hz.

    Why not the plain command's second line: that is the mean interval since hz's first message,
    lowered by every message hz's own subscriber (best effort, depth 5) missed in its first two
    seconds, or by a stall of the replay in them: 88.6 Hz once on a loaded machine (under a bound
    of 92.2 from a load factor of 1.01 measured earlier in the session); hz stopped for 0.4 s
    after its first line (SIGSTOP, a stand-in for a busy machine's stall) read 84.2 Hz there,
    and 102.4 Hz as this median (75.2 in the window of the stall). A loss lowers one window's
    rate, a burst after a stall raises one; the median of five is the rate they do not share, and
    still 91.0 or 117.0 Hz for a divider of 9 or 7."""
    rates = _hz_lines(hz, readings + 1)[1:]
    return statistics.median(rates)


def test_topic_hz_sees_the_imu_rate(workspace, estimator):
    # Every reading gives its odometry (publish_divider 1). At 819 Hz hz's own Python subscriber
    # loses messages when the machine is busy (measured 786-819 Hz beside other jobs, 535 Hz at a
    # load average of 11 on 2 cores), so the lower bound is the load factor's; the exact count is
    # the divider test's, at a rate hz keeps up with.
    assert 0.75 * RATE_HZ / load_factor() < _rate(workspace, "/odometry/filtered") < 1.05 * RATE_HZ


def test_param_get_gives_the_file_s_values(workspace, estimator):
    states, frame = workspace.run_together("ros2 param get /estimator filter_states",
                                           "ros2 param get /estimator world_frame")
    assert states.returncode == 0, states.stderr
    assert states.stdout.strip() == "Integer value is: 21"
    assert frame.stdout.strip() == "String value is: odom", frame.stdout + frame.stderr


def _divider(workspace) -> str:
    return workspace.run("ros2 param get --timeout 10 /estimator publish_divider").stdout.strip()


def _stamp_spacings_ns(echo: subprocess.Popen, count: int = 25) -> list[int]:
    """The differences of ``count`` consecutive messages' header stamps, as ``echo`` (a started
    ``ros2 topic echo --csv --field header.stamp``) prints them (``sec,nanosec``), ns."""
    try:
        lines = _lines_until(echo, r"^\d+,\d+$", count, 30.0)
    finally:
        output = _interrupt(echo)
    assert len(lines) == count, output
    stamps_ns = [int(sec) * 1_000_000_000 + int(nanosec) for sec, nanosec in
                 (line.strip().split(",") for line in lines)]
    return [later - earlier for earlier, later in itertools.pairwise(stamps_ns)]


def test_param_set_takes_effect_and_a_bad_value_is_refused_with_the_reason(workspace, estimator):
    echo = hz = None
    try:
        changed = workspace.run("ros2 param set /estimator publish_divider 8")
        assert changed.stdout.strip() == "Set parameter successful", changed.stdout + changed.stderr
        # Three looks at the node after the change, started at once: the stamps' echo, the value's
        # get, the rate's hz (below). Independent observers, each its own interpreter and node,
        # whose start-ups (a second or more each) need not wait for each other: one after the other
        # the test took 23.9-24.3 s, so 17.3-20.4 s (two runs each, beside other jobs).
        echo = workspace.start("ros2 topic echo --csv --field header.stamp /odometry/filtered")
        hz = workspace.start(f"ros2 topic hz --window {round(RATE_HZ / 8)} /odometry/filtered")
        assert _divider(workspace) == "Integer value is: 8"
        # Every 8th solution's odometry: stamps 8 readings apart (9 765 625 ns, the replay's stamps
        # being its start plus k / 819.2 s, rounded to the ns) in the median, whatever the machine's
        # load. Each gap is a whole number of readings, at least 8: a message echo's subscriber
        # lost adds multiples of 8, but readings the estimator's own subscription lost under load
        # (its history 50 deep, 61 ms of readings; counted as missed readings) shift the count,
        # so a gap need not be a multiple of 8 (CI beside two busy processes: 218 readings once).
        reading_ns = 1e9 / RATE_HZ
        spacings_ns = _stamp_spacings_ns(echo)
        readings = [round(gap / reading_ns) for gap in spacings_ns]
        assert all(abs(gap - count * reading_ns) <= 2 and count >= 8
                   for gap, count in zip(spacings_ns, readings, strict=True)), spacings_ns
        assert sorted(readings)[len(readings) // 2] == 8, spacings_ns
        # and ``topic hz`` sees 102.4 Hz; the replay's pacing and hz's subscriber slow down with
        # the machine's load (measured 88 Hz in CI beside two busy processes), so the lower bound
        # is the load factor's, the exact divider the stamps' above; hz's rate over windows of a
        # second, their median (_windowed_rate: what hz lost in its start-up not in it)
        rate_hz = _windowed_rate(hz)
        assert 0.9 * RATE_HZ / 8 / load_factor() < rate_hz < 1.05 * RATE_HZ / 8
        refused = workspace.run("ros2 param set /estimator publish_divider 0")
        # on stderr, exit status 0 (Jazzy's ros2param); the reason is the parameter's range
        assert refused.stderr.strip() == ("Setting parameter failed: Parameter publish_divider out of range. "
                                          "Min: 1, Max: 100000, value: 0"), refused.stdout + refused.stderr
        assert _divider(workspace) == "Integer value is: 8"
    finally:
        for process in (echo, hz):  # those a failed assertion left running (else already ended)
            if process is not None and process.poll() is None:
                _interrupt(process)
        workspace.run("ros2 param set /estimator publish_divider 1")


def test_param_dump_gives_back_every_value_of_the_file(workspace, estimator):
    dumped = workspace.run("ros2 param dump /estimator")
    assert dumped.returncode == 0, dumped.stderr
    values = yaml.safe_load(dumped.stdout)["/estimator"]["ros__parameters"]
    given = yaml.safe_load((ROOT / "params" / "estimator.yaml").read_text(encoding="utf-8"))
    given = given["/**"]["ros__parameters"]
    assert len(given) > 100
    assert {name: values.get(name) for name in given} == given
    assert values["use_sim_time"] is False

