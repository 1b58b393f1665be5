"""The simulated node suite: plant, reference model, controller (and optionally the recorder).

    ros2 launch fo_control_ros sim.launch.py mode:=lockstep algorithm:=asc duration:=20.0 record:=run1

The node parameters come from the same ROS-free builder as `fo-control up`
(fo_control_ros.nodes.suite.node_parameters): config/suite.yaml, then each node's config file
(for the controller also config/<algorithm>.yaml), then the arguments of this launch as a last,
node-specific parameter file, so they win over the per-node files. In lockstep the plant
publishes /clock and the reference model and controller set use_sim_time.
"""
import tempfile

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from fo_control_ros.nodes.suite import LAUNCH_ARGUMENTS, node_parameters, options_from_launch, write_node_file

PACKAGE = 'fo_control_ros'


def _suite(context):
    opts = options_from_launch({name: LaunchConfiguration(name).perform(context)
                                for name, _, _, _ in LAUNCH_ARGUMENTS})
    directory = tempfile.mkdtemp(prefix='fo_launch_')
    actions, plant = [], None
    for name in opts.nodes:
        files, params = node_parameters(name, opts)
        node = Node(package=PACKAGE, executable=name, name=name, output='screen',
                    parameters=files + [write_node_file(name, params, directory)])
        plant = node if name == 'attitude_plant' else plant
        actions.append(node)
    # The plant ends after `duration`: stop the whole suite then (the recorder finalises its bag).
    actions.append(RegisterEventHandler(OnProcessExit(target_action=plant, on_exit=[
        EmitEvent(event=Shutdown(reason='attitude_plant ended'))])))
    return actions


def generate_launch_description():
    args = [DeclareLaunchArgument(name, default_value=default, description=text,
                                  **({'choices': list(choices)} if choices else {}))
            for name, default, text, choices in LAUNCH_ARGUMENTS]
    return LaunchDescription(args + [OpaqueFunction(function=_suite)])
