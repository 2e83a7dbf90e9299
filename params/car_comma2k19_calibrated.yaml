# The car (comma2k19_ex1) with the calibration states on, started from nominal values: the phone's
# axes taken as exactly forward-right-down (roll 180, no misalignment), the CAN speed at scale 1,
# the fixes at their stamps; the filter estimates the mounting misalignment, the odometer scale
# and the GNSS time offset (docs/calibration.md, "The car from nominal values").
#
#   .venv/bin/python -m sins_ukf_ros.process_bag ../shared/data/comma2k19_ex1 \
#       --params params/car_comma2k19_calibrated.yaml --output car_cal --truth-topic /ground_truth/odometry
#
# An overlay of params/car_comma2k19.yaml (base_file below): every value not set here is that file's.
/**:
  ros__parameters:
    # The file this one builds on, relative to this file's directory: its values first, this
    # file's where it sets them.
    base_file: car_comma2k19.yaml

    # Rotation of the IMU's axes in base_link's: roll, pitch, yaw (deg, applied yaw first as in
    # initial_rpy_deg); readings are turned into base_link axes, so the attitude published is
    # base_link's (e.g. 180 0 0 for an IMU mounted z down under an FLU base_link). 3 values, each in
    # [-360, 360]. Set at run time: takes effect at the next reset. Default [0.0, 0.0, 0.0]. Set
    # here: the phone's nominal axes, forward-right-down, turned to base_link's FLU; its
    # misalignment (META's -178.746, 3.747, 0.901 deg, derived from the reference) is left to the
    # mounting state.
    imu_rotation_rpy_deg: [180.0, 0.0, 0.0]

    # Added to every GNSS stamp (position and velocity) before it is applied: the receiver's epoch
    # error against the IMU clock (positive: the fix holds where the antenna is this much later than
    # stamped), s. Range [-1, 1]. Changes at run time. Default 0.0. Set here: nominal, the fixes at
    # their stamps (the base file's 0.09 s is left to the time-offset state).
    gnss_time_offset_s: 0.0

    # The odometer's calibration: every wheel velocity is multiplied by this before it is applied
    # (e.g. 1.0088 for a CAN speed reading 0.88 % low against GNSS). Range [0.5, 2]. Changes at run
    # time. Default 1.0. Set here: nominal (the base file's 1.0088 is left to the scale state).
    wheel_speed_scale: 1.0

    # Initial attitude error std about body x, y, z, deg. 3 values, each in [0, 180]. Set at run
    # time: takes effect at the next reset. Default [1.0, 1.0, 5.0]. Set here: the start is
    # base_link's attitude (the reference's), but the filter's body axes are the IMU's turned by the
    # nominal rotation, off base_link's by the unknown misalignment: the base file's 0.5 / 0.5 / 1
    # deg and the mounting prior (5 deg) added in quadrature.
    initial_attitude_std_deg: [5.0, 5.0, 5.1]

    # Prior std of an odometer scale-factor state s per source of calibrate_wheel_keys (the odometer
    # reads (1 + s) v after wheel_speed_scale), fraction; 0: no such state (imu_role input only).
    # Range [0, 0.5]. Set at run time: takes effect at the next reset. Default 0.0. Set here: a CAN
    # speed whose calibration is unknown: 5 %.
    calibrate_wheel_scale_std: 0.05

    # Prior std per axis of a mounting misalignment state: three small angles (a rotation vector)
    # turning the filter's body axes (the IMU's, after imu_rotation_rpy_deg) into base_link's, read
    # by the wheel velocity, the constraint and the GNSS lever arms, deg; 0: no such state (imu_role
    # input only). Range [0, 30]. Set at run time: takes effect at the next reset. Default 0.0. Set
    # here: a phone in a dashboard mount, set by eye: 5 deg.
    calibrate_mounting_std_deg: 5.0

    # Prior std of a GNSS time offset state tau (after gnss_time_offset_s; positive: the fix holds
    # where the antenna is tau later than stamped, to first order p + tau v), s; 0: no such state
    # (imu_role input only). Range [0, 1]. Set at run time: takes effect at the next reset. Default
    # 0.0. Set here: a receiver latency not documented: 0.2 s.
    calibrate_gnss_time_offset_std_s: 0.2
