# ASC with the PFC reference offset, an adaptive torque offset, its command sent as body torques (stage body_torques) through an adaptive dead-zone inverse, full actuator model (docs/controllers.md).
/**/controller:
  ros__parameters:
    algorithm: asc
    stages: [body_torques, deadzone_inverse]
    scaling: vehicle
    pfc_D: [0.2, 0.2, 0.2]
    pfc_s0: [7.0, 7.0, 7.0]
    nominal_loop_delay: 0.03
    pfc_reference: true
    Lambda: [2.0, 2.0, 2.0]
    e_integral_limit: [0.02, 0.02, 0.02]
    gamma_p_e: [2.0, 2.0, 2.0]
    gamma_i_e: [600000.0, 600000.0, 600000.0]
    sigma_e: [0.1, 0.1, 0.1]
    k_i0_e: [50.0, 50.0, 50.0]
    gain_bound_e: [250.0, 250.0, 250.0]
    gamma_p_s: [2.0, 2.0, 2.0]
    gamma_i_s: [600000.0, 600000.0, 600000.0]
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
    deadzone_filter: 2.0
    deadzone_rate_weight: 0.0
    deadzone_error_limit: 0.004
    deadzone_error_deadband: 0.002
