# Shared settings of the node suite (ROS 2 parameter file; `/**` = every node).
# `fo-control up` and launch/sim.launch.py pass this file first, then each node's own file,
# then the choices of the run (mode, rate, algorithm, scenario, duration, ...) as a last,
# node-specific file (fo_control_ros.nodes.suite.node_parameters).
#
# How `-p name:=value` interacts with these files (rcl's rules, measured with rclpy on Jazzy): rcl
# keeps one set of values per section key (`/**`, `/**/controller`, `/uav1/controller`, ...), in
# the order the keys first appear on the command line, a later value under a key already seen
# replacing the earlier one; a node applies the sets whose key matches it in that order, so the
# later key wins. `-p` counts as a `/**` entry. With this file first, `/**` is the first key: every
# node section after it (the shipped `/**/<node>` files) wins over `-p`, whatever the order. So
# `ros2 run fo_control_ros controller --ros-args --params-file config/suite.yaml --params-file
# config/controller_node.yaml -p input_timeout:=0.05` keeps the file's 0.02 (without suite.yaml
# first, the `-p` after the file wins). To override a key that a node file sets, pass a later file
# with a section under a key not seen before (`/uav1/controller`, or `controller` in the root
# namespace), or use `fo-control up --params-file` / the launch arguments: the run's choices go
# last under the node's full name.
/**:
  ros__parameters:
    # wall: fixed-rate loops on the wall clock; lockstep: the plant publishes /clock and advances
    # only when the command for the current step has arrived (deterministic, faster than real time).
    mode: lockstep
    # Step rate (Hz) of plant, reference model and controller; must be the same in all three.
    rate: 1000.0
