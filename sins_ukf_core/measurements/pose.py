"""Pose: a point's position and the body's attitude in the world frame (motion capture, a lidar
localiser, VSLAM), absolute, or differential: two consecutive poses turned into a body velocity.

The world frame is the estimator's: ENU at the origin (the datum; ``map``, :mod:`sins_ukf_ros.map_frame`),
``r_e = origin_r_e + C_en p_w``. The measured point is ``lever_arm_b_m`` from the IMU in body axes;
its axes are the body's (base_link's).

Absolute, one observation of six components, both carried by ``predict`` (``y`` zero, as a GNSS fix):

- position: ``C_ne (r_e + C_eb l - r_meas_e)``, the predicted point's offset from the measured one,
  ENU axes at the origin, m;
- attitude: ``log(q_wb_pred * conj(q_wb_meas))``, the rotation vector (rad) that turns the measured
  attitude into the predicted one, world axes: a rotation, never a difference of quaternions. Its
  axes are those of a ROS pose covariance's rotation block (rotations about the header frame's fixed
  x, y, z). Each sigma point's vector is taken on the branch (the angle ``theta`` or ``theta - 2 pi``
  about the same axis) nearest the first point's, so the points' mean and spread are the rotations'
  own across 180 deg (as :mod:`.heading` does for a yaw).

Differential (robot_localization's ``differential``): the source's own frame (an ``odom`` that drifts)
need not be the world frame, nor be known. The displacement between two poses in body axes,
``C_bw(mid) (p_1 - p_0) / (t_1 - t_0)``, with ``C_bw(mid)`` the rotation halfway between the two
attitudes, is the point's mean body velocity over the interval, independent of the source frame's
placement and heading: fused as a :class:`~.velocity.BodyVelocity` of three axes at the interval's
midpoint. Its covariance is the two position covariances' sum, rotated, over ``dt^2`` (the two poses'
errors taken as independent: a source whose consecutive errors are correlated is trusted less than it
could be), plus what the attitude's error does to the rotation, ``[v_b x] P_theta [v_b x]^T`` with
``P_theta`` the mean of the two attitudes' covariances; the rotation between the two poses itself is
not fused (a rate measurement).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial

import numpy as np

from .. import quaternion as quat
from ..linalg import symmetrize
from ..mechanization import StrapdownModel
from ..world import WorldFrame
from .base import Observation, Role, attitude_eb, position_e
from .velocity import BodyVelocity


@dataclass(frozen=True)
class WorldPose:
    """Absolute poses (the module docstring) of the point ``lever_arm_b_m`` (from the IMU, body axes, m)."""

    lever_arm_b_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    sensor: str = "pose"

    def observation(self, t: float, p_w_m: np.ndarray, q_wb: np.ndarray, covariance: np.ndarray,
                    world: WorldFrame, components: tuple[int, ...] = (0, 1, 2, 3, 4, 5)) -> Observation:
        """A pose at ``t`` (s): the point's position ``p_w_m`` (3,) m and the body's attitude
        ``q_wb`` (Hamilton, scalar first, unit) in the world frame ``world`` (ENU at the datum,
        :class:`~sins_ukf_core.world.WorldFrame`); ``covariance`` (6, 6) over position
        (m^2) and the rotation vector (rad^2), world axes; ``components`` those measured (0-2 the
        position's x, y, z, 3-5 the rotation's: a planar localiser measures 0, 1 and 5)."""
        measured_e = world.ecef_of(np.asarray(p_w_m, float))
        q_eb_measured = world.attitude_in_ecef(np.asarray(q_wb, float))
        chosen = list(components)
        predict = partial(self.predict, measured_e=measured_e, c_ne=world.c_en.T,
                          q_eb_measured=q_eb_measured, components=chosen)
        # The measurement is carried by predict: one that is not finite shows in y.
        finite = np.isfinite(measured_e).all() and np.isfinite(q_eb_measured).all()
        return Observation(self.sensor, float(t), np.full(len(chosen), 0.0 if finite else np.nan),
                           np.asarray(covariance, float)[np.ix_(chosen, chosen)], predict, role=Role.ABSOLUTE)

    def predict(self, nav: StrapdownModel, rows: np.ndarray, measured_e: np.ndarray, c_ne: np.ndarray,
                q_eb_measured: np.ndarray, components: list[int]) -> np.ndarray:
        """``(..., k, len(components))``: the predicted point's offset from the measured one (world
        axes, m) and the rotation from the measured attitude to the predicted one (world axes, rad)."""
        q_eb = attitude_eb(nav, rows)
        offset_e = position_e(nav, rows) - measured_e
        if np.count_nonzero(self.lever_arm_b_m):
            offset_e = offset_e + quat.rotate(q_eb, self.lever_arm_b_m)
        # q_wb_pred conj(q_wb_meas) = C_we (q_eb conj(q_eb_meas)) C_ew: the ECEF rotation in world axes
        rotation_w = quat.log(quat.multiply(q_eb, quat.conjugate(q_eb_measured))) @ c_ne.T
        return np.concatenate((offset_e @ c_ne.T, nearest_branch(rotation_w)), axis=-1)[..., components]


def nearest_branch(rotvec: np.ndarray) -> np.ndarray:
    """``(..., k, 3)`` rotation vectors, each as ``theta u`` or ``(theta - 2 pi) u`` (the same
    rotation), whichever is nearer the first point's (``[..., 0, :]``)."""
    angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    other = rotvec - 2.0 * np.pi * rotvec / np.maximum(angle, 1e-300)
    centre = rotvec[..., :1, :]
    nearer = (np.sum((other - centre) ** 2, axis=-1, keepdims=True)
              < np.sum((rotvec - centre) ** 2, axis=-1, keepdims=True))
    return np.where(nearer & (angle > 0.0), other, rotvec)


@dataclass(frozen=True)
class PoseSample:
    """One pose of a differential source: stamp ``t`` (s), position ``p_m`` (3,) m and attitude
    ``q`` (scalar first) in the source's frame, ``covariance`` (6, 6) as :meth:`WorldPose.observation`'s."""

    t: float
    p_m: np.ndarray
    q: np.ndarray
    covariance: np.ndarray


def pose_change_velocity(point: BodyVelocity, before: PoseSample, after: PoseSample) -> Observation:
    """The point's mean body velocity between two poses of a differential source (the module
    docstring), an observation of ``point`` (three axes) at the interval's midpoint; ``after.t``
    must be later than ``before.t``."""
    dt = after.t - before.t
    if not dt > 0.0:
        raise ValueError(f"pose change: the second pose must be later ({dt} s)")
    q0 = quat.normalize(np.asarray(before.q, float))
    q1 = quat.normalize(np.asarray(after.q, float))
    turn = quat.log(quat.multiply(quat.conjugate(q0), q1))  # body axes of the first pose
    q_mid = quat.multiply(q0, quat.exp(0.5 * turn))
    c_bw = quat.to_dcm(quat.conjugate(q_mid))
    v_b = c_bw @ (np.asarray(after.p_m, float) - np.asarray(before.p_m, float)) / dt
    c0, c1 = np.asarray(before.covariance, float), np.asarray(after.covariance, float)
    cov_p = c_bw @ (c0[:3, :3] + c1[:3, :3]) @ c_bw.T / dt**2
    # d(C_bw dp) = [v_b x] dtheta_b for a rotation error dtheta_b of the attitude, body axes
    p_theta = c_bw @ (0.5 * (c0[3:, 3:] + c1[3:, 3:])) @ c_bw.T
    skew = quat.skew(v_b)
    return point.observation(before.t + 0.5 * dt, v_b, symmetrize(cov_p + skew @ p_theta @ skew.T))
