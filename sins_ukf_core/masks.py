"""The gate's, the health monitor's and the self-aiding schedule's per-filter decisions in one of two
representations: numpy arrays over a batch of filters, or plain Python bools, ints and floats for
one filter.

The decisions (:meth:`~sins_ukf_core.gate.Gate.apply`, :class:`~sins_ukf_core.health.HealthMonitor`,
:class:`~sins_ukf_core.measurements.schedule.SelfAiding`: a dozen masks and selections per update, and
the zero-motion updates' at every reading) are written once against the few operations here
(``where``, ``negated``, ``isnan``, ``count`` and ``&``, ``|``, comparisons, which Python's bools
and floats have as numpy's arrays do). For a batch they are numpy's (:data:`ARRAYS`). For one
filter the same masks are 0-d, where each numpy call costs 0.5-2 us of dispatch for one
comparison; :data:`SCALARS` makes them Python's conditional expression, ``not`` and
``math.isnan``, which decide the same (IEEE comparisons and subtractions on float64, Python's
float, are numpy's bit for bit) at a tenth of the cost. test/test_masks.py compares the two on
every operation and on whole faulted runs (bitwise: the same arithmetic).
"""

from __future__ import annotations

import math

import numpy as np


class ArrayDecisions:
    """The operations over a batch of filters: numpy's (any shape, 0-d included)."""

    @staticmethod
    def where(mask, a, b):
        """``np.where``; a 0-d result as a numpy scalar (``[()]``: what sums and stores cheaply)."""
        return np.where(mask, a, b)[()]

    negated = staticmethod(np.logical_not)
    """``~`` on a bool array, and right on a Python bool too (``~True`` is -2)."""

    isnan = staticmethod(np.isnan)

    @staticmethod
    def count(mask) -> int:
        """How many filters ``mask`` holds (np.count_nonzero: np.any's reduction costs some 20
        times as much on a batch's few filters)."""
        return int(np.count_nonzero(mask))

    @staticmethod
    def select(mask, a: np.ndarray, b: np.ndarray, trailing: int) -> np.ndarray:
        """``a`` where ``mask``, else ``b``; ``a`` and ``b`` have ``trailing`` axes beyond the batch's."""
        return np.where(np.reshape(mask, np.shape(mask) + (1,) * trailing), a, b)

    @staticmethod
    def number(value):
        """``value`` (a filter's d^2 or a batch's, a stamp) as the decisions take it: as it is."""
        return value

    @staticmethod
    def finite(value) -> bool:
        """Whether every filter's ``value`` is finite."""
        return not np.count_nonzero(~np.isfinite(value))

    @staticmethod
    def first(value):
        """The first filter's ``value`` (the one a batch's outcome reports)."""
        return np.ravel(value)[0]

    @staticmethod
    def none(like) -> np.ndarray:
        """A mask of ``like``'s shape that holds no filter."""
        return np.zeros(np.shape(like), dtype=bool)

    @staticmethod
    def every(mask) -> bool:
        """Whether ``mask`` holds every filter."""
        return bool(np.all(mask))

    @staticmethod
    def mask(value) -> np.ndarray:
        """A detector's decision (a bool before its first full window, else per filter) as a mask."""
        return np.asarray(value)

    @staticmethod
    def over(value, batch_shape: tuple[int, ...]) -> np.ndarray:
        """``value`` (a bool or an int, or one per filter) over the batch, an array of its own."""
        return np.broadcast_to(value, batch_shape).copy()

    @staticmethod
    def total(counts) -> int:
        """The sum over the batch of per-filter ``counts`` (ints)."""
        return int(np.sum(counts))

    minimum = staticmethod(np.minimum)
    """Per filter, the smaller of two counts."""


class ScalarDecisions:
    """The same operations for one filter, in Python (any 0-d value: a bool, a float, a numpy
    scalar or a 0-d array)."""

    @staticmethod
    def where(mask, a, b):
        return a if mask else b

    @staticmethod
    def negated(mask) -> bool:
        return not mask

    @staticmethod
    def isnan(value) -> bool:
        return math.isnan(value)

    @staticmethod
    def count(mask) -> int:
        return 1 if mask else 0

    @staticmethod
    def select(mask, a, b, trailing: int):
        return a if mask else b

    @staticmethod
    def number(value) -> float:
        """One filter's d^2 or a stamp as a Python float (the same float64)."""
        return float(value)

    @staticmethod
    def finite(value) -> bool:
        return math.isfinite(value)

    @staticmethod
    def first(value):
        return value

    @staticmethod
    def none(like) -> bool:
        return False

    @staticmethod
    def every(mask) -> bool:
        return bool(mask)

    @staticmethod
    def mask(value) -> bool:
        return bool(value)

    @staticmethod
    def over(value, batch_shape: tuple[int, ...]):
        return value

    @staticmethod
    def total(counts) -> int:
        return int(counts)

    @staticmethod
    def minimum(a, b):
        return min(a, b)


ARRAYS = ArrayDecisions()
SCALARS = ScalarDecisions()


def decisions_for(batch_shape: tuple[int, ...]) -> ArrayDecisions | ScalarDecisions:
    """:data:`SCALARS` for one filter (``batch_shape`` ``()``), else :data:`ARRAYS`."""
    return SCALARS if batch_shape == () else ARRAYS
