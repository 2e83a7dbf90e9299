"""Python's cyclic garbage collector set for process_bag's message loop (:func:`bulk_collection`).

Why: the collector runs every ``700`` container objects allocated net (Python's default threshold),
and its full collections traverse every object it tracks; a run of process_bag tracks about
140 000 (numpy, scipy, numba, rosbags, the bag's index, the truth), made before the first message,
and allocates thousands of small tuples, dataclasses and lists a second. On the car recording
(docs/performance.md, "the garbage collector") its collections took 0.23 s of a 2.6 s run (338
young, 30 middle and 2 full ones, 60 ms each). Nothing a run computes depends on when its cyclic
garbage is freed: the output is the same to the byte.
"""

from __future__ import annotations

import contextlib
import gc
import threading
from collections.abc import Iterator
from dataclasses import dataclass

BULK_YOUNG_THRESHOLD = 10_000
"""Container allocations (net) between two young-generation collections in the loop, instead of
Python's 700: 14 collections on the car instead of 338, and no full one (its cyclic garbage waits at
most that many allocations longer, a few hundred kilobytes)."""


_LOCK = threading.Lock()


@dataclass
class _Entered:
    """While any :func:`bulk_collection` is entered: how many are, and the collector's settings
    the first found (the collector's settings are the process's: bags processed in threads of one
    process, a Dask worker's, overlap in any order, so the first in sets them and the last out
    restores them)."""

    count: int
    thresholds: tuple[int, int, int]
    freezing: bool  # the first froze (nothing was frozen before it): the last unfreezes


_entered: _Entered | None = None


@contextlib.contextmanager
def bulk_collection() -> Iterator[None]:
    """Within: what exists on entry frozen out of the collections (``gc.freeze``: it is set up and
    stays alive for the run; unless the caller froze objects already, whose freeze is left as it
    is), and the young generation collected every :data:`BULK_YOUNG_THRESHOLD` allocations (a
    caller's higher threshold, or 0: no automatic collection, as it is). On the last exit of
    overlapping ones (an exception included) the thresholds are restored and what was frozen here
    unfrozen."""
    global _entered
    with _LOCK:
        if _entered is not None:
            _entered.count += 1
        else:
            thresholds = gc.get_threshold()
            freezing = gc.get_freeze_count() == 0
            if freezing:
                gc.freeze()
            # a higher threshold of the caller's is kept, and 0 (collection off) too
            gc.set_threshold(thresholds[0] and max(BULK_YOUNG_THRESHOLD, thresholds[0]), *thresholds[1:])
            _entered = _Entered(1, thresholds, freezing)
    try:
        yield
    finally:
        with _LOCK:
            _entered.count -= 1
            if not _entered.count:
                gc.set_threshold(*_entered.thresholds)
                if _entered.freezing:
                    gc.unfreeze()
                _entered = None
