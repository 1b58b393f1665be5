"""Source 003 example 1 reproduced: adaptive backstepping through an unknown dead zone (Figs 2-3)."""
import json
import subprocess
import sys

import numpy as np
import pytest

from fo_control_ros.papers import p003_ex1 as ex


@pytest.fixture(scope='module')
def result(tmp_path_factory):
    return ex.run(output_dir=str(tmp_path_factory.mktemp('p003')))


def _claim(result, start):
    return next(c for c in result.claims if c.what.startswith(start))


def test_tracking_error_after_the_transient_is_in_the_theorem_band_and_below_no_compensation(result):
    after = 't in [20, 40] s'
    exact = _claim(result, f'max |y - y_r|, {after}, adaptive inverse, theta_hat(0) = true')
    paper = _claim(result, f'max |y - y_r|, {after}, adaptive inverse, paper theta_hat(0)')
    plain = _claim(result, f'max |y - y_r|, {after}, without compensation')
    assert exact.measured <= 1.1 * ex.DESIGN['delta1']          # |z| -> delta_1 (eq 47)
    assert exact.measured < 0.5 * plain.measured
    # from the paper's initial estimates: peak and RMS error well below those without compensation
    # (the band itself is not reached within 40 s: see the module docstring)
    assert paper.measured < 0.6 * plain.measured
    assert paper.met == (paper.measured <= 1.1 * ex.DESIGN['delta1'])
    assert _claim(result, f'RMS |y - y_r| ratio, {after}: adaptive inverse (paper theta_hat(0)) /').measured < 0.7
    assert _claim(result, f'RMS |y - y_r| ratio, {after}: adaptive inverse (theta_hat(0) = true theta)').measured < 0.7
    # the same numbers read in the order of eq 6 (b_r_hat = 1, m_l_hat = 0.2) are far worse
    eq6 = _claim(result, f'max |y - y_r|, {after}, adaptive inverse, paper theta_hat(0) read in eq 6')
    assert eq6.measured > 1.5 * paper.measured
    assert _claim(result, f'RMS |y - y_r| ratio, {after}: adaptive inverse (paper theta_hat(0) read').measured < 1.0


@pytest.mark.xfail(strict=True, reason='from the paper theta_hat(0), D_hat(0) = 0.4 the peak after '
                                       '20 s is 0.0376 = 1.9 delta_1: D_hat (0.50) stays below the '
                                       'lumped mismatch max |L| = 0.85 within 40 s')
def test_band_reached_from_the_paper_initial_estimates(result):
    assert _claim(result, 'max |y - y_r|, t in [20, 40] s, adaptive inverse, paper theta_hat(0)').met


def test_why_the_band_is_missed_robust_term_below_the_lumped_mismatch(result):
    lumped = _claim(result, 'max |L|, t in [20, 40] s, paper theta_hat(0)')
    assert not lumped.met and 0.7 < lumped.measured < 1.0
    comp = result.series['compensated']
    assert comp['D_hat'][comp['t'] >= 20].max() < 0.6 * lumped.measured
    # the paper's loop started with D_hat(0) = 0.9 (>= max |L|) enters the band
    o = ex.Example(initial={'D_hat': 0.9}).simulate(t_end=24.0)
    tail = np.abs(o['z'][o['t'] >= 20.0])
    assert tail.max() <= ex.DESIGN['delta1']


def test_signals_bounded_projection_holds_and_observer_identity(result):
    comp = result.series['compensated']
    assert np.all(np.isfinite(comp['v'])) and np.abs(comp['v']).max() < 100
    assert comp['theta_hat'][:, [0, 2]].min() >= ex.DESIGN['m0']
    assert comp['theta_hat'][:, 1].min() >= 0 and comp['theta_hat'][:, 3].max() <= 0
    assert _claim(result, 'max |eps(t)').met
    # the control follows the reference's shape: v ~ y_r'/(b m) = 8.5*2.5/1.05 ~ 20 in amplitude
    tail = comp['t'] >= 20
    assert 15 < np.abs(comp['v'][tail]).max() < 30
    # the implementable K-filter estimate tracks x after the transient
    assert np.abs(comp['x'][tail] - comp['x_hat'][tail]).max() < 0.5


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
    last = json.loads(r.stdout.strip().splitlines()[-1])
    assert last['name'] == '003-ex1' and len(last['claims']) == 14
    assert all(set(c) == {'what', 'bound', 'measured', 'met'} for c in last['claims'])
