"""The compiled filter step: the models' ``advance`` through numba, with the numpy code as the
reference and the fallback.

Why numba: the numpy step is bound by per-call overhead (about 150 numpy calls on arrays of 31 to
55 sigma points, microseconds each for nanoseconds of arithmetic), and numba compiles the same
scalar arithmetic from Python source, without a compiler on the user's machine: it is one wheel on
PyPI (and ``python3-numba`` on Ubuntu), and a missing or broken install costs only speed. A C++
extension would need a build step in every install (colcon or pip) and a second language.

- :mod:`.cloud`: one filter's sigma-point cloud through the interval integration;
- :mod:`.step`: the filter's prediction and IMU update, each model's ``advance``, over a batch;
  and the aiding's measurement updates' arithmetic (the sigma points, the moments, the correction);
- :mod:`.update`: those updates for every measurement model, the models kept readable Python;
- :mod:`.model_kernels`: the models' arithmetic (:mod:`sins_ukf_core.measurements.points`) compiled
  from its own source, loaded with the step.

Coverage: both formulations (``imu_role``), every state count, both attitude treatments, the
``study`` and ``second_order`` integrators, both ``imu_output`` (interval means reach the input
role's kernel as the bound samples the model's ``begin_interval`` makes of them; the measurement
role's kernel shifts its interval as ``MeasurementModel.advance`` does). The ``rk4`` integrator (a
reference scheme) and a batch reading that needs sub-steps take the numpy code. The kernels are
typed on arrays only, so one compilation serves every configuration; numba caches it on disk
(``cache=True``: in ``__pycache__`` beside the source, or the user's cache directory where that
is read-only), and :func:`load` then costs the import (about 1 s) instead of the compilation
(about 30 s). A node calls :func:`compile_elsewhere` instead, which never compiles in the node's
process.

Equivalence with the numpy reference (test/test_compiled.py): the same formulas in the same order,
so the two differ by rounding only (BLAS kernels and the order of sums differ).
"""

from __future__ import annotations

import atexit
import hashlib
import logging
import os
import re
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np

from ..mechanization import StrapdownModel
from ..ukf import SigmaPointFilter
from .update import CompiledUpdate

_LOG = logging.getLogger(__name__)

HERE = Path(__file__).resolve().parent
COMPILED_IN = ("cloud.py", "../constants.py")
"""The files, relative to this folder, whose code and constants :mod:`.step`'s functions compile
in beside their own (numba's cache does not see them change; :data:`.step.SOURCES_SHA256` does)."""
MODEL_SOURCES = ("../measurements/points.py", "../earth.py", "../quaternion.py", "../compilable.py",
                 "../constants.py", "step.py", "cloud.py")
"""Likewise for :mod:`.model_kernels`' functions (the measurement models' arithmetic, and the
moments of :mod:`.step` its fused kernels call): its ``SOURCES_SHA256``."""
SMOOTHING_SOURCES = ("cloud.py", "step.py")
"""Likewise for :mod:`.smoothing`'s kernels (the Schur widening's Cholesky solve from cloud.py, the
symmetrization from step.py): its ``SOURCES_SHA256``."""
_HASH_LINE = re.compile(r'^SOURCES_SHA256 = "[0-9a-f]*"$', re.MULTILINE)


def sources_sha256(folder: Path = HERE, names: tuple[str, ...] = COMPILED_IN) -> str:
    """The first 16 hex digits of the SHA-256 of the files ``names`` (relative to ``folder``; by
    default :data:`COMPILED_IN`, step.py's), in that order."""
    return hashlib.sha256(b"".join((folder / name).read_bytes() for name in names)).hexdigest()[:16]


def refresh_sources_hash(folder: Path = HERE, target: str = "step.py",
                         names: tuple[str, ...] = COMPILED_IN) -> bool:
    """Write :func:`sources_sha256` of ``names`` into ``target``'s ``SOURCES_SHA256`` line where it is
    stale (``python -m sins_ukf_core.compiled`` does, before compiling, for step.py and
    model_kernels.py: the build keeps it, not a hand); returns whether it changed. An installed copy
    that cannot be written is left as it is (it holds the hash of the sources it was built from)."""
    path = folder / target
    text = path.read_text(encoding="utf-8")
    wanted = f'SOURCES_SHA256 = "{sources_sha256(folder, names)}"'
    if len(_HASH_LINE.findall(text)) != 1:
        raise RuntimeError(f"{path}: expected one SOURCES_SHA256 line")
    updated = _HASH_LINE.sub(wanted, text)
    if updated == text:
        return False
    try:
        path.write_text(updated, encoding="utf-8")
    except OSError:
        return False
    return True

_lock = threading.Lock()
_elsewhere_lock = threading.Lock()
_kernel = None
_models = None
_smoothing = None
_unavailable: str | None = None
_child: subprocess.Popen | None = None


def load():
    """The compiled kernel module (:mod:`.step`), compiled or read from numba's cache on first use;
    None if it cannot be had (or :func:`compile_elsewhere` left it to another process), with the
    reason in :func:`unavailable_reason` (logged once)."""
    global _kernel, _models, _unavailable
    with _lock:
        if _kernel is None and _unavailable is None:
            try:
                from . import step
                _models = _compiled_models()
                _warm_up(step)
                # Every call has the warm-up's signature (CompiledStep makes it so): a call of
                # another would be a compilation of seconds in the middle of a run, never wanted.
                for dispatcher in (step.advance_batch, step.sigma_points, step.moments, step.correct):
                    dispatcher.disable_compile()
                _kernel = step
            except Exception as error:
                _unavailable = f"{type(error).__name__}: {error}"
                _LOG.warning("compiled filter step unavailable, using numpy: %s", _unavailable)
        return _kernel


def load_smoothing():
    """The smoother's kernels (:mod:`.smoothing`), read from numba's cache (or compiled) on the
    first call, for a process that smooths: at its smoother's start, not inside its run; a process
    that never smooths does without them (0.13 s of every start, quiet). None where the compiled
    step cannot be had (the smoother's numpy arithmetic then)."""
    global _smoothing
    if load() is None:
        return None
    with _lock:
        if _smoothing is None:
            from . import smoothing
            _warm_up_smoothing(*_tiny_problem())
            _smoothing = smoothing
        return _smoothing


def _compiled_models():
    """The models' kernels, each compiled (or read from the cache) at its first use
    (:class:`.model_kernels.Kernels`); None, logged, where numba's part of them cannot be had: the
    models then run numpy's arithmetic on the compiled step's updates."""
    try:
        from .model_kernels import CompiledModels
        return CompiledModels()
    except Exception as error:
        _LOG.warning("compiled measurement models unavailable, using numpy's: %s: %s",
                     type(error).__name__, error)
        return None


def models():
    """The measurement models' compiled arithmetic (:class:`.model_kernels.CompiledModels`, each
    kernel loaded at its first use) that :func:`load` made with the step, for :class:`CompiledUpdate`;
    None before it, or without it."""
    return _models


def cached() -> bool:
    """Whether numba's cache holds the compiled step and the models' kernels (:mod:`.model_kernels`)
    for these sources on this machine, so that
    :func:`load` reads it (about a second) instead of compiling it (about 30 s). False where numba
    is missing, and where its cache cannot be read as numba 0.59 to 0.68 write it."""
    try:
        from . import model_kernels, step
        for dispatcher in (step.advance_batch, *model_kernels.lazy_dispatchers()):
            cache, codegen = dispatcher._cache, dispatcher.targetctx.codegen()
            if not any(cache._index_key(key[0], codegen) == key for key in cache._cache_file._load_index()):
                return False
        return True
    except Exception:
        return False


def compile_elsewhere() -> None:
    """For a process that must answer at once (a node): load the step now if it is cached, else
    leave this process on the numpy step and compile it in a child process of low priority, for
    the next start. A compilation here would hold the interpreter for about 30 s, and one in a
    thread of this process stalls the IMU subscription enough to lose readings (measured: 6 % at
    819.2 Hz on two cores).

    The child never outlives this process: it was started in a session of its own and so ran on
    after the node had exited (about 80 s, at the lowest priority on a busy 2-core machine, seen by
    a user as a stray process); now this process stops it at exit (:func:`stop_compiling`, saying
    so), and the child ends itself if this process dies without that (``--parent``: the kernel's
    parent-death signal, which Linux sends when the *thread* that started the child ends: the nodes
start it from their main thread). An unfinished compilation starts again at the next start; ``python -m
    sins_ukf_core.compiled`` (``scripts/env.sh`` runs it) does it once, in the foreground."""
    global _unavailable, _child
    with _elsewhere_lock:  # one decision, and at most one child, per process
        try:
            from . import step  # noqa: F401 - numba and the kernels import
        except Exception:
            load()  # which records why
            return
        if _kernel is not None or _unavailable is not None or cached():
            if load() is not None and _models is not None:
                _models.load_all()  # now, not at the first update of each kind (5-80 ms each)
            return
        # Its own session: a Ctrl-C on the node's terminal reaches the node, which stops the child.
        _child = subprocess.Popen([sys.executable, "-m", "sins_ukf_core.compiled", "--nice", "--parent",
                                   str(os.getpid())], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, start_new_session=True)
        with _lock:
            _unavailable = (f"not compiled yet on this machine: the numpy step runs now, and a child "
                            f"process (pid {_child.pid}, lowest priority) compiles it for the next start, "
                            "stopped with this process if unfinished; python -m sins_ukf_core.compiled "
                            "compiles it once (about 30 s)")
        atexit.register(stop_compiling)


def stop_compiling() -> str | None:
    """Stop the child :func:`compile_elsewhere` started, if it still runs, and say so on stderr;
    returns what it said (None: no child, or it had finished)."""
    child = _child
    if child is None or child.poll() is not None:
        return None
    child.terminate()
    try:
        child.wait(timeout=5.0)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()
    text = (f"sins_ukf_core.compiled: stopped the unfinished compilation of the filter step (pid "
            f"{child.pid}); the next start tries again, or compile it once: python -m sins_ukf_core.compiled")
    print(text, file=sys.stderr, flush=True)
    return text


def unavailable_reason() -> str | None:
    """Why :func:`load` found no compiled step (None if it did, or was not tried yet)."""
    return _unavailable


def _tiny_problem():
    """The warm-ups' filter (15 states, input formulation) and its state at rest on the equator."""
    from ..mechanization import InputModel

    model = InputModel(15)
    filt = SigmaPointFilter(model.error_dim, model.retract, model.local)
    x = np.zeros(model.layout.state_dim)
    x[model.layout.state.r_e] = (6378137.0, 0.0, 0.0)
    x[model.layout.state.q_eb] = (1.0, 0.0, 0.0, 0.0)
    return model, filt, x


def _warm_up(step) -> None:
    """Compile (or load from the cache) the one signature every model uses, on a tiny problem."""
    model, filt, x = _tiny_problem()
    compiled = CompiledStep(model, filt, step)
    compiled.advance(filt, x, np.eye(model.error_dim), 0.01, np.zeros(6), np.eye(6), True, 1)
    # The smoother's cross-covariance output, likewise.
    compiled.advance(filt, x, np.eye(model.error_dim), 0.01, np.zeros(6), np.eye(6), True, 2,
                     cross=np.empty((model.error_dim, model.error_dim)))
    # The measurement updates' kernels, likewise (the consider and projection arguments given).
    updates = CompiledUpdate(make_spec(model), filt, step)
    p = np.eye(model.error_dim)
    nu = updates.innovate(x, p, np.zeros(3), lambda rows: rows[..., :3], np.eye(3))
    updates.correct(x, p, nu, True, np.zeros(model.error_dim, dtype=bool), np.eye(model.error_dim))


def _warm_up_smoothing(model, filt, x) -> None:
    """:func:`_warm_up` for the smoother's kernels (:func:`load_smoothing`)."""
    # The backward recursion (sins_ukf_core.smoother).
    m, eye = model.error_dim, np.eye(model.error_dim)[None]
    from .smoothing import backward_run, chunk_from_disk, gains, symmetric_from, upper_triangles, widen
    backward_run(make_spec(model), eye, eye, eye, x[None], x[None], x, np.zeros(m), eye[0],
                 np.empty((1, m)), np.empty((1, m, m)))
    # The smoother's widened predictions (sins_ukf_core.smoother.widened_predictions), likewise.
    widen(eye, eye, np.zeros(1, dtype=np.intp), eye[0], 1e-12, np.empty_like(eye))
    gains(eye, eye, np.empty_like(eye))
    # The smoother's store's triangles (sins_ukf_core.transitions), likewise.
    triangles = np.empty((1, m * (m + 1) // 2))
    upper_triangles(eye, triangles)
    symmetric_from(triangles, np.empty_like(eye))
    flags = np.zeros(1, dtype=np.bool_)
    chunk_from_disk(x[None], x[None], (triangles, np.empty((0, m, m))), (triangles, np.empty((0, m, m))), eye,
                    np.empty((0, m)), flags, flags, flags, np.empty((1, len(x))), np.empty_like(eye),
                    np.empty_like(eye), np.empty_like(eye))


def coverage_gap(model: StrapdownModel) -> str | None:
    """Why the compiled step does not cover ``model`` (None if it does)."""
    if model.integrator not in ("study", "second_order"):
        return f"integrator {model.integrator!r} (a reference scheme) has no compiled step"
    return None


def make_spec(model: StrapdownModel) -> np.ndarray:
    """The integer spec of :data:`.cloud.SPEC_FIELDS` for ``model``."""
    state, error = model.layout.state, model.layout.error
    consider = getattr(model, "consider", None)
    fields = {
        "input": model.imu_role == "input", "second_order": model.integrator == "second_order",
        "multiplicative": model.multiplicative, "state_dim": model.layout.state_dim,
        "error_dim": model.error_dim,
        "f_b": state.f_b.start if "f_b" in state else -1, "s_a": state.s_a.start if "s_a" in state else -1,
        "b_a": state.b_a.start if "b_a" in state else -1,
        "reading": state.reading.start if "reading" in state else -1,
        "consider_start": consider.start if consider is not None else -1,
        "consider_stop": consider.stop if consider is not None else -1,
        "direct": getattr(model, "measured_components", None) is not None,
        "interval_mean": model.imu_output == "interval_mean",
    }
    assert error.r_e.start == 0 and state.q_eb == slice(6, 10), "the kernels read r_e, v_e, q_eb first"
    from .cloud import SPEC_FIELDS
    return np.array([int(fields[name]) for name in SPEC_FIELDS], dtype=np.int64)


def _plain(a: np.ndarray) -> np.ndarray:
    return a if a.flags.c_contiguous and a.flags.writeable else np.array(a, order="C")


class CompiledStep:
    """A model's ``advance_finite`` through the compiled kernel, same signature and results (to
    rounding).

    ``filt`` gives the sigma weights. A step the kernel refuses (a covariance that needs the
    positive-definite repair; a batch reading with sub-steps) runs the model's numpy ``advance``,
    which repairs and counts as it always does.
    """

    def __init__(self, model: StrapdownModel, filt: SigmaPointFilter, kernel) -> None:
        self.model = model
        self._kernel = kernel
        self._spec = make_spec(model)
        w = filt.weights
        # The per-second process-noise diagonal (the additive quaternion block is filled at the mean)
        # and the attitude random walk's density; the sigma scale and weights: advance_batch's params.
        self._params = np.concatenate(([model.cloud_gravity.refresh_m], model.process_noise_diagonal(),
                                       [model.noise.attitude_rad_per_sqrt_s], np.full_like(w.mean, w.scale),
                                       w.mean, w.cov))
        self.process_noise_per_s = self._params[1:1 + model.error_dim]
        """The kernel's per-second process-noise diagonal: the measurement formulation's ``Q`` over
        ``dt`` s is ``diag(q dt)`` where the attitude is multiplicative (the smoother's, which keeps
        ``P + Q`` as that diagonal)."""
        self._gravity_model: object = ()  # what _gravity was read from (never the model's own)
        self._gravity: tuple = ()
        self._moved_to = np.empty((0, 3))  # scratch: where the kernel asks the gravity reference to move
        self.numpy_steps = 0
        """Steps handed to the numpy reference (repairs, batch sub-steps)."""

    def advance(self, filt: SigmaPointFilter, x: np.ndarray, p: np.ndarray, dt: float, y: np.ndarray,
                r: np.ndarray, use_reading: bool, substeps: int, cross: np.ndarray | None = None,
                inner: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray] | None:
        """``model.advance_finite(filt, x, p, dt, y, r, use_reading, substeps)``, compiled.

        ``cross`` ``(m, m)`` (one filter; None: not wanted) receives the cross covariance of the
        prediction (the smoother's, :mod:`sins_ukf_core.smoother`); the measurement role's also
        ``inner``, ``(n_x,)`` and ``(2, m, m)``: the state its predictions start from and ``P + Q``
        (:func:`.step.advance_measurement`). Where the kernel cannot give them (it hands the step to
        numpy) the result is None, for the caller to compute them its own way."""
        batch = x.shape[:-1]
        if batch and substeps > 1:
            return None if cross is not None else self._numpy(filt, x, p, dt, y, r, use_reading, substeps)
        n, m = x.shape[-1], p.shape[-1]
        if batch:
            count = x.size // n
            xs, ps = x.reshape(count, n), p.reshape(count, m, m)
            ys, rs = np.broadcast_to(y, (count, 6)), np.broadcast_to(r, (count, 6, 6))
        else:
            count, xs, ps, ys, rs = 1, x[None], p[None], y[None], r[None]
        x_out, p_out = np.empty((count, n)), np.empty((count, m, m))
        cross_out = np.empty((count, 0, 0)) if cross is None else cross[None]  # empty: none wanted
        inner_out = (np.empty((count, 0)), np.empty((count, 0, 0, 0))) if inner is None else \
            (inner[0][None], inner[1][None])
        if self._moved_to.shape[0] != count:
            self._moved_to = np.empty((count, 3))
        gravity = self.model.cloud_gravity
        self._params[0] = gravity.refresh_m
        arguments = [xs, ps, ys, rs]
        for _ in range(substeps + 2):
            if gravity.current() is not self._gravity_model:
                self._read_gravity(count)
            try:
                status = self._kernel.advance_batch(self._spec, self._params, *arguments[:2], float(dt),
                                                    *arguments[2:], bool(use_reading), int(substeps),
                                                    *self._gravity, x_out, p_out, self._moved_to,
                                                    cross_out, *inner_out)
            except TypeError as error:
                # Only writable C-contiguous arrays have the one signature compiled (a read-only or
                # strided array is another type to numba): such an argument is copied once, and a
                # refusal after that is a defect here.
                plain = [_plain(a) for a in arguments]
                if all(a is b for a, b in zip(plain, arguments, strict=True)):
                    if self.numpy_steps == 0:
                        _LOG.warning("compiled filter step refused its arguments, numpy step: %s", error)
                    break
                arguments = plain
                continue
            if status == self._kernel.OK:
                return (x_out.reshape(x.shape), p_out.reshape(p.shape)) if batch else (x_out[0], p_out[0])
            if status == self._kernel.NOT_FINITE:
                return None
            if status != self._kernel.REFERENCE_MOVED:
                break
            gravity.refer_to(self._moved_to.reshape(batch + (3,)))
        return None if cross is not None else self._numpy(filt, x, p, dt, y, r, use_reading, substeps)

    def _read_gravity(self, count: int) -> None:
        """The clouds' gravity model as the kernel takes it: ``(count, 15)``, each filter's reference
        point, gravity there and gradient, and whether there is one for this batch (else zeros, and
        the kernel asks for one)."""
        model = self._gravity_model = self.model.cloud_gravity.current()
        if model is None or model[0].size != 3 * count:
            self._gravity = np.zeros((count, 15)), False
        else:
            self._gravity = np.concatenate([a.reshape(count, -1) for a in model], axis=1), True

    def _numpy(self, filt, x, p, dt, y, r, use_reading, substeps):
        self.numpy_steps += 1
        return self.model.advance_finite(filt, x, p, dt, y, r, use_reading, substeps)

