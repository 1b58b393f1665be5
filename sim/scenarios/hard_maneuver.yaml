# The robustness table's "hard" maneuver on the Iris (fo_control_ros/robustness/cells.py builds the same
# one for any vehicle and duration): roll steps of +-0.35 rad every 2 s, pitch 0.3 rad at 2 rad/s, yaw 0.4 rad
# at 1 rad/s, and two hand pushes of 50 % (roll) and 40 % (pitch, yaw) of the torque limit for 0.2 s.
# The reference model 2/(s^2 + 3 s + 2) bounds the commanded angular acceleration (about 2 rad/s^2 per rad),
# so the torque share (30-60 % of the limit) comes from rejecting the pushes.
name: hard_maneuver
description: roll steps +-0.35 rad, pitch/yaw sines 2 and 1 rad/s, pushes of 40-50 % of the torque limit at 8 and 9.5 s
duration: 20.0
dt: 0.001
vehicle: iris
setpoint:
  roll: {type: steps, times: [0.0, 1.0, 3.0, 5.0, 7.0, 9.0, 11.0, 13.0, 15.0, 17.0, 19.0],
         values: [0.0, 0.35, -0.35, 0.35, -0.35, 0.35, -0.35, 0.35, -0.35, 0.35, -0.35]}
  pitch: {type: sine, amplitude: 0.3, omega: 2.0, phase: 0.5}
  yaw: {type: sine, amplitude: 0.4, omega: 1.0}
plant:
  actuator: full
  disturbances:
    - {type: pulse, torque: [1.422813, 0.0, 0.0], t0: 8.0, duration: 0.2}
    - {type: pulse, torque: [0.0, -0.7046312, 0.31043193], t0: 9.5, duration: 0.2}
metrics:
  t_from: 5.0
