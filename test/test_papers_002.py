"""Source 002 example 1 reproduced: observer-based robust adaptive fuzzy regulation (Figs 3-8)."""
import numpy as np
import pytest

from fo_control_ros.papers import p002_ex1 as ex


@pytest.fixture(scope='module')
def result(tmp_path_factory):
    return ex.run(output_dir=str(tmp_path_factory.mktemp('p002')))


def test_states_bounded_and_regulated_to_a_neighbourhood_of_zero(result):
    o = result.series
    x, t = o['x'], o['t']
    assert np.all(np.isfinite(x)) and np.abs(x).max() < 3.5            # starts at 3, 1: no overshoot past 3.5
    tail = t >= 15
    assert np.abs(x[tail][:, [1, 3]]).max() < 0.01                       # velocities at rest
    # positions held in a small neighbourhood (the dead zone +-0.5 leaves a small offset)
    assert np.abs(x[tail][:, [0, 2]]).max() < 0.3
    assert np.all(np.isfinite(o['u'])) and np.abs(o['u'][tail]).max() < 1.0
    # the shared input keeps the two equal channels equal (common mode only is controllable)
    assert np.abs(x[:, 0] - x[:, 2]).max() < 1e-9


def test_estimates_converge(result):
    o = result.series
    err = np.abs(o['x'] - o['x_hat'])
    t = o['t']
    assert err[0].max() == pytest.approx(0.2)
    assert err[t >= 10].max() < 1e-3                    # measured ~1e-3 of the 0.2 at t = 0 by 15 s
    assert err[t >= 15].max() < err[(t >= 5) & (t < 10)].max()
    # adaptive gains stay bounded, projection of Theta holds
    assert o['theta_norm'].max() <= ex.PARAMS['bound']
    assert 0 <= o['phi_hat'].min() and o['phi_hat'].max() <= 1 / ex.PARAMS['m_min']
    assert np.all(np.diff(o['rho_hat']) >= 0) and o['rho_hat'][-1] < 1.0


def test_claims_met_and_figures_written(result):
    assert result.met, [c for c in result.claims if not c.met]
    assert len(result.figures) == 2
    for f in result.figures:
        with open(f, 'rb') as fh:
            assert fh.read(8) == b'\x89PNG\r\n\x1a\n'


def test_bad_parameters_are_refused_with_their_name():
    with pytest.raises(ValueError, match='eta'):
        ex.Example({'eta': 0.0})
    with pytest.raises(ValueError, match='tau'):
        ex.Example({'tau': 0.005})
    with pytest.raises(ValueError, match='m_min'):
        ex.Example({'m_min': 2.0})


def test_eq50_as_printed_diverges_which_is_why_the_common_mode_law_is_used():
    # from |x(0)| <= 3 the printed law does not regulate: |x| keeps growing (the division by
    # |x_hat^T P B E|^2 makes the path sensitive to rounding, so judge the trend, not one instant)
    o = ex.Example(controller='eq50').simulate(10.0)
    x = np.abs(o['x']).max(axis=1)
    early, late = x[o['t'] <= 4.0].max(), x[o['t'] >= 8.0].max()
    assert late > 10.0 and late > 1.5 * early, (early, late)
    with pytest.raises(ValueError, match='controller'):
        ex.Example(controller='pid')
