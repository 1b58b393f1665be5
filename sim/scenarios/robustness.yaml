# The thesis tracking case on a wrong vehicle: true inertia doubled and an actuator dead zone of 10 %
# of the torque limit on every axis (source 003 eq. 3, slopes 1). Controllers keep their nominal
# parameters; the comparison adaptive vs fixed PID is made here.
name: robustness
description: thesis_tracking with the inertia doubled and a 10 % (of torque limit) dead zone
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
metrics:
  t_from: 5.0
