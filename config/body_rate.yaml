# Controller for output_mode 'body_rate' (SET_ATTITUDE_TARGET body rates + thrust, PX4 OFFBOARD /
# ArduPilot GUIDED_NOGPS). The controller's u is then a body-rate setpoint (rad/s), not a torque:
# the plant it adapts to is "autopilot rate loop + rigid body", per axis about
#     angle / rate_sp ~ (1/s) * (P s + I) / (s^2 + P s + I)     (vehicle rate PID P = 20, I = 40)
# i.e. relative degree 2 like the torque plant, so the same ASC structure with y = angle and a
# first-order PFC D/(1 + s/s0) applies (D now in rad per rad/s). 'torque_limit' is the controller's
# output limit, here the rate-setpoint limit (PX4 MC_ROLLRATE_MAX ~ 220 deg/s).
# Shown to track in test/test_mavlink.py::test_body_rate_mode_loopback_flight_tracks
# (thesis_tracking at 250 Hz: RMS ~5e-3 rad for t >= 5 s).
controller:
  ros__parameters:
    algorithm: asc
    # physical values: u is a body-rate setpoint here, not a torque (no vehicle normalisation)
    scaling: none
    # physical values: u is a body-rate setpoint here, not a torque (no vehicle normalisation)
    scaling: none
    torque_limit: [3.8, 3.8, 3.5]
    output: angle
    pfc: first_order
    pfc_D: [0.02, 0.02, 0.02]
    pfc_s0: [5.0, 5.0, 5.0]
    # The minimum-phase check models the axis as b/s^2 with a lag: b = 1/J = rate-loop bandwidth.
    nominal_inertia: [0.05, 0.05, 0.083]
    nominal_actuator_lag: 0.05
