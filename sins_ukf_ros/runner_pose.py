"""The estimator runner's initial pose: :class:`PoseInput` is the part of
:class:`~sins_ukf_ros.runner.EstimatorRunner` that takes a pose to start from (``set_pose``, the
node's service and topic) and starts the filter there at the next IMU message (a base class for
the one job, as :class:`~sins_ukf_ros.runner_aiding.AidingInputs`; the attributes are the runner's).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sins_ukf_core import quaternion as quat
from sins_ukf_core.constants import DEG
from sins_ukf_core.estimator import StepResult
from sins_ukf_core.validation import checked_pose_variances

from . import conversions as cv


@dataclass
class PendingPose:
    """An initial pose for the next initialisation: ENU position (m) and ``q_nb`` (scalar first),
    with optional position and attitude stds (None: from the config)."""

    p_n: np.ndarray
    q_nb: np.ndarray
    position_std_m: np.ndarray | None = None
    attitude_std_rad: np.ndarray | None = None


MAX_POSE_OFFSET_M = 1e8
"""Largest ``set_pose`` position component (ENU, m): far beyond anything Earth-bound (the Earth's
radius is 6.4e6 m), small enough that the ECEF state stays finite."""


class PoseInput:
    """The initial pose of :class:`~sins_ukf_ros.runner.EstimatorRunner` (the module docstring)."""

    def set_pose(self, p_n: Sequence[float], q_nb: Sequence[float],
                 covariance: Sequence[float] | None = None) -> str:
        """Re-initialise at the next message at ENU position ``p_n`` (m, world frame) with attitude
        ``q_nb`` (scalar first); ``covariance`` a REP 103 6x6 (36 values; zeros or None: the
        configured initial stds). The velocity restarts from ``initial_velocity_enu_m_s``.
        Raises ``ValueError`` for a non-finite or degenerate pose, a position beyond
        :data:`MAX_POSE_OFFSET_M` or variances beyond the initial stds the parameters allow.
        Returns a description."""
        p = np.asarray(p_n, dtype=float).reshape(3)
        q = np.asarray(q_nb, dtype=float).reshape(4)
        norm = math.hypot(*q.tolist())  # np.linalg.norm overflows to inf for components above 1.3e154
        if not (np.isfinite(p).all() and np.isfinite(q).all() and math.isfinite(norm) and norm > 1e-6):
            raise ValueError("set_pose: position and orientation must be finite and the quaternion non-zero")
        if np.abs(p).max() > MAX_POSE_OFFSET_M:
            # regression (fuzz): a position of 1.3e308 m overflowed the ECEF state
            raise ValueError(f"set_pose: position beyond {MAX_POSE_OFFSET_M:g} m of the origin")
        pose = PendingPose(p, q / norm)
        if covariance is not None:
            # no more than the initial stds the parameters may state (or clamped to them)
            diag = checked_pose_variances(np.diag(np.asarray(covariance, dtype=float).reshape(6, 6)),
                                          self.config.covariance_policy)
            if np.any(diag[:3] > 0):
                default_var = self.config.initial_position_std_m**2
                pose.position_std_m = np.sqrt(np.where(diag[:3] > 0, diag[:3], default_var))
            if np.any(diag[3:] > 0):
                # Rotation about the world axes; the core takes body axes: the same stds for a
                # diagonal, isotropic enough for an initial guess.
                default = np.asarray(self.config.initial_attitude_std_deg) * DEG
                pose.attitude_std_rad = np.where(diag[3:] > 0, np.sqrt(diag[3:]), default)
        self.pending_pose = pose
        applied = self._reset_estimator()
        rpy = np.degrees(quat.to_rpy(pose.q_nb))
        return (f"pose set: position {np.round(p, 3).tolist()} m, roll/pitch/yaw "
                f"{np.round(rpy, 2).tolist()} deg; the filter re-initialises at the next IMU "
                f"message{applied}")

    def _initialise_from_pose(self, t: float, reading: cv.ImuReading) -> StepResult:
        accel, gyro = np.asarray(reading.accel_b, float), np.asarray(reading.gyro_b, float)
        if not (math.isfinite(t) and np.isfinite(accel).all() and np.isfinite(gyro).all()):
            return self.estimator.step(t, accel, gyro)  # counted as non_finite by the core
        e = self.estimator
        accel, gyro = e.base_link_axes(accel, gyro)
        pose = self.pending_pose
        assert pose is not None
        v_n = np.asarray(self.config.initial_velocity_enu_m_s, dtype=float)
        e.initialize_at_pose(t, pose.p_n, pose.q_nb, v_n, accel, gyro, pose.position_std_m,
                             pose.attitude_std_rad)
        self.pending_pose = None
        return StepResult("initialised")
