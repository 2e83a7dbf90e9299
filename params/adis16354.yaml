# Analog Devices ADIS16354 tri-axis MEMS IMU: the sensor model of sins_ukf_core.sim.imu (sim/imu.py).
#
# Keys map 1:1 onto sins_ukf_core.sim.imu_profile.ImuProfile (ImuProfile.from_yaml rejects any other key;
# an omitted key keeps the default shown here). Units are in the key names, datasheet units:
#   dps = deg/s, mg = milli-g (1 g = 9.80665 m/s^2), rt_hz = sqrt(Hz), pct = percent.
# Noise and stability figures are the values typically quoted for this part (no datasheet copy at
# hand); scale-factor and turn-on-bias figures are ones a MEMS datasheet of this class gives.
#
# Noise convention (Allan variance): white noise of density N sampled at fs has a per-sample std
# N * sqrt(fs). With the defaults, per sample:
#   device path, 819.2 Hz, fir_taps 1:  gyro 1.43 deg/s, accel 7.44 mg
#   direct path, 100 Hz:                gyro 0.50 deg/s, accel 2.60 mg
# For comparison, the datasheet's typical "output noise" (unfiltered, ~350 Hz bandwidth):
#   gyro 0.60 deg/s rms, accelerometer 4.7 mg rms; gyro angle random walk 4.2 deg/sqrt(h)
#   (= 0.07 deg/s/sqrt(Hz)). These are not mutually consistent with the densities; the densities
#   below are the parameters.

# --- White noise --------------------------------------------------------------------------------
# Gyro rate noise density, deg/s/sqrt(Hz). Typical 0.05.
gyro_rate_noise_density_dps_per_rt_hz: 0.05
# Accelerometer noise density, mg/sqrt(Hz). Typical 0.26.
accel_noise_density_mg_per_rt_hz: 0.26

# --- Bias ---------------------------------------------------------------------------------------
# Gyro in-run bias stability, deg/s (1 sigma). Typical 0.015. Modelled as the steady-state std of a
# first-order Gauss-Markov process (a modelling choice, not the datasheet's Allan-deviation floor).
gyro_in_run_bias_stability_dps: 0.015
# Accelerometer in-run bias stability, mg (1 sigma). Typical 0.7. Same Gauss-Markov model.
accel_in_run_bias_stability_mg: 0.7
# Correlation time of both Gauss-Markov bias processes, s. Default 100 (a modelling choice; the
# datasheet gives none). Must be > 0.
bias_correlation_time_s: 100.0
# Gyro turn-on (run-to-run) bias, deg/s (1 sigma, constant over a run). Default 0.5
# (MEMS class: 0.1 to 1).
gyro_turn_on_bias_std_dps: 0.5
# Accelerometer turn-on (run-to-run) bias, mg (1 sigma, constant over a run). Default 10.
accel_turn_on_bias_std_mg: 10.0

# --- Scale factor and alignment -----------------------------------------------------------------
# Gyro scale-factor error, percent (1 sigma, per axis, constant over a run). Default 0.5
# (MEMS class: 0.1 to 1). In [0, 50].
gyro_scale_factor_std_pct: 0.5
# Accelerometer scale-factor error, percent (1 sigma, per axis, constant over a run). Default 0.5.
accel_scale_factor_std_pct: 0.5
# Axis misalignment, mrad (1 sigma of each of the six off-diagonal small angles, both triads).
# Default 0 = off, as in the study (eq. 7 neglects it). In [0, 100].
misalignment_std_mrad: 0.0

# --- Digital output -----------------------------------------------------------------------------
# Gyro output resolution, deg/s per LSB (+-300 deg/s range). Datasheet 0.07326.
gyro_lsb_dps: 0.07326
# Accelerometer output resolution, mg per LSB. Datasheet 0.4672.
accel_lsb_mg: 0.4672
# Output word length, bits (two's complement). Datasheet 14; range / LSB must fit in it.
adc_bits: 14
# Gyro measurement range, +- deg/s. Datasheet 300 (the part also offers 150 and 75, with the LSB
# scaled accordingly).
gyro_range_dps: 300.0
# Accelerometer measurement range, +- g. Datasheet 1.7.
accel_range_g: 1.7

# --- Sampling (device path: used when no output rate is asked for) ------------------------------
# Internal sample rate, Hz. Datasheet default 819.2.
internal_sample_rate_hz: 819.2
# On-chip Bartlett (triangular) FIR averaging taps: a power of 2 in [1, 64]. Default 1 (filter
# off, so the device path gives the unfiltered noise); the filter delays the output by
# (taps - 1) / (2 * internal_sample_rate_hz) s.
fir_taps: 1
# Decimation: output rate = internal_sample_rate_hz / decimation. Integer >= 1. Default 1.
decimation: 1

# --- Switches (mode "real" only; "ideal" and "perfect" never quantise or saturate) --------------
# Round the outputs to the LSB.
quantisation: true
# Clip at the measurement ranges (a saturated reading is the first code at or beyond the range).
saturation: true
