"""Source 001, example 1 (section 6.1): observer-based prescribed-performance adaptive RBF-NN
tracking of a fractional-order (alpha = 0.6) two-subsystem MIMO plant under asymmetric full-state
constraints.

Plant (eqs 59-60), k = 1, 2 (x_{k,1} measured, x_{k,2} not):
  D^a x11 = 0.8 x12 + x11^3 cos(x11) / (1 + |x11|) - 0.01 sin(2t)
  D^a x12 = 1.5 u1 - 0.02 x12 sin(x11 x22) + 0.3 sin(x11) cos(x12) + 0.02 cos(t)
  D^a x21 = 0.6 x22 + cos(x21) x22 / 4 + 0.05 cos(0.1 t)
  D^a x22 = 2.6 u2 + 0.5 cos(x21 x22) sin(0.5 x12 x22^3) - 0.01 sin(0.6 t)
x(0) = 0; constraints (kappa): |x11 - y1d| < 0.35; -1.3 < x12 < 1.35; -0.65 < x21 - y2d < 0.85;
-0.5 < x22 < 2.9. References y1d = 0.3 sin(10t) cos(5t) + 0.01, y2d = 0.5 sin(8t) cos(3t) + 0.05.

Design (sections 4-5, n_k = 2), with the paper's parameters K = (21, 11 | 61, 11) (observer),
b = (15, 5 | 15, 5), r = 0.01, sigma = 0.001, T = 2 s, k_a = 0.45, m = 3.2:
  observer (17)  D^a xh_k1 = h_k1 xh_k2 + th_k1' S_k1 + K_k1 (y_k - xh_k1)
                 D^a xh_k2 = h_k2 u_k  + th_k2' S_k2 + K_k2 (y_k - xh_k1)
  errors (26)    z_k1 = x_k1 - y_kd,  z_k2 = xh_k2 - tf_k,  e_k2 = tf_k - tau_k1
  envelope       F_k11 = kappa_k11 P_k(t), F_k12 = kappa_k12 P_k(t)   (robust.ppf, eqs 8-9, 11)
  BLF (24, 28)   V = z^2/(F_2 - z) + z^2/(F_1 + z), dV/dz = H z        (robust.barrier)
  virtual (31)   tau_k1 = [-b_k1 z_k1 - (1 + 5 h_k1^2/4) H_k1 z_k1 - th_k1' S_k1 + D^a y_kd
                           + z_k1 N_k1 / H_k1] / h_k1
  filter (33)    s_k2 D^a tf_k + tf_k = tau_k1,  tf_k(0) = tau_k1(0)
  control (48)   u_k = [-(1 + b_k2) z_k2 - (K_k2^2/4 + 1/2) H_k2 z_k2 - th_k2' S_k2 + D^a tf_k]
                       / h_k2
  laws (31, 48)  D^a th_ki = r H_ki z_ki S_ki - sigma th_ki
with D^a tf_k = (tau_k1 - tf_k) / s_k2 from the filter itself (no differentiation).

Numerics: plant, observer and filters are one Caputo system D^0.6 A = F(t, A, th) (the controller
is continuous: u is a function of A) solved by the project's FDE solver (implicit
product-trapezoid, SOE memory; test/test_papers_001.py checks it against exact memory); the
slow NN weights th (r = 0.01) are a second, linear FDE solved alongside, each held over the
other's step.
D^a y_kd and D^a P_k are taken from the same engine (CaputoDerivative, SOE) on the time grid.

Reconstructed (lost in the text extraction; see docs/papers/README_fractional.md):
- Operators: the extraction drops minus signs (plus signs survive) and shows products as plain
  juxtaposition, so a gap between two terms is '-' or a product. Read as '-': the disturbance
  terms (-0.01 sin 2t, -0.01 sin 0.6t) and -0.02 x12 sin(x11 x22). |.| bars are dropped too (the
  paper's |z_11| < 0.015 reads "z 1 z 1,1 < 0.015"): f11's denominator is read 1 + |x11| (well
  defined for all x11). 'cos x21 4 x22' is read cos(x21) x22 / 4 (the extraction's fraction
  layout: numerator 'cos x21', denominator '4'); the readings 4 cos(x21) x22 and
  cos(x21) - 4 x22 are run as alternatives (READINGS). '0.5 cos x21 x22 sin 0.5 x12 x22 3' is
  read as a product, 0.5 cos(x21 x22) sin(0.5 x12 x22^3): with the minus reading,
  0.5 cos(x21 x22) - sin(...), the unknown term has a mean of about +0.45 that the slow NN
  (r = 0.01) cannot learn; the observer's xh22 then misses x22 (rms error 1.12 rms x22) and
  |z21| reaches 0.039 after 2 s, contradicting Figs 3-4, while the product reading reproduces
  both (numbers in the docs).
- M_k1 (eq. 25) and its use in tau_k1 (eq. 31): derived exactly from the BLF: the width terms of
  D^a V are (dV/dF_1) D^a F_1 + (dV/dF_2) D^a F_2 = -N z^2 with
  N = D^a F_1/(F_1 + z)^2 + D^a F_2/(F_2 - z)^2, cancelled by + z N / H in tau (M / (H z) is
  regular at z = 0).
- Not given: the filter constant s_k2 (0.02; the paper only asks 1/s > 1 + a), the BLF widths of
  z_k2 (F_k21 = F_k22 = 3: the paper leaves them to the proof and needs z_k2(0) = -tau_k1(0)
  inside; tau_21(0) = 1.93 already lies outside the x22 widths (0.5, 2.9)), the RBF centres
  (S_k1(xh_k1): 5 centres on [-0.5, 0.5], width 0.3; S_k2(xh_k1, xh_k2): 3 x 5 centres on
  [-0.5, 0.5] x [-2, 2], width 1), zero initial estimates, and the run length (10 s; the
  figures' time axis is not in the text).
- b_22 is printed '5 , 5'; read 5 like b_12.

Feasibility: exact tracking of y1d needs x12 = (D^a y1d - f11 - d11)/0.8, by quadrature of the
Caputo derivative (caputo_quadrature, independent of the engine) in [-1.415, 1.412] (steady state
+-1.404), outside -1.3 < x12 < 1.35; strictly so only for smooth tracking (an error within
|z11| < 0.015 oscillating fast enough has a D^a large enough to close the gap). Under the
fraction reading x22 needs about -2.08 (below -0.5); the two other readings need x22 inside.
"""
import math
import os
import time

import numpy as np

from fo_control_ros.fractional import CaputoDerivative, FDESolver
from fo_control_ros.robust.barrier import blf_gain, blf_rate_gain
from fo_control_ros.robust.ppf import PerformanceFunction
from fo_control_ros.robust.rbf import RBFNetwork

from .base import Alternative, Claim, PaperResult, figure_saver

TITLE = ('Source 001 ex. 1: observer-based prescribed-performance NN tracking, '
         'fractional MIMO plant (alpha = 0.6) with asymmetric full-state constraints')
NAME = '001-ex1'

ALPHA = 0.6
H_GAIN = np.array([[0.8, 1.5], [0.6, 2.6]])         # h_{k,i}
KAPPA = np.array([[[0.35, 0.35], [1.3, 1.35]],      # kappa_{k,i,(1: low, 2: high)}
                  [[0.65, 0.85], [0.5, 2.9]]])
K_OBS = np.array([[21.0, 11.0], [61.0, 11.0]])
B_GAIN = np.array([[15.0, 5.0], [15.0, 5.0]])
R_GAIN, SIGMA = 0.01, 0.001
T_SET, K_A, M_EXP = 2.0, 0.45, 3.2
FILTER_S = 0.02
Z2_WIDTH = 3.0          # BLF widths F_k21 = F_k22 of z_k2 (not given: reconstructed)
BOUND_Z = (0.015, 0.02)
DIVERGED = 1e3         # |x| beyond which a run is stopped as diverged


def _inside(z, lo, hi):
    # the barrier is only defined inside (-lo, hi); a trial point of the implicit solve may leave
    # it: evaluate the gain at the nearest interior point (the accepted steps are checked)
    return min(max(z, -lo * (1 - 1e-6)), hi * (1 - 1e-6))


def reference(t):
    t = np.asarray(t, dtype=float)
    return np.stack((0.3 * np.sin(10 * t) * np.cos(5 * t) + 0.01,
                     0.5 * np.sin(8 * t) * np.cos(3 * t) + 0.05), axis=-1)


# the garbled term 'cos x21 4 x22' of D^a x21: each plausible reading, as a function of (x21, x22)
READINGS = {
    'fraction': 'cos(x21) x22 / 4',
    'product': '4 cos(x21) x22',
    'minus': 'cos(x21) - 4 x22',
}
READING = 'fraction'


def garbled_term(x21, x22, reading=READING):
    if reading == 'fraction':
        return 0.25 * math.cos(x21) * x22
    if reading == 'product':
        return 4.0 * math.cos(x21) * x22
    if reading == 'minus':
        return math.cos(x21) - 4.0 * x22
    raise ValueError(f"reading must be one of {', '.join(READINGS)}, got {reading!r}")


def plant_rhs(t, x, u, reading=READING):
    """D^0.6 of (x11, x12, x21, x22) (eqs 59-60, as reconstructed above)."""
    x11, x12, x21, x22 = x
    return np.array([
        0.8 * x12 + x11 ** 3 * math.cos(x11) / (1.0 + abs(x11)) - 0.01 * math.sin(2 * t),
        1.5 * u[0] - 0.02 * x12 * math.sin(x11 * x22) + 0.3 * math.sin(x11) * math.cos(x12)
        + 0.02 * math.cos(t),
        0.6 * x22 + garbled_term(x21, x22, reading) + 0.05 * math.cos(0.1 * t),
        2.6 * u[1] + 0.5 * math.cos(x21 * x22) * math.sin(0.5 * x12 * x22 ** 3)
        - 0.01 * math.sin(0.6 * t)])


class ClosedLoop:
    """Fast part A = [x (4), xh (4), tf (2)] and slow part B = [th_11, th_12, th_21, th_22]."""

    def __init__(self, h, t_end, memory='soe', filter_s=FILTER_S, reading=READING):
        garbled_term(0.0, 0.0, reading)         # refuses an unknown reading
        self.reading = reading
        if not (0.0 < filter_s < 1.0):
            raise ValueError(f'filter_s must be in (0, 1) (1/s > 1 + a), got {filter_s!r}')
        self.h, self.filter_s = h, filter_s
        self.n_steps = int(round(t_end / h))
        self.net1 = RBFNetwork.grid([-0.5], [0.5], 5, 0.3)
        self.net2 = RBFNetwork.grid([-0.5, -2.0], [0.5, 2.0], [3, 5], 1.0)
        n1, n2 = self.net1.size, self.net2.size
        self.th_sl, o = {}, 0
        for k in (0, 1):
            for i, n in ((0, n1), (1, n2)):
                self.th_sl[k, i] = slice(o, o + n)
                o += n
        self.n_th = o
        # signals of time only, on the grid, from the fractional engine
        t = h * np.arange(self.n_steps + 2)
        self.pf = PerformanceFunction(T_SET, K_A, M_EXP)
        self.yd = reference(t)
        self.P = self.pf.value(t)
        D = CaputoDerivative(ALPHA, h, shape=(3,), method=memory, horizon=max(2 * t[-1], 4 * h))
        d = np.array([D.step(v) for v in np.column_stack((self.yd, self.P))])
        self.Dyd, self.DP = d[:, :2], d[:, 2]

    def _index(self, t):
        return min(int(round(t / self.h)), self.n_steps + 1)

    def signals(self, t, A, th):
        """Controller quantities at (t, A, theta): z, H z, tau, u, D^a tf and the bases."""
        n = self._index(t)
        x, xh, tf = A[0:4], A[4:8], A[8:10]
        out = {'z1': np.empty(2), 'z2': np.empty(2), 'u': np.empty(2), 'tau1': np.empty(2),
               'Dtf': np.empty(2), 'Hz': np.empty((2, 2)), 'S': {}}
        P, DP = self.P[n], self.DP[n]
        for k in (0, 1):
            h1, h2 = H_GAIN[k]
            z1 = x[2 * k] - self.yd[n, k]
            Fl, Fu = KAPPA[k, 0, 0] * P, KAPPA[k, 0, 1] * P
            zc = _inside(z1, Fl, Fu)
            H1 = blf_gain(zc, Fl, Fu, check=False)
            N1 = blf_rate_gain(zc, Fl, Fu, KAPPA[k, 0, 0] * DP, KAPPA[k, 0, 1] * DP, check=False)
            S1 = self.net1.basis(xh[2 * k])
            S2 = self.net2.basis(xh[2 * k:2 * k + 2])
            tau1 = (-B_GAIN[k, 0] * z1 - (1.0 + 1.25 * h1 * h1) * H1 * z1
                    - th[self.th_sl[k, 0]] @ S1 + self.Dyd[n, k] + z1 * N1 / H1) / h1
            Dtf = (tau1 - tf[k]) / self.filter_s
            z2 = xh[2 * k + 1] - tf[k]
            H2 = blf_gain(_inside(z2, Z2_WIDTH, Z2_WIDTH), Z2_WIDTH, Z2_WIDTH, check=False)
            K2 = K_OBS[k, 1]
            u = (-(1.0 + B_GAIN[k, 1]) * z2 - (0.25 * K2 * K2 + 0.5) * H2 * z2
                 - th[self.th_sl[k, 1]] @ S2 + Dtf) / h2
            (out['z1'][k], out['z2'][k], out['u'][k], out['tau1'][k],
             out['Dtf'][k]) = z1, z2, u, tau1, Dtf
            out['Hz'][k] = H1 * z1, H2 * z2
            out['S'][k, 0], out['S'][k, 1] = S1, S2
        return out

    def rhs_fast(self, t, A, th):
        """D^a of [x, xh, tf] with the weights held over the step."""
        s = self.signals(t, A, th)
        x, xh = A[0:4], A[4:8]
        F = np.empty(10)
        F[0:4] = plant_rhs(t, x, s['u'], self.reading)
        for k in (0, 1):
            innov = x[2 * k] - xh[2 * k]
            F[4 + 2 * k] = (H_GAIN[k, 0] * xh[2 * k + 1] + th[self.th_sl[k, 0]] @ s['S'][k, 0]
                            + K_OBS[k, 0] * innov)
            F[5 + 2 * k] = (H_GAIN[k, 1] * s['u'][k] + th[self.th_sl[k, 1]] @ s['S'][k, 1]
                            + K_OBS[k, 1] * innov)
        F[8:10] = s['Dtf']
        return F

    def law_drive(self, s):
        """r H z S per weight vector (the weights' own term -sigma th is linear, see simulate)."""
        g = np.empty(self.n_th)
        for k in (0, 1):
            for i in (0, 1):
                g[self.th_sl[k, i]] = R_GAIN * s['Hz'][k, i] * s['S'][k, i]
        return g

    def initial_state(self):
        A = np.zeros(10)
        A[8:10] = self.signals(0.0, A, np.zeros(self.n_th))['tau1']     # tf(0) = tau_1(0)
        return A


def simulate(t_end=10.0, h=1e-3, memory='soe', filter_s=FILTER_S, reading=READING):
    """Run the closed loop; returns the time series (dict of arrays) and timings.

    Two FDE solvers on the engine: the fast states (plant, observer, filters) implicitly with the
    weights held over each step, and the weights (D^a th = r H z S - sigma th, linear in th, the
    drive r H z S held) as a linear system; both with the same memory (SOE or exact).
    """
    if not (0.0 < h <= 0.01):
        raise ValueError(f'h must be in (0, 0.01] s, got {h!r}')
    if not (0.0 < t_end <= 100.0):
        raise ValueError(f't_end must be in (0, 100] s, got {t_end!r}')
    t0 = time.perf_counter()
    cl = ClosedLoop(h, t_end, memory, filter_s, reading)
    A = cl.initial_state()
    th = np.zeros(cl.n_th)
    horizon = max(2 * t_end, 4 * h)
    fast = FDESolver(lambda t, a, w: cl.rhs_fast(t, a, w), ALPHA, h, A, memory=memory,
                     correction=None, horizon=horizon)
    slow = FDESolver((-SIGMA * np.eye(cl.n_th), np.eye(cl.n_th)), ALPHA, h, th, memory=memory,
                     correction=None, horizon=horizon)
    n = cl.n_steps
    rec = {k: np.empty((n + 1, d)) for k, d in
           (('x', 4), ('xh', 4), ('z1', 2), ('z2', 2), ('u', 2), ('thn', 4), ('tf', 2))}
    diverged = None
    for i in range(n + 1):
        s = cl.signals(i * h, A, th)
        rec['x'][i], rec['xh'][i], rec['tf'][i] = A[0:4], A[4:8], A[8:10]
        rec['z1'][i], rec['z2'][i], rec['u'][i] = s['z1'], s['z2'], s['u']
        rec['thn'][i] = [np.linalg.norm(th[cl.th_sl[k, j]]) for k in (0, 1) for j in (0, 1)]
        if i == n:
            break
        drive = cl.law_drive(s)
        try:
            A = fast.step(th)
        except (ValueError, OverflowError, FloatingPointError):
            A = np.full_like(A, np.nan)       # the implicit step has no solution: diverged
        if not np.all(np.isfinite(A)) or np.abs(A[:4]).max() > DIVERGED:
            diverged = (i + 1) * h
            for v in rec.values():
                v[i + 1:] = np.nan
            break
        th = slow.step(drive)
    t = h * np.arange(n + 1)
    return {'t': t, 'yd': cl.yd[:n + 1], 'P': cl.P[:n + 1], 'Dyd': cl.Dyd[:n + 1], **rec,
            'wall_s': time.perf_counter() - t0, 'memory': memory, 'h': h,
            'reading': reading, 'diverged': diverged}


def reference_rate(t):
    """d/dt of (y_1d, y_2d)."""
    t = np.asarray(t, dtype=float)
    r1 = 0.3 * (10 * np.cos(10 * t) * np.cos(5 * t) - 5 * np.sin(10 * t) * np.sin(5 * t))
    r2 = 0.5 * (8 * np.cos(8 * t) * np.cos(3 * t) - 3 * np.sin(8 * t) * np.sin(3 * t))
    return np.stack((r1, r2), axis=-1)


def caputo_of_rate(rate, t, alpha=ALPHA, dt=1e-4):
    """Caputo D^alpha y (from 0) on the times t, given y' as a function `rate`, by product
    quadrature independent of the engine: the kernel u^-alpha / Gamma(1 - alpha) integrated
    exactly over cells of width dt, y' at the cell midpoints (one FFT convolution)."""
    from scipy.signal import fftconvolve
    t = np.asarray(t, dtype=float)
    n = int(math.ceil(t.max() / dt)) + 1
    edges = dt * np.arange(n + 1)
    w = np.diff(edges ** (1.0 - alpha)) / ((1.0 - alpha) * math.gamma(1.0 - alpha))
    r = rate(edges[:-1] + dt / 2)
    d = np.concatenate(([0.0], fftconvolve(r, w)[:n]))      # d[m] = D^a y at m dt
    return np.interp(t, edges, d)


def caputo_quadrature(t, k, alpha=ALPHA):
    """D^alpha y_kd on the times t (see caputo_of_rate)."""
    return caputo_of_rate(lambda u: reference_rate(u)[:, k], t, alpha)


def x12_need(t, Dy1=None):
    """x_12 for exact tracking z_11 = 0: (D^a y_1d - f_11(y_1d) - d_11) / 0.8 (eq 59)."""
    y1 = reference(t)[:, 0]
    Dy1 = caputo_quadrature(t, 0) if Dy1 is None else Dy1
    return (Dy1 - y1 ** 3 * np.cos(y1) / (1 + np.abs(y1)) + 0.01 * np.sin(2 * t)) / 0.8


def x22_need(t, reading=READING, Dy2=None):
    """x_22 for exact tracking z_21 = 0 under a reading of the garbled term (eq 60 solved for
    x_22: D^a y_2d = 0.6 x_22 + term(y_2d, x_22) + 0.05 cos 0.1 t, each term linear in x_22)."""
    y2 = reference(t)[:, 1]
    Dy2 = caputo_quadrature(t, 1) if Dy2 is None else Dy2
    rest = Dy2 - 0.05 * np.cos(0.1 * t)
    if reading == 'fraction':
        return rest / (0.6 + 0.25 * np.cos(y2))
    if reading == 'product':
        return rest / (0.6 + 4.0 * np.cos(y2))
    if reading == 'minus':
        return (rest - np.cos(y2)) / (0.6 - 4.0)
    raise ValueError(f"reading must be one of {', '.join(READINGS)}, got {reading!r}")


def steady_x12_need():
    """Peak of D^a y_1d / 0.8 in steady state: y_1d = 0.15 (sin 15t + sin 5t) + 0.01 and
    D^a sin(w t) -> w^a sin(w t + a pi / 2)."""
    t = np.linspace(0.0, 2 * np.pi / 5.0, 200001)
    ph = ALPHA * np.pi / 2
    d = 0.15 * (15 ** ALPHA * np.sin(15 * t + ph) + 5 ** ALPHA * np.sin(5 * t + ph))
    return float(np.max(np.abs(d)) / 0.8)


NEED_DT = 1e-3          # grid of the quadrature needs


def needs(t_end=10.0):
    """The quadrature needs on a NEED_DT grid: t, x12_need, x22_need per reading."""
    t = np.arange(0.0, t_end + NEED_DT / 2, NEED_DT)
    Dy1, Dy2 = caputo_quadrature(t, 0), caputo_quadrature(t, 1)
    return {'t': t, 'x12': x12_need(t, Dy1),
            'x22': {r: x22_need(t, r, Dy2) for r in READINGS}}


def _claims(s):
    t, x, yd = s['t'], s['x'], s['yd']
    late = t >= T_SET
    z = s['z1']
    claims = []
    for k, bound in enumerate(BOUND_Z):
        m = float(np.max(np.abs(z[late, k])))
        claims.append(Claim(f'max |z_{k + 1}1| for t >= 2 s', f'< {bound}', m, m < bound))
    # constraints: x_k1 relative to y_kd, x_k2 absolute; margin > 0 means inside
    rel = [x[:, 0] - yd[:, 0], x[:, 1], x[:, 2] - yd[:, 1], x[:, 3]]
    names = ['x11 - y1d', 'x12', 'x21 - y2d', 'x22']
    for j, (v, name) in enumerate(zip(rel, names)):
        lo, hi = KAPPA[j // 2, j % 2]
        margin = float(min(np.min(v + lo), np.min(hi - v)))
        claims.append(Claim(f'min margin of {name} inside (-{lo}, {hi}) over the run',
                            '> 0', margin, margin > 0))
    lo, hi = T_SET, t[-1]
    for k in (0, 1):
        err = s['xh'][:, 2 * k + 1] - x[:, 2 * k + 1]
        sel = t >= lo
        rms = float(np.sqrt(np.mean(err[sel] ** 2)) / np.sqrt(np.mean(x[sel, 2 * k + 1] ** 2)))
        claims.append(Claim(f'observer: rms(xh_{k + 1}2 - x_{k + 1}2) / rms(x_{k + 1}2), t >= 2 s',
                            '"can estimate" (no number; < 0.5 taken)', rms, rms < 0.5))
    return claims


def _need_claims(nd, s):
    """The exact-tracking needs (quadrature) against the x_12 and x_22 constraints."""
    out = []
    for name, v, (lo, hi) in (('x12', nd['x12'], KAPPA[0, 1]),
                              ('x22', nd['x22'][s['reading']], KAPPA[1, 1])):
        margin = float(min(np.min(v + lo), np.min(hi - v)))
        out.append(Claim(
            f'min margin inside (-{lo}, {hi}) of the {name} that exact tracking needs '
            f'(quadrature of D^0.6 y_d; need in [{v.min():.4f}, {v.max():.4f}])',
            '> 0 (the constraint is compatible with smooth tracking)', margin, margin > 0))
    return out


def _reading_alternatives(nd, t_end, h):
    alts = []
    for r in ('product', 'minus'):
        choice = f"'cos x21 4 x22' read {READINGS[r]}"
        v = nd['x22'][r]
        lo, hi = KAPPA[1, 1]
        margin = float(min(np.min(v + lo), np.min(hi - v)))
        alts.append(Alternative(f'min margin inside (-{lo}, {hi}) of the x22 that exact tracking '
                                f'needs (need in [{v.min():.4f}, {v.max():.4f}])', choice,
                                margin, margin > 0))
        s = _simulated(t_end, h, r)
        if s['diverged'] is not None:
            alts.append(Alternative('closed loop with the paper design: time the run diverged '
                                    '(|x| > 1e3 or no bounded implicit step)', choice,
                                    s['diverged'], False))
            continue
        for c in _claims(s):
            if c.what.startswith(('max |z_21|', 'min margin of x22', 'min margin of x12',
                                  'observer: rms(xh_22')):
                alts.append(Alternative(f'{c.what} ({c.bound})', choice, c.measured, c.met))
    return alts


UNSTATED = {
    'reading of cos x21 4 x22': {'value': READINGS[READING], 'why': (
        "the extraction's fraction layout (as f_11's x11^3 cos x11 over 1 + |x11|); the readings "
        '4 cos(x21) x22 and cos(x21) - 4 x22 are run as alternatives')},
    's_k2': {'value': FILTER_S, 'why': 'filter constant not given; the paper asks 1/s > 1 + a'},
    'F_k21 = F_k22': {'value': Z2_WIDTH, 'why': (
        'BLF widths of z_k2 left to the proof; z_21(0) = -tau_21(0) = -1.93 must lie inside')},
    'RBF centres': {'value': 'S_k1: 5 on [-0.5, 0.5], width 0.3; S_k2: 3 x 5 on [-0.5, 0.5] x '
                             '[-2, 2], width 1', 'why': 'not given'},
    'initial estimates': {'value': 0.0, 'why': 'NN weights at t = 0 not given'},
    'run length': {'value': '10 s', 'why': "the figures' time axis is not in the text"},
    'b_22': {'value': 5.0, 'why': "printed '5 , 5'; read 5 like b_12"},
}


def plot(s, output_dir):
    import matplotlib.pyplot as plt
    t, x, yd, P = s['t'], s['x'], s['yd'], s['P']
    files = []
    save = figure_saver(output_dir, files)

    fig, ax = plt.subplots(2, 1, figsize=(6, 4.2), sharex=True)
    for k in (0, 1):
        a = ax[k]
        a.plot(t, x[:, 2 * k], 'b', lw=1, label=f'$x_{{{k + 1},1}}$')
        a.plot(t, yd[:, k], 'r--', lw=1, label=f'$y_{{{k + 1},d}}$')
        a.plot(t, yd[:, k] + KAPPA[k, 0, 1], 'k:', lw=0.8, label='constraint')
        a.plot(t, yd[:, k] - KAPPA[k, 0, 0], 'k:', lw=0.8)
        a.legend(fontsize=7, loc='upper right', ncol=3)
    ax[1].set_xlabel('t [s]')
    save(fig, 'p001_fig2_outputs.png')

    fig, ax = plt.subplots(2, 1, figsize=(6, 4.2), sharex=True)
    for k in (0, 1):
        a = ax[k]
        a.plot(t, x[:, 2 * k + 1], 'b', lw=1, label=f'$x_{{{k + 1},2}}$')
        a.plot(t, s['xh'][:, 2 * k + 1], 'r--', lw=1, label=fr'$\hat x_{{{k + 1},2}}$')
        a.axhline(KAPPA[k, 1, 1], color='k', ls=':', lw=0.8, label='constraint')
        a.axhline(-KAPPA[k, 1, 0], color='k', ls=':', lw=0.8)
        v = x[:, 2 * k + 1]
        a.set_title(f'paper: "stay in the predefined constraints all the time"; here '
                    f'$x_{{{k + 1},2}}$ in [{v.min():.2f}, {v.max():.2f}] against '
                    f'(-{KAPPA[k, 1, 0]:g}, {KAPPA[k, 1, 1]:g})', fontsize=7)
        a.legend(fontsize=7, loc='upper right', ncol=3)
    ax[1].set_xlabel('t [s]')
    save(fig, 'p001_fig3_states_estimates.png')

    fig, ax = plt.subplots(2, 1, figsize=(6, 4.2), sharex=True)
    for k in (0, 1):
        a = ax[k]
        a.plot(t, s['z1'][:, k], 'b', lw=1, label=f'$z_{{{k + 1},1}}$')
        a.plot(t, KAPPA[k, 0, 1] * P, 'k:', lw=0.8, label='envelope')
        a.plot(t, -KAPPA[k, 0, 0] * P, 'k:', lw=0.8)
        b = BOUND_Z[k]
        a.axhline(b, color='g', ls='--', lw=0.8, label=f'$\\pm${b}')
        a.axhline(-b, color='g', ls='--', lw=0.8)
        # the range holds the whole envelope; the inset zooms on t >= T with the bounds
        a.set_ylim(-1.1 * KAPPA[k, 0, 0], 1.1 * KAPPA[k, 0, 1])
        a.legend(fontsize=7, loc='upper right', ncol=3)
        ins = a.inset_axes([0.35, 0.08, 0.4, 0.35])
        late = t >= T_SET
        ins.plot(t[late], s['z1'][late, k], 'b', lw=0.8)
        ins.axhline(b, color='g', ls='--', lw=0.8)
        ins.axhline(-b, color='g', ls='--', lw=0.8)
        ins.set_ylim(-1.5 * b, 1.5 * b)
        ins.tick_params(labelsize=6)
    ax[1].set_xlabel('t [s]')
    save(fig, 'p001_fig4_errors.png')

    fig, ax = plt.subplots(1, 1, figsize=(6, 2.6))
    for j, lab in enumerate(['11', '12', '21', '22']):
        ax.plot(t, s['thn'][:, j], lw=1, label=fr'$\|\hat\theta_{{{lab[0]},{lab[1]}}}\|$')
    ax.legend(fontsize=7, ncol=4)
    ax.set_xlabel('t [s]')
    save(fig, 'p001_fig5_weights.png')

    fig, ax = plt.subplots(2, 1, figsize=(6, 4.2), sharex=True)
    for k in (0, 1):
        ax[k].plot(t, s['u'][:, k], 'b', lw=1)
        ax[k].set_ylabel(f'$u_{k + 1}$')
    ax[1].set_xlabel('t [s]')
    save(fig, 'p001_fig6_controls.png')
    return files


_CACHE = {}


def _simulated(t_end, h, reading=READING):
    key = (t_end, h, reading)
    if key not in _CACHE:
        _CACHE[key] = simulate(t_end, h, reading=reading)
    return _CACHE[key]


def run(output_dir=None, t_end=10.0, h=1e-3, alternatives=True):
    """The claims under the fraction reading; alternatives=False skips the two other readings'
    closed-loop runs (their quadrature needs are always reported)."""
    s = _simulated(t_end, h)
    nd = needs(t_end)
    res = PaperResult(NAME, TITLE, _claims(s) + _need_claims(nd, s), series=s, unstated=UNSTATED)
    res.series['needs'] = nd
    if alternatives:
        res.alternatives = _reading_alternatives(nd, t_end, h)
    if output_dir:
        os.makedirs(output_dir, exist_ok=True)
        res.figures = plot(s, output_dir)
    return res
