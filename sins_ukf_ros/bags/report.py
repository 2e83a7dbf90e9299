"""What ``process_bag`` reports beside the output bag: the :class:`Summary` of a run (counted message
by message, printed by :meth:`Summary.text`) and the :class:`SeriesRecorder` (one CSV row per IMU
message, and the series the plots are drawn from).
"""

from __future__ import annotations

import io
import math
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from sins_ukf_ros import conversions as cv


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
    first_stamp_ns: int | None = None
    last_stamp_ns: int | None = None
    final: cv.OdometryFields | None = None
    final_lla_deg: tuple[float, float, float] | None = None
    path_length_m: float = 0.0
    truth_topic: str | None = None
    truth_messages: int = 0
    errors_m: list[np.ndarray] = field(default_factory=list, repr=False)
    sigmas_m: list[np.ndarray] = field(default_factory=list, repr=False)
    elapsed_s: float = 0.0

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
        self.published += 1
        position = np.array(fields.position)
        if self.final is not None:
            self.path_length_m += float(np.linalg.norm(position - np.array(self.final.position)))
        self.final = fields

    def count_totals(self, rejected: Mapping[str, int], events: Mapping[str, int],
                     final_lla: tuple[float, float, float] | None) -> None:
        """The stepping runner's counts at the end (those that are not zero) and its final position
        (radians and metres)."""
        self.rejected = Counter({k: v for k, v in rejected.items() if v})
        self.events = Counter({k: v for k, v in events.items() if v})
        if final_lla is not None:
            lat, lon, h = final_lla
            self.final_lla_deg = (math.degrees(lat), math.degrees(lon), h)

    def text(self) -> str:
        out = io.StringIO()
        w = out.write
        w(f"input:      {self.input} ({self.input_format}), IMU topic {self.imu_topic}\n")
        w(f"output:     {self.output} ({self.storage})\n")
        duration = ((self.last_stamp_ns - self.first_stamp_ns) * 1e-9
                    if self.first_stamp_ns is not None and self.last_stamp_ns is not None else 0.0)
        rate = self.messages / self.elapsed_s if self.elapsed_s > 0 else float("nan")
        w(f"messages:   {self.messages} IMU messages over {duration:.3f} s of stamps, processed in "
          f"{self.elapsed_s:.2f} s ({rate:.0f} msg/s)\n")
        statuses = ", ".join(f"{k} {v}" for k, v in sorted(self.status.items()))
        w(f"answered:   {statuses or 'none'}; {self.published} odometry messages published\n")
        rejected = ", ".join(f"{k} {v}" for k, v in sorted(self.rejected.items())) or "none"
        w(f"rejected:   {self.rejected_total} ({rejected})\n")
        events = ", ".join(f"{k} {v}" for k, v in sorted(self.events.items()) if v) or "none"
        w(f"events:     {events}\n")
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
            w(f"truth:      {self.truth_topic}, {self.truth_messages} messages")
            if self.errors_m:
                e = np.array(self.errors_m)
                sig = np.array(self.sigmas_m)
                norm = np.linalg.norm(e, axis=1)
                inside = float(np.mean(np.all(np.abs(e) <= 3.0 * sig, axis=1))) * 100.0
                w(f", {len(e)} compared\n")
                w(f"error:      final [{e[-1, 0]:.3f}, {e[-1, 1]:.3f}, {e[-1, 2]:.3f}] m "
                  f"(|e| {norm[-1]:.3f} m), "
                  f"RMS {math.sqrt(float(np.mean(norm**2))):.3f} m, max {norm.max():.3f} m; "
                  f"within 3 sigma on all axes {inside:.1f} % of the time\n")
            else:
                w(", no estimate within its span\n")
        return out.getvalue()


class SeriesRecorder:
    """Rows for the CSV and series for the plots (nothing when not ``enabled``)."""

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

    def add(self, stamp_ns: int, status: str, reason: str | None, fields: cv.OdometryFields | None,
            sigma: np.ndarray | None, truth_p: np.ndarray | None, err: np.ndarray | None) -> None:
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
        else:
            cells += [""] * 13
        if truth_p is not None and err is not None and sigma is not None:
            cells += [repr(float(v)) for v in truth_p] + [repr(float(v)) for v in err]
            self.truth_t.append(t)
            self.truth_p.append(truth_p)
            self.err.append(err)
            self.err_sigma.append(sigma)
        else:
            cells += [""] * 6
        self.rows.append(",".join(cells))

    def csv_bytes(self) -> bytes:
        return ("\n".join((",".join(self.COLUMNS), *self.rows)) + "\n").encode()
