# The same tuning effort for the PID and for ASC on the nominal Iris: the thesis references (ideal
# actuators) and the attitude steps (full actuator chain), 6 s each, 40 evaluated trials per
# controller (TPE). Each search space has the controller's main loop gains, as factors on the
# shipped file's values (factor 1 = the shipped set, evaluated first).
name: nominal
description: PID and ASC, same budget, thesis references + steps on the nominal Iris
scenarios: [thesis_tracking, steps]
overrides: {duration: 6.0}
metrics: {t_from: 1.0, diverge_above: 1.0}
trials: 40
seed: 1
cost: {effort: 0.01, saturation: 0.1}
controllers:
  pid:
    space:
      att_p: {scale: [0.3, 3.0], log: true}
      rate_p: {scale: [0.3, 3.0], log: true}
      rate_i: {scale: [0.1, 10.0], log: true}
      rate_d: {scale: [0.1, 10.0], log: true}
  asc:
    space:
      T: {scale: [0.2, 5.0], log: true}
      Lambda: {scale: [0.1, 10.0], log: true}
      gamma_i_e: {scale: [0.1, 10.0], log: true}
      gamma_i_s: {scale: [0.1, 10.0], log: true}
      pfc_D: {scale: [0.3, 3.0], log: true}
