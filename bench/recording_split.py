"""bench_process_bag.py's split of a recording's processing (``--recording``, module docstring
there): the run timed part by part in this process (:func:`processing_split`), the plain steps'
times (:func:`time_plain_steps`), and the report of the splits (:func:`print_splits`)."""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Any

from sins_ukf_ros.bags.process import process
from sins_ukf_ros.bags.window import PlaybackWindow

SPLIT = {
    "filter": (("sins_ukf_core.estimator", "Estimator", "step"),
               ("sins_ukf_ros.runner_aiding", "AidingInputs", "fuse_input")),
    "decoding and conversions": (("sins_ukf_ros.cdr", None, "imu_reading_from_cdr"),
                                 ("sins_ukf_ros.bags.pipeline", "AidingItem", "message"),
                                 ("sins_ukf_ros.aiding_conversions", None, "fix_reading_from_msg"),
                                 ("sins_ukf_ros.aiding_conversions", None, "wheel_reading_from_msg")),
    "odometry outputs": (("sins_ukf_ros.bags.pipeline", None, "chunk_outputs"),),
    "writing (the outputs' encoding, the error, the copies)": (
        ("sins_ukf_ros.bags.process", "_AnswerWriter", "write"),),
}
""":func:`processing_split`'s parts: the functions (module, class or None, name) whose CPU time
each is; none of them calls another part's. A tree whose stepping loop has no ``chunk_outputs``
(before the chunks' tables, :mod:`sins_ukf_ros.bags.outputs`: a comparison's "before" run) times
``EstimatorRunner.outputs_of`` instead (:data:`SPLIT_BEFORE_TABLES`)."""
SPLIT_BEFORE_TABLES = {("sins_ukf_ros.bags.pipeline", None, "chunk_outputs"):
                       ("sins_ukf_ros.runner", "EstimatorRunner", "outputs_of")}


def processing_split(bag: Path, params: Path, extra: list[str],
                     workdir: Path) -> tuple[int, dict[str, float], float | None]:
    """One run of the recording in this process: its IMU messages, the CPU seconds of its
    processing (the summary's ``processing``, this thread's CPU time) by the parts of
    :data:`SPLIT` and ``the rest``: each part's share of the processing's wall clock (each function
    timed by a ``time.perf_counter`` wrapper, well under a microsecond a call; ``thread_time`` costs
    1.7 us a call here, a system call) times that CPU time; and the IMU step of the same run, in the
    same unit: its plain steps' median wall time (:func:`time_plain_steps`) times the CPU over the
    wall (None where no step was plain), so the step and the overhead see the machine at the same
    moments (its speed here moves by half from one minute to the next)."""
    import contextlib
    import importlib

    from sins_ukf_ros.bags import process as process_module

    clock, spent = time.perf_counter, dict.fromkeys([*SPLIT, "processing"], 0.0)
    cpu, patched = [0.0], []
    plain_steps = time_plain_steps(clock, patched)  # first: inside the filter part's timing wrapper

    def timed(function: Any, part: str) -> Any:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            start = clock()
            try:
                return function(*args, **kwargs)
            finally:
                spent[part] += clock() - start
        return wrapper

    for part, functions in SPLIT.items():
        for function in functions:
            module, cls, name = function
            owner = importlib.import_module(module)
            owner = owner if cls is None else getattr(owner, cls)
            if not hasattr(owner, name):
                module, cls, name = SPLIT_BEFORE_TABLES[function]
                owner = getattr(importlib.import_module(module), cls)
            patched.append((owner, name, getattr(owner, name)))
            setattr(owner, name, timed(getattr(owner, name), part))
    progress = process_module._progress

    @contextlib.contextmanager
    def timed_progress(total: int, quiet: bool) -> Any:  # entered as the first message is read
        start, cpu[0] = clock(), time.thread_time()
        with progress(total, quiet) as bar:
            yield bar
        spent["processing"] += clock() - start
        cpu[0] = time.thread_time() - cpu[0]

    patched.append((process_module, "_progress", progress))
    process_module._progress = timed_progress
    try:
        summary = process(bag, "/imu/data", params, workdir / "split", overwrite=True, quiet=True,
                          **process_options(extra))
    finally:
        restore(patched)
    wall = spent.pop("processing")
    spent["the rest (reading, the merge, the loop)"] = wall - sum(spent.values())
    return (summary.messages, {part: cpu[0] * seconds / wall for part, seconds in spent.items()},
            cpu[0] * statistics.median(plain_steps) / wall if plain_steps else None)


def time_plain_steps(clock: Any, patched: list) -> list[float]:
    """The list that the wall times (``clock``) of the plain ``Estimator.step`` calls fill while
    ``Estimator`` is patched (the originals appended to ``patched``: :func:`restore`): plain, one
    ``_run_step`` given no aids (not a refusal, a held reading, a restart, a split interval)."""
    from sins_ukf_core.estimator import Estimator

    plain_steps = []
    runs = {"plain": 0, "aided": 0}  # the current step's _run_step calls, without and with aids

    def step_timed(step: Any) -> Any:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            runs["plain"] = runs["aided"] = 0
            start = clock()
            result = step(*args, **kwargs)
            if runs["plain"] == 1 and not runs["aided"]:
                plain_steps.append(clock() - start)
            return result
        return wrapper

    def run_step_seen(run_step: Any) -> Any:
        def wrapper(self: Any, t: float, y: Any, r: Any, use_reading: bool, aids: list, *args: Any,
                    **kwargs: Any) -> Any:
            runs["aided" if aids else "plain"] += 1
            return run_step(self, t, y, r, use_reading, aids, *args, **kwargs)
        return wrapper

    for owner, name, wrap in ((Estimator, "step", step_timed), (Estimator, "_run_step", run_step_seen)):
        patched.append((owner, name, getattr(owner, name)))
        setattr(owner, name, wrap(getattr(owner, name)))
    return plain_steps


def restore(patched: list) -> None:
    """Each ``(owner, name, original)`` of ``patched`` put back, the last patched first."""
    for owner, name, original in reversed(patched):
        setattr(owner, name, original)


def _print_split(name: str, n: int, spent: dict[str, float], step_s: float, whose: str) -> None:
    """:func:`processing_split`'s parts per IMU message and as multiples of the step, ``whose``."""
    total = sum(spent.values())
    print(f"{name}: processing in this process, CPU time {total:.2f} s = {1e6 * total / n:.0f} us per IMU "
          f"message, split by each part's share of the wall clock; the IMU step {1e6 * step_s:.0f} us "
          f"({whose}):")
    for part, seconds in spent.items():
        print(f"  {part}: {1e6 * seconds / n:.0f} us per IMU message ({seconds / n / step_s:.1f}x the step)")
    own, beyond = total - spent["filter"], spent["filter"] / n - step_s
    overhead = total / n - step_s
    print(f"{name}: overhead per IMU message by CPU time {1e6 * overhead:.0f} us = {overhead / step_s:.1f}x "
          f"the step (target <= 5x), of which process_bag's own (all but the filter) "
          f"{1e6 * own / n:.0f} us = {own / n / step_s:.1f}x and the filter's updates and splits of the "
          f"step beyond it {1e6 * beyond:.0f} us = {beyond / step_s:.1f}x")


def print_splits(name: str, splits: list[tuple[int, dict[str, float], float | None]],
                 separate_step_s: float) -> None:
    """``--split-runs``: each run's CPU time per IMU message, process_bag's own part of it and that
    part over the filter's (the filter's code unchanged, a ratio a loaded machine's slowdown, which
    falls on both, moves less than either), and the overhead over the run's own step (the separate
    ``separate_step_s`` where the run had no plain step); then the run of the median total, part by
    part."""
    alone = "timed on its own: no step of the run was plain, every interval held an update"
    splits = [(n, spent, separate_step_s, alone) if step_s is None
              else (n, spent, step_s, "the same run's plain steps' median") for n, spent, step_s in splits]
    totals = [sum(spent.values()) / n for n, spent, _, _ in splits]
    if len(splits) > 1:
        ratios, overheads = [], []
        for (n, spent, step_s, _), total in zip(splits, totals, strict=True):
            own = total - spent["filter"] / n
            ratios.append(own / (spent["filter"] / n))
            overheads.append((total - step_s) / step_s)
            print(f"  split run: {1e6 * total:.0f} us per IMU message, process_bag's own {1e6 * own:.0f} us "
                  f"= {ratios[-1]:.3f} of the filter's; the step {1e6 * step_s:.0f} us, the overhead "
                  f"{overheads[-1]:.1f}x it")
        print(f"{name}: process_bag's own over the filter's, median of {len(splits)} runs: "
              f"{statistics.median(ratios):.3f}; the overhead over the step: "
              f"{', '.join(f'{o:.1f}' for o in overheads)} (median {statistics.median(overheads):.1f}x)")
    _print_split(name, *splits[totals.index(statistics.median_low(totals))])


def process_options(extra: list[str]) -> dict[str, object]:
    """``process()``'s keywords for a recording's command options."""
    flags = dict(zip(extra[::2], extra[1::2], strict=True))
    options: dict[str, object] = {}
    if "--truth-topic" in flags:
        options["truth_topic"] = flags["--truth-topic"]
    if "--truth-local-frame" in flags:
        options["truth_local_frame"] = flags["--truth-local-frame"]
    if "--wheel-topic" in flags:
        options["topics"] = {"wheel_odometry": flags["--wheel-topic"]}
    if "--playback-duration" in flags:
        options["window"] = PlaybackWindow(duration_s=float(flags["--playback-duration"]))
    return options
