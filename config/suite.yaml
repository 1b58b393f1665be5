# Shared settings of the node suite (ROS 2 parameter file; `/**` = every node).
# `fo-control up` and launch/sim.launch.py pass this file first, then each node's own file,
# then the command-line choices (mode, rate, algorithm, scenario, duration).
/**:
  ros__parameters:
    # wall: fixed-rate loops on the wall clock; lockstep: the plant publishes /clock and advances
    # only when the command for the current step has arrived (deterministic, faster than real time).
    mode: lockstep
    # Step rate (Hz) of plant, reference model and controller; must be the same in all three.
    rate: 1000.0
