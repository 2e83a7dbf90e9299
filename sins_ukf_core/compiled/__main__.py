"""``python -m sins_ukf_core.compiled [--nice] [--parent PID]``: compile the filter step now (or load
it from numba's cache) and say how long it took, so that no estimator pays for it later
(``scripts/env.sh`` runs this). First it brings ``step.py``'s ``SOURCES_SHA256`` up to date with the
files it compiles in (:func:`~sins_ukf_core.compiled.refresh_sources_hash`), which takes a stale
cache along. A node starting where it is not cached starts it with ``--nice``: at the lowest CPU
priority beside the node, and only one such child at a time per installed copy of the package
(several nodes started together would otherwise each compile it); and with ``--parent``: it ends
when that process (the node) does."""

from __future__ import annotations

import ctypes
import fcntl
import hashlib
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

from . import (
    MODEL_SOURCES,
    SMOOTHING_SOURCES,
    load,
    load_smoothing,
    models,
    refresh_sources_hash,
    unavailable_reason,
)

PR_SET_PDEATHSIG = 1
"""prctl's option: the signal this process gets when its parent dies (linux/prctl.h)."""


def _end_with_parent(parent_pid: int) -> None:
    """Have the kernel end this process (SIGTERM) when its parent dies, however it dies (Linux's
    ``PR_SET_PDEATHSIG``; elsewhere nothing: the parent's exit handler stops it), and end now if the
    parent is already gone."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent_pid:
        sys.exit(0)


def main() -> int:
    args = sys.argv[1:]
    if "--parent" in args:
        _end_with_parent(int(args[args.index("--parent") + 1]))
    if "--nice" in args:
        os.nice(19)
        package = hashlib.sha256(str(Path(__file__).resolve().parent).encode()).hexdigest()[:16]
        lock_path = Path(tempfile.gettempdir()) / f"sins_ukf_compile_{package}.lock"
        lock = open(lock_path, "w")  # held (and the lock with it) until the process ends
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return 0  # another child is compiling it
    if refresh_sources_hash():
        print("step.py: SOURCES_SHA256 brought up to date with the sources it compiles in")
    if refresh_sources_hash(target="model_kernels.py", names=MODEL_SOURCES):
        print("model_kernels.py: SOURCES_SHA256 brought up to date with the sources it compiles in")
    # After step.py's: smoothing.py's hash is of step.py too.
    if refresh_sources_hash(target="smoothing.py", names=SMOOTHING_SOURCES):
        print("smoothing.py: SOURCES_SHA256 brought up to date with the sources it compiles in")
    start = time.perf_counter()
    kernel = load()
    if kernel is None:
        print(f"compiled filter step unavailable, the numpy one will run: {unavailable_reason()}")
        return 0
    if models() is not None:
        models().load_all()  # which a process loads as its updates first need them
    load_smoothing()  # which no estimator loads but a smoother
    print(f"compiled filter step ready in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
