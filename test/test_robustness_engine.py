"""The experiment engine: one reduction, declarative perturbations, overlay parameter files, the
parameter reference."""
import json
import math
import os

import numpy as np
import pytest
import yaml

from fo_control_ros.control import CONTROLLERS, load_params, make_controller
from fo_control_ros.paths import share_path
from fo_control_ros.result import RunResult
from fo_control_ros.simulation.metrics import gain_travel, hf_fraction, tail_offset
from fo_control_ros.simulation.perturbations import PERTURBATIONS, cell_scenario

HERE = os.path.dirname(__file__)


def _effective_before():
    with open(os.path.join(HERE, 'data', 'params_effective.json')) as f:
        return json.load(f)


@pytest.mark.parametrize('name', sorted(_effective_before()))
def test_each_overlay_file_loads_to_the_same_full_parameters_as_before(name):
    before = _effective_before()[name]
    path = share_path('config', f'{name}.yaml')
    params = load_params(before['algorithm'], path)
    c = make_controller(before['algorithm'], params, defaults='code')
    assert c.params() == before['params']
    # the file itself: one purpose line, /**/controller, only values that differ (scaling kept)
    with open(path) as f:
        lines = f.read().splitlines()
    assert lines[0].startswith('# ') and not lines[1].startswith('#')
    data = yaml.safe_load('\n'.join(lines))
    assert list(data) == ['/**/controller']
    given = data['/**/controller']['ros__parameters']
    assert 'scaling' in given
    from fo_control_ros.control.base import validate_value
    specs = {s.name: s for s in CONTROLLERS[before['algorithm']].param_specs(
        tuple(given.get('stages', ())))}
    if name in ('asc_actuators', 'asc_robust', 'body_rate'):
        # stacked on the shipped asc.yaml (the robustness variants, the body-rate flights): the same
        from fo_control_ros.control.stages import overlay, translate
        p = overlay(load_params('asc'), params, 'asc', unlisted='keep')
        p = translate(p, 'asc', unlisted='drop')
        assert make_controller('asc', p, defaults='code').params() == before['params']
        assert make_controller('asc', params).params() == before['params']
        return
    for k, v in given.items():
        if k not in ('algorithm', 'scaling', 'stages'):
            assert validate_value(name, specs[k], v) != validate_value(name, specs[k],
                                                                       specs[k].default), k


def test_the_loader_accepts_the_plain_node_key_too(tmp_path):
    p = tmp_path / 'pid.yaml'
    p.write_text('controller:\n  ros__parameters:\n    rate_p: [0.5, 0.5, 0.9]\n')
    assert load_params('pid', str(p))['rate_p'] == [0.5, 0.5, 0.9]
    p.write_text('/**/controller:\n  ros__parameters:\n    rate_pp: 1.0\n')
    with pytest.raises(ValueError, match='unknown parameter.*rate_pp'):
        load_params('pid', str(p))


def test_params_command_prints_physical_values_with_units(capsys):
    from fo_control_ros.cli import main
    assert main(['params', 'pid', '--vehicle', 'crazyflie']) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x[2:].startswith('torque_limit'))
    from fo_control_ros.models.vehicle import load_vehicle
    assert 'N m' in line and f'{load_vehicle("crazyflie").torque_limit[0]:.6g}' in line
    assert any(x.startswith('* stages') and 'gyro_bias' in x for x in out.splitlines())


def test_parameter_reference_is_up_to_date():
    from fo_control_ros.paramref import reference_markdown
    with open(os.path.join(HERE, '..', 'docs', 'params.md')) as f:
        assert f.read() == reference_markdown(), \
            'regenerate: fo-control params --reference --write docs/params.md'


def test_reduction_reads_high_frequency_share_offset_and_gain_travel():
    t = np.arange(0, 4.0, 1e-3)
    u = np.stack([np.sin(2 * np.pi * 5 * t), 0.5 * np.sin(2 * np.pi * 100 * t), 0 * t], axis=1)
    # power 0.5 at 5 Hz, 0.125 at 100 Hz
    assert hf_fraction(t, u) == pytest.approx(0.125 / 0.625, rel=1e-3)
    e = np.zeros((len(t), 3))
    e[:, 1] = np.where(t > 0.5, -2e-3, 0.0)
    assert tail_offset(t, e) == pytest.approx(2e-3)
    g = {'K_Ie.roll': 50.0 + 5.0 * (t > 2), 'K_Ix.roll': 0.3 * (t > 2), 'K_e.roll': 1e3 * t}
    # K_Ix born at 0 has no scale of its own and is not counted; K_e (not K_I) is not counted
    assert gain_travel(g) == pytest.approx(0.1)
    assert gain_travel({'K_Ix.roll': 0.3 * (t > 2)}) == 0.0
    assert gain_travel({'K_Ie.roll': 50.0 - 20.0 * (t > 2), 'K_Ib.roll': 0.1 * t}) == \
        pytest.approx(0.4)
    assert gain_travel({}) == 0.0
    xm = np.zeros((len(t), 6))
    xm[:, 1] = -e[:, 1]
    r = RunResult(t=t, angles=np.zeros((len(t), 3)), y_rate=np.zeros((len(t), 3)), x_m=xm,
                  u_m=np.zeros((len(t), 3)), u=u, torque_limit=np.array([1.0, 1.0, 1.0]))
    row = r.summary(1.5)
    assert row['offset'] == pytest.approx(2e-3) and not row['diverged']
    assert row['rms'][1] == pytest.approx(2e-3) and row['saturated'] == pytest.approx(
        np.mean(np.abs(u[:, 0]) >= 1 - 1e-9))


def test_relative_perturbations_resolve_against_the_vehicle_and_the_nominal_peak():
    sc = cell_scenario('thesis', 'disturbance_10', duration=20.0)
    d = sc.plant_options.disturbances[-1]
    assert np.allclose(d.torque, 0.1 * np.asarray(sc.vehicle.torque_limit))
    assert d.at(7.9) == (0.0, 0.0, 0.0) and np.allclose(d.at(19.9), d.torque)
    cf = cell_scenario('thesis', 'disturbance_10&crazyflie', duration=20.0)
    assert np.allclose(cf.plant_options.disturbances[-1].torque,
                       0.1 * np.asarray(cf.vehicle.torque_limit))
    pay = cell_scenario('thesis', 'payload_x1.5', duration=20.0).plant_options.events
    assert pay[0].time == 10.0 and pay[0].inertia_scale == 1.5
    dz = cell_scenario('thesis', 'dead_zone_sym', peak_u=[0.1, 0.2, 0.3]).plant_options.dead_zone
    assert np.allclose(dz['b_r'], [0.03, 0.06, 0.09]) and np.allclose(dz['b_l'], [-0.03, -0.06,
                                                                                  -0.09])
    step = cell_scenario('thesis', 'step_0.8', duration=20.0)
    assert step.setpoint(7.9)[0] == 0.0 and step.setpoint(8.0)[0] == 0.8
    fast = cell_scenario('thesis', 'ref_freq_x2.5')
    assert fast.setpoints[0].omega == pytest.approx(2.5 * 0.5)
    ramp = cell_scenario('thesis', 'disturbance_ramp', duration=20.0).plant_options.disturbances
    assert np.allclose(ramp[-1].at(20.0), 0.1 * np.asarray(sc.vehicle.torque_limit))
    with pytest.raises(ValueError, match='perturbation dead_zone_sym needs peak_u'):
        cell_scenario('thesis', 'dead_zone_sym')
    assert {'disturbance_5', 'disturbance_15', 'inertia_asym', 'ref_freq_x1.5'} <= set(
        PERTURBATIONS)


def test_frozen_overlay_keeps_the_gains_at_their_initial_values():
    from fo_control_ros.robustness.cells import evaluate_cell
    spec = dict(controller='dsac', model='ideal', maneuver='thesis', perturbation='inertia_x2',
                duration=2.0, t_from=1.0)
    moving, frozen = evaluate_cell(spec), evaluate_cell(dict(spec, options=['frozen']))
    assert moving['gain_travel'] > 1e-3 and frozen['gain_travel'] == 0.0
    assert frozen['variant'] == 'dsac+frozen'
    with pytest.raises(ValueError, match="'frozen' is for the adaptive"):
        evaluate_cell(dict(spec, controller='pid', options=['frozen']))


def test_table_rows_carry_the_ratio_to_the_pid_on_the_same_cell(tmp_path):
    from fo_control_ros.robustness.table import markdown, run_table
    plan = {'variants': [{'controller': 'dsac'}], 'models': ('ideal',), 'maneuvers': ('thesis',),
            'perturbations': ('disturbance_10',), 'duration': 10.0, 't_from': 3.0,
            'combined': False}
    recs = run_table(plan, workers=1, log=lambda m: None, kind='inline')
    assert {r['variant'] for r in recs} == {'dsac', 'pid'}
    by = {(r['variant'], r['perturbation']): r for r in recs}
    for p in ('nominal', 'disturbance_10'):
        d, pid = by[('dsac', p)], by[('pid', p)]
        assert math.isclose(d['pid_ratio'], max(d['rms']) / max(pid['rms']), rel_tol=1e-12)
        assert pid['pid_ratio'] == 1.0 and pid['gain_travel'] == 0.0
    assert '| ideal | thesis | disturbance_10 |' in markdown(recs)


_PROBE = '''
import json, sys, rclpy
from rclpy.node import Node
rclpy.init(args=sys.argv)
n = Node('controller', namespace=sys.argv[1], automatically_declare_parameters_from_overrides=True)
print(json.dumps({k: v.value for k, v in n.get_parameters_by_prefix('').items()}, default=list))
n.destroy_node()
rclpy.shutdown()
'''


@pytest.mark.parametrize('namespace', ['/', '/uav1'])
def test_rclpy_applies_the_wildcard_node_key_in_any_namespace(namespace):
    import subprocess
    import sys
    path = share_path('config', 'asc_robust.yaml')
    out = subprocess.run([sys.executable, '-c', _PROBE, namespace, '--ros-args', '--params-file',
                          path], capture_output=True, text=True, timeout=120, check=True).stdout
    got = json.loads(out.strip().splitlines()[-1])
    with open(path) as f:
        given = yaml.safe_load(f)['/**/controller']['ros__parameters']
    for k, v in given.items():
        assert got[k] == v, k


def test_campaign_names_the_table_perturbations_and_resolves_them_per_cell():
    from fo_control_ros.campaign.cell import _resolved, run_cell
    from fo_control_ros.campaign.spec import campaign_from_dict
    from fo_control_ros.models.config import ConfigError
    base = {'name': 't', 'controllers': {'pid': {}, 'dsac_frozen': {'algorithm': 'dsac',
                                                                     'overlays': ['frozen']}},
            'scenarios': ['thesis_tracking'], 'overrides': {'duration': 1.5},
            'metrics': {'t_from': 0.5}}
    c = campaign_from_dict(dict(base, perturbations=[{'name': 'nominal'},
                                                     {'apply': ['dead_zone', 'crazyflie']}]))
    cells = {(s['controller'], s['perturbation']): s for s in c.cells}
    spec = cells[('pid', 'dead_zone&crazyflie')]
    data = _resolved(spec)
    assert data['vehicle'] == 'crazyflie'
    # the break points are fractions of the unperturbed cell's peak torque (as in the table)
    from fo_control_ros.campaign.cell import run_spec
    peak = run_spec(cells[('pid', 'nominal')])[0].summary(0.5)['peak_u']
    assert np.allclose(data['plant']['dead_zone']['b_r'], 0.2 * np.asarray(peak))
    row = run_cell(cells[('dsac_frozen', 'nominal')])
    assert not row['error'] and row['gain_travel'] == 0.0
    with pytest.raises(ConfigError, match=r"perturbations\[0\].apply.*'nope' unknown"):
        campaign_from_dict(dict(base, perturbations=[{'apply': 'nope'}]))
    with pytest.raises(ConfigError, match=r"overlays\[0\].*'frozen' is for the adaptive"):
        campaign_from_dict(dict(base, controllers={'pid': {'overlays': ['frozen']}}))
