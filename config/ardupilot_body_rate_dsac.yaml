# config/body_rate_dsac.yaml (DSAC) for ArduCopter's rate loop: initial yaw error gain 1.5, bounded at 3, not 4 and 8 (ArduCopter's yaw-rate loop lags, and at 4 the yaw limit-cycles; docs/mavlink.md).
/**/controller:
  ros__parameters:
    algorithm: dsac
    scaling: none
    torque_limit: [3.8, 3.8, 3.5]
    output: angle
    stages: [body_rates]
    k_i0_e: [6.5, 6.5, 1.5]
    gamma_p_e: [1.0, 1.0, 1.0]
    gamma_i_e: [20.0, 20.0, 20.0]
    sigma_e: [0.05, 0.05, 0.05]
    gain_bound_e: [13.0, 13.0, 3.0]
    k_i0_x: [0.0, 0.0, 0.0, 1.0, 1.0, 1.0]
    gamma_p_x: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
    gamma_i_x: [2.0, 2.0, 2.0, 2.0, 2.0, 2.0]
    sigma_x: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
    gain_bound_x: [1.0, 1.0, 1.0, 2.0, 2.0, 2.0]
    gamma_p_u: [0.0, 0.0, 0.0]
    gamma_i_u: [0.0, 0.0, 0.0]
    leak_to: initial
