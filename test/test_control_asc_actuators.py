"""config/asc_actuators.yaml: ASC on the full actuator chain (mixer, rotor limits, motor lag).

For every shipped scenario with `actuator: full` the set must stay bounded and track (bounds below,
each a few times the measured value in the file's comments), and on hand_push and steps it must be at
least as good as the fixed PID. The PFC of the set must pass the minimum-phase check (eq. 2.26) for
both motor time constants, and the fixed-gain closed loop it is designed around must be damped.
"""
import glob
import os
from dataclasses import replace

import numpy as np
import pytest

from fo_control_ros.control import load_params, make_controller
from fo_control_ros.models.pfc import axis_plant, check_minimum_phase, FirstOrderPFC
from fo_control_ros.paths import share_path
from fo_control_ros.simulation.metrics import compute_metrics
from fo_control_ros.simulation.runner import run
from fo_control_ros.simulation.scenario import load_scenario

# scenario -> (RMS bound after t_from per axis, max|e| bound after t_from, max|e| bound over the whole run)
BOUNDS = {
    'steps': (3e-3, 2e-2, 2e-2),
    'tilt_recovery': (1e-3, 3e-3, 0.45),        # whole run: starts at the 0.4 rad initial tilt
    'hand_push': (3e-2, 0.15, 0.15),
    'inertia_change': (1e-3, 2e-3, 2e-2),
    'sensor_noise': (2e-3, 6e-3, 2e-2),
    # pushes of 40-50 % of the torque limit: RMS measured 1.5e-2 / 8.6e-3 / 4.1e-3, max|e| 0.15
    # (PID 3.9e-2 / 2.0e-2 / 1.0e-2, max|e| 0.35)
    'hard_maneuver': (2e-2, 0.2, 0.3),
}


def _params():
    return load_params('asc', path=share_path('config', 'asc_actuators.yaml'))


@pytest.fixture(scope='module')
def runs():
    out = {}
    for name in BOUNDS:
        sc = load_scenario(name)
        out[('asc', name)] = run(sc, make_controller('asc', _params(), dt=sc.dt))
    for name in ('hand_push', 'steps'):
        sc = load_scenario(name)
        out[('pid', name)] = run(sc, make_controller('pid', dt=sc.dt))
    rows = []
    for (ctrl, name), r in out.items():
        m = compute_metrics(r, t_from=load_scenario(name).t_from)
        rows.append(f'{ctrl:4s} {name:15s} RMS ' + ' '.join(f'{v:.2e}' for v in m['rms']) +
                    '  max|e| ' + ' '.join(f'{v:.2e}' for v in m['max_abs_e']))
    print('\n' + '\n'.join(rows))
    return out


def _t_from(name):
    return load_scenario(name).t_from


def test_shipped_full_actuator_scenarios_are_covered():
    full = set()
    for path in glob.glob(share_path('sim', 'scenarios', '*.yaml')):
        sc = load_scenario(path)
        if sc.plant_options.actuator == 'full':
            full.add(os.path.splitext(os.path.basename(path))[0])
    assert full == set(BOUNDS)


def test_pfc_minimum_phase_and_damped_fixed_gain_loop():
    p = _params()
    for j, J in enumerate(p['nominal_inertia']):
        D, s0 = p['pfc_D'][j], p['pfc_s0'][j]
        for tau in (0.0125, 0.025):
            pfc = FirstOrderPFC(D, s0, 1e-3)
            z = check_minimum_phase(axis_plant(J, tau), pfc.state_space())
            assert len(z) == 3 and np.all(z.real < 0)
            b = 1.0 / J
            den = np.polymul(np.polymul([1.0, 0.0, 0.0], [tau, 1.0]), [1.0, s0])
            num = np.polyadd([b, b * s0], D * s0 * np.polymul([1.0, 0.0, 0.0], [tau, 1.0]))
            k0 = p['k_i0_e'][j] + p['k_i0_s'][j]
            bound = p['gain_bound_e'][j] + p['gain_bound_s'][j]
            for K in (0.5 * k0, k0, bound):                 # u = K e_a over the gains the set can reach
                poles = np.roots(np.polyadd(den, K * num))
                zeta = np.min(-poles.real / np.abs(poles))
                assert zeta > 0.1, (j, tau, K, poles)


@pytest.mark.parametrize('name', list(BOUNDS))
def test_asc_actuator_set_bounded_and_tracks(runs, name):
    r = runs[('asc', name)]
    rms_b, max_b, max_all_b = BOUNDS[name]
    e = r.error
    assert np.all(np.isfinite(e)) and np.all(np.isfinite(r.u))
    m = compute_metrics(r, t_from=_t_from(name))
    assert m['faults'] == 0
    assert np.all(m['rms'] < rms_b), (name, m['rms'])
    assert np.all(m['max_abs_e'] < max_b), (name, m['max_abs_e'])
    assert np.max(np.abs(e)) < max_all_b, (name, np.max(np.abs(e), axis=0))
    # safeguards hold: torque within the per-axis limit, integral gains inside their projection bounds
    p = _params()
    assert np.all(np.abs(r.u) <= np.asarray(p['torque_limit']) + 1e-9)
    for comp, key in (('e', 'K_Ie'), ('s', 'K_Is'), ('u', 'K_Iu')):
        for j, axis in enumerate(('roll', 'pitch', 'yaw')):
            assert np.max(np.abs(r.diagnostics[f'{key}.{axis}'])) <= p[f'gain_bound_{comp}'][j] + 1e-9


@pytest.mark.parametrize('name', ['hand_push', 'steps'])
def test_asc_actuator_set_at_least_as_good_as_pid(runs, name):
    ma = compute_metrics(runs[('asc', name)], t_from=_t_from(name))
    mp = compute_metrics(runs[('pid', name)], t_from=_t_from(name))
    # measured: hand_push RMS ~0.37-0.52 x PID per axis, max|e| 0.086 vs 0.23 rad; steps RMS ~0.3-0.46 x PID
    assert np.all(ma['rms'] <= mp['rms']), (ma['rms'], mp['rms'])
    assert np.max(ma['max_abs_e']) <= np.max(mp['max_abs_e']), (ma['max_abs_e'], mp['max_abs_e'])


def _modified(name, lag_scale=1.0, **plant):
    sc = load_scenario(name)
    veh = replace(sc.vehicle, tau_up=sc.vehicle.tau_up * lag_scale, tau_down=sc.vehicle.tau_down * lag_scale)
    return replace(sc, vehicle=veh, plant_options=replace(sc.plant_options, **plant))


# (label, scenario, parameter overrides, RMS bound, max|e| bound after t_from); measured values in
# config/asc_actuators.yaml: 1.0e-3/6.5e-3, 1.4e-2/0.10, 1.4e-3/5.6e-3, 4.1e-3/1.5e-2
ROBUST = [
    ('steps, motor lag x2', lambda: _modified('steps', lag_scale=2.0), {}, 3e-3, 2e-2),
    ('hand_push, inertia x2', lambda: _modified('hand_push', inertia_scale=2.0), {}, 3e-2, 0.2),
    ('steps, 10 + 5 ms delay', lambda: _modified('steps', measurement_delay=0.010, input_delay=0.005), {}, 4e-3, 2e-2),
    ('steps, 20 + 10 ms delay, high-latency variant',
     lambda: _modified('steps', measurement_delay=0.020, input_delay=0.010), {'pfc_D': [0.3, 0.3, 0.3]}, 1e-2, 4e-2),
]


@pytest.mark.parametrize('label,make,over,rms_b,max_b', ROBUST, ids=[c[0] for c in ROBUST])
def test_asc_actuator_set_robustness_claims(label, make, over, rms_b, max_b):
    sc = make()
    p = _params()
    p.update(over)
    r = run(sc, make_controller('asc', p, dt=sc.dt))
    m = compute_metrics(r, t_from=sc.t_from)
    print(f'\n{label}: RMS ' + ' '.join(f'{v:.2e}' for v in m['rms']) + '  max|e| ' +
          ' '.join(f'{v:.2e}' for v in m['max_abs_e']))
    assert np.all(np.isfinite(r.error))
    assert np.all(m['rms'] < rms_b), (label, m['rms'])
    assert np.all(m['max_abs_e'] < max_b), (label, m['max_abs_e'])


def test_asc_actuator_set_flies_the_sitl_vehicle_over_mavlink():
    """Torque mode through the SITL vehicle and the bridge over UDP on 127.0.0.1, lockstep, 250 Hz
    (the controller runs at the telemetry rate). Measured: hand_push max|e| 0.085 rad (pid 0.23),
    steps 5.4e-3 rad after 1 s (pid 7.5e-3)."""
    from fo_control_ros.mavlink.flight import fly_loopback
    rate = 250.0
    peaks = {}
    for scen, name in (('hand_push', 'asc'), ('hand_push', 'pid'), ('steps', 'asc')):
        sc = load_scenario(scen)
        c = make_controller(name, _params() if name == 'asc' else None, dt=1.0 / rate)
        fr = fly_loopback(sc, c, mode='torque', control_rate=rate, lockstep=True, log=lambda *a: None)
        assert len(fr.t) >= int(sc.duration * rate)
        e = fr.x_m[:, :3] - fr.angles
        assert np.all(np.isfinite(e))
        # whole flight: the pushes act on the vehicle clock, whose start against the flight varies
        w = fr.t >= (sc.t_from if scen == 'steps' else 0.0)
        peaks[(scen, name)] = np.max(np.abs(e[w]))
        print(f'\nSITL {scen} {name}: RMS ' + ' '.join(f'{v:.2e}' for v in np.sqrt(np.mean(e[w] ** 2, axis=0))) +
              f'  max|e| {peaks[(scen, name)]:.3e}')
    assert peaks[('hand_push', 'asc')] < 0.15
    assert peaks[('hand_push', 'asc')] <= peaks[('hand_push', 'pid')]
    assert peaks[('steps', 'asc')] < 2e-2
