"""Adaptive smooth dead-zone inverse (source 003 eqs 3-12, 28): inverse, regressor, projection, adaptation."""
import numpy as np
import pytest

from fo_control_ros.models.config import ConfigError
from fo_control_ros.models.deadzone import DeadZone
from fo_control_ros.robust.deadzone_inverse import (AdaptiveDeadZoneInverse, parameters_of, regressor,
                                                    true_regressor)

DZ = DeadZone(m_r=1.05, m_l=1.05, b_r=0.3, b_l=-0.5)     # source 003 example 1


def test_inverse_with_true_estimates_equals_the_fixed_inverse_and_cancels_the_dead_zone():
    dzi = AdaptiveDeadZoneInverse(1, theta0=parameters_of(DZ), gain=0.0, eps=0.05)
    for ud in (-4.0, -1.0, -0.3, 0.4, 2.5, 7.0):
        v = dzi.inverse(ud)
        assert v[0] == pytest.approx(float(DZ.inverse(ud, 0.05)), abs=1e-12)
        # exact outside the smoothing region (eq 13): DZ(DI(u)) - u within the analytic bound
        err = abs(float(DZ(v[0])) - ud)
        assert err <= float(DZ.inverse_error_bound(ud, 0.05)) + 1e-12
        if abs(ud) >= 0.3:
            assert err < 1e-4


def test_parameterisation_is_exact_with_hard_indicators_and_smooth_regressor_approaches_it():
    th = parameters_of(DZ)[0]
    v = np.linspace(-6, 6, 241)
    assert np.allclose(-true_regressor(v, DZ) @ th, DZ(v), atol=1e-12)      # eq 6
    w = regressor(v, 0.01)
    far = np.abs(v) > 0.6                                                      # outside [b_l, b_r] by >> eps
    assert np.max(np.abs(-w[far] @ th - DZ(v[far]))) < 1e-12


def test_adaptation_in_the_loop_learns_the_dead_zones_and_cancels_them_per_channel():
    # three channels with different dead zones: the inverse's command v goes through the true dead
    # zone, s = u_measured - u_model (identification form of the update law)
    dz = DeadZone(m_r=np.array([1.05, 0.8, 1.4]), m_l=np.array([1.05, 1.2, 0.6]),
                  b_r=np.array([0.3, 0.1, 0.5]), b_l=np.array([-0.5, -0.2, -0.05]))
    dzi = AdaptiveDeadZoneInverse(3, theta0=[1.0, 0.0, 1.0, 0.0], gain=1.0, eps=0.01)
    dt, n = 1e-3, 100000
    err, big = np.empty((n, 3)), np.empty((n, 3), bool)
    for k in range(n):
        t = k * dt
        ud = np.array([3 * np.sin(1.3 * t), 2 * np.sin(0.7 * t + 1), 2.5 * np.cos(1.1 * t)])
        v = dzi.inverse(ud)
        u = dz(v)
        err[k], big[k] = np.abs(u - ud), np.abs(ud) > 0.3
        dzi.update(u - dzi.model_output(v), dt)
    first = np.where(big[:5000], err[:5000], 0).max(axis=0)
    last = np.where(big[-10000:], err[-10000:], 0).max(axis=0)
    print('delivered |u - u_d| (|u_d| > 0.3), first 5 s', first, 'last 10 s', last)
    assert np.all(first > 0.2)                  # initial estimates: the dead zone is not cancelled
    assert np.all(last < 0.2 * first)           # learned: at least 5x smaller (measured 7-22x)
    # estimates near the truth; the smooth regressor switches at v = 0, not at b_r / b_l (d_N of
    # eq 13), so the fit keeps a small bias
    assert np.max(np.abs(dzi.estimates - parameters_of(dz, 3))) < 0.15


def test_projection_keeps_every_estimate_inside_its_box():
    dzi = AdaptiveDeadZoneInverse(2, theta0=[0.5, 0.1, 0.5, -0.1], lower=[0.2, 0.0, 0.3, -1.0],
                                  upper=[2.0, 1.0, 2.0, 0.0], gain=50.0, eps=0.1)
    rng = np.random.default_rng(1)
    for _ in range(2000):
        dzi.inverse(rng.normal(0, 3, 2))
        dzi.update(rng.normal(0, 10, 2), 0.01)
        th = dzi.estimates
        assert np.all(th >= dzi.lower) and np.all(th <= dzi.upper)
    # the slope estimates were driven to their bounds at some point and the inverse stays finite
    assert np.all(np.isfinite(dzi.inverse([5.0, -5.0])))


def test_projection_freezes_only_outward_rates():
    dzi = AdaptiveDeadZoneInverse(1, theta0=[0.2, 0.0, 1.0, 0.0], lower=[0.2, 0.0, 0.1, -1.0],
                                  upper=[3.0, 1.0, 3.0, 0.0], gain=1.0, eps=0.1)
    w = np.array([[1.0, -1.0, 1.0, -1.0]])
    r = dzi.rate([1.0], regressor=w)        # raw = -w: m_r -> down (frozen at 0.2), m_r b_r -> up
    assert r[0, 0] == 0.0 and r[0, 1] == 1.0 and r[0, 2] == -1.0 and r[0, 3] == 0.0   # m_l b_l at 0 upward
    r = dzi.rate([-1.0], regressor=w)       # inward rates pass
    assert r[0, 0] == 1.0 and r[0, 1] == 0.0 and r[0, 3] == -1.0


def test_reset_restores_the_initial_estimates():
    dzi = AdaptiveDeadZoneInverse(1, theta0=[1.0, 0.2, 1.0, -0.2], gain=1.0, eps=0.1)
    dzi.inverse([2.0])
    dzi.update([0.5], 0.1)
    assert not np.allclose(dzi.estimates, [[1.0, 0.2, 1.0, -0.2]])
    dzi.reset()
    assert np.allclose(dzi.estimates, [[1.0, 0.2, 1.0, -0.2]])


@pytest.mark.parametrize('kwargs, key', [
    (dict(n=0), 'n'),
    (dict(n=1.5), 'n'),
    (dict(eps=0.0), 'eps'),
    (dict(eps=[0.1, 0.1]), 'eps'),
    (dict(gain=-1.0), 'gain[0].m_r'),
    (dict(theta0=[0.05, 0.0, 1.0, 0.0]), 'theta0[0].m_r'),
    (dict(theta0=[1.0, -0.1, 1.0, 0.0]), 'theta0[0].m_r*b_r'),
    (dict(theta0=[1.0, 0.0, 1.0, 0.3]), 'theta0[0].m_l*b_l'),
    (dict(lower=[0.0, 0.0, 0.1, -1.0]), 'lower[0].m_r'),
    (dict(theta0=[1.0, 0.0]), 'theta0'),
    (dict(filter_corner=-1.0), 'filter_corner'),
    (dict(filter_corner=float('nan')), 'filter_corner'),
])
def test_bad_parameters_are_refused_with_their_name(kwargs, key):
    with pytest.raises(ConfigError) as exc:
        AdaptiveDeadZoneInverse(**kwargs)
    assert exc.value.key == key


def test_bad_signals_are_refused():
    dzi = AdaptiveDeadZoneInverse(2)
    with pytest.raises(ValueError, match='u_desired'):
        dzi.inverse([1.0, np.nan])
    with pytest.raises(ValueError, match='error_signal'):
        dzi.update([np.inf, 0.0], 0.01)
    with pytest.raises(ValueError, match='dt'):
        dzi.update([0.0, 0.0], 0.0)
    with pytest.raises(ValueError, match='channel'):
        dzi.inverse([1.0, 2.0, 3.0])
    assert np.allclose(dzi.estimates, dzi.theta0)           # nothing changed by the refused calls


def _drift(corner, freq, dt=1e-3, T=4.0):
    """Break-point estimate m_r b_r after T s of a command and an error signal in phase at freq Hz
    (a limit cycle as the update sees it: the error follows the command without the lag the
    Lyapunov argument needs), or both constant (freq 0)."""
    dzi = AdaptiveDeadZoneInverse(1, theta0=[1.0, 0.0, 1.0, 0.0], gain=1.0, eps=0.05,
                                  filter_corner=corner)
    for k in range(int(T / dt)):
        x = np.sin(2 * np.pi * freq * k * dt) if freq else 1.0
        dzi.inverse([0.5 * x])
        dzi.update([-x], dt)                 # s < 0 while v > 0: the break point grows
    return dzi.estimates[0, 1]


def test_filtered_update_follows_a_slow_correlation_and_ignores_a_fast_one():
    slow = (_drift(0.0, 0.0), _drift(4.5, 0.0))
    fast = (_drift(0.0, 10.0), _drift(4.5, 10.0))
    # constant signals: rate phi_r(0.5) * 1 = 1 per s; filtered, both rise as 1 - e^(-wc t), so
    # the integral of their product lags by 1.5 / wc (the integral of 1 - (1 - e^-x)^2 over x)
    assert slow[0] == pytest.approx(4.0, rel=1e-9)
    assert slow[1] == pytest.approx(4.0 - 1.5 / 4.5, rel=2e-3)
    # 10 Hz: the raw update drifts at the mean of phi_r(v) sin (~0.32 per s); the filtered one
    # sees both signals attenuated by |H(j 62.8)| ~ 0.07 each
    assert fast[0] > 1.0
    assert 0.0 <= fast[1] < 0.02 * fast[0]


def test_filtered_update_is_the_plain_update_on_the_low_passed_signals():
    dt, wc = 1e-3, 4.5
    a = dt * wc / (1 + dt * wc)
    f = AdaptiveDeadZoneInverse(2, gain=[0.3, 0.1, 0.2, 0.4], eps=0.05, filter_corner=wc)
    p = AdaptiveDeadZoneInverse(2, gain=[0.3, 0.1, 0.2, 0.4], eps=0.05)
    s_f, w_f = np.zeros(2), np.zeros((2, 4))
    rng = np.random.default_rng(3)
    for _ in range(300):
        u, s = rng.normal(0, 0.3, 2), rng.normal(0, 0.1, 2)
        f.inverse(u)
        w = f.regressor()
        s_f, w_f = s_f + a * (s - s_f), w_f + a * (w - w_f)
        p.estimates = f.estimates
        want = p.estimates + dt * p.rate(s_f, w_f)
        f.update(s, dt)
        assert np.allclose(f.estimates, np.clip(want, f.lower, f.upper), rtol=0, atol=1e-15)
    f.reset()
    assert np.all(f.estimates == f.theta0) and f._s_f is None
