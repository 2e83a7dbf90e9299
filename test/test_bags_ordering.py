"""Offline means ordered (sins_ukf_ros.bags.ordering): the stamp merge's rule on its own, and
process_bag on a simulated bag (IMU 100 Hz, fixes 10 Hz, wheel odometry 50 Hz) whose fixes are
logged after their stamps: no replay and the same estimates as the bag logged in order; a fix
later than the window still replayed; the summary's counts; the progress output."""

from __future__ import annotations

import copy
import io
import os
import pty
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from bag_helpers import IMU, ODOM, read_bag, write_bag
from rosbags.highlevel import AnyReader

from sins_ukf_core.parameters import load_parameter_mapping
from sins_ukf_ros.bags import process as process_module
from sins_ukf_ros.bags.io import NAVSATFIX_TYPE, BagError, jazzy_typestore
from sins_ukf_ros.bags.ordering import StampOrder
from sins_ukf_ros.bags.process import process
from sins_ukf_ros.bags.record import record

ROOT = Path(__file__).resolve().parents[1]
MS = 1_000_000


def _released(order: StampOrder, pushes: list[tuple[int, int, bool, str]]) -> list[str]:
    """The names (4th field) in the order ``order`` releases them."""
    out = []
    for receive, stamp, imu, name in pushes:
        out += order.push(receive, stamp, imu, name[0], name)
    return out + list(order.flush())


def test_stamp_order_sorts_within_its_window_and_places_the_rest_by_their_topics_latency() -> None:
    # IMU every 10 ms at its stamp. Topic f: a message stamped 250 ms before its receipt (inside a
    # 500 ms window: at its stamp), then one stamped ahead of its receipt and one 700 ms before it
    # (outside: at their receive time less f's latency, 250 ms). Topic g, no latency seen: a
    # message stamped 700 ms before its receipt goes where it was received.
    pushes = [(k * 10 * MS, k * 10 * MS, True, f"i{k}") for k in range(100)]
    pushes += [(300 * MS + 1, 50 * MS + 5, False, "f_late"), (400 * MS + 1, 600 * MS, False, "f_ahead"),
               (800 * MS + 1, 100 * MS, False, "f_very_late"), (900 * MS + 1, 200 * MS, False, "g_very_late")]
    pushes.sort(key=lambda p: p[0])
    order = StampOrder(500 * MS)
    out = _released(order, pushes)
    assert out.index("f_late") == out.index("i5") + 1  # between the readings stamped 50 and 60 ms
    assert out.index("f_ahead") == out.index("i15") + 1  # received at 400 ms, less 250
    assert out.index("f_very_late") == out.index("i55") + 1  # received at 800 ms, less 250
    assert out.index("g_very_late") == out.index("i90") + 1  # where it was received
    assert [x for x in out if x[0] == "i"] == [f"i{k}" for k in range(100)]
    assert order.reordered == {"f": 3}


def test_stamp_order_keeps_the_imu_in_its_own_order_and_puts_a_reading_first_on_a_tie() -> None:
    # a reading stamped behind the one before (a stale stamp) stays where it came: the clock checks
    # see the IMU as a node does; a fix at a reading's own stamp, received first, goes after it
    pushes = [(0, 0, True, "i0"), (10 * MS, 10 * MS, True, "i1"), (20 * MS, 5 * MS, True, "i2"),
              (35 * MS, 30 * MS, False, "f"), (40 * MS, 30 * MS, True, "i3"), (45 * MS, 40 * MS, True, "i4")]
    order = StampOrder(100 * MS)
    assert _released(order, pushes) == ["i0", "i1", "i2", "i3", "f", "i4"]
    assert order.reordered == {"i": 1}  # i3 taken before f, received earlier


def test_stamp_order_holds_nothing_longer_than_its_window() -> None:
    order = StampOrder(100 * MS)
    assert list(order.push(0, 0, True, "i", "a")) == []
    assert list(order.push(100 * MS, 100 * MS, True, "i", "b")) == []  # not yet: a tie is possible
    assert list(order.push(100 * MS + 1, 100 * MS + 1, True, "i", "c")) == ["a"]
    with pytest.raises(ValueError):
        StampOrder(-1)


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The simulated bag logged in order (receive = stamp, the reading before the fix on a tie),
    its fixes logged 250 ms late, and the same with the receiver's latency 600 ms from the 51st fix on
(stamped 5.1 s after the start); the parameter file."""
    directory = tmp_path_factory.mktemp("ordering")
    sim = directory / "sim"
    record(sim, ROOT / "params" / "replay.yaml", "sqlite3",
           {"duration_s": 10.0, "output_rate_hz": 100.0, "publish_fix": True, "publish_wheel_odometry": True})
    with AnyReader([sim]) as reader:
        messages: dict[str, list[tuple[int, object]]] = {}
        for conn, t_ns, raw in reader.messages():
            messages.setdefault(conn.topic, []).append((t_ns, reader.deserialize(raw, conn.msgtype)))
    types = {"/imu/data": IMU, "/wheel/odometry": ODOM, "/fix": NAVSATFIX_TYPE,
             "/ground_truth/odometry": ODOM}

    def variant(name: str, delay_ns: dict[int, int], default_ns: int, stamp_shift_ns: int = 0) -> Path:
        fixes = []
        for k, (t, m) in enumerate(messages["/fix"]):
            if 30 <= k < 60 and stamp_shift_ns:  # the receiver's clock off for 3 s
                m = copy.deepcopy(m)
                m.header.stamp.sec += stamp_shift_ns // 1_000_000_000
            fixes.append((t + delay_ns.get(k, default_ns), m))
        topics = {topic: (types[topic], fixes if topic == "/fix" else messages[topic]) for topic in types}
        return write_bag(directory / name, "sqlite3", topics)

    values = dict(load_parameter_mapping(ROOT / "params" / "estimator.yaml", "estimator"))
    values.update(use_wheel_odometry=True)
    params = directory / "params.yaml"
    params.write_text(yaml.safe_dump({"/**": {"ros__parameters": values}}))
    return {"dir": directory, "params": params, "in_order": variant("in_order", {}, 0),
            "late": variant("late", {}, 250 * MS),
            "one_later": variant("one_later", {k: 600 * MS for k in range(50, 100)}, 250 * MS),
            "clock": variant("clock", {}, 250 * MS, -5_000_000_000)}


def _run(bags: dict[str, Path], name: str, **options: object) -> tuple[object, list[tuple[int, bytes]]]:
    out = bags["dir"] / f"out_{name}_{len(list(bags['dir'].iterdir()))}"
    summary = process(bags[name], "/imu/data", bags["params"], out, quiet=True, **options)
    with AnyReader([out]) as reader:
        odometry = [(t, bytes(raw)) for c, t, raw in reader.messages() if c.topic == "/odometry/filtered"]
    return summary, odometry


def _positions(odometry: list[tuple[int, bytes]]) -> np.ndarray:
    ts = jazzy_typestore()
    return np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                     for m in (ts.deserialize_cdr(raw, ODOM) for _, raw in odometry)])


def test_fixes_logged_late_cost_no_replay_and_give_the_in_order_estimates(bags: dict[str, Path]) -> None:
    in_order, odometry_in_order = _run(bags, "in_order")
    late, odometry_late = _run(bags, "late")
    fixes = in_order.aiding_inputs["fix"]["received"]
    assert fixes == 100 and in_order.aiding_sensors["gnss_position"]["applied"] == fixes
    assert in_order.replayed == late.replayed == 0
    # every fix but the last overtakes the readings logged before it (the last, at the last
    # reading's stamp, comes after it as in order)
    assert in_order.reordered == {} and late.reordered == {"/fix": fixes - 1}
    assert late.reorder_window_s == 1.0  # params/estimator.yaml's history_s
    assert late.aiding_sensors == in_order.aiding_sensors
    assert odometry_late == odometry_in_order  # byte for byte, at the same receive times
    assert "order:      by header stamp within 1 s of receipt: 99 reordered (/fix 99); " \
           "0 aiding messages replayed (applied late)" in late.text()
    # receive order (as a node): every fix but the last (at the newest reading's stamp when it comes)
    # replayed from the history: each estimate published before its fix came differs, the state once
    # all came is the same to rounding
    node_like, odometry_node_like = _run(bags, "late", reorder_window_s=0.0)
    assert node_like.replayed == fixes - 1 and node_like.reordered == {}
    assert "order:      receive order (no reordering); 99 aiding messages replayed" in node_like.text()
    _same_final(node_like, in_order)
    assert np.abs(_positions(odometry_node_like) - _positions(odometry_in_order)).max() > 0.1


def _same_final(a: object, b: object) -> None:
    """The filter's state after the last message (every fix in) at the same place, to 1e-9 deg
    (0.1 mm) and 1 um up."""
    np.testing.assert_allclose(a.final_lla_deg[:2], b.final_lla_deg[:2], rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.final_lla_deg[2], b.final_lla_deg[2], rtol=0, atol=1e-6)


def test_a_fix_later_than_the_window_is_still_replayed(bags: dict[str, Path]) -> None:
    in_order, odometry_in_order = _run(bags, "in_order")
    summary, odometry = _run(bags, "one_later", reorder_window_s=0.5)
    # the first 50 fixes (250 ms late) taken in stamp order; the 50 later than the window placed
    # by the topic's latency, 350 ms late (600 - 250 ms): 46 of them ahead of readings received
    # before them (the last 4 come after the last reading), 49 applied late from the history and
    # the last at once
    assert summary.reordered == {"/fix": 96} and summary.replayed == 49
    assert summary.aiding_sensors["gnss_position"]["applied"] == 100
    _same_final(summary, in_order)
    # the estimates published up to the first late fix's stamp (reading 510, published before the
    # fix at its stamp is applied) are those of the bag in order, the next one not
    differs = np.nonzero(np.abs(_positions(odometry) - _positions(odometry_in_order)).max(axis=1) > 1e-9)[0]
    assert differs.min() == 511, differs


def test_a_fix_clock_off_by_seconds_stays_in_receive_order(bags: dict[str, Path]) -> None:
    """Fixes stamped 5 s behind their receipt (a receiver's clock step, 3 s long) are outside the
    window: they meet the filter where they were received, so the clock checks see the jump as a
    node does and count it the same as in receive order."""
    ordered, _ = _run(bags, "clock")
    node_like, _ = _run(bags, "clock", reorder_window_s=0.0)
    counts = [{k: v for k, v in s.aiding_sensors["gnss_position"].items() if k.startswith("clock")}
              for s in (ordered, node_like)]
    assert counts[0] == counts[1] and counts[0].get("clock_jump", 0) > 0, counts
    assert ordered.reordered["/fix"] >= 60 and ordered.replayed < node_like.replayed
    np.testing.assert_allclose(ordered.final_lla_deg[:2], node_like.final_lla_deg[:2], rtol=0, atol=1e-5)


def test_the_output_bag_keeps_receive_times(bags: dict[str, Path]) -> None:
    out = bags["dir"] / "kept"
    process(bags["late"], "/imu/data", bags["params"], out, quiet=True)
    written = read_bag(out)
    with AnyReader([bags["late"]]) as reader:
        fix_times = [t for c, t, _ in reader.messages() if c.topic == "/fix"]
    assert [t for t, _ in written["/fix"]] == fix_times


def test_a_bad_window_is_refused(bags: dict[str, Path]) -> None:
    for bad in (-0.1, float("nan")):
        with pytest.raises(BagError, match="--reorder-window"):
            process(bags["late"], "/imu/data", bags["params"], bags["dir"] / "never", quiet=True,
                    reorder_window_s=bad)
    assert not (bags["dir"] / "never").exists()


def test_progress_is_a_plain_periodic_line_off_a_terminal(bags: dict[str, Path],
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    stream = io.StringIO()
    monkeypatch.setattr(process_module.sys, "stderr", stream)
    monkeypatch.setattr(process_module, "PROGRESS_INTERVAL_S", 0.0)
    summary = process(bags["in_order"], "/imu/data", bags["params"], bags["dir"] / "progress", quiet=False)
    total = summary.messages + sum(counts["received"] for counts in summary.aiding_inputs.values())
    lines = stream.getvalue().splitlines()
    assert len(lines) >= 2 and all(line.startswith("process_bag: ") for line in lines), lines[:3]
    assert lines[-1].startswith(f"process_bag: {total} of {total} messages (100 %)"), lines[-1]
    quiet = io.StringIO()
    monkeypatch.setattr(process_module.sys, "stderr", quiet)
    process(bags["in_order"], "/imu/data", bags["params"], bags["dir"] / "silent", quiet=True)
    assert quiet.getvalue() == ""



def test_progress_is_a_bar_on_a_terminal(bags: dict[str, Path]) -> None:
    """The command with stderr on a pseudo-terminal (one that reports no size, as a fresh one does):
    tqdm's bar (its carriage returns and ``msg/s``), ending at every message done."""
    master, slave = pty.openpty()
    try:
        result = subprocess.run([sys.executable, "-m", "sins_ukf_ros.process_bag", str(bags["in_order"]),
                                 "--params", str(bags["params"]), "--output", str(bags["dir"] / "tty")],
                                stdout=subprocess.PIPE, stderr=slave, cwd=ROOT, timeout=120,
                                env=dict(os.environ, PYTHONPATH=str(ROOT)))
        os.close(slave)
        chunks = []
        while True:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # the terminal's other side is closed: all read
                break
            if not chunk:
                break
            chunks.append(chunk)
    finally:
        os.close(master)
    assert result.returncode == 0
    bar = b"".join(chunks).decode()
    assert "\r" in bar and "process_bag:" in bar and "msg/s" in bar and "1601/1601" in bar, bar[-300:]
