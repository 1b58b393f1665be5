"""Maneuvers and perturbations of the experiments, each defined once, as data.

A cell's scenario is a maneuver (a setpoint builder: 'thesis', 'hard') flown for `duration` s on an
actuator model, transformed by zero or more named perturbations ('inertia_x2',
'disturbance_10&input_delay_20ms', ...). A perturbation is a Perturbation record: what it does
to the scenario dict, in plain fields; quantities that depend on the cell are given relative to
what they depend on and resolved here, once:

    set         dotted scenario-dict keys (plant.inertia_scale, plant.input_delay, vehicle, ...);
                delays are rounded to a multiple of the step
    scale       {motor_lag: k}: the vehicle's motor time constants times k (the plant only)
    frequency   k: the maneuver built with every reference frequency times k
    dead_zone   {m_r, m_l, b_r, b_l}: break points as fractions of the nominal run's peak |u| per
                axis (peak_u, from the cell's nominal run)
    torques     torque disturbances (plant.disturbances entries) whose `torque` / `amplitude` is a
                fraction per axis of `of`: 'limit' (the flown vehicle's torque limit) or 'push'
                (the Iris limit times J / J_iris: the same angular acceleration on any vehicle);
                `t0` in s, or 'NN%' of the run; duration 'rest' (to the end of the run);
                omega 'quarter' (a quarter period over the run: a slow ramp from 0)
    events      plant.events entries (time in s or 'NN%')
    setpoint    per-axis setpoint entries replacing the maneuver's (times in s or 'NN%')

Campaign files name these perturbations (`apply: [disturbance_10]`) and the robustness table flies
them; docs/robustness.md lists them (generated from this table).
"""
import copy
import math
from dataclasses import dataclass, field, replace

import numpy as np

from fo_control_ros.models.config import ConfigError


@dataclass(frozen=True)
class Perturbation:
    description: str
    family: str                # combinations pair perturbations of different families only
    set: dict = field(default_factory=dict)
    scale: dict = field(default_factory=dict)
    frequency: float = 1.0
    dead_zone: dict | None = None
    torques: tuple = ()
    events: tuple = ()
    setpoint: dict = field(default_factory=dict)


def _const(frac, t0, of='limit'):
    return {'type': 'pulse', 'of': of, 'torque': list(frac), 't0': t0, 'duration': 'rest'}


_P = Perturbation
PERTURBATIONS = {
    'nominal': _P('nominal Iris', 'none'),
    'inertia_x0.5': _P('true inertia 0.5 J', 'inertia', set={'plant.inertia_scale': 0.5}),
    'inertia_x2': _P('true inertia 2 J', 'inertia', set={'plant.inertia_scale': 2.0}),
    'inertia_asym': _P('true inertia x1.5 roll, x0.7 pitch, x1 yaw', 'inertia',
                       set={'plant.inertia_scale': [1.5, 0.7, 1.0]}),
    'payload_x1.5': _P('payload pick-up: true inertia x1.5 from t = 10 s', 'inertia',
                       events=({'time': 10.0, 'inertia_scale': 1.5},)),
    'motor_lag_x2': _P('motor time constants x2 (full model only acts)', 'lag',
                       scale={'motor_lag': 2.0}),
    'input_delay_10ms': _P('input delay 10 ms', 'delay', set={'plant.input_delay': 0.01}),
    'input_delay_20ms': _P('input delay 20 ms', 'delay', set={'plant.input_delay': 0.02}),
    'input_delay_30ms': _P('input delay 30 ms', 'delay', set={'plant.input_delay': 0.03}),
    'dead_zone': _P('asymmetric dead zone, break points 20 % / -50 % of nominal peak |u|, slopes '
                    '1.05', 'dead_zone',
                    dead_zone={'m_r': 1.05, 'm_l': 1.05, 'b_r': 0.2, 'b_l': -0.5}),
    'dead_zone_sym': _P('symmetric dead zone, break points +-30 % of nominal peak |u|, slopes 1',
                        'dead_zone', dead_zone={'m_r': 1.0, 'm_l': 1.0, 'b_r': 0.3, 'b_l': -0.3}),
    'gyro_noise_bias': _P('gyro noise 0.02 rad/s per sample, bias (0.01, -0.01, 0.005) rad/s',
                          'sensor', set={'plant.gyro_noise': 0.02,
                                         'plant.gyro_bias': [0.01, -0.01, 0.005],
                                         'plant.seed': 1}),
    'ref_freq_x1.5': _P('reference frequencies x1.5', 'freq', frequency=1.5),
    'ref_freq_x2': _P('reference frequencies x2', 'freq', frequency=2.0),
    'ref_freq_x2.5': _P('reference frequencies x2.5', 'freq', frequency=2.5),
    'ref_freq_x3': _P('reference frequencies x3', 'freq', frequency=3.0),
    'step_0.8': _P('large-angle roll step: the roll reference steps to 0.8 rad at 40 % of the run',
                   'step', setpoint={'roll': {'type': 'steps', 'times': [0.0, '40%'],
                                              'values': [0.0, 0.8]}}),
    'hand_push': _P('extra hand pushes (pulses of 25-35 % of the torque limit)', 'push',
                    torques=({'type': 'pulse', 'of': 'push', 'torque': [0.35, 0.0, 0.0],
                              't0': '70%', 'duration': 0.2},
                             {'type': 'pulse', 'of': 'push', 'torque': [0.0, -0.3, 0.25],
                              't0': '70%+1.5', 'duration': 0.2})),
    'disturbance_5': _P('constant torque of 5 % of the torque limit on every axis from t = 8 s',
                        'disturbance', torques=(_const([0.05] * 3, 8.0),)),
    'disturbance_10': _P('constant torque of 10 % of the torque limit on every axis from t = 8 s',
                         'disturbance', torques=(_const([0.10] * 3, 8.0),)),
    'disturbance_15': _P('constant torque of 15 % of the torque limit on every axis from t = 8 s',
                         'disturbance', torques=(_const([0.15] * 3, 8.0),)),
    'disturbance_ramp': _P('slow disturbance ramp: a quarter sine from 0 at t = 0 to 10 % of the '
                           'torque limit on every axis at the end of the run', 'disturbance',
                           torques=({'type': 'sine', 'of': 'limit', 'amplitude': [0.1] * 3,
                                     'omega': 'quarter'},)),
    'crazyflie': _P('Crazyflie vehicle, same references (ratio to the Iris nominal)', 'vehicle',
                    set={'vehicle': 'crazyflie'}),
}
# perturbations of the robustness table flown alone (nominal is its own pass)
SINGLE = tuple(k for k in PERTURBATIONS if k != 'nominal')
# the corner of the delay and lag envelope the adaptive controllers are designed for (30 ms, twice
# the motor lag): the table flies it on the full actuator model whatever the worst pairs are
ENVELOPE_CORNER = 'input_delay_30ms&motor_lag_x2'
# the perturbations whose resolution needs the nominal run's peak |u|
NEEDS_PEAK = tuple(k for k, p in PERTURBATIONS.items() if p.dead_zone is not None)


def thesis_setpoint(k=1.0, duration=20.0):
    """The thesis references: sines on roll and pitch, yaw held; k scales the frequencies."""
    return {'roll': {'type': 'sine', 'amplitude': 0.3, 'omega': 0.5 * k},
            'pitch': {'type': 'sine', 'amplitude': 0.3, 'omega': 0.5 * k, 'phase': 1.0},
            'yaw': 0.6}


def hard_setpoint(k=1.0, duration=20.0):
    """Steps and faster sines (sim/scenarios/hard_maneuver.yaml); k scales the frequencies."""
    period = 4.0 / k
    times = [0.0] + [1.0 + i * period / 2 for i in range(int(duration * k / 2) + 1)]
    vals = [0.0] + [0.35 * (1 if i % 2 == 0 else -1) for i in range(len(times) - 1)]
    return {'roll': {'type': 'steps', 'times': times, 'values': vals},
            'pitch': {'type': 'sine', 'amplitude': 0.3, 'omega': 2.0 * k, 'phase': 0.5},
            'yaw': {'type': 'sine', 'amplitude': 0.4, 'omega': 1.0 * k}}


# the reference model bounds the angular acceleration (~2 rad/s^2 per rad), so the torque share of
# the hard maneuver comes from rejecting pushes of 40-50 % of the torque limit at 40 % of the run
MANEUVERS = {
    'thesis': (thesis_setpoint, ()),
    'hard': (hard_setpoint,
             ({'type': 'pulse', 'of': 'push', 'torque': [0.5, 0.0, 0.0], 't0': '40%',
               'duration': 0.2},
              {'type': 'pulse', 'of': 'push', 'torque': [0.0, -0.4, 0.4], 't0': '40%+1.5',
               'duration': 0.2})),
}


def push_scale(vehicle):
    """Per-axis torque of a push of 'one Iris torque limit' on this vehicle: the Iris limit times
    J / J_iris, i.e. the same angular acceleration (the Crazyflie's limit is 6x the Iris's in
    angular acceleration; a push of a fraction of its own limit would be a 6x harder push)."""
    from fo_control_ros.models.vehicle import load_vehicle
    iris = load_vehicle('iris')
    return [float(L * j / ji) for L, j, ji in zip(iris.torque_limit, np.diag(vehicle.inertia),
                                                  np.diag(iris.inertia))]


def _time(value, duration):
    """Seconds, 'NN%' of the run, or 'NN%+S' (a fraction of the run plus S seconds)."""
    if isinstance(value, str):
        frac, _, plus = value.partition('+')
        return float(frac.rstrip('%')) / 100.0 * duration + (float(plus) if plus else 0.0)
    return float(value)


def resolve_torque(entry, vehicle, duration):
    """A plant.disturbances entry from a relative one (see the module docstring)."""
    d = {k: v for k, v in entry.items() if k != 'of'}
    of = entry.get('of')
    if of is not None:
        ref = {'limit': lambda: [float(x) for x in vehicle.torque_limit],
               'push': lambda: push_scale(vehicle)}[of]()
        for key in ('torque', 'amplitude'):
            if key in d:
                d[key] = [f * r for f, r in zip(d[key], ref)]
    if 't0' in d:
        d['t0'] = _time(d['t0'], duration)
    if d.get('duration') == 'rest':
        d['duration'] = max(duration - d.get('t0', 0.0), 0.0) + 1.0
    if d.get('omega') == 'quarter':
        d['omega'] = math.pi / (2.0 * duration)
    return d


def parse(name):
    """'a&b' -> [Perturbation, ...]; ValueError naming the unknown part."""
    out = []
    for p in str(name).split('&'):
        if p not in PERTURBATIONS:
            raise ValueError(f'perturbation {p!r} unknown; accepted: {", ".join(PERTURBATIONS)} '
                             f'or a&b')
        out.append(PERTURBATIONS[p])
    return out


def maneuver_dict(maneuver, duration=20.0, dt=1e-3, model='full', t_from=None, name=None):
    """The nominal scenario dict of a table maneuver on an actuator model, not yet built: its
    setpoint and pushes are made by apply_perturbations (or apply_scale), with the perturbations'
    frequency factor and vehicle and the dict's duration at that time (campaign overrides
    included)."""
    if maneuver not in MANEUVERS:
        raise ValueError(f'maneuver {maneuver!r} unknown; accepted: {", ".join(MANEUVERS)}')
    duration = float(duration)
    return {'name': name or f'{maneuver}/{model}', 'duration': duration, 'dt': float(dt),
            'vehicle': 'iris', '_maneuver': maneuver, 'plant': {'actuator': model},
            'metrics': {'t_from': float(min(5.0, duration / 2) if t_from is None else t_from)}}


def _build_maneuver(data, perts):
    """Setpoint and pushes of a maneuver dict (maneuver_dict), built with the perturbations'
    frequency factor (every reference frequency times k, the step count with it) for the vehicle
    the cell flies; its motor lag then acts on either actuator model (apply_scale)."""
    from fo_control_ros.models.vehicle import load_vehicle
    maneuver = data.pop('_maneuver')
    if maneuver not in MANEUVERS:
        raise ConfigError('_maneuver', f'maneuver {maneuver!r} unknown; accepted: '
                                       f'{", ".join(MANEUVERS)}')
    k = float(np.prod([p.frequency for p in perts]))
    duration = float(data['duration'])
    build, pushes = MANEUVERS[maneuver]
    data['setpoint'] = build(k, duration)
    plant = data.setdefault('plant', {})
    vehicle = load_vehicle(data.get('vehicle', 'iris'))
    plant['disturbances'] = [resolve_torque(x, vehicle, duration) for x in pushes] + list(
        plant.get('disturbances') or [])
    data['_lag_any_model'] = True


def apply_perturbations(data, perturbation, peak_u=None, frequency=True):
    """A copy of the scenario dict `data` with the named perturbations ('a&b') applied, in order.
    A frequency factor goes to '_scale.frequency' (apply_scale) unless frequency is False or the
    dict is a table maneuver (maneuver_dict: built here with it); a motor-lag factor to
    '_scale.motor_lag'."""
    from fo_control_ros.models.vehicle import load_vehicle
    perts = parse(perturbation)
    names = str(perturbation).split('&')
    data = copy.deepcopy(data)
    duration, dt = float(data['duration']), float(data.get('dt', 1e-3))
    for p in perts:
        if 'vehicle' in p.set:
            data['vehicle'] = p.set['vehicle']
    if '_maneuver' in data:
        _build_maneuver(data, perts)
        frequency = False
    vehicle = load_vehicle(data.get('vehicle', 'iris'))
    plant = data.setdefault('plant', {})
    for name, p in zip(names, perts):
        for key, v in p.set.items():
            if key == 'vehicle':
                continue
            if key in ('plant.input_delay', 'plant.measurement_delay'):
                v = round(float(v) / dt) * dt
            head, _, tail = key.partition('.')
            data.setdefault(head, {})[tail] = copy.deepcopy(v)
        if p.dead_zone is not None:
            if peak_u is None:
                raise ValueError(f"perturbation {name} needs peak_u (the nominal run's peak |u| "
                                 f'per axis)')
            dz = p.dead_zone
            plant['dead_zone'] = {'m_r': dz['m_r'], 'm_l': dz['m_l'],
                                  'b_r': [dz['b_r'] * float(x) for x in peak_u],
                                  'b_l': [dz['b_l'] * float(x) for x in peak_u]}
        if p.torques:
            plant['disturbances'] = list(plant.get('disturbances') or []) + [
                resolve_torque(x, vehicle, duration) for x in p.torques]
        if p.events:
            plant['events'] = [dict(e, time=_time(e['time'], duration)) for e in p.events]
        for axis, sp in p.setpoint.items():
            sp = copy.deepcopy(sp)
            if 'times' in sp:
                sp['times'] = [_time(x, duration) for x in sp['times']]
            data.setdefault('setpoint', {})[axis] = sp
        scale = dict(p.scale)
        if frequency and p.frequency != 1.0:
            scale['frequency'] = p.frequency * data.get('_scale', {}).get('frequency', 1.0)
        for key, v in scale.items():
            data.setdefault('_scale', {})[key] = v
    return data


def cell_scenario_dict(maneuver, perturbation='nominal', duration=20.0, dt=1e-3, model='full',
                       t_from=None, peak_u=None):
    """The scenario dict of a table cell: its maneuver (maneuver_dict), apply_perturbations."""
    parse(perturbation)
    return apply_perturbations(
        maneuver_dict(maneuver, duration, dt, model, t_from, name=f'{maneuver}/{perturbation}'),
        perturbation, peak_u)


def apply_scale(data, strict=True):
    """The Scenario of a scenario dict with a '_scale' section: {frequency: k} (every sine omega
    times k, every step time over k) and {motor_lag: k} (the vehicle's tau_up, tau_down times k,
    full actuator model only, unless not strict: the table flies motor_lag_x2 on the ideal model
too, where it does not act). ConfigError names the key."""
    from fo_control_ros.models.config import number
    from fo_control_ros.simulation.scenario import scenario_from_dict
    if '_maneuver' in data:
        data = apply_perturbations(data, 'nominal')
    data = dict(data)
    # a table maneuver flies motor_lag_x2 on the ideal model too, where it does not act
    strict = strict and not data.pop('_lag_any_model', False)
    scale = data.pop('_scale', None) or {}
    if 'frequency' in scale:
        k = number(scale['frequency'], 'scale.frequency', lo=0, lo_open=True)
        sp = {}
        for axis, v in (data.get('setpoint') or {}).items():
            if isinstance(v, dict) and v.get('type') == 'sine' and 'omega' in v:
                v = dict(v, omega=v['omega'] * k)
            elif (isinstance(v, dict) and v.get('type') == 'steps'
                  and isinstance(v.get('times'), list)):
                v = dict(v, times=[t / k for t in v['times']])
            sp[axis] = v
        data['setpoint'] = sp
    s = scenario_from_dict(data, name=str(data.get('name', 'scenario')))
    if 'motor_lag' in scale:
        k = number(scale['motor_lag'], 'scale.motor_lag', lo=0, lo_open=True)
        if strict and s.plant_options.actuator != 'full':
            raise ConfigError('scale.motor_lag',
                              'needs plant.actuator: full (the ideal actuator has no motor lag)')
        s = replace(s, vehicle=replace(s.vehicle, tau_up=s.vehicle.tau_up * k,
                                       tau_down=s.vehicle.tau_down * k))
    return s


def cell_scenario(maneuver, perturbation='nominal', duration=20.0, dt=1e-3, model='full',
                  t_from=None, peak_u=None):
    """The Scenario of a table cell (cell_scenario_dict, then apply_scale)."""
    return apply_scale(cell_scenario_dict(maneuver, perturbation, duration, dt, model, t_from,
                                          peak_u))
