# Inertia change in flight (e.g. a payload picked up): the thesis references, true inertia x1.6 from
# t = 10 s. Full actuator chain.
name: inertia_change
description: thesis references; inertia scaled by 1.6 at t = 10 s
duration: 20.0
dt: 0.001
vehicle: iris
setpoint:
  roll: {type: sine, amplitude: 0.3, omega: 0.5, phase: 0.0}
  pitch: {type: sine, amplitude: 0.3, omega: 0.5, phase: 1.0}
  yaw: 0.6
plant:
  actuator: full
  events:
    - {time: 10.0, inertia_scale: 1.6}
metrics:
  t_from: 5.0
