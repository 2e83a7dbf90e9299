# An imu_profile entry (sins_ukf_core/imu_grades.py, ImuGrade fields, data-sheet units). Measured:
# output_rate_hz, the noise densities and, where resolved, the bias instabilities (Gauss-Markov
# sigma, else flicker floor) and the correlation time (the gyro's Gauss-Markov T_c, else the
# accelerometer's); the rest is the base profile's, as is what was not resolved: a still recording
# cannot give turn-on biases (several power-ups) or scale factors (rotations).
output_rate_hz: 10.0
gyro_noise_density_dps_per_rt_hz: 0.0504759
accel_noise_density_mg_per_rt_hz: 0.262665
gyro_bias_instability_dps: 0.015771
accel_bias_instability_mg: 0.673483
bias_correlation_time_s: 98.0318
gyro_turn_on_bias_dps: 0.5
accel_turn_on_bias_mg: 10.0
gyro_scale_factor_pct: 0.5
accel_scale_factor_pct: 0.5
source: sins-ukf-allan on still_adis16354.csv; base profile adis16354
