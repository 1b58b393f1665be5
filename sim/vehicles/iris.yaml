# PX4 SITL Iris (Gazebo iris model) (models: docs/architecture.md). Body frame FRD (x forward, y right, z down).
name: iris
description: PX4 SITL Iris quadrotor, 1.5 kg, X configuration
mass: 1.5                                # kg
gravity: 9.81                            # m/s^2; hover thrust = mass * gravity
inertia: [0.029125, 0.029125, 0.055225]  # kg m^2, diagonal (a 3x3 list is accepted too)
# Rotor positions (m, FRD) and spin (+1 = counter-clockwise seen from above: reaction torque +yaw).
# PX4 quad-X numbering: 0 front right CCW, 1 rear left CCW, 2 front left CW, 3 rear right CW.
rotors:
  - {x: 0.13, y: 0.22, spin: 1}
  - {x: -0.13, y: -0.20, spin: 1}
  - {x: 0.13, y: -0.22, spin: -1}
  - {x: -0.13, y: 0.20, spin: -1}
k_thrust: 5.84e-6        # N / (rad/s)^2: thrust = k_thrust w^2
k_moment: 3.504e-7       # N m / (rad/s)^2: drag torque = 0.06 m x thrust
w_min: 0.0               # rad/s
w_max: 1100.0            # rad/s
tau_up: 0.0125           # s, motor time constant when spinning up
tau_down: 0.025          # s, when spinning down
# torque_limit: [r, p, y] N m; default: the largest torque per axis the rotors can produce at hover thrust
