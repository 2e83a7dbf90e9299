"""process_bag: bags written with rosbags (ROS 2 sqlite3 and mcap, ROS 1), processed, read back."""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from bag_helpers import (
    BAG_PARAMS,
    IMU,
    ODOM,
    PARAMS_FILTER,
    bag_path,
    corrupted,
    imu_msg,
    odom_msg,
    other_msg,
    read_bag,
    static_bag,
    static_imu_items,
    truncated,
    write_bag,
)
from odometry_helpers import assert_same_odometry_to_rounding
from param_helpers import FILTERS
from rosbags.highlevel import AnyReader

import sins_ukf_ros.bags.files as files_module
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.bags.io import BagError, InputBag, detect_format
from sins_ukf_ros.bags.process import process
from sins_ukf_ros.bags.report import Summary
from sins_ukf_ros.bags.setup import load_node_setup
from sins_ukf_ros.params import NodeOptions
from sins_ukf_ros.process_bag import main
from sins_ukf_ros.runner import EstimatorRunner

ROOT = Path(__file__).resolve().parents[1]
# shared/ stands beside the repository (in CI too: a copy beside the clone).
JACKAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "robot_localization_test2.bag"
FORMATS = ("sqlite3", "mcap", "ros1")



def _params_file(directory: Path, selected: dict[str, object]) -> Path:
    path = directory / "estimator.yaml"
    path.write_text(BAG_PARAMS.format(**selected))
    return path


@pytest.fixture(scope="module")
def params(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _params_file(tmp_path_factory.mktemp("params"), PARAMS_FILTER)


@pytest.fixture(scope="module", params=FILTERS, ids=lambda f: f"{f['imu_role']}_{f['filter_states']}")
def filter_params(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``params`` with each filter: both formulations (the IMU as measurements, 16 and 28 states;
    as the mechanization's input, 15 and 21, whose odometry comes from the state through
    ``output_state`` and ``output_covariance``), for the tests of what the bag tools compute."""
    return _params_file(tmp_path_factory.mktemp("params"), request.param)


# --- round trip in every format ----------------------------------------------------------------------
@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip(tmp_path: Path, filter_params: Path, fmt: str) -> None:
    n = 150
    src = static_bag(tmp_path, fmt, n)
    out = tmp_path / "out"
    summary = process(src, "/imu/data", filter_params, out, truth_topic="/ground_truth/odometry",
                      quiet=True)
    assert detect_format(out) == ("sqlite3" if fmt == "ros1" else fmt)  # default: the input's
    bag = read_bag(out)
    types = bag.pop("__types__")
    assert types == {"/imu/data": IMU, "/odometry/filtered": ODOM, "/ground_truth/odometry": ODOM,
                     "/odometry/error": ODOM}
    imu, odom, err = bag["/imu/data"], bag["/odometry/filtered"], bag["/odometry/error"]
    # Every IMU message copied, same stamps and content; 19 levelling messages have no output.
    assert len(imu) == n and len(bag["/ground_truth/odometry"]) == n
    with InputBag(src) as reader:
        info = reader.topic("/imu/data", (IMU,))
        original = [reader.decode(c, raw, t) for c, t, raw in reader.raw_messages([info])]
    for (_, copied), orig in zip(imu, original, strict=True):
        assert cv.stamp_to_nanoseconds(copied.header.stamp) == cv.stamp_to_nanoseconds(orig.header.stamp)
        assert copied.header.frame_id == "imu_link"
        assert copied.linear_acceleration.z == orig.linear_acceleration.z
        assert np.array_equal(copied.angular_velocity_covariance, orig.angular_velocity_covariance)
    assert summary.messages == n and summary.published == n - 19 == len(odom) == len(err)
    assert summary.status == {"initialising": 19, "initialised": 1, "updated": n - 20}
    imu_stamps = [cv.stamp_to_nanoseconds(m.header.stamp) for _, m in imu]
    odom_stamps = [cv.stamp_to_nanoseconds(m.header.stamp) for _, m in odom]
    assert odom_stamps == imu_stamps[19:]  # the output stamp is the IMU stamp, exactly
    assert [t for t, _ in odom] == [t for t, _ in imu][19:]  # written at the IMU's receive time
    for _, m in odom:
        assert m.header.frame_id == "odom" and m.child_frame_id == "base_link"
        for cov in (m.pose.covariance, m.twist.covariance):
            c = np.asarray(cov).reshape(6, 6)
            assert np.isfinite(c).all() and np.allclose(c, c.T) and np.all(np.diag(c) > 0)
            assert np.linalg.eigvalsh(c).min() > -1e-12
    # Position sigma grows for an unaided INS; the error is the estimate less the truth (at 0).
    s0 = math.sqrt(odom[0][1].pose.covariance[0])
    s1 = math.sqrt(odom[-1][1].pose.covariance[0])
    assert s1 > s0
    last_odom, last_err = odom[-1][1], err[-1][1]
    assert last_err.pose.pose.position.x == pytest.approx(last_odom.pose.pose.position.x, abs=1e-12)
    assert np.array_equal(last_err.pose.covariance, last_odom.pose.covariance)
    assert len(summary.errors_m) == n - 19


def test_storage_option_and_ros1_default(tmp_path: Path, params: Path) -> None:
    src = static_bag(tmp_path, "ros1", 40, with_truth=False)
    process(src, "/imu/data", params, tmp_path / "as_mcap", storage="mcap", quiet=True)
    assert detect_format(tmp_path / "as_mcap") == "mcap"
    src2 = static_bag(tmp_path, "mcap", 40, with_truth=False, name="in2")
    process(src2, "/imu/data", params, tmp_path / "as_sqlite", storage="sqlite3", quiet=True)
    assert detect_format(tmp_path / "as_sqlite") == "sqlite3"
    # A bare storage file (no metadata.yaml) is read too.
    bare = next((tmp_path / "in2").glob("*.mcap"))
    summary = process(bare, "imu/data", params, tmp_path / "from_bare", quiet=True)
    assert summary.messages == 40


def test_deterministic(tmp_path: Path, params: Path) -> None:
    src = static_bag(tmp_path, "mcap", 120)
    outputs = []
    for name in ("a", "b"):
        process(src, "/imu/data", params, tmp_path / name, truth_topic="/ground_truth/odometry",
                csv=tmp_path / f"{name}.csv", quiet=True)
        with AnyReader([tmp_path / name]) as reader:
            outputs.append([(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()])
    assert outputs[0] == outputs[1]
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_pipelined_equals_one_process(tmp_path: Path, filter_params: Path,
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """Steps in a second process (long bags) give the bag, the CSV and the summary of one process:
    the one stepping loop (pipeline.answers) with the steps here or in a worker process."""
    from sins_ukf_ros.bags import pipeline

    t = [t_ns for t_ns, _ in static_imu_items("sqlite3", 1300)]
    rejected = [(t[600] + 1, imu_msg("sqlite3", t[600] + 1, (math.nan, 0, 9.8), (0, 0, 0))),
                (t[1050] + 1, imu_msg("sqlite3", 0, (0, 0, 9.8), (0, 0, 0)))]
    src = static_bag(tmp_path, "sqlite3", 1300, extra_imu=rejected)  # three chunks, the last one partial
    monkeypatch.setattr(pipeline, "PIPELINE_MIN_MESSAGES", 0)
    summaries, outputs = [], []
    for name, pipelined in (("one", False), ("two", True)):
        summaries.append(process(src, "/imu/data", filter_params, tmp_path / name,
                                 truth_topic="/ground_truth/odometry", csv=tmp_path / f"{name}.csv",
                                 quiet=True, pipelined=pipelined))
        with AnyReader([tmp_path / name]) as reader:
            outputs.append([(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()])
    assert outputs[0] == outputs[1] and len(outputs[0]) > 2 * 1300
    assert (tmp_path / "one.csv").read_bytes() == (tmp_path / "two.csv").read_bytes()
    one, two = summaries
    assert (one.messages, one.published, one.status, one.rejected, one.final_lla_deg) == (
        two.messages, two.published, two.status, two.rejected, two.final_lla_deg)
    assert one.messages == 1302 and one.rejected == {"non_finite": 1, "zero_stamp": 1}


def test_same_as_the_node_logic(tmp_path: Path, filter_params: Path) -> None:
    """The output is what EstimatorRunner (the node's per-message logic) gives for each message."""
    src = static_bag(tmp_path, "sqlite3", 80, with_truth=False)
    process(src, "/imu/data", filter_params, tmp_path / "out", quiet=True)
    setup = load_node_setup(filter_params)
    runner = EstimatorRunner(setup.config, setup.options)
    expected = []
    with InputBag(src) as reader:
        info = reader.topic("/imu/data", (IMU,))
        for c, t, raw in reader.raw_messages([info]):
            result = runner.process(reader.decode(c, raw, t))
            if result.output is not None:
                expected.append(result.output.odometry)
    got = [m for _, m in read_bag(tmp_path / "out")["/odometry/filtered"]]
    assert len(got) == len(expected) == 61
    for m, f in zip(got, expected, strict=True):
        # process_bag makes the outputs of many messages in one batched computation: the same
        # formulas as products of other shapes, which BLAS may sum in another order.
        assert_same_odometry_to_rounding(m, f)


# --- bad content inside a good bag: counted exactly as the node counts it -----------------------------
def bad_content_items(fmt: str) -> list[tuple[int, object]]:
    items = static_imu_items(fmt, 60)
    t = [ts for ts, _ in items]
    absent = imu_msg(fmt, t[40] + 1000, (0, 0, 9.8), (0, 0, 0))
    absent.linear_acceleration_covariance[0] = -1.0
    bad = [
        (t[30] + 1, imu_msg(fmt, t[30] + 1, (math.nan, 0, 9.8), (0, 0, 0))),  # non_finite
        (t[31] + 1, imu_msg(fmt, 0, (0, 0, 9.8), (0, 0, 0))),  # zero stamp
        (t[32] + 1, imu_msg(fmt, t[32], (0, 0, 9.8), (0, 0, 0))),  # duplicate stamp
        (t[33] + 1, imu_msg(fmt, t[20], (0, 0, 9.8), (0, 0, 0))),  # stale stamp
        (t[34] + 1, imu_msg(fmt, t[34] + 1000, (0, 0, 9.8), (0, 0, 0), frame_id="other")),  # frame_id
        (t[40] + 1, absent),  # absent field
        (t[45] + 1, imu_msg(fmt, t[45] + 1000, (0, 0, math.inf), (0, 0, 0))),  # non_finite
    ]
    return sorted(items + bad, key=lambda item: item[0])


@pytest.mark.parametrize("fmt", ["mcap", "ros1"])
def test_bad_content_is_counted_like_the_node(tmp_path: Path, filter_params: Path, fmt: str) -> None:
    items = bad_content_items(fmt)
    src = write_bag(bag_path(tmp_path, "bad", fmt), fmt, {"/imu/data": (IMU, items)})
    summary = process(src, "/imu/data", filter_params, tmp_path / "out", quiet=True)
    assert summary.messages == len(items) == 67
    assert dict(summary.rejected) == {"non_finite": 2, "zero_stamp": 1, "duplicate_stamp": 1,
                                      "stale_stamp": 1, "frame_id_changed": 1, "absent_field": 1}
    setup = load_node_setup(filter_params)
    runner = EstimatorRunner(setup.config, setup.options)
    for _, msg in items:
        runner.process(msg)
    assert {k: v for k, v in runner.rejection_counts().items() if v} == dict(summary.rejected)
    odom = read_bag(tmp_path / "out")["/odometry/filtered"]
    assert len(odom) == summary.published == 60 - 19
    for _, m in odom:
        assert np.isfinite(m.pose.covariance).all() and math.isfinite(m.pose.pose.position.z)


# --- outputs beside the bag ----------------------------------------------------------------------------
def test_csv_and_plots(tmp_path: Path, params: Path) -> None:
    src = static_bag(tmp_path, "sqlite3", 60)
    summary = process(src, "/imu/data", params, tmp_path / "out", truth_topic="/ground_truth/odometry",
                      csv=tmp_path / "run.csv", plots=tmp_path / "plots", quiet=True)
    lines = (tmp_path / "run.csv").read_text().splitlines()
    assert lines[0].startswith("stamp_s,status,reason,x_enu_m")
    assert len(lines) == 1 + summary.messages  # one row per IMU message, answered or not
    assert lines[1].split(",")[1] == "initialising" and lines[-1].split(",")[1] == "updated"
    for name in ("trajectory_enu.png", "position_error.png"):
        assert (tmp_path / "plots" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in tmp_path.rglob("*.partial")]


def test_summary_text(tmp_path: Path, params: Path) -> None:
    src = static_bag(tmp_path, "mcap", 60)
    summary = process(src, "/imu/data", params, tmp_path / "out", truth_topic="/ground_truth/odometry",
                      quiet=True)
    text = summary.text()
    for part in ("messages:   60 IMU messages over 0.590 s", "rejected:   0 (none)",
                 "final:      position ENU", "sigma",
                 "truth:      /ground_truth/odometry (world), 60 messages, 41 compared",
                 "error:      horizontal RMSE", "3D RMSE", "truth inside 3 sigma on every axis",
                 "            final [", "health:     consistent at the end; no decisions"):
        assert part in text


def test_summary_text_has_the_health_monitor() -> None:
    """The monitor's state at the end and its decisions that happened (those not zero)."""
    summary = Summary("in.mcap", "mcap", "out", "mcap", "/imu/data")
    summary.count_totals({}, {}, None, health=("in_doubt", {"inconsistent": 2, "inflated": 3,
                                                           "ceiling_applied": 0}))
    assert "health:     in_doubt at the end; inconsistent 2, inflated 3\n" in summary.text()


# --- the real Jackal bag, end to end ---------------------------------------------------------------------
@pytest.mark.skipif(not JACKAL.exists(), reason="shared data not present")
def test_jackal_bag_end_to_end(tmp_path: Path) -> None:
    params = ROOT / "params" / "jackal_bag.yaml"  # static levelling over the first 50 readings
    summary = process(JACKAL, "/imu/data", params, tmp_path / "jackal", csv=tmp_path / "j.csv", quiet=True)
    assert summary.input_format == "ros1" and summary.storage == "sqlite3"
    assert summary.messages == 3061  # every IMU message answered
    assert summary.status == {"initialising": 49, "initialised": 1, "updated": 3011}
    assert summary.rejected_total == 0 and summary.published == 3012
    assert len((tmp_path / "j.csv").read_text().splitlines()) == 1 + 3061
    bag = read_bag(tmp_path / "jackal")
    assert len(bag["/imu/data"]) == 3061
    assert len(bag["/odometry/filtered"]) == summary.published > 2900
    assert summary.final is not None and all(math.isfinite(v) for v in summary.final.position)
    assert bag["/imu/data"][0][1].header.frame_id == "base_link"


ROBOT_LOCALIZATION_FINAL_M = (1.0438, 3.4940, 0.7260)
"""robot_localization's UKF regression value for this bag (its test2, the same sensors), within 0.2351 m."""


@pytest.mark.skipif(not JACKAL.exists(), reason="shared data not present")
def test_jackal_bag_with_odometry_and_imu_heading_ends_near_robot_localization_inside_its_sigma(
        tmp_path: Path) -> None:
    # docs/results.md's command (Real recordings): the wheel odometry's twist and the IMU's own
    # yaw, as robot_localization fuses them, in the node's default filter with the wheel std from
    # the sensors (bench/jackal_odometer.py). Measured 0.414 m from robot_localization's final
    # position (its own tolerance 0.2351 m), sigma 3.7 m per axis: since issue 27 item 6 the wheels
    # are trusted as much as the IMU says they deserve (3.5 m/s a reading), where
    # robot_localization, the reference, takes them at the controller's 0.032 m/s (the 16-state,
    # ungated file before ended 0.088 m from it). Every odometry message inside the default gate.
    params = ROOT / "params" / "jackal_bag.yaml"
    summary = process(JACKAL, "/imu/data", params, tmp_path / "jackal", quiet=True,
                      topics={"wheel_odometry": "/jackal_velocity_controller/odom"})
    assert summary.final is not None
    distance = math.dist(summary.final.position, ROBOT_LOCALIZATION_FINAL_M)
    sigma = np.sqrt(np.diag(np.asarray(summary.final.pose_covariance).reshape(6, 6))[:3])
    assert distance <= 0.45 and distance <= np.linalg.norm(sigma)
    wheel = summary.aiding_sensors["wheel_velocity"]
    assert wheel["applied"] == 3011 and not wheel.get("gated") and not wheel.get("recovered")
    heading = summary.aiding_sensors["heading"]
    assert heading["aligned"] == 1 and heading["applied"] > 500 and not heading.get("gated")
    assert "aiding:     imu_orientation /imu/data orientation: received" in summary.text()


# --- bad input: one line, non-zero exit, no traceback, nothing left behind -------------------------------
def run_cli(*args: str | Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "sins_ukf_ros.process_bag", *map(str, args)],
                          capture_output=True, text=True, env=env, cwd=ROOT, timeout=120)


def assert_clean_failure(result: subprocess.CompletedProcess[str], output: Path, *phrases: str) -> None:
    assert result.returncode == 1, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("process_bag: error: ")
    assert "Traceback" not in result.stderr and result.stdout == ""
    for phrase in phrases:
        assert phrase in lines[0]
    assert not output.exists()
    assert not list(output.parent.glob(f".{output.name}*"))


@pytest.fixture(scope="module")
def good_bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("good")
    bags = {fmt: static_bag(d, fmt, 400, name=f"good_{fmt}") for fmt in FORMATS}
    empty = {"/imu/data": (IMU, []), "/other": ("std_msgs/msg/String", [(1, other_msg("mcap"))])}
    bags["empty"] = write_bag(d / "empty", "mcap", empty)
    return bags


BAD_CASES = {
    "missing": (lambda b, t: t / "nope.bag", ["nope.bag: no such file or directory"]),
    "unknown_format": (lambda b, t: _write(t / "x.bin", b"garbage" * 100), ["unknown storage format"]),
    "dir_without_metadata": (lambda b, t: _mkdir(t / "plain_dir"), ["not a ROS 2 bag directory"]),
    "ros1_misnamed": (lambda b, t: _copy(b["ros1"], t / "renamed.db3"), ["looks like a ros1 bag"]),
    "topic_missing": (lambda b, t: b["mcap"], ["topic /imu/data_raw is not in the bag", "/imu/data (sensor"]),
    "wrong_type": (lambda b, t: b["sqlite3"], ["topic /chatter has type std_msgs/msg/String",
                                               "expected sensor_msgs/msg/Imu"]),
    "empty_topic": (lambda b, t: b["empty"], ["topic /imu/data (sensor_msgs/msg/Imu) has no messages"]),
    "truncated_sqlite3": (lambda b, t: truncated(b["sqlite3"], t, 0.5), ["sqlite3", "malformed"]),
    "truncated_mcap": (lambda b, t: truncated(b["mcap"], t, 0.5), ["mcap", "corrupt or truncated"]),
    "truncated_ros1": (lambda b, t: truncated(b["ros1"], t, 0.5), ["ros1", "corrupt or truncated"]),
    "corrupt_ros1_mid_run": (lambda b, t: corrupted(b["ros1"], t), ["corrupt or truncated bag after"]),
}


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def _mkdir(path: Path) -> Path:
    path.mkdir()
    return path


def _copy(src: Path, dst: Path) -> Path:
    dst.write_bytes(src.read_bytes())
    return dst


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_input(tmp_path: Path, params: Path, good_bags: dict[str, Path], case: str) -> None:
    make, phrases = BAD_CASES[case]
    src = make(good_bags, tmp_path)
    topic = {"topic_missing": "/imu/data_raw", "wrong_type": "/chatter"}.get(case, "/imu/data")
    output = tmp_path / "out"
    result = run_cli(src, "--imu-topic", topic, "--params", params, "--output", output, "--csv",
                     tmp_path / "out.csv")
    assert_clean_failure(result, output, *phrases)
    assert not (tmp_path / "out.csv").exists()


@pytest.mark.parametrize(("option", "value"), [
    ("--playback-duration", "1e300"), ("--playback-duration", "1e11"), ("--start-offset", "1e300"),
    ("--drop", "/imu/data:0-1e300"), ("--truth-max-gap", "1e300"), ("--reorder-window", "1e300")])
def test_a_span_past_any_bags_is_a_one_line_error(tmp_path: Path, params: Path, good_bags: dict[str, Path],
                                                  capsys: pytest.CaptureFixture[str], option: str,
                                                  value: str) -> None:
    """Seconds past MAX_SECONDS (1e9) are refused naming the option, not rounded into nanoseconds
    (1e300 overflowed there, a traceback; 1e11 made the good bag read as corrupt); nothing written."""
    out = tmp_path / "out"
    assert main([str(good_bags["mcap"]), "--params", str(params), "--output", str(out), option, value]) == 1
    err = capsys.readouterr().err
    assert f"{option}" in err and "at most 1e+09" in err and "Traceback" not in err, err
    assert not out.exists()


def test_a_run_that_fails_at_its_last_output_writes_none(tmp_path: Path, params: Path,
                                                       good_bags: dict[str, Path], monkeypatch) -> None:
    """The CSV and TUM files appear with the bag or not at all: the plots failing (a full disk)
    after them left the run's CSV and TUM files beside no bag; and a --tum that is a folder or a
    --plots that is a file is refused before any work, naming the option (the rename's error
    named a temporary file)."""
    def full_disk(*_args):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(files_module, "write_plots", full_disk)
    out, csv, tum = tmp_path / "out", tmp_path / "a.csv", tmp_path / "a.tum"
    with pytest.raises(OSError, match="No space left"):
        process(good_bags["mcap"], "/imu/data", params, out, csv=csv, tum=tum, plots=tmp_path / "plots",
                quiet=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    (tmp_path / "folder.tum").mkdir()
    (tmp_path / "file").write_text("")
    for kwargs, error in (({"tum": tmp_path / "folder.tum"}, "--tum"),
                          ({"plots": tmp_path / "file"}, "--plots")):
        with pytest.raises(BagError, match=error):
            process(good_bags["mcap"], "/imu/data", params, out, quiet=True, **kwargs)
    assert not out.exists()


def test_bad_options(tmp_path: Path, params: Path, good_bags: dict[str, Path]) -> None:
    out = tmp_path / "out"
    bad_params = tmp_path / "bad.yaml"
    bad_params.write_text("estimator:\n  ros__parameters:\n    statez: 16\n")
    assert_clean_failure(run_cli(good_bags["mcap"], "--params", bad_params, "--output", out), out,
                         "unknown estimator parameter(s): statez")
    assert_clean_failure(run_cli(good_bags["mcap"], "--params", tmp_path / "none.yaml", "--output", out), out,
                         "none.yaml: cannot read")
    assert_clean_failure(run_cli(good_bags["mcap"], "--params", params, "--output", out, "--truth-topic",
                                 "/imu/data"), out,
                         "has type sensor_msgs/msg/Imu, expected nav_msgs/msg/Odometry")
    out.mkdir()
    result = run_cli(good_bags["mcap"], "--params", params, "--output", out)
    assert result.returncode == 1 and "exists already (use --overwrite" in result.stderr
    # An unknown output storage or a bad option: a one-line usage error, exit 2.
    result = run_cli(good_bags["mcap"], "--params", params, "--output", tmp_path / "o2", "--storage", "zip")
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert "argument --storage: invalid choice: 'zip'" in result.stderr and "Traceback" not in result.stderr
    result = run_cli(good_bags["mcap"], "--output", tmp_path / "o2")
    assert result.returncode == 2 and "the following arguments are required: --params" in result.stderr


@pytest.mark.parametrize("fmt", ["mcap", "sqlite3"])
def test_an_output_that_would_replace_its_input_is_refused(tmp_path: Path, params: Path, fmt: str) -> None:
    """Processed onto itself with overwrite (or into the folder holding it), a bag lost its other
    topics for good (the output holds only what the run writes): refused before any work, the
    input untouched."""
    src = static_bag(tmp_path, fmt, 40, name="in")
    before = sorted((p.name, p.read_bytes()) for p in ([src] if src.is_file() else src.rglob("*")))
    for output in (src, src.parent):
        with pytest.raises(BagError, match="would replace the input"):
            process(src, "/imu/data", params, output, overwrite=True, quiet=True)
    assert sorted((p.name, p.read_bytes()) for p in ([src] if src.is_file() else src.rglob("*"))) == before


def test_a_truth_in_another_frame_is_refused(tmp_path: Path, params: Path) -> None:
    """A truth topic whose poses are in another frame than the estimator's world frame (a robot's
    wheel odometry in its own odom frame, a map) would give an "error" that measures nothing."""
    items = static_imu_items("mcap", 40)
    truth = [(t, odom_msg("mcap", t, (0.0, 0.0, 0.0), frame_id="wheel_odom")) for t, _ in items]
    src = write_bag(bag_path(tmp_path, "in", "mcap"), "mcap", {"/imu/data": (IMU, items),
                                                               "/wheel/odometry": (ODOM, truth)})
    out = tmp_path / "out"
    result = run_cli(src, "--params", params, "--output", out, "--truth-topic", "/wheel/odometry")
    assert_clean_failure(result, out, "--truth-topic /wheel/odometry: its poses are in frame(s) "
                                      "'wheel_odom'; a truth must be in one frame")


def test_cli_success_and_overwrite(tmp_path: Path, params: Path, good_bags: dict[str, Path]) -> None:
    out = tmp_path / "out"
    result = run_cli(good_bags["ros1"], "--params", params, "--output", out)
    assert result.returncode == 0, result.stderr
    assert "messages:   400 IMU messages" in result.stdout
    # not a terminal: no bar, a plain progress line (here only the last: a short bag)
    assert "sqlite3" in result.stdout and re.fullmatch(
        r"process_bag: 400 of 400 messages \(100 %\), \d+ msg/s\n", result.stderr), result.stderr
    result = run_cli(good_bags["ros1"], "--params", params, "--output", out, "--overwrite", "--quiet")
    assert result.returncode == 0 and result.stdout == "" and result.stderr == ""
    assert len(read_bag(out)["/imu/data"]) == 400
    assert not list(tmp_path.glob(".out*"))


def test_failure_mid_run_leaves_no_output(tmp_path: Path, params: Path, good_bags: dict[str, Path]) -> None:
    """A corrupt message after many good ones: the partial output is removed, nothing is renamed."""
    src = corrupted(good_bags["ros1"], tmp_path)
    with pytest.raises(BagError, match=r"corrupt or truncated bag after [1-9]"):
        process(src, "/imu/data", params, tmp_path / "out", csv=tmp_path / "c.csv", quiet=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["corrupt.bag"]


def test_main_in_process(tmp_path: Path, params: Path, good_bags: dict[str, Path],
                         capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(good_bags["mcap"]), "--params", str(params), "--output", str(tmp_path / "o")]) == 0
    assert "answered:" in capsys.readouterr().out
    assert main([str(tmp_path / "missing"), "--params", str(params), "--output", str(tmp_path / "p")]) == 1
    assert capsys.readouterr().err.count("\n") == 1


def test_runner_options_reach_the_runner(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text("estimator:\n  ros__parameters:\n    imu_role: measurement\n    filter_states: 28\n"
                    "    publish_divider: 5\n    use_message_covariance: true\n    world_frame: map\n"
                    "    qos: reliable\n")
    setup = load_node_setup(path)
    assert setup.config == EstimatorConfig(imu_role="measurement", filter_states=28)
    assert setup.options == NodeOptions(use_message_covariance=True, publish_divider=5, world_frame="map",
                                        qos="reliable")
    assert (setup.world_frame, setup.base_link_frame) == ("map", "base_link")


# --- record_sim: the replay node's stream into a bag; accuracy against the recorded truth ---------------
def run_record(*args: str | Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "sins_ukf_ros.record_sim", *map(str, args)],
                          capture_output=True, text=True, env=env, cwd=ROOT, timeout=120)


@pytest.fixture(scope="module")
def sim_bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    from sins_ukf_ros.bags.record import record

    d = tmp_path_factory.mktemp("sim")
    replay_params = ROOT / "params" / "replay.yaml"
    params = replay_params if replay_params.exists() else None
    record(d / "real", params, "mcap", {"duration_s": 2.0})
    record(d / "perfect", params, "sqlite3", {"duration_s": 2.0, "mode": "perfect", "output_rate_hz": 100.0})
    return {"real": d / "real", "perfect": d / "perfect"}


def test_record_sim_contents(sim_bags: dict[str, Path]) -> None:
    assert detect_format(sim_bags["real"]) == "mcap"
    bag = read_bag(sim_bags["real"])
    assert bag.pop("__types__") == {"/imu/data": IMU, "/ground_truth/odometry": ODOM}
    imu, truth = bag["/imu/data"], bag["/ground_truth/odometry"]
    assert len(imu) == len(truth) == 1639  # 2 s at 819.2 Hz: t = k / 819.2 s, k = 0..1638
    stamps = [cv.stamp_to_nanoseconds(m.header.stamp) for _, m in imu]
    assert stamps[0] == 1_700_000_000 * 10**9 and stamps[-1] == stamps[0] + round(1638 / 819.2 * 1e9)
    assert [t for t, _ in imu] == stamps  # receive time = stamp
    assert [cv.stamp_to_nanoseconds(m.header.stamp) for _, m in truth] == stamps
    first = imu[0][1]
    assert first.header.frame_id == "imu_link" and first.orientation_covariance[0] == -1.0
    accel_var = first.linear_acceleration_covariance
    assert accel_var[0] == accel_var[4] == accel_var[8] > 0 and accel_var[1] == 0
    assert truth[0][1].header.frame_id == "odom" and truth[0][1].child_frame_id == "base_link"
    # Truth of the default scenario: uniform 20 m/s^2 along (12, 16, 0) from rest.
    p = truth[-1][1].pose.pose.position
    t = 1638 / 819.2
    assert (p.x, p.y) == (pytest.approx(6.0 * t * t, abs=1e-6), pytest.approx(8.0 * t * t, abs=1e-6))


def test_record_sim_cli_is_deterministic(tmp_path: Path) -> None:
    for name in ("a", "b"):
        result = run_record(tmp_path / name, "--duration", "0.5", "--output-rate", "200", "--seed", "7")
        assert result.returncode == 0, result.stderr
    assert "wrote" in result.stdout and "seed 7, 200 Hz" in result.stdout
    raw = []
    for name in ("a", "b"):
        with AnyReader([tmp_path / name]) as reader:
            raw.append([(c.topic, t, bytes(r)) for c, t, r in reader.messages()])
    assert raw[0] == raw[1] and len(raw[0]) == 2 * 101


def test_record_sim_bad_input(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("replay:\n  ros__parameters:\n    mood: real\n")
    for args, phrase in (((tmp_path / "o", "--params", bad), "unknown replay parameter(s): mood"),
                         ((tmp_path / "o", "--start-stamp", "0"), "--start-stamp: 0.0 must be > 0"),
                         ((tmp_path / "o", "--duration", "-1"), "duration_s: -1.0 must be >= 0"),
                         ((tmp_path / "o", "--mode", "fancy"), "invalid choice: 'fancy'")):
        result = run_record(*args)
        assert result.returncode in (1, 2) and result.stderr.count("\n") == 1, result.stderr
        assert phrase in result.stderr and "Traceback" not in result.stderr
        assert not (tmp_path / "o").exists() and not list(tmp_path.glob(".o.*"))


@pytest.mark.parametrize("params", ["estimator.yaml", "paper_16.yaml", "paper_28.yaml"])
@pytest.mark.parametrize("kind", ["perfect", "real"])
def test_accuracy_against_recorded_truth(tmp_path: Path, sim_bags: dict[str, Path], kind: str,
                                         params: str) -> None:
    """The node's parameter files (the replay start point, the ADIS16354 noise; estimator.yaml the
    default filter, the IMU as the mechanization's input, and the paper's filters, the IMU as
    measurements) on the simulated stream: the error against the recorded truth stays inside its
    3-sigma band, is a small fraction of the 40 m travelled, and /odometry/error is exactly
    estimate minus truth. On the perfect sensor (100 Hz) what is left is the integrator's: the
    paper's ``study`` scheme (its files) lags by ``|a| t dt / 2`` = 0.2 m after 2 s at 20 m/s^2,
    under 0.25 m; ``second_order`` (estimator.yaml) is exact for the scenario's constant
    acceleration, which leaves gravity's change beyond its value at each interval's middle and
    rounding (0.1 um measured): under 0.1 mm."""
    out = tmp_path / "out"
    summary = process(sim_bags[kind], "/imu/data", ROOT / "params" / params, out,
                      truth_topic="/ground_truth/odometry", quiet=True)
    assert summary.rejected_total == 0 and summary.published == summary.messages
    e = np.array(summary.errors_m)
    s = np.array(summary.sigmas_m)
    assert len(e) == summary.messages
    assert np.all(np.abs(e) <= 3 * s)
    perfect = 1e-4 if params == "estimator.yaml" else 0.25
    assert np.linalg.norm(e[-1]) < {"perfect": perfect, "real": 1.5}[kind]
    assert 39.0 < summary.path_length_m < 42.0
    bag = read_bag(out)
    odom, truth, err = bag["/odometry/filtered"], bag["/ground_truth/odometry"], bag["/odometry/error"]
    for k in (0, len(odom) // 2, len(odom) - 1):
        po, pt, pe = (m[k][1].pose.pose.position for m in (odom, truth, err))
        assert (pe.x, pe.y, pe.z) == pytest.approx((po.x - pt.x, po.y - pt.y, po.z - pt.z), abs=1e-12)
        assert err[k][1].header.stamp == odom[k][1].header.stamp


# --- the replay node's bag source, without ROS --------------------------------------------------------------
def test_bag_source_items_timing_and_loop(tmp_path: Path) -> None:
    import itertools

    from sins_ukf_ros.bags.source import BagImuSource

    items = static_imu_items("ros1", 5, rate_hz=50.0)
    items = [(t + (3_000_000 if k == 3 else 0), m) for k, (t, m) in enumerate(items)]  # a late arrival
    src = write_bag(bag_path(tmp_path, "b", "ros1"), "ros1", {"/imu/data": (IMU, items)})
    source = BagImuSource(src, "imu/data")
    assert (len(source), source.topic, source.format) == (5, "/imu/data", "ros1")
    one = list(source.items())
    assert [i.stamp_ns for i in one] == [cv.stamp_to_nanoseconds(m.header.stamp) for _, m in items]
    assert [i.t_s for i in one] == pytest.approx([0.0, 0.02, 0.04, 0.063, 0.08])  # receive-time offsets
    assert one[0].frame_id == "imu_link" and one[0].accel_b[2] == items[0][1].linear_acceleration.z
    assert not any(i.reset_before for i in one)
    looped = list(itertools.islice(source.items(loop=True), 12))
    assert [i.loop for i in looped] == [0] * 5 + [1] * 5 + [2] * 2
    assert [i.reset_before for i in looped] == [False] * 5 + [True] + [False] * 4 + [True, False]
    assert looped[5].stamp_ns == looped[0].stamp_ns  # the recorded stamps repeat
    assert looped[5].t_s == pytest.approx(0.08 + 0.02)  # pacing goes on: one median period later
    with pytest.raises(BagError, match="topic /imu/raw is not in the bag"):
        BagImuSource(src, "/imu/raw")
