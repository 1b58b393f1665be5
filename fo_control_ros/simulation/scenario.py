"""Scenarios (sim/scenarios/*.yaml): duration, step, vehicle, initial state, setpoint, plant
options.

File layout (every key but `duration` optional; unknown keys are refused):

    name: thesis_tracking
    description: text
    duration: 20.0                 s
    dt: 0.001                      s (1 kHz default)
    vehicle: iris                  a name in sim/vehicles/ or a path
    initial: {angles: [3], body_rates: [3]}           rad, rad/s (default 0)
    setpoint:                      u_m per axis roll / pitch / yaw (default 0), each one of
      roll: 0.1                                            constant
      pitch: {type: sine, amplitude: 0.3, omega: 0.5, phase: 1.0, offset: 0.0}
      yaw: {type: steps, times: [0, 5], values: [0.0, 0.5]}   piecewise constant from each time
    reference: {alpha: 1.0, memory: soe}       reference-model order (alpha < 1: thesis eq. 2.30)
    plant: {...}                   fo_control_ros.models.options.PlantOptions (actuator,
                                   dead_zone, ...)
    host: {dead_zone_inverse: {eps: 0.01}}     the smooth inverse of the plant's dead zone in front
                                   of the controller output (source 003 eqs 4-5)
    metrics: {t_from: 5.0}         start of the metrics window (s)

Errors name the file, the key path and the reason (ConfigError, a ValueError).
"""
import math
from dataclasses import dataclass, field, replace

import numpy as np

from fo_control_ros.models.config import (ConfigError, check_keys, choice, join, load_yaml, number,
                                          resolve, vector)
from fo_control_ros.models.options import PlantOptions
from fo_control_ros.models.plant import AttitudePlant
from fo_control_ros.models.reference import ReferenceModel
from fo_control_ros.models.vehicle import Vehicle, load_vehicle

AXES = ('roll', 'pitch', 'yaw')
KEYS = ('name', 'description', 'duration', 'dt', 'vehicle', 'initial', 'setpoint', 'reference',
        'plant',
        'host', 'metrics')


@dataclass
class AxisSetpoint:
    type: str = 'constant'
    value: float = 0.0
    amplitude: float = 0.0
    omega: float = 0.0
    phase: float = 0.0
    offset: float = 0.0
    times: tuple = ()
    values: tuple = ()

    def __call__(self, t: float) -> float:
        if self.type == 'constant':
            return self.value
        if self.type == 'sine':
            return self.offset + self.amplitude * math.sin(self.omega * t + self.phase)
        out = 0.0
        for ti, vi in zip(self.times, self.values):
            if t + 1e-12 >= ti:
                out = vi
            else:
                break
        return out


def _axis_setpoint(value, key) -> AxisSetpoint:
    if not isinstance(value, dict):
        return AxisSetpoint(value=number(value, key, lo=-math.pi, hi=math.pi))
    typ = choice(value.get('type'), join(key, 'type'), ('constant', 'sine', 'steps'))
    allowed = {'constant': ('type', 'value'),
               'sine': ('type', 'amplitude', 'omega', 'phase', 'offset'),
               'steps': ('type', 'times', 'values')}[typ]
    check_keys(value, allowed, key)
    sp = AxisSetpoint(type=typ)
    if typ == 'constant':
        sp.value = number(value.get('value', 0.0), join(key, 'value'), lo=-math.pi, hi=math.pi)
    elif typ == 'sine':
        for name in ('amplitude', 'omega'):
            if name not in value:
                raise ConfigError(join(key, name), 'missing, required by a sine setpoint')
        sp.amplitude = number(value['amplitude'], join(key, 'amplitude'), lo=0, hi=math.pi)
        sp.omega = number(value['omega'], join(key, 'omega'), lo=0)
        sp.phase = number(value.get('phase', 0.0), join(key, 'phase'))
        sp.offset = number(value.get('offset', 0.0), join(key, 'offset'), lo=-math.pi, hi=math.pi)
    else:
        times, values = value.get('times'), value.get('values')
        if not isinstance(times, list) or not times:
            raise ConfigError(join(key, 'times'),
                              f'must be a non-empty list of times, got {times!r}')
        if not isinstance(values, list) or len(values) != len(times):
            raise ConfigError(join(key, 'values'),
                              f'must be a list as long as times ({len(times)}), got {values!r}')
        ts = [number(x, f'{join(key, "times")}[{i}]', lo=0) for i, x in enumerate(times)]
        if any(b <= a for a, b in zip(ts, ts[1:])):
            raise ConfigError(join(key, 'times'), f'must be strictly increasing, got {times!r}')
        sp.times = tuple(ts)
        sp.values = tuple(number(x, f'{join(key, "values")}[{i}]', lo=-math.pi, hi=math.pi)
                          for i, x in enumerate(values))
    return sp


@dataclass
class Scenario:
    name: str
    duration: float
    dt: float = 1e-3
    vehicle: Vehicle = None
    initial_angles: np.ndarray = field(default_factory=lambda: np.zeros(3))
    initial_rates: np.ndarray = field(default_factory=lambda: np.zeros(3))
    setpoints: tuple = (AxisSetpoint(), AxisSetpoint(), AxisSetpoint())
    plant_options: PlantOptions = field(default_factory=PlantOptions)
    reference_alpha: float = 1.0
    reference_memory: str = 'soe'
    dead_zone_inverse: dict | None = None
    t_from: float = 5.0
    description: str = ''
    path: str | None = None

    def __post_init__(self):
        if self.vehicle is None:
            self.vehicle = load_vehicle('iris')

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.dt))

    def setpoint(self, t: float) -> np.ndarray:
        """u_m(t), commanded angles (3,) rad."""
        a, b, c = self.setpoints
        return np.array([a(t), b(t), c(t)])

    def build_plant(self) -> AttitudePlant:
        p = AttitudePlant(self.vehicle, self.dt, self.plant_options)
        p.reset(self.initial_angles, self.initial_rates)
        return p

    def build_reference(self, dt: float | None = None) -> ReferenceModel:
        """The reference model at the scenario's step, or at `dt` (a host's control step)."""
        return ReferenceModel(self.dt if dt is None else dt, alpha=self.reference_alpha,
                              memory=self.reference_memory)

    def host_controller(self, controller, plant: AttitudePlant | None = None):
        """The controller as the host runs it: wrapped in the dead-zone inverse if the scenario
        asks."""
        if not self.dead_zone_inverse:
            return controller
        plant = plant or self.build_plant()
        if plant.dead_zone is None:
            raise ValueError(f'{self.name}: host.dead_zone_inverse needs plant.dead_zone')
        from fo_control_ros.control.stages import HostDeadZoneInverse
        return HostDeadZoneInverse(controller, plant.dead_zone, self.dead_zone_inverse['eps'],
                                   plant.torque_limit)

    def with_dt(self, dt: float) -> 'Scenario':
        """The same scenario at another fixed step (delays must stay multiples of dt)."""
        dt = number(dt, 'dt', lo=1e-6, hi=0.1)
        for key, seconds in (('plant.input_delay', self.plant_options.input_delay),
                             ('plant.measurement_delay', self.plant_options.measurement_delay)):
            if abs(round(seconds / dt) * dt - seconds) > 1e-9 * max(1.0, seconds):
                raise ConfigError(key, f'must be a multiple of dt = {dt} s, got {seconds}',
                                  self.path)
        return replace(self, dt=float(dt))

    def with_duration(self, duration: float) -> 'Scenario':
        number(duration, 'duration', lo=0, lo_open=True)
        return replace(self, duration=float(duration))


def scenario_from_dict(data: dict, path: str | None = None, name: str = 'scenario') -> Scenario:
    try:
        check_keys(data, KEYS, '')
        if 'duration' not in data:
            raise ConfigError('duration', 'missing required key')
        dt = number(data.get('dt', 1e-3), 'dt', lo=1e-6, hi=0.1)
        duration = number(data['duration'], 'duration', lo=0, lo_open=True, hi=86400)
        if duration < dt:
            raise ConfigError('duration', f'must be at least one step dt = {dt}, got {duration}')
        veh = data.get('vehicle', 'iris')
        if not isinstance(veh, str):
            raise ConfigError('vehicle', f'must be a vehicle name or file path, got {veh!r}')
        try:
            vehicle = load_vehicle(veh)
        except FileNotFoundError as exc:
            raise ConfigError('vehicle', str(exc)) from None
        init = data.get('initial') or {}
        check_keys(init, ('angles', 'body_rates'), 'initial')
        a0 = vector(init.get('angles', [0.0, 0.0, 0.0]), 'initial.angles', 3, lo=-math.pi,
                    hi=math.pi)
        if abs(a0[1]) >= math.pi / 2:
            raise ConfigError('initial.angles[1]',
                              f'pitch must satisfy |theta| < pi/2, got {a0[1]}')
        w0 = vector(init.get('body_rates', [0.0, 0.0, 0.0]), 'initial.body_rates', 3, lo=-100,
                    hi=100)
        sp = data.get('setpoint') or {}
        check_keys(sp, AXES, 'setpoint')
        setpoints = tuple(_axis_setpoint(sp.get(a, 0.0), join('setpoint', a)) for a in AXES)
        ref = data.get('reference') or {}
        check_keys(ref, ('alpha', 'memory'), 'reference')
        alpha = number(ref.get('alpha', 1.0), 'reference.alpha', lo=0, lo_open=True, hi=1)
        memory = choice(ref.get('memory', 'soe'), 'reference.memory', ('soe', 'exact'))
        opts = PlantOptions.from_dict(data.get('plant') or {}, 'plant')
        for key, seconds in (('plant.input_delay', opts.input_delay),
                             ('plant.measurement_delay', opts.measurement_delay)):
            if abs(round(seconds / dt) * dt - seconds) > 1e-9 * max(1.0, seconds):
                raise ConfigError(key, f'must be a multiple of dt = {dt} s, got {seconds}')
        host = data.get('host') or {}
        check_keys(host, ('dead_zone_inverse',), 'host')
        dzi = None
        if host.get('dead_zone_inverse') is not None:
            d = host['dead_zone_inverse']
            check_keys(d, ('eps',), 'host.dead_zone_inverse')
            dzi = {'eps': number(d.get('eps', 0.01), 'host.dead_zone_inverse.eps', lo=0,
                                 lo_open=True)}
            if opts.dead_zone is None:
                raise ConfigError('host.dead_zone_inverse',
                                  'needs plant.dead_zone (the dead zone to invert)')
        met = data.get('metrics') or {}
        check_keys(met, ('t_from',), 'metrics')
        t_from = number(met.get('t_from', min(5.0, duration / 2)), 'metrics.t_from', lo=0,
                        hi=duration)
        return Scenario(
            name=str(data.get('name', name)), description=str(data.get('description', '')),
            duration=duration, dt=dt, vehicle=vehicle, initial_angles=a0, initial_rates=w0,
            setpoints=setpoints, plant_options=opts, reference_alpha=alpha,
            reference_memory=memory,
            dead_zone_inverse=dzi, t_from=t_from, path=path)
    except ConfigError as exc:
        raise (exc.in_file(path) if path else exc) from None


def load_scenario(name_or_path: str) -> Scenario:
    """Scenario from sim/scenarios/<name>.yaml or a file path; errors name the file, key and
    reason."""
    path = resolve(name_or_path, 'scenarios', 'scenario')
    return scenario_from_dict(load_yaml(path), path, name=str(name_or_path))
