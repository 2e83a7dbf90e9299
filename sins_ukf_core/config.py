"""The estimator's configuration: one flat parameter set that YAML files and ROS parameters map onto 1:1.

Every field is a :func:`~sins_ukf_core.parameters.parameter`: its unit in its name, default,
description, range or choices and when a change takes effect, written once here; the checks,
the ROS declarations and the manual in ``params/estimator.yaml`` come from it. An unknown key
or an out-of-range value is an error naming it; a config that exists is valid.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from .mechanization.integrate import SCHEMES as INTEGRATORS
from .parameters import ConfigError, ParameterSet, parameter
from .state import ATTITUDE_TREATMENTS, IMU_ROLES, STATE_SIZES, STATES_BY_IMU_ROLE

INIT_MODES = ("explicit", "static_levelling")
STEP_BACKENDS = ("auto", "numpy")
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
class EstimatorConfig(ParameterSet):
    """Configuration of :class:`sins_ukf_core.estimator.Estimator` (see ``params/estimator.yaml``)."""

    family: ClassVar[str] = "estimator"

    # Filter structure
    imu_role: str = parameter("input",
        "input: the readings drive the strapdown mechanization and an error-state filter estimates "
        "its errors (15 or 21 states, as production INS do); measurement: the paper's filter, the "
        "readings are measurements of specific-force and rate states (16 or 28 states)",
        choices=IMU_ROLES)
    states: int = parameter(
        21,
        "imu_role input: 15 [r, v, q, b_a, b_g] or 21 (adds accelerometer/gyro scale factors); "
        "imu_role measurement: 16 [r, v, q, f, w] (ideal sensors: overconfident on a real one) or 28 "
        "(adds scale factors and biases)", choices=STATE_SIZES)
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
        "initial position std per axis, m", 0.0, 1e7)
    initial_velocity_std_m_s: float = parameter(0.1,
        "initial velocity std per axis, m/s", 0.0, 1e4)
    initial_attitude_std_deg: list[float] = parameter([1.0, 1.0, 5.0],
        "initial attitude error std about body x, y, z, deg", 0.0, 180.0, length=3)
    initial_scale_factor_std: float = parameter(0.01,
        "21 and 28 states: initial scale-factor error std (fraction, 0.01 = 1 %)", 0.0, 1.0)
    initial_accel_bias_std_m_s2: float = parameter(0.1,
        "15, 21 and 28 states: initial accelerometer bias std, m/s^2", 0.0, 100.0)
    initial_gyro_bias_std_rad_s: float = parameter(0.01,
        "15, 21 and 28 states: initial gyro bias std, rad/s", 0.0, 10.0)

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
    accel_bias_random_walk_m_s2_per_sqrt_s: float = parameter(1e-4,
        "15, 21 and 28 states: accelerometer bias random walk, m/s^2/sqrt(s)", 0.0, 10.0, when="runtime")
    gyro_bias_random_walk_rad_s_per_sqrt_s: float = parameter(1e-5,
        "15, 21 and 28 states: gyro bias random walk, rad/s/sqrt(s)", 0.0, 1.0, when="runtime")

    # Measurement noise
    accel_noise_std_m_s2: float = parameter(0.073,
        "std of one accelerometer reading at the IMU output rate (density x sqrt(rate)), m/s^2 "
        "(the default: the ADIS16354 at 819.2 Hz)",
        MIN_ACCEL_NOISE_STD_M_S2, 1e3, when="runtime")
    gyro_noise_std_rad_s: float = parameter(0.025,
        "std of one gyro reading at the IMU output rate, rad/s (the default: the ADIS16354 at 819.2 Hz)",
        MIN_GYRO_NOISE_STD_RAD_S, 1e2, when="runtime")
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

    def validate(self) -> None:
        """``states`` must be one of the formulation's (``imu_role``), and one message may cost at
        most ``MAX_SUBSTEPS_PER_GAP`` sub-steps (``max_gap_s`` with ``max_step_s``); each parameter
        on its own is checked by its specification."""
        allowed = STATES_BY_IMU_ROLE[self.imu_role]
        if self.states not in allowed:
            others = "; ".join(f"imu_role {role} takes {' or '.join(map(str, counts))}"
                               for role, counts in STATES_BY_IMU_ROLE.items() if role != self.imu_role)
            raise ConfigError(f"states: {self.states!r} is not a count of imu_role {self.imu_role!r}, which "
                              f"takes {' or '.join(map(str, allowed))} ({others})")
        substeps = self.max_gap_s / self.max_step_s
        if substeps > MAX_SUBSTEPS_PER_GAP:
            raise ConfigError(f"max_gap_s: {self.max_gap_s!r} with max_step_s {self.max_step_s!r} lets one "
                              f"message cost {substeps:.0f} filter sub-steps (at most "
                              f"{MAX_SUBSTEPS_PER_GAP}): lower max_gap_s or raise max_step_s")
