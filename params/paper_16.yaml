# The paper's 16-state configuration: state [r_e, v_e, q_eb, f_b, w_ib_b], the IMU readings as linear
# measurements (imu_role: measurement), additive quaternion sigma points, RK4 on the quaternion and
# Euler on the rest, the ADIS16354 noise at 819.2 Hz, the scenario's start point (uniformly
# accelerated motion, 55 N 37 E, 200 m). For ideal sensors (replay mode: ideal); on real sensors it
# drifts (the paper's 5.38x).
#
#   ros2 run sins_ukf_ros estimator --ros-args --params-file params/paper_16.yaml
#
# An overlay of params/estimator.yaml (base_file below): only the values that differ from it are
# here, each documented as there, with its note; every other parameter is estimator.yaml's. The
# node, process_bag and the Python loaders read estimator.yaml first and this file over it (the
# rule is in estimator.yaml's header).
# The key /** applies the file to the node whatever its name or namespace.
/**:
  ros__parameters:
    # The file this one builds on, relative to this file's directory: its values first, this
    # file's where it sets them.
    base_file: estimator.yaml

    # input: the readings drive the strapdown mechanization and an error-state filter estimates its
    # errors (15 or 21 states, as production INS do); measurement: the paper's filter, the readings
    # are measurements of specific-force and rate states (16 or 28 states). One of: measurement,
    # input. Set at run time: takes effect at the next reset. Default input. Set here: the paper's
    # formulation: the readings are measurements of the specific-force and rate states.
    imu_role: measurement

    # The filter's states by their count (formerly states): imu_role input, its error states: 15 [r,
    # v, q, b_a, b_g] or 21 (adds accelerometer/gyro scale factors); imu_role measurement, its state
    # components: 16 [r, v, q, f, w] (ideal sensors: overconfident on a real one) or 28 (adds scale
    # factors and biases). One of: 15, 16, 21, 28. Set at run time: takes effect at the next reset.
    # Default 21. Set here: the paper's 16 states.
    filter_states: 16

    # Attitude treatment in the sigma points: multiplicative (3-parameter error) or additive (the
    # paper's quaternion components). One of: multiplicative, additive. Set at run time: takes
    # effect at the next reset. Default multiplicative. The paper's quaternion components.
    attitude: additive

    # second_order: each interval with the two readings that bound it (coning, sculling; second
    # order in dt); rk4: classical RK4 with the same readings; study: the paper's (the previous
    # reading held, RK4 quaternion, Euler velocity and position; first order, one sample late). One
    # of: study, second_order, rk4. Set at run time: takes effect at the next reset. Default
    # second_order. The paper's integration.
    integrator: study

    # Initial position std per axis, m (at most 1e5: a start known only to 1e7 m, beyond the Earth's
    # radius, puts sigma points thousands of km off the surface the gravity model is for). Range [0,
    # 100000]. Set at run time: takes effect at the next reset. Default 1.0. Set here: the scenario
    # starts from a known position.
    initial_position_std_m: 0.1

    # Initial velocity std per axis, m/s. Range [0, 10000]. Set at run time: takes effect at the
    # next reset. Default 0.1. Set here: the scenario starts at rest.
    initial_velocity_std_m_s: 0.01

    # Initial attitude error std about body x, y, z, deg. 3 values, each in [0, 180]. Set at run
    # time: takes effect at the next reset. Default [1.0, 1.0, 5.0]. Set here: the scenario starts
    # from a known attitude.
    initial_attitude_std_deg: [0.5, 0.5, 0.5]

    # 21 and 28 states: initial scale-factor error std (fraction, 0.01 = 1 %; the profile's larger
    # of its accelerometer and gyro scale-factor errors). Range [0, 1]. Set at run time: takes
    # effect at the next reset. Default from imu_profile (0.005 with its default). Set here: the
    # value the study's figures were measured with.
    initial_scale_factor_std: 0.01

    # 15, 21 and 28 states: initial accelerometer bias std (the profile's turn-on bias), m/s^2.
    # Range [0, 100]. Set at run time: takes effect at the next reset. Default from imu_profile
    # (0.09807 with its default). Set here: the value the study's figures were measured with.
    initial_accel_bias_std_m_s2: 0.1

    # 15, 21 and 28 states: initial gyro bias std (the profile's turn-on bias), rad/s; also the
    # least std static levelling leaves on the gyro biases. Range [0, 10]. Set at run time: takes
    # effect at the next reset. Default from imu_profile (0.008727 with its default). Set here: the
    # value the study's figures were measured with.
    initial_gyro_bias_std_rad_s: 0.01

    # 15, 21 and 28 states: accelerometer bias random walk (the profile's in-run bias instability
    # sigma as a Gauss-Markov process of correlation time tau: sigma sqrt(2 / tau)), m/s^2/sqrt(s).
    # Range [0, 10]. Changes at run time. Default from imu_profile (0.0009708 with its default). Set
    # here: the value the study's figures were measured with (a tenth of the profile's).
    accel_bias_random_walk_m_s2_per_sqrt_s: 0.0001

    # 15, 21 and 28 states: gyro bias random walk (from the profile as the accelerometer's),
    # rad/s/sqrt(s). Range [0, 1]. Changes at run time. Default from imu_profile (3.702e-05 with its
    # default). Set here: the value the study's figures were measured with (a quarter of the
    # profile's).
    gyro_bias_random_walk_rad_s_per_sqrt_s: 1.0e-05

    # Std of one accelerometer reading at the IMU output rate (density x sqrt(rate): the profile's
    # density at the profile's rate, e.g. the ADIS16354's at 819.2 Hz; at another rate set it),
    # m/s^2. Range [1e-06, 1000]. Changes at run time. Default from imu_profile (0.07298 with its
    # default). Set here: the paper's figure (the ADIS16354 at 819.2 Hz, rounded), as the study ran.
    accel_noise_std_m_s2: 0.073

    # Std of one gyro reading at the IMU output rate (as the accelerometer's), rad/s. Range [1e-08,
    # 100]. Changes at run time. Default from imu_profile (0.02498 with its default). Set here: the
    # paper's figure (the ADIS16354 at 819.2 Hz, rounded), as the study ran.
    gyro_noise_std_rad_s: 0.025

    # Gravity as a continuous tilt reference, in motion too (the readings averaged over each
    # gravity_continuous_interval_s, their noise growing with |f| - g, the rate and their scatter:
    # sins_ukf_core/measurements/gravity.py): always; never; auto: on with init_mode
    # static_levelling (an AHRS's start: a handheld device, a robot) until an absolute aiding is
    # configured or received (init_position or datum first_fix, heading_from_course or nhc_enabled
    # set, or since the last reset a GNSS fix, GNSS velocity or wheel velocity received), off from
    # then on and with an explicit start (a vehicle's sustained accelerations are not gravity) or
    # imu_role measurement (which does not follow hand motion at its default random walks). While
    # on, it replaces the quasi-static gravity update. One of: auto, always, never. Set at run time:
    # takes effect at the next reset. Default auto. Set here: the paper's filter has no gravity
    # aiding: the study reproduces its INS-only figures.
    gravity_continuous_mode: never
