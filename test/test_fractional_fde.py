"""Relaxation C D^alpha x = -lambda x against x0 E_alpha(-lambda t^alpha), and convergence orders."""
import numpy as np
import pytest
from scipy.special import gamma

from fo_control_ros.fractional import (CaputoDerivative, FDESolver, GLDerivative, RLIntegral,
                                       auto_correction, mittag_leffler, solve_fde)

ALPHAS = (0.3, 0.5, 0.7, 0.9, 1.0)
LAM, X0, H, T_END = 1.0, 1.0, 1e-3, 10.0


def analytic(t, a):
    return X0 * mittag_leffler(-LAM * t ** a, a)


@pytest.mark.parametrize('memory', ['soe', 'exact'])
@pytest.mark.parametrize('alpha', ALPHAS)
def test_relaxation_fde_solver(alpha, memory):
    t, x = solve_fde(([[-LAM]], None), alpha, H, [X0], T_END, memory=memory)
    err = np.max(np.abs(x[:, 0] - analytic(t, alpha)))
    print(f'FDESolver trapezoid memory={memory} alpha={alpha}: max error {err:.2e} on [0, {T_END}]')
    assert err <= 1e-4


@pytest.mark.parametrize('alpha', ALPHAS)
def test_relaxation_fde_solver_abm_nonlinear_interface(alpha):
    # f as a callable (the nonlinear path); ABM predictor-corrector with 3 corrector passes
    solver = FDESolver(lambda t, x, u: -LAM * x, alpha, H, [X0], memory='soe', scheme='abm',
                       corrector_iterations=3)
    xs = [X0] + [solver.step()[0] for _ in range(int(T_END / H))]
    t = H * np.arange(len(xs))
    err = np.max(np.abs(np.array(xs) - analytic(t, alpha)))
    print(f'FDESolver abm alpha={alpha}: max error {err:.2e}')
    assert err <= 1e-4


def _relax_with_operator(alpha, h, n_steps, sub=32):
    """Implicit steps x_n = x0 + I^alpha[-lambda x](t_n) with the streaming RLIntegral (SOE).

    peek() gives I at the next sample as lead * f_n + hist, so the step is solved exactly. The
    first len(exponents) - 2 samples, where the starting correction has fewer samples than
    exponents, come from the same construction at step h / sub.
    """
    exps = auto_correction(alpha)
    op = RLIntegral(alpha, h, method='soe', correction=exps)
    n_start = max(1, len(op._corr['sigma']) - 2) if exps else 0
    fine = _relax_with_operator(alpha, h / sub, n_start * sub, 0)[::sub] if (n_start and sub) else None
    x = np.empty(n_steps + 1)
    x[0] = X0
    op.step(-LAM * X0)
    for n in range(1, n_steps + 1):
        lead, hist = op.peek()
        x[n] = fine[n] if (fine is not None and n < len(fine)) else (X0 + hist) / (1.0 + LAM * lead)
        op.step(-LAM * x[n])
    return x


@pytest.mark.parametrize('alpha', ALPHAS)
def test_relaxation_streaming_operator(alpha):
    n = int(T_END / H)
    x = _relax_with_operator(alpha, H, n)
    t = H * np.arange(n + 1)
    err = np.max(np.abs(x - analytic(t, alpha)))
    print(f'streaming RLIntegral(soe) implicit alpha={alpha}: max error {err:.2e}')
    assert err <= 1e-4


@pytest.mark.parametrize('alpha', ALPHAS)
def test_relaxation_streaming_caputo_l1_implicit(alpha):
    # the L1 route: lead * x_n + hist = -lambda x_n; first order for this non-smooth solution,
    # so it is checked at h = 1e-3 against a bound that its O(h) error meets (printed)
    n = int(T_END / H)
    op = CaputoDerivative(alpha, H, method='soe', correction=auto_correction(alpha))
    x = np.empty(n + 1)
    x[0] = X0
    op.step(X0)
    for k in range(1, n + 1):
        lead, hist = op.peek()
        x[k] = -hist / (lead + LAM)
        op.step(x[k])
    t = H * np.arange(n + 1)
    err = np.max(np.abs(x - analytic(t, alpha)))
    print(f'streaming CaputoDerivative(L1, soe) implicit alpha={alpha}: max error {err:.2e}')
    assert err <= 2e-3


def _orders(errors):
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])


HS = [1 / 50, 1 / 100, 1 / 200, 1 / 400]


@pytest.mark.parametrize('alpha', (0.3, 0.5, 0.7, 0.9))
def test_observed_orders(alpha):
    ref = analytic(np.array([1.0]), alpha)[0]
    res = {}
    for scheme in ('trapezoid', 'gl', 'l1'):
        errs = []
        for h in HS:
            _, x = solve_fde(([[-LAM]], None), alpha, h, [X0], 1.0, memory='exact',
                             scheme=scheme, correction=None)
            errs.append(abs(x[-1, 0] - ref))
        res[scheme] = _orders(errs)
    # L1 reaches 2 - alpha for smooth functions (C D^alpha t^2); on the relaxation solution
    # (x - x0 ~ t^alpha) it is first order at fixed t, which is printed for information.
    errs = []
    for h in HS:
        n = int(round(1 / h))
        op = CaputoDerivative(alpha, h, method='exact')
        y = [op.step((k * h) ** 2) for k in range(n + 1)][-1]
        errs.append(abs(y - gamma(3) / gamma(3 - alpha)))
    res['l1_t2'] = _orders(errs)
    print(f'alpha={alpha}: observed orders (h = 1/50 .. 1/400, error at t = 1)')
    print(f'  PI trapezoid (relaxation) {np.round(res["trapezoid"], 3)}  expected {1 + alpha}')
    print(f'  GL           (relaxation) {np.round(res["gl"], 3)}  expected 1')
    print(f'  L1           (C D^a t^2)  {np.round(res["l1_t2"], 3)}  expected {2 - alpha}')
    print(f'  L1           (relaxation) {np.round(res["l1"], 3)}  (non-smooth solution: ~1)')
    assert abs(res['trapezoid'][-1] - (1 + alpha)) <= 0.15
    assert abs(res['gl'][-1] - 1.0) <= 0.15
    assert abs(res['l1_t2'][-1] - (2 - alpha)) <= 0.15


def test_gl_operator_order_on_smooth_function():
    alpha = 0.6
    errs = []
    for h in HS:
        n = int(round(1 / h))
        op = GLDerivative(alpha, h, method='exact')
        y = [op.step((k * h) ** 3) for k in range(n + 1)][-1]
        errs.append(abs(y - gamma(4) / gamma(4 - alpha)))
    p = _orders(errs)
    print(f'GL operator on t^3, alpha={alpha}: orders {np.round(p, 3)}')
    assert abs(p[-1] - 1.0) <= 0.15


def test_linear_system_with_input_matches_scalar_solutions():
    # decoupled 2-state system with a constant input: x_i = x_i0 E(-l t^a) + b u t^a E_{a,a+1}(-l t^a)
    a, h = 0.6, 1e-3
    A = np.diag([-1.0, -3.0])
    B = np.array([[1.0], [2.0]])
    t, x = solve_fde((A, B), a, h, [1.0, 0.0], 3.0, u=lambda t: [0.5])
    for i, (lam, b, x0) in enumerate(((1.0, 1.0, 1.0), (3.0, 2.0, 0.0))):
        z = -lam * t ** a
        ref = x0 * mittag_leffler(z, a) + b * 0.5 * t ** a * mittag_leffler(z, a, a + 1.0)
        err = np.max(np.abs(x[:, i] - ref))
        print(f'forced linear FDE state {i}: max error {err:.2e}')
        assert err <= 1e-4


def test_zero_order_hold_input_jump_alpha_one_is_exact_trapezoid():
    # alpha = 1: the scheme is the implicit trapezoid rule with u held over each step
    h = 0.01
    s = FDESolver(([[-2.0]], [[1.0]]), 1.0, h, [1.0])
    x = 1.0
    for k in range(200):
        u = 1.0 if k < 100 else -1.0
        x = ((1 - h) * x + h * u) / (1 + h)     # x + h/2 (-2x + u - 2x' + u)
        assert abs(s.step([u])[0] - x) <= 1e-13


def test_nonlinear_newton_path():
    # callable f through the implicit trapezoid (Newton): the relaxation again ...
    t, x = solve_fde(lambda t, x, u: -LAM * x, 0.5, H, [X0], 3.0, memory='soe')
    err = np.max(np.abs(x[:, 0] - analytic(t, 0.5)))
    assert err <= 1e-4
    # ... and a nonlinear, forced ODE at alpha = 1 against scipy's solve_ivp
    from scipy.integrate import solve_ivp
    f = lambda t, x, u: -x ** 3 + np.sin(t)  # noqa: E731
    t, x = solve_fde(f, 1.0, 1e-3, [1.0], 5.0)
    ref = solve_ivp(lambda t, y: f(t, y, None), (0.0, 5.0), [1.0], t_eval=t, rtol=1e-11, atol=1e-12).y[0]
    err = np.max(np.abs(x[:, 0] - ref))
    print(f'nonlinear x\' = -x^3 + sin t, trapezoid h=1e-3: max error {err:.1e}')
    assert err <= 1e-6


def test_nonlinear_fractional_self_convergence_and_memories_agree():
    f = lambda t, x, u: np.array([x[1], -np.sin(x[0]) - 0.3 * x[1]])  # noqa: E731
    a = 0.8
    _, x1 = solve_fde(f, a, 2e-3, [1.0, 0.0], 4.0, memory='exact')
    _, x2 = solve_fde(f, a, 1e-3, [1.0, 0.0], 4.0, memory='exact')
    _, x3 = solve_fde(f, a, 1e-3, [1.0, 0.0], 4.0, memory='soe')
    diff = np.max(np.abs(x1[-1] - x2[-1]))
    print(f'pendulum alpha={a}: |x(h=2e-3) - x(h=1e-3)| at t=4: {diff:.1e}; soe vs exact '
          f'{np.max(np.abs(x3 - x2)):.1e}')
    assert diff <= 1e-5
    assert np.max(np.abs(x3 - x2)) <= 1e-8


def test_array_input_reset_and_state():
    u = np.ones((1000, 1))
    t, x = solve_fde(([[-1.0]], [[1.0]]), 0.7, 1e-3, [0.0], 1.0, u=u)
    s = FDESolver(([[-1.0]], [[1.0]]), 0.7, 1e-3, [0.0])
    for k in range(1000):
        s.step(u[k])
    assert np.allclose(s.x, x[-1], rtol=0, atol=1e-15) and abs(s.t - 1.0) < 1e-12
    s.reset()
    assert s.n == 0 and np.all(s.x == 0.0)
    for k in range(1000):
        s.step(u[k])
    assert np.allclose(s.x, x[-1], rtol=0, atol=1e-15)
    # step response of C D^a x = -x + u: x = t^a E_{a,a+1}(-t^a)
    ref = t ** 0.7 * mittag_leffler(-t ** 0.7, 0.7, 1.7)
    assert np.max(np.abs(x[:, 0] - ref)) <= 1e-4
