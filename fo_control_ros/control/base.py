"""The one controller interface shared by the offline runner, the controller node and the MAVLink
bridge.

Signals (SI units, per axis roll, pitch, yaw; numpy arrays or sequences of floats):
    t       time of the sample (s); the controller runs at the fixed step `dt` it was built with
    y       measured Euler angles a = (phi, theta, psi), shape (3,)
    y_rate  measured Euler-angle rates a_dot = W(a) omega, shape (3,)
    x_m     reference-model state, channel-interleaved: (y_m[0..2], y_m_dot[0..2]), shape (6,)
    u_m     reference-model input (commanded angles), shape (3,)
    u       body torque command (N m), shape (3,)

Life cycle: `ctrl = Cls(params, dt)` validates every parameter (ValueError naming the parameter and
its accepted range), `ctrl.step(...)` once per sample, `ctrl.set_param(name, value)` between steps
(takes effect on the next step), `ctrl.reset()` back to the initial state.

Safeguards done here for every controller:
- NaN/Inf guard: a non-finite input is rejected before it touches any state; the controller holds
  its last finite output, counts a fault (`faults`) and flags `fault` = 1 for that sample.
- per-axis torque saturation at `torque_limit` (flag `sat.<axis>`).
Around the law run the stages the configuration lists (`stages`, control/stages.py), in the fixed
order gyro_bias -> ppf -> law -> dob -> saturation -> deadzone_inverse -> dither.
Subclasses implement `_configure()` (derive internal constants from self.p and set `_law_keys`,
the names of the law's diagnostics), `_reset()` and
`_step(t, y, yr, xm, um) -> (u list of 3 floats, list of diagnostic values in _law_keys order)`
(or None when the law itself produced a non-finite value: then the output is held and a fault
counted, state untouched) in plain float math (small numpy arrays cost microseconds per operation;
a 1 kHz loop over a 60 s flight must run far faster than real time), and `_after_output(v)` to
commit their new state once the saturated output v is accepted. The dead-zone inverse happens after
`_after_output`, so a PFC is driven by the torque the controller wanted, not by the pre-compensated
command.

Diagnostics travel as a fixed key tuple (one per configuration) and a list of values;
`step()` zips them into the ControlOutput dict, `step_floats()` returns them as they are (the
closed-loop core's path), so the names and values are the same on both paths.
"""
import math
from dataclasses import dataclass, field
from typing import Any, Dict, Mapping

import numpy as np

from fo_control_ros import validation

AXES = ('roll', 'pitch', 'yaw')
_SAT_U = tuple(k for a in AXES for k in ('sat.' + a, 'u.' + a))    # the base's keys, in dict order
_FAULTS = ('faults', 'fault')


@dataclass(frozen=True)
class ParamSpec:
    """A tunable parameter: nodes declare it as a ROS parameter with this range and description.

    Numbers: `lo`/`hi` are inclusive bounds (for lists, of every element; a list default fixes the
    length). Strings: `choices`. Booleans: default True/False. `runtime` False means the parameter
    changes the controller's structure and can only be given at construction.
    """
    name: str
    default: Any
    description: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple | None = None
    runtime: bool = True
    # how the value scales with the vehicle when the controller's `scaling` is 'vehicle' (see
    # vehicle_scale()): 'J' times the axis inertia, '1/J' over it, 'L' times the axis torque limit,
    # 'tau' times the vehicle's motor time constant, None: not scaled
    unit: str | None = None


@dataclass
class ControlOutput:
    u: np.ndarray
    # Flat name -> float map: augmented error e_a, PFC output y_f, every adaptive gain,
    # saturation/projection flags, fault counters. Nodes publish it, bags record it.
    diagnostics: Dict[str, Any] = field(default_factory=dict)


def _range_text(spec: ParamSpec) -> str:
    return validation.range_text(spec)


def validate_value(owner: str, spec: ParamSpec, value: Any) -> Any:
    """The value normalised (float, list of floats, bool, str, int), or ValueError naming it and
    its range. The same validator the nodes use for ROS parameters
    (fo_control_ros/validation.py)."""
    return validation.validate(spec, value, owner)


# The vehicle-level parameters every controller has (torque limits of the PX4 SITL Iris-like
# default vehicle); the stages' own are in control/stages.py.
COMMON_PARAMS = (
    ParamSpec('scaling', 'vehicle',
              "'vehicle': values are normalised to the reference vehicle (the Iris: "
              "gains per unit of its axis inertia, torques per unit of its torque limit, lags per "
              "unit of its motor time constant) and the physical values are derived for the "
              "vehicle the controller flies (physical() shows them); 'none': values are "
              "physical (SI) whatever the vehicle",
              choices=('none', 'vehicle'), runtime=False),
    ParamSpec('torque_limit', [2.845626, 1.761578, 0.77608],
              'per-axis torque saturation |u_i| <= limit (N m); '
              'default: the Iris-like vehicle at hover thrust', 1e-9, 1e4, unit='L'),
    ParamSpec('nominal_loop_delay', 0.0,
              'nominal sensing + actuation delay of the loop (s), used by the PFC '
              'design check (Pade approximant)', 0.0, 1.0),
)


# The reference vehicle of the normalisation: a normalised value is the physical value on it.
REFERENCE_VEHICLE = 'iris'


@dataclass(frozen=True)
class VehicleScale:
    """What a controller needs to know of the vehicle it flies, relative to the reference vehicle
    (the Iris): per axis inertia ratio J / J_ref, torque-limit ratio L / L_ref, and the motor
    time-constant ratio tau / tau_ref (tau: the slower of spin-up / spin-down)."""
    name: str
    inertia: tuple            # principal axis inertias (kg m^2), roll, pitch, yaw
    torque_limit: tuple       # per-axis torque limit at hover (N m)
    actuator_lag: float       # nominal motor time constant (s)
    inertia_ratio: tuple = (1.0, 1.0, 1.0)
    torque_ratio: tuple = (1.0, 1.0, 1.0)
    lag_ratio: float = 1.0

    @classmethod
    def of(cls, vehicle) -> 'VehicleScale':
        """From a Vehicle, a vehicle name / YAML path, or None (the reference vehicle)."""
        if isinstance(vehicle, VehicleScale):
            return vehicle
        from fo_control_ros.models.vehicle import load_vehicle
        if vehicle is None or isinstance(vehicle, str):
            vehicle = load_vehicle(vehicle or REFERENCE_VEHICLE)
        ref = _reference()
        J = tuple(float(v) for v in np.diag(np.asarray(vehicle.inertia, float)))
        L = tuple(float(v) for v in vehicle.torque_limit)
        tau = float(max(vehicle.tau_up, vehicle.tau_down))
        return cls(name=str(vehicle.name), inertia=J, torque_limit=L, actuator_lag=tau,
                   inertia_ratio=tuple(a / b for a, b in zip(J, ref.inertia)),
                   torque_ratio=tuple(a / b for a, b in zip(L, ref.torque_limit)),
                   lag_ratio=tau / ref.actuator_lag)


_REF = []


def _reference():
    if not _REF:
        from fo_control_ros.models.vehicle import load_vehicle
        v = load_vehicle(REFERENCE_VEHICLE)
        _REF.append(VehicleScale(name=v.name, inertia=tuple(float(x) for x in np.diag(v.inertia)),
                                 torque_limit=tuple(float(x) for x in v.torque_limit),
                                 actuator_lag=float(max(v.tau_up, v.tau_down))))
    return _REF[0]


def scale_value(spec: ParamSpec, value, vs: VehicleScale):
    """The physical value on vehicle vs of a normalised parameter value (lists: axis i % 3)."""
    u = spec.unit
    if u is None or vs is None:
        return value
    if u == 'tau':
        return value * vs.lag_ratio
    base = {'J': vs.inertia_ratio, '1/J': tuple(1.0 / j for j in vs.inertia_ratio),
            'L': vs.torque_ratio}[u]
    if isinstance(value, list):
        return [v * base[i % 3] for i, v in enumerate(value)]
    return value * min(base)          # a scalar torque (smoothing width): the smallest axis ratio


class Controller:
    """Base class. Subclasses define NAME, PARAMS (tuple of ParamSpec, COMMON_PARAMS included),
    _configure(), _reset() and _step()."""
    NAME = 'base'
    PARAMS: tuple = ()

    def __init__(self, params: Mapping[str, Any] | None = None, dt: float = 1e-3, vehicle=None):
        if type(self) is Controller:
            raise TypeError('Controller is abstract')
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) \
                or not (0.0 < float(dt) <= 0.1) or not math.isfinite(float(dt)):
            raise ValueError(f'{self.NAME}: dt = {dt!r} refused; accepted: a number in (0, 0.1] s')
        self.dt = float(dt)
        given = dict(params or {})
        algo = given.pop('algorithm', self.NAME)
        if algo != self.NAME:
            raise ValueError(f'{self.NAME}: parameter \'algorithm\' = {algo!r} does not match '
                             f'this controller (expected {self.NAME!r})')
        from fo_control_ros.control import stages
        given = stages.translate(given, self.NAME)
        self.stages = given.pop('stages')
        # this controller's parameters: its law's, the vehicle-level ones, its stages'
        self.PARAMS = self.param_specs(self.stages)
        self._specs = {s.name: s for s in self.PARAMS}
        self._stages = {}
        unknown = sorted(set(given) - set(self._specs))
        if unknown:
            raise ValueError(f'{self.NAME}: unknown parameter(s) {", ".join(map(repr, unknown))}; '
                             f'known: {", ".join(sorted(self._specs))}')
        self.p = {}
        for s in self.PARAMS:
            self.p[s.name] = validate_value(self.NAME, s, given.get(s.name, s.default))
        # the vehicle the physical values are derived from (only used with scaling 'vehicle')
        self.vehicle = VehicleScale.of(vehicle) if self.p['scaling'] == 'vehicle' else None
        self._configure_all()
        self.faults = 0
        self.reset()

    # -- parameters -----------------------------------------------------------------------------
    @classmethod
    def param_specs(cls, stages=()) -> tuple:
        """The ParamSpecs of this controller with the given stages (control/stages.py): the law's
        and the vehicle-level ones (cls.PARAMS), then the stages', in step order."""
        from fo_control_ros.control.stages import specs
        return tuple(cls.PARAMS) + specs(stages)

    @classmethod
    def accepted_names(cls) -> set:
        """Every name a parameter file or dict may give: the controller's, 'stages', every stage's
        and the earlier files' stage flags (control/stages.py, translate)."""
        from fo_control_ros.control import stages
        return ({s.name for s in cls.param_specs(tuple(stages.STAGES))} | {'stages'}
                | set(stages.LEGACY_FLAGS) | {'deadzone_adaptive'})

    def params(self) -> dict:
        """A copy of the current parameter values (what a YAML file would hold): 'stages', then
        every parameter of the law and of those stages."""
        out = {'stages': list(self.stages)}
        out.update({k: (list(v) if isinstance(v, list) else v) for k, v in self.p.items()})
        return out

    def set_param(self, name: str, value: Any) -> None:
        """Change one parameter at run time (effective on the next step); ValueError naming the
        parameter and its range if refused. The controller's state (gains, PFC, integrators) is
        kept."""
        spec = self._specs.get(name)
        if spec is None:
            from fo_control_ros.control.stages import STAGE_OF
            if name == 'stages':
                raise ValueError(f'{self.NAME}: parameter \'stages\' changes the controller '
                                 'structure and cannot be set at run time (build a new '
                                 'controller)')
            if name in STAGE_OF:
                raise ValueError(f'{self.NAME}: parameter {name!r} belongs to stage '
                                 f'{STAGE_OF[name]!r}, which is not in stages {self.stages}')
            raise ValueError(f'{self.NAME}: unknown parameter {name!r}; known: '
                             f'{", ".join(sorted(self._specs))}')
        v = validate_value(self.NAME, spec, value)
        if not spec.runtime and v != self.p[name]:
            raise ValueError(f'{self.NAME}: parameter {name!r} changes the controller structure '
                             'and cannot be set at run time (build a new controller); '
                             f'accepted: {_range_text(spec)}')
        old = self.p[name]
        self.p[name] = v
        try:
            self._configure_all(changed=name)
        except ValueError:
            # refused by a cross-parameter check: keep the old configuration
            self.p[name] = old
            self._configure_all(changed=name)
            raise

    def physical(self) -> dict:
        """The parameter values the law uses (SI units): self.p scaled by the vehicle when
        scaling is 'vehicle', else self.p itself."""
        return {k: (list(v) if isinstance(v, list) else v) for k, v in self.q.items()}

    def _physical(self):
        vs = self.vehicle
        if vs is None or vs.name == REFERENCE_VEHICLE and vs == _reference():
            return self.p
        return {n: scale_value(self._specs[n], v, vs) for n, v in self.p.items()}

    def _configure_all(self, changed: str | None = None):
        self.q = self._physical()       # physical values: what _configure reads
        self._lim = list(self.q['torque_limit'])
        self._configure_stages()
        self._configure(changed=changed)
        # every normal sample's diagnostics: the law's, the saturation, the stages', faults
        st = self._stages
        self._keys = (tuple(self._law_keys) + _SAT_U
                      + (self._bt.keys if self._bt is not None else ())
                      + (st['deadzone_inverse'].keys if self._dzf is not None else ())
                      + sum((st[n].keys for n in ('gyro_bias', 'ppf', 'dob') if n in st), ())
                      + (self._dza.keys if self._dza is not None else ())
                      + (self._dith.keys if self._dith is not None else ())
                      + (self._br.keys if self._br is not None else ())
                      + _FAULTS)

    def _configure_stages(self):
        from fo_control_ros.control import stages
        vs = self.vehicle if self.vehicle is not None else VehicleScale.of(None)
        st = self._stages = stages.build(self.q, self.stages, self.dt, vs.inertia, self._lim,
                                         old=self._stages)
        self._gb, self._ppf, self._dob = (st.get(n) for n in ('gyro_bias', 'ppf', 'dob'))
        dz = st.get('deadzone_inverse')
        self._dzf = dz if dz is not None and not dz.adaptive else None      # fixed inverse
        self._dza = dz if dz is not None and dz.adaptive else None          # adaptive inverse
        self._dith = st.get('dither')
        self._br = st.get('body_rates')
        self._bt = st.get('body_torques')
        self._any_stage = bool(st)

    _law_keys: tuple = ()

    def _configure(self, changed: str | None = None):
        """Derive internal constants from self.p (called at construction and after set_param)."""

    # -- state ----------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the state right after construction (gains, integrators, PFC, held output,
        faults)."""
        self.faults = 0
        self._last_u = [0.0, 0.0, 0.0]
        self._last_diag = ((), [])          # (keys, values) of the last accepted sample
        for st in self._stages.values():
            st.reset()
        self._reset()

    def _reset(self):
        pass

    # -- one sample -----------------------------------------------------------------------------
    def step(self, t: float, y, y_rate, x_m, u_m) -> ControlOutput:
        nd = np.ndarray
        if type(y) is nd and type(y_rate) is nd and type(x_m) is nd and type(u_m) is nd \
                and y.shape == (3,) and y_rate.shape == (3,) and x_m.shape == (6,) \
                and u_m.shape == (3,):
            # the fast path
            yl, rl, xl, ul = y.tolist(), y_rate.tolist(), x_m.tolist(), u_m.tolist()
        else:
            yl = _as_list(y, 3, 'y')
            rl = _as_list(y_rate, 3, 'y_rate')
            xl = _as_list(x_m, 6, 'x_m')
            ul = _as_list(u_m, 3, 'u_m')
        try:
            tf = float(t)
        except (TypeError, ValueError):
            raise ValueError(f'{self.NAME}: t = {t!r} is not a number') from None
        u, keys, vals = self.step_floats(tf, yl, rl, xl, ul)
        return ControlOutput(np.array(u), dict(zip(keys, vals)))

    def step_floats(self, t: float, yl: list, rl: list, xl: list, ul: list):
        """step() on a float t and lists of floats (read, never modified): (u list of 3 floats,
        diagnostic keys tuple, values list). The closed-loop core (control/loop.py) calls it;
        step() is this plus the array/dict packaging."""
        # A sum is non-finite iff some element is NaN/Inf (or the finite values overflow, equally
        # bad).
        res = None
        if math.isfinite(t + sum(yl) + sum(rl) + sum(xl) + sum(ul)):
            y_true = yl
            if self._any_stage:
                if self._gb is not None:
                    rl = self._gb.rates(yl, rl)              # gyro-bias estimate
                if self._ppf is not None:
                    yl = self._ppf.transform(t, yl, xl)      # prescribed performance: the law's y
            # None: the law itself produced a non-finite value
            res = self._step(t, yl, rl, xl, ul)
        if res is None or not math.isfinite(sum(res[0])):
            self.faults += 1
            keys, vals = self._last_diag         # the last accepted sample's diagnostics, flagged
            if keys:
                vals = vals[:-2] + [float(self.faults), 1.0]
            else:
                keys, vals = _FAULTS, [float(self.faults), 1.0]
            return list(self._last_u), keys, vals
        v, vals = res
        if self._dob is not None:
            v = self._dob.compensate(v)                      # disturbance observer torque
        l0, l1, l2 = self._lim
        v0, v1, v2 = v
        s0 = s1 = s2 = 0.0                # saturation flags
        if v0 > l0:
            v0, s0 = l0, 1.0
        elif v0 < -l0:
            v0, s0 = -l0, 1.0
        if v1 > l1:
            v1, s1 = l1, 1.0
        elif v1 < -l1:
            v1, s1 = -l1, 1.0
        if v2 > l2:
            v2, s2 = l2, 1.0
        elif v2 < -l2:
            v2, s2 = -l2, 1.0
        u = [v0, v1, v2]
        # the torque the controller asked for (PFC input, anti-windup)
        self._after_output(u)
        vals += (s0, v0, s1, v1, s2, v2)  # sat.roll, u.roll, sat.pitch, u.pitch, sat.yaw, u.yaw
        if self._any_stage:
            u = self._after_stages(t, u, y_true, rl, xl, vals)
        vals += (float(self.faults), 0.0)
        keys = self._keys
        self._last_u = u
        self._last_diag = (keys, vals)
        return u, keys, vals

    def _after_stages(self, t, u, yl, rl, xl, vals):
        """The stages after the saturation (u: the saturated command): the fixed dead-zone
        inverse, the estimates' commits and diagnostics, the DOB update on the command, the
        adaptive inverse and its dither. Returns the command sent."""
        if self._bt is not None:
            u = self._bt.map(u, yl, vals, self._body_frame_part())
        if self._dzf is not None:
            u = self._dzf.fixed(u, vals)
        if self._gb is not None:
            self._gb.after(vals)
        if self._ppf is not None:
            self._ppf.after(vals)
        if self._dob is not None:
            self._dob.after(u, rl, vals)
        if self._dza is not None:
            u, br, bl = self._dza.adapt(u, yl, rl, xl, vals)
            if self._dith is not None:
                u = self._dith.apply(u, br, bl, vals)
        if self._br is not None:
            u = self._br.map(u, yl, vals)
        return u

    def _step(self, t, y, yr, xm, um):
        raise TypeError('Controller is abstract')

    def _after_output(self, v):
        """Hook: the saturated torque the controller actually asked for (PFC input,
        anti-windup)."""

    def _body_frame_part(self):
        """Hook: the part of the last command that is a body-frame torque already (None: none);
        stage body_torques maps only the rest."""
        return None


def _as_list(v, n, name):
    if isinstance(v, np.ndarray):
        out = v.ravel().tolist()
    else:
        try:
            out = [float(x) for x in v]
        except (TypeError, ValueError):
            raise ValueError(f'controller input {name} must be {n} numbers, got {v!r}') from None
    if len(out) != n:
        raise ValueError(f'controller input {name} must have {n} elements, got {len(out)}')
    return out


def per_axis_diag(prefix: str, values, d: dict):
    """d['prefix.roll'] = values[0], ... (helper for diagnostics)."""
    d[prefix + '.roll'] = values[0]
    d[prefix + '.pitch'] = values[1]
    d[prefix + '.yaw'] = values[2]
