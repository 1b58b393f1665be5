"""Campaign files: validation with dotted keys, cells and their hash, one cell = one runner run."""
import math

import numpy as np
import pytest

from fo_control_ros.campaign.cell import build_cell, run_cell
from fo_control_ros.campaign.spec import campaign_from_dict, load_campaign
from fo_control_ros.models.config import ConfigError


def base(**kw):
    d = {'name': 't', 'controllers': {'pid': {}}, 'scenarios': ['thesis_tracking'], 'overrides': {'duration': 2.0},
         'perturbations': [{'name': 'nominal'}], 'metrics': {'t_from': 0.5}}
    d.update(kw)
    return d


@pytest.mark.parametrize('data, key, reason', [
    (base(bogus=1), 'bogus', 'unknown key'),
    (base(controllers={'pid': {'params': {'att_p': -1}}}), 'controllers.pid.params', 'att_p'),
    (base(controllers={'pid': {'params': {'nope': 1}}}), 'controllers.pid.params.nope', 'unknown key'),
    (base(controllers={'xyz': {}}), 'controllers.xyz.algorithm', 'unknown'),
    (base(scenarios=['no_such_scenario']), 'scenarios[0]', 'not found'),
    (base(overrides={'plant.input_delay': 0.0105}), 'plant.input_delay', 'multiple of dt'),
    (base(overrides={'plantt.seed': 1}), 'overrides.plantt.seed', 'not a scenario key'),
    (base(perturbations=[{'name': 'nominal'}, {'name': 'x', 'set': {'plant.inertia_scale': -2}}]), 'plant.inertia_scale', 'must be > 0'),
    (base(perturbations=[{'name': 'nominal'}, {'name': 'x', 'grid': {'plant.inertia_scale': 2}}]), 'perturbations[1].grid.plant.inertia_scale',
     'non-empty list'),
    (base(perturbations=[{'name': 'nominal'}, {'name': 'x', 'random': {'plant.gyro_noise': {'type': 'gauss'}}}]),
     'perturbations[1].random.plant.gyro_noise.type', 'must be one of'),
    (base(perturbations=[{'name': 'nominal'}, {'name': 'x', 'set': {'scale.motor_lag': 2.0}}]), 'scale.motor_lag', 'actuator: full'),
    (base(perturbations=[{'name': 'nominal'}, {'name': 'x', 'scenarios': ['steps']}]), 'perturbations[1].scenarios[0]', 'base scenario'),
    (base(metrics={'names': ['rms', 'speed']}), 'metrics.names[1]', 'must be one of'),
    (base(baseline='none'), 'baseline', 'must name one of'),
    (base(repeats=0), 'repeats', '>= 1'),
    (base(core='fast'), 'core', 'must be one of python, compiled, auto'),
])
def test_bad_campaign_refused_with_key_and_reason(data, key, reason):
    with pytest.raises(ConfigError) as e:
        campaign_from_dict(data, 'c.yaml')
    assert key in str(e.value) and reason in str(e.value), str(e.value)
    assert str(e.value).startswith('c.yaml: ')


def test_cells_grid_random_repeats_and_hash():
    d = base(controllers={'pid': {}, 'asc': {}}, repeats=3, seed=5, perturbations=[
        {'name': 'nominal'},
        {'name': 'inertia', 'grid': {'plant.inertia_scale': [0.5, 2.0], 'plant.input_delay': [0.0, 0.01]}},
        {'name': 'delay', 'random': {'plant.input_delay': {'type': 'uniform', 'low': 0.0, 'high': 0.03,
                                                           'round': 0.001}}, 'samples': 4}])
    c = campaign_from_dict(d)
    assert len(c.perturbations) == 1 + 4 + 4
    assert len(c.cells) == 2 * 9 * 3
    assert len({s['cell_id'] for s in c.cells}) == len(c.cells)
    delays = [p[2]['plant.input_delay'] for p in c.perturbations if p[1] == 'delay']
    assert all(0 <= x <= 0.03 and abs(round(x / 0.001) * 0.001 - x) < 1e-12 for x in delays)
    assert len(set(delays)) > 1
    again = campaign_from_dict(d)            # same file, same seed: same draws and the same ids
    assert [s['cell_id'] for s in again.cells] == [s['cell_id'] for s in c.cells]
    d2 = dict(d, seed=6)
    other = campaign_from_dict(d2)
    assert [p[2] for p in other.perturbations if p[1] == 'delay'] != [p[2] for p in c.perturbations if p[1] == 'delay']
    # a changed parameter changes the key of that controller's cells only
    d3 = dict(d, controllers={'pid': {'params': {'att_p': [6.0, 6.0, 4.0]}}, 'asc': {}})
    ids3 = {s['cell_id'] for s in campaign_from_dict(d3).cells}
    assert {s['cell_id'] for s in c.cells if s['controller'] == 'asc'} <= ids3
    assert not ({s['cell_id'] for s in c.cells if s['controller'] == 'pid'} & ids3)
    # repeats are plant seeds
    assert sorted({s['scenario_data']['plant']['seed'] for s in c.cells}) == [5000, 5001, 5002]


def test_the_core_is_in_the_cell_not_in_its_id():
    # auto by default: the compiled core flies a covered cell, the same row as the Python loop's
    auto, py = (campaign_from_dict(base(**kw)).cells[0] for kw in ({}, {'core': 'python'}))
    assert (auto['core'], py['core']) == ('auto', 'python')
    assert auto['cell_id'] == py['cell_id']
    a, b = run_cell(auto), run_cell(py)
    assert (a['core'], b['core']) == ('compiled', 'python')
    assert a['error'] == b['error'] == ''
    assert a['rms_max'] == b['rms_max'] and a['effort_sum'] == b['effort_sum']

def test_cell_is_the_runner_run_and_scales_apply():
    from fo_control_ros.control import make_controller
    from fo_control_ros.simulation.metrics import compute_metrics
    from fo_control_ros.simulation.runner import run
    from fo_control_ros.simulation.scenario import load_scenario
    c = campaign_from_dict(base(scenarios=['steps'], perturbations=[
        {'name': 'nominal'}, {'name': 'lag', 'set': {'scale.motor_lag': 2.0, 'scale.frequency': 2.0}}]))
    nominal, lag = c.cells
    row = run_cell(nominal)
    assert row['error'] == '' and not row['diverged']
    ref = run(load_scenario('steps').with_duration(2.0), make_controller('pid'))
    m = compute_metrics(ref, 0.5)
    assert row['rms_max'] == pytest.approx(float(np.max(m['rms'])), rel=1e-12)
    assert row['effort_sum'] == pytest.approx(float(np.sum(m['effort'])), rel=1e-12)
    s, _, _ = build_cell(lag)
    v = load_scenario('steps').vehicle
    assert s.vehicle.tau_up == pytest.approx(2 * v.tau_up) and s.vehicle.tau_down == pytest.approx(2 * v.tau_down)
    assert s.setpoints[0].times == (0.0, 0.5, 5.0)
    assert run_cell(lag)['rms_max'] != row['rms_max']


def test_failing_cell_is_a_row_with_its_error():
    c = campaign_from_dict(base())
    spec = dict(c.cells[0], params=dict(c.cells[0]['params'], att_p='fast'))
    row = run_cell(spec)
    assert 'att_p' in row['error'] and row['error'].startswith('ValueError')
    assert math.isnan(row.get('rms_max', math.nan)) or row.get('rms_max') is None


def test_diverged_flag():
    c = campaign_from_dict(base(controllers={'pid': {'params': {'att_p': [400.0] * 3, 'rate_p': [30.0] * 3}}},
                                overrides={'duration': 2.0, 'plant.input_delay': 0.03},
                                metrics={'t_from': 0.5, 'diverge_above': 0.3}))
    row = run_cell(c.cells[0])          # a limit cycle at the torque limit, |e| past 0.3 rad
    assert row['error'] == ''
    assert row['diverged'] and row['saturated'] and row['sat_frac'] > 0.5 and row['max_abs_e_max'] > 0.3
    calm = run_cell(campaign_from_dict(base(metrics={'t_from': 0.5, 'diverge_above': 0.3})).cells[0])
    assert not calm['diverged'] and not calm['saturated'] and calm['sat_frac'] == 0.0


def test_shipped_campaigns_load():
    smoke = load_campaign('smoke')
    assert 30 <= len(smoke.cells) <= 100
    rob = load_campaign('robustness')
    assert {c['algorithm'] for c in rob.controllers.values()} == {'asc', 'dsac', 'fodsac', 'sac', 'pid'}
    assert rob.controllers['asc@asc_robust']['params'] != rob.controllers['asc']['params']
    assert rob.controllers['asc@asc_robust']['params']['nominal_loop_delay'] == 0.03
    assert rob.controllers['dsac+frozen']['params']['adapt'] is False
    # the robustness table: every named perturbation alone on the two maneuvers x two models,
    # then the combined stage
    from fo_control_ros.simulation.perturbations import SINGLE
    assert [p[4] for p in rob.perturbations] == [None, *SINGLE]
    assert [n for n, _ in rob.scenarios] == ['thesis/ideal', 'hard/ideal', 'thesis/full',
                                             'hard/full']
    assert len(rob.cells) == 11 * 4 * (1 + len(SINGLE))
    assert rob.combined == {'pairs': 2, 'scored_by': list(rob.controllers),
                            'corner': 'input_delay_30ms&motor_lag_x2'}


def test_campaign_package_imports_without_rclpy():
    import subprocess
    import sys
    code = ("import sys; sys.modules['rclpy'] = None\n"
            "import fo_control_ros.campaign.spec, fo_control_ros.campaign.cell, fo_control_ros.campaign.store\n"
            "import fo_control_ros.campaign.engine, fo_control_ros.campaign.tune, fo_control_ros.campaign.report\n"
            "import fo_control_ros.cli.campaign\n"
            "from fo_control_ros.campaign.cell import run_cell\n"
            "from fo_control_ros.campaign.spec import load_campaign\n"
            "print(run_cell(load_campaign('smoke').cells[0])['error'] == '')\n")
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == 'True', r.stderr
