# The robustness table (docs/robustness.md): `fo-control robustness` runs this campaign, narrowed
# by its options, and `fo-control campaign robustness` runs the same cells.
#
# Every controller with its shipped file, DSAC with the options that serve it best (offset + adzi:
# the most accurate; + delay: out of the hard maneuver's limit cycles), ASC's file for delayed
# loops, and the ablation (each adaptive file with its adaptation frozen at the initial gains), on
# the table's two maneuvers (thesis: the thesis references; hard: steps, faster sines and two
# pushes) with ideal actuators and with the full actuator chain (mixer, rotor limits, motor lag).
# Each named perturbation of fo_control_ros/simulation/perturbations.py alone (those relative to
# the nominal peak torque, the dead zones, take it from the nominal cell's row), then the combined
# stage: per model and maneuver the two worst pairs of different families (mean ratio to the
# nominal over the variants), and the 30 ms delay with twice the motor lag on the full model.
name: robustness
description: 11 variants x 2 maneuvers x 2 actuator models x 22 perturbations, alone and the worst pairs
controllers:
  asc: {}
  dsac: {}
  fodsac: {}
  sac: {}
  pid: {}
  dsac+offset+adzi: {algorithm: dsac, overlays: [offset, adzi]}
  dsac+offset+adzi+delay: {algorithm: dsac, overlays: [offset, adzi, delay]}
  asc@asc_robust: {algorithm: asc, params_file: asc_robust}
  asc+frozen: {algorithm: asc, overlays: [frozen]}
  dsac+frozen: {algorithm: dsac, overlays: [frozen]}
  fodsac+frozen: {algorithm: fodsac, overlays: [frozen]}
scenarios:
  - {maneuver: thesis, model: ideal}
  - {maneuver: hard, model: ideal}
  - {maneuver: thesis, model: full}
  - {maneuver: hard, model: full}
overrides: {duration: 20.0, dt: 0.001}
perturbations:
  - name: nominal
  - apply: inertia_x0.5
  - apply: inertia_x2
  - apply: inertia_asym
  - apply: payload_x1.5
  - apply: motor_lag_x2
  - apply: input_delay_10ms
  - apply: input_delay_20ms
  - apply: input_delay_30ms
  - apply: dead_zone
  - apply: dead_zone_sym
  - apply: gyro_noise_bias
  - apply: ref_freq_x1.5
  - apply: ref_freq_x2
  - apply: ref_freq_x2.5
  - apply: ref_freq_x3
  - apply: step_0.8
  - apply: hand_push
  - apply: disturbance_5
  - apply: disturbance_10
  - apply: disturbance_15
  - apply: disturbance_ramp
  - apply: crazyflie
combined: {pairs: 2, corner: input_delay_30ms&motor_lag_x2}
baseline: nominal
metrics: {t_from: 5.0, names: [rms, max_abs_e], diverge_above: 1.0}
# the compiled closed-loop core where it covers the cell, else the Python loop (same trajectories)
core: auto
