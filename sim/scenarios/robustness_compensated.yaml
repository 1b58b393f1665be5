# robustness with the controller host compensating the (known) dead zone by the smooth inverse of
# source 003 eqs 4-5 in front of the controller output.
name: robustness_compensated
description: robustness with the smooth dead-zone inverse (eps 0.005 N m) in front of the controller
duration: 20.0
dt: 0.001
vehicle: iris
setpoint:
  roll: {type: sine, amplitude: 0.3, omega: 0.5, phase: 0.0}
  pitch: {type: sine, amplitude: 0.3, omega: 0.5, phase: 1.0}
  yaw: 0.6
plant:
  actuator: ideal
  inertia_scale: 2.0
  dead_zone: {m_r: 1.0, m_l: 1.0, b_r: 0.1, b_l: -0.1, relative: true}
host:
  dead_zone_inverse: {eps: 0.005}
metrics:
  t_from: 5.0
