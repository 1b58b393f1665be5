"""The simulated node suite: plant, reference model, controller (and optionally the recorder).

    ros2 launch fo_control_ros sim.launch.py mode:=lockstep algorithm:=asc duration:=20.0 record:=run1
    ros2 launch fo_control_ros sim.launch.py namespace:=uav1
    ros2 launch fo_control_ros sim.launch.py vehicles:=2 algorithm:=asc,pid record:=fleet

The node parameters come from the same ROS-free builder as `fo-control up`
(fo_control_ros.nodes.suite.node_parameters): config/suite.yaml, then each node's config file
(for the controller also config/<algorithm>.yaml), then the arguments of this launch as a last,
node-specific parameter file, so they win over the per-node files. In lockstep the plant
publishes /clock (<namespace>/clock in a namespace) and the reference model and controller set
use_sim_time. Arguments a node would refuse fail the launch before any node starts; a node that
ends with an error fails it (fo_control_ros.nodes.launching).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction

from fo_control_ros.nodes.launching import suite_actions
from fo_control_ros.nodes.suite import LAUNCH_ARGUMENTS


def generate_launch_description():
    args = [DeclareLaunchArgument(name, default_value=default,
                                  description=text,
                                  **({'choices': list(choices)} if choices else {}))
            for name, default, text, choices in LAUNCH_ARGUMENTS]
    return LaunchDescription(args + [OpaqueFunction(function=suite_actions)])
