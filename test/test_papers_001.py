"""Source 001, example 1: the paper's bounds measured on the reproduced closed loop.

One 10 s run (SOE memory) is shared by the tests of this file (and `fo-control paper 001-ex1`
in-process), so the cost is paid once per pytest process.
"""
import json

import numpy as np
import pytest

from fo_control_ros.cli import main
from fo_control_ros.papers import p001_ex1 as P


@pytest.fixture(scope='module')
def result():
    return P.run()


def claim(result, start):
    return next(c for c in result.claims if c.what.startswith(start))


def test_z11_inside_paper_bound_after_2s(result):
    c = claim(result, 'max |z_11|')
    assert c.met and c.measured < 0.015


def test_z21_inside_paper_bound_after_2s(result):
    c = claim(result, 'max |z_21|')
    assert c.met and c.measured < 0.02


def test_z21_settles_and_stays_inside_the_envelope(result):
    s = result.series
    lo, hi = P.KAPPA[1, 0]
    z = s['z1'][:, 1]
    assert np.all(z > -lo * s['P']) and np.all(z < hi * s['P'])     # prescribed performance
    assert np.max(np.abs(z[s['t'] >= 2.0])) < 0.05


def test_output_constraints_hold_for_all_t(result):
    for name in ('x11 - y1d', 'x21 - y2d'):
        c = claim(result, f'min margin of {name}')
        assert c.met and c.measured > 0.1


def test_exact_need_of_x12_by_quadrature(result):
    """Exact tracking (z_11 = 0) needs x_12 = (D^0.6 y_1d - f_11 - d_11) / 0.8: by quadrature of
    the Caputo derivative +-1.40 to 1.415 (steady state +-1.404, not the 1.45 of the sum of the
    amplitudes 0.15 (15^0.6 + 5^0.6) / 0.8), outside (-1.3, 1.35) by 4 % and 8 %."""
    nd = result.series['needs']
    assert 1.40 < nd['x12'].max() < 1.42 and -1.42 < nd['x12'].min() < -1.40
    assert P.steady_x12_need() == pytest.approx(1.404, abs=1e-3)
    assert 0.15 * (15 ** 0.6 + 5 ** 0.6) / 0.8 > P.steady_x12_need() + 0.03
    c = next(c for c in result.claims if 'of the x12 that exact tracking needs' in c.what)
    assert not c.met and -0.12 < c.measured < -0.11           # 0.115 beyond -1.3
    # the engine's D^0.6 y_d (SOE, used by the controller) agrees with the quadrature
    s = result.series
    q = P.caputo_quadrature(s['t'], 0)
    assert np.max(np.abs(s['Dyd'][:, 0] - q)) < 0.01 * np.max(np.abs(q))
    # the closed loop follows that need after the transient
    late = s['t'] >= 2.0
    need = P.x12_need(s['t'][late], q[late])
    assert abs(s['x'][late, 1].max() - need.max()) < 0.05
    assert abs(s['x'][late, 1].min() - need.min()) < 0.05


def test_quadrature_matches_closed_forms():
    """D^0.6 t = t^0.4 / Gamma(1.4); D^0.6 sin t against scipy's adaptive quadrature."""
    import math
    from scipy.integrate import quad
    t = np.array([0.5, 1.0, 3.0, 7.5])
    got = P.caputo_of_rate(np.ones_like, t)
    assert np.allclose(got, t ** 0.4 / math.gamma(1.4), rtol=1e-5)
    got = P.caputo_of_rate(np.cos, t)
    ref = [quad(lambda u, tt=tt: np.cos(tt - u), 0, tt, weight='alg', wvar=(-0.6, 0))[0]
           / math.gamma(0.4) for tt in t]
    assert np.allclose(got, ref, atol=1e-5)


def test_x22_need_under_each_reading_of_the_garbled_term(result):
    """'cos x21 4 x22': read cos(x21) x22 / 4 (claims) the need leaves (-0.5, 2.9) (about -2.08);
    read 4 cos(x21) x22 or cos(x21) - 4 x22 it fits inside."""
    nd = result.series['needs']['x22']
    assert nd['fraction'].min() == pytest.approx(-2.08, abs=0.02)
    assert nd['product'].min() == pytest.approx(-0.394, abs=0.01)
    assert nd['product'].max() == pytest.approx(0.384, abs=0.01)
    assert nd['minus'].min() == pytest.approx(-0.213, abs=0.01)
    assert nd['minus'].max() == pytest.approx(0.799, abs=0.01)
    c = next(c for c in result.claims if 'of the x22 that exact tracking needs' in c.what)
    assert not c.met
    s = result.series
    assert abs(s['x'][s['t'] >= 2.0, 3].min() - nd['fraction'].min()) < 0.1
    for r in ('product', 'minus'):
        a = next(a for a in result.alternatives if a.what.startswith('min margin inside (-0.5, 2.9)')
                 and P.READINGS[r] in a.choice)
        assert a.met and a.measured > 0.05


def test_closed_loop_under_the_other_readings(result):
    """4 cos(x21) x22: x22 stays inside (-0.5, 2.9) but |z_21| after 2 s misses 0.02 (the NN
    S_21(xh_21) must carry a term 7x the known gain); cos(x21) - 4 x22 reverses the sign of the
    x22 gain the design assumes (0.6): the run diverges at once."""
    def alts(r):
        return {a.what.split(' (')[0]: a for a in result.alternatives
                if P.READINGS[r] in a.choice}
    prod = alts('product')
    assert prod['min margin of x22 inside'].met
    assert not prod['max |z_21| for t >= 2 s'].met
    assert 0.02 < prod['max |z_21| for t >= 2 s'].measured < 0.1
    assert not prod['min margin of x12 inside'].met
    minus = alts('minus')
    div = next(a for k, a in minus.items() if k.startswith('closed loop with the paper design'))
    assert not div.met and div.measured < 0.1


def test_observer_tracks_x12_and_x22(result):
    for k in (1, 2):
        c = claim(result, f'observer: rms(xh_{k}2')
        assert c.met and c.measured < 0.1
    s = result.series
    assert np.corrcoef(s['x'][:, 3], s['xh'][:, 3])[0, 1] > 0.99


@pytest.mark.xfail(strict=True, reason='x12 reaches +-1.42 (the exact need is +-1.40-1.415, the '
                                       'bound 1.35 / -1.3) and x22 -2.1 (need -2.08 under the '
                                       'fraction reading)')
def test_all_state_constraints_hold_for_all_t(result):
    assert all(claim(result, f'min margin of {n}').met for n in ('x12', 'x22'))


def test_soe_memory_matches_exact_memory():
    a = P.simulate(t_end=0.3, h=1e-3, memory='soe')
    b = P.simulate(t_end=0.3, h=1e-3, memory='exact')
    for key in ('x', 'xh', 'u', 'z1'):
        assert np.max(np.abs(a[key] - b[key])) < 1e-6 * max(1.0, np.max(np.abs(b[key])))


def test_bad_parameters_refused():
    with pytest.raises(ValueError, match='h must be'):
        P.simulate(t_end=1.0, h=0.5)
    with pytest.raises(ValueError, match='filter_s'):
        P.simulate(t_end=0.01, filter_s=2.0)
    with pytest.raises(ValueError, match='reading'):
        P.simulate(t_end=0.01, reading='sum')


def test_cli_json_and_figures(result, tmp_path, capsys):
    rc = main(['paper', '001-ex1', '--output', str(tmp_path), '--json'])
    out = capsys.readouterr().out.strip().splitlines()
    doc = json.loads(out[-1])
    assert doc['name'] == '001-ex1'
    assert doc['unstated']['reading of cos x21 4 x22']['value'] == 'cos(x21) x22 / 4'
    assert all(set(v) == {'value', 'why'} for v in doc['unstated'].values())
    assert {a['what'] for a in doc['alternatives']} == {a.what for a in result.alternatives}
    assert all(set(a) == {'what', 'choice', 'measured', 'met'} for a in doc['alternatives'])
    assert any('not given in the paper' in line for line in out)
    assert {c['what'] for c in doc['claims']} == {c.what for c in result.claims}
    assert rc == (0 if all(c['met'] for c in doc['claims']) else 1)
    pngs = sorted(p.name for p in tmp_path.glob('*.png'))
    assert len(pngs) == 5 and all((tmp_path / p).stat().st_size > 5000 for p in pngs)
