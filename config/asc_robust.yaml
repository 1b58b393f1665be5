# ASC for a loop with up to 30 ms of sensing + actuation delay, on the full actuator chain: the most
# robust adaptive set of the robustness table (docs/robustness.md, section 3g). It is
# config/asc_actuators.yaml with the robustness options `adzi`, `delay`, `settle` and `dither`
# applied (`fo-control robustness --variants asc@asc_robust` flies the same cells as
# `asc@asc_actuators+adzi+delay+settle+dither`; test/test_robustness_delay.py keeps the two
# equal):
#  - PFC D = 0.4 rad/(N m), s0 = 5 rad/s, checked as minimum-phase with a 30 ms loop delay
#    (nominal_loop_delay). asc_actuators.yaml's D = 0.1, s0 = 10 puts the crossover near
#    100 rad/s and diverges at 20 ms; D = 0.3 passes the check too, but 30 ms with twice the
#    motor lag then limit-cycles (thesis 19x, hard maneuver 4.1x, 7.7 % saturated; section 3k).
#    The price of the larger D is its DC gain as angle error: nominal RMS thesis 3.9e-4 rad
#    (asc_actuators 1.4e-4, PID 2.1e-4), hard maneuver 0.044 rad (0.015, PID 0.039).
#  - the adaptive dead-zone inverse (source 003) with its update low-passed at 4.5 rad/s, gain
#    1.5, on the angle error alone (deadzone_rate_weight 0: the rate term fed gyro noise into the
#    estimates).
#  - a square dither on the inverse's command, as large as the larger estimated break point per
#    axis (deadzone_dither 1; section 3l): without it the yaw torque hunts across the dead zone of
#    the thesis references (11.4x the nominal RMS), with it 1.03x; nominal unchanged. It is torque
#    ripple at 250-500 Hz: 0.1-0.6 % of the torque limit on the thesis references, 4-6 % on the
#    hard maneuver.
#  - only the error gains K_e, K_psi adapt, leaked toward their initial values at 0.1 1/s
#    (section 3h): the model-state and model-input gains stayed within 1e-2 of zero, moved the
#    nominal RMS by under 1 %, raised the gyro cell from 1.00x to 1.16x, and were still moving
#    after 60 s.
# Measured (the default robustness table, 20 s cells, both actuator models; docs/robustness.md
# section 7g): no cell diverged, none saturated more than 5 %; on every cell where the PID
# degrades more than 2x this set degrades less; every cell of the hard maneuver within 2x
# (single) / 3x (combined) of its nominal, and every thesis cell but reference frequency x2 / x3
# and the hand push (section 3j); 30 ms of delay with twice the motor lag 1.06x (thesis) and
# 1.75x (hard maneuver); in 60 s cells every gain settled (under 1e-4 of itself per second).
# ROS parameter file of the `controller` node, like the others:
#   ros2 run fo_control_ros controller --ros-args --params-file config/asc_robust.yaml
controller:
  ros__parameters:
    algorithm: asc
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
    # controlled output: 'angle_plus_rate' y = a + a_dot (C = [I I], eq. 1.67) or 'angle' y = a (use a PFC) one of angle (construction only)
    output: angle
    # parallel feedforward compensator: 'none', 'first_order' D/(1+s/s0), 'inverse' (Theorem 2.2: inverse of a lead controller k(s+z)/(s+p), fractional if pfc_alpha < 1) one of none, first_order, inverse (construction only)
    pfc: first_order
    # first-order PFC gain D per axis (rad/(N m)) [-1000, 1000]
    pfc_D: [0.4, 0.4, 0.4]
    # first-order PFC corner frequency s0 per axis (rad/s) [1e-06, 1e+06]
    pfc_s0: [5.0, 5.0, 5.0]
    # inverse PFC: gain k of the stabilising lead controller (N m/rad) [1e-09, 1e+09]
    pfc_k: [20.0, 20.0, 20.0]
    # inverse PFC: zero z of the lead controller (rad/s) [1e-09, 1e+06]
    pfc_zero: [2.0, 2.0, 2.0]
    # inverse PFC: pole p of the lead controller (rad/s) [1e-09, 1e+06]
    pfc_pole: [40.0, 40.0, 40.0]
    # inverse PFC: fractional order of the controller/PFC (1 = integer) [0.001, 1]
    pfc_alpha: 1.0
    # inverse FO-PFC: Oustaloup band low edge (rad/s) [1e-09, 1e+09]
    pfc_oustaloup_wb: 0.01
    # inverse FO-PFC: Oustaloup band high edge (rad/s) [1e-09, 1e+09]
    pfc_oustaloup_wh: 1000.0
    # inverse FO-PFC: Oustaloup order N (2N+1 poles) [1, 20]
    pfc_oustaloup_N: 5
    pfc_reference: false          # true: y_f offset by the PFC of the ideal torque (robustness.md 3i)
    # nominal axis inertias for the PFC minimum-phase check only (kg m^2) [1e-12, 1e+06]
    nominal_inertia: [0.029125, 0.029125, 0.055225]
    # nominal actuator time constant for the PFC check (s) [0, 10]
    nominal_actuator_lag: 0.025
    # synergetic time constant T of the manifold T psi_dot + psi = 0 (s) [0, 1000]
    T: [0.2, 0.2, 0.2]
    # integral weight Lambda of the macro-variable psi (1/s) [0, 1000]
    Lambda: [2.0, 2.0, 2.0]
    # anti-windup clip of integral(e_a) (rad s) [1e-09, 1e+09]
    e_integral_limit: [0.02, 0.02, 0.02]
    # proportional adaptation weights Gamma_P for the output error e_a [0, 1e+09]
    gamma_p_e: [2.0, 2.0, 2.0]
    # integral adaptation weights Gamma_I for the output error e_a [0, 1e+09]
    gamma_i_e: [2000.0, 2000.0, 2000.0]
    # sigma-modification leak of K_I for the output error e_a (1/s) [0, 10000]
    sigma_e: [0.1, 0.1, 0.1]
    # initial integral gain K_I(0) for the output error e_a [-1e+06, 1e+06] (construction only)
    k_i0_e: [50.0, 50.0, 50.0]
    # projection bound |K_I| <= bound for the output error e_a [1e-09, 1e+09]
    gain_bound_e: [250.0, 250.0, 250.0]
    # proportional adaptation weights Gamma_P for the macro-variable psi [0, 1e+09]
    gamma_p_s: [2.0, 2.0, 2.0]
    # integral adaptation weights Gamma_I for the macro-variable psi [0, 1e+09]
    gamma_i_s: [2000.0, 2000.0, 2000.0]
    # sigma-modification leak of K_I for the macro-variable psi (1/s) [0, 10000]
    sigma_s: [0.1, 0.1, 0.1]
    # initial integral gain K_I(0) for the macro-variable psi [-1e+06, 1e+06] (construction only)
    k_i0_s: [50.0, 50.0, 50.0]
    # projection bound |K_I| <= bound for the macro-variable psi [1e-09, 1e+09]
    gain_bound_s: [250.0, 250.0, 250.0]
    # proportional adaptation weights Gamma_P for the model state x_m (interleaved y_m, y_m_dot) [0, 1e+09]
    gamma_p_x: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # integral adaptation weights Gamma_I for the model state x_m (interleaved y_m, y_m_dot) [0, 1e+09]
    gamma_i_x: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # sigma-modification leak of K_I for the model state x_m (interleaved y_m, y_m_dot) (1/s) [0, 10000]
    sigma_x: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01]
    # initial integral gain K_I(0) for the model state x_m (interleaved y_m, y_m_dot) [-1e+06, 1e+06] (construction only)
    k_i0_x: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # projection bound |K_I| <= bound for the model state x_m (interleaved y_m, y_m_dot) [1e-09, 1e+09]
    gain_bound_x: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]
    # proportional adaptation weights Gamma_P for the model input u_m [0, 1e+09]
    gamma_p_u: [0.0, 0.0, 0.0]
    # integral adaptation weights Gamma_I for the model input u_m [0, 1e+09]
    gamma_i_u: [0.0, 0.0, 0.0]
    # sigma-modification leak of K_I for the model input u_m (1/s) [0, 10000]
    sigma_u: [0.01, 0.01, 0.01]
    # initial integral gain K_I(0) for the model input u_m [-1e+06, 1e+06] (construction only)
    k_i0_u: [0.0, 0.0, 0.0]
    # projection bound |K_I| <= bound for the model input u_m [1e-09, 1e+09]
    gain_bound_u: [100.0, 100.0, 100.0]
    # nominal sensing + actuation delay of the loop (s), used by the PFC design check (Pade approximant) a number in [0, 1]
    nominal_loop_delay: 0.03
    # e-modification leak of K_I for the output error e_a, times |w| (1/(rad s)) a list of 3 numbers in [0, 1e+06]
    emod_e: [0.0, 0.0, 0.0]
    # e-modification leak of K_I for the macro-variable psi, times |w| (1/(rad s)) a list of 3 numbers in [0, 1e+06]
    emod_s: [0.0, 0.0, 0.0]
    # e-modification leak of K_I for the model state x_m (interleaved y_m, y_m_dot), times |w| (1/(rad s)) a list of 6 numbers in [0, 1e+06]
    emod_x: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # e-modification leak of K_I for the model input u_m, times |w| (1/(rad s)) a list of 3 numbers in [0, 1e+06]
    emod_u: [0.0, 0.0, 0.0]
    # target of the sigma / e-modification leak: 'zero' (thesis eq. 1.57) or 'initial' (K_I is pulled back to K_I(0), the nominal stabilising gains) one of 'zero', 'initial'
    leak_to: initial
    # no adaptation of K_I while |w| (the adaptation signal) is below this per axis (rad) a list of 3 numbers in [0, 1000]
    dead_band: [0.0, 0.0, 0.0]
    # adaptive smooth dead-zone inverse (source 003 eqs 4-12, update eq. 28): slopes and break points estimated online from deadzone_m_*/b_* as initial guesses true or false (construction only)
    deadzone_adaptive: true
    # adaptation gain of the dead-zone estimates (1/(rad s)); the break point rate is this times the axis torque limit a list of 3 numbers in [0, 1e+06]
    deadzone_gain: [1.5, 1.5, 1.5]
    # error signal of the dead-zone update: e + this * e_dot (s) a number in [0, 10]
    deadzone_rate_weight: 0.0
    # low-pass corner of the dead-zone update's error signal and regressor (rad/s; 0: the paper's update; robust/deadzone_inverse.py) a number in [0, 10000] (construction only)
    deadzone_filter: 4.5
    # square dither on the adaptive inverse's command: amplitude this times the larger estimated break point per axis, sign pattern of period 4 samples (0: off; control/options.py) a number in [0, 10] (construction only)
    deadzone_dither: 1.0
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
