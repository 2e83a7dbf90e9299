"""sins-ukf-fleet and the study's batches as tasks (issue 29 items 3-5) on the real engine: a ``dask
scheduler`` and two ``dask worker`` processes (no nanny: one process each) of the venv's Dask
command line on localhost (random ports, torn down after, even on a failure), and the embedded
LocalCluster. Six short bags (1.5-3 s at 100 Hz, in the three formats, with a truth), one of them
corrupt: each good bag's odometry, CSV and TUM byte for byte what ``process_bag`` writes for it
alone; the corrupt one reported with its error while the others finish; a re-run skips the finished
ones (their outputs untouched) and tries the corrupt one again."""

from __future__ import annotations

import csv
import importlib.metadata
import json
import math
import os
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from bag_helpers import (
    BAG_PARAMS,
    IMU,
    ODOM,
    PARAMS_FILTER,
    bag_path,
    corrupted,
    odom_msg,
    static_imu_items,
    typestore,
    write_bag,
)
from load_helpers import scaled
from rosbags.highlevel import AnyReader

from sins_ukf_core.cluster import dask_client
from sins_ukf_core.compiled import step as compiled_step
from sins_ukf_core.study import aided
from sins_ukf_core.study import cli as study_cli
from sins_ukf_core.study.config import StudyConfig, default_config_path
from sins_ukf_core.study.distributed import run_batches
from sins_ukf_core.study.runner import Study
from sins_ukf_ros import fleet, process_bag
from sins_ukf_ros.bags import fleet as bags_fleet
from sins_ukf_ros.bags.fleet import BagJob, Manifest, content_hash, expand_inputs, run_bag
from sins_ukf_ros.bags.io import BagError

pytestmark = pytest.mark.slow
DASK = Path(sys.executable).with_name("dask")
PARAMS = BAG_PARAMS.format(**PARAMS_FILTER)
GOOD = {"a": ("sqlite3", 150), "b": ("mcap", 200), "c": ("ros1", 250), "d": ("sqlite3", 300),
        "e": ("mcap", 180)}
"""The good bags: name -> format, IMU messages at 100 Hz (each with its own noise)."""
TRUTH = "/ground_truth/odometry"


def _bag(directory: Path, name: str, fmt: str, n: int, seed: int) -> Path:
    items = static_imu_items(fmt, n, seed=seed)
    return write_bag(bag_path(directory, name, fmt), fmt, {
        "/imu/data": (IMU, items), TRUTH: (ODOM, [(t, odom_msg(fmt, t, (0.0, 0.0, 0.0))) for t, _ in items])})


@pytest.fixture(scope="module")
def fleet_inputs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A folder of the five good bags and the corrupt one (a ROS 1 bag damaged mid-run), and the
    parameter file."""
    root = tmp_path_factory.mktemp("fleet")
    bags = root / "bags"
    bags.mkdir()
    for seed, (name, (fmt, n)) in enumerate(GOOD.items()):
        _bag(bags, name, fmt, n, seed)
    scratch = root / "scratch"
    scratch.mkdir()
    corrupted(_bag(scratch, "z", "ros1", 400, 9), bags)
    params = root / "estimator.yaml"
    params.write_text(PARAMS)
    return bags, params


def _process_each_alone(bags: Path, params: Path, out: Path, names: Iterable[str], *extra: str) -> Path:
    """``process_bag`` (with ``extra``) on each of the good bags ``names`` alone, into
    ``out/<name>/`` as the fleet lays it out."""
    for name in names:
        (out / name).mkdir(parents=True)
        bag = bag_path(bags, name, GOOD[name][0])
        assert process_bag.main([str(bag), "--params", str(params), "--output", str(out / name / "bag"),
                                 "--truth-topic", TRUTH, "--csv", str(out / name / f"{name}.csv"),
                                 "--tum", str(out / name / f"{name}.tum"), "--quiet", *extra]) == 0
    return out


@pytest.fixture(scope="module")
def serial(fleet_inputs: tuple[Path, Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``process_bag`` on each good bag alone, into ``serial/<name>/`` as the fleet lays it out."""
    return _process_each_alone(*fleet_inputs, tmp_path_factory.mktemp("serial"), GOOD)


@contextmanager
def dask_cluster(folder: Path, workers: int = 2) -> Iterator[tuple[str, list[subprocess.Popen]]]:
    """A real Dask scheduler and ``workers`` single-thread workers (``w0``, ``w1``, ...) on
    localhost, random ports (port 0), as subprocesses of the venv's ``dask`` command: its address
    and the worker processes; all of them ended at the end, whatever happened."""
    file = folder / "scheduler.json"
    common = ["--host", "127.0.0.1", "--no-dashboard"]
    names = ["scheduler", *(f"worker{k}" for k in range(workers))]
    logs = [open(folder / f"{name}.log", "wb") for name in names]
    processes = [subprocess.Popen([str(DASK), "scheduler", "--port", "0", "--scheduler-file", str(file),
                                   *common], cwd=folder, stdout=subprocess.DEVNULL, stderr=logs[0])]
    try:
        deadline = time.monotonic() + scaled(30.0)
        while not file.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert file.is_file(), (folder / "scheduler.log").read_text()
        address = json.loads(file.read_text())["address"]
        for k in range(workers):
            processes.append(subprocess.Popen(
                [str(DASK), "worker", address, "--nthreads", "1", "--name", f"w{k}", "--no-nanny", *common],
                cwd=folder, stdout=subprocess.DEVNULL, stderr=logs[1 + k]))
        from distributed import Client

        with Client(address, timeout=scaled(30.0)) as client:
            client.wait_for_workers(workers, timeout=scaled(60.0))
        yield address, processes[1:]
    finally:
        # The workers first (together), while their scheduler is there: without it a worker spends 5 s
        # trying to reach it.
        for group in (processes[1:], processes[:1]):
            for process in group:
                process.terminate()
            for process in group:
                try:
                    process.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()
        for log in logs:
            log.close()


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The module's cluster (:func:`dask_cluster`): a scheduler and two workers."""
    with dask_cluster(tmp_path_factory.mktemp("dask")) as (address, _):
        yield address


def _odometry(bag: Path) -> list[tuple[int, bytes]]:
    """The output bag's ``/odometry/filtered`` as receive time and CDR bytes."""
    with AnyReader([bag], default_typestore=typestore("sqlite3")) as reader:
        connections = [c for c in reader.connections if c.topic == "/odometry/filtered"]
        return [(t_ns, bytes(raw)) for _, t_ns, raw in reader.messages(connections=connections)]


def _table(out: Path) -> dict[str, dict[str, str]]:
    with open(out / "fleet.csv", newline="") as stream:
        return {row["bag"]: row for row in csv.DictReader(stream)}


def _fleet(bags: Path, params: Path, out: Path, *extra: str) -> int:
    return fleet.main([str(bags), "--params", str(params), "--output", str(out), "--truth-topic", TRUTH,
                       "--csv", "--tum", "--quiet", *extra])


def _assert_equal_to_serial(out: Path, serial: Path, names: list[str]) -> None:
    for name in names:
        odometry = _odometry(out / name / "bag")
        assert len(odometry) > 50
        assert odometry == _odometry(serial / name / "bag"), name
        for file in (f"{name}.csv", f"{name}.tum", f"{name}_truth.tum"):
            assert (out / name / file).read_bytes() == (serial / name / file).read_bytes(), file


def test_fleet_on_a_real_scheduler_equals_serial_reports_the_corrupt_bag_and_resumes(
        fleet_inputs, serial, scheduler, tmp_path, capsys):
    bags, params = fleet_inputs
    out = tmp_path / "out"
    tic = time.perf_counter()
    assert _fleet(bags, params, out, "--scheduler", scheduler) == 1  # one bag failed
    wall = time.perf_counter() - tic
    err = capsys.readouterr().err
    assert "sins-ukf-fleet: error: corrupt (" in err and "corrupt or truncated bag" in err
    _assert_equal_to_serial(out, serial, list(GOOD))
    table = _table(out)
    assert sorted(table) == sorted([*GOOD, "corrupt"])
    assert table["corrupt"]["status"] == "failed" and "corrupt or truncated" in table["corrupt"]["error"]
    assert not (out / "corrupt" / "bag").exists()  # a failed bag leaves no output
    for name, (_, n) in GOOD.items():
        row = table[name]
        assert row["status"] == "processed" and int(row["imu_messages"]) == n
        # Truth at rest at the origin, a still IMU: the error is the estimate's, tiny, and inside 3 sigma.
        assert float(row["horizontal_rmse_m"]) < 0.05 and float(row["inside_3_sigma_percent"]) > 90.0
        assert abs(float(row["duration_s"]) - (n - 1) * 0.01) < 1e-6
    assert sorted(json.loads((out / "manifest.json").read_text())["bags"]) == sorted(GOOD)
    assert wall < scaled(20.0)

    stamps = {name: (out / name / "bag").stat().st_mtime_ns for name in GOOD}
    assert _fleet(bags, params, out, "--scheduler", scheduler) == 1
    assert "corrupt or truncated" in capsys.readouterr().err  # tried again, failed again
    table = _table(out)
    assert {name: table[name]["status"] for name in GOOD} == dict.fromkeys(GOOD, "skipped")
    assert table["a"]["imu_messages"] == "150"  # a skipped bag's row from the manifest
    assert {name: (out / name / "bag").stat().st_mtime_ns for name in GOOD} == stamps


def test_a_worker_killed_mid_bag_loses_nothing(fleet_inputs, serial, tmp_path, capsys):
    """Gap 4: a worker process killed (SIGKILL) while it processes a bag: the scheduler runs its
    bag again on the other worker, every good bag ends processed and equal to serial, the fleet
    says a worker was lost, the corrupt bag is still the only failure."""
    from distributed import Client

    bags, params = fleet_inputs
    (tmp_path / "dask").mkdir()
    with dask_cluster(tmp_path / "dask") as (address, workers):
        killed: list[str] = []

        def kill_the_first_busy_worker() -> None:
            with Client(address, timeout=scaled(30.0)) as client:
                deadline = time.monotonic() + scaled(60.0)
                while time.monotonic() < deadline:
                    busy = [w for w, keys in client.processing().items() if keys]
                    if busy:
                        time.sleep(0.3)  # into the bag: the worker's first one starts by loading the filter
                        name = client.scheduler_info()["workers"][busy[0]]["name"]
                        workers[int(name[1:])].kill()
                        killed.append(name)
                        return
                    time.sleep(0.02)

        killer = threading.Thread(target=kill_the_first_busy_worker)
        killer.start()
        try:
            assert _fleet(bags, params, tmp_path / "out", "--scheduler", address) == 1
        finally:
            killer.join()
    err = capsys.readouterr().err
    assert len(killed) == 1
    assert "1 of 2 workers lost during the run" in err
    table = _table(tmp_path / "out")
    assert {name: row["status"] for name, row in table.items()} == dict.fromkeys(GOOD, "processed") | {
        "corrupt": "failed"}
    _assert_equal_to_serial(tmp_path / "out", serial, list(GOOD))
    assert sorted(json.loads((tmp_path / "out" / "manifest.json").read_text())["bags"]) == sorted(GOOD)


def test_a_hanging_bag_times_out_and_the_others_go_on(fleet_inputs, serial, tmp_path, capsys):
    """Gap 4: a bag whose reading never returns (a FIFO nobody writes: open() blocks) on the
    embedded cluster with ``bag_timeout_s``: it fails as timed out, its worker is restarted, the
    other bags are processed as alone; without the timeout the fleet would wait for ever."""
    bags, params = fleet_inputs
    fifo = tmp_path / "hang.bag"
    os.mkfifo(fifo)
    out = tmp_path / "out"
    options = {"imu_topic": "/imu/data", "truth_topic": TRUTH}
    jobs = [BagJob("hang", str(fifo), str(params), str(out), options, True, True)] + [
        BagJob(name, str(bag_path(bags, name, GOOD[name][0])), str(params), str(out), options, True, True)
        for name in ("a", "c")]
    manifest = Manifest(out)
    out.mkdir()
    with dask_client(workers=2) as client:
        # A good bag on each worker first, without a timeout: a worker's first bag loads the
        # filter (2-4 s under load); the timeout then need only exceed a bag's own time.
        def warm_up(dask_worker: object) -> str:
            out_dir = str(tmp_path / "warm" / str(dask_worker.name))
            return run_bag(BagJob(**{**jobs[1].__dict__, "out_dir": out_dir})).status

        assert list(client.run(warm_up).values()) == ["processed"] * 2
        timeout_s = round(scaled(2.0))
        results = fleet.run(client, jobs, manifest, True, bag_timeout_s=timeout_s)
        assert len(client.scheduler_info()["workers"]) == 2  # the stuck one restarted
    assert [r.status for r in results] == ["failed", "processed", "processed"], [r.error for r in results]
    assert results[0].error.startswith(f"timed out: still running after {timeout_s} s")
    assert "workers lost" not in capsys.readouterr().err  # a restart is not a loss
    _assert_equal_to_serial(out, serial, ["a", "c"])
    assert sorted(manifest.bags) == ["a", "c"]


def test_fleet_on_the_embedded_cluster_equals_serial(fleet_inputs, serial, tmp_path):
    bags, params = fleet_inputs
    some = _good_subset(bags, ("a", "c"), tmp_path / "some")
    assert _fleet(some, params, tmp_path / "out") == 0  # the default: one worker process per core
    _assert_equal_to_serial(tmp_path / "out", serial, ["a", "c"])


WINDOWED = ("a", "b", "c")
"""The bags the window's test runs: one of each format."""
WINDOW = ("--start-offset", "0.4", "--playback-duration", "0.9")
"""Messages received 0.4 s to 1.3 s after each bag's first: 90 IMU readings of every good bag."""


def _hashes(out: Path) -> dict[str, str]:
    """The manifest's hash of each bag."""
    bags = json.loads((out / "manifest.json").read_text())["bags"]
    return {name: entry["hash"] for name, entry in bags.items()}


def _good_subset(bags: Path, names: Iterable[str], folder: Path) -> Path:
    """A folder of copies of the good bags ``names``."""
    folder.mkdir()
    for name in names:
        source = bag_path(bags, name, GOOD[name][0])
        (shutil.copytree if source.is_dir() else shutil.copy)(source, folder / source.name)
    return folder


def test_a_playback_window_is_process_bags_on_each_bag_and_in_the_manifests_hash(
        fleet_inputs, scheduler, tmp_path):
    """Each bag over ``--start-offset`` / ``--playback-duration`` is what ``process_bag`` with the
    same window writes for it alone, byte for byte; a re-run over the same window skips, over
    another window (or none) processes every bag again."""
    bags, params = fleet_inputs
    some = _good_subset(bags, WINDOWED, tmp_path / "some")
    alone = _process_each_alone(bags, params, tmp_path / "alone", WINDOWED, *WINDOW)
    out = tmp_path / "out"
    assert _fleet(some, params, out, "--scheduler", scheduler, *WINDOW) == 0
    _assert_equal_to_serial(out, alone, list(WINDOWED))
    table = _table(out)
    assert {name: table[name]["imu_messages"] for name in WINDOWED} == dict.fromkeys(WINDOWED, "90")
    odometry = {name: _odometry(out / name / "bag") for name in WINDOWED}
    first = _hashes(out)
    assert _fleet(some, params, out, "--scheduler", scheduler, *WINDOW) == 0
    assert {row["status"] for row in _table(out).values()} == {"skipped"}
    hashes = [first]
    for window in (("--start-offset", "0.5", "--playback-duration", "0.9"), ()):
        assert _fleet(some, params, out, "--scheduler", scheduler, *window) == 0
        table = _table(out)
        assert {row["status"] for row in table.values()} == {"processed"}, window
        hashes.append(_hashes(out))
        assert all(hashes[-1][name] not in {h[name] for h in hashes[:-1]} for name in WINDOWED), window
        assert all(_odometry(out / name / "bag") != odometry[name] for name in WINDOWED), window
    assert {name: table[name]["imu_messages"] for name in WINDOWED} == {
        name: str(GOOD[name][1]) for name in WINDOWED}  # no window: the whole bag


def test_a_bad_window_is_refused_before_any_bag(fleet_inputs, tmp_path, capsys):
    bags, params = fleet_inputs
    for window, error in (
            (("--start-offset", "-1"), "--start-offset: -1.0 must be a number of seconds >= 0"),
            (("--playback-duration", "0"), "--playback-duration: 0.0 must be a positive number of seconds")):
        assert fleet.main([str(bags), "--params", str(params), "--output", str(tmp_path / "o"), *window]) == 1
        assert error in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_a_changed_input_or_option_is_processed_again(fleet_inputs, tmp_path):
    bags, params = fleet_inputs
    bag = bag_path(bags, "a", GOOD["a"][0])
    job = BagJob("a", str(bag), str(params), str(tmp_path), {"imu_topic": "/imu/data"})
    first = run_bag(job)
    assert first.status == "processed"
    assert run_bag(BagJob(**{**job.__dict__, "recorded": first.hash})).status == "skipped"
    other = BagJob(**{**job.__dict__, "recorded": first.hash, "options": {"imu_topic": "/imu/data",
                                                                           "truth_topic": TRUTH}})
    assert run_bag(other).status == "processed"
    changed = tmp_path / "params.yaml"
    changed.write_text(PARAMS.replace("0.02", "0.03"))
    assert content_hash([bag, changed]) != content_hash([bag, params])


def test_a_changed_base_file_or_removed_outputs_process_the_bag_again(fleet_inputs, tmp_path):
    """The hash takes in an overlay's whole chain: its ``base_file`` changed (the overlay itself
    not), a re-run processes the bag again (it skipped, and reported the old figures as current);
    and a recorded bag whose outputs were removed is processed again, not reported done."""
    bags, params = fleet_inputs
    bag = bag_path(bags, "a", GOOD["a"][0])
    base = tmp_path / "base.yaml"
    base.write_text(params.read_text())
    overlay = tmp_path / "overlay.yaml"
    overlay.write_text("/**:\n  ros__parameters:\n    base_file: base.yaml\n")
    job = BagJob("a", str(bag), str(overlay), str(tmp_path / "out"), {"imu_topic": "/imu/data"}, csv=True)
    first = run_bag(job)
    assert first.status == "processed"
    again = BagJob(**{**job.__dict__, "recorded": first.hash})
    assert run_bag(again).status == "skipped"
    base.write_text(params.read_text().replace("0.02", "0.03"))
    assert run_bag(again).status == "processed"
    second = run_bag(BagJob(**{**job.__dict__}))
    (tmp_path / "out" / "a" / "a.csv").unlink()
    assert run_bag(BagJob(**{**job.__dict__, "recorded": second.hash})).status == "processed"
    assert (tmp_path / "out" / "a" / "a.csv").exists()


def test_a_code_change_processes_the_bag_again(fleet_inputs, tmp_path, monkeypatch):
    """Gap 2: the manifest's hash takes in the code: after a filter update a re-run must not skip."""
    bags, params = fleet_inputs
    bag = bag_path(bags, "a", GOOD["a"][0])
    job = BagJob("a", str(bag), str(params), str(tmp_path), {"imu_topic": "/imu/data"})
    first = run_bag(job)
    assert first.status == "processed"
    again = BagJob(**{**job.__dict__, "recorded": first.hash})
    assert run_bag(again).status == "skipped"
    monkeypatch.setattr(bags_fleet, "code_digest", lambda: "another version of the code")
    second = run_bag(again)
    assert second.status == "processed" and second.hash != first.hash
    monkeypatch.undo()
    # What the digest is made of: the package's version, the kernels' hash, the source files.
    digest = bags_fleet.code_digest()
    assert digest == bags_fleet.code_digest() and digest.startswith("0.1.0+")
    for module, name, value in ((compiled_step, "SOURCES_SHA256", "0000000000000000"),
                                (importlib.metadata, "version", lambda _: "0.1.1")):
        bags_fleet.code_digest.cache_clear()
        with monkeypatch.context() as patch:
            patch.setattr(module, name, value)
            assert bags_fleet.code_digest() != digest, name
    bags_fleet.code_digest.cache_clear()
    assert bags_fleet.code_digest() == digest


MANIFEST_WRITER = """
import sys
from pathlib import Path
from sins_ukf_ros.bags.cli import reporting_failure
from sins_ukf_ros.bags.fleet import BagResult, Manifest
manifest = Manifest(Path(sys.argv[1]))
row = {f"column_{k}": k + 0.5 for k in range(40)}
manifest.bags = {f"bag{i:05d}": {"input": "/in", "hash": "0", "row": row} for i in range(4000)}
with reporting_failure("writer", (), kept="the manifest whole") as failure:
    manifest.record(BagResult("first", "/in", "processed", "1", row))
    print("ready", flush=True)
    i = 0
    while True:  # a manifest of about 4 MB rewritten whole, again and again, until the SIGTERM
        manifest.record(BagResult(f"more{i}", "/in", "processed", str(i), row))
        i += 1
sys.exit(failure.exit_code)
"""


@pytest.mark.parametrize("delay_s", [0.0, 0.13])
def test_a_sigterm_mid_write_leaves_a_valid_manifest(tmp_path, delay_s):
    """Gap 4: the manifest is written through a temporary sibling and a rename: a fleet terminated
    while it rewrites the manifest leaves the previous one or the new one, whole, never a part."""
    writer = subprocess.Popen([sys.executable, "-c", MANIFEST_WRITER, str(tmp_path)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    assert writer.stdout.readline() == "ready\n", writer.stderr.read()
    time.sleep(delay_s)
    writer.terminate()
    assert writer.wait(timeout=scaled(30.0)) == 143, writer.stderr.read()
    assert writer.stderr.read().endswith("writer: terminated (SIGTERM); the manifest whole\n")
    bags = Manifest(tmp_path).bags  # a BagError on a partial or empty file
    assert len(bags) >= 4001 and "first" in bags
    assert all(entry["row"]["column_39"] == 39.5 for entry in bags.values())


@pytest.mark.parametrize("entry", [5, {"input": "/in", "hash": "1", "row": [1, 2]},
                                   {"input": "/in", "row": {}},
                                   {"input": "/in", "hash": "1", "row": {"a": {}}}])
def test_a_hand_edited_manifest_entry_is_refused_naming_the_bag(tmp_path, entry):
    """An entry that is not what a run records (a number, a row made a list, no hash, a nested
    value) is a BagError naming the bag (it was an AttributeError's traceback mid-run); a
    recorded row's NaN, which json reads back, is kept."""
    (tmp_path / "manifest.json").write_text(json.dumps({"bags": {"s2": entry}}))
    with pytest.raises(BagError, match="bag 's2': not an entry of a fleet manifest"):
        Manifest(tmp_path)
    (tmp_path / "manifest.json").write_text(json.dumps(
        {"bags": {"s2": {"input": "/in", "hash": "1", "row": {"rmse_m": math.nan, "health": None}}}}))
    assert math.isnan(Manifest(tmp_path).bags["s2"]["row"]["rmse_m"])


@pytest.mark.parametrize(("address", "said"), [("notaurl", "missing port number"),
                                               ("http://127.0.0.1:1", "unknown address scheme")])
def test_a_malformed_scheduler_address_is_a_one_line_error(fleet_inputs, tmp_path, capsys, address, said):
    """An address Dask cannot parse is named in one line (it was a ValueError's traceback), before
    any bag, with the fleet's exit status of an error."""
    bags, params = fleet_inputs
    assert fleet.main([str(bags), "--params", str(params), "--output", str(tmp_path / "o"),
                       "--scheduler", address, "--quiet"]) == 1
    err = capsys.readouterr().err
    assert f"--scheduler {address}: " in err and said in err and "Traceback" not in err, err


def test_inputs_files_folders_and_globs(fleet_inputs, tmp_path, capsys):
    bags, params = fleet_inputs
    found = expand_inputs([str(bags)])
    assert [p.name for p in found] == ["a", "b", "c.bag", "corrupt.bag", "d", "e"]
    assert expand_inputs([str(bags / "*.bag"), str(bags / "c.bag")]) == [bags / "c.bag", bags / "corrupt.bag"]
    with pytest.raises(BagError, match="no bag there"):
        expand_inputs([str(tmp_path)])
    (tmp_path / "c.mcap").write_bytes(b"")
    assert fleet.main([str(bags / "c.bag"), str(tmp_path / "c.mcap"), "--params", str(params), "--output",
                       str(tmp_path / "o")]) == 1  # two bags named c
    assert fleet.main([str(tmp_path / "none"), "--params", str(params), "--output", str(tmp_path / "o")]) == 1
    assert not (tmp_path / "o").exists()  # refused before DIR is made
    for bad in ("0", "-1", "nan", "inf", "soon"):
        with pytest.raises(SystemExit) as exit_:
            fleet.main([str(bags), "--params", str(params), "-o", str(tmp_path / "o"), "--bag-timeout", bad])
        assert exit_.value.code == 2
    assert "expected a time in seconds, more than 0" in capsys.readouterr().err


def test_a_folder_of_links_to_bags_finds_every_bag_once(fleet_inputs, tmp_path):
    """Links to bag folders and files are bags too (only the linked files were found); a link back up
    the tree is walked once, not forever."""
    bags, _ = fleet_inputs
    links = tmp_path / "links"
    links.mkdir()
    for name in ("a", "c.bag", "d"):
        (links / name).symlink_to(bags / name)
    (links / "loop").symlink_to(links)
    assert [p.name for p in expand_inputs([str(links)])] == ["a", "c.bag", "d"]


def test_study_batches_on_a_real_scheduler_give_the_serial_figures(scheduler, tmp_path, capsys):
    """Issue 29 item 4: the Monte Carlo batches of E1 and E5 (which runs E1, E2, E3 and
    E3_uncalibrated with both attitude treatments, E1's additive one shared) as tasks: every CSV
    and every figure byte for byte the serial run's."""
    common = ["--experiments", "E1,E5", "--runs", "2", "--duration", "1", "--no-progress"]
    assert study_cli.main([*common, "--out", str(tmp_path / "serial")]) == 0
    assert study_cli.main([*common, "--out", str(tmp_path / "dask"), "--scheduler", scheduler]) == 0
    capsys.readouterr()
    files = sorted(p.relative_to(tmp_path / "serial") for p in (tmp_path / "serial").rglob("*")
                   if p.suffix in (".csv", ".png"))
    assert len(files) >= 4 and sorted(p.relative_to(tmp_path / "dask") for p in (tmp_path / "dask").rglob("*")
                                      if p.suffix in (".csv", ".png")) == files
    for file in files:
        assert (tmp_path / "dask" / file).read_bytes() == (tmp_path / "serial" / file).read_bytes(), file


def test_run_batches_fills_the_study_from_the_cluster(scheduler):
    from distributed import Client

    config = StudyConfig.from_yaml(default_config_path()).replace(runs=2, duration_s=1.0)
    study = Study(config, progress=False)
    with Client(scheduler) as client:
        assert run_batches(study, ["E1", "E5"], client) == 8  # E1 is E5's additive E1: once
    assert len(study.results) == 8
    cached = dict(study.results)
    results = study.run(["E1", "E5"])
    assert results["E1"] is cached[repr(study.batch_spec("E1"))]  # the cluster's, not run again here
    specs = study._consistency_specs("E5")
    assert all(results["E5"][key] is cached[repr(spec)] for key, spec in specs.items())


def test_e7_rows_on_a_real_scheduler_are_the_serial_rows(scheduler, tmp_path, capsys):
    """Gap 1: E7 (the aided Monte Carlo, its own command) on the same task path as the study's
    batches: the table the cluster's tasks give is the serial one but for the timing column."""
    common = ["--config", str(default_config_path()), "--runs", "2", "--duration", "3",
              "--scenarios", "paper,ground", "--filters", "input_15,measurement_16"]
    tables = {}
    for where, extra in (("serial", []), ("dask", ["--scheduler", scheduler])):
        assert aided.main([*common, "--out", str(tmp_path / where), *extra]) == 0
        with open(tmp_path / where / "aided.csv", newline="") as stream:
            tables[where] = [{k: v for k, v in row.items() if k != "wall_s"}
                             for row in csv.DictReader(stream)]
    capsys.readouterr()
    assert [(row["scenario"], row["filter"]) for row in tables["serial"]] == [
        (scenario, name) for scenario in ("paper", "ground") for name in ("input_15", "measurement_16")]
    assert all(float(row["pos_rmse_m"]) > 0.1 for row in tables["serial"])
    assert tables["dask"] == tables["serial"]
