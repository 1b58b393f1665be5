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


def test_x12_x22_constraints_are_infeasible_with_the_stated_tracking(result):
    """Tracking y_kd needs x_k2 ~ (D^a y_kd - f_k1 - d_k1) / h_k1: computed from the engine's
    D^0.6 y_d, it leaves (-1.3, 1.35) and (-0.5, 2.9); the closed loop follows that need."""
    s = result.series
    t, yd, Dyd = s['t'], s['yd'], s['Dyd']
    y1 = yd[:, 0]
    need12 = (Dyd[:, 0] - y1 ** 3 * np.cos(y1) / (1 + np.abs(y1)) + 0.01 * np.sin(2 * t)) / 0.8
    need22 = (Dyd[:, 1] - 0.05 * np.cos(0.1 * t)) / (0.6 + 0.25 * np.cos(yd[:, 1]))
    assert need12.max() > 1.35 and need12.min() < -1.3 and need22.min() < -0.5
    late = t >= 2.0
    x = s['x']
    assert abs(x[late, 1].max() - need12[late].max()) < 0.05
    assert abs(x[late, 3].min() - need22[late].min()) < 0.1


def test_observer_tracks_x12_and_x22(result):
    for k in (1, 2):
        c = claim(result, f'observer: rms(xh_{k}2')
        assert c.met and c.measured < 0.1
    s = result.series
    assert np.corrcoef(s['x'][:, 3], s['xh'][:, 3])[0, 1] > 0.99


@pytest.mark.xfail(strict=True, reason='x12 reaches +-1.42 and x22 -2.1: infeasible together with '
                                       'the tracking (see the test above)')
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


def test_cli_json_and_figures(result, tmp_path, capsys):
    rc = main(['paper', '001-ex1', '--output', str(tmp_path), '--json'])
    out = capsys.readouterr().out.strip().splitlines()
    doc = json.loads(out[-1])
    assert doc['name'] == '001-ex1'
    assert {c['what'] for c in doc['claims']} == {c.what for c in result.claims}
    assert rc == (0 if all(c['met'] for c in doc['claims']) else 1)
    pngs = sorted(p.name for p in tmp_path.glob('*.png'))
    assert len(pngs) == 5 and all((tmp_path / p).stat().st_size > 5000 for p in pngs)
