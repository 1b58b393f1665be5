# PID baseline, PX4 multicopter structure (mc_att_control angle P -> mc_rate_control body-rate PID with
# feed-forward, integrator limit, saturation-aware anti-windup), outputs in N m.
# Tuned ONCE on the nominal Iris-like vehicle (full actuator chain, thesis_tracking references,
# RMS angle error after 5 s ~ 2e-4 rad per axis) and then kept fixed for every robustness scenario.
# For reference, PX4's default normalised gains mapped to torque by the torque limit
# (rate_p = 0.15 L, rate_i = 0.2 L, rate_d = 0.003 L, int limit 0.3 L) track worse on this vehicle
# (yaw RMS ~ 1.4e-3 rad) and were not used.
# GYRO BIAS: gyro_bias_estimate on (docs/robustness.md section 3b), as an autopilot's attitude estimator does.
controller:
  ros__parameters:
    algorithm: pid
    # values normalised to the reference vehicle (Iris), physical values derived for the vehicle flown (docs/robustness.md)
    scaling: vehicle
    # per-axis torque saturation |u_i| <= limit (N m); default: the Iris-like vehicle at hover thrust [1e-09, 10000]
    torque_limit: [2.845626, 1.761578, 0.77608]
    # smooth dead-zone inverse (source 003 eqs 4-5) in front of the output
    deadzone_inverse: false
    # dead-zone right slope m_r per axis (compensator model) [1e-06, 1e+06]
    deadzone_m_r: [1.0, 1.0, 1.0]
    # dead-zone left slope m_l per axis (compensator model) [1e-06, 1e+06]
    deadzone_m_l: [1.0, 1.0, 1.0]
    # dead-zone right break-point b_r >= 0 per axis (N m) [0, 10000]
    deadzone_b_r: [0.0, 0.0, 0.0]
    # dead-zone left break-point magnitude |b_l| per axis (N m) [0, 10000]
    deadzone_b_l: [0.0, 0.0, 0.0]
    # smoothing width of the inverse (N m), 0 < eps [1e-09, 1000]
    deadzone_smoothing: 0.01
    # attitude P gain (1/s), PX4 MC_ROLL_P/MC_PITCH_P/MC_YAW_P [0, 1000]
    att_p: [6.5, 6.5, 4.0]
    # feed-forward weight of the reference angle rate y_m_dot [0, 10]
    att_ff: [1.0, 1.0, 1.0]
    # body-rate setpoint limit (rad/s), PX4 MC_*RATE_MAX [0.001, 1000]
    rate_max: [3.84, 3.84, 3.49]
    # rate P gain (N m s/rad) [0, 10000]
    rate_p: [0.45, 0.45, 0.8]
    # rate I gain (N m/rad) [0, 10000]
    rate_i: [0.6, 0.6, 0.6]
    # rate D gain (N m s^2/rad) [0, 1000]
    rate_d: [0.006, 0.006, 0.0]
    # rate feed-forward gain on omega_sp (N m s/rad), PX4 MC_*RATE_FF [0, 1000]
    rate_ff: [0.0, 0.0, 0.0]
    # integrator limit (N m), PX4 MC_*R_INT_LIM [0, 10000]
    rate_i_limit: [0.3, 0.3, 0.3]
    # gyro low-pass cutoff for the D term (Hz), 0 = no filter [0, 10000]
    d_cutoff: 30.0
    # nominal sensing + actuation delay of the loop (s), used by the PFC design check (Pade approximant) a number in [0, 1]
    nominal_loop_delay: 0.0
    # adaptive smooth dead-zone inverse (source 003 eqs 4-12, update eq. 28): slopes and break points estimated online from deadzone_m_*/b_* as initial guesses true or false (construction only)
    deadzone_adaptive: false
    # adaptation gain of the dead-zone estimates (1/(rad s)); the break point rate is this times the axis torque limit a list of 3 numbers in [0, 1e+06]
    deadzone_gain: [2.0, 2.0, 2.0]
    # error signal of the dead-zone update: e + this * e_dot (s) a number in [0, 10]
    deadzone_rate_weight: 0.2
    # low-pass corner of the dead-zone update's error signal and regressor (rad/s; 0: the paper's update; robust/deadzone_inverse.py) a number in [0, 10000] (construction only)
    deadzone_filter: 0.0
    # square dither on the adaptive inverse's command: amplitude this times the larger estimated break point per axis, sign pattern of period 4 samples (0: off; control/options.py) a number in [0, 10] (construction only)
    deadzone_dither: 0.0
    # online gyro-bias estimate (complementary filter of the measured attitude against the integrated rate, robust/gyro_bias.py); the law gets the corrected rate (construction only)
    gyro_bias_estimate: true
    # time constant of the gyro-bias estimate (s) a number in [0.001, 10000] (construction only)
    gyro_bias_tau: 0.25
    # disturbance observer on the Euler-rate channel (source 000 eqs 26-27, 55): 'none', 'integer', 'fractional' (order dob_order) or 'variable' (order dob_order + (1 - dob_order) e^(-t/1 s)) one of 'none', 'integer', 'fractional', 'variable' (construction only)
    dob: none
    # DOB gain c per axis (rad/s): bandwidth of the estimate a list of 3 numbers in [0.001, 10000] (construction only)
    dob_bandwidth: [10.0, 10.0, 10.0]
    # DOB fractional order q in (0, 1] a number in [0.001, 1] (construction only)
    dob_order: 0.9
    # fraction of the estimated disturbance torque J d_hat compensated a number in [0, 1]
    dob_share: 1.0
    # prescribed-performance error transformation (source 001 eqs 8-9): the law sees kappa P(t) eps(e / ...) instead of e = y_m - y, which grows without bound at the envelope true or false (construction only)
    ppf: false
    # settling time T of the performance function (s) a number in [0.001, 10000] (construction only)
    ppf_T: 2.0
    # final envelope fraction k_a in (0, 1) a number in [0.0001, 0.9999] (construction only)
    ppf_k_a: 0.2
    # settling-regulator exponent m (> 0.5) a number in [0.51, 100] (construction only)
    ppf_m: 3.2
    # envelope half-width kappa at t = 0 per axis (rad) a list of 3 numbers in [0.0001, 10] (construction only)
    ppf_width: [0.5, 0.5, 0.5]
