# ASC, adaptive synergetic control: THIS PROJECT'S formulation (docs/controllers.md; the thesis ch. 3
# equations are missing from the source text), see fo_control_ros/control/asc.py:
#   e_a = y_m - (y + y_f), psi = e_a + Lambda int(e_a), s = T psi_dot + psi,
#   u = K_e e_a + K_s psi + K_x x_m + K_u u_m, gains adapted by s (DSAC-type law, sigma terms).
#
# Active set = the quick-check set of docs/controllers.md: y = angle, first-order PFC D = 0.02, s0 = 20 rad/s, T = 0.2 s,
#   Lambda = 0.5, Gamma_P = 20 and Gamma_I = 200 for e, psi, x_m; 1e-3 / 1 for u_m.
#   thesis_tracking (ideal actuators, the thesis model): RMS angle error after 5 s ~ 1.8e-4, 1.4e-4,
#   7e-5 rad (roll, pitch, yaw).
# LIMITATION of this set: with the full actuator chain (motor lag 12.5/25 ms) it is not robust:
#   thesis references with motor lag -> pitch RMS ~ 3e-3 rad (oscillating); steps, tilt_recovery and
#   hand_push scenarios diverge (the gains wind up once the torque saturates).
# Variants tried for the full actuator chain (RMS roll/pitch/yaw in rad; none keeps thesis_tracking <= 2e-3):
#   T: [1.0]*3             no divergence: tilt_recovery 1.7e-2/1.3e-2/4.5e-2, steps 4.8e-4/6.1e-3/7.1e-3,
#                          thesis refs + motor lag 2.4e-4/5.9e-3/8.7e-3, thesis_tracking 2.2e-4/1.3e-4/9.5e-3
#   pfc_D: [0.1]*3, pfc_s0: [10.0]*3   (larger PFC, passive past the motor corner): steps 2.6e-2/5.4e-2/3.1e-2,
#                          tilt_recovery 2.0e-2/1.6e-2/8.7e-3, thesis_tracking 2.4e-3/5.4e-3/1.4e-2 (PFC offset)
#   T: [0.4]*3             steps 1.3e-3/6.6e-3/7.0e-3 but tilt_recovery still diverges
#   T: [1.0, 1.0, 0.3], Lambda: [0.0]*3   best tracking set found: thesis_tracking 2.8e-4/2.3e-4/1.8e-5,
#                          thesis refs + motor lag 3.3e-4/2.5e-4/1.8e-5, steps 3.9e-4/8.4e-4/6.3e-3, but
#                          tilt_recovery (yaw 0.8) and hand_push (0.6/0.26/0.2) are poor
#   (config/body_rate.yaml, the MAVLink body-rate setup, builds on this file's T, Lambda and Gamma values)
# SLOWER K_Ix ADAPTATION: gamma_i_x = 10 (200 in the set above; docs/robustness.md section 3c): at 200 the
#   thesis cells with motor lag x2 or 10-30 ms delay diverged (full actuators, 20 s); at 10 they read 1.01-1.05x.
# Theorem 2.2 PFC (pfc: inverse): the defaults k = 20, z = 2, p = 40 pass the minimum-phase check with
#   the 25 ms lag; stiffer leads (k >= 200) stabilise the rigid body but not the lagged one and are refused.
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
    pfc_reference: false          # true: y_f offset by the PFC of the ideal torque (robustness.md 3i)
    # nominal axis inertias for the PFC minimum-phase check only (kg m^2) [1e-12, 1e+06]
    nominal_inertia: [0.029125, 0.029125, 0.055225]
    # nominal actuator time constant for the PFC check (s) [0, 10]
    nominal_actuator_lag: 0.025
    # synergetic time constant T of the manifold T psi_dot + psi = 0 (s) [0, 1000]
    T: [0.2, 0.2, 0.2]
    # integral weight Lambda of the macro-variable psi (1/s) [0, 1000]
    Lambda: [0.5, 0.5, 0.5]
    # anti-windup clip of integral(e_a) (rad s) [1e-09, 1e+09]
    e_integral_limit: [10.0, 10.0, 10.0]
    # bound |K_P| <= this per axis on every proportional gain Gamma_P s r (s scaled down for the adaptation beyond it) [1e-09, 1e+09]
    # nominal |K_P| <= 0.25 on thesis_tracking (unchanged by it); a large error (a restart far off, a starved
    # loop) otherwise grows K_P quadratically (5.6e4 in a wall-clock soak) and the torque chatters
    gain_bound_p: [20.0, 20.0, 20.0]
    # proportional adaptation weights Gamma_P for the output error e_a [0, 1e+09]
    gamma_p_e: [20.0, 20.0, 20.0]
    # integral adaptation weights Gamma_I for the output error e_a [0, 1e+09]
    gamma_i_e: [200.0, 200.0, 200.0]
    # sigma-modification leak of K_I for the output error e_a (1/s) [0, 10000]
    sigma_e: [0.0, 0.0, 0.0]
    # initial integral gain K_I(0) for the output error e_a [-1e+06, 1e+06] (construction only)
    k_i0_e: [0.0, 0.0, 0.0]
    # projection bound |K_I| <= bound for the output error e_a [1e-09, 1e+09]
    gain_bound_e: [1000.0, 1000.0, 1000.0]
    # proportional adaptation weights Gamma_P for the macro-variable psi [0, 1e+09]
    gamma_p_s: [20.0, 20.0, 20.0]
    # integral adaptation weights Gamma_I for the macro-variable psi [0, 1e+09]
    gamma_i_s: [200.0, 200.0, 200.0]
    # sigma-modification leak of K_I for the macro-variable psi (1/s) [0, 10000]
    sigma_s: [0.0, 0.0, 0.0]
    # initial integral gain K_I(0) for the macro-variable psi [-1e+06, 1e+06] (construction only)
    k_i0_s: [0.0, 0.0, 0.0]
    # projection bound |K_I| <= bound for the macro-variable psi [1e-09, 1e+09]
    gain_bound_s: [1000.0, 1000.0, 1000.0]
    # proportional adaptation weights Gamma_P for the model state x_m (interleaved y_m, y_m_dot) [0, 1e+09]
    gamma_p_x: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0]
    # integral adaptation weights Gamma_I for the model state x_m (interleaved y_m, y_m_dot) [0, 1e+09]
    gamma_i_x: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
    # sigma-modification leak of K_I for the model state x_m (interleaved y_m, y_m_dot) (1/s) [0, 10000]
    sigma_x: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # initial integral gain K_I(0) for the model state x_m (interleaved y_m, y_m_dot) [-1e+06, 1e+06] (construction only)
    k_i0_x: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # projection bound |K_I| <= bound for the model state x_m (interleaved y_m, y_m_dot) [1e-09, 1e+09]
    gain_bound_x: [1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0]
    # proportional adaptation weights Gamma_P for the model input u_m [0, 1e+09]
    gamma_p_u: [0.001, 0.001, 0.001]
    # integral adaptation weights Gamma_I for the model input u_m [0, 1e+09]
    gamma_i_u: [1.0, 1.0, 1.0]
    # sigma-modification leak of K_I for the model input u_m (1/s) [0, 10000]
    sigma_u: [0.0, 0.0, 0.0]
    # initial integral gain K_I(0) for the model input u_m [-1e+06, 1e+06] (construction only)
    k_i0_u: [0.0, 0.0, 0.0]
    # projection bound |K_I| <= bound for the model input u_m [1e-09, 1e+09]
    gain_bound_u: [1000.0, 1000.0, 1000.0]
    # nominal sensing + actuation delay of the loop (s), used by the PFC design check (Pade approximant) a number in [0, 1]
    nominal_loop_delay: 0.0
    # e-modification leak of K_I for the output error e_a, times |w| (1/(rad s)) a list of 3 numbers in [0, 1e+06]
    emod_e: [0.0, 0.0, 0.0]
    # e-modification leak of K_I for the macro-variable psi, times |w| (1/(rad s)) a list of 3 numbers in [0, 1e+06]
    emod_s: [0.0, 0.0, 0.0]
    # e-modification leak of K_I for the model state x_m (interleaved y_m, y_m_dot), times |w| (1/(rad s)) a list of 6 numbers in [0, 1e+06]
    emod_x: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # e-modification leak of K_I for the model input u_m, times |w| (1/(rad s)) a list of 3 numbers in [0, 1e+06]
    emod_u: [0.0, 0.0, 0.0]
    # target of the sigma / e-modification leak: 'zero' (thesis eq. 1.57) or 'initial' (K_I is pulled back to K_I(0), the nominal stabilising gains) one of 'zero', 'initial'
    leak_to: zero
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
    gyro_bias_estimate: false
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
