"""sins_ukf_ros.bags.mcap_read: a chunked MCAP bag's messages as rosbags' reader gives them (the
same connections, times and bytes in the same order; the same error after the same messages),
and rosbags' own reader for every other bag."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from sins_ukf_ros.bags.io import IMU_TYPE, ODOMETRY_TYPE, BagError, InputBag, OutputBag
from sins_ukf_ros.bags.mcap_read import fast_messages

CAR = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "comma2k19_ex1"


def _written(path: Path, storage: str = "mcap", seed: int = 3) -> list[tuple[int, int, bytes]]:
    """Three topics over several 1 MiB chunks: times out of order within and across chunks, some
    equal (within a chunk and across chunks); returns what was written."""
    rng = np.random.default_rng(seed)
    times = rng.integers(1, 10**12, 2500)
    times[100:140] = times[99]  # a run of equal times in one chunk
    times[1500] = times[10]  # the same time in two chunks
    messages = [(int(rng.integers(3)), int(t),
                 bytes(rng.integers(0, 256, int(rng.integers(0, 3000)), np.uint8))) for t in times]
    out = OutputBag(path, storage)
    connections = [out.add_topic(f"/topic{i}", IMU_TYPE if i else ODOMETRY_TYPE) for i in range(3)]
    for k, t, data in messages:
        out.write_raw(connections[k], t, data)
    out.commit()
    return messages


def _read(path: Path, topics: list[str], fast: bool) -> tuple[list[tuple[str, int, bytes]], str | None]:
    """The messages of ``topics`` (topic, time, bytes) read by either reader up to any error, and
    the error's text (None: none)."""
    got, error = [], None
    with AnyReader([path]) as reader:
        connections = [c for c in reader.connections if c.topic in topics]
        iterator = fast_messages(reader, connections) if fast else reader.messages(connections=connections)
        assert iterator is not None
        try:
            for connection, t, data in iterator:
                assert connection in connections and type(data) is bytes
                got.append((connection.topic, t, data))
        except Exception as exc:  # the errors compared
            error = f"{type(exc).__name__}: {exc}"
    return got, error


@pytest.mark.parametrize("topics", [["/topic0", "/topic1", "/topic2"], ["/topic1"], ["/topic2", "/topic0"]])
def test_the_same_messages_in_the_same_order_as_rosbags(tmp_path, topics):
    written = _written(tmp_path / "bag")
    with AnyReader([tmp_path / "bag"]) as reader:
        assert len(reader.readers[0].storage.storages[0].chunks) >= 3
    fast, error = _read(tmp_path / "bag", topics, True)
    assert error is None and fast == _read(tmp_path / "bag", topics, False)[0]
    assert sorted(fast) == sorted((f"/topic{k}", t, d) for k, t, d in written if f"/topic{k}" in topics)


def test_a_record_cut_short_fails_after_the_same_messages_with_rosbags_error(tmp_path):
    _written(tmp_path / "bag")
    data_file = tmp_path / "bag" / "bag.mcap"
    raw = bytearray(data_file.read_bytes())
    with AnyReader([tmp_path / "bag"]) as reader:
        chunk = reader.readers[0].storage.storages[0].chunks[1]
    # the second chunk's records (uncompressed), walked to one in its middle; its length made to
    # reach past the chunk's end (rosbags writes no CRC to catch it first)
    record = first = chunk.chunk_start_offset + 9 + 40
    while record < first + chunk.uncompressed_size // 2:
        record += 9 + struct.unpack_from("<Q", raw, record + 1)[0]
    assert raw[record] == 0x05
    (length,) = struct.unpack_from("<Q", raw, record + 1)
    struct.pack_into("<Q", raw, record + 1, length + 2**21)
    data_file.write_bytes(bytes(raw))
    topics = ["/topic0", "/topic1", "/topic2"]
    fast, slow = _read(tmp_path / "bag", topics, True), _read(tmp_path / "bag", topics, False)
    assert slow[1] is not None and "Truncated record" in slow[1] and slow[0]
    assert fast == slow
    with InputBag(tmp_path / "bag") as bag, pytest.raises(BagError, match=f"corrupt or truncated bag after "
                                                                         f"{len(slow[0])} messages"):
        list(bag.raw_messages(list(bag.topics().values())))


def test_other_bags_are_left_to_rosbags(tmp_path):
    _written(tmp_path / "lite", "sqlite3")
    with AnyReader([tmp_path / "lite"]) as reader:
        assert fast_messages(reader, reader.connections) is None
    for name in ("one", "two"):
        _written(tmp_path / name, seed=len(name))
    with AnyReader([tmp_path / "one", tmp_path / "two"]) as reader:  # two bags: rosbags merges them
        assert fast_messages(reader, reader.connections) is None
    with AnyReader([tmp_path / "one"]) as reader:  # no connection asked for: rosbags reads them all
        assert fast_messages(reader, []) is None and len(list(reader.messages([]))) == 2500
    with AnyReader([tmp_path / "one" / "one.mcap"]) as reader:  # a bare file: rosbags maps channels by id
        assert fast_messages(reader, reader.connections) is None


@pytest.mark.skipif(not CAR.is_dir(), reason="the shipped car recording is not here")
def test_the_car_recording_reads_as_rosbags_reads_it():
    topics = ["/imu/data", "/wheel/odometry", "/fix", "/ground_truth/odometry"]
    fast, error = _read(CAR, topics, True)
    assert error is None and len(fast) > 10_000 and fast == _read(CAR, topics, False)[0]


def test_zstd_chunks_read_as_rosbags_reads_them(tmp_path):
    """Chunks compressed by the storage (rosbags' ``CompressionMode.STORAGE``: zstd), decompressed
    through rosbags' ``decompress`` on the fast path too."""
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
    from rosbags.typesys import Stores, get_typestore

    rng = np.random.default_rng(5)
    writer = Writer(tmp_path / "zbag", version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with writer:
        typestore = get_typestore(Stores.ROS2_JAZZY)
        connections = [writer.add_connection(f"/topic{i}", IMU_TYPE, typestore=typestore) for i in range(2)]
        for t in rng.integers(1, 10**12, 3000):
            writer.write(connections[int(t) % 2], int(t), bytes(rng.integers(0, 256, 900, np.uint8)))
    with AnyReader([tmp_path / "zbag"]) as reader:
        chunks = reader.readers[0].storage.storages[0].chunks
        assert len(chunks) >= 2 and {c.compression for c in chunks} == {"zstd"}
    topics = ["/topic0", "/topic1"]
    fast, error = _read(tmp_path / "zbag", topics, True)
    assert error is None and len(fast) == 3000 and fast == _read(tmp_path / "zbag", topics, False)[0]
