"""Parallel feedforward compensators (PFC) that make the quadrotor attitude axis ASPR.

The plant seen by the adaptive controller is the augmented one, y_a = y + y_f (thesis fig. 2.1,
eq. 2.29): the PFC F runs in parallel with the plant G on the same input u.

Two designs, both per axis (SISO), both continuous-time and discretised exactly (zero-order hold
on u over one step dt, matrix exponential):

1. `FirstOrderPFC(D, s0, dt)`: F(s) = D / (1 + s/s0). For the rigid-body axis G = b/s^2 the sum
   G + F = (D s0 s^2 + b s + b s0) / (s^2 (s + s0)) is minimum-phase with relative degree 1
   (ASPR) for D, s0 > 0. With a first-order actuator lag tau in G the Routh condition adds
   s0 tau < 1, which `check_minimum_phase` finds.
2. Thesis Theorem 2.2: if the controller  D^alpha x_d = A_d x_d + B_d y_p,
   y_d = C_d x_d + D_d y_p,  u = -y_d  stabilises the plant, its inverse (eq. 2.24; u in,
   y_f = -y_p out)

       D^alpha x_f = (A_d - B_d D_d^-1 C_d) x_f - B_d D_d^-1 u,   y_f = D_d^-1 C_d x_f + D_d^-1 u

   used as PFC makes the augmented system minimum-phase: its zeros are the eigenvalues of
   A_1 = A_a - B_a D_f^-1 C_a (eq. 2.26), which equal the closed-loop matrix A_0 (eq. 2.25).
   (The extracted thesis text drops the minus sign of B_f; the sign above is the one for which
   eq. 2.26 reproduces eq. 2.25, checked in the tests.) `InversePFC` builds it from a lead
   controller H(s) = k (s + z)/(s + p) (integer order, alpha = 1) or, for alpha < 1, realises
   D^alpha through the Oustaloup approximation of s^(1-alpha) (fo_control_ros.fractional.oustaloup)
   followed by an integrator, so the FO-PFC runs as an integer-order state space.

`check_minimum_phase(plant, pfc, alpha)` returns the zeros of G + F (eq. 2.26 when D_f is
invertible, otherwise the finite generalised eigenvalues of the Rosenbrock matrix) and raises
`PFCRejected` (a ValueError) naming why when any zero is outside the stability sector
|arg(lambda)| > alpha pi / 2 (Matignon; for alpha = 1: Re lambda < 0).

Run-time interface of every PFC (scalar float math, called once per control step):
    pfc.y(u)      y_f at the current sample (C x + D u; u = the input of this sample, for D != 0
                  the controller passes its previous output: one-sample delay, documented there)
    pfc.ydot(u)   C (A x + B u): derivative of the strictly proper part (exact y_f_dot when D = 0)
    pfc.advance(u)  x <- Phi x + Gamma u (ZOH over one dt)
    pfc.reset()
"""
import cmath
import math

import numpy as np
from scipy.linalg import expm, eigvals


class PFCRejected(ValueError):
    """A PFC that would leave the augmented plant non-minimum-phase (or cannot be built)."""


def _zoh(A, B, dt):
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * dt
    M[:n, n:] = B * dt
    E = expm(M)
    return E[:n, :n], E[:n, n:]


# ---------------------------------------------------------------------------------------------
# plant model for the check
def pade_delay(delay: float, order: int = 2):
    """(A, B, C, D) of the Pade approximant of e^(-s delay): order 1 (1 - s d/2)/(1 + s d/2) or
    order 2 (1 - s d/2 + (s d)^2/12)/(1 + s d/2 + (s d)^2/12); its right-half-plane zeros are what
    makes a delayed plant non-minimum-phase."""
    from scipy.signal import tf2ss
    d = float(delay)
    if order == 1:
        num, den = [-d / 2, 1.0], [d / 2, 1.0]
    elif order == 2:
        num, den = [d * d / 12, -d / 2, 1.0], [d * d / 12, d / 2, 1.0]
    else:
        raise ValueError(f'pade_delay: order = {order!r} refused; accepted: 1 or 2')
    return tuple(np.atleast_2d(x) for x in tf2ss(num, den))


def axis_plant(inertia: float, actuator_lag: float = 0.0, delay: float = 0.0,
               output: str = 'angle',
               pade_order: int = 2):
    """(A_p, B_p, C_p) of one linearised attitude axis: angle = b/s^2 torque, b = 1/inertia,
    optionally behind a first-order actuator lag 1/(tau s + 1) and a loop delay (Pade approximant,
    in series at the input). output 'angle_plus_rate' measures a + a_dot (C = [1 1 ...])."""
    A, B, C = _axis_plant(inertia, actuator_lag)
    if output == 'angle_plus_rate':
        C = C.copy()
        C[0, 1] = 1.0
    elif output != 'angle':
        raise ValueError(
            f"axis_plant: output = {output!r} refused; accepted: 'angle', 'angle_plus_rate'")
    if not (delay >= 0 and math.isfinite(delay)):
        raise ValueError(f'axis_plant: delay = {delay!r} refused; accepted: a number >= 0 (s)')
    if delay == 0:
        return A, B, C
    Ad, Bd, Cd, Dd = pade_delay(delay, pade_order)
    n, m = A.shape[0], Ad.shape[0]
    As = np.zeros((n + m, n + m))
    As[:n, :n] = A
    As[:n, n:] = B @ Cd
    As[n:, n:] = Ad
    Bs = np.vstack([B @ Dd, Bd])
    Cs = np.hstack([C, np.zeros((1, m))])
    return As, Bs, Cs


def _axis_plant(inertia: float, actuator_lag: float = 0.0):
    if not (inertia > 0 and math.isfinite(inertia)):
        raise ValueError(
            f'axis_plant: inertia = {inertia!r} refused; accepted: a number > 0 (kg m^2)')
    if not (actuator_lag >= 0 and math.isfinite(actuator_lag)):
        raise ValueError(
            f'axis_plant: actuator_lag = {actuator_lag!r} refused; accepted: a number >= 0 (s)')
    b = 1.0 / inertia
    if actuator_lag == 0:
        return np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [b]]), np.array([[1.0, 0.0]])
    tau = actuator_lag
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, b], [0.0, 0.0, -1.0 / tau]])
    return A, np.array([[0.0], [0.0], [1.0 / tau]]), np.array([[1.0, 0.0, 0.0]])


# ---------------------------------------------------------------------------------------------
# minimum-phase check (eq. 2.26)
def augmented_zeros(plant, pfc_ss):
    """Zeros of G + F for plant (A_p, B_p, C_p) (strictly proper) and PFC (A_f, B_f, C_f, D_f)."""
    Ap, Bp, Cp = (np.atleast_2d(np.asarray(x, float)) for x in plant)
    Af, Bf, Cf, Df = (np.atleast_2d(np.asarray(x, float)) for x in pfc_ss)
    n_p, n_f = Ap.shape[0], Af.shape[0]
    Aa = np.zeros((n_p + n_f, n_p + n_f))
    Aa[:n_p, :n_p] = Ap
    Aa[n_p:, n_p:] = Af
    Ba = np.vstack([Bp, Bf])
    Ca = np.hstack([Cp, Cf])
    if abs(np.linalg.det(Df)) > 1e-12 * max(1.0, np.abs(Df).max()):
        return np.linalg.eigvals(Aa - Ba @ np.linalg.solve(Df, Ca))   # eq. 2.26
    n, m = Aa.shape[0], Ba.shape[1]
    M = np.block([[Aa, Ba], [Ca, Df]])
    N = np.zeros_like(M)
    N[:n, :n] = np.eye(n)
    z = eigvals(M, N)
    return z[np.isfinite(z) & (np.abs(z) < 1e9)]


def check_minimum_phase(plant, pfc_ss, alpha: float = 1.0, what: str = 'PFC'):
    """The zeros of G + F; PFCRejected naming the offending zeros if any lies outside the
    stability sector |arg z| > alpha pi/2 (or at the origin)."""
    z = augmented_zeros(plant, pfc_ss)
    bad = [complex(v) for v in z if abs(v) < 1e-9
           or abs(cmath.phase(complex(v))) <= alpha * math.pi / 2 + 1e-12]
    if bad:
        txt = ', '.join(f'{v.real:.4g}{v.imag:+.4g}j' for v in bad)
        raise PFCRejected(
            f'{what} refused: the augmented plant G + F is not minimum-phase (eq. 2.26): '
                          f'zero(s) {txt} outside the stable sector |arg z| > {alpha:g}*pi/2')
    return z


# ---------------------------------------------------------------------------------------------
class _LTIPFC:
    """A continuous SISO state space (A, B, C, D), ZOH-discretised at dt."""

    def __init__(self, A, B, C, D, dt: float):
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f'PFC: dt = {dt!r} refused; accepted: a number > 0 (s)')
        self.A = np.atleast_2d(np.asarray(A, float))
        self.B = np.asarray(B, float).reshape(-1, 1)
        self.C = np.asarray(C, float).reshape(1, -1)
        self.D = float(np.asarray(D, float).reshape(()))
        self.dt = float(dt)
        Phi, Gam = _zoh(self.A, self.B, self.dt)
        self._Phi, self._Gam = Phi, Gam[:, 0]
        self._c = self.C[0]
        self._CA = (self.C @ self.A)[0]
        self._CB = float((self.C @ self.B)[0, 0])
        self.reset()

    def state_space(self):
        return self.A, self.B, self.C, np.array([[self.D]])

    def reset(self):
        self.x = np.zeros(self.A.shape[0])

    def y(self, u: float) -> float:
        return float(self._c @ self.x) + self.D * u

    def ydot(self, u: float) -> float:
        return float(self._CA @ self.x) + self._CB * u

    def advance(self, u: float) -> None:
        self.x = self._Phi @ self.x + self._Gam * u


class FirstOrderPFC(_LTIPFC):
    """F(s) = D / (1 + s/s0) per axis: x' = -s0 x + s0 D u, y_f = x. Scalar float math at run time.
    """

    def __init__(self, D: float, s0: float, dt: float):
        if not (math.isfinite(D) and D != 0):
            raise ValueError(
                f'FirstOrderPFC: D = {D!r} refused; accepted: a finite non-zero number')
        if not (s0 > 0 and math.isfinite(s0)):
            raise ValueError(f'FirstOrderPFC: s0 = {s0!r} refused; accepted: a number > 0 (rad/s)')
        self.gain, self.s0 = float(D), float(s0)
        super().__init__([[-s0]], [[s0 * D]], [[1.0]], 0.0, dt)
        self._a = math.exp(-s0 * dt)
        self._b = D * (1.0 - self._a)

    def reset(self):
        super().reset()
        self.xs = 0.0

    def y(self, u: float) -> float:
        return self.xs

    def ydot(self, u: float) -> float:
        return self.s0 * (self.gain * u - self.xs)

    def advance(self, u: float) -> None:
        self.xs = self._a * self.xs + self._b * u


def lead_controller(k: float, z: float, p: float):
    """(A_d, B_d, C_d, D_d) of H(s) = k (s + z)/(s + p) = k + k (z - p)/(s + p)."""
    return np.array([[-p]]), np.array([[1.0]]), np.array([[k * (z - p)]]), np.array([[k]])


def inverse_system(Ad, Bd, Cd, Dd):
    """Theorem 2.2, eq. 2.24: the inverse of the controller y_d = H y_p (u = -y_d) with u as input
    and y_f = -y_p as output. PFCRejected if D_d is singular (the inverse would not be proper)."""
    Ad, Bd, Cd, Dd = (np.atleast_2d(np.asarray(x, float)) for x in (Ad, Bd, Cd, Dd))
    if abs(np.linalg.det(Dd)) < 1e-12:
        raise PFCRejected(
            'PFC refused: the stabilising controller has a singular feed-through D_d, so its '
                          'inverse (Theorem 2.2, eq. 2.24) is not proper; use a proper controller '
                          'with D_d invertible')
    Di = np.linalg.inv(Dd)
    return Ad - Bd @ Di @ Cd, -Bd @ Di, Di @ Cd, Di


def fractional_realisation(Af, Bf, Cf, Df, alpha: float, wb: float, wh: float, N: int):
    """Integer-order state space of  D^alpha x = Af x + Bf u, y = Cf x + Df u:
    x = (1/s) s^(1-alpha) [Af x + Bf u] with s^(1-alpha) from Oustaloup on [wb, wh], order N."""
    Af, Bf, Cf, Df = (np.atleast_2d(np.asarray(x, float)) for x in (Af, Bf, Cf, Df))
    if alpha == 1.0:
        return Af, Bf, Cf, Df
    from fo_control_ros.fractional import oustaloup
    Ao, Bo, Co, Do = (np.atleast_2d(np.asarray(x, float))
                      for x in oustaloup(1.0 - alpha, wb, wh, N))
    n, no = Af.shape[0], Ao.shape[0]
    I = np.eye(n)
    # states z = [x (n); w (n*no)]:  w' = (I kron Ao) w + (I kron Bo) v,  x' = (I kron Co) w + Do
    # v,  v = Af x + Bf u
    KA, KB, KC = np.kron(I, Ao), np.kron(I, Bo), np.kron(I, Co)
    d = float(Do.reshape(-1)[0])
    A = np.block([[d * Af, KC], [KB @ Af, KA]])
    B = np.vstack([d * Bf, KB @ Bf])
    C = np.hstack([Cf, np.zeros((Cf.shape[0], n * no))])
    return A, B, C, Df


class InversePFC(_LTIPFC):
    """Theorem 2.2 PFC: the inverse of the lead controller H(s) = k (s + z)/(s + p) (alpha = 1),
    or of its fractional version D^alpha x_d = -p x_d + y_p, y_d = k (z - p) x_d + k y_p (alpha <
    1,
    Oustaloup order N on [wb, wh] rad/s). F has feed-through D_f = 1/k."""

    def __init__(self, k: float, z: float, p: float, dt: float, alpha: float = 1.0,
                 wb: float = 1e-2, wh: float = 1e3, N: int = 5):
        for name, v in (('k', k), ('z', z), ('p', p)):
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f'InversePFC: {name} = {v!r} refused; accepted: a number > 0')
        if not (0 < alpha <= 1):
            raise ValueError(
                f'InversePFC: alpha = {alpha!r} refused; accepted: a number in (0, 1]')
        self.k, self.z, self.p, self.alpha = float(k), float(z), float(p), float(alpha)
        self.controller = lead_controller(k, z, p)
        self.fo_ss = inverse_system(*self.controller)       # eq. 2.24 (fractional order alpha)
        A, B, C, D = fractional_realisation(*self.fo_ss, alpha, wb, wh, int(N))
        super().__init__(A, B, C, D[0, 0], dt)


def closed_loop_matrix(plant, controller):
    """A_0 of eq. 2.25 for plant (A_p, B_p, C_p) and controller (A_d, B_d, C_d, D_d), u = -y_d."""
    Ap, Bp, Cp = (np.atleast_2d(np.asarray(x, float)) for x in plant)
    Ad, Bd, Cd, Dd = (np.atleast_2d(np.asarray(x, float)) for x in controller)
    return np.block([[Ap - Bp @ Dd @ Cp, -Bp @ Cd], [Bd @ Cp, Ad]])


def check_aspr(plant, pfc_ss, what: str = 'PFC'):
    """ASPR conditions of G + F (thesis section 2.2, Theorem 2.1): minimum-phase (eq. 2.26, via
    check_minimum_phase) and relative degree 0 or 1 with a positive high-frequency gain
    (D_f > 0, or D_f = 0 and C_a B_a > 0). PFCRejected naming the failed condition."""
    Ap, Bp, Cp = (np.atleast_2d(np.asarray(x, float)) for x in plant)
    Af, Bf, Cf, Df = (np.atleast_2d(np.asarray(x, float)) for x in pfc_ss)
    d = float(Df[0, 0])
    cb = float((Cp @ Bp)[0, 0] + (Cf @ Bf)[0, 0])
    if d < 0 or (d == 0 and cb <= 0):
        raise PFCRejected(
            f'{what} refused: the augmented plant G + F is not ASPR: its high-frequency gain '
                          f'(D_f = {d:.4g}, C B = {cb:.4g}) is not positive (relative degree 1 '
                          f'with C B > 0 needed)')
    return check_minimum_phase(plant, pfc_ss, 1.0, what=what)


def build_pfc(kind: str, axis: int, p: dict, dt: float, output: str = 'angle'):
    """The PFC of one axis from a controller's parameters (keys pfc_*), checked (check_aspr)
    against the nominal plant model: nominal_inertia, nominal_actuator_lag and the
    nominal_loop_delay (2nd-order Pade approximant, when the parameters have one); PFCRejected
    naming the reason."""
    if kind == 'none':
        return None
    names = ('roll', 'pitch', 'yaw')
    if kind == 'first_order':
        pfc = FirstOrderPFC(p['pfc_D'][axis], p['pfc_s0'][axis], dt)
    elif kind == 'inverse':
        pfc = InversePFC(p['pfc_k'][axis], p['pfc_zero'][axis], p['pfc_pole'][axis], dt,
                         alpha=p['pfc_alpha'],
                         wb=p['pfc_oustaloup_wb'], wh=p['pfc_oustaloup_wh'],
                         N=p['pfc_oustaloup_N'])
    else:
        raise ValueError(f'PFC: kind {kind!r} refused; accepted: none, first_order, inverse')
    delay = p.get('nominal_loop_delay', 0.0)
    plant = axis_plant(p['nominal_inertia'][axis], p['nominal_actuator_lag'], delay=delay,
                       output=output)
    try:
        check_aspr(plant, pfc.state_space(), what=f'{kind} PFC on the {names[axis]} axis')
    except PFCRejected as exc:
        raise PFCRejected(
            f'{exc} (nominal plant: inertia {p["nominal_inertia"][axis]:.4g} kg m^2, actuator lag '
            f'{p["nominal_actuator_lag"]:.4g} s, loop delay {delay:.4g} s)') from None
    return pfc
