"""PFC designs: discretisation, Theorem 2.2 (eqs 2.24-2.26), the minimum-phase check and refusals."""

import numpy as np
import pytest

from fo_control_ros.control import make_controller
from fo_control_ros.models.pfc import (FirstOrderPFC, InversePFC, PFCRejected, augmented_zeros, axis_plant,
                                       check_minimum_phase, closed_loop_matrix, inverse_system, lead_controller)

J = 0.029125


def same_roots(a, b, rtol):
    """Two root lists are equal as multisets (order-free), each root to rtol of its magnitude."""
    a, b = list(np.asarray(a, complex)), list(np.asarray(b, complex))
    if len(a) != len(b):
        return False
    for r in a:
        i = int(np.argmin([abs(r - q) for q in b]))
        if abs(r - b[i]) > rtol * max(1.0, abs(r)):
            return False
        b.pop(i)
    return True


def test_first_order_pfc_step_response_is_exact():
    D, s0, dt = 0.02, 20.0, 1e-3
    f = FirstOrderPFC(D, s0, dt)
    ys = []
    for k in range(500):
        ys.append(f.y(1.0))
        assert f.ydot(1.0) == pytest.approx(s0 * (D - ys[-1]), rel=1e-12)
        f.advance(1.0)
    t = np.arange(500) * dt
    assert np.max(np.abs(np.array(ys) - D * (1 - np.exp(-s0 * t)))) < 1e-15
    f.reset()
    assert f.y(1.0) == 0.0


def test_first_order_pfc_zeros_match_the_polynomial_and_routh():
    # b/s^2 + D s0/(s + s0) = (D s0 s^2 + b s + b s0) / (s^2 (s + s0))
    D, s0, b = 0.02, 20.0, 1 / J
    z = np.sort_complex(augmented_zeros(axis_plant(J), FirstOrderPFC(D, s0, 1e-3).state_space()))
    assert same_roots(z, np.roots([D * s0, b, b * s0]), 1e-9)
    assert np.all(z.real < 0)
    # with an actuator lag tau: D s0 tau s^3 + D s0 s^2 + b s + b s0, Hurwitz iff s0 tau < 1
    tau = 0.025
    z = augmented_zeros(axis_plant(J, tau), FirstOrderPFC(D, s0, 1e-3).state_space())
    assert same_roots(z, np.roots([D * s0 * tau, D * s0, b, b * s0]), 1e-8)
    check_minimum_phase(axis_plant(J, tau), FirstOrderPFC(D, 39.0, 1e-3).state_space())      # s0 tau = 0.975
    with pytest.raises(PFCRejected, match='not minimum-phase'):
        check_minimum_phase(axis_plant(J, tau), FirstOrderPFC(D, 41.0, 1e-3).state_space())  # s0 tau = 1.025


def test_theorem_2_2_inverse_pfc_zeros_are_the_closed_loop_poles():
    tau = 0.0125
    plant = axis_plant(J, tau)
    k, z, p = 2.0, 2.0, 40.0
    ctrl = lead_controller(k, z, p)
    A0 = closed_loop_matrix(plant, ctrl)                      # eq. 2.25
    assert np.all(np.linalg.eigvals(A0).real < 0), 'the lead must stabilise the plant'
    Af, Bf, Cf, Df = inverse_system(*ctrl)                   # eq. 2.24
    # F = 1/H exactly: F(s) = (s + p) / (k (s + z)) on a few frequencies
    for s in (0.3j, 2j, 50j, 1.0 + 1j):
        F = (Cf @ np.linalg.solve(s * np.eye(1) - Af, Bf) + Df)[0, 0]
        assert F == pytest.approx((s + p) / (k * (s + z)), rel=1e-12)
    zeros = augmented_zeros(plant, (Af, Bf, Cf, Df))          # eq. 2.26: eig(A_a - B_a D_f^-1 C_a)
    assert same_roots(zeros, np.linalg.eigvals(A0), 1e-9)
    # independent route: finite generalised eigenvalues of the Rosenbrock pencil of G + F
    from scipy.linalg import eigvals
    Ap, Bp, Cp = plant
    n = Ap.shape[0] + 1
    Aa = np.block([[Ap, np.zeros((Ap.shape[0], 1))], [np.zeros((1, Ap.shape[0])), Af]])
    M = np.block([[Aa, np.vstack([Bp, Bf])], [np.hstack([Cp, Cf]), Df]])
    N = np.zeros_like(M)
    N[:n, :n] = np.eye(n)
    zr = eigvals(M, N)
    zr = zr[np.isfinite(zr)]
    assert same_roots(zr, zeros, 1e-7)
    pfc = InversePFC(k, z, p, 1e-3)
    assert np.all(check_minimum_phase(plant, pfc.state_space()).real < 0)


def test_inverse_pfc_of_a_destabilising_controller_is_refused():
    plant = axis_plant(J)
    # lag instead of lead (zero above the pole): s^2 (s + p) + b k (s + z) has p < z -> unstable,
    # so by Theorem 2.2 the augmented zeros are unstable
    pfc = InversePFC(2.0, 40.0, 2.0, 1e-3)
    with pytest.raises(PFCRejected, match=r'not minimum-phase.*zero\(s\)'):
        check_minimum_phase(plant, pfc.state_space())
    with pytest.raises(PFCRejected, match='singular feed-through'):
        inverse_system(*lead_controller(0.0, 1.0, 2.0))


def test_controllers_refuse_a_non_minimum_phase_pfc_with_the_reason():
    # a negative D: negative high-frequency gain of G + F, refused by the ASPR sign condition
    with pytest.raises(PFCRejected, match=r'first_order PFC on the roll axis refused.*not ASPR.*high-frequency gain'):
        make_controller('asc', {'pfc_D': [-0.02, 0.02, 0.02]})
    with pytest.raises(ValueError, match=r'pitch axis refused'):       # PFCRejected is a ValueError
        make_controller('dsac', {'output': 'angle', 'pfc': 'first_order', 'pfc_s0': [20.0, 100.0, 20.0]})
    with pytest.raises(PFCRejected, match='inverse PFC on the roll axis'):
        make_controller('asc', {'pfc': 'inverse', 'pfc_zero': 40.0, 'pfc_pole': 2.0})
    c = make_controller('asc')
    before = c.params()['pfc_s0']
    with pytest.raises(PFCRejected):
        c.set_param('pfc_s0', [20.0, 20.0, 80.0])
    assert c.params()['pfc_s0'] == before, 'a refused PFC keeps the previous one'
    with pytest.raises(ValueError, match='D = 0.0 refused'):
        FirstOrderPFC(0.0, 20.0, 1e-3)
    with pytest.raises(ValueError, match='s0 = -1.0 refused'):
        FirstOrderPFC(0.02, -1.0, 1e-3)


def test_inverse_pfc_discretisation_follows_the_continuous_response():
    k, z, p, dt = 20.0, 2.0, 40.0, 1e-3
    pfc = InversePFC(k, z, p, dt)
    # step response of F(s) = (s + p)/(k (s + z)): 1/k + (p - z)/(k z) (1 - e^{-z t})
    ys = []
    u_prev = 1.0
    for _ in range(2000):
        ys.append(pfc.y(u_prev))
        pfc.advance(1.0)
    t = np.arange(2000) * dt
    exact = 1 / k + (p - z) / (k * z) * (1 - np.exp(-z * t))
    assert np.max(np.abs(np.array(ys) - exact)) < 1e-12


def test_fractional_inverse_pfc_oustaloup_realisation_matches_the_fo_transfer_function():
    k, z, p, alpha = 20.0, 2.0, 40.0, 0.8
    pfc = InversePFC(k, z, p, 1e-3, alpha=alpha, wb=1e-2, wh=1e3, N=5)
    A, B, C, D = pfc.state_space()
    assert A.shape == (12, 12)                           # x_f plus the 11 Oustaloup states
    Af, Bf, Cf, Df = pfc.fo_ss
    for w in np.geomspace(0.1, 100.0, 25):
        s = 1j * w
        realised = (C @ np.linalg.solve(s * np.eye(12) - A, B) + D)[0, 0]
        # D^alpha x = Af x + Bf u  ->  F(s) = Cf (s^alpha - Af)^-1 Bf + Df  (eq. 2.24 in the FO sense)
        exact = (Cf @ np.linalg.solve(s ** alpha * np.eye(1) - Af, Bf) + Df)[0, 0]
        assert abs(realised - exact) <= 0.02 * abs(exact), w
        # and it is the inverse of the FO lead controller H = k + k (z - p) / (s^alpha + p)
        assert exact == pytest.approx(1.0 / (k + k * (z - p) / (s ** alpha + p)), rel=1e-12)
    assert np.all(check_minimum_phase(axis_plant(J, 0.025), pfc.state_space()).real < 0)
    c = make_controller('asc', {'pfc': 'inverse', 'pfc_alpha': alpha})
    out = c.step(0.0, np.zeros(3), np.zeros(3), np.array([0.1, 0, 0, 0, 0, 0]), np.zeros(3))
    assert np.isfinite(out.u).all() and out.diagnostics['y_f.roll'] == 0.0


def test_inverse_pfc_refused_when_the_actuator_lag_breaks_the_stabilising_controller():
    # k = 200 stabilises the rigid body but not the rigid body behind a 25 ms motor lag, so by
    # Theorem 2.2 the augmented zeros move into the right half-plane
    plant_no_lag, plant_lag = axis_plant(J), axis_plant(J, 0.025)
    pfc = InversePFC(200.0, 2.0, 40.0, 1e-3)
    check_minimum_phase(plant_no_lag, pfc.state_space())
    assert np.any(np.linalg.eigvals(closed_loop_matrix(plant_lag, pfc.controller)).real > 0)
    with pytest.raises(PFCRejected, match=r'zero\(s\) 7.8\d*\+53.3\d*j'):
        check_minimum_phase(plant_lag, pfc.state_space())
    with pytest.raises(PFCRejected, match='yaw axis'):
        make_controller('asc', {'pfc': 'inverse', 'pfc_k': [20.0, 20.0, 200.0]})
