"""Malformed CDR messages that a hand-written reader of a message with a frame name must leave to
rosbags (test_cdr_navsatfix.py, test_bag_fast_paths.py): one table for both readers."""

from __future__ import annotations


def malformed(data: bytes, name: bytes) -> dict[str, bytes]:
    """What each case is -> the bytes: ``data`` a well-formed little-endian message whose first
    string (its header's frame id) is ``name``, each case broken in one way."""
    name_at = data.index(name)
    terminator_at = name_at + len(name)
    return {
        "big-endian CDR": b"\x00\x00" + data[2:],
        "bytes left over": data + b"\x00" * 4,
        "not UTF-8": data[:name_at] + b"\xff\xfe" + data[name_at + 2:],
        "a string longer than the message": (data[:name_at - 4] + (10_000).to_bytes(4, "little")
                                             + data[name_at:]),
        "empty": b"",
        "only the encapsulation header": data[:4],
        # the byte the length ends at not the string's NUL (rosbags: "Missing string terminator"):
        # a corrupt length that still fits the message would move every field read after it
        "a string without its terminator": data[:terminator_at] + b"X" + data[terminator_at + 1:],
    }
