# Bitcraze Crazyflie 2 (source 004 eqs 1.59-1.67). Body frame FRD. Motor time constants are not in the
# sources: 15 ms up and down is an assumption of this project (typical of its brushed motors).
name: crazyflie
description: Crazyflie 2, 30 g, X configuration, arm 0.043 m
mass: 0.03
gravity: 9.81
inertia: [1.43e-5, 1.43e-5, 2.89e-5]
# arm 0.043 m at 45 deg: x = y = 0.043 / sqrt(2) = 0.030406 m. M1 front right, M2 rear right,
# M3 rear left, M4 front left; M1, M3 clockwise, M2, M4 counter-clockwise.
rotors:
  - {x: 0.030406, y: 0.030406, spin: -1}
  - {x: -0.030406, y: 0.030406, spin: 1}
  - {x: -0.030406, y: -0.030406, spin: -1}
  - {x: 0.030406, y: -0.030406, spin: 1}
k_thrust: 2.3e-8
k_moment: 7.8e-10
w_min: 0.0
w_max: 2500.0
tau_up: 0.015
tau_down: 0.015
