"""Every bad argument is rejected with a ValueError naming the argument and its accepted range."""
import numpy as np
import pytest

from fo_control_ros.fractional import (CaputoDerivative, FDESolver, GLDerivative, RLIntegral,
                                       mittag_leffler, oustaloup, power_kernel_soe, rl_integral,
                                       solve_fde)

OPS = (RLIntegral, CaputoDerivative, GLDerivative)


@pytest.mark.parametrize('cls', OPS)
@pytest.mark.parametrize('alpha', [0.0, -0.2, 1.5, float('nan'), float('inf'), 'half', None])
def test_alpha_out_of_range(cls, alpha):
    with pytest.raises(ValueError, match=r'alpha.*\(0, 1\]'):
        cls(alpha, 1e-3)


@pytest.mark.parametrize('cls', OPS)
@pytest.mark.parametrize('h', [0.0, -1e-3, float('nan'), float('inf'), 'x'])
def test_h_not_positive(cls, h):
    with pytest.raises(ValueError, match=r'h must be a finite number > 0'):
        cls(0.5, h)


@pytest.mark.parametrize('cls', OPS)
def test_other_constructor_arguments(cls):
    with pytest.raises(ValueError, match=r"method must be one of 'soe', 'exact', 'short'"):
        cls(0.5, 1e-3, method='fast')
    with pytest.raises(ValueError, match=r'shape must be a tuple of positive ints'):
        cls(0.5, 1e-3, shape=(3, 0))
    with pytest.raises(ValueError, match=r'eps must be in \[1e-15, 1\)'):
        cls(0.5, 1e-3, eps=1e-20)
    with pytest.raises(ValueError, match=r'eps must be a finite number > 0'):
        cls(0.5, 1e-3, eps=-1.0)
    with pytest.raises(ValueError, match=r'horizon must be >= 2 h'):
        cls(0.5, 1e-3, horizon=1e-3)
    with pytest.raises(ValueError, match=r'window must be an int >= 1'):
        cls(0.5, 1e-3, method='short', window=0)
    with pytest.raises(ValueError, match=r'variable order .* only supported by'):
        cls(lambda t: 0.5, 1e-3, method='soe')
    with pytest.raises(ValueError, match=r'correction must be'):
        cls(0.5, 1e-3, correction=(5.0,))


def test_rule_rejected():
    with pytest.raises(ValueError, match=r"rule must be one of 'trapezoid', 'rectangle'"):
        RLIntegral(0.5, 1e-3, rule='simpson')


@pytest.mark.parametrize('cls', OPS)
def test_step_rejects_non_finite_and_wrong_shape(cls):
    op = cls(0.5, 1e-3, shape=(3, 15))
    op.step(np.zeros((3, 15)))
    bad = np.zeros((3, 15))
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match=r'x must be finite'):
        op.step(bad)
    bad[1, 2] = np.inf
    with pytest.raises(ValueError, match=r'x must be finite'):
        op.step(bad)
    with pytest.raises(ValueError, match=r'x must have shape \(3, 15\)'):
        op.step(np.zeros(45))
    with pytest.raises(ValueError, match=r'x must be a finite numeric array'):
        op.step('abc')
    # rejected samples leave the operator untouched
    assert op.n == 1


def test_variable_order_leaving_range_is_rejected():
    op = CaputoDerivative(lambda t: 0.5 + t, 0.25, method='exact')
    op.step(0.0)
    op.step(1.0)
    with pytest.raises(ValueError, match=r'alpha\(t\) must be in \(0, 1\]'):
        for _ in range(5):
            op.step(1.0)


def test_fde_solver_arguments():
    A = [[-1.0]]
    with pytest.raises(ValueError, match=r'alpha.*\(0, 1\]'):
        FDESolver((A, None), 1.2, 1e-3, [1.0])
    with pytest.raises(ValueError, match=r'h must be a finite number > 0'):
        FDESolver((A, None), 0.5, 0.0, [1.0])
    with pytest.raises(ValueError, match=r"memory must be one of 'exact', 'soe'"):
        FDESolver((A, None), 0.5, 1e-3, [1.0], memory='short')
    with pytest.raises(ValueError, match=r"scheme must be one of 'trapezoid', 'abm', 'l1', 'gl'"):
        FDESolver((A, None), 0.5, 1e-3, [1.0], scheme='rk4')
    with pytest.raises(ValueError, match=r'A must have shape \(2, 2\)'):
        FDESolver((A, None), 0.5, 1e-3, [1.0, 2.0])
    with pytest.raises(ValueError, match=r'x0 must be finite'):
        FDESolver((A, None), 0.5, 1e-3, [np.nan])
    with pytest.raises(ValueError, match=r'f must be a callable'):
        FDESolver(3.0, 0.5, 1e-3, [1.0])
    with pytest.raises(ValueError, match=r'corrector_iterations must be an int >= 1'):
        FDESolver((A, None), 0.5, 1e-3, [1.0], scheme='abm', corrector_iterations=0)
    s = FDESolver((A, [[1.0]]), 0.5, 1e-3, [1.0])
    with pytest.raises(ValueError, match=r'u must be finite'):
        s.step([np.nan])
    with pytest.raises(ValueError, match=r'u must have 1 elements'):
        s.step([1.0, 2.0])
    assert s.n == 0
    f = FDESolver(lambda t, x, u: np.array([1.0, 2.0]), 0.5, 1e-3, [1.0])
    with pytest.raises(ValueError, match=r'f\(t, x, u\) must return 1 values'):
        f.step()
    with pytest.raises(ValueError, match=r't_end must be finite and > t0'):
        solve_fde((A, None), 0.5, 1e-3, [1.0], 0.0)


def test_special_function_arguments():
    with pytest.raises(ValueError, match=r'a must be a finite number > 0'):
        mittag_leffler(1.0, 0.0)
    with pytest.raises(ValueError, match=r'b must be finite'):
        mittag_leffler(1.0, 0.5, float('nan'))
    with pytest.raises(ValueError, match=r'z must be finite'):
        mittag_leffler([np.nan], 0.5)
    with pytest.raises(ValueError, match=r'\|z\| must be <= 1.0 for the series'):
        mittag_leffler(-5.0, 0.5, method='series')
    with pytest.raises(ValueError, match=r'alpha must be in \[-1, 1\] and not 0'):
        oustaloup(1.5, 0.1, 10.0, 5)
    with pytest.raises(ValueError, match=r'wh must be > wb'):
        oustaloup(0.5, 10.0, 1.0, 5)
    with pytest.raises(ValueError, match=r'wb must be a finite number > 0'):
        oustaloup(0.5, -1.0, 1.0, 5)
    with pytest.raises(ValueError, match=r'N must be an int in \[1, 20\]'):
        oustaloup(0.5, 0.1, 10.0, 0)
    with pytest.raises(ValueError, match=r'eps must be in \[1e-15, 1\)'):
        power_kernel_soe(0.5, 1e-3, 1.0, 2.0)
    with pytest.raises(ValueError, match=r'x must be finite'):
        rl_integral([1.0, np.nan], 0.5, 1e-3)


def test_non_finite_solution_is_rejected_and_state_kept():
    s = FDESolver(lambda t, x, u: np.array([np.nan]) if t > 0.0015 else -x, 0.5, 1e-3, [1.0])
    s.step()
    with pytest.raises(ValueError, match=r'finite'):
        s.step()
    assert s.n == 1 and np.isfinite(s.x).all()
    op = RLIntegral(0.5, 1e-3)
    op.step(1.0)
    with pytest.raises(ValueError, match=r'implicit step value must be finite'):
        op.solve_step(lambda lead, hist: np.nan)
    assert op.n == 1
