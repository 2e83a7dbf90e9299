# Estimator parameters for comma2k19_ex1 (../shared/data/comma2k19_ex1, ROS 2 MCAP): Toyota RAV4 on
# I-280, dashboard phone IMU ~104 Hz (forward-right-down), u-blox fixes 10 Hz, CAN speed ~89 Hz.
#
# Topics:
#   in  /imu/data         sensor_msgs/Imu, frame imu_link (phone axes; turned by imu_rotation_rpy_deg)
#   in  /fix              sensor_msgs/NavSatFix, frame gnss_link, COVARIANCE_TYPE_UNKNOWN -> gnss_default_std_m
#   in  /wheel/odometry   nav_msgs/Odometry, twist.linear.x = CAN speed, its variance 0.0256 (m/s)^2
#                         (vy, vz at 1e6: unmeasured, not fed) -> wheel_speed at wheel_lever_arm_m
#   --  /ground_truth/fix, /ground_truth/odometry: scoring only (and META's initial_truth for the start)
#
#   .venv/bin/python -m sins_ukf_ros.process_bag ../shared/data/comma2k19_ex1 --params params/car_comma2k19.yaml \
#       --output car_out --truth-topic /ground_truth/odometry [--drop /fix:20-40]
#
# Every key not listed keeps the node's default (use_fix on: /fix). Each value states its reason.
/**:
  ros__parameters:
    # The CAN speed on /wheel/odometry (twist.linear.x; vy, vz at 1e6 are unmeasured and left out).
    use_wheel_odometry: true
    # The recording labels the CAN speed's frame base_link, but it is the rear axle's speed, the point
    # at wheel_lever_arm_m: naming base_link as the odometer's frame takes the twist as that point's
    # (not carried from base_link's origin with the rate).
    wheel_frame_id: base_link
    imu_role: input
    filter_states: 21   # accelerometer scale factors: the phone's z reads ~1.5 % low (META caveats)
    # No static period (the car drives at 8 m/s from the first sample): start in motion from the
    # reference's initial state given in META.yaml initial_truth (README: the allowed alternative to a
    # moving alignment; the core has no alignment from a course without a GNSS velocity).
    init_mode: explicit
    initial_latitude_deg: 37.721000009
    initial_longitude_deg: -122.472299089
    initial_height_m: 31.639
    initial_velocity_enu_m_s: [0.294, 7.936, -0.117]
    initial_rpy_deg: [0.404, 0.561, 87.664]
    # The reference is not survey grade and is stamped 0.03 s before the first IMU reading (0.26 m
    # at 8 m/s): 0.5 m; velocity 0.1 m/s; tilt 0.5 deg (the mount's roll rests on a zero-bank
    # assumption, yaw/pitch ~0.3 deg per META), yaw 1 deg.
    initial_position_std_m: 0.5
    initial_velocity_std_m_s: 0.1
    initial_attitude_std_deg: [0.5, 0.5, 1.0]
    # The dashboard phone's IMU: comma's EON is a LeEco Le Pro 3 or a OnePlus 3T (commaai/eon-neos-builder's
    # README); the recording names neither, nor the part inside: the generic consumer MEMS grade
    # (sins_ukf_core/imu_grades.py: TDK ICM-20948 figures, not checked against a copy) gives the
    # turn-on biases (5 deg/s, 50 mg), scale factors (1.5 %) and bias random walks. The phone
    # bias-corrects its gyro, but how well is not stated: the data sheet's turn-on bias stays the prior.
    imu_profile: consumer_mems
    # Reading noise measured on the recording (second differences, median absolute deviation; the car
    # vibrates, which no data sheet gives: kept over the profile's 0.023 m/s^2, 0.0026 rad/s): accel 0.52 / 0.20 / 0.30 m/s^2, gyro 0.005 / 0.019 / 0.002 rad/s;
    # one value for all axes, the largest.
    accel_noise_std_m_s2: 0.52
    gyro_noise_std_rad_s: 0.019
    # META imu_to_base_link (v_base_link = R v_imu_link, rpy of imu_link in base_link, applied as
    # this parameter documents); base_link's origin is the device (camera = IMU): no IMU lever arm.
    imu_rotation_rpy_deg: [-178.746, 3.747, 0.901]
    # The antenna's lever arm is unknown (META): 0. The fixes carry no covariance (NavSatFix
    # COVARIANCE_TYPE_UNKNOWN: gnss_default_std_m is used). The receiver (comma's grey panda: a u-blox M8,
    # recalled, not checked) states 2.5 m CEP horizontally (the NEO-M8 data sheet, GPS + GLONASS, recalled) (per axis 2.5 / 1.1774 = 2.12 m; the vertical, not stated, twice
    # that: 4.24 m). Those are the errors of one fix; the 10 Hz fixes come out of the receiver's own
    # filter and are correlated over seconds. The rule (docs/results.md, decided before its figures):
    # each std times the measured inflation of its correlated innovations, f_int = sqrt(1 + 2 sum acf),
    # from bench/gnss_correlation.py's truth-free run on this file (its 'large' setting: fixes at 20 m
    # against the IMU + CAN dead reckoning, nothing of the truth opened; the fix std below does not
    # enter it): 11.2 east, 10.2 north (9.9 along, 11.2 across), 12.6 up; the larger horizontal one for
    # both horizontal axes: 2.12 x 11.2 = 23.7 m, 4.24 x 12.6 = 53.4 m.
    gnss_lever_arm_m: [0.0, 0.0, 0.0]
    gnss_default_std_m: [23.7, 23.7, 53.4]
    # CAN speed is the vehicle speed at the rear axle's centre; a RAV4 (wheelbase 2.66 m) carries its
    # windscreen device ~1.7 m ahead of the rear axle and ~1.0 m above it (an estimate from the body's
    # geometry, not measured). The NHC holds there. Its std: the message's 0.16 m/s (vx variance 0.0256).
    wheel_lever_arm_m: [-1.7, 0.0, -1.0]
    nhc_enabled: true
    nhc_std_m_s: [0.1, 0.1]
    nhc_interval_s: 0.1
    # Truth-free (bench/car_lag.py's method: the fixes' own speed against the CAN speed): the fixes
    # match the CAN clock 0.09 s later than stamped (the receiver's epoch latency; META's 0.12 s against
    # the reference is not used), and the CAN speed reads 0.88 % low against the fixes' speed.
    gnss_time_offset_s: 0.09
    wheel_speed_scale: 1.0088
