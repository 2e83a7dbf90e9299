"""The estimator's configuration: one flat parameter set that YAML files and ROS parameters map onto 1:1.

Every field is a :func:`~sins_ukf_core.parameters.parameter`: its unit in its name, default,
description, range or choices and when a change takes effect, written once here; the checks,
the ROS declarations and the manual in ``params/estimator.yaml`` come from it. An unknown key
or an out-of-range value is an error naming it; a config that exists is valid.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from .imu_grades import IMU_GRADES
from .mechanization.integrate import IMU_OUTPUTS
from .mechanization.integrate import SCHEMES as INTEGRATORS
from .parameters import ConfigError, parameter
from .self_aiding_parameters import SelfAidingParameters
from .state import ATTITUDE_TREATMENTS, IMU_ROLES, STATE_SIZES, STATES_BY_IMU_ROLE

INIT_MODES = ("explicit", "static_levelling")
POSITION_SOURCES = ("config", "first_fix")
COVARIANCE_POLICIES = ("reject", "clamp")
STEP_BACKENDS = ("auto", "numpy")
GRAVITY_CONTINUOUS_MODES = ("auto", "always", "never")
"""``gravity_continuous_mode`` (not on/off: YAML 1.1 reads those as booleans)."""
STATIONARY_SIZINGS = ("noise", "given")
SATURATION_POLICIES = ("hold", "inflate")
MIN_ACCEL_NOISE_STD_M_S2 = 1e-6
MIN_GYRO_NOISE_STD_RAD_S = 1e-8
"""The most precise readings the filter accepts (std per reading): far below any MEMS or tactical
IMU, and far enough above zero that the state's variance stays resolvable beside the others in
double precision (a gyro variance of 3e-24 made the covariance numerically singular)."""
MAX_SUBSTEPS_PER_GAP = 10_000
"""Most sub-steps one reading may cost (``max_gap_s / max_step_s``): the filter sub-steps every gap
up to ``max_gap_s`` in steps of ``max_step_s``, about 0.2 ms each, so a gap just under 3600 s at
``max_step_s`` = 0.01 s held one reading for 64 s (measured); a node must not stall like that."""


@dataclass(frozen=True)
class EstimatorConfig(SelfAidingParameters):
    """Configuration of :class:`sins_ukf_core.estimator.Estimator` (see ``params/estimator.yaml``); its bases'
    rows are its own: :mod:`.self_aiding_parameters`' and :class:`~.calibration.CalibrationParameters`'."""

    family: ClassVar[str] = "estimator"
    renamed: ClassVar[dict[str, str]] = {"states": "filter_states"}  # a count of different things per role

    # Filter structure
    imu_role: str = parameter("input",
        "input: the readings drive the strapdown mechanization and an error-state filter estimates "
        "its errors (15 or 21 states, as production INS do); measurement: the paper's filter, the "
        "readings are measurements of specific-force and rate states (16 or 28 states)",
        choices=IMU_ROLES)
    filter_states: int = parameter(
        21,
        "the filter's states by their count (formerly states): imu_role input, its error states: 15 [r, v, "
        "q, b_a, b_g] or 21 (adds accelerometer/gyro scale factors); imu_role measurement, its state "
        "components: 16 [r, v, q, f, w] (ideal sensors: overconfident on a real one) or 28 (adds scale "
        "factors and biases)", choices=STATE_SIZES)
    attitude: str = parameter("multiplicative",
        "attitude treatment in the sigma points: multiplicative (3-parameter error) or additive "
        "(the paper's quaternion components)", choices=ATTITUDE_TREATMENTS)
    integrator: str = parameter("second_order",
        "second_order: each interval with the two readings that bound it (coning, sculling; second "
        "order in dt); rk4: classical RK4 with the same readings; study: the paper's (the previous "
        "reading held, RK4 quaternion, Euler velocity and position; first order, one sample late)",
        choices=INTEGRATORS)
    sensor_errors_from_imu: bool = parameter(False,
        "imu_role measurement, 28 states: let the IMU readings move the sensor-error estimates (the "
        "paper's filter; unobservable from the readings, they drift under fast motion); false: they "
        "are consider states that only aiding moves")
    ukf_alpha: float = parameter(1.0, "unscented transform spread alpha", 1e-4, 10.0)
    ukf_beta: float = parameter(2.0,
        "unscented transform prior-knowledge beta", 0.0, 10.0)
    ukf_kappa: float = parameter(0.0, "unscented transform secondary scaling kappa", -10.0, 100.0)
    step_backend: str = parameter("auto",
        "auto: the compiled filter step (numba) where it is installed and covers the configuration "
        "(every one but integrator rk4), else the numpy one (the node's start-up line and "
        "diagnostics say which runs, and why); numpy: always the numpy reference (the same results "
        "to rounding, several times slower)",
        choices=STEP_BACKENDS)
    imu_output: str = parameter("sampled",
        "sampled: each reading is the rate and specific force at its stamp; interval_mean: their means "
        "over the interval that ends at the stamp (an IMU that outputs delta-angles and "
        "delta-velocities over dt, or averages internally; taken as samples they act half a reading "
        "late): needs integrator second_order or rk4", choices=IMU_OUTPUTS)

    # Initialisation
    init_mode: str = parameter("explicit",
        "explicit: from the initial_* values; static_levelling: roll and pitch from the mean of "
        "the first levelling_samples accelerometer readings (the IMU must be still), yaw from "
        "initial_rpy_deg", choices=INIT_MODES)
    levelling_samples: int = parameter(100,
        "readings averaged by static levelling", 1, 1_000_000)
    initial_latitude_deg: float = parameter(55.0,
        "geodetic latitude of the start point, deg (also the ENU frame origin; the default is the "
        "replay node's default start point)", -90.0, 90.0)
    initial_longitude_deg: float = parameter(37.0,
        "longitude of the start point, deg", -180.0, 180.0)
    initial_height_m: float = parameter(200.0,
        "ellipsoidal height of the start point, m", -1e4, 1e7)
    initial_velocity_enu_m_s: list[float] = parameter([0.0, 0.0, 0.0],
        "initial velocity in the ENU frame, m/s", -1e4, 1e4, length=3)
    initial_rpy_deg: list[float] = parameter([0.0, 0.0, 0.0],
        "initial roll, pitch, yaw of the body in ENU, deg (REP 103: yaw anticlockwise from East)",
        -360.0, 360.0, length=3)
    initial_position_std_m: float = parameter(1.0,
        "initial position std per axis, m (at most 1e5: a start known only to 1e7 m, beyond the "
        "Earth's radius, puts sigma points thousands of km off the surface the gravity model is for)",
        0.0, 1e5)
    initial_velocity_std_m_s: float = parameter(0.1,
        "initial velocity std per axis, m/s", 0.0, 1e4)
    initial_attitude_std_deg: list[float] = parameter([1.0, 1.0, 5.0],
        "initial attitude error std about body x, y, z, deg", 0.0, 180.0, length=3)
    # The IMU: its figures are the defaults of the sensor-error priors, bias random walks and noises
    imu_profile: str = parameter("adis16354",
        "the IMU whose data-sheet figures the sensor-error priors (turn-on biases, scale factors), "
        "the bias random walks (in-run bias instability) and the reading noises (noise densities at "
        "the profile's rate) default from; each of those set explicitly wins (the profiles' figures "
        "and sources: sins_ukf_core/imu_grades.py)", choices=tuple(IMU_GRADES), when="startup")
    initial_scale_factor_std: float = parameter(None,
        "21 and 28 states: initial scale-factor error std (fraction, 0.01 = 1 %; the profile's larger "
        "of its accelerometer and gyro scale-factor errors)", 0.0, 1.0, default_from="imu_profile",
        kind=float)
    initial_accel_bias_std_m_s2: float = parameter(None,
        "15, 21 and 28 states: initial accelerometer bias std (the profile's turn-on bias), m/s^2",
        0.0, 100.0, default_from="imu_profile", kind=float)
    initial_gyro_bias_std_rad_s: float = parameter(None,
        "15, 21 and 28 states: initial gyro bias std (the profile's turn-on bias), rad/s; also the "
        "least std static levelling leaves on the gyro biases", 0.0, 10.0, default_from="imu_profile",
        kind=float)

    # Process noise (continuous densities)
    specific_force_random_walk_m_s2_per_sqrt_s: float = parameter(0.5,
        "imu_role measurement: random walk of the specific-force state (how fast true f_b may change), "
        "m/s^2/sqrt(s)",
        0.0, 1e4, when="runtime")
    angular_rate_random_walk_rad_s_per_sqrt_s: float = parameter(0.05,
        "imu_role measurement: random walk of the angular-rate state, rad/s/sqrt(s)", 0.0, 1e3,
        when="runtime")
    velocity_random_walk_m_s_per_sqrt_s: float = parameter(0.0,
        "extra velocity noise for unmodelled effects, m/s/sqrt(s)", 0.0, 1e3, when="runtime")
    attitude_random_walk_rad_per_sqrt_s: float = parameter(0.0,
        "extra attitude noise for unmodelled effects, rad/sqrt(s)", 0.0, 1.0, when="runtime")
    scale_factor_random_walk_per_sqrt_s: float = parameter(1e-6,
        "21 and 28 states: scale-factor random walk, 1/sqrt(s)", 0.0, 1.0, when="runtime")
    accel_bias_random_walk_m_s2_per_sqrt_s: float = parameter(None,
        "15, 21 and 28 states: accelerometer bias random walk (the profile's in-run bias instability "
        "sigma as a Gauss-Markov process of correlation time tau: sigma sqrt(2 / tau)), m/s^2/sqrt(s)",
        0.0, 10.0, when="runtime", default_from="imu_profile", kind=float)
    gyro_bias_random_walk_rad_s_per_sqrt_s: float = parameter(None,
        "15, 21 and 28 states: gyro bias random walk (from the profile as the accelerometer's), "
        "rad/s/sqrt(s)", 0.0, 1.0, when="runtime", default_from="imu_profile", kind=float)

    # Measurement noise
    accel_noise_std_m_s2: float = parameter(None,
        "std of one accelerometer reading at the IMU output rate (density x sqrt(rate): the "
        "profile's density at the profile's rate, e.g. the ADIS16354's at 819.2 Hz; at another rate "
        "set it), m/s^2", MIN_ACCEL_NOISE_STD_M_S2, 1e3, when="runtime", default_from="imu_profile",
        kind=float)
    gyro_noise_std_rad_s: float = parameter(None,
        "std of one gyro reading at the IMU output rate (as the accelerometer's), rad/s",
        MIN_GYRO_NOISE_STD_RAD_S, 1e2, when="runtime", default_from="imu_profile", kind=float)
    accel_range_m_s2: float = parameter(160.0,
        "a reading with any accelerometer axis at or beyond this is saturated: predict only, m/s^2",
        1e-3, 1e6, when="runtime")
    gyro_range_rad_s: float = parameter(35.0,
        "a reading with any gyro axis at or beyond this is saturated: predict only, rad/s",
        1e-3, 1e4, when="runtime")

    # Timing
    max_step_s: float = parameter(0.05,
        "longer intervals are predicted in equal sub-steps no longer than this, s", 1e-5, 10.0,
        when="runtime")
    max_gap_s: float = parameter(1.0,
        "a gap longer than this re-initialises the filter at its last position, s", 1e-4, 3600.0,
        when="runtime")
    clock_jump_s: float = parameter(1.0,
        "an IMU reading stamped more than this ahead of the newest or behind it is held as a suspected "
        "clock jump until the next clock_confirm_readings decide: refused (clock_jump) if they go on "
        "with the old timeline; if they go on with the new one, a clock step is re-based (clock_rebased: "
        "the state kept, nothing propagated over the jump) and a true gap stepped (re-initialised beyond "
        "max_gap_s); a forward jump is a true gap when the arrival clock advanced across it too, when the "
        "stamps ran more than twice as fast as the arrivals (a burst, a bag played fast) or when no "
        "arrival times are given; backward ones are clock steps. Closer behind: stale_stamp. An aiding "
        "stamp this far beyond its window (history_s behind, max(history_s, max_gap_s) ahead) is refused "
        "as clock_jump, and its source re-based once clock_confirm_readings in a row agree, s",
        1e-3, 3600.0, when="runtime")
    clock_confirm_readings: int = parameter(3,
        "readings that decide a suspected IMU clock jump (and aiding observations in a row that re-base "
        "a source's clock); each holds the filter's output back by one reading while a jump is in "
        "doubt", 1, 1000, when="runtime")

    # IMU mounting
    imu_rotation_rpy_deg: list[float] = parameter([0.0, 0.0, 0.0],
        "rotation of the IMU's axes in base_link's: roll, pitch, yaw (deg, applied yaw first as in "
        "initial_rpy_deg); readings are turned into base_link axes, so the attitude published is "
        "base_link's (e.g. 180 0 0 for an IMU mounted z down under an FLU base_link)",
        -360.0, 360.0, length=3)
    imu_lever_arm_m: list[float] = parameter([0.0, 0.0, 0.0],
        "the IMU's position in base_link axes from base_link's origin, m; the filter's state is the "
        "IMU's point, every output (position, velocity, their covariances) and the configured start "
        "are base_link's origin", -100.0, 100.0, length=3)

    # Input validation (sins_ukf_core.validation)
    covariance_policy: str = parameter("reject",
        "a covariance from a message or a caller whose stds fall outside their sensor's bounds (the "
        "range its configured std may take: a GNSS fix 1e-3 to 1e4 m, a velocity 1e-4 to 1e3 m/s, a "
        "heading 1e-3 to 180 deg, an IMU reading 1e-6 to 1e3 m/s^2 and 1e-8 to 1e2 rad/s): reject "
        "refuses it (bad_covariance); clamp sets each std outside to the bound it crossed, keeping "
        "the correlations, and counts clamped. One that is not finite, not symmetric or not positive "
        "definite is refused either way", choices=COVARIANCE_POLICIES, when="runtime")
    fix_height_range_m: list[float] = parameter([-1000.0, 20000.0],
        "lowest and highest ellipsoidal height of a GNSS fix, m: one outside, or at a latitude beyond "
        "+-90 deg or longitude beyond +-180 deg, is refused (out_of_range) before it may be fused or "
        "become the datum or the start (the default: below the Dead Sea shore's -430 m less the geoid's "
        "-106 m, above any ground vehicle or airliner)", -1e4, 1e7, length=2, when="runtime")

    # Aiding: timing and robustness
    history_s: float = parameter(1.0,
        "an aiding measurement stamped up to this much older than the newest IMU reading is applied "
        "at its own time (the readings since are run again from the state kept then); older ones "
        "are refused as too_old (0 keeps no history); one stamped ahead of the IMU waits for it, "
        "up to this or max_gap_s, whichever is longer (further: too_new), s", 0.0, 10.0)
    gating_probability: float = parameter(0.9995,
        "a GNSS or heading update is refused (gated) when its innovation's squared Mahalanobis "
        "distance exceeds the chi-square quantile of this probability for its dimension (0.9995: 3 "
        "dof at 17.7); 1 disables the gate", 0.5, 1.0, when="runtime")
    wheel_gating_probability: float = parameter(0.9995,
        "the same for wheel odometry (slips and spins are its outliers); 1 disables the gate (as "
        "robot_localization's default, for a filter tuned loosely)", 0.5, 1.0, when="runtime")
    constraint_gating_probability: float = parameter(1.0,
        "the same for the readings' own aiding other than zero motion: gravity tilt and the "
        "non-holonomic constraint (zero velocity and rate: zero_motion_gating_probability); 1 (no "
        "gate): their detector or the vehicle model decides when they hold",
        0.5, 1.0, when="runtime")
    gate_recovery_s: float = parameter(10.0,
        "a sensor that has disagreed with the filter for this long (an update gated, and since then "
        "no innovation inside its 95 % quantile; a disagreeing sensor must be inside it to pass) is "
        "believed again: its measurements widen the covariance along the least state error that "
        "explains them until it agrees (a lasting change: the estimate, not the sensor, was wrong); "
        "outliers shorter than this are refused, s", 0.0, 3600.0, when="runtime")

    # Health: divergence detected, admitted and recovered (sins_ukf_core.health); covariance ceilings
    health_enabled: bool = parameter(True,
        "the health monitor: a sensor's forced recovery (gate_recovery_s) or its last health_window "
        "accepted innovations beyond the health_probability chi-square quantile put the filter in "
        "doubt: velocity, attitude and sensor-error covariance inflated to bounded priors, and "
        "re-initialisation from GNSS and gravity if still in doubt after health_reinit_s "
        "(docs/reliability.md); false: neither", when="runtime")
    health_window: int = parameter(20,
        "accepted innovations per sensor whose summed squared Mahalanobis distance is tested", 2, 10_000,
        when="runtime")
    health_probability: float = parameter(1.0,
        "the window is inconsistent beyond the chi-square quantile of this probability for its summed "
        "dimensions (0.999999 with 20 3-D fixes: a mean of 6.1 against 3); 1 (default) disables this "
        "test, leaving the forced recovery as the evidence: at 0.999999 it flagged the start of a "
        "heading aligned from the course and its inflation cost 3 deg of yaw",
        0.5, 1.0, when="runtime")
    health_agreements: int = parameter(5,
        "consecutive updates of one sensor inside the gate's 95 % quantile (none forced) that end a doubt",
        1, 10_000, when="runtime")
    health_refusal_run: int = parameter(3,
        "updates of a sensor that had been accepted refused by its gate this many times in a row put "
        "the filter in doubt at once (inflation, then that update forced in): an honest sensor at the "
        "0.9995 gate is refused 3 times running with probability ~1e-10; fixes at 1 Hz: 3 s",
        1, 10_000, when="runtime")
    health_reinit_s: float = parameter(10.0,
        "still in doubt this long after it began: re-initialise (position and velocity from GNSS, "
        "roll and pitch from gravity when still, heading from the GNSS course when fast enough), s",
        0.0, 3600.0, when="runtime")
    health_velocity_std_m_s: float = parameter(10.0,
        "in doubt: no velocity std per axis below this (inflation), m/s", 1e-3, 1e4, when="runtime")
    health_attitude_std_deg: float = parameter(10.0,
        "in doubt: no attitude std per axis below this (inflation; the sensor errors take their "
        "initial_* stds), deg", 1e-3, 180.0, when="runtime")
    health_unknown_angle_std_deg: float = parameter(60.0,
        "re-initialisation: std of an angle it cannot measure and keeps (heading when slower than "
        "course_min_speed_m_s; roll and pitch when not still), deg", 1e-3, 180.0, when="runtime")
    ceiling_position_std_m: float = parameter(1e7,
        "no position std per axis beyond this (a component past it is set to it and decorrelated), m",
        1e-3, 1e8, when="runtime")
    ceiling_velocity_std_m_s: float = parameter(1e4,
        "no velocity std per axis beyond this, m/s", 1e-3, 1e5, when="runtime")
    ceiling_attitude_std_deg: float = parameter(180.0,
        "no attitude std per axis beyond this, deg", 1e-3, 1e4, when="runtime")
    ceiling_accel_bias_std_m_s2: float = parameter(100.0,
        "15, 21 and 28 states: no accelerometer bias std beyond this, m/s^2", 1e-6, 1e4, when="runtime")
    ceiling_gyro_bias_std_rad_s: float = parameter(10.0,
        "15, 21 and 28 states: no gyro bias std beyond this, rad/s", 1e-8, 1e3, when="runtime")
    ceiling_scale_factor_std: float = parameter(1.0,
        "21 and 28 states: no scale-factor std beyond this (fraction)", 1e-6, 100.0, when="runtime")

    # Aiding: GNSS
    init_position: str = parameter("config",
        "config: the filter starts at initial_latitude_deg/longitude/height; first_fix: at the "
        "first GNSS fix (IMU readings wait for it), with the fix's covariance",
        choices=POSITION_SOURCES)
    datum: str = parameter("config",
        "origin of the ENU world frame: config (initial_latitude_deg/longitude/height) or first_fix",
        choices=POSITION_SOURCES)
    gnss_lever_arm_m: list[float] = parameter([0.0, 0.0, 0.0],
        "GNSS antenna position in base_link axes from base_link's origin, m", -100.0, 100.0, length=3)
    gnss_default_std_m: list[float] = parameter([2.0, 2.0, 4.0],
        "fix std East, North, Up used when the receiver gives no covariance, m", 1e-3, 1e4, length=3,
        when="runtime")
    gnss_covariance_scale: float = parameter(1.0,
        "the receiver's fix covariance is multiplied by this (receivers misstate it by 10x either way)",
        1e-4, 1e4, when="runtime")
    gnss_std_floor_m: float = parameter(0.0,
        "no fix std per axis is taken below this, m", 0.0, 1e3, when="runtime")
    gnss_time_offset_s: float = parameter(0.0,
        "added to every GNSS stamp (position and velocity) before it is applied: the receiver's "
        "epoch error against the IMU clock (positive: the fix holds where the antenna is this much "
        "later than stamped), s", -1.0, 1.0, when="runtime")
    gnss_velocity_default_std_m_s: float = parameter(0.2,
        "GNSS velocity std per axis used when the receiver gives none, m/s", 1e-4, 1e3, when="runtime")
    gnss_velocity_covariance_scale: float = parameter(1.0,
        "the GNSS velocity covariance is multiplied by this", 1e-4, 1e4, when="runtime")
    gnss_velocity_std_floor_m_s: float = parameter(0.0,
        "no GNSS velocity std per axis is taken below this, m/s", 0.0, 1e3, when="runtime")
    heading_from_course: bool = parameter(False,
        "align the heading once to the GNSS course over ground (ENU velocity) when the horizontal "
        "speed first exceeds course_min_speed_m_s (only for a vehicle that heads where it goes)",
        when="runtime")
    course_min_speed_m_s: float = parameter(3.0,
        "horizontal speed above which the course over ground aligns the heading, m/s", 0.1, 1e3,
        when="runtime")
    heading_default_std_deg: float = parameter(2.0,
        "std of a yaw measurement (dual-antenna heading, an AHRS's orientation) given without one, deg",
        1e-3, 180.0, when="runtime")
    heading_align_first: bool = parameter(True,
        "the first yaw measurement after each initialisation sets the heading (the estimate turned "
        "about the vertical to it, its std the measurement's) instead of updating it: an initial yaw "
        "far from the measured one would otherwise be gated for good", when="runtime")

    # Aiding: wheel odometry and the vehicle constraint
    wheel_lever_arm_m: list[float] = parameter([0.0, 0.0, 0.0],
        "the odometer's point (e.g. the rear axle's centre) in base_link axes from base_link's "
        "origin, m; the non-holonomic constraint holds there too", -100.0, 100.0, length=3)
    wheel_default_std_m_s: float = parameter(0.1,
        "wheel velocity std per axis used when the source gives none, m/s", 1e-4, 1e3, when="runtime")
    wheel_speed_scale: float = parameter(1.0,
        "the odometer's calibration: every wheel velocity is multiplied by this before it is applied "
        "(e.g. 1.0088 for a CAN speed reading 0.88 % low against GNSS)", 0.5, 2.0, when="runtime")
    wheel_covariance_scale: float = parameter(1.0,
        "the wheel odometry's velocity covariance is multiplied by this", 1e-4, 1e4, when="runtime")
    wheel_std_floor_m_s: float = parameter(0.0,
        "no wheel velocity std per axis is taken below this, m/s", 0.0, 1e3, when="runtime")
    nhc_enabled: bool = parameter(False,
        "ground vehicles: the non-holonomic constraint, zero lateral and vertical velocity at the "
        "wheel_lever_arm_m point, applied every nhc_interval_s while moving", when="runtime")
    nhc_std_m_s: list[float] = parameter([0.1, 0.1],
        "non-holonomic constraint std, lateral and vertical, m/s", 1e-4, 1e2, length=2, when="runtime")
    nhc_interval_s: float = parameter(0.1,
        "time between non-holonomic constraint updates, s", 1e-3, 10.0, when="runtime")

    # Aiding: stationary periods
    zupt_enabled: bool = parameter(False,
        "zero-velocity updates while the stationarity detector (SHOE, a likelihood-ratio test on "
        "specific force and rate) says the IMU is at rest", when="runtime")
    zaru_enabled: bool = parameter(False,
        "zero angular-rate updates (the window's mean gyro reading against the Earth rate) at rest: "
        "the gyro biases become observable", when="runtime")
    stationary_window: int = parameter(10,
        "readings in the stationarity detector's trailing window", 2, 10_000)
    stationary_threshold: float = parameter(3e5,
        "stationary_sizing given: SHOE threshold gamma: at rest when the statistic is below this "
        "(its mean at rest is about "
        "3 (sa^2/stationary_accel_std^2 + sg^2/stationary_gyro_std^2) for reading noises sa, sg)",
        1e-6, 1e12, when="runtime")
    stationary_accel_std_m_s2: float = parameter(0.01,
        "stationary_sizing given: the detector's accelerometer noise std sigma_a (a weight, not the "
        "reading noise), m/s^2",
        1e-6, 1e2, when="runtime")
    stationary_gyro_std_rad_s: float = parameter(0.0017,
        "stationary_sizing given: the detector's gyro noise std sigma_w (a weight), rad/s", 1e-8, 10.0,
        when="runtime")
    zupt_std_m_s: float = parameter(0.01,
        "zero-velocity update std per axis, m/s", 1e-5, 10.0, when="runtime")
    zaru_std_rad_s: float = parameter(0.001,
        "zero angular-rate update std per axis (motion the detector lets through), rad/s", 1e-8, 1.0,
        when="runtime")
    gravity_tilt_enabled: bool = parameter(False,
        "gravity as the tilt reference while quasi-static (mean |f| near g, low rate over the "
        "stationary_window), every gravity_tilt_interval_s", when="runtime")
    gravity_tilt_accel_tolerance_m_s2: float = parameter(0.1,
        "gravity_tilt_enabled: the window is quasi-static when its mean |f| is within this of g, "
        "m/s^2", 1e-4, 10.0, when="runtime")
    gravity_tilt_rate_tolerance_rad_s: float = parameter(0.05,
        "gravity_tilt_enabled: and when every rate reading of the window is below this, rad/s",
        1e-5, 10.0, when="runtime")
    gravity_tilt_std_m_s2: float = parameter(0.1,
        "gravity update std per axis (the accelerations the detector lets through), m/s^2", 1e-4,
        10.0, when="runtime")
    gravity_tilt_interval_s: float = parameter(0.1,
        "time between gravity updates, s", 1e-3, 10.0, when="runtime")
    gravity_continuous_mode: str = parameter("auto",
        "gravity as a continuous tilt reference, in motion too (the readings averaged over each "
        "gravity_continuous_interval_s, their noise growing with |f| - g, the rate and their scatter: "
        "sins_ukf_core/measurements/gravity.py): always; never; auto: on with init_mode static_levelling "
        "(an AHRS's start: a handheld device, a robot) until an absolute aiding is configured or received "
        "(init_position or datum first_fix, heading_from_course or nhc_enabled set, or since the last "
        "reset a GNSS fix, GNSS velocity or wheel velocity received), off from then on and with an "
        "explicit start (a vehicle's sustained accelerations are not gravity) or imu_role measurement "
        "(which does not follow hand motion at its default random walks). While on, it replaces the "
        "quasi-static gravity update", choices=GRAVITY_CONTINUOUS_MODES,
        when="reset")
    gravity_continuous_interval_s: float = parameter(0.02,
        "time between continuous gravity updates (the readings between them are averaged), s",
        1e-4, 10.0, when="reset")
    gravity_continuous_memory_s: float = parameter(0.2,
        "how long the motion's evidence is held and over how long successive continuous gravity "
        "updates are taken to share one acceleration (their correlated noise is multiplied by memory / "
        "interval), s", 1e-3, 100.0, when="reset")
    gravity_continuous_speed_m_s: float = parameter(0.3,
        "the speed that turns the rate into an acceleration in the continuous gravity noise (a point "
        "moving at this speed on a path turning at |w| accelerates by speed |w|), m/s", 0.0, 100.0,
        when="reset")
    gravity_continuous_floor_std_m_s2: float = parameter(0.05,
        "continuous gravity: std per axis of the accelerations the readings do not show (the least "
        "correlated noise), m/s^2", 1e-4, 10.0, when="reset")
    stationary_sizing: str = parameter("noise",
        "noise: the stationarity detector's sigma_a and sigma_w are the reading noises "
        "(accel_noise_std_m_s2, gyro_noise_std_rad_s: the profile's, or the rest noise measured) and "
        "its threshold the stationary_probability quantile of its statistic at rest with the "
        "profile's turn-on biases (initial_*_bias_std); given: stationary_threshold, "
        "stationary_accel_std_m_s2 and stationary_gyro_std_rad_s as set (a detector tuned on data, "
        "e.g. a foot's)", choices=STATIONARY_SIZINGS, when="runtime")
    stationary_probability: float = parameter(0.999,
        "stationary_sizing noise: the share of still windows the detector calls still (its "
        "threshold: this quantile of the statistic at rest)", 0.5, 0.999999, when="runtime")
    zero_motion_gating_probability: float = parameter(0.99999,
        "the gate of the zero-velocity and zero-rate updates (chi-square quantile of this "
        "probability: 3 dof at 25.9); one refused is the innovations contradicting the detector: "
        "counted contradicted, and that update is withheld (counted withheld) for the rest of the "
        "detected interval, never forced in; 1 disables the gate (the detector alone decides)",
        0.5, 1.0, when="runtime")
    stationary_adaptive_ratio: float = parameter(0.0,
        "a foot's fast gait: the stationarity threshold becomes this times the least statistic of "
        "the last stationary_adaptive_window readings (a stride's valley), no less than the "
        "threshold and no more than stationary_threshold_max; 0: a fixed threshold", 0.0, 1e6,
        when="runtime")
    stationary_adaptive_window: int = parameter(300,
        "stationary_adaptive_ratio: readings over which the valley is taken (longer than a stride)",
        1, 100_000, when="runtime")
    stationary_threshold_max: float = parameter(1e12,
        "stationary_adaptive_ratio: the adapted threshold's ceiling (continuous motion's valley "
        "rises without end)", 1e-6, 1e12, when="runtime")
    saturation_policy: str = parameter("hold",
        "a reading at or beyond accel_range_m_s2 or gyro_range_rad_s (counted saturated): hold "
        "predicts with the last good reading and makes no self-aiding update at it; inflate uses it "
        "with each clipped axis at its range, its variance raised by the range squared (a foot's "
        "heel strike clips one axis for a reading or two); neither levels the filter on it",
        choices=SATURATION_POLICIES, when="runtime")
    levelling_gyro_bias: bool = parameter(True,
        "static levelling starts the gyro bias states at the window's mean rate (less the Earth's); "
        "false: at zero with initial_gyro_bias_std_rad_s (a window too short to tell a bias from "
        "motion, a foot's 0.1 s)")

    @classmethod
    def derived_default(cls, name: str, source: str) -> float:
        """The default of a parameter that comes from ``imu_profile`` when that is ``source``."""
        return IMU_GRADES[source].estimator_defaults()[name]

    def validate(self) -> None:
        """``filter_states`` must be one of the formulation's (``imu_role``), ``fix_height_range_m`` a range,
        one message may cost at most ``MAX_SUBSTEPS_PER_GAP`` sub-steps (``max_gap_s`` with
        ``max_step_s``), and no ceiling is below its initial std; each parameter on its own is checked
        by its specification."""
        allowed = STATES_BY_IMU_ROLE[self.imu_role]
        if self.filter_states not in allowed:
            others = "; ".join(f"imu_role {role} takes {' or '.join(map(str, counts))}"
                               for role, counts in STATES_BY_IMU_ROLE.items() if role != self.imu_role)
            raise ConfigError(f"filter_states: {self.filter_states!r} is not a count of imu_role "
                              f"{self.imu_role!r}, which takes {' or '.join(map(str, allowed))} ({others})")
        if self.imu_output == "interval_mean" and self.integrator == "study":
            raise ConfigError("imu_output: interval_mean needs integrator second_order or rk4 (study holds "
                              "the start's reading, with no interval to fit the means to)")
        self.validate_calibration()
        low_m, high_m = self.fix_height_range_m
        if not low_m < high_m:
            raise ConfigError(f"fix_height_range_m: {self.fix_height_range_m!r} is not a range (lowest "
                              "first)")
        for ceiling, initial in (("ceiling_position_std_m", "initial_position_std_m"),
                                 ("ceiling_velocity_std_m_s", "initial_velocity_std_m_s"),
                                 ("ceiling_accel_bias_std_m_s2", "initial_accel_bias_std_m_s2"),
                                 ("ceiling_gyro_bias_std_rad_s", "initial_gyro_bias_std_rad_s"),
                                 ("ceiling_scale_factor_std", "initial_scale_factor_std")):
            if getattr(self, ceiling) < getattr(self, initial):
                raise ConfigError(f"{ceiling}: {getattr(self, ceiling)!r} is below {initial} "
                                  f"{getattr(self, initial)!r}: the start itself would pass the ceiling")
        if self.ceiling_attitude_std_deg < max(self.initial_attitude_std_deg):
            raise ConfigError(f"ceiling_attitude_std_deg: {self.ceiling_attitude_std_deg!r} is below "
                              f"initial_attitude_std_deg {self.initial_attitude_std_deg!r}")
        substeps = self.max_gap_s / self.max_step_s
        if substeps > MAX_SUBSTEPS_PER_GAP:
            raise ConfigError(f"max_gap_s: {self.max_gap_s!r} with max_step_s {self.max_step_s!r} lets one "
                              f"message cost {substeps:.0f} filter sub-steps (at most "
                              f"{MAX_SUBSTEPS_PER_GAP}): lower max_gap_s or raise max_step_s")
