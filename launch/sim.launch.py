"""The simulated node suite: plant, reference model, controller (and optionally the recorder).

    ros2 launch fo_control_ros sim.launch.py mode:=lockstep algorithm:=asc duration:=20.0 record:=run1

Same parameters as `fo-control up`: config/suite.yaml, then each node's config file, then these
arguments. In lockstep the plant publishes /clock and every other node sets use_sim_time.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

PACKAGE = 'fo_control_ros'


def generate_launch_description():
    share = get_package_share_directory(PACKAGE)

    def config(name):
        return os.path.join(share, 'config', name)

    mode = LaunchConfiguration('mode')
    rate = LaunchConfiguration('rate')
    scenario = LaunchConfiguration('scenario')
    record = LaunchConfiguration('record')
    sim_time = PythonExpression(["'", mode, "' == 'lockstep'"])
    common = {'mode': mode, 'rate': rate}

    plant = Node(package=PACKAGE, executable='attitude_plant', name='attitude_plant', output='screen',
                 parameters=[config('suite.yaml'), config('plant.yaml'),
                             {**common, 'scenario': scenario, 'duration': LaunchConfiguration('duration')}])
    reference = Node(package=PACKAGE, executable='reference_model', name='reference_model', output='screen',
                     parameters=[config('suite.yaml'), config('reference.yaml'),
                                 {**common, 'scenario': scenario, 'use_sim_time': sim_time}])
    controller = Node(package=PACKAGE, executable='controller', name='controller', output='screen',
                      parameters=[config('suite.yaml'), config('controller_node.yaml'),
                                  {**common, 'algorithm': LaunchConfiguration('algorithm'),
                                   'use_sim_time': sim_time}])
    recorder = Node(package=PACKAGE, executable='recorder', name='recorder', output='screen',
                    condition=IfCondition(PythonExpression(["'", record, "' != ''"])),
                    # wall-clock receive times as log_time (rosbag2's default); its discovery timer
                    # must run before the first /clock
                    parameters=[config('recorder.yaml'), {'output': record}])

    return LaunchDescription([
        DeclareLaunchArgument('mode', default_value='lockstep', choices=['wall', 'lockstep'],
                              description='wall clock loops, or lockstep sim time driven by the plant'),
        DeclareLaunchArgument('rate', default_value='1000.0', description='step rate, Hz (100-2000)'),
        DeclareLaunchArgument('algorithm', default_value='asc', choices=['asc', 'dsac', 'fodsac', 'sac', 'pid'],
                              description='controller hosted by the controller node'),
        DeclareLaunchArgument('scenario', default_value='thesis_tracking', description='sim/scenarios name or path'),
        DeclareLaunchArgument('duration', default_value='0.0', description='simulated seconds (0 = until Ctrl-C)'),
        DeclareLaunchArgument('record', default_value='', description='bag directory to record to (empty: none)'),
        recorder, plant, reference, controller,
        # The plant ends after `duration`: stop the whole suite then (the recorder finalises its bag).
        RegisterEventHandler(OnProcessExit(target_action=plant, on_exit=[EmitEvent(event=Shutdown(
            reason='attitude_plant ended'))])),
    ])
