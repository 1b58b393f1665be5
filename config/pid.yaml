# PX4-structure cascaded PID, the shipped baseline: the values that differ from the defaults.
/**/controller:
  ros__parameters:
    algorithm: pid
    stages: [gyro_bias]
    scaling: vehicle
