# SAC, simple adaptive control with full gain matrices (the baseline DSAC decentralises):
# K_P = e_a r^T Gamma_P, K_I' = e_a r^T Gamma_I - K_I diag(sigma), u = (K_P + K_I) r, r = [e_a; x_m; u_m].
# Active set: the thesis section 1.6 weights (as DSAC), y = a + a_dot.
# DRIFT PROTECTION (docs/robustness.md), on in this file: projection bounds |K_Ie| <= 0.3 / 0.3 / 0.6 N m/rad
#   per unit Iris inertia (the loop-delay margin: crossover K_e / J ~ 10 rad/s leaves phase for 30 ms delay plus
#   twice the motor lag), |K_Ix| <= 0.3, |K_Iu| <= 0.25 (about 3x the model-matching gains J [-2, -3], 2 J of
#   the reference model); warm start K_Ie(0) = 0.1 / 0.1 / 0.5 (the gains the thesis set reaches on the nominal
#   flight); sigma leak 0.05 1/s toward K_I(0) (leak_to: initial; thesis eqs 1.54-1.57 leak toward 0, the
#   unstable end for this plant). Measured (full actuators, thesis references, 8 s): 20 / 30 ms input delay
#   RMS 6.0e-3 / 8.9e-3 rad with no saturation, where the unprotected thesis set limit-cycles at the torque limit
#   (RMS 3.7e-2 / 5.3e-2, 56 % / 79 % saturated; K_Ie ran to 158); nominal RMS 3.3e-4 (6.6e-4 unprotected).
# GYRO BIAS: gyro_bias_estimate on (docs/robustness.md section 3b): the bias enters y = a + a_dot directly.
# SLOWER K_Ix ADAPTATION: gamma_i_x = 10 (thesis 100; docs/robustness.md section 3c): at 100 the model-state
#   integral limit-cycles once motor lag or loop delay enter; at 10 the thesis nominal RMS also drops 27x
#   (4.1e-3 -> 1.5e-4 rad, full actuators, 20 s).
# STRONGER LEAK (sigma 0.3 for every group) cuts the 60 s gain drift 5x but costs accuracy (DSAC nominal RMS
#   2.9x; measured, docs/robustness.md section 7); not the default.
controller:
  ros__parameters:
    algorithm: sac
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
    # controlled output: 'angle_plus_rate' y = a + a_dot (C = [I I], eq. 1.67) or 'angle' y = a (use a PFC) one of angle_plus_rate, angle (construction only)
    output: angle_plus_rate
    # parallel feedforward compensator: 'none', 'first_order' D/(1+s/s0), 'inverse' (Theorem 2.2: inverse of a lead controller k(s+z)/(s+p), fractional if pfc_alpha < 1) one of none, first_order, inverse (construction only)
    pfc: none
    # first-order PFC gain D per axis (rad/(N m)) [-1000, 1000]
    pfc_D: [0.02, 0.02, 0.02]
    # first-order PFC corner frequency s0 per axis (rad/s) [1e-06, 1e+06]
    pfc_s0: [20.0, 20.0, 20.0]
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
    # nominal axis inertias for the PFC minimum-phase check only (kg m^2) [1e-12, 1e+06]
    nominal_inertia: [0.029125, 0.029125, 0.055225]
    # nominal actuator time constant for the PFC check (s) [0, 10]
    nominal_actuator_lag: 0.025
    # proportional adaptation weights Gamma_P for the output error e_a [0, 1e+09]
    gamma_p_e: [1.0, 1.0, 1.0]
    # integral adaptation weights Gamma_I for the output error e_a [0, 1e+09]
    gamma_i_e: [100.0, 100.0, 100.0]
    # sigma-modification leak of K_I for the output error e_a (1/s) [0, 10000]
    sigma_e: [0.05, 0.05, 0.05]
    # initial integral gain K_I(0) for the output error e_a [-1e+06, 1e+06] (construction only)
    k_i0_e: [0.1, 0.1, 0.5]
    # projection bound |K_I| <= bound for the output error e_a [1e-09, 1e+09]
    gain_bound_e: [0.3, 0.3, 0.6]
    # proportional adaptation weights Gamma_P for the model state x_m (interleaved y_m, y_m_dot) [0, 1e+09]
    gamma_p_x: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    # integral adaptation weights Gamma_I for the model state x_m (interleaved y_m, y_m_dot) [0, 1e+09]
    gamma_i_x: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
    # sigma-modification leak of K_I for the model state x_m (interleaved y_m, y_m_dot) (1/s) [0, 10000]
    sigma_x: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
    # initial integral gain K_I(0) for the model state x_m (interleaved y_m, y_m_dot) [-1e+06, 1e+06] (construction only)
    k_i0_x: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # projection bound |K_I| <= bound for the model state x_m (interleaved y_m, y_m_dot) [1e-09, 1e+09]
    gain_bound_x: [0.3, 0.3, 0.3, 0.3, 0.3, 0.3]
    # proportional adaptation weights Gamma_P for the model input u_m [0, 1e+09]
    gamma_p_u: [1.0e-06, 1.0e-06, 1.0e-06]
    # integral adaptation weights Gamma_I for the model input u_m [0, 1e+09]
    gamma_i_u: [0.01, 0.01, 0.01]
    # sigma-modification leak of K_I for the model input u_m (1/s) [0, 10000]
    sigma_u: [0.05, 0.05, 0.05]
    # initial integral gain K_I(0) for the model input u_m [-1e+06, 1e+06] (construction only)
    k_i0_u: [0.0, 0.0, 0.0]
    # projection bound |K_I| <= bound for the model input u_m [1e-09, 1e+09]
    gain_bound_u: [0.25, 0.25, 0.25]
    # bound |K_P| <= this per axis on every proportional gain Gamma_P w r (each clipped; 1e9: none, the thesis law) [1e-09, 1e+09]
    gain_bound_p: [1.0e+9, 1.0e+9, 1.0e+9]
    # nominal sensing + actuation delay of the loop (s), used by the PFC design check (Pade approximant) a number in [0, 1]
    nominal_loop_delay: 0.0
    # e-modification leak of K_I for the output error e_a, times |w| (1/(rad s)) a list of 3 numbers in [0, 1e+06]
    emod_e: [0.0, 0.0, 0.0]
    # e-modification leak of K_I for the model state x_m (interleaved y_m, y_m_dot), times |w| (1/(rad s)) a list of 6 numbers in [0, 1e+06]
    emod_x: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # e-modification leak of K_I for the model input u_m, times |w| (1/(rad s)) a list of 3 numbers in [0, 1e+06]
    emod_u: [0.0, 0.0, 0.0]
    # target of the sigma / e-modification leak: 'zero' (thesis eq. 1.57) or 'initial' (K_I is pulled back to K_I(0), the nominal stabilising gains) one of 'zero', 'initial'
    leak_to: initial
    # no adaptation of K_I while |w| (the adaptation signal) is below this per axis (rad) a list of 3 numbers in [0, 1000]
    dead_band: [0.0, 0.0, 0.0]
    # inside the dead band also stop the sigma / e-modification leak, so K_I is held (the dead-zone modification of Ioannou and Sun, sec. 8.5.4)
    dead_band_freeze: false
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
