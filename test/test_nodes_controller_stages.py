"""The controller node declares the parameters of the stages chosen at start-up ('stages' or the
earlier flags, from -p or a parameter file), nothing else; their runtime ones stay runtime."""
import rclpy
from rclpy.parameter import Parameter

from fo_control_ros.control import controller_class
from fo_control_ros.control.stages import STAGE_OF


def _node(*args):
    from fo_control_ros.nodes.controller import ControllerNode
    rclpy.init(args=['node', '--ros-args'] + [x for a in args for x in ('-p', a)])
    return ControllerNode()


def test_the_node_declares_the_stages_given_at_start_up():
    node = _node('algorithm:=pid', 'dob:=fractional', 'dob_share:=0.5')
    try:
        assert node.controller.stages == ['gyro_bias', 'dob']     # the PID file's and -p's
        assert node.get_parameter('stages').value == ['gyro_bias', 'dob']
        assert node.get_parameter('dob_kind').value == 'fractional'
        assert node.controller.params()['dob_share'] == 0.5
        declared = set(node.list_parameters([], 10).names)
        stage_params = {n for n in declared if n in STAGE_OF}
        assert stage_params == {'gyro_bias_tau', 'dob_kind', 'dob_bandwidth', 'dob_order',
                                'dob_share'}
        assert not declared & {'ppf', 'dob', 'deadzone_inverse', 'gyro_bias_estimate'}
        assert {s.name for s in controller_class('pid').PARAMS} <= declared
        # a runtime stage parameter is set through the controller; a structural one is refused
        assert node.set_parameters([Parameter('dob_share', value=0.25)])[0].successful
        assert node.controller.params()['dob_share'] == 0.25
        assert not node.set_parameters([Parameter('dob_order', value=0.5)])[0].successful
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def test_the_new_stage_list_works_as_a_start_up_parameter():
    node = _node('algorithm:=asc', 'stages:=[ppf]', 'ppf_T:=1.5')
    try:
        assert node.controller.stages == ['ppf']
        assert node.controller.params()['ppf_T'] == 1.5
        assert not node.has_parameter('dob_share') and node.has_parameter('ppf_width')
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
