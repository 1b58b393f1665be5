# ASC for delayed loops (30 ms) with dead zones and gyro noise: the values that differ from the defaults.
/**/controller:
  ros__parameters:
    algorithm: asc
    stages: [deadzone_inverse, dither]
    scaling: vehicle
    nominal_loop_delay: 0.03
    pfc_D: [0.4, 0.4, 0.4]
    pfc_s0: [5.0, 5.0, 5.0]
    Lambda: [2.0, 2.0, 2.0]
    e_integral_limit: [0.02, 0.02, 0.02]
    pfc_reference: false
    gain_bound_p: [20.0, 20.0, 20.0]
    gamma_p_e: [2.0, 2.0, 2.0]
    gamma_i_e: [2000.0, 2000.0, 2000.0]
    sigma_e: [0.1, 0.1, 0.1]
    k_i0_e: [50.0, 50.0, 50.0]
    gain_bound_e: [250.0, 250.0, 250.0]
    gamma_p_s: [2.0, 2.0, 2.0]
    gamma_i_s: [2000.0, 2000.0, 2000.0]
    sigma_s: [0.1, 0.1, 0.1]
    k_i0_s: [50.0, 50.0, 50.0]
    gain_bound_s: [250.0, 250.0, 250.0]
    gamma_p_x: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    gamma_i_x: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    sigma_x: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01]
    gain_bound_x: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]
    gamma_p_u: [0.0, 0.0, 0.0]
    gamma_i_u: [0.0, 0.0, 0.0]
    sigma_u: [0.01, 0.01, 0.01]
    gain_bound_u: [100.0, 100.0, 100.0]
    gamma_i_b: [0.0, 0.0, 0.0]
    gain_bound_b: [1000.0, 1000.0, 1000.0]
    leak_to: initial
    deadzone_adaptive: true
    deadzone_gain: [1.5, 1.5, 1.5]
    deadzone_rate_weight: 0.0
    deadzone_filter: 4.5
    deadzone_error_limit: 0.0
    deadzone_error_deadband: 0.0
