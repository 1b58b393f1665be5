"""RBF network, Szász-Mirakyan operator, (VO) command filter and the VO FDE solver."""
import math

import numpy as np
import pytest

from fo_control_ros.fractional import mittag_leffler
from fo_control_ros.fractional.vo_fde import VOFDESolver
from fo_control_ros.robust.command_filter import CommandFilter
from fo_control_ros.robust.rbf import RBFNetwork
from fo_control_ros.robust.szasz import szasz_basis, szasz_operator, szasz_weights


def test_rbf_fits_a_smooth_function_in_two_dimensions():
    net = RBFNetwork.grid([-1, -1], [1, 1], [7, 7], 0.4)
    assert net.size == 49 and net.dim == 2
    g = np.linspace(-0.9, 0.9, 15)
    X = np.array([(a, b) for a in g for b in g])
    y = np.sin(2 * X[:, 0]) * np.cos(X[:, 1])
    th = net.fit(X, y)
    err = max(abs(net.value(th, x) - v) for x, v in zip(X, y))
    assert err < 5e-3
    S = net.basis([0.0, 0.0])
    assert S.shape == (49,) and np.all((S > 0) & (S <= 1))
    with pytest.raises(ValueError, match='widths'):
        RBFNetwork([[0.0], [1.0]], [1.0, -1.0])


def test_szasz_operator_converges_as_mu_grows():
    f = lambda x: math.exp(-x) * math.sin(3 * x) + 1.0     # noqa: E731
    t = np.linspace(0, 2, 41)
    errs = []
    for mu in (5.0, 20.0, 80.0):
        N = int(6 * mu) + 20
        approx = szasz_operator(f, t, N, mu)
        errs.append(np.max(np.abs(approx - np.array([f(x) for x in t]))))
    assert errs[0] > errs[1] > errs[2] and errs[2] < 0.05
    # the paper's normalisation: theta = [f(0), f(1), f(2)/2!, ...], phi = [e^-t, t e^-t, ...]
    th = szasz_weights(f, 4)
    assert np.allclose(th, [f(0), f(1), f(2) / 2, f(3) / 6, f(4) / 24])
    assert np.allclose(szasz_basis(1.5, 4), [1.5 ** k * math.exp(-1.5) for k in range(5)])
    with pytest.raises(ValueError, match='N'):
        szasz_basis(1.0, -1)


def test_integer_command_filter_is_the_second_order_lag():
    h, w, z = 1e-3, 30.0, 0.7
    cf = CommandFilter(w, z, h)
    t = np.arange(0, 2, h)
    out = np.array([cf.step(1.0 + 0.0 * tk) for tk in t])   # a = 1 from t = 0 (x_c(0) = a(0))
    assert np.allclose(out[:, 0], 1.0) and np.allclose(out[:, 1], 0.0)
    cf.reset()
    a = np.sin(3 * t)
    out = np.array([cf.step(ak) for ak in a])
    # steady state of w^2 / (s^2 + 2 z w s + w^2) at 3 rad/s
    G = w * w / complex(w * w - 9.0, 2 * z * w * 3.0)
    late = t > 1.0
    ref = abs(G) * np.sin(3 * t + np.angle(G))
    assert np.max(np.abs(out[late, 0] - ref[late])) < 5e-3
    # D x_c = w psi_2 matches the derivative of the output
    d = np.gradient(out[:, 0], h)
    assert np.max(np.abs(d[late] - out[late, 1])) < 2e-2


def test_vo_command_filter_memories_agree():
    q = lambda t: 0.95 + 0.002 * min(t, 1.0)                 # noqa: E731
    h = 5e-3
    a = np.sin(2 * h * np.arange(400))
    ex = CommandFilter(4.0, 0.32, h, shape=2, order=q)
    sh = CommandFilter(4.0, 0.32, h, shape=2, order=q, method='short', window=400)
    o1 = np.array([ex.step([v, -v])[0] for v in a])
    o2 = np.array([sh.step([v, -v])[0] for v in a])
    assert np.max(np.abs(o1 - o2)) < 1e-12 and np.allclose(o1[:, 0], -o1[:, 1])
    with pytest.raises(ValueError, match='zeta'):
        CommandFilter(4.0, 1.5, h)


@pytest.mark.parametrize('q', [0.6, 0.95])
def test_vo_fde_solver_relaxation_against_mittag_leffler(q):
    h = 2e-3
    lin = VOFDESolver((np.array([[-2.0]]), None), lambda t: q, h, [1.0])
    non = VOFDESolver(lambda t, x, u: -2.0 * x, q, h, [1.0], method='exact')
    soe = VOFDESolver(lambda t, x, u: -2.0 * x, q, h, [1.0])
    xs = np.array([[lin.step()[0], non.step()[0], soe.step()[0]] for _ in range(500)])
    t = h * np.arange(1, 501)
    ml = np.real(mittag_leffler(-2.0 * t ** q, q))
    assert np.max(np.abs(xs[:, 0] - ml)) < 1.5e-2          # L1 start-up error (t^q solution)
    assert np.max(np.abs(xs[t >= 0.2, 0] - ml[t >= 0.2])) < 3e-3
    assert np.allclose(xs[:, 0], xs[:, 1], atol=1e-9) and np.allclose(xs[:, 1], xs[:, 2], atol=1e-7)
