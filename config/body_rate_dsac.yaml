# DSAC for output_mode body_rate: u is a body-rate setpoint (rad/s), physical values (scaling: none).
# Seen through the autopilot's rate loop the vehicle is close to an integrator (a_dot ~ u), so the
# law's command is an Euler-rate setpoint, sent as body rates by stage body_rates (omega = N(a) u,
# as PX4's attitude loop maps its own). The initial gains are PX4's attitude P gains
# (MC_ROLL_P / MC_PITCH_P 6.5, yaw 4 as config/body_rate_pid.yaml) with the reference's rate as
# feed-forward (K_x on y_m_dot = 1); adaptation moves them within bounds of twice that, leaking
# back to them (the nominal gains are the safe ones). Output y = a: the angle_plus_rate output of
# the torque case would feed the rate back a second time through the autopilot's own rate loop.
/**/controller:
  ros__parameters:
    algorithm: dsac
    scaling: none
    torque_limit: [3.8, 3.8, 3.5]
    output: angle
    stages: [body_rates]
    k_i0_e: [6.5, 6.5, 4.0]
    gamma_p_e: [1.0, 1.0, 1.0]
    gamma_i_e: [20.0, 20.0, 20.0]
    sigma_e: [0.05, 0.05, 0.05]
    gain_bound_e: [13.0, 13.0, 8.0]
    k_i0_x: [0.0, 0.0, 0.0, 1.0, 1.0, 1.0]
    gamma_p_x: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
    gamma_i_x: [2.0, 2.0, 2.0, 2.0, 2.0, 2.0]
    sigma_x: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
    gain_bound_x: [1.0, 1.0, 1.0, 2.0, 2.0, 2.0]
    gamma_p_u: [0.0, 0.0, 0.0]
    gamma_i_u: [0.0, 0.0, 0.0]
    leak_to: initial
