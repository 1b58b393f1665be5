# The same tuning effort for the PID and for DSAC on the nominal Iris (docs/robustness.md section 6):
# the thesis references and the hard maneuver (sim/scenarios), 6 s each, the same small budget of
# evaluated trials per controller (TPE), four main gains each as factors on the shipped file's values
# (factor 1 = the shipped set, evaluated first).
name: robust_nominal
description: PID and DSAC, same budget, thesis references + hard maneuver on the nominal Iris
scenarios: [thesis_tracking, hard_maneuver]
overrides: {duration: 6.0}
metrics: {t_from: 2.0, diverge_above: 1.0}
trials: 8
seed: 1
cost: {effort: 0.01, saturation: 0.1}
controllers:
  pid:
    space:
      att_p: {scale: [0.3, 3.0], log: true}
      rate_p: {scale: [0.3, 3.0], log: true}
      rate_i: {scale: [0.1, 10.0], log: true}
      rate_d: {scale: [0.1, 10.0], log: true}
  dsac:
    space:
      gamma_p_e: {scale: [0.3, 3.0], log: true}
      gamma_i_e: {scale: [0.1, 10.0], log: true}
      gamma_i_x: {scale: [0.1, 10.0], log: true}
      k_i0_e: {scale: [0.3, 3.0], log: true}
