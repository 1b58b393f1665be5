"""Robust adaptive fuzzy state observer, n second-order channels (source 002, Chiang-Chang 2019,
eqs 13-43).

Plant class (eq 2): x = [x_11, x_12, ..., x_n1, x_n2], y = C x = [x_11, ..., x_n1] (positions),

    x' = A x + B [ f(x(t - tau)) + E D(u) + delta(x, t) ],

A the block-diagonal double integrators, B selecting the velocity rows, f unknown, delta a bounded
disturbance. Observer (eq 13), with the fuzzy estimate f_hat = Theta^T xi(x_hat(t - tau)):

    x_hat' = A x_hat + B [ f_hat + E D + nu ] + L (y - C x_hat)

so the error x~ = x - x_hat obeys x~' = (A - LC) x~ + B [Theta~^T xi + w + delta - nu] (eqs 14,
21). x~ is not measured; a state-variable filter G(s) = g0/(s + g0) (eqs 23-31, normalised to unit
DC gain) of the output error y~_i = x~_i1 gives the filtered error x~_f = G x~ exactly:
G x~_i1 = G y~_i and, since x~_i1' = x~_i2 - l_i1 x~_i1, G x~_i2 = s G y~_i + l_i1 G y~_i (the
paper's T_0, T_1 of eq 28 with the l_i1 term written out). For frequencies below g0, x~_f ~ x~.
With P from (A - LC)^T P + P (A - LC) = -Q (eq 43) and r = B^T P x~_f (one value per channel):

    Theta' = Proj( gamma_f xi(x_hat(t - tau)) r^T )        (eqs 38, 41-42, ||Theta|| <= N_f)
    w1_hat' = gamma_w1 ||r||,   h_hat' = gamma_h ||r||      (eqs 39-40)
    nu = (w1_hat + h_hat) r / (||r|| + eps_nu)              (eq 37; eps_nu > 0 smooths the unit
                                                            vector, as Remark 2 does for the
                                                            controller's sgn)

The input term E D is what reaches the plant; eqs 13-14 need it (D cancels in x~' only if the
observer sees the same input), so the host passes the actuator output it has: measured or
modelled.
"""
import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from fo_control_ros.models.config import ConfigError


def double_integrators(n: int):
    """A, B, C of eq 2 for n channels (state order x_11, x_12, ..., x_n1, x_n2)."""
    A = np.zeros((2 * n, 2 * n))
    B = np.zeros((2 * n, n))
    C = np.zeros((n, 2 * n))
    for i in range(n):
        A[2 * i, 2 * i + 1] = 1.0
        B[2 * i + 1, i] = 1.0
        C[i, 2 * i] = 1.0
    return A, B, C


class FuzzyStateObserver:
    """n: channels; approximator: a FuzzyApproximator with 2n inputs and n outputs; gains l: (n, 2)
    [l_i1, l_i2] per channel (L puts l_i1 on x_i1 and l_i2 on x_i2 rows, output i); Q: (2n, 2n)
    positive definite (default identity); gamma_f, gamma_w1, gamma_h >= 0; g0 > 0; eps_nu > 0."""

    def __init__(self, n, approximator, l, Q=None, gamma_f=1.0, gamma_w1=1.0, gamma_h=1.0, g0=1.0,
                 eps_nu=0.01, x_hat0=None, w1_0=0.0, h0=0.0):
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ConfigError('n', f'number of channels must be an integer >= 1, got {n!r}')
        self.n = int(n)
        self.A, self.B, self.C = double_integrators(self.n)
        if approximator.dim != 2 * self.n or approximator.n_out != self.n:
            raise ConfigError('approximator', f'needs {2 * self.n} inputs and {self.n} outputs, '
                                              f'got {approximator.dim} and {approximator.n_out}')
        self.fuzzy = approximator
        l = np.asarray(l, float)
        if l.shape != (self.n, 2) or not np.all(np.isfinite(l)):
            raise ConfigError('l',
                              f'observer gains must be finite, shape ({self.n}, 2), got {l.shape}')
        self.L = np.zeros((2 * self.n, self.n))
        for i in range(self.n):
            self.L[2 * i, i], self.L[2 * i + 1, i] = l[i]
        self.l1 = l[:, 0].copy()
        self.A0 = self.A - self.L @ self.C
        eig = np.linalg.eigvals(self.A0)
        if not np.all(eig.real < 0):
            raise ConfigError('l',
                              'A - L C must be Hurwitz (l_i1, l_i2 > 0), eigenvalues '
                              f'{np.round(eig, 4)}')
        Q = np.eye(2 * self.n) if Q is None else np.asarray(Q, float)
        if Q.shape != (2 * self.n, 2 * self.n) or not np.allclose(Q, Q.T) \
                or np.linalg.eigvalsh(Q).min() <= 0:
            raise ConfigError('Q',
                              f'must be symmetric positive definite ({2 * self.n}x{2 * self.n})')
        self.Q = Q
        self.P = solve_continuous_lyapunov(self.A0.T, -Q)            # eq 43
        for name, v in (('gamma_f', gamma_f), ('gamma_w1', gamma_w1), ('gamma_h', gamma_h)):
            if not (np.isfinite(v) and v >= 0):
                raise ConfigError(name, f'adaptation gain must be finite and >= 0, got {v}')
        for name, v in (('g0', g0), ('eps_nu', eps_nu)):
            if not (np.isfinite(v) and v > 0):
                raise ConfigError(name, f'must be finite and > 0, got {v}')
        self.gamma_f, self.gamma_w1, self.gamma_h = float(gamma_f), float(gamma_w1), float(gamma_h)
        self.g0, self.eps_nu = float(g0), float(eps_nu)
        self.x_hat0 = np.zeros(2 * self.n) if x_hat0 is None else np.asarray(x_hat0, float).copy()
        if self.x_hat0.shape != (2 * self.n,):
            raise ConfigError('x_hat0',
                              f'must have {2 * self.n} values, got shape {self.x_hat0.shape}')
        self.w1_0, self.h0 = float(w1_0), float(h0)

    # The observer's state is one flat vector, so a host integrates it with its plant:
    # [x_hat (2n), svf (n), Theta (M*n), w1_hat, h_hat]
    @property
    def size(self):
        return 3 * self.n + self.fuzzy.n_rules * self.n + 2

    def initial_state(self):
        return np.concatenate([self.x_hat0, np.zeros(self.n), self.fuzzy.theta0.ravel(),
                               [self.w1_0, self.h0]])

    def unpack(self, s):
        n, M = self.n, self.fuzzy.n_rules
        x_hat = s[:2 * n]
        svf = s[2 * n:3 * n]
        theta = s[3 * n:3 * n + M * n].reshape(M, n)
        return x_hat, svf, theta, s[-2], s[-1]

    def filtered_error(self, s, y):
        """x~_f from the output error (eq 28) and r = B^T P x~_f."""
        x_hat, svf, _, _, _ = self.unpack(s)
        ytil = np.asarray(y, float) - self.C @ x_hat
        xf = np.empty(2 * self.n)
        xf[0::2] = svf                                  # G y~_i = G x~_i1
        xf[1::2] = self.g0 * (ytil - svf) + self.l1 * svf   # s G y~_i + l_i1 G y~_i = G x~_i2
        return xf, self.B.T @ self.P @ xf, ytil

    def robust_term(self, s, y):
        """nu of eq 37 (smoothed), shape (n,)."""
        _, r, _ = self.filtered_error(s, y)
        w1, h = s[-2], s[-1]
        return (w1 + h) * r / (np.linalg.norm(r) + self.eps_nu)

    def derivative(self, s, y, plant_input, x_hat_delayed):
        """ds/dt of the observer state. plant_input: E D(u) as the plant receives it, shape (n,);
        x_hat_delayed: x_hat(t - tau), the fuzzy system's input."""
        x_hat, svf, theta, w1, h = self.unpack(s)
        _, r, ytil = self.filtered_error(s, y)
        xi = self.fuzzy.basis(x_hat_delayed)
        f_hat = theta.T @ xi
        nu = (w1 + h) * r / (np.linalg.norm(r) + self.eps_nu)
        dx = (self.A @ x_hat + self.B @ (f_hat + np.asarray(plant_input, float) + nu)
              + self.L @ ytil)
        dsvf = self.g0 * (ytil - svf)
        dth = self.fuzzy.rate(x_hat_delayed, r, self.gamma_f, theta=theta)
        nr = np.linalg.norm(r)
        return np.concatenate([dx, dsvf, dth.ravel(), [self.gamma_w1 * nr, self.gamma_h * nr]])

    def f_hat(self, s, x_hat_delayed):
        _, _, theta, _, _ = self.unpack(s)
        return self.fuzzy(x_hat_delayed, theta=theta)

    def project(self, s):
        """Keep Theta in its ball after a finite integration step (in place)."""
        n, M = self.n, self.fuzzy.n_rules
        th = s[3 * n:3 * n + M * n].reshape(M, n)
        s[3 * n:3 * n + M * n] = self.fuzzy.project(th).ravel()
        return s
