"""`fo-control up` (a process per node) starts and stops the suite cleanly; launch/sim.launch.py is
valid Python naming the same executables and config files."""
import ast
import os
import re
import signal
import subprocess
import sys
import time

import rclpy

from fo_control_ros.nodes.monitor import Monitor
from fo_control_ros.paths import share_path

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _up(tmp_path, *extra):
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''))
    return subprocess.Popen([sys.executable, '-m', 'fo_control_ros.cli', 'up', '--log-dir', str(tmp_path), *extra],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _children(output):
    return {name: int(pid) for name, pid in re.findall(r'(\w+) \(pid (\d+)\)', output)}


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_up_runs_the_suite_and_ctrl_c_stops_every_node(tmp_path):
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    monitor = Monitor('lockstep', name='fo_test_up_monitor', context=ctx)
    proc = _up(tmp_path, '--mode', 'lockstep')
    try:
        # the loop runs: the controller answers plant steps over DDS
        assert monitor.wait_for(lambda m: len(m.torque_by_stamp) > 200, 90), 'suite not running'
        proc.send_signal(signal.SIGINT)   # what Ctrl-C does
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        monitor.close()
        rclpy.try_shutdown(context=ctx)
    assert proc.returncode == 0, out
    children = _children(out)
    assert set(children) == {'attitude_plant', 'reference_model', 'controller'}, out
    assert 'exit codes attitude_plant=0, reference_model=0, controller=0' in out, out
    assert not any(_alive(pid) for pid in children.values())
    # every node logged its one-line parameter summary
    for name in children:
        assert f'[{name}]: {name}: ' in (tmp_path / f'{name}.log').read_text()


def test_up_stops_the_others_and_reports_when_one_node_dies(tmp_path):
    proc = _up(tmp_path, '--mode', 'wall', '--rate', '200')
    try:
        line = proc.stdout.readline()
        children = _children(line)
        assert 'controller' in children, line
        time.sleep(3.0)
        os.kill(children['controller'], signal.SIGKILL)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert f'controller died with exit code {-signal.SIGKILL}' in out, out
    assert proc.returncode != 0
    assert 'attitude_plant=0' in out and 'reference_model=0' in out, out
    assert not any(_alive(pid) for pid in children.values())


def test_launch_file_builds_its_nodes_with_the_shared_builder():
    """The launch files (launch_ros is not available as a wheel: checked as source) declare the
    builder's arguments and build every node through nodes/launching.py, which takes each node's
    parameters from node_parameters."""
    for name in ('sim.launch.py', 'fleet.launch.py'):
        path = share_path('launch', name)
        src = open(path).read()
        tree = ast.parse(src, path)
        compile(tree, path, 'exec')
        funcs = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
        assert 'generate_launch_description' in funcs
        imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                    and n.module and n.module.startswith('fo_control_ros.nodes.') for a in n.names}
        assert {'LAUNCH_ARGUMENTS', 'suite_actions'} <= imported, (name, imported)
    path = os.path.join(ROOT, 'fo_control_ros', 'nodes', 'launching.py')
    tree = ast.parse(open(path).read(), path)
    calls = {getattr(n.func, 'id', '') for n in ast.walk(tree) if isinstance(n, ast.Call)}
    assert {'node_parameters', 'write_node_file', 'plan_from_launch', 'Node', 'ros_arguments'} <= calls
    # each executable is a node module with the main() its console script points at
    import importlib
    for exe in ('attitude_plant', 'reference_model', 'controller', 'recorder'):
        assert callable(importlib.import_module(f'fo_control_ros.nodes.{exe}').main)


def test_launch_arguments_a_node_would_refuse_fail_the_launch_before_any_node():
    """`ros2 launch ... rate:=5000.0` or `duration:=-1`: the nodes would refuse them one by one
    (exit 2 each) after the others started; the launch refuses them first, naming the range."""
    import pytest
    from fo_control_ros.nodes.launching import plan_nodes
    with pytest.raises(ValueError, match=r'rate 5000 out of range: allowed \[100, 2000\] Hz'):
        plan_nodes({'rate': '5000.0'})
    with pytest.raises(ValueError, match=r'duration -1 out of range: allowed >= 0 s'):
        plan_nodes({'duration': '-1'})
    with pytest.raises(ValueError, match='algorithm'):
        plan_nodes({'algorithm': 'asc,nosuch', 'vehicles': '2'})
    with pytest.raises(ValueError, match='namespace'):
        plan_nodes({'namespace': '1uav'})
    # namespace:=uav1: every node in /uav1, its lockstep clock /uav1/clock
    plan = plan_nodes({'namespace': 'uav1', 'record': '/tmp/x'})
    assert [(n, o.namespace) for n, o in plan] == [(n, 'uav1') for n in
                                                   ('attitude_plant', 'reference_model', 'controller', 'recorder')]
    from fo_control_ros.nodes.suite import ros_arguments
    assert ros_arguments(plan[0][1]) == ['-r', '__ns:=/uav1', '-r', '/clock:=/uav1/clock']
    # vehicles:=2: uav1 and uav2 with their controllers, and one recorder (root) for both
    plan = plan_nodes({'vehicles': '2', 'algorithm': 'asc,pid', 'record': '/tmp/x'})
    assert [(n, o.namespace, o.algorithm) for n, o in plan] == [
        ('recorder', '', 'asc'), ('attitude_plant', 'uav1', 'asc'), ('reference_model', 'uav1', 'asc'),
        ('controller', 'uav1', 'asc'), ('attitude_plant', 'uav2', 'pid'), ('reference_model', 'uav2', 'pid'),
        ('controller', 'uav2', 'pid')]
    assert plan[0][1].overrides['recorder']['regex'] == '^/uav1/fo/|^/diagnostics$|^/uav2/fo/|^/diagnostics$'


def test_up_refuses_what_its_nodes_would_refuse(tmp_path):
    for args, text in ((['--rate', '5000'], '--rate 5000 out of range'),
                       (['--duration', '-1'], '--duration -1 out of range'),
                       (['--vehicles', '2', '--algorithm', 'asc,pid,dsac'], '3 controllers for 2 vehicle(s)')):
        proc = _up(tmp_path, *args)
        out, _ = proc.communicate(timeout=120)
        assert proc.returncode != 0 and text in out and 'started' not in out, out


def _effective(node, files, ctx):
    """The parameters rcl gives node `node` from these --params-file files (real rcl precedence)."""
    args = ['x', '--ros-args'] + [a for f in files for a in ('--params-file', f)]
    rclpy.init(args=args, context=ctx)
    try:
        n = rclpy.create_node(node, context=ctx, automatically_declare_parameters_from_overrides=True)
        values = {p.name: p.value for p in n._parameters.values()}
        n.destroy_node()
        return values
    finally:
        rclpy.try_shutdown(context=ctx)


def test_every_launch_argument_reaches_its_node_and_wins_over_the_node_files(tmp_path):
    from fo_control_ros.nodes.suite import (LAUNCH_ARGUMENTS, node_parameters, options_from_launch,
                                            write_node_file)
    extra = tmp_path / 'extra.yaml'
    # node-specific, as a `/**` entry would lose to config/controller_node.yaml (rcl precedence)
    extra.write_text('controller:\n  ros__parameters:\n    input_timeout: 0.05\n')
    given = {'mode': 'wall', 'rate': '500.0', 'algorithm': 'pid', 'scenario': 'steps', 'duration': '5.0',
             'record': str(tmp_path / 'bag'), 'use_sim_time': 'true', 'params_file': str(extra),
             'namespace': '', 'vehicles': '1'}
    assert set(given) == {a[0] for a in LAUNCH_ARGUMENTS}   # every argument is exercised here
    opts = options_from_launch(given)
    assert opts.nodes == ('attitude_plant', 'reference_model', 'controller', 'recorder')
    want = {
        'attitude_plant': {'mode': 'wall', 'rate': 500.0, 'scenario': 'steps', 'duration': 5.0,
                           'wait_subscribers': 3, 'use_sim_time': False},
        'reference_model': {'mode': 'wall', 'rate': 500.0, 'scenario': 'steps', 'use_sim_time': True},
        'controller': {'mode': 'wall', 'rate': 500.0, 'algorithm': 'pid', 'scenario': 'steps',
                       'use_sim_time': True, 'input_timeout': 0.05},
        'recorder': {'output': str(tmp_path / 'bag'), 'use_sim_time': False},
    }
    for node, expected in want.items():
        files, params = node_parameters(node, opts)
        assert str(extra) in files
        if node == 'controller':
            assert any(f.endswith('pid.yaml') for f in files)   # the algorithm's gains file
        path = write_node_file(node, params, str(tmp_path))
        got = _effective(node, files + [path], rclpy.Context())
        for key, value in expected.items():
            assert got.get(key) == value, (node, key, got.get(key), value)
        if node == 'controller':   # what config/pid.yaml sets (an overlay, /**/controller) reaches it
            assert got['stages'] == ['gyro_bias'], got.get('stages')
    # defaults: lockstep on /clock for the loop nodes, never for the plant (the clock source)
    d = options_from_launch({})
    assert node_parameters('controller', d)[1]['use_sim_time'] is True
    assert node_parameters('attitude_plant', d)[1]['use_sim_time'] is False
    # lockstep: /fo/attitude has the controller (the reference model follows /clock)
    assert node_parameters('attitude_plant', d)[1]['wait_subscribers'] == 1
    # lockstep: the loop's first step waits for the recorder on the controller's and the reference
    # model's streams too (a recorder that one node has not discovered yet is not in its graph)
    rec = options_from_launch({'record': str(tmp_path / 'bag')})
    for node in ('controller', 'reference_model'):
        assert node_parameters(node, d)[1]['wait_subscribers'] == 1
        assert node_parameters(node, rec)[1]['wait_subscribers'] == 2
    assert options_from_launch({'use_sim_time': 'false'}).use_sim_time is False
    import pytest
    with pytest.raises(ValueError, match='algorithm'):
        options_from_launch({'algorithm': 'nosuch'})
    with pytest.raises(ValueError, match='rate'):
        options_from_launch({'rate': 'fast'})


def test_a_node_stopped_during_its_start_up_exits_cleanly(tmp_path):
    """SIGINT while the child is still importing rclpy (before its handlers exist) ends it with
    exit 0, as after start-up; before, such a node reported -2 (killed by SIGINT)."""
    from fo_control_ros.nodes.suite import SuiteOptions, node_command, spawn
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''))
    proc = spawn(node_command('reference_model', SuiteOptions(mode='wall'), str(tmp_path)), env=env,
                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    proc.send_signal(signal.SIGINT)   # at once: the interpreter has not even started
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out


def test_session_domain_id_honours_an_exported_ros_domain_id():
    from conftest import session_domain_id
    assert session_domain_id({'ROS_DOMAIN_ID': '57'}) == '57'
    assert session_domain_id({'ROS_DOMAIN_ID': '57', 'FO_TEST_DOMAIN_ID': '9'}) == '9'
    claimed = session_domain_id({})
    assert 1 <= int(claimed) <= 100


def test_bad_scenario_is_refused_before_any_node_starts(tmp_path):
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''))
    for cmd in (['up', '--scenario', 'nosuch', '--log-dir', str(tmp_path / 'logs')],
                ['demo', '--scenario', 'nosuch', '--output', str(tmp_path / 'demo')]):
        res = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', *cmd], env=env, capture_output=True,
                             text=True, timeout=120)
        assert res.returncode == 1, res
        lines = (res.stdout + res.stderr).strip().splitlines()
        assert len(lines) == 1 and "scenario 'nosuch' not found" in lines[0] and 'thesis_tracking' in lines[0], lines
        assert 'started' not in res.stdout
    assert not (tmp_path / 'demo').exists() and not (tmp_path / 'logs').exists()   # no empty bag or logs


_NODE_FILES = {'controller_node.yaml': 'controller', 'plant.yaml': 'attitude_plant',
               'reference.yaml': 'reference_model', 'recorder.yaml': 'recorder',
               'mavlink.yaml': 'mavlink_bridge', 'mavlink_body_rate.yaml': 'mavlink_bridge'}


def _ros_parameters(node, namespace, args, ctx):
    """The parameter overrides rcl gives node `node` in `namespace` for these --ros-args."""
    rclpy.init(args=['x', '--ros-args', *args], context=ctx)
    try:
        n = rclpy.create_node(node, namespace=namespace, context=ctx,
                              automatically_declare_parameters_from_overrides=True)
        values = {p.name: p.value for p in n._parameters.values()}
        n.destroy_node()
        return values
    finally:
        rclpy.try_shutdown(context=ctx)


def test_every_shipped_node_file_applies_in_any_namespace():
    import yaml
    for name, node in _NODE_FILES.items():
        path = share_path('config', name)
        with open(path) as f:
            data = yaml.safe_load(f)
        assert list(data) == [f'/**/{node}'], name
        given = data[f'/**/{node}']['ros__parameters']
        for ns in ('/', '/uav1', '/fleet/uav2'):
            got = _ros_parameters(node, ns, ['--params-file', path], rclpy.Context())
            for key, value in given.items():
                assert got[key] == (list(value) if isinstance(value, list) else value), \
                    (name, ns, key)


def test_rcl_applies_the_sections_in_the_order_their_keys_first_appear(tmp_path):
    # what config/suite.yaml documents: `-p` is a `/**` entry; after suite.yaml's `/**` section a
    # node file's `/**/controller` wins over it whatever the order; without suite.yaml first the
    # later `-p` wins; a later file under a key not seen before (the node's full name) wins
    suite, node_file = share_path('config', 'suite.yaml'), share_path('config',
                                                                      'controller_node.yaml')
    full = tmp_path / 'full.yaml'
    full.write_text('/uav1/controller:\n  ros__parameters:\n    input_timeout: 0.07\n')
    for ns in ('/', '/uav1'):
        def timeout(*args):
            return _ros_parameters('controller', ns, list(args), rclpy.Context())['input_timeout']
        assert timeout('--params-file', suite, '--params-file', node_file,
                       '-p', 'input_timeout:=0.05') == 0.02
        assert timeout('--params-file', node_file, '-p', 'input_timeout:=0.05') == 0.05
        assert timeout('-p', 'input_timeout:=0.05', '--params-file', node_file) == 0.02
    assert _ros_parameters('controller', '/uav1', [
        '--params-file', suite, '--params-file', node_file, '-p', 'input_timeout:=0.05',
        '--params-file', str(full)], rclpy.Context())['input_timeout'] == 0.07
