"""Several runs in one call: compiled.run_many, runner.run_batch, campaign.cell.run_cell_batch.

Every run of a batch must be the run it is alone (bit for bit: the same kernel on the same
numbers), whatever the number of threads, and a failing run must come back in its place without
costing the others.
"""
import json

import numpy as np
import pytest

from fo_control_ros.campaign.cell import run_cell, run_cell_batch
from fo_control_ros.campaign.variants import build_controller
from fo_control_ros.robustness.cells import campaign_cell
from fo_control_ros.simulation import compiled
from fo_control_ros.simulation.perturbations import cell_scenario
from fo_control_ros.simulation.runner import run, run_batch

FIELDS = ('angles', 'true_angles', 'body_rates', 'y_rate', 'x_m', 'u_m', 'u', 'applied_torque')
CASES = [('pid', 'nominal'), ('dsac', 'payload_x1.5'), ('asc', 'disturbance_10'),
         ('fodsac', 'dead_zone_sym'), ('sac', 'gyro_noise_bias'), ('dsac', 'input_delay_20ms')]


def runs(duration=1.5):
    out = []
    for algo, pert in CASES:
        sc = cell_scenario('thesis', pert, duration, 1e-3, 'full', None, [0.05, 0.05, 0.02])
        out.append((sc, build_controller({'controller': algo}, sc), f'{algo}/{pert}'))
    return out


def same(a, b):
    for f in FIELDS:
        assert np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True), f
    assert set(a.diagnostics) == set(b.diagnostics)
    for k, x in a.diagnostics.items():
        assert np.array_equal(x, b.diagnostics[k], equal_nan=True), k
    assert a.meta == b.meta and a.name == b.name and a.scenario == b.scenario


@pytest.mark.parametrize('threads', [1, 2, 4])
def test_run_many_is_each_run_alone(threads):
    alone = [compiled.run(sc, c, name) for sc, c, name in runs()]
    together = compiled.run_many(runs(), threads=threads)
    assert len(together) == len(alone)
    for a, b in zip(alone, together):
        same(a, b)
        assert b.meta['core'] == 'compiled'
    # the runs differ from each other: a batch that returned one run six times would fail here
    assert len({float(np.sum(r.u)) for r in together}) == len(CASES)


def test_run_many_refuses_a_shared_controller():
    (sc, c, _), (sc2, _, _) = runs(0.1)[:2]
    with pytest.raises(ValueError, match='one controller object per run'):
        compiled.run_many([(sc, c, 'a'), (sc2, c, 'b')])


def test_run_batch_mixes_cores_and_keeps_failures_in_place():
    batch = runs()
    sc0 = batch[0][0]
    # a run the compiled core does not cover (the host's dead-zone inverse): the Python path
    py_sc = cell_scenario('thesis', 'dead_zone', 1.5, 1e-3, 'full', None, [0.05, 0.05, 0.02])
    py_sc.dead_zone_inverse = {'eps': 0.01}
    py_ctrl = build_controller({'controller': 'dsac'}, py_sc)
    assert compiled.uncovered(py_sc, py_ctrl) is not None
    batch.insert(2, (py_sc, py_ctrl, 'host-inverse'))
    # a run that raises: no controller at all
    batch.insert(4, (sc0, object(), 'bad'))
    out = run_batch(batch, core='auto', threads=2)
    assert len(out) == len(batch)
    with pytest.raises(Exception) as alone:
        run(sc0, object(), name='bad')
    assert type(out[4]) is alone.type and str(out[4]) == str(alone.value)
    assert out[2].meta['core'] == 'python'
    same(run(py_sc, build_controller({'controller': 'dsac'}, py_sc), name='host-inverse',
             core='auto'), out[2])
    rest = [r for i, r in enumerate(out) if i not in (2, 4)]
    for (sc, _, name), r in zip(runs(), rest):
        algo = name.split('/')[0]
        same(run(sc, build_controller({'controller': algo}, sc), name=name, core='compiled'), r)
    with pytest.raises(ValueError, match="core = 'fast' refused"):
        run_batch(batch, core='fast')


TIMING = ('wall_s', 'worker', 'finished_at')


def test_run_cell_batch_rows_are_run_cell_rows():
    cells = [campaign_cell({'controller': a, 'maneuver': 'thesis', 'perturbation': p,
                            'duration': 6.0, 'model': 'full'})
             for a, p in (('pid', 'nominal'), ('dsac', 'payload_x1.5'), ('asc', 'hand_push'),
                          ('fodsac', 'disturbance_5'))]
    broken = json.loads(json.dumps(cells[1]))
    broken['cell_id'] += '-broken'
    broken['params'] = dict(broken['params'], gamma_i_e=-1.0)      # refused by the controller
    cells.insert(1, broken)
    alone = [run_cell(c) for c in cells]
    batch = run_cell_batch(cells, threads=2)
    assert [r['cell_id'] for r in batch] == [c['cell_id'] for c in cells]
    assert batch[1]['error'] and 'gamma_i_e' in batch[1]['error']
    assert batch[1]['error'] == alone[1]['error']
    for a, b in zip(alone, batch):
        assert {k: v for k, v in a.items() if k not in TIMING} == \
            {k: v for k, v in b.items() if k not in TIMING}
    assert all(r['core'] == 'compiled' for i, r in enumerate(batch) if i != 1)


def test_engine_batches_short_compiled_cells_only():
    from fo_control_ros.campaign.engine import MAX_BATCH, batch_size, batches, cell_cost
    short = {'scenario_data': {'duration': 2.0, 'dt': 1e-3}}
    long = {'scenario_data': {'duration': 60.0, 'dt': 1e-3}}
    py = dict(short, core='python')
    # two workers, many cells: short compiled cells fill a task of about 0.2 s, long ones and
    # Python-path cells go one per task
    assert batch_size(2000, 2, cell_cost(short)) == 8
    assert batch_size(2000, 2, cell_cost(long)) == 1
    assert batch_size(2000, 2, cell_cost(py)) == 1
    assert batch_size(2000, 2, 1e-4) == MAX_BATCH
    assert batch_size(20, 2, cell_cost(short)) == 1          # every worker keeps work to share
    parts = batches(list(range(11)), 4)
    assert parts == [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9, 10]]


def test_campaign_batch_option_is_refused_with_its_name():
    import subprocess
    import sys
    p = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', 'campaign', 'smoke',
                        '--output', '/nonexistent/x', '--batch', '0'], capture_output=True,
                       text=True)
    assert p.returncode == 2 and '--batch must be an integer >= 1' in p.stderr, p.stderr
