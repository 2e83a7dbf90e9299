"""The truth topic of a bag: read whole (:func:`read_truth`), interpolated to an estimate's stamp
(:meth:`TruthTrack.at`), compared with the estimate (:func:`error_fields`) and copied into the
output bag in ROS 2 form (:func:`copy_truth_message`).

The truth is read whole, before the IMU messages, because an estimate at stamp ``t`` needs the
truth samples on both sides of ``t``, and a truth topic is small beside the IMU topic it describes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sins_ukf_core import quaternion as quat
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.bags.io import ODOMETRY_TYPE, BagError, InputBag, OutputBag, TopicInfo, jazzy_typestore

RawMessage = tuple[Any, int, bytes]
"""``(connection, receive time ns, raw bytes)`` of a message as the bag holds it."""


@dataclass
class TruthTrack:
    """A truth Odometry topic as arrays (header stamps ascending)."""

    t_ns: np.ndarray
    position: np.ndarray
    q: np.ndarray
    linear: np.ndarray
    angular: np.ndarray

    def at(self, t_ns: int, max_gap_ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """Truth interpolated to ``t_ns``; None outside the span or inside a long gap."""
        t = self.t_ns
        k = int(np.searchsorted(t, t_ns))
        if k < len(t) and t[k] == t_ns:
            return self.position[k], self.q[k], self.linear[k], self.angular[k]
        if k == 0 or k == len(t) or t[k] - t[k - 1] > max_gap_ns:
            return None
        a = (t_ns - t[k - 1]) / (t[k] - t[k - 1])
        q0, q1 = self.q[k - 1], self.q[k]
        if np.dot(q0, q1) < 0.0:
            q1 = -q1
        lerp = lambda x: (1.0 - a) * x[k - 1] + a * x[k]  # noqa: E731
        q = quat.normalize((1.0 - a) * q0 + a * q1)
        return lerp(self.position), q, lerp(self.linear), lerp(self.angular)


@dataclass
class TruthTopic:
    """A bag's truth topic ``name``: its usable samples as a ``track``, and every one of its
    ``messages`` as the bag holds them (all are copied, usable or not)."""

    name: str
    track: TruthTrack
    messages: list[RawMessage]


def read_truth(bag: InputBag, info: TopicInfo, world_frame: str) -> TruthTopic:
    """The truth topic ``info`` of ``bag``, as a track and as its raw messages to copy; raises
    :class:`BagError` if a pose is in another frame than ``world_frame``."""
    raws = list(bag.raw_messages([info]))
    stamps, pos, qs, lin, ang = [], [], [], [], []
    frames: set[str] = set()
    for conn, t_ns, raw in raws:
        msg = bag.decode(conn, raw, t_ns)
        values = cv.odometry_from_msg(msg)
        numbers = np.concatenate((values["position"], values["q"], values["linear"], values["angular"]))
        if not np.isfinite(numbers).all() or np.linalg.norm(values["q"]) == 0.0:
            continue  # a truth sample that cannot be compared with
        frames.add(str(msg.header.frame_id))
        stamps.append(int(values["stamp_ns"]))
        pos.append(values["position"])
        qs.append(quat.normalize(values["q"]))
        lin.append(values["linear"])
        ang.append(values["angular"])
    order = np.argsort(np.array(stamps, dtype=np.int64), kind="stable")
    arr = lambda x, n: np.array(x, dtype=float).reshape(-1, n)[order]  # noqa: E731
    if frames - {world_frame}:
        # Another frame (a robot's wheel odometry, a map): the difference would be reported as an
        # "error" that measures nothing.
        raise BagError(f"--truth-topic {info.name}: its poses are in frame(s) "
                       f"{', '.join(repr(f) for f in sorted(frames))}, the estimate's in {world_frame!r} "
                       f"(world_frame of --params): a truth must be in the estimator's world frame")
    track = TruthTrack(np.array(stamps, dtype=np.int64)[order], arr(pos, 3), arr(qs, 4), arr(lin, 3),
                       arr(ang, 3))
    return TruthTopic(info.name, track, raws)


def error_fields(est: cv.OdometryFields, p_truth: np.ndarray, q_truth: np.ndarray, v_truth: np.ndarray,
                 w_truth: np.ndarray) -> cv.OdometryFields:
    """Estimate minus truth, as Odometry numbers (see :mod:`sins_ukf_ros.process_bag`): position in
    world axes, orientation ``q_est * conj(q_truth)``, twist in body axes; the covariances are the
    estimate's, so the error travels with its own sigma."""
    q_est = cv.quaternion_from_xyzw(*est.orientation)
    dq = quat.normalize(quat.multiply(q_est, quat.conjugate(q_truth)))
    if dq[0] < 0.0:
        dq = -dq
    return cv.OdometryFields(
        position=tuple(float(v) for v in np.array(est.position) - p_truth),  # type: ignore[arg-type]
        orientation=cv.quaternion_to_xyzw(dq),
        pose_covariance=est.pose_covariance,
        linear=tuple(float(v) for v in np.array(est.linear) - v_truth),  # type: ignore[arg-type]
        angular=tuple(float(v) for v in np.array(est.angular) - w_truth),  # type: ignore[arg-type]
        twist_covariance=est.twist_covariance,
    )


def copy_truth_message(bag: InputBag, out: OutputBag, connection: Any, message: RawMessage) -> None:
    """One truth message of ``bag`` into ``out`` (topic ``connection``): the bytes as they are when
    they are Jazzy CDR, else (a ROS 1 Odometry) the same fields re-encoded in the ROS 2 form."""
    src_conn, t_ns, raw = message
    if bag.copies_raw_cdr(src_conn):
        out.write_raw(connection, t_ns, raw)
        return
    from rosbags.convert.converter import default_message  # here: only a ROS 1 truth needs it

    msg = bag.decode(src_conn, raw, t_ns)
    values = cv.odometry_from_msg(msg)
    fields = cv.OdometryFields(
        position=tuple(values["position"]), orientation=cv.quaternion_to_xyzw(values["q"]),
        pose_covariance=tuple(values["pose_covariance"].reshape(36)), linear=tuple(values["linear"]),
        angular=tuple(values["angular"]), twist_covariance=tuple(values["twist_covariance"].reshape(36)))
    sec, nsec = cv.nanoseconds_to_stamp(int(values["stamp_ns"]))
    new = cv.fill_odometry(default_message(jazzy_typestore(), ODOMETRY_TYPE), fields, sec, nsec,
                           msg.header.frame_id, msg.child_frame_id)
    out.write(connection, t_ns, new)
