"""The compiled closed-loop core (simulation/compiled.py) flies the trajectory of the Python path.

Both paths fly every shipped controller file (config/*.yaml with a controller section, read at run
time: a new or retuned file is covered without a change here), the shipped scenarios and the
robustness table's perturbations; the result must be the same to the bit where the operations
are the same (every covered law but FO-DSAC and SAC, the stages gyro_bias, ppf and the integer
DOB), and within 1e-9 rad where numpy computes otherwise: FO-DSAC's SOE memory, SAC's gain matrix
product and the fractional / variable DOB's memory summed in another order, the dead-zone
inverse's np.tanh (numpy's vectorised tanh). Every stage is flown on scenarios with and without a
dead zone and a disturbance (test_stage). An uncovered configuration is flown by the Python path
after a CompiledFallback warning that names it.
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


def bit_equal(controller):
    """Whether both cores do the same operations in the same order on this controller (else
    within 1e-9, see the module docstring)."""
    if controller.NAME in ('fodsac', 'sac') or 'deadzone_inverse' in controller.stages:
        return False
    return 'dob' not in controller.stages or controller.q['dob_kind'] == 'integer'


def assert_same(a, b, controller):
    """Bit equality, or 1e-9 (rad, rad/s, N m; gains relative) where numpy sums in another
    order or has its own tanh (bit_equal)."""
    exact = bit_equal(controller)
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
    assert why is None, why                     # every shipped file takes the compiled core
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


ROBUST = share_path('config', 'asc_robust.yaml')
ADAPTIVE = {'stages': ['deadzone_inverse'], 'deadzone_adaptive': True}
STAGE_CASES = {
    'asc_robust': {'controller': 'asc', 'params_file': ROBUST},
    'asc_robust_min_break': {'controller': 'asc', 'params_file': ROBUST,
                             'params': {'deadzone_min_break': 0.02}},
    'dob_integer': {'controller': 'dsac', 'params': {'stages': ['dob']}},
    'dob_fractional': {'controller': 'pid', 'params': {'stages': ['dob'],
                                                       'dob_kind': 'fractional'}},
    'dob_variable': {'controller': 'asc', 'params': {'stages': ['dob'], 'dob_kind': 'variable',
                                                     'dob_share': 0.7}},
    'ppf': {'controller': 'pid', 'params': {'stages': ['gyro_bias', 'ppf'], 'ppf_T': 1.0,
                                            'ppf_width': [0.3, 0.3, 0.2]}},
    'deadzone_fixed': {'controller': 'dsac', 'params': {
        'stages': ['deadzone_inverse'], 'deadzone_b_r': [0.04, 0.03, 0.01],
        'deadzone_b_l': [0.03, 0.03, 0.01], 'deadzone_smoothing': 0.005}},
    'deadzone_adaptive': {'controller': 'dsac', 'params': ADAPTIVE},
    'deadzone_adaptive_min_break': {'controller': 'pid', 'params': dict(
        ADAPTIVE, deadzone_min_break=0.01, deadzone_rate_weight=0.1)},
    'deadzone_error_band': {'controller': 'asc', 'params': dict(
        ADAPTIVE, deadzone_gain=[10.0] * 3, deadzone_error_limit=0.004,
        deadzone_error_deadband=0.002, deadzone_filter=4.5)},
    'dither': {'controller': 'dsac', 'params': dict(ADAPTIVE, stages=['deadzone_inverse',
                                                                      'dither'])},
    'dither_min_break': {'controller': 'asc', 'params': dict(
        ADAPTIVE, stages=['deadzone_inverse', 'dither'], deadzone_min_break=0.01,
        deadzone_filter=4.5, deadzone_dither=0.8)},
    'every_stage': {'controller': 'fodsac', 'params': dict(
        ADAPTIVE, stages=['gyro_bias', 'ppf', 'dob', 'deadzone_inverse', 'dither'],
        dob_kind='fractional', deadzone_min_break=0.005)},
    'sac_stages': {'controller': 'sac', 'params': {'stages': ['ppf', 'dob',
                                                              'deadzone_inverse']}},
    # the shipped ASC's law (pfc_reference, the offset K_b sent unmapped) through the map
    'body_torques': {'controller': 'asc', 'params_file': share_path('config', 'asc.yaml'),
                     'params': {'stages': ['body_torques']}},
    'body_torques_stages': {'controller': 'dsac', 'params': dict(
        ADAPTIVE, stages=['gyro_bias', 'dob', 'body_torques', 'deadzone_inverse', 'dither'],
        gamma_i_b=[5.0, 5.0, 5.0])},
    'body_rates': {'controller': 'dsac', 'params_file': share_path('config',
                                                                   'body_rate_dsac.yaml'),
                   'params': {'stages': ['body_rates']}},
}


@pytest.mark.parametrize('perturbation', ['nominal', 'dead_zone', 'disturbance_5'])
@pytest.mark.parametrize('case', list(STAGE_CASES))
def test_stage(case, perturbation):
    """Each stage (and asc_robust, the shipped file with stages beyond gyro_bias) on the full
    model with and without a dead zone / a disturbance: the same trajectories and diagnostics,
    the stages' own included."""
    sc = cell_scenario('hard', perturbation, duration=3.0, model='full',
                       peak_u=[0.6, 0.4, 0.15])
    ctrl = build_controller(STAGE_CASES[case], sc)
    assert compiled.uncovered(sc, ctrl) is None
    a, b = both(sc, ctrl)
    assert_same(a, b, ctrl)
    own = [k for k in a.diagnostics if k.split('.')[0] in (
        'ppf_e', 'dob', 'dz_inv', 'dz_v', 'dz_br', 'dz_bl', 'dz_dither', 'tau_body', 'omega_sp')]
    assert len(own) >= 3 * (len(ctrl.stages) - ('gyro_bias' in ctrl.stages))


def test_a_retuned_stage_value_is_flown_by_both():
    """The stages' runtime values (dob_share, deadzone_min_break, deadzone_rate_weight and the
    update error's limit and deadband) reach the compiled core after set_param."""
    sc = cell_scenario('hard', 'dead_zone', duration=1.5, model='full', peak_u=[0.6, 0.4, 0.15])
    ctrl = build_controller({'controller': 'dsac', 'params': dict(
        ADAPTIVE, stages=['dob', 'deadzone_inverse', 'dither'])}, sc)
    a0 = run(sc, ctrl, core='compiled')
    for name, value in (('dob_share', 0.5), ('deadzone_min_break', 0.01),
                        ('deadzone_rate_weight', 0.05), ('deadzone_error_limit', 0.01),
                        ('deadzone_error_deadband', 0.001)):
        ctrl.set_param(name, value)
    a, b = both(sc, ctrl)
    assert_same(a, b, ctrl)
    assert not np.array_equal(a0.angles, b.angles)


def test_uncovered_configuration_falls_back_with_its_reason():
    sc = load_scenario('thesis_tracking').with_duration(0.2)
    frac = load_scenario('fractional_plant').with_duration(0.05)
    pid = build_controller({'controller': 'pid'}, frac)
    with pytest.warns(compiled.CompiledFallback, match='fractional-order plant'):
        r = run(frac, pid, core='compiled')
    ref = run(frac, pid)
    assert r.meta['core'] == 'python'
    np.testing.assert_array_equal(r.angles, ref.angles)
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        assert run(frac, pid, core='auto').meta['core'] == 'python'     # auto: no warning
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
    """run_table through the campaign engine with core 'auto' (compiled, the variant with a
    disturbance observer included) gives the records of core 'python', the combined stage
    included (chosen from the same ratios)."""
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
        assert b['core'] == 'compiled'
        same_record(a, b, exact=a['controller'] != 'fodsac')
