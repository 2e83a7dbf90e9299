"""``process_bag --smooth`` (:mod:`sins_ukf_ros.bags.smoothed`) on a simulated bag with a fix
outage: ``/odometry/smoothed`` beside an unchanged ``/odometry/filtered``, the smoothed TUM file and
plots, the summary's lines; the measurement formulation (paper_16.yaml) likewise."""

from __future__ import annotations

import re
import tempfile
from pathlib import Path

import numpy as np
import pytest
from bag_helpers import read_bag
from param_helpers import estimator_params_with

import sins_ukf_ros.bags.process as process_module
from sins_ukf_ros.bags.process import process
from sins_ukf_ros.bags.record import record
from sins_ukf_ros.bags.smoothed import SMOOTHED_TOPIC, smoothed_tum_path

ROOT = Path(__file__).resolve().parent.parent
GAP = ("/fix", 5.0, 15.0)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict:
    directory = tmp_path_factory.mktemp("smooth")
    bag = directory / "sim"
    record(bag, ROOT / "params" / "replay.yaml", "sqlite3",
           {"duration_s": 20.0, "output_rate_hz": 100.0, "publish_fix": True})
    params = estimator_params_with(directory, "fix.yaml")
    common = {"quiet": True, "truth_topic": "/ground_truth/odometry", "drops": [GAP]}
    plain = process(bag, "/imu/data", params, directory / "plain", **common)
    smoothed = process(bag, "/imu/data", params, directory / "smoothed", smooth=True,
                       tum=directory / "run.tum", plots=directory / "plots", **common)
    return {"dir": directory, "bag": bag, "plain": plain, "smoothed": smoothed}


def test_the_smoothed_odometry_beside_the_unchanged_forward_one(runs) -> None:
    """Every ``/odometry/filtered`` message is the run's without ``--smooth`` (which steps in a worker
    process), and each has a ``/odometry/smoothed`` one at the same receive time and stamp, whose
    position sigma is nowhere above the forward one's and far below it inside the outage."""
    plain, smooth = (read_bag(runs["dir"] / name) for name in ("plain", "smoothed"))
    forward = smooth["/odometry/filtered"]
    assert [(t, m.pose.pose.position.x, m.pose.covariance[0]) for t, m in forward] == [
        (t, m.pose.pose.position.x, m.pose.covariance[0]) for t, m in plain["/odometry/filtered"]]
    smoothed = smooth[SMOOTHED_TOPIC]
    assert [t for t, _ in smoothed] == [t for t, _ in forward]
    assert [m.header.stamp for _, m in smoothed] == [m.header.stamp for _, m in forward]
    assert smooth["__types__"][SMOOTHED_TOPIC] == "nav_msgs/msg/Odometry"
    var_f = np.array([np.diag(np.reshape(m.pose.covariance, (6, 6)))[:3] for _, m in forward])
    var_s = np.array([np.diag(np.reshape(m.pose.covariance, (6, 6)))[:3] for _, m in smoothed])
    assert np.all(var_s <= var_f * (1.0 + 1e-9))
    t = (np.array([t for t, _ in forward]) - forward[0][0]) * 1e-9
    middle = np.argmin(np.abs(t - 10.0))
    assert var_s[middle, 0] < 0.5 * var_f[middle, 0]


def test_the_summary_tum_and_plots_say_both(runs) -> None:
    """The summary compares forward and smoothed at the outage's middle and end (the smoothed error
    smaller at its end); the smoothed TUM file has a line per smoothed message; the plots are written."""
    summary = runs["smoothed"]
    text = summary.text()
    assert "smoothed:   /odometry/smoothed" in text
    assert "smoothed outage: /fix 5-15 s, its middle: forward" in text
    end = re.search(r"/fix 5-15 s, its end: forward ([0-9.]+) m .*; smoothed ([0-9.]+) m", text)
    assert end is not None and float(end[2]) < float(end[1]), text
    np.testing.assert_array_equal(np.array(summary.errors_m), np.array(runs["plain"].errors_m))
    lines = smoothed_tum_path(runs["dir"] / "run.tum").read_text().splitlines()
    assert len(lines) == summary.published and len(lines[0].split()) == 8
    assert sorted(p.name for p in (runs["dir"] / "plots").iterdir()) == [
        "innovations.png", "position_error.png", "trajectory_enu.png"]


def test_the_measurement_formulation_smoothed_end_to_end(runs) -> None:
    """paper_16.yaml (the measurement formulation, 16 states, its ``study`` step) with ``--smooth``:
    a ``/odometry/smoothed`` message for every forward one, the forward ones those of the run
    without ``--smooth``, the smoothed position variances nowhere above the forward ones and below
    them inside the outage."""
    common = {"quiet": True, "drops": [GAP]}
    params = ROOT / "params" / "paper_16.yaml"
    plain = read_bag(process(runs["bag"], "/imu/data", params, runs["dir"] / "p16", **common) and
                     runs["dir"] / "p16")
    process(runs["bag"], "/imu/data", params, runs["dir"] / "p16s", smooth=True, **common)
    smooth = read_bag(runs["dir"] / "p16s")
    forward, smoothed = smooth["/odometry/filtered"], smooth[SMOOTHED_TOPIC]
    assert [(t, m.pose.covariance[0]) for t, m in forward] == [(t, m.pose.covariance[0])
                                                              for t, m in plain["/odometry/filtered"]]
    assert len(forward) > 1000 and [t for t, _ in smoothed] == [t for t, _ in forward]
    var_f = np.array([np.diag(np.reshape(m.pose.covariance, (6, 6)))[:3] for _, m in forward])
    var_s = np.array([np.diag(np.reshape(m.pose.covariance, (6, 6)))[:3] for _, m in smoothed])
    assert np.all(var_s <= var_f * (1.0 + 1e-9))
    t = (np.array([t for t, _ in forward]) - forward[0][0]) * 1e-9
    middle = np.argmin(np.abs(t - 10.0))
    assert var_s[middle, 0] < 0.5 * var_f[middle, 0], (var_s[middle], var_f[middle])


def test_a_run_that_fails_part_way_leaves_no_smoother_store(runs, tmp_path, monkeypatch) -> None:
    """The smoother's chunks live in a temporary folder of their own; a run that ends part way (here
    a KeyboardInterrupt after 500 answers, as Ctrl-C or process_bag's SIGTERM handler raises) removes
    it as a finished one does (4-81 MB were left in /tmp a run), and writes no output."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    real_write, written = process_module._AnswerWriter.write, [0]

    def interrupted(self, item, answer):
        written[0] += 1
        if written[0] == 500:
            raise KeyboardInterrupt
        return real_write(self, item, answer)

    monkeypatch.setattr(process_module._AnswerWriter, "write", interrupted)
    params = estimator_params_with(tmp_path, "fix.yaml")
    with pytest.raises(KeyboardInterrupt):
        process(runs["bag"], "/imu/data", params, tmp_path / "out", smooth=True, quiet=True)
    assert written[0] == 500
    assert not list(tmp_path.glob("sins_ukf_smoother_*")) and not (tmp_path / "out").exists()
