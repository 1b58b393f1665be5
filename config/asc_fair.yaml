# asc: the best trial of two equal-budget Optuna studies (sim/tuning/fair.yaml, and the same with every factor over [0.3, 3]; 120 trials for each controller in each), a reference for the comparisons of docs/robustness.md, not a recommendation.
/**/controller:
  ros__parameters:
    algorithm: asc
    stages: [body_torques, deadzone_inverse]
    scaling: vehicle
    nominal_loop_delay: 0.03
    pfc_D: [0.2, 0.2, 0.2]
    pfc_s0: [7.0, 7.0, 7.0]
    T: [0.822238988, 0.822238988, 0.822238988]
    Lambda: [19.7094547, 19.7094547, 19.7094547]
    e_integral_limit: [0.02, 0.02, 0.02]
    pfc_reference: true
    gamma_p_e: [2.0, 2.0, 2.0]
    gamma_i_e: [735112.809, 735112.809, 735112.809]
    sigma_e: [0.1, 0.1, 0.1]
    k_i0_e: [483.846976, 483.846976, 483.846976]
    gain_bound_e: [250.0, 250.0, 250.0]
    gamma_p_s: [2.0, 2.0, 2.0]
    gamma_i_s: [2000.0, 2000.0, 2000.0]
    sigma_s: [0.1, 0.1, 0.1]
    k_i0_s: [50.0, 50.0, 50.0]
    gain_bound_s: [250.0, 250.0, 250.0]
    gamma_p_x: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    gamma_i_x: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    gamma_p_u: [0.0, 0.0, 0.0]
    gamma_i_u: [0.0, 0.0, 0.0]
    gamma_i_b: [20.0, 20.0, 20.0]
    gain_bound_b: [3.0, 3.0, 3.0]
    leak_to: initial
    deadzone_adaptive: true
    deadzone_gain: [10.0, 10.0, 10.0]
    deadzone_rate_weight: 0.0
    deadzone_filter: 2.0
    deadzone_error_limit: 0.004
    deadzone_error_deadband: 0.002
