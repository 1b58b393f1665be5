"""Source 000, section 4: adaptive backstepping synchronisation of two variable-order fractional
Chua-Hartley systems, the response with an uncertain nonlinearity, disturbances and a dead zone.

Order  q(t) = 0.95 + 0.002 t / T on [0, T], 0.952 after (eq. 71).
Drive (70)     D^q x1 = x2 + 10/7 (x1 - x1^3),  D^q x2 = x3 + 10 x1 - x2,  D^q x3 = -100/7 x2
Response (72)  the same in y, plus H2 = 0.5 y1 y2 + sin(y3), d2 = 1 - 0.4 sin t (channel 2),
               H3 = 0.8 sin(y1 + y2)^2, d3 = 0.6 cos t and the dead zone u(a) (channel 3)
Dead zone (73) u = m (a - mu_r) for a >= mu_r, 0 in between, m (a + mu_l) for a <= -mu_l;
               m = 0.8, mu_r = mu_l = 14.
x(0) = (0.8, 2, 1), y(0) = (0.35, 1, 0); z = y - x.

Controller (the paper's parameters): Szász-Mirakyan basis phi = [e^-t, ..., t^4 e^-t] (N = 4,
robust.szasz); command filters (robust.command_filter, Lemma 4) w = 4, zeta = 0.32 on a1, a2;
compensation signals (76) with l = (2, 1.7, 3.7); adaptive laws (77)
D^q th_i = eta_i1 v_i phi - eta_i1 rho_i th_i with eta_21 = eta_31 = 3, rho_2 = rho_3 = 2;
VO disturbance observers (78, robust.dob) c2 = 2 on z2 and c3 = 3 on z3 (the latter lumping d3,
the approximation error and the bounded part of the dead zone); virtual and actual controls (79):
  a1 = -l1 s1 - (g1 - f1) - th1' phi - w1_hat
  a2 = -l2 s2 - s1 - (10 z1 - z2) - th2' phi - w2_hat + D^q x2c
  a  = (1/m) (100/7 z2 - th3' phi - sigma_hat + D^q x3c - l3 s3 - s2)
with s1 = z1, s2 = z2 - x2c, s3 = z3 - x3c, v_i = s_i - c_i (compensated errors).

Findings (measured, docs/papers/README_fractional.md). The claims use the printed w = 4; the
filters' gains w_1, w_2 are never assigned by the example and are set to w (stated in
`unstated`); w = 40 (W_FAST) is run as an alternative and drawn in the figures. With w = 4 the
loop does not synchronise (errors 1.5x the uncontrolled ones): the drive oscillates about its
equilibria with eigenvalues 0.253 +- 3.048j (`drive_eigenvalues`), and there the filter's error
gain |1 - G(j omega)| is 0.96, so x_c is no approximation of alpha. Lemma 4 states no numeric
condition on w that this violates (its proof asks w large enough, with unknown constants).
Independently of w, z3 cannot tend to 0: channel 2 has no input, so z1 = z2 = 0 forces
z3 = -(H2 + d2) (`unmatched_channel_2`), of order 1 along the runs.

Numerics: every VO fractional block (drive, response, filters, compensators, laws, observers) is
integrated by the project's engine with the variable order evaluated at the current time: the
implicit L1 Caputo scheme (fractional.vo_fde and the components' own CaputoDerivative) with exact
memory, h = 5 ms; test/test_papers_000.py cross-checks it against the short memory. The blocks
run as a sampled controller: at each sample the plants advance with the control held from the
previous sample, then observers, filters, compensators and laws take their new samples in the
causal order of the design.

Reconstructed (lost in extraction; docs/papers/README_fractional.md):
- Minus signs (dropped by the extraction, plus signs survive): read from the controller (79),
  which fixes g2 - f2 = 10 z1 - z2 and g3 - f3 = -100/7 z2, and from the standard forms of the
  command filter and the compensators. Initial states are read as printed (all positive).
- T in q(t) is not given: T = 10 s = the run length (figure axes are not in the text).
- H2 is read 0.5 y1 y2 + sin(y3) (the product reading of '0.5 y1 y2').
- Channel 1 has no uncertainty (H1 = d1 = 0) and the paper lists observers only for channels
  2 and 3: w1_hat = 0; eta_11 = 3, rho_1 = 2 (not printed) as for channels 2, 3.
- Figs 9-10 (comparison with the fuzzy adaptive controller of the paper's reference, whose design
  is not in the text): the comparison system of the paper (H = 0, f1 = f2 = g1 = g2 = 0,
  d1 = d2 = 0; d3 and the dead zone kept) is run with the proposed controller (Fig. 9) and with
  the same backstepping without the disturbance observers (Fig. 10, the class of the reference's
  controller: adaptive approximation only). Fig. 8 is the full example without observers.
"""
import math
import os
import time

import numpy as np

from fo_control_ros.fractional.vo_fde import VOFDESolver
from fo_control_ros.robust.command_filter import CommandFilter
from fo_control_ros.robust.dob import DisturbanceObserver
from fo_control_ros.robust.szasz import szasz_basis

from .base import Alternative, Claim, PaperResult, figure_saver

TITLE = ('Source 000 sec. 4: VO fractional Chua-Hartley synchronisation with Szász-Mirakyan '
         'approximation, VO command filter, VO disturbance observer and dead zone')
NAME = '000-sec4'

T_ORDER = 10.0
M_DZ, MU_R, MU_L = 0.8, 14.0, 14.0
N_SM = 4
W_CF, ZETA_CF = 4.0, 0.32
W_FAST = 40.0            # command-filter frequency of the variant that synchronises
L_GAIN = (2.0, 1.7, 3.7)
ETA = (3.0, 3.0, 3.0)
RHO = (2.0, 2.0, 2.0)
C_DOB = (2.0, 3.0)
X0 = (0.8, 2.0, 1.0)
Y0 = (0.35, 1.0, 0.0)


def order(t):
    return 0.95 + 0.002 * min(t, T_ORDER) / T_ORDER


def dead_zone(a, m=M_DZ, mu_r=MU_R, mu_l=MU_L):
    if a >= mu_r:
        return m * (a - mu_r)
    if a <= -mu_l:
        return m * (a + mu_l)
    return 0.0


def chua(x, full=True):
    """Known part (f_1, f_2, f_3) + the chain term x_{i+1}; full=False: the comparison system."""
    x1, x2, x3 = x
    if full:
        return np.array([x2 + 10.0 / 7.0 * (x1 - x1 ** 3), x3 + 10.0 * x1 - x2, -100.0 / 7.0 * x2])
    return np.array([x2, x3, -100.0 / 7.0 * x2])


def uncertainty(t, y, full=True):
    """H(Y) + d(t) of the response (channel 3 without the dead zone)."""
    if not full:
        return np.array([0.0, 0.0, 0.6 * math.cos(t)])
    y1, y2, y3 = y
    return np.array([0.0, 0.5 * y1 * y2 + math.sin(y3) + 1.0 - 0.4 * math.sin(t),
                     0.8 * math.sin(y1 + y2) ** 2 + 0.6 * math.cos(t)])


def simulate(t_end=20.0, h=5e-3, controlled=True, observer=True, full=True, method='exact',
             window=None, breakpoints=(MU_R, MU_L), w=W_CF):
    """One run; returns the time series. controlled=False: Fig. 1 (no control)."""
    if not (0.0 < h <= 0.02):
        raise ValueError(f'h must be in (0, 0.02] s, got {h!r}')
    if not (0.0 < t_end <= 200.0):
        raise ValueError(f't_end must be in (0, 200] s, got {t_end!r}')
    t0 = time.perf_counter()
    kw = dict(method=method, window=window)
    drive = VOFDESolver(lambda t, x, u: chua(x, full), order, h, X0, **kw)

    def resp_rate(t, y, u):
        r = chua(y, full) + uncertainty(t, y, full)
        r[2] += u[0]
        return r

    resp = VOFDESolver(resp_rate, order, h, Y0, **kw)
    cf1 = CommandFilter(w, ZETA_CF, h, order=order, **kw)
    cf2 = CommandFilter(w, ZETA_CF, h, order=order, **kw)
    L = np.array([[-L_GAIN[0], 1.0, 0.0], [-1.0, -L_GAIN[1], 1.0], [0.0, -1.0, -L_GAIN[2]]])
    comp = VOFDESolver((L, np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])), order, h,
                       np.zeros(3), **kw)
    n_b = N_SM + 1
    eta = np.repeat(ETA, n_b)
    rho = np.repeat(RHO, n_b)
    laws = VOFDESolver((np.diag(-eta * rho), np.diag(eta)), order, h, np.zeros(3 * n_b), **kw)
    dob = DisturbanceObserver(C_DOB, h, shape=2, order=order, **kw)

    n = int(round(t_end / h))
    keys = {'x': 3, 'y': 3, 'z': 3, 'a_in': 2, 'xc': 2, 'comp': 3, 'sm': 3, 'dhat': 2,
            'alpha': 1, 'u': 1, 'q': 1}
    rec = {k: np.zeros((n + 1, d)) for k, d in keys.items()}
    x, y = np.array(X0), np.array(Y0)
    th = np.zeros(3 * n_b)
    alpha = 0.0
    comp_state = np.zeros(3)
    for i in range(n + 1):
        t = i * h
        if i:
            x = drive.step()
            y = resp.step([dead_zone(alpha, M_DZ, *breakpoints)] if controlled else [0.0])
        z = y - x
        phi = szasz_basis(t, N_SM)
        sm = th.reshape(3, n_b) @ phi
        gf = chua(y, full) - chua(x, full) - np.array([z[1], z[2], 0.0])   # g_i - f_i
        rec['x'][i], rec['y'][i], rec['z'][i], rec['q'][i] = x, y, z, order(t)
        if not controlled:
            continue
        if observer:
            dh = dob.step(z[1:], [z[2] + gf[1] + sm[1], gf[2] + sm[2] + M_DZ * alpha])
        else:
            dh = np.zeros(2)
        s1 = z[0]
        a1 = -L_GAIN[0] * s1 - gf[0] - sm[0]
        x2c, dx2c = cf1.step(a1)
        s2 = z[1] - x2c
        a2 = -L_GAIN[1] * s2 - s1 - gf[1] - sm[1] - dh[0] + dx2c
        x3c, dx3c = cf2.step(a2)
        s3 = z[2] - x3c
        alpha = float((-gf[2] - sm[2] - dh[1] + dx3c - L_GAIN[2] * s3 - s2) / M_DZ)
        if i:
            comp_state = comp.step([x2c - a1, x3c - a2])
        v = np.array([s1, s2, s3]) - comp_state
        if i:
            th = laws.step(np.concatenate([v[j] * phi for j in range(3)]))
        rec['a_in'][i], rec['xc'][i] = (a1, a2), (x2c, x3c)
        rec['comp'][i], rec['sm'][i], rec['dhat'][i] = comp_state, sm, dh
        rec['alpha'][i], rec['u'][i] = alpha, dead_zone(alpha, M_DZ, *breakpoints)
    return {'t': h * np.arange(n + 1), **rec, 'wall_s': time.perf_counter() - t0, 'h': h,
            'method': method}


def filter_error_gain(w, omega, zeta=ZETA_CF, q=0.95):
    """|1 - G(j omega)| of the command filter (Lemma 4) at constant order q: G = w^2 /
    (s^2q + 2 zeta w s^q + w^2). The ratio |alpha - x_c| / |alpha| for a sinusoidal alpha."""
    s = (1j * omega) ** q
    return float(abs(1.0 - w * w / (s * s + 2.0 * zeta * w * s + w * w)))


def drive_eigenvalues():
    """Eigenvalues of the drive (70) linearised at its equilibria x = (+-1, 0, -+10) (integer
    order): a stable real one and the oscillating pair 0.253 +- 3.048j of the double scroll."""
    jac = np.array([[10.0 / 7.0 * (1.0 - 3.0), 1.0, 0.0], [10.0, -1.0, 1.0],
                    [0.0, -100.0 / 7.0, 0.0]])
    return np.linalg.eigvals(jac)


def drive_frequency():
    """The drive's oscillation frequency [rad/s]: the imaginary part of the complex pair."""
    return float(np.max(np.imag(drive_eigenvalues())))


def unmatched_channel_2(t, y):
    """H_2(y) + d_2(t) along a run: channel 2 has no control, so with z_1 = z_2 = 0
    (D^q z_2 = z_3 + 10 z_1 - z_2 + H_2 + d_2) the response needs z_3 = -(H_2 + d_2)."""
    return 0.5 * y[:, 0] * y[:, 1] + np.sin(y[:, 2]) + 1.0 - 0.4 * np.sin(t)


def _filter_lag(s, t_from):
    """rms(x_c - alpha) / rms(alpha) per command filter, t >= t_from (Lemma 4: small)."""
    sel = s['t'] >= t_from
    err = s['xc'][sel] - s['a_in'][sel]
    return np.sqrt(np.mean(err ** 2, axis=0)) / np.sqrt(np.mean(s['a_in'][sel] ** 2, axis=0))


def _rms(s, t_from):
    sel = s['t'] >= t_from
    return np.sqrt(np.mean(s['z'][sel] ** 2, axis=0))


def _statements(runs, suffix, t_from):
    """(what, bound, measured, met) of the paper's statements for the runs of one filter
    frequency (suffix '_paper' for the paper's w, '_fast' for W_FAST)."""
    main, un = runs['main' + suffix], runs['uncontrolled']
    out = []
    r_m, r_u = _rms(main, t_from), _rms(un, t_from)
    ratio = float(np.sum(r_m) / np.sum(r_u))
    out.append((f'sum rms z_j, t >= {t_from:g} s, controlled / uncontrolled',
                '< 1 (synchronised, Fig. 3)', ratio, ratio < 1))
    lag = _filter_lag(main, t_from)
    for j in range(2):
        out.append((f'command filter {j + 1} error rms(x_{j + 2}c - alpha_{j + 1}) / '
                    f'rms(alpha_{j + 1}), t >= {t_from:g} s',
                    '"|x_c - alpha| <= mu" small (Lemma 4): < 0.2 taken', float(lag[j]),
                    bool(lag[j] < 0.2)))
    tail = np.max(np.abs(main['z'][main['t'] >= t_from]), axis=0)
    for j in range(3):
        out.append((f'max |z_{j + 1}| for t >= {t_from:g} s (Fig. 3)',
                    '"tend to 0" (small neighbourhood: < 0.05 taken)', float(tail[j]),
                    bool(tail[j] < 0.05)))
    for j in range(3):
        ratio = float(r_m[j] / r_u[j])
        out.append((f'rms z_{j + 1}, t >= {t_from:g} s: controlled / uncontrolled (Figs 2 vs 1)',
                    '< 1 (synchronisation improved)', ratio, ratio < 1))
    sel = main['t'] >= t_from
    forced = float(np.sqrt(np.mean(unmatched_channel_2(main['t'][sel], main['y'][sel]) ** 2)))
    out.append((f'rms(H_2 + d_2), t >= {t_from:g} s: the -z_3 that z_1 = z_2 = 0 forces '
                '(channel 2 has no input: D^q z_2 = z_3 + 10 z_1 - z_2 + H_2 + d_2)',
                '"errors tend to 0" needs z_3 -> 0, i.e. this -> 0 (< 0.05 taken)', forced,
                forced < 0.05))
    a, b = np.sum(r_m), np.sum(_rms(runs['no_observer' + suffix], t_from))
    out.append((f'sum rms z_j, t >= {t_from:g} s: with VO DOB / without (Figs 2 vs 8)',
                '"better with the observer" (< 1)', float(a / b), bool(a < b)))
    a = np.sum(_rms(runs['cmp_proposed' + suffix], t_from))
    b = np.sum(_rms(runs['cmp_no_observer' + suffix], t_from))
    out.append((f'sum rms z_j, t >= {t_from:g} s, comparison system: proposed / without '
                'observer (Figs 9 vs 10)', '"better performance" (< 1)', float(a / b),
                bool(a < b)))
    umax = float(np.max(np.abs(main['alpha'])))
    out.append(('max |alpha(t)| (Fig. 7)', 'bounded', umax, bool(np.isfinite(umax))))
    return out


def _claims(runs):
    t_from = 0.5 * runs['uncontrolled']['t'][-1]
    return [Claim(f'paper parameters (w = {W_CF:g}): {what}', bound, m, bool(ok))
            for what, bound, m, ok in _statements(runs, '_paper', t_from)]


def _alternatives(runs):
    t_from = 0.5 * runs['uncontrolled']['t'][-1]
    choice = (f'command filters w = w_1 = w_2 = {W_FAST:g} (project; the paper prints w = '
              f'{W_CF:g})')
    return [Alternative(f'{what} ({bound})', choice, m, bool(ok))
            for what, bound, m, ok in _statements(runs, '_fast', t_from)]


UNSTATED = {
    'w_1, w_2': {'value': W_CF, 'why': (
        'the filters (74) carry gains w_1, w_2 that the example never assigns; both are set to '
        f'the printed w = {W_CF:g} (zeta = {ZETA_CF:g}); w = {W_FAST:g} is run as an alternative '
        'and used for the figures')},
    'T': {'value': T_ORDER, 'why': 'T of q(t) = 0.95 + 0.002 t / T is not given: the run length'},
    'run length': {'value': '10 s, statements over the second half', 'why': (
        'the figures\' time axis is not in the text')},
    'eta_11, rho_1': {'value': [ETA[0], RHO[0]], 'why': 'not printed: as for channels 2 and 3'},
    'channel-1 observer': {'value': 'none (H_1 = d_1 = 0)', 'why': (
        'only the observers of channels 2 and 3 are listed')},
    'comparison controller (Figs 9-10)': {'value': 'the same backstepping without observers',
                                          'why': "the reference's fuzzy controller is not in "
                                                 'the text'},
}


def plot(runs, output_dir):
    import matplotlib.pyplot as plt
    files = []
    save = figure_saver(output_dir, files)

    def states(s, name):
        fig, ax = plt.subplots(3, 1, figsize=(6, 5), sharex=True)
        for j in range(3):
            ax[j].plot(s['t'], s['x'][:, j], 'b', lw=1, label=f'$x_{j + 1}$ (drive)')
            ax[j].plot(s['t'], s['y'][:, j], 'r--', lw=1, label=f'$y_{j + 1}$ (response)')
            ax[j].legend(fontsize=7, loc='upper right', ncol=2)
        ax[2].set_xlabel('t [s]')
        save(fig, name)

    states(runs['uncontrolled'], 'p000_fig1_uncontrolled.png')
    states(runs['main'], 'p000_fig2_states.png')
    m = runs['main']
    fig, ax = plt.subplots(3, 1, figsize=(6, 5), sharex=True)
    pp = runs['paper']
    for j in range(3):
        ax[j].plot(pp['t'], pp['z'][:, j], color='0.6', lw=0.8, label=f'w = {W_CF:g} (paper)')
        ax[j].plot(m['t'], m['z'][:, j], 'b', lw=1, label=f'w = {W_FAST:g}')
        ax[j].set_ylabel(f'$z_{j + 1}$')
    ax[0].legend(fontsize=7, loc='upper right', ncol=2)
    ax[2].set_xlabel('t [s]')
    save(fig, 'p000_fig3_errors.png')
    fig, ax = plt.subplots(2, 2, figsize=(7, 4.6))
    for j in range(2):
        ax[0, j].plot(m['t'], m['a_in'][:, j], 'b', lw=1, label=fr'$\alpha_{j + 1}$ (input)')
        ax[0, j].plot(m['t'], m['xc'][:, j], 'r--', lw=1, label=f'$x_{{{j + 2},c}}$ (output)')
        ax[0, j].legend(fontsize=7)
    for j in range(3):
        ax[1, 0].plot(m['t'], m['comp'][:, j], lw=1, label=fr'$\varsigma_{j + 1}$')
    ax[1, 0].legend(fontsize=7)
    for j in (1, 2):
        ax[1, 1].plot(m['t'], m['sm'][:, j], lw=1, label=fr'$\hat\theta_{j + 1}^T\phi$')
    ax[1, 1].legend(fontsize=7)
    for a in ax[1]:
        a.set_xlabel('t [s]')
    save(fig, 'p000_fig4_5_6_filters_compensation_sm.png')
    fig, ax = plt.subplots(2, 1, figsize=(6, 3.8), sharex=True)
    ax[0].plot(m['t'], m['alpha'][:, 0], 'b', lw=1)
    ax[0].set_ylabel(r'$\alpha(t)$')
    ax[1].plot(m['t'], m['u'][:, 0], 'r', lw=1)
    ax[1].set_ylabel(r'$u(\alpha(t))$')
    ax[1].set_xlabel('t [s]')
    save(fig, 'p000_fig7_control.png')
    states(runs['no_observer'], 'p000_fig8_no_observer.png')
    fig, ax = plt.subplots(4, 2, figsize=(8, 6.4), sharex=True)
    pro, nob = runs['cmp_proposed'], runs['cmp_no_observer']
    for c, (s, title) in enumerate(((pro, 'Fig. 9: proposed (with VO DOB)'),
                                    (nob, 'Fig. 10: without observer'))):
        for j in range(3):
            ax[j, c].plot(s['t'], s['x'][:, j], 'b', lw=1)
            ax[j, c].plot(s['t'], s['y'][:, j], 'r--', lw=1)
            ax[j, c].set_ylabel(f'$x_{j + 1}, y_{j + 1}$')
        ax[0, c].set_title(title, fontsize=9)
    # the states of the two runs differ by less than a line width: their errors, overlaid
    half = pro['t'] >= 0.5 * pro['t'][-1]
    for c, j in ((0, 0), (1, 2)):
        ax[3, c].plot(pro['t'], pro['z'][:, j], 'b', lw=0.9, label='proposed')
        ax[3, c].plot(nob['t'], nob['z'][:, j], 'r:', lw=1.1, label='without observer')
        lim = 1.3 * max(np.abs(pro['z'][half, j]).max(), np.abs(nob['z'][half, j]).max())
        ax[3, c].set_ylim(-lim, lim)
        ax[3, c].set_ylabel(f'$z_{j + 1}$ (both runs)')
        ax[3, c].set_xlabel('t [s]')
        ax[3, c].legend(fontsize=6, loc='upper right')
    ratio = np.sum(_rms(pro, 0.5 * pro['t'][-1])) / np.sum(_rms(nob, 0.5 * nob['t'][-1]))
    ax[3, 0].set_title(f'errors overlaid, range of the second half (sum rms ratio {ratio:.2f})',
                       fontsize=8)
    save(fig, 'p000_fig9_10_comparison.png')
    return files


_CACHE = {}


def runs(t_end=10.0, h=5e-3):
    key = (t_end, h)
    if key not in _CACHE:
        r = {'uncontrolled': simulate(t_end, h, controlled=False)}
        for suffix, w in (('_paper', W_CF), ('_fast', W_FAST)):
            r['main' + suffix] = simulate(t_end, h, w=w)
            r['no_observer' + suffix] = simulate(t_end, h, observer=False, w=w)
            r['cmp_proposed' + suffix] = simulate(t_end, h, full=False, w=w)
            r['cmp_no_observer' + suffix] = simulate(t_end, h, observer=False, full=False, w=w)
        # the figures' names: 'paper' (w = W_CF) and 'main' etc. (w = W_FAST)
        r['paper'] = r['main_paper']
        for k in ('main', 'no_observer', 'cmp_proposed', 'cmp_no_observer'):
            r[k] = r[k + '_fast']
        _CACHE[key] = r
    return _CACHE[key]


def run(output_dir=None, t_end=10.0, h=5e-3):
    r = runs(t_end, h)
    res = PaperResult(NAME, TITLE, _claims(r), series=r, unstated=UNSTATED,
                      alternatives=_alternatives(r))
    if output_dir:
        os.makedirs(output_dir, exist_ok=True)
        res.figures = plot(r, output_dir)
    return res
