"""Disturbance observer: integer order against the first-order lag, fractional order against the
Mittag-Leffler relaxation, variable order cross-checked between memories."""
import numpy as np
import pytest

from fo_control_ros.fractional import CaputoDerivative, mittag_leffler
from fo_control_ros.robust.dob import DisturbanceObserver


def test_integer_order_tracks_constant_disturbance_as_first_order_lag():
    h, c, d = 1e-3, 5.0, np.array([0.7, -1.2, 0.3])
    dob = DisturbanceObserver(c, h, shape=3)
    t = np.arange(0, 3.0 + h / 2, h)
    Dx = CaputoDerivative(1.0, h)                        # backward difference of the samples
    est = np.array([dob.step(np.sin(tk) * np.ones(3), float(Dx.step(np.sin(tk))) - d) for tk in t])
    # with the discrete rate matching exactly, backward Euler of d_tilde' = -c d_tilde: (1 + c h)^-n
    expect = d * (1.0 - (1.0 + c * h) ** -np.arange(len(t)))[:, None]
    assert np.max(np.abs(est - expect)) < 1e-9
    assert np.max(np.abs(est[-1] - d)) < 1e-5
    assert np.max(np.abs(d * (1 - np.exp(-c * t))[:, None] - est)) < 2e-3


def test_integer_order_sinusoid_phase_lag():
    h, c = 1e-3, 20.0
    dob = DisturbanceObserver(c, h)
    t = np.arange(0, 5.0, h)
    d = np.sin(2 * t)
    est = np.array([dob.step(0.0, -dk) for dk in d])       # x = 0: known + d = 0
    # steady state of the lag c/(s + c) at w = 2
    gain, phase = c / np.hypot(c, 2.0), -np.arctan2(2.0, c)
    late = t > 2.0
    assert np.max(np.abs(est[late] - gain * np.sin(2 * t[late] + phase))) < 5e-3


@pytest.mark.parametrize('q', [0.6, 0.9])
def test_fractional_order_follows_mittag_leffler(q):
    h, c, d = 1e-3, 3.0, 0.8
    dob = DisturbanceObserver(c, h, order=q)            # SOE memory
    Dx = CaputoDerivative(q, h, method='exact')
    t = np.arange(0, 2.0, h)
    est = []
    for tk in t:
        x = np.sin(3 * tk) + 0.5 * tk
        est.append(dob.step(x, float(Dx.step(x)) - d))   # D^q x = known + d
    tilde = d - np.array(est)
    ml = d * np.real(mittag_leffler(-c * t ** q, q))
    assert np.max(np.abs(tilde - ml)) < 0.02 * d
    assert abs(tilde[-1]) < 0.3 * d                    # slow (power-law) fractional relaxation


def test_variable_order_memories_agree_and_constant_callable_matches():
    h, c = 2e-3, 2.0
    q = lambda t: 0.95 + 0.002 * min(t, 1.0)             # noqa: E731  (source 000's order law)
    runs = {}
    for name, kw in {'exact': dict(method='exact'),
                     'short': dict(method='short', window=2000)}.items():
        dob = DisturbanceObserver([c, 3.0], h, shape=2, order=q, **kw)
        runs[name] = np.array([dob.step([np.sin(k * h), np.cos(k * h)],
                                        [0.3 - np.cos(k * h), 0.1]) for k in range(800)])
    assert np.max(np.abs(runs['exact'] - runs['short'])) < 1e-12    # window covers the run
    a = DisturbanceObserver(c, h, order=lambda t: 0.8)
    b = DisturbanceObserver(c, h, order=0.8, method='exact')
    s = DisturbanceObserver(c, h, order=0.8)
    ea = [a.step(np.sin(k * h), 0.2) for k in range(300)]
    eb = [b.step(np.sin(k * h), 0.2) for k in range(300)]
    es = [s.step(np.sin(k * h), 0.2) for k in range(300)]
    assert np.allclose(ea, eb, atol=1e-13) and np.allclose(es, eb, atol=1e-8)


def test_reset_and_bad_input():
    dob = DisturbanceObserver(2.0, 1e-2, shape=2, d0=[1.0, -1.0])
    assert np.allclose(dob.step([0.0, 0.0], [0.0, 0.0]), [1.0, -1.0])
    dob.step([0.1, 0.0], [0.0, 0.0])
    dob.reset()
    assert dob.t == 0.0 and np.allclose(dob.estimate, [1.0, -1.0])
    with pytest.raises(ValueError, match='finite'):
        dob.step([np.nan, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match='gain'):
        DisturbanceObserver(0.0, 1e-3)
    with pytest.raises(ValueError, match='h'):
        DisturbanceObserver(1.0, -1e-3)
    with pytest.raises(ValueError, match='order'):
        DisturbanceObserver(1.0, 1e-3, order=1.2)
    with pytest.raises(ValueError, match='order'):
        DisturbanceObserver(1.0, 1e-3, order=lambda t: 0.9, method='soe')
