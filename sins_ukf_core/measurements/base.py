"""What every aiding measurement is: an :class:`Observation` at its own stamp, and the navigation
quantities its prediction reads off a sigma point.

An observation says what was measured (``y`` ``(..., p)``, its noise ``r`` ``(..., p, p)``), when
(``t``, s, the IMU's clock) and how the state predicts it (``predict(nav, rows)``: the
:class:`~sins_ukf_core.mechanization.StrapdownModel` and sigma points ``(..., k, n_x)`` in,
predictions ``(..., k, p)`` out). The filter (:meth:`SigmaPointFilter.innovate`) does the rest, so
a measurement model is a few lines: what it measures, in which frame, with which lever arm. The
state's point is the IMU's (its axes are base_link's after the mounting rotation): a lever arm is
from the IMU to the sensor, in body axes, m.

A prediction that is an angle returns its difference from the measurement, wrapped, and the
observation's ``y`` is then zero: the points' mean of a wrapped difference is right across
+-180 deg, the mean of the angles themselves is not.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import earth
from .. import quaternion as quat
from ..calibration import state_of
from ..mechanization import StrapdownModel
from . import points
from .points import cross

Predict = Callable[[StrapdownModel, np.ndarray], np.ndarray]


class Role(enum.Flag):
    """What an observation is to the estimator beyond an update, declared by the model that builds
    it, so that the estimator and its start-up (:mod:`sins_ukf_core.startup`) act on what an
    observation does, never on its sensor's name."""

    NONE = 0
    ABSOLUTE = enum.auto()
    """An absolute aiding of the motion (a position or a velocity): it turns
    ``gravity_continuous_mode: auto`` off (:mod:`.schedule`)."""
    FIX = enum.auto()
    """A position fix (:func:`.gnss.fix_of` reads it): it may set the datum and the start position
    (``datum``, ``init_position``: ``first_fix``)."""
    COURSE = enum.auto()
    """A velocity over ground (ENU) whose course may align the heading once (``heading_from_course``)."""
    YAW = enum.auto()
    """A yaw measurement that may align the heading once (``heading_align_first``)."""
    UNMONITORED = enum.auto()
    """Not watched by the health monitor (:mod:`sins_ukf_core.health`): a constraint of the readings'
    own (their detector or the vehicle model decides when it holds) or an odometer (slips and spins
    are its outliers; they say nothing of the inertial solution)."""
    ODOMETER = enum.auto()
    """The vehicle's own body velocity (wheel odometry): without a GNSS velocity, a restart by the
    health monitor takes its forward speed."""


@dataclass(frozen=True)
class Observation:
    """One aiding measurement (the module docstring): ``sensor`` names what it measures (and with
    ``source``, :attr:`key`, its counters and gate), ``t`` its stamp (s), ``y`` ``(..., p)``,
    ``r`` ``(..., p, p)``, ``predict`` its model;
    ``where`` (the batch's shape, bool) the filters of a batch it is for (None: all of them; a
    stationarity detector decides per filter); ``refusal`` why its builder already knows it cannot
    be used (``out_of_range``: a fix outside the Earth's ranges, :mod:`sins_ukf_core.validation`),
    which :meth:`Estimator.fuse` counts, or None; ``predict_at`` (None: ``predict`` as it is) gives
    the model to use at the estimate ``(nav, x, P)`` of the update, for a model whose valid
    linearisation depends on what the state knows (a body velocity at rest:
    :mod:`.velocity`); ``consider_at`` (None: none) the error components, ``(..., m)`` bool, that the
    update at ``(nav, x, P)`` must not move (:meth:`SigmaPointFilter.correct`); ``projection_at``
    (None: none) the map ``(..., m, m)`` the update's gain is projected by, for error directions
    rather than components it must not move (gravity and the vertical: :mod:`.gravity`)."""

    sensor: str
    t: float
    y: np.ndarray
    r: np.ndarray
    predict: Predict
    where: np.ndarray | None = None
    refusal: str | None = None
    predict_at: Callable[[StrapdownModel, np.ndarray, np.ndarray], Predict] | None = None
    consider_at: Callable[[StrapdownModel, np.ndarray, np.ndarray], np.ndarray | None] | None = None
    projection_at: Callable[[StrapdownModel, np.ndarray, np.ndarray], np.ndarray] | None = None
    noise_at: Callable[[StrapdownModel, np.ndarray, np.ndarray], np.ndarray] | None = None
    """The covariance ``(..., p, p)`` to add to ``r`` at the estimate ``(nav, x, P)`` of the update
    (None: none): noise of a regressor the model takes from outside the state, whose size depends
    on the estimate (the gyro's in a GNSS velocity's ``w x l``: :mod:`.gnss`)."""
    source: str = ""
    """The source it came from where a sensor has several (a second odometer): empty for the
    sensor's one (or first) source."""
    role: Role = Role.NONE
    """What it is beyond an update (:class:`Role`; its model declares it)."""
    gating: str = "gating_probability"
    """The configuration's gating probability its updates take (:mod:`sins_ukf_core.gate`): the
    name of an :class:`~sins_ukf_core.config.EstimatorConfig` row (``gating_probability``,
    ``wheel_gating_probability``, ``constraint_gating_probability``,
    ``zero_motion_gating_probability``: a zero-motion update's refusal is withheld, never forced in);
    its model declares it."""
    gating_probability: float | None = None
    """Its source's own gating probability, which replaces :attr:`gating`'s (an input instance's
    ``<name>.gating_probability``); None: :attr:`gating`'s."""
    std_bounds: tuple[float, float | None] = (0.0, None)
    """The stds (its units) its covariance may state, ``(floor, ceiling)``, the range the configuration
    allows the std its model takes by default (:func:`sins_ukf_core.validation.check_covariance`);
    ``(0, None)``: its structure checked only (a caller's own model)."""

    @property
    def key(self) -> str:
        """What its counters, gate state, innovations and clock are kept under: ``sensor`` for its
        sensor's first source, ``sensor:source`` for another (each source gated and counted on its
        own); what it measures, and so its model's policy, is ``sensor``'s."""
        return f"{self.sensor}:{self.source}" if self.source else self.sensor

    @property
    def size(self) -> int:
        y = self.y  # an array's own shape (np.shape's wrapper: 0.27 against 0.07 us, twice an update)
        return y.shape[-1] if type(y) is np.ndarray else int(np.shape(y)[-1])


def position_e(nav: StrapdownModel, rows: np.ndarray) -> np.ndarray:
    """``(..., 3)`` ECEF position of the IMU point, m."""
    return rows[..., nav.layout.state.r_e]


def velocity_e(nav: StrapdownModel, rows: np.ndarray) -> np.ndarray:
    """``(..., 3)`` velocity relative to the Earth, ECEF axes, m/s."""
    return rows[..., nav.layout.state.v_e]


def attitude_eb(nav: StrapdownModel, rows: np.ndarray) -> np.ndarray:
    """``(..., 4)`` attitude, body to ECEF (the sigma points' quaternions are unit: retract makes them so)."""
    return rows[..., nav.layout.state.q_eb]


def rate_eb_b(nav: StrapdownModel, rows: np.ndarray) -> np.ndarray:
    """``(..., 3)`` angular rate of the body relative to the Earth, body axes, rad/s:
    ``w_ib_b - C_be omega_ie``, ``w_ib_b`` as the state holds it (:meth:`StrapdownModel.body_rates`)."""
    w_ib_b = nav.inertial_rate(rows)
    return w_ib_b - quat.rotate(quat.conjugate(attitude_eb(nav, rows)), earth.OMEGA_IE_E)


def lever_arm_velocity_b(nav: StrapdownModel, rows: np.ndarray, lever_arm_b_m: np.ndarray,
                         turn: np.ndarray | None = None) -> np.ndarray:
    """``(..., 3)`` velocity relative to the Earth of the point ``lever_arm_b_m`` from the IMU,
    body axes, m/s: ``C_be v_e + w_eb_b x l``; with a mounting ``turn`` (:func:`mounting_turn`),
    in base_link axes, the lever arm too: ``C(mu) C_be v_e + (C(mu) w_eb_b) x l``. Without a turn
    the arithmetic is :mod:`.points`' (compiled in a compiled update)."""
    if turn is None:
        function, arguments = velocity_b_form(nav, rows, lever_arm_b_m)
        return points.run(function, *arguments)
    q_eb, v_e = attitude_eb(nav, rows), velocity_e(nav, rows)
    v_b = (turn @ points.rotated_to_body(q_eb, v_e)[..., None])[..., 0]
    if not np.count_nonzero(lever_arm_b_m):
        return v_b
    w_eb_b = (turn @ rate_eb_b(nav, rows)[..., None])[..., 0]
    return v_b + cross(w_eb_b, lever_arm_b_m)


def velocity_b_form(nav: StrapdownModel, rows: np.ndarray, lever_arm_b_m: np.ndarray,
                    frozen: np.ndarray | None = None) -> tuple[Callable, tuple]:
    """:func:`lever_arm_velocity_b` without a mounting turn as one :mod:`.points` function and its
    arguments (``C_be v_e``, or with a lever arm ``C_be v_e + w_eb_b x l``): what it evaluates, and
    what a velocity model's ``sigma_point_form`` hands a compiled update's fused kernel; the
    attitude the centre's where ``frozen`` (:func:`at_centre`; the rate ``w_ib_b`` is no function of
    it)."""
    q_eb, v_e = at_centre(attitude_eb(nav, rows), frozen), velocity_e(nav, rows)
    if not np.count_nonzero(lever_arm_b_m):
        return points.body_velocity, (q_eb, v_e)
    return points.lever_arm_velocity, (q_eb, v_e, nav.inertial_rate(rows), earth.OMEGA_IE_E, lever_arm_b_m)


def mounting_turn(nav: StrapdownModel, rows: np.ndarray, state: str | None) -> np.ndarray | None:
    """``C(mu)`` ``(..., k, 3, 3)``, body axes to base_link's, of the mounting misalignment state
    ``state`` of each point where the layout has it (:mod:`sins_ukf_core.calibration`), else None."""
    mu = state_of(nav, rows, state)
    return None if mu is None else quat.to_dcm(quat.exp(mu))


def to_body(turn: np.ndarray | None, vector: np.ndarray) -> np.ndarray:
    """A base_link-axes vector ``(..., 3)`` in body axes, ``C(mu)^T v`` (itself without a turn)."""
    return vector if turn is None else (np.swapaxes(turn, -1, -2) @ vector[..., None])[..., 0]


def at_centre(values: np.ndarray, frozen: np.ndarray | None) -> np.ndarray:
    """``values`` over the sigma points ``(..., k, m)`` with every point's taken from the centre (the
    first point) where ``frozen`` (the batch's shape; None: nowhere): a state the motion cannot
    observe there moves nothing, and the points would read it from the estimate's noise. For one
    filter frozen, the centre's row ``(..., 1, m)`` alone: every use broadcasts it over the points."""
    if frozen is None:
        return values
    # one filter (a Python bool: np.ndim's wrapper, 1.8 us, timeit, load 11): the centre's row
    # ``(..., 1, m)``, which broadcasts over the points as theirs (np.where: 3 us)
    if type(frozen) is bool or np.ndim(frozen) == 0:
        return values[..., :1, :] if frozen else values
    return np.where(np.reshape(frozen, np.shape(frozen) + (1, 1)), values[..., :1, :], values)


def covariance_with_floor(cov: np.ndarray, scale: float, std_floor: float) -> np.ndarray:
    """A sensor's declared covariance ``(..., p, p)`` times ``scale``, its diagonal raised to at
    least ``std_floor``^2 (receivers misstate theirs by 10x either way: the two knobs say by how
    much to trust it). Raising a diagonal entry keeps the matrix positive definite. A negative or NaN
    variance is not raised (a floor must not make a garbled covariance look valid), nor is anything
    that is not a matrix: both are returned for :mod:`sins_ukf_core.validation` to refuse
    (``bad_covariance``)."""
    cov = np.array(cov, dtype=float) * scale
    if cov.ndim < 2:
        return cov
    diagonal = np.diagonal(cov, 0, -2, -1)
    raise_by = np.where(diagonal >= 0.0, np.maximum(std_floor**2 - diagonal, 0.0), 0.0)
    if np.count_nonzero(raise_by):
        cov += raise_by[..., None] * np.eye(cov.shape[-1])
    return cov


def wrap_angle(angle_rad: np.ndarray) -> np.ndarray:
    """Angles in ``[-pi, pi)``, rad."""
    return (angle_rad + np.pi) % (2.0 * np.pi) - np.pi


def per_axis(variance: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """A variance per filter ``(...)`` or per filter and axis ``(..., p)`` as ``shape`` ``(..., p)``."""
    variance = np.asarray(variance, float)
    if variance.ndim == len(shape) - 1:
        variance = variance[..., None]
    return np.broadcast_to(variance, shape)
