"""ASC's pfc_reference: the PFC's response to the nominal rigid body's ideal torque on the model
trajectory is taken off the PFC output, so the angle error is no longer the PFC output itself."""
import numpy as np
import pytest

from fo_control_ros import control
from fo_control_ros.robustness.cells import build_controller, build_scenario
from fo_control_ros.simulation.runner import run


def _fly(params, model='full', duration=6.0):
    # config/asc_robust.yaml: pfc_reference off and no torque offset unless `params` set them
    spec = {'controller': 'asc', 'options': [], 'params_file': 'asc_robust', 'params': params,
            'model': model, 'maneuver': 'thesis', 'perturbation': 'nominal',
            'duration': duration, 't_from': 3.0, 'dt': 1e-3}
    sc = build_scenario(spec)
    r = run(sc, build_controller(spec, sc))
    m = r.t >= 3.0
    return r, np.sqrt(np.mean(r.error[m] ** 2, axis=0)), m


def test_without_it_the_error_is_the_pfc_output_and_with_it_much_smaller():
    r0, rms0, m = _fly({})
    yf = np.column_stack([np.asarray(r0.diagnostics[f'y_f.{a}'])[m] for a in ('roll', 'pitch', 'yaw')])
    # e = e_a + y_f with e_a near zero: the tracking error is the PFC output (section 3i)
    assert np.allclose(np.sqrt(np.mean(yf ** 2, axis=0)), rms0, rtol=0.05)
    r1, rms1, _ = _fly({'pfc_reference': True})
    peak0, peak1 = np.abs(r0.u[m]).max(axis=0), np.abs(r1.u[m]).max(axis=0)
    assert rms1.max() < 5e-5 < 2e-4 < rms0.max()
    assert np.all(rms1 < 0.25 * rms0)
    assert np.all(peak1 < 1.1 * peak0)     # after the start: the same torque, spent better


def test_refused_without_a_pfc():
    p = dict(control.load_params('asc'))
    p.update(pfc='none', pfc_reference=True)
    with pytest.raises(ValueError, match='pfc_reference'):
        control.make_controller('asc', p, 0.001)


def test_the_robustness_option_pfcref_is_for_asc_only():
    from fo_control_ros.robustness.cells import parse_variant
    assert parse_variant('asc@asc_robust+pfcref')['options'] == ['pfcref']
    with pytest.raises(ValueError, match="option 'pfcref' is for asc"):
        parse_variant('dsac+pfcref')
