"""Closed-loop cases on the offline runner (plant + reference + controller).

Scenarios (sim/scenarios): thesis_tracking = thesis section 1.6 references, ideal actuators, 20 s at
1 kHz; robustness = the same with the inertia doubled and an actuator dead zone of 10 % of the
torque limit. RMS angle error e = y_m - a over t >= 5 s (simulation.metrics).
"""
import numpy as np
import pytest

from fo_control_ros.control import make_controller
from fo_control_ros.simulation.metrics import compute_metrics, format_table
from fo_control_ros.simulation.runner import run
from fo_control_ros.simulation.scenario import load_scenario

GAIN_PREFIXES = ('K_e.', 'K_x.', 'K_xd.', 'K_u.', 'K_s.', 'K_Ie.', 'K_Ix.', 'K_Ixd.', 'K_Iu.', 'K_Is.')


@pytest.fixture(scope='module')
def thesis():
    return load_scenario('thesis_tracking')


@pytest.fixture(scope='module')
def dsac_run(thesis):
    return run(thesis, make_controller('dsac'))


def rms(result):
    return compute_metrics(result, t_from=5.0)['rms']


def gain_histories(result):
    return {k: v for k, v in result.diagnostics.items() if k.startswith(GAIN_PREFIXES)}


def _bounded_and_settled(run_, proj_axes):
    gains = gain_histories(run_)
    assert len(gains) == 24
    for k, v in gains.items():
        assert np.all(np.isfinite(v)), k
        assert np.max(np.abs(v)) < 5.0, (k, np.max(np.abs(v)))
    # settled: the integral gains move by less than 10 % of their size over the last 5 s
    for a in ('roll', 'pitch', 'yaw'):
        if a not in proj_axes:
            assert np.all(run_.diagnostics[f'proj.{a}'] == 0.0), a
        k = run_.diagnostics[f'K_Ie.{a}']
        assert abs(k[-1] - k[-5000]) < 0.1 * np.max(np.abs(k))
    assert np.all(run_.diagnostics['faults'] == 0.0)


def _error_gain_held_at_its_bound(run_, bound=0.6):
    # dsac.yaml starts K_Ie at its bound: the error gain of y = a + a_dot is the rate loop's gain,
    # held where a 30 ms delay stays stable (docs/controllers.md); K_Ix, K_Iu, K_b adapt
    for a in ('roll', 'pitch', 'yaw'):
        k = run_.diagnostics[f'K_Ie.{a}']
        assert np.max(np.abs(k - bound)) < 1e-9, a


def test_shipped_dsac_tracks_within_1e4_rad_with_bounded_gains(dsac_run):
    """The shipped file (model-matching start of K_Ix, K_Iu, the torque offset K_b with its
    proportional part; docs/controllers.md): RMS 2.8e-6 / 1.5e-6 / 3.9e-5 rad, the error gain K_Ie
    held at its bound 0.6 (its start) by the projection, the other gains settled."""
    e = rms(dsac_run)
    print('shipped DSAC RMS after 5 s (rad):', e)
    assert np.all(e <= 1e-4), e
    _bounded_and_settled(dsac_run, proj_axes=('roll', 'pitch', 'yaw'))
    _error_gain_held_at_its_bound(dsac_run)


def test_thesis_adaptation_tracks_within_5e5_rad(thesis, dsac_run):
    """The thesis' Gamma_Ix = 100 on the same file: 2.8e-6 / 1.4e-6 / 1.2e-5 rad, more accurate
    on its worst axis (yaw, 3.9e-5 with the file's 10), but it limit-cycles once lag or delay
    enter (docs/robustness.md section 7e)."""
    r = run(thesis, make_controller('dsac', {'gamma_i_x': [100.0] * 6}))
    e = rms(r)
    print('DSAC with the thesis Gamma_Ix RMS after 5 s (rad):', e)
    assert np.all(e <= 5e-5), e
    assert max(e) < max(rms(dsac_run)), (e, rms(dsac_run))   # the price of the slower adaptation
    _bounded_and_settled(r, proj_axes=('roll', 'pitch', 'yaw'))
    _error_gain_held_at_its_bound(r)


def test_asc_with_pfc_on_the_angle_tracks_within_1e5_rad(thesis):
    """The shipped file (y = angle, first-order PFC with the PFC reference offset): RMS 9.0e-7 /
    6.9e-7 / 9.7e-7 rad; the error gains stay within 0.2 % of their start 50 (the update is
    quadratic in errors of 1e-6 rad here; they rise by 60-90 % on the hard maneuver,
    docs/controllers.md), K_x and K_u are off."""
    c = make_controller('asc')
    p = c.params()
    assert p['output'] == 'angle' and p['pfc'] == 'first_order' and p['pfc_reference'] is True
    r = run(thesis, c)
    e = rms(r)
    print('ASC (y = angle + first-order PFC) RMS after 5 s (rad):', e)
    assert np.all(e <= 1e-5), e
    # y_f less the reference PFC's y_f*: what the applied torque differs from the nominal one by
    assert np.max(np.abs(r.diagnostics['y_f.yaw'])) > 1e-7, 'the PFC must be in the loop'
    for k, v in gain_histories(r).items():
        assert np.all(np.isfinite(v)), k
        start = 50.0 if k.startswith(('K_e.', 'K_s.', 'K_Ie.', 'K_Is.')) else 0.0
        assert np.max(np.abs(v - start)) < (0.1 if start else 1e-3), (k, np.max(np.abs(v - start)))


@pytest.mark.parametrize('method,duration', [('soe', 20.0), ('exact', 5.0)])
def test_fodsac_alpha_1_equals_dsac(thesis, dsac_run, method, duration):
    sc = thesis if duration == thesis.duration else thesis.with_duration(duration)
    ref = dsac_run
    fo = run(sc, make_controller('fodsac', {'alpha': 1.0, 'fo_method': method}))
    n = len(fo.t)
    assert np.max(np.abs(fo.true_angles - ref.true_angles[:n])) <= 1e-9
    assert np.max(np.abs(fo.u - ref.u[:n])) <= 1e-9
    for k, v in gain_histories(ref).items():
        assert np.max(np.abs(fo.diagnostics[k] - v[:n])) <= 1e-9, k


def test_fodsac_alpha_0_8_tracks_within_1e4_rad(thesis):
    """The shipped file (order 0.8): RMS 5.2e-6 / 2.9e-6 / 5.7e-5 rad."""
    r = run(thesis, make_controller('fodsac', {'alpha': 0.8}))
    e = rms(r)
    print('FO-DSAC alpha = 0.8 (SOE) RMS after 5 s (rad):', e)
    assert np.all(e <= 1e-4), e
    for k, v in gain_histories(r).items():
        assert np.all(np.isfinite(v)) and np.max(np.abs(v)) < 5.0, k


def test_fodsac_soe_history_agrees_with_the_exact_memory(thesis):
    sc = thesis.with_duration(3.0)
    soe = run(sc, make_controller('fodsac', {'alpha': 0.8, 'fo_method': 'soe'}))
    exact = run(sc, make_controller('fodsac', {'alpha': 0.8, 'fo_method': 'exact'}))
    assert np.max(np.abs(soe.true_angles - exact.true_angles)) < 1e-8
    assert np.max(np.abs(soe.diagnostics['K_Ie.yaw'] - exact.diagnostics['K_Ie.yaw'])) < 1e-8
    # and the fractional order really changes the law: 5.8e-6 rad apart from DSAC's flight in 3 s
    # (K_Ix, K_Iu at order 0.8; K_Ie held at its bound and K_b at order 1 in both), 500x the
    # agreement of the two memories
    dsac = run(sc, make_controller('dsac'))
    assert np.max(np.abs(soe.true_angles - dsac.true_angles)) > 2e-6


def test_pid_tracks_the_nominal_case(thesis):
    r = run(thesis, make_controller('pid'))
    e = rms(r)
    print('PID RMS after 5 s (rad):', e)
    assert np.all(e <= 1e-3), e           # stated bound for the fixed PID on the nominal vehicle
    assert np.all(r.diagnostics['sat.roll'] == 0.0)


def test_adaptive_beats_fixed_pid_with_doubled_inertia_and_dead_zone():
    sc = load_scenario('robustness')
    results = {n: run(sc, make_controller(n)) for n in ('asc', 'dsac', 'fodsac', 'sac', 'pid')}
    metrics = {n: compute_metrics(r, t_from=5.0) for n, r in results.items()}
    print('\nrobustness (inertia x2, dead zone 10 % of the torque limit):\n' + format_table(metrics))
    total = {n: float(np.sqrt(np.mean(m['rms'] ** 2))) for n, m in metrics.items()}
    best = min((n for n in total if n != 'pid'), key=total.get)
    print('RMS over the three axes:', {n: f'{v:.3e}' for n, v in total.items()}, 'best adaptive:', best)
    assert total[best] < total['pid']
    assert np.all(metrics[best]['rms'] < metrics['pid']['rms']), 'on every axis'
    for n, m in metrics.items():
        # the shipped DSAC file bounds |K_Ie| at 1.0 for the loop-delay margin (config/dsac.yaml):
        # against a dead zone of 10 % of the torque limit without a compensator that costs it 0.17
        # rad RMS on roll (FO-DSAC 0.089, ASC 0.070, SAC 0.033, PID 0.062)
        assert m['finite'] and np.all(m['rms'] < 0.2), n


def test_deadzone_inverse_precompensator_recovers_tracking_on_the_robustness_case():
    sc = load_scenario('robustness')
    limit = sc.build_plant().torque_limit
    dz = {'deadzone_inverse': True, 'deadzone_b_r': (0.1 * limit).tolist(), 'deadzone_b_l': (0.1 * limit).tolist(),
          'deadzone_smoothing': 0.005}
    plain = rms(run(sc, make_controller('dsac')))
    comp = run(sc, make_controller('dsac', dz))
    e = rms(comp)
    print('robustness DSAC RMS without / with the dead-zone inverse (rad):', plain, e)
    # measured 0.17 / 0.12 / 1.7e-2 without, 1.5e-3 / 1.6e-3 / 7.1e-4 with
    assert np.all(e <= 3e-3) and np.all(e < 0.2 * plain) and np.max(e) < 0.05 * np.max(plain)
    assert np.max(np.abs(comp.diagnostics['dz_inv.roll'])) > 0.1 * limit[0]     # the inverse is acting


# Offline, 3 s of the thesis case, RMS after 1 s (rad): asc 3.5e-6 / 3.5e-6 / 3.3e-5, dsac 2.0e-4 /
# 6.3e-5 / 9.8e-5, fodsac 1.2e-4 / 4.2e-5 / 7.8e-5, sac 5.8e-4 / 7.1e-4 / 1.2e-3, pid 3.4e-4 /
# 7.2e-4 / 2.6e-3; untracked, the 0.3 rad references leave some 0.2.
SHORT_BOUND = {'asc': 1e-4, 'dsac': 5e-4, 'fodsac': 5e-4, 'sac': 3e-3, 'pid': 6e-3}


@pytest.mark.parametrize('name', sorted(SHORT_BOUND))
def test_every_shipped_controller_tracks_a_short_thesis_run(thesis, name):
    # the fast tier's short copy of the 20 s tracking tests above
    sc = thesis.with_duration(3.0)
    c = make_controller(name, None, sc.dt)
    r = run(sc, c)
    e = compute_metrics(r, t_from=1.0)['rms']
    print(f'{name} RMS after 1 s of 3 s (rad):', e)
    assert np.all(e <= SHORT_BOUND[name]), e
    assert np.all(np.isfinite(r.u)) and np.all(np.abs(r.u) <= np.asarray(sc.build_plant().torque_limit) + 1e-12)
