"""Variable-order Caputo ODE solver:  C D^q(t) x = f(t, x, u),  x(0) = x0,  q(t) in (0, 1].

The order is evaluated at the current time, as in source 000, Definition 1:
  C D^q(t) x(t) = 1/Gamma(1 - q(t)) int_0^t (t - s)^(-q(t)) x'(s) ds.
For a variable order this derivative has no Volterra-integral inverse with the same kernel (the
law of exponents fails), so the solver discretises the derivative itself: the L1 scheme of
CaputoDerivative (weights recomputed at every step for q(t_n)), made implicit at t_{n+1}:

  lead x_{n+1} + hist = f(t_{n+1}, x_{n+1}, u_n)     (u held over the step)

solved exactly for the linear case (A, B) and by Newton iterations (finite-difference Jacobian)
otherwise. A constant order may use method='soe'; a callable order needs 'exact' (full memory,
O(n) per step) or 'short' (last `window` samples). Order 2 - q for smooth solutions; 1 for q = 1
(backward Euler).

  s = VOFDESolver(f, order, h, x0, method='exact')     f(t, x, u) -> rate, or (A, B)
  x = s.step(u)                                         x(t_{n+1});  s.t, s.x, s.reset()
"""
import numpy as np

from ._checks import check_alpha, check_array, check_positive
from .fde import linear_rate
from .operators import CaputoDerivative


class VOFDESolver:
    def __init__(self, f, order, h, x0, method=None, window=None, newton_tol=1e-11,
                 max_newton=25):
        variable = callable(order)
        if method is None:
            method = 'exact' if variable else 'soe'
        self.order = check_alpha(order, name='order', allow_callable=method in ('exact', 'short'))
        self.h = check_positive(h, 'h')
        x0 = np.asarray(x0, dtype=float).reshape(-1)
        self.x0 = check_array(x0, x0.shape, 'x0')
        self.d = self.x0.size
        if isinstance(f, (tuple, list)):
            self.A = np.asarray(f[0], dtype=float).reshape(self.d, self.d)
            self.B = None if len(f) < 2 or f[1] is None else \
                np.asarray(f[1], dtype=float).reshape(self.d, -1)
            self.f = None
        elif callable(f):
            self.f, self.A, self.B = f, None, None
        else:
            raise ValueError('f must be a callable f(t, x, u) -> rate or a tuple (A, B)')
        self.op = CaputoDerivative(self.order, self.h, shape=(self.d,), method=method,
                                   window=window)
        self.newton_tol, self.max_newton = float(newton_tol), int(max_newton)
        self.reset()

    def reset(self, x0=None):
        if x0 is not None:
            self.x0 = check_array(np.asarray(x0, dtype=float).reshape(-1), (self.d,), 'x0')
        self.op.reset()
        self.op.step(self.x0)
        self._x = self.x0.copy()

    @property
    def t(self):
        return (self.op.n - 1) * self.h

    @property
    def x(self):
        return self._x.copy()

    def rate(self, t, x, u):
        if self.f is None:
            return linear_rate(self.A, self.B, x, u)
        return np.asarray(self.f(t, x, u), dtype=float).reshape(self.d)

    def step(self, u=None):
        t1 = self.t + self.h
        guess = self._x

        def solve(lead, hist):
            if self.f is None:
                rhs = -hist if (self.B is None or u is None) else \
                    -hist + self.B @ np.asarray(u, dtype=float).reshape(-1)
                return np.linalg.solve(lead * np.eye(self.d) - self.A, rhs)
            y = guess.copy()
            for _ in range(self.max_newton):          # g(y) = lead y + hist - f(t1, y, u)
                r = lead * y + hist - self.rate(t1, y, u)
                J = np.empty((self.d, self.d))
                for k in range(self.d):
                    dy = 1e-7 * max(1.0, abs(y[k]))
                    yp = y.copy()
                    yp[k] += dy
                    J[:, k] = (lead * yp + hist - self.rate(t1, yp, u) - r) / dy
                delta = np.linalg.solve(J, r)
                y = y - delta
                if np.max(np.abs(delta)) <= self.newton_tol * max(1.0, np.max(np.abs(y))):
                    break
            return y

        x = self.op.solve_step(solve)
        if not np.all(np.isfinite(x)):
            raise ValueError(f'VO FDE solution became non-finite at t={t1!r} (check f and h)')
        self._x = np.asarray(x, dtype=float).reshape(self.d)
        return self.x
