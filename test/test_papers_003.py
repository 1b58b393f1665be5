"""Source 003 example 1 reproduced: adaptive backstepping through an unknown dead zone (Figs 2-3).

The five 40 s loops run once per module at dt = 4 ms (the 2 ms of `fo-control paper` gives the
same peaks to 3 digits: 0.01022 vs 0.01021)."""
import json
import subprocess
import sys

import numpy as np
import pytest

from fo_control_ros.papers import p003_ex1 as ex

AFTER = 't in [20, 40] s'


@pytest.fixture(scope='module')
def result(tmp_path_factory):
    return ex.run(output_dir=str(tmp_path_factory.mktemp('p003')), dt=4e-3)


def _claim(result, start):
    return next(c for c in result.claims if c.what.startswith(start))


def _alt(result, start):
    return next(a for a in result.alternatives if a.what.startswith(start))


def test_band_met_with_d_hat_gain_2_from_every_start(result):
    """eq 47: |z| -> delta_1; with the D_hat gain 2 the window [20, 40] s is in the band."""
    assert ex.DESIGN['gamma_d'] == 2.0
    d1 = ex.DESIGN['delta1']
    paper = _claim(result, f'max |y - y_r|, {AFTER}, adaptive inverse, paper theta_hat(0)')
    assert paper.met and paper.measured == pytest.approx(0.0102, abs=5e-4)
    for label in ('paper theta_hat(0) read in eq 6', 'theta_hat(0) = true'):
        c = _claim(result, f'max |y - y_r|, {AFTER}, adaptive inverse, {label}')
        assert c.met and c.measured <= 1.1 * d1
    # the robust term now covers the lumped mismatch
    assert _claim(result, f'max |L|, {AFTER}, paper theta_hat(0)').met


def test_d_hat_gain_0_2_alternative_misses_the_band(result):
    alt = _alt(result, f'max |y - y_r|, {AFTER}, adaptive inverse, paper theta_hat(0)')
    assert 'gamma_2 = 0.2' in alt.choice
    assert not alt.met and alt.measured == pytest.approx(0.0376, abs=1e-3)     # 1.9 delta_1
    lumped = _alt(result, f'max |L|, {AFTER}, paper theta_hat(0)')
    assert not lumped.met and 0.7 < lumped.measured < 1.0
    slow = result.series['gamma_2_d_hat_gain']
    assert slow['D_hat'][slow['t'] >= 20].max() < 0.6 * lumped.measured
    # started with D_hat(0) = 0.9 (>= max |L|) the gain-0.2 loop enters the band
    o = ex.Example(initial={'D_hat': 0.9}, design={'gamma_d': ex.GAMMA_2}).simulate(
        t_end=24.0, dt=4e-3)
    assert np.abs(o['z'][o['t'] >= 20.0]).max() <= ex.DESIGN['delta1']


@pytest.mark.xfail(strict=True, reason='with the D_hat gain 2 the loop without the inverse is '
                                       'better: peak 0.0053 against 0.0102 after 20 s (with '
                                       '0.2 the inverse halves the error but misses the band)')
def test_adaptive_inverse_improves_on_no_compensation_with_the_same_gain(result):
    assert _claim(result, f'max |y - y_r| ratio, {AFTER}: adaptive inverse (paper').met


def test_no_compensation_with_gain_2_beats_the_inverse(result):
    plain = _claim(result, f'max |y - y_r|, {AFTER}, without compensation')
    paper = _claim(result, f'max |y - y_r|, {AFTER}, adaptive inverse, paper theta_hat(0)')
    assert plain.measured == pytest.approx(0.0053, abs=5e-4)
    assert plain.measured < 0.6 * paper.measured


def test_signals_bounded_projection_holds_and_observer_identity(result):
    comp = result.series['compensated']
    assert np.all(np.isfinite(comp['v'])) and np.abs(comp['v']).max() < 100
    assert comp['theta_hat'][:, [0, 2]].min() >= ex.DESIGN['m0']
    assert comp['theta_hat'][:, 1].min() >= 0 and comp['theta_hat'][:, 3].max() <= 0
    assert _claim(result, 'max |eps(t)').met
    # the control follows the reference's shape: v ~ y_r'/(b m) = 8.5*2.5/1.05 ~ 20 in amplitude
    tail = comp['t'] >= 20
    assert 15 < np.abs(comp['v'][tail]).max() < 30
    assert np.abs(comp['x'][tail] - comp['x_hat'][tail]).max() < 0.5


def test_unstated_parameters_reported(result):
    assert result.unstated['gamma_d']['value'] == 2.0
    assert '0.2' in result.unstated['gamma_d']['why']
    assert {'k1', 'x0', 'theta_hat0_order', 'window'} <= set(result.unstated)


def test_figures_are_written(result):
    assert len(result.figures) == 3
    for f in result.figures:
        with open(f, 'rb') as fh:
            assert fh.read(8) == b'\x89PNG\r\n\x1a\n'


def test_bad_design_parameter_is_refused_with_its_name():
    with pytest.raises(ValueError, match='design.c1'):
        ex.Example(design={'c1': -1.0})
    with pytest.raises(ValueError, match='theta0'):
        ex.Example(initial={'theta_hat': (1.0, 1.0, 0.2, 0.3)})     # m_l b_l > 0 contradicts b_l <= 0


def test_cli_json_last_line(tmp_path):
    # short horizon: checks the command and the JSON format, not the numbers
    code = ('import sys, json; from fo_control_ros.papers import p003_ex1 as ex; '
            'ex.T_END = 2.0; ex.T_TRANSIENT = 1.0; '
            'from fo_control_ros import cli; sys.argv = ["fo-control", "paper", "003-ex1", "--json", '
            f'"--output", {str(tmp_path)!r}]; sys.exit(cli.main())')
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=300)
    lines = r.stdout.strip().splitlines()
    last = json.loads(lines[-1])
    assert last['name'] == '003-ex1' and len(last['claims']) == 14
    assert all(set(c) == {'what', 'bound', 'measured', 'met'} for c in last['claims'])
    assert last['unstated']['gamma_d']['value'] == 2.0 and 'why' in last['unstated']['gamma_d']
    assert len(last['alternatives']) == 2
    assert all(set(a) == {'what', 'choice', 'measured', 'met'} for a in last['alternatives'])
    assert any(line.strip().startswith('gamma_d = 2.0:') for line in lines)      # text output
