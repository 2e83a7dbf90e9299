"""process_bag's garbage-collector setting for its message loop (``sins_ukf_ros.bags.collection``):
raised while the messages are processed, everything as it was afterwards, an exception included,
and a caller's own freeze left alone."""

from __future__ import annotations

import gc
from pathlib import Path

import pytest
from bag_helpers import IMU, bag_path, imu_msg, write_bag

from sins_ukf_ros.bags import process as process_module
from sins_ukf_ros.bags.collection import BULK_YOUNG_THRESHOLD, bulk_collection

ROOT = Path(__file__).resolve().parents[1]
READINGS = 50


def _still_bag(tmp_path: Path) -> Path:
    """An MCAP bag of :data:`READINGS` readings of an IMU at rest at 100 Hz."""
    t = [1_700_000_000 * 10**9 + k * 10_000_000 for k in range(READINGS)]
    items = [(t_ns, imu_msg("mcap", t_ns, (0.0, 0.0, 9.8), (0.0, 0.0, 0.0))) for t_ns in t]
    return write_bag(bag_path(tmp_path, "still", "mcap"), "mcap", {"/imu/data": (IMU, items)})


@pytest.fixture
def collector():
    """The collector's state restored after each test, whatever it did."""
    thresholds, frozen = gc.get_threshold(), gc.get_freeze_count()
    gc.set_threshold(700, 10, 10)
    gc.unfreeze()
    yield
    gc.unfreeze()
    gc.set_threshold(*thresholds)
    if frozen:
        gc.freeze()


def test_bulk_collection_raises_the_threshold_and_freezes_then_restores(collector):
    kept = [[] for _ in range(100)]  # objects that exist on entry: frozen inside
    with bulk_collection():
        assert gc.get_threshold() == (BULK_YOUNG_THRESHOLD, 10, 10)
        assert gc.get_freeze_count() >= len(kept)
    assert gc.get_threshold() == (700, 10, 10)
    assert gc.get_freeze_count() == 0


def test_bulk_collection_restores_after_an_exception(collector):
    with pytest.raises(RuntimeError), bulk_collection():
        raise RuntimeError("a message that fails the run")
    assert (gc.get_threshold(), gc.get_freeze_count()) == ((700, 10, 10), 0)


def test_overlapping_bulk_collections_restore_at_the_last_exit_in_any_order(collector):
    """Two bags in two threads of one process (a Dask worker's), the first to start the first to
    end: the second keeps the bulk setting to its end, and then all is as before (review: the first
    exit restored the default under the second, and the second's left 10 000 for good)."""
    first, second = bulk_collection(), bulk_collection()
    first.__enter__()
    second.__enter__()
    first.__exit__(None, None, None)
    assert gc.get_threshold() == (BULK_YOUNG_THRESHOLD, 10, 10) and gc.get_freeze_count() > 0
    second.__exit__(None, None, None)
    assert (gc.get_threshold(), gc.get_freeze_count()) == ((700, 10, 10), 0)


def test_bulk_collection_leaves_a_callers_freeze_and_a_higher_threshold(collector):
    gc.freeze()
    frozen = gc.get_freeze_count()
    gc.set_threshold(10 * BULK_YOUNG_THRESHOLD, 5, 7)
    with bulk_collection():
        assert gc.get_threshold() == (10 * BULK_YOUNG_THRESHOLD, 5, 7)
        assert gc.get_freeze_count() == frozen  # not frozen again: it could not be undone alone
    assert gc.get_threshold() == (10 * BULK_YOUNG_THRESHOLD, 5, 7)
    assert gc.get_freeze_count() == frozen  # the caller's freeze is the caller's
    gc.set_threshold(0, 10, 10)  # automatic collection off: left off
    with bulk_collection():
        assert gc.get_threshold() == (0, 10, 10)
    assert gc.get_threshold() == (0, 10, 10)


def test_process_bag_runs_its_messages_under_the_bulk_setting(collector, tmp_path, monkeypatch):
    """Every message is written while the threshold is raised; after the run it is Python's again."""
    bag = _still_bag(tmp_path)
    seen = []
    write = process_module._AnswerWriter.write

    def recording(self, item, answer):
        seen.append(gc.get_threshold()[0])
        return write(self, item, answer)

    monkeypatch.setattr(process_module._AnswerWriter, "write", recording)
    summary = process_module.process(bag, "/imu/data", ROOT / "params" / "estimator.yaml", tmp_path / "out",
                                     quiet=True)
    assert summary.messages == READINGS == len(seen)
    assert set(seen) == {BULK_YOUNG_THRESHOLD}
    assert (gc.get_threshold(), gc.get_freeze_count()) == ((700, 10, 10), 0)


def test_the_step_worker_runs_under_the_bulk_setting(collector, tmp_path, monkeypatch):
    """A pipelined run's worker process (forked: it inherits this test's wrapper) steps every chunk
    with the threshold raised and the fork's objects frozen; a chunk stepped otherwise fails the
    run (the worker reports the wrapper's error as the run's)."""
    from sins_ukf_ros.bags import pipeline

    bag = _still_bag(tmp_path)
    step_inputs = pipeline.step_inputs

    def checked(runner, chunk):
        if gc.get_threshold()[0] != BULK_YOUNG_THRESHOLD or gc.get_freeze_count() == 0:
            raise RuntimeError(f"stepped with the collector at {gc.get_threshold()}")
        return step_inputs(runner, chunk)

    monkeypatch.setattr(pipeline, "PIPELINE_MIN_MESSAGES", 0)
    monkeypatch.setattr(pipeline, "step_inputs", checked)
    summary = process_module.process(bag, "/imu/data", ROOT / "params" / "estimator.yaml", tmp_path / "out",
                                     quiet=True, pipelined=True)
    assert summary.messages == READINGS
    assert summary.published > 0
