# dsac: the best trial of two equal-budget Optuna studies (sim/tuning/fair.yaml, and the same with every factor over [0.3, 3]; 120 trials for each controller in each), a reference for the comparisons of docs/robustness.md, not a recommendation.
/**/controller:
  ros__parameters:
    algorithm: dsac
    stages: [gyro_bias, deadzone_inverse]
    scaling: vehicle
    gamma_i_e: [2181.71497, 2181.71497, 2181.71497]
    sigma_e: [0.05, 0.05, 0.05]
    k_i0_e: [0.286395288, 0.286395288, 0.286395288]
    gain_bound_e: [5.97812774, 5.97812774, 5.97812774]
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
    leak_to: initial
    gain_bound_p: [1.3850534, 1.3850534, 1.3850534]
    gyro_bias_tau: 0.03
    deadzone_adaptive: true
    deadzone_gain: [5.0, 5.0, 5.0]
    deadzone_rate_weight: 0.0
    deadzone_filter: 4.5
    deadzone_error_limit: 0.004
    deadzone_error_deadband: 0.002
