"""The aiding's measurement updates through the compiled kernels, every measurement model as it is.

:class:`CompiledUpdate` has :class:`~sins_ukf_core.ukf.SigmaPointFilter`'s ``innovate`` and
``correct`` (the gate, :mod:`sins_ukf_core.gate`, calls nothing else of the filter), with the
filter's arithmetic in :mod:`.step`'s kernels: :func:`.step.sigma_points` (the Cholesky factor, the
offsets and ``retract`` of every point), :func:`.step.moments` (the points' mean prediction, the
innovation, ``S``, ``Pxz`` and the Mahalanobis distance ``d^2``) and :func:`.step.correct` (the gain,
its consider rows and projection, the covariance update, its symmetrising and its check).

How the models stay one copy: between the first two kernels the observation's own ``predict``
(:mod:`sins_ukf_core.measurements`, vectorised over the sigma points ``(..., 2m+1, n_x)``) runs
once on the points the kernel made. Every model is a function of the points, and everything
around it is the filter's mechanics, the same for every kind of input; so a new model is compiled
with nothing to do, and whatever the model is (linear in the state or not: a lever arm, a
rotation into body axes) it is evaluated exactly as the numpy path does. What costs in a model,
its arithmetic on the points and at the estimate, is written once in numba's subset of numpy
(:mod:`sins_ukf_core.measurements.points`) and compiled from that source
(:mod:`.model_kernels`): inside :attr:`CompiledUpdate.models`' block (this class's
:meth:`innovate`, and the gate around the whole update) the models call the compiled forms.
Where a model's ``predict`` is one such function on the points and some components of it (its
``sigma_point_form``, which ``predict`` itself evaluates: a body velocity without calibration
states, at rest too), one filter's innovation runs it and the moments in one fused kernel
(:data:`.model_kernels.FUSED`): the same compiled functions, so the same numbers, bit for bit
(test/test_compiled_models.py). That kernel also forms the correction an acceptance takes (the
step's ``correct``, with the consider states and projection the gate knows before it innovates),
which :meth:`CompiledUpdate.correct` then returns without another call: the wheel speeds, the
constraint and a fix at the IMU's point are one compiled call after the sigma points'. Measured
(the fusion of the moments alone), 16.2 against 18.4 us an innovation of a wheel speed with the
car's lever arm, 11.5 against 13.8 without (medians of 20 000 interleaved calls, load 6.4-7.0: the
dispatch of a compiled call is 1-2 us; what an update costs beyond it is Python).

Measured (``bench/bench_updates.py``, docs/performance.md; 21 states, a loaded 2-core machine): the
kernels take 7-9 us each; ``innovate`` of a fix about 16 us against numpy's 120, ``correct`` 6-7 us
against 34-44. Where the rest of an update goes: docs/performance.md.

What the kernels refuse (a covariance or an ``S`` that is not numerically positive definite) goes
to the filter's numpy methods, which repair and count it (``SigmaPointFilter.repairs``), and is
counted in :attr:`CompiledUpdate.numpy_updates`. Equivalence with the numpy reference: the same
formulas in the same order (test/test_compiled_kernels.py, kernel by kernel; the tolerance is the
step's, rounding only).
"""

from __future__ import annotations

import math

import numpy as np

from ..measurements.points import compiled_models
from ..ukf import Innovation, SigmaPointFilter


class CompiledInnovation(Innovation):
    """An :class:`~sins_ukf_core.ukf.Innovation` the kernels formed, with its ``d^2`` already
    computed (from ``S``'s Cholesky factor, as the numpy ``mahalanobis_squared`` does), and, where
    a fused kernel formed it, the correction an acceptance takes: ``corrected``, ``(x, P, consider,
    projection, x_new, P_new)`` (the estimate and covariance it was formed at, the masks it was
    formed with, the result), None where there is none."""

    def __init__(self, innovation: np.ndarray, s: np.ndarray, pxz: np.ndarray, r: np.ndarray,
                 d2: np.ndarray, flat: tuple[np.ndarray, ...], corrected: tuple | None = None) -> None:
        # The frozen dataclass's fields set in one call, not six object.__setattr__ (1.8 -> 0.6 us)
        self.__dict__.update(innovation=innovation, s=s, pxz=pxz, r=r, _d2=d2, flat=flat, corrected=corrected)

    def mahalanobis_squared(self) -> np.ndarray:
        return self._d2


def _plain(a: np.ndarray, dtype=np.float64) -> np.ndarray:
    """``a`` as the kernels' one compiled signature takes it: C-contiguous, writable, of ``dtype``."""
    if type(a) is np.ndarray and a.dtype == dtype and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=dtype, order="C")


def _rows(a: np.ndarray, batch: tuple[int, ...], count: int, shape: tuple[int, ...], dtype=np.float64
          ) -> np.ndarray:
    """``a`` broadcast to ``batch + shape`` as ``(count,) + shape`` for the kernels (:func:`_plain`);
    a single filter's without a numpy call but the view (checked here, without :func:`_plain`'s call
    and ``np.shape``: 0.5 -> 0.3 us, seven times an update)."""
    if not batch and type(a) is np.ndarray and a.shape == shape and a.dtype == dtype:
        flags = a.flags
        if flags.c_contiguous and flags.writeable:
            return a[None]
    if not batch and np.shape(a) == shape:
        return _plain(a, dtype)[None]
    return _plain(np.broadcast_to(a, batch + shape).reshape((count,) + shape), dtype)


_ONE_FILTER_ACCEPT = {True: np.ones(1, dtype=np.bool_), False: np.zeros(1, dtype=np.bool_)}
"""One filter's decision as the kernel takes it (only read), for the gate's plain bool
(:mod:`sins_ukf_core.masks`): a 1-element array made once, not by ``np.array`` each update (1.8 us)."""


class CompiledUpdate:
    """``filt``'s ``innovate`` and ``correct`` for the state of the model whose
    :func:`~sins_ukf_core.compiled.make_spec` is ``spec``, compiled (the module docstring)."""

    def __init__(self, spec: np.ndarray, filt: SigmaPointFilter, kernel, models: dict | None = None) -> None:
        self.filter = filt
        self.models = compiled_models(models)
        """The models' compiled arithmetic (:mod:`sins_ukf_core.measurements.points`; None: numpy's),
        a block :meth:`innovate` opens, and the gate around the whole update (the models at the
        estimate: a ZUPT's projection)."""
        self._kernel = kernel
        self._spec = spec
        w = filt.weights
        self._scale = float(w.scale)
        self._weights = np.stack((np.full_like(w.mean, w.scale), w.mean, w.cov))
        self._no_projection = np.empty((0, filt.error_dim, filt.error_dim))
        self._nothing_considered = np.zeros((1, filt.error_dim), dtype=np.bool_)
        self.numpy_updates = 0
        """Innovations and corrections handed to the numpy reference (a repair needed)."""

    def innovate(self, x: np.ndarray, p: np.ndarray, y: np.ndarray, measure, r: np.ndarray, *,
                 consider: np.ndarray | None = None, projection: np.ndarray | None = None) -> Innovation:
        """``SigmaPointFilter.innovate``: the sigma points and the moments compiled, ``measure`` as it
        is; where a fused kernel forms it (:meth:`_fused`), the correction with ``consider`` and
        ``projection`` (:meth:`correct`'s to come) in the same call."""
        batch, n, m = x.shape[:-1], x.shape[-1], p.shape[-1]
        count, k = math.prod(batch), 2 * m + 1
        offsets, points = np.empty((count, k, m)), np.empty((count, k, n))
        xs, ps = _rows(x, batch, count, (n,)), _rows(p, batch, count, (m, m))
        if not self._kernel.sigma_points(self._spec, self._scale, xs, ps, offsets, points):
            return self._numpy_innovate(x, p, y, measure, r)
        if not batch:
            fused = self._fused(measure, (x, p, xs, ps), points[0], offsets, y, r, consider, projection)
            if fused is not None:
                return fused if fused is not False else self._numpy_innovate(x, p, y, measure, r)
        with self.models:
            z = measure(points[0] if not batch else points.reshape(batch + (k, n)))
        size = z.shape[-1]
        nu, s, pxz, d2 = np.empty((count, size)), np.empty((count, size, size)), np.empty((count, m, size)), \
            np.empty(count)
        if not self._kernel.moments(self._weights, offsets, _rows(z, batch, count, (k, size)),
                                    _rows(y, batch, count, (size,)), _rows(r, batch, count, (size, size)),
                                    nu, s, pxz, d2):
            return self._numpy_innovate(x, p, y, measure, r)
        if not batch:
            return CompiledInnovation(nu[0], s[0], pxz[0], r, d2[0], (nu, s, pxz))
        return CompiledInnovation(nu.reshape(batch + (size,)), s.reshape(batch + (size, size)),
                                  pxz.reshape(batch + (m, size)), r, d2.reshape(batch), (nu, s, pxz))

    def correct(self, x: np.ndarray, p: np.ndarray, nu: Innovation, accept: np.ndarray | bool = True,
                consider: np.ndarray | None = None,
                projection: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``SigmaPointFilter.correct``, compiled for an innovation :meth:`innovate` formed."""
        if not isinstance(nu, CompiledInnovation):
            return self.filter.correct(x, p, nu, accept, consider, projection)
        formed = nu.corrected
        if (formed is not None and formed[0] is x and formed[1] is p and formed[2] is consider
                and formed[3] is projection and type(accept) is bool):
            # formed with the innovation by the same kernel, from the same estimate and masks
            return (formed[4], formed[5]) if accept else (x, p)
        batch, n, m = x.shape[:-1], x.shape[-1], p.shape[-1]
        count = math.prod(batch)
        considered = self._considered(consider, count, batch)
        projected = self._projected(projection, count, batch)
        x_out, p_out = np.empty((count, n)), np.empty((count, m, m))
        xs, ps = _rows(x, batch, count, (n,)), _rows(p, batch, count, (m, m))
        accepted = (_ONE_FILTER_ACCEPT[accept] if not batch and type(accept) is bool
                    else _rows(accept, batch, count, (), np.bool_))
        status = self._kernel.correct(self._spec, xs, ps, *nu.flat, accepted,
                                      consider is not None or projection is not None, considered, projected,
                                      x_out, p_out)
        if status != self._kernel.OK:
            self.numpy_updates += 1
            return self.filter.correct(x, p, nu, accept, consider, projection)
        return (x_out[0], p_out[0]) if not batch else (x_out.reshape(x.shape), p_out.reshape(p.shape))

    def _fused(self, measure, estimate: tuple, points: np.ndarray, offsets: np.ndarray,
               y: np.ndarray, r: np.ndarray, consider: np.ndarray | None,
               projection: np.ndarray | None) -> Innovation | bool | None:
        """One filter's innovation by a fused kernel (:data:`.model_kernels.FUSED`) where the
        model's ``predict`` has a ``sigma_point_form`` (the same arguments; ``measure`` is its
        partial, the model first) naming a function that has one, with the correction of ``(x, P)``
        an acceptance takes (``estimate``: ``x``, ``P`` and their rows as the kernels take them;
        ``consider``, ``projection``: :meth:`correct`'s); False where its ``S``
        is not positive definite (the numpy reference's to repair), None where there is none or its
        arguments are not of a compiled signature (counted in ``CompiledModels.refused``)."""
        models = self.models.kernels
        fused = getattr(models, "fused", None)  # the compiled models' (none: numpy's models)
        predict = getattr(measure, "func", None)
        form_of = getattr(getattr(predict, "__self__", None), "sigma_point_form", None)
        if form_of is None or fused is None or predict.__name__ != "predict":
            return None
        form = form_of(*measure.args, points, **measure.keywords)
        kernel = None if form is None else fused.get(form[0])
        if kernel is None:
            return None
        x, p, xs, ps = estimate
        size, n, m = len(form[2]), x.shape[-1], offsets.shape[-1]
        nu, s, pxz, d2 = np.empty((1, size)), np.empty((1, size, size)), np.empty((1, m, size)), np.empty(1)
        x_out, p_out = np.empty((1, n)), np.empty((1, m, m))
        try:
            status = kernel(*form[1], form[2], self._weights, offsets, _rows(y, (), 1, (size,)),
                            _rows(r, (), 1, (size, size)), nu, s, pxz, d2, self._spec, xs, ps,
                            _ONE_FILTER_ACCEPT[True],
                            consider is not None or projection is not None, self._considered(consider, 1),
                            self._projected(projection, 1), x_out, p_out)
        except TypeError:
            models.refused += 1
            return None
        if status == models.MOMENTS_FAILED:
            return False
        corrected = (x, p, consider, projection, x_out[0], p_out[0]) if status == models.CORRECTED else None
        return CompiledInnovation(nu[0], s[0], pxz[0], r, d2[0], (nu, s, pxz), corrected)

    def _considered(self, consider: np.ndarray | None, count: int,
                    batch: tuple[int, ...] = ()) -> np.ndarray:
        """``consider`` as the kernels take it, ``(count, m)`` (None: nothing considered)."""
        if consider is not None:
            return _rows(consider, batch, count, (self.filter.error_dim,), np.bool_)
        if self._nothing_considered.shape[0] != count:
            self._nothing_considered = np.zeros((count, self.filter.error_dim), dtype=np.bool_)
        return self._nothing_considered

    def _projected(self, projection: np.ndarray | None, count: int,
                   batch: tuple[int, ...] = ()) -> np.ndarray:
        """``projection`` as the kernels take it, ``(count, m, m)`` (None: an empty first axis)."""
        if projection is None:
            return self._no_projection
        m = self.filter.error_dim
        return _rows(projection, batch, count, (m, m))

    def _numpy_innovate(self, x, p, y, measure, r) -> Innovation:
        self.numpy_updates += 1
        return self.filter.innovate(x, p, y, measure, r)
