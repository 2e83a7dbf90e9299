# The paper's Monte Carlo study (../shared/docs/paper.md, "What the study reports"): E1-E5; and E6,
# the library's two formulations (the IMU as the mechanization's input, or as the filter's
# measurement) compared on the same data.
#
#   sins-ukf-study --config params/study_paper.yaml --out docs/study
#   sins-ukf-study --experiments E1,E2 --runs 10 --duration 20      # a subset, smaller
#
# Read by sins_ukf_core.study.config (unknown keys are an error naming them). Units are in the key names.
# `study` holds what every experiment shares; an experiment may override `filter` keys and any of
# dt_s / sensors / states / sensor_error_prior, and each kind has keys of its own (below).
# Experiments are run in the order given on the command line (default: the order below); E5 reuses
# the E1-E3 batches of the same invocation.

study:
  # Monte Carlo runs per experiment (the paper: 50), all in one batch through the filter.
  runs: 50
  # Run length, s. The paper does not state it; 100 s is the issue's benchmark length (E1, 50 runs
  # of 100 s at dt = 0.01 s).
  duration_s: 100.0
  # One seed for everything: the simulator's streams (ideal and real runs of one seed share their
  # white noise) and the initial-error / calibration draws (study streams, see study/runner.py).
  seed: 20240611
  # Sampling time of E1-E3 and E5, s (the paper's knee, 10 ms).
  dt_s: 0.01
  # Per-epoch CSV rows every this many seconds (0.1 s: every 10th epoch at dt_s = 0.01, keeps
  # docs/study small; set it to dt_s for every epoch). Figures and report use every epoch.
  csv_interval_s: 0.1
  # Epochs buffered between vectorised bookkeeping passes (memory vs. Python overhead).
  chunk_epochs: 200

  # The IMU: the ADIS16354 profile, path relative to this file, with study overrides.
  imu_profile: adis16354.yaml
  imu_profile_overrides:
    # Saturation off, on purpose: the paper models noise (and eq. 7 errors), not clipping; this
    # trajectory keeps every axis inside +-1.7 g (peak |f_b| per axis 16.0 m/s^2 vs 16.67 m/s^2),
    # but turn-on bias and scale factor put the north axis a few sigma from the limit, and a
    # clipped reading turns the filter's update into predict-only: a different experiment.
    # The study counts how many real readings are at or beyond the range anyway (report.md).
    saturation: false
    # Quantisation stays on (eq. 7 plus the part's 14-bit output); the filter's R includes
    # LSB^2 / 12 in real mode.
    quantisation: true

  # "Uniformly accelerated motion in space with acceleration up to 20 m/s^2": constant ENU
  # acceleration [12, 16, 0] m/s^2 (20 m/s^2), from rest, level body facing East, no body rotation.
  # (With body rotation the 20 m/s^2 sweeps across the axes and clips a +-1.7 g part.)
  trajectory:
    type: uniform_acceleration
    lat_deg: 55.0
    lon_deg: 37.0
    h_m: 200.0
    v0_enu_m_s: [0.0, 0.0, 0.0]
    a_enu_m_s2: [12.0, 16.0, 0.0]
    rpy0_deg: [0.0, 0.0, 0.0]
    w_eb_b_rad_s: [0.0, 0.0, 0.0]

  # Motions besides the study's own (which experiments listing scenarios call `paper`), by name:
  # a `trajectory` as above, run over duration_s like it, and the `filter` keys the motion needs.
  scenarios:
    manoeuvring:
      # The library's default manoeuvre (sim/trajectory.py `Manoeuvring`); its first 100 s: rest
      # (0-20 s), accelerating to 30 m/s, a left turn at 8 deg/s (banked 23 deg), a climb and a
      # descent, then a right turn at 10 deg/s while accelerating (from 92 s; banked about 30 deg).
      # Body rates up to 15 deg/s about every axis, the specific force turning in the body: what
      # the paper's scenario (no rotation, constant f_b) lacks.
      trajectory:
        type: manoeuvring
        lat_deg: 55.0
        lon_deg: 37.0
        h_m: 200.0
      filter:
        # The measurement formulation's f_b, w_ib_b random walks must make the manoeuvres typical:
        # over the whole manoeuvre jerk up to 4.5 m/s^3 and angular acceleration up to 0.9 rad/s^2
        # over ramps of about 2 s, changes of some 9 m/s^2 and 1.8 rad/s, i.e. about q sqrt(2 s)
        # with these q (the values test/test_estimator.py settles on; the first 100 s reach less:
        # 2.3 m/s^3, 0.29 rad/s^2). The input formulation has no such states.
        specific_force_random_walk_m_s2_per_sqrt_s: 5.0
        angular_rate_random_walk_rad_s_per_sqrt_s: 1.0

  # Initial navigation errors: each run starts at the truth plus a draw from N(0, P0), and the
  # filter is given that same P0 (so NEES is meaningful). Per axis, 1 sigma.
  # f_b and w_ib_b are started from the first reading (what a real system does), which for ideal
  # sensors is exactly truth + N(0, R); their P0 follows from R and the sensor-error prior. (The
  # input formulation has no such states: it carries the first reading, its noise process noise.)
  initial_std:
    position_m: 1.0            # a good GNSS fix at the start of an outage
    velocity_m_s: 0.1
    attitude_deg: 0.1          # all three axes: a fine alignment (aided heading)

  # Sensor-error states (28; E6's 15 and 21 too), sensor_error_prior "calibrated": they start at
  # the truth (scale factors, and total bias at t = 0) plus N(0, residual^2), residual = this
  # fraction of the profile's spreads (turn-on bias (+) in-run stability, scale factor); that
  # residual is the initial std. "none": they start at zero with the full spreads as initial std.
  calibration_residual_fraction: 0.1

  # Filter settings common to all experiments (EstimatorConfig keys). R is not set here: it is
  # the simulator's per-sample noise at dt (density * sqrt(1/dt), plus LSB^2/12 in real mode).
  # E1-E5 are the paper's filter exactly (imu_role, filter_states, attitude, integrator and
  # sensor_errors_from_imu below; the library's defaults are the input formulation, 21 states,
  # multiplicative, second_order, consider states); E6 sets its own.
  filter:
    # The paper's formulation: the IMU readings are measurements of f_b, w_ib_b states.
    imu_role: measurement
    filter_states: 16
    # The paper's: the four quaternion components as ordinary sigma-point coordinates. (The
    # library default is multiplicative; E5 compares both.)
    attitude: additive
    # The paper's: the previous reading held over the interval, RK4 for the quaternion, Euler for
    # velocity and position (first order in dt; E4 shows it).
    integrator: study
    # The paper's 28-state filter: the IMU update moves the sensor-error states s_a, s_g, b_a, b_g
    # (E3, E3_uncalibrated; no effect on 16 states). The library's default, false, would treat them
    # as consider states that only aiding moves.
    sensor_errors_from_imu: true
    # Process noise, chosen for this scenario:
    # - the true f_b drifts slowly (Coriolis 2 w_ie x v grows with speed, gravity turns as the
    #   vehicle covers ~100 km: ~3e-3 m/s^3). 0.05 m/s^2/sqrt(s) gives the random-walk filter a
    #   time constant density/q ~ 0.05 s: lag ~1.5e-4 m/s^2, far below its f_b error std ~0.01.
    specific_force_random_walk_m_s2_per_sqrt_s: 0.05
    # - the true w_ib_b is exactly constant (body fixed in the ENU frame): a tiny random walk
    #   keeps the filter's time constant (~900 s) beyond the run, so P is not inflated.
    angular_rate_random_walk_rad_s_per_sqrt_s: 1.0e-6
    # - 28 states: bias random walks matching the simulator's Gauss-Markov in-run biases over a
    #   run much shorter than tau (std * sqrt(2 / tau)); scale factors constant.
    accel_bias_random_walk_m_s2_per_sqrt_s: 9.7e-4   # 0.7 mg * sqrt(2 / 100 s)
    gyro_bias_random_walk_rad_s_per_sqrt_s: 3.7e-5   # 0.015 deg/s * sqrt(2 / 100 s)
    scale_factor_random_walk_per_sqrt_s: 1.0e-7

  # E1's power law: log RMSE against log t, fitted from this time on (log-spaced samples).
  powerlaw_fit_start_s: 1.0
  # E4's knee: the largest dt whose end-of-run RMSE is within this fraction of the RMSE at the
  # smallest dt (going faster buys less than this). On the paper's own row it gives 0.01 s.
  knee_tolerance: 0.05

experiments:
  E1:
    description: ideal sensors, 16 states
    sensors: ideal
    states: 16
  E2:
    description: real sensors (eq. 7), 16 states
    sensors: real
    states: 16
  E3:
    description: real sensors (same data as E2), 28 states, calibrated sensor-error prior
    sensors: real
    states: 28
    sensor_error_prior: calibrated
  E3_uncalibrated:
    description: real sensors (same data as E2), 28 states, sensor-error states from zero
    sensors: real
    states: 28
    sensor_error_prior: none
  E4:
    description: sampling time against accuracy and run time (16 states, ideal, study integrator;
      second_order beside it, and the noise-free order of accuracy)
    kind: sampling_time
    sensors: ideal
    states: 16
    dt_values_s: [0.001, 0.005, 0.0075, 0.01, 0.025, 0.05, 0.075, 0.1]
    # The same Monte Carlo sweep with only the integrator changed, each with its dt list. The
    # second-order integrator from 10 ms up: what it removes (the Euler lag, |a| t dt / 2) is below
    # the Monte Carlo resolution at smaller dt, and dt = 1-7.5 ms would cost about 250 s more.
    other_integrators:
      second_order: [0.01, 0.025, 0.05, 0.075, 0.1]
    # The order of accuracy: the integration error alone (exact readings, true start, no filter;
    # study/noise_free.py) of every integrator above at these dt, on these scenarios. Not 1 ms: its
    # 100 000 steps would be two thirds of the cost (about 40 s), and the order shows without it.
    noise_free_scenarios: [paper, manoeuvring]
    noise_free_dt_values_s: [0.005, 0.0075, 0.01, 0.025, 0.05, 0.075, 0.1]
  E5:
    description: consistency (average NEES) of E1-E3 for both attitude treatments
    kind: consistency
    experiments: [E1, E2, E3, E3_uncalibrated]
    attitude_treatments: [additive, multiplicative]
  E6:
    description: the IMU as input (15, 21 states) against the IMU as measurement (16, 28 states), each
      in its recommended configuration, on the paper's scenario and a manoeuvring one, ideal and real
      sensors (accuracy, NEES, run time)
    kind: comparison
    # 20 runs (at most study.runs), not 50: 16 batches; the NEES interval widens to [2.02, 4.17].
    runs: 20
    scenarios: [paper, manoeuvring]
    # ideal: E1's data (its first 20 runs); real: E2/E3's.
    sensors: [ideal, real]
    # Every filter with sensor-error states starts from a calibration, as E3 (from zero they are
    # unobservable without aiding, E3_uncalibrated). On ideal sensors the truth is zero, so its
    # estimate is the calibration residual alone: such a filter carries a residual that the
    # 16-state filter, told the sensors are ideal, does not.
    sensor_error_prior: calibrated
    # The recommended configuration of both: the library's defaults for these keys.
    filter:
      attitude: multiplicative
      integrator: second_order
      sensor_errors_from_imu: false
    formulations:
      input_15: {imu_role: input, filter_states: 15}
      input_21: {imu_role: input, filter_states: 21}
      measurement_16: {imu_role: measurement, filter_states: 16}
      measurement_28: {imu_role: measurement, filter_states: 28}
    # Compared ratio by ratio: the same sensor-error model in both formulations (21 against 28:
    # s_a, s_g, b_a, b_g), and each formulation's smallest filter (15 against 16: biases against
    # none, so on real sensors this pair compares sensor models too).
    pairs: [[input_21, measurement_28], [input_15, measurement_16]]
