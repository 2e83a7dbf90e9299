"""A chunk's odometry outputs made and written as arrays: ``process_bag``'s outputs of one chunk
of readings (:func:`chunk_outputs`, from the runner's batched solution) as one table, and what
writing each needs (:func:`prepare`: its Odometry's CDR, its position sigma, the truth at its
stamp, the error and the error's CDR) made for the whole chunk at once: numpy over the chunk
instead of some twenty small numpy calls and three Python messages per output (on the car, about
a third of process_bag's own work per IMU message before). The numbers are the per-output path's
to the bit (the same IEEE operations in the same order: :mod:`sins_ukf_ros.odometry_table`,
:meth:`~sins_ukf_ros.bags.truth.TruthTopic.at_rows`, :func:`~sins_ukf_ros.bags.truth.error_table`),
so the output bag, CSV and TUM files are the same bytes.

A chunk whose outputs the runner does not make from its batch (one reading, the ECEF odometry or
NavSatFix asked for, a row that fails a check) takes the per-output path (``outputs_of``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sins_ukf_ros import cdr
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.bags.report import Summary
from sins_ukf_ros.bags.truth import TruthRows, TruthTopic, error_table
from sins_ukf_ros.odometry_table import POSITION


@dataclass
class OutputRows:
    """One chunk's odometry outputs: the ``table`` (``(B, 85)``), each one's stamp (ns, and as
    ``sec``, ``nanosec``) and its reading's receive time (ns); ``prepared`` once the writer made
    what it writes (:func:`prepare`)."""

    table: np.ndarray
    stamp_ns: list[int]
    sec: list[int]
    nanosec: list[int]
    receive_ns: list[int]
    prepared: Prepared | None = None

    @classmethod
    def of(cls, table: np.ndarray, stamp_ns: list[int], receive_ns: list[int]) -> OutputRows:
        sec, nanosec = zip(*map(cv.nanoseconds_to_stamp, stamp_ns), strict=True)
        return cls(table, stamp_ns, list(sec), list(nanosec), receive_ns)


class RowOutput:
    """One row of :class:`OutputRows`, as a :class:`~sins_ukf_ros.runner.Output` reads (its
    ``odometry`` made on demand: the CSV, the plots and ``/tf`` need it, the bag not)."""

    __slots__ = ("index", "rows", "stamp_nanosec", "stamp_sec")
    odometry_ecef = None
    navsatfix = None

    def __init__(self, rows: OutputRows, index: int) -> None:
        self.rows, self.index = rows, index
        self.stamp_sec, self.stamp_nanosec = rows.sec[index], rows.nanosec[index]

    @property
    def odometry(self) -> cv.OdometryFields:
        return cv.odometry_fields_of_row(self.rows.table[self.index].tolist())


@dataclass
class Prepared:
    """What :func:`prepare` made for each row: its Odometry's CDR, its position sigma (m,
    ``(B, 3)``), and where the truth spans its stamp (``error_index`` >= 0) the truth's position
    and ``q_nb`` (or None), the position error (m) and the error's CDR (indexed by
    ``error_index``)."""

    odometry_cdr: list[bytes]
    sigma: np.ndarray
    error_index: list[int]
    truth: TruthRows | None = None
    error_m: np.ndarray | None = None
    error_cdr: list[bytes] | None = None


def chunk_outputs(runner: Any, snapshots: Sequence[Any], receive_ns: Sequence[int]) -> list[Any]:
    """The outputs of a chunk's ``snapshots`` (readings received at ``receive_ns``): rows of one
    :class:`OutputRows` where the runner makes them from one table, else ``runner.outputs_of``."""
    table = runner.odometry_table_of(snapshots)
    if table is None:
        return runner.outputs_of(snapshots)  # type: ignore[no-any-return]
    rows = OutputRows.of(table, [s.stamp_ns for s in snapshots], list(receive_ns))
    return [RowOutput(rows, i) for i in range(len(snapshots))]


def prepare(rows: OutputRows, frames: tuple[str, str], truth: TruthTopic | None, max_gap_ns: int,
            estimator: Any) -> Prepared:
    """The CDR, sigmas, truth and errors of every row of ``rows`` (the truth in ``estimator``'s
    world frame, the same for the chunk)."""
    table = rows.table
    positions = table[:, POSITION]
    prepared = Prepared(cdr.odometry_cdr_rows(table, rows.sec, rows.nanosec, *frames),
                        np.sqrt(table[:, (7, 14, 21)]),  # the pose covariance's diagonal: x, y, z
                        [-1] * len(table))
    if truth is None:
        return prepared
    found = truth.at_rows(rows.stamp_ns, max_gap_ns, estimator, positions)
    compared = np.flatnonzero(found.valid)
    prepared.truth = TruthRows(found.valid, *(None if a is None else a[compared]
                                              for a in (found.p, found.q, found.v, found.w)))  # type: ignore[arg-type]
    errors = error_table(table[compared], prepared.truth)
    at = compared.tolist()
    for j, i in enumerate(at):
        prepared.error_index[i] = j
    prepared.error_m = errors[:, POSITION]
    prepared.error_cdr = cdr.odometry_cdr_rows(errors, [rows.sec[i] for i in at],
                                               [rows.nanosec[i] for i in at], *frames)
    return prepared


def count(summary: Summary, rows: OutputRows, prepared: Prepared) -> None:
    """``rows``' outputs counted into ``summary`` as published and compared, in order, as their
    messages one by one would be."""
    table = rows.table
    final = cv.odometry_fields_of_row(table[-1].tolist())
    summary.count_published_positions(table[:, POSITION].tolist(), final)
    if prepared.truth is not None and prepared.error_m is not None:
        at = np.flatnonzero(prepared.truth.valid)
        summary.count_errors([rows.receive_ns[i] for i in at.tolist()], prepared.error_m, prepared.sigma[at])


def compared(prepared: Prepared, i: int) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]:
    """Row ``i``'s truth position, position error and truth ``q_nb`` (None where it has none)."""
    j, truth = prepared.error_index[i], prepared.truth
    if j < 0 or truth is None or prepared.error_m is None:
        return None, None, None
    return truth.p[j], prepared.error_m[j], None if truth.q is None else truth.q[j]
