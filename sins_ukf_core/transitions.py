"""The smoother's store of the forward pass (:mod:`sins_ukf_core.smoother`): one
:class:`Transition` a reading interval (two in the measurement formulation's ``second_order``
step), the newest in memory, the rest in chunks on disk (:class:`TransitionStore`)."""

from __future__ import annotations

import ctypes
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

_PR_SET_THP_DISABLE, _PR_GET_THP_DISABLE = 41, 42
"""prctl(2)'s options (<linux/prctl.h>): the process's transparent huge pages off or on, and asked."""


def _libc_prctl() -> Callable[..., int] | None:
    """The C library's ``prctl``, or None off Linux (no such call there)."""
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    prctl.restype = ctypes.c_int
    prctl.argtypes = [ctypes.c_int] + [ctypes.c_ulong] * 4
    return prctl


_prctl = _libc_prctl()


@contextmanager
def small_pages() -> Iterator[None]:
    """Inside: no transparent huge pages for the process's new pages, as before. The smoother's
    large arrays (a chunk's gains, its smoothed covariances, 14 MB at 21 states) are written once
    and read once: huge pages spare them nothing, and where memory is fragmented (a machine shared
    with other jobs) each 2 MB page's first touch waits for the kernel to compact memory, in the
    process's CPU time: 600 s bench, backward pass 2.66 -> 2.16 s (``NUMPY_MADVISE_HUGEPAGE=0``,
    3 repeats each, load 12-15 on 2 cores). The store's rows likewise: the 28-state smoothing
    forward pass (20 s drive, three alternations, load 8-11) 109-144 -> 74-81 us a reading.

    How: ``prctl(PR_SET_THP_DISABLE)`` (Linux's documented call, prctl(2), through ctypes), the
    earlier flag restored after (nested uses leave it set). Not numpy's switch of its ``madvise``
    advice (``_set_madvise_hugepage``): that is numpy's private API (``numpy._core`` in numpy 2,
    ``numpy.core`` in 1), and numpy's only public control, ``NUMPY_MADVISE_HUGEPAGE``, is read
    once at import. The same where the system's THP mode is ``madvise`` (Ubuntu's default, this
    machine's): only advised memory gets huge pages, numpy's arrays of 4 MB and more; a 32 MB
    array got 30 MB of them outside and none inside with either switch (test_smoother.py). Where
    it is ``always`` this turns off the rest of the process's huge pages too, the compaction stall
    avoided either way. Like numpy's, it is the whole process's, every thread's, while inside (and
    a child forked inside keeps it). A kernel without it (before 3.15) or a system without
    ``prctl``: a no-op, as a numpy without the switch was."""
    before = -1 if _prctl is None else _prctl(_PR_GET_THP_DISABLE, 0, 0, 0, 0)
    if before != 0:  # unknown, or already off
        yield
        return
    _prctl(_PR_SET_THP_DISABLE, 1, 0, 0, 0)
    try:
        yield
    finally:
        _prctl(_PR_SET_THP_DISABLE, 0, 0, 0, 0)


@dataclass
class Transition:
    """One reading interval as the backward pass needs it (:mod:`.smoother`), errors in the
    filter's coordinates (``m``), states ``(n,)``; ``inner``: its start is a node inside a reading
    interval (the measurement formulation's state after its IMU update, :mod:`.smoother`), smoothed
    through but not given out; ``noise`` ``(m,)``, where not None: ``p_pred`` is ``p + Q`` with ``Q``
    this diagonal, bit for bit (the measurement formulation's ``(x, P) -> (x, P + Q)``), and the
    store keeps the diagonal instead of ``p_pred``."""

    t_from: float
    t_to: float
    x: np.ndarray
    p: np.ndarray
    x_pred: np.ndarray
    p_pred: np.ndarray
    cross: np.ndarray
    inner: bool = False
    noise: np.ndarray | None = None

    @property
    def nbytes(self) -> int:
        return 17 + sum(a.nbytes for a in (self.x, self.p, self.x_pred, self.p_pred, self.cross))


_FIELDS = ("t_from", "t_to", "x", "p", "x_pred", "p_pred", "cross", "inner")
_COPIED = {(own, joined, noisy): tuple(f for f in _FIELDS if not (
    (own and f == "cross") or (joined and f in ("x", "p")) or (noisy and f == "p_pred")))
    for own in (False, True) for joined in (False, True) for noisy in (False, True)}
"""The fields :meth:`TransitionStore.add` copies into its rows, by whether the cross covariance is
the start, the start the previous prediction, ``P + Q`` kept as ``Q``'s diagonal."""
_SYMMETRIC = ("p", "p_pred")
"""The fields that are covariances: on disk as their upper triangles where symmetric to the bit."""


def _triangle_indices(m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For ``(m, m)`` matrices flattened row-major: where their upper triangle's entries are, row by
    row, where the mirrored (lower) ones are, and for each of the ``m^2`` entries its place in the
    upper triangle."""
    rows, cols = np.triu_indices(m)
    place = np.empty((m, m), dtype=np.intp)
    place[rows, cols] = place[cols, rows] = np.arange(len(rows))
    return rows * m + cols, cols * m + rows, place.ravel()


def upper_triangles(a: np.ndarray, kernels=None, out: np.ndarray | None = None) -> np.ndarray:
    """The upper triangles ``(k, m (m + 1) / 2)``, row by row, of matrices ``a`` ``(k, m, m)`` that
    are all symmetric bit for bit (the filter's covariances are: its steps end in ``symmetrize``),
    so that :func:`symmetric_from` gives them back exactly; ``a`` itself where one is not (the
    numpy path's prediction before an update, say): nothing is lost either way, and the
    covariances take 48 % less disk (m = 21: 231 of 441 entries). ``kernels``:
    :mod:`.compiled.smoothing`, its one-pass copy into ``out`` (``(k, m (m + 1) / 2)``; None: a new
    array), the same numbers (None: numpy's gathers, the reference)."""
    if kernels is not None:
        m = a.shape[-1]
        out = np.empty((len(a), m * (m + 1) // 2)) if out is None else out
        return out if kernels.upper_triangles(a, out) else a
    upper, lower, _ = _triangle_indices(a.shape[-1])
    flat = a.reshape(len(a), -1)
    kept = np.take(flat, upper, axis=1)
    return kept if np.array_equal(kept, np.take(flat, lower, axis=1)) else a


def symmetric_from(stored: np.ndarray, m: int, out: np.ndarray | None = None, kernels=None) -> np.ndarray:
    """The ``(k, m, m)`` matrices :func:`upper_triangles` stored (as they are where it kept them
    whole); ``out``: a contiguous ``(k, m, m)`` array to write them into (None: a new one);
    ``kernels``: :mod:`.compiled.smoothing`, its copy loop, the same numbers (None: numpy's gather)."""
    if stored.ndim == 3:
        return stored
    if kernels is not None:
        return kernels.symmetric_from(stored, np.empty((len(stored), m, m)) if out is None else out)
    place = _triangle_indices(m)[2]
    if out is None:
        return np.take(stored, place, axis=1).reshape(len(stored), m, m)
    np.take(stored, place, axis=1, out=out.reshape(len(stored), m * m))
    return out


def noise_added(p: np.ndarray, noise: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``P + Q`` for covariances ``p`` ``(k, m, m)`` and diagonals ``noise`` ``(k, m)``: the sum with
    the full ``Q`` (zeros off the diagonal), as the compiled step makes it (its ``p + process_noise``:
    the same additions, the same bits, a negative zero's sign too); ``out``: an array of ``p``'s
    shape to make it in (None: a new one; fresh memory's first touch, 2 us a reading at 28 states)."""
    q = np.zeros(p.shape) if out is None else out
    q.fill(0.0)
    diagonal = np.arange(p.shape[-1])
    q[:, diagonal, diagonal] = noise
    return np.add(p, q, out=q)


SCRATCH = "scratch"
"""The key :meth:`TransitionStore.backward` sets in a chunk read from disk: its arrays are the store's
to overwrite (the next read does), so the backward pass may widen its predictions in place."""


def _kernels():
    """:mod:`.compiled.smoothing` where the compiled step can be had, else None (numpy's arithmetic):
    the triangles' copies to and from disk (:func:`upper_triangles`, :func:`symmetric_from`)."""
    from . import compiled
    return compiled.load_smoothing()


_REUSED = ("cross", "p_pred")
"""The large fields :meth:`TransitionStore.backward` reads into the same memory chunk after chunk."""

_ON_DISK = (*_FIELDS, "joined", "own_cross", "noisy", "noise")
"""What a chunk's file holds, in this order: one ``.npy`` array after the other
(:meth:`TransitionStore.stored`)."""


def _load(f, path: Path, buffers: dict[str, np.ndarray] | None = None, name: str = "") -> np.ndarray:
    """The next array of the open chunk file ``f`` (``path``'s; as :meth:`TransitionStore._write_chunk`
    writes them: ``.npy`` arrays one after the other, C order, numbers), read into :func:`buffer`'s
    array for ``name`` (None: a new array)."""
    version = np.lib.format.read_magic(f)
    shape, fortran, dtype = (np.lib.format.read_array_header_1_0(f) if version == (1, 0)
                             else np.lib.format.read_array_header_2_0(f))
    if fortran or dtype.hasobject:
        raise ValueError(f"smoother: {path} is not a chunk this store wrote")
    a = np.empty(shape, dtype=dtype) if buffers is None else buffer(buffers, name, shape, dtype)
    if a.nbytes and f.readinto(memoryview(a).cast("B")) != a.nbytes:
        raise OSError(f"smoother: {path} is shorter than its header says")
    return a


def buffer(buffers: dict[str, np.ndarray], name: str, shape: tuple, dtype=np.float64,
           rows: bool = False) -> np.ndarray:
    """``buffers``' array for ``name`` where it has that shape and type, else a new one kept there;
    ``rows``: the first ``shape[0]`` rows of one that has at least as many (the chunk in memory,
    up to two chunks' rows, comes before those from disk)."""
    a = buffers.get(name)
    fits = a is not None and a.dtype == dtype and (
        a.shape[1:] == tuple(shape[1:]) and a.shape[0] >= shape[0] if rows else a.shape == tuple(shape))
    if not fits:
        a = buffers[name] = np.empty(shape, dtype=dtype)
    return a[:shape[0]] if rows else a


def _made_whole(chunk: dict[str, np.ndarray], buffers: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """:meth:`TransitionStore._read`'s chunk made whole in numpy, the reference of
    :func:`.compiled.smoothing.chunk_from_disk`: the starts, the ``P + Q`` and the cross
    covariances the store did not write filled in, into ``buffers``' arrays."""
    n, m, kernels = len(chunk["t_to"]), chunk["cross"].shape[-1], None
    chunk["p"] = symmetric_from(chunk["p"], m, None, kernels)  # the starts written: few
    noisy, noise = chunk.pop("noisy"), chunk.pop("noise")
    into = buffer(buffers, "p_pred_full", (len(chunk["p_pred"]), m, m), rows=True)
    written = symmetric_from(chunk["p_pred"], m, into, kernels)
    if noisy.any():  # the rows P + Q filled in below, once their starts are
        chunk["p_pred"] = buffer(buffers, "p_pred_all", (n, m, m))
        chunk["p_pred"][~noisy] = written
    else:
        chunk["p_pred"] = written
    joined = chunk.pop("joined")
    for start, predicted in (("x", "x_pred"), ("p", "p_pred")):
        # Every start the previous prediction (a slice copy: a gather of the joined rows cost
        # three quarters of reading a chunk back), then the written ones over them.
        full = buffer(buffers, f"{start}_full", chunk[predicted].shape)
        full[1:] = chunk[predicted][:-1]
        full[~joined] = chunk[start]
        chunk[start] = full
    if noisy.any():  # no start joined to such a row (add): its P + Q is no one's start
        starts = chunk["p"][noisy]
        chunk["p_pred"][noisy] = noise_added(starts, noise, buffer(buffers, "noise_added", starts.shape))
    chunk[SCRATCH] = True
    own = chunk.pop("own_cross")
    if own.any():  # the cross covariances not written: their transitions' starts
        full = buffer(buffers, "cross_full", (n, m, m))
        full[~own] = chunk["cross"]
        full[own] = chunk["p"][own]
        chunk["cross"] = full
    return chunk


class TransitionStore:
    """The transitions of a forward pass, newest in memory, the rest on disk (:mod:`.smoother`).

    ``folder``: where the chunks go (None: a temporary folder, removed by :meth:`close`);
    ``chunk``: transitions per file; ``keep_s``: how far back (s) a replay may rewrite. In memory
    the transitions are rows of preallocated arrays (``2 chunk`` of them, more where ``chunk``
    rows hold less than ``keep_s``: when they are full, the oldest whole chunks that ended more than
    ``keep_s`` before the newest go to disk, one file a chunk (its fields' ``.npy`` arrays one
    after the other: twelve files a chunk before, 16 900 an hour at 21 states and 200 Hz), the covariances
    as their upper triangles, :func:`upper_triangles`).

    Why 512 transitions a chunk (4096 before): the rows are first touched once (fresh memory's page
    faults, in the process's CPU time: 28 states, two chunks of 4096 are 143 MB, 45 us a
    transition more while they fill, a third of a 60 s drive), and the backward pass's chunk
    (the gains, the widened predictions, 1.5 MB an array at 512 and 28 states) stays in the cache
    between its kernels: at 1024 its gains, widening and recursion cost twice what they do at 512
    a transition (cProfile, 60 s drive, 28 states). Results do not depend on it (the disk and
    memory tests)."""

    def __init__(self, folder: str | Path | None = None, chunk: int = 512, keep_s: float = 1.0) -> None:
        self._own = folder is None
        self.folder = Path(tempfile.mkdtemp(prefix="sins_ukf_smoother_") if folder is None else folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.chunk, self.keep_s = int(chunk), float(keep_s)
        self._rows: dict[str, np.ndarray] = {}
        self.in_memory = 0
        """Rows of the arrays in use (the newest transitions, oldest first)."""
        self.files: list[Path] = []
        """Each chunk on disk, its file (:meth:`stored`), oldest first."""
        self.count = 0
        """Transitions stored (a replay's rewritten ones once)."""
        self.rewritten = 0
        """Transitions a replay dropped and stored again."""
        self.widened = 0
        """Predictions the last backward pass widened (:func:`widened_predictions`)."""
        self.bytes_per_transition = 0
        self.peak_in_memory = 0
        self._last: Transition | None = None
        self._order: list[int] = []
        """The chunk of rows (rows ``k chunk`` to ``(k + 1) chunk``) of each ``chunk`` transitions in
        memory, oldest first; ``_free``: those not in use."""
        self._free: list[int] = []
        self._packed: dict[str, np.ndarray] = {}  # the triangles written, memory reused chunk after chunk

    def _row(self, k: int) -> int:
        """Where the ``k``-th transition in memory (oldest first) is in the rows: in the chunk of rows
        ``_order[k // chunk]``."""
        return self._order[k // self.chunk] * self.chunk + k % self.chunk

    def add(self, step: Transition) -> None:
        """Store a transition; one starting before the newest's end (a replay) first drops those it
        re-runs (from its start on)."""
        c = self.chunk
        if not self._rows:
            with small_pages():  # rows written once and read once (small_pages): 143 MB at 28 states
                self._rows = {f: np.empty((2 * c,) + np.shape(getattr(step, f)),
                                          dtype=np.asarray(getattr(step, f)).dtype) for f in _FIELDS}
            self._rows["joined"] = np.zeros(2 * c, dtype=bool)
            self._rows["own_cross"] = np.zeros(2 * c, dtype=bool)
            self._rows["noisy"] = np.zeros(2 * c, dtype=bool)
            self._rows["noise"] = np.zeros((2 * c, np.shape(step.p)[-1]))
            self._order, self._free = [], [0, 1]
            self.bytes_per_transition = step.nbytes
        n, rows, last = self.in_memory, self._rows, self._last
        if n and step.t_from < rows["t_to"][self._row(n - 1)]:
            keep = int(np.searchsorted(self._recent_column("t_from"), step.t_from, side="left"))
            if keep == 0 and self.files:
                raise RuntimeError(f"smoother: a replay from t={step.t_from} s reaches transitions already "
                                   f"on disk (keep_s={self.keep_s} s is shorter than the history)")
            self.rewritten += n - keep
            n, last = keep, None
            self._free.extend(self._order[-(-n // c):])  # the chunks of rows no longer in use
            del self._order[-(-n // c):]
        if n % c == 0:
            self._order.append(self._free.pop(0))
        row = self._row(n)
        # Its start the previous transition's prediction, the very arrays (no update between): the
        # start is neither copied (the rows are memory-bound: 5.8 kB a 28-state matrix into cold
        # rows) nor written (:meth:`_write_oldest`), but taken from that prediction when needed
        # (:meth:`recent`, :meth:`_read`). Likewise a cross covariance that is the transition's own
        # start (the measurement formulation's (x, P) -> (x, P + Q), every other transition there),
        # whose P + Q is kept as the diagonal of Q (``noise``): never the start of one joined to it.
        joined = rows["joined"][row] = last is not None and step.x is last.x_pred and step.p is last.p_pred \
            and step.t_from == last.t_to and last.noise is None
        own = rows["own_cross"][row] = step.cross is step.p
        noisy = rows["noisy"][row] = step.noise is not None
        if noisy:
            rows["noise"][row] = step.noise
        for f in _COPIED[own, bool(joined), noisy]:
            rows[f][row] = getattr(step, f)
        self._last = step
        self.in_memory = n = n + 1
        self.count += 1
        self.peak_in_memory = max(self.peak_in_memory, n)
        if n == len(rows["t_to"]):
            old = 0  # the oldest whole chunks that ended more than keep_s before the newest
            while old + c < n and rows["t_to"][self._row(old + c - 1)] < step.t_to - self.keep_s:
                old += c
            if old:
                self._write_oldest(old)
            else:  # a history longer than a chunk: more rows rather than a replay that cannot run
                with small_pages():
                    self._rows = {f: np.concatenate((a, np.empty_like(a))) for f, a in rows.items()}
                self._free.extend(range(n // c, 2 * n // c))

    def _write_oldest(self, count: int) -> None:
        """The oldest ``count`` transitions (whole chunks) to disk (:meth:`_write_chunk`), their rows
        then free for the newest: no row moves (before, the newer rows moved up after each write: a
        copy of every field of every row kept, three 27 x 27 matrices a transition at 28 states)."""
        rows, c = self._rows, self.chunk
        for _ in range(count // c):
            done = self._order.pop(0)
            self._write_chunk(done * c)
            first, before = self._order[0] * c, done * c + c - 1  # the next chunk's first row
            if rows["joined"][first]:  # its start, not copied, now taken from that prediction
                rows["x"][first], rows["p"][first] = rows["x_pred"][before], rows["p_pred"][before]
            self._free.append(done)
        self.in_memory -= count

    def _write_chunk(self, offset: int) -> None:
        """The chunk of rows from ``offset`` to disk: every field, but the start (``x``, ``p``) only of
        the transitions that do not start at the previous one's prediction (a third less: most
        intervals have no update), the chunk's first always (:meth:`_write_oldest` fills it in)."""
        path, c = self.folder / f"forward_{len(self.files):06d}.chunk", self.chunk
        rows = {f: a[offset:offset + c] for f, a in self._rows.items()}
        kernels, m = _kernels(), rows["p"].shape[-1]
        joined = rows["joined"].copy()
        joined[0] = False
        own, noisy = rows["own_cross"], rows["noisy"]
        # The rows written, gathered into memory reused chunk after chunk (a new array each, 1.5 MB
        # a 28-state field, was first touched every chunk).
        choices = {"x": ~joined, "p": ~joined, "cross": ~own, "p_pred": ~noisy, "noise": noisy}
        with open(path, "wb") as out:  # one file, its arrays in _ON_DISK's order (12 files before)
            for f in _ON_DISK:
                a, chosen = rows[f], choices.get(f)
                kept = joined if f == "joined" else a
                if chosen is not None:
                    shape = (int(chosen.sum()),) + a.shape[1:]
                    into = buffer(self._packed, f"{f}_kept", shape, a.dtype, rows=True)
                    kept = np.compress(chosen, a, axis=0, out=into)
                if f in _SYMMETRIC:  # into memory reused chunk after chunk (fresh memory's first touch)
                    into = None if kernels is None else buffer(self._packed, f, (len(kept), m * (m + 1) // 2),
                                                               rows=True)
                    kept = upper_triangles(kept, kernels, into)
                np.save(out, kept)
        self.files.append(path)

    def _recent_column(self, f: str) -> np.ndarray:
        """Field ``f`` of the transitions in memory, oldest first: a view of the rows where their
        chunks of rows follow each other in order, else a new array (their rows in use, in order)."""
        c, n, order = self.chunk, self.in_memory, self._order
        a = self._rows[f]
        if not n or order == list(range(order[0], order[0] + len(order))):
            start = order[0] * c if n else 0
            return a[start:start + n]
        return np.concatenate([a[slot * c:slot * c + min(c, n - i * c)] for i, slot in enumerate(order)])

    def recent(self) -> dict[str, np.ndarray]:
        """The transitions in memory, as arrays (views of the rows, or copies where their chunks of
        rows are not in order: :meth:`_recent_column`), oldest first (what :meth:`add` did not
        copy filled in: the starts that are the previous predictions, then the cross covariances
        that are their own starts, and ``P + Q``). The first row's start is always there
        (:meth:`_write_oldest`)."""
        n = self.in_memory
        rows = {f: self._recent_column(f) for f in self._rows}
        joined = rows["joined"][1:n]
        for start, predicted in (("x", "x_pred"), ("p", "p_pred")):
            rows[start][1:n][joined] = rows[predicted][:n - 1][joined]
        own = rows["own_cross"][:n]
        rows["cross"][:n][own] = rows["p"][:n][own]
        noisy = rows["noisy"][:n]
        rows["p_pred"][:n][noisy] = noise_added(rows["p"][:n][noisy], rows["noise"][:n][noisy])
        return {f: rows[f][:n] for f in _FIELDS}

    def backward(self) -> Iterator[dict[str, np.ndarray]]:
        """The stored transitions in chunks, newest chunk first, each as arrays (``_FIELDS``, a
        leading axis of transitions, oldest first). A chunk read from disk is valid only until the
        next one is asked for: its large arrays are read into the same memory each time
        (:meth:`_read`)."""
        if self.in_memory:
            yield self.recent()
        buffers: dict[str, np.ndarray] = {}
        for path in reversed(self.files):
            yield self._read(path, buffers)

    @staticmethod
    def stored(path: Path, buffers: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """The arrays of the chunk file ``path`` as written (:data:`_ON_DISK`; the covariances as
        :func:`upper_triangles` left them); ``buffers``: the large ones (``_REUSED``) read into
        its arrays (:func:`buffer`; None: new arrays)."""
        with open(path, "rb") as f:
            return {name: _load(f, path, buffers if buffers is not None and name in _REUSED else None, name)
                    for name in _ON_DISK}

    @staticmethod
    def _read(path: Path, buffers: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The chunk ``path`` from disk, its covariances, cross covariances and starts in
        ``buffers``' arrays: fresh memory's first touch (its page faults) cost more than reading the
        chunk (on this machine, 600 s bench: 0.9 s of the backward pass's 2.5 s CPU). Made whole
        by :func:`.compiled.smoothing.chunk_from_disk` (each matrix written once) where it can be
        had, else by :func:`_made_whole` (numpy's, the reference: the same bits)."""
        chunk, kernels = TransitionStore.stored(path, buffers), _kernels()
        if kernels is None:
            return _made_whole(chunk, buffers)
        n, m = len(chunk["t_to"]), chunk["cross"].shape[-1]
        full = {f: buffer(buffers, f"{f}_full", (n, m, m)) for f in ("p", "p_pred", "cross")}
        full["x"] = buffer(buffers, "x_full", chunk["x_pred"].shape)
        forms = {f: (chunk[f], np.empty((0, m, m))) if chunk[f].ndim == 2 else (np.empty((0, 1)), chunk[f])
                 for f in _SYMMETRIC}
        kernels.chunk_from_disk(chunk["x"], chunk["x_pred"], forms["p"], forms["p_pred"], chunk["cross"],
                                chunk["noise"], chunk["joined"], chunk["own_cross"], chunk["noisy"],
                                full["x"], full["p"], full["p_pred"], full["cross"])
        for f in ("joined", "own_cross", "noisy", "noise"):
            del chunk[f]
        chunk.update(full)
        chunk[SCRATCH] = True
        return chunk

    def disk_bytes(self) -> int:
        """What the store's folder holds on disk (the chunks, and smoothed chunks being read back)."""
        return sum(path.stat().st_size for pattern in ("*.chunk", "*.npy")
                   for path in self.folder.glob(pattern))

    def close(self) -> None:
        """Remove the chunks (and the folder, when it was made here)."""
        if self._own:
            shutil.rmtree(self.folder, ignore_errors=True)
        else:
            for pattern in ("*.chunk", "*.npy"):
                for path in self.folder.glob(pattern):
                    path.unlink()
