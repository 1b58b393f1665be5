"""Streaming fractional operators at a fixed step h: one sample per call, any array shape.

Sample n is x(t_n), t_n = n h, and step(x_n) returns the operator at t_n (the first call is t_0 =
0).

RLIntegral     Riemann-Liouville integral I^alpha x by product integration:
               rule='trapezoid' (default): x interpolated piecewise linearly, order 2 for smooth x
                 (1 + alpha on the relaxation test); alpha = 1 gives exactly the trapezoid rule
                 I_n = I_{n-1} + h/2 (x_{n-1} + x_n), I_0 = 0.
               rule='rectangle': x held constant on each step (left end), alpha = 1 gives exactly
                 the forward-Euler sum I_n = I_{n-1} + h x_{n-1}, I_0 = 0 (the output at t_n does
                 not depend on x_n).
CaputoDerivative  Caputo derivative by the L1 scheme (order 2 - alpha for smooth x); alpha = 1
               gives the backward difference (x_n - x_{n-1}) / h, and 0 at t_0.
GLDerivative   Grünwald-Letnikov derivative h^-alpha sum_j w_j x_{n-j} (order 1); this is the
               Riemann-Liouville derivative, so feed x - x(0) to get the Caputo one.

method='exact'  full memory, O(n) per step: the test oracle. Supports a variable order alpha(t)
                (a callable), evaluated at the current time as in source 000, Definitions 1-2:
                I^q(t) x(t) = 1/Gamma(q(t)) int_0^t (t-s)^(q(t)-1) x(s) ds, and
                C D^q(t) x(t) = 1/Gamma(1-q(t)) int_0^t (t-s)^(-q(t)) x'(s) ds.
method='short'  short-memory principle: only the last `window` steps (default 1000) are kept.
                Error for |x| <= M (Podlubny): GL and Caputo derivative |err| <= M (L h)^-alpha /
                Gamma(1 - alpha) (Caputo: with M bounding |x - x(t - L h)|); for the RL integral
                the dropped part is up to M (t^alpha - (L h)^alpha)/Gamma(alpha + 1), i.e. a
                windowed integral is a different operator, not an approximation that improves
                with t.
method='soe'    sum-of-exponentials history (soe.py): newest step exact, older memory through
                N_exp exponentials fitted to the kernel on [h, horizon] with relative kernel error
                <= eps, so |err| <= eps * (operator applied to |x|) up to t = horizon. O(N_exp) per
                step and bounded memory for any run length. Default horizon = 1e6 h. Beyond the
                horizon the run continues; memory older than the horizon is progressively
                under-weighted (the SOE kernel decays exponentially past ~horizon), attribute
                `beyond_horizon` tells when that regime is reached.

correction: optional exponents sigma (e.g. alpha, 2 alpha, ...) of Lubich-type starting weights.
  The rule is made exact for t^sigma (plus t^0 and t^1, which the schemes already integrate
  exactly) by correction weights on the first samples; use it when x behaves like
  sum c_k t^(k alpha) near t = 0 (solutions of fractional ODEs), where the uncorrected uniform
  rules lose accuracy in the first steps. While n < len(exponents) only the first n + 1 exponents
  (and samples) are used, so the correction stays causal.

Implicit use (every operator is linear in the newest sample): peek() -> (lead, hist) with
step(x) == lead * x + hist for the next sample, without changing state; solve_step(fn) feeds
x = fn(lead, hist) with a single history evaluation. RLIntegral also has peek_interval /
push_interval / solve_interval for an interval whose left value differs from the previous right
value (zero-order-hold input in the FDE solver).

Cost (benchmarks/fractional.py): the SOE step with no correction takes one small matmul, two
in-place array operations on the (N_exp, size) history and one gemv: ~10-15 us for a 3x15 state
at N_exp = 70 (eps = 1e-10) on a 2-core machine.
"""
import math

import numpy as np
from scipy.special import rgamma

from . import weights as W
from ._checks import (check_alpha, check_array, check_eps, check_method, check_order_value,
                      check_positive, check_shape)
from ._memory import ExactMemory, ShortMemory, SOEMemory
from .soe import gl_weights_soe, power_kernel_soe

METHODS = ('soe', 'exact', 'short')


def _phi(z, kind):
    """int_0^1 e^(-z s) b(s) ds for b = 1 ('0'), s ('L'), 1 - s ('R'); series for small z."""
    z = np.asarray(z, dtype=float)
    out = np.empty_like(z)
    small = z < 0.1
    zs = z[small]
    k = np.arange(15)
    fact = np.array([math.factorial(i) for i in k], dtype=float)
    terms = (-zs[:, None]) ** k / fact
    if kind == '0':
        out[small] = terms @ (1.0 / (k + 1))
    elif kind == 'L':
        out[small] = terms @ (1.0 / (k + 2))
    else:
        out[small] = terms @ (1.0 / ((k + 1) * (k + 2)))
    zb = z[~small]
    if kind == '0':
        out[~small] = -np.expm1(-zb) / zb
    elif kind == 'L':
        out[~small] = (1.0 - np.exp(-zb) * (1.0 + zb)) / zb ** 2
    else:
        out[~small] = (zb + np.expm1(-zb)) / zb ** 2
    return out


class _Operator:
    p = 1             # data vectors per item
    node_items = False  # True: items are samples (GL); False: items are intervals

    def __init__(self, alpha, h, shape=(), method='soe', eps=1e-10, horizon=None, window=None,
                 correction=None):
        self.method = check_method(method, METHODS)
        self.variable = callable(alpha)
        self.alpha = check_alpha(alpha, allow_callable=method in ('exact', 'short'))
        self.h = check_positive(h, 'h')
        self.shape = check_shape(shape)
        self.m = int(np.prod(self.shape)) if self.shape else 1
        self.eps = check_eps(eps)
        if horizon is None:
            horizon = 1e6 * self.h
        self.horizon = check_positive(horizon, 'horizon')
        if self.horizon < 2 * self.h:
            raise ValueError(f'horizon must be >= 2 h = {2 * self.h!r}, got {horizon!r}')
        if window is None:
            window = 1000
        if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 1:
            raise ValueError(f'window must be an int >= 1 (samples), got {window!r}')
        self.window = int(window)
        self._corr = self._setup_correction(correction)
        self.memory = self._build_memory()
        self.n_exp = getattr(self.memory, 'n_exp', None)
        # hot path: SOE memory, constant order, no correction (the controller's case)
        self._fast = self.method == 'soe' and self._corr is None
        self.reset()

    # -- construction ---------------------------------------------------------------------------
    def _alpha_at(self, n):
        if not self.variable:
            return self.alpha
        t = n * self.h
        return check_order_value(self.alpha(t), t)

    def _build_memory(self):
        if self.method == 'soe':
            w_local, rho, coef = self._soe(self.alpha)
            return SOEMemory(self.p, self.m, w_local, rho, coef)
        if self.variable:
            fn = lambda lags, n: self._weights(self._alpha_at(n), lags)  # noqa: E731
        else:
            fn = lambda lags: self._weights(self.alpha, lags)  # noqa: E731
        if self.method == 'exact':
            return ExactMemory(self.p, self.m, fn, self.variable)
        keep = self.window if self.node_items else max(self.window - 1, 1)
        return ShortMemory(self.p, self.m, fn, keep, self.variable)

    def _setup_correction(self, correction):
        if correction is None:
            return None
        try:
            sig = sorted(set(float(s) for s in correction) | {0.0, 1.0})
        except (TypeError, ValueError):
            raise ValueError(f'correction must be a sequence of exponents in [0, 3], '
                             f'got {correction!r}') from None
        if any(not (0.0 <= s <= 3.0) for s in sig) or len(sig) > 10:
            raise ValueError(
                f'correction must be at most 8 exponents in [0, 3], got {correction!r}')
        sig = np.array(sig)
        j = np.arange(len(sig), dtype=float)
        minv = []
        for size in range(1, len(sig) + 1):
            M = np.power(j[None, :size], sig[:size, None])     # M[k, j] = j^sigma_k (0^0 = 1)
            minv.append(np.linalg.inv(M))
        child = type(self)(self.alpha, self.h, (len(sig),), self.method, self.eps, self.horizon,
                           self.window, None, **self._child_kwargs())
        return {'sigma': sig, 'minv': minv, 'child': child, 'scale': self.h ** -sig}

    def _child_kwargs(self):
        return {}

    def reset(self):
        """Forget all history (back to t = 0)."""
        self.n = 0
        self.memory.reset()
        self._prev = None
        self.beyond_horizon = False
        if self._corr is not None:
            self._corr['child'].reset()
            self._corr['n'] = None
            self._corr['nodes'] = np.zeros((len(self._corr['sigma']), self.m))

    # -- correction -----------------------------------------------------------------------------
    def _corr_weights(self, n, commit=None):
        """Correction weights V (J+1,) on samples 0..J at output index n, or None.

        They depend on n only (the moment operator is fed t_n^sigma), so they are computed once
        per n and the moment operator is advanced right away.
        """
        c = self._corr
        if c is None or n == 0:
            if c is not None and c.get('n') != n:
                c['child'].step(np.power(0.0, c['sigma']))
                c['n'], c['V'] = n, None
            return None
        if c.get('n') == n:
            return c['V']
        tn = n * self.h
        q = c['child'].step(np.power(tn, c['sigma']))
        if self.variable:
            exact = self._exact_powers(self._alpha_at(n), c['sigma'], tn)
        else:
            if 'unit' not in c:   # exact action on t^sigma at t = 1, times t^(sigma +- alpha)
                c['unit'] = self._exact_powers(self.alpha, c['sigma'], 1.0)
                c['shift'] = self._exact_shift(self.alpha)
            exact = c['unit'] * np.power(tn, c['sigma'] + c['shift'])
        J = min(n, len(c['sigma']) - 1)
        V = c['minv'][J] @ ((exact - q) * c['scale'])[:J + 1]
        c['n'], c['V'] = n, V
        return V

    # -- public API -----------------------------------------------------------------------------
    def step(self, x):
        """Feed x(t_n) (array of `shape`), return the operator at t_n."""
        x = check_array(x, self.shape, 'x').reshape(self.m)
        n = self.n
        if self._fast and (n or self.node_items):
            out = self.memory.step(self._item(x))
            self._prev = x
            self.n = n + 1
            if n * self.h > self.horizon:
                self.beyond_horizon = True
            return out.reshape(self.shape)
        return self._evaluate(x, True).reshape(self.shape)

    def _step_finite(self, x):
        """step() for a caller that has already checked its sample: x a float64 array of `shape`
        with finite entries, which the operator keeps (pass a fresh array). Same arithmetic as
        step(), without the input checks and copies (the FO-DSAC controller's hot path)."""
        n = self.n
        if self._fast and (n or self.node_items) and x.shape == (self.m,):
            out = self.memory.step(self._item(x))
            self._prev = x
            self.n = n + 1
            if n * self.h > self.horizon:
                self.beyond_horizon = True
            return out if self.shape == (self.m,) else out.reshape(self.shape)
        return self.step(x)

    def peek(self):
        """(lead, hist): the next step(x) returns lead * x + hist (state unchanged)."""
        hist = self._evaluate(np.zeros(self.m), False)
        return self._lead(self.n), hist.reshape(self.shape)

    def solve_step(self, fn):
        """Implicit step: x = fn(lead, hist) is fed as the next sample, where the operator's value
        at that sample is lead * x + hist. Returns x (array of `shape`). One history evaluation."""
        return self._implicit(lambda lead,
                              hist: fn(lead, hist.reshape(self.shape))).reshape(self.shape)

    def _implicit(self, fn):
        n = self.n
        if n == 0 and not self.node_items:
            raise ValueError('an implicit step needs the first sample: call step(x0) first')
        V = self._corr_weights(n)
        zero = np.zeros(self.m)
        self.memory.advance(n)
        hist = self.memory.value(self._item(zero))
        if V is not None:
            nodes = self._corr['nodes']
            J = V.shape[0] - 1
            vals = np.concatenate((nodes[:n], zero[None, :])) if n <= J else nodes[:J + 1]
            hist = hist + V @ vals
        x = np.array(fn(self._lead(n), hist), dtype=float).reshape(self.m)
        if not math.isfinite(x.sum()) and not np.isfinite(x).all():
            raise ValueError(f'the implicit step value must be finite (no NaN/Inf), got {x!r}')
        self.memory.commit(self._item(x))
        self._prev = x
        if self._corr is not None and n < len(self._corr['sigma']):
            self._corr['nodes'][n] = x
        self.n = n + 1
        if self.method == 'soe' and n * self.h > self.horizon:
            self.beyond_horizon = True
        return x

    @property
    def t(self):
        """Time of the next sample."""
        return self.n * self.h

    def _evaluate(self, x, commit):
        n = self.n
        V = self._corr_weights(n)
        if n == 0 and not self.node_items:
            out = np.zeros(self.m)
            if commit:
                self._prev = x
        else:
            self.memory.advance(n)
            item = self._item(x)
            out = self.memory.value(item)
            if commit:
                self.memory.commit(item)
                self._prev = x
        if V is not None:
            nodes = self._corr['nodes']
            J = V.shape[0] - 1
            vals = np.concatenate((nodes[:n], x[None, :])) if n <= J else nodes[:J + 1]
            out = out + V @ vals
        if commit and self._corr is not None and n < len(self._corr['sigma']):
            self._corr['nodes'][n] = x
        if commit:
            self.n = n + 1
            if self.method == 'soe' and n * self.h > self.horizon:
                self.beyond_horizon = True
        return out

    def _lead(self, n):
        lead = self._lead_plain(n)
        V = self._corr_weights(n)
        if V is not None and n < V.shape[0]:
            lead += V[n]
        return lead


class RLIntegral(_Operator):
    """Riemann-Liouville integral I^alpha by product integration (see module docstring)."""

    def __init__(self, alpha, h, shape=(), method='soe', eps=1e-10, horizon=None, window=None,
                 correction=None, rule='trapezoid'):
        self.rule = check_method(rule, ('trapezoid', 'rectangle'), 'rule')
        self.p = 2 if self.rule == 'trapezoid' else 1
        super().__init__(alpha, h, shape, method, eps, horizon, window, correction)

    def _child_kwargs(self):
        return {'rule': self.rule}

    def _weights(self, a, lags):
        if self.rule == 'trapezoid':
            A, B = W.trapezoid_weights(a, lags)
            return W.scaled_rl(a, self.h) * np.stack((A, B), axis=1)
        return (self.h ** a * rgamma(a + 1.0) * W.rectangle_weights(a, lags))[:, None]

    def _soe(self, a):
        s, w, self.soe_error = power_kernel_soe(a, self.h, self.horizon, self.eps)
        z = s * self.h
        rho = np.exp(-z)
        base = w * self.h * rho
        if self.rule == 'trapezoid':
            coef = np.stack((base * _phi(z, 'L'), base * _phi(z, 'R')), axis=1)
        else:
            coef = (base * _phi(z, '0'))[:, None]
        return self._weights(a, np.arange(1)), rho, coef

    def _exact_powers(self, a, sigma, t):
        return W.exact_power_rl(a, sigma, t)

    def _exact_shift(self, a):
        return a

    def _item(self, x):
        if self.rule == 'trapezoid':
            item = np.empty((2, self.m))
            item[0] = self._prev
            item[1] = x
            return item
        return self._prev[None, :]

    def _lead_plain(self, n):
        if n == 0 or self.rule == 'rectangle':
            return 0.0
        a = self._alpha_at(n)
        return float(W.scaled_rl(a, self.h) / (a * (a + 1.0)))

    # zero-order-hold use (FDE solver): interval with its own left and right values
    def peek_interval(self, left):
        """(lead, hist): push_interval(left, right) returns lead * right + hist."""
        left = check_array(left, self.shape, 'left').reshape(self.m)
        if self.n == 0:
            raise ValueError('peek_interval needs a first sample: call step(x0) first')
        saved = self._prev
        nodes = self._corr['nodes'] if self._corr is not None else None
        k = self.n - 1
        saved_node = nodes[k].copy() if nodes is not None and k < len(nodes) else None
        self._prev = left
        if saved_node is not None:
            nodes[k] = left
        try:
            lead, hist = self.peek()
        finally:
            self._prev = saved
            if saved_node is not None:
                nodes[k] = saved_node
        return lead, hist

    def solve_interval(self, left, fn):
        """Zero-order-hold implicit step: interval with value `left` at its start and the right
        value right = fn(lead, hist) at its end, where I at the new sample is lead * right +
        hist."""
        if self.n == 0:
            raise ValueError('solve_interval needs a first sample: call step(x0) first')
        left = np.asarray(left, dtype=float).reshape(self.m)
        self._prev = left
        if self._corr is not None and self.n - 1 < len(self._corr['sigma']):
            self._corr['nodes'][self.n - 1] = left
        return self._implicit(fn)

    def push_interval(self, left, right):
        """Commit the interval [t_{n-1}, t_n] with values left at t_{n-1}+ and right at t_n-."""
        if self.n == 0:
            raise ValueError('push_interval needs a first sample: call step(x0) first')
        left = check_array(left, self.shape, 'left').reshape(self.m)
        self._prev = left
        if self._corr is not None and self.n - 1 < len(self._corr['sigma']):
            self._corr['nodes'][self.n - 1] = left
        return self.step(right)


class CaputoDerivative(_Operator):
    """Caputo derivative by the L1 scheme (see module docstring)."""

    def _weights(self, a, lags):
        return (W.scaled_l1(a, self.h) * W.l1_weights(a, lags))[:, None]

    def _soe(self, a):
        c0 = W.scaled_l1(a, self.h)
        if a >= 1.0:
            self.soe_error = 0.0
            return [[c0]], np.zeros(0), np.zeros((0, 1))
        s, w, self.soe_error = power_kernel_soe(1.0 - a, self.h, self.horizon, self.eps)
        z = s * self.h
        rho = np.exp(-z)
        return [[c0]], rho, (w * rho * _phi(z, '0'))[:, None]

    def _exact_powers(self, a, sigma, t):
        out = W.exact_power_rld(a, sigma, t)
        return np.where(sigma == 0, 0.0, out)

    def _exact_shift(self, a):
        return -a

    def _item(self, x):
        return (x - self._prev)[None, :]

    def _lead_plain(self, n):
        return 0.0 if n == 0 else float(W.scaled_l1(self._alpha_at(n), self.h))


class GLDerivative(_Operator):
    """Grünwald-Letnikov derivative (see module docstring)."""
    node_items = True

    def _weights(self, a, lags):
        lags = np.asarray(lags)
        return (self.h ** -a * W.gl_weights(a, int(lags.max()) + 1)[lags])[:, None]

    def _soe(self, a):
        local = self._weights(a, np.arange(2))
        if a >= 1.0:
            self.soe_error = 0.0
            return local, np.zeros(0), np.zeros((0, 1))
        kmax = max(self.horizon / self.h, 4.0)
        r, c, self.soe_error = gl_weights_soe(a, 2, float(f'{kmax:.6g}'), self.eps)
        return local, r, (self.h ** -a * c * r ** 2)[:, None]

    def _exact_powers(self, a, sigma, t):
        return W.exact_power_rld(a, sigma, t)

    def _exact_shift(self, a):
        return -a

    def _item(self, x):
        return x[None, :]

    def _lead_plain(self, n):
        return float(self.h ** -self._alpha_at(n))
