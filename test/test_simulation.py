"""Offline simulation: scenarios, the runner's step order and determinism, metrics on known signals."""
import math

import numpy as np
import pytest
import yaml

from fo_control_ros.control.base import ControlOutput
from fo_control_ros.models.config import ConfigError, available
from fo_control_ros.models.kinematics import euler_rates
from fo_control_ros.models.plant import AttitudePlant
from fo_control_ros.models.reference import ReferenceModel
from fo_control_ros.simulation.metrics import compute_metrics, format_table, settling_time
from fo_control_ros.simulation.runner import RunResult, run
from fo_control_ros.simulation.scenario import load_scenario

REQUIRED = ('thesis_tracking', 'tilt_recovery', 'steps', 'hand_push', 'inertia_change', 'robustness')


class PD:
    """A small local PD law with known inertia (test only), with a fake adaptive gain diagnostic."""
    NAME = 'pd'

    def __init__(self, kp=100.0, kd=20.0, J=(0.029125, 0.029125, 0.055225)):
        self.kp, self.kd, self.J = kp, kd, np.array(J)
        self.calls = []

    def reset(self):
        self.n = 0

    def step(self, t, y, y_rate, x_m, u_m):
        self.n += 1
        u = self.J * (self.kp * (x_m[:3] - y) + self.kd * (x_m[3:] - y_rate))
        return ControlOutput(u, {'K_p.roll': self.kp + 0.001 * self.n, 'e.roll': float(x_m[0] - y[0])})


# ---- scenarios ------------------------------------------------------------------------------
def test_required_scenarios_ship_and_load():
    names = available('scenarios')
    for n in REQUIRED:
        assert n in names
        s = load_scenario(n)
        assert s.dt == 1e-3 and s.n_steps == round(s.duration / s.dt)
        assert s.build_plant().t == 0.0
    s = load_scenario('thesis_tracking')
    assert s.duration == 20.0 and s.vehicle.name == 'iris'
    for t in (0.0, 1.3, 7.7):
        assert np.allclose(s.setpoint(t), [0.3 * math.sin(0.5 * t), 0.3 * math.sin(0.5 * t + 1), 0.6])
    r = load_scenario('robustness')
    p = r.build_plant()
    assert np.allclose(p.inertia, 2 * s.vehicle.inertia)
    assert np.allclose(p.dead_zone.b_r, 0.1 * p.torque_limit) and np.allclose(p.dead_zone.b_l, -0.1 * p.torque_limit)
    tilt = load_scenario('tilt_recovery')
    assert np.abs(tilt.build_plant().angles).max() > 0.1
    st = load_scenario('steps')
    assert st.setpoint(0.5)[0] == 0.0 and st.setpoint(1.0)[0] == 0.2 and st.setpoint(10.5)[0] == 0.0


def test_every_shipped_scenario_loads_and_builds():
    for n in available('scenarios'):
        s = load_scenario(n)
        assert s.name == n, f'{n}.yaml: name {s.name!r} differs from the file name'
        p, r = s.build_plant(), s.build_reference()
        assert np.array_equal(p.angles, s.initial_angles) and np.all(r.x_m == 0)
        assert s.description


GOOD = {'duration': 1.0, 'setpoint': {'roll': 0.1}}


@pytest.mark.parametrize('data,key,reason', [
    (dict(GOOD, durration=2.0), 'durration', 'unknown key'),
    ({'setpoint': {'roll': 0.1}}, 'duration', 'missing required key'),
    (dict(GOOD, duration=-1), 'duration', 'must be > 0'),
    (dict(GOOD, dt='fast'), 'dt', 'must be a number'),
    (dict(GOOD, setpoint={'rol': 0.1}), 'setpoint.rol', 'unknown key'),
    (dict(GOOD, setpoint={'roll': {'type': 'sine', 'amplitude': 0.1}}), 'setpoint.roll.omega', 'missing'),
    (dict(GOOD, setpoint={'roll': {'type': 'steps', 'times': [0, 2, 1], 'values': [0, 1, 2]}}),
     'setpoint.roll.times', 'strictly increasing'),
    (dict(GOOD, setpoint={'roll': {'type': 'wave'}}), 'setpoint.roll.type', 'must be one of'),
    (dict(GOOD, plant={'dead_zone': {'m_r': 1.0, 'm_x': 2}}), 'plant.dead_zone.m_x', 'unknown key'),
    (dict(GOOD, plant={'dead_zone': {'m_r': -1.0}}), 'plant.dead_zone.m_r', 'must be > 0'),
    (dict(GOOD, plant={'input_delay': 0.0005}), 'plant.input_delay', 'multiple of dt'),
    (dict(GOOD, plant={'events': [{'time': 1.0}]}), 'plant.events[0]', 'must change something'),
    (dict(GOOD, vehicle='no_such_vehicle'), 'vehicle', 'not found'),
    (dict(GOOD, initial={'angles': [0, 2.0, 0]}), 'initial.angles[1]', '|theta| < pi/2'),
    (dict(GOOD, reference={'alpha': 1.5}), 'reference.alpha', 'must be <= 1'),
    (dict(GOOD, host={'dead_zone_inverse': {'eps': 0.01}}), 'host.dead_zone_inverse', 'needs plant.dead_zone'),
])
def test_bad_scenario_refused_with_file_key_reason(tmp_path, data, key, reason):
    path = tmp_path / 'bad_scenario.yaml'
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as exc:
        load_scenario(str(path))
    msg = str(exc.value)
    assert msg.startswith(f'{path}: {key}: ') and reason in msg, msg


def test_scenario_with_bad_vehicle_file_names_the_vehicle_file(tmp_path):
    veh = tmp_path / 'v.yaml'
    veh.write_text(yaml.safe_dump({'mass': 1.0}))
    path = tmp_path / 's.yaml'
    path.write_text(yaml.safe_dump(dict(GOOD, vehicle=str(veh))))
    with pytest.raises(ConfigError, match=rf'^{veh}: inertia: missing required key'):
        load_scenario(str(path))


def test_not_yaml_and_not_mapping(tmp_path):
    p = tmp_path / 'x.yaml'
    p.write_text('duration: [1, 2\n')
    with pytest.raises(ConfigError, match='not valid YAML'):
        load_scenario(str(p))
    p.write_text('- 1\n- 2\n')
    with pytest.raises(ConfigError, match='top level must be a mapping'):
        load_scenario(str(p))
    with pytest.raises(FileNotFoundError, match='thesis_tracking'):
        load_scenario('no_such_scenario')


# ---- runner ---------------------------------------------------------------------------------
def test_runner_step_order_matches_manual_loop():
    s = load_scenario('thesis_tracking').with_duration(0.5)
    res = run(s, PD())
    plant = AttitudePlant(s.vehicle, s.dt, s.plant_options)
    ref = ReferenceModel(s.dt)
    c = PD()
    c.reset()
    for k in range(s.n_steps):
        tk = k * s.dt
        m = plant.measure()
        y, yr = m.angles, euler_rates(m.angles, m.body_rates)
        u_m, x_m = s.setpoint(tk), ref.x_m.copy()
        out = c.step(tk, y, yr, x_m, u_m)
        plant.step(out.u)
        ref.step(u_m)
        assert res.t[k] == tk
        assert np.array_equal(res.angles[k], y) and np.array_equal(res.y_rate[k], yr)
        assert np.array_equal(res.x_m[k], x_m) and np.array_equal(res.u_m[k], u_m)
        assert np.array_equal(res.u[k], out.u)
    assert len(res.t) == 500
    assert res.diagnostics['K_p.roll'][-1] == pytest.approx(100.5)


def test_runner_deterministic_with_noise_and_progress_bar():
    s = load_scenario('sensor_noise').with_duration(1.0)
    a = run(s, PD())
    b = run(s, PD(), progress=True)
    for name in ('angles', 'y_rate', 'x_m', 'u', 'true_angles', 'applied_torque'):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    # noise really reaches the controller: measured != true
    assert np.abs(a.angles - a.true_angles).max() > 1e-4


def test_pd_tracks_thesis_case_and_dead_zone_hurts_then_inverse_helps():
    s = load_scenario('thesis_tracking').with_duration(8.0)
    m = compute_metrics(run(s, PD()), t_from=3.0)
    assert np.all(m['rms'] < 1e-3) and m['finite']
    rob = compute_metrics(run(load_scenario('robustness').with_duration(8.0), PD()), t_from=3.0)
    comp = compute_metrics(run(load_scenario('robustness_compensated').with_duration(8.0), PD()), t_from=3.0)
    assert np.all(rob['rms'] > 5 * m['rms'])
    assert np.all(comp['rms'] < 0.2 * rob['rms'])


def test_runresult_from_arrays_validates_and_round_trips(tmp_path):
    n = 100
    t = np.arange(n) * 0.01
    z3 = np.zeros((n, 3))
    r = RunResult(t=t, angles=z3, y_rate=z3, x_m=np.zeros((n, 6)), u_m=z3, u=z3,
                  diagnostics={'K_e.roll': np.ones(n)}, name='bag')
    assert r.true_angles is None and np.array_equal(r.error, z3)
    path = r.save_npz(str(tmp_path / 'r.npz'))
    r2 = RunResult.load_npz(path)
    assert r2.name == 'bag' and np.array_equal(r2.diagnostics['K_e.roll'], np.ones(n))
    with pytest.raises(ValueError, match=r'x_m must have shape \(100, 6\)'):
        RunResult(t=t, angles=z3, y_rate=z3, x_m=z3, u_m=z3, u=z3)


# ---- metrics --------------------------------------------------------------------------------
def test_metrics_on_known_signals():
    """e = A sin(w t) on whole periods, u = c: RMS A/sqrt2, IAE 4A/w per period... (analytic)."""
    dt, T, A, w, c = 1e-3, 10.0, 0.2, 2 * math.pi, 0.5
    t = np.arange(round(T / dt) + 1) * dt
    ym = np.zeros((len(t), 6))
    e = A * np.sin(w * t)
    ang = np.column_stack([-e, -2 * e, np.zeros_like(t)])     # e = y_m - angle
    u = np.column_stack([np.full_like(t, c), -np.full_like(t, 2 * c), np.zeros_like(t)])
    r = RunResult(t=t, angles=ang, y_rate=np.zeros_like(ang), x_m=ym, u_m=np.zeros_like(ang), u=u,
                  diagnostics={'K_x.roll': np.linspace(0, 3, len(t)), 'other': np.ones(len(t))})
    m = compute_metrics(r, t_from=0.0)
    assert m['rms'][0] == pytest.approx(A / math.sqrt(2), rel=1e-3)
    assert m['rms'][1] == pytest.approx(2 * A / math.sqrt(2), rel=1e-3)
    assert m['iae'][0] == pytest.approx(T * 2 * A / math.pi, rel=1e-5)      # mean |sin| = 2/pi
    # ITAE = int_0^T t A |sin(2 pi t)| dt = A * sum over periods = A T^2 / pi
    assert m['itae'][0] == pytest.approx(A * T ** 2 / math.pi, rel=1e-4)
    assert m['max_abs_e'][0] == pytest.approx(A, rel=1e-6)
    assert m['effort'][0] == pytest.approx(c ** 2 * T, rel=1e-12)
    assert m['effort'][1] == pytest.approx(4 * c ** 2 * T, rel=1e-12)
    assert m['max_abs_u'][1] == pytest.approx(2 * c)
    assert m['rms'][2] == 0 and m['final_gains'] == {'K_x.roll': 3.0}
    # window: only t >= 5 s
    m5 = compute_metrics(r, t_from=5.0)
    assert m5['effort'][0] == pytest.approx(c ** 2 * 5.0, rel=1e-12)
    assert m5['itae'][0] == pytest.approx(A * (T ** 2 - 25) / math.pi, rel=1e-4)
    table = format_table({'known': m})
    assert 'known' in table and '0.1414' in table and 'K_x 3.0000' in table
    with pytest.raises(ValueError, match='after the end'):
        compute_metrics(r, t_from=20.0)


def test_settling_time_of_exponential():
    t = np.arange(0, 10, 1e-3)
    e = np.exp(-t)
    assert settling_time(t, e, 0.02) == pytest.approx(math.log(50), abs=1.1e-3)
    assert math.isnan(settling_time(t, np.ones_like(t), 0.5))
    assert settling_time(t, 0.1 * e, 0.5) == 0.0
    diverged = e.copy()
    diverged[-10:] = np.nan
    assert math.isnan(settling_time(t, diverged, 0.02))


def test_settling_band_from_initial_error():
    """Regulation (y_m = 0) from e(0) = 0.4: band = 2 % of 0.4 -> settles at ln(50) for e = 0.4 e^-t."""
    t = np.arange(0, 10, 1e-3)
    e = 0.4 * np.exp(-t)
    ang = np.column_stack([-e, -e, -e])
    z = np.zeros_like(ang)
    r = RunResult(t=t, angles=ang, y_rate=z, x_m=np.zeros((len(t), 6)), u_m=z, u=z)
    m = compute_metrics(r, t_from=0.0)
    assert np.allclose(m['settling'], math.log(50), atol=1.1e-3)


def test_diagnostics_histories_with_changing_keys_and_non_numbers():
    class Odd(PD):
        def step(self, t, y, y_rate, x_m, u_m):
            out = super().step(t, y, y_rate, x_m, u_m)
            d = {'K_a.roll': float(self.n), 'mode': 'tracking'}
            if self.n > 10:
                d['late'] = 2.0 * self.n
            return ControlOutput(out.u, d)

    s = load_scenario('thesis_tracking').with_duration(0.05)
    r = run(s, Odd())
    assert np.array_equal(r.diagnostics['K_a.roll'], np.arange(1, 51))
    late = r.diagnostics['late']
    assert np.all(np.isnan(late[:10])) and np.array_equal(late[10:], 2.0 * np.arange(11, 51))
    assert 'mode' not in r.diagnostics
