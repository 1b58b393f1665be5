"""Vehicle-aware parameters, the delay-aware PFC check, drift protection, the papers' options on
the quadrotor controllers, and the `fo-control robustness` table (quick subsets: short runs)."""
import csv
import json
import math

import numpy as np
import pytest

from fo_control_ros.control import make_controller
from fo_control_ros.models.pfc import PFCRejected
from fo_control_ros.models.vehicle import load_vehicle
from fo_control_ros.robustness.cells import build_scenario, evaluate_cell
from fo_control_ros.simulation.runner import run

KEYS = {'controller', 'variant', 'model', 'maneuver', 'perturbation', 'combined', 'rms', 'ratio', 'max_abs_e',
        'saturated', 'diverged', 'gain_slope', 'estimate_slope'}


def test_gain_slope_reads_the_drift_of_the_window_means():
    from fo_control_ros.robustness.cells import ESTIMATES, gain_slope
    t = np.arange(0.0, 60.0, 1e-3)
    # a ramp of 0.01 per second ending at 2: the window means 15 s apart differ by 0.15
    ramp = 2.0 - 0.01 * (60.0 - t)
    last = float(np.mean(ramp[-15000:]))
    assert gain_slope(t, {'K_Ie.roll': ramp}) == pytest.approx(0.15 / 15.0 / last, rel=1e-3)
    # a periodic gain does not drift; a gain near zero is scaled by 5 % of its peak
    wave = 1.0 + 0.3 * np.sin(2 * np.pi * t)
    assert gain_slope(t, {'K_Ie.roll': wave}) < 1e-4
    tiny = 1e-9 * t + np.where(t < 1.0, 0.1, 0.0)
    assert gain_slope(t, {'K_Iu.yaw': tiny}) == pytest.approx(15e-9 / 15.0 / 0.005, rel=1e-2)
    # other diagnostics only with their prefix: the dead-zone estimates apart from the gains
    diag = {'K_Ie.roll': wave, 'dz_br.roll': ramp, 'u.roll': ramp}
    assert gain_slope(t, diag) == gain_slope(t, {'K_Ie.roll': wave})
    assert gain_slope(t, diag, prefix=ESTIMATES) == gain_slope(t, {'K_Ie.roll': ramp})
    assert gain_slope(t, {'K_Ie.roll': np.where(t > 50, np.nan, 1.0)}) == float('inf')


def _spec(controller, pert, model='full', maneuver='thesis', duration=4.0, t_from=1.5, **kw):
    return dict(controller=controller, model=model, maneuver=maneuver, perturbation=pert, duration=duration,
                t_from=t_from, **kw)


def test_controllers_are_built_for_the_vehicle_they_fly():
    iris, cf = load_vehicle('iris'), load_vehicle('crazyflie')
    ratio = np.diag(cf.inertia) / np.diag(iris.inertia)
    for name in ('asc', 'dsac', 'fodsac', 'sac', 'pid'):
        a, b = make_controller(name), make_controller(name, vehicle='crazyflie')
        assert np.allclose(b.physical()['torque_limit'], cf.torque_limit, rtol=1e-6), name
        assert np.allclose(a.physical()['torque_limit'], iris.torque_limit, rtol=1e-6), name
        assert a.params() == b.params(), 'the file values are vehicle-independent'
    p = make_controller('pid', vehicle='crazyflie').physical()
    assert np.allclose(p['rate_p'], np.array(make_controller('pid').physical()['rate_p']) * ratio)
    d = make_controller('asc', vehicle=cf).physical()
    assert np.allclose(d['pfc_D'], np.array(make_controller('asc').physical()['pfc_D']) / ratio)
    assert np.allclose(d['nominal_inertia'], np.diag(cf.inertia))
    assert math.isclose(d['nominal_actuator_lag'], max(cf.tau_up, cf.tau_down))
    # saturation flags use the real limit: a large error saturates at the Crazyflie's limit
    c = make_controller('pid', {'rate_p': [100.0] * 3}, vehicle=cf)
    out = c.step(0.0, np.array([0.5, 0.5, 0.5]), np.zeros(3), np.zeros(6), np.zeros(3))
    assert np.allclose(np.abs(out.u[:2]), cf.torque_limit[:2]) and out.diagnostics['sat.roll'] == 1.0


def test_one_normalised_asc_file_flies_the_crazyflie_within_2x_of_the_iris():
    rms = {}
    for pert in ('nominal', 'crazyflie'):
        r = evaluate_cell(_spec('asc', pert, model='ideal', duration=8.0, t_from=3.0))
        assert not r['diverged']
        rms[pert] = max(r['rms'])
    print(f"asc.yaml thesis references, ideal actuators: Iris RMS {rms['nominal']:.3e}, Crazyflie {rms['crazyflie']:.3e}")
    assert rms['crazyflie'] <= 2.0 * rms['nominal']


def test_pfc_design_takes_the_loop_delay_into_account():
    base = {'output': 'angle', 'pfc': 'first_order', 'pfc_D': [0.02] * 3, 'pfc_s0': [20.0] * 3}
    make_controller('dsac', base)                                 # fine without delay
    with pytest.raises(PFCRejected, match=r'not minimum-phase.*loop delay 0.03 s'):
        make_controller('dsac', dict(base, nominal_loop_delay=0.03))
    # a PFC that dominates the plant where the delay turns the phase passes the same check
    make_controller('dsac', dict(base, nominal_loop_delay=0.03, pfc_D=[0.3] * 3, pfc_s0=[5.0] * 3))


def _flat_step(c, k, e=0.0):
    return c.step(k * 1e-3, np.array([0.0, 0.0, 0.0]), np.zeros(3), np.array([e, 0, 0, 0, 0, 0.0]), np.zeros(3))


def test_leakage_pulls_the_gains_back_to_their_initial_values():
    p = {'k_i0_e': [0.2, 0.2, 0.2], 'sigma_e': [1.0] * 3, 'leak_to': 'initial', 'gamma_i_e': [100.0] * 3}
    c = make_controller('dsac', p)
    for k in range(300):                       # excite: the gain grows from 0.2
        _flat_step(c, k, 0.05)
    grown = c.gains()['e'][0]
    assert grown > 0.25
    for k in range(300, 2300):                 # no error: K_I relaxes toward K_I(0) = 0.2 at rate sigma
        _flat_step(c, k, 0.0)
    after = c.gains()['e'][0]
    expected = 0.2 + (grown - 0.2) * math.exp(-1.0 * 2.0)
    assert abs(after - expected) < 0.02 * (grown - 0.2)
    z = make_controller('dsac', dict(p, leak_to='zero'))        # thesis eq. 1.57: toward 0
    for k in range(2000):
        _flat_step(z, k, 0.0)
    assert abs(z.gains()['e'][0] - 0.2 * math.exp(-2.0)) < 1e-3


def test_dead_band_stops_adaptation_inside_the_band():
    c = make_controller('dsac', {'dead_band': [0.01] * 3}, defaults='code')
    for k in range(200):
        _flat_step(c, k, 0.005)               # |e| (y = a + a_dot: e = y_m) below the band
    assert c.gains()['e'][0] == 0.0
    for k in range(200, 400):
        _flat_step(c, k, 0.02)
    assert c.gains()['e'][0] > 0.0


def test_disturbance_observer_estimates_a_constant_torque():
    """A constant 0.3 N m roll disturbance: J d_hat of the integer and fractional DOBs approaches it."""
    from fo_control_ros.simulation.scenario import scenario_from_dict
    sc = scenario_from_dict({'name': 'dist', 'duration': 3.0, 'vehicle': 'iris',
                             'plant': {'actuator': 'ideal', 'disturbances': [{'type': 'constant', 'torque': [0.3, 0, 0]}]}})
    for kind, tol in (('integer', 0.02), ('fractional', 0.06)):
        r = run(sc, make_controller('pid', {'dob': kind}, vehicle=sc.vehicle))
        est = r.diagnostics['dob.roll'][-500:].mean()
        print(f'DOB {kind}: J d_hat roll {est:.4f} N m (true disturbance 0.3 N m)')
        assert abs(est - 0.3) < tol, kind


def test_adaptive_deadzone_inverse_learns_the_break_points():
    dz = {'m_r': 1.05, 'm_l': 1.05, 'b_r': 0.01, 'b_l': -0.02}
    from fo_control_ros.simulation.scenario import scenario_from_dict
    sc = scenario_from_dict({'name': 'dz', 'duration': 8.0, 'vehicle': 'iris',
                             'setpoint': {'roll': {'type': 'sine', 'amplitude': 0.3, 'omega': 3.0}},
                             'plant': {'actuator': 'ideal', 'dead_zone': dz}})
    plain = run(sc, make_controller('pid'))
    adz = run(sc, make_controller('pid', {'deadzone_adaptive': True, 'deadzone_gain': [20.0] * 3}))
    br, bl = adz.diagnostics['dz_br.roll'][-1], adz.diagnostics['dz_bl.roll'][-1]
    e0 = np.sqrt(np.mean(plain.error[4000:, 0] ** 2))
    e1 = np.sqrt(np.mean(adz.error[4000:, 0] ** 2))
    print(f'adaptive dead-zone inverse: b_r {br:.4f} (true 0.01), b_l {bl:.4f} (true -0.02), roll RMS {e1:.3e} vs {e0:.3e}')
    assert br > 0.003 and bl < -0.006
    assert e1 < 0.7 * e0


def test_prescribed_performance_keeps_more_of_the_error_inside_the_envelope():
    from fo_control_ros.robust.ppf import PerformanceFunction
    p = {'ppf': True, 'ppf_width': [0.1] * 3, 'ppf_T': 2.0, 'ppf_k_a': 0.5}
    sc = build_scenario(_spec('dsac', 'nominal', maneuver='hard', duration=5.0))
    pf = PerformanceFunction(T=2.0, k_a=0.5, m=3.2, kappa_low=0.1, kappa_high=0.1)
    frac = {}
    for name, params in (('plain', {}), ('ppf', p)):
        r = run(sc, make_controller('dsac', params, vehicle=sc.vehicle))
        env = 0.1 * pf.value(r.t)
        frac[name] = float((np.abs(r.error) < env[:, None]).mean())
        assert np.all(np.isfinite(r.error))
    print(f'fraction of samples inside the envelope: {frac}')
    assert frac['ppf'] > frac['plain']


def test_cell_is_a_pure_function_with_the_table_keys():
    s = _spec('dsac', 'input_delay_10ms', options=['dob'], duration=2.0, t_from=1.0)
    a, b = evaluate_cell(s), evaluate_cell(dict(s))
    assert KEYS <= set(a) and a['variant'] == 'dsac+dob' and not a['combined']
    a.pop('wall'), b.pop('wall')
    assert a == b
    json.dumps(a)
    # without the nominal peak torque the dead-zone cell flies its nominal run first
    nom = evaluate_cell(_spec('pid', 'nominal', duration=1.0, t_from=0.5))
    dz = evaluate_cell(_spec('pid', 'dead_zone', duration=1.0, t_from=0.5))
    given = evaluate_cell(_spec('pid', 'dead_zone', duration=1.0, t_from=0.5,
                                peak_u=nom['peak_u']))
    assert dz['rms'] == given['rms'] and dz['rms'] != nom['rms']
    with pytest.raises(ValueError, match="perturbation 'nope' unknown"):
        evaluate_cell(_spec('pid', 'nope'))


def test_robustness_quick_command_writes_the_table(tmp_path):
    from fo_control_ros.cli import main
    assert main(['robustness', '--quick', '--workers', '2', '--output', str(tmp_path)]) == 0
    recs = json.loads((tmp_path / 'robustness.json').read_text())
    assert recs and all(KEYS <= set(r) for r in recs)
    nom = {(r['variant'], r['model'], r['maneuver']): r['rms'] for r in recs if r['perturbation'] == 'nominal'}
    for r in recs:
        base = nom[(r['variant'], r['model'], r['maneuver'])]
        assert math.isclose(r['ratio'], max(a / b for a, b in zip(r['rms'], base)), rel_tol=1e-9)
        assert 0.0 <= r['saturated'] <= 1.0 and len(r['rms']) == 3
    assert any(r['combined'] for r in recs) and {r['variant'] for r in recs} == {'dsac', 'pid'}
    with open(tmp_path / 'robustness.csv') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(recs) and float(rows[0]['ratio']) == pytest.approx(recs[0]['ratio'], rel=1e-5)
    assert (tmp_path / 'robustness.png').read_bytes()[:4] == b'\x89PNG'
    # the goals file answers from these records: recomputed here cell by cell
    goals = json.loads((tmp_path / 'robustness_goals.json').read_text())
    assert set(goals) == {'dsac'}
    pid = {(r['model'], r['maneuver'], r['perturbation']): r for r in recs if r['variant'] == 'pid'}
    dsac = [r for r in recs if r['variant'] == 'dsac']
    worse = {r['perturbation'] for r in dsac if r['perturbation'] != 'nominal'
             and pid[(r['model'], r['maneuver'], r['perturbation'])]['ratio'] > 2
             and r['ratio'] >= pid[(r['model'], r['maneuver'], r['perturbation'])]['ratio']}
    assert {c['perturbation'] for c in goals['dsac']['beats_baseline']} == worse
    larger = {r['perturbation'] for r in dsac if r['perturbation'] != 'nominal'
              and pid[(r['model'], r['maneuver'], r['perturbation'])]['ratio'] > 2
              and max(r['rms']) >= max(pid[(r['model'], r['maneuver'], r['perturbation'])]['rms'])}
    assert {c['perturbation'] for c in goals['dsac']['more_accurate']} == larger
    over = {r['perturbation'] for r in dsac if r['ratio'] > (3 if r['combined'] else 2)
            or r['diverged'] or r['saturated'] > 0.05}
    assert {c['perturbation'] for c in goals['dsac']['bounded']} == over
    moving = {r['perturbation'] for r in dsac if r['gain_slope'] >= 1e-3}
    assert {c['perturbation'] for c in goals['dsac']['settled']} == moving


def test_goals_name_the_cells_that_fail():
    from fo_control_ros.robustness.goals import check_goals, goal_lines

    def rec(v, pert, ratio, combined=False, sat=0.0, div=False, rms=1.0):
        return dict(variant=v, model='full', maneuver='hard', perturbation=pert, combined=combined,
                    ratio=ratio, saturated=sat, diverged=div, rms=[0.5 * rms, rms, 0.1 * rms],
                    gain_slope=0.0)
    recs = [rec('pid', 'nominal', 1.0), rec('dsac', 'nominal', 1.0),
            rec('pid', 'dead_zone', 2.6), rec('dsac', 'dead_zone', 7.7),       # fails both
            rec('pid', 'input_delay_30ms', 1.3), rec('dsac', 'input_delay_30ms', 1.9, sat=0.3),
            rec('pid', 'ref_freq_x3', 8.3), rec('dsac', 'ref_freq_x3', 2.4),   # beats pid, > 2x
            rec('pid', 'push', 3.0, rms=2.0), rec('dsac', 'push', 1.2, rms=3.0),   # ratio met,
            rec('pid', 'a&b', 4.0, True), rec('dsac', 'a&b', 2.9, True)]       # RMS not; combined
    g = check_goals(recs)['dsac']
    # the absolute comparison: equal RMS is not smaller, and the push's 3.0 is above the PID's 2.0
    assert [(c['perturbation'], c['rms'], c['baseline_rms']) for c in g['more_accurate']] == \
        [('dead_zone', 1.0, 1.0), ('ref_freq_x3', 1.0, 1.0), ('push', 3.0, 2.0), ('a&b', 1.0, 1.0)]
    assert [c['perturbation'] for c in g['bounded']] == ['dead_zone', 'input_delay_30ms',
                                                         'ref_freq_x3']
    assert [(c['perturbation'], c['baseline_ratio']) for c in g['beats_baseline']] == \
        [('dead_zone', 2.6)]
    recs[3]['ratio'], recs[5]['saturated'], recs[7]['ratio'] = 2.5, 0.0, 2.0
    g = check_goals(recs)['dsac']
    assert g['beats_baseline'] == [] and [c['perturbation'] for c in g['bounded']] == ['dead_zone']
    for r, x in zip(recs[3::2], (0.9, 0.5, 0.5, 1.5, 0.7)):
        r['rms'] = [0.1, x, 0.2]                       # the variant's max-axis RMS below the PID's
    (line,) = goal_lines(check_goals(recs))
    assert '1 cell(s) fail, worst full/hard/dead_zone x2.5' in line and line.endswith('met')
    assert line.count('met') == 3


def test_goals_settled_names_the_cells_whose_gains_still_move():
    from fo_control_ros.robustness.goals import check_goals, goal_lines

    def rec(v, pert, slope, duration=60.0):
        return dict(variant=v, model='ideal', maneuver='thesis', perturbation=pert,
                    combined=False, ratio=1.0, saturated=0.0, diverged=False, rms=[1.0] * 3,
                    gain_slope=slope, duration=duration)
    # the limit is strict (1e-3 itself fails) and counts the nominal cell too
    recs = [rec('asc', 'nominal', 1e-3), rec('asc', 'push', 9.9e-4), rec('asc', 'gyro', 0.2),
            rec('dsac', 'nominal', 0.0), rec('dsac', 'push', 5e-4)]
    g = check_goals(recs)
    assert [(c['perturbation'], c['gain_slope']) for c in g['asc']['settled']] == \
        [('nominal', 1e-3), ('gyro', 0.2)]
    assert g['dsac']['settled'] == []
    # without the PID the comparisons with it are not asked, and the lines say so
    assert g['asc']['beats_baseline'] is None and g['asc']['more_accurate'] is None
    asc, dsac = goal_lines(g)
    assert 'gains settled (slope < 0.001/s): 2 cell(s) fail, worst ideal/thesis/gyro 0.2/s' in asc
    assert dsac.endswith('gains settled (slope < 0.001/s): met')
    assert asc.count('no pid in the table') == 2
    # a shorter table says its runs are shorter than the goal asks
    (line,) = goal_lines(check_goals([rec('asc', 'nominal', 0.01, duration=20.0)]))
    assert line.endswith('1 cell(s) fail, worst ideal/thesis/nominal 0.01/s '
                         '(runs of 20 s; the goal is for 60 s)')


def test_robustness_command_runs_a_subset_and_refuses_unknown_names(tmp_path, capsys):
    from fo_control_ros.cli import main
    args = ['robustness', '--quick', '--workers', '1', '--duration', '2', '--variants', 'pid', '--models', 'ideal',
            '--perturbations', 'dead_zone', '--no-combined', '--output', str(tmp_path)]
    assert main(args) == 0
    recs = json.loads((tmp_path / 'robustness.json').read_text())
    assert {(r['model'], r['maneuver'], r['perturbation']) for r in recs} == {('ideal', 'hard', 'nominal'),
                                                                               ('ideal', 'hard', 'dead_zone')}
    # --core python: every cell on the Python loop, the same records (the default flew them compiled)
    assert main(args[:-1] + [str(tmp_path / 'py'), '--core', 'python']) == 0
    py = json.loads((tmp_path / 'py' / 'robustness.json').read_text())
    assert [r['core'] for r in recs] == ['compiled'] * 2 and [r['core'] for r in py] == ['python'] * 2
    assert [r['rms'] for r in py] == [r['rms'] for r in recs]
    for flag, bad in (('--perturbations', 'dead_zone,wind'), ('--models', 'exact'), ('--maneuvers', 'loop')):
        assert main(['robustness', '--quick', flag, bad, '--output', str(tmp_path)]) != 0
        assert f'{flag} {bad!r} refused' in capsys.readouterr().err


def test_a_variant_can_name_another_parameter_file_of_its_controller(tmp_path):
    from fo_control_ros.control import load_params
    from fo_control_ros.paths import share_path
    from fo_control_ros.robustness.cells import parse_variant
    v = parse_variant('asc@asc_actuators+dob')
    assert v == {'controller': 'asc', 'params_file': 'asc_actuators', 'options': ['dob']}
    s = _spec('asc', 'nominal', duration=1.0, t_from=0.5, params_file='asc_actuators')
    rec = evaluate_cell(s)
    assert rec['variant'] == 'asc@asc_actuators'
    # the same flight as the file's parameters given as overrides
    same = evaluate_cell(_spec('asc', 'nominal', duration=1.0, t_from=0.5,
                               params=load_params('asc', share_path('config', 'asc_actuators.yaml'))))
    assert rec['rms'] == same['rms'] and rec['rms'] != evaluate_cell(_spec('asc', 'nominal', duration=1.0,
                                                                           t_from=0.5))['rms']
    for bad, msg in (('dsacx', "controller 'dsacx' unknown"), ('asc+fast', "option 'fast' unknown"),
                     ('asc@nofile', "parameter file 'nofile' not found"),
                     (str(tmp_path / 'x.yaml'), "controller '.*x.yaml' unknown")):
        with pytest.raises(ValueError, match=msg):
            parse_variant(bad)
    with pytest.raises(ValueError, match="parameter file '.*x.yaml' not found"):
        parse_variant(f"asc@{tmp_path / 'x.yaml'}")


def test_the_table_flies_the_delay_and_lag_corner_on_the_full_model():
    # three singles: the worst pairs are (worst, 2nd) and (worst, 3rd); whichever is worst, the
    # corner (30 ms with twice the motor lag) is flown on the full model, once; on the ideal model
    # (no motor lag) only if it is a worst pair
    from fo_control_ros.robustness.cells import ENVELOPE_CORNER
    from fo_control_ros.robustness.table import run_table
    plan = {'variants': [{'controller': 'pid'}], 'models': ('full', 'ideal'),
            'maneuvers': ('hard',),
            'perturbations': ('input_delay_30ms', 'motor_lag_x2', 'inertia_x2'),
            'duration': 3.0, 't_from': 1.0, 'combined': True}
    recs = run_table(plan, workers=1, log=lambda m: None)
    corner = set(ENVELOPE_CORNER.split('&'))
    hits = [r for r in recs if set(r['perturbation'].split('&')) == corner and r['model'] == 'full']
    assert len(hits) == 1 and hits[0]['combined']
    assert hits[0]['ratio'] is not None and math.isfinite(hits[0]['ratio'])
    assert sum(r['combined'] for r in recs if r['model'] == 'full') in (2, 3)


def test_the_command_and_the_campaign_file_are_one_engine(tmp_path):
    # fo-control robustness runs sim/campaigns/robustness.yaml (narrowed) through the campaign
    # engine: the same campaign written to a file and run as a campaign gives the same cells and
    # the same numbers, the dead zone resolved against the nominal row, the combined stage chosen
    # from the rows
    import yaml

    from fo_control_ros.campaign.engine import run_campaign
    from fo_control_ros.campaign.spec import load_campaign
    from fo_control_ros.campaign.store import ResultStore
    from fo_control_ros.cli import main
    from fo_control_ros.robustness.table import load_table_campaign, table_campaign
    narrow = dict(variants=[{'controller': 'pid'}], models=('full',), maneuvers=('hard',),
                  perturbations=('inertia_x2', 'dead_zone', 'input_delay_30ms', 'motor_lag_x2'),
                  duration=2.0)
    data = table_campaign(load_table_campaign(), **narrow)
    path = tmp_path / 'table.yaml'
    path.write_text(yaml.safe_dump(data))
    campaign = load_campaign(str(path))
    counts = run_campaign(campaign, str(tmp_path / 'c'), progress=False, log=lambda m: None,
                          executor='inline')
    assert counts['errors'] == 0
    rows = {(r['perturbation']): r for r in ResultStore(str(tmp_path / 'c'),
                                                        campaign.metric_names).read().to_pylist()}
    combos = [p for p in rows if '&' in p]
    assert len(rows) == 5 + len(combos) and 2 <= len(combos) <= 3
    assert 'input_delay_30ms&motor_lag_x2' in combos          # the corner on the full model
    dz = json.loads(rows['dead_zone']['spec'])
    assert dz['peak_u'] == [rows['nominal'][f'peak_u_{a}'] for a in ('roll', 'pitch', 'yaw')]
    out = tmp_path / 'table'
    assert main(['robustness', '--variants', 'pid', '--models', 'full', '--maneuvers', 'hard',
                 '--perturbations', 'inertia_x2,dead_zone,input_delay_30ms,motor_lag_x2',
                 '--duration', '2', '--executor', 'inline', '--output', str(out)]) == 0
    recs = json.loads((out / 'robustness.json').read_text())
    assert {r['perturbation'] for r in recs} == set(rows)
    for r in recs:
        row = rows[r['perturbation']]
        assert r['rms'] == [row[f'rms_{a}'] for a in ('roll', 'pitch', 'yaw')]
        assert r['saturated'] == row['sat_frac'] and r['gain_slope'] == row['gain_slope']
    # the command's own campaign directory: a second run flies nothing again
    again = run_campaign(load_campaign(str(path)), str(out / 'campaign'), progress=False,
                         log=lambda m: None, executor='inline')
    assert again['run'] == 0 and again['skipped'] == 5


def test_the_doc_section_is_generated_by_the_command_with_its_records(tmp_path):
    # --doc rewrites the generated section with the records flown and the command that flew them,
    # and writes the records beside the doc; the section is exactly markdown() of those records,
    # and re-rendering from the records file alone writes the same section
    from fo_control_ros.cli import main
    from fo_control_ros.robustness.table import BEGIN, END, doc_section, markdown
    doc = tmp_path / 'table.md'
    doc.write_text(f'# Table\n\n{BEGIN}\nold\n{END}\n\nafter\n')
    args = ['robustness', '--variants', 'pid', '--models', 'ideal', '--maneuvers', 'hard',
            '--perturbations', 'inertia_x2', '--duration', '1', '--no-combined',
            '--executor', 'inline', '--output', str(tmp_path / 'out'), '--doc', str(doc)]
    assert main(args) == 0
    data = json.loads((tmp_path / 'table.json').read_text())
    assert data['command'] == ('fo-control robustness --variants pid --perturbations inertia_x2 '
                               '--models ideal --maneuvers hard --duration 1 --no-combined')
    assert [r['perturbation'] for r in data['records']] == ['inertia_x2', 'nominal']
    assert all('wall' not in r for r in data['records'])
    section = doc_section(str(doc))
    assert section == markdown(data['records'], data['command'])
    assert section.startswith(f'Generated by `{data["command"]} --doc docs/robustness.md`')
    assert doc.read_text().startswith('# Table\n') and doc.read_text().endswith('after\n')
    doc.write_text(f'{BEGIN}\n{END}\n')
    assert main(['robustness', '--from-json', str(tmp_path / 'table.json'), '--output',
                 str(tmp_path / 'out2'), '--doc', str(doc)]) == 0
    assert doc_section(str(doc)) == section
