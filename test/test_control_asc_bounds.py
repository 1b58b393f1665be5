"""ASC safeguards for large errors: the proportional gains stay within gain_bound_p, and the error
integral is held while the torque is at its limit in the error's direction."""
import numpy as np
import pytest

from fo_control_ros import control


def _asc(**over):
    # the quick-check set of docs/controllers.md with its proportional-gain bound
    p = dict(gain_bound_p=[20.0] * 3, gamma_i_x=[10.0] * 6)
    p.update(over)
    return control.make_controller('asc', p, 0.004, defaults='code')


def _kp(out):
    d = out.diagnostics
    return max(abs(d[k] - d['K_I' + k[2:]]) for k in d if k.startswith('K_') and not k.startswith('K_I'))


def test_proportional_gains_bounded_at_a_large_error():
    y, yr, xm, um = np.array([1.5, -1.2, 2.0]), np.zeros(3), np.array([0.0, 0.0, 0.6, 0, 0, 0]), np.zeros(3)
    free = _asc(gain_bound_p=[1e9] * 3).step(0.0, y, yr, xm, um)
    bounded = _asc().step(0.0, y, yr, xm, um)             # the quick-check bound: 20
    assert _kp(free) > 40.0                               # Gamma_P s r at 1.5-2 rad errors
    assert _kp(bounded) == pytest.approx(20.0)
    assert np.sign(bounded.u).tolist() == np.sign(free.u).tolist()   # same direction, scaled


def test_bound_leaves_nominal_tracking_alone():
    from fo_control_ros.simulation import runner
    from fo_control_ros.simulation.scenario import load_scenario
    sc = load_scenario('thesis_tracking').with_duration(6.0)
    a = runner.run(sc, _asc())
    b = runner.run(sc, _asc(gain_bound_p=[1e9] * 3))
    np.testing.assert_array_equal(a.u, b.u)


def test_error_integral_held_while_the_torque_is_at_its_limit():
    c = _asc()
    y, yr, xm, um = np.array([0.0, 0.0, -1.0]), np.zeros(3), np.zeros(6), np.zeros(3)
    for k in range(50):
        out = c.step(k * 0.004, y, yr, xm, um)
    assert out.diagnostics['sat.yaw'] == 1.0 and out.u[2] > 0.0
    # the yaw error pushes the saturated torque further: its integral stays where it started
    assert c._ie[2] == 0.0
    wide = _asc(torque_limit=[1e3] * 3)                   # never at the limit: it integrates
    for k in range(50):
        wide.step(k * 0.004, y, yr, xm, um)
    assert wide._ie[2] > 0.1
