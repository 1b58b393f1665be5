# DSAC with model-matching feedforward gains and an adaptive torque offset, full actuator model (docs/controllers.md).
/**/controller:
  ros__parameters:
    algorithm: dsac
    scaling: vehicle
    gamma_i_e: [10.0, 10.0, 10.0]
    sigma_e: [0.05, 0.05, 0.05]
    k_i0_e: [0.8, 0.8, 0.8]
    gain_bound_e: [1.0, 1.0, 1.0]
    gamma_i_x: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
    sigma_x: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
    k_i0_x: [-0.05825, -0.05825, -0.11045, -0.087375, -0.087375, -0.165675]
    gain_bound_x: [0.3, 0.3, 0.3, 0.3, 0.3, 0.3]
    sigma_u: [0.05, 0.05, 0.05]
    k_i0_u: [0.05825, 0.05825, 0.11045]
    gain_bound_u: [0.25, 0.25, 0.25]
    gamma_i_b: [8.0, 8.0, 8.0]
    gain_bound_b: [3.0, 3.0, 3.0]
    leak_to: initial
    stages: [gyro_bias]
    gyro_bias_tau: 0.03
