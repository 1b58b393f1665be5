"""Fractional-order variants on the FDE solver of fo_control_ros.fractional: plant rate equation and reference model (eq. 2.30)."""
import math

import numpy as np
import pytest
from pymittagleffler import mittag_leffler

from fo_control_ros.models.plant import AttitudePlant
from fo_control_ros.models.reference import ReferenceModel
from fo_control_ros.models.vehicle import load_vehicle
from fo_control_ros.simulation.scenario import scenario_from_dict


def ml(z, a):
    return float(np.real(mittag_leffler(z, a, 1.0)))


@pytest.mark.parametrize('alpha', [0.8, 0.5])
def test_fractional_plant_constant_torque_matches_power_law(alpha):
    """C D^alpha p = tau/J from rest: p = tau/J t^alpha / Gamma(1+alpha), phi = tau/J t^(1+alpha) / Gamma(2+alpha)."""
    v = load_vehicle('iris')
    p = AttitudePlant(v, 1e-3, {'actuator': 'ideal', 'fractional': {'alpha': alpha, 'memory': 'exact'}})
    for _ in range(1000):
        p.step([0.01, 0, 0])
    c = 0.01 / v.inertia[0, 0]
    assert p.body_rates[0] == pytest.approx(c / math.gamma(1 + alpha), rel=1e-9)
    # angles: RK4 with omega linear over each step, O(h^(1+alpha)) near t = 0 where omega ~ t^alpha
    assert p.angles[0] == pytest.approx(c / math.gamma(2 + alpha), rel=2e-5)
    assert np.allclose(p.angles[1:], 0, atol=1e-15)


def test_fractional_plant_alpha_one_matches_rk4_plant():
    v = load_vehicle('iris')
    rk = AttitudePlant(v, 1e-3, {'actuator': 'ideal'})
    fo = AttitudePlant(v, 1e-3, {'actuator': 'ideal', 'fractional': {'alpha': 1.0, 'memory': 'soe'}})
    for k in range(1000):
        u = np.array([0.01, -0.008, 0.004]) * math.cos(3e-3 * k)
        rk.step(u)
        fo.step(u)
    assert np.abs(rk.angles).max() > 0.05
    assert np.allclose(fo.angles, rk.angles, atol=1e-6, rtol=0)
    assert np.allclose(fo.body_rates, rk.body_rates, atol=1e-6, rtol=0)


@pytest.mark.parametrize('alpha,memory', [(0.8, 'soe'), (0.5, 'exact')])
def test_fractional_reference_step_matches_mittag_leffler(alpha, memory):
    """2/(s^2a + 3 s^a + 2) = 2/(s^a+1) - 2/(s^a+2): step response 1 - 2 E_a(-t^a) + E_a(-2 t^a)."""
    r = ReferenceModel(1e-3, alpha=alpha, memory=memory)
    worst = 0.0
    for k in range(1, 3001):
        x = r.step([1.0, -0.5, 0.25])
        if k % 250 == 0:
            t = k * 1e-3
            y = 1 - 2 * ml(-t ** alpha, alpha) + ml(-2 * t ** alpha, alpha)
            worst = max(worst, np.abs(x[0:3] - np.array([1.0, -0.5, 0.25]) * y).max())
    assert worst < 1e-6
    # it really is slower than the integer model in the tail (heavy-tailed Mittag-Leffler decay)
    r1 = ReferenceModel(1e-3)
    for _ in range(3000):
        r1.step([1.0, -0.5, 0.25])
    assert 1 - x[0] > 2 * (1 - r1.x_m[0])


def test_scenario_with_fractional_plant_and_reference_runs():
    from fo_control_ros.control.base import ControlOutput
    from fo_control_ros.simulation.runner import run

    class PD:
        NAME = 'pd'

        def reset(self):
            pass

        def step(self, t, y, y_rate, x_m, u_m):
            return ControlOutput(0.03 * (20 * (x_m[:3] - y) + 8 * (x_m[3:] - y_rate)), {})

    s = scenario_from_dict({'duration': 1.0, 'setpoint': {'roll': 0.1},
                            'plant': {'actuator': 'ideal', 'fractional': {'alpha': 0.9}},
                            'reference': {'alpha': 0.9}})
    res = run(s, PD())
    assert np.all(np.isfinite(res.angles)) and res.angles[-1, 0] > 0.02
