"""DSAC's constant regressor entry (an adaptive torque offset: integral action on the output
error) and the robustness option 'offset' that turns it on (docs/robustness.md, section 3d)."""
import numpy as np
import pytest

from fo_control_ros.control import make_controller
from fo_control_ros.robustness.cells import OFFSET, evaluate_cell, parse_variant


def test_constant_entry_integrates_the_output_error_by_the_trapezoid_rule():
    g, dt = 2.0, 1e-3
    # every other adaptation off, so the offset gain is the only one that moves
    p = {'gamma_i_b': [g, 2 * g, 3 * g], 'gamma_i_e': [0.0] * 3, 'gamma_i_x': [0.0] * 6,
         'gamma_i_u': [0.0] * 3, 'gamma_p_e': [0.0] * 3, 'gamma_p_x': [0.0] * 6,
         'gamma_p_u': [0.0] * 3, 'gamma_p_b': [0.0] * 3, 'k_i0_e': [0.0] * 3, 'sigma_b': [0.0] * 3,
         'stages': [], 'scaling': 'none'}
    c = make_controller('dsac', p, dt=dt)
    y = np.array([0.01, -0.02, 0.005])          # constant angle error, model at rest
    zero3, zero6 = np.zeros(3), np.zeros(6)
    for n in range(200):
        out = c.step(n * dt, -y, zero3, zero6, zero3)      # e = y_m - y = +y
        for j, a in enumerate(('roll', 'pitch', 'yaw')):
            want = n * dt * (j + 1) * g * y[j]      # I_n = n h f for a constant integrand
            assert out.diagnostics[f'K_Ib.{a}'] == pytest.approx(want, abs=1e-15)
            assert out.u[j] == pytest.approx(want, abs=1e-15)       # u = K_Ib * 1


def test_offset_option_is_refused_where_the_law_has_no_such_entry():
    assert parse_variant('fodsac+offset')['options'] == ['offset']
    for name in ('pid', 'asc', 'sac'):
        with pytest.raises(ValueError, match="option 'offset' is for dsac and fodsac"):
            parse_variant(f'{name}+offset')


def _fly(variant, perturbation, maneuver='thesis'):
    """(nominal record, perturbed record) of one 20 s cell on the full actuator chain."""
    v = parse_variant(variant)
    spec = dict(controller=v['controller'], options=v['options'], model='full',
                maneuver=maneuver, duration=20.0, t_from=5.0)
    nom = evaluate_cell(dict(spec, perturbation='nominal'))
    return nom, evaluate_cell(dict(spec, perturbation=perturbation, peak_u=nom['peak_u']))


def _ratio(variant, perturbation):
    nom, cell = _fly(variant, perturbation)
    return max(a / b for a, b in zip(cell['rms'], nom['rms'])), nom, cell


@pytest.mark.xfail(strict=True, reason="measured on config/dsac.yaml with the offset entry's law (K_b integrates the angle error and bypasses the PFC: docs/controllers.md): dsac+offset 6.1x of its nominal 1.1e-4 rad, the PID 2.14x, the file alone 37x (2.2e-4 rad)")
def test_offset_removes_the_gyro_noise_offset_and_degrades_less_than_the_pid():
    # the goal: the offset removes the mean error the gyro noise and bias leave on the full
    # actuator chain, so the variant degrades less than the PID
    r_off, nom, cell = _ratio('dsac+offset', 'gyro_noise_bias')
    r_pid, _, _ = _ratio('pid', 'gyro_noise_bias')
    assert r_off < r_pid
    assert r_off < 2.0
    assert not cell['diverged'] and cell['saturated'] == 0.0
    assert max(nom['rms']) < 4e-4
    assert OFFSET['gyro_bias_tau'] == 0.03


@pytest.mark.parametrize('maneuver, perturbation', [('thesis', 'ref_freq_x2'), ('hard', 'dead_zone')])
def test_offset_with_the_adaptive_inverse_is_more_accurate_than_the_pid(maneuver, perturbation):
    # measured (max-axis RMS after 5 s, on config/dsac.yaml): reference x2 2.8e-4 against the
    # PID's 9.6e-4 rad; hard dead zone 0.033 against 0.174 rad. By ratio to each one's nominal
    # (the table's) the first cell reads 3.99x against 5.29x (nominals 9.7e-5 and 2.1e-4 rad).
    rms = {}
    for variant in ('dsac+offset+adzi', 'pid'):
        _, cell = _fly(variant, perturbation, maneuver)
        assert not cell['diverged']
        rms[variant] = max(cell['rms'])
    assert rms['dsac+offset+adzi'] < 0.9 * rms['pid']
