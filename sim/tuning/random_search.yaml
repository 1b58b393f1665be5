# Equal-effort seeded random search for every controller on the nominal Iris and one training
# perturbation (`fo-control tune random_search --output DIR`): 13 evaluated trials each (the
# shipped file first), factors in [1/2, 2] on the main gains of each file.
name: random_search
description: every controller, the same random-search budget, nominal + constant disturbance
scenarios: [thesis_tracking, hard_maneuver]
overrides: {duration: 8.0, plant.actuator: full}
perturbations:
  - name: nominal
  - apply: disturbance_10
metrics: {t_from: 2.7, diverge_above: 1.0}
trials: 13
seed: 0
sampler: random
cost: {effort: 0.0, saturation: 0.0}
controllers:
  pid:
    space:
      att_p: {scale: [0.5, 2.0], log: true}
      rate_p: {scale: [0.5, 2.0], log: true}
      rate_d: {scale: [0.5, 2.0], log: true}
      rate_i: {scale: [0.5, 2.0], log: true}
  dsac:
    space:
      gamma_i_e: {scale: [0.5, 2.0], log: true}
      k_i0_e: {scale: [0.5, 2.0], log: true}
      gain_bound_e: {scale: [0.5, 2.0], log: true}
  fodsac:
    space:
      gamma_i_e: {scale: [0.5, 2.0], log: true}
      k_i0_e: {scale: [0.5, 2.0], log: true}
      gain_bound_e: {scale: [0.5, 2.0], log: true}
  asc:
    space:
      gamma_i_e: {scale: [0.5, 2.0], log: true}
      pfc_D: {scale: [0.5, 2.0], log: true}
      T: {scale: [0.5, 2.0], log: true}
