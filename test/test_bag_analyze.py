"""`fo-control analyze BAG` without ROS: a bag holding an offline run (the suite's topics and layouts)
gives back the same run, hence the same metrics, and the thesis-style plots."""
import dataclasses
import os
import subprocess
import sys

import numpy as np

from fo_control_ros.bag.analysis import run_from_bag
from fo_control_ros.control import make_controller
from fo_control_ros.bag.runbag import write_run_bag
from fo_control_ros.simulation.metrics import compute_metrics, format_table
from fo_control_ros.simulation.runner import run
from fo_control_ros.simulation.scenario import load_scenario

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_analyze_bag_reproduces_offline_metrics_and_plots(tmp_path):
    scenario = dataclasses.replace(load_scenario('thesis_tracking'), duration=1.0)
    offline = run(scenario, make_controller('dsac', dt=scenario.dt), name='dsac')
    bag = write_run_bag(offline, str(tmp_path / 'dsac_bag'))
    back = run_from_bag(bag)
    assert len(back.t) == len(offline.t)
    np.testing.assert_allclose(back.t, offline.t, rtol=0, atol=1e-12)
    for name in ('angles', 'x_m', 'u_m', 'u'):
        np.testing.assert_array_equal(getattr(back, name), getattr(offline, name))
    np.testing.assert_allclose(back.y_rate, offline.y_rate, rtol=0, atol=1e-12)
    assert set(back.diagnostics) == {k for k, v in offline.diagnostics.items() if np.isfinite(v).any()}
    for key, hist in back.diagnostics.items():
        np.testing.assert_array_equal(hist, offline.diagnostics[key])
    # the bag has the measured angles only, so compare with the metrics of the measured angles
    m_off = compute_metrics(dataclasses.replace(offline, true_angles=None), t_from=0.5)
    m_bag = compute_metrics(back, t_from=0.5)
    for key in ('rms', 'iae', 'itae', 'max_abs_e', 'effort', 'max_abs_u'):
        np.testing.assert_allclose(m_bag[key], m_off[key], rtol=1e-12, atol=0)
    assert m_bag['final_gains'] == m_off['final_gains'] and m_bag['final_gains']
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''), MPLBACKEND='Agg')
    out = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', 'analyze', bag, '--t-from', '0.5',
                          '--output', str(tmp_path / 'plots'), '--name', 'dsac'],
                         env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert '1000 steps' in out.stdout
    assert format_table({'dsac': m_off}) in out.stdout  # the offline run's table, number for number
    pngs = [ln.split('plot: ', 1)[1] for ln in out.stdout.splitlines() if ln.startswith('plot: ')]
    assert len(pngs) >= 3 and all(os.path.getsize(p) > 10_000 for p in pngs)


def test_analyze_warns_about_damage_in_one_line_without_source(tmp_path):
    scenario = dataclasses.replace(load_scenario('thesis_tracking'), duration=2.0)
    bag = write_run_bag(run(scenario, make_controller('pid', dt=scenario.dt)), str(tmp_path / 'b'))
    mcap = next(p for p in os.listdir(bag) if p.endswith('.mcap'))
    path = os.path.join(bag, mcap)
    data = open(path, 'rb').read()
    open(path, 'wb').write(data[:int(len(data) * 0.7)])
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''), MPLBACKEND='Agg')
    out = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', 'analyze', bag, '--no-plots'],
                         env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    warn = [line for line in out.stderr.splitlines() if line.strip()]
    assert warn and warn[0].startswith('fo-control analyze: warning: damaged bag'), out.stderr
    assert all(line.startswith('  ') and 'truncated' in line for line in warn[1:]), out.stderr   # the damage
    assert 'warnings.warn' not in out.stderr and '.py:' not in out.stderr


def test_a_step_re_sent_at_start_up_counts_once(tmp_path):
    """A lockstep plant re-sends an unanswered step (and the controller its answer): a bag that
    holds such copies (recorded by an earlier recorder) still has one step per stamp, 1000 for a
    1000-step run."""
    from fo_control_ros.bag import BagReader, BagWriter
    scenario = dataclasses.replace(load_scenario('thesis_tracking'), duration=1.0)
    offline = run(scenario, make_controller('pid', dt=scenario.dt), name='pid')
    src = write_run_bag(offline, str(tmp_path / 'clean'))
    reader = BagReader(src)
    infos = reader.topics()
    copies = {'/fo/attitude': 0, '/fo/imu': 0, '/fo/torque_cmd': 0, '/fo/reference': 0}
    with BagWriter(str(tmp_path / 'resent')) as out:
        for name, info in infos.items():
            out.add_topic(name, info.type, info.offered_qos_profiles)
        for m in BagReader(src):
            out.write(m.topic, m.data, m.log_time, m.publish_time)
            if m.topic in copies and copies[m.topic] < 3:     # step 0..2 sent twice
                copies[m.topic] += 1
                out.write(m.topic, m.data, m.log_time + 250_000_000, m.publish_time)
    bag = str(tmp_path / 'resent')
    assert BagReader(bag).topics()['/fo/attitude'].message_count == 1003
    back = run_from_bag(bag)
    assert len(back.t) == 1000
    np.testing.assert_array_equal(back.angles, offline.angles)
    np.testing.assert_array_equal(back.u, offline.u)
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''), MPLBACKEND='Agg')
    out = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', 'analyze', bag, '--no-plots'],
                         env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.startswith('1000 steps'), out.stdout + out.stderr
