"""Every command README.md and docs/*.md give works as written: a documented command that breaks
(a module renamed, a flag renamed, a script moved, a file it names gone) fails here.

What counts as a command (test/doc_commands.py finds them):

- in a fenced ``bash`` / ``sh`` block, every line that is not a comment;
- in any fenced block, a line after a ``$ `` prompt (``console``, ``text``); in an untagged block
  also a line that starts with a console script of setup.py or with ``.venv/bin/`` (how
  docs/study.md writes the study's commands);
- inline code that starts with ``.venv/bin/`` or ``make ``, or names a ``bench/*.py`` script, which
  is run as ``.venv/bin/python bench/...`` (the README: "All from ``.venv/bin/python
  bench/<script>.py``").

A trailing backslash continues a line, a trailing ``# comment`` is not part of the command, and a
command whose output a console block shows as ``prog: error: ...`` is documented to fail: it must
fail with that line.

How each is checked: from the root of a fresh copy of the repository (the entries git tracks,
with their working-tree content; ``.venv`` linked in, ``../shared`` beside it), so whatever a
command writes (bags, plots, CSV, ``docs/study``) lands in the copy. The repository is copied once
per session; each run's copy is a tree of hard links to that one (its directories its own), but
for what the run names as its outputs (OUTPUT_OPTIONS), copied: a file a command creates, replaces
or deletes is its copy's alone, and one it rewrites in place, which would reach every copy through
the shared file, is found after the run (its size or modification time moved) and fails that
run. With ``.venv/bin`` first on
PATH and no PYTHONPATH (the project must be importable through its install in the venv, not
through pytest's ``pythonpath``); on a ROS domain of this module's own with localhost discovery.
The runs are made before the tests, two at a time (they are mostly Python start-up and imports,
over 40 s of CPU in all), one that starts ROS nodes at a time, each once however many documented
commands share it. Each ``&&`` step on its own:

- ``bash scripts/env.sh`` is syntax-checked, not run: it could re-install into the venv that runs
  this test.
- ``python -m pytest ...`` is collected (``--collect-only``), not run: the suite would run itself.
- ``make TARGET``: the target must exist (``make -n``), and each command of its recipe is checked
  as a documented one.
- a console script given the arguments the docs also give ``python -m`` its module (``process_bag
  sample_bag ...`` beside ``.venv/bin/python -m sins_ukf_ros.process_bag sample_bag ...``): run with
  ``--help``, every documented option appearing in the help; the ``-m`` run checks the arguments.
- ``...`` in place of the arguments: run with ``--help``. ``<name>`` in a path is a pattern: it
  must match a file.
- a step in SHORTENED runs with the options given there, each documented option keeping its
  place and only its value changing, so a renamed one still fails; with ``--help``, every
  documented option must appear in the help.
- anything else runs as written and must finish within COMMAND_TIMEOUT_S: a newly documented
  command that takes longer fails here until SHORTENED says how to shorten it.

Commands that need a real ROS 2 install (NEEDS_ROS_INSTALL) cannot run here; test/test_ros_install.py
builds the package with colcon and starts its executables as ``ros2 run`` does, and
test/test_ros2_cli.py runs docs/ros.md's ``ros2`` commands as written with the vendored Jazzy
command line. Here the executables they name must be console scripts of setup.py, the parameter
files they name must exist under params/, the launch files under launch/, and colcon must offer
the options they use.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import os
import re
import shlex
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest
from doc_commands import COMMANDS, CONSOLE_SCRIPTS, DOCS, ROOT, Documented, steps
from load_helpers import load_factor, scaled
from ros_helpers import domain_id

VENV_BIN = ROOT / ".venv" / "bin"
PACKAGE = "sins_ukf_ros"
# Reserved for the session, as every ROS test module's (ros_helpers.domain_id): the demo and the
# nodes it runs take it through ROS_DOMAIN_ID, so no other run on the machine meets them.
DOMAIN = domain_id()
# A bound for the quiet machine, scaled by the session's load factor (load_helpers): measured at
# load factor 1.81 (two at a time, other jobs beside), the slowest runs took 12.6 s (the demo),
# 10.2 s (bench/gnss_correlation.py) and 7.2 s (the car's process_bag), so about 7 s quiet; 30 s is
# four times that, room for the runs' own pairing (each has half the machine the factor's loop
# had) and a load that rises after the factor was measured.
COMMAND_TIMEOUT_S = 30.0
# The repository's neighbours that documented commands read (../shared/data/...).
SIBLINGS = ("shared",)

ENV_SCRIPT = ["bash", "scripts/env.sh"]
PLACEHOLDER = re.compile(r"<[^<>]+>")
NODE_MODULES = ("sins_ukf_ros.demo", "sins_ukf_ros.replay_node", "sins_ukf_ros.estimator_node")

HELP: dict[str, str | None] = {"--help": None}
SMALL_FULL_STUDY = {"--experiments": "E1", "--runs": "2", "--duration": "1"}
SMALL_QUICK_STUDY = {"--runs": "2", "--duration": "1"}
SMALL_SOAK = {"--duration": "2", "--chunk": "1", "--block": "1"}
CAR_WINDOW = {"--playback-duration": "10"}
CAR_GAP_WINDOW = {"--drop": "/fix:6-9", "--playback-duration": "10"}


def _car(params: str, output: str, options: str = "") -> str:
    """A documented process_bag step on the car's recording with the truth, as the docs write it."""
    return (f".venv/bin/python -m sins_ukf_ros.process_bag ../shared/data/comma2k19_ex1 --params "
            f"params/{params}.yaml --output {output} --truth-topic /ground_truth/odometry{options}")


SMALL_PROCESS_BAG_BENCH = {"--messages": "1000", "--breakdown": "200", "--states": "16"}
# Documented steps that take minutes as written, and the option values that make them take
# seconds (None: an option without a value).
SHORTENED: dict[str, dict[str, str | None]] = {
    # the README's suite, collected: three workers each collect all of it (10 s of CPU) -> one worker,
    # the same options and collection
    ".venv/bin/python -m pytest -q -n 3 --dist loadfile": {"-n": "1"},
    # 20 s of data in real time -> 1 s as fast as possible
    ".venv/bin/python -m sins_ukf_ros.demo": {"--duration": "1", "--rate-factor": "0"},
    # E1-E5, 50 runs of 100 s (430 s) -> E1, 2 runs of 1 s; the quick study -> 2 runs of 1 s (their
    # sins-ukf-study twins run with --help: _same_as_a_module_run)
    ".venv/bin/python -m sins_ukf_core.study --config params/study_paper.yaml --out docs/study":
        SMALL_FULL_STUDY,
    ".venv/bin/python -m sins_ukf_core.study --config params/study_paper.yaml": SMALL_FULL_STUDY,
    ".venv/bin/python -m sins_ukf_core.study --experiments E1,E2 --runs 10 --duration 20 --out out/quick":
        SMALL_QUICK_STUDY,
    # docs/smoother.md's hour at 200 Hz (90 s, 834 MB) -> 20 s: also the car_hour that process_bag
    # --smooth reads there (4001 readings: seconds)
    ".venv/bin/python -m sins_ukf_ros.record_sim car_hour --params params/replay_car_hour.yaml "
    "--duration 3600": {"--duration": "20"},
    # 10 s of 819.2 Hz data -> 1 s: also the sample_bag the later bag commands read
    ".venv/bin/python -m sins_ukf_ros.record_sim sample_bag --params params/replay.yaml --duration 10":
        {"--duration": "1"},
    # alone, with no estimator to wait for (the replay node waits for a subscriber by default)
    ".venv/bin/python -m sins_ukf_ros.replay_node --ros-args -p bag:=sample_bag -p rate_factor:=4.0":
        {"-p wait_for_subscribers": "0"},
    # the benchmarks (minutes) at the smallest sizes that still go through every stage
    ".venv/bin/python bench/bench_step.py": {"--steps": "50", "--repeats": "1", "--filterpy-steps": "20"},
    ".venv/bin/python bench/bench_step.py --calibration": {"--steps": "50", "--repeats": "1"},
    ".venv/bin/python bench/bench_study.py": {"--repeats": "1", "--runs": "2", "--duration": "1"},
    # both BROAD trials (about 1 min) -> the first 15 s of one (10 s levelling, 5 s scored)
    ".venv/bin/python bench/attitude_broad.py": {"--only": "02", "--max-s": "15"},
    ".venv/bin/python bench/attitude_broad.py --truth-lag 1.2": {"--only": "02", "--max-s": "15"},
    ".venv/bin/python bench/attitude_broad.py --segments 10": {"--only": "02", "--max-s": "15"},
    ".venv/bin/python bench/bench_process_bag.py": SMALL_PROCESS_BAG_BENCH,
    ".venv/bin/python bench/bench_process_bag.py --breakdown 0":
        SMALL_PROCESS_BAG_BENCH | {"--breakdown": "0"},
    ".venv/bin/python bench/bench_process_bag.py --states 21 16":
        {"--messages": "1000", "--breakdown": "200"},
    # 100 000 messages with fixes and wheel odometry (22.5 s at load factor 1.81, over 30 s in CI)
    ".venv/bin/python bench/bench_process_bag.py --states 16 --aiding": {"--messages": "1000"},
    # the mechanization's cases: a 60 s manoeuvre and 10 s spins -> 2 s and 0.5 s
    ".venv/bin/python bench/mechanization_order.py": {"--duration": "2", "--spin-s": "0.5"},
    # interval means, 60 s of the manoeuvres at four rates for every filter (a minute) -> 2 s
    ".venv/bin/python bench/interval_mean_order.py": {"--duration": "2"},
    # the smoother's cost, 600 s at 200 Hz (about 20 s of CPU, 1.3 GB on disk) -> 5 s
    ".venv/bin/python bench/bench_smoother.py --duration 600 --rate 200 --repeat 1": {"--duration": "5"},
    # the same at 60 s, three repeats for the median (20 s) -> 5 s, once
    ".venv/bin/python bench/bench_smoother.py --duration 60 --rate 200 --repeat 3":
        {"--duration": "5", "--repeat": "1"},
    # the measurement formulation's, 16 and 28 states (5 and 40 s) -> 5 s, once
    ".venv/bin/python bench/bench_smoother.py --duration 60 --rate 200 --repeat 3 --imu-role measurement "
    "--states 16": {"--duration": "5", "--repeat": "1"},
    ".venv/bin/python bench/bench_smoother.py --duration 60 --rate 200 --repeat 3 --imu-role measurement "
    "--states 28": {"--duration": "5", "--repeat": "1"},
    # every formulation on the real recordings' windows (two minutes) -> two windows each
    ".venv/bin/python bench/formulations_real_data.py": {"--windows": "2"},
    # the one-hour soak -> 2 s
    ".venv/bin/python bench/soak.py": SMALL_SOAK,
    ".venv/bin/python bench/soak.py --duration 120": SMALL_SOAK,
    # the car's fixes' correlation, the whole 60 s bag four times (40 s) -> its first 20 s
    ".venv/bin/python bench/gnss_correlation.py": {"--first-s": "20"},
    # the 3-sigma table of docs/results.md, seven runs of the recordings (15-25 s) -> the Jackal's;
    # the earlier commit's files need a git clone (the copy here is none): its options only
    ".venv/bin/python bench/truth_coverage.py": {"--only": "jackal"},
    ".venv/bin/python bench/truth_coverage.py --config 78825ca": HELP,
    # the three foot trials (37 s at load 8-11) -> the first
    ".venv/bin/python bench/truth_coverage.py --only foot1,foot2,foot3": {"--only": "foot1"},
    # nine runs of 90 s (six 1 s bursts at 20 or 30 s, three clean runs) -> 40 s: each burst and 9 s
    # or more after it
    ".venv/bin/python bench/health_bursts.py": {"--duration": "40"},
    # every filter's GNSS update and late fix, 50 repeats -> 1
    ".venv/bin/python bench/bench_aiding.py": {"--repeats": "1"},
    # each update beside the step, 200 of each (5 s) -> 5
    ".venv/bin/python bench/bench_updates.py": {"--repeats": "5"},
    ".venv/bin/python bench/bench_updates.py --cpu": {"--repeats": "5"},
    ".venv/bin/python bench/bench_updates.py --cpu --alone": {"--repeats": "5"},
    # the study serially and on 1 and 2 workers, 24 batches of 20 runs of 20 s (4 min here) -> E1's
    ".venv/bin/python bench/bench_cluster.py --experiments E1,E2,E3,E5,E6 --runs 20 --duration 20":
        {"--experiments": "E1", "--runs": "2", "--duration": "1"},
    ".venv/bin/python bench/bench_cluster.py": {"--experiments": "E1", "--runs": "2", "--duration": "1"},
    # E7, 50 runs of 180 s for 12 batches (6 min) -> 2 runs of 5 s
    ".venv/bin/python -m sins_ukf_core.study.aided --out docs/study/E7": {"--runs": "2", "--duration": "5"},
    # the car's 60 s recording (several seconds each, eleven commands) -> its first 10 s
    # (process_bag --playback-duration), an outage's --drop /fix:20-40 -> 6-9 s inside them
    _car("car_comma2k19", "car_out"): CAR_WINDOW,
    _car("car_comma2k19", "car_gap", " --drop /fix:20-40"): CAR_GAP_WINDOW,
    _car("car_comma2k19", "car_gap_smoothed", " --drop /fix:20-40 --smooth"): CAR_GAP_WINDOW,
    _car("car_comma2k19", "car_smoothed", " --drop /fix:20-40 --smooth --tum car_smoothed.tum"):
        CAR_GAP_WINDOW,
    _car("car_comma2k19", "car_plotted", " --drop /fix:20-40 --plots car_plots --tum car.tum"):
        CAR_GAP_WINDOW,
    _car("car_comma2k19_calibrated", "car_cal"): CAR_WINDOW,
    _car("car_comma2k19_calibrated", "car_cal_gap", " --drop /fix:20-40"): CAR_GAP_WINDOW,
    _car("car_comma2k19_gnss_error", "car_gm"): CAR_WINDOW,
    _car("car_comma2k19_gnss_error", "car_gm_gap", " --drop /fix:20-40"): CAR_GAP_WINDOW,
    _car("car_comma2k19_auto", "car_auto"): CAR_WINDOW,
    _car("car_comma2k19_auto", "car_auto_gap", " --drop /fix:20-40"): CAR_GAP_WINDOW,
    # several ROS processes for minutes, on a fixed --domain; test/test_ros_faults.py runs the
    # fault scenarios at test sizes
    ".venv/bin/python bench/bench_ros_nodes.py": HELP,
    ".venv/bin/python bench/bench_ros_nodes.py --states 21 --rates 819.2 1000 --aided --fix-delay 0.1 "
    "--duration 20": HELP,
    ".venv/bin/python bench/bench_ros_nodes.py --states 21 --rates 819.2 --aided --fix-delay 0.1 "
    "--duration 20 -p late_catch_up_steps:=0": HELP,
    ".venv/bin/python bench/bench_ros_nodes.py --states 21 --rates 819.2 1000 --duration 20": HELP,
    ".venv/bin/python bench/bench_ros_nodes.py --states 21 --rates 819.2 1000 --aided --fix-delay 0.1 "
    "--duration 20 -p realtime_priority:=50": HELP,
    ".venv/bin/python bench/bench_ros_nodes.py --states 21 --rates 819.2 1000 --aided --fix-delay 0.1 "
    "--duration 20 -p realtime_priority:=50 --bench-priority 0": HELP,
    ".venv/bin/python bench/bench_ros_nodes.py --states 21 --rates 819.2 1000 --aided --fix-delay 0.1 "
    "--duration 20 -p realtime_priority:=50 --probe probe_run": HELP,
    ".venv/bin/python bench/latency_probe.py": HELP,
    # a late fix's cost, 10 s of a car at 819.2 Hz twice (10 s) -> 2 s
    ".venv/bin/python bench/bench_late.py": {"--duration": "2"},
    ".venv/bin/python bench/bench_late.py --delay 0 --budgets 0": {"--duration": "2"},
    ".venv/bin/python bench/bench_startup.py": HELP,
    # the car's command three times and its imu step (30 s) -> once, on the recording's first 10 s
    # (14 s of CPU -> 6); process_bag's start-up, four runs of the car (30 s) -> its options only
    ".venv/bin/python bench/bench_process_bag.py --recording car --repeats 3":
        {"--repeats": "1"} | CAR_WINDOW,
    # the same with its splits, two runs and three splits (21.5 s beside other jobs) -> one run, two
    # splits, the first 10 s: the runs' loop is the same code for one, the splits' ratios and
    # median need two
    ".venv/bin/python bench/bench_process_bag.py --recording car --repeats 2 --split-runs 3":
        {"--repeats": "1", "--split-runs": "2"} | CAR_WINDOW,
    ".venv/bin/python bench/bench_startup.py --only process_bag --repeats 3": HELP,
    ".venv/bin/python bench/faults.py": HELP,
    # the filter's faults table, 18 scenarios of 90 s beside their clean runs (20 s) -> 40 s runs
    ".venv/bin/python bench/faults.py --table": {"--duration": "40"},
    # docs/allan.md's record lengths, 4 seeds of records up to 300 h (about a minute) -> 1 seed up
    # to 5 h
    ".venv/bin/python bench/allan_record_length.py --seeds 4 --max-hours 300":
        {"--seeds": "1", "--max-hours": "5"},
}

# Where setup.py's data_files put params/*.yaml in an install prefix.
INSTALLED_PARAMS = f"install/{PACKAGE}/share/{PACKAGE}/params/"
# Documented commands that need a real ROS 2 install (a workspace, ros2, colcon's setup.bash).
NEEDS_ROS_INSTALL = (
    "cd ~/ros2_ws/src && git clone <this repository> sins_ukf && cd ~/ros2_ws",
    "colcon build --packages-select sins_ukf_ros && source install/setup.bash",
    "ros2 run sins_ukf_ros estimator --ros-args --params-file "
    "install/sins_ukf_ros/share/sins_ukf_ros/params/estimator.yaml",
    "ros2 run sins_ukf_ros replay --ros-args --params-file "
    "install/sins_ukf_ros/share/sins_ukf_ros/params/replay.yaml",
    "ros2 run sins_ukf_ros estimator --ros-args --params-file params/estimator.yaml",
    "ros2 run sins_ukf_ros estimator --ros-args --params-file params/estimator.yaml "
    "-r imu/data:=/imu/data_raw",
    "ros2 run sins_ukf_ros estimator --ros-args --params-file params/paper_16.yaml",
    "ros2 run sins_ukf_ros replay --ros-args -p bag:=sample_bag -p rate_factor:=4.0 "
    "-p wait_for_subscribers:=1",
    # docs/ros.md's: each run as written by test_ros2_cli.py, with the vendored Jazzy command line
    f"cp {INSTALLED_PARAMS}estimator.yaml my_robot.yaml",
    "ros2 launch sins_ukf_ros estimator.launch.py params_file:=my_robot.yaml imu_topic:=/imu/data_raw "
    "fix_topic:=/gps/fix",
    "ros2 launch sins_ukf_ros estimator.launch.py params_file:=my_robot.yaml namespace:=robot1 "
    "imu_topic:=imu_raw fix_topic:=/gnss/fix use_sim_time:=true log_level:=warn",
    "ros2 launch sins_ukf_ros replay_demo.launch.py",
    "ros2 pkg executables sins_ukf_ros",
    "ros2 topic echo --once /odometry/filtered",
    "ros2 topic hz /odometry/filtered",
    "ros2 param get /estimator filter_states",
    "ros2 param set /estimator publish_divider 8",
    "ros2 param dump /estimator",
)
# Documented commands that read ../shared/data without naming it (a script that finds it beside the
# repository).
READS_SHARED_DATA = (".venv/bin/python bench/formulations_real_data.py",
                     ".venv/bin/python bench/car_lag.py",
                     ".venv/bin/python bench/gnss_correlation.py",
                     ".venv/bin/python bench/truth_coverage.py",
                     ".venv/bin/python bench/truth_coverage.py --config 78825ca",
                     ".venv/bin/python bench/bench_process_bag.py --recording car --repeats 3",
                     ".venv/bin/python bench/bench_startup.py --only process_bag --repeats 3")

# Documented commands that do not work as written, until the docs are fixed (strict: a fixed one
# fails here as XPASS, so that its entry goes).
KNOWN_BROKEN: dict[str, str] = {}

# Files documented commands read that earlier documented commands write (the docs give them in
# that order), and the command that writes each.
PRODUCED_BY = {
    "sample_bag": ".venv/bin/python -m sins_ukf_ros.record_sim sample_bag --params params/replay.yaml "
                  "--duration 10",
    "car_hour": ".venv/bin/python -m sins_ukf_ros.record_sim car_hour --params params/replay_car_hour.yaml "
                "--duration 3600",
    "sample_out": ".venv/bin/python -m sins_ukf_ros.process_bag sample_bag --imu-topic /imu/data "
                  "--params params/estimator.yaml --output sample_out --truth-topic /ground_truth/odometry "
                  "--csv sample.csv --plots sample_plots",
    "foot.csv": ".venv/bin/python -m sins_ukf_ros.process_bag ../shared/data/pyshoe/2017-11-22-11-22-03 "
                "--params params/foot_pyshoe.yaml --output foot_out --truth-topic /ground_truth/odometry "
                "--truth-local-frame vicon --csv foot.csv",
    # docs/allan.md: 4 h of the simulated ADIS16354 at rest (about 3 s), which sins-ukf-allan reads
    "still_adis16354.csv": ".venv/bin/python -m sins_ukf_ros.allan_sim --output still_adis16354.csv "
                           "--hours 4 --rate 10",
}
# The docs' corrupt input: the Jackal bag cut off after its first 4 KiB, so the header record is
# there and the index it points to is not (a download that broke off), which gives the message
# docs/bags.md shows.
TRUNCATED_BAG = "truncated.bag"
JACKAL_BAG = ROOT.parent / "shared" / "data" / "robot_localization_test2.bag"
TRUNCATED_BAG_BYTES = 4096
PREPARED_INPUTS = (*PRODUCED_BY, TRUNCATED_BAG)
# Options through which the documented commands name what they write.
OUTPUT_OPTIONS = ("--output", "-o", "--out", "--csv", "--plots")
RECORDER_MODULE = "sins_ukf_ros.record_sim"  # its first argument is the bag it writes


def _module(argv: list[str]) -> str | None:
    """The Python module a step runs (``python -m M`` or a console script), if any."""
    if argv[1:2] == ["-m"]:
        return argv[2]
    return CONSOLE_SCRIPTS.get(argv[0])


def _arguments(argv: list[str]) -> list[str]:
    """The arguments after the program (after ``python -m M`` for a module)."""
    return argv[3:] if argv[1:2] == ["-m"] else argv[1:]


def _shortened(argv: list[str], overrides: Mapping[str, str | None]) -> list[str]:
    """``argv`` with each option of ``overrides`` set: its value replaced where documented, else
    appended; ``-p NAME`` is the ROS parameter given as ``-p NAME:=VALUE``."""
    shortened = list(argv)
    for option, value in overrides.items():
        if option.startswith("-p "):
            setting = f"{option.removeprefix('-p ')}:="
            documented = [i for i, token in enumerate(shortened) if token.startswith(setting)]
            if documented:
                shortened[documented[0]] = f"{setting}{value}"
            else:
                shortened += ["-p", f"{setting}{value}"]
        elif option in shortened:
            if value is not None:
                shortened[shortened.index(option) + 1] = value
        else:
            shortened += [option] if value is None else [option, value]
    return shortened


def _written(argv: list[str]) -> set[str]:
    """What a step names as its outputs."""
    written = {argv[i + 1] for i, token in enumerate(argv[:-1]) if token in OUTPUT_OPTIONS}
    if _module(argv) == RECORDER_MODULE:
        written.update([a for a in _arguments(argv) if not a.startswith("-")][:1])
    return written


def _inputs(argv: list[str], documented_error: str | None) -> frozenset[str]:
    """The prepared files a step's copy gets: those it names (``bag:=NAME`` included) and reads.

    A step the docs show failing gets every prepared file it names, outputs included: the docs
    show it after the commands that made them, and what it refuses is about them (an output that
    exists already)."""
    named = {value for token in argv for value in (token, token.partition(":=")[2])
             if value in PREPARED_INPUTS}
    return frozenset(named if documented_error else named - _written(argv))


@dataclass(frozen=True)
class Run:
    """A program to run from the root of a fresh copy of the repository."""

    argv: tuple[str, ...]
    assignments: tuple[tuple[str, str], ...] = ()  # NAME=value before the program
    inputs: frozenset[str] = frozenset()  # the prepared files the copy gets

    @property
    def starts_ros_nodes(self) -> bool:
        return _module(list(self.argv)) in NODE_MODULES and "--help" not in self.argv


@dataclass(frozen=True)
class Ran:
    run: Run
    workspace: Path
    returncode: int | None = None
    stdout: str = ""
    stderr: str = ""
    problem: str | None = None  # why there is no exit status
    wall_s: float = 0.0

    def report(self) -> str:
        return (f"ran {shlex.join(self.run.argv)} in {self.workspace}: exit {self.returncode} after "
                f"{self.wall_s:.1f} s\n"
                f"stdout: {self.stdout[-2000:]}\nstderr: {self.stderr[-3000:]}")


def _split_assignments(step: list[str]) -> tuple[dict[str, str], list[str]]:
    """The ``NAME=value`` settings before a step's program, and the rest."""
    settings = list(itertools.takewhile(lambda token: re.fullmatch(r"[A-Z_][A-Z0-9_]*=.*", token), step))
    return dict(token.partition("=")[::2] for token in settings), step[len(settings):]


def _patterns(argv: list[str]) -> list[str]:
    return [token for token in argv if PLACEHOLDER.search(token)]


def _is_run(argv: list[str]) -> bool:
    """Whether a step is checked by running it: all but the env script, make and patterns."""
    return argv != ENV_SCRIPT and argv[0] != "make" and not _patterns(argv)


# The module ``python -m`` runs for a console script, where it is not the one of its entry point
# (the package's __main__.py calls that one's main).
SCRIPT_AS_MODULE = {"sins-ukf-study": "sins_ukf_core.study"}
# Every documented step that is not documented to fail, as text.
WORKING_STEPS = {shlex.join(argv) for command in COMMANDS if command.error is None
                 for argv in steps(command.text)}


def _same_as_a_module_run(argv: list[str], assignments: Mapping[str, str],
                          documented_error: str | None) -> bool:
    """Whether ``argv`` is a console script whose arguments the docs also give to ``.venv/bin/python
    -m`` its module (``process_bag sample_bag ...`` and ``.venv/bin/python -m sins_ukf_ros.process_bag
    sample_bag ...``): the entry point runs that module's ``main`` as ``-m`` does, so the run of the
    ``-m`` step checks these arguments, and this step's own is that of ``--help``, which checks the
    script starts and offers every option given (4 such runs, 11 s beside other jobs, ~1 s each now)."""
    if argv[0] not in CONSOLE_SCRIPTS or assignments or documented_error is not None:
        return False
    module = SCRIPT_AS_MODULE.get(argv[0], CONSOLE_SCRIPTS[argv[0]])
    return shlex.join([".venv/bin/python", "-m", module, *argv[1:]]) in WORKING_STEPS


def _run_for(argv: list[str], assignments: Mapping[str, str], documented_error: str | None) -> Run:
    if argv[-1] == "...":
        argv = [*argv[:-1], "--help"]
    elif _same_as_a_module_run(argv, assignments, documented_error):
        return Run((argv[0], "--help"))
    overrides = SHORTENED.get(shlex.join(argv), {})
    if argv[1:3] == ["-m", "pytest"]:
        argv = [*argv, "--collect-only"]
    shortened = _shortened(argv, overrides)
    return Run(tuple(shortened), tuple(sorted(assignments.items())), _inputs(argv, documented_error))


def _planned_runs(command: Documented) -> Iterator[Run]:
    """The runs a documented command's check needs (but those of make recipes, known only then)."""
    if command.text in NEEDS_ROS_INSTALL:
        return
    for step in steps(command.text):
        assignments, argv = _split_assignments(step)
        if _is_run(argv):
            yield _run_for(argv, assignments, command.error)


def _producer(name: str) -> Run:
    (step,) = steps(PRODUCED_BY[name])
    return _run_for(step, {}, None)


def _environment(assignments: Mapping[str, str]) -> dict[str, str]:
    env = {name: value for name, value in os.environ.items()
           if name not in ("PYTHONPATH", "ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY")}
    env.update(PATH=f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}", ROS_DOMAIN_ID=str(DOMAIN),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return env | dict(assignments)


class Runner:
    """Runs each Run once, in a fresh copy of the repository (hard links to the session's one copy,
    the module docstring), and keeps what it did (the demo, the soak, a make recipe's command recur
    in several documented commands)."""

    def __init__(self, base: Path) -> None:
        self._base = base
        self._pristine = self._copy_of_the_repository(base / "repository")
        # each file's size and modification time: a run that rewrites one in place moves them
        self._stamps = _stamps(self._pristine)
        self._ran: dict[Run, Ran] = {}
        # one lock per run, held while it runs: a run wanted by two threads at once (a prepared
        # input that two runs copy) is made once, the second waiting for it
        self._run_locks: dict[Run, threading.Lock] = {}
        self._ran_lock = threading.Lock()
        # one run that starts nodes at a time: two on one domain would hear each other
        self._ros_lock = threading.Lock()

    def ran(self, run: Run) -> Ran:
        with self._ran_lock:
            lock = self._run_locks.setdefault(run, threading.Lock())
        with lock:
            if run not in self._ran:
                self._ran[run] = self._execute(run)
            return self._ran[run]

    @staticmethod
    def _copy_of_the_repository(root: Path) -> Path:
        """The session's one copy of the checkout as cloned: the entries git tracks (dot files are
        no command's business), with their working-tree content."""
        listed = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z"], capture_output=True, text=True,
                                check=True).stdout
        root.mkdir()
        top_level = {path.split("/")[0] for path in listed.split("\0") if path and not path.startswith(".")}
        for name in sorted(top_level):
            source = ROOT / name
            if source.is_dir():
                # numba's cache of the compiled filter step (*.nbi, *.nbc in __pycache__) and the
                # byte code (*.pyc) come along, as scripts/env.sh leaves them in a clone: both are
                # valid for a copy whose sources keep their modification times (copy2, and the
                # links share them); without them every run would compile the step, and with
                # PYTHONDONTWRITEBYTECODE set every start its modules.
                shutil.copytree(source, root / name, ignore=shutil.ignore_patterns("*.egg-info"))
            elif source.exists():
                shutil.copy2(source, root / name)
        return root

    def _workspace(self, run: Run) -> Path:
        base = Path(tempfile.mkdtemp(dir=self._base))
        root = base / ROOT.name
        shutil.copytree(self._pristine, root, copy_function=_link)
        for name in _written(list(run.argv)):
            if not Path(name).is_absolute():  # one outside the copy is nothing of the session's
                _unshare(root / name)
        (root / ".venv").symlink_to(ROOT / ".venv")
        for sibling in SIBLINGS:
            if (ROOT.parent / sibling).exists():
                (base / sibling).symlink_to(ROOT.parent / sibling)
        for name in sorted(run.inputs):
            if name == TRUNCATED_BAG:
                if JACKAL_BAG.exists():  # else the command's test is skipped (needs_shared_data)
                    (root / name).write_bytes(JACKAL_BAG.read_bytes()[:TRUNCATED_BAG_BYTES])
            else:
                made = self.ran(_producer(name)).workspace / name
                if made.is_dir():  # else the producer's own test says why, and this run fails for it
                    shutil.copytree(made, root / name)
                elif made.exists():
                    shutil.copy2(made, root / name)
        return root

    def _execute(self, run: Run) -> Ran:
        ran = self._run_in(self._workspace(run), run)
        with self._ran_lock:  # the change blamed once: the later runs compare with it
            now = _stamps(self._pristine)
            changed = sorted(os.path.relpath(name, self._pristine) for name, stamp in now.items()
                             if self._stamps.get(name) != stamp)
            self._stamps = now
        if changed and ran.problem is None:
            return dataclasses.replace(ran, problem=(
                f"{', '.join(changed)} rewritten in place during this run (or the one beside it: two run "
                f"at a time), a file every run's copy shares (hard links): name it with an output option "
                f"(OUTPUT_OPTIONS) so that its copy gets its own"))
        return ran

    def _run_in(self, workspace: Path, run: Run) -> Ran:
        with self._ros_lock if run.starts_ros_nodes else contextlib.nullcontext():
            try:
                # its own session, so that what it starts (the demo's estimator process) goes with it
                process = subprocess.Popen(run.argv, cwd=workspace, env=_environment(dict(run.assignments)),
                                           text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                           start_new_session=True)
            except FileNotFoundError:
                return Ran(run, workspace, problem="no such program (is .venv set up?)")
            started = time.monotonic()
            try:
                stdout, stderr = process.communicate(timeout=scaled(COMMAND_TIMEOUT_S))
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                stdout, stderr = process.communicate()
                return Ran(run, workspace, None, stdout, stderr, problem=(
                    f"took longer than {scaled(COMMAND_TIMEOUT_S):.0f} s ({COMMAND_TIMEOUT_S:g} s at load "
                    f"factor {load_factor():.2f}): give it its smallest arguments in SHORTENED"),
                    wall_s=time.monotonic() - started)
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGKILL)  # anything it left behind
            return Ran(run, workspace, process.returncode, stdout, stderr, wall_s=time.monotonic() - started)


def _link(source: str, target: str) -> None:
    """A file of a run's copy: a hard link to the session's copy (a copy where links cannot be made)."""
    try:
        os.link(source, target)
    except OSError:
        shutil.copy2(source, target)


def _unshare(path: Path) -> None:
    """The files at ``path`` (a file, or every one below a folder) made the copy's own, not links."""
    for file in (sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]):
        if file.is_file() and file.stat().st_nlink > 1:
            own = file.with_name(file.name + ".own")
            shutil.copy2(file, own)
            os.replace(own, file)


def _stamps(root: Path) -> dict[str, tuple[int, int]]:
    """Every file below ``root`` by path: its size and modification time, ns (one stat each)."""
    stamps = {}
    for folder, _, files in os.walk(root):
        for name in files:
            info = os.stat(os.path.join(folder, name), follow_symlinks=False)
            stamps[os.path.join(folder, name)] = (info.st_size, info.st_mtime_ns)
    return stamps


@pytest.fixture(scope="module")
def runner(request, tmp_path_factory) -> Runner:
    """A Runner that has already made every run the selected commands need, two at a time (the
    machine's two cores; one after the other they take twice as long)."""
    runner = Runner(tmp_path_factory.mktemp("commands"))
    selected = [item.callspec.params["command"] for item in request.session.items
                if item.module is request.module and hasattr(item, "callspec")]
    runs = list(dict.fromkeys(run for command in selected for run in _planned_runs(command)))
    # The prepared inputs first (runs that read them copy them from there), two at a time as the
    # rest: one after the other, the four left a core idle for 22 s (measured beside other jobs).
    prepared = sorted({name for run in runs for name in run.inputs} - {TRUNCATED_BAG})
    producers = [_producer(name) for name in prepared]
    with ThreadPoolExecutor(max_workers=2) as pool:
        list(pool.map(runner.ran, list(dict.fromkeys([*producers, *runs]))))
    return runner


def _check_step(step: list[str], documented_error: str | None, runner: Runner) -> None:
    """One step, run or checked as the module docstring says."""
    assignments, argv = _split_assignments(step)
    if argv == ENV_SCRIPT:
        syntax = subprocess.run(["bash", "-n", str(ROOT / "scripts" / "env.sh")], capture_output=True,
                                text=True, check=False)
        assert syntax.returncode == 0, syntax.stderr
    elif argv[0] == "make":
        _check_make_target(argv, runner)
    elif _patterns(argv):
        for token in _patterns(argv):
            assert list(ROOT.glob(PLACEHOLDER.sub("*", token))), f"{token}: matches no file"
    else:
        _check_ran(runner.ran(_run_for(argv, assignments, documented_error)), argv, documented_error)


def _check_ran(ran: Ran, documented_argv: list[str], documented_error: str | None) -> None:
    assert ran.problem is None, f"{shlex.join(ran.run.argv)}: {ran.problem}\n{ran.report()}"
    if documented_error:
        assert ran.returncode != 0 and documented_error in ran.stderr.splitlines(), (
            f"documented to fail with: {documented_error}\n{ran.report()}")
    else:
        assert ran.returncode == 0, ran.report()
    if "--help" in ran.run.argv and "--help" not in documented_argv:
        for option in (token for token in documented_argv if token.startswith("--")):
            assert option in ran.stdout, f"{option} is not in the help\n{ran.report()}"


def _check_make_target(argv: list[str], runner: Runner) -> None:
    """The target exists, and each command of its recipe works as a documented command would."""
    recipe = runner.ran(Run(("make", "-n", *argv[1:])))
    assert recipe.returncode == 0, recipe.report()
    for line in recipe.stdout.splitlines():
        # What a pipe feeds (the soak's `| tee docs/soak.txt`) only keeps a copy of the output.
        _check_step(shlex.split(line.split("|")[0]), None, runner)


def _params_source(path: str) -> Path:
    """The file under params/ that a parameter file path names, in the source tree or installed."""
    for prefix in (INSTALLED_PARAMS, "params/"):
        if path.startswith(prefix):
            return ROOT / "params" / path.removeprefix(prefix)
    pytest.fail(f"{path}: neither params/ nor {INSTALLED_PARAMS}")


def _check_without_ros(argv: list[str]) -> None:
    """What can be checked here of a step that needs a ROS 2 install."""
    match argv:
        case ["ros2", "run", package, executable, *arguments]:
            assert package == PACKAGE
            assert executable in CONSOLE_SCRIPTS, f"{executable}: not a console script of setup.py"
            for option, value in itertools.pairwise(arguments):
                if option == "--params-file":
                    assert _params_source(value).is_file(), f"{value}: no such file under params/"
        case ["ros2", "launch", package, launch_file, *_]:
            assert package == PACKAGE and (ROOT / "launch" / launch_file).is_file(), launch_file
            assert '"launch/*.launch.py"' in (ROOT / "setup.py").read_text(encoding="utf-8")
        case ["ros2", "pkg" | "topic" | "param", *_]:
            pass  # run by test_ros2_cli.py against a running estimator
        case ["cp", source, _]:
            assert _params_source(source).is_file(), f"{source}: no such file under params/"
        case ["colcon", "build", *arguments]:
            assert arguments[arguments.index("--packages-select") + 1] == PACKAGE
            assert f"<name>{PACKAGE}</name>" in (ROOT / "package.xml").read_text(encoding="utf-8")
            offered = subprocess.run([str(VENV_BIN / "colcon"), "build", "--help"], capture_output=True,
                                     text=True, timeout=COMMAND_TIMEOUT_S, check=True).stdout
            for option in (token for token in arguments if token.startswith("--")):
                assert option in offered, f"colcon build has no {option} (requirements-dev.txt)"
        case ["git", "clone", *_]:
            # what the clone gives colcon to find: the package at the repository's top
            assert (ROOT / "package.xml").is_file() and (ROOT / "setup.py").is_file()
        case ["source", "install/setup.bash"] | ["cd", _]:
            pass  # colcon's own output, and the user's workspace
        case _:
            pytest.fail(f"{shlex.join(argv)}: nothing known to check without ROS")


def _needs_shared_data(command: Documented) -> bool:
    """Whether a command reads the recordings beside the repository (``../shared/data``): a user's
    clone has none, and the command's test is then skipped, as test_bags.py's are."""
    return ("../shared/" in command.text or command.text in READS_SHARED_DATA
            or any(TRUNCATED_BAG in run.inputs for run in _planned_runs(command)))


@pytest.mark.parametrize("command", [
    pytest.param(command, id=command.text, marks=[
        *([pytest.mark.ros] if any(run.starts_ros_nodes for run in _planned_runs(command)) else []),
        *([pytest.mark.xfail(strict=True, reason=KNOWN_BROKEN[command.text])]
          if command.text in KNOWN_BROKEN else [])])
    for command in COMMANDS])
def test_documented_command_works(command: Documented, runner: Runner):
    if _needs_shared_data(command) and not JACKAL_BAG.parent.is_dir():
        pytest.skip("reads the recordings in ../shared/data, not beside this clone")
    for step in steps(command.text):
        if command.text in NEEDS_ROS_INSTALL:
            _check_without_ros(step)
        else:
            _check_step(step, command.error, runner)


def test_every_doc_gives_commands_and_every_table_entry_is_documented():
    """The extraction finds the docs' commands, and no table keeps an entry the docs dropped."""
    sources = {command.where.split(":")[0] for command in COMMANDS}
    assert sources == {str(doc.relative_to(ROOT)) for doc in DOCS}
    documented = {command.text for command in COMMANDS}
    documented_steps = {shlex.join(argv) for command in COMMANDS for argv in steps(command.text)}
    assert set(NEEDS_ROS_INSTALL) <= documented
    assert set(KNOWN_BROKEN) <= documented
    assert set(PRODUCED_BY.values()) <= documented
    assert set(SHORTENED) <= documented_steps


README_MAX_BYTES = 12_000


def test_the_readme_is_a_short_users_guide():
    """README.md is what a user opens first: what it is, the commands, a quick start, where the
    docs are; results, history and deep dives live in docs/ and CHANGELOG.md (issue 25)."""
    size = len((ROOT / "README.md").read_bytes())
    assert size <= README_MAX_BYTES, f"README.md: {size} bytes, at most {README_MAX_BYTES}"


def test_the_repository_is_copied_once_and_no_run_sees_anothers_writes(tmp_path, monkeypatch):
    """The Runner copies the repository once (issue 25: the suite's time): the runs' copies are
    hard links to it, yet a file one run creates is not in the next one's copy, one a run names as
    its output (``--out``) and rewrites in place is its own, and one it rewrites in place without
    naming it is reported as that run's problem rather than reaching the others unseen."""
    copied = []
    copytree = shutil.copytree
    monkeypatch.setattr(shutil, "copytree", lambda source, *a, **k: copied.append(Path(source)) or copytree(
        source, *a, **k))
    runner = Runner(tmp_path)
    from_the_repository = sum(ROOT in (p, *p.parents) for p in copied)
    assert from_the_repository >= 4  # sins_ukf_core, sins_ukf_ros, docs, test, ...
    python = str(VENV_BIN / "python")

    def ran(code: str, *arguments: str) -> Ran:
        return runner.ran(Run((python, "-c", code, *arguments)))

    made = ran("open('docs/made_by_a_run.txt', 'w').write('x')")
    assert made.returncode == 0 and (made.workspace / "docs" / "made_by_a_run.txt").is_file(), made.report()
    named = ran("import sys; open(sys.argv[2], 'a').write('appended')", "--out", "docs/fleet.md")
    assert named.returncode == 0 and named.problem is None, named.report()
    assert (named.workspace / "docs" / "fleet.md").read_text().endswith("appended")
    unnamed = ran("import os; assert not os.path.exists('docs/made_by_a_run.txt'); "
                  "assert not open('docs/fleet.md').read().endswith('appended'); "
                  "open('README.md', 'a').write('!')")
    assert unnamed.returncode == 0, unnamed.report()
    assert unnamed.problem is not None and unnamed.problem.startswith("README.md rewritten in place")
    assert sum(ROOT in (p, *p.parents) for p in copied) == from_the_repository  # none after the first
