# sins_ukf_ros estimator node: the documented default parameter set.
#
#   ros2 run sins_ukf_ros estimator --ros-args --params-file params/estimator.yaml
#
# Every parameter the node declares is listed, with its unit (in the name), range, whether it can
# change at run time (ros2 param set) and its default in the code. Values below are the code defaults
# except where a note says otherwise (the sensor ranges are the simulated ADIS16354's). The defaults
# match the replay node's: its start point and its ADIS16354's noise, so the two nodes started bare
# or with their files share the world frame and agree.
# The filter is the IMU-as-input one (imu_role input, 21 states: the readings drive the strapdown
# mechanization, an error-state filter estimates its errors); params/paper_16.yaml and
# params/paper_28.yaml are the paper's, the readings as measurements (imu_role measurement).
# Overlays: a file may state only what differs from another, naming it with base_file: NAME under
# ros__parameters (a path relative to the overlay's own directory; a base may be an overlay
# itself). Its base's values come first and the overlay's win, key by key; the estimator and
# replay nodes (they pass rcl the base's --params-file before the overlay's), process_bag and the
# Python loaders all read it so. params/paper_16.yaml and params/paper_28.yaml are overlays of
# this file.
# Write floating-point values with a decimal point: ROS parameters are typed, 200 is an integer.
# Parameters that cannot change at run time are accepted by `ros2 param set` but wait for the
# `reset` service (the node logs it and lists them under "pending reset for" in /diagnostics);
# read-only node parameters and invalid values are refused at run time with the reason. imu_role
# and filter_states select the filter together (each count belongs to one imu_role): to change both, send
# them in one request to the node's set_parameters_atomically service (ros2 param set sends one
# parameter per request, and either alone is refused as a count of the other formulation).
# The key /** applies the file to the node whatever its name or namespace (-r __node:=ins,
# -r __ns:=/robot1).
/**:
  ros__parameters:
    # --- Node: frames, topics, output --------------------------------------------------------------
    # frame_id of the odometry pose: ENU at the initial geodetic position. Read-only (start-up
    # only). Default odom.
    world_frame: odom

    # child_frame_id of the odometry (the IMU body, FLU axes). Read-only (start-up only). Default
    # base_link.
    base_link_frame: base_link

    # frame_id of the ECEF odometry (REP 105). Read-only (start-up only). Default earth.
    earth_frame: earth

    # Expected header.frame_id of the IMU; empty: the first message's, latched until reset, or while
    # it has had fewer than 100 messages, until that many in a row come in one other frame (a stray
    # first message: re-latched, the filter started again, counted imu_frame_relatched); messages
    # from another frame are rejected (frame_id_changed). Read-only (start-up only). Default "".
    imu_frame_id: ""

    # QoS of imu/data: sensor_data (best effort) or reliable. One of: sensor_data, reliable.
    # Read-only (start-up only). Default sensor_data.
    qos: sensor_data

    # History depth of the imu/data subscription, the aiding subscriptions and the publishers,
    # messages. Range [1, 1e+06]. Read-only (start-up only). Default 50.
    queue_depth: 50

    # Take imu/data in a thread of the node's own that waits on that subscription alone; false: in
    # the executor, like the other callbacks (rclpy's executor rebuilds its wait set over all the
    # node's entities at every wake-up; rclpy's experimental EventsExecutor needs false). Read-only
    # (start-up only). Default true.
    imu_thread: true

    # Use the Imu message's covariances (REP 145) as the measurement noise when given; unknown (all
    # zeros) blocks use the configured noise. Changes at run time. Default false.
    use_message_covariance: false

    # Publish odometry every N-th processed message (1: every one). Range [1, 100000]. Changes at
    # run time. Default 1.
    publish_divider: 1

    # Also publish the ECEF solution on odometry/ecef. Changes at run time. Default false.
    publish_ecef_odometry: false

    # Also publish the geodetic position on fix/filtered. Changes at run time. Default false.
    publish_navsatfix: false

    # Broadcast world_frame -> base_link_frame on /tf (tf2_msgs/TFMessage) with each odometry
    # message, at its pose and stamp. Off by default: one node only may broadcast that transform,
    # and a robot's odometry or localization node (robot_localization's publish_tf) often does
    # already. Changes at run time. Default false.
    publish_tf: false

    # Fuse sensor_msgs/NavSatFix on fix (GNSS position; NO_FIX refused, an unknown covariance
    # replaced by gnss_default_std_m). On by default, as a navsat_transform user expects (it always
    # subscribes to its fix): fix is the topic GNSS drivers publish (nmea_navsat_driver, ublox_gps),
    # and a subscription nobody publishes to changes nothing. Read-only (start-up only). Default
    # true.
    use_fix: true

    # QoS of fix: sensor_data (best effort: matches reliable and best-effort publishers) or
    # reliable. One of: sensor_data, reliable. Read-only (start-up only). Default sensor_data.
    fix_qos: sensor_data

    # Fuse geometry_msgs/TwistWithCovarianceStamped on gnss/vel: the receiver's velocity in ENU
    # (ublox's fix_velocity). Off by default: drivers publish velocity under other types and frames
    # (nmea_navsat_driver's vel is a TwistStamped), so it is fused only when asked. Read-only
    # (start-up only). Default false.
    use_gnss_velocity: false

    # QoS of gnss/vel: sensor_data or reliable. One of: sensor_data, reliable. Read-only (start-up
    # only). Default sensor_data.
    gnss_velocity_qos: sensor_data

    # Fuse nav_msgs/Odometry on wheel/odometry: its twist, the components it measures. Off by
    # default, as robot_localization fuses no odometry unless configured: wheel_lever_arm_m (where
    # the twist is compared) and wheel_frame_id must be set for the robot first. Read-only (start-up
    # only). Default false.
    use_wheel_odometry: false

    # QoS of wheel/odometry: sensor_data or reliable. One of: sensor_data, reliable. Read-only
    # (start-up only). Default sensor_data.
    wheel_odometry_qos: sensor_data

    # child_frame_id of wheel odometry whose twist is the odometer point's (wheel_lever_arm_m,
    # base_link's axes); odometry in base_link_frame is taken too (its origin's twist, carried to
    # that point with the estimated rate); any other child_frame_id is refused (unexpected_frame);
    # empty: base_link_frame only. Read-only (start-up only). Default "".
    wheel_frame_id: ""

    # A wheel odometry twist component whose variance exceeds this is taken as not measured and left
    # out (drivers mark those with 1e6 or more), (m/s)^2. Range [1e-06, 1e+12]. Changes at run time.
    # Default 1000.0.
    wheel_unmeasured_variance_m2_s2: 1000.0

    # Fuse the yaw of imu/data's own orientation (an AHRS's, ENU per REP 145) as base_link's
    # heading, with the message's yaw variance (the configured heading_default_std_deg where its
    # covariance is all zeros); the first one sets the yaw (heading_align_first). Off by default:
    # many IMUs publish no orientation, or one whose yaw is only integrated rate (relative,
    # drifting: no heading reference), and a magnetometer's yaw is wrong near steel. Changes at run
    # time. Default false.
    use_imu_orientation: false

    # The IMU's orientation is fused at most once per this interval (the first due one after it), s:
    # an AHRS's yaw errors are correlated over seconds (its own filter, magnetic disturbances), so
    # taken at every reading they would overstate its information; 0: every message, as
    # robot_localization fuses it. Range [0, 3600]. Changes at run time. Default 0.1.
    imu_orientation_interval_s: 0.1

    # Added to the IMU orientation's yaw (anticlockwise) so that it reads 0 facing true East, deg:
    # 90 for an IMU that reads 0 facing north, minus the magnetic declination (east positive) for a
    # yaw referenced to magnetic north (robot_localization's navsat_transform yaw_offset and
    # magnetic_declination_radians together). Range [-360, 360]. Changes at run time. Default 0.0.
    imu_yaw_offset_deg: 0.0

    # Period of /diagnostics, s. Range [0.001, 3600]. Read-only (start-up only). Default 1.0.
    diagnostics_period_s: 1.0

    # At most one log line per problem kind per this period, s. Range [0, 86400]. Read-only
    # (start-up only). Default 5.0.
    log_throttle_s: 5.0

    # Warn on the console when no IMU message has arrived on imu/data (its resolved name) for this
    # long, at start-up or after a stream stopped, again at doubling intervals while it lasts, s; 0:
    # never. Range [0, 3600]. Read-only (start-up only). Default 5.0.
    imu_timeout_s: 5.0

    # Warn on the console when the IMU rate (from the stamps, over 2 s) moves by more than this
    # fraction from the rate it had (then the new reference), fraction. Range [0.01, 100]. Read-only
    # (start-up only). Default 0.2.
    imu_rate_tolerance: 0.2

    # Period of a one-line status on the console (IMU rate, received and rejected, health, the
    # published position and attitude 1-sigma), s; 0: no status line. Range [0, 86400]. Read-only
    # (start-up only). Default 10.0.
    status_period_s: 10.0

    # Where the IMU's mounting comes from: parameters (imu_rotation_rpy_deg, imu_lever_arm_m) or tf:
    # the static transform base_link_frame -> the IMU messages' frame_id on /tf_static (a URDF's),
    # as robot_localization reads it; the filter waits for it (IMU messages counted as
    # waiting_for_mounting, a console warning) and takes it once, before its first step. One of:
    # parameters, tf. Read-only (start-up only). Default parameters.
    mounting_source: parameters

    # For a navigation stack with GNSS fused (REP 105, Nav2): the frame of a continuous pose
    # (odometry/local; with publish_tf the transforms world_frame -> odom_frame -> base_link_frame
    # instead of world_frame -> base_link_frame); world_frame is then map, ENU at the datum, and
    # world_frame -> odom_frame carries the fixes' corrections (docs/ros.md); empty: none. Read-only
    # (start-up only). Default "".
    odom_frame: ""

    # More input instances, beside the single-input ones (use_fix etc.): names separated by commas
    # ("vio, gps2"), each configured by <name>.kind (an input kind: docs/inputs.md lists the
    # built-in ones, pose among them, and how to register one), <name>.topic (relative: remappable),
    # optionally <name>.qos (sensor_data or reliable) and its kind's own settings (a pose's
    # <name>.mode, <name>.lever_arm_m, ...: docs/inputs.md); each is counted, gated and reported on
    # its own. Read-only (start-up only). Default "".
    inputs: ""

    # Readings a late aiding message re-runs per IMU message (docs/ros.md); 0: all in its callback.
    # Range [0, 1000]. Read-only (start-up only). Default 8.
    late_catch_up_steps: 8

    # SCHED_FIFO priority (1-99) of the threads on the IMU path: the middleware's receive threads,
    # the thread that steps the filter and publishes the odometry, the executor's (it holds the lock
    # that thread waits for: sins_ukf_ros/realtime.py), as ros2_control's thread_priority; needs
    # CAP_SYS_NICE or an rtprio limit: refused, a warning, the count in /diagnostics and normal
    # priority (docs/performance.md); 0: normal priority. Range [0, 99]. Read-only (start-up only).
    # Default 0.
    realtime_priority: 0

    # --- Filter structure --------------------------------------------------------------------------
    # input: the readings drive the strapdown mechanization and an error-state filter estimates its
    # errors (15 or 21 states, as production INS do); measurement: the paper's filter, the readings
    # are measurements of specific-force and rate states (16 or 28 states). One of: measurement,
    # input. Set at run time: takes effect at the next reset. Default input.
    imu_role: input

    # The filter's states by their count (formerly states): imu_role input, its error states: 15 [r,
    # v, q, b_a, b_g] or 21 (adds accelerometer/gyro scale factors); imu_role measurement, its state
    # components: 16 [r, v, q, f, w] (ideal sensors: overconfident on a real one) or 28 (adds scale
    # factors and biases). One of: 15, 16, 21, 28. Set at run time: takes effect at the next reset.
    # Default 21.
    filter_states: 21

    # Attitude treatment in the sigma points: multiplicative (3-parameter error) or additive (the
    # paper's quaternion components). One of: multiplicative, additive. Set at run time: takes
    # effect at the next reset. Default multiplicative.
    attitude: multiplicative

    # second_order: each interval with the two readings that bound it (coning, sculling; second
    # order in dt); rk4: classical RK4 with the same readings; study: the paper's (the previous
    # reading held, RK4 quaternion, Euler velocity and position; first order, one sample late). One
    # of: study, second_order, rk4. Set at run time: takes effect at the next reset. Default
    # second_order.
    integrator: second_order

    # imu_role measurement, 28 states: let the IMU readings move the sensor-error estimates (the
    # paper's filter; unobservable from the readings, they drift under fast motion); false: they are
    # consider states that only aiding moves. Set at run time: takes effect at the next reset.
    # Default false.
    sensor_errors_from_imu: false

    # Unscented transform spread alpha. Range [0.0001, 10]. Set at run time: takes effect at the
    # next reset. Default 1.0.
    ukf_alpha: 1.0

    # Unscented transform prior-knowledge beta. Range [0, 10]. Set at run time: takes effect at the
    # next reset. Default 2.0.
    ukf_beta: 2.0

    # Unscented transform secondary scaling kappa. Range [-10, 100]. Set at run time: takes effect
    # at the next reset. Default 0.0.
    ukf_kappa: 0.0

    # auto: the compiled filter step (numba) where it is installed and covers the configuration
    # (every one but integrator rk4), else the numpy one (the node's start-up line and diagnostics
    # say which runs, and why); numpy: always the numpy reference (the same results to rounding,
    # several times slower). One of: auto, numpy. Set at run time: takes effect at the next reset.
    # Default auto.
    step_backend: auto

    # sampled: each reading is the rate and specific force at its stamp; interval_mean: their means
    # over the interval that ends at the stamp (an IMU that outputs delta-angles and
    # delta-velocities over dt, or averages internally; taken as samples they act half a reading
    # late): needs integrator second_order or rk4. One of: sampled, interval_mean. Set at run time:
    # takes effect at the next reset. Default sampled.
    imu_output: sampled

    # --- Initialisation ----------------------------------------------------------------------------
    # explicit: from the initial_* values; static_levelling: roll and pitch from the mean of the
    # first levelling_samples accelerometer readings (the IMU must be still), yaw from
    # initial_rpy_deg. One of: explicit, static_levelling. Set at run time: takes effect at the next
    # reset. Default explicit.
    init_mode: explicit

    # Readings averaged by static levelling. Range [1, 1e+06]. Set at run time: takes effect at the
    # next reset. Default 100.
    levelling_samples: 100

    # Geodetic latitude of the start point, deg (also the ENU frame origin; the default is the
    # replay node's default start point). Range [-90, 90]. Set at run time: takes effect at the next
    # reset. Default 55.0.
    initial_latitude_deg: 55.0

    # Longitude of the start point, deg. Range [-180, 180]. Set at run time: takes effect at the
    # next reset. Default 37.0.
    initial_longitude_deg: 37.0

    # Ellipsoidal height of the start point, m. Range [-10000, 1e+07]. Set at run time: takes effect
    # at the next reset. Default 200.0.
    initial_height_m: 200.0

    # Initial velocity in the ENU frame, m/s. 3 values, each in [-10000, 10000]. Set at run time:
    # takes effect at the next reset. Default [0.0, 0.0, 0.0].
    initial_velocity_enu_m_s: [0.0, 0.0, 0.0]

    # Initial roll, pitch, yaw of the body in ENU, deg (REP 103: yaw anticlockwise from East). 3
    # values, each in [-360, 360]. Set at run time: takes effect at the next reset. Default [0.0,
    # 0.0, 0.0].
    initial_rpy_deg: [0.0, 0.0, 0.0]

    # Initial position std per axis, m (at most 1e5: a start known only to 1e7 m, beyond the Earth's
    # radius, puts sigma points thousands of km off the surface the gravity model is for). Range [0,
    # 100000]. Set at run time: takes effect at the next reset. Default 1.0.
    initial_position_std_m: 1.0

    # Initial velocity std per axis, m/s. Range [0, 10000]. Set at run time: takes effect at the
    # next reset. Default 0.1.
    initial_velocity_std_m_s: 0.1

    # Initial attitude error std about body x, y, z, deg. 3 values, each in [0, 180]. Set at run
    # time: takes effect at the next reset. Default [1.0, 1.0, 5.0].
    initial_attitude_std_deg: [1.0, 1.0, 5.0]

    # The IMU whose data-sheet figures the sensor-error priors (turn-on biases, scale factors), the
    # bias random walks (in-run bias instability) and the reading noises (noise densities at the
    # profile's rate) default from; each of those set explicitly wins (the profiles' figures and
    # sources: sins_ukf_core/imu_grades.py). One of: adis16354, consumer_mems, industrial_mems,
    # tactical_mems, microstrain_3dm_gx3_25. Read-only (start-up only). Default adis16354. The
    # profiles (sins_ukf_core/imu_grades.py has each figure): adis16354, the project's reference IMU
    # (noise 0.05 deg/s/sqrt(Hz) and 0.26 mg/sqrt(Hz) at 819.2 Hz, in-run bias 0.015 deg/s and 0.7
    # mg, turn-on 0.5 deg/s and 10 mg, scale factors 0.5 %; Analog Devices typical figures, the
    # turn-on biases and scale factors a MEMS class's: not checked against a data sheet copy);
    # consumer_mems, TDK ICM-20948 (0.015 deg/s/sqrt(Hz), 0.23 mg/sqrt(Hz) at 100 Hz, turn-on +-5
    # deg/s and +-50 mg, sensitivity 1.5 % and 0.5 %; it states no bias instability: temperature
    # coefficients over 5 K, 0.25 deg/s and 1 mg; recalled, not checked); industrial_mems, Analog
    # Devices ADIS16470 (8 deg/h and 13 ug in-run, 0.008 deg/s/sqrt(Hz), 0.037 m/s/sqrt(h) at 2000
    # Hz; turn-on 0.2 deg/s, 25 mg and 0.5 % recalled, not checked); tactical_mems, Safran Sensonor
    # STIM300 as tabulated in NAVIGATION (ION) (0.15 deg/sqrt(h), 0.5 deg/h in-run, 4 deg/h
    # repeatability; 0.07 m/s/sqrt(h), 0.05 mg, 0.75 mg; 1 h bias time constant) at 125 Hz;
    # microstrain_3dm_gx3_25, the pyshoe foot trials' LORD MicroStrain 3DM-GX3-25 (0.03
    # deg/s/sqrt(Hz), 80 ug/sqrt(Hz) at 200 Hz, in-run 18 deg/h and 0.04 mg, initial bias 0.25 deg/s
    # and 2 mg, scale factors 0.05 %; not checked against a copy). Groves, Principles of GNSS,
    # Inertial, and Multisensor Integrated Navigation Systems (2nd ed., sec. 4.4) places the grades.
    # The parameters below that default from it are shown unset (commented) in
    # params/estimator.yaml: set in a file, a value wins over any profile.
    imu_profile: adis16354

    # 21 and 28 states: initial scale-factor error std (fraction, 0.01 = 1 %; the profile's larger
    # of its accelerometer and gyro scale-factor errors). Range [0, 1]. Set at run time: takes
    # effect at the next reset. Default from imu_profile (0.005 with its default).
    # initial_scale_factor_std: 0.005

    # 15, 21 and 28 states: initial accelerometer bias std (the profile's turn-on bias), m/s^2.
    # Range [0, 100]. Set at run time: takes effect at the next reset. Default from imu_profile
    # (0.09807 with its default).
    # initial_accel_bias_std_m_s2: 0.09807

    # 15, 21 and 28 states: initial gyro bias std (the profile's turn-on bias), rad/s; also the
    # least std static levelling leaves on the gyro biases. Range [0, 10]. Set at run time: takes
    # effect at the next reset. Default from imu_profile (0.008727 with its default).
    # initial_gyro_bias_std_rad_s: 0.008727

    # --- Process noise (continuous random-walk densities) ------------------------------------------
    # imu_role measurement: random walk of the specific-force state (how fast true f_b may change),
    # m/s^2/sqrt(s). Range [0, 10000]. Changes at run time. Default 0.5.
    specific_force_random_walk_m_s2_per_sqrt_s: 0.5

    # imu_role measurement: random walk of the angular-rate state, rad/s/sqrt(s). Range [0, 1000].
    # Changes at run time. Default 0.05.
    angular_rate_random_walk_rad_s_per_sqrt_s: 0.05

    # Extra velocity noise for unmodelled effects, m/s/sqrt(s). Range [0, 1000]. Changes at run
    # time. Default 0.0.
    velocity_random_walk_m_s_per_sqrt_s: 0.0

    # Extra attitude noise for unmodelled effects, rad/sqrt(s). Range [0, 1]. Changes at run time.
    # Default 0.0.
    attitude_random_walk_rad_per_sqrt_s: 0.0

    # 21 and 28 states: scale-factor random walk, 1/sqrt(s). Range [0, 1]. Changes at run time.
    # Default 1.0e-06.
    scale_factor_random_walk_per_sqrt_s: 1.0e-06

    # 15, 21 and 28 states: accelerometer bias random walk (the profile's in-run bias instability
    # sigma as a Gauss-Markov process of correlation time tau: sigma sqrt(2 / tau)), m/s^2/sqrt(s).
    # Range [0, 10]. Changes at run time. Default from imu_profile (0.0009708 with its default).
    # accel_bias_random_walk_m_s2_per_sqrt_s: 0.0009708

    # 15, 21 and 28 states: gyro bias random walk (from the profile as the accelerometer's),
    # rad/s/sqrt(s). Range [0, 1]. Changes at run time. Default from imu_profile (3.702e-05 with its
    # default).
    # gyro_bias_random_walk_rad_s_per_sqrt_s: 3.702e-05

    # --- Measurement noise and sensor ranges -------------------------------------------------------
    # Std of one accelerometer reading at the IMU output rate (density x sqrt(rate): the profile's
    # density at the profile's rate, e.g. the ADIS16354's at 819.2 Hz; at another rate set it),
    # m/s^2. Range [1e-06, 1000]. Changes at run time. Default from imu_profile (0.07298 with its
    # default).
    # accel_noise_std_m_s2: 0.07298

    # Std of one gyro reading at the IMU output rate (as the accelerometer's), rad/s. Range [1e-08,
    # 100]. Changes at run time. Default from imu_profile (0.02498 with its default).
    # gyro_noise_std_rad_s: 0.02498

    # A reading with any accelerometer axis at or beyond this is saturated: predict only, m/s^2.
    # Range [0.001, 1e+06]. Changes at run time. Default 160.0. Set here to the simulated
    # ADIS16354's range (+-1.7 g = 16.6713 m/s^2; +-300 deg/s = 5.2359 rad/s).
    accel_range_m_s2: 16.6713

    # A reading with any gyro axis at or beyond this is saturated: predict only, rad/s. Range
    # [0.001, 10000]. Changes at run time. Default 35.0. Set here to the simulated ADIS16354's range
    # (+-1.7 g = 16.6713 m/s^2; +-300 deg/s = 5.2359 rad/s).
    gyro_range_rad_s: 5.2359

    # --- Timing ------------------------------------------------------------------------------------
    # Longer intervals are predicted in equal sub-steps no longer than this, s. Range [1e-05, 10].
    # Changes at run time. Default 0.05.
    max_step_s: 0.05

    # A gap longer than this re-initialises the filter at its last position, s. Range [0.0001,
    # 3600]. Changes at run time. Default 1.0.
    max_gap_s: 1.0

    # An IMU reading stamped more than this ahead of the newest or behind it is held as a suspected
    # clock jump until the next clock_confirm_readings decide: refused (clock_jump) if they go on
    # with the old timeline; if they go on with the new one, a clock step is re-based
    # (clock_rebased: the state kept, nothing propagated over the jump) and a true gap stepped
    # (re-initialised beyond max_gap_s); a forward jump is a true gap when the arrival clock
    # advanced across it too, when the stamps ran more than twice as fast as the arrivals (a burst,
    # a bag played fast) or when no arrival times are given; backward ones are clock steps. Closer
    # behind: stale_stamp. An aiding stamp this far beyond its window (history_s behind,
    # max(history_s, max_gap_s) ahead) is refused as clock_jump, and its source re-based once
    # clock_confirm_readings in a row agree, s. Range [0.001, 3600]. Changes at run time. Default
    # 1.0.
    clock_jump_s: 1.0

    # Readings that decide a suspected IMU clock jump (and aiding observations in a row that re-base
    # a source's clock); each holds the filter's output back by one reading while a jump is in
    # doubt. Range [1, 1000]. Changes at run time. Default 3.
    clock_confirm_readings: 3

    # --- IMU mounting -----------------------------------------------------------------------------
    # Rotation of the IMU's axes in base_link's: roll, pitch, yaw (deg, applied yaw first as in
    # initial_rpy_deg); readings are turned into base_link axes, so the attitude published is
    # base_link's (e.g. 180 0 0 for an IMU mounted z down under an FLU base_link). 3 values, each in
    # [-360, 360]. Set at run time: takes effect at the next reset. Default [0.0, 0.0, 0.0].
    imu_rotation_rpy_deg: [0.0, 0.0, 0.0]

    # The IMU's position in base_link axes from base_link's origin, m; the filter's state is the
    # IMU's point, every output (position, velocity, their covariances) and the configured start are
    # base_link's origin. 3 values, each in [-100, 100]. Set at run time: takes effect at the next
    # reset. Default [0.0, 0.0, 0.0].
    imu_lever_arm_m: [0.0, 0.0, 0.0]

    # --- Input validation -------------------------------------------------------------------------
    # A covariance from a message or a caller whose stds fall outside their sensor's bounds (the
    # range its configured std may take: a GNSS fix 1e-3 to 1e4 m, a velocity 1e-4 to 1e3 m/s, a
    # heading 1e-3 to 180 deg, an IMU reading 1e-6 to 1e3 m/s^2 and 1e-8 to 1e2 rad/s): reject
    # refuses it (bad_covariance); clamp sets each std outside to the bound it crossed, keeping the
    # correlations, and counts clamped. One that is not finite, not symmetric or not positive
    # definite is refused either way. One of: reject, clamp. Changes at run time. Default reject.
    covariance_policy: reject

    # Lowest and highest ellipsoidal height of a GNSS fix, m: one outside, or at a latitude beyond
    # +-90 deg or longitude beyond +-180 deg, is refused (out_of_range) before it may be fused or
    # become the datum or the start (the default: below the Dead Sea shore's -430 m less the geoid's
    # -106 m, above any ground vehicle or airliner). 2 values, each in [-10000, 1e+07]. Changes at
    # run time. Default [-1000.0, 20000.0].
    fix_height_range_m: [-1000.0, 20000.0]

    # --- Aiding: timing and robustness ------------------------------------------------------------
    # An aiding measurement stamped up to this much older than the newest IMU reading is applied at
    # its own time (the readings since are run again from the state kept then); older ones are
    # refused as too_old (0 keeps no history); one stamped ahead of the IMU waits for it, up to this
    # or max_gap_s, whichever is longer (further: too_new), s. Range [0, 10]. Set at run time: takes
    # effect at the next reset. Default 1.0.
    history_s: 1.0

    # A GNSS or heading update is refused (gated) when its innovation's squared Mahalanobis distance
    # exceeds the chi-square quantile of this probability for its dimension (0.9995: 3 dof at 17.7);
    # 1 disables the gate. Range [0.5, 1]. Changes at run time. Default 0.9995.
    gating_probability: 0.9995

    # The same for wheel odometry (slips and spins are its outliers); 1 disables the gate (as
    # robot_localization's default, for a filter tuned loosely). Range [0.5, 1]. Changes at run
    # time. Default 0.9995.
    wheel_gating_probability: 0.9995

    # The same for the readings' own aiding other than zero motion: gravity tilt and the
    # non-holonomic constraint (zero velocity and rate: zero_motion_gating_probability); 1 (no
    # gate): their detector or the vehicle model decides when they hold. Range [0.5, 1]. Changes at
    # run time. Default 1.0.
    constraint_gating_probability: 1.0

    # A sensor that has disagreed with the filter for this long (an update gated, and since then no
    # innovation inside its 95 % quantile; a disagreeing sensor must be inside it to pass) is
    # believed again: its measurements widen the covariance along the least state error that
    # explains them until it agrees (a lasting change: the estimate, not the sensor, was wrong);
    # outliers shorter than this are refused, s. Range [0, 3600]. Changes at run time. Default 10.0.
    gate_recovery_s: 10.0

    # --- Health: divergence detected, admitted and recovered; covariance ceilings ------------------
    # The health monitor: a sensor's forced recovery (gate_recovery_s) or its last health_window
    # accepted innovations beyond the health_probability chi-square quantile put the filter in
    # doubt: velocity, attitude and sensor-error covariance inflated to bounded priors, and
    # re-initialisation from GNSS and gravity if still in doubt after health_reinit_s
    # (docs/reliability.md); false: neither. Changes at run time. Default true.
    health_enabled: true

    # Accepted innovations per sensor whose summed squared Mahalanobis distance is tested. Range [2,
    # 10000]. Changes at run time. Default 20.
    health_window: 20

    # The window is inconsistent beyond the chi-square quantile of this probability for its summed
    # dimensions (0.999999 with 20 3-D fixes: a mean of 6.1 against 3); 1 (default) disables this
    # test, leaving the forced recovery as the evidence: at 0.999999 it flagged the start of a
    # heading aligned from the course and its inflation cost 3 deg of yaw. Range [0.5, 1]. Changes
    # at run time. Default 1.0.
    health_probability: 1.0

    # Consecutive updates of one sensor inside the gate's 95 % quantile (none forced) that end a
    # doubt. Range [1, 10000]. Changes at run time. Default 5.
    health_agreements: 5

    # Updates of a sensor that had been accepted refused by its gate this many times in a row put
    # the filter in doubt at once (inflation, then that update forced in): an honest sensor at the
    # 0.9995 gate is refused 3 times running with probability ~1e-10; fixes at 1 Hz: 3 s. Range [1,
    # 10000]. Changes at run time. Default 3.
    health_refusal_run: 3

    # Still in doubt this long after it began: re-initialise (position and velocity from GNSS, roll
    # and pitch from gravity when still, heading from the GNSS course when fast enough), s. Range
    # [0, 3600]. Changes at run time. Default 10.0.
    health_reinit_s: 10.0

    # In doubt: no velocity std per axis below this (inflation), m/s. Range [0.001, 10000]. Changes
    # at run time. Default 10.0.
    health_velocity_std_m_s: 10.0

    # In doubt: no attitude std per axis below this (inflation; the sensor errors take their
    # initial_* stds), deg. Range [0.001, 180]. Changes at run time. Default 10.0.
    health_attitude_std_deg: 10.0

    # re-initialisation: std of an angle it cannot measure and keeps (heading when slower than
    # course_min_speed_m_s; roll and pitch when not still), deg. Range [0.001, 180]. Changes at run
    # time. Default 60.0.
    health_unknown_angle_std_deg: 60.0

    # No position std per axis beyond this (a component past it is set to it and decorrelated), m.
    # Range [0.001, 1e+08]. Changes at run time. Default 10000000.0.
    ceiling_position_std_m: 10000000.0

    # No velocity std per axis beyond this, m/s. Range [0.001, 100000]. Changes at run time. Default
    # 10000.0.
    ceiling_velocity_std_m_s: 10000.0

    # No attitude std per axis beyond this, deg. Range [0.001, 10000]. Changes at run time. Default
    # 180.0.
    ceiling_attitude_std_deg: 180.0

    # 15, 21 and 28 states: no accelerometer bias std beyond this, m/s^2. Range [1e-06, 10000].
    # Changes at run time. Default 100.0.
    ceiling_accel_bias_std_m_s2: 100.0

    # 15, 21 and 28 states: no gyro bias std beyond this, rad/s. Range [1e-08, 1000]. Changes at run
    # time. Default 10.0.
    ceiling_gyro_bias_std_rad_s: 10.0

    # 21 and 28 states: no scale-factor std beyond this (fraction). Range [1e-06, 100]. Changes at
    # run time. Default 1.0.
    ceiling_scale_factor_std: 1.0

    # --- Aiding: GNSS -----------------------------------------------------------------------------
    # config: the filter starts at initial_latitude_deg/longitude/height; first_fix: at the first
    # GNSS fix (IMU readings wait for it), with the fix's covariance. One of: config, first_fix. Set
    # at run time: takes effect at the next reset. Default config.
    init_position: config

    # Origin of the ENU world frame: config (initial_latitude_deg/longitude/height) or first_fix.
    # One of: config, first_fix. Set at run time: takes effect at the next reset. Default config.
    datum: config

    # GNSS antenna position in base_link axes from base_link's origin, m. 3 values, each in [-100,
    # 100]. Set at run time: takes effect at the next reset. Default [0.0, 0.0, 0.0].
    gnss_lever_arm_m: [0.0, 0.0, 0.0]

    # Fix std East, North, Up used when the receiver gives no covariance, m. 3 values, each in
    # [0.001, 10000]. Changes at run time. Default [2.0, 2.0, 4.0].
    gnss_default_std_m: [2.0, 2.0, 4.0]

    # The receiver's fix covariance is multiplied by this (receivers misstate it by 10x either way).
    # Range [0.0001, 10000]. Changes at run time. Default 1.0.
    gnss_covariance_scale: 1.0

    # No fix std per axis is taken below this, m. Range [0, 1000]. Changes at run time. Default 0.0.
    gnss_std_floor_m: 0.0

    # Added to every GNSS stamp (position and velocity) before it is applied: the receiver's epoch
    # error against the IMU clock (positive: the fix holds where the antenna is this much later than
    # stamped), s. Range [-1, 1]. Changes at run time. Default 0.0.
    gnss_time_offset_s: 0.0

    # GNSS velocity std per axis used when the receiver gives none, m/s. Range [0.0001, 1000].
    # Changes at run time. Default 0.2.
    gnss_velocity_default_std_m_s: 0.2

    # The GNSS velocity covariance is multiplied by this. Range [0.0001, 10000]. Changes at run
    # time. Default 1.0.
    gnss_velocity_covariance_scale: 1.0

    # No GNSS velocity std per axis is taken below this, m/s. Range [0, 1000]. Changes at run time.
    # Default 0.0.
    gnss_velocity_std_floor_m_s: 0.0

    # The GNSS velocity's lever-arm term w x l takes w as the mean of the gyro readings over this
    # window before the velocity's stamp (the receiver's velocity window, e.g. its epoch interval;
    # not the reading at the stamp; the history then keeps history_s plus this window of readings;
    # with history_s 0, which keeps none, the last reading) and adds the mean's noise through the
    # lever arm to R; 0: the last reading, unstated noise (biased with a lever-arm state), s. Range
    # [0, 10]. Changes at run time. Default 0.0.
    gnss_velocity_rate_window_s: 0.0

    # Align the heading once to the GNSS course over ground (ENU velocity) when the horizontal speed
    # first exceeds course_min_speed_m_s (only for a vehicle that heads where it goes). Changes at
    # run time. Default false.
    heading_from_course: false

    # Horizontal speed above which the course over ground aligns the heading, m/s. Range [0.1,
    # 1000]. Changes at run time. Default 3.0.
    course_min_speed_m_s: 3.0

    # Std of a yaw measurement (dual-antenna heading, an AHRS's orientation) given without one, deg.
    # Range [0.001, 180]. Changes at run time. Default 2.0.
    heading_default_std_deg: 2.0

    # The first yaw measurement after each initialisation sets the heading (the estimate turned
    # about the vertical to it, its std the measurement's) instead of updating it: an initial yaw
    # far from the measured one would otherwise be gated for good. Changes at run time. Default
    # true.
    heading_align_first: true

    # --- Aiding: wheel odometry and the vehicle constraint ----------------------------------------
    # The odometer's point (e.g. the rear axle's centre) in base_link axes from base_link's origin,
    # m; the non-holonomic constraint holds there too. 3 values, each in [-100, 100]. Set at run
    # time: takes effect at the next reset. Default [0.0, 0.0, 0.0].
    wheel_lever_arm_m: [0.0, 0.0, 0.0]

    # Wheel velocity std per axis used when the source gives none, m/s. Range [0.0001, 1000].
    # Changes at run time. Default 0.1.
    wheel_default_std_m_s: 0.1

    # The odometer's calibration: every wheel velocity is multiplied by this before it is applied
    # (e.g. 1.0088 for a CAN speed reading 0.88 % low against GNSS). Range [0.5, 2]. Changes at run
    # time. Default 1.0.
    wheel_speed_scale: 1.0

    # The wheel odometry's velocity covariance is multiplied by this. Range [0.0001, 10000]. Changes
    # at run time. Default 1.0.
    wheel_covariance_scale: 1.0

    # No wheel velocity std per axis is taken below this, m/s. Range [0, 1000]. Changes at run time.
    # Default 0.0.
    wheel_std_floor_m_s: 0.0

    # Ground vehicles: the non-holonomic constraint, zero lateral and vertical velocity at the
    # wheel_lever_arm_m point, applied every nhc_interval_s while moving. Changes at run time.
    # Default false.
    nhc_enabled: false

    # non-holonomic constraint std, lateral and vertical, m/s. 2 values, each in [0.0001, 100].
    # Changes at run time. Default [0.1, 0.1].
    nhc_std_m_s: [0.1, 0.1]

    # Time between non-holonomic constraint updates, s. Range [0.001, 10]. Changes at run time.
    # Default 0.1.
    nhc_interval_s: 0.1

    # --- Aiding: stationary periods ---------------------------------------------------------------
    # zero-velocity updates while the stationarity detector (SHOE, a likelihood-ratio test on
    # specific force and rate) says the IMU is at rest. Changes at run time. Default false.
    zupt_enabled: false

    # Zero angular-rate updates (the window's mean gyro reading against the Earth rate) at rest: the
    # gyro biases become observable. Changes at run time. Default false.
    zaru_enabled: false

    # Readings in the stationarity detector's trailing window. Range [2, 10000]. Set at run time:
    # takes effect at the next reset. Default 10.
    stationary_window: 10

    # stationary_sizing given: SHOE threshold gamma: at rest when the statistic is below this (its
    # mean at rest is about 3 (sa^2/stationary_accel_std^2 + sg^2/stationary_gyro_std^2) for reading
    # noises sa, sg). Range [1e-06, 1e+12]. Changes at run time. Default 300000.0.
    stationary_threshold: 300000.0

    # stationary_sizing given: the detector's accelerometer noise std sigma_a (a weight, not the
    # reading noise), m/s^2. Range [1e-06, 100]. Changes at run time. Default 0.01.
    stationary_accel_std_m_s2: 0.01

    # stationary_sizing given: the detector's gyro noise std sigma_w (a weight), rad/s. Range
    # [1e-08, 10]. Changes at run time. Default 0.0017.
    stationary_gyro_std_rad_s: 0.0017

    # zero-velocity update std per axis, m/s. Range [1e-05, 10]. Changes at run time. Default 0.01.
    zupt_std_m_s: 0.01

    # Zero angular-rate update std per axis (motion the detector lets through), rad/s. Range [1e-08,
    # 1]. Changes at run time. Default 0.001.
    zaru_std_rad_s: 0.001

    # Gravity as the tilt reference while quasi-static (mean |f| near g, low rate over the
    # stationary_window), every gravity_tilt_interval_s. Changes at run time. Default false.
    gravity_tilt_enabled: false

    # gravity_tilt_enabled: the window is quasi-static when its mean |f| is within this of g, m/s^2.
    # Range [0.0001, 10]. Changes at run time. Default 0.1.
    gravity_tilt_accel_tolerance_m_s2: 0.1

    # gravity_tilt_enabled: and when every rate reading of the window is below this, rad/s. Range
    # [1e-05, 10]. Changes at run time. Default 0.05.
    gravity_tilt_rate_tolerance_rad_s: 0.05

    # Gravity update std per axis (the accelerations the detector lets through), m/s^2. Range
    # [0.0001, 10]. Changes at run time. Default 0.1.
    gravity_tilt_std_m_s2: 0.1

    # Time between gravity updates, s. Range [0.001, 10]. Changes at run time. Default 0.1.
    gravity_tilt_interval_s: 0.1

    # Gravity as a continuous tilt reference, in motion too (the readings averaged over each
    # gravity_continuous_interval_s, their noise growing with |f| - g, the rate and their scatter:
    # sins_ukf_core/measurements/gravity.py): always; never; auto: on with init_mode
    # static_levelling (an AHRS's start: a handheld device, a robot) until an absolute aiding is
    # configured or received (init_position or datum first_fix, heading_from_course or nhc_enabled
    # set, or since the last reset a GNSS fix, GNSS velocity or wheel velocity received), off from
    # then on and with an explicit start (a vehicle's sustained accelerations are not gravity) or
    # imu_role measurement (which does not follow hand motion at its default random walks). While
    # on, it replaces the quasi-static gravity update. One of: auto, always, never. Set at run time:
    # takes effect at the next reset. Default auto.
    gravity_continuous_mode: auto

    # Time between continuous gravity updates (the readings between them are averaged), s. Range
    # [0.0001, 10]. Set at run time: takes effect at the next reset. Default 0.02.
    gravity_continuous_interval_s: 0.02

    # How long the motion's evidence is held and over how long successive continuous gravity updates
    # are taken to share one acceleration (their correlated noise is multiplied by memory /
    # interval), s. Range [0.001, 100]. Set at run time: takes effect at the next reset. Default
    # 0.2.
    gravity_continuous_memory_s: 0.2

    # The speed that turns the rate into an acceleration in the continuous gravity noise (a point
    # moving at this speed on a path turning at |w| accelerates by speed |w|), m/s. Range [0, 100].
    # Set at run time: takes effect at the next reset. Default 0.3.
    gravity_continuous_speed_m_s: 0.3

    # Continuous gravity: std per axis of the accelerations the readings do not show (the least
    # correlated noise), m/s^2. Range [0.0001, 10]. Set at run time: takes effect at the next reset.
    # Default 0.05.
    gravity_continuous_floor_std_m_s2: 0.05

    # noise: the stationarity detector's sigma_a and sigma_w are the reading noises
    # (accel_noise_std_m_s2, gyro_noise_std_rad_s: the profile's, or the rest noise measured) and
    # its threshold the stationary_probability quantile of its statistic at rest with the profile's
    # turn-on biases (initial_*_bias_std); given: stationary_threshold, stationary_accel_std_m_s2
    # and stationary_gyro_std_rad_s as set (a detector tuned on data, e.g. a foot's). One of: noise,
    # given. Changes at run time. Default noise.
    stationary_sizing: noise

    # stationary_sizing noise: the share of still windows the detector calls still (its threshold:
    # this quantile of the statistic at rest). Range [0.5, 0.999999]. Changes at run time. Default
    # 0.999.
    stationary_probability: 0.999

    # The gate of the zero-velocity and zero-rate updates (chi-square quantile of this probability:
    # 3 dof at 25.9); one refused is the innovations contradicting the detector: counted
    # contradicted, and that update is withheld (counted withheld) for the rest of the detected
    # interval, never forced in; 1 disables the gate (the detector alone decides). Range [0.5, 1].
    # Changes at run time. Default 0.99999.
    zero_motion_gating_probability: 0.99999

    # A foot's fast gait: the stationarity threshold becomes this times the least statistic of the
    # last stationary_adaptive_window readings (a stride's valley), no less than the threshold and
    # no more than stationary_threshold_max; 0: a fixed threshold. Range [0, 1e+06]. Changes at run
    # time. Default 0.0.
    stationary_adaptive_ratio: 0.0

    # stationary_adaptive_ratio: readings over which the valley is taken (longer than a stride).
    # Range [1, 100000]. Changes at run time. Default 300.
    stationary_adaptive_window: 300

    # stationary_adaptive_ratio: the adapted threshold's ceiling (continuous motion's valley rises
    # without end). Range [1e-06, 1e+12]. Changes at run time. Default 1000000000000.0.
    stationary_threshold_max: 1000000000000.0

    # Static levelling starts the gyro bias states at the window's mean rate (less the Earth's);
    # false: at zero with initial_gyro_bias_std_rad_s (a window too short to tell a bias from
    # motion, a foot's 0.1 s). Set at run time: takes effect at the next reset. Default true.
    levelling_gyro_bias: true

    # zaru_enabled: a zero-rate update only in a held stance: the detector's still run at least this
    # many readings long and the window's mean rate within what the gyro's noise and turn-on bias
    # explain (stationary_probability; a foot's rolling stance fails); 0: at every still window
    # (after static levelling with stationary_sizing noise, in either case only where the window's
    # and the still run's mean rate are within what the noise explains about the levelled rest rate;
    # refused: counted turning). Range [0, 1e+06]. Changes at run time. Default 0.
    zaru_held_readings: 0

    # zaru_enabled, after static levelling with stationary_sizing noise: a still window's zero-rate
    # update is made only once this many later windows of its still run passed the rate test too (8:
    # 0.4 s at 10 readings and 200 Hz; a turn's slow start from a pause, below any test, is
    # otherwise fused window after window as independent noise: the gyro bias error several of its
    # sigmas); a run's last ones get none (counted unconfirmed); 0: at once. Range [0, 10000]. Set
    # at run time: takes effect at the next reset. Default 8.
    zaru_confirm_windows: 8

    # A reading at or beyond accel_range_m_s2 or gyro_range_rad_s (counted saturated): hold predicts
    # with the last good reading and makes no self-aiding update at it; inflate uses it with each
    # clipped axis at its range, its variance raised by the range squared (a foot's heel strike
    # clips one axis for a reading or two); neither levels the filter on it. One of: hold, inflate.
    # Changes at run time. Default hold.
    saturation_policy: hold

    # --- Calibration states (docs/calibration.md) -----------------------------------------------------
    # Prior std of an odometer scale-factor state s per source of calibrate_wheel_keys (the odometer
    # reads (1 + s) v after wheel_speed_scale), fraction; 0: no such state (imu_role input only).
    # Range [0, 0.5]. Set at run time: takes effect at the next reset. Default 0.0.
    calibrate_wheel_scale_std: 0.0

    # Random walk of each odometer scale-factor state (tyre wear, load), 1/sqrt(s). Range [0, 1].
    # Set at run time: takes effect at the next reset. Default 1.0e-05.
    calibrate_wheel_scale_random_walk_per_sqrt_s: 1.0e-05

    # The wheel sources that get the wheel calibration states (scale factor, time offset),
    # comma-separated, named as their counters are: wheel_velocity for the first (or only) source,
    # wheel_velocity:NAME for the source NAME. Set at run time: takes effect at the next reset.
    # Default wheel_velocity.
    calibrate_wheel_keys: wheel_velocity

    # Prior std per axis of a GNSS antenna lever-arm error state (base_link axes, added to
    # gnss_lever_arm_m in the fix and GNSS velocity models), m; 0: no such state (imu_role input
    # only). Range [0, 10]. Set at run time: takes effect at the next reset. Default 0.0.
    calibrate_gnss_lever_arm_std_m: 0.0

    # Random walk of the lever-arm error state per axis, m/sqrt(s). Range [0, 1]. Set at run time:
    # takes effect at the next reset. Default 1.0e-05.
    calibrate_gnss_lever_arm_random_walk_m_per_sqrt_s: 1.0e-05

    # Prior std per axis of a mounting misalignment state: three small angles (a rotation vector)
    # turning the filter's body axes (the IMU's, after imu_rotation_rpy_deg) into base_link's, read
    # by the wheel velocity, the constraint and the GNSS lever arms, deg; 0: no such state (imu_role
    # input only). Range [0, 30]. Set at run time: takes effect at the next reset. Default 0.0.
    calibrate_mounting_std_deg: 0.0

    # Random walk of the mounting misalignment state per axis, deg/sqrt(s). Range [0, 10]. Set at
    # run time: takes effect at the next reset. Default 0.0001.
    calibrate_mounting_random_walk_deg_per_sqrt_s: 0.0001

    # Prior std of a GNSS time offset state tau (after gnss_time_offset_s; positive: the fix holds
    # where the antenna is tau later than stamped, to first order p + tau v), s; 0: no such state
    # (imu_role input only). Range [0, 1]. Set at run time: takes effect at the next reset. Default
    # 0.0.
    calibrate_gnss_time_offset_std_s: 0.0

    # Random walk of the GNSS time offset state, s/sqrt(s). Range [0, 1]. Set at run time: takes
    # effect at the next reset. Default 1.0e-05.
    calibrate_gnss_time_offset_random_walk_s_per_sqrt_s: 1.0e-05

    # Prior std of a time offset state tau per source of calibrate_wheel_keys (positive: the reading
    # holds the velocity tau later than stamped, to first order v + tau dv/dt), s; 0: no such state
    # (imu_role input only). Range [0, 1]. Set at run time: takes effect at the next reset. Default
    # 0.0.
    calibrate_wheel_time_offset_std_s: 0.0

    # Random walk of each wheel time offset state, s/sqrt(s). Range [0, 1]. Set at run time: takes
    # effect at the next reset. Default 1.0e-05.
    calibrate_wheel_time_offset_random_walk_s_per_sqrt_s: 1.0e-05

    # The steady-state std of a GNSS position error state (first-order Gauss-Markov per ENU axis at
    # the fix, added to the predicted antenna position: the receiver's slowly varying multipath and
    # atmosphere error; the fix std, gnss_default_std_m, is then its fast part only), horizontal
    # (east and north each) and vertical, m; [0, 0]: no such state (imu_role input only). 2 values,
    # each in [0, 1000]. Set at run time: takes effect at the next reset. Default [0.0, 0.0].
    calibrate_gnss_position_error_std_m: [0.0, 0.0]

    # Correlation time T of the GNSS position error state, horizontal and vertical (its mean decays
    # as exp(-dt / T); bench/gnss_correlation.py fits it from the fixes alone), s. 2 values, each in
    # [0.1, 100000]. Set at run time: takes effect at the next reset. Default [60.0, 60.0].
    calibrate_gnss_position_error_time_s: [60.0, 60.0]
