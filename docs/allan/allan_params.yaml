# Estimator noise parameters from the Allan deviation of still_adis16354.csv (sins-ukf-allan).
# Reading noises: the white-noise density of the largest axis x sqrt(the recording's rate), so for
# an IMU read at that rate. Bias random walks: sqrt(K^2 + 2 sigma^2 / T_c + 2 B^2 / tau_c) of the
# terms an axis resolves (rate random walk K, Gauss-Markov sigma with its T_c, flicker floor B
# with tau_c = 100 s), the largest axis'. A key is absent when no axis resolves its terms (too
# short a recording; for the reading noise, readings filtered inside the sensor or an IMU that
# moved): the imu_profile's value then stays. Use as a second --params-file after the robot's own,
# or copy the keys into it.
/**:
  ros__parameters:
    accel_noise_std_m_s2: 0.00814558
    accel_bias_random_walk_m_s2_per_sqrt_s: 0.000990817
    gyro_noise_std_rad_s: 0.00278587
    gyro_bias_random_walk_rad_s_per_sqrt_s: 3.93159e-05
