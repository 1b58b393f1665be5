# Attitude steps on each axis in turn, full actuator chain.
name: steps
description: steps roll 0.2 rad at 1 s, pitch -0.15 rad at 4 s, yaw 0.5 rad at 7 s, back to 0 at 10 s
duration: 14.0
dt: 0.001
vehicle: iris
setpoint:
  roll: {type: steps, times: [0.0, 1.0, 10.0], values: [0.0, 0.2, 0.0]}
  pitch: {type: steps, times: [0.0, 4.0, 10.0], values: [0.0, -0.15, 0.0]}
  yaw: {type: steps, times: [0.0, 7.0, 10.0], values: [0.0, 0.5, 0.0]}
plant:
  actuator: full
metrics:
  t_from: 1.0
