"""How the estimator starts: from an explicit state, from the configuration, by static levelling,
from the first GNSS fix, again after a gap, and its heading's first alignment;
:class:`Initialisation` is the part of :class:`~sins_ukf_core.estimator.Estimator` that does it
(a base class, for the one job)."""

from __future__ import annotations

from collections import deque

import numpy as np

from . import earth
from . import quaternion as quat
from .constants import DEG, STANDARD_GRAVITY_M_S2
from .levelling import implausible_gravity, window_motion
from .linalg import symmetrize
from .measurements import Observation
from .measurements.gnss import fix_of
from .measurements.heading import course_over_ground, turned_to_heading, turned_to_observed_heading
from .results import FuseResult, StepResult
from .solution import lever_arm_offset_e


class Initialisation:
    """The estimator's start (the module docstring); the attributes are the estimator's."""

    # --- initialisation ----------------------------------------------------------------
    def initialize(self, t: float, r_e: np.ndarray, v_e: np.ndarray, q_eb: np.ndarray, f_b: np.ndarray,
                   w_ib_b: np.ndarray, sensor_errors: np.ndarray | None = None,
                   std_error: np.ndarray | None = None, covariance: np.ndarray | None = None,
                   point: str = "base_link") -> None:
        """Start the filter from an explicit state (arrays broadcast to the batch shape).

        ``r_e``, ``v_e``: position (m) and velocity (m/s) of base_link's origin, as every output
        gives them, or of the IMU's point (``point="imu"``, the state's own). ``f_b``, ``w_ib_b``:
        the specific force and rate at ``t`` in base_link axes (the readings, for the input
        formulation: they start its first interval). ``sensor_errors``: ``[s_a, s_g, b_a, b_g]``
        (or ``[b_a, b_g]`` for 15 states), zeros by default. ``std_error``: stds ``(m,)`` in the
        multiplicative error coordinates (``[dr_e, dv_e, dtheta_b, df_b, dw_ib_b, ...]``, the
        layout's); by default from the config (``initial_*_std``) and the measurement noise.
        ``covariance``: a full ``(..., m, m)`` covariance in those coordinates instead.
        """
        layout = self.model.layout
        q_eb = quat.normalize(q_eb)
        if point == "base_link" and self.imu_lever_arm_b is not None:
            c_eb = quat.to_dcm(q_eb)
            w_eb_b = w_ib_b - earth.OMEGA_IE_E @ c_eb
            offset_r_e, offset_v_e = lever_arm_offset_e(c_eb, w_eb_b, self.imu_lever_arm_b)
            r_e, v_e = r_e + offset_r_e, v_e + offset_v_e
        blocks = {"r_e": r_e, "v_e": v_e, "q_eb": q_eb}
        if "reading" in layout:
            blocks["reading"] = np.concatenate(np.broadcast_arrays(f_b, w_ib_b), axis=-1)
            blocks["reading_variance"] = np.diagonal(self._r_default)
        else:
            blocks["f_b"], blocks["w_ib_b"] = f_b, w_ib_b
        if sensor_errors is not None and "sensor_errors" in layout:
            blocks["sensor_errors"] = sensor_errors
        x = np.zeros(self.batch_shape + (layout.state_dim,))
        for name, value in blocks.items():
            x[..., layout.state[name]] = value
        if covariance is None:
            std = self.default_std() if std_error is None else np.asarray(std_error, dtype=float)
            covariance = np.diag(std**2)
        self.x = x
        self.p = self.model.filter_covariance(x, covariance)
        self.t = float(t)
        self._levelling = []
        self._restart_from = None
        # Nothing before a (re)start can be replayed, and nothing stamped before it applies: what
        # waited for a reading before it is too old now.
        for obs in self.timeline.restart(self.t):
            self.aiding_counters[obs.key]["too_old"] += 1
        position_cov_e = self.startup.take_position_cov()
        if position_cov_e is not None:
            position = self.model.layout.error.r_e
            self.p[..., position, :] = 0.0
            self.p[..., :, position] = 0.0
            self.p[..., position, position] = position_cov_e

    def initialize_at_pose(self, t: float, p_n: np.ndarray, q_nb: np.ndarray, v_n: np.ndarray,
                           f_b: np.ndarray, w_b: np.ndarray, position_std_m: np.ndarray | None = None,
                           attitude_std_rad: np.ndarray | None = None) -> None:
        """:meth:`initialize` at a pose in the world frame (ENU at the origin): position ``p_n`` (m),
        attitude ``q_nb`` (Hamilton, scalar first), velocity ``v_n`` (m/s), with the reading ``f_b``,
        ``w_b`` in base_link axes; ``position_std_m`` and ``attitude_std_rad`` (3,), where given,
        replace the configured initial stds (the attitude's about the body axes)."""
        r_e = self.world.ecef_of(p_n)
        q_eb = self.world.attitude_in_ecef(q_nb)
        std = None
        if position_std_m is not None or attitude_std_rad is not None:
            std = self.default_std()  # the core's default stds (multiplicative coordinates), overridden
            error = self.model.multiplicative_layout.error
            if position_std_m is not None:
                std[error.r_e] = position_std_m
            if attitude_std_rad is not None:
                std[error.q_eb] = attitude_std_rad
        self.initialize(t, r_e, self.c_en @ v_n, q_eb, f_b, w_b, std_error=std)

    def world_position(self, lat_rad: float, lon_rad: float, h_m: float) -> np.ndarray:
        """A geodetic point (rad, m) in the world frame: ENU at the origin, m."""
        return self.world.geodetic_position(lat_rad, lon_rad, h_m)

    def default_std(self) -> np.ndarray:
        """Initial stds ``(m,)`` in the multiplicative error coordinates, from the config."""
        c = self.config
        per_axis = {
            "r_e": c.initial_position_std_m, "v_e": c.initial_velocity_std_m_s,
            "q_eb": [a * DEG for a in c.initial_attitude_std_deg],
            "f_b": c.accel_noise_std_m_s2, "w_ib_b": c.gyro_noise_std_rad_s,
            "s_a": c.initial_scale_factor_std, "s_g": c.initial_scale_factor_std,
            "b_a": c.initial_accel_bias_std_m_s2, "b_g": c.initial_gyro_bias_std_rad_s,
        } | {cal.name: cal.prior_std for cal in self.model.calibration}
        layout = self.model.multiplicative_layout
        std = np.empty(layout.error_dim)
        for block in layout.blocks:
            if not block.carried:
                std[layout.error[block.name]] = per_axis[block.name]
        return std

    def _initialize_from_readings(self, t: float, r_e: np.ndarray, accel_b: np.ndarray,
                                  gyro_b: np.ndarray, v_n: np.ndarray, rpy: np.ndarray) -> None:
        q_eb = quat.multiply(self.q_en, quat.from_rpy(rpy[..., 0], rpy[..., 1], rpy[..., 2]))
        self.initialize(t, r_e, self.c_en @ v_n if v_n.ndim == 1 else v_n @ self.c_en.T, q_eb,
                        accel_b, gyro_b, point=self.startup.point)

    def _initialize_from_config(self, t: float, r_e: np.ndarray, accel_b: np.ndarray,
                                gyro_b: np.ndarray) -> None:
        c = self.config
        self._initialize_from_readings(t, r_e, accel_b, gyro_b, np.asarray(c.initial_velocity_enu_m_s),
                                       np.asarray(c.initial_rpy_deg) * DEG)

    def _level(self, t: float, r_e: np.ndarray) -> bool:
        """Static levelling: roll and pitch from the mean specific force, yaw from the config; False,
        the window refused and started again, where that force is no gravity an IMU reads
        (:func:`.levelling.implausible_gravity`, counted ``levelling_refused``).

        The Earth rate (15 deg/h) is far below a MEMS gyro's bias, so no gyrocompassing:
        yaw must come from outside. With a gyro-bias state (15, 21 and 28 states) the mean gyro
        reading less the Earth rate in body axes starts it; its std is the window's (the white
        noise averaged down, the bias's random walk across it) but no less than
        ``initial_gyro_bias_std_rad_s`` (the profile's turn-on bias unless set): a still window
        measures the bias at rest, not what moves it once the IMU moves (g-sensitivity,
        temperature, a rotation too slow to see: a Jackal's z gyro read 0.044 rad/s at rest and
        not in motion, and the window's 0.0016 rad/s then gated the true headings).
        """
        samples = len(self._levelling)
        accel = np.mean([a for a, _ in self._levelling], axis=0)
        gyro = np.mean([g for _, g in self._levelling], axis=0)
        if implausible_gravity(self.config, accel) is not None:
            self._levelling = []  # not levelled on; the next window is judged again
            self.counters["levelling_refused"] += 1
            return False
        roll = np.arctan2(accel[..., 1], accel[..., 2])
        pitch = np.arctan2(-accel[..., 0], np.hypot(accel[..., 1], accel[..., 2]))
        yaw = np.broadcast_to(self.config.initial_rpy_deg[2] * DEG, roll.shape)
        rpy = np.stack((roll, pitch, yaw), axis=-1)
        still, tilt_std = window_motion(self.config, accel, gyro, samples, t - self._levelling_start_s)
        self._initialize_from_readings(t, r_e, accel, gyro, np.zeros(3), rpy)
        state, error = self.model.layout.state, self.model.layout.error
        if not np.all(still):
            self.counters["levelled_in_motion"] += int(np.count_nonzero(~still))
            layout = self.model.multiplicative_layout
            std = np.broadcast_to(self.default_std(), self.batch_shape + (layout.error_dim,)).copy()
            std[..., layout.error.q_eb] = np.hypot(std[..., layout.error.q_eb], tilt_std[..., None])
            self.p = self.model.filter_covariance(self.x, std[..., :, None] * np.eye(layout.error_dim)
                                                  * std[..., None, :])
        else:  # a window in motion is no reference of rest for the zero-motion updates
            self.self_aiding.levelled(t, accel, gyro, samples)
        if "b_g" in state and not self.config.levelling_gyro_bias:
            self.x[..., state.b_g] = 0.0  # its prior (initial_gyro_bias_std_rad_s) is already in P
        elif "b_g" in state:
            earth_rate_b = quat.rotate(quat.conjugate(self.x[..., state.q_eb]), earth.OMEGA_IE_E)
            measured = gyro - earth_rate_b
            # a window in motion: its mean is the turn or the bias, which the gyro cannot tell
            # apart; zero, with a std that covers either (the prior's, or the mean itself)
            self.x[..., state.b_g] = np.where(still[..., None], measured, 0.0)
            if "w_ib_b" in state:
                self.x[..., state.w_ib_b] = earth_rate_b
            # The window averages the white noise down and the bias drifts little across it; what
            # the window cannot see keeps the prior's std (the docstring).
            c = self.config
            window_s = t - self._levelling_start_s
            variance = max(c.gyro_noise_std_rad_s**2 / samples
                           + c.gyro_bias_random_walk_rad_s_per_sqrt_s**2 * window_s,
                           c.initial_gyro_bias_std_rad_s**2)
            variance = np.where(still[..., None], variance,
                                np.maximum(measured**2, c.initial_gyro_bias_std_rad_s**2))
            self.p[..., error.b_g, :] = 0.0
            self.p[..., :, error.b_g] = 0.0
            self.p[..., error.b_g, error.b_g] = variance[..., :, None] * np.eye(3)
        return True

    def _start(self, t: float, accel_b: np.ndarray, gyro_b: np.ndarray, saturated: bool) -> StepResult:
        if saturated:
            # A clipped reading says nothing reliable about the attitude or the rates (counted by
            # the caller): not levelled on, whatever the saturation policy (inflate's clipped
            # reading averaged in tilted a still foot's levelling by 27 deg at a 0.5 deg std).
            self.t = float(t)
            return StepResult("initialising")
        if self._restart_from is not None:
            self._reinitialise(t, accel_b, gyro_b)
            self.counters["reinitialised"] += 1
            return StepResult("reinitialised")
        if self.config.init_mode == "explicit":
            self._initialize_from_config(t, self.startup.r_e, accel_b, gyro_b)
            return StepResult("initialised")
        if self._levelling and t - self.t > self.config.max_gap_s:
            # A gap inside the window: the readings before it say nothing of the attitude after it.
            self._levelling = []
            self.counters["levelling_restarted"] += 1
        self._levelling.append((accel_b, gyro_b))
        if len(self._levelling) == 1:
            self._levelling_start_s = float(t)
        self.t = float(t)
        if len(self._levelling) < self.config.levelling_samples:
            return StepResult("initialising")
        return StepResult("initialised" if self._level(t, self.startup.r_e) else "initialising")

    def _reinitialise(self, t: float, accel_b: np.ndarray, gyro_b: np.ndarray) -> None:
        """Restart after a gap longer than ``max_gap_s``, at the last position and attitude.

        Nothing is known of the motion during the gap, so velocity, rates and their
        covariance restart from the config as at start-up, the attitude keeps its last
        value with the initial attitude uncertainty, and the position keeps its value with
        its last covariance plus the initial one; the sensor errors and calibration states keep
        their values with their initial stds. The vehicle may have stopped or driven on at its
        last speed (or anything between): the velocity's variance grows by that speed squared per
        axis and the position's by the distance it covers in the gap (restarted at rest with the
        initial 0.1 m/s, a car at 116 m/s was 43 sigma off its truth after a 10 s gap). Static
        levelling is not repeated: the IMU may be moving now.
        """
        x_last, p_pos_last, gap_s = self._restart_from
        c = self.config
        v_e = np.asarray(c.initial_velocity_enu_m_s) @ self.c_en.T
        state, position = self.model.layout.state, self.model.layout.error.r_e
        sensor_errors = x_last[..., state.sensor_errors] if "sensor_errors" in state else None
        self.initialize(t, x_last[..., state.r_e], v_e, x_last[..., state.q_eb], accel_b, gyro_b,
                        sensor_errors, point="imu")
        if "calibration" in state:  # kept, as the sensor errors are, with their prior std again
            self.x[..., state.calibration] = x_last[..., state.calibration]
        self.p[..., position, position] += p_pos_last
        speed2 = np.sum(x_last[..., state.v_e] ** 2, axis=-1)[..., None, None] * np.eye(3)
        velocity = self.model.layout.error.v_e
        self.p[..., velocity, velocity] += speed2
        self.p[..., position, position] += speed2 * gap_s**2


    @property
    def health(self) -> str:
        """``consistent`` or ``in_doubt`` (:data:`~sins_ukf_core.health.HEALTH_STATES`)."""
        return self.gate.health.status

    @property
    def health_counters(self) -> dict[str, int]:
        """The monitor's decisions (:data:`~sins_ukf_core.health.HEALTH_EVENTS`) and the ceilings' count."""
        return dict(self.gate.health.counters) | {"ceiling_applied": self.ceilings.applied}

    def _health_check(self) -> None:
        """After an update: re-initialise the filters the monitor found in doubt for too long."""
        due = self.gate.health.state.reinit_due  # one filter's a Python bool (:mod:`.masks`)
        if self.x is not None and (due if type(due) is bool else np.count_nonzero(due)):
            self._reinitialise_by_health()

    def _reinitialise_by_health(self) -> None:
        """The health monitor's last resort (:mod:`.health`): the filters it found in doubt for
        ``health_reinit_s`` restart from what is there, at the newest reading's stamp.

        Position: the latest fix with its covariance (and the antenna's lever arm in it, as the
        first fix). Velocity: :meth:`_velocity_for_restart`. Attitude: roll and pitch from the mean
        specific force of the kept readings (the history; :meth:`_restart_tilt`: less a ground
        vehicle's own acceleration where it is known), with the initial roll and pitch stds when
        they are quasi-static (their mean rate below ``gravity_tilt_rate_tolerance_rad_s``, their
        mean ``|f|`` within ``gravity_tilt_accel_tolerance_m_s2`` and three turn-on biases of g,
        the restart's speed below ``course_min_speed_m_s`` or three of its stds), else
        ``health_unknown_angle_std_deg`` (the diverged estimate's are worth less than gravity seen
        through the motion); the heading from the GNSS course when the velocity is faster than
        ``course_min_speed_m_s`` on a ground vehicle (``heading_from_course`` or ``nhc_enabled``);
        each angle not measured kept with ``health_unknown_angle_std_deg``. Sensor errors: zero (a
        burst the bias states absorbed is not kept), their initial stds. The other filters of a
        batch keep their state. Longer than 60 lines because each block's choice is made here, in
        the order the docstring gives them, beside its reason.
        """
        health = self.gate.health
        due, fixes = health.state.reinit_due, health.state.fixes
        if not fixes:
            return
        c, x_old, p_old = self.config, self.x, self.p
        fix_e, c_ne = fix_of(fixes[-1])
        c_en = np.swapaxes(c_ne, -1, -2)
        lever = float(np.linalg.norm(self.aiding.gnss_position.lever_arm_b_m))
        position_cov = symmetrize(c_en @ fixes[-1].r @ c_ne) + lever**2 * np.eye(3)
        v_e, velocity_cov, v_enu = self._velocity_for_restart(fixes, c_en)
        readings = self._kept_readings()
        # Quasi-static over the kept readings, judged on their means (each MEMS reading's noise alone
        # passes the rate tolerance: the ADIS16354's 0.025 rad/s per axis made no still window still),
        # |f| allowed the accelerometer's turn-on bias besides (a simulated ADIS16354 at rest read
        # 10.03 m/s^2), and not moving by the GNSS velocity (an accelerating car's |f| is g's too).
        mean_f, mean_w = readings[..., :3].mean(axis=0), readings[..., 3:].mean(axis=0)
        bias_m_s2 = 3.0 * np.sqrt(3.0) * c.initial_accel_bias_std_m_s2
        speed_limit = np.maximum(c.course_min_speed_m_s, 3.0 * np.sqrt(np.trace(velocity_cov, 0, -2, -1)))
        still = ((np.linalg.norm(mean_w, axis=-1) < c.gravity_tilt_rate_tolerance_rad_s)
                 & (np.abs(np.linalg.norm(mean_f, axis=-1) - STANDARD_GRAVITY_M_S2)
                    < c.gravity_tilt_accel_tolerance_m_s2 + bias_m_s2)
                 & (np.linalg.norm(v_e, axis=-1) <= speed_limit))
        rpy = quat.to_rpy(quat.multiply(quat.conjugate(self.q_en), x_old[..., self.model.layout.state.q_eb]))
        unknown = c.health_unknown_angle_std_deg * DEG
        std_rpy = np.broadcast_to(unknown, rpy.shape).copy()
        # In motion the specific force is gravity and the acceleration, but the diverged estimate's
        # tilt is worth less (a 3 rad/s burst turned it 170 deg): gravity's, less the acceleration
        # where it is known (_restart_tilt).
        rpy[..., :2], std_rpy[..., :2] = self._restart_tilt(mean_f, mean_w, v_enu, velocity_cov, still)
        # The course is the heading only where the vehicle goes where it points: a ground vehicle
        # (heading_from_course, or the non-holonomic constraint); a flight's or a handheld device's
        # course says nothing of its yaw (on the paper's flight it turned filters tens of degrees off).
        if v_enu is not None and (c.heading_from_course or c.nhc_enabled):
            course, course_std = course_over_ground(v_enu, float(np.sqrt(np.max(velocity_cov))))
            fast = np.hypot(v_enu[..., 0], v_enu[..., 1]) > c.course_min_speed_m_s
            rpy[..., 2] = np.where(fast, course, rpy[..., 2])
            std_rpy[..., 2] = np.where(fast, course_std, unknown)
        self._restart_at(due, fix_e, position_cov, v_e, velocity_cov, rpy, std_rpy, readings[-1])
        self.p = np.where(np.asarray(due)[..., None, None], self.p, p_old)
        self.x = np.where(np.asarray(due)[..., None], self.x, x_old)
        self.gate.state = ({}, self.gate.health.state)
        self.gate.health.reinitialised()
        self.startup.heading_aligned = False

    def _restart_tilt(self, mean_f: np.ndarray, mean_w: np.ndarray, v_enu: np.ndarray | None,
                      velocity_cov: np.ndarray, still: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(roll, pitch)`` (rad, ``(..., 2)``) and their stds for a restart, from gravity: the mean
        specific force of the kept readings (``mean_f`` m/s^2, ``mean_w`` rad/s, base_link axes) less
        the vehicle's own acceleration where it is known.

        Still: the initial roll and pitch stds. A ground vehicle moving faster than
        ``course_min_speed_m_s`` (``heading_from_course`` or ``nhc_enabled``: its velocity is along
        its x axis, ``v_b = (u, 0, 0)``) accelerates by ``a_b = (du/dt, w_z u, -w_y u)``: ``u`` and
        ``du/dt`` from :meth:`_speed_rate` (GNSS velocities, else the wheel's speeds), the turn from
        the gyro's mean rate; roll and pitch get the initial stds and their acceleration's over g
        (the speed's std times the turn rate and the gyro's turn-on bias times the speed; the speed
        change's std). Any other restart in motion: gravity alone, ``health_unknown_angle_std_deg``
        (the fixes' polynomial speed, 3.8 m/s uncertain, with no speed change: tried, taking out
        the turn alone did not shorten the wheel cases' transients).
        Measured (1 s gyro burst driving at 15 m/s with GNSS velocity, seeds 1 and 2): left in, the
        turn's 2.2 m/s^2 tilted the restart 13 deg; its 60 deg std made the first velocity update
        after it a sigma-point step far outside the linear range, which left the tilt 1-6 deg off
        with a std of 1.4 deg and the truth outside 3 sigma for 11-17 s more. With wheel speed and
        fixes only (seed 1): 19.7 deg off with a std of 18 deg before, 0.9 deg with 1.6 now.
        """
        c = self.config
        unknown = c.health_unknown_angle_std_deg * DEG
        levelled_std = np.asarray(c.initial_attitude_std_deg[:2]) * DEG
        std = np.where(still[..., None], levelled_std, unknown) + np.zeros(mean_f.shape[:-1] + (2,))
        up_b = np.array(mean_f, dtype=float)
        known = self._speed_rate(v_enu, velocity_cov)
        if known is not None and (c.heading_from_course or c.nhc_enabled):
            speed, speed_std, rate, rate_std = known
            moving = ~still & (np.abs(speed) > c.course_min_speed_m_s)
            a_b = np.stack(np.broadcast_arrays(rate, mean_w[..., 2] * speed, -mean_w[..., 1] * speed),
                           axis=-1)
            up_b -= np.where(moving[..., None], a_b, 0.0)
            turn_std = np.hypot(mean_w[..., 2] * speed_std, speed * c.initial_gyro_bias_std_rad_s)
            g = STANDARD_GRAVITY_M_S2
            known_std = np.stack(np.broadcast_arrays(np.hypot(levelled_std[0], turn_std / g),
                                                     np.hypot(levelled_std[1], rate_std / g)), axis=-1)
            std = np.where(moving[..., None], known_std, std)
        levelled = np.stack((np.arctan2(up_b[..., 1], up_b[..., 2]),
                             np.arctan2(-up_b[..., 0], np.hypot(up_b[..., 1], up_b[..., 2]))), axis=-1)
        return levelled, std

    def _speed_rate(self, v_enu: np.ndarray | None, velocity_cov: np.ndarray) -> tuple | None:
        """``(u, its std, du/dt, its std)`` (m/s, m/s^2) of a restart in motion: from the last two
        GNSS velocities when both are no older than ``health_reinit_s`` (``u`` the restart's
        velocity ``v_enu``'s speed, its std from ``velocity_cov``); else from the wheel's forward
        speeds of the last ``history_s`` (the newest, and its change since the oldest); else None."""
        state, limit = self.gate.health.state, self.config.health_reinit_s
        last, before = state.velocity, state.previous_velocity
        if (v_enu is not None and last is not None and before is not None and self.t - before.t <= limit
                and last.t > before.t):
            dt = last.t - before.t
            rate = (np.linalg.norm(last.y, axis=-1) - np.linalg.norm(before.y, axis=-1)) / dt
            return (np.linalg.norm(v_enu, axis=-1), float(np.sqrt(np.max(velocity_cov))), rate,
                    float(np.sqrt(np.max(last.r) + np.max(before.r))) / dt)
        wheel = state.wheel_speeds
        if len(wheel) < 2 or self.t - wheel[-1][0] > limit or not wheel[-1][0] > wheel[0][0]:
            return None
        (t0, u0, var0), (t1, u1, var1) = wheel[0], wheel[-1]
        return u1, np.sqrt(var1), (u1 - u0) / (t1 - t0), np.sqrt(var0 + var1) / (t1 - t0)

    def _restart_at(self, due: np.ndarray, r_e: np.ndarray, position_cov: np.ndarray, v_e: np.ndarray,
                    velocity_cov: np.ndarray, rpy: np.ndarray, std_rpy: np.ndarray,
                    reading: np.ndarray) -> None:
        """:meth:`initialize` at the IMU's point with these blocks (ECEF, ENU angles, their covariances)."""
        layout = self.model.multiplicative_layout
        std = self.default_std()
        covariance = np.array(np.broadcast_to(np.diag(std**2), self.batch_shape + (len(std),) * 2))
        covariance[..., layout.error.r_e, layout.error.r_e] = position_cov
        covariance[..., layout.error.v_e, layout.error.v_e] = velocity_cov
        attitude = layout.error.q_eb
        covariance[..., attitude, attitude] = 0.0
        covariance[..., attitude, attitude] += std_rpy[..., :, None] ** 2 * np.eye(3)
        q_eb = quat.multiply(self.q_en, quat.from_rpy(rpy[..., 0], rpy[..., 1], rpy[..., 2]))
        self.initialize(self.t, r_e, v_e, q_eb, reading[..., :3], reading[..., 3:], covariance=covariance,
                        point="imu")

    def _velocity_for_restart(self, fixes: tuple, c_en: np.ndarray
                              ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """``(v_e, its covariance, v_enu or None)`` for a restart: the last GNSS velocity if it is no
        older than ``health_reinit_s``; else the velocity at the last fix of the polynomial through the
        last fixes (up to three, spanning no more than ``health_reinit_s``); else the estimate's own,
        ``health_velocity_std_m_s``."""
        c, velocity = self.config, self.gate.health.state.velocity
        if velocity is not None and self.t - velocity.t <= c.health_reinit_s:
            c_en_v = np.swapaxes(velocity.predict.keywords["c_ne"], -1, -2)
            return (np.einsum("...ij,...j->...i", c_en_v, velocity.y),
                    symmetrize(c_en_v @ velocity.r @ np.swapaxes(c_en_v, -1, -2)), velocity.y)
        times = [fix.t for fix in fixes]
        distinct = len(set(times)) == len(times)
        if len(fixes) >= 2 and distinct and 0.0 < times[-1] - times[0] <= c.health_reinit_s:
            # The derivative at the last fix of the polynomial through the fixes (a line through two, a
            # parabola through three: exact under a constant acceleration, where two fixes' difference
            # is the velocity of their midpoint, 10 m/s off at 20 m/s^2 a second apart). Each fix's
            # weight w_i, so the covariance is sum w_i^2 R_i, plus the initial velocity variance for
            # what the polynomial leaves out.
            weights = _derivative_weights(np.asarray(times))
            v_e = sum(w * fix_of(fix)[0] for w, fix in zip(weights, fixes, strict=True))
            cov_enu = (sum(w**2 * fix.r for w, fix in zip(weights, fixes, strict=True))
                       + c.initial_velocity_std_m_s**2 * np.eye(3))
            v_enu = np.einsum("...ji,...j->...i", c_en, v_e)
            return v_e, symmetrize(c_en @ cov_enu @ np.swapaxes(c_en, -1, -2)), v_enu
        v_e = self.x[..., self.model.layout.state.v_e]
        return v_e, np.broadcast_to(c.health_velocity_std_m_s**2 * np.eye(3), v_e.shape + (3,)), None

    def _kept_readings(self) -> np.ndarray:
        """``(k, ..., 6)`` the readings of the history (base_link axes), or the state's last one."""
        if self.timeline.steps:
            shape = self.batch_shape + (6,)
            return np.stack([np.broadcast_to(step.y, shape) for step in self.timeline.steps])
        state = self.model.layout.state
        if "reading" in state:
            return self.x[None, ..., state.reading]
        return np.concatenate((self.x[None, ..., state.f_b], self.x[None, ..., state.w_ib_b]), axis=-1)

    # --- heading alignment -------------------------------------------------------------
    def align_heading(self, yaw_rad: np.ndarray, std_rad: np.ndarray) -> None:
        """Turn the estimate about the local vertical to the yaw ``yaw_rad`` (ENU, rad) with std
        ``std_rad`` (rad) (:func:`~sins_ukf_core.measurements.heading.turned_to_heading`). Clears
        the history: a replay from before would undo it."""
        if self.x is None:
            raise RuntimeError("the estimator is not initialised yet")
        self._set_aligned(*turned_to_heading(self.model, self.x, self.p, yaw_rad, std_rad))

    def _set_aligned(self, x: np.ndarray, p: np.ndarray) -> None:
        self.x, self.p = x, p
        self.timeline.steps.clear()
        self.startup.heading_aligned = True

    def _align_to(self, obs: Observation) -> FuseResult:
        """The first yaw measurement at the newest reading's stamp (``heading_align_first``), one that
        says where the yaw is (variance below :data:`~sins_ukf_core.startup.ALIGNING_YAW_VARIANCE_RAD2`): the
        estimate turned to it as :meth:`align_heading` turns it, nothing updated (the turn is what an
        update from a far larger variance gives; updating as well would count the measurement twice)."""
        self._set_aligned(*turned_to_observed_heading(self.model, self.x, self.p, obs))
        self.aiding_counters[obs.key]["aligned"] += 1
        return FuseResult("aligned")

    def _fuse_aligning(self, obs: Observation) -> FuseResult:
        """A GNSS velocity before the heading is aligned (``heading_from_course``): fast enough, its
        course turns the heading once (:meth:`align_heading`), then it is fused as any other. The
        turn clears the history (a replay would undo it), so a late one cannot follow it: it is
        ``aligned``. One whose update is refused or gated at once turns nothing: the state, history
        and gate are as they were, and the next one may align (a pending one's turn stays: its update
        is decided later)."""
        yaw, std = course_over_ground(obs.y, float(np.sqrt(np.max(np.diagonal(obs.r, 0, -2, -1)))))
        if not np.all(np.hypot(obs.y[..., 0], obs.y[..., 1]) > self.config.course_min_speed_m_s):
            return self._fuse_checked(obs)
        before = self.x, self.p, deque(self.timeline.steps), self.gate.state
        self.align_heading(yaw, std)
        if obs.t < self.t:
            self.aiding_counters[obs.key]["aligned"] += 1
            return FuseResult("aligned")
        result = self._fuse_checked(obs)
        if result.status in ("rejected", "gated"):
            self.x, self.p, self.timeline.steps, self.gate.state = before
            self.startup.heading_aligned = False
        return result


def _derivative_weights(t: np.ndarray) -> np.ndarray:
    """``w`` with ``sum w_i r_i`` the derivative at ``t[-1]`` of the Lagrange polynomial through the
    points ``(t_i, r_i)`` (distinct stamps, s; weights 1/s)."""
    weights = np.empty(len(t))
    for i in range(len(t)):
        others = np.delete(t, i)
        # d/dt prod_j (t - t_j) / (t_i - t_j) at t[-1]
        denominator = np.prod(t[i] - others)
        weights[i] = sum(np.prod(np.delete(t[-1] - others, k)) for k in range(len(others))) / denominator
    return weights
