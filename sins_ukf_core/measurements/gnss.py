"""GNSS: the antenna's position (a geodetic fix) and its velocity (ENU).

Both are predicted at the antenna, ``lever_arm_b_m`` from the IMU in body axes, and compared in
the ENU frame at the fix, the frame of a NavSatFix's covariance (m^2, East-North-Up); the lever arm
is the configured one plus the lever-arm error state where it is estimated:

- position: ``C_ne(fix) (r_e + C_eb l - r_fix_e)``, measured as zero (the fix's own ECEF position
  is subtracted before anything else, so the ECEF coordinates' 6e6 m never meet the centimetres);
- velocity: ``C_ne(fix) (v_e + C_eb (w_eb_b x l))``, in m/s.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from .. import earth
from .. import quaternion as quat
from ..calibration import state_of
from ..mechanization import StrapdownModel
from ..validation import geodetic_refusal, std_range
from . import points
from .base import (
    Observation,
    Predict,
    Role,
    at_centre,
    attitude_eb,
    cross,
    mounting_turn,
    position_e,
    rate_eb_b,
    to_body,
    velocity_e,
)
from .velocity import at_rest

_ENU_AXES = np.array([0, 1, 2], dtype=np.int64)
"""A fix's components as a fused kernel takes them (:meth:`GnssPosition.sigma_point_form`): all
three, made once, never written."""

POSITION_STD_BOUNDS = std_range("gnss_default_std_m")
"""The stds a fix's covariance may state, m (1e-3 to 1e4: ``gnss_default_std_m``'s range)."""
VELOCITY_STD_BOUNDS = std_range("gnss_velocity_default_std_m_s")
"""The stds a GNSS velocity's covariance may state, m/s (1e-4 to 1e3)."""


@dataclass(frozen=True)
class GnssPosition:
    """Antenna position fixes; ``lever_arm_b_m`` from the IMU to the antenna, body axes, m, plus
    the lever-arm error state ``lever_arm_state`` where the layout has it (None: none;
    :mod:`sins_ukf_core.calibration`)."""

    lever_arm_b_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    sensor: str = "gnss_position"
    lever_arm_state: str | None = None
    mounting_state: str | None = None
    """The mounting misalignment state (None: none): the lever arm is then base_link's, turned into
    the body axes by it (:func:`~.base.to_body`)."""
    time_offset_state: str | None = None
    """The time offset state ``tau`` (None: none): the fix holds the antenna at ``t + tau``, to first
    order ``p + tau v`` (its velocity's). Where the velocity is not known to differ from zero
    (:func:`~.velocity.attitude_observable`) every sigma point takes the centre's ``tau``: at rest an
    offset moves nothing, and the points would read one from the velocity estimate's noise."""
    position_error_state: str | None = None
    """The GNSS position error state ``b`` (None: none), ENU at the fix, m: the fix is the antenna's
    position plus ``b`` (:mod:`sins_ukf_core.calibration`, a Gauss-Markov error)."""

    def observation(self, t: float, lat_rad: np.ndarray, lon_rad: np.ndarray, h_m: np.ndarray,
                    covariance_enu_m2: np.ndarray,
                    height_range_m: tuple[float, float] | list[float] | None = None) -> Observation:
        """A fix at ``t`` (s): geodetic latitude, longitude (rad), ellipsoidal height (m), each
        ``(...)`` for a batch, and its covariance ``(..., 3, 3)`` in ENU at the fix, m^2. One beyond
        the Earth's latitudes and longitudes, or outside ``height_range_m`` (m, None: any height),
        is marked ``out_of_range`` (:func:`~sins_ukf_core.validation.geodetic_refusal`)."""
        refusal = geodetic_refusal(lat_rad, lon_rad, h_m, height_range_m)
        fix_e = earth.geodetic_to_ecef(lat_rad, lon_rad, h_m)
        c_ne = np.swapaxes(earth.dcm_ecef_from_enu(lat_rad, lon_rad), -1, -2)
        predict = partial(self.predict, fix_e=fix_e[..., None, :], c_ne=c_ne)
        # The measurement is the fix itself, carried by predict: a fix that is not finite shows in y.
        y = np.where(np.isfinite(fix_e), 0.0, np.nan)
        predict_at = None
        if self.time_offset_state is not None:
            predict_at = partial(self.predict_at, fix_e=fix_e[..., None, :], c_ne=c_ne)
        return Observation(self.sensor, float(t), y, np.asarray(covariance_enu_m2, float), predict,
                           refusal=refusal, predict_at=predict_at, role=Role.ABSOLUTE | Role.FIX,
                           std_bounds=POSITION_STD_BOUNDS)

    def predict(self, nav: StrapdownModel, rows: np.ndarray, fix_e: np.ndarray,
                c_ne: np.ndarray, frozen: np.ndarray | None = None) -> np.ndarray:
        """``(..., k, 3)`` the antenna's offset from the fix, ENU at the fix, m; ``frozen`` (the
        batch's shape, or None: nowhere) where every point takes the centre's time offset."""
        form = self.sigma_point_form(nav, rows, fix_e, c_ne, frozen)
        if form is not None:
            function, arrays, _ = form
            return points.run(function, *arrays)
        offset_e = position_e(nav, rows) - fix_e
        lever_b = lever_arm(nav, rows, self.lever_arm_b_m, self.lever_arm_state)
        if lever_b is not None:
            lever_b = to_body(mounting_turn(nav, rows, self.mounting_state), lever_b)
            offset_e = offset_e + quat.rotate(attitude_eb(nav, rows), lever_b)
        tau = state_of(nav, rows, self.time_offset_state)
        if tau is not None:
            tau = at_centre(tau, frozen)
            v_e = velocity_e(nav, rows)
            if lever_b is not None:
                v_e = v_e + quat.rotate(attitude_eb(nav, rows), cross(rate_eb_b(nav, rows), lever_b))
            offset_e = offset_e + tau * v_e
        offset_n = points.to_enu(offset_e, c_ne)
        error_n = state_of(nav, rows, self.position_error_state)
        return offset_n if error_n is None else offset_n + error_n

    def sigma_point_form(self, nav: StrapdownModel, rows: np.ndarray, fix_e: np.ndarray, c_ne: np.ndarray,
                         frozen: np.ndarray | None = None) -> tuple | None:
        """:meth:`predict` (the same arguments) where it is one function of :mod:`.points` on the
        sigma points, :func:`~.points.fix_offset` of their positions (every component): where the
        antenna is the IMU's point (a zero lever arm) and the layout has none of the lever-arm,
        time-offset and position-error states; ``(function, its arguments, the components)``, which
        a compiled update's fused kernel runs with the moments in one call
        (:mod:`sins_ukf_core.compiled.update`), as :meth:`predict` itself runs it; elsewhere None."""
        layout = nav.layout
        for name in (self.lever_arm_state, self.time_offset_state, self.position_error_state):
            if name is not None and name in layout:
                return None
        if np.count_nonzero(self.lever_arm_b_m):
            return None
        return points.fix_offset, (position_e(nav, rows), fix_e, c_ne), _ENU_AXES

    def predict_at(self, nav: StrapdownModel, x: np.ndarray, p: np.ndarray, fix_e: np.ndarray,
                   c_ne: np.ndarray) -> Predict:
        """The prediction at the estimate ``x`` with covariance ``p``: the time offset frozen where
        the velocity is not known to differ from zero (:attr:`time_offset_state`)."""
        return partial(self.predict, fix_e=fix_e, c_ne=c_ne, frozen=at_rest(nav, x, p))


def lever_arm(nav: StrapdownModel, rows: np.ndarray, lever_arm_b_m: np.ndarray,
              state: str | None) -> np.ndarray | None:
    """The antenna's lever arm from the IMU, body axes, m: the configured one plus the error state
    ``state`` of each point where the layout has it (``(..., k, 3)``), the configured one alone
    otherwise, None where that is zero (nothing to add)."""
    error_b = state_of(nav, rows, state)
    if error_b is not None:
        return lever_arm_b_m + error_b
    return lever_arm_b_m if np.count_nonzero(lever_arm_b_m) else None


def fix_of(obs: Observation) -> tuple[np.ndarray, np.ndarray]:
    """The fix an observation of :class:`GnssPosition` compares with: its ECEF position ``(..., 3)``
    m and ``C_ne`` at it ``(..., 3, 3)`` (a start or a datum is taken from it)."""
    keywords = obs.predict.keywords
    return keywords["fix_e"][..., 0, :], keywords["c_ne"]


def antenna_of(obs: Observation) -> np.ndarray:
    """The lever arm from the IMU to the antenna (body axes, m) an observation of
    :class:`GnssPosition` was predicted with: its receiver's, where there are several."""
    return obs.predict.func.__self__.lever_arm_b_m


@dataclass(frozen=True)
class GnssVelocity:
    """Antenna velocity relative to the Earth, ENU axes; ``lever_arm_b_m`` as :class:`GnssPosition`.

    The lever-arm error state ``dl``, where estimated, enters as ``w_known x dl``: only the axes of
    the rate known to differ from zero (:func:`known_rate`) take part, so a car's turn observes
    ``dl`` x and y, and nothing observes its z but a roll or pitch rate. ``w_eb_b`` is a gyro
    reading, whose noise the sigma points do not carry. With the last reading as ``w`` an update
    took that noise for a lever arm, the total lever arm pulled towards zero length (errors in
    variables; measured: still, then straight, 0.02 m/s velocities at 5 Hz beside 5 cm fixes took
    a correctly configured 1.1 m lever arm's estimate 0.6 m off in x and 0.7 m in z in 10 s), and
    the configured lever arm's ``w x l`` carried the reading's noise into the prediction unstated.
    So where an observation is given the readings' window (``rates``: the mean gyro reading over the
    window that the receiver's velocity spans, and its noise variance, at the observation's stamp;
    :meth:`~sins_ukf_core.timeline.Timeline.mean_gyro`), the model takes ``w`` from that mean
    rather than the last reading, chooses the known axes by the mean against its own noise, and
    adds the mean's remaining noise through both lever arms to ``R`` (:meth:`noise`). Without it
    (``gnss_velocity_rate_window_s`` 0) the last reading, as before: the lever-arm state is then
    biased with GNSS velocity (docs/calibration.md)."""

    lever_arm_b_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    sensor: str = "gnss_velocity"
    lever_arm_state: str | None = None
    mounting_state: str | None = None

    def observation(self, t: float, v_enu_m_s: np.ndarray, covariance_enu: np.ndarray, lat_rad: np.ndarray,
                    lon_rad: np.ndarray,
                    rates: Callable[[float], MeanRate | None] | None = None) -> Observation:
        """A velocity ``(..., 3)`` m/s in ENU at ``lat_rad``, ``lon_rad`` (the receiver's position,
        or the estimate's: the axes turn 1.6e-4 rad per km), covariance ``(..., 3, 3)`` (m/s)^2;
        ``rates`` (None: the last reading) gives the mean gyro reading at the update (the class)."""
        c_ne = np.swapaxes(earth.dcm_ecef_from_enu(lat_rad, lon_rad), -1, -2)
        obs = Observation(self.sensor, float(t), np.array(v_enu_m_s, float),
                          np.asarray(covariance_enu, float), partial(self.predict, c_ne=c_ne),
                          role=Role.ABSOLUTE | Role.COURSE, std_bounds=VELOCITY_STD_BOUNDS)
        if rates is None or (not np.count_nonzero(self.lever_arm_b_m) and self.lever_arm_state is None):
            return obs
        at = partial(rates, float(t))
        return dataclasses.replace(obs, predict_at=partial(self.predict_at, c_ne=c_ne, rates=at),
                                   noise_at=partial(self.noise, c_ne=c_ne, rates=at))

    def predict(self, nav: StrapdownModel, rows: np.ndarray, c_ne: np.ndarray,
                mean: MeanRate | None = None) -> np.ndarray:
        """``(..., k, 3)`` the antenna's velocity, ENU, m/s; ``mean`` (None: the last reading) the
        mean gyro reading ``(..., 3)`` and its noise variance ``(..., 3)`` that ``w`` is taken from."""
        v_e = velocity_e(nav, rows)
        error_b = state_of(nav, rows, self.lever_arm_state)
        if np.count_nonzero(self.lever_arm_b_m) or error_b is not None:
            w_eb_b = rate_eb_b(nav, rows if mean is None else with_gyro_reading(nav, rows, mean[0]))
            turn = mounting_turn(nav, rows, self.mounting_state)
            arm_b = cross(w_eb_b, to_body(turn, self.lever_arm_b_m))
            if error_b is not None:
                known = known_rate(nav, rows, w_eb_b, None if mean is None else mean[1])
                arm_b = arm_b + cross(w_eb_b * known, to_body(turn, error_b))
            v_e = v_e + quat.rotate(attitude_eb(nav, rows), arm_b)
        return v_e @ np.swapaxes(c_ne, -1, -2)

    def predict_at(self, nav: StrapdownModel, x: np.ndarray, p: np.ndarray, c_ne: np.ndarray,
                   rates: Callable[[], MeanRate | None]) -> Predict:
        """The prediction with ``w`` from the readings' mean at the stamp (the last reading where
        no reading is kept there)."""
        return partial(self.predict, c_ne=c_ne, mean=rates())

    def noise(self, nav: StrapdownModel, x: np.ndarray, p: np.ndarray, c_ne: np.ndarray,
              rates: Callable[[], MeanRate | None]) -> np.ndarray:
        """``(..., 3, 3)`` (m/s)^2, ENU: the mean rate's noise ``dw`` through the whole lever arm
        ``l`` (the configured one and the state's estimate, body axes), ``dw x l = -[l]x dw``, so
        ``C_ne C_eb [l]x diag(var) [l]x^T C_be C_en``; zero where no reading is kept."""
        mean = rates()
        if mean is None:
            return np.zeros(np.shape(x)[:-1] + (3, 3))
        rows = x[..., None, :]
        lever_b = lever_arm(nav, rows, self.lever_arm_b_m, self.lever_arm_state)
        lever_b = to_body(mounting_turn(nav, rows, self.mounting_state), lever_b)[..., 0, :]
        skew = np.swapaxes(cross(lever_b[..., None, :], np.eye(3)), -1, -2)  # [l]x: column j is l x e_j
        jac = c_ne @ quat.to_dcm(attitude_eb(nav, x)) @ skew
        return jac @ (mean[1][..., :, None] * np.swapaxes(jac, -1, -2))


MeanRate = tuple[np.ndarray, np.ndarray]
"""A mean gyro reading ``(..., 3)`` rad/s and its noise variance ``(..., 3)`` rad^2/s^2."""


def with_gyro_reading(nav: StrapdownModel, rows: np.ndarray, w_b: np.ndarray) -> np.ndarray:
    """``rows`` ``(..., k, n)`` with the carried gyro reading replaced by ``w_b`` ``(..., 3)`` for
    every point (the sensor errors of each point then correct it: :meth:`StrapdownModel.body_rates`)."""
    reading = nav.layout.state.reading
    out = np.array(rows)
    out[..., reading.start + 3:reading.stop] = np.asarray(w_b)[..., None, :]
    return out


def known_rate(nav: StrapdownModel, rows: np.ndarray, w_eb_b: np.ndarray,
               variance: np.ndarray | None = None) -> np.ndarray:
    """``(..., 1, 3)`` ones on the axes where the centre's (the first point's) rate ``w_eb_b``
    ``(..., k, 3)`` rad/s is beyond 3 stds of its noise, zeros elsewhere: the axes on which the rate
    is a measured rotation rather than the reading's noise. ``variance`` ``(..., 3)`` that noise's
    (None: the carried reading's, the last reading's own)."""
    if variance is None:
        variance = rows[..., :1, nav.layout.state.reading_variance][..., 3:]
    else:
        variance = np.asarray(variance)[..., None, :]
    return (w_eb_b[..., :1, :] ** 2 > 9.0 * variance).astype(float)
