"""fo-control tune: PID and ASC with the same budget on Dask workers, interrupted and resumed, best
sets written as ROS parameter files that `fo-control sim --params-file` runs."""

import pytest
import yaml

from campaign_util import Cluster, fo_control, interrupt_when

BUDGET = 6


def tune_file(path):
    data = {'name': 'small', 'scenarios': ['thesis_tracking', 'steps'], 'overrides': {'duration': 2.0},
            'metrics': {'t_from': 0.5}, 'trials': BUDGET, 'seed': 1,
            'controllers': {'pid': {'space': {'att_p': {'scale': [0.3, 3.0], 'log': True},
                                              'rate_p': {'scale': [0.3, 3.0], 'log': True}}},
                            'asc': {'space': {'T': {'scale': [0.2, 5.0], 'log': True},
                                              'gamma_i_e': {'scale': [0.1, 10.0], 'log': True}}}}}
    with open(path, 'w') as f:
        yaml.safe_dump(data, f)
    return str(path)


def studies(db):
    import optuna
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return {s.study_name: optuna.load_study(study_name=s.study_name, storage=f'sqlite:///{db}')
            for s in optuna.get_all_study_summaries(f'sqlite:///{db}')}


def finished(db):
    """Complete trials so far, read without Optuna: opening the storage while `fo-control tune`
    creates it would race its schema set-up."""
    import sqlite3
    try:
        with sqlite3.connect(f'file:{db}?mode=ro', uri=True, timeout=1) as con:
            return con.execute("SELECT count(*) FROM trials WHERE state = 'COMPLETE'").fetchone()[0]
    except sqlite3.Error:
        return 0


def test_tune_pid_and_asc_same_budget_resumed_after_interrupt(tmp_path):
    from optuna.trial import TrialState
    f = tune_file(tmp_path / 'tune.yaml')
    out = tmp_path / 'out'
    db = out / 'study.db'
    cluster = Cluster(2, log_dir=str(tmp_path))
    try:
        cluster.hold(3)                           # three trials finish, the next ones wait at the gate
        code, log = interrupt_when(cluster, ('tune', f, '--output', out), lambda: finished(db) >= 3,
                                   'no trial finished', timeout=400)
        assert code == 130, log
        before = {name: {t.number: (t.state, t.value, t.params) for t in s.trials} for name, s in studies(db).items()}
        n_before = sum(st == TrialState.COMPLETE for v in before.values() for st, _, _ in v.values())
        assert n_before == 3
        # the trials in flight at Ctrl-C were closed on the way out: none is left running
        assert all(st in (TrialState.COMPLETE, TrialState.FAIL, TrialState.WAITING)
                   for v in before.values() for st, _, _ in v.values()), before
        cut = sum(len(s.user_attrs.get('interrupted', [])) for s in studies(db).values())
        assert 1 <= cut <= 2, log
        again = fo_control('tune', f, '--output', out, '--scheduler', cluster.address, '--no-progress')
    finally:
        cluster.close()
    assert again.returncode == 0, again.stdout + again.stderr
    assert f'{n_before} trials done already' in again.stdout
    after = studies(db)
    assert set(after) == {'small-pid', 'small-asc'}
    for name, s in after.items():
        skip = set(s.user_attrs.get('interrupted', []))
        counted = [t for t in s.trials if t.number not in skip]
        assert len(counted) == BUDGET, name                       # the same budget for both
        assert all(t.state in (TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL) for t in s.trials)
        for num, (st, val, params) in before[name].items():      # finished trials were not re-run
            if st == TrialState.COMPLETE:
                t = s.trials[num]
                assert t.state == st and t.value == val and t.params == params
        for num in skip:                                         # an interrupted point is evaluated again
            again_ = [t for t in s.trials if t.number != num and t.params == s.trials[num].params]
            assert any(t.state in (TrialState.COMPLETE, TrialState.PRUNED) for t in again_), \
                [(t.number, t.state, t.user_attrs, t.params) for t in s.trials]
        assert s.trials[0].user_attrs.get('baseline')            # the shipped set is trial 0
        best = s.best_trial
        assert best.value <= s.trials[0].value
    # the parameter files: ROS layout, header with the study's figures, accepted by fo-control sim
    for label in ('pid', 'asc'):
        path = out / f'{label}.yaml'
        text = path.read_text()
        assert text.startswith(f'# {label}: tuned by `fo-control tune`')
        assert f'budget {BUDGET} trials' in text and 'best trial #' in text
        data = yaml.safe_load(text)
        assert data['/**/controller']['ros__parameters']['algorithm'] == label
        best = after[f'small-{label}'].best_trial
        assert f'cost {best.value:.6g}' in text
        sim = fo_control('sim', '--scenario', 'thesis_tracking', '--controller', label, '--params-file', path,
                         '--duration', '2', '--t-from', '0.5', '--no-plots', '--no-progress',
                         '--output', tmp_path / f'sim_{label}')
        assert sim.returncode == 0, sim.stderr
        assert 'RMS e' in sim.stdout
    summary = yaml.safe_load((out / 'tune_summary.json').read_text())
    assert summary['pid']['trials'] == summary['asc']['trials'] == BUDGET


def test_bad_tuning_file_refused_with_key(tmp_path):
    from fo_control_ros.campaign.tune import tuning_from_dict
    from fo_control_ros.models.config import ConfigError
    base = {'scenarios': ['thesis_tracking'], 'controllers': {'pid': {'space': {'att_p': {'scale': [0.5, 2]}}}}}
    for ctrl, key in (({'space': {'nope': {'scale': [0.5, 2]}}}, 'controllers.pid.space.nope'),
                      ({'space': {'att_p': {'scale': [2, 1]}}}, 'controllers.pid.space.att_p.scale[1]'),
                      ({'space': {'att_p': {'scale': [0.5, 2], 'range': [1, 2]}}}, 'controllers.pid.space.att_p'),
                      ({}, 'controllers.pid.space')):
        with pytest.raises(ConfigError) as e:
            tuning_from_dict(dict(base, controllers={'pid': ctrl}), 't.yaml')
        assert key in str(e.value), str(e.value)
    with pytest.raises(ConfigError, match='trials'):
        tuning_from_dict(dict(base, trials=0))


def test_tuned_file_numbers_read_back_as_numbers():
    import yaml
    from fo_control_ros.campaign.tune import _flow
    v = [1e-06, 2.5e-12, 0.3, 100.0, 1e20]
    assert yaml.safe_load(_flow(v)) == v
    assert yaml.safe_load(_flow(1e-06)) == 1e-06


def test_geometric_cost_is_the_mean_of_the_cells_logarithms():
    """aggregate: geometric weighs each cell by its relative change: the trial's cost is
    exp(mean log cost) of the cells it flew, read back from their own costs; a bad aggregate is
    refused naming the key."""
    import math
    from fo_control_ros.campaign.tune import evaluate_trial, trial_params, tuning_from_dict
    from fo_control_ros.models.config import ConfigError
    data = {'scenarios': ['thesis_tracking', 'hard_maneuver'], 'overrides': {'duration': 2.0},
            'metrics': {'t_from': 0.5}, 'cost': {'effort': 0.0, 'saturation': 0.0, 'aggregate': 'geometric'},
            'controllers': {'pid': {'space': {'att_p': {'scale': [0.5, 2.0]}}}}}
    t = tuning_from_dict(data)
    assert t.aggregate == 'geometric'
    c = t.controllers['pid']
    params = trial_params(c, {'att_p': 1.0})
    geo = evaluate_trial(c['cells'], params, 0.0, 0.0, 'geometric')
    mean = evaluate_trial(c['cells'], params, 0.0, 0.0, 'mean')
    cells = [v['cost'] for v in geo['scenarios'].values()]
    assert len(cells) == 2 and max(cells) > 1.2 * min(cells)
    assert geo['cost'] == pytest.approx(math.sqrt(cells[0] * cells[1]), rel=1e-12)
    assert mean['cost'] == pytest.approx(0.5 * (cells[0] + cells[1]), rel=1e-12)
    assert geo['cost'] < mean['cost']
    with pytest.raises(ConfigError, match='cost.aggregate'):
        tuning_from_dict(dict(data, cost={'aggregate': 'median'}))


def test_shipped_tuning_files_load():
    import glob
    import os
    from fo_control_ros.campaign.tune import load_tuning
    files = sorted(glob.glob(os.path.join(os.path.dirname(__file__), '..', 'sim', 'tuning', '*.yaml')))
    assert len(files) >= 4
    for f in files:
        t = load_tuning(f)
        assert t.trials >= 1 and t.controllers, f
    fair = load_tuning('fair')
    assert sorted(fair.controllers) == ['asc', 'dsac', 'fodsac', 'pid'] and fair.aggregate == 'geometric'
    # the same budget and the same number of tuned gains for each controller, on the same cells
    assert {len(c['space']) for c in fair.controllers.values()} == {4}
    cells = [[(s['scenario'], s['perturbation']) for s in c['cells']] for c in fair.controllers.values()]
    assert all(x == cells[0] for x in cells) and len(cells[0]) == 12


@pytest.mark.parametrize('algo', ['pid', 'asc', 'dsac', 'fodsac'])
def test_tuned_file_keeps_the_stages_of_its_base_file(tmp_path, algo):
    """The file written for the best trial is the controller the trials flew: the base file's
    stages and stage parameters (the shipped files' dead-zone inverse, gyro-bias estimate) are in
    it, and it loads to the same parameters."""
    from fo_control_ros.campaign.tune import _param_file_text, tuning_from_dict
    from fo_control_ros.control import load_params, make_controller
    t = tuning_from_dict({'scenarios': ['thesis_tracking'], 'controllers': {
        algo: {'space': {_first_gain(algo): {'scale': [0.5, 2.0]}}}}})
    ctrl = t.controllers[algo]
    path = tmp_path / f'{algo}.yaml'
    path.write_text(_param_file_text(ctrl, ctrl['params'], ['# test']))
    flown = make_controller(algo, ctrl['params'], defaults='code').params()
    written = make_controller(algo, load_params(algo, str(path)), defaults='code').params()
    assert written['stages'] == flown['stages'] and flown['stages']
    assert written == flown


def _first_gain(algo):
    return {'pid': 'att_p', 'asc': 'k_i0_e', 'dsac': 'k_i0_e', 'fodsac': 'k_i0_e'}[algo]


def test_refused_parameters_are_pruned_so_the_sampler_learns_the_region(tmp_path):
    """ASC's PFC design check refuses pfc_D below about 0.9x the shipped value: such a trial is
    pruned as refused (ranked below every complete trial, counted in the budget), not failed, and
    flies no cell; a trial in the accepted range completes."""
    import optuna
    from optuna.trial import TrialState
    from fo_control_ros.campaign.tune import (_distributions, _tell, evaluate_trial, trial_params,
                                              tuning_from_dict, write_best)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    t = tuning_from_dict({'scenarios': ['thesis_tracking'], 'overrides': {'duration': 1.0},
                          'metrics': {'t_from': 0.5}, 'trials': 2,
                          'controllers': {'asc': {'space': {'pfc_D': {'scale': [0.1, 1.5]}}}}})
    ctrl = t.controllers['asc']
    study = optuna.create_study(study_name='t-asc')
    dists = _distributions(ctrl['space'])
    for x in (0.2, 1.0):
        study.enqueue_trial({'pfc_D': x})
        trial = study.ask(dists)
        res = evaluate_trial(ctrl['cells'], trial_params(ctrl, trial.params), 0.0, 0.0)
        _tell(study, trial, res)
    low, ok = study.trials
    assert low.state == TrialState.PRUNED and 'PFCRejected' in low.user_attrs['refused']
    assert low.user_attrs['scenarios'] == {} and 'error' not in low.user_attrs
    assert ok.state == TrialState.COMPLETE and ok.value > 0
    summary = write_best(t, 'asc', study, str(tmp_path), 'memory')
    assert (summary['refused'], summary['diverged'], summary['failed'], summary['complete']) == (1, 0, 0, 1)
