# config/body_rate.yaml (ASC) for ArduCopter's rate loop: initial yaw error gain 1.5, bounded at 3, not 4 and 8 (ArduCopter's yaw-rate loop lags, and at 4 the yaw limit-cycles; docs/mavlink.md).
/**/controller:
  ros__parameters:
    algorithm: asc
    scaling: none
    stages: [body_rates]
    k_i0_x: [0.0, 0.0, 0.0, 1.0, 1.0, 1.0]
    torque_limit: [3.8, 3.8, 3.5]
    nominal_loop_delay: 0.0
    pfc_D: [0.005, 0.005, 0.005]
    pfc_s0: [5.0, 5.0, 5.0]
    nominal_inertia: [0.05, 0.05, 0.083]
    nominal_actuator_lag: 0.05
    Lambda: [0.5, 0.5, 0.5]
    e_integral_limit: [10.0, 10.0, 10.0]
    pfc_reference: false
    gain_bound_p: [20.0, 20.0, 20.0]
    gamma_p_e: [20.0, 20.0, 20.0]
    gamma_i_e: [200.0, 200.0, 200.0]
    sigma_e: [0.05, 0.05, 0.05]
    k_i0_e: [6.5, 6.5, 1.5]
    gain_bound_e: [13.0, 13.0, 3.0]
    gamma_p_s: [20.0, 20.0, 20.0]
    gamma_i_s: [200.0, 200.0, 200.0]
    sigma_s: [0.05, 0.05, 0.05]
    k_i0_s: [0.0, 0.0, 0.0]
    gain_bound_s: [2.0, 2.0, 2.0]
    gamma_p_x: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    gamma_i_x: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    gamma_p_u: [0.001, 0.001, 0.001]
    gamma_i_u: [1.0, 1.0, 1.0]
    gamma_i_b: [0.0, 0.0, 0.0]
    gain_bound_b: [1000.0, 1000.0, 1000.0]
    leak_to: initial
