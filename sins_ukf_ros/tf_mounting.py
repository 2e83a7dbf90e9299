"""The IMU's mounting (``imu_rotation_rpy_deg``, ``imu_lever_arm_m``) from ``/tf_static``, as
robot_localization reads it: the transform ``base_link_frame -> <the IMU message's frame_id>`` a
URDF's fixed joints publish (robot_state_publisher), through any chain of static transforms.

Plain Python (no ROS): :class:`StaticTree` keeps the static transforms given to it (each child's
newest, as tf2's buffer does for ``/tf_static``) and looks a chain up; :class:`TfMounting` turns the
transform into the two parameters' values. The node subscribes to ``/tf_static`` and hands it the
messages (:func:`transforms_of`); the runner asks :meth:`TfMounting.lookup` before the first filter
step and waits (counted) until it is known.

Frames and units: a transform ``parent -> child`` is the child frame's pose in the parent's: ``t``
the child's origin in parent axes (m), ``q`` rotating child axes into parent axes (``q_parent_child``,
Hamilton, scalar first; ROS's ``x, y, z, w`` reordered). So ``base_link -> imu`` is exactly the
lever arm (the IMU's point in base_link axes, m) and ``C_bi`` (readings in IMU axes to base_link
axes, ``f_b = C_bi f_i``), which ``imu_rotation_rpy_deg`` gives as roll, pitch, yaw
(:func:`~sins_ukf_core.quaternion.to_rpy`, the convention of its ``from_rpy``: the same as a URDF's
``rpy``).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sins_ukf_core import quaternion as quat
from sins_ukf_core.constants import DEG

__all__ = ["StaticTree", "TfMounting", "Transform", "transforms_of"]


@dataclass(frozen=True)
class Transform:
    """One static transform ``parent -> child``: ``t`` (m, parent axes), ``q`` = ``q_parent_child``."""

    parent: str
    child: str
    t: np.ndarray
    q: np.ndarray


_IDENTITY = (np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))


def _frame(name: str) -> str:
    # tf2 strips a leading slash (ROS 1 names), so "/imu_link" and "imu_link" are one frame.
    return str(name).lstrip("/")


def transforms_of(msg: Any) -> list[Transform]:
    """The transforms of a tf2_msgs/TFMessage (or anything shaped like it); one whose rotation is
    not a finite non-zero quaternion or whose translation is not finite is left out (tf2 refuses
    those too), as is one from a frame to itself."""
    out = []
    for stamped in msg.transforms:
        r, p = stamped.transform.rotation, stamped.transform.translation
        q = np.array([r.w, r.x, r.y, r.z], dtype=float)
        t = np.array([p.x, p.y, p.z], dtype=float)
        norm = float(np.linalg.norm(q))
        parent, child = stamped.header.frame_id, stamped.child_frame_id
        if np.all(np.isfinite(t)) and np.isfinite(norm) and norm > 0.0 and _frame(parent) != _frame(child):
            out.append(Transform(parent, child, t, q / norm))
    return out


class StaticTree:
    """The static transforms seen so far, each child's newest (a child has one parent in a tf tree)."""

    def __init__(self) -> None:
        self._parent_of: dict[str, Transform] = {}

    def add(self, transforms: Iterable[Transform]) -> None:
        for transform in transforms:
            parent, child = _frame(transform.parent), _frame(transform.child)
            self._parent_of[child] = Transform(parent, child, transform.t, transform.q)

    def _to_root(self, frame: str) -> tuple[str, np.ndarray, np.ndarray]:
        """The root of ``frame``'s tree and ``frame``'s pose in it (``t``, ``q``); a cycle (a
        malformed tree) ends at the frame where it closes."""
        t, q = _IDENTITY
        seen = {frame}
        while frame in self._parent_of:
            up = self._parent_of[frame]
            # T_parent_frame = T_parent_child o T_child_frame
            t, q = up.t + quat.rotate(up.q, t), quat.multiply(up.q, q)
            frame = up.parent
            if frame in seen:
                break
            seen.add(frame)
        return frame, t, q

    def lookup(self, target: str, source: str) -> tuple[np.ndarray, np.ndarray] | None:
        """``source``'s pose in ``target`` (``t`` m in target axes, ``q_target_source``) through the
        tree, or None while the two are not connected."""
        target, source = _frame(target), _frame(source)
        if target == source:
            return _IDENTITY[0].copy(), _IDENTITY[1].copy()
        root_t, t_t, q_t = self._to_root(target)
        root_s, t_s, q_s = self._to_root(source)
        if root_t != root_s:
            return None
        q_inv = quat.conjugate(q_t)  # T_target_source = T_root_target^-1 o T_root_source
        return quat.rotate(q_inv, t_s - t_t), quat.canonical(quat.multiply(q_inv, q_s))


class TfMounting:
    """The mounting of the IMU from ``/tf_static`` for the runner: :meth:`lookup` gives the two
    parameters' values once ``base_link_frame -> frame_id`` is known; ``waiting`` counts the IMU
    messages held back until then (by the runner)."""

    def __init__(self, base_link_frame: str) -> None:
        self.base_link_frame = _frame(base_link_frame)
        self.tree = StaticTree()
        self.resolved: tuple[list[float], list[float]] | None = None
        self.refused: str | None = None
        """Why the transform found was not taken (a lever arm off the parameter's range), if so."""

    def lookup(self, frame_id: str) -> tuple[list[float], list[float]] | None:
        """``(imu_rotation_rpy_deg, imu_lever_arm_m)`` of ``base_link_frame -> frame_id``, or None
        while the tree does not connect them."""
        found = self.tree.lookup(self.base_link_frame, frame_id)
        if found is None:
            return None
        t, q = found
        rpy_deg = quat.to_rpy(q) / DEG
        return [float(v) for v in rpy_deg], [float(v) for v in t]

    def waiting_text(self, frame_id: str | None, waiting: int) -> str:
        """The console's line while the filter waits for the transform."""
        frame = "the IMU messages' frame_id" if frame_id is None else repr(frame_id)
        why = f" (refused: {self.refused})" if self.refused else ""
        return (f"mounting_source tf: waiting for /tf_static {self.base_link_frame} -> {frame}{why}; "
                f"{waiting} IMU message(s) held back, the filter starts once it is known")
