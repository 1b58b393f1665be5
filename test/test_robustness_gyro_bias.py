"""The online gyro-bias estimate (robust/gyro_bias.py, option gyro_bias_estimate of every controller):
it converges to the true bias whatever the motion, refuses bad settings, and removes most of the
steady attitude offset a rate bias leaves on the DSAC and PID loops (docs/robustness.md)."""
import math
import random

import pytest

from fo_control_ros.control import make_controller
from fo_control_ros.robust.gyro_bias import GyroBiasEstimator
from fo_control_ros.robustness.cells import evaluate_cell

BIAS = [0.01, -0.01, 0.005]


def _motion(k, dt, rnd, noise):
    t = k * dt
    a = [0.3 * math.sin(2.0 * t), 0.3 * math.sin(t + 1.0), 3.0 * t]      # yaw spins through +-pi
    r = [0.6 * math.cos(2.0 * t), 0.3 * math.cos(t + 1.0), 3.0]
    a[2] = (a[2] + math.pi) % (2.0 * math.pi) - math.pi
    return a, [x + b + noise * rnd.gauss(0.0, 1.0) for x, b in zip(r, BIAS)]


@pytest.mark.parametrize('noise, tol', [(0.0, 1e-6), (0.02, 2e-3)])
def test_estimate_converges_to_the_true_bias_during_a_manoeuvre(noise, tol):
    dt, rnd = 1e-3, random.Random(3)
    g = GyroBiasEstimator(0.25, dt)
    acc = [0.0] * 3
    for k in range(6000):
        a, r = _motion(k, dt, rnd, noise)
        out = g.step(a, r)
        g.commit()
        if k >= 4000:                                   # mean over the last 2 s (noise averages out)
            acc = [s + b / 2000 for s, b in zip(acc, g.bias)]
    err = [abs(x - b) for x, b in zip(acc, BIAS)]
    print(f'noise {noise}: bias estimate {acc}, error {max(err):.2e}')
    assert max(err) < tol
    assert abs(out[0] - (r[0] - g.bias[0])) < 1e-15     # the corrected rate is r - b_hat


def test_a_step_that_is_not_committed_leaves_the_estimate_unchanged():
    g = GyroBiasEstimator(0.25, 1e-3)
    rnd = random.Random(0)
    for k in range(300):
        g.step(*_motion(k, 1e-3, rnd, 0.0))
        g.commit()
    before = g.bias
    g.step([1.0, 1.0, 1.0], [5.0, 5.0, 5.0])           # rejected sample: no commit
    assert g.bias == before


@pytest.mark.parametrize('bad', [0.0, -1.0, float('nan'), [0.1, 0.2]])
def test_bad_time_constant_is_refused_with_its_name(bad):
    with pytest.raises(ValueError, match='gyro_bias_tau'):
        GyroBiasEstimator(bad, 1e-3)


def test_controller_option_reports_the_estimate_and_refuses_a_bad_tau():
    c = make_controller('pid', {'gyro_bias_estimate': True})
    out = c.step(0.0, [0.0] * 3, [0.01, 0.0, 0.0], [0.0] * 6, [0.0] * 3)
    assert 'gyro_bias.roll' in out.diagnostics
    with pytest.raises(ValueError, match='gyro_bias_tau'):
        make_controller('dsac', {'gyro_bias_estimate': True, 'gyro_bias_tau': 0.0})


@pytest.mark.parametrize('controller', ['dsac', 'pid'])
def test_estimate_removes_most_of_the_bias_offset(controller):
    """Gyro noise 0.02 rad/s and bias (0.01, -0.01, 0.005) rad/s, full actuators, thesis references:
    without the estimate the bias leaves a steady offset (DSAC: y = a + a_dot sees it directly)."""
    s = dict(controller=controller, model='full', maneuver='thesis', perturbation='gyro_noise_bias', duration=6.0,
             t_from=2.0)
    off = evaluate_cell(dict(s, params={'gyro_bias_estimate': False}))
    on = evaluate_cell(dict(s, params={'gyro_bias_estimate': True}))
    print(f'{controller}: max-axis RMS {max(off["rms"]):.2e} without, {max(on["rms"]):.2e} with the estimate')
    assert not on['diverged']
    assert max(on['rms']) < 0.5 * max(off['rms'])
