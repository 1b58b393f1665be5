# Thesis section 1.6 (docs/controllers.md, DSAC): sinusoidal roll/pitch references, yaw 0.6 rad, zero initial
# conditions, 20 s at 1 kHz. Ideal actuators: the plant is exactly the thesis model (eqs 1.59-1.61),
# torque applied directly (saturated at the Iris torque limit).
name: thesis_tracking
description: Thesis section 1.6 tracking case, u_m = (0.3 sin(0.5 t), 0.3 sin(0.5 t + 1), 0.6) rad
duration: 20.0
dt: 0.001
vehicle: iris
setpoint:
  roll: {type: sine, amplitude: 0.3, omega: 0.5, phase: 0.0}
  pitch: {type: sine, amplitude: 0.3, omega: 0.5, phase: 1.0}
  yaw: 0.6
plant:
  actuator: ideal
metrics:
  t_from: 5.0
