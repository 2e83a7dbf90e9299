"""``NavSolution``: what the filter knows at one time, in the frames its users want, each
quantity with its covariance, computed on first access.

Frames: ``e`` ECEF, ``b`` the body, ``n`` the ENU frame at the estimator's origin (fixed to the
Earth; REP 103/105 ``odom``-style world frame). The state and covariance are the model's output
(:meth:`StrapdownModel.output_state`, :meth:`StrapdownModel.output_covariance`): in the
multiplicative error coordinates whatever the filter's attitude treatment, with the specific
force and rate whatever the formulation (:func:`sins_ukf_core.state.output_layout` says where
each block sits).

Points: the state is the IMU's point (where its readings are), the solution base_link's origin.
With the IMU at ``l_b`` from that origin (base_link axes, ``imu_lever_arm_m``), the origin is at
``r_e - C_eb l_b`` moving at ``v_e - C_eb (w_eb_b x l_b)`` (:func:`lever_arm_offset_e`), and
the covariance is carried across by that map's Jacobian; attitude and rates are the same at
every point of a rigid body.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import earth
from . import quaternion as quat
from .linalg import symmetrize
from .mechanization import StrapdownModel
from .state import strapdown_layout


class _ComputedOnce:
    """A read-only attribute computed on first access and then kept in the instance.

    ``functools.cached_property`` without its per-access lock (Python 3.11 takes one on every
    first access, which costs more than several of these attributes' arithmetic).
    """

    def __init__(self, compute: Any) -> None:
        self.compute = compute
        self.__doc__ = compute.__doc__

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, instance: Any, owner: type | None = None) -> Any:
        if instance is None:
            return self
        value = instance.__dict__[self.name] = self.compute(instance)
        return value


_ERROR = strapdown_layout(16, "multiplicative").error
"""Where the odometry's blocks sit in the output covariance: every output layout leads with the
same ``[dr_e, dv_e, dtheta_b, df_b, dw_ib_b]``."""
_ODOMETRY_SIZE = _ERROR.w_ib_b.stop
"""The leading error components the odometry depends on."""
_POSE_P, _POSE_THETA, _TWIST_V, _TWIST_W = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
"""Rows of the odometry vector ``[p_n, theta_n, v_b, w_eb_b]`` (REP 103 order, pose then twist)."""
_ODOMETRY_JACOBIAN = np.zeros((12, _ODOMETRY_SIZE))
"""The constant part of ``NavSolution.cov_odometry``'s Jacobian: ``dw_eb_b`` has ``dw_ib_b``."""
_ODOMETRY_JACOBIAN[_TWIST_W, _ERROR.w_ib_b] = np.eye(3)


def lever_arm_offset_e(c_eb: np.ndarray, w_eb_b: np.ndarray,
                       lever_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where a point ``lever_b`` (body axes, m) from another of a rigid body is, and how fast it
    moves, relative to it: ``(C_eb l_b, C_eb (w_eb_b x l_b))``, ECEF axes, m and m/s.

    ``c_eb`` (B, 3, 3) the attitude, ``w_eb_b`` (B, 3) the body's rate relative to the Earth
    (rad/s): the IMU's point is base_link's origin plus these.
    """
    # lever_b is one arm (3,) for a batch of attitudes too (the node's batched outputs): broadcast it.
    lever = np.broadcast_to(lever_b, np.shape(w_eb_b))
    offset_b = np.stack((lever, np.cross(w_eb_b, lever)), axis=-1)
    offset_e = c_eb @ offset_b
    return offset_e[..., 0], offset_e[..., 1]


def _state_block(name: str, doc: str) -> _ComputedOnce:
    """A :class:`NavSolution` attribute that is the state's block ``name`` (a view of ``x``)."""
    def compute(solution: NavSolution) -> np.ndarray:
        return solution.x[..., solution._model.output_layout.state[name]]
    compute.__doc__ = doc
    return _ComputedOnce(compute)


class NavSolution:
    """The navigation solution at time ``t`` (s); shapes carry the optional batch shape ``B``.

    ``x`` ``(B, n_x)`` and ``p`` ``(B, m, m)`` are the filter's state and covariance under
    ``model``; ``origin_r_e`` (m), ``c_en`` and ``q_en`` anchor the ENU frame ``n`` (fixed to the
    Earth), ``e`` is ECEF, ``b`` the body. Covariances of attitude are of the small rotation error
    about the named frame's axes. ``imu_lever_arm_b`` (3,) is the IMU's point from base_link's
    origin, base_link axes, m (None: the same point): positions and velocities, and their
    covariances, are the origin's (the module docstring). Every quantity is computed on first
    access and kept: a caller pays for what it reads (the odometry needs a handful of them, at the
    IMU rate).
    """

    def __init__(self, t: float, x: np.ndarray, model: StrapdownModel, p: np.ndarray, origin_r_e: np.ndarray,
                 c_en: np.ndarray, q_en: np.ndarray, imu_lever_arm_b: np.ndarray | None = None) -> None:
        self.t = t
        self._x, self._model, self._p = x, model, p
        self._origin_r_e, self._c_en, self._q_en = origin_r_e, c_en, q_en
        self._lever_b = imu_lever_arm_b

    @_ComputedOnce
    def x(self) -> np.ndarray:
        """(B, n) the model's output state (``output_layout``; the filter's own state for the
        IMU-as-measurement filters), at the IMU's point."""
        return self._model.output_state(self._x)

    imu_r_e = _state_block("r_e", "(B, 3) position of the IMU's point, ECEF, m.")
    imu_v_e = _state_block("v_e", "(B, 3) velocity of the IMU's point, ECEF axes, m/s.")
    q_eb = _state_block("q_eb", "(B, 4) attitude, body to ECEF.")
    f_b = _state_block("f_b", "(B, 3) estimated specific force, body, m/s^2.")
    w_ib_b = _state_block("w_ib_b", "(B, 3) estimated angular rate relative to inertial space, body, rad/s.")

    @_ComputedOnce
    def _lever_offset_e(self) -> tuple[np.ndarray, np.ndarray]:
        return lever_arm_offset_e(self.c_eb, self.w_eb_b, self._lever_b)

    @_ComputedOnce
    def r_e(self) -> np.ndarray:
        """(B, 3) position of base_link's origin, ECEF, m."""
        return self.imu_r_e if self._lever_b is None else self.imu_r_e - self._lever_offset_e[0]

    @_ComputedOnce
    def v_e(self) -> np.ndarray:
        """(B, 3) velocity of base_link's origin relative to the Earth, ECEF axes, m/s."""
        return self.imu_v_e if self._lever_b is None else self.imu_v_e - self._lever_offset_e[1]

    @_ComputedOnce
    def sensor_errors(self) -> np.ndarray | None:
        """The sensor-error estimates in layout order: (B, 12) ``[s_a, s_g (fractions), b_a (m/s^2),
        b_g (rad/s)]``, (B, 6) ``[b_a, b_g]`` for 15 states; None for 16."""
        state = self._model.output_layout.state
        return self.x[..., state.sensor_errors] if "sensor_errors" in state else None

    @_ComputedOnce
    def lla(self) -> np.ndarray:
        """(B, 3) geodetic latitude (rad), longitude (rad), ellipsoidal height (m)."""
        return earth.ecef_to_geodetic(self.r_e)

    @_ComputedOnce
    def p_n(self) -> np.ndarray:
        """(B, 3) position in the ENU frame at the origin, m."""
        return (self.r_e - self._origin_r_e) @ self._c_en

    @_ComputedOnce
    def v_n(self) -> np.ndarray:
        """(B, 3) velocity in ENU axes, m/s."""
        return self.v_e @ self._c_en

    @_ComputedOnce
    def q_nb(self) -> np.ndarray:
        """(B, 4) attitude, body to ENU."""
        return quat.normalize(quat.multiply(quat.conjugate(self._q_en), self.q_eb))

    @_ComputedOnce
    def c_eb(self) -> np.ndarray:
        """(B, 3, 3) direction cosines, body to ECEF."""
        return quat.to_dcm(self.q_eb)

    @_ComputedOnce
    def v_b(self) -> np.ndarray:
        """(B, 3) velocity in body axes, m/s (nav_msgs/Odometry twist.linear)."""
        return self.v_e @ self.c_eb if self.v_e.ndim == 1 else (self.v_e[..., None, :] @ self.c_eb)[..., 0, :]

    @_ComputedOnce
    def earth_rate_b(self) -> np.ndarray:
        """(B, 3) Earth rate in body axes, rad/s."""
        return earth.OMEGA_IE_E @ self.c_eb

    @_ComputedOnce
    def w_eb_b(self) -> np.ndarray:
        """(B, 3) angular rate of the body relative to the Earth, body axes, rad/s (twist.angular)."""
        return self.w_ib_b - self.earth_rate_b

    @_ComputedOnce
    def covariance(self) -> np.ndarray:
        """(B, m, m) error covariance in ``[dr_e, dv_e, dtheta_b, df_b, dw_ib_b, ...]``, m = n_x - 1."""
        return self._at_base_link(self._model.output_covariance(self._x, self._p))

    def _at_base_link(self, cov: np.ndarray) -> np.ndarray:
        """A covariance of the IMU point's output errors (leading ``[dr_e, ..., dw_ib_b]`` at least)
        carried to base_link's origin.

        With ``C_true = C_eb (I + [dtheta_b x])`` and ``a = w_eb_b x l_b``: ``dr = dr_imu +
        C_eb [l_b x] dtheta_b``; ``dv = dv_imu + C_eb [a x] dtheta_b + C_eb [l_b x] dw_eb_b``, where
        ``dw_eb_b = dw_ib_b - [omega_ie_b x] dtheta_b``. Every other component is unchanged.
        """
        if self._lever_b is None:
            return cov
        c_l = self.c_eb @ quat.skew(self._lever_b)
        jac = np.array(np.broadcast_to(np.eye(_ODOMETRY_SIZE), c_l.shape[:-2] + (_ODOMETRY_SIZE,) * 2))
        jac[..., _ERROR.r_e, _ERROR.q_eb] = c_l
        jac[..., _ERROR.v_e, _ERROR.q_eb] = (self.c_eb @ quat.skew(np.cross(self.w_eb_b, self._lever_b))
                                             - c_l @ quat.skew(self.earth_rate_b))
        jac[..., _ERROR.v_e, _ERROR.w_ib_b] = c_l
        lead = slice(0, _ODOMETRY_SIZE)
        carried = cov.copy()
        carried[..., lead, :] = jac @ cov[..., lead, :]
        carried[..., :, lead] = carried[..., :, lead] @ np.swapaxes(jac, -1, -2)
        return symmetrize(carried)

    @_ComputedOnce
    def cov_r_e(self) -> np.ndarray:
        """(B, 3, 3) position covariance, ECEF axes, m^2."""
        r_e = self._model.output_layout.error.r_e
        return self.covariance[..., r_e, r_e]

    @_ComputedOnce
    def cov_v_e(self) -> np.ndarray:
        """(B, 3, 3) velocity covariance, ECEF axes, (m/s)^2."""
        v_e = self._model.output_layout.error.v_e
        return self.covariance[..., v_e, v_e]

    @_ComputedOnce
    def cov_theta_e(self) -> np.ndarray:
        """(B, 3, 3) rotation-error covariance about ECEF axes, rad^2."""
        theta = self._model.output_layout.error.q_eb
        return symmetrize(self.c_eb @ self.covariance[..., theta, theta] @ np.swapaxes(self.c_eb, -1, -2))

    @_ComputedOnce
    def cov_v_n(self) -> np.ndarray:
        """(B, 3, 3) velocity covariance, ENU axes, (m/s)^2."""
        return symmetrize(self._c_en.T @ self.cov_v_e @ self._c_en)

    @_ComputedOnce
    def cov_odometry(self) -> np.ndarray:
        """(B, 12, 12) joint covariance of ``[p_n, theta_n, v_b, w_eb_b]``: the odometry's pose (ENU)
        and twist (body), each in REP 103 order, with their cross terms; m, rad, m/s, rad/s."""
        # Linear in [dr_e, dv_e, dtheta_b, df_b, dw_ib_b]: dp_n = C_ne dr_e, dtheta_n = C_nb dtheta_b;
        # v_b = C_be v_e gives dv_b = C_be dv_e + [v_b x] dtheta_b; w_eb_b = w_ib_b - C_be omega_ie
        # gives dw_eb_b = dw_ib_b - [omega_ie_b x] dtheta_b.
        c_be = np.swapaxes(self.c_eb, -1, -2)
        jac = np.array(np.broadcast_to(_ODOMETRY_JACOBIAN, c_be.shape[:-2] + _ODOMETRY_JACOBIAN.shape))
        jac[..., _POSE_P, _ERROR.r_e] = self._c_en.T
        jac[..., _POSE_THETA, _ERROR.q_eb] = self._c_en.T @ self.c_eb
        jac[..., _TWIST_V, _ERROR.v_e] = c_be
        jac[..., _TWIST_V, _ERROR.q_eb] = quat.skew(self.v_b)
        jac[..., _TWIST_W, _ERROR.q_eb] = quat.skew(-self.earth_rate_b)
        cov = self._at_base_link(self._model.output_covariance(self._x, self._p, size=_ODOMETRY_SIZE))
        return symmetrize(jac @ cov @ np.swapaxes(jac, -1, -2))

    @_ComputedOnce
    def cov_pose_n(self) -> np.ndarray:
        """(B, 6, 6) ``[p_n, theta_n]`` covariance (REP 103 order x, y, z, rot X, Y, Z), ENU axes."""
        return self.cov_odometry[..., :_POSE_THETA.stop, :_POSE_THETA.stop]

    @_ComputedOnce
    def cov_twist_b(self) -> np.ndarray:
        """(B, 6, 6) ``[v_b, w_eb_b]`` covariance, body axes."""
        return self.cov_odometry[..., _TWIST_V.start:, _TWIST_V.start:]
