"""nodes/common.py: parameters from ParamSpec (refusals name the parameter and its range), input
guard, message conversions, and the Jazzy-safe main wrapper (clean exit on SIGINT/SIGTERM)."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter

from fo_control_ros.control.base import ParamSpec
from fo_control_ros.nodes import common as c

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SPECS = (ParamSpec('gain', 1.0, 'a gain', 0.0, 10.0), ParamSpec('n', 3, 'a count', 1, 5, runtime=False),
         ParamSpec('kind', 'asc', 'a choice', choices=('asc', 'pid')),
         ParamSpec('vec', [1.0, 2.0, 3.0], 'per-axis values', 0.0, 5.0), ParamSpec('flag', True, 'a switch'))


@pytest.fixture
def node():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    n = rclpy.create_node('fo_test_params', context=ctx)
    yield n
    n.destroy_node()
    rclpy.try_shutdown(context=ctx)


def _call(node, client, request):
    """One service call from `node` (spun in this thread) to the same process's other node."""
    from rclpy.executors import SingleThreadedExecutor
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(request)
    ex = SingleThreadedExecutor(context=node.context)
    ex.add_node(node)
    end = time.monotonic() + 20.0
    while not future.done() and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    ex.remove_node(node)
    ex.shutdown()
    assert future.done(), 'no answer from the parameter service'
    return future.result()


def test_parameters_declared_with_descriptors_and_refused_with_reasons(node):
    """Over the node's real set_parameters service (what `ros2 param set` uses), served by the node
    itself in the same executor."""
    from rcl_interfaces.srv import SetParameters
    changes = []

    def on_check(batch):
        if batch.get('gain') == 7.0:
            raise ValueError("asc: parameter 'gain' = 7.0 refused; accepted: not seven")

    def on_change(name, value):
        # post-set: the new value is already stored when a change is applied
        assert ps.value(name) == value
        changes.append((name, value))
    ps = c.ParameterSet(node, SPECS, on_change=on_change, on_check=on_check)
    assert ps.values() == {'gain': 1.0, 'n': 3, 'kind': 'asc', 'vec': [1.0, 2.0, 3.0], 'flag': True}
    d = node.describe_parameter('gain')
    assert d.description == 'a gain' and d.floating_point_range[0].from_value == 0.0
    assert d.floating_point_range[0].to_value == 10.0 and not d.dynamic_typing
    assert node.describe_parameter('n').read_only and node.describe_parameter('n').integer_range[0].to_value == 5
    client = node.create_client(SetParameters, '/fo_test_params/set_parameters')

    def set_(*pairs):
        req = SetParameters.Request(parameters=[Parameter(n, value=v).to_parameter_msg() for n, v in pairs])
        return _call(node, client, req).results

    def refused(name, value):
        r = set_((name, value))[0]
        assert not r.successful
        return r.reason
    assert 'gain' in refused('gain', 20.0) and '10' in refused('gain', 20.0)
    assert refused('gain', 'x') == "parameter 'gain' = 'x' refused (str is not a number); accepted: a number in [0, 10]"
    assert 'read-only' in refused('n', 2) and 'n' in refused('n', 2)
    assert refused('kind', 'foo') == "parameter 'kind' = 'foo' refused; accepted: one of 'asc', 'pid'"
    assert refused('vec', [1.0, 9.0, 1.0]) == ("parameter 'vec' = [1.0, 9.0, 1.0] refused (out of range); "
                                               "accepted: a list of 3 numbers in [0, 5]")
    assert 'needs 3 elements, got 1' in refused('vec', [1.0])
    assert refused('flag', 1).startswith("parameter 'flag' = 1 refused")
    assert 'not seven' in refused('gain', 7.0)          # the owner's ValueError becomes the reason
    # A refused wrong-typed set leaves the declared type as it was.
    T = rclpy.Parameter.Type
    assert node.describe_parameter('gain').type == T.DOUBLE.value
    assert node.describe_parameter('vec').type == T.DOUBLE_ARRAY.value
    assert changes == [] and ps.value('gain') == 1.0    # nothing refused was applied
    assert set_(('gain', 5))[0].successful              # an integer for a real
    assert node.get_parameter('gain').type_ == T.DOUBLE and node.get_parameter('gain').value == 5.0
    assert set_(('vec', [1, 2, 3]))[0].successful       # integers for a float list: stays a float list
    assert node.get_parameter('vec').type_ == T.DOUBLE_ARRAY
    assert node.describe_parameter('vec').type == T.DOUBLE_ARRAY.value
    assert set_(('vec', [0.5, 0.5, 0.5]))[0].successful
    assert changes == [('gain', 5.0), ('vec', [1.0, 2.0, 3.0]), ('vec', [0.5, 0.5, 0.5])]
    # A batch is all-or-nothing: one bad value and the good one is not applied either.
    rs = set_(('gain', 2.0), ('vec', [9.0, 9.0, 9.0]))
    assert not any(r.successful for r in rs) and "'vec'" in rs[0].reason
    assert ps.value('gain') == 5.0 and ps.value('vec') == [0.5, 0.5, 0.5]
    # An unknown parameter is refused by name, with the nearest known one.
    r = set_(('gian', 2.0))[0]
    assert not r.successful and "unknown parameter 'gian' (did you mean 'gain'?)" in r.reason, r.reason
    # In-process sets go through the same pre-set conversion and post-set application.
    assert node.set_parameters([Parameter('gain', value=3)])[0].successful and changes[-1] == ('gain', 3.0)


def test_core_and_nodes_share_one_validator():
    from fo_control_ros.control.base import validate_value
    spec = ParamSpec('vec', [1.0, 2.0, 3.0], 'per-axis values', 0.0, 5.0)
    # The same answers from the core and the node layer, for scalars too.
    for value in (2, 2.0, [1, 2, 3], [1.0, 9.0, 1.0], 'x', 9.0, float('nan'), [1.0], True):
        try:
            core = validate_value('', spec, value)
        except ValueError as exc:
            core = str(exc)
        node_reason = c.check_value(spec, value)
        assert (node_reason is None) == (not isinstance(core, str)), (value, core, node_reason)
        if node_reason is not None:
            assert node_reason == core
    assert validate_value('', spec, 2) == [2.0, 2.0, 2.0]
    n = ParamSpec('n', 3, 'a count', 1, 5)
    assert validate_value('', n, 4.0) == 4 and c.check_value(n, 4.0) is None
    assert 'must be an integer' in c.check_value(n, 4.5)


def test_input_guard_rejects_and_counts():
    g = c.InputGuard()
    assert np.array_equal(g.check('attitude', [0.1, 0.2, 0.3], 3), [0.1, 0.2, 0.3])
    assert g.check('attitude', [np.nan, 0, 0], 3) is None
    assert g.check('attitude', [np.inf, 0, 0], 3) is None
    assert g.check('reference', [0.0] * 5, 6) is None
    assert g.check('attitude', [1e300, 0, 0], 3, limit=50.0) is None
    assert g.rejected == {'attitude': 3, 'reference': 1} and g.total_rejected == 4
    assert g.last_reason == 'attitude: out_of_range (|value| 1e+300 > 50)'
    assert g.diagnostics() == {'rejected.attitude': 3.0, 'rejected.reference': 1.0,
                               'rejected.attitude.non_finite': 2.0, 'rejected.attitude.out_of_range': 1.0,
                               'rejected.reference.wrong_size': 1.0, 'rejected.total': 4.0}


def test_message_conversions_round_trip():
    ns = 1_234_567_890_123
    assert c.stamp_to_ns(c.ns_to_stamp(ns)) == ns
    assert c.step_time_ns(7, 1e-3) == 7_000_000
    v = c.vector3_msg(ns, [0.1, -0.2, 0.3])
    assert c.stamp_to_ns(v.header.stamp) == ns and np.array_equal(c.vector3_array(v), [0.1, -0.2, 0.3])
    imu = c.imu_msg(ns, [1.0, 0.0, 0.0, 0.0], [0.5, 0.6, 0.7], [0.0, 0.0, -9.81])
    q, w, a = c.imu_arrays(imu)
    assert np.array_equal(q, [1, 0, 0, 0]) and np.array_equal(w, [0.5, 0.6, 0.7]) and a[2] == -9.81
    ref = c.reference_msg(ns, [1, 2, 3, 4, 5, 6], [7, 8, 9])
    assert list(ref.name) == ['roll', 'pitch', 'yaw'] and list(ref.position) == [1, 2, 3]
    x_m, u_m = c.reference_arrays(ref)
    assert np.array_equal(x_m, [1, 2, 3, 4, 5, 6]) and np.array_equal(u_m, [7, 8, 9])
    diag = c.diagnostics_msg(ns, 'controller: asc', {'e_a.roll': 1.0 / 3.0, 'K': np.array([1.0, 2.0]), 'faults': 2},
                             level=c.LEVEL_WARN, message='m')
    assert diag.status[0].level == bytes([1]) and diag.status[0].name == 'controller: asc'
    assert c.diagnostics_dict(diag) == {'e_a.roll': 1.0 / 3.0, 'K[0]': 1.0, 'K[1]': 2.0, 'faults': 2.0}
    # numbers' text: counts without a fraction, reals exact
    texts = {kv.key: kv.value for kv in diag.status[0].values}
    assert texts == {'e_a.roll': repr(1.0 / 3.0), 'K[0]': '1.0', 'K[1]': '2.0', 'faults': '2'}
    assert c.diagnostics_dict(diag, 'attitude_plant') == {}   # selected by source node


def _start_controller(*ros_args):
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''))
    return subprocess.Popen([sys.executable, '-m', 'fo_control_ros.nodes.controller', '--ros-args', *ros_args],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_node_main_exits_cleanly_on_signals(sig):
    p = _start_controller()
    line = p.stdout.readline()      # the one-line parameter summary, logged once the node is up
    assert '[controller]: controller: algorithm=asc mode=wall' in line, line
    time.sleep(0.5)
    p.send_signal(sig)
    out, _ = p.communicate(timeout=30)
    assert p.returncode == 0, out
    assert 'Traceback' not in out, out


# A stop signal that arrives after the main wrapper took the signals but before rclpy.init (a
# slow start on a loaded machine): the wrapper's try_shutdown finds no context then.
EARLY_SIGNAL = """
import os, signal, sys
from fo_control_ros.nodes import common as c
from fo_control_ros.nodes.controller import ControllerNode
check = c.paramfile.check_files
def check_then_signal(files):
    os.kill(os.getpid(), signal.{sig})
    return check(files)
c.paramfile.check_files = check_then_signal
sys.exit(c.run_node(ControllerNode, [sys.argv[0], '--ros-args', '-p', 'mode:=wall']))
"""


@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM'])
def test_a_stop_signal_before_rclpy_init_still_stops_the_node(sig):
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''))
    p = subprocess.Popen([sys.executable, '-c', EARLY_SIGNAL.format(sig=sig)], env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = p.communicate(timeout=120)     # before the fix it ran until killed
    finally:
        p.kill()
    assert p.returncode == 0, out
    assert 'Traceback' not in out, out
    # it stopped before building the node: no parameter summary was logged
    assert 'algorithm=' not in out, out


# The wrapper's handler runs in the main thread between two bytecodes: here inside
# Context.ok(), which holds the context's lock (what a node's loop calls every turn).
SIGNAL_IN_OK = """
import signal, time
import rclpy
from fo_control_ros.nodes import common as c
rclpy.init()
ctx = rclpy.get_default_context()
with ctx._lock:            # as inside Context.ok()
    c._on_stop_signal(signal.SIGTERM, None)
deadline = time.monotonic() + 60
while rclpy.ok() and time.monotonic() < deadline:
    time.sleep(0.01)
print('shut down' if not rclpy.ok() else 'still up')
"""


def test_the_stop_handler_does_not_deadlock_inside_an_rclpy_lock():
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''))
    p = subprocess.Popen([sys.executable, '-c', SIGNAL_IN_OK], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = p.communicate(timeout=120)     # it used to wait for the lock forever
    finally:
        p.kill()
    assert p.returncode == 0 and out.strip().endswith('shut down'), out


def test_bad_value_in_a_parameter_file_stops_the_node_with_the_reason(tmp_path):
    f = tmp_path / 'bad.yaml'
    f.write_text('controller:\n  ros__parameters:\n    input_timeout: 50.0\n')
    p = _start_controller('--params-file', str(f))
    out, _ = p.communicate(timeout=60)
    assert p.returncode == 2, out
    assert 'input_timeout' in out and '10' in out, out


# rclpy's own signal handler shuts the context down from its thread while the main thread may be
# in the middle of a publish: the publish then fails before the wrapper's Python handler ran.
SHUTDOWN_MID_PUBLISH = """
import sys
import rclpy
from rclpy.node import Node
from fo_control_ros.nodes import common as c
class Burst(Node):
    def __init__(self):
        super().__init__('fo_test_burst')
        self.pub = self.create_publisher(c.Vector3Stamped, '/fo_test/burst', 10)
    def run(self, executor):
        self.pub.publish(c.Vector3Stamped())
        rclpy.shutdown()                     # as rclpy's handler does on SIGINT / SIGTERM
        self.pub.publish(c.Vector3Stamped())  # RCLError: the publisher's context is invalid
        return 5
sys.exit(c.run_node(Burst, [sys.argv[0]]))
"""


def test_an_rclpy_call_failing_on_a_context_shut_down_meanwhile_is_a_clean_stop():
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''))
    out = subprocess.run([sys.executable, '-c', SHUTDOWN_MID_PUBLISH], env=env, timeout=120,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert out.returncode == 0, out.stdout
    assert 'Traceback' not in out.stdout, out.stdout


DDS_PROBE = '''
import rclpy
from fo_control_ros.nodes import common as c
path = c.use_dds_profile()
rclpy.init()
node = rclpy.create_node('fo_test_dds_profile')
pub = node.create_publisher(c.Vector3Stamped, '/fo_test/dds_profile', c.LOCKSTEP_QOS)
pub.publish(c.Vector3Stamped())
node.destroy_node()
rclpy.try_shutdown()
print('profile', path)
'''


def test_nodes_load_the_shipped_fast_dds_profile_unless_one_is_named(tmp_path):
    import xml.etree.ElementTree as ET
    from fo_control_ros.paths import share_path
    shipped = share_path('config', 'fastdds_profile.xml')
    ns = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    writer = ET.parse(shipped).getroot().find('p:data_writer', ns)
    assert writer.get('is_default_profile') == 'true'
    sup = writer.find('p:times/p:nackSupressionDuration', ns)
    assert (int(sup.find('p:sec', ns).text), int(sup.find('p:nanosec', ns).text)) == (0, 20_000_000)
    env = {k: v for k, v in os.environ.items() if k != c.DDS_PROFILE_VAR}
    own = tmp_path / 'own.xml'
    own.write_text('<?xml version="1.0" encoding="UTF-8" ?>\n<profiles '
                   'xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"/>\n')
    for preset, expected in ((None, shipped), (str(own), str(own))):
        run_env = dict(env, **({c.DDS_PROFILE_VAR: preset} if preset else {}))
        out = subprocess.run([sys.executable, '-c', DDS_PROBE], env=run_env, cwd=str(tmp_path),
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 0, out.stderr
        assert f'profile {expected}' in out.stdout
        # Fast DDS names a profile it cannot parse on stderr (XMLPARSER Error) and goes on
        assert 'XMLPARSER' not in out.stderr and 'Error' not in out.stderr, out.stderr


def test_an_integer_for_a_real_is_accepted_at_run_time_by_a_node_with_two_parameter_sets(ros_context):
    """`ros2 param set /uav1/controller input_timeout 1`: over the real set_parameters service of a
    controller process (node parameters and the controller's gains are two sets), an integer for
    a real of either set is taken and stored as a real; a wrong type is still refused."""
    from rcl_interfaces.srv import GetParameters, SetParameters
    p = _start_controller('-r', '__ns:=/uav1', '-p', 'mode:=wall', '-p', 'algorithm:=pid')
    node = rclpy.create_node('fo_test_param_client', context=ros_context)
    try:
        client = node.create_client(SetParameters, '/uav1/controller/set_parameters')
        get = node.create_client(GetParameters, '/uav1/controller/get_parameters')
        assert client.wait_for_service(timeout_sec=60.0), 'no controller'

        def set_(name, value):
            req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
            return _call(node, client, req).results[0]
        r = set_('input_timeout', 1)
        assert r.successful, r.reason
        r = set_('att_p', [6, 6, 4])          # the PID's gains: the second set
        assert r.successful, r.reason
        r = set_('att_p', 5)                  # one number for a per-axis list
        assert r.successful, r.reason
        values = _call(node, get, GetParameters.Request(names=['input_timeout', 'att_p'])).values
        assert values[0].type == Parameter.Type.DOUBLE.value and values[0].double_value == 1.0
        assert values[1].type == Parameter.Type.DOUBLE_ARRAY.value and list(values[1].double_array_value) == [5.0] * 3
        r = set_('input_timeout', 'fast')
        assert not r.successful and "parameter 'input_timeout' = 'fast' refused" in r.reason, r.reason
    finally:
        node.destroy_node()
        p.send_signal(signal.SIGINT)
        p.communicate(timeout=30)
