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
  layout: numerator 'cos x21', denominator '4'). '0.5 cos x21 x22 sin 0.5 x12 x22 3' is read as a
  product, 0.5 cos(x21 x22) sin(0.5 x12 x22^3): with the minus reading,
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

Feasibility (measured here, stated in the docs): tracking y1d with |z11| < 0.015 needs
x12 ~ (D^a y1d - f11 - d11)/0.8, which reaches -1.42 and +1.41 (outside -1.3 < x12 < 1.35);
likewise x22 reaches about -2 (below -0.5). The x12 and x22 constraints of the text cannot hold
together with the stated tracking for this plant as extracted; the run reports both numbers.
"""
import math
import os
import time

import numpy as np

from fo_control_ros.fractional import CaputoDerivative, FDESolver
from fo_control_ros.robust.barrier import blf_gain, blf_rate_gain
from fo_control_ros.robust.ppf import PerformanceFunction
from fo_control_ros.robust.rbf import RBFNetwork

from .base import Claim, PaperResult, figure_saver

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


def _inside(z, lo, hi):
    # the barrier is only defined inside (-lo, hi); a trial point of the implicit solve may leave
    # it: evaluate the gain at the nearest interior point (the accepted steps are checked)
    return min(max(z, -lo * (1 - 1e-6)), hi * (1 - 1e-6))


def reference(t):
    t = np.asarray(t, dtype=float)
    return np.stack((0.3 * np.sin(10 * t) * np.cos(5 * t) + 0.01,
                     0.5 * np.sin(8 * t) * np.cos(3 * t) + 0.05), axis=-1)


def plant_rhs(t, x, u):
    """D^0.6 of (x11, x12, x21, x22) (eqs 59-60, as reconstructed above)."""
    x11, x12, x21, x22 = x
    return np.array([
        0.8 * x12 + x11 ** 3 * math.cos(x11) / (1.0 + abs(x11)) - 0.01 * math.sin(2 * t),
        1.5 * u[0] - 0.02 * x12 * math.sin(x11 * x22) + 0.3 * math.sin(x11) * math.cos(x12)
        + 0.02 * math.cos(t),
        0.6 * x22 + 0.25 * math.cos(x21) * x22 + 0.05 * math.cos(0.1 * t),
        2.6 * u[1] + 0.5 * math.cos(x21 * x22) * math.sin(0.5 * x12 * x22 ** 3)
        - 0.01 * math.sin(0.6 * t)])


class ClosedLoop:
    """Fast part A = [x (4), xh (4), tf (2)] and slow part B = [th_11, th_12, th_21, th_22]."""

    def __init__(self, h, t_end, memory='soe', filter_s=FILTER_S):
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
        F[0:4] = plant_rhs(t, x, s['u'])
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


def simulate(t_end=10.0, h=1e-3, memory='soe', filter_s=FILTER_S):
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
    cl = ClosedLoop(h, t_end, memory, filter_s)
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
    engine = 0.0
    for i in range(n + 1):
        s = cl.signals(i * h, A, th)
        rec['x'][i], rec['xh'][i], rec['tf'][i] = A[0:4], A[4:8], A[8:10]
        rec['z1'][i], rec['z2'][i], rec['u'][i] = s['z1'], s['z2'], s['u']
        rec['thn'][i] = [np.linalg.norm(th[cl.th_sl[k, j]]) for k in (0, 1) for j in (0, 1)]
        if i == n:
            break
        drive = cl.law_drive(s)
        A = fast.step(th)
        th = slow.step(drive)
    t = h * np.arange(n + 1)
    return {'t': t, 'yd': cl.yd[:n + 1], 'P': cl.P[:n + 1], 'Dyd': cl.Dyd[:n + 1], **rec,
            'wall_s': time.perf_counter() - t0, 'memory': memory, 'h': h}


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
        a.set_ylim(-0.1, 0.1)
        a.legend(fontsize=7, loc='upper right', ncol=3)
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


def run(output_dir=None, t_end=10.0, h=1e-3):
    key = (t_end, h)
    if key not in _CACHE:
        _CACHE[key] = simulate(t_end, h)
    s = _CACHE[key]
    res = PaperResult(NAME, TITLE, _claims(s), series=s)
    if output_dir:
        os.makedirs(output_dir, exist_ok=True)
        res.figures = plot(s, output_dir)
    return res
