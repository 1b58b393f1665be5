# The thesis experiment's disturbance: while holding attitude, the vehicle is pushed by hand. Modelled
# as torque pulses (0.3 s) on roll at 5 s and on pitch and yaw at 10 s. Full actuator chain.
name: hand_push
description: hold level attitude (yaw 0.3 rad), hand pushes of 0.8 N m roll at 5 s, 0.6 N m pitch + 0.2 N m yaw at 10 s
duration: 15.0
dt: 0.001
vehicle: iris
setpoint: {roll: 0.0, pitch: 0.0, yaw: 0.3}
plant:
  actuator: full
  disturbances:
    - {type: pulse, torque: [0.8, 0.0, 0.0], t0: 5.0, duration: 0.3}
    - {type: pulse, torque: [0.0, 0.6, 0.2], t0: 10.0, duration: 0.3}
metrics:
  t_from: 4.0
