# ASC on REALISTIC ACTUATORS (full chain: X mixer, rotor-speed limits, motor lag 12.5 ms up / 25 ms
# down) and for the SITL vehicle. Same controller and layout as config/asc.yaml (this project's ASC
# formulation, docs/controllers.md, fo_control_ros/control/asc.py); only the values differ.
#   fo-control compare --scenario hand_push --controllers asc,dsac,pid   uses config/asc.yaml; load this
#   file with control.load_params('asc', path=paths.share_path('config', 'asc_actuators.yaml')) or as the
#   controller node's ROS parameter file (ros2 run fo_control_ros controller --ros-args --params-file
#   config/asc_actuators.yaml); `fo-control sim/compare` take it only as --param overrides.
#
# Why the quick-check set (config/asc.yaml) diverges with motor lag. One axis is G = b/(s^2 (tau s + 1)),
# b = 1/J; the PFC F = D s0/(s + s0). The augmented plant G + F has the zeros of
#   D s0 tau s^3 + D s0 s^2 + b s + b s0      (Routh: minimum-phase iff s0 tau < 1; rel. degree 1)
# D = 0.02, s0 = 20 passes that check (zeros -8.7+-54j, -22.6 on roll), but the zero pair is nearly
# undamped (zeta 0.16), and a constant gain K on e_a (u = K e_a, which the adaptive law approaches)
# leaves the closed loop UNSTABLE for every K from 3 to 300 N m/rad (roll poles +0.8..+4.4 +- 10..48j;
# stable only for K > ~350, and then barely): the "almost" in ASPR needs gains the torque limit and 1 kHz loop never
# give. Starting from K = 0, the gains wind up while the loop oscillates into saturation.
#
# Design of this set (reasoning from the ASPR condition, then checked by simulation):
#  1. PFC D = 0.1 rad/(N m), s0 = 10 rad/s: s0 tau = 0.25 < 1 (s0 well below the 40-80 rad/s motor
#     corners) and D s0 = 1 large enough that the PFC, not the lag, sets the zeros: roll zeros
#     -13.2+-29j, -13.5 (tau 25 ms), yaw -9.0+-15.7j, -22. Closed loop with the fixed gain K on e_a,
#     worst damping ratio for K = 50 / 100 / 200 / 500:  roll 0.15/0.24/0.32/0.38 (tau 25 ms),
#     0.33/0.48/0.61/0.71 (12.5 ms); yaw 0.26/0.36/0.43/0.47; inertia x1.6 roll 0.24/0.35/0.42/0.47:
#     stable and damped for every gain above ~30, so the adaptation cannot drive it unstable by raising
#     gains. Larger D (0.2-0.3) damps more but the PFC's DC gain D becomes an angle error (e = e_a + y_f,
#     y_f -> D u): hand_push RMS 2.5e-2 (D 0.2, s0 8) vs 1.3e-2 here; D = 0.05 with s0 <= 10 has
#     roll zeta <= 0 for K <= 100.
#  2. Nominal initial gains K_I0: k_i0_e = k_i0_s = 50, i.e. an effective e_a gain K_e + K_s = 100 at
#     t = 0 (zeta >= 0.24 above) instead of K = 0 (double integrator + lag: the unstable end of the locus).
#     Crossover ~ K D s0 = 100 rad/s: below 1/(7 ms sensing+actuation delay of sensor_noise); K = 1000
#     still runs but with ~6x the error on sensor_noise (RMS 3.9e-3).
#  3. Gamma_P = 2 (was 20) for e, psi, x_m: s = T psi_dot + psi contains -T y_f_dot = -T s0 (D u - y_f),
#     a direct path from the last torque, so K_P = Gamma_P s r makes a one-sample loop of gain
#     Gamma_P |r|^2 T s0 D; with Gamma_P = 20, |y_m| = 0.6 rad and D s0 >= 1.5 that exceeds 1 and the
#     torque chatters between the limits (seen with D 0.3, s0 5). Here 2 * 0.36 * 0.2 * 1 = 0.14.
#  4. Gamma_I = 2000 for e, psi (adaptation fast enough to matter: with K_I0 = 0, Gamma_I 2e5 and
#     Lambda 0.5 the loop still finds its gains: steps RMS 2.5e-3, hand_push 1.5e-2); 200 for x_m, 1 for u_m as before.
#  5. Safeguards: projection |K_Ie|, |K_Is| <= 250 (effective gain <= ~500, inside the damped range above;
#     K = 1000 still ran on sensor_noise), |K_Ix|, |K_Iu| <= 100; sigma leak 0.01 1/s on the feed-forward gains x_m, u_m (they
#     drift with noise); NO leak on K_e, K_s: the sigma term pulls K_I to 0, which is the unstable end
#     (a leak towards K_I0 would need a code change).
#     e_integral_limit 0.02 rad s (K_s Lambda 0.02 = 2 N m, about the torque limit: real anti-windup).
#  6. Lambda = 2 1/s (was 0.5): the transient's integral unwinds in ~0.5 s (tilt_recovery RMS 1.9e-4
#     vs 1.2e-3 with 0.5); T = 0.2 s as before (0.05-0.5 change little here, 0.5 slows tilt recovery).
#
# Measured (offline runner, 1 kHz, full scenario durations; RMS of y_m - true angle after the scenario's
# metrics t_from; max|e| over that window unless noted), roll / pitch / yaw, rad:
#   scenario (t_from)      this set                           asc.yaml set (default)       dsac.yaml             pid.yaml
#   steps (1 s)        RMS 2.4e-4 1.4e-4 9.4e-4  max 5.4e-3    RMS 1.2 0.47 4.7 (diverges)   2.7e-3 2.9e-3 5.3e-3   6.3e-4 4.5e-4 2.1e-3  max 7.5e-3
#   tilt_recovery (3)  RMS 1.9e-4 9.3e-5 6.2e-6  max 6.8e-4    RMS 4.9 0.75 4.8 (diverges)   5.2e-3 3.5e-3 2.2e-3   8.6e-5 2.4e-5 4.5e-4  max 1.5e-3
#   hand_push (4)      RMS 1.3e-2 9.7e-3 3.5e-3  max 8.6e-2    RMS 2.8 0.56 43 (diverges)    1.9e-2 1.7e-2 3.6e-3   3.6e-2 2.7e-2 6.7e-3  max 2.3e-1
#   inertia_change (5) RMS 2.1e-4 1.7e-4 9.7e-5  max 3.2e-4    RMS 5.1e-3 1.3e-2 7.5e-4      5.9e-4 4.6e-4 3.3e-5   2.5e-4 2.8e-4 1.9e-4  max 5.0e-4
#   sensor_noise (5)   RMS 6.1e-4 6.8e-4 2.1e-4  max 2.1e-3    RMS 1.5 0.26 27 (diverges)    2.5e-3 5.2e-4 1.5e-3   7.1e-4 6.4e-4 4.4e-4  max 1.3e-3
#   thesis_tracking    RMS 1.4e-4 1.3e-4 6.9e-5 (ideal actuators, for reference; asc.yaml: 1.8e-4 1.4e-4 7.2e-5)
# (tilt_recovery's max over the whole run is its initial tilt, 0.41 rad.) Checked by
# test/test_control_asc_actuators.py.
# Robustness of this set (max over axes RMS / max|e| after t_from; same runner, modified scenarios):
#   motor lag x2 (25/50 ms): steps 1.0e-3/6.5e-3, hand_push 1.4e-2/0.11      (pid 2.1e-3/8.2e-3, 3.8e-2/0.25)
#   inertia x2: steps 2.0e-3/1.1e-2, hand_push 1.4e-2/0.10; inertia x0.5: steps 4.5e-4/2.6e-3
#   250 Hz loop (dt 4 ms, plant too): steps, tilt_recovery, hand_push, inertia_change within 10 % of the
#     1 kHz numbers; sensor_noise (its delays rounded to 4 + 4 ms) 1.1e-3/3.7e-3
#   sensing + actuation delay 10 + 5 ms: steps 1.4e-3/5.6e-3, hand_push 1.6e-2/0.11; 12 + 5 ms still fine
#   SITL vehicle over MAVLink/UDP (torque mode, 250 Hz lockstep, mavlink.flight.fly_loopback): hand_push
#     max|e| 0.086 rad over the flight (pid 0.23), steps RMS 2.3e-4 1.4e-4 9.4e-4, max 5.4e-3
#   DELAY LIMIT: 15 + 5 ms and more DIVERGE (errors of 10-100 rad; pid survives 20 + 10 ms). The PFC
#   runs undelayed beside the delayed plant, so G e^(-s theta) + F is minimum-phase only while F
#   dominates G where the delay turns the phase (|F| ~ D s0/w vs |G| ~ b/w^2 at w ~ 1/theta);
#   lowering the gains (bounds 50-75) does not help, and once the loop oscillates the adaptation
#   raises K_e, K_s to their bounds.
# HIGH-LATENCY VARIANT (links with 20-30 ms total delay): pfc_D: [0.3, 0.3, 0.3] (s0 10, rest as here):
#   survives 20 + 10 ms (steps 4.1e-3/1.5e-2, hand_push 5.3e-2/0.37; diverges at 40 + 10 ms), but the
#   larger PFC DC gain costs tracking: steps 3.0e-3/1.5e-2, hand_push 4.3e-2/0.30 (worse than pid's
#   0.23 rad peak), tilt_recovery 1.9e-4, inertia_change 6.2e-4, sensor_noise 1.2e-3.
# Theorem 2.2 inverse PFC (pfc: inverse, F = (s + p)/(k (s + z)), DC gain p/(k z)) tried with this set:
#   bounded but worse, its DC gain becomes angle error: k 20, z 2, p 40 (DC 1 rad/(N m)), K_I0 = 0:
#   steps 7.8e-3/3.2e-2, hand_push 7.7e-2/0.47; k 100, z 10, p 100: steps 2.5e-2, hand_push 3.0e-2/0.25,
#   tilt_recovery 0.40 (not levelled); with K_I0 = 50 every tried inverse PFC settles with offsets of 0.1-0.7 rad.
# Costs, honestly: (a) the gains hardly adapt on these scenarios (|K_e + K_s| stays within 100 +- 1
# except tilt_recovery, 78..133): most of the performance is the nominal K_I0 on the PFC-augmented error,
# the adaptation trims it; (b) the proportional angle-error gain passes angle noise to the torque:
# sensor_noise mean |u_k - u_k-1| ~ 0.12 N m per step vs 0.009 for PID (the motor lag filters it);
# (c) a steady disturbance torque d leaves an angle offset ~ D d (0.1 rad per N m) because Lambda
# drives e_a, not e, to zero (the price of every PFC with DC gain).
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
    pfc_D: [0.1, 0.1, 0.1]
    # first-order PFC corner frequency s0 per axis (rad/s) [1e-06, 1e+06]
    pfc_s0: [10.0, 10.0, 10.0]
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
    sigma_e: [0.0, 0.0, 0.0]
    # initial integral gain K_I(0) for the output error e_a [-1e+06, 1e+06] (construction only)
    k_i0_e: [50.0, 50.0, 50.0]
    # projection bound |K_I| <= bound for the output error e_a [1e-09, 1e+09]
    gain_bound_e: [250.0, 250.0, 250.0]
    # proportional adaptation weights Gamma_P for the macro-variable psi [0, 1e+09]
    gamma_p_s: [2.0, 2.0, 2.0]
    # integral adaptation weights Gamma_I for the macro-variable psi [0, 1e+09]
    gamma_i_s: [2000.0, 2000.0, 2000.0]
    # sigma-modification leak of K_I for the macro-variable psi (1/s) [0, 10000]
    sigma_s: [0.0, 0.0, 0.0]
    # initial integral gain K_I(0) for the macro-variable psi [-1e+06, 1e+06] (construction only)
    k_i0_s: [50.0, 50.0, 50.0]
    # projection bound |K_I| <= bound for the macro-variable psi [1e-09, 1e+09]
    gain_bound_s: [250.0, 250.0, 250.0]
    # proportional adaptation weights Gamma_P for the model state x_m (interleaved y_m, y_m_dot) [0, 1e+09]
    gamma_p_x: [2.0, 2.0, 2.0, 2.0, 2.0, 2.0]
    # integral adaptation weights Gamma_I for the model state x_m (interleaved y_m, y_m_dot) [0, 1e+09]
    gamma_i_x: [200.0, 200.0, 200.0, 200.0, 200.0, 200.0]
    # sigma-modification leak of K_I for the model state x_m (interleaved y_m, y_m_dot) (1/s) [0, 10000]
    sigma_x: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01]
    # initial integral gain K_I(0) for the model state x_m (interleaved y_m, y_m_dot) [-1e+06, 1e+06] (construction only)
    k_i0_x: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # projection bound |K_I| <= bound for the model state x_m (interleaved y_m, y_m_dot) [1e-09, 1e+09]
    gain_bound_x: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]
    # proportional adaptation weights Gamma_P for the model input u_m [0, 1e+09]
    gamma_p_u: [0.001, 0.001, 0.001]
    # integral adaptation weights Gamma_I for the model input u_m [0, 1e+09]
    gamma_i_u: [1.0, 1.0, 1.0]
    # sigma-modification leak of K_I for the model input u_m (1/s) [0, 10000]
    sigma_u: [0.01, 0.01, 0.01]
    # initial integral gain K_I(0) for the model input u_m [-1e+06, 1e+06] (construction only)
    k_i0_u: [0.0, 0.0, 0.0]
    # projection bound |K_I| <= bound for the model input u_m [1e-09, 1e+09]
    gain_bound_u: [100.0, 100.0, 100.0]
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
