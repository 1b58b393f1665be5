# The robustness table of the adaptive controllers against the PID: every controller with its shipped
# parameter file (ASC three times: asc.yaml, tuned against the PID, asc_actuators.yaml, and
# asc_robust.yaml for delayed loops, docs/robustness.md section 3g), on the
# thesis references (ideal actuators, the thesis model) and on the attitude steps (full actuator
# chain: mixer, rotor limits, motor lag), under each perturbation alone and the combined pairs. 10 Monte Carlo seeds (the noise generator; the other perturbations are
# deterministic). The report divides each cell's RMS by the same controller's nominal RMS.
#
# What the scenario schema expresses directly: inertia (plant.inertia_scale), input delay, gyro
# noise and bias, the dead zone, torque pulses (the hand push), the vehicle. Motor lag and the
# reference frequency have no scenario key: the campaign's scale.motor_lag (vehicle tau_up/tau_down)
# and scale.frequency (sine omega, step times) act on them; motor lag exists on the full chain only.
# The dead zone and the constant disturbances are the named perturbations of
# fo_control_ros/simulation/perturbations.py (`apply:`), defined once for this file and the
# `fo-control robustness` table: the dead zone's break points are 20 % (b_r) and 50 % (b_l) of each
# controller's own nominal peak |u| per axis, slopes 1.05 (source 003 example 1).
name: robustness
description: 5 controllers (7 parameter sets) x 2 maneuvers x 16-18 perturbations x 10 seeds, ratio to each controller's nominal RMS
controllers:
  asc: {}
  asc_actuators: {algorithm: asc, params_file: config/asc_actuators.yaml}   # ASC, adaptive K_x, K_u
  asc_robust: {algorithm: asc, params_file: config/asc_robust.yaml}         # ASC for 30 ms delay
  dsac: {}
  fodsac: {}
  sac: {}
  pid: {}
scenarios: [thesis_tracking, steps]
perturbations:
  - name: nominal
  - name: inertia
    grid: {plant.inertia_scale: [0.5, 2.0]}
  - name: motor_lag_x2
    set: {scale.motor_lag: 2.0}
    scenarios: [steps]
  - name: input_delay
    grid: {plant.input_delay: [0.01, 0.02, 0.03]}
  - apply: dead_zone
  - apply: disturbance_10
  - apply: payload_x1.5
  - name: gyro_noise
    set: {plant.gyro_noise: 0.005}
  - name: gyro_bias
    set: {plant.gyro_bias: [0.002, -0.001, 0.0015]}
  - name: frequency                # the sine references only (faster steps just end earlier)
    grid: {scale.frequency: [2.0, 3.0]}
    scenarios: [thesis_tracking]
  - name: hand_push
    set:
      plant.disturbances:
        - {type: pulse, torque: [0.8, 0.0, 0.0], t0: 6.0, duration: 0.3}
        - {type: pulse, torque: [0.0, 0.6, 0.2], t0: 11.0, duration: 0.3}
  - name: crazyflie
    set: {vehicle: crazyflie}
  - name: inertia_x2+delay_20ms
    set: {plant.inertia_scale: 2.0, plant.input_delay: 0.02}
  - apply: dead_zone&input_delay_20ms
  - name: motor_lag_x2+delay_20ms
    set: {scale.motor_lag: 2.0, plant.input_delay: 0.02}
    scenarios: [steps]
  - name: inertia_x2+gyro_noise
    set: {plant.inertia_scale: 2.0, plant.gyro_noise: 0.005}
repeats: 10
seed: 1
baseline: nominal
metrics: {t_from: 5.0, names: [rms, max_abs_e, effort, max_abs_u], diverge_above: 1.0}
