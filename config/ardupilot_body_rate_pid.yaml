# config/body_rate_pid.yaml for ArduCopter's rate loop: yaw angle gain 1.5, not 4 (ArduCopter's yaw-rate loop lags, and at 4 the yaw limit-cycles; docs/mavlink.md).
/**/controller:
  ros__parameters:
    algorithm: pid
    scaling: none
    torque_limit: [3.8, 3.8, 3.5]
    att_p: [6.5, 6.5, 1.5]
    att_ff: [1.0, 1.0, 1.0]
    rate_max: [3.8, 3.8, 3.5]
    rate_p: [0.0, 0.0, 0.0]
    rate_i: [0.0, 0.0, 0.0]
    rate_d: [0.0, 0.0, 0.0]
    rate_ff: [1.0, 1.0, 1.0]
