"""Adaptive smooth dead-zone inverse for n actuator channels (source 003, Zhou-Wen-Zhang 2006, eqs
3-12, 28).

Each channel i has an unknown dead zone u = DZ(v) (eq 3,
`fo_control_ros.models.deadzone.DeadZone`), parameterised linearly (eq 6) as

    u = -theta^T omega(v),   theta = [m_r, m_r b_r, m_l, m_l b_l],
    omega(v) = [-chi_r v, chi_r, -chi_l v, chi_l]     (chi_r = 1 if v > b_r, chi_l = 1 if v < b_l).

The controller asks for u_d; the inverse built from the estimates theta_hat (eq 12)

    v = DI(u_d) = (u_d + th2)/th1 phi_r(u_d) + (u_d + th4)/th3 phi_l(u_d),
    phi_r(u) = e^{u/eps} / (e^{u/eps} + e^{-u/eps}),  phi_l = 1 - phi_r          (eqs 4-5)

is sent to the actuator, and the smooth regressor (eq 10)

    omega_hat(v) = [-phi_r(v) v, phi_r(v), -phi_l(v) v, phi_l(v)]

makes the delivered input u = u_d + (theta_hat - theta)^T omega_hat + d_N (eq 11) with d_N bounded
(eq 13) and d_N -> 0 as theta_hat -> theta and eps -> 0. The host's error dynamics therefore
contain b (theta_hat - theta)^T omega_hat times its error variable; the update law (eq 28)
cancels that term in the Lyapunov derivative:

    theta_hat' = Proj( -Gamma omega_hat s ),   s = sign(b) * (host error signal),

with Proj the projection onto the box [lower, upper] (per channel and parameter): a component is
frozen when it sits on a bound and the raw rate points outwards. For a diagonal Gamma this keeps
theta_tilde^T Gamma^-1 theta_hat' no smaller than without projection, so the host's Lyapunov
argument is unchanged, and it keeps m_r, m_l >= their lower bounds (Assumption 2), so the inverse
never divides by ~0. An output-feedback host passes its filtered regressor (the paper's
omega_hat_2) through `regressor=`; otherwise the regressor of the last commanded v is used.

Delay-robust variant (`filter_corner` > 0, not in the paper): the update of eq 28 on the error
signal and the regressor both passed through the same first-order low-pass (corner in rad/s,
backward Euler). Eq 28 needs the error to respond in phase to omega_hat (the Lyapunov argument's
positive-real condition); above the corner, loop delay and actuator lag turn that phase, and the
raw gradient then grows the break points into a relay that limit-cycles at the torque limit.
The low-pass keeps the slow correlation a dead zone leaves and drops the fast one.

For plain identification (measured dead-zone output u available), s = u - u_model(v) gives
theta_tilde' = -Gamma omega_hat omega_hat^T theta_tilde: convergence under persistent excitation.

Typical use, once per control step of length dt::

    dzi = AdaptiveDeadZoneInverse(3, theta0=[1.0, 0.1, 1.0, -0.1], gain=0.1, eps=0.05)
    v = dzi.inverse(u_d)            # command to the actuator
    dzi.update(sign_b * s, dt)      # s: the host's tracking/sliding error per channel
"""
import math

import numpy as np

from fo_control_ros.models.config import ConfigError
from fo_control_ros.models.deadzone import DeadZone

PARAMS = ('m_r', 'm_r*b_r', 'm_l', 'm_l*b_l')
# Physical box (b_r >= 0 >= b_l, slopes > 0): the m lower bounds are the designer's m_r0, m_l0.
DEFAULT_LOWER = (0.1, 0.0, 0.1, -np.inf)
DEFAULT_UPPER = (np.inf, np.inf, np.inf, 0.0)


def smooth_indicator(x, eps):
    """phi_r(x) of eq 5, computed without overflow; phi_l = 1 - phi_r."""
    return 0.5 * (1.0 + np.tanh(np.asarray(x, float) / eps))


def regressor(v, eps):
    """omega_hat(v) of eq 10, shape (n, 4) for v of shape (n,)."""
    v = np.asarray(v, float)
    pr = smooth_indicator(v, eps)
    pl = 1.0 - pr
    return np.stack([-pr * v, pr, -pl * v, pl], axis=-1)


def true_regressor(v, dead_zone: DeadZone):
    """omega(v) of eq 6 with the hard indicators of eq 7 (needs the true break-points)."""
    v = np.asarray(v, float)
    cr = (v > dead_zone.b_r).astype(float)
    cl = (v < dead_zone.b_l).astype(float)
    return np.stack([-cr * v, cr, -cl * v, cl], axis=-1)


def parameters_of(dead_zone: DeadZone, n: int = 1):
    """theta = [m_r, m_r b_r, m_l, m_l b_l] per channel, shape (n, 4)."""
    th = np.stack(np.broadcast_arrays(dead_zone.m_r, dead_zone.m_r * dead_zone.b_r,
                                      dead_zone.m_l, dead_zone.m_l * dead_zone.b_l), axis=-1)
    return np.broadcast_to(th, (n, 4)).astype(float).copy()


def _per_param(value, n, key, lo=None, lo_open=False):
    """Broadcast a scalar, a length-4 vector or an (n, 4) array to (n, 4), checking each entry."""
    try:
        arr = np.broadcast_to(np.asarray(value, float), (n, 4)).copy()
    except ValueError:
        raise ConfigError(key, f'must be a scalar, 4 values {PARAMS} or an ({n}, 4) array, '
                               f'got shape {np.shape(value)}') from None
    for (i, j), x in np.ndenumerate(arr):
        name = f'{key}[{i}].{PARAMS[j]}'
        if np.isnan(x):
            raise ConfigError(name, f'must be a number, got {x}')
        if lo is not None and (x <= lo if lo_open else x < lo):
            raise ConfigError(name, f'must be {">" if lo_open else ">="} {lo}, got {x}')
    return arr


class AdaptiveDeadZoneInverse:
    """Adaptive smooth inverse of n independent unknown dead zones (one per actuator channel).

    n        number of channels
    theta0   initial estimates [m_r, m_r b_r, m_l, m_l b_l]: 4 values (all channels) or (n, 4)
    lower, upper  projection box for the estimates (same shapes; +-inf allowed except the m lower
             bounds, which must be > 0: they are the m_r0, m_l0 of the paper's Assumption 2)
    gain     adaptation gains Gamma (diagonal): scalar, 4 values or (n, 4), each >= 0
    eps      smoothing width of the indicators phi_r, phi_l (eq 5): scalar or (n,), each > 0
    filter_corner  low-pass corner of the update's signals (rad/s); 0: the paper's update
    """

    def __init__(self, n: int = 1, theta0=(1.0, 0.0, 1.0, 0.0), lower=DEFAULT_LOWER,
                 upper=DEFAULT_UPPER, gain=0.1, eps: float = 0.1, filter_corner: float = 0.0):
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ConfigError('n', f'number of channels must be an integer >= 1, got {n!r}')
        self.n = int(n)
        self.lower = _per_param(lower, self.n, 'lower')
        self.upper = _per_param(upper, self.n, 'upper')
        for i in range(self.n):
            for j in (0, 2):
                if not (np.isfinite(self.lower[i, j]) and self.lower[i, j] > 0):
                    raise ConfigError(f'lower[{i}].{PARAMS[j]}',
                                      'slope lower bound must be finite and > 0, got '
                                      f'{self.lower[i, j]}')
            for j in range(4):
                if self.lower[i, j] > self.upper[i, j]:
                    raise ConfigError(f'upper[{i}].{PARAMS[j]}',
                                      f'must be >= lower ({self.lower[i, j]}), got '
                                      f'{self.upper[i, j]}')
        self.theta0 = _per_param(theta0, self.n, 'theta0')
        for (i, j), x in np.ndenumerate(self.theta0):
            if not (np.isfinite(x) and self.lower[i, j] <= x <= self.upper[i, j]):
                raise ConfigError(f'theta0[{i}].{PARAMS[j]}',
                                  f'must lie in [{self.lower[i, j]}, {self.upper[i, j]}], got {x}')
        self.gain = _per_param(gain, self.n, 'gain', lo=0.0)
        if not np.all(np.isfinite(self.gain)):
            raise ConfigError('gain', f'must be finite, got {self.gain}')
        eps_arr = np.asarray(eps, float)
        try:
            self.eps = np.broadcast_to(eps_arr, (self.n,)).copy()
        except ValueError:
            raise ConfigError('eps', f'must be a scalar or {self.n} values, '
                                     f'got shape {eps_arr.shape}') from None
        if not np.all(np.isfinite(self.eps) & (self.eps > 0)):
            raise ConfigError('eps', f'smoothing width must be finite and > 0, got {eps}')
        fc = filter_corner
        if isinstance(fc, bool) or not isinstance(fc, (int, float)) or not (
                math.isfinite(fc) and fc >= 0):
            raise ConfigError('filter_corner', f'must be a finite number >= 0 (rad/s), got {fc!r}')
        self.filter_corner = float(fc)
        self.reset()

    # -- state -------------------------------------------------------------------------------
    def reset(self):
        """Estimates back to theta0; forget the last command."""
        self._theta = self.theta0.copy()
        self._v = np.zeros(self.n)
        self._s_f = None                  # low-passed error signal and regressor (filter_corner)
        self._w_f = None

    @property
    def estimates(self) -> np.ndarray:
        """theta_hat, shape (n, 4): columns m_r, m_r b_r, m_l, m_l b_l (a copy)."""
        return self._theta.copy()

    @estimates.setter
    def estimates(self, theta):
        """Set theta_hat (e.g. by a host integrating it with its own ODE solver); clipped to the
        box."""
        th = np.broadcast_to(np.asarray(theta, float), (self.n, 4))
        if not np.all(np.isfinite(th)):
            raise ValueError(f'dead-zone estimates must be finite, got {th}')
        self._theta = np.clip(th, self.lower, self.upper)

    def dead_zone(self) -> DeadZone:
        """The dead zone the current estimates describe (m_r, m_l, b_r, b_l per channel)."""
        th = self._theta
        return DeadZone(m_r=th[:, 0], m_l=th[:, 2], b_r=th[:, 1] / th[:, 0],
                        b_l=th[:, 3] / th[:, 2])

    # -- signals -----------------------------------------------------------------------------
    def _vec(self, x, name):
        arr = np.asarray(x, float)
        try:
            arr = np.broadcast_to(arr, (self.n,))
        except ValueError:
            raise ValueError(
                f'{name} must have {self.n} channel(s), got shape {arr.shape}') from None
        if not np.all(np.isfinite(arr)):
            raise ValueError(f'{name} must be finite, got {arr}')
        return arr

    def inverse(self, u_desired, theta=None) -> np.ndarray:
        """v = DI(u_d) of eq 12 with the current estimates (or the given theta); remembers v."""
        ud = self._vec(u_desired, 'u_desired')
        th = self._theta if theta is None else np.broadcast_to(np.asarray(theta, float),
                                                               (self.n, 4))
        pr = smooth_indicator(ud, self.eps)
        v = (ud + th[:, 1]) / th[:, 0] * pr + (ud + th[:, 3]) / th[:, 2] * (1.0 - pr)
        self._v = v
        return v.copy()

    @property
    def last_command(self) -> np.ndarray:
        return self._v.copy()

    def regressor(self, v=None) -> np.ndarray:
        """omega_hat(v) of eq 10, shape (n, 4); v defaults to the last command."""
        v = self._v if v is None else self._vec(v, 'v')
        return regressor(v, self.eps)

    def model_output(self, v=None) -> np.ndarray:
        """The dead-zone output the estimates predict for command v: -theta_hat^T omega_hat(v)."""
        return -np.einsum('ij,ij->i', self._theta, self.regressor(v))

    # -- adaptation --------------------------------------------------------------------------
    def _update_regressor(self, regressor):
        """The (n, 4) regressor of an update: the given one, or that of the last command."""
        w = self.regressor() if regressor is None else np.broadcast_to(
            np.asarray(regressor, float), (self.n, 4))
        if not np.all(np.isfinite(w)):
            raise ValueError(f'regressor must be finite, got {w}')
        return w

    def rate(self, error_signal, regressor=None, theta=None) -> np.ndarray:
        """theta_hat' = Proj(-Gamma omega_hat s) (eq 28), shape (n, 4), at theta (default:
        current)."""
        s = self._vec(error_signal, 'error_signal')
        w = self._update_regressor(regressor)
        th = self._theta if theta is None else np.asarray(theta, float)
        raw = -self.gain * w * s[:, None]
        frozen = ((th <= self.lower) & (raw < 0)) | ((th >= self.upper) & (raw > 0))
        return np.where(frozen, 0.0, raw)

    def update(self, error_signal, dt: float, regressor=None) -> np.ndarray:
        """Advance the estimates by one step dt (explicit Euler of `rate`, kept in the box)."""
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f'dt must be finite and > 0, got {dt}')
        if self.filter_corner > 0.0:          # both checked before the filter state moves
            s = self._vec(error_signal, 'error_signal')
            w = self._update_regressor(regressor)
            if self._s_f is None:
                self._s_f, self._w_f = np.zeros(self.n), np.zeros((self.n, 4))
            a = dt * self.filter_corner / (1.0 + dt * self.filter_corner)
            self._s_f = self._s_f + a * (s - self._s_f)
            self._w_f = self._w_f + a * (w - self._w_f)
            error_signal, regressor = self._s_f, self._w_f
        self._theta = np.clip(self._theta + dt * self.rate(error_signal, regressor), self.lower,
                              self.upper)
        return self.estimates
