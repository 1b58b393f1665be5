# PX4-structure cascaded PID, the shipped baseline: the values that differ from the defaults.
/**/controller:
  ros__parameters:
    algorithm: pid
    scaling: vehicle
    gyro_bias_estimate: true
