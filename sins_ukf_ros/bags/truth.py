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
from sins_ukf_ros.odometry_table import ANGULAR, LINEAR, ORIENTATION, POSITION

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
        """Truth interpolated to ``t_ns``; None outside the span or inside a long gap (the one-row
        case of :meth:`at_rows`)."""
        valid, rows = self.at_rows([t_ns], max_gap_ns)
        if not valid[0]:
            return None
        row = rows[0]
        return row[0:3], row[3:7], row[7:10], row[10:13]

    def at_rows(self, t_ns: Sequence[int], max_gap_ns: int) -> tuple[np.ndarray, np.ndarray]:
        """The truth at each of the stamps ``t_ns`` as rows ``(B, 13)`` (position, ``q``, linear,
        angular), and which rows hold one (the others: outside the span or inside a gap longer than
        ``max_gap_ns``; their numbers are not to be used). A stamp of a sample is that sample; any
        other is interpolated, every component ``(1 - a) x_0 + a x_1`` with the quaternion's far
        end the nearer sign (:attr:`_after`) and then normalised (``q / sqrt(q . q)``, the sum in
        ``np.dot``'s order for four numbers, written out: the same bits as one row at a time)."""
        t = self.t_ns
        stamps = np.array(t_ns, dtype=np.int64)
        if len(t) == 0:
            return np.zeros(len(stamps), dtype=bool), np.zeros((len(stamps), 13))
        k = np.searchsorted(t, stamps, side="left")
        inside = (k > 0) & (k < len(t))
        k1, k0 = np.minimum(k, len(t) - 1), np.maximum(k - 1, 0)
        exact = (k < len(t)) & (t[k1] == stamps)
        span = t[k1] - t[k0]
        valid = exact | (inside & (span <= max_gap_ns))
        with np.errstate(invalid="ignore", divide="ignore"):
            # int64 differences as floats (exact below 2^53), one division: Python's int division's float
            a = ((stamps - t[k0]) / span)[:, None]
            rows = (1.0 - a) * self._rows[k0] + a * self._after[k1]
        rows[:, 3:7] = _normalised(rows[:, 3:7])
        rows[exact] = self._rows[k1[exact]]
        return valid, rows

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
        origin is aligned to the first): the one-row case of :meth:`at_rows`."""
        found = self.at_rows([t_ns], max_gap_ns, e, np.asarray(p_est, dtype=float)[None])
        if not found.valid[0]:
            return None
        return tuple(None if a is None else a[0] for a in (found.p, found.q, found.v, found.w))  # type: ignore[return-value]

    def at_rows(self, t_ns: Sequence[int], max_gap_ns: int, e: Estimator, p_est: np.ndarray) -> TruthRows:
        """The truth at each of the stamps ``t_ns`` in the estimate's world frame (``e``'s origin,
        the same for all), ``p_est`` ``(B, 3)`` the estimates there, m (a ``local`` truth's origin
        is aligned to the first row that holds a truth)."""
        valid, rows = self.track.at_rows(t_ns, max_gap_ns)
        p, q, v, w = rows[:, 0:3], rows[:, 3:7], rows[:, 7:10], rows[:, 10:13]
        if self.kind == "world":
            return TruthRows(valid, p, q, v, w)
        if self.kind == "local":
            if self.local_offset_m is None and valid.any():
                first = int(np.argmax(valid))
                self.local_offset_m = p_est[first] - p[first]
            return TruthRows(valid, p + self.local_offset_m if self.local_offset_m is not None else p)
        world = e.world
        p_n = _enu_of(world, p)
        if self.kind == "geodetic":
            return TruthRows(valid, p_n)
        return TruthRows(valid, p_n, _normalised(_products(quat.conjugate(world.q_en), q)), v, w)


@dataclass
class TruthRows:
    """:meth:`TruthTopic.at_rows`: which rows hold a truth (``valid``, ``(B,)``) and, in the world
    frame, its position (m), ``q_nb`` (scalar first), body velocity (m/s) and rate (rad/s), each
    ``(B, ...)`` or None where the truth's kind does not compare it."""

    valid: np.ndarray
    p: np.ndarray
    q: np.ndarray | None = None
    v: np.ndarray | None = None
    w: np.ndarray | None = None


def _enu_of(world: Any, r_e: np.ndarray) -> np.ndarray:
    """:meth:`~sins_ukf_core.world.WorldFrame.position_of` of each row of ``r_e`` ``(B, 3)``
    (ECEF, m): ``C_ne (r_e - r0_e)``, each component's three products summed in order, as the
    one-point matrix-vector product sums them (a matrix-matrix kernel may not: the same bits)."""
    c, d = world.c_en, r_e - world.origin_r_e
    return c[0] * d[:, 0:1] + c[1] * d[:, 1:2] + c[2] * d[:, 2:3]


def _products(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton products ``p o q`` of ``(4,)`` or ``(B, 4)`` by ``(B, 4)``, by
    :func:`sins_ukf_core.quaternion.multiply`'s one-quaternion formula element by element (its
    batched path is a matrix product, whose sums may round otherwise)."""
    a0, a1, a2, a3 = p.T
    b0, b1, b2, b3 = q.T
    return np.stack((a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
                     a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0), axis=-1)


def _normalised(q: np.ndarray) -> np.ndarray:
    """:func:`sins_ukf_core.quaternion.normalize` of each row of ``q`` ``(B, 4)``: divided by the
    square root of its squares summed in order (``np.dot``'s order for four numbers)."""
    q0, q1, q2, q3 = q.T
    with np.errstate(invalid="ignore", divide="ignore"):
        return q / np.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)[:, None]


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
    """Estimate minus truth, as Odometry numbers (see :mod:`sins_ukf_ros.process_bag`): the
    one-row case of :func:`error_table`."""
    row = np.array([*est.position, *est.orientation, *est.pose_covariance, *est.linear, *est.angular,
                    *est.twist_covariance])[None]
    p, q, v, w = truth
    rows = TruthRows(np.ones(1, dtype=bool), *(None if a is None else np.asarray(a, dtype=float)[None]
                                               for a in (p, q, v, w)))  # type: ignore[arg-type]
    return cv.odometry_fields_of_row(error_table(row, rows)[0].tolist())


def error_table(est: np.ndarray, truth: TruthRows) -> np.ndarray:
    """Estimate minus truth for each row of ``est`` (``(B, 85)``, an odometry table:
    :mod:`sins_ukf_ros.odometry_table`), as such a table: position in world axes, orientation
    ``q_est * conj(q_truth)`` (normalised, its scalar part made non-negative), twist in body axes;
    NaN where the truth does not compare them; the covariances are the estimate's, so the error
    travels with its own sigma."""
    out = est.copy()
    out[:, POSITION] -= truth.p
    if truth.q is None:
        out[:, ORIENTATION] = math.nan
    else:
        q_est = est[:, (6, 3, 4, 5)]  # the message's x, y, z, w as the core's w, x, y, z
        dq = _normalised(_products(q_est, quat.conjugate(truth.q)))
        flip = dq[:, 0] < 0.0
        dq[flip] = -dq[flip]
        out[:, 3:6], out[:, 6] = dq[:, 1:4], dq[:, 0]
    for block, truth_block in ((LINEAR, truth.v), (ANGULAR, truth.w)):
        if truth_block is None:
            out[:, block] = math.nan
        else:
            out[:, block] -= truth_block
    return out


def copy_truth_message(bag: InputBag, out: OutputBag, connection: Any, message: RawMessage) -> None:
    """One truth message of ``bag`` into ``out`` (topic ``connection``), as Jazzy CDR."""
    src_conn, t_ns, raw = message
    out.write_raw(connection, t_ns, bag.jazzy_cdr(src_conn, raw, t_ns))
