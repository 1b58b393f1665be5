"""Solver for Caputo fractional ODEs  C D^alpha x = f(t, x, u),  x(t0) = x0,  alpha in (0, 1].

Equivalent Volterra form: x(t) = x0 + I^alpha[f](t). Schemes (fixed step h, one step per call):

  'trapezoid' (default) product-integration trapezoid rule (piecewise-linear f), implicit in
              f(t_{n+1}, x_{n+1}): solved exactly for the linear case f = A x + B u, by
              chord-Newton iterations (finite-difference Jacobian kept across steps) otherwise.
              Order 1 + alpha on the relaxation problem without correction, 2 for smooth
              solutions; alpha = 1 is the implicit trapezoid rule.
  'abm'       Adams-Bashforth-Moulton predictor-corrector (Diethelm): product-rectangle predictor,
              one (or `corrector_iterations`) trapezoid corrector pass(es); explicit, no solve.
              With one pass the error at alpha = 0.3, h = 1e-3 is 6.7e-4; use 3 passes (2.9e-5).
  'l1'        implicit L1 discretisation of the Caputo derivative (order 2 - alpha for smooth x;
              alpha = 1 is backward Euler).
  'gl'        implicit Grünwald-Letnikov applied to x - x0 (order 1).

memory='exact' uses full history (O(n) per step); memory='soe' the sum-of-exponentials history of
operators.py (O(N_exp) per step, relative kernel error eps up to `horizon`).

Input u: step(u) holds u constant over [t_n, t_{n+1}] (zero-order hold, as a plant fed by a
sampled controller). The trapezoid/abm schemes integrate f with the left value f(t_n, x_n, u_n)
and the right value f(t_{n+1}, x_{n+1}, u_n) of each step, so a jump of u between steps is
integrated exactly as a jump.

correction='auto' adds Lubich-type starting weights for the exponents k alpha (< 1 + alpha) that
solutions of these equations carry near t0 (x ~ sum c_k t^(k alpha)); without them the uniform
rules have an O(h^(2 alpha)) error at the first steps (2.6e-3 for alpha = 0.3, h = 1e-3).
correction=None gives the plain schemes (their textbook convergence orders). While fewer than
len(exponents) samples exist, the first steps are computed by an inner full-memory solver with
step h / start_substeps (default 32), so the start-up error is negligible too. Measured on
C D^alpha x = -x, h = 1e-3, [0, 10], memory='soe': max error 4e-8 for alpha in {0.3, ..., 1}
(trapezoid); without correction 2.2e-3 at alpha = 0.3.
"""
import numpy as np

from ._checks import check_alpha, check_array, check_method, check_positive
from .operators import CaputoDerivative, GLDerivative, RLIntegral

SCHEMES = ('trapezoid', 'abm', 'l1', 'gl')


def auto_correction(alpha, max_terms=6):
    """Exponents k alpha + m (m in {0, 1}) below 1 + alpha, smallest first (at most max_terms)."""
    if alpha >= 1.0:
        return None
    out = sorted({round(k * alpha + m, 12) for k in range(1, 40) for m in (0, 1)
                  if k * alpha + m < 1.0 + alpha - 1e-9 and abs(k * alpha + m - 1.0) > 1e-12})
    return tuple(out[:max_terms]) or None


def linear_rate(A, B, x, u):
    """A x + B u (B u left out without B or u): the linear right-hand side of both solvers."""
    out = A @ x
    if B is not None and u is not None:
        out = out + B @ np.asarray(u, dtype=float).reshape(-1)
    return out


class FDESolver:
    """Streaming solver: FDESolver(f, alpha, h, x0).step(u) -> x(t_{n+1})."""

    def __init__(self, f, alpha, h, x0, memory='exact', scheme='trapezoid', eps=1e-10,
                 horizon=None, correction='auto', t0=0.0, corrector_iterations=1,
                 newton_tol=1e-12, max_newton=30, start_substeps='auto'):
        self.alpha = check_alpha(alpha)
        self.h = check_positive(h, 'h')
        self.memory = check_method(memory, ('exact', 'soe'), 'memory')
        self.scheme = check_method(scheme, SCHEMES, 'scheme')
        x0 = np.asarray(x0, dtype=float)
        self._shape = x0.shape
        self.x0 = check_array(x0, x0.shape, 'x0').reshape(-1)
        self.d = self.x0.size
        if self.d == 0:
            raise ValueError('x0 must have at least one element')
        if isinstance(f, (tuple, list)):
            A = np.atleast_2d(np.asarray(f[0], dtype=float))
            B = None if len(f) < 2 or f[1] is None else np.asarray(f[1], dtype=float)
            if A.shape != (self.d, self.d):
                raise ValueError(
                    f'A must have shape ({self.d}, {self.d}) to match x0, got {A.shape}')
            if B is not None:
                B = B.reshape(self.d, -1)
            if not np.all(np.isfinite(A)) or (B is not None and not np.all(np.isfinite(B))):
                raise ValueError('A and B must be finite')
            self.A, self.B, self.f = A, B, None
        elif callable(f):
            self.A = self.B = None
            self.f = f
        else:
            raise ValueError(
                'f must be a callable f(t, x, u) -> dx or a tuple (A, B) for A x + B u')
        if correction == 'auto':
            # GL is only first order: its error is not the start-up one, leave it uncorrected
            correction = None if self.scheme == 'gl' else auto_correction(self.alpha)
        self.correction = correction
        self.t0 = float(t0)
        if not np.isfinite(self.t0):
            raise ValueError(f't0 must be finite, got {t0!r}')
        if int(corrector_iterations) < 1:
            raise ValueError(
                f'corrector_iterations must be an int >= 1, got {corrector_iterations!r}')
        self.corrector_iterations = int(corrector_iterations)
        self.newton_tol, self.max_newton = float(newton_tol), int(max_newton)
        kw = dict(shape=(self.d,), method=self.memory, eps=eps, horizon=horizon,
                  correction=correction)
        self._pred = None
        if self.scheme in ('trapezoid', 'abm'):
            self._op = RLIntegral(self.alpha, self.h, rule='trapezoid', **kw)
            if self.scheme == 'abm':   # the predictor only needs O(h^alpha): no correction
                self._pred = RLIntegral(self.alpha, self.h, rule='rectangle',
                                        **{**kw, 'correction': None})
        elif self.scheme == 'l1':
            self._op = CaputoDerivative(self.alpha, self.h, **kw)
        else:
            self._op = GLDerivative(self.alpha, self.h, **kw)
        self.n_exp = self._op.n_exp
        self._lu = {}
        # While n < len(exponents) - 1 the correction has fewer samples than exponents; those first
        # steps are computed by an inner solver with step h / start_substeps (full set at its own
        # scale, so its error shrinks by start_substeps^(3 alpha)).
        n_sig = len(self._op._corr['sigma']) if self._op._corr is not None else 0
        if start_substeps == 'auto':
            start_substeps = 32 if n_sig else 0
        if isinstance(start_substeps, bool) or int(start_substeps) < 0:
            raise ValueError(
                f"start_substeps must be an int >= 0 or 'auto', got {start_substeps!r}")
        self.start_substeps = int(start_substeps)
        self.start_steps = max(1, n_sig - 2) if (n_sig and self.start_substeps > 1) else 0
        self._inner_args = (f, dict(memory='exact', scheme=self.scheme, correction=correction,
                                    t0=self.t0, corrector_iterations=self.corrector_iterations,
                                    newton_tol=newton_tol, max_newton=max_newton,
                                    start_substeps=0))
        self.reset()

    # ------------------------------------------------------------------------------------------
    def reset(self, x0=None):
        """Back to t0 (optionally with a new initial state)."""
        if x0 is not None:
            self.x0 = check_array(x0, self._shape, 'x0').reshape(-1)
        self.n = 0
        self._x = self.x0.copy()
        self._op.reset()
        if self._pred is not None:
            self._pred.reset()
        self._inner = None
        if self.start_steps:
            f, kw = self._inner_args
            self._inner = FDESolver(f, self.alpha, self.h / self.start_substeps,
                                    self.x0.reshape(self._shape), **kw)

    @property
    def t(self):
        return self.t0 + self.n * self.h

    @property
    def x(self):
        return self._x.reshape(self._shape).copy()

    def rhs(self, t, x, u):
        if self.f is None:
            return linear_rate(self.A, self.B, x, u)
        out = np.asarray(self.f(t, x.reshape(self._shape), u), dtype=float).reshape(-1)
        if out.size != self.d:
            raise ValueError(f'f(t, x, u) must return {self.d} values, got shape {out.shape}')
        return out

    def _check_u(self, u):
        if u is None:
            return None
        u = np.array(u, dtype=float)
        if not np.all(np.isfinite(u)):
            raise ValueError(f'u must be finite (no NaN/Inf), got {u!r}')
        if self.B is not None and u.size != self.B.shape[1]:
            raise ValueError(
                f'u must have {self.B.shape[1]} elements for B of shape {self.B.shape}, '
                             f'got shape {u.shape}')
        return u

    def step(self, u=None):
        """Advance one step with u held over [t_n, t_n + h]; return x(t_{n+1})."""
        u = self._check_u(u)
        t, t1 = self.t, self.t + self.h
        x = self._x
        res = {}
        if self.scheme in ('trapezoid', 'abm'):
            left = self.rhs(t, x, u)
            if self.n == 0:
                self._op.step(left)
            if self._pred is not None:
                self._pred.step(left)

            def solve(lead, hist):
                base = self.x0 + hist
                if self._inner is not None:
                    y = self._start_step(u)
                elif self.scheme == 'abm':
                    plead, phist = self._pred.peek()
                    y = self.x0 + phist + plead * left
                    for _ in range(self.corrector_iterations):
                        y = base + lead * self.rhs(t1, y, u)
                else:
                    y = self._solve(base, lead, x, u)       # y = base + lead f(t1, y, u)
                res['x'] = y
                return self.rhs(t1, y, u)

            self._op.solve_interval(left, solve)
        else:
            shift = self.x0 if self.scheme == 'gl' else 0.0
            if self.n == 0:
                self._op.step(x - shift)

            def solve(lead, hist):
                # lead (y - shift) + hist = f(t1, y, u)  <=>  y = (shift - hist / lead) + f / lead
                if self._inner is not None:
                    y = self._start_step(u)
                else:
                    y = self._solve(shift - hist / lead, 1.0 / lead, x, u)
                res['x'] = y
                return y - shift

            self._op._implicit(solve)
        xn = res['x']
        if not np.all(np.isfinite(xn)):
            raise ValueError(f'FDE solution became non-finite at t={t1!r} (check f and h)')
        self._x = xn
        self.n += 1
        return self.x

    def _start_step(self, u):
        for _ in range(self.start_substeps):
            xn = self._inner.step(u)
        if self.n + 1 >= self.start_steps:
            self._inner = None
        return np.asarray(xn, dtype=float).reshape(-1)

    def _solve(self, base, c, guess, u):
        """Solve y = base + c f(t1, y, u): linear directly, otherwise chord-Newton iterations."""
        t1 = self.t + self.h
        if self.f is None:
            key = float(c)
            inv = self._lu.get(key)
            if inv is None:
                if len(self._lu) > 64:
                    self._lu.clear()
                inv = self._lu[key] = np.linalg.inv(np.eye(self.d) - c * self.A)
            rhs = base if (self.B is None or u is None) else \
                base + c * (self.B @ np.asarray(u, dtype=float).reshape(-1))
            return inv @ rhs

        def g(y):
            return y - base - c * self.rhs(t1, y, u)

        # chord (simplified Newton) iterations: the finite-difference Jacobian of g is kept across
        # steps and refreshed when c changes or the iteration stops contracting fast
        y = base + c * self.rhs(t1, guess, u)      # one fixed-point pass as the initial guess
        r = g(y)
        fresh = False
        jinv = self._jinv if getattr(self, '_jinv_c', None) == c else None
        last = None
        for _ in range(self.max_newton):
            if jinv is None:
                J = np.empty((self.d, self.d))
                for k in range(self.d):
                    dy = 1e-7 * max(1.0, abs(y[k]))
                    yp = y.copy()
                    yp[k] += dy
                    J[:, k] = (g(yp) - r) / dy
                jinv = np.linalg.inv(J)
                self._jinv, self._jinv_c, fresh = jinv, c, True
            delta = jinv @ r
            y = y - delta
            size = np.max(np.abs(delta))
            if size <= self.newton_tol * max(1.0, np.max(np.abs(y))):
                break
            r = g(y)
            if last is not None and size > 0.3 * last and not fresh:
                jinv = None                           # slow contraction: refresh the Jacobian
            last = size
        return y


def solve_fde(f, alpha, h, x0, t_end, u=None, **options):
    """Batch solve on [t0, t_end]: returns (t (n+1,), x (n+1, *x0.shape)).

    u: None, a callable u(t) sampled at t_n and held over each step, or an array with one row per
    step. options: those of FDESolver (memory, scheme, eps, horizon, correction, t0, ...).
    """
    solver = FDESolver(f, alpha, h, x0, **options)
    t_end = float(t_end)
    if not np.isfinite(t_end) or t_end <= solver.t0:
        raise ValueError(f't_end must be finite and > t0 = {solver.t0!r}, got {t_end!r}')
    n = int(round((t_end - solver.t0) / solver.h))
    if callable(u):
        ufun = u
    elif u is None:
        ufun = lambda t: None  # noqa: E731
    else:
        arr = np.asarray(u, dtype=float)
        if arr.shape[0] < n:
            raise ValueError(f'u must have at least {n} rows (one per step), got {arr.shape[0]}')
        ufun = None
    out = np.empty((n + 1,) + solver.x.shape)
    out[0] = solver.x
    for k in range(n):
        out[k + 1] = solver.step(ufun(solver.t) if ufun is not None else arr[k])
    return solver.t0 + solver.h * np.arange(n + 1), out
