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


def test_parameters_declared_with_descriptors_and_refused_with_reasons(node):
    changes = []

    def on_change(name, value):
        if name == 'gain' and value == 7.0:
            raise ValueError("asc: parameter 'gain' = 7.0 refused; accepted: not seven")
        changes.append((name, value))
    ps = c.ParameterSet(node, SPECS, on_change=on_change)
    assert ps.values() == {'gain': 1.0, 'n': 3, 'kind': 'asc', 'vec': [1.0, 2.0, 3.0], 'flag': True}
    d = node.describe_parameter('gain')
    assert d.description == 'a gain' and d.floating_point_range[0].from_value == 0.0
    assert d.floating_point_range[0].to_value == 10.0
    assert node.describe_parameter('n').read_only and node.describe_parameter('n').integer_range[0].to_value == 5

    def refused(name, value):
        r = node.set_parameters([Parameter(name, value=value)])[0]
        assert not r.successful
        return r.reason
    assert 'gain' in refused('gain', 20.0) and '10' in refused('gain', 20.0)
    assert refused('gain', 'x') == "parameter 'gain' must be a number in [0, 10], got str 'x'"
    assert 'read-only' in refused('n', 2) and 'n' in refused('n', 2)
    assert refused('kind', 'foo') == "parameter 'kind' = 'foo' refused: allowed one of asc|pid"
    assert refused('vec', [1.0, 9.0, 1.0]) == "parameter 'vec' = 9 out of range: allowed [0, 5]"
    assert refused('vec', [1.0]) == "parameter 'vec' must have 3 elements in [0, 5], got 1"
    assert refused('flag', 1).startswith("parameter 'flag' must be a bool")
    assert 'not seven' in refused('gain', 7.0)          # the owner's ValueError becomes the reason
    assert changes == [] and ps.value('gain') == 1.0    # nothing refused was applied
    assert node.set_parameters([Parameter('gain', value=5)])[0].successful   # an integer for a real
    assert node.set_parameters([Parameter('vec', value=[0.5, 0.5, 0.5])])[0].successful
    assert changes == [('gain', 5.0), ('vec', [0.5, 0.5, 0.5])] and ps.value('gain') == 5.0


def test_input_guard_rejects_and_counts():
    g = c.InputGuard()
    assert np.array_equal(g.check('attitude', [0.1, 0.2, 0.3], 3), [0.1, 0.2, 0.3])
    assert g.check('attitude', [np.nan, 0, 0], 3) is None
    assert g.check('attitude', [np.inf, 0, 0], 3) is None
    assert g.check('reference', [0.0] * 5, 6) is None
    assert g.rejected == {'attitude': 2, 'reference': 1} and g.total_rejected == 3
    assert g.last_reason == 'reference: 5 values, expected 6'
    assert g.diagnostics() == {'rejected.attitude': 2.0, 'rejected.reference': 1.0, 'rejected.total': 3.0}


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


def test_bad_value_in_a_parameter_file_stops_the_node_with_the_reason(tmp_path):
    f = tmp_path / 'bad.yaml'
    f.write_text('controller:\n  ros__parameters:\n    input_timeout: 50.0\n')
    p = _start_controller('--params-file', str(f))
    out, _ = p.communicate(timeout=60)
    assert p.returncode == 2, out
    assert 'input_timeout' in out and '10' in out, out
