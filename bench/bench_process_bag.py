"""Benchmark (not a test): offline processing speed of ``process_bag``, messages per second.

::

    .venv/bin/python bench/bench_process_bag.py [--messages 100000] [--states 21 15 16 28]
                                                [--storage sqlite3] [--workdir DIR] [--breakdown N]
                                                [--aiding]

Records a bag of ``--messages`` simulated ADIS16354 readings at 819.2 Hz (``record_sim``, the
default scenario of ``params/replay.yaml``), then times ``process_bag`` over it with
``params/estimator.yaml`` and each ``--states``, with the ``imu_role`` that count belongs to (15,
21: the readings as the mechanization's input, 21 the default; 16, 28: as measurements).
With ``--aiding`` the bag also holds simulated GNSS fixes at 10 Hz and wheel odometry at 50 Hz
(the replay options ``publish_fix``, ``publish_wheel_odometry``) and the parameter file fuses both
(``use_wheel_odometry`` on); the rate counts IMU messages. Target: >= 5000 msg/s with 16 states
(an hour of 819.2 Hz data, 2.95 M messages, in under 10
minutes).

``process_bag`` runs the filter steps in a second process while the first reads the bag, makes the
odometry and writes (bags of 20 000 messages and more), so the figure is that of the slower of the
two. ``--breakdown N`` times the stages on the first N messages all in one process, to show where
the time goes: bag read, Imu CDR to reading, IMU copy, core step, odometry fields (batched),
Odometry CDR + write.

Real-recording mode (``--recording car|jackal|foot``, issue 26 item 4): the documented command on
that recording of ``../shared/data`` with its parameter file (:data:`RECORDINGS`), run ``--repeats``
times as a user runs it (``python -m sins_ukf_ros.process_bag``, a fresh interpreter); printed per
run the summary's start-up, processing and finishing; then, in this process on the same
recording's IMU messages, the IMU step's own cost (the median of the runner's plain steps with no
aiding input on: :func:`imu_step_cost`), and the per-IMU-message overhead of the run:
processing time per IMU message less that step (reading, decoding, the aiding messages' decode and
updates, the merge, the outputs' encoding and writing), as a multiple of the step (target <= 5x);
and the same from the command's CPU time (user and system, start-up included), which a loaded
machine inflates less than the wall clock (that counts the waits for a core).
Then one more run in this process, its processing split by :func:`processing_split` into the
filter (the estimator's steps, with the updates of the measurements due in them, and the runner's
``fuse_input``: an aiding message's observation and update) and process_bag's own work around it:
decoding and converting the messages, the odometry outputs, the writing, and the rest (reading
the bag, the merge, the loop); each part's share of the processing's wall clock applied to its
CPU time (this thread's: a loaded machine's waits for a core, which fall on each part in
proportion to its time, not counted), each over that run's own IMU step (its plain steps' median;
the separate step above is timed after the runs, in another minute of a machine whose speed moves).
``--split-runs N`` makes that split N times (the load moves one run's figures by a third here), each
run's own work also over the filter's and its overhead over its step; shows the run of the median.
``--profile`` adds the run's cProfile (in this process, the biggest costs by own time).
``--playback-duration S``: all of it on the recording's first S seconds (a quicker look).
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import pstats
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from recording_split import print_splits, process_options, processing_split, restore, time_plain_steps  # noqa: E402

from sins_ukf_core.state import STATE_SIZES  # noqa: E402
from sins_ukf_ros import cdr  # noqa: E402
from sins_ukf_ros.bags.io import IMU_TYPE, ODOMETRY_TYPE, InputBag, OutputBag  # noqa: E402
from sins_ukf_ros.bags.process import process  # noqa: E402
from sins_ukf_ros.bags.record import record  # noqa: E402
from sins_ukf_ros.bags.setup import load_node_setup  # noqa: E402
from sins_ukf_ros.params import filter_parameters  # noqa: E402
from sins_ukf_ros.runner import EstimatorRunner  # noqa: E402

RATE_HZ = 819.2


def params_with_states(path: Path, states: int, aiding: bool = False) -> Path:
    """``params/estimator.yaml`` with the filter of ``states`` states: its ``imu_role`` and
    ``states`` values replaced (a comment line starts with ``#``, so no key of it matches); with
    ``aiding``, ``use_wheel_odometry`` on too (``use_fix`` is on by default)."""
    selected: dict[str, object] = dict(filter_parameters(states))
    if aiding:
        selected["use_wheel_odometry"] = "true"
    lines = []
    for line in (ROOT / "params" / "estimator.yaml").read_text().splitlines():
        key = line.strip().split(":", 1)[0]
        lines.append(f"    {key}: {selected[key]}" if key in selected else line)
    path.write_text("\n".join(lines) + "\n")
    return path


def breakdown(bag_path: Path, params: Path, n: int, workdir: Path) -> dict[str, float]:
    """Seconds per stage over the first ``n`` messages, all in this process (``process_bag`` runs
    the core step in a second process beside the rest): read, Imu CDR to reading, IMU copy, core
    step (the runner's per-message logic), odometry fields (batched per chunk), Odometry CDR +
    write."""
    setup = load_node_setup(params)
    runner = EstimatorRunner(setup.config, setup.options, defer_output=True)
    stages = dict.fromkeys(("read", "parse", "copy_imu", "core_step", "odometry_fields", "write_odometry"),
                           0.0)
    clock = time.perf_counter
    out_path = workdir / "breakdown_out"
    shutil.rmtree(out_path, ignore_errors=True)
    args = (setup.options.use_message_covariance, setup.config.accel_noise_std_m_s2,
            setup.config.gyro_noise_std_rad_s)
    with InputBag(bag_path) as bag, OutputBag(out_path, "sqlite3") as out:
        info = bag.topic("/imu/data", (IMU_TYPE,))
        c_imu = out.add_topic("/imu/data", IMU_TYPE)
        c_odom = out.add_topic("/odometry/filtered", ODOMETRY_TYPE)
        iterator = bag.raw_messages([info])
        done = 0
        while done < n:
            chunk = []
            for _ in range(min(500, n - done)):
                t0 = clock()
                _, t_ns, raw = next(iterator)
                t1 = clock()
                reading = cdr.imu_reading_from_cdr(raw, *args)
                t2 = clock()
                out.write_raw(c_imu, t_ns, raw)
                t3 = clock()
                chunk.append((t_ns, runner.process_reading(reading)))
                stages["core_step"] += clock() - t3
                stages["read"] += t1 - t0
                stages["parse"] += t2 - t1
                stages["copy_imu"] += t3 - t2
            t0 = clock()
            outputs = runner.outputs_of([r.snapshot for _, r in chunk if r.snapshot is not None])
            t1 = clock()
            for (t_ns, _), o in zip(chunk, outputs, strict=True):
                out.write_raw(c_odom, t_ns, cdr.odometry_cdr(o.odometry, o.stamp_sec, o.stamp_nanosec,
                                                            setup.world_frame, setup.base_link_frame))
            stages["odometry_fields"] += t1 - t0
            stages["write_odometry"] += clock() - t1
            done += len(chunk)
        t0 = clock()
        out.commit()
        stages["write_odometry"] += clock() - t0
    shutil.rmtree(out_path, ignore_errors=True)
    return stages


DATA = ROOT.parent / "shared" / "data"
RECORDINGS = {
    "car": ("comma2k19_ex1", "car_comma2k19.yaml", ["--truth-topic", "/ground_truth/odometry"]),
    "jackal": ("robot_localization_test2.bag", "jackal_bag.yaml",
               ["--wheel-topic", "/jackal_velocity_controller/odom"]),
    "foot": ("pyshoe/2017-11-22-11-22-03", "foot_pyshoe.yaml",
             ["--truth-topic", "/ground_truth/odometry", "--truth-local-frame", "vicon"]),
}
"""A recording's bag (under ``../shared/data``), its parameter file and its command's options (as
the README and docs/results.md run them)."""


def imu_step_cost(bag_path: Path, params: Path, n: int = 3000) -> float:
    """The median seconds of the runner's plain steps (:func:`time_plain_steps`; of all its steps
    where none is) over the recording's first ``n`` IMU readings, with the parameter file's filter
    and no aiding input (the fixes' and wheels' updates are the run's aiding cost, not the step's;
    the self-aiding's, a foot's ZUPTs, are not a plain step's either)."""
    from sins_ukf_ros import inputs as input_registry
    from sins_ukf_ros.bags.pipeline import inputs

    setup = load_node_setup(params)
    options = setup.options.replace(**{f"use_{kind}": False for kind in input_registry.kinds()
                                       if hasattr(setup.options, f"use_{kind}")})
    runner, times, patched = EstimatorRunner(setup.config, options), [], []
    plain_steps = time_plain_steps(time.perf_counter, patched)
    try:
        with InputBag(bag_path) as bag:
            for item in inputs(bag, bag.topic("/imu/data", (IMU_TYPE,)), {}, setup):
                times.append(runner.process_reading(item[3]).step_time_s)
                if len(times) >= n:
                    break
    finally:
        restore(patched)
    return statistics.median((plain_steps or times)[100:])  # past the start (initialisation, levelling)


def recording_mode(args: argparse.Namespace, workdir: Path) -> None:
    """The real-recording mode of the module docstring, with :func:`main`'s options."""
    name, repeats, profile, split_runs = args.recording, args.repeats, args.profile, args.split_runs
    bag_name, params_name, extra = RECORDINGS[name]
    if args.playback_duration is not None:  # process_bag's option, on every run below
        extra = [*extra, "--playback-duration", f"{args.playback_duration:g}"]
    bag, params = DATA / bag_name, ROOT / "params" / params_name
    command = [sys.executable, "-m", "sins_ukf_ros.process_bag", str(bag), "--params", str(params),
               "--output", str(workdir / "out"), "--overwrite", *extra]
    print("command: " + " ".join(command[2:]))
    runs = []
    for _ in range(repeats):
        used = _children_cpu_s()
        result = subprocess.run(command, capture_output=True, text=True, check=True, cwd=ROOT)
        cpu_s = _children_cpu_s() - used
        found = re.search(r"(\d+) IMU messages.*\n.*start-up ([\d.]+) s, processing ([\d.]+) s, "
                          r"finishing ([\d.]+) s", result.stdout)
        assert found is not None, result.stdout
        runs.append((int(found.group(1)), *map(float, found.groups()[1:]), cpu_s))
        print(f"  {runs[-1][0]} IMU messages: start-up {runs[-1][1]:.2f} s, processing {runs[-1][2]:.2f} s, "
              f"finishing {runs[-1][3]:.2f} s; the command's CPU time {cpu_s:.2f} s", flush=True)
    step_s = imu_step_cost(bag, params)
    n = runs[0][0]
    startup, processing, finishing, cpu = (statistics.median(r[k] for r in runs) for k in (1, 2, 3, 4))
    per_message = processing / n
    overhead = per_message - step_s
    print(f"{name}: median start-up {startup:.2f} s, processing {processing:.2f} s ({n / processing:.0f} "
          f"IMU msg/s), finishing {finishing:.2f} s; per IMU message {1e6 * per_message:.0f} us = IMU step "
          f"{1e6 * step_s:.0f} us (median, this process) + overhead {1e6 * overhead:.0f} us = "
          f"{overhead / step_s:.1f}x the step (target <= 5x)")
    # On a loaded machine the wall clock counts the time the run waited for a core; its CPU time
    # does not (its start-up included, so this overstates the overhead).
    cpu_overhead = cpu / n - step_s
    print(f"{name}: median CPU time {cpu:.2f} s, start-up included: {1e6 * cpu / n:.0f} us per IMU message, "
          f"overhead {1e6 * cpu_overhead:.0f} us = {cpu_overhead / step_s:.1f}x the step")
    print_splits(name, [processing_split(bag, params, extra, workdir) for _ in range(split_runs)], step_s)
    if profile:
        profiler = cProfile.Profile()
        profiler.enable()
        process(bag, "/imu/data", params, workdir / "profiled", overwrite=True, quiet=True,
                **process_options(extra))
        profiler.disable()
        stats = pstats.Stats(profiler)
        _print_groups(stats, n)
        stats.sort_stats("tottime").print_stats(15)


def _children_cpu_s() -> float:
    """User and system CPU seconds of this process's finished children."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


PROFILE_GROUPS = {
    "measurement updates (fixes, wheels, NHC: Gate.apply)": ("gate.py", "apply"),
    "compiled IMU step kernel (CompiledStep.advance)": ("compiled/__init__.py", "advance"),
    "runner per reading (process_reading, updates inside)": ("runner.py", "process_reading"),
    "aiding messages (runner's process_<input>, updates inside)": ("pipeline.py", "fuse_aiding"),
    "bag read (InputBag.raw_messages)": ("bags/io.py", "raw_messages"),
    "IMU decode (imu_reading_from_cdr)": ("cdr.py", "imu_reading_from_cdr"),
    "odometry fields (outputs.chunk_outputs)": ("bags/outputs.py", "chunk_outputs"),
    "output write (_AnswerWriter.write, encode and write)": ("bags/process.py", "write"),
    "stamp merge (StampOrder.push)": ("ordering.py", "push"),
}
"""The profile's cumulative time of these functions (file suffix, name), shown per IMU message;
they nest (the updates run inside the runner's calls), so they do not add up."""


def _print_groups(stats: pstats.Stats, n: int) -> None:
    total = max(ct for (_, _, _, ct, _) in stats.stats.values())  # type: ignore[attr-defined]
    print(f"profile (cProfile inflates every Python call; shares of the run {total:.1f} s):")
    for label, (suffix, function) in PROFILE_GROUPS.items():
        cumulative = sum(ct for (file, _, name), (_, _, _, ct, _) in stats.stats.items()  # type: ignore[attr-defined]
                         if file.endswith(suffix) and name == function)
        print(f"  {label}: {1e6 * cumulative / n:.0f} us per IMU message ({100 * cumulative / total:.0f} %)")


def _runs(text: str) -> int:
    """``--split-runs``' type: a count of runs, 1 or more (a median of none is no figure)."""
    n = int(text)
    if n < 1:
        raise argparse.ArgumentTypeError(f"{n}: give 1 or more runs")
    return n


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--messages", type=int, default=100_000)
    parser.add_argument("--states", type=int, nargs="+", default=[21, 15, 16, 28], choices=STATE_SIZES,
                        help="state counts, each with its imu_role (default: all four, the default 21 first)")
    parser.add_argument("--storage", default="sqlite3", choices=("sqlite3", "mcap"))
    parser.add_argument("--workdir", type=Path, help="keep the bags here (default: a temporary directory)")
    parser.add_argument("--breakdown", type=int, default=5000, metavar="N", help="0: skip the breakdown")
    parser.add_argument("--aiding", action="store_true",
                        help="also fixes at 10 Hz and wheel odometry at 50 Hz, fused (no breakdown)")
    parser.add_argument("--recording", choices=tuple(RECORDINGS),
                        help="the real-recording mode (module docstring) instead of the simulated bag")
    parser.add_argument("--repeats", type=int, default=3, help="runs of the recording's command")
    parser.add_argument("--profile", action="store_true", help="with --recording: a cProfile run too")
    parser.add_argument("--split-runs", type=_runs, default=1, metavar="N", help="with --recording: N splits")
    parser.add_argument("--playback-duration", type=float, metavar="S", help="with --recording: S s only")
    args = parser.parse_args()
    workdir = args.workdir or Path(tempfile.mkdtemp(prefix="bench_process_bag."))
    workdir.mkdir(parents=True, exist_ok=True)
    if args.recording is not None:
        recording_mode(args, workdir)
        if args.workdir is None:
            shutil.rmtree(workdir, ignore_errors=True)
        return 0
    bag = workdir / f"sim_{args.messages}{'_aiding' if args.aiding else ''}"
    if not bag.exists():
        t0 = time.perf_counter()
        aiding = {"publish_fix": True, "fix_rate_hz": 10.0, "publish_wheel_odometry": True,
                  "wheel_rate_hz": 50.0}
        record(bag, ROOT / "params" / "replay.yaml", args.storage,
               {"duration_s": (args.messages - 1) / RATE_HZ, "start_stamp_s": 1_700_000_000.0,
                **(aiding if args.aiding else {})})
        print(f"recorded {bag} ({args.messages} IMU messages + truth, {args.storage}) in "
              f"{time.perf_counter() - t0:.1f} s")
    for states in args.states:
        params = params_with_states(workdir / f"estimator_{states}.yaml", states, args.aiding)
        out = workdir / f"out_{states}"
        shutil.rmtree(out, ignore_errors=True)
        gc.freeze()  # as the process_bag command does before it starts
        t0 = time.perf_counter()
        summary = process(bag, "/imu/data", params, out, quiet=True)
        elapsed = time.perf_counter() - t0
        assert summary.messages == args.messages, summary.messages
        rate = summary.messages / elapsed
        hour = 3600 * RATE_HZ / rate
        fused = ", ".join(f"{k} {v.get('applied', 0)} applied" for k, v in summary.aiding_sensors.items())
        print(f"{states} states (imu_role {filter_parameters(states)['imu_role']}): {summary.messages} "
              f"IMU messages{f' (+ {fused})' if fused else ''} in {elapsed:.1f} s = {rate:.0f} msg/s "
              f"(an hour of 819.2 Hz data would take {hour / 60:.1f} min; target >= 5000 msg/s)")
        shutil.rmtree(out, ignore_errors=True)
        if args.breakdown and not args.aiding:
            stages = breakdown(bag, params, min(args.breakdown, args.messages), workdir)
            total = sum(stages.values())
            n = min(args.breakdown, args.messages)
            parts = ", ".join(f"{k} {1e6 * v / n:.0f} us ({100 * v / total:.0f} %)"
                              for k, v in stages.items())
            print(f"  per message over the first {n}: {1e6 * total / n:.0f} us = {parts}")
    if args.workdir is None:
        shutil.rmtree(workdir, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
