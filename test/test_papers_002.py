"""Source 002 example 1 reproduced: observer-based robust adaptive fuzzy regulation (Figs 3-8)."""
import json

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


def _alt(result, start, choice):
    return next(a for a in result.alternatives if a.what.startswith(start) and choice in a.choice)


def test_eq50_as_printed_diverges_reported_as_an_alternative(result):
    """The literal eq 50 (division by |x_hat^T P B E|^2, regularised): |x| passes 10 after
    about 6.7 s and the run leaves every bounded set (|x| > 1e6) at about 14.2 s; |u| reaches
    thousands. The claims are the project's own common-mode law (named in `unstated`)."""
    assert "project's" in result.unstated['controller']['value']
    t10 = _alt(result, 'first time max |x| >= 10', 'eq 50 as printed')
    t_div = _alt(result, f'first time max |x| >= {ex.DIVERGED:g}', 'paper x(0)')
    assert not t10.met and 4.0 < t10.measured < 10.0
    assert not t_div.met and 10.0 < t_div.measured < 20.0 and t_div.measured > t10.measured
    assert _alt(result, 'max |u| before the divergence', 'eq 50').measured > 1e3
    # from the distinct starts the printed law diverges too
    assert not _alt(result, f'first time max |x| >= {ex.DIVERGED:g}', 'x(0) = (3.0').met


def test_distinct_starts_exercise_the_uncontrollable_mode(result):
    """With x_2(0) != x_1(0) the one input regulates the common mode and the observer still
    converges, but x_11 - x_21 obeys its own unforced dynamics and drifts away."""
    choice = 'distinct channel starts'
    drift = _alt(result, '|x_11 - x_21| at the end', choice)
    assert not drift.met and drift.measured > 10.0
    assert not _alt(result, 'max |x| over the last 5 s', choice).met
    est = _alt(result, 'max |x - x_hat| over the last 5 s', choice)
    assert est.met and est.measured < 0.05


def test_json_has_unstated_and_alternatives(result):
    doc = result.as_dict()
    assert set(doc) == {'name', 'claims', 'unstated', 'alternatives'}
    assert all(set(v) == {'value', 'why'} for v in doc['unstated'].values())
    assert all(set(a) == {'what', 'choice', 'measured', 'met'} for a in doc['alternatives'])
    json.dumps(doc)           # a diverged run is null, not NaN


def test_bad_controller_and_initial_state_refused():
    with pytest.raises(ValueError, match='controller'):
        ex.Example(controller='pid')
    with pytest.raises(ValueError, match='x0'):
        ex.Example(x0=(1.0, 2.0))
