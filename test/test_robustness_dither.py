"""The square dither on the adaptive dead-zone inverse (deadzone_dither, the robustness option
'dither'; docs/robustness.md, section 3l)."""
import numpy as np
import pytest

from fo_control_ros.control import make_controller
from fo_control_ros.control.stages import DITHER_SIGNS
from fo_control_ros.models.deadzone import DeadZone
from fo_control_ros.robustness.cells import evaluate_cell

AXES = ('roll', 'pitch', 'yaw')


def test_dither_signs_have_zero_mean_and_zero_mean_products():
    s = np.array(DITHER_SIGNS)
    assert s.shape == (4, 3)
    assert np.all(s.mean(axis=0) == 0)
    for i in range(3):
        for j in range(i + 1, 3):
            assert (s[:, i] * s[:, j]).mean() == 0, (AXES[i], AXES[j])


def test_a_dither_spanning_the_break_points_makes_the_mean_dead_zone_linear():
    # over the pattern, (DZ(u + A) + DZ(u - A)) / 2 = m u - m (b_r + b_l) / 2 while u + A >= b_r
    # and u - A <= b_l: no step at the break points, the slope of the dead zone everywhere
    dz = DeadZone(1.05, 1.05, 0.012, -0.03)
    amp = 0.045
    s = np.array(DITHER_SIGNS)[:, 2]
    for u in np.linspace(-0.014, 0.014, 29):
        mean = np.mean([float(dz(u + amp * si)) for si in s])
        assert mean == pytest.approx(1.05 * u - 1.05 * (0.012 - 0.03) / 2, abs=1e-12), u
    without = [float(dz(u)) for u in (-0.014, 0.0, 0.011)]
    assert without == [0.0, 0.0, 0.0]


def _asc(dither):
    p = {'deadzone_adaptive': True, 'deadzone_dither': dither, 'deadzone_b_r': [0.01, 0.02, 0.03],
         'deadzone_b_l': [0.02, 0.01, 0.05], 'gyro_bias_estimate': False}
    # the code defaults: small torques, so no saturation clips the dither
    return make_controller('asc', p, dt=1e-3, defaults='code')


def test_the_dither_follows_the_estimates_and_stays_out_of_the_law():
    y, rate = np.array([0.01, -0.02, 0.005]), np.zeros(3)
    xm, um = np.zeros(6), np.zeros(3)
    plain, dith = _asc(0.0), _asc(1.5)
    seen = []
    for k in range(8):
        a = plain.step(k * 1e-3, y, rate, xm, um)
        b = dith.step(k * 1e-3, y, rate, xm, um)
        for j, ax in enumerate(AXES):
            d = b.diagnostics
            amp = 1.5 * max(d[f'dz_br.{ax}'], -d[f'dz_bl.{ax}'])
            assert d[f'dz_dither.{ax}'] == pytest.approx(amp, rel=1e-12)
            # the law, its PFC and the inverse see the same torque with and without the dither
            assert d[f'u.{ax}'] == a.diagnostics[f'u.{ax}']
            assert d[f'dz_v.{ax}'] == a.diagnostics[f'dz_v.{ax}']
            assert b.u[j] - d[f'dz_v.{ax}'] == pytest.approx(DITHER_SIGNS[k % 4][j] * amp,
                                                              abs=1e-12)
        seen.append(np.sign(b.u - np.array([b.diagnostics[f'dz_v.{ax}'] for ax in AXES])))
    assert np.array_equal(np.array(seen[:4]), np.array(DITHER_SIGNS))
    assert 'dz_dither.roll' not in plain.step(0.0, y, rate, xm, um).diagnostics
    dith.reset()
    first = dith.step(0.0, y, rate, xm, um)
    assert np.all(np.sign(first.u - np.array([first.diagnostics[f'dz_v.{ax}'] for ax in AXES]))
                  == np.array(DITHER_SIGNS[0]))


def test_the_dither_needs_the_adaptive_inverse():
    with pytest.raises(ValueError, match='deadzone_dither .* needs deadzone_adaptive'):
        make_controller('asc', {'deadzone_dither': 1.0, 'deadzone_adaptive': False})
    with pytest.raises(ValueError, match='deadzone_dither'):
        make_controller('asc', {'deadzone_adaptive': True, 'deadzone_dither': -1.0})


def test_the_dither_stops_the_hunting_in_the_thesis_dead_zone_cell():
    # Measured (asc_robust, full actuators, thesis references, 20 s, RMS after 5 s): with the
    # dither 0.95x of the nominal (1.03x on the dead zone of its own nominal's peak |u|); without
    # it the yaw torque hunts across the dead zone (period ~6 s) and reads 11.4x. The nominal is
    # the same with and without it (2.81e-4 / 3.87e-4 / 2.00e-4 rad): the Walsh pattern leaves no
    # torque offset through the rotor mixing.
    spec = dict(controller='asc', params_file='asc_robust', model='full', maneuver='thesis',
                duration=20.0, t_from=5.0)
    ratio, nominal, peak = {}, {}, None
    # the same plant for both: the dead zone from the run without the dither (the dither's
    # amplitude is part of the other run's peak |u|)
    for name, params in (('none', {'deadzone_dither': 0.0}), ('dither', {})):
        s = dict(spec, params=params)
        nom = evaluate_cell(dict(s, perturbation='nominal'))
        peak = peak or nom['peak_u']
        cell = evaluate_cell(dict(s, perturbation='dead_zone', peak_u=peak))
        assert not cell['diverged'] and cell['saturated'] < 0.05
        ratio[name] = max(a / b for a, b in zip(cell['rms'], nom['rms']))
        nominal[name] = np.array(nom['rms'])
    print(f'thesis dead zone: {ratio["dither"]:.2f}x with the dither, {ratio["none"]:.2f}x '
          f'without; nominal {nominal["dither"]} / {nominal["none"]} rad')
    assert ratio['dither'] < 2.0
    assert ratio['none'] > 5.0
    assert np.allclose(nominal['dither'], nominal['none'], rtol=0.05)
