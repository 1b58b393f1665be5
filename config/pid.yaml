# PID baseline in the PX4 multicopter structure (angle P -> body-rate PID), full actuator model, fixed gains.
/**/controller:
  ros__parameters:
    algorithm: pid
    scaling: vehicle
    stages: [gyro_bias]
