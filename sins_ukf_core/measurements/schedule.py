"""The aiding the IMU readings give themselves: zero velocity and zero rate while a stationarity
detector says the IMU is at rest, gravity as the tilt reference while quasi-static or, continuous,
all the time with a noise that grows with the motion (:class:`~.gravity.ContinuousGravity`), and the
ground vehicle's non-holonomic constraint at a fixed interval.

The continuous gravity update's rule (``gravity_continuous_mode``): ``always``, ``never``, or ``auto``: on
where the filter levels itself at rest (``init_mode: static_levelling``) and nothing absolute aids
it, an AHRS's case (a handheld device, a robot without GNSS), off from the moment something does.
A vehicle's braking, climbs and turns hold the specific force off gravity's direction for seconds
(a horizontal acceleration leaves ``|f|`` near ``g``: no reading shows it), which no weighting from
the readings can tell from a tilt; with GNSS or wheels those bound the tilt better than gravity
seen through the motion. So ``auto`` is off when the configuration names such aiding
(``init_position`` or ``datum`` ``first_fix``, ``heading_from_course``, ``nhc_enabled``), when the
start is explicit (a known state handed in: a simulation, a vehicle, a replay; measured: on a
simulated flight, levelled, the 28-state sensor errors left 3 sigma with it on), in the
measurement formulation (``imu_role: measurement``: on simulated hand motion it loses the attitude
with or without the update, tilt RMS 51 / 25 deg, and with it 13 % of epochs in 3 sigma instead of
72 %: its default rate random walks do not follow 3.6 rad/s), and from the
first GNSS fix, GNSS velocity or wheel velocity received after a reset (refused or not: it says
the sensor is there; :meth:`SelfAiding.absolute_aiding`). While it is on, the quasi-static update
is not made: it would count the same gravity twice.

:class:`SelfAiding` sees every accepted reading (body axes, after the mounting rotation) and
returns the observations due at its stamp; the estimator applies them after the reading, like any
other measurement at that stamp, and keeps them in its history, so a replay of the readings for a
late measurement applies them again without asking the detectors twice.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from .. import earth
from ..chi2 import chi2_quantile
from ..config import EstimatorConfig
from ..constants import DEG
from ..detectors import QuasiStaticDetector, StationarityDetector
from ..masks import decisions_for
from .base import Observation
from .gravity import ContinuousGravity, gravity_continuous, gravity_tilt
from .zero_motion import zero_angular_rate, zero_velocity

if TYPE_CHECKING:
    from ..gate import Gate
    from . import AidingSensors

ZERO_MOTION = ("zero_velocity", "zero_angular_rate")
"""The updates a stationarity detector makes, each withheld for the rest of a detected interval once
its gate refuses it there (``zero_motion_gating_probability``)."""

SCALES_WINDOWS = 64
"""How many of a still run's last window means the zero-rate update's rate test keeps (its longest
trailing scale but the whole run's: 64 windows, 3.2 s at the default 10 readings and 200 Hz)."""


class SelfAiding:
    """Detectors and schedules of a configuration for a batch of ``batch_shape`` filters."""

    def __init__(self, config: EstimatorConfig, batch_shape: tuple[int, ...], sensors: AidingSensors,
                 gate: Gate | None = None) -> None:
        """``gate``: the estimator's, whose refusals of the zero-motion updates withhold them for the
        rest of their detected interval (none: never withheld)."""
        self.config = config
        self.batch_shape = batch_shape
        self.sensors = sensors
        c = config
        self.gate = gate
        # The per-filter decisions below, Python's for one filter (:mod:`sins_ukf_core.masks`: the
        # zero-motion updates' masks at every reading, 1-5 us each as numpy's 0-d arrays).
        self._ops = ops = decisions_for(batch_shape)
        self.stationary = _stationary_detector(c)
        # Per zero-motion update: withheld for the rest of the detected interval (per filter), its
        # gate having refused it there (contradicted).
        self._withheld = {sensor: ops.over(False, batch_shape) for sensor in ZERO_MOTION}
        self._still_run = ops.over(0, batch_shape)  # readings, an int per filter
        self._no_rates = np.zeros(batch_shape + (3,))
        self._still_sum = self._no_rates  # the still run's rate readings summed, rad/s (never in place)
        # The still run's last SCALES_WINDOWS window means (rad/s), newest first: the rate test's
        # trailing scales (:meth:`_trailing_quiet`).
        self._window_means = np.zeros(batch_shape + (max(SCALES_WINDOWS, c.zaru_confirm_windows + 1), 3))
        self._confirmed = ops.over(0, batch_shape)  # quiet windows in a row in the still run
        # Static levelling's rest rate (body axes, rad/s), its variance per axis (rad^2/s^2) and stamp (s):
        # the zero-rate update's rate test refers to it (:meth:`_quiet`); None before (or without) it.
        self._rest_rate: tuple[np.ndarray, float, float] | None = None
        self.quasi_static = (QuasiStaticDetector(c.stationary_window, c.gravity_tilt_accel_tolerance_m_s2,
                                                 c.gravity_tilt_rate_tolerance_rad_s)
                             if c.gravity_tilt_enabled else None)
        self._last_nhc_s = -np.inf
        self._last_tilt_s = -np.inf
        # auto's rule (the module docstring): an AHRS's case, no absolute aiding named.
        ahrs_like = not (c.init_position == "first_fix" or c.datum == "first_fix" or c.heading_from_course
                         or c.nhc_enabled or c.init_mode != "static_levelling" or c.imu_role == "measurement")
        wanted = c.gravity_continuous_mode == "always" or (c.gravity_continuous_mode == "auto" and ahrs_like)
        self.continuous = (ContinuousGravity(
            c.gravity_continuous_interval_s, c.gravity_continuous_memory_s, c.gravity_continuous_speed_m_s,
            c.gravity_continuous_floor_std_m_s2, site_gravity_m_s2(c)) if wanted else None)
        self._levelling: tuple | None = None  # static levelling's window, for :meth:`reconfigured`
        self._set_active()

    def reconfigured(self, config: EstimatorConfig, sensors: AidingSensors) -> SelfAiding:
        """The schedule under ``config``, a run-time change (:meth:`Estimator.configure`), keeping
        what the run has learnt: a detector whose settings (:func:`_detector_arguments`: the sizing,
        the site's gravity, ...) did not change keeps its window, its
        still run and its reference of rest; one that did starts afresh (a window of readings
        before its first decision) and takes static levelling's reference again; the update
        times and the continuous gravity (its settings apply at a reset; an absolute aid's
        switching it off holds) carry over."""
        new = SelfAiding(config, self.batch_shape, sensors, self.gate)
        kept = ["_last_nhc_s", "_last_tilt_s", "continuous"]
        if _detector_settings(self.config) == _detector_settings(config):
            kept += ["stationary", "_withheld", "_still_run", "_still_sum", "_window_means", "_confirmed",
                     "_rest_rate", "_levelling"]
        elif self._levelling is not None:
            new.levelled(*self._levelling)
        if _tilt_settings(self.config) == _tilt_settings(config):
            kept.append("quasi_static")
        for name in kept:
            setattr(new, name, getattr(self, name))
        new._set_active()
        return new

    def _set_active(self) -> None:
        """Whether any of them can be due (asked at every reading)."""
        self.active = (self.stationary is not None or self.quasi_static is not None or self.config.nhc_enabled
                       or self.continuous is not None)

    def absolute_aiding(self) -> None:
        """A GNSS or wheel measurement was fused: ``gravity_continuous_mode`` auto turns the
        continuous gravity update off until the next reset (the module docstring)."""
        if self.continuous is not None and self.config.gravity_continuous_mode == "auto":
            self.continuous = None
            self._set_active()

    def shift(self, delta_s: float) -> None:
        """The filter's time moved by ``delta_s`` (s) onto a clock that stepped: the schedule too."""
        self._last_nhc_s += delta_s
        self._last_tilt_s += delta_s
        if self.continuous is not None:
            self.continuous.shift(delta_s)

    def observations(self, t: float, accel_b: np.ndarray, gyro_b: np.ndarray) -> list[Observation]:
        """What is due at the reading stamped ``t`` (s), ``accel_b`` (m/s^2), ``gyro_b`` (rad/s)."""
        c, out, ops = self.config, [], self._ops
        if self.stationary is not None:
            still = ops.mask(self.stationary.update(accel_b, gyro_b))
            if c.zupt_enabled and (where := self._allowed("zero_velocity", still)) is not False:
                out.append(_for(zero_velocity(t, c.zupt_std_m_s, self.batch_shape), where))
            # Readings called still in a row (per filter): a ZARU at every W-th, on disjoint windows.
            self._still_run = ops.where(still, self._still_run + 1, 0)
            if c.zaru_enabled:
                out += self._zero_rate(t, still, gyro_b)
        if self.continuous is not None:
            due = self.continuous.update(t, accel_b, gyro_b)
            if due is not None:
                out.append(gravity_continuous(t, *due))
        elif self.quasi_static is not None:
            level = ops.mask(self.quasi_static.update(accel_b, gyro_b))
            if ops.count(level) and t - self._last_tilt_s >= c.gravity_tilt_interval_s:
                self._last_tilt_s = t
                variance = c.accel_noise_std_m_s2**2 / self.quasi_static.window + c.gravity_tilt_std_m_s2**2
                out.append(_for(gravity_tilt(t, self.quasi_static.mean_accel_b, variance),
                                None if ops.every(level) else level))
        if c.nhc_enabled and t - self._last_nhc_s >= c.nhc_interval_s:
            self._last_nhc_s = t
            out.append(self.sensors.non_holonomic(t, self.batch_shape))
        return out

    def levelled(self, t: float, mean_accel_b: np.ndarray, mean_gyro_b: np.ndarray, samples: int) -> None:
        """Static levelling's window (means over ``samples`` readings at rest, body axes, m/s^2 and
        rad/s, ending at ``t``, s) becomes the noise-sized detector's reference of rest: its turn-on
        biases measured, the threshold covers the white noise and the means' own (``1 / samples`` of a
        reading's variance per axis), and a turn above a few noise stds is seen (:func:`detector_sizing`);
        and the zero-rate update's rate test refers to its mean rate (:meth:`_quiet`)."""
        self._levelling = (t, mean_accel_b, mean_gyro_b, samples)
        if self.stationary is None or self.config.stationary_sizing != "noise":
            return
        c = self.config
        self._rest_rate = (np.asarray(mean_gyro_b, float), c.gyro_noise_std_rad_s**2 / samples, float(t))
        p, w = c.stationary_probability, c.stationary_window
        threshold = (chi2_quantile(p, 6 * w - 2) / w + (chi2_quantile(p, 1) + chi2_quantile(p, 3)) / samples)
        self.stationary.refer_to(np.linalg.norm(mean_accel_b, axis=-1), mean_gyro_b, float(threshold))

    def _allowed(self, sensor: str, still: np.ndarray,
                 due: np.ndarray | None = None) -> np.ndarray | bool | None:
        """Where the zero-motion update ``sensor`` is made at this reading: the detector's ``still``
        (and ``due``, per filter, where the update falls at this reading: None, at every still one)
        less the filters whose interval it was refused in (the gate's refusals since the last
        reading, each counted ``contradicted``, start a withholding; a reading called moving ends it;
        each update withheld is counted ``withheld``). None: every filter; False: none."""
        counts, ops = self.sensors.counters[sensor], self._ops
        refused = ops.over(False, self.batch_shape) if self.gate is None else self.gate.take_refused(sensor)
        counts["contradicted"] += ops.count(refused)
        self._withheld[sensor] = withheld = (self._withheld[sensor] | refused) & still
        made = still if due is None else still & due
        counts["withheld"] += ops.count(withheld & made)
        allowed = made & ops.negated(withheld)
        if not ops.count(allowed):
            return False
        return None if ops.every(allowed) else allowed

    def _zero_rate(self, t: float, still: np.ndarray, gyro_b: np.ndarray) -> list[Observation]:
        """The zero-rate update due at the reading stamped ``t`` (s), ``gyro_b`` (rad/s), called
        ``still`` by the detector (per filter): none or one."""
        c = self.config
        window_end = self._window_end()  # the reading's place in its still run, for all that follows
        if self._rest_rate is not None:  # the rate test's run mean (:meth:`_quiet`)
            self._still_sum = self._ops.select(still, self._still_sum + gyro_b, self._no_rates, 1)
            self._keep_window_mean(window_end)
        where = self._allowed("zero_angular_rate", still, self._zaru_due(t, window_end))
        if where is False:
            return []
        variance = c.gyro_noise_std_rad_s**2 / self.stationary.window + c.zaru_std_rad_s**2
        mean = (self.stationary.mean_gyro_b if self._rest_rate is None
                else self._window_means[..., c.zaru_confirm_windows, :])
        return [_for(zero_angular_rate(t, mean, variance), where)]

    def _zaru_due(self, t: float, window_end: np.ndarray) -> np.ndarray:
        """Per filter, whether a ZARU falls at this reading (if allowed, :meth:`_allowed`): at every
        ``stationary_window``-th reading of a still run, so that each update's window mean holds
        readings no other update has used. Its variance is one window's mean's (``sigma_g^2 / W``);
        made at every reading, successive windows would share W - 1 of their W readings and the
        filter would take each reading's information W times: the published gyro bias std too
        small by sqrt(W) (3.2 at the default 10; simulated at rest, the bias error over its std
        2.17 RMS, on disjoint windows 1.04: test_stance.py). The heading on BROAD with ZUPT and ZARU
        barely moves (1.24 / 0.71 -> 1.23 / 0.73 deg, bench/attitude_broad.py).

        And only where the window's mean rate is what a still IMU reads (:meth:`_quiet`): always once
        static levelling measured the rest rate, else in a held stance (``zaru_held_readings``). A
        window refused by that test is counted ``turning``. After static levelling, a window's ZARU is
        made only once ``zaru_confirm_windows`` later ones of its run passed the test too
        (:meth:`_confirm`),
        at the confirming reading's stamp with the earlier window's mean: at rest nothing the update
        predicts (the bias, the Earth's rate in body axes) moves in between (0.4 s at the default 8
        windows of 10 readings at 200 Hz).

        ``window_end``: :meth:`_window_end` at this reading. The rate test is made only where some
        window ends: everything it decides is at a window's end (between them a ZARU is never due and
        a run is confirmed or dropped only at its end or a refused window), and it is most of the
        schedule's cost (the trailing scales' sums), so the readings between skip it."""
        ops, due = self._ops, window_end
        if self.config.zaru_held_readings:
            due = due & (self._still_run >= self.config.zaru_held_readings)
        if self.config.zaru_held_readings or self._rest_rate is not None:
            quiet = ops.mask(self._quiet(t)) if ops.count(window_end) else ops.over(True, self.batch_shape)
            self.sensors.counters["zero_angular_rate"]["turning"] += ops.count(due & ops.negated(quiet))
            if self._rest_rate is not None:
                return due & self._confirm(quiet, window_end)
            due = due & quiet
        return due

    def _window_end(self) -> np.ndarray:
        """Per filter, whether this reading ends a window of its still run (its every W-th reading:
        the windows disjoint, each wholly in the run)."""
        return (self._still_run > 0) & (self._still_run % self.stationary.window == 0)

    def _confirm(self, quiet: np.ndarray, boundary: np.ndarray) -> np.ndarray:
        """Per filter, whether the window ``zaru_confirm_windows`` windows back in the still run gets
        its ZARU now: it and every window since were ``quiet`` (:meth:`_quiet`). A quiet window whose
        run ends, or whose later window is refused, before it is confirmed gets none: counted
        ``unconfirmed``.

        Why: a turn that starts from a pause ramps its rate up through the window's noise for a few
        tenths of a second before any test can see it, and each window of that ramp, fused as white
        noise about a zero rate, moves the gyro bias the same way as the next: correlated errors
        taken as independent, the bias error several of its published sigmas. Simulated
        (test_stance.py, an ADIS16354 at 200 Hz turning 3 deg in 4 s with 0.5 s pauses, eight seeds):
        the z bias error over its std, RMS, 8.3 made at once (5.9 with the trailing scales,
        :meth:`_trailing_quiet`), 1.47 four windows later, 0.94 at the default eight. ``boundary``:
        :meth:`_window_end` at this reading."""
        ops = self._ops
        ended = (self._still_run == 0) | (boundary & ops.negated(quiet))
        confirm = self.config.zaru_confirm_windows
        dropped = ops.where(ended, ops.minimum(self._confirmed, confirm), 0)
        self.sensors.counters["zero_angular_rate"]["unconfirmed"] += ops.total(dropped)
        self._confirmed = ops.where(ended, 0, self._confirmed + boundary)
        return self._confirmed > confirm

    def _quiet(self, t: float) -> np.ndarray:
        """Per filter, whether the rate readings at ``t`` (s; body axes, rad/s) are what a still IMU
        reads: the window's mean less the rest rate, its norm squared within the
        ``stationary_probability`` quantile of chi-square with 3 dof times one axis's variance at
        rest, the white noise's ``sigma_g^2 / W`` plus the rest rate's own; with a levelled rest rate,
        the still run's mean too (its noise ``sigma_g^2 / n`` over the run's ``n`` readings: a steady
        turn below one window's noise shows over a longer run). The rest rate: static levelling's mean
        (:meth:`levelled`), its variance the white noise's over its readings plus the bias's random
        walk since (``gyro_bias_random_walk^2 (t - t_levelled)``) and the Earth's rate squared (its
        direction in body axes changes as the IMU turns: at most 7e-5 rad/s); without levelling, zero
        with the turn-on bias's ``initial_gyro_bias_std^2`` (and the window's test alone).

        Why: the SHOE statistic sums each reading's rate squared over the reading's noise, so a steady
        turn of ``r`` adds ``r^2 / sigma_g^2`` to a statistic of about 6 per reading and a noise-sized
        detector calls a turn of up to about ``2.5 sigma_g`` still; the window mean a ZARU takes has
        ``sqrt(W)`` less noise, so such a turn is several of its stds, and the gate (whose noise adds
        ``zaru_std``) lets it into the bias. Simulated (test_stance.py: an ADIS16354 at 200 Hz turning 3
        deg in 4 s, 0.5 s pauses, levelled), without these tests 94 of 451 ZARUs fell where the window's
        true mean rate exceeded the noise's bound and the z bias ended 0.0073 rad/s off; with the window's
        test 12 of 335 and 0.0034 rad/s; with the run's too 3 of 132 and 0.0024 rad/s, still 6.6 of its
        published sigmas (the ramps at the turns' starts, :meth:`_confirm`); with the trailing
        scales (:meth:`_trailing_quiet`) and the confirmation, 70 ZARUs and -0.00017 rad/s, 0.35 sigma. On
        BROAD (bench/attitude_broad.py, ZUPT and ZARU on) they refuse 2 / 1 windows, 1 648 / 1 660 ZARUs
        made (1 766 / 1 809 before the confirmation): no zero rate fell in a turn there. A foot's stance
        passes the foot's detector while it rolls at 0.01-0.6 rad/s; a zero rate there is a motion taken
        for bias. Measured on the pyshoe trials (params/foot_pyshoe.yaml, 0.0074 rad/s noise, 0.002 rad/s
        bias std, W 5, no levelled reference there: the bound 0.016 rad/s) with the hold of 100 readings,
        the trials' 149 / 532 / 199 ZARUs fall in the stands of 1-4 s, every rate reading of their windows
        below 0.04 rad/s; without either (ZARU at every still window) 0.21 / 0.16 / 0.15 m at zaru_std
        0.01 rad/s (docs/results.md, the foot section)."""
        c = self.config
        if self._rest_rate is None:
            reference, variance = 0.0, c.initial_gyro_bias_std_rad_s**2
        else:
            reference, variance, t_rest = self._rest_rate
            variance += (c.gyro_bias_random_walk_rad_s_per_sqrt_s**2 * max(t - t_rest, 0.0)
                         + earth.OMEGA_IE_RAD_S**2)
        quantile, noise = chi2_quantile(c.stationary_probability, 3), c.gyro_noise_std_rad_s**2
        offset = np.asarray(self.stationary.mean_gyro_b) - reference
        bound = quantile * (noise / self.stationary.window + variance)
        quiet = np.einsum("...i,...i->...", offset, offset) <= bound
        if self._rest_rate is None:
            return quiet
        run = np.maximum(np.asarray(self._still_run), 1)
        offset = self._still_sum / run[..., None] - reference
        quiet &= np.einsum("...i,...i->...", offset, offset) <= quantile * (noise / run + variance)
        return quiet & self._trailing_quiet(reference, quantile * noise, quantile * variance)

    def _keep_window_mean(self, kept: np.ndarray) -> None:
        """At a still run's every W-th reading (``kept``, :meth:`_window_end`: the window then wholly
        in the run), its window mean (rad/s) goes first in the run's kept window means."""
        if self._ops.count(kept):
            mean = np.broadcast_to(self.stationary.mean_gyro_b, self.batch_shape + (3,))
            shifted = np.concatenate((mean[..., None, :], self._window_means[..., :-1, :]), axis=-2)
            self._window_means = self._ops.select(kept, shifted, self._window_means, 2)

    def _trailing_quiet(self, reference: np.ndarray, noise_bound: float,
                        reference_bound: float) -> np.ndarray:
        """Per filter, whether the mean rate of the still run's last 2, 4, 8, ... windows (up to
        SCALES_WINDOWS, and those the run holds) is within the test of :meth:`_quiet` at its own
        scale: ``noise_bound / (s W) + reference_bound`` (rad^2/s^2) over ``s`` windows. Why: a turn
        that starts slowly from a pause ramps its rate through the window's noise (an ADIS16354 at
        200 Hz: 0.004 rad/s over 10 readings) for a second, and the run's mean, holding the pause and
        the levelling rest before it, dilutes the ramp; a trailing mean over the ramp's own length sees it."""
        w = self.stationary.window
        windows = self._still_run // w
        sums = np.cumsum(self._window_means, axis=-2)
        quiet = np.ones(self.batch_shape, dtype=bool)
        scale = 2
        while scale <= SCALES_WINDOWS:
            offset = sums[..., scale - 1, :] / scale - reference
            squared = np.einsum("...i,...i->...", offset, offset)
            quiet &= (squared <= noise_bound / (scale * w) + reference_bound) | (windows < scale)
            scale *= 2
        return quiet


def site_gravity_m_s2(c: EstimatorConfig) -> float:
    """The site's normal gravity, m/s^2 (0.03 m/s^2 from 9.80665 at the equator): the stationarity
    detector's ``|a| - g`` and the continuous gravity's ``|f| - g``."""
    return float(earth.normal_gravity_magnitude(c.initial_latitude_deg * DEG, c.initial_height_m))


def _detector_arguments(c: EstimatorConfig) -> tuple[tuple, tuple] | None:
    """Everything the stationarity detector is built from (:func:`_stationary_detector`): its
    constructor's (its window, its sizing, :func:`detector_sizing`: the noise or the given figures,
    the site's gravity) and its adaptive threshold's (ratio, window, ceiling); None where neither
    ZUPT nor ZARU is on."""
    if not (c.zupt_enabled or c.zaru_enabled):
        return None
    return ((c.stationary_window, *detector_sizing(c), site_gravity_m_s2(c)),
            (c.stationary_adaptive_ratio, c.stationary_adaptive_window, c.stationary_threshold_max))


def _stationary_detector(c: EstimatorConfig) -> StationarityDetector | None:
    """The zero-motion updates' stationarity detector of a configuration (None: neither ZUPT nor
    ZARU on), from :func:`_detector_arguments` alone, so a run-time change keeps the detector only
    where none of them changed (:meth:`SelfAiding.reconfigured`)."""
    arguments = _detector_arguments(c)
    if arguments is None:
        return None
    built, adaptive = arguments
    detector = StationarityDetector(*built)
    detector.adapt(*adaptive)
    return detector


def _detector_settings(c: EstimatorConfig) -> tuple:
    """What the stationarity detector and the still run's state kept with it are built from
    (:meth:`SelfAiding.reconfigured`): the detector's arguments and the ZARU's confirmation windows
    (the kept window means' length)."""
    return _detector_arguments(c), c.zaru_confirm_windows


def _tilt_settings(c: EstimatorConfig) -> tuple:
    """What the quasi-static detector of the gravity-tilt update is built from."""
    return (c.gravity_tilt_enabled, c.stationary_window, c.gravity_tilt_accel_tolerance_m_s2,
            c.gravity_tilt_rate_tolerance_rad_s)


def detector_sizing(config: EstimatorConfig) -> tuple[float, float, float]:
    """The SHOE detector's ``(threshold, sigma_a, sigma_w)`` (dimensionless, m/s^2, rad/s) of a
    configuration: as set (``stationary_sizing`` given), or from the IMU's noise (noise).

    From the noise: ``sigma_a``, ``sigma_w`` are the reading noises per axis (``accel_noise_std_m_s2``,
    ``gyro_noise_std_rad_s``: the profile's figures at its rate, or what a rest window measured).
    At rest with white noise of exactly those stds, ``W T`` is chi-square with ``6 W - 2`` degrees of
    freedom (:class:`~sins_ukf_core.detectors.StationarityDetector`); the biases add their squares
    over the sigmas: the accelerometer's along gravity (``|a_bar| - g``, one axis), the gyro's on all
    three. The threshold is the ``stationary_probability`` quantile of that at rest, each bias taken
    at the same quantile of its turn-on std (``initial_*_bias_std``; chi-square with 1 and 3 dof), so
    a real stance passes with at least that probability and a rate, or a spread of the specific
    force, that the noise and the biases do not explain fails. Static levelling measures the biases
    (:meth:`SelfAiding.levelled`) and the threshold drops to the noise's; before it (or without it), a
    turn slower than the bias is not seen here: the zero-rate update's gate, with the filter's bias
    estimate, refuses it.
    """
    c = config
    if c.stationary_sizing == "given":
        return c.stationary_threshold, c.stationary_accel_std_m_s2, c.stationary_gyro_std_rad_s
    p, w = c.stationary_probability, c.stationary_window
    sigma_a, sigma_w = c.accel_noise_std_m_s2, c.gyro_noise_std_rad_s
    biases = (chi2_quantile(p, 1) * (c.initial_accel_bias_std_m_s2 / sigma_a) ** 2
              + chi2_quantile(p, 3) * (c.initial_gyro_bias_std_rad_s / sigma_w) ** 2)
    return float(chi2_quantile(p, 6 * w - 2) / w + biases), sigma_a, sigma_w


def _for(observation: Observation, where: np.ndarray | None) -> Observation:
    if where is None:
        return observation
    return dataclasses.replace(observation, where=where)
