"""The truth topic of a bag: read whole (:func:`read_truth`), interpolated to an estimate's stamp
and put in the estimate's world frame (:meth:`TruthTopic.at`), compared with the estimate
(:func:`error_fields`) and copied into the output bag in ROS 2 form (:func:`copy_truth_message`).

A truth may be (``kind``):

- ``world``: nav_msgs/Odometry in the estimator's ``world_frame`` (ENU at the origin, m; pose,
  orientation and twist compared);
- ``earth``: nav_msgs/Odometry in ``earth_frame`` (ECEF, m; orientation body to ECEF), put in the
  world frame at the estimator's origin (pose, orientation and twist compared);
- ``geodetic``: sensor_msgs/NavSatFix (WGS84 latitude, longitude deg, ellipsoidal height m) of the
  body origin, put in the world frame likewise (position only);
- ``local``: nav_msgs/Odometry in the frame named by ``local_frame`` (a motion-capture frame: local,
  z up, axes taken as the world frame's), its origin moved onto the estimate's position at the
  first compared epoch (position only: such a frame's yaw against ENU is not known, and its
  orientation and twist are often not measured).

Any other frame is refused: the difference would be reported as an "error" that measures nothing.
The truth is read whole, before the IMU messages, because an estimate at stamp ``t`` needs the
truth samples on both sides of ``t``, and a truth topic is small beside the IMU topic it describes.
The world frame's origin is taken from the estimator at each comparison (``datum: first_fix`` sets
it from the first fix).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.estimator import Estimator
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.bags.io import NAVSATFIX_TYPE, BagError, InputBag, OutputBag, TopicInfo
from sins_ukf_ros.bags.setup import NodeSetup

RawMessage = tuple[Any, int, bytes]
"""``(connection, receive time ns, raw bytes)`` of a message as the bag holds it."""
TRUTH_KINDS = ("world", "earth", "geodetic", "local")
FULL_POSE = ("world", "earth")
"""The kinds whose orientation and twist are compared (the others: position only)."""

Sample = tuple[np.ndarray, np.ndarray | None, np.ndarray | None, np.ndarray | None]
"""A truth at one stamp in the world frame: position (m), ``q_nb`` (scalar first), body velocity
(m/s) and rate (rad/s); None where the truth's kind does not compare it."""


@dataclass
class TruthTrack:
    """A truth topic as arrays (header stamps ascending), in the frame of its messages: ``position``
    (m: world ENU, ECEF or local), ``q`` (scalar first: body to that frame), ``linear``, ``angular``
    (body axes)."""

    t_ns: np.ndarray
    position: np.ndarray
    q: np.ndarray
    linear: np.ndarray
    angular: np.ndarray

    def at(self, t_ns: int, max_gap_ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """Truth interpolated to ``t_ns``; None outside the span or inside a long gap."""
        t = self._stamps
        k = bisect.bisect_left(t, t_ns)  # numpy's searchsorted, without its call into numpy
        if k < len(t) and t[k] == t_ns:
            return self.position[k], self.q[k], self.linear[k], self.angular[k]
        if k == 0 or k == len(t) or t[k] - t[k - 1] > max_gap_ns:
            return None
        a = (t_ns - t[k - 1]) / (t[k] - t[k - 1])
        # Every component's (1 - a) x_0 + a x_1 in one operation, the same numbers as four.
        row = (1.0 - a) * self._rows[k - 1] + a * self._after[k]
        return row[0:3], quat.normalize(row[3:7]), row[7:10], row[10:13]

    @cached_property
    def _stamps(self) -> list[int]:
        """``t_ns`` as Python ints: the interpolation's weight is then one Python division, the
        same float as numpy's (the stamps' differences are exact integers below 2^53)."""
        return [int(t) for t in self.t_ns]

    @cached_property
    def _rows(self) -> np.ndarray:
        """``(n, 13)``: position, ``q``, linear, angular side by side."""
        return np.concatenate((self.position, self.q, self.linear, self.angular), axis=-1)

    @cached_property
    def _after(self) -> np.ndarray:
        """:attr:`_rows` with each row's quaternion the nearer of ``q`` and ``-q`` to the one before
        (an interval's far end, as it is interpolated): decided once per interval, not at every
        estimate inside it (negation and 1.0 are exact: the same numbers). Every interval's
        ``q_{k-1} . q_k`` at once: the products summed along each row of 4 in order, as ``np.dot``
        of two 4-vectors sums them, so the same signs (test_bag_fast_paths.py). Once per bag, but
        a loop of ``np.dot`` took 2.1 us a sample (13 ms of the car's 6000-sample truth, 0.75 s of
        an hour's at 100 Hz), this 0.03 us (best of 7, load 4.3)."""
        after = self._rows.copy()
        after[1:][np.sum(self.q[:-1] * self.q[1:], axis=-1) < 0.0] *= _NEGATED_Q
        return after


_NEGATED_Q = np.array([1.0] * 3 + [-1.0] * 4 + [1.0] * 6)


@dataclass
class TruthTopic:
    """A bag's truth topic ``name`` of ``kind`` (:data:`TRUTH_KINDS`): its usable samples as a
    ``track``, and every one of its ``messages`` as the bag holds them (all are copied, usable or
    not)."""

    name: str
    kind: str
    msgtype: str
    track: TruthTrack
    messages: list[RawMessage | None]
    """In receive order; each one None once copied into the output bag."""
    local_offset_m: np.ndarray | None = field(default=None, repr=False)
    """``local``: world position minus truth position, fixed at the first comparison."""

    def at(self, t_ns: int, max_gap_ns: int, e: Estimator, p_est: Sequence[float]) -> Sample | None:
        """The truth at stamp ``t_ns`` in the estimate's world frame (``e``'s origin), or None
        where it does not span ``t_ns``; ``p_est`` the estimate there, m (a ``local`` truth's
        origin is aligned to the first; made an array only then)."""
        sample = self.track.at(t_ns, max_gap_ns)
        if sample is None:
            return None
        p, q, v, w = sample
        if self.kind == "world":
            return p, q, v, w
        if self.kind == "local":
            if self.local_offset_m is None:
                self.local_offset_m = np.asarray(p_est, dtype=float) - p
            return p + self.local_offset_m, None, None, None
        world = e.world
        p_n = world.position_of(p)
        if self.kind == "geodetic":
            return p_n, None, None, None
        return p_n, quat.normalize(world.attitude_of(q)), v, w


def truth_kind(info: TopicInfo, frames: set[str], setup: NodeSetup, local_frame: str | None) -> str:
    """The :data:`TRUTH_KINDS` entry of a truth topic whose poses are in ``frames``; a one-line
    :class:`BagError` for any other frame."""
    if info.msgtype == NAVSATFIX_TYPE:
        return "geodetic"
    known = {setup.world_frame: "world", setup.options.earth_frame: "earth"}
    if local_frame:
        known[local_frame] = "local"
    kinds = {known.get(f) for f in frames}
    if len(kinds) == 1 and None not in kinds:
        return str(kinds.pop())
    local = f", or {local_frame!r} (--truth-local-frame)" if local_frame else ""
    raise BagError(f"--truth-topic {info.name}: its poses are in frame(s) "
                   f"{', '.join(repr(f) for f in sorted(frames)) or 'none'}; a truth must be in one "
                   f"frame: the estimator's world frame {setup.world_frame!r}, the earth frame "
                   f"{setup.options.earth_frame!r} (ECEF){local} (world_frame and earth_frame of --params)")


def read_truth(bag: InputBag, info: TopicInfo, setup: NodeSetup,
               local_frame: str | None = None) -> TruthTopic:
    """The truth topic ``info`` of ``bag`` (Odometry or NavSatFix), as a track and as its raw
    messages to copy; raises :class:`BagError` if its frame is none a truth may have."""
    raws = list(bag.raw_messages([info]))
    geodetic = info.msgtype == NAVSATFIX_TYPE
    stamps, rows, frames = [], [], set()
    for conn, t_ns, raw in raws:
        msg = bag.decode(conn, raw, t_ns)
        if geodetic:
            lat, lon, h = (float(v) for v in (msg.latitude, msg.longitude, msg.altitude))
            if not all(map(math.isfinite, (lat, lon, h))):
                continue
            r = earth.geodetic_to_ecef(math.radians(lat), math.radians(lon), h)
            row = np.concatenate((r, (1.0, 0.0, 0.0, 0.0), np.zeros(6)))
            stamp = cv.stamp_to_nanoseconds(msg.header.stamp)
        else:
            values = cv.odometry_from_msg(msg)
            row = np.concatenate((values["position"], values["q"], values["linear"], values["angular"]))
            if not np.isfinite(row).all() or np.linalg.norm(values["q"]) == 0.0:
                continue  # a truth sample that cannot be compared with
            row[3:7] = quat.normalize(row[3:7])
            frames.add(str(msg.header.frame_id))
            stamp = int(values["stamp_ns"])
        stamps.append(stamp)
        rows.append(row)
    kind = truth_kind(info, frames, setup, local_frame)
    order = np.argsort(np.array(stamps, dtype=np.int64), kind="stable")
    a = np.array(rows, dtype=float).reshape(-1, 13)[order]
    track = TruthTrack(np.array(stamps, dtype=np.int64)[order], a[:, 0:3], a[:, 3:7], a[:, 7:10], a[:, 10:13])
    return TruthTopic(info.name, kind, info.msgtype, track, raws)


def error_fields(est: cv.OdometryFields, truth: Sample) -> cv.OdometryFields:
    """Estimate minus truth, as Odometry numbers (see :mod:`sins_ukf_ros.process_bag`): position in
    world axes, orientation ``q_est * conj(q_truth)``, twist in body axes; NaN where the truth does
    not compare them; the covariances are the estimate's, so the error travels with its own sigma."""
    p_truth, q_truth, v_truth, w_truth = truth
    orientation: tuple[float, ...] = (math.nan,) * 4
    if q_truth is not None:
        dq = quat.normalize(quat.multiply(cv.quaternion_from_xyzw(*est.orientation), quat.conjugate(q_truth)))
        orientation = cv.quaternion_to_xyzw(-dq if dq[0] < 0.0 else dq)
    return cv.OdometryFields(
        position=_difference(est.position, p_truth),  # type: ignore[arg-type]
        orientation=orientation,  # type: ignore[arg-type]
        pose_covariance=est.pose_covariance,
        linear=_difference(est.linear, v_truth),  # type: ignore[arg-type]
        angular=_difference(est.angular, w_truth),  # type: ignore[arg-type]
        twist_covariance=est.twist_covariance,
    )


def _difference(a: tuple[float, ...], b: np.ndarray | None) -> tuple[float, ...]:
    """``a - b`` of 3-vectors (NaN where the truth gives no ``b``), in Python floats: the same IEEE
    differences as numpy's, without three small arrays for each of them (written out, not a
    generator: 3 per IMU message)."""
    if b is None:
        return (math.nan,) * 3
    (a0, a1, a2), (b0, b1, b2) = a, b.tolist()
    return (float(a0) - b0, float(a1) - b1, float(a2) - b2)


def copy_truth_message(bag: InputBag, out: OutputBag, connection: Any, message: RawMessage) -> None:
    """One truth message of ``bag`` into ``out`` (topic ``connection``), as Jazzy CDR."""
    src_conn, t_ns, raw = message
    out.write_raw(connection, t_ns, bag.jazzy_cdr(src_conn, raw, t_ns))
