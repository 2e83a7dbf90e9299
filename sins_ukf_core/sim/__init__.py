"""The simulator: exact truth trajectories and the simulated ADIS16354 that reads them.

- ``trajectory``: closed-form motions (uniform acceleration, at rest, a manoeuvring flight) and
  the ideal IMU readings they imply, under the filter's own Earth model;
- ``trajectory_aided``: the same for aided navigation: a walking foot's stop-and-go (exact rest
  in every stance) and a car's drive (velocity along body x, a stop mid-run);
- ``imu_profile``: the part's datasheet figures (``params/adis16354.yaml``);
- ``imu``: eq. 7 sensor errors, noise, the on-chip FIR, decimation, saturation and quantisation;
- ``aiding``: aiding sensors on a trajectory: GNSS fixes (noise, correlated errors, outages,
  outliers, antenna lever arm) and wheel speeds (noise, scale error, slips, lever arm).

It stands on the filter's Earth model and quaternions; no filter module imports it (the study,
the ROS replay node and the tests do).
"""
