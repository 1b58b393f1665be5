# The same tuning budget for every shipped controller, the PID included, on the table's setting
# (full actuator model, 20 s, RMS from 5 s): the nominal Iris and five training perturbations, on
# both maneuvers. The other perturbations of the robustness table are held out. Four main gains
# per controller, as factors on the shipped file's values (factor 1 = the shipped set, evaluated
# first): loop gains over [0.1, 10], the adaptive laws' adaptation rates over [0.1, 1000]. The
# PFC of ASC stays as shipped (below 0.9x its D the PFC design check refuses it). The cost is the
# geometric mean over the twelve cells, so the thesis references and the hard maneuver count
# alike.
name: fair
description: every controller, the same TPE budget, nominal + 5 training perturbations, 2 maneuvers
scenarios: [thesis_tracking, hard_maneuver]
overrides: {duration: 20.0, plant.actuator: full}
perturbations:
  - name: nominal
  - apply: disturbance_10
  - apply: inertia_x2
  - apply: dead_zone
  - apply: input_delay_20ms
  - apply: gyro_noise_bias
metrics: {t_from: 5.0, diverge_above: 1.0}
trials: 120
seed: 3
sampler: tpe
cost: {effort: 0.0, saturation: 0.1, aggregate: geometric}
controllers:
  pid:
    space:
      att_p: {scale: [0.1, 10.0], log: true}
      rate_p: {scale: [0.1, 10.0], log: true}
      rate_i: {scale: [0.1, 10.0], log: true}
      rate_d: {scale: [0.1, 10.0], log: true}
  asc:
    space:
      k_i0_e: {scale: [0.1, 10.0], log: true}
      T: {scale: [0.1, 10.0], log: true}
      Lambda: {scale: [0.1, 10.0], log: true}
      gamma_i_e: {scale: [0.1, 1000.0], log: true}
  dsac:
    space:
      k_i0_e: {scale: [0.1, 10.0], log: true}
      gain_bound_e: {scale: [0.1, 10.0], log: true}
      gain_bound_p: {scale: [0.1, 10.0], log: true}
      gamma_i_e: {scale: [0.1, 1000.0], log: true}
  fodsac:
    space:
      k_i0_e: {scale: [0.1, 10.0], log: true}
      gain_bound_e: {scale: [0.1, 10.0], log: true}
      gain_bound_p: {scale: [0.1, 10.0], log: true}
      gamma_i_e: {scale: [0.1, 1000.0], log: true}
