"""A chunked MCAP bag's messages read as rosbags reads them, each record parsed in place.

rosbags' MCAP reader (``rosbags.rosbag2.storage_mcap``) parses every message record of a chunk
through a ``BytesIO`` of its own (five reads, a ``namedtuple``), and hands each message up
through three generators (the storage's merge of its chunks, the bag directory's mapping of its
connections, ``AnyReader``'s merge of its bags): 3.8-7.0 us a message on the car recording, 14 209
messages (CPU time, three runs, load 3). :func:`fast_messages` yields the same
``(connection, receive time ns, bytes)``, in the same order, in 1.7-3.5 us:

- the same chunks (those whose time span and channels the reader would read), each read, checked and
  decompressed by rosbags' own ``decompress`` (its CRC and size checks, its errors), only once the
  merge reaches the chunk's first time (as rosbags does: a truncated chunk fails after the same
  messages);
- each record's head read by one ``struct.unpack_from`` on the chunk's bytes, its data a slice of
  them (``bytes``, as rosbags' ``read``), a message record outside the chunk's declared time span
  or of a channel not asked for left out as rosbags leaves it; a record cut short raises
  rosbags' ``ReaderError`` with rosbags' text (its length, then its 22-byte head);
- within a chunk a stable sort by time, across chunks ``heapq.merge`` of ``(time, chunk offset,
  connection, data)`` rows, rosbags' own order; a bag of several files file after file, as rosbags'
  directory reader chains them; each storage connection mapped to the caller's connection as that
  reader maps it (topic, type, ``ext``, digest).

None (rosbags' own reader, then) for anything else: a ROS 1 bag, SQLite, an MCAP file without a
chunk index, a bare ``.mcap`` file, per-message compression, several bags at once, no connection
asked for, or a rosbags whose reader classes do not hold these attributes. test/test_mcap_read.py
compares the two on bags of several chunks.
"""

from __future__ import annotations

import heapq
import struct
from collections.abc import Collection, Iterator
from typing import Any

from rosbags.interfaces import Connection
from rosbags.rosbag2.reader import DirectoryReader
from rosbags.rosbag2.reader import Reader as Rosbag2Reader

try:  # rosbags' own chunk checks and errors; 0.11.8 and later (requirements.txt), older: its reader
    from rosbags.rosbag2.storage_mcap import McapReader, ReaderError, decompress, read_exact
except ImportError:  # pragma: no cover (an older rosbags than requirements.txt asks for)
    McapReader = None

_RECORD = struct.Struct("<BQHIQ")
"""A record's opcode and length, then a Message record's channel id, sequence and log time."""
_MESSAGE_HEAD = 22
"""A Message record's bytes before its data: channel id, sequence, log time, publish time."""
_MESSAGE = 0x05


def fast_messages(reader: Any, connections: Collection[Connection]
                  ) -> Iterator[tuple[Connection, int, bytes]] | None:
    """``reader.messages(connections)`` of an open ``AnyReader`` (the module docstring), or None
    where it is not such a bag, or where ``connections`` is empty (rosbags' "every connection")."""
    storages = _mcap_storages(reader) if connections and McapReader is not None else None
    if storages is None:
        return None
    return _chained(storages, list(connections))


def _mcap_storages(reader: Any) -> list[McapReader] | None:
    """The MCAP storages of ``reader``'s one rosbag2 bag directory, where every one is chunked and
    indexed (a bare ``.mcap`` file: None, rosbags maps its channels by id, not as a directory's)."""
    readers = getattr(reader, "readers", None)
    if not (isinstance(readers, list) and len(readers) == 1 and type(readers[0]) is Rosbag2Reader):
        return None
    bag = readers[0]
    storage = getattr(bag, "storage", None)
    if type(storage) is not DirectoryReader or getattr(bag, "compression_mode", None) == "message":
        return None
    storages = getattr(storage, "storages", None)
    if not (isinstance(storages, list) and storages
            and all(type(s) is McapReader and getattr(s, "bio", None) is not None
                    and getattr(s, "chunks", None) for s in storages)):
        return None
    return storages


def _chained(storages: list[McapReader], connections: list[Connection]
             ) -> Iterator[tuple[Connection, int, bytes]]:
    for storage in storages:
        mapped = _connection_map(storage, connections)
        if mapped:
            yield from _storage_messages(storage, mapped)


def _connection_map(storage: McapReader, connections: list[Connection]) -> dict[int, Connection]:
    """Each of ``storage``'s channel ids -> the caller's connection it is (rosbags' directory
    reader's match: topic, type, ``ext``, and the digest where both have one)."""
    mapped = {}
    for x in storage.connections:
        match = next((y for y in connections
                      if y.topic == x.topic and y.msgtype == x.msgtype and y.ext == x.ext
                      and (not x.digest or not y.digest or y.digest == x.digest)), None)
        if match is not None:
            mapped[x.id] = match
    return mapped


def _storage_messages(storage: McapReader, channels: dict[int, Connection]
                      ) -> Iterator[tuple[Connection, int, bytes]]:
    chunks = [_chunk_messages(chunk, channels, storage.bio) for chunk in storage.chunks
              if any(chunk.channel_count.get(cid, 0) for cid in channels)]
    for timestamp, offset, connection, data in heapq.merge(*chunks):
        if offset:  # not a chunk's opening row
            yield connection, timestamp, data


def _chunk_messages(chunk: Any, channels: dict[int, Connection], bio: Any) -> Iterator[tuple]:
    """rosbags' ``msgsrc`` of one chunk: a row at its first time (the merge opens the chunk only
    when it reaches it), then its messages by time."""
    yield chunk.message_start_time, 0, None, None
    bio.seek(chunk.chunk_start_offset + 9 + 24)
    crc = int.from_bytes(read_exact(bio, 4), "little")
    bio.seek(chunk.chunk_start_offset + 9 + 40 + len(chunk.compression))
    raw = decompress(read_exact(bio, chunk.compressed_size), chunk.compression, chunk.uncompressed_size, crc)
    start, stop, offset = chunk.message_start_time, chunk.message_end_time + 1, chunk.chunk_start_offset
    size, position, messages, unpack = len(raw), 0, [], _RECORD.unpack_from  # decompress checked the size
    while position < size:
        if position + 9 > size:
            _truncated(position + 1, 8, size - position - 1)
        length = int.from_bytes(raw[position + 1:position + 9], "little")
        end = position + 9 + length
        if raw[position] == _MESSAGE:
            if end > size:
                _truncated(position + 9, length, size - position - 9)
            if length < _MESSAGE_HEAD:
                raise struct.error(f"unpack requires a buffer of {_MESSAGE_HEAD} bytes")
            _, _, channel, _, log_time = unpack(raw, position)
            if start <= log_time < stop and channel in channels:
                messages.append((log_time, offset, channels[channel], raw[position + 9 + _MESSAGE_HEAD:end]))
        position = end  # another record skipped, as rosbags skips it (past the end: the chunk ends)
    messages.sort(key=_time)
    yield from messages


def _time(row: tuple) -> int:
    return row[0]


def _truncated(at: int, wanted: int, got: int) -> None:
    """rosbags' ``read_exact`` error for a record cut short."""
    raise ReaderError(f"Truncated record at offset {at}: expected {wanted} bytes, got {got}.")
