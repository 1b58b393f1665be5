# ASC for the full actuator chain (mixer, rotor limits, motor lag): the values that differ from the defaults.
/**/controller:
  ros__parameters:
    algorithm: asc
    scaling: vehicle
    nominal_loop_delay: 0.0
    pfc_D: [0.1, 0.1, 0.1]
    pfc_s0: [10.0, 10.0, 10.0]
    Lambda: [2.0, 2.0, 2.0]
    e_integral_limit: [0.02, 0.02, 0.02]
    pfc_reference: false
    gain_bound_p: [20.0, 20.0, 20.0]
    gamma_p_e: [2.0, 2.0, 2.0]
    gamma_i_e: [2000.0, 2000.0, 2000.0]
    sigma_e: [0.0, 0.0, 0.0]
    k_i0_e: [50.0, 50.0, 50.0]
    gain_bound_e: [250.0, 250.0, 250.0]
    gamma_p_s: [2.0, 2.0, 2.0]
    gamma_i_s: [2000.0, 2000.0, 2000.0]
    sigma_s: [0.0, 0.0, 0.0]
    k_i0_s: [50.0, 50.0, 50.0]
    gain_bound_s: [250.0, 250.0, 250.0]
    gamma_p_x: [2.0, 2.0, 2.0, 2.0, 2.0, 2.0]
    gamma_i_x: [200.0, 200.0, 200.0, 200.0, 200.0, 200.0]
    sigma_x: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01]
    gain_bound_x: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]
    gamma_p_u: [0.001, 0.001, 0.001]
    gamma_i_u: [1.0, 1.0, 1.0]
    sigma_u: [0.01, 0.01, 0.01]
    gain_bound_u: [100.0, 100.0, 100.0]
    gamma_i_b: [0.0, 0.0, 0.0]
    gain_bound_b: [1000.0, 1000.0, 1000.0]
    leak_to: zero
