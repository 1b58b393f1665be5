"""The launch actions of the node suite (launch/sim.launch.py, launch/fleet.launch.py): the same
nodes and parameters as `fo-control up` (nodes/suite.py), as launch_ros Node actions.

A vehicle in a namespace runs its nodes there and remaps /clock to <namespace>/clock (its plant is
the clock of its own loop only); a fleet (vehicles > 1) runs uav1..uavN and one recorder for all.
Arguments a node would refuse (rate, duration, algorithm, namespace) stop the launch with an error
before any node starts; a node that ends with an error ends the launch with an error too.
"""
import dataclasses
import tempfile

from fo_control_ros.nodes.suite import (LAUNCH_ARGUMENTS, fleet_record_regex, node_parameters,
                                        plan_from_launch, ros_arguments, write_node_file)

PACKAGE = 'fo_control_ros'


class NodeFailed(RuntimeError):
    """A node of the suite ended with an error: the launch ends with a non-zero code."""


def plan_nodes(values):
    """[(node, its SuiteOptions)] of a launch from its argument strings (ValueError naming a bad
    argument): one vehicle's nodes, or every vehicle's and one recorder for the fleet."""
    opts, fleet = plan_from_launch(values)
    if fleet is None:
        return [(n, opts) for n in opts.nodes]
    plan = [(n, v) for v in fleet for n in v.nodes]
    if opts.record:
        rec = dataclasses.replace(opts, namespace='',
                                  overrides={'recorder': {'regex': fleet_record_regex(fleet)}})
        plan.insert(0, ('recorder', rec))
    return plan


def node_action(node, opts, directory):
    from launch_ros.actions import Node
    files, params = node_parameters(node, opts)
    args = ros_arguments(opts)
    remaps = [tuple(a.split(':=', 1)) for a in args[1::2] if not a.startswith('__ns')]
    return Node(package=PACKAGE, executable=node, name=node, output='screen',
                namespace='/' + opts.namespace.strip('/') if opts.namespace else '',
                remappings=remaps,
                parameters=files + [write_node_file(node, params, directory, opts.namespace)])


def suite_actions(context):
    """The actions of one launch: every node, a handler that ends the launch once every plant has
    flown its duration, and one that fails it when any node ends with an error."""
    from launch.actions import EmitEvent, RegisterEventHandler
    from launch.event_handlers import OnProcessExit
    from launch.events import Shutdown
    from launch.substitutions import LaunchConfiguration

    values = {name: LaunchConfiguration(name).perform(context) for name, *_ in LAUNCH_ARGUMENTS}
    plan = plan_nodes(values)            # a ValueError here fails the launch before any node
    directory = tempfile.mkdtemp(prefix='fo_launch_')
    nodes = [(name, node_action(name, o, directory)) for name, o in plan]
    plants = [a for name, a in nodes if name == 'attitude_plant']
    done = []

    def on_exit(event, ctx):
        if event.returncode not in (0, None) and not ctx.is_shutdown:
            raise NodeFailed(f'{event.action.name} ended with exit code {event.returncode}')
        if event.action in plants and event.action not in done:
            done.append(event.action)
            if len(done) == len(plants):
                return [EmitEvent(event=Shutdown(reason='every attitude_plant ended'))]
        return None

    return [a for _, a in nodes] + [
        RegisterEventHandler(OnProcessExit(target_action=a, on_exit=on_exit)) for _, a in nodes]
