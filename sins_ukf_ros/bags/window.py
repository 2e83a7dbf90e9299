"""``--start-offset`` and ``--playback-duration``: the part of a bag ``process_bag`` reads, as
``ros2 bag play`` takes the same two options.

The window is in the bag's receive time (the log time rosbag2 stores, what ``ros2 bag play``
seeks by), from the bag's first receive time: ``[start, start + duration)`` s. The bag reader is
asked for that span only (:meth:`sins_ukf_ros.bags.io.InputBag.read_between`; rosbags filters in
its sqlite3 query, skips mcap chunks outside it), so a message received outside it is never
decoded, fused or copied; the truth topic is read over the same span. What was not read is
counted per topic (its count in the bag's index less the messages read) and said in the summary's
``window:`` line. ``--drop`` windows keep their zero at the bag's first receive time, not at the
offset.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from sins_ukf_ros.bags.io import BagError, InputBag

MAX_SECONDS = 1e9
"""The longest span in seconds the bag tools take (31 years; a bag's stamps are int64 nanoseconds,
9.2e18): past it a window, gap or reorder option is refused, not rounded into nanoseconds (1e300
overflowed there, a traceback; 1e11 made a good bag read as corrupt)."""


def seconds(value: float, positive: bool) -> bool:
    """Whether ``value`` is a span the tools take: finite, ``> 0`` (``positive``) or ``>= 0``, at most
    :data:`MAX_SECONDS`."""
    return math.isfinite(value) and (value > 0 if positive else value >= 0) and value <= MAX_SECONDS


@dataclass(frozen=True)
class PlaybackWindow:
    """``--start-offset`` (s after the bag's first receive time) and ``--playback-duration`` (s;
    None: to the bag's end)."""

    start_offset_s: float = 0.0
    duration_s: float | None = None

    def check(self) -> None:
        """:class:`BagError` for a negative or non-finite offset or a duration that is not positive:
        what is wrong with the window whatever the bag (``sins-ukf-fleet`` asks before any task)."""
        if not seconds(self.start_offset_s, positive=False):
            raise BagError(f"--start-offset: {self.start_offset_s!r} must be a number of seconds >= 0 "
                           f"(at most {MAX_SECONDS:g})")
        if self.duration_s is not None and not seconds(self.duration_s, positive=True):
            raise BagError(f"--playback-duration: {self.duration_s!r} must be a positive number of seconds "
                           f"(at most {MAX_SECONDS:g})")

    def apply(self, bag: InputBag) -> None:
        """Restrict ``bag``'s reading to the window; :class:`BagError` for a window :meth:`check`
        refuses, or an offset at or after the bag's last message."""
        self.check()
        length_s = (bag.end_ns - bag.start_ns) * 1e-9
        if self.start_offset_s >= length_s:
            raise BagError(f"--start-offset {self.start_offset_s:g}: at or after the bag's last message "
                           f"({length_s:.3f} s after its first)")
        start_ns = bag.start_ns + round(self.start_offset_s * 1e9)
        stop_ns = None if self.duration_s is None else start_ns + round(self.duration_s * 1e9)
        bag.read_between(start_ns, stop_ns)

    def text(self, stored: Mapping[str, int], read: Mapping[str, int]) -> str:
        """The summary's line: the window and, per topic read, the messages read of those the bag
        holds (``stored``: the index's counts; ``read``: what the reader yielded)."""
        end = "the bag's end" if self.duration_s is None else f"{self.start_offset_s + self.duration_s:g} s"
        counts = ", ".join(f"{topic} {read.get(topic, 0)} of {count}" for topic, count in stored.items())
        skipped = sum(stored.values()) - sum(read.get(topic, 0) for topic in stored)
        return (f"window:     {self.start_offset_s:g} s to {end} from the bag's start (receive time): read "
                f"{counts}; {skipped} messages outside not read\n")


def add_window_arguments(parser: argparse.ArgumentParser) -> None:
    """``--start-offset`` and ``--playback-duration``, as ``process_bag`` and ``sins-ukf-fleet``
    (for each of its bags) take them; :func:`window_from_arguments` makes the window of them."""
    parser.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                        help="read only messages received from S s after the bag's first one (default 0), "
                             "as ros2 bag play --start-offset")
    parser.add_argument("--playback-duration", type=float, metavar="S",
                        help="read only messages received within S s of the start offset (default: to the "
                             "bag's end), as ros2 bag play --playback-duration")


def window_from_arguments(args: argparse.Namespace) -> PlaybackWindow | None:
    """The window :func:`add_window_arguments`' options give (None: neither given, the whole bag)."""
    if args.start_offset == 0.0 and args.playback_duration is None:
        return None
    return PlaybackWindow(args.start_offset, args.playback_duration)


@contextmanager
def opened(path: str | Path, window: PlaybackWindow | None) -> Iterator[InputBag]:
    """The bag at ``path`` open for reading within ``window`` (None: the whole bag)."""
    with InputBag(path) as bag:
        if window is not None:
            window.apply(bag)
        yield bag
