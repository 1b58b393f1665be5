# The thesis references on a fractional-order rigid body C D^0.9 omega = J^-1(-omega x J omega + tau)
# (FDE solver, SOE memory), ideal actuators: a plant whose rate dynamics have long memory.
name: fractional_plant
description: thesis references, fractional-order (alpha 0.9) body-rate dynamics
duration: 20.0
dt: 0.001
vehicle: iris
setpoint:
  roll: {type: sine, amplitude: 0.3, omega: 0.5, phase: 0.0}
  pitch: {type: sine, amplitude: 0.3, omega: 0.5, phase: 1.0}
  yaw: 0.6
plant:
  actuator: ideal
  fractional: {alpha: 0.9, memory: soe}
metrics:
  t_from: 5.0
