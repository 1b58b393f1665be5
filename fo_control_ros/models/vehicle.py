"""Vehicle description (sim/vehicles/*.yaml) and the X-quad mixer.

Body frame FRD. Rotor i at (x_i, y_i) pushes thrust f_i = k_thrust w_i^2 along -z and a reaction
torque spin_i k_moment w_i^2 about z, so

    [T, tau_x, tau_y, tau_z]^T = B f,
    B = [[1 ...], [-y_i ...], [x_i ...], [spin_i k_moment/k_thrust ...]]

`mix(thrust, torque)` inverts B (rotor speeds, clipped to [w_min, w_max]); `unmix(w)` applies it.
"""
from dataclasses import dataclass, field, replace

import numpy as np

from .config import ConfigError, check_keys, join, load_yaml, number, resolve, vector

KEYS = ('name', 'description', 'mass', 'gravity', 'inertia', 'rotors', 'k_thrust', 'k_moment',
        'w_min', 'w_max', 'tau_up', 'tau_down', 'torque_limit')
REQUIRED = ('mass', 'inertia', 'rotors', 'k_thrust', 'k_moment', 'w_max', 'tau_up', 'tau_down')


@dataclass
class Vehicle:
    name: str
    mass: float
    inertia: np.ndarray            # (3, 3) kg m^2, symmetric positive definite
    rotor_xy: np.ndarray           # (4, 2) m, FRD
    spin: np.ndarray               # (4,) +1 CCW seen from above, -1 CW
    k_thrust: float
    k_moment: float
    w_min: float
    w_max: float
    tau_up: float
    tau_down: float
    gravity: float = 9.81
    torque_limit: np.ndarray = None   # (3,) N m; None -> computed at hover
    description: str = ''
    path: str | None = None
    allocation: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        self.inertia = np.asarray(self.inertia, float)
        self.rotor_xy = np.asarray(self.rotor_xy, float)
        self.spin = np.asarray(self.spin, float)
        B = np.vstack([np.ones(4), -self.rotor_xy[:, 1], self.rotor_xy[:, 0],
                       self.spin * self.k_moment / self.k_thrust])
        if abs(np.linalg.det(B)) < 1e-12:
            raise ConfigError(
                'rotors', 'rotor layout cannot produce independent thrust and torques', self.path)
        self.allocation = B
        self.allocation_inv = np.linalg.inv(B)
        if self.torque_limit is None:
            self.torque_limit = self.available_torque(self.hover_thrust)
        self.torque_limit = np.asarray(self.torque_limit, float)

    @property
    def hover_thrust(self) -> float:
        return self.mass * self.gravity

    @property
    def f_max(self) -> float:
        return self.k_thrust * self.w_max ** 2

    def available_torque(self, thrust: float) -> np.ndarray:
        """Largest |tau_j| per axis (others zero) that keeps every rotor within [w_min, w_max]."""
        f0 = self.allocation_inv @ np.array([thrust, 0, 0, 0])
        lo, hi = self.k_thrust * self.w_min ** 2, self.f_max
        out = np.zeros(3)
        for j in range(3):
            d = self.allocation_inv[:, 1 + j]
            with np.errstate(divide='ignore'):
                up = np.where(d > 0, (hi - f0) / d, np.where(d < 0, (lo - f0) / d, np.inf))
                dn = np.where(d > 0, (f0 - lo) / d, np.where(d < 0, (f0 - hi) / d, np.inf))
            out[j] = max(0.0, min(up.min(), dn.min()))
        return out

    def mix(self, thrust: float, torque) -> np.ndarray:
        """Rotor speed commands (4,) rad/s for (thrust, torque), clipped to the rotor limits."""
        f = self.allocation_inv @ np.concatenate(([thrust], np.asarray(torque, float)))
        f = np.clip(f, self.k_thrust * self.w_min ** 2, self.f_max)
        return np.sqrt(f / self.k_thrust)

    def unmix(self, w) -> tuple:
        """(thrust, torque (3,)) produced by rotor speeds w (4,)."""
        tw = self.allocation @ (self.k_thrust * np.asarray(w, float) ** 2)
        return float(tw[0]), tw[1:]

    def scaled(self, inertia_scale) -> 'Vehicle':
        """A copy with the inertia scaled: scalar s -> s J; (3,) s -> D J D, D = diag(sqrt(s))."""
        return replace(self, inertia=scale_inertia(self.inertia, inertia_scale))


def scale_inertia(J, s) -> np.ndarray:
    s = np.asarray(s, float)
    if s.ndim == 0:
        return J * float(s)
    D = np.diag(np.sqrt(s))
    return D @ J @ D


def _inertia(value, key):
    if isinstance(value, (
            list, tuple)) and len(value) == 3 and all(isinstance(r, (list, tuple)) for r in value):
        J = np.array([vector(r, f'{key}[{i}]', 3) for i, r in enumerate(value)])
    else:
        J = np.diag(vector(value, key, 3, lo=0, lo_open=True))
    if not np.allclose(J, J.T, rtol=0, atol=1e-12 * np.abs(J).max()):
        raise ConfigError(key, 'inertia matrix must be symmetric')
    if np.linalg.eigvalsh(J).min() <= 0:
        raise ConfigError(key, 'inertia matrix must be positive definite')
    return J


def vehicle_from_dict(data: dict, path: str | None = None, name: str = 'vehicle') -> Vehicle:
    try:
        check_keys(data, KEYS, '')
        for k in REQUIRED:
            if k not in data:
                raise ConfigError(k, 'missing required key')
        rotors = data['rotors']
        if not isinstance(rotors, list) or len(rotors) != 4:
            raise ConfigError('rotors', f'must be a list of 4 rotors (X quad), got {rotors!r}')
        xy, spin = [], []
        for i, r in enumerate(rotors):
            key = f'rotors[{i}]'
            check_keys(r, ('x', 'y', 'spin'), key)
            for k in ('x', 'y', 'spin'):
                if k not in r:
                    raise ConfigError(join(key, k), 'missing required key')
            xy.append((number(r['x'], join(key, 'x')), number(r['y'], join(key, 'y'))))
            if r['spin'] not in (1, -1):
                raise ConfigError(join(key, 'spin'),
                                  f'must be 1 (CCW) or -1 (CW), got {r["spin"]!r}')
            spin.append(r['spin'])
        w_max = number(data['w_max'], 'w_max', lo=0, lo_open=True)
        w_min = number(data.get('w_min', 0.0), 'w_min', lo=0, hi=w_max)
        if w_min >= w_max:
            raise ConfigError('w_min', f'must be < w_max = {w_max}, got {w_min}')
        limit = data.get('torque_limit')
        v = Vehicle(
            name=str(data.get('name', name)),
            description=str(data.get('description', '')),
            mass=number(data['mass'], 'mass', lo=0, lo_open=True),
            gravity=number(data.get('gravity', 9.81), 'gravity', lo=0),
            inertia=_inertia(data['inertia'], 'inertia'),
            rotor_xy=np.array(xy), spin=np.array(spin, float),
            k_thrust=number(data['k_thrust'], 'k_thrust', lo=0, lo_open=True),
            k_moment=number(data['k_moment'], 'k_moment', lo=0, lo_open=True),
            w_min=w_min, w_max=w_max,
            tau_up=number(data['tau_up'], 'tau_up', lo=0, lo_open=True),
            tau_down=number(data['tau_down'], 'tau_down', lo=0, lo_open=True),
            torque_limit=None if limit is None else vector(limit, 'torque_limit', 3, lo=0,
                                                           lo_open=True),
            path=path,
        )
        if v.hover_thrust > 4 * v.f_max * 0.999:
            raise ConfigError(
                'w_max', f'rotors cannot lift the vehicle (hover thrust {v.hover_thrust:.3g} N '
                                       f'> 4 k_thrust w_max^2 = {4 * v.f_max:.3g} N)')
        if np.any(v.torque_limit <= 0):
            raise ConfigError('torque_limit', f'no torque margin at hover ({v.torque_limit})')
        return v
    except ConfigError as exc:
        raise exc.in_file(path) if path else exc from None


def load_vehicle(name_or_path: str = 'iris') -> Vehicle:
    """Vehicle from sim/vehicles/<name>.yaml or a file path; errors name the file, key and reason.
    """
    path = resolve(name_or_path, 'vehicles', 'vehicle')
    return vehicle_from_dict(load_yaml(path), path, name=str(name_or_path))
