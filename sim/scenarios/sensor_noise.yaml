# The thesis references with realistic sensing: gyro noise and bias, angle noise, a 5 ms measurement
# delay and a 2 ms actuator delay, full actuator chain. Seeded: every run is identical.
name: sensor_noise
description: thesis references with gyro noise 0.005 rad/s, bias, angle noise 1 mrad, 5 ms sensing and 2 ms actuation delay
duration: 20.0
dt: 0.001
vehicle: iris
setpoint:
  roll: {type: sine, amplitude: 0.3, omega: 0.5, phase: 0.0}
  pitch: {type: sine, amplitude: 0.3, omega: 0.5, phase: 1.0}
  yaw: 0.6
plant:
  actuator: full
  gyro_noise: 0.005
  gyro_bias: [0.002, -0.001, 0.0015]
  angle_noise: 0.001
  measurement_delay: 0.005
  input_delay: 0.002
  seed: 42
metrics:
  t_from: 5.0
