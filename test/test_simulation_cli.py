"""`fo-control sim` / `compare` end to end (with the project's controllers) and the PNG figures."""
import os
import sys

import numpy as np
import pytest

from fo_control_ros import cli
from fo_control_ros.simulation.plots import plot_runs
from fo_control_ros.simulation.runner import RunResult, run
from fo_control_ros.simulation.scenario import load_scenario

sys.path.insert(0, os.path.dirname(__file__))
from test_simulation import PD  # noqa: E402

PNG = b'\x89PNG\r\n\x1a\n'


def _png_ok(path):
    import matplotlib.image as mpimg
    with open(path, 'rb') as f:
        assert f.read(8) == PNG
    img = mpimg.imread(path)
    assert img.shape[0] > 300 and img.shape[1] > 500
    # not a blank canvas: many distinct colours were drawn
    assert len(np.unique(img.reshape(-1, img.shape[-1])[:, :3].round(2), axis=0)) > 20


def test_plot_runs_single_and_overlaid(tmp_path):
    s = load_scenario('thesis_tracking').with_duration(1.0)
    a = run(s, PD(), name='pd')
    b = run(s, PD(kp=50.0, kd=14.0), name='pd_soft')
    b.diagnostics['y_f.roll'] = 0.01 * np.sin(b.t)
    paths = plot_runs({'pd': a}, str(tmp_path / 'one'))
    names = sorted(os.path.basename(p) for p in paths)
    assert names == ['attitude.png', 'controls.png', 'errors.png', 'gains.png']   # no y_f keys -> no pfc.png
    for p in paths:
        _png_ok(p)
    paths = plot_runs({'pd': a, 'pd_soft': b}, str(tmp_path / 'two'), prefix='cmp_')
    assert sorted(os.path.basename(p) for p in paths) == ['cmp_attitude.png', 'cmp_controls.png', 'cmp_errors.png',
                                                          'cmp_gains.png', 'cmp_pfc.png']
    for p in paths:
        _png_ok(p)
    with pytest.raises(ValueError):
        plot_runs({}, str(tmp_path))


def test_cli_sim_writes_table_npz_and_pngs(tmp_path, capsys):
    out = tmp_path / 'sim'
    rc = cli.main(['sim', '--scenario', 'thesis_tracking', '--controller', 'pid', '--duration', '3',
                   '--t-from', '1', '--output', str(out), '--no-progress'])
    assert rc == 0
    text = capsys.readouterr().out
    assert 'scenario thesis_tracking' in text and 'pid' in text and 'RMS e' in text
    assert (out / 'metrics.txt').read_text().count('\n') >= 6
    r = RunResult.load_npz(str(out / 'pid.npz'))
    assert len(r.t) == 3000 and np.all(np.isfinite(r.angles))
    for name in ('attitude.png', 'errors.png', 'controls.png'):
        _png_ok(str(out / name))


def test_cli_compare_one_table_one_figure_set(tmp_path, capsys):
    out = tmp_path / 'cmp'
    rc = cli.main(['compare', '--scenario', 'thesis_tracking', '--controllers', 'asc,pid', '--duration', '2',
                   '--t-from', '1', '--output', str(out), '--no-progress'])
    assert rc == 0
    text = capsys.readouterr().out
    assert text.count('RMS e') == 1 and 'asc ' in text and 'pid ' in text
    assert (out / 'asc.npz').exists() and (out / 'pid.npz').exists()
    for name in ('attitude.png', 'errors.png', 'controls.png', 'gains.png'):
        _png_ok(str(out / name))


def test_cli_errors_name_the_problem(tmp_path, capsys):
    assert cli.main(['sim', '--scenario', 'no_such', '--controller', 'pid', '--output', str(tmp_path)]) == 1
    assert 'no_such' in capsys.readouterr().err
    assert cli.main(['sim', '--scenario', 'thesis_tracking', '--controller', 'pid', '--param', 'oops',
                     '--output', str(tmp_path)]) == 1
    assert 'NAME=VALUE' in capsys.readouterr().err
    assert cli.main(['compare', '--scenario', 'thesis_tracking', '--controllers', 'pid', '--param', 'dsac.x=1',
                     '--output', str(tmp_path)]) == 1
    assert 'CONTROLLER.NAME=VALUE' in capsys.readouterr().err


def test_cli_sim_bag_read_back_by_rosbags(tmp_path):
    """--bag writes the ROS-run topics; the independent `rosbags` library reads back the same numbers."""
    from rosbags.highlevel import AnyReader
    out = tmp_path / 'simbag'
    rc = cli.main(['sim', '--scenario', 'thesis_tracking', '--controller', 'pid', '--duration', '0.5',
                   '--output', str(out), '--no-progress', '--no-plots', '--bag'])
    assert rc == 0
    r = RunResult.load_npz(str(out / 'pid.npz'))
    got = {}
    with AnyReader([out / 'pid_bag']) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == {t: 500 for t in ('/fo/attitude', '/fo/imu', '/fo/setpoint', '/fo/reference',
                                            '/fo/torque_cmd', '/diagnostics')}
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            got.setdefault(conn.topic, []).append(msg)
    att = np.array([[m.vector.x, m.vector.y, m.vector.z] for m in got['/fo/attitude']])
    assert np.array_equal(att, r.angles)
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in got['/fo/torque_cmd']])
    assert np.allclose(stamps, r.t, atol=1e-9)
    tq = np.array([[m.vector.x, m.vector.y, m.vector.z] for m in got['/fo/torque_cmd']])
    assert np.array_equal(tq, r.u)
    ref = got['/fo/reference'][123]
    assert list(ref.name) == ['roll', 'pitch', 'yaw']
    assert np.array_equal(np.r_[ref.position, ref.velocity], r.x_m[123])
    assert np.array_equal(ref.effort, r.u_m[123])
    imu = got['/fo/imu'][200]
    from fo_control_ros.models.kinematics import euler_rates, quaternion_to_euler
    q = [imu.orientation.w, imu.orientation.x, imu.orientation.y, imu.orientation.z]
    assert np.allclose(quaternion_to_euler(q), r.angles[200], atol=1e-12)
    w = [imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z]
    assert np.allclose(euler_rates(r.angles[200], w), r.y_rate[200], atol=1e-12)
    d = got['/diagnostics'][-1].status[0]
    assert d.name == 'controller: pid'
    values = {kv.key: float(kv.value) for kv in d.values}
    for key, hist in r.diagnostics.items():
        if np.isfinite(hist[-1]):
            assert values[key] == hist[-1]
    # a second run into the same directory is refused, not overwritten
    assert cli.main(['sim', '--scenario', 'thesis_tracking', '--controller', 'pid', '--duration', '0.1',
                     '--output', str(out), '--no-progress', '--no-plots', '--bag']) == 1


def test_cli_scenarios_lists_every_scenario_with_its_effects(capsys):
    from fo_control_ros.models.config import available
    assert cli.main(['scenarios']) == 0
    out = capsys.readouterr().out
    for name in available('scenarios'):
        assert name in out
    line = [ln for ln in out.splitlines() if ln.startswith('robustness ')]
    assert line
    effects = out.splitlines()[out.splitlines().index(line[0]) + 1]
    assert 'inertia scaled' in effects and 'dead zone' in effects and 'actuator ideal' in effects


def test_offline_bag_analysed_like_a_ros_bag(tmp_path):
    """The bag of an offline run, read back by the bag analysis, gives the same metrics."""
    from fo_control_ros.bag.analysis import run_from_bag
    from fo_control_ros.bag.runbag import write_run_bag
    from fo_control_ros.simulation.metrics import compute_metrics
    s = load_scenario('thesis_tracking').with_duration(1.0)
    r = run(s, PD(), name='pd')
    r.true_angles = None            # a bag has only what the controller saw
    path = write_run_bag(r, str(tmp_path / 'pd_bag'))
    back = run_from_bag(path, name='pd')
    assert np.allclose(back.t, r.t, atol=1e-9)
    assert np.array_equal(back.angles, r.angles) and np.array_equal(back.u, r.u)
    assert np.allclose(back.y_rate, r.y_rate, atol=1e-12)
    m0, m1 = compute_metrics(r, 0.5), compute_metrics(back, 0.5)
    assert np.allclose(m0['rms'], m1['rms'], rtol=1e-12) and m0['final_gains'] == m1['final_gains']
