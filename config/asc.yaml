# ASC (adaptive synergetic control), the shipped set: the values that differ from the defaults (docs/params.md).
/**/controller:
  ros__parameters:
    algorithm: asc
    scaling: vehicle
    gain_bound_p: [20.0, 20.0, 20.0]
    gamma_i_x: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
