# A few dozen short cells (about a minute on 2 cores): every knob of the campaign file once.
# 2 controllers x 2 scenarios x 8 perturbations x 2 seeds = 64 cells of 6 s at 1 kHz.
name: smoke
description: pid and asc, 6 s of the thesis references and of the steps, one perturbation per kind
controllers:
  pid: {}
  asc: {}
scenarios: [thesis_tracking, steps]
overrides: {duration: 6.0}
perturbations:
  - name: nominal
  - name: inertia
    grid: {plant.inertia_scale: [0.5, 2.0]}
  - name: input_delay
    set: {plant.input_delay: 0.01}
  - name: gyro
    set: {plant.gyro_noise: 0.005, plant.gyro_bias: [0.002, -0.001, 0.0015]}
  - name: frequency_x2
    set: {scale.frequency: 2.0}
  - name: random_inertia
    random: {plant.inertia_scale: {type: loguniform, low: 0.7, high: 1.4}}
    samples: 2
repeats: 2
seed: 1
baseline: nominal
metrics: {t_from: 1.0, names: [rms, max_abs_e, effort, max_abs_u], diverge_above: 1.0}
