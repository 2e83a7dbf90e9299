"""What ``process_bag`` reports beside the output bag: the :class:`Summary` of a run (counted message
by message, printed by :meth:`Summary.text`), the :class:`SeriesRecorder` (one CSV row per IMU
message, the series the plots are drawn from, the TUM trajectories) and the error statistics
(:func:`error_statistics`).

Error statistics, over every compared epoch (an estimate whose stamp the truth spans): horizontal
RMSE (East and North), 3D RMSE, the largest 3D error, and the share of epochs where the truth is
inside the estimate's 3-sigma on every compared axis.
"""

from __future__ import annotations

import io
import math
from array import array
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sins_ukf_ros import conversions as cv


class Rows:
    """Rows of ``width`` floats, appended one at a time into one growing float64 array: 8 bytes a
    number, where a list of small numpy arrays takes about 120 bytes a row (for the error and the
    sigma at every reading of an hour at 200 Hz: 23 MB instead of 0.17 GB, and as much again for
    the smoothed ones). ``np.array(rows)`` is the ``(N, width)`` array (a copy), ``rows[k]`` row
    ``k``; ``len`` and truth value as a list's."""

    def __init__(self, width: int) -> None:
        self._rows = np.empty((1024, width))
        self._count = 0

    def append(self, row: Any) -> None:
        if self._count == len(self._rows):  # doubled: amortised, and at most twice the rows' bytes
            self._rows = np.concatenate((self._rows, np.empty_like(self._rows)))
        self._rows[self._count] = row
        self._count += 1

    def extend(self, rows: np.ndarray) -> None:
        """Rows ``(k, width)`` appended in order."""
        while self._count + len(rows) > len(self._rows):
            self._rows = np.concatenate((self._rows, np.empty_like(self._rows)))
        self._rows[self._count:self._count + len(rows)] = rows
        self._count += len(rows)

    def __len__(self) -> int:
        return self._count

    def __getitem__(self, k: Any) -> np.ndarray:
        return self._rows[:self._count][k]

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        return np.array(self._rows[:self._count], dtype=dtype)


@dataclass
class Summary:
    """What a run did (printed by :meth:`text`)."""

    input: str
    input_format: str
    output: str
    storage: str
    imu_topic: str
    messages: int = 0
    published: int = 0
    status: Counter[str] = field(default_factory=Counter)
    rejected: Counter[str] = field(default_factory=Counter)
    events: Counter[str] = field(default_factory=Counter)
    health_state: str = "consistent"
    health: Counter[str] = field(default_factory=Counter)
    first_stamp_ns: int | None = None
    last_stamp_ns: int | None = None
    final: cv.OdometryFields | None = None
    final_lla_deg: tuple[float, float, float] | None = None
    path_length_m: float = 0.0
    truth_topic: str | None = None
    truth_messages: int = 0
    truth_kind: str | None = None
    errors_m: Rows = field(default_factory=lambda: Rows(3), repr=False)
    sigmas_m: Rows = field(default_factory=lambda: Rows(3), repr=False)
    error_receive_ns: array[int] = field(default_factory=lambda: array("q"), repr=False)
    """The receive time of each compared estimate (its IMU message's), for the outages' ends."""
    aiding_topics: dict[str, str] = field(default_factory=dict)
    """Aiding input fused -> its bag topic."""
    aiding_inputs: dict[str, dict[str, int]] = field(default_factory=dict)
    aiding_sensors: dict[str, dict[str, int]] = field(default_factory=dict)
    aiding_sensor_of: dict[str, str] = field(default_factory=dict)
    """Per input instance, the core sensor it feeds (the key of ``aiding_sensors``)."""
    withheld: Counter[str] = field(default_factory=Counter)
    """Messages dropped by ``--drop``, by topic."""
    calibration: list[tuple[str, str]] = field(default_factory=list)
    """Each calibration state's final estimate and sigma, as text (:mod:`sins_ukf_core.calibration`)."""
    drops: list[tuple[str, float, float]] = field(default_factory=list)
    """``--drop`` windows: topic, start, end (s from the bag's start)."""
    start_ns: int = 0
    """The bag's first receive time (the drop windows' zero)."""
    startup_s: float = 0.0
    """Before the first message: the command's imports (when it gives its start), the parameters,
    the bag's index, the truth read whole, the filter with its compiled step loaded, s."""
    processing_s: float = 0.0
    """The messages: read, decoded, stepped, fused, their outputs encoded and written, s."""
    finishing_s: float = 0.0
    """After the last message: the CSV, TUM files, plots and the bag's commit, s."""
    reorder_window_s: float = 0.0
    """``--reorder-window``: messages stamped up to this before their receipt taken in stamp order
    (0: receive order)."""
    reordered: Counter[str] = field(default_factory=Counter)
    """Messages taken before one received earlier, by topic (:mod:`sins_ukf_ros.bags.ordering`)."""
    smoothed_text: str = ""
    """``--smooth``: the smoother's lines (:meth:`sins_ukf_ros.bags.smoothed.SmoothedOutputs.text`)."""
    window_text: str = ""
    """``--start-offset`` / ``--playback-duration``: the window and what was read of the bag, and
    not (:meth:`sins_ukf_ros.bags.window.PlaybackWindow.text`)."""

    def count_error(self, receive_ns: int, error_m: np.ndarray, sigma_m: np.ndarray) -> None:
        """One compared epoch: the position error (world axes, m) and the estimate's sigma."""
        self.count_errors([receive_ns], np.asarray(error_m)[None], np.asarray(sigma_m)[None])

    def count_errors(self, receive_ns: Sequence[int], errors_m: np.ndarray, sigmas_m: np.ndarray) -> None:
        """:meth:`count_error` of each epoch in turn: ``errors_m``, ``sigmas_m`` ``(k, 3)``."""
        self.errors_m.extend(errors_m)
        self.sigmas_m.extend(sigmas_m)
        self.error_receive_ns.extend(receive_ns)

    def count_order(self, order: Any) -> None:
        """The stamp merge's window and what it reordered (``order`` None: receive order)."""
        if order is not None:
            self.reorder_window_s, self.reordered = order.window_ns * 1e-9, Counter(order.reordered)

    @property
    def replayed(self) -> int:
        """Aiding measurements applied late (the readings since their stamp run again), all sensors."""
        return sum(counts.get("applied_late", 0) for counts in self.aiding_sensors.values())

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def count_answer(self, status: str, rejected: bool, stamp_ns: int) -> None:
        """One IMU message answered with ``status``; the stamps of the ones not rejected span the run."""
        self.messages += 1
        self.status[status] += 1
        if stamp_ns and not rejected:
            first, last = self.first_stamp_ns, self.last_stamp_ns
            self.first_stamp_ns = stamp_ns if first is None else min(first, stamp_ns)
            self.last_stamp_ns = stamp_ns if last is None else max(last, stamp_ns)

    def count_published(self, fields: cv.OdometryFields) -> None:
        """One odometry message published: the latest, and the path from the one before."""
        self.count_published_positions([fields.position], fields)

    def count_published_positions(self, positions: Sequence[Sequence[float]],
                                  final: cv.OdometryFields) -> None:
        """Odometry messages published at ``positions`` (m, in order), ``final`` the last one's
        numbers: the path from each to the next."""
        before = None if self.final is None else self.final.position
        for position in positions:
            self.published += 1
            if before is not None:
                # |p - p_before| in Python floats, without two arrays: numpy's norm of the difference
                # to within its BLAS dot's rounding (a kernel with FMA rounds the products otherwise)
                (x, y, z), (x0, y0, z0) = position, before
                dx, dy, dz = x - x0, y - y0, z - z0
                self.path_length_m += math.sqrt(dx * dx + dy * dy + dz * dz)
            before = position
        self.final = final

    def count_totals(self, rejected: Mapping[str, int], events: Mapping[str, int],
                     final_lla: tuple[float, float, float] | None,
                     aiding_inputs: Mapping[str, dict[str, int]] | None = None,
                     aiding_sensors: Mapping[str, dict[str, int]] | None = None,
                     health: tuple[str, Mapping[str, int]] = ("consistent", {})) -> None:
        """The stepping runner's counts at the end (those that are not zero), its final position
        (radians and metres), its aiding counts (per input, per core sensor) and the health
        monitor's state and decisions."""
        self.health_state, self.health = health[0], Counter({k: v for k, v in health[1].items() if v})
        self.rejected = Counter({k: v for k, v in rejected.items() if v})
        self.events = Counter({k: v for k, v in events.items() if v})
        self.aiding_inputs = dict(aiding_inputs or {})
        self.aiding_sensors = dict(aiding_sensors or {})
        if final_lla is not None:
            lat, lon, h = final_lla
            self.final_lla_deg = (math.degrees(lat), math.degrees(lon), h)

    def text(self) -> str:
        out = io.StringIO()
        w = out.write
        w(f"input:      {self.input} ({self.input_format}), IMU topic {self.imu_topic}\n")
        w(f"output:     {self.output} ({self.storage})\n")
        w(self.window_text)
        duration = ((self.last_stamp_ns - self.first_stamp_ns) * 1e-9
                    if self.first_stamp_ns is not None and self.last_stamp_ns is not None else 0.0)
        rate = self.messages / self.processing_s if self.processing_s > 0 else float("nan")
        w(f"messages:   {self.messages} IMU messages over {duration:.3f} s of stamps, processed in "
          f"{self.processing_s:.2f} s ({rate:.0f} msg/s)\n")
        w(f"time:       start-up {self.startup_s:.2f} s, processing {self.processing_s:.2f} s, finishing "
          f"{self.finishing_s:.2f} s\n")
        statuses = ", ".join(f"{k} {v}" for k, v in sorted(self.status.items()))
        w(f"answered:   {statuses or 'none'}; {self.published} odometry messages published\n")
        rejected = ", ".join(f"{k} {v}" for k, v in sorted(self.rejected.items())) or "none"
        w(f"rejected:   {self.rejected_total} ({rejected})\n")
        events = ", ".join(f"{k} {v}" for k, v in sorted(self.events.items()) if v) or "none"
        w(f"events:     {events}\n")
        decisions = ", ".join(f"{k} {v}" for k, v in sorted(self.health.items())) or "no decisions"
        w(f"health:     {self.health_state} at the end; {decisions}\n")
        self._aiding_text(w)
        for name, text in self.calibration:
            w(f"calibrated: {name} {text}\n")
        self._order_text(w)
        if self.final is None:
            w("final:      no solution (the filter never initialised)\n")
        else:
            p = self.final.position
            cov = np.asarray(self.final.pose_covariance).reshape(6, 6)
            s = np.sqrt(np.diag(cov)[:3])
            w(f"final:      position ENU [{p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}] m, "
              f"sigma [{s[0]:.3f}, {s[1]:.3f}, {s[2]:.3f}] m; path length {self.path_length_m:.3f} m\n")
            if self.final_lla_deg is not None:
                lat, lon, h = self.final_lla_deg
                w(f"            lat {lat:.9f} deg, lon {lon:.9f} deg, h {h:.3f} m\n")
        if self.truth_topic is not None:
            w(f"truth:      {self.truth_topic} ({self.truth_kind}), {self.truth_messages} messages")
            if self.errors_m:
                e = np.array(self.errors_m)
                stats = error_statistics(e, np.array(self.sigmas_m))
                w(f", {len(e)} compared\n")
                w(f"error:      horizontal RMSE {stats['horizontal_rmse_m']:.3f} m, 3D RMSE "
                  f"{stats['rmse_3d_m']:.3f} m, largest {stats['max_3d_m']:.3f} m; truth inside 3 sigma on "
                  f"every axis {stats['inside_3_sigma_percent']:.1f} % of epochs\n")
                w(f"            final [{e[-1, 0]:.3f}, {e[-1, 1]:.3f}, {e[-1, 2]:.3f}] m "
                  f"(|e| {np.linalg.norm(e[-1]):.3f} m)\n")
                if self.truth_kind == "local":
                    w(LOCAL_TRUTH_NOTE)
                for line in self._outage_ends(e):
                    w(line)
            else:
                w(", no estimate within its span\n")
        w(self.smoothed_text)
        return out.getvalue()

    def _aiding_text(self, w: Any) -> None:
        """Per aiding input fused: its topic, what was received, refused before the core, and what the
        core did; and the messages withheld by ``--drop``."""
        for kind, topic in self.aiding_topics.items():
            if kind not in self.aiding_inputs:  # on, but nothing on its topic: as a node would hear
                w(f"aiding:     {kind} {topic}: nothing to fuse\n")
                continue
            inputs = dict(self.aiding_inputs.get(kind, {}))
            received = inputs.pop("received", 0)
            core = dict(self.aiding_sensors.get(self.aiding_sensor_of.get(kind, kind), {}))
            core.pop("received", None)
            counts = ", ".join(f"{k} {v}" for k, v in sorted({**inputs, **core}.items()) if v) or "none"
            w(f"aiding:     {kind} {topic}: received {received}; {counts}\n")
        for topic, start, end in self.drops:
            w(f"withheld:   {topic} {start:g}-{end:g} s from the start: {self.withheld[topic]} messages "
              f"in all on that topic\n")

    def _order_text(self, w: Any) -> None:
        """How the messages met the filter: the merge's window and count, the late ones replayed."""
        if not self.aiding_topics:
            return
        moved = ", ".join(f"{topic} {n}" for topic, n in sorted(self.reordered.items()))
        order = (f"by header stamp within {self.reorder_window_s:g} s of receipt: "
                 f"{sum(self.reordered.values())} reordered ({moved or 'none'})"
                 if self.reorder_window_s > 0 else "receive order (no reordering)")
        w(f"order:      {order}; {self.replayed} aiding messages replayed (applied late)\n")

    def _outage_ends(self, e: np.ndarray) -> list[str]:
        """For each ``--drop`` window, the horizontal error of the last compared epoch received inside it."""
        lines = []
        t = (np.array(self.error_receive_ns, dtype=np.int64) - self.start_ns) * 1e-9
        sig = np.array(self.sigmas_m)
        for topic, start, end in self.drops:
            inside = np.nonzero((t >= start) & (t <= end))[0]
            if not len(inside):
                continue
            k = int(inside[-1])
            lines.append(f"outage:     {topic} {start:g}-{end:g} s: at its end (t = {t[k]:.2f} s) "
                         f"horizontal error {np.linalg.norm(e[k, :2]):.3f} m "
                         f"(sigma E, N {sig[k, 0]:.3f}, {sig[k, 1]:.3f} m), "
                         f"largest inside {np.linalg.norm(e[inside, :2], axis=1).max():.3f} m\n")
        return lines


LOCAL_TRUTH_NOTE = (
    "            (a local truth: its axes are taken as ENU, its yaw against ENU is not known, so these\n"
    "            errors include that heading difference; the foot trials' figures README.md quotes are\n"
    "            their authors' recipe error, bench/score_pyshoe.py on --csv, which first rotates the\n"
    "            estimate about the vertical onto the truth)\n")
"""What the summary says under a ``local`` truth's errors (``--truth-local-frame``): how they differ
from the figure the README gives for such a run (issue 28: the foot trial's summary said
"horizontal RMSE 1.816 m", the README 0.053 m from another script, without a word on why)."""


def error_statistics(errors_m: np.ndarray, sigmas_m: np.ndarray) -> dict[str, float]:
    """The module docstring's statistics of ``errors_m`` (N, 3) (world axes, m) against the
    estimate's ``sigmas_m`` (N, 3)."""
    norm = np.linalg.norm(errors_m, axis=1)
    horizontal = np.linalg.norm(errors_m[:, :2], axis=1)
    inside = np.all(np.abs(errors_m) <= 3.0 * sigmas_m, axis=1)
    return {"horizontal_rmse_m": math.sqrt(float(np.mean(horizontal**2))),
            "rmse_3d_m": math.sqrt(float(np.mean(norm**2))), "max_3d_m": float(norm.max()),
            "max_horizontal_m": float(horizontal.max()),
            "inside_3_sigma_percent": 100.0 * float(np.mean(inside))}


class SeriesRecorder:
    """Rows for the CSV, series for the plots and the TUM trajectories (nothing when not ``enabled``)."""

    COLUMNS = ("stamp_s", "status", "reason", "x_enu_m", "y_enu_m", "z_enu_m", "sigma_x_m", "sigma_y_m",
               "sigma_z_m", "qx", "qy", "qz", "qw", "vx_b_m_s", "vy_b_m_s", "vz_b_m_s",
               "truth_x_enu_m", "truth_y_enu_m", "truth_z_enu_m", "err_x_m", "err_y_m", "err_z_m")

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.rows: list[str] = []
        self.t: list[float] = []
        self.p: list[tuple[float, ...]] = []
        self.sigma: list[np.ndarray] = []
        self.truth_t: list[float] = []
        self.truth_p: list[np.ndarray] = []
        self.err: list[np.ndarray] = []
        self.err_sigma: list[np.ndarray] = []
        self.q: list[tuple[float, ...]] = []
        """Each estimate's orientation, ROS ``x, y, z, w``."""
        self.truth_q: list[np.ndarray | None] = []
        """Each compared truth's ``q_nb`` (scalar first), None where not compared."""
        self.innovations: dict[str, list[tuple[float, float, str]]] = {}
        """Per aiding input: (stamp s, normalised innovation, status) of each message the core formed
        one for."""
        self.fixes_t: list[float] = []
        self.fixes_p: list[np.ndarray] = []
        """The raw fixes in the world frame (ENU at the origin, m), at their stamps."""

    def add_innovation(self, kind: str, stamp_ns: int, normalised: float | None, status: str) -> None:
        if self.enabled and normalised is not None:
            self.innovations.setdefault(kind, []).append((stamp_ns * 1e-9, normalised, status))

    def add_fix(self, stamp_ns: int, p_n: np.ndarray) -> None:
        if self.enabled:
            self.fixes_t.append(stamp_ns * 1e-9)
            self.fixes_p.append(p_n)

    def add(self, stamp_ns: int, status: str, reason: str | None, fields: cv.OdometryFields | None,
            sigma: np.ndarray | None, truth_p: np.ndarray | None, err: np.ndarray | None,
            truth_q: np.ndarray | None = None) -> None:
        if not self.enabled:
            return
        t = stamp_ns * 1e-9
        cells = [f"{t:.9f}", status, reason or ""]
        if fields is not None and sigma is not None:
            cells += [repr(v) for v in fields.position] + [repr(float(v)) for v in sigma]
            cells += [repr(v) for v in fields.orientation] + [repr(v) for v in fields.linear]
            self.t.append(t)
            self.p.append(fields.position)
            self.sigma.append(sigma)
            self.q.append(fields.orientation)
        else:
            cells += [""] * 13
        if truth_p is not None and err is not None and sigma is not None:
            cells += [repr(float(v)) for v in truth_p] + [repr(float(v)) for v in err]
            self.truth_t.append(t)
            self.truth_p.append(truth_p)
            self.err.append(err)
            self.err_sigma.append(sigma)
            self.truth_q.append(truth_q)
        else:
            cells += [""] * 6
        self.rows.append(",".join(cells))

    def csv_bytes(self) -> bytes:
        return ("\n".join((",".join(self.COLUMNS), *self.rows)) + "\n").encode()

    def tum_bytes(self) -> tuple[bytes, bytes]:
        """The estimate (every published odometry) and the truth (at each compared epoch, the value
        compared) as TUM trajectories, ``timestamp tx ty tz qx qy qz qw`` a line (s, world frame m,
        body to world); a truth without orientation (position only) is written with the identity."""
        estimate = [f"{t:.9f} " + " ".join(repr(float(v)) for v in (*p, *q))
                    for t, p, q in zip(self.t, self.p, self.q, strict=True)]
        truth = []
        for t, p, q in zip(self.truth_t, self.truth_p, self.truth_q, strict=True):
            xyzw = (0.0, 0.0, 0.0, 1.0) if q is None else cv.quaternion_to_xyzw(q)
            truth.append(f"{t:.9f} " + " ".join(repr(float(v)) for v in (*p, *xyzw)))
        return tuple(("".join(line + "\n" for line in lines)).encode() for lines in (estimate, truth))  # type: ignore[return-value]
