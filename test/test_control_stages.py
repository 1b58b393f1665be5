"""Control stages (control/stages.py): a controller declares its law's, the vehicle-level and its
listed stages' parameters; the earlier files' flags translate into stages and fly the same numbers;
the closed-loop core (control/loop.py) is the array-based step order on floats."""
import numpy as np
import pytest

from fo_control_ros.control import CONTROLLERS, make_controller
from fo_control_ros.control import stages as st
from fo_control_ros.control.base import COMMON_PARAMS
from fo_control_ros.control.loop import ClosedLoop, setpoint_floats
from fo_control_ros.models.deadzone import DeadZone
from fo_control_ros.models.kinematics import euler_rates
from fo_control_ros.simulation.runner import run
from fo_control_ros.simulation.scenario import load_scenario

AXES = ('roll', 'pitch', 'yaw')


def test_a_pid_without_stages_declares_its_law_and_the_vehicle_parameters_only():
    pid = make_controller('pid', defaults='code')
    names = [s.name for s in pid.PARAMS]
    law = [s.name for s in type(pid).PARAMS if s not in COMMON_PARAMS]
    assert pid.stages == [] and names == [s.name for s in COMMON_PARAMS] + law
    assert not set(names) & set(st.STAGE_OF)
    with_dob = make_controller('pid', {'stages': ['dob']}, defaults='code')
    assert [s.name for s in with_dob.PARAMS] == names + ['dob_kind', 'dob_bandwidth', 'dob_order',
                                                         'dob_share']
    assert with_dob.params()['stages'] == ['dob']


def test_each_earlier_flag_becomes_its_stage():
    cases = [({'gyro_bias_estimate': True}, ['gyro_bias'], {}),
             ({'ppf': True}, ['ppf'], {}),
             ({'dob': 'fractional'}, ['dob'], {'dob_kind': 'fractional'}),
             ({'deadzone_inverse': True}, ['deadzone_inverse'], {'deadzone_adaptive': False}),
             ({'deadzone_adaptive': True}, ['deadzone_inverse'], {'deadzone_adaptive': True}),
             ({'deadzone_adaptive': True, 'deadzone_dither': 2.0}, ['deadzone_inverse', 'dither'],
              {'deadzone_adaptive': True, 'deadzone_dither': 2.0}),
             ({'gyro_bias_estimate': False, 'ppf': False, 'dob': 'none',
               'deadzone_inverse': False, 'deadzone_adaptive': False, 'deadzone_dither': 0.0,
               'ppf_T': 5.0, 'dob_share': 0.1}, [], {})]
    for given, stages, extra in cases:
        p = st.translate(given)
        assert p.pop('stages') == stages, given
        assert p == extra, given
    # the step order, not the list order
    assert st.translate({'stages': ['dither', 'dob', 'gyro_bias']})['stages'] == \
        ['gyro_bias', 'dob', 'dither']


def test_refusals_name_the_parameter_and_its_stage():
    with pytest.raises(ValueError, match="'ppf_T' belongs to stage 'ppf'"):
        make_controller('pid', {'stages': ['dob'], 'ppf_T': 1.0}, defaults='code')
    with pytest.raises(ValueError, match="unknown stage.*'gyro'"):
        make_controller('pid', {'stages': ['gyro']}, defaults='code')
    with pytest.raises(ValueError, match='deadzone_dither .* needs deadzone_adaptive'):
        make_controller('dsac', {'stages': ['deadzone_inverse', 'dither']}, defaults='code')
    with pytest.raises(ValueError, match='one dead-zone inverse'):
        make_controller('pid', {'deadzone_inverse': True, 'deadzone_adaptive': True},
                        defaults='code')
    with pytest.raises(ValueError, match="'dob_kind'"):
        make_controller('pid', {'stages': ['dob'], 'dob_kind': 'none'}, defaults='code')
    c = make_controller('pid', defaults='code')
    with pytest.raises(ValueError, match="'dob_share' belongs to stage 'dob'"):
        c.set_param('dob_share', 0.5)
    with pytest.raises(ValueError, match="'stages'.*run time"):
        c.set_param('stages', ['dob'])


def _fly(algo, params, seconds=0.8, scenario='robustness'):
    sc = load_scenario(scenario).with_duration(seconds)
    r = run(sc, make_controller(algo, params, sc.dt, defaults='code', vehicle=sc.vehicle))
    return r


@pytest.mark.parametrize('algo', sorted(CONTROLLERS))
def test_the_flags_and_the_stages_fly_the_same_numbers(algo):
    legacy = {'gyro_bias_estimate': True, 'ppf': True, 'dob': 'integer',
              'deadzone_adaptive': True, 'deadzone_dither': 1.0, 'dob_share': 0.5}
    staged = {'stages': ['dither', 'deadzone_inverse', 'dob', 'ppf', 'gyro_bias'],
              'dob_kind': 'integer', 'deadzone_adaptive': True, 'deadzone_dither': 1.0,
              'dob_share': 0.5}
    a, b = _fly(algo, legacy), _fly(algo, staged)
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.true_angles, b.true_angles)
    assert list(a.diagnostics) == list(b.diagnostics)
    for k in ('gyro_bias.roll', 'ppf_e.pitch', 'dob.yaw', 'dz_v.roll', 'dz_br.yaw',
              'dz_dither.pitch'):
        np.testing.assert_array_equal(a.diagnostics[k], b.diagnostics[k])
    # the stages act: the observer estimates a torque, the break points move, the dither is on
    assert np.max(np.abs(a.diagnostics['dob.roll'])) > 1e-3
    assert np.max(np.abs(a.diagnostics['dz_dither.roll'])) > 0.0


def test_the_fixed_inverse_is_the_dead_zone_model_inverted():
    b = np.array([0.1, 0.05, 0.02])
    p = {'stages': ['deadzone_inverse'], 'deadzone_b_r': b.tolist(), 'deadzone_b_l': b.tolist(),
         'deadzone_m_r': [1.2, 1.0, 0.8], 'deadzone_smoothing': 1e-3}
    c = make_controller('pid', p, defaults='code')
    dz = DeadZone(np.array([1.2, 1.0, 0.8]), 1.0, b, -b)
    for k in range(60):
        y = np.array([0.2 * np.sin(0.3 * k), -0.1, 0.05 * k / 60])
        out = c.step(k * 1e-3, y, np.zeros(3), np.zeros(6), np.zeros(3))
        v = np.array([out.diagnostics[f'u.{a}'] for a in AXES])
        lim = np.array(c.physical()['torque_limit'])
        np.testing.assert_allclose(out.u, np.clip(dz.inverse(v, 1e-3), -lim, lim), rtol=0,
                                   atol=1e-15)
        np.testing.assert_array_equal(out.u, [out.diagnostics[f'dz_inv.{a}'] for a in AXES])
        big = np.abs(v) > 0.05
        np.testing.assert_allclose(dz(out.u)[big], v[big], atol=1e-9)   # undone by the dead zone


def test_the_adaptive_inverse_compensates_only_significant_break_points():
    # initial estimates b_r = 0.05, b_l = -0.02 N m, no adaptation (gain 0): with
    # deadzone_min_break 0.03 the inverse uses b_r 0.02 and b_l 0 (shrunk, stopped at zero), so
    # a small torque passes unchanged on the left and a dither would span only 0.02 N m
    base = {'stages': ['deadzone_inverse', 'dither'], 'deadzone_adaptive': True,
            'deadzone_b_r': [0.05] * 3, 'deadzone_b_l': [0.02] * 3, 'deadzone_gain': [0.0] * 3,
            'deadzone_smoothing': 1e-4, 'scaling': 'none'}
    y = np.array([-0.01, 0.0, 0.0])              # roll asks for a positive torque
    outs = {}
    for bmin in (0.0, 0.03, 0.1):
        c = make_controller('pid', dict(base, deadzone_min_break=bmin), defaults='code')
        c.step(0.0, y, np.zeros(3), np.zeros(6), np.zeros(3))
        outs[bmin] = c.step(1e-3, y, np.zeros(3), np.zeros(6), np.zeros(3)).diagnostics
    for bmin, shift, amp in ((0.0, 0.05, 0.05), (0.03, 0.02, 0.02), (0.1, 0.0, 0.0)):
        d = outs[bmin]
        assert d['u.roll'] > 0.01
        assert d['dz_v.roll'] == pytest.approx(d['u.roll'] + shift, abs=1e-9)
        assert d['dz_dither.roll'] == pytest.approx(amp, abs=1e-12)
        assert d['dz_br.roll'] == pytest.approx(0.05)           # the estimates are reported


def _inverse_of_the_estimates(self, u, yl, rl, xl, vals):
    """The adaptive stage as it was before deadzone_min_break: the inverse of the estimates."""
    rw = self.rw
    e = np.array([xl[j] - yl[j] + rw * (xl[3 + j] - rl[j]) for j in range(3)])
    self.dzi.update(-e, self.dt)
    v = np.clip(self.dzi.inverse(np.array(u)), -self.lim, self.lim)
    th = self.dzi.estimates
    br, bl = th[:, 1] / th[:, 0], th[:, 3] / th[:, 2]
    vals += v.tolist() + br.tolist() + bl.tolist()
    return v, br, bl


def test_min_break_zero_is_the_inverse_of_the_estimates(monkeypatch):
    # adapting estimates (gain 50), dither on: the stage's step on floats with deadzone_min_break
    # 0 flies the numpy reference (robust/deadzone_inverse.py, as the stage was before the option)
    # to the last bit of a tanh (numpy's vectorised tanh and math.tanh may differ by one ulp);
    # 0.002 N m does not
    q = {'stages': ['deadzone_inverse', 'dither'], 'deadzone_adaptive': True,
         'deadzone_b_r': [0.01] * 3, 'deadzone_b_l': [0.005] * 3, 'deadzone_gain': [50.0] * 3,
         'scaling': 'none'}
    rng = np.random.default_rng(7)
    seq = [(k * 1e-3, 0.02 * rng.standard_normal(3), 0.1 * rng.standard_normal(3),
            0.02 * rng.standard_normal(6), np.zeros(3)) for k in range(300)]

    def fly(bmin):
        c = make_controller('pid', dict(q, deadzone_min_break=bmin), defaults='code')
        return np.array([c.step(*s).u for s in seq])

    new, shrunk = fly(0.0), fly(0.002)
    monkeypatch.setattr(st.DeadZoneInverse, 'adapt', _inverse_of_the_estimates)
    old = fly(0.0)
    np.testing.assert_allclose(new, old, rtol=0, atol=1e-15)
    assert np.max(np.abs(shrunk - old)) > 1e-4


def test_the_host_dead_zone_inverse_is_the_same_inverse():
    dz = DeadZone(1.1, 0.9, 0.08, -0.05)
    ctrl = make_controller('pid', defaults='code')
    host = st.HostDeadZoneInverse(ctrl, dz, 0.005, limit=[1.0, 1.0, 1.0])
    out = host.step(0.0, np.array([-0.3, 0.2, 0.1]), np.zeros(3), np.zeros(6), np.zeros(3))
    v = np.array([out.diagnostics[f'u.{a}'] for a in AXES])
    np.testing.assert_array_equal(out.u, np.clip(dz.inverse(v, 0.005), -1.0, 1.0))


def test_a_runtime_stage_parameter_keeps_the_stage_state():
    c = make_controller('dsac', {'stages': ['dob']}, defaults='code')
    y, yr, xm, um = np.array([0.1, 0, 0]), np.array([0.5, 0, 0]), np.zeros(6), np.zeros(3)
    for k in range(20):
        c.step(k * 1e-3, y, yr, xm, um)
    dhat = c.step(0.02, y, yr, xm, um).diagnostics['dob.roll']
    observer = c._stages['dob']
    c.set_param('dob_share', 0.25)
    assert c._stages['dob'] is observer and observer.share == 0.25
    assert c.step(0.021, y, yr, xm, um).diagnostics['dob.roll'] != 0.0 and dhat != 0.0


def test_the_core_is_the_array_step_order_on_floats():
    """ClosedLoop.step against the public array methods, written out: the same floats."""
    sc = load_scenario('robustness').with_duration(0.3)
    ca = make_controller('asc', {'stages': ['dob']}, sc.dt, vehicle=sc.vehicle)
    cb = make_controller('asc', {'stages': ['dob']}, sc.dt, vehicle=sc.vehicle)
    pa, pb = sc.build_plant(), sc.build_plant()
    ra, rb = sc.build_reference(), sc.build_reference()
    loop = ClosedLoop(cb, rb, setpoint_floats(sc.setpoint), pb)
    loop.reset()
    ca.reset()
    for k in range(sc.n_steps):
        t = k * sc.dt
        m = pa.measure()
        u_m = sc.setpoint(t)
        out = ca.step(t, m.angles, euler_rates(m.angles, m.body_rates), ra.x_m, u_m)
        pa.step(out.u)
        ra.step(u_m)
        yl, yr, xm, um, u, keys, vals = loop.step(t)
        assert u == out.u.tolist() and dict(zip(keys, vals)) == out.diagnostics
        assert pb.state_floats() == pa.state_floats()
    assert rb.state() == ra.x_m.tolist()


def test_an_override_switches_stages_of_the_file_on_and_off():
    """make_controller: the file, then the overrides, each read on its own (stages.overlay)."""
    assert make_controller('pid').stages == ['gyro_bias']                  # the PID file's
    assert make_controller('pid', {'gyro_bias_estimate': False}).stages == []
    assert make_controller('pid', {'stages': ['dob']}).stages == ['dob']
    on = make_controller('asc', {'deadzone_adaptive': True, 'deadzone_dither': 1.0})
    # the file's body_torques, and the two stages the flags switch on
    assert on.stages == ['body_torques', 'deadzone_inverse', 'dither']
    assert on.params()['deadzone_adaptive']
    base = {'stages': ['deadzone_inverse', 'dither'], 'deadzone_adaptive': True,
            'deadzone_dither': 1.0}
    assert st.overlay(base, {'deadzone_dither': 0.0})['stages'] == ['deadzone_inverse']
    assert st.overlay(base, {'deadzone_adaptive': False, 'deadzone_dither': 0.0})['stages'] == []
    fixed = st.overlay(base, {'deadzone_inverse': True, 'deadzone_dither': 0.0})
    assert fixed['stages'] == ['deadzone_inverse'] and fixed['deadzone_adaptive'] is False
    with pytest.raises(ValueError, match="'ppf_T' belongs to stage 'ppf'"):
        st.overlay({'stages': []}, {'ppf_T': 1.0})
    # an earlier file: a parameter of a stage it leaves off had no effect, and is dropped
    assert 'ppf_T' not in make_controller('asc', {'stages': ['dob']}).params()


def test_body_rates_sends_the_body_rates_of_the_laws_euler_rate_command():
    """Stage body_rates: the command sent is omega = N(a) u at the measured attitude (u the
    saturated Euler-rate command the law asked for, kept in u.<axis>), the map PX4's attitude loop
    and the PID use; at a level attitude it changes nothing."""
    from fo_control_ros.models.kinematics import body_rates_from_euler_rates
    params = {'scaling': 'none', 'torque_limit': [3.8, 3.8, 3.5], 'output': 'angle',
              'k_i0_e': [5.0, 5.0, 3.0], 'k_i0_x': [0.0, 0.0, 0.0, 1.0, 1.0, 1.0]}
    plain = make_controller('dsac', params, dt=4e-3, defaults='code')
    mapped = make_controller('dsac', dict(params, stages=['body_rates']), dt=4e-3, defaults='code')
    xm = np.array([0.1, -0.05, 0.3, 0.2, 0.1, 0.8])
    for y in (np.zeros(3), np.array([0.6, -0.3, 1.0])):
        a = plain.step(0.0, y, np.zeros(3), xm, np.zeros(3))
        b = mapped.step(0.0, y, np.zeros(3), xm, np.zeros(3))
        u_euler = np.array([a.diagnostics[f'u.{ax}'] for ax in AXES])
        assert np.allclose(a.u, u_euler, atol=1e-15)
        assert np.allclose([b.diagnostics[f'u.{ax}'] for ax in AXES], u_euler, atol=1e-15)
        want = body_rates_from_euler_rates(y, u_euler)
        assert np.allclose(b.u, want, atol=1e-12)
        assert np.allclose([b.diagnostics[f'omega_sp.{ax}'] for ax in AXES], want, atol=1e-12)
        if not y.any():
            assert np.allclose(b.u, a.u, atol=1e-15)
        else:
            assert np.max(np.abs(b.u - a.u)) > 0.1
        plain.reset(), mapped.reset()


def test_body_rates_is_refused_with_torque_stages_and_torque_scaling():
    base = {'scaling': 'none', 'torque_limit': [3.8, 3.8, 3.5]}
    with pytest.raises(ValueError, match="body_rates.*dob"):
        make_controller('dsac', dict(base, stages=['dob', 'body_rates']), defaults='code')
    with pytest.raises(ValueError, match="body_rates.*scaling = none"):
        make_controller('dsac', {'stages': ['body_rates']}, defaults='code')


def test_body_rates_lets_a_body_rate_dsac_track_yaw_at_a_tilt():
    """Through the autopilot's rate loop (RateLoopPlant, the SITL vehicle's PX4-structure rate
    PID): on the thesis references (roll and pitch up to 0.28 rad with a yaw sine), the shipped
    body-rate DSAC gains without the map fly the yaw rate about the tilted body axis and err by
    4e-3 rad in yaw; with it the yaw error is that of the PID's structure, 1e-4."""
    from fo_control_ros.control import load_params
    from fo_control_ros.mavlink.flight import run_offline
    from fo_control_ros.paths import share_path
    params = load_params('dsac', share_path('config', 'body_rate_dsac.yaml'))
    sc = load_scenario('thesis_tracking').with_duration(12.0)
    rms = {}
    for name, stages in (('plain', []), ('mapped', ['body_rates'])):
        ctl = make_controller('dsac', dict(params, stages=stages), dt=1 / 250, vehicle=sc.vehicle)
        r = run_offline(sc, ctl, mode='body_rate', control_rate=250)
        sel = r.t >= 5.0
        rms[name] = np.sqrt(np.mean(r.error[sel] ** 2, axis=0))
    assert rms['plain'][2] > 2e-3, rms
    assert rms['mapped'][2] < 5e-4 and rms['mapped'][2] < 0.2 * rms['plain'][2], rms
    assert np.all(rms['mapped'] <= rms['plain'] * 1.05), rms


def test_body_torques_sends_the_body_torque_of_the_laws_euler_axis_command():
    """Stage body_torques: the law's per-axis torque u (nominal inertia times the Euler-angle
    acceleration it asks for) is sent as tau = J N(a) J^-1 u at the measured attitude, clipped
    to the torque limit; the law keeps u (u.<axis>); at a level attitude nothing changes."""
    from fo_control_ros.control.base import VehicleScale
    from fo_control_ros.models.kinematics import body_rates_from_euler_rates
    plain = make_controller('asc', defaults='code')
    mapped = make_controller('asc', {'stages': ['body_torques']}, defaults='code')
    J = np.array(VehicleScale.of(None).inertia)
    lim = np.array(plain.q['torque_limit'])
    xm = np.array([0.1, -0.05, 0.3, 0.2, 0.1, 0.8])
    for y in (np.zeros(3), np.array([0.6, -0.3, 1.0])):
        a = plain.step(0.0, y, np.zeros(3), xm, np.zeros(3))
        b = mapped.step(0.0, y, np.zeros(3), xm, np.zeros(3))
        u = np.array([a.diagnostics[f'u.{ax}'] for ax in AXES])
        assert np.allclose([b.diagnostics[f'u.{ax}'] for ax in AXES], u, atol=1e-15)
        want = np.clip(J * body_rates_from_euler_rates(y, u / J), -lim, lim)
        assert np.allclose(b.u, want, rtol=1e-12, atol=1e-15)
        assert np.allclose([b.diagnostics[f'tau_body.{ax}'] for ax in AXES], want, atol=1e-15)
        if not y.any():
            assert np.allclose(b.u, a.u, atol=1e-15)
        else:
            assert np.max(np.abs(b.u - a.u)) > 1e-3 * np.max(np.abs(a.u))
        plain.reset(), mapped.reset()
    with pytest.raises(ValueError, match="body_torques.*body_rates"):
        make_controller('dsac', {'scaling': 'none', 'stages': ['body_torques', 'body_rates']},
                        defaults='code')


def _adaptive_dz_stage(**over):
    q = {p.name: p.default for p in st.DeadZoneInverse.PARAMS}
    q.update(deadzone_adaptive=True, deadzone_b_r=[0.1] * 3, deadzone_smoothing=1e-4,
             deadzone_rate_weight=0.0, deadzone_gain=[2.0] * 3)
    q.update(over)
    return st.DeadZoneInverse(q, 1e-3, [0.03] * 3, [1.0] * 3)


@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_the_dead_zone_update_error_is_reduced_by_the_deadband_then_clipped(sign):
    # a positive command (right regressor 1), errors below, inside and beyond the band and the
    # limit: the break-point rate is gain * L * (sign(e) max(|e| - band, 0) clipped to the limit)
    e = sign * np.array([0.001, 0.003, 0.05])
    used = sign * np.array([0.0, 0.001, 0.004])
    for over, expect in (({}, e), ({'deadzone_error_deadband': 0.002,
                                    'deadzone_error_limit': 0.004}, used)):
        s = _adaptive_dz_stage(**over)
        u, y, r, xm = [0.5] * 3, [0.0] * 3, [0.0] * 3, list(e) + [0.0] * 3
        s.adapt(u, y, r, xm, [])                 # the first command sets the regressor
        before = s.estimates
        s.adapt(u, y, r, xm, [])
        step = s.estimates - before
        np.testing.assert_allclose(step[:, 1], 1e-3 * 2.0 * expect, rtol=1e-12, atol=1e-18)
        np.testing.assert_array_equal(step[:, 3], 0.0)     # the left break point is not engaged


def test_the_dead_zone_update_error_values_are_checked_and_retuned():
    c = make_controller('dsac', {'stages': ['deadzone_inverse'], 'deadzone_adaptive': True},
                        defaults='code')
    for name in ('deadzone_error_limit', 'deadzone_error_deadband'):
        with pytest.raises(ValueError, match=name):
            c.set_param(name, -0.1)
        c.set_param(name, 0.003)
        assert c.params()[name] == 0.003
    s = c._dza
    assert (s.elim, s.eband) == (0.003, 0.003)


def test_with_a_stages_list_deadzone_adaptive_only_chooses_the_inverse():
    # a file listing its stages with the adaptive inverse's values, and on top a layer listing
    # stages without it (config/body_rate.yaml on config/asc.yaml, merged by a node's overrides):
    # the list decides, the inverse's values go with it; without a list the earlier flag still
    # switches the adaptive inverse on
    base = {'stages': ['body_torques', 'deadzone_inverse'], 'deadzone_adaptive': True,
            'deadzone_gain': [4.0] * 3}
    merged = dict(base, stages=['body_rates'])
    assert st.translate(merged, 'asc')['stages'] == ['body_rates']
    assert st.overlay(base, merged, 'asc')['stages'] == ['body_rates']
    assert 'deadzone_gain' not in st.overlay(base, merged, 'asc')
    assert st.translate({'deadzone_adaptive': True}, 'asc')['stages'] == ['deadzone_inverse']
    assert st.overlay({'stages': ['gyro_bias']}, {'deadzone_adaptive': True},
                      'dsac')['stages'] == ['gyro_bias', 'deadzone_inverse']
