"""Plant options: every optional effect of the attitude plant, all off by default.

A plain mapping (a scenario's `plant:` section, or a dict in code) is validated by
`PlantOptions.from_dict(d, prefix='plant')`; errors name the key and the reason.

    actuator: full | ideal        full (default): torque saturation -> [dead zone] -> X mixer at
                                  the hover thrust -> rotor speed limits -> first-order motor lag
                                  (tau_up / tau_down) -> torque from the rotor speeds.
                                  ideal: applied torque = saturated [dead-zoned] command.
    thrust: N                     collective thrust held by the mixer (default mass * gravity)
    inertia_scale: s | [sx,sy,sz] true inertia s J (scalar) or D J D, D = diag(sqrt(s))
    dead_zone: {m_r, m_l, b_r, b_l, relative}
                                  source 003 eq. 3 on each axis' torque command (after saturation);
                                  each value a number or a list of 3; relative: true means b_r, b_l
                                  are fractions of the vehicle's torque limit
    input_delay: s                pure delay of the torque command (a multiple of dt)
    measurement_delay: s          pure delay of every measured quantity (a multiple of dt)
    gyro_noise: std | [3]         white noise on the measured body rates, rad/s per sample
    gyro_bias: [3]                constant bias on the measured body rates, rad/s
    angle_noise: std | [3]        white noise on the measured Euler angles, rad per sample
    seed: int                     seed of the noise generator (runs are deterministic)
    disturbances: list of         torque disturbances (N m) added to the rigid body, summed:
        {type: constant, torque: [3]}
        {type: sine, amplitude: [3], omega: rad/s, phase: rad (0)}
        {type: pulse, torque: [3], t0: s, duration: s}      the "hand push"
    events: list of {time: s, inertia_scale: s | [3]}       inertia change in flight (relative to
                                  the vehicle file, replaces inertia_scale from that time on)
    fractional: {alpha: (0, 1], memory: exact | soe}        fractional-order rigid body
                                  C D^alpha omega = J^-1(-omega x J omega + tau + tau_dist) on the
                                  FDE solver of fo_control_ros.fractional (alpha = 1 is the RK4
                                  model)
"""
from dataclasses import dataclass, field

import numpy as np

from .config import ConfigError, boolean, check_keys, choice, join, number, vector

KEYS = ('actuator', 'thrust', 'inertia_scale', 'dead_zone', 'input_delay', 'measurement_delay',
        'gyro_noise', 'gyro_bias', 'angle_noise', 'seed', 'disturbances', 'events', 'fractional')


@dataclass
class Disturbance:
    type: str
    torque: np.ndarray = None
    amplitude: np.ndarray = None
    omega: float = 0.0
    phase: float = 0.0
    t0: float = 0.0
    duration: float = 0.0

    def at(self, t: float):
        """Torque (tx, ty, tz) at time t, as floats."""
        if self.type == 'constant':
            return tuple(self.torque)
        if self.type == 'sine':
            s = np.sin(self.omega * t + self.phase)
            return tuple(self.amplitude * s)
        if self.t0 <= t < self.t0 + self.duration:
            return tuple(self.torque)
        return (0.0, 0.0, 0.0)


@dataclass
class Event:
    time: float
    inertia_scale: object


@dataclass
class PlantOptions:
    actuator: str = 'full'
    thrust: float | None = None
    inertia_scale: object = 1.0
    dead_zone: dict | None = None
    input_delay: float = 0.0
    measurement_delay: float = 0.0
    gyro_noise: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gyro_bias: np.ndarray = field(default_factory=lambda: np.zeros(3))
    angle_noise: np.ndarray = field(default_factory=lambda: np.zeros(3))
    seed: int = 0
    disturbances: list = field(default_factory=list)
    events: list = field(default_factory=list)
    fractional: dict | None = None

    @classmethod
    def from_dict(cls, d, prefix: str = 'plant') -> 'PlantOptions':
        if d is None:
            return cls()
        if isinstance(d, PlantOptions):
            return d
        check_keys(d, KEYS, prefix)
        k = lambda name: join(prefix, name)  # noqa: E731
        o = cls()
        if 'actuator' in d:
            o.actuator = choice(d['actuator'], k('actuator'), ('full', 'ideal'))
        if d.get('thrust') is not None:
            o.thrust = number(d['thrust'], k('thrust'), lo=0, lo_open=True)
        if 'inertia_scale' in d:
            o.inertia_scale = _scale(d['inertia_scale'], k('inertia_scale'))
        if d.get('dead_zone') is not None:
            o.dead_zone = _dead_zone(d['dead_zone'], k('dead_zone'))
        for name in ('input_delay', 'measurement_delay'):
            if name in d:
                setattr(o, name, number(d[name], k(name), lo=0, hi=10.0))
        for name in ('gyro_noise', 'angle_noise'):
            if name in d:
                setattr(o, name, vector(d[name], k(name), 3, lo=0, broadcast=True))
        if 'gyro_bias' in d:
            o.gyro_bias = vector(d['gyro_bias'], k('gyro_bias'), 3, broadcast=True)
        if 'seed' in d:
            o.seed = number(d['seed'], k('seed'), lo=0, integer=True)
        if d.get('disturbances') is not None:
            if not isinstance(d['disturbances'], list):
                raise ConfigError(k('disturbances'), 'must be a list')
            o.disturbances = [_disturbance(x, f'{k("disturbances")}[{i}]') for i,
                              x in enumerate(d['disturbances'])]
        if d.get('events') is not None:
            if not isinstance(d['events'], list):
                raise ConfigError(k('events'), 'must be a list')
            o.events = sorted((_event(x, f'{k("events")}[{i}]') for i,
                               x in enumerate(d['events'])),
                              key=lambda e: e.time)
        if d.get('fractional') is not None:
            f = d['fractional']
            check_keys(f, ('alpha', 'memory'), k('fractional'))
            if 'alpha' not in f:
                raise ConfigError(join(k('fractional'), 'alpha'), 'missing required key')
            o.fractional = {
                'alpha': number(f['alpha'], join(k('fractional'), 'alpha'), lo=0, hi=1,
                                lo_open=True),
                'memory': choice(f.get('memory', 'soe'), join(k('fractional'), 'memory'),
                                 ('exact', 'soe')),
            }
        return o


def _scale(value, key):
    if isinstance(value, (list, tuple)):
        return vector(value, key, 3, lo=0, lo_open=True)
    return number(value, key, lo=0, lo_open=True)


def _dead_zone(d, key):
    check_keys(d, ('m_r', 'm_l', 'b_r', 'b_l', 'relative'), key)
    out = {'relative': boolean(d.get('relative', False), join(key, 'relative'))}
    for name, default, lo, hi in (('m_r', 1.0, 0, None), ('m_l', 1.0, 0, None),
                                  ('b_r', 0.0, 0, None),
                                  ('b_l', 0.0, None, 0)):
        kk = join(key, name)
        value = d.get(name, default)
        out[name] = vector(value, kk, 3, lo=lo, hi=hi, lo_open=name.startswith('m'),
                           broadcast=True)
    if out['relative'] and (np.any(out['b_r'] >= 1) or np.any(out['b_l'] <= -1)):
        raise ConfigError(join(key, 'b_r'),
                          'relative break-points must lie in (-1, 1) (fractions of the torque '
                          'limit)')
    return out


def _disturbance(d, key):
    check_keys(d, ('type', 'torque', 'amplitude', 'omega', 'phase', 't0', 'duration'), key)
    typ = choice(d.get('type'), join(key, 'type'), ('constant', 'sine', 'pulse'))
    need = {'constant': ('torque',), 'sine': ('amplitude', 'omega'),
            'pulse': ('torque', 't0', 'duration')}[typ]
    allowed = {'constant': ('torque',), 'sine': ('amplitude', 'omega', 'phase'),
               'pulse': ('torque', 't0', 'duration')}[typ]
    for name in d:
        if name != 'type' and name not in allowed:
            raise ConfigError(join(key, name),
                              f'not used by a {typ} disturbance (uses {", ".join(allowed)})')
    for name in need:
        if name not in d:
            raise ConfigError(join(key, name), f'missing, required by a {typ} disturbance')
    out = Disturbance(type=typ)
    if 'torque' in d:
        out.torque = vector(d['torque'], join(key, 'torque'), 3)
    if 'amplitude' in d:
        out.amplitude = vector(d['amplitude'], join(key, 'amplitude'), 3)
    if 'omega' in d:
        out.omega = number(d['omega'], join(key, 'omega'))
    if 'phase' in d:
        out.phase = number(d['phase'], join(key, 'phase'))
    if 't0' in d:
        out.t0 = number(d['t0'], join(key, 't0'), lo=0)
    if 'duration' in d:
        out.duration = number(d['duration'], join(key, 'duration'), lo=0, lo_open=True)
    return out


def _event(d, key):
    check_keys(d, ('time', 'inertia_scale'), key)
    if 'time' not in d:
        raise ConfigError(join(key, 'time'), 'missing required key')
    if 'inertia_scale' not in d:
        raise ConfigError(key, 'an event must change something (inertia_scale)')
    return Event(time=number(d['time'], join(key, 'time'), lo=0),
                 inertia_scale=_scale(d['inertia_scale'], join(key, 'inertia_scale')))
