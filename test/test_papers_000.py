"""Source 000, section 4: VO Chua-Hartley synchronisation, measured against the paper's figures.

The six runs behind the figures (10 s each) are computed once per pytest process (module cache)."""
import json

import numpy as np
import pytest

from fo_control_ros.cli import main
from fo_control_ros.papers import p000_sec4 as P


@pytest.fixture(scope='module')
def result():
    return P.run()


def claim(result, start):
    return next(c for c in result.claims if c.what.startswith(start))


def test_synchronisation_errors_reduced_to_a_bounded_neighbourhood(result):
    runs = result.series
    m, un = runs['main'], runs['uncontrolled']
    late = m['t'] >= 5.0
    for j in range(3):
        assert claim(result, f'w = {P.W_FAST:g}: rms z_{j + 1}').met
    # z1 and z2 settle well inside the uncontrolled error (z3 cannot vanish: channel 2's
    # disturbance is unmatched, with z1 = z2 = 0 it needs z3 = -(H2 + d2))
    for j in (0, 1):
        assert np.sqrt(np.mean(m['z'][late, j] ** 2)) < 0.3 * np.sqrt(np.mean(un['z'][late, j] ** 2))
    assert np.max(np.abs(m['z'][late])) < np.max(np.abs(un['z'][late]))


@pytest.mark.xfail(strict=True, reason='z -> 0 as in Fig. 3 is not reached: max |z_j|, t >= 5 s, '
                                       'w = 40: 0.17, 0.58, 3.4 (z_3 must carry the unmatched '
                                       'H_2 + d_2 of channel 2)')
def test_errors_tend_to_zero_as_in_fig3(result):
    assert all(claim(result, f'w = {P.W_FAST:g}: max |z_{j}|').met for j in (1, 2, 3))


@pytest.mark.xfail(strict=True, reason="with the paper's w = 4 the loop does not synchronise: "
                                       'sum rms z = 1.53x the uncontrolled one (the command '
                                       'filters miss Lemma 4: see the test below)')
def test_paper_filter_frequency_synchronises(result):
    assert claim(result, f'paper parameters (w = {P.W_CF:g}): sum rms').met


def test_paper_filter_frequency_misses_lemma_4_for_this_drive(result):
    # the drive oscillates at about sqrt(100/7) = 3.78 rad/s (x2-x3 loop); at w = 4 the filter
    # error gain there exceeds 1, at w = 40 it is small (Lemma 4 needs w large enough)
    om = np.sqrt(100.0 / 7.0)
    assert P.filter_error_gain(P.W_CF, om) > 1.2
    assert P.filter_error_gain(P.W_FAST, om) < 0.1
    for j in (1, 2):
        paper = claim(result, f'paper parameters: command filter {j} error')
        fast = claim(result, f'w = {P.W_FAST:g}: command filter {j} error')
        assert not paper.met and paper.measured > 0.6
        assert fast.met and fast.measured < 0.15


def test_observer_improves_synchronisation_figs_8_9_10(result):
    assert claim(result, f'w = {P.W_FAST:g}: sum rms z_j, t >= 5 s: with VO DOB').met
    assert claim(result, f'w = {P.W_FAST:g}: sum rms z_j, t >= 5 s, comparison').met


def test_control_bounded_and_dead_zone_applied(result):
    m = result.series['main']
    a, u = m['alpha'][:, 0], m['u'][:, 0]
    assert np.all(np.isfinite(a)) and np.max(np.abs(a)) < 1e3
    inside = np.abs(a) < P.MU_R
    assert np.all(u[inside] == 0.0)
    assert np.allclose(u[a >= P.MU_R], P.M_DZ * (a[a >= P.MU_R] - P.MU_R))


def test_exact_and_short_memory_agree():
    kw = dict(t_end=1.0, h=5e-3, w=P.W_FAST)
    a = P.simulate(method='exact', **kw)
    b = P.simulate(method='short', window=400, **kw)         # window >= run: same operator
    c = P.simulate(method='short', window=100, **kw)         # 0.5 s memory: an approximation
    assert np.max(np.abs(a['z'] - b['z'])) < 1e-9
    assert 1e-6 < np.max(np.abs(a['z'] - c['z'])) < 0.5


def test_bad_parameters_refused():
    with pytest.raises(ValueError, match='h must be'):
        P.simulate(t_end=1.0, h=0.1)
    with pytest.raises(ValueError, match='w must be'):
        P.simulate(t_end=0.1, w=0.0)


def test_cli_json_and_figures(result, tmp_path, capsys):
    rc = main(['paper', '000-sec4', '--output', str(tmp_path), '--json'])
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc['name'] == '000-sec4' and len(doc['claims']) == len(result.claims)
    assert rc == (0 if all(c['met'] for c in doc['claims']) else 1)
    assert len(list(tmp_path.glob('*.png'))) == 7
