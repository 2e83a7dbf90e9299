"""What the estimator's two entry points report: :class:`StepResult` for an IMU reading
(``Estimator.step``), :class:`FuseResult` for an aiding measurement (``Estimator.fuse``); and the
bookkeeping of one filter step inside them: whose outcomes it counts (:class:`Counting`) and what
it did (:class:`StepRun`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .measurements import Observation


@dataclass(frozen=True)
class StepResult:
    """What ``Estimator.step`` did with a reading.

    ``status``: ``updated`` (the reading used in full: integrated by the input formulation,
    predicted and corrected by the measurement one), ``predicted`` (saturated reading: the last
    good reading held, or prediction only), ``initialising`` (static levelling is collecting),
    ``initialised``,
    ``reinitialised`` (after a gap longer than ``max_gap_s``), ``rebased`` (the held readings
    showed that the clock stepped: the filter's time moved onto the new clock, the state kept),
    ``held`` (a suspected clock jump: neither accepted nor refused yet, nothing changed; the next
    readings decide, :mod:`sins_ukf_core.clock`) or ``rejected`` (``reason`` in
    ``REJECTION_REASONS``; nothing changed). ``released`` and ``refused``: how many readings held
    before this one this call stepped, and refused (as ``clock_jump`` or for their own reason).
    """

    status: str
    reason: str | None = None
    released: int = 0
    refused: int = 0

    @property
    def accepted(self) -> bool:
        return self.status not in ("rejected", "held")

    @property
    def has_solution(self) -> bool:
        return self.status not in ("rejected", "initialising", "held")


@dataclass(frozen=True)
class FuseResult:
    """What :meth:`Estimator.fuse` did with an observation: ``status`` ``applied``, ``gated``,
    ``recovered``, ``pending``, ``aligned`` (a late GNSS velocity whose course turned the heading:
    :meth:`Estimator._fuse_aligning`), ``not_for_this_filter`` (its ``where`` leaves out the first
    filter of a batch, or every filter) or ``rejected`` (``reason`` in ``AIDING_REFUSALS``);
    ``normalised_innovation`` ``sqrt(d^2 / p)`` (about 1 when the filter and the sensor agree;
    None where no innovation was formed). For a batch, the first filter's status."""

    status: str
    reason: str | None = None
    normalised_innovation: float | None = None


@dataclass(frozen=True)
class Counting:
    """Whose update outcomes one filter step over a reading interval counts: every aid's (``only``
    None: the reading is stepped for the first time), or only those of the late observations in
    ``only`` (a re-run of the readings since a late observation's stamp, at once or caught up over
    the following readings, :mod:`.late`; the others were counted when first applied)."""

    only: tuple[Observation, ...] | None = None

    @property
    def everything(self) -> bool:
        """Whether this is a first run, which counts everything (the covariance ceilings' too)."""
        return self.only is None

    def counts(self, obs: Observation) -> bool:
        """Whether ``obs``'s update outcome is counted in this run."""
        return self.only is None or any(obs is late for late in self.only)


@dataclass(frozen=True)
class StepRun:
    """What one filter step over a reading interval did: ``advanced`` False where finite input
    overflowed (nothing changed); ``late`` the update outcome of each of :attr:`Counting.only`
    among the step's aids, in their order (empty on a first run)."""

    advanced: bool
    late: tuple[tuple[Observation, FuseResult], ...] = ()
