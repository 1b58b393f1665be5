# Stabilisation from an initial tilt (e.g. released by hand), level setpoint, full actuator chain
# (X mixer, rotor limits, motor lag).
name: tilt_recovery
description: level the vehicle from an initial tilt of (0.4, -0.3, 0.2) rad with 0.5 rad/s roll rate
duration: 10.0
dt: 0.001
vehicle: iris
initial:
  angles: [0.4, -0.3, 0.2]
  body_rates: [0.5, 0.0, 0.0]
setpoint: {roll: 0.0, pitch: 0.0, yaw: 0.0}
plant:
  actuator: full
metrics:
  t_from: 3.0
