"""Streaming operators: power-law identities, SOE against exact memory, variable order, alpha = 1."""
import math

import numpy as np
import pytest
from scipy.special import gamma

from fo_control_ros.fractional import (CaputoDerivative, GLDerivative, RLIntegral, caputo_l1,
                                       gl_derivative, power_kernel_soe, rl_integral)


def run(op, xs):
    return np.array([op.step(x) for x in xs])


@pytest.mark.parametrize('alpha', (0.3, 0.5, 0.8, 1.0))
def test_caputo_of_power_identity(alpha):
    h, n = 1e-3, 2000
    t = h * np.arange(n + 1)
    for k in (1.0, 2.0, 1.5):
        ref = gamma(k + 1) / gamma(k + 1 - alpha) * t ** (k - alpha)
        plain = run(CaputoDerivative(alpha, h, method='exact'), t ** k)
        # L1 interpolates linearly: exact for k = 1; otherwise O(h^(2-alpha)), limited to
        # O(h^(k-alpha)) at the first step for a non-smooth t^k (max norm)
        tol = 1e-12 if k == 1.0 else 5 * h ** min(2 - alpha, k - alpha)
        err = np.max(np.abs(plain[1:] - ref[1:]) / np.abs(ref[1:]).max())
        # with a starting correction for t^k the rule reproduces the identity to round-off once
        # the correction has all its samples (n >= 2: exponents {0, 1, k})
        corr = run(CaputoDerivative(alpha, h, method='soe', correction=(k,)), t ** k)
        err_c = np.max(np.abs(corr[2:] - ref[2:])) / np.abs(ref[1:]).max()
        print(f'C D^{alpha} t^{k}: L1 rel. error {err:.1e} (bound {tol:.1e}), corrected {err_c:.1e}')
        assert err <= tol
        assert err_c <= 1e-9


@pytest.mark.parametrize('alpha', (0.3, 0.5, 0.8, 1.0))
def test_rl_integral_of_power_identity(alpha):
    h, n = 1e-3, 2000
    t = h * np.arange(n + 1)
    for b in (0.0, 1.0, 2.0, 0.5):
        ref = gamma(b + 1) / gamma(b + 1 + alpha) * t ** (b + alpha)
        plain = run(RLIntegral(alpha, h, method='exact'), t ** b)
        # exact for b = 0, 1; else O(h^min(2, 1+b)) away from 0, O(h^(b+alpha)) at the first step
        tol = 1e-12 if b in (0.0, 1.0) else 5 * h ** min(2.0, 1 + b)
        away = t >= 0.1
        err = np.max(np.abs(plain - ref)[away]) / np.abs(ref).max()
        err0 = np.max(np.abs(plain - ref)) / np.abs(ref).max()
        assert err0 <= max(tol, 5 * h ** (b + alpha))
        corr = run(RLIntegral(alpha, h, method='soe', correction=(b,)), t ** b)
        err_c = np.max(np.abs(corr[2:] - ref[2:])) / np.abs(ref).max()
        print(f'I^{alpha} t^{b}: PI trapezoid rel. error {err:.1e} for t >= 0.1 (bound {tol:.1e}), '
              f'{err0:.1e} overall, corrected {err_c:.1e}')
        assert err <= tol
        assert err_c <= 1e-9


@pytest.mark.parametrize('alpha', (0.4, 0.9))
def test_gl_of_power_identity(alpha):
    h, n = 1e-3, 2000
    t = h * np.arange(n + 1)
    ref = gamma(3) / gamma(3 - alpha) * t[1:] ** (2 - alpha)
    out = run(GLDerivative(alpha, h, method='exact'), t ** 2)[1:]
    err = np.max(np.abs(out - ref)) / ref.max()
    print(f'GL D^{alpha} t^2: rel. error {err:.1e}')
    assert err <= 3 * h


def _signal(n, h):
    t = h * np.arange(n)
    return np.stack((1.0 + 0.5 * np.sin(3.0 * t) + 0.01 * t, np.cos(0.7 * t) ** 2), axis=1)


@pytest.mark.parametrize('cls,oracle', [
    (RLIntegral, lambda x, a, h: rl_integral(x, a, h)),
    (CaputoDerivative, lambda x, a, h: caputo_l1(x, a, h)),
    (GLDerivative, lambda x, a, h: gl_derivative(x, a, h)),
])
def test_soe_matches_exact_over_1e5_steps(cls, oracle):
    # exact full memory over 1e5 samples through the FFT oracle (same weights, O(n log n));
    # the streaming exact operator is checked against the oracle on the first samples
    alpha, h, n = 0.6, 1e-3, 100_000
    x = _signal(n, h)
    ref = oracle(x, alpha, h)
    exact = cls(alpha, h, shape=(2,), method='exact')
    assert np.allclose(run(exact, x[:3000]), ref[:3000], rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    soe = cls(alpha, h, shape=(2,), method='soe', eps=1e-10)
    out = run(soe, x)
    rel = np.max(np.abs(out - ref)) / np.max(np.abs(ref))
    print(f'{cls.__name__} SOE eps=1e-10: N_exp = {soe.n_exp}, kernel error {soe.soe_error:.1e}, '
          f'max rel. error vs exact over 1e5 steps {rel:.2e}')
    assert soe.soe_error <= 1e-10
    assert rel <= 1e-8
    assert 10 <= soe.n_exp <= 120
    # bounded memory: the history is the (N_exp, size) array and at most one pending item
    assert soe.memory.H.shape == (soe.n_exp, 2) and len(soe.memory.recent) <= 1


def test_soe_kernel_fit_meets_eps_and_grows_slowly():
    for eps in (1e-6, 1e-9, 1e-12):
        s, w, err = power_kernel_soe(0.5, 1e-3, 1e3, eps)
        t = np.geomspace(1e-3, 1e3, 3001)
        k = t ** -0.5 / math.gamma(0.5)
        rel = np.max(np.abs(np.exp(-np.outer(t, s)) @ w - k) / k)
        print(f'eps={eps:g}: N_exp={len(s)}, checked rel. error {rel:.1e}')
        assert rel <= 1.5 * eps
    n6 = len(power_kernel_soe(0.5, 1e-3, 1e3, 1e-9)[0])
    n9 = len(power_kernel_soe(0.5, 1e-3, 1e6, 1e-9)[0])
    assert n9 <= 1.6 * n6      # logarithmic in T/h


def test_beyond_horizon_keeps_running_and_flags_it():
    alpha, h = 0.5, 1e-2
    soe = RLIntegral(alpha, h, method='soe', horizon=10.0)
    x = np.ones(3000)
    out = run(soe, x)
    ref = rl_integral(x, alpha, h)
    rel = np.abs(out - ref) / ref.max()
    print(f'SOE horizon 10 s: rel. error at t<=10: {rel[:1001].max():.1e}, at t=30: {rel[-1]:.1e}')
    assert soe.beyond_horizon
    assert rel[:1001].max() <= 1e-9
    assert np.all(np.isfinite(out)) and rel[-1] < 0.5


@pytest.mark.parametrize('method', ('exact', 'soe', 'short'))
def test_alpha_one_is_trapezoid_and_rectangle(method):
    h = 1e-3
    rng = np.random.default_rng(1)
    x = rng.normal(size=(500, 3, 15))
    trap = run(RLIntegral(1.0, h, shape=(3, 15), method=method, window=600), x)
    ref = np.concatenate((np.zeros((1, 3, 15)), np.cumsum(0.5 * h * (x[1:] + x[:-1]), axis=0)))
    assert np.max(np.abs(trap - ref)) <= 1e-12
    rect = run(RLIntegral(1.0, h, shape=(3, 15), method=method, window=600, rule='rectangle'), x)
    ref = np.concatenate((np.zeros((1, 3, 15)), np.cumsum(h * x[:-1], axis=0)))
    assert np.max(np.abs(rect - ref)) <= 1e-12
    d = run(CaputoDerivative(1.0, h, shape=(3, 15), method=method, window=600), x)
    assert np.max(np.abs(d[1:] - np.diff(x, axis=0) / h)) <= 1e-9


def test_matrix_state_is_elementwise():
    h, alpha = 1e-3, 0.7
    rng = np.random.default_rng(2)
    x = rng.normal(size=(300, 3, 15))
    full = run(RLIntegral(alpha, h, shape=(3, 15)), x)
    one = run(RLIntegral(alpha, h), x[:, 1, 7])
    assert np.max(np.abs(full[:, 1, 7] - one)) <= 1e-13


def test_variable_order_constant_equals_constant_order():
    h, n = 1e-3, 1500
    x = _signal(n, h)
    for cls in (RLIntegral, CaputoDerivative, GLDerivative):
        for method in ('exact', 'short'):
            const = run(cls(0.6, h, shape=(2,), method=method, window=400), x)
            var = run(cls(lambda t: 0.6, h, shape=(2,), method=method, window=400), x)
            assert np.max(np.abs(var - const)) <= 1e-12 * np.max(np.abs(const))


def test_variable_order_definitions_on_linear_and_constant_inputs():
    # source 000 Definitions 1-2 with the order taken at the current time t:
    # C D^q(t) t = t^(1-q(t)) / Gamma(2-q(t)),  I^q(t) 1 = t^q(t) / Gamma(1+q(t)).
    # L1 and PI trapezoid are exact for these inputs, so the match is to round-off.
    h, n = 1e-3, 3000
    t = h * np.arange(n + 1)
    q = lambda s: 0.5 + 0.3 * np.sin(2.0 * s)  # noqa: E731
    d = run(CaputoDerivative(q, h, method='exact'), t)
    assert np.max(np.abs(d[1:] - t[1:] ** (1 - q(t[1:])) / gamma(2 - q(t[1:])))) <= 1e-11
    i = run(RLIntegral(q, h, method='exact'), np.ones(n + 1))
    assert np.max(np.abs(i[1:] - t[1:] ** q(t[1:]) / gamma(1 + q(t[1:])))) <= 1e-11


def test_short_memory_error_bound():
    # |D_L - D| <= M (L h)^-alpha / Gamma(1 - alpha) for |x| <= M (GL, Podlubny)
    alpha, h, L, n = 0.5, 1e-2, 200, 3000
    x = np.sin(0.3 * h * np.arange(n)) + 0.5
    M = np.max(np.abs(x))
    exact = gl_derivative(x, alpha, h)
    short = run(GLDerivative(alpha, h, method='short', window=L), x)
    err = np.max(np.abs(short - exact))
    bound = M * (L * h) ** -alpha / gamma(1 - alpha)
    print(f'GL short memory L={L}: max error {err:.2e} <= bound {bound:.2e}')
    assert err <= bound
    assert np.max(np.abs(short[:L] - exact[:L])) <= 1e-10     # inside the window: exact


def test_peek_and_implicit_step_predict_step():
    # op goes through peek()+step() or solve_step(); twin through plain step(): same values
    for cls in (RLIntegral, CaputoDerivative, GLDerivative):
        for method, corr in (('exact', (0.4, 0.8)), ('soe', (0.4, 0.8)), ('soe', None)):
            op = cls(0.4, 1e-3, shape=(2,), method=method, correction=corr)
            twin = cls(0.4, 1e-3, shape=(2,), method=method, correction=corr)
            rng = np.random.default_rng(3)
            x = rng.normal(size=2)
            op.step(x)
            twin.step(x)
            for k in range(40):
                x = rng.normal(size=2)
                if k % 2:
                    lead, hist = op.peek()
                    y = op.step(x)
                    assert np.allclose(y, lead * x + hist, rtol=1e-12, atol=1e-12)
                else:
                    got = {}

                    def fn(lead, hist):
                        got['y'] = lead * x + hist
                        return x

                    assert np.array_equal(op.solve_step(fn), x)
                    y = got['y']
                assert np.allclose(twin.step(x), y, rtol=1e-12, atol=1e-12)


def test_input_buffer_reuse_does_not_corrupt_history():
    buf = np.zeros(4)
    a = RLIntegral(0.5, 1e-3, shape=(4,))
    b = RLIntegral(0.5, 1e-3, shape=(4,))
    for k in range(50):
        buf[:] = k
        ya = a.step(buf)
        yb = b.step(np.full(4, float(k)))
    assert np.array_equal(ya, yb)


def test_reset_restarts_from_zero_history():
    x = _signal(400, 1e-3)
    for cls in (RLIntegral, CaputoDerivative, GLDerivative):
        for method, corr in (('exact', None), ('short', None), ('soe', None), ('soe', (0.6,))):
            op = cls(0.6, 1e-3, shape=(2,), method=method, window=100, correction=corr)
            first = run(op, x)
            op.reset()
            assert op.n == 0 and op.t == 0.0
            assert np.array_equal(run(op, x), first)
