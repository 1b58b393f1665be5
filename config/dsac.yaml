# DSAC with model-matching feedforward gains and an adaptive torque offset with a proportional part (PI action on the angle error) and an adaptive dead-zone inverse, full actuator model (docs/controllers.md).
/**/controller:
  ros__parameters:
    algorithm: dsac
    scaling: vehicle
    gamma_i_e: [10.0, 10.0, 10.0]
    sigma_e: [0.05, 0.05, 0.05]
    k_i0_e: [0.6, 0.6, 0.6]
    gain_bound_e: [0.6, 0.6, 0.6]
    gamma_i_x: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
    sigma_x: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5]
    k_i0_x: [-0.05825, -0.05825, -0.11045, -0.087375, -0.087375, -0.165675]
    gain_bound_x: [0.3, 0.3, 0.3, 0.3, 0.3, 0.3]
    sigma_u: [0.5, 0.5, 0.5]
    k_i0_u: [0.05825, 0.05825, 0.11045]
    gain_bound_u: [0.25, 0.25, 0.25]
    gamma_p_b: [2.0, 2.0, 2.0]
    gamma_i_b: [15.0, 15.0, 15.0]
    gain_bound_b: [3.0, 3.0, 3.0]
    gain_bound_p: [0.45, 0.45, 0.45]
    leak_to: initial
    stages: [gyro_bias, deadzone_inverse]
    gyro_bias_tau: 0.03
    deadzone_adaptive: true
    deadzone_gain: [5.0, 5.0, 5.0]
    deadzone_filter: 4.5
    deadzone_rate_weight: 0.0
    deadzone_error_limit: 0.004
    deadzone_error_deadband: 0.002
