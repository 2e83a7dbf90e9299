"""process_bag's ``--start-offset`` / ``--playback-duration`` (sins_ukf_ros.bags.window): only the
messages received in the window are read, what is left out is counted, and a windowed run is the
run of a bag that holds only the window's messages, byte for byte; bad windows are one-line errors."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from bag_helpers import read_bag, static_bag, write_bag
from rosbags.highlevel import AnyReader

from sins_ukf_ros.bags.io import BagError
from sins_ukf_ros.bags.process import process
from sins_ukf_ros.bags.record import record
from sins_ukf_ros.bags.window import PlaybackWindow
from sins_ukf_ros.process_bag import main

ROOT = Path(__file__).resolve().parents[1]
ESTIMATOR = ROOT / "params" / "estimator.yaml"
TRUTH = "/ground_truth/odometry"
OFFSET_S, DURATION_S = 3.0, 4.0


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """10 s of the replay simulator's drive: IMU at 100 Hz, fixes at 10 Hz, the truth."""
    bag = tmp_path_factory.mktemp("window") / "sim"
    record(bag, ROOT / "params" / "replay.yaml", "sqlite3",
           {"duration_s": 10.0, "output_rate_hz": 100.0, "publish_fix": True})
    return bag


def _receive_times(path: Path) -> dict[str, list[int]]:
    """Each topic's receive times as rosbags reads them, the bag's first receive time under ``""``."""
    with AnyReader([path]) as reader:
        times: dict[str, list[int]] = {"": [reader.start_time]}
        for connection, t_ns, _ in reader.messages():
            times.setdefault(connection.topic, []).append(t_ns)
    return times


def test_only_the_window_is_read_and_the_rest_is_counted(sim: Path, tmp_path: Path) -> None:
    summary = process(sim, "/imu/data", ESTIMATOR, tmp_path / "out", quiet=True, truth_topic=TRUTH,
                      window=PlaybackWindow(OFFSET_S, DURATION_S))
    times = _receive_times(sim)
    lo = times[""][0] + round(OFFSET_S * 1e9)
    hi = lo + round(DURATION_S * 1e9)
    inside = {topic: [t for t in times[topic] if lo <= t < hi] for topic in ("/imu/data", "/fix", TRUTH)}
    assert [len(inside[topic]) for topic in inside] == [400, 40, 400]  # 4 s at 100, 10 and 100 Hz
    out = read_bag(tmp_path / "out")
    for topic, expected in inside.items():
        assert [t for t, _ in out[topic]] == expected, topic
    assert summary.messages == 400 and summary.truth_messages == 400
    assert all(lo <= t < hi for t, _ in out["/odometry/filtered"])
    outside = sum(len(times[topic]) - len(inside[topic]) for topic in inside)
    assert summary.window_text == (
        f"window:     3 s to 7 s from the bag's start (receive time): read /imu/data 400 of "
        f"{len(times['/imu/data'])}, /fix 40 of {len(times['/fix'])}, {TRUTH} 400 of {len(times[TRUTH])}; "
        f"{outside} messages outside not read\n")
    assert summary.window_text in summary.text()


def test_a_window_is_the_bag_cut_to_it(sim: Path, tmp_path: Path) -> None:
    """The same outputs, byte for byte, as the whole of a bag holding only the window's messages:
    nothing before the window reaches the filter, nothing inside is lost."""
    times = _receive_times(sim)
    lo = times[""][0] + round(OFFSET_S * 1e9)
    whole = read_bag(sim)
    types = whole.pop("__types__")
    cut = write_bag(tmp_path / "cut", "sqlite3", {topic: (types[topic], [(t, m) for t, m in items if t >= lo])
                                                  for topic, items in whole.items()})
    process(sim, "/imu/data", ESTIMATOR, tmp_path / "windowed", quiet=True, truth_topic=TRUTH,
            csv=tmp_path / "windowed.csv", window=PlaybackWindow(OFFSET_S))
    process(cut, "/imu/data", ESTIMATOR, tmp_path / "of_cut", quiet=True, truth_topic=TRUTH,
            csv=tmp_path / "of_cut.csv")
    windowed, of_cut = (_raw(tmp_path / name) for name in ("windowed", "of_cut"))
    assert len(windowed["/odometry/filtered"]) > 600 and windowed == of_cut
    assert (tmp_path / "windowed.csv").read_bytes() == (tmp_path / "of_cut.csv").read_bytes()


def _raw(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    with AnyReader([path]) as reader:
        out: dict[str, list[tuple[int, bytes]]] = {}
        for connection, t_ns, raw in reader.messages():
            out.setdefault(connection.topic, []).append((t_ns, bytes(raw)))
    return out


@pytest.mark.parametrize("fmt", ["ros1", "mcap"])
def test_the_window_in_each_storage(fmt: str, tmp_path: Path) -> None:
    """150 readings at 100 Hz from t = 1 s: 0.5 s from 0.2 s after the first are readings 20-69."""
    bag = static_bag(tmp_path, fmt)
    summary = process(bag, "/imu/data", ESTIMATOR, tmp_path / "out", quiet=True,
                      window=PlaybackWindow(0.2, 0.5))
    stamps = [t for t, _ in read_bag(tmp_path / "out")["/imu/data"]]
    assert stamps == [1_000_000_000 + k * 10_000_000 for k in range(20, 70)]
    assert summary.messages == 50 and "read /imu/data 50 of 150; 100 messages outside not read" in (
        summary.window_text)


@pytest.mark.parametrize(("window", "error"), [
    (PlaybackWindow(-1.0), "--start-offset: -1.0 must be a number of seconds >= 0 (at most 1e+09)"),
    (PlaybackWindow(float("nan")), "--start-offset: nan must be a number of seconds >= 0 (at most 1e+09)"),
    (PlaybackWindow(0.0, 0.0),
     "--playback-duration: 0.0 must be a positive number of seconds (at most 1e+09)"),
    (PlaybackWindow(1.0, float("inf")),
     "--playback-duration: inf must be a positive number of seconds (at most 1e+09)"),
    (PlaybackWindow(2.0), "--start-offset 2: at or after the bag's last message (1.490 s after its first)"),
])
def test_a_bad_window_is_refused_before_anything_is_written(window: PlaybackWindow, error: str,
                                                            tmp_path: Path) -> None:
    bag = static_bag(tmp_path, "sqlite3")
    with pytest.raises(BagError, match=f"^{re.escape(error)}$"):
        process(bag, "/imu/data", ESTIMATOR, tmp_path / "out", quiet=True, window=window)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in"]


def test_the_command_line_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = static_bag(tmp_path, "sqlite3")
    assert main([str(bag), "--params", str(ESTIMATOR), "--output", str(tmp_path / "out"),
                 "--start-offset", "1", "--playback-duration", "0.25"]) == 0
    shown = capsys.readouterr()
    assert "window:     1 s to 1.25 s from the bag's start (receive time): read /imu/data 25 of 150; " \
           "125 messages outside not read\n" in shown.out
    assert "process_bag: 25 messages, " in shown.err  # the progress line: no share of an unknown total
    assert main([str(bag), "--params", str(ESTIMATOR), "--output", str(tmp_path / "o2"),
                 "--playback-duration", "-3"]) == 1
    assert capsys.readouterr().err.strip() == (
        "process_bag: error: --playback-duration: -3.0 must be a positive number of seconds (at most 1e+09)")
    assert main([str(bag), "--params", str(ESTIMATOR), "--output", str(tmp_path / "whole")]) == 0
    assert "window:" not in capsys.readouterr().out  # no window: the whole bag, no line
