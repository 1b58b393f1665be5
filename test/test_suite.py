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


def test_launch_file_is_valid_python_with_the_suite_nodes_and_configs():
    path = share_path('launch', 'sim.launch.py')
    src = open(path).read()
    tree = ast.parse(src, path)
    compile(tree, path, 'exec')
    funcs = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
    assert 'generate_launch_description' in funcs
    nodes = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, 'id', '') == 'Node']
    executables = {kw.value.value for n in nodes for kw in n.keywords if kw.arg == 'executable'}
    assert executables == {'attitude_plant', 'reference_model', 'controller', 'recorder'}
    configs = set(re.findall(r"config\('([\w.]+)'\)", src))
    assert {'suite.yaml', 'plant.yaml', 'reference.yaml', 'controller_node.yaml', 'recorder.yaml'} <= configs
    for name in configs:
        assert os.path.isfile(share_path('config', name)), name
    # each executable is a node module with the main() its console script points at
    import importlib
    for exe in executables:
        assert callable(importlib.import_module(f'fo_control_ros.nodes.{exe}').main)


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
