# DSAC (decentralised simple adaptive control), the shipped set: the values that differ from the defaults.
/**/controller:
  ros__parameters:
    algorithm: dsac
    stages: [gyro_bias]
    scaling: vehicle
    sigma_e: [0.05, 0.05, 0.05]
    k_i0_e: [0.1, 0.1, 0.5]
    gain_bound_e: [0.3, 0.3, 0.6]
    gamma_i_x: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
    sigma_x: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
    gain_bound_x: [0.3, 0.3, 0.3, 0.3, 0.3, 0.3]
    sigma_u: [0.05, 0.05, 0.05]
    gain_bound_u: [0.25, 0.25, 0.25]
    leak_to: initial
