"""Configuration errors are refused with one line naming file, line and key: a mistyped key under a
node's name (with the nearest known key), an empty file, a YAML syntax error. A node started by hand
refuses them itself; `fo-control up` checks every file once before any node starts."""
import os
import signal
import subprocess
import sys
import time

import pytest

from fo_control_ros import paramfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENV = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''))


def _node(module, *ros_args, timeout=60):
    p = subprocess.run([sys.executable, '-m', f'fo_control_ros.nodes.{module}', '--ros-args', *ros_args],
                       env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=timeout)
    return p.returncode, p.stdout


def test_unknown_key_under_the_node_name_is_refused_with_the_nearest_known_one(tmp_path):
    f = tmp_path / 'typo.yaml'
    f.write_text('/**:\n  ros__parameters:\n    scenario: steps\n'        # for other nodes: fine
                 'controller:\n  ros__parameters:\n    gamma_p_ee: [1.0, 1.0, 1.0]\n')
    code, out = _node('controller', '--params-file', str(f))
    assert code == 2, out
    assert f"{f}: controller: unknown parameter 'gamma_p_ee' (did you mean 'gamma_p_e'?)" in out, out
    assert 'Traceback' not in out


def test_empty_and_broken_files_give_one_line(tmp_path):
    empty = tmp_path / 'empty.yaml'
    empty.write_text('# nothing here\n')
    code, out = _node('attitude_plant', '--params-file', str(empty))
    assert code == 2 and f'{empty}: parameter file is empty' in out and 'Traceback' not in out, out
    broken = tmp_path / 'broken.yaml'
    broken.write_text('controller:\n  ros__parameters:\n    hold: [zero\n    rate: 500.0\n')
    with pytest.raises(paramfile.ParamFileError) as exc:
        paramfile.load(str(broken))
    msg = str(exc.value)
    assert msg.startswith(f'{broken}:4:') and 'YAML syntax error' in msg and '\n' not in msg, msg
    code, out = _node('controller', '--params-file', str(broken))
    assert code == 2 and msg in out and 'Traceback' not in out, out


def test_up_checks_every_file_once_before_any_node_starts(tmp_path):
    broken = tmp_path / 'broken.yaml'
    broken.write_text('controller:\n  ros__parameters:\n    hold: [zero\n')
    p = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', 'up', '--mode', 'wall', '--duration', '1',
                        '--params-file', str(broken)], env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                       text=True, timeout=120)
    assert p.returncode != 0
    lines = [ln for ln in p.stdout.splitlines() if str(broken) in ln]
    assert len(lines) == 1 and 'YAML syntax error' in lines[0], p.stdout
    assert 'started' not in p.stdout and 'Traceback' not in p.stdout, p.stdout
    typo = tmp_path / 'typo.yaml'
    typo.write_text('attitude_plant:\n  ros__parameters:\n    duraton: 3.0\n')
    p = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', 'up', '--mode', 'wall', '--duration', '1',
                        '--params-file', str(typo)], env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                       text=True, timeout=120)
    assert p.returncode != 0 and 'started' not in p.stdout, p.stdout
    assert "attitude_plant: unknown parameter 'duraton' (did you mean 'duration'?)" in p.stdout, p.stdout


def _rcl_overrides(files, node, namespace, ctx):
    """What rcl itself gives node `node` in `namespace` from these files (the real rules)."""
    import rclpy
    args = ['x', '--ros-args', '-r', f'__ns:={namespace}'] + [a for f in files for a in ('--params-file', f)]
    rclpy.init(args=args, context=ctx)
    try:
        n = rclpy.create_node(node, context=ctx, automatically_declare_parameters_from_overrides=True)
        values = {p.name: p.value for p in n._parameters.values()
                  if p.name not in ('use_sim_time', 'start_type_description_service')}
        n.destroy_node()
        return values
    finally:
        rclpy.try_shutdown(context=ctx)


def test_sections_apply_to_a_node_by_the_rules_of_rcl(tmp_path):
    """/**, /**/node, /ns/node, /*/node and a bare node key: the project's loader gives a node in
    the root namespace and in /uav1 exactly what rcl gives it."""
    import rclpy
    f = tmp_path / 'keys.yaml'
    f.write_text('/**:\n  ros__parameters:\n    a: 1\n'
                 '/**/controller:\n  ros__parameters:\n    b: 2\n'
                 'controller:\n  ros__parameters:\n    c: 3\n'
                 '/uav1/controller:\n  ros__parameters:\n    d: 4\n'
                 '/*/controller:\n  ros__parameters:\n    e: 5\n'
                 '/uav2/controller:\n  ros__parameters:\n    f: 6\n'
                 '/**/reference_model:\n  ros__parameters:\n    g: 7\n')
    data = paramfile.load(str(f))
    for ns, want in (('/', {'a': 1, 'b': 2, 'c': 3}), ('/uav1', {'a': 1, 'b': 2, 'd': 4, 'e': 5})):
        mine = paramfile.node_keys(data, 'controller', ns, shared=True)
        assert mine == want, (ns, mine)
        assert _rcl_overrides([str(f)], 'controller', ns, rclpy.Context()) == want, ns
    # the node's own sections (checked against what it declares): not the shared /**
    assert paramfile.node_keys(data, 'controller', '/uav1') == {'b': 2, 'd': 4, 'e': 5}


def test_wrong_typed_values_are_refused_by_up_before_any_node_starts(tmp_path):
    """A value of the wrong type (in a section for the node or a shared one) names file, node, key
    and the accepted type, before any node runs: rcl would drop or coerce it."""
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**/controller:\n  ros__parameters:\n    input_timeout: "fast"\n'
                   '/**:\n  ros__parameters:\n    diagnostics_every: 2.5\n')
    p = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', 'up', '--mode', 'wall', '--duration', '1',
                        '--namespace', 'uav1', '--params-file', str(bad)], env=ENV, stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True, timeout=120)
    assert p.returncode != 0 and 'started' not in p.stdout and 'Traceback' not in p.stdout, p.stdout
    assert (f"{bad}: /uav1/controller: parameter 'input_timeout' = 'fast' refused (str is not a number); "
            "accepted: a number in [0.001, 10] (given as str)") in p.stdout, p.stdout
    assert (f"{bad}: /uav1/controller: parameter 'diagnostics_every' = 2.5 refused (must be an integer); "
            "accepted: an integer in [1, 100000] (given as float)") in p.stdout, p.stdout
    # an integer where a real is meant is a real
    good = tmp_path / 'good.yaml'
    good.write_text('/**/controller:\n  ros__parameters:\n    input_timeout: 1\n')
    assert paramfile.wrong_values(str(good), 'controller', _controller_specs(), '/uav1') == []


def _controller_specs():
    from fo_control_ros.nodes.suite import known_specs
    return known_specs('controller', 'asc')


def test_a_misspelt_node_section_is_refused_with_the_nearest_node(tmp_path):
    typo = tmp_path / 'typo.yaml'
    typo.write_text('controler:\n  ros__parameters:\n    input_timeout: 0.05\n'
                    'some_other_package_node:\n  ros__parameters:\n    x: 1\n')   # not ours: fine
    code, out = _node('controller', '--params-file', str(typo))
    assert code == 2, out
    assert f"{typo}: section 'controler' names no node of fo_control_ros (did you mean 'controller'?)" in out
    assert 'some_other_package_node' not in out and 'Traceback' not in out, out
    with pytest.raises(paramfile.ParamFileError, match="did you mean '/uav1/controller'"):
        bad = tmp_path / 'ns.yaml'
        bad.write_text('/uav1/controler:\n  ros__parameters:\n    hold: last\n')
        paramfile.check_files([str(bad)])


def test_a_section_that_misses_the_node_in_its_namespace_is_warned(tmp_path):
    """`controller:` is /controller only: a node in /uav1 runs without it, and says so, naming the
    key that applies in every namespace."""
    bare = tmp_path / 'bare.yaml'
    bare.write_text('controller:\n  ros__parameters:\n    diagnostics_every: 7\n')
    p = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.nodes.controller', '--ros-args', '-r', '__ns:=/uav1',
                          '--params-file', str(bare)], env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                         text=True)
    lines = []
    try:
        end = time.monotonic() + 60
        while time.monotonic() < end:
            line = p.stdout.readline()
            if not line:
                break
            lines.append(line)
            if 'does not apply' in line:
                break
    finally:
        p.send_signal(signal.SIGINT)
        p.communicate(timeout=30)
    out = ''.join(lines)
    assert (f"{bare}: section 'controller' does not apply to /uav1/controller (a key without '/' is the root "
            "namespace's); '/**/controller' applies in every namespace") in out, out
