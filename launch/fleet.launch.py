"""Several vehicles in one ROS domain: uav1..uavN, each with its own plant, reference model and
controller in its namespace, one recorder for all (sim.launch.py with vehicles:=2 by default).

    ros2 launch fo_control_ros fleet.launch.py vehicles:=3 algorithm:=asc,pid,dsac record:=fleet
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction

from fo_control_ros.nodes.launching import suite_actions
from fo_control_ros.nodes.suite import LAUNCH_ARGUMENTS

DEFAULTS = {'vehicles': '2'}


def generate_launch_description():
    args = [DeclareLaunchArgument(name, default_value=DEFAULTS.get(name, default),
                                  description=text,
                                  **({'choices': list(choices)} if choices else {}))
            for name, default, text, choices in LAUNCH_ARGUMENTS]
    return LaunchDescription(args + [OpaqueFunction(function=suite_actions)])
