"""Prescribed-performance function (source 001, eqs 8-9), its error transformation and the BLF."""
import numpy as np
import pytest

from fo_control_ros.robust.barrier import blf_gain, blf_rate_gain, blf_value, blf_width_partials
from fo_control_ros.robust.ppf import PerformanceFunction, settling_regulator


def test_envelope_shape_and_settling_time():
    pf = PerformanceFunction(T=2.0, k_a=0.45, m=3.2, kappa_low=0.35, kappa_high=0.35)
    t = np.array([0.0, 1.0, 2.0, 3.0, 10.0])
    P = pf.value(t)
    assert P[0] == pytest.approx(1.0)
    assert P[1] == pytest.approx(0.55 * 0.5 ** 6.4 + 0.45)
    assert np.allclose(P[2:], 0.45)
    assert np.all(np.diff(pf.value(np.linspace(0, 2, 201))) < 0)    # strictly shrinking up to T
    lo, hi = pf.bounds(t)
    assert np.allclose(hi, 0.35 * P) and np.allclose(lo, -0.35 * P)
    assert np.allclose(pf.final_bounds, (-0.1575, 0.1575))
    assert settling_regulator(2.5, 2.0, 3.2) == 0.0


def test_dot_matches_finite_difference():
    pf = PerformanceFunction(T=1.5, k_a=0.2, m=1.7)
    t = np.linspace(0.01, 2.0, 50)
    d = 1e-6
    fd = (pf.value(t + d) - pf.value(t - d)) / (2 * d)
    assert np.allclose(pf.dot(t), fd, atol=1e-6)


def test_transform_round_trip_and_derivatives():
    pf = PerformanceFunction(T=2.0, k_a=0.3, m=2.0, kappa_low=[0.5, 0.2], kappa_high=[0.8, 0.4])
    t = 0.7
    lo, hi = pf.bounds(t)
    z = np.array([0.9 * lo[0], 0.95 * hi[1]])
    eps = pf.transform(z, t)
    assert np.allclose(pf.inverse(eps, t), z, rtol=1e-12)
    assert pf.transform(np.zeros(2), t) == pytest.approx([0.0, 0.0])
    assert np.all(np.abs(pf.inverse(np.array([1e3, -1e3]), t)) <= np.abs([hi[0], lo[1]]))
    assert np.all(np.abs(pf.inverse(np.array([5.0, -5.0]), t)) < np.abs([hi[0], lo[1]]))
    dz, dt = pf.transform_derivatives(z, t)
    d = 1e-7
    assert np.allclose(dz, (pf.transform(z + d, t) - pf.transform(z - d, t)) / (2 * d), rtol=1e-5)
    assert np.allclose(dt, (pf.transform(z, t + d) - pf.transform(z, t - d)) / (2 * d), rtol=1e-5)


def test_outside_envelope_refused_or_saturated():
    pf = PerformanceFunction(T=2.0, k_a=0.45, m=3.2, kappa_low=0.35, kappa_high=0.35)
    with pytest.raises(ValueError, match='inside the performance envelope'):
        pf.transform(0.2, 3.0)                      # 0.2 > 0.35 * 0.45
    assert np.isfinite(pf.transform(0.2, 3.0, saturate=True))
    assert not pf.inside(0.2, 3.0) and pf.inside(0.1, 3.0)


@pytest.mark.parametrize('kw, name', [
    (dict(T=0.0), 'T'), (dict(k_a=1.0), 'k_a'), (dict(k_a=0.0), 'k_a'), (dict(m=0.5), 'm'),
    (dict(kappa_low=-1.0), 'kappa_low'), (dict(kappa_high=float('nan')), 'kappa_high')])
def test_bad_parameters_named(kw, name):
    args = dict(T=2.0, k_a=0.45, m=3.2, kappa_low=0.35, kappa_high=0.35)
    args.update(kw)
    with pytest.raises(ValueError, match=name):
        PerformanceFunction(**args)


def test_barrier_gain_is_the_gradient():
    Fl, Fu = np.array([0.3, 0.65]), np.array([0.5, 0.85])
    z = np.array([-0.2, 0.6])
    d = 1e-7
    grad = (blf_value(z + d, Fl, Fu) - blf_value(z - d, Fl, Fu)) / (2 * d)
    assert np.allclose(blf_gain(z, Fl, Fu) * z, grad, rtol=1e-6)
    dl, du = blf_width_partials(z, Fl, Fu)
    assert np.allclose(dl, (blf_value(z, Fl + d, Fu) - blf_value(z, Fl - d, Fu)) / (2 * d), rtol=1e-6)
    assert np.allclose(du, (blf_value(z, Fl, Fu + d) - blf_value(z, Fl, Fu - d)) / (2 * d), rtol=1e-6)
    N = blf_rate_gain(z, Fl, Fu, 0.1, -0.2)
    assert np.allclose(-N * z ** 2, dl * 0.1 + du * -0.2)
    assert np.all(blf_gain(z, Fl, Fu) > 0)
    with pytest.raises(ValueError, match='inside the barrier'):
        blf_value(0.6, 0.3, 0.5)
