"""Configuration errors are refused with one line naming file, line and key: a mistyped key under a
node's name (with the nearest known key), an empty file, a YAML syntax error. A node started by hand
refuses them itself; `fo-control up` checks every file once before any node starts."""
import os
import subprocess
import sys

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
