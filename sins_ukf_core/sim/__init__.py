"""The simulator: exact truth trajectories and the simulated ADIS16354 that reads them.

- ``trajectory``: closed-form motions (uniform acceleration, at rest, a manoeuvring flight) and
  the ideal IMU readings they imply, under the filter's own Earth model;
- ``imu_profile``: the part's datasheet figures (``params/adis16354.yaml``);
- ``imu``: eq. 7 sensor errors, noise, the on-chip FIR, decimation, saturation and quantisation.

It stands on the filter's Earth model and quaternions; no filter module imports it (the study,
the ROS replay node and the tests do).
"""
