"""Controller unit tests: the laws against the thesis matrix equations, safeguards, parameters."""
import math

import numpy as np
import pytest

from fo_control_ros.control import CONTROLLERS, load_params, make_controller
from fo_control_ros.control.base import AXES

NAMES = sorted(CONTROLLERS)


def samples(n, seed=3):
    """A deterministic input sequence (t, y, y_rate, x_m, u_m) with small smooth-ish values."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        t = k * 1e-3
        y = 0.05 * np.sin(t + np.arange(3)) + 0.01 * rng.standard_normal(3)
        yr = 0.05 * np.cos(t + np.arange(3)) + 0.01 * rng.standard_normal(3)
        xm = np.concatenate([0.06 * np.sin(t + np.arange(3)), 0.06 * np.cos(t + np.arange(3))])
        um = np.array([0.3 * math.sin(0.5 * t), 0.3 * math.sin(0.5 * t + 1), 0.6])
        out.append((t, y, yr, xm, um))
    return out


def thesis_dsac_reference(params, dt, seq):
    """DSAC written literally as the thesis matrices: K_P = S^T diag(S e r^T) Gamma_P,
    dK_I/dt = S^T [diag(S e r^T) Gamma_I - diag(sigma S K_I)] (eqs 1.27, 1.57), y = a + a_dot,
    trapezoidal integration with I_0 = 0 and the sigma term on the previous K_I."""
    m = 3
    S = np.vstack([np.eye(m)] * 4)                          # (12, 3): r has m + 2m + m entries
    cat = lambda g: np.array(params[f'gamma_{g}_e'] + params[f'gamma_{g}_x'] + params[f'gamma_{g}_u'])
    GP, GI = np.diag(cat('p')), np.diag(cat('i'))
    sig = np.diag(np.array(params['sigma_e'] + params['sigma_x'] + params['sigma_u']))
    KI = np.zeros((m, 12))
    acc, f_prev, us = np.zeros((m, 12)), None, []
    for t, y, yr, xm, um in seq:
        ym = xm[:3] + xm[3:]
        e = ym - (y + yr)
        r = np.concatenate([e, xm, um])
        D = np.diag(np.diag(np.outer(S @ e, r)))            # diag{S e r^T}
        KP = S.T @ D @ GP
        f = S.T @ (D @ GI) - S.T @ np.diag(np.diag(sig @ S @ KI))
        if f_prev is not None:
            acc = acc + 0.5 * dt * (f_prev + f)
        f_prev = f
        KI = acc
        us.append((KP + KI) @ r)
    return np.array(us)


def test_dsac_matches_the_thesis_matrix_form():
    p = make_controller('dsac', defaults='code').params()
    # the thesis law itself: leak toward 0 (eq. 1.57), zero initial gains, no active projection
    p.update(leak_to='zero', k_i0_e=[0.0] * 3, gain_bound_e=[1e3] * 3, gain_bound_x=[1e3] * 6, gain_bound_u=[1e3] * 3, sigma_e=[0.3, 0.2, 0.1], sigma_x=[0.05] * 6, sigma_u=[0.5, 0.5, 0.5], torque_limit=[1e3] * 3,
             gyro_bias_estimate=False, k_i0_x=[0.0] * 6, k_i0_u=[0.0] * 3, gamma_i_b=[0.0] * 3)
    seq = samples(400)
    ref = thesis_dsac_reference(p, 1e-3, seq)
    c = make_controller('dsac', p)
    got = np.array([c.step(*s).u for s in seq])
    assert np.max(np.abs(got - ref)) <= 1e-12 * max(1.0, np.max(np.abs(ref)))
    # decentralised: the structure zeroes every cross-axis gain, so it differs from the full SAC law
    # SAC has no constant regressor entry (the DSAC-only adaptive torque offset, off here)
    sac = make_controller('sac', {k: v for k, v in p.items() if not k.endswith('_b')})
    got_sac = np.array([sac.step(*s).u for s in seq])
    assert np.max(np.abs(got_sac - ref)) > 1e-6


def test_sac_matches_full_matrix_law():
    p = load_params('sac')
    p.update(leak_to='zero', k_i0_e=[0.0] * 3, gain_bound_e=[1e3] * 3, gain_bound_x=[1e3] * 6, gain_bound_u=[1e3] * 3, torque_limit=[1e3] * 3, sigma_e=[0.1] * 3,
             gyro_bias_estimate=False)
    seq = samples(300, seed=5)
    GP = np.array(p['gamma_p_e'] + p['gamma_p_x'] + p['gamma_p_u'])
    GI = np.array(p['gamma_i_e'] + p['gamma_i_x'] + p['gamma_i_u'])
    sg = np.array(p['sigma_e'] + p['sigma_x'] + p['sigma_u'])
    KI, acc, fp, ref = np.zeros((3, 12)), np.zeros((3, 12)), None, []
    for t, y, yr, xm, um in seq:
        e = xm[:3] + xm[3:] - y - yr
        r = np.concatenate([e, xm, um])
        f = np.outer(e, r) * GI - KI * sg
        acc = acc if fp is None else acc + 0.5e-3 * (fp + f)
        fp, KI = f, acc
        ref.append((np.outer(e, r) * GP + KI) @ r)
    c = make_controller('sac', p)
    got = np.array([c.step(*s).u for s in seq])
    assert np.allclose(got, np.array(ref), rtol=0, atol=1e-12)
    d = c.step(*seq[-1]).diagnostics
    assert {'K_e[0,1]', 'K_x[2,5]', 'K_u[1,2]', 'K_norm', 'K_e.roll'} <= set(d)


def test_asc_reduces_to_dsac_when_T_and_Lambda_vanish():
    common = dict(output='angle', pfc='first_order', torque_limit=[1e3] * 3)
    asc = make_controller('asc', dict(common, T=0.0, Lambda=0.0, gamma_p_e=1.0, gamma_p_s=1.0, gamma_p_x=1.0,
                                      gamma_p_u=1e-6, gamma_i_e=100.0, gamma_i_s=100.0, gamma_i_x=100.0,
                                      gamma_i_u=1e-2), defaults='code')
    dsac = make_controller('dsac', dict(common, gamma_p_e=2.0, gamma_p_x=1.0, gamma_p_u=1e-6,
                                        gamma_i_e=200.0, gamma_i_x=100.0, gamma_i_u=1e-2),
                           defaults='code')     # the thesis law without the file's drift protection, as ASC here
    for s in samples(300):
        ua, ud = asc.step(*s), dsac.step(*s)
        assert np.allclose(ua.u, ud.u, rtol=1e-12, atol=1e-15)
        assert ua.diagnostics['s.pitch'] == pytest.approx(ua.diagnostics['e_a.pitch'], abs=1e-15)


def test_sigma_modification_leaks_gains_like_exp():
    sigma = 2.0
    # thesis eq. 1.57 (leak toward 0, code defaults; the shipped file leaks toward K_I(0))
    c = make_controller('dsac', {'sigma_e': sigma, 'k_i0_e': [1.0, 0.5, -1.0]}, defaults='code')
    z3, z6 = np.zeros(3), np.zeros(6)
    for k in range(1001):                       # zero error: only the leak acts
        d = c.step(k * 1e-3, z3, z3, z6, z3).diagnostics
    # K_I = K_I0 + I[-sigma K_I] solves K_I' = -sigma K_I, K_I(0) = K_I0: K_I(t) = K_I0 exp(-sigma t);
    # the leak uses the previous sample's K_I (explicit), a first-order error ~ sigma^2 h t = 4e-3
    assert d['K_Ie.roll'] == pytest.approx(math.exp(-sigma * 1.0), rel=6e-3)
    assert d['K_Ie.yaw'] == pytest.approx(-math.exp(-sigma * 1.0), rel=6e-3)
    assert d['K_Ie.pitch'] < 0.5 * math.exp(-sigma * 0.99)


@pytest.mark.parametrize('name', NAMES)
def test_nonfinite_input_holds_output_counts_fault_and_keeps_state(name):
    seq = samples(120, seed=11)
    a, b = make_controller(name), make_controller(name)
    ua = [a.step(*s).u for s in seq]
    ub = []
    for k, s in enumerate(seq):
        if k in (40, 80):
            for bad in (np.nan, np.inf):
                t, y, yr, xm, um = s
                y_bad = y.copy()
                y_bad[1] = bad
                held = b.step(t, y_bad, yr, xm, um)
                assert np.array_equal(held.u, ub[-1]), 'must hold the last finite output'
                assert held.diagnostics['fault'] == 1.0
            xm_bad = s[3].copy()
            xm_bad[4] = -np.inf
            assert np.array_equal(b.step(s[0], s[1], s[2], xm_bad, s[4]).u, ub[-1])
        ub.append(b.step(*s).u)
    assert np.array_equal(np.array(ua), np.array(ub)), 'a rejected sample must not touch the state'
    d = b.step(*seq[-1]).diagnostics
    assert d['faults'] == 6.0 and d['fault'] == 0.0
    b.reset()
    assert b.step(*seq[0]).diagnostics['faults'] == 0.0


@pytest.mark.parametrize('name', NAMES)
def test_reset_reproduces_the_run_and_diagnostics_are_flat_floats(name):
    seq = samples(100)
    c = make_controller(name)
    first = [c.step(*s).u for s in seq]
    c.reset()
    second = [c.step(*s).u for s in seq]
    assert np.array_equal(np.array(first), np.array(second))
    d = c.step(*seq[-1]).diagnostics
    assert all(isinstance(v, float) and math.isfinite(v) for v in d.values())
    for a in AXES:
        assert {f'e_a.{a}', f'y_f.{a}', f'u.{a}', f'sat.{a}'} <= set(d)
    if name != 'pid':
        for g in ('K_e', 'K_x', 'K_xd', 'K_u', 'K_Ie', 'proj'):
            assert f'{g}.roll' in d
    if name == 'asc':
        assert {'K_s.yaw', 'psi.yaw', 's.yaw'} <= set(d)


@pytest.mark.parametrize('name', NAMES)
def test_torque_saturation_flags(name):
    c = make_controller(name, {'torque_limit': [0.01, 0.02, 0.03]})
    z3 = np.zeros(3)
    big = np.array([1.0, -1.0, 1.0])
    for k in range(50):
        out = c.step(k * 1e-3, -big, -big, np.concatenate([big, big]), big)
    # the law's command at the limits; the command sent (through stage body_torques, the
    # shipped asc's, a body torque) within them
    assert np.allclose([abs(out.diagnostics[f'u.{a}']) for a in AXES], [0.01, 0.02, 0.03])
    assert np.all(np.abs(out.u) <= np.array([0.01, 0.02, 0.03]) + 1e-15)
    if 'body_torques' not in c.stages:
        assert np.allclose(np.abs(out.u), [0.01, 0.02, 0.03])
    assert all(out.diagnostics[f'sat.{a}'] == 1.0 for a in AXES)
    out = make_controller(name).step(0.0, z3, z3, np.zeros(6), z3)
    assert all(out.diagnostics[f'sat.{a}'] == 0.0 for a in AXES)


def test_gain_projection_bounds_and_flags():
    c = make_controller('dsac', {'gain_bound_e': 0.05, 'gamma_i_e': 1e4}, defaults='code')
    big = np.array([0.2, 0.2, 0.2])
    for k in range(200):
        d = c.step(k * 1e-3, -big, np.zeros(3), np.zeros(6), np.zeros(3)).diagnostics
    for a in AXES:
        assert d[f'K_Ie.{a}'] == pytest.approx(0.05, abs=1e-15)
        assert d[f'proj.{a}'] == 1.0


def test_parameter_validation_names_parameter_and_range():
    with pytest.raises(ValueError, match=r"'gamma_i_e'.*\[0, 1e\+09\]"):
        make_controller('dsac', {'gamma_i_e': [-1.0, 1.0, 1.0]})
    with pytest.raises(ValueError, match=r"'gamma_p_x'.*6 elements"):
        make_controller('dsac', {'gamma_p_x': [1.0, 1.0]})
    with pytest.raises(ValueError, match=r"'output'.*one of"):
        make_controller('dsac', {'output': 'rate'})
    with pytest.raises(ValueError, match=r"'alpha'.*\[0.001, 1\]"):
        make_controller('fodsac', {'alpha': 1.5})
    with pytest.raises(ValueError, match=r"'T'"):
        make_controller('asc', {'T': float('nan')})
    with pytest.raises(ValueError, match=r"unknown parameter.*'gamma_q'"):
        make_controller('dsac', {'gamma_q': 1.0})
    with pytest.raises(ValueError, match=r"'att_p'"):
        make_controller('pid', {'att_p': 'fast'})
    with pytest.raises(ValueError, match='dt'):
        make_controller('pid', dt=0.0)
    with pytest.raises(ValueError, match='unknown'):
        make_controller('lqr')


def test_set_param_takes_effect_next_step_and_refuses_bad_values():
    seq = samples(60)
    a, b = make_controller('dsac'), make_controller('dsac')
    for s in seq[:30]:
        a.step(*s)
        b.step(*s)
    b.set_param('gamma_p_e', [5.0, 5.0, 5.0])
    ua, ub = a.step(*seq[30]).u, b.step(*seq[30]).u
    assert not np.allclose(ua, ub)
    with pytest.raises(ValueError, match=r"'sigma_x'.*\[0, 10000\]"):
        b.set_param('sigma_x', [-1.0] * 6)
    with pytest.raises(ValueError, match=r"'output'.*run time"):
        b.set_param('output', 'angle')
    with pytest.raises(ValueError, match='unknown parameter'):
        b.set_param('nope', 1.0)
    assert b.params()['sigma_x'] == load_params('dsac')['sigma_x']     # the refused value left it unchanged
    p = make_controller('pid')
    p.set_param('att_p', [1.0, 2.0, 3.0])
    assert p.params()['att_p'] == [1.0, 2.0, 3.0]


def test_config_files_are_overlays_of_the_code_defaults():
    import yaml

    from fo_control_ros.paths import share_path
    for name, cls in CONTROLLERS.items():
        with open(share_path('config', f'{name}.yaml')) as f:
            data = yaml.safe_load(f)
        (key, node), = data.items()
        assert key in ('controller', '/**/controller'), name
        raw = dict(node['ros__parameters'])
        assert raw.pop('algorithm') == name
        code = make_controller(name, defaults='code').params()
        assert set(raw) <= cls.accepted_names(), name
        if key == '/**/controller':     # an overlay lists only what differs from the code
            # (scaling is always written: a value's meaning depends on it)
            assert all(raw[k] != code[k] for k in raw if k in code and k != 'scaling'), name
        eff = load_params(name)         # the effective values: the defaults, the file on top
        assert {k: eff[k] for k in raw} == raw, name
    # what the shipped files choose (docs/controllers.md, "The shipped files")
    asc = make_controller('asc').params()
    assert asc['pfc_reference'] is True and min(asc['gamma_i_b']) > 0
    # an adaptive dead-zone inverse on a deadbanded, limited error, no dither
    assert asc['stages'] == ['body_torques', 'deadzone_inverse']
    for name in ('dsac', 'fodsac'):
        p = make_controller(name).params()
        assert p['leak_to'] == 'initial', name
        assert p['stages'] == ['gyro_bias', 'deadzone_inverse'], name
        assert min(p['gamma_i_b']) > 0 and p['sigma_b'] == [0.0] * 3, name
    for name in ('asc', 'dsac', 'fodsac'):
        p = make_controller(name).params()
        assert p['deadzone_adaptive'] is True and p['deadzone_error_deadband'] > 0, name
        assert p['deadzone_error_limit'] > 0, name
    assert make_controller('pid').params()['stages'] == ['gyro_bias']


def test_thesis_defaults():
    thesis = make_controller('dsac', defaults='code').params()
    assert make_controller('dsac').params()['output'] == 'angle_plus_rate'
    assert thesis['output'] == 'angle_plus_rate' and thesis['pfc'] == 'none'
    assert thesis['gamma_p_e'] == [1.0] * 3 and thesis['gamma_p_x'] == [1.0] * 6
    assert thesis['gamma_p_u'] == [1e-6] * 3 and thesis['gamma_i_e'] == [100.0] * 3
    assert thesis['gamma_i_x'] == [100.0] * 6 and thesis['gamma_i_u'] == [1e-2] * 3


def test_deadzone_inverse_precompensates_the_output():
    from fo_control_ros.models.deadzone import DeadZone
    p = {'deadzone_inverse': True, 'deadzone_b_r': [0.1, 0.05, 0.02], 'deadzone_b_l': [0.1, 0.05, 0.02],
         'deadzone_smoothing': 1e-3}
    c = make_controller('pid', p)
    dz = DeadZone(1.0, 1.0, np.array([0.1, 0.05, 0.02]), -np.array([0.1, 0.05, 0.02]))
    for s in samples(50):
        out = c.step(*s)
        v = np.array([out.diagnostics[f'u.{a}'] for a in AXES])
        assert np.allclose(out.u, dz.inverse(v, 1e-3))
    big = make_controller('pid', p)
    for k in range(100):
        out = big.step(k * 1e-3, np.array([-0.2, 0.2, -0.2]), np.zeros(3), np.zeros(6), np.zeros(3))
    v = np.array([out.diagnostics[f'u.{a}'] for a in AXES])
    assert np.all(np.abs(v) > 0.02)
    assert np.allclose(dz(out.u), v, atol=1e-6)          # the dead zone undoes the inverse


def test_fodsac_rejected_step_leaves_the_fractional_history_unchanged():
    """A sample whose output overflows is rejected (fault counted, last output held); the I^alpha
    history must not take it in: the run continues exactly as if the sample never came."""
    import numpy as np
    from fo_control_ros.control import make_controller

    def fly(bad):
        # K_P unbounded (the thesis law): with fodsac.yaml's bound the torque would not overflow
        c = make_controller('fodsac', {'alpha': 0.8, 'gain_bound_p': [1e9] * 3})
        c.reset()
        out = []
        for k in range(6):
            yr, xm, um = np.array([0.1, 0.0, -0.1]), np.array([0.05, 0, 0.1, 0, 0, 0.0]), np.array([0.1, 0, 0.2])
            if bad and k == 3:
                o = c.step(k * 1e-3, np.array([1e150, 0.0, 0.0]), yr, xm, um)   # finite, overflows u
                assert o.diagnostics['faults'] == 1.0
            out.append(c.step(k * 1e-3, np.array([0.01 * k, -0.02, 0.03]), yr, xm, um).u)
        return np.array(out), c._rl.n

    clean, n_clean = fly(False)
    rejected, n_rejected = fly(True)
    assert n_rejected == n_clean == 6
    np.testing.assert_array_equal(rejected, clean)


def _offset_run(name, n=1000, **params):
    """K_Ib.roll over n samples of a constant angle error 0.01 rad (the offset's integrand
    gamma_i_b * 0.01), code defaults otherwise."""
    c = make_controller(name, dict({'gamma_i_b': [2.0] * 3}, **params), defaults='code')
    y, z3, z6 = np.array([-0.01, 0.0, 0.0]), np.zeros(3), np.zeros(6)
    return np.array([c.step(k * 1e-3, y, z3, z6, z3).diagnostics['K_Ib.roll']
                     for k in range(n)])


def test_fodsac_offset_of_integer_order_is_dsacs_integral():
    # offset_order 'integer': K_Ib is DSAC's trapezoidal integral of its integrand, whatever
    # alpha the other gains use (a constant integrand: K_Ib = 0.02 t); 'alpha': I^0.8 of it,
    # 0.02 t^0.8 / Gamma(1.8), which falls behind the integer order's after 1.4 s
    t = np.arange(1000) * 1e-3
    dsac = _offset_run('dsac')
    integer = _offset_run('fodsac', alpha=0.8)
    fractional = _offset_run('fodsac', alpha=0.8, offset_order='alpha')
    np.testing.assert_array_equal(integer, dsac)
    np.testing.assert_allclose(integer, 0.02 * t, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(fractional[100:], 0.02 * t[100:] ** 0.8 / math.gamma(1.8),
                               rtol=1e-3)


@pytest.mark.parametrize('order', ['integer', 'alpha'])
def test_fodsac_offset_state_follows_rejected_steps_and_reset(order):
    # the offset's own accumulator (offset_order 'integer') must skip a rejected sample and
    # start again from zero on reset, as the I^alpha history does
    p = {'alpha': 0.8, 'offset_order': order, 'gamma_i_b': [5.0] * 3, 'gamma_p_b': [1.0] * 3}
    seq = samples(60, seed=5)

    def fly(c, bad):
        out = []
        for k, s in enumerate(seq):
            if bad and k in (10, 30):
                t, y, yr, xm, um = s
                o = c.step(t, np.array([1e150, 0.0, 0.0]), yr, xm, um)   # finite, overflows u
                assert o.diagnostics['fault'] == 1.0
            out.append(c.step(*s).diagnostics['K_Ib.pitch'])
        return np.array(out)

    c = make_controller('fodsac', p, defaults='code')
    clean = fly(c, False)
    assert abs(clean[-1]) > 1e-6                     # the offset moves in this run
    c.reset()
    np.testing.assert_array_equal(fly(c, False), clean)
    np.testing.assert_array_equal(fly(make_controller('fodsac', p, defaults='code'), True),
                                  clean)
