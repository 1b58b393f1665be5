# PID for output_mode body_rate: u is a body-rate setpoint (rad/s), physical values (scaling: none).
# The attitude loop of PX4's mc_att_control (P on the angle error plus the reference's rate as
# feed-forward); the rate loop is the autopilot's own, so this file passes the rate setpoint
# through (rate_p = rate_i = rate_d = 0, rate_ff = 1: u = omega_sp).
/**/controller:
  ros__parameters:
    algorithm: pid
    scaling: none
    torque_limit: [3.8, 3.8, 3.5]
    att_p: [6.5, 6.5, 4.0]
    att_ff: [1.0, 1.0, 1.0]
    rate_max: [3.8, 3.8, 3.5]
    rate_p: [0.0, 0.0, 0.0]
    rate_i: [0.0, 0.0, 0.0]
    rate_d: [0.0, 0.0, 0.0]
    rate_ff: [1.0, 1.0, 1.0]
