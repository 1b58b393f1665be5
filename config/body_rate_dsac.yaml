# DSAC for output_mode body_rate: u is a body-rate setpoint (rad/s), physical values (scaling: none).
# Seen through the autopilot's rate loop the vehicle is close to an integrator (a_dot ~ u), so the
# initial gains are those of a P loop with the reference's rate as feed-forward (K_e = 5, 5, 3;
# K_x on y_m_dot = 1) and adaptation moves them within bounds, leaking back to them (the nominal
# gains are the safe ones). Output y = a: the angle_plus_rate output of the torque case would feed
# the rate back a second time through the autopilot's own rate loop.
/**/controller:
  ros__parameters:
    algorithm: dsac
    scaling: none
    torque_limit: [3.8, 3.8, 3.5]
    output: angle
    k_i0_e: [5.0, 5.0, 3.0]
    gamma_p_e: [1.0, 1.0, 1.0]
    gamma_i_e: [20.0, 20.0, 20.0]
    sigma_e: [0.05, 0.05, 0.05]
    gain_bound_e: [10.0, 10.0, 6.0]
    k_i0_x: [0.0, 0.0, 0.0, 1.0, 1.0, 1.0]
    gamma_p_x: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
    gamma_i_x: [2.0, 2.0, 2.0, 2.0, 2.0, 2.0]
    sigma_x: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
    gain_bound_x: [1.0, 1.0, 1.0, 2.0, 2.0, 2.0]
    gamma_p_u: [0.0, 0.0, 0.0]
    gamma_i_u: [0.0, 0.0, 0.0]
    leak_to: initial
