# ASC for output_mode body_rate: u is a body-rate setpoint (rad/s), physical values (scaling: none).
/**/controller:
  ros__parameters:
    algorithm: asc
    scaling: none
    torque_limit: [3.8, 3.8, 3.5]
    pfc_s0: [5.0, 5.0, 5.0]
    nominal_inertia: [0.05, 0.05, 0.083]
    nominal_actuator_lag: 0.05
    gain_bound_p: [20.0, 20.0, 20.0]
    gamma_i_x: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
