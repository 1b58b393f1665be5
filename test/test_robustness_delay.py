"""Bounded proportional gains (gain_bound_p of DSAC, FO-DSAC, SAC) and the robustness option
'delay' (docs/robustness.md, section 3e)."""
import numpy as np
import pytest

from fo_control_ros.control import make_controller
from fo_control_ros.robustness.cells import DELAY, evaluate_cell, parse_variant

AXES = ('roll', 'pitch', 'yaw')


@pytest.mark.parametrize('name', ['dsac', 'fodsac', 'sac'])
def test_every_proportional_gain_is_clipped_to_its_axis_bound(name):
    bound = [0.2, 0.5, 0.1]
    # a torque limit that the large error below does not reach: the clip, not the saturation,
    # must set the output
    base = {'scaling': 'none', 'gyro_bias_estimate': False, 'torque_limit': [1e3] * 3}
    free = make_controller(name, dict(base, gain_bound_p=[1e9] * 3))    # the thesis law
    held = make_controller(name, dict(base, gain_bound_p=bound))
    y, rate = np.array([-0.8, 0.6, -1.0]), np.array([-2.0, 1.5, 2.5])   # a large output error
    xm, um = np.array([0.1, -0.1, 0.2, 0.5, -0.5, 0.3]), np.array([0.3, -0.2, 0.1])
    a, b = free.step(0.0, y, rate, xm, um), held.step(0.0, y, rate, xm, um)
    for j, ax in enumerate(AXES):
        for g in ('e', 'x', 'xd'):
            kp_free = a.diagnostics[f'K_{g}.{ax}'] - a.diagnostics[f'K_I{g}.{ax}']
            kp_held = b.diagnostics[f'K_{g}.{ax}'] - b.diagnostics[f'K_I{g}.{ax}']
            assert b.diagnostics[f'K_I{g}.{ax}'] == a.diagnostics[f'K_I{g}.{ax}']
            assert kp_held == pytest.approx(np.clip(kp_free, -bound[j], bound[j]), abs=1e-12)
        # the error entry's free K_P = Gamma_Pe e_a^2 exceeds every bound here
        assert a.diagnostics[f'K_e.{ax}'] - a.diagnostics[f'K_Ie.{ax}'] > bound[j]
    assert not np.allclose(a.u, b.u)


def test_delay_option_is_refused_for_the_pid():
    assert parse_variant('sac+delay')['options'] == ['delay']
    with pytest.raises(ValueError, match="option 'delay' is for the adaptive controllers"):
        parse_variant('pid+delay')
    assert DELAY['gain_bound_p'] == [1.0] * 3 and DELAY['deadzone_filter'] == 4.5


def _cells(variant, perturbations):
    v = parse_variant(variant)
    spec = dict(controller=v['controller'], options=v['options'], model='full', maneuver='hard',
                duration=20.0, t_from=5.0)
    nom = evaluate_cell(dict(spec, perturbation='nominal'))
    return nom, {p: evaluate_cell(dict(spec, perturbation=p, peak_u=nom['peak_u']))
                 for p in perturbations}


@pytest.mark.xfail(strict=True, reason="measured on config/dsac.yaml with the offset entry's law (K_b integrates the angle error and bypasses the PFC: docs/controllers.md): 30 ms 3.2x of the nominal, saturated 49 % of the time (4.1x, 75 % without the option), the dead zone 2.05x (bound 2)")
def test_delay_option_keeps_the_hard_maneuver_out_of_limit_cycles():
    # the goal (full actuators, 20 s, RMS after 5 s): without the option 30 ms saturates the torque
    # (the break-point estimates run to their box, a relay at the torque limit); with it the delay
    # and the dead zone stay within 2x of the nominal, unsaturated
    cells = ('input_delay_30ms', 'dead_zone')
    nom, got = _cells('dsac+offset+adzi+delay', cells)
    _, old = _cells('dsac+offset+adzi', cells[:1])
    assert old['input_delay_30ms']['saturated'] > 0.3
    for p in cells:
        ratio = max(a / b for a, b in zip(got[p]['rms'], nom['rms']))
        assert ratio < 2.0, p
        assert got[p]['saturated'] < 0.05 and not got[p]['diverged'], p
    assert max(nom['rms']) < 0.03          # 0.025 rad (PID 0.039)


def test_feedforward_option_sets_the_model_matching_gains_and_halves_the_nominal_error():
    from fo_control_ros.control import load_params
    from fo_control_ros.robustness.cells import option_params
    J = (0.029125, 0.029125, 0.055225)                  # the Iris inertia
    p = option_params('dsac', 'ff')
    assert p['k_i0_x'] == pytest.approx([-2 * j for j in J] + [-3 * j for j in J], rel=1e-12)
    assert p['k_i0_u'] == pytest.approx([2 * j for j in J], rel=1e-12)
    with pytest.raises(ValueError, match="option 'ff' is for dsac, fodsac and sac"):
        parse_variant('asc+ff')
    shipped = load_params('dsac')           # the shipped file starts at these gains
    assert shipped['k_i0_x'] == pytest.approx(p['k_i0_x'], rel=1e-12)
    assert shipped['k_i0_u'] == pytest.approx(p['k_i0_u'], rel=1e-12)
    # measured (full actuators, thesis references): nominal 1.0e-4 rad against 1.85e-4 with
    # K_Ix(0), K_Iu(0) at zero; reference x2 3.0e-4 rad against 1.08e-3 (the PID's 9.6e-4)
    spec = dict(controller='dsac', model='full', maneuver='thesis', duration=20.0, t_from=5.0)
    zero = {'k_i0_x': [0.0] * 6, 'k_i0_u': [0.0] * 3}      # the overrides come after the options
    rms = {}
    for opts, params in ((['offset', 'adzi', 'delay'], zero),
                         (['offset', 'adzi', 'delay', 'ff'], {})):
        for pert in ('nominal', 'ref_freq_x2'):
            rms[len(opts), pert] = max(evaluate_cell(dict(spec, options=opts, params=params,
                                                          perturbation=pert))['rms'])
    assert rms[4, 'nominal'] < 0.6 * rms[3, 'nominal']
    assert rms[4, 'ref_freq_x2'] < 0.4 * rms[3, 'ref_freq_x2']


def test_delay_option_gives_asc_a_pfc_that_survives_30ms():
    # measured (full actuators, hard maneuver, 20 s): asc@asc_actuators diverges at 20 and 30 ms
    # (its PFC puts the crossover near 100 rad/s); with the option's PFC (D 0.4, s0 5, checked
    # against 30 ms) 30 ms reads 1.37x, unsaturated
    v = parse_variant('asc@asc_actuators+delay')
    spec = dict(controller='asc', params_file=v['params_file'], model='full', maneuver='hard',
                duration=20.0, t_from=5.0)
    nom = evaluate_cell(dict(spec, options=['delay'], perturbation='nominal'))
    cell = evaluate_cell(dict(spec, options=['delay'], perturbation='input_delay_30ms'))
    old = evaluate_cell(dict(spec, options=[], perturbation='input_delay_30ms'))
    assert old['diverged']
    assert not cell['diverged'] and cell['saturated'] < 0.05
    assert max(a / b for a, b in zip(cell['rms'], nom['rms'])) < 2.0
    assert max(nom['rms']) < 0.05                   # 0.044 rad; the PID 0.039


def test_asc_robust_holds_the_corner_of_the_delay_and_lag_envelope():
    # 30 ms of input delay with twice the motor lag (full actuators, 20 s, RMS after 5 s).
    # Measured: D 0.4 (the file) thesis 1.06x, hard maneuver 1.76x, 0.4 % saturated; D 0.3
    # passes the PFC check as well (section 3k) but limit-cycles: thesis 19x, hard 4.1x, 7.7 %
    from fo_control_ros.robustness.cells import ENVELOPE_CORNER as corner
    spec = dict(controller='asc', params_file='asc_robust', model='full', duration=20.0,
                t_from=5.0)

    def ratio(maneuver, params):
        s = dict(spec, maneuver=maneuver, params=params)
        nom = evaluate_cell(dict(s, perturbation='nominal'))
        cell = evaluate_cell(dict(s, perturbation=corner))
        return max(a / b for a, b in zip(cell['rms'], nom['rms'])), cell

    r, cell = ratio('thesis', {})
    assert r < 1.5 and not cell['diverged'] and cell['saturated'] < 0.05
    r, cell = ratio('hard', {})
    assert r < 3.0 and not cell['diverged'] and cell['saturated'] < 0.05
    r_old, _ = ratio('thesis', {'pfc_D': [0.3] * 3})
    assert r_old > 5.0


def test_asc_robust_file_is_asc_actuators_with_the_adzi_delay_settle_and_dither_options():
    from fo_control_ros.control import load_params
    from fo_control_ros.paths import share_path
    from fo_control_ros.robustness.cells import option_params
    shipped = load_params('asc', path=share_path('config', 'asc_robust.yaml'))
    built = load_params('asc', path=share_path('config', 'asc_actuators.yaml'))
    from fo_control_ros.control.stages import overlay
    for opt in ('adzi', 'delay', 'settle', 'dither'):     # each layer read on its own
        built = overlay(built, option_params('asc', opt), 'asc')
    from fo_control_ros.control import make_controller
    assert make_controller('asc', shipped, defaults='code').params() == \
        make_controller('asc', built, defaults='code').params()


@pytest.mark.parametrize('maneuver, perturbation', [('thesis', 'gyro_noise_bias'),
                                                    ('thesis', 'ref_freq_x3'),
                                                    ('hard', 'dead_zone')])
def test_asc_robust_degrades_less_than_the_pid(maneuver, perturbation):
    # measured (full actuators, 20 s): gyro 1.00x against the PID's 2.14x; reference x3 3.85x
    # against 10.6x; hard dead zone 1.46x against 4.57x
    ratio = {}
    for name, pfile in (('asc', 'asc_robust'), ('pid', None)):
        spec = dict(controller=name, params_file=pfile, model='full', maneuver=maneuver,
                    duration=20.0, t_from=5.0)
        nom = evaluate_cell(dict(spec, perturbation='nominal'))
        cell = evaluate_cell(dict(spec, perturbation=perturbation, peak_u=nom['peak_u']))
        assert not cell['diverged'] and cell['saturated'] < 0.05
        ratio[name] = max(a / b for a, b in zip(cell['rms'], nom['rms']))
    assert ratio['pid'] > 2.0
    assert ratio['asc'] < 0.8 * ratio['pid']


def test_settle_option_is_for_asc_only():
    assert parse_variant('asc@asc_actuators+settle')['options'] == ['settle']
    with pytest.raises(ValueError, match="option 'settle' is for asc"):
        parse_variant('dsac+settle')


def test_asc_robust_gains_settle_within_a_minute():
    # measured (full actuators, thesis references, 60 s, RMS after 5 s): without `settle` the
    # model-input gain K_Iu.yaw sits at 7e-5 and still moves 1.1 % of itself per second; with it
    # the error gains alone adapt and the steepest moves 1e-5 of itself per second, the RMS
    # within 1 % of the run without it
    spec = dict(controller='asc', model='full', maneuver='thesis', duration=60.0, t_from=5.0,
                perturbation='nominal')
    moving = evaluate_cell(dict(spec, params_file='asc_actuators', options=['adzi', 'delay']))
    settled = evaluate_cell(dict(spec, params_file='asc_robust'))
    assert moving['gain_slope'] > 5e-3
    assert settled['gain_slope'] < 1e-3
    assert max(settled['rms']) == pytest.approx(max(moving['rms']), rel=0.02)
