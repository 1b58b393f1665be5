"""The compiled closed-loop core (simulation/compiled.py) flies the trajectory of the Python path.

Both paths fly every shipped controller file (config/*.yaml with a controller section, read at run
time: a new or retuned file is covered without a change here), the shipped scenarios and the
robustness table's perturbations; the result must be the same to the bit where the operations
are the same (every covered law but FO-DSAC and SAC), and within 1e-9 rad for FO-DSAC and SAC,
whose SOE memory / gain matrix product numpy sums in another order. An uncovered configuration is
flown by the Python path after a CompiledFallback warning that names it.
"""
import glob
import os
import warnings

import numpy as np
import pytest

from fo_control_ros.campaign.variants import build_controller
from fo_control_ros.control import shipped_files
from fo_control_ros.paths import share_path
from fo_control_ros.simulation import compiled
from fo_control_ros.simulation.perturbations import (ENVELOPE_CORNER, PERTURBATIONS,
                                                     cell_scenario)
from fo_control_ros.simulation.runner import run
from fo_control_ros.simulation.scenario import load_scenario

FIELDS = ('angles', 'true_angles', 'body_rates', 'y_rate', 'x_m', 'u_m', 'u', 'applied_torque')


FILES = shipped_files()
FILE_IDS = [os.path.basename(p)[:-5] for _, p in FILES]


def spec(algo, path):
    s = {'controller': algo}
    if os.path.basename(path) != f'{algo}.yaml':
        s['params_file'] = path
    return s


def assert_same(a, b, controller):
    """Bit equality, or 1e-9 (rad, rad/s, N m; gains relative) for FO-DSAC's SOE sums and
    SAC's matrix product."""
    exact = controller.NAME not in ('fodsac', 'sac')
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert x.shape == y.shape, f
        if exact:
            assert np.array_equal(x, y, equal_nan=True), \
                f'{f}: max diff {np.nanmax(np.abs(x - y)):.3g}'
        else:
            np.testing.assert_allclose(y, x, rtol=0, atol=1e-9, err_msg=f)
    assert set(a.diagnostics) == set(b.diagnostics)
    for k, x in a.diagnostics.items():
        y = b.diagnostics[k]
        if exact:
            assert np.array_equal(x, y, equal_nan=True), \
                f'{k}: max diff {np.nanmax(np.abs(x - y)):.3g}'
        else:
            np.testing.assert_allclose(y, x, rtol=1e-9, atol=1e-9, err_msg=k)
    assert a.meta['rejected_commands'] == b.meta['rejected_commands']
    np.testing.assert_array_equal(a.t, b.t)
    assert (a.meta['core'], b.meta['core']) == ('python', 'compiled')


def both(sc, ctrl):
    with warnings.catch_warnings():
        warnings.simplefilter('error', compiled.CompiledFallback)
        b = run(sc, ctrl, core='compiled')
    return run(sc, ctrl), b


def covered(sc, algo, path):
    ctrl = build_controller(spec(algo, path), sc)
    return ctrl, compiled.uncovered(sc, ctrl)


def test_shipped_default_controllers_short_run():
    sc = load_scenario('thesis_tracking').with_duration(1.0)
    for name in compiled.COVERED:
        ctrl = build_controller({'controller': name}, sc)
        assert compiled.uncovered(sc, ctrl) is None
        assert_same(*both(sc, ctrl), ctrl)


@pytest.mark.parametrize('model', ['ideal', 'full'])
@pytest.mark.parametrize('algo,path', FILES, ids=FILE_IDS)
def test_every_shipped_controller_file(algo, path, model):
    """Every controller file on the hard manoeuvre (steps, fast sines, pushes at 40 %)."""
    sc = cell_scenario('hard', 'nominal', duration=3.0, model=model)
    ctrl, why = covered(sc, algo, path)
    if why is not None:
        with pytest.warns(compiled.CompiledFallback, match='not covered'):
            r = run(sc, ctrl, core='compiled')
        assert r.meta['core'] == 'python'
        pytest.skip(f'not covered by the compiled core: {why}')
    assert_same(*both(sc, ctrl), ctrl)


SCENARIOS = sorted(os.path.basename(p)[:-5]
                   for p in glob.glob(share_path('sim', 'scenarios', '*.yaml')))


@pytest.mark.parametrize('name', SCENARIOS)
def test_every_shipped_scenario(name):
    """Every shipped scenario with the covered laws' shipped files (12 s at most: the
    scenarios' events, pushes and steps lie before)."""
    sc = load_scenario(name)
    sc = sc.with_duration(min(sc.duration, 12.0))
    for algo in compiled.COVERED:
        ctrl, why = covered(sc, algo, share_path('config', f'{algo}.yaml'))
        if why is not None:                      # the Python path flies it (a short check)
            with pytest.warns(compiled.CompiledFallback, match='not covered'):
                r = run(sc.with_duration(0.05), ctrl, core='compiled')
            assert r.meta['core'] == 'python'
            continue
        assert_same(*both(sc, ctrl), ctrl)


@pytest.mark.parametrize('perturbation', list(PERTURBATIONS) + [ENVELOPE_CORNER])
def test_every_perturbation(perturbation):
    """Every perturbation of the robustness table on the full model, with a shipped file per
    law (config/ALGORITHM.yaml), over the time of the perturbation's effect."""
    duration = 12.0 if PERTURBATIONS.get(perturbation) is not None \
        and PERTURBATIONS[perturbation].events else 3.0
    sc = cell_scenario('hard', perturbation, duration=duration, model='full',
                       peak_u=[0.6, 0.4, 0.15])
    for algo in compiled.COVERED:
        ctrl, why = covered(sc, algo, share_path('config', f'{algo}.yaml'))
        assert why is None, why
        assert_same(*both(sc, ctrl), ctrl)


def test_uncovered_configuration_falls_back_with_its_reason():
    sc = load_scenario('thesis_tracking').with_duration(0.2)
    robust = build_controller({'controller': 'asc', 'params_file': 'asc_robust'}, sc)
    with pytest.warns(compiled.CompiledFallback, match='stage.s. deadzone_inverse, dither'):
        r = run(sc, robust, core='compiled')
    ref = run(sc, robust)
    assert r.meta['core'] == 'python'
    np.testing.assert_array_equal(r.angles, ref.angles)
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        assert run(sc, robust, core='auto').meta['core'] == 'python'     # auto: no warning
    frac = load_scenario('fractional_plant').with_duration(0.05)
    pid = build_controller({'controller': 'pid'}, frac)
    assert 'fractional-order plant' in compiled.uncovered(frac, pid)
    assert 'control rate' in compiled.uncovered(sc, pid, control_rate=250.0)
    host = load_scenario('robustness_compensated')
    assert 'dead-zone inverse' in compiled.uncovered(host, pid)


def test_core_option_is_checked():
    sc = load_scenario('thesis_tracking').with_duration(0.01)
    with pytest.raises(ValueError, match="core = 'fast' refused; accepted: python, compiled"):
        run(sc, build_controller({'controller': 'pid'}, sc), core='fast')


def test_a_retuned_parameter_is_flown_by_both():
    """A parameter changed at run time (set_param) reaches the compiled law too."""
    sc = cell_scenario('thesis', 'nominal', duration=1.5, model='full')
    ctrl = build_controller({'controller': 'asc'}, sc)
    a0 = run(sc, ctrl, core='compiled')
    ctrl.set_param('Lambda', [0.5, 1.0, 3.0])
    a, b = both(sc, ctrl)
    assert_same(a, b, ctrl)
    assert not np.array_equal(a0.angles, b.angles)



def same_record(a, b, exact):
    """Two robustness records alike but for the wall time and the core that flew them."""
    a = {k: v for k, v in a.items() if k not in ('wall', 'core')}
    b = {k: v for k, v in b.items() if k not in ('wall', 'core')}
    assert a.keys() == b.keys()
    for k, x in a.items():
        if exact or not isinstance(x, (float, list)) or isinstance(x, bool):
            assert b[k] == x, k
        else:
            assert b[k] == pytest.approx(x, rel=1e-9, abs=1e-12), k


@pytest.mark.parametrize('controller,perturbation', [
    ('pid', 'dead_zone'), ('asc', 'input_delay_20ms'), ('dsac', 'inertia_x2'),
    ('fodsac', 'motor_lag_x2'), ('sac', 'nominal')])
def test_a_robustness_cell_is_the_same_record_on_both_cores(controller, perturbation):
    """evaluate_cell (a one-cell campaign) on either core: the same record, bit for bit (FO-DSAC
    and SAC within 1e-9); the compiled one flew it (no fallback warning)."""
    from fo_control_ros.robustness.cells import evaluate_cell
    s = {'controller': controller, 'model': 'full', 'maneuver': 'hard',
         'perturbation': perturbation, 'duration': 2.0, 't_from': 0.5}
    py = evaluate_cell(dict(s, core='python'))
    with warnings.catch_warnings():
        warnings.simplefilter('error', compiled.CompiledFallback)
        co = evaluate_cell(dict(s, core='compiled'))
    assert (py['core'], co['core']) == ('python', 'compiled')
    assert evaluate_cell(s)['core'] == 'compiled'              # auto, the default
    same_record(py, co, exact=controller not in ('fodsac', 'sac'))


def test_the_table_on_the_auto_core_is_the_python_table():
    """run_table through the campaign engine with core 'auto' (compiled where covered, the
    variant with a disturbance observer on the Python loop) gives the records of core 'python',
    the combined stage included (chosen from the same ratios)."""
    from fo_control_ros.robustness.table import run_table
    plan = {'variants': [{'controller': 'fodsac'}, {'controller': 'dsac', 'options': ['dob']},
                         {'controller': 'pid'}],
            'models': ('full',), 'maneuvers': ('hard',),
            'perturbations': ('inertia_x2', 'dead_zone', 'input_delay_30ms'), 'duration': 1.5,
            't_from': 0.5, 'combined': True}
    py = run_table(dict(plan, core='python'), workers=1, kind='inline', log=lambda m: None)
    co = run_table(dict(plan, core='auto'), workers=1, kind='inline', log=lambda m: None)
    assert len(py) == len(co) > 12
    key = lambda r: (r['variant'], r['perturbation'])              # noqa: E731
    co = {key(r): r for r in co}
    for a in py:
        b = co[key(a)]
        assert a['core'] == 'python'
        assert b['core'] == ('python' if a['variant'] == 'dsac+dob' else 'compiled')
        same_record(a, b, exact=a['controller'] != 'fodsac')
