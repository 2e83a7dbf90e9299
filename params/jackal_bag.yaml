# Estimator parameters for the real-data example: the Clearpath Jackal bag of robot_localization
# (../shared/data/robot_localization_test2.bag beside the repository, ROS 1, /imu/data at 50 Hz, frame base_link).
#
#   process_bag robot_localization_test2.bag --imu-topic /imu/data --params params/jackal_bag.yaml \
#       --output jackal_out
#
# Same parameter names as params/estimator.yaml (documented there); every key not listed keeps the
# node's default. The key /** applies the file to the node whatever its name or namespace. Only what
# differs for this robot and its IMU is set:
/**:
  ros__parameters:
    # The 16-state filter this example has run from the start: the readings are measurements of
    # its specific-force and rate states (imu_role measurement), not the node's default (the
    # 21-state filter with the readings as the mechanization's input), so it stays that filter.
    imu_role: measurement
    states: 16
    # The robot stands still for the first ~1.2 s: level from the first second (50 readings); yaw
    # is unknown (no magnetometer, no GNSS), so 0 (body x = East) by convention.
    init_mode: static_levelling
    levelling_samples: 50
    # Where the bag was recorded is not known: 45 deg N, mid-latitude. Over a minute the difference
    # in gravity and Earth rate is far below this IMU's noise.
    initial_latitude_deg: 45.0
    initial_longitude_deg: 0.0
    initial_height_m: 0.0
    # The messages' covariances (2.5e-5, i.e. 0.005 per axis) are smaller than the scatter of the
    # readings while the robot stands still (accelerometer 0.03 to 0.09 m/s^2 on a running robot),
    # so the configured noise is used instead of the message's.
    use_message_covariance: false
    accel_noise_std_m_s2: 0.1
    gyro_noise_std_rad_s: 0.005
    # 50 Hz: one step per reading is 0.02 s, within max_step_s.
    max_step_s: 0.05
    max_gap_s: 1.0
