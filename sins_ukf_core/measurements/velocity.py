"""Body velocity: wheel odometry's forward speed or full body-velocity vector, and the
non-holonomic constraint of a ground vehicle, which is the same measurement of zeros.

Predicted at the odometer's point, ``lever_arm_b_m`` from the IMU in body axes:
``v_b = C_be v_e + w_eb_b x l`` (m/s, body axes, relative to the Earth); ``axes`` picks the
components measured (0 forward, 1 left, 2 up: FLU).

- wheel speed: axis 0 (the speed along the vehicle's x axis, signed: negative reversing);
- full vector (an odometry twist): the axes whose variance the source states (a component with
  a huge variance is unmeasured: leave it out rather than feed a number that means nothing);
- non-holonomic constraint: a wheel that neither slips sideways nor leaves the ground moves along
  its own x axis, so at the rear axle ``v_b`` y and z are zero, with a std for the slips, bumps
  and a mounting that is not quite square.

At rest the attitude is not observed. A rotation ``dtheta`` of the body moves the measured
components by ``v_b x dtheta``: nothing when the body is at rest. The sigma points take that
dependence at the estimate, whose velocity at rest is noise, and the update read the heading from
it: standing still with wheel speed and 1.5 m fixes, the heading std fell from 5 deg to 1.1-1.7 deg
in 10 s (seeds 1-5; 7 deg without the wheel, where only the gyro bias grows it) while the heading
error grew to 4-13 deg, so that later fixes and wheel readings were refused and forced in. So where
the velocity estimate is within its 3-sigma region about zero (:func:`attitude_observable`), every
sigma point's velocity is rotated into body axes with the estimate's attitude (``predict_at``):
the prediction's Jacobian in the attitude is zero, as it is at rest.

Moving, the measured components depend on the attitude through the *other* components of ``v_b``
(the forward speed on the heading through the lateral velocity). For a car without sideslip those
are zero and their estimate is the estimate's own error: the linearised update read the heading
from it, at the start of motion (seed 3: one wheel update at 1 m/s, just after a fix had moved the
velocity, took the heading std from 6.45 to 3.90 deg and moved the heading 7.4 deg; by 20 s 1.24
deg with the error at -13 deg). So where the other components' estimate is within 3 sigma of zero
(their covariance from the velocity's and the attitude's, :func:`attitude_considered`), the
attitude is a consider state of the update (``consider_at``): its gain is zero, its uncertainty
stays in the innovation's covariance, and the covariance update is the one for any gain. Where they
are known (a heading error at speed shows as a lateral velocity beyond its 3 sigma) the attitude
is updated as before. The constraint's zeros observe the heading through the forward speed, known
whenever it is applied (only while moving), and are not considered: measured, considering them
where the forward speed is within 3 sigma of zero took the NHC drive's seed 3 from 96.5 to 79.6 %
of epochs inside 3 sigma.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial

import numpy as np

from .. import earth
from .. import quaternion as quat
from ..calibration import state_of
from ..chi2 import chi2_quantile
from ..mechanization import StrapdownModel
from ..validation import WHEEL_SPEED_MAX_M_S, speed_refusal, std_range, variance_of_std
from . import points
from .base import (
    Observation,
    Predict,
    Role,
    at_centre,
    cross,
    lever_arm_velocity_b,
    mounting_turn,
    rate_eb_b,
    velocity_b_form,
)

_OBSERVABLE_PROBABILITY = 0.9973
"""The velocity counts as known to differ from zero outside its 3-sigma region about zero."""
_OBSERVABLE_LIMIT = chi2_quantile(_OBSERVABLE_PROBABILITY, 3)
_CONSIDER_LIMITS = {size: chi2_quantile(_OBSERVABLE_PROBABILITY, size) for size in (1, 2)}


@dataclass(frozen=True)
class BodyVelocity:
    """Velocity components at ``lever_arm_b_m`` (from the IMU, body axes, m), body axes; ``role``
    its observations' (:class:`~.base.Role`: an odometer's measure the motion, a constraint's do not)."""

    lever_arm_b_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    sensor: str = "wheel_velocity"
    mounting_state: str | None = None
    """The mounting misalignment state (:mod:`sins_ukf_core.calibration`; None: none): the
    components are then base_link's, the body velocity turned by it, and ``lever_arm_b_m`` in
    base_link axes."""
    role: Role = Role.ABSOLUTE
    gating: str = "gating_probability"
    """Its observations' gating probability (``Observation.gating``)."""
    std_bounds: tuple[float, float | None] = (0.0, None)
    """The stds its observations may state (``Observation.std_bounds``)."""
    speed_limit_m_s: float | None = None
    """The largest component its observations may read, m/s (None: none); past it ``out_of_range``."""

    def observation(self, t: float, v_b_m_s: np.ndarray, covariance: np.ndarray,
                    axes: tuple[int, ...] = (0, 1, 2), scale_state: str | None = None,
                    offset_state: str | None = None) -> Observation:
        """Components ``axes`` of the body velocity: ``v_b_m_s`` ``(..., len(axes))`` m/s with
        covariance ``(..., len(axes), len(axes))`` (m/s)^2; ``scale_state`` and ``offset_state`` the
        source's odometer scale-factor and time-offset states (:mod:`sins_ukf_core.calibration`),
        None for none."""
        v = np.asarray(v_b_m_s, float)
        if v.shape[-1:] != (len(axes),):
            raise ValueError(f"wheel velocity: components {v.shape[-1:] or 'none'} for axes {tuple(axes)}")
        states = {"scale_state": scale_state, "offset_state": offset_state}
        # the components as Python floats (numpy's reduction: 2-3 us of a wheel message's 30)
        limit = self.speed_limit_m_s
        refusal = None if limit is None else speed_refusal(v.ravel().tolist(), limit)
        return Observation(self.sensor, float(t), v, np.asarray(covariance, float),
                           partial(self.predict, axes=list(axes), **states),
                           predict_at=partial(self.predict_at, axes=list(axes), **states),
                           consider_at=partial(attitude_considered, axes=list(axes)), role=self.role,
                           gating=self.gating, std_bounds=self.std_bounds,
                           refusal=refusal)

    def forward_speed(self, t: float, speed_m_s: np.ndarray, std_m_s: float,
                      scale_state: str | None = None, offset_state: str | None = None) -> Observation:
        """A wheel speed (m/s, along body x; ``(...)`` for a batch) with its std (negative: refused)."""
        if type(speed_m_s) is float and type(std_m_s) is float:  # one filter's: its arrays made directly
            speed = np.array([speed_m_s])
            variance = np.array([[variance_of_std(std_m_s)]])
        else:
            speed = np.asarray(speed_m_s, float)[..., None]
            # inf, not OverflowError, for an absurd std: refused
            variance = np.full(speed.shape + (1,), variance_of_std(std_m_s))
        return self.observation(t, speed, variance, axes=(0,),
                                scale_state=scale_state, offset_state=offset_state)

    def predict(self, nav: StrapdownModel, rows: np.ndarray, axes: list[int],
                frozen: np.ndarray | None = None, scale_state: str | None = None,
                offset_state: str | None = None) -> np.ndarray:
        """``(..., k, len(axes))`` the point's body velocity components, m/s (base_link's where the
        layout has the mounting state), ``tau`` later where it has the time-offset state
        ``offset_state`` (:func:`later`), times ``1 + s`` where it has the scale-factor state
        ``scale_state``; where ``frozen`` (the batch's shape, or None: nowhere) every sigma point
        takes the centre's (the first point's) attitude (the module docstring), scale factor,
        offset and mounting: at rest they move no speed either, and the sigma points read them
        from the estimate's velocity noise (measured: 9.5 s still, speeds at 20 Hz, moved the
        scale's estimate from 0 to -2.7 %, its std from 5 % to 4.8 %)."""
        form = self._form(nav, rows, axes, frozen, scale_state, offset_state, copied=True)
        if form is not None:
            function, arrays, components = form
            return points.run(function, *arrays)[..., components]
        rows = self._frozen(nav, rows, frozen, (scale_state, offset_state))
        turn = mounting_turn(nav, rows, self.mounting_state)
        v_b = lever_arm_velocity_b(nav, rows, self.lever_arm_b_m, turn)
        tau = state_of(nav, rows, offset_state)
        if tau is not None:
            v_b = v_b + tau * later(nav, rows, turn)
        v_b = v_b[..., axes]
        scale = state_of(nav, rows, scale_state)
        return v_b if scale is None else v_b * (1.0 + scale)

    def sigma_point_form(self, nav: StrapdownModel, rows: np.ndarray, axes: list[int],
                         frozen: np.ndarray | None = None, scale_state: str | None = None,
                         offset_state: str | None = None) -> tuple | None:
        """:meth:`predict` (the same arguments) where it is one function of :mod:`.points` on the
        sigma points and the components ``axes`` of its result: ``(function, its arguments, axes as
        an int64 array)``, which a compiled update's fused kernel (:mod:`sins_ukf_core.compiled.update`)
        runs with the moments in one call. That is where the layout has none of the calibration
        states :meth:`predict` reads (mounting, time offset, scale factor), frozen points or not; at
        rest the attitude is the one state held, and one filter's is the centre's row ``(1, 4)``
        (:func:`~.base.at_centre`), which the compiled function's elementwise arithmetic broadcasts
        over the points: the same numbers as on the points' copy with the centre's attitude that
        :meth:`predict` evaluates (test/test_compiled_models.py, bit for bit), without the copy (2 of
        a wheel update's 54 us at rest); elsewhere None, and :meth:`predict` does the rest itself."""
        return self._form(nav, rows, axes, frozen, scale_state, offset_state, copied=False)

    def _form(self, nav: StrapdownModel, rows: np.ndarray, axes: list[int], frozen: np.ndarray | None,
              scale_state: str | None, offset_state: str | None, copied: bool) -> tuple | None:
        """:meth:`sigma_point_form`, the attitude held at rest on the points' copy where ``copied``
        (:meth:`predict`'s: numpy's ``@`` of a broadcast stack of rotations rounds otherwise than of
        their copies, and the reference stays as it was), as the centre's row otherwise. The one
        composition of the model's arithmetic for both."""
        layout = nav.layout
        for name in (self.mounting_state, offset_state, scale_state):  # a loop: any() of a generator, 1 us
            if name is not None and name in layout:
                return None
        if copied:  # at rest: the attitude, the one state held
            rows, frozen = self._frozen(nav, rows, frozen, ()), None
        return (*velocity_b_form(nav, rows, self.lever_arm_b_m, frozen), _indices(axes))

    def _frozen(self, nav: StrapdownModel, rows: np.ndarray, frozen: np.ndarray | None,
                states: tuple[str | None, ...]) -> np.ndarray:
        """``rows`` (the sigma points ``(..., k, n_x)``) where ``frozen`` (:meth:`predict`) with every
        point's attitude, and the mounting's and ``states``' where the layout has them, the centre's:
        a copy (the points are the update's), ``rows`` themselves where nothing is frozen."""
        if frozen is None:
            return rows
        layout = nav.layout
        frozen_blocks = [layout.state.q_eb]
        for name in (*states, self.mounting_state):
            if name is not None and name in layout:
                frozen_blocks.append(layout.state[name])
        rows = rows.copy()
        for block in frozen_blocks:
            rows[..., block] = at_centre(rows[..., block], frozen)
        return rows

    def predict_at(self, nav: StrapdownModel, x: np.ndarray, p: np.ndarray, axes: list[int],
                   scale_state: str | None = None, offset_state: str | None = None) -> Predict:
        """The prediction at the estimate ``x`` with covariance ``p``: the attitude frozen where
        :func:`attitude_observable` says the velocity cannot observe it."""
        return partial(self.predict, axes=axes, frozen=at_rest(nav, x, p), scale_state=scale_state,
                       offset_state=offset_state)


def later(nav: StrapdownModel, rows: np.ndarray, turn: np.ndarray | None) -> np.ndarray:
    """``(..., k, 3)`` the rate of change of the body velocity ``v_b = C_be v_e`` at the IMU, m/s^2,
    body axes (base_link's with a mounting ``turn``): ``d v_b / dt = f_b + C_be (g + a_cor) -
    w_eb_b x v_b``, so that a reading ``tau`` late holds ``v_b + tau dv_b/dt`` to first order (the
    lever arm's own change, ``dw x l``, left out). Gravity is the centre's (the points lie metres
    apart, where it differs by 1e-6 of itself)."""
    s = nav.layout.state
    q_be = quat.conjugate(rows[..., s.q_eb])
    f_b, _ = nav.body_rates(rows)
    v_e = rows[..., s.v_e]
    g_e = earth.gravity_ecef(rows[..., :1, s.r_e])
    v_b = quat.rotate(q_be, v_e)
    rate_b = f_b + quat.rotate(q_be, g_e + earth.coriolis_ecef(v_e)) - cross(rate_eb_b(nav, rows), v_b)
    return rate_b if turn is None else (turn @ rate_b[..., None])[..., 0]


def attitude_observable(nav: StrapdownModel, x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``(...)`` bool, the batch's shape: whether the velocity is known to differ from zero,
    ``v_e^T P_vv^-1 v_e`` (the estimate, m/s, against its own covariance) above the chi-square
    3-sigma limit of 3 degrees of freedom. Where it is not, the body may be at rest, where a
    rotation moves no velocity component: the attitude's effect through the estimate is noise."""
    v_e = x[..., nav.layout.state.v_e]
    dv = nav.layout.error.v_e
    d2 = points.run(points.velocity_distance, v_e, p[..., dv, dv])
    # one filter's compiled distance is a Python float: a Python bool (np.greater and the negation
    # after it cost 1.5 us an update on a 0-d array); numpy's distances compare as np.greater does
    return d2 > _OBSERVABLE_LIMIT


def at_rest(nav: StrapdownModel, x: np.ndarray, p: np.ndarray) -> np.ndarray | None:
    """Where the body may be at rest (not :func:`attitude_observable`): the batch's mask, None
    where nowhere (the models then hold nothing at the centre)."""
    observable = attitude_observable(nav, x, p)
    if type(observable) is bool:  # one filter, compiled: Python's negation of its bool
        return None if observable else True
    rest = ~observable
    if np.ndim(rest) == 0:  # one filter: its bool decides, without np.count_nonzero (0.9 -> 0.3 us)
        return rest if rest else None
    return rest if np.count_nonzero(rest) else None


def attitude_considered(nav: StrapdownModel, x: np.ndarray, p: np.ndarray,
                        axes: list[int]) -> np.ndarray | None:
    """``(..., m)`` bool, the error components the update of body-velocity components ``axes`` must
    not move (None: none): the attitude's, where the other components of ``v_b = C_be v_e`` (the
    estimate, m/s) are within the chi-square 3-sigma region about zero of their covariance, from
    the velocity's and the attitude's (``dv_b = C_be dv_e + v_b x dtheta_b``; the lever arm's
    rotation term left out). None for a full vector (no other component) and for the constraint
    (the lateral and vertical axes without the forward one): it is applied only while moving
    (:mod:`.schedule`), where its zeros observe the heading through the forward speed."""
    others = _others(axes)
    if others is None:
        return None
    p_v_theta = nav.error_covariance(x, p, size=9)[..., 3:9, 3:9]
    s = nav.layout.state
    d2 = points.run(points.considered_distance, x[..., s.q_eb], x[..., s.v_e], p_v_theta, others)
    limit = _CONSIDER_LIMITS[len(others)]
    # "not above the limit", so that no distance (NaN: the compiled solve of a covariance that is
    # not positive definite) considers the attitude: the safe side, as a distance inside the limit
    if type(d2) is float:  # one filter's compiled d2: compared in Python (np.less_equal, count_nonzero: 1 us)
        return None if d2 > limit else _attitude_mask(nav, p.shape[-1]).copy()
    weak = ~np.greater(d2, limit)
    if not np.count_nonzero(weak):
        return None
    mask = np.zeros(np.shape(weak) + (p.shape[-1],), dtype=bool)
    mask[..., nav.layout.error.q_eb] = np.asarray(weak)[..., None]
    return mask


_OTHERS: dict[tuple[int, ...], np.ndarray | None] = {}


def _others(axes: list[int]) -> np.ndarray | None:
    """The body-velocity components not in ``axes`` (:func:`_indices`' array), None where there are
    none or the forward one is among them (:func:`attitude_considered`), found once per ``axes``."""
    key = tuple(axes)
    if key not in _OTHERS:
        others = [axis for axis in range(3) if axis not in axes]
        _OTHERS[key] = None if not others or 0 in others else _indices(others)
    return _OTHERS[key]


_ATTITUDE_MASKS: dict[tuple[int, int, int], np.ndarray] = {}


def _attitude_mask(nav: StrapdownModel, m: int) -> np.ndarray:
    """One filter's ``(m,)`` mask of the attitude's error components in ``nav``'s layout, made once
    (read only: a caller takes a copy)."""
    attitude = nav.layout.error.q_eb
    key = attitude.start, attitude.stop, m
    mask = _ATTITUDE_MASKS.get(key)
    if mask is None:
        mask = np.zeros(m, dtype=bool)
        mask[attitude] = True
        mask.flags.writeable = False
        _ATTITUDE_MASKS[key] = mask
    return mask


_INDICES: dict[tuple[int, ...], np.ndarray] = {}


def _indices(components: list[int]) -> np.ndarray:
    """``components`` as the int64 array the compiled distance takes, made once per set and never
    written (writable: numba types a read-only array apart, and its kernel was compiled for these)."""
    key = tuple(components)
    found = _INDICES.get(key)
    if found is None:
        found = _INDICES[key] = np.array(components, dtype=np.int64)
    return found


def odometer(lever_arm_b_m: np.ndarray, mounting_state: str | None = None) -> BodyVelocity:
    """Wheel odometry's model at ``lever_arm_b_m`` (from the IMU, body axes, m): an absolute aiding
    and the vehicle's own velocity (a health restart may take its speed), not health-monitored
    (slips and spins are its outliers), on ``wheel_gating_probability``, its stds within
    ``wheel_default_std_m_s``'s range (1e-4 to 1e3 m/s), no component past
    :data:`~sins_ukf_core.validation.WHEEL_SPEED_MAX_M_S`."""
    return BodyVelocity(lever_arm_b_m, mounting_state=mounting_state,
                        role=Role.ABSOLUTE | Role.ODOMETER | Role.UNMONITORED,
                        gating="wheel_gating_probability", std_bounds=std_range("wheel_default_std_m_s"),
                        speed_limit_m_s=WHEEL_SPEED_MAX_M_S)


def vehicle_constraint(lever_arm_b_m: np.ndarray, mounting_state: str | None = None) -> BodyVelocity:
    """The non-holonomic constraint's model at ``lever_arm_b_m`` (:func:`non_holonomic`): no aiding
    of the motion, not health-monitored (the vehicle model decides when it holds), on
    ``constraint_gating_probability``, its stds within ``nhc_std_m_s``'s range."""
    return BodyVelocity(lever_arm_b_m, sensor="non_holonomic", mounting_state=mounting_state,
                        role=Role.UNMONITORED, gating="constraint_gating_probability",
                        std_bounds=std_range("nhc_std_m_s"))


def non_holonomic(constraint: BodyVelocity, t: float, lateral_std_m_s: float, vertical_std_m_s: float,
                  batch_shape: tuple[int, ...] = ()) -> Observation:
    """The ground vehicle's constraint at ``t``: zero lateral and vertical velocity at the point of
    ``constraint`` (the rear axle's centre), with these stds (m/s)."""
    r = np.diag([lateral_std_m_s**2, vertical_std_m_s**2])
    # one filter's as it is: np.broadcast_to's read-only view cost 3.5 us here and a copy in each update
    return constraint.observation(t, np.zeros(batch_shape + (2,)),
                                  np.broadcast_to(r, batch_shape + (2, 2)) if batch_shape else r, axes=(1, 2))
