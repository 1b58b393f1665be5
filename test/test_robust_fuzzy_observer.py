"""Fuzzy-logic approximator and robust adaptive fuzzy state observer (source 002 eqs 8-43)."""
import numpy as np
import pytest

from fo_control_ros.models.config import ConfigError
from fo_control_ros.robust.fuzzy import FuzzyApproximator
from fo_control_ros.robust.observer import FuzzyStateObserver


def test_basis_is_a_partition_of_unity_and_matches_the_product_rule():
    fz = FuzzyApproximator([[-1, 0, 1], [-2, 2]], widths=[0.7, 1.5], n_out=2)
    x = np.array([0.3, -0.4])
    xi = fz.basis(x)
    assert xi.shape == (6,) and xi.sum() == pytest.approx(1.0) and np.all(xi > 0)
    mu0 = np.exp(-((0.3 - np.array([-1, 0, 1])) / 0.7) ** 2)
    mu1 = np.exp(-((-0.4 - np.array([-2, 2])) / 1.5) ** 2)
    prod = np.outer(mu0, mu1).ravel()
    assert np.allclose(xi, prod / prod.sum())


def test_sigmoid_shoulders_cover_the_line():
    fz = FuzzyApproximator([(-2.0, -1.5, -0.5, 0.5, 1.5, 2.0)], shoulders=5.0)
    assert fz.memberships(0, -10.0)[0] == pytest.approx(1.0)
    assert fz.memberships(0, 10.0)[-1] == pytest.approx(1.0)
    assert fz.memberships(0, -2.0)[0] == pytest.approx(0.5)
    assert np.isfinite(fz.basis([1e6])).all()


def test_gradient_law_learns_a_function_and_projection_bounds_theta():
    fz = FuzzyApproximator([np.linspace(-3, 3, 9)], widths=0.75, n_out=1)
    f = lambda x: np.sin(x) + 0.3 * x
    rng = np.random.default_rng(0)
    for _ in range(20000):
        x = rng.uniform(-3, 3, 1)
        fz.theta = fz.theta + 0.05 * fz.rate(x, f(x) - fz(x), 1.0)
    xs = np.linspace(-2.5, 2.5, 51)
    err = max(abs(f(x) - fz([x])[0]) for x in xs)
    assert err < 0.05
    small = FuzzyApproximator([np.linspace(-3, 3, 9)], widths=0.75, bound=0.5)
    for _ in range(2000):
        small.theta = small.project(small.theta + 0.05 * small.rate([1.0], [10.0], 1.0))
    assert np.linalg.norm(small.theta) <= 0.5 + 1e-12


@pytest.mark.parametrize('kwargs, key', [
    (dict(centers=[]), 'centers'),
    (dict(centers=[[0.0, np.nan]]), 'centers[0]'),
    (dict(centers=[[0, 1]], widths=0.0), 'widths'),
    (dict(centers=[[0, 1]], shoulders=5.0), 'centers[0]'),
    (dict(centers=[[0, 1]], n_out=0), 'n_out'),
    (dict(centers=[[0, 1]], theta0=10.0, bound=1.0), 'theta0'),
])
def test_fuzzy_bad_parameters_refused(kwargs, key):
    with pytest.raises(ConfigError) as exc:
        FuzzyApproximator(**kwargs)
    assert exc.value.key == key


def test_observer_converges_on_a_known_plant_with_an_unknown_nonlinearity():
    # two damped oscillators x_i2' = f_i(x) + u_i, f unknown to the observer
    n = 2
    fz = FuzzyApproximator([np.linspace(-2, 2, 3)] * 4, widths=1.5, n_out=2, bound=20.0)
    obs = FuzzyStateObserver(n, fz, l=[[3.0, 2.0], [3.0, 2.0]], gamma_f=2.0, gamma_w1=0.5, gamma_h=0.5,
                             g0=20.0, x_hat0=np.zeros(4))
    f = lambda x: np.array([-x[0] - 0.5 * x[1], -2 * x[2] - 0.4 * x[3] + 0.2 * np.sin(x[0])])
    x = np.array([1.0, 0.0, -0.5, 0.5])
    s = obs.initial_state()
    dt = 1e-3
    errs = []
    for k in range(20000):
        t = k * dt
        u = np.array([np.sin(t), np.cos(1.3 * t)])
        y = x[[0, 2]]
        ds = obs.derivative(s, y, u, s[:4])
        x = x + dt * (obs.A @ x + obs.B @ (f(x) + u))
        s = obs.project(s + dt * ds)
        errs.append(np.abs(x - s[:4]).max())
    errs = np.array(errs)
    assert errs[0] > 0.9 and errs[-2000:].max() < 0.1 * errs[0]
    assert np.allclose(obs.A0.T @ obs.P + obs.P @ obs.A0, -np.eye(4))


def test_observer_bad_gains_refused():
    fz = FuzzyApproximator([[0.0]] * 2, n_out=1)
    with pytest.raises(ConfigError) as exc:
        FuzzyStateObserver(1, fz, l=[[-1.0, 1.0]])
    assert exc.value.key == 'l'
    with pytest.raises(ConfigError) as exc:
        FuzzyStateObserver(1, fz, l=[[1.0, 1.0]], g0=0.0)
    assert exc.value.key == 'g0'
    with pytest.raises(ConfigError) as exc:
        FuzzyStateObserver(2, fz, l=[[1.0, 1.0]] * 2)
    assert exc.value.key == 'approximator'
