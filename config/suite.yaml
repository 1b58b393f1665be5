# Shared settings of the node suite (ROS 2 parameter file; `/**` = every node).
# `fo-control up` and launch/sim.launch.py pass this file first, then each node's own file,
# then the choices of the run (mode, rate, algorithm, scenario, duration, ...) as a last,
# node-specific file (fo_control_ros.nodes.suite.node_parameters).
#
# How `-p name:=value` interacts with these files (rcl's rules): `-p` counts as a `/**` entry, and
# a node-specific entry (e.g. `controller:` in controller_node.yaml) wins over any `/**` entry,
# whatever the order. So `ros2 run fo_control_ros controller --ros-args --params-file
# config/controller_node.yaml -p input_timeout:=0.05` keeps the file's 0.02. To override a key
# that a node file sets, pass a later file with a `<node>:` section (entries of the same kind:
# the last file wins), or use `fo-control up --params-file` / the launch arguments.
/**:
  ros__parameters:
    # wall: fixed-rate loops on the wall clock; lockstep: the plant publishes /clock and advances
    # only when the command for the current step has arrived (deterministic, faster than real time).
    mode: lockstep
    # Step rate (Hz) of plant, reference model and controller; must be the same in all three.
    rate: 1000.0
