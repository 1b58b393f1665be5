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
    return next(c for c in result.claims if c.what.startswith(f'paper parameters (w = {P.W_CF:g}): '
                                                               + start))


def alt(result, start):
    return next(a for a in result.alternatives if a.what.startswith(start))


def test_claims_use_the_printed_w_and_w40_is_an_alternative(result):
    assert all(c.what.startswith(f'paper parameters (w = {P.W_CF:g})') for c in result.claims)
    assert all(f'w = w_1 = w_2 = {P.W_FAST:g}' in a.choice for a in result.alternatives)
    assert len(result.alternatives) == len(result.claims)
    # the example never assigns the filters' w_1, w_2: the code's choice is stated
    assert result.unstated['w_1, w_2']['value'] == P.W_CF


def test_w40_reduces_the_errors_to_a_bounded_neighbourhood(result):
    runs = result.series
    m, un = runs['main'], runs['uncontrolled']
    late = m['t'] >= 5.0
    for j in range(3):
        assert alt(result, f'rms z_{j + 1}, t >= 5 s').met
    for j in (0, 1):
        assert np.sqrt(np.mean(m['z'][late, j] ** 2)) < 0.3 * np.sqrt(np.mean(un['z'][late, j] ** 2))
    assert np.max(np.abs(m['z'][late])) < np.max(np.abs(un['z'][late]))


def test_z3_cannot_tend_to_zero_whatever_w(result):
    """Channel 2 has no input: D^q z_2 = z_3 + 10 z_1 - z_2 + H_2 + d_2, so z_1 = z_2 = 0 forces
    z_3 = -(H_2 + d_2), which is of order 1 along both runs."""
    for c in (claim(result, 'rms(H_2 + d_2)'), alt(result, 'rms(H_2 + d_2)')):
        assert not c.met and c.measured > 0.5
    m = result.series['main']
    t = np.linspace(0.0, 10.0, 5)
    y = np.zeros((5, 3))
    assert np.allclose(P.unmatched_channel_2(t, y), 1.0 - 0.4 * np.sin(t))
    assert np.all(np.isfinite(P.unmatched_channel_2(m['t'], m['y'])))


@pytest.mark.xfail(strict=True, reason='z -> 0 as in Fig. 3 is not reached: max |z_j|, t >= 5 s, '
                                       'w = 40: 0.17, 0.58, 3.4 (z_3 must carry the unmatched '
                                       'H_2 + d_2 of channel 2)')
def test_errors_tend_to_zero_as_in_fig3(result):
    assert all(alt(result, f'max |z_{j}|').met for j in (1, 2, 3))


@pytest.mark.xfail(strict=True, reason="with the paper's w = 4 the loop does not synchronise: "
                                       'sum rms z = 1.53x the uncontrolled one')
def test_paper_filter_frequency_synchronises(result):
    assert claim(result, 'sum rms z_j, t >= 5 s, controlled').met


def test_drive_frequency_and_filter_gain():
    """The drive oscillates about its equilibria (+-1, 0, -+10) with eigenvalues 0.253 +- 3.048j;
    the w = 4 filter's error gain there is about 0.96 (x_c is no approximation of alpha), 0.05
    at w = 40. Lemma 4 itself states no numeric condition on w."""
    ev = P.drive_eigenvalues()
    pair = ev[np.abs(np.imag(ev)) > 0]
    assert np.allclose(np.real(pair), 0.2533, atol=1e-3)
    assert np.allclose(np.abs(np.imag(pair)), 3.0478, atol=1e-3)
    assert P.drive_frequency() == pytest.approx(3.048, abs=1e-3)
    assert P.filter_error_gain(P.W_CF, P.drive_frequency()) == pytest.approx(0.958, abs=0.01)
    assert P.filter_error_gain(P.W_FAST, P.drive_frequency()) < 0.06


def test_drive_run_oscillates_near_the_linearised_frequency(result):
    u = result.series['uncontrolled']
    x2 = u['x'][:, 1] - u['x'][:, 1].mean()
    om = 2 * np.pi * np.fft.rfftfreq(len(x2), u['h'])
    peak = om[1 + np.argmax(np.abs(np.fft.rfft(x2))[1:])]
    assert abs(peak - P.drive_frequency()) < 0.3          # FFT resolution 0.63 rad/s over 10 s


def test_filters_follow_alpha_only_with_w40(result):
    for j in (1, 2):
        paper = claim(result, f'command filter {j} error')
        fast = alt(result, f'command filter {j} error')
        assert not paper.met and paper.measured > 0.6
        assert fast.met and fast.measured < 0.15


def test_observer_improves_synchronisation_figs_8_9_10_with_w40(result):
    assert alt(result, 'sum rms z_j, t >= 5 s: with VO DOB').met
    cmp = alt(result, 'sum rms z_j, t >= 5 s, comparison')
    assert cmp.met and cmp.measured > 0.95           # barely: d_3 is the only disturbance there
    assert not claim(result, 'sum rms z_j, t >= 5 s: with VO DOB').met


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
    out = capsys.readouterr().out.strip().splitlines()
    doc = json.loads(out[-1])
    assert doc['name'] == '000-sec4' and len(doc['claims']) == len(result.claims)
    assert doc['unstated']['w_1, w_2']['value'] == P.W_CF
    assert len(doc['alternatives']) == len(result.alternatives)
    assert any(line.strip().startswith('w_1, w_2 = 4') for line in out)
    assert rc == (0 if all(c['met'] for c in doc['claims']) else 1)
    assert len(list(tmp_path.glob('*.png'))) == 7
