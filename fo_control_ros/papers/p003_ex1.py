"""Source 003 (Zhou, Wen, Zhang, IEEE TAC 51(3) 2006), example 1: adaptive output control through
an unknown dead zone, with the adaptive smooth dead-zone inverse
(`fo_control_ros.robust.deadzone_inverse`).

Plant (eq 56), a = b = 1, dead zone (eq 3) m_r = m_l = 1.05, b_r = 0.3, b_l = -0.5:

    x' = a (1 - e^-x)/(1 + e^-x) + b u = a psi(x) + b u,   u = DZ(v),   y = x,
    y_r = 8.5 sin(2.5 t).

Controller (Section IV with n = 1, where step 1 is also the last step n):

    z = y - y_r,  s = (|z| - delta_1) f_1(z) sg_1(z)     (f_1 = 1 outside the band |z| < delta_1)
    alpha = -c_1 (|z| - delta_1) sg_1 - a_hat psi(y) + y_r' - D_hat sg_1
    u_d = e_hat alpha,   v = DI(u_d) with the estimates theta_hat (eqs 12, 45)
    e_hat' = -sign(b) gamma_1 alpha s                            (eq 29)
    a_hat' = Gamma_a psi(y) s                                    (eq 43, this sign convention of a)
    D_hat' = gamma_d |s|                                         (eq 30)
    theta_hat' = Proj(-sign(b) Gamma_theta omega_hat(v) s)       (eq 28)

With V = (|z|-delta_1)^2 f_1 / 2 + |b| theta~^T Gamma^-1 theta~ / 2 + a~^2/(2 Gamma_a)
+ |b| e~^2/(2 gamma_1) + D~^2/(2 gamma_d) these laws give V' <= -c_1 (|z| - delta_1)^2 f_1 (eq 46),
so |z| -> delta_1 (eq 47): the tracking error enters the band |z| <= delta_1 = 0.02.

K-filters (eqs 15-19, n = 1, k = k_1): xi_0' = -k_1 xi_0 + k_1 y, Xi_1' = -k_1 Xi_1 + psi(y),
omega_hat_1' = -k_1 omega_hat_1 + omega_hat(v), and lambda' = -k_1 lambda + u (needs the
unavailable u, kept to check eq 15). The observer x_hat = xi_0 + a Xi_1 + b lambda satisfies eps' =
-k_1 eps exactly; the implementable one uses lambda = -theta^T omega_hat_1 + d_1 (eq 18) and the
estimates: x_hat = xi_0 + a_hat Xi_1 - theta_hat^T omega_hat_1 / e_hat. For n = 1 the control needs
no filtered signal (the paper's omega_hat_2, xi_02 exist only for n >= 2), so the filters are an
observer check.

Reconstructed (the extracted text lost symbols):
- theta_hat(0): the example lists "[1; 1; 0.2; 0.3]" next to a detached minus glyph ("0" in this
  extraction). Read in the order of eq 6, [m_r, m_r b_r, m_l, m_l b_l], it would be m_r = 1,
  b_r = 1, m_l = 0.2, b_l = -1.5: slopes 5x apart and break-points 3x too wide, for a dead zone
  with equal slopes. Example 2 settles the order the authors' vectors are written in: its
  "[1; 1; 0.4; -0.4]" for the symmetric dead zone m_r = m_l = 1, b_r = -b_l = 0.5 is symmetric
  only as [m_r, m_l, m_r b_r, m_l b_l] (slopes 1, 1; products 0.4, -0.4 against 0.5, -0.5); in
  eq 6 order it would be b_r = 1, m_l = 0.4, b_l = -1. So the run "paper theta_hat(0)" starts at
  m_r = m_l = 1, m_r b_r = 0.2, m_l b_l = -0.3, i.e. theta_hat(0) = [1, 0.2, 1, -0.3] in eq 6 order
  (true: [1.05, 0.315, 1.05, -0.525]); the minus is the one m_l b_l <= 0 needs (b_l <= 0, eq 3).
  The eq 6 order reading [1, 1, 0.2, -0.3] is run too and reported next to it
  (`INITIAL_EQ6_ORDER`).
- x(0) = 0.5, D_hat(0) = 0.4, e_hat(0) = 0.3, a_hat(0) = 1.5 as listed (a second detached minus may
  belong to x(0); x(0) = -0.5 changes the peak error after 20 s from 0.038 to 0.043). "gamma_2 =
  0.2" is taken as the D_hat gain gamma_d: for n = 1 the b_hat of step i >= 2 (the paper's gamma_2
  law, eq 33) does not exist and gamma_d is otherwise not given. k_1 = 2 (not given; it does not
  enter the control for n = 1).
- sg_1(z) = z/|z| for |z| >= delta_1, z/((delta_1^2 - z^2)^q + |z|) inside, q = round((n + 1)/2) =
  1 (from the text: "q = round{(n - i + 2)/2}", "2q + 1 >= n - i + 2"); e_0 = 1 is the smoothing
  width eps of eq 5.
- The comparison scheme is this controller with v = u_d (no inverse, theta_hat unused): the dead
  zone acts as a slope error (absorbed by e_hat) plus a bounded disturbance (absorbed by D_hat),
  which is the treatment of the paper's reference [9].
Figures 2-3 are not in the extracted text, so their level is read from the theorem: delta_1.

The D_hat gain is not printed for n = 1 ("gamma_2 = 0.2" is the b_hat gain of steps i >= 2): the
claims use 2, with which the window [20, 40] s meets the band from every start (paper
theta_hat(0): peak 0.0102); 0.2 is an alternative that misses it (0.0376: D_hat, 0.50, stays below
the lumped mismatch max |L| = 0.85 within 40 s). With the gain 2 the loop without the inverse is
better still (0.0053), so "performance is improved" is missed there (docs/papers/README.md).
"""
import math
import os

import numpy as np

from fo_control_ros.models.deadzone import DeadZone
from fo_control_ros.papers.base import Alternative, Claim, PaperResult
from fo_control_ros.robust.deadzone_inverse import AdaptiveDeadZoneInverse, parameters_of

TITLE = ('Zhou-Wen-Zhang 2006, example 1: adaptive backstepping with an adaptive smooth '
         'dead-zone inverse')
NAME = '003-ex1'

PLANT = dict(a=1.0, b=1.0, x0=0.5)
DEAD_ZONE = dict(m_r=1.05, m_l=1.05, b_r=0.3, b_l=-0.5)
DESIGN = dict(c1=4.0, gamma_a=0.1, gamma_1=0.3, gamma_d=2.0, gamma_theta=0.1, e0=1.0,
              delta1=0.02, k1=2.0, m0=0.1)
GAMMA_2 = 0.2        # the example's gamma_2 (b_hat gain of steps i >= 2), run as the D_hat gain
UNSTATED = {
    'gamma_d': {'value': DESIGN['gamma_d'], 'why': (
        'the D_hat gain (eq 30) is not printed; the printed gamma_2 = 0.2 is the gain of the '
        'b_hat law of steps i >= 2, which n = 1 does not have. Eq 47 is asymptotic (no time '
        "given); 2 is a gain with which the project's window t in [20, 40] s meets the band; "
        '0.2 is run as an alternative')},
    'k1': {'value': DESIGN['k1'], 'why': ('K-filter gain, not printed; it does not enter the '
                                          'control for n = 1 (observer check only)')},
    'm0': {'value': DESIGN['m0'], 'why': 'lower bound of the projected slopes, not printed'},
    'x0': {'value': PLANT['x0'], 'why': 'printed 0.5 beside a detached minus; -0.5 possible'},
    'theta_hat0_order': {'value': '[m_r, m_l, m_r b_r, m_l b_l]', 'why': (
        "the order of the printed [1; 1; 0.2; 0.3] is not stated; example 2's vector is "
        'symmetric for its symmetric dead zone only in this order; eq 6 order is run too')},
    'window': {'value': '[20, 40] s', 'why': 'eq 47 states |z| -> delta_1 without a time; met if '
                                             'max |z| <= 1.1 delta_1 there'},
}
# theta_hat(0) in eq 6 order [m_r, m_r b_r, m_l, m_l b_l];
# the paper lists [m_r, m_l, m_r b_r, m_l b_l]
INITIAL = dict(e_hat=0.3, a_hat=1.5, D_hat=0.4, theta_hat=(1.0, 0.2, 1.0, -0.3))
INITIAL_EQ6_ORDER = dict(theta_hat=(1.0, 1.0, 0.2, -0.3))   # the list read as if in eq 6 order
T_END, DT, T_TRANSIENT = 40.0, 2e-3, 20.0
TRUE_THETA = tuple(float(x) for x in parameters_of(DeadZone(**DEAD_ZONE))[0])


def psi(x):
    return math.tanh(0.5 * x)        # (1 - e^-x)/(1 + e^-x), without overflow


def sg(z, delta, q=1):
    az = abs(z)
    if az >= delta:
        return 1.0 if z > 0 else -1.0
    return z / ((delta * delta - z * z) ** q + az)


class Example:
    """The closed loop as one ODE; `compensate` False runs the comparison (v = u_d)."""
    # state: x, e_hat, a_hat, D_hat, theta_hat(4), xi0, Xi1, omega1(4), lambda
    N = 15

    def __init__(self, compensate=True, design=None, initial=None, plant=None, dead_zone=None):
        self.p = {**DESIGN, **(design or {})}
        self.ini = {**INITIAL, **(initial or {})}
        self.pl = {**PLANT, **(plant or {})}
        self.dz = DeadZone(**{**DEAD_ZONE, **(dead_zone or {})})
        self.compensate = compensate
        for k in ('c1', 'gamma_a', 'gamma_1', 'gamma_d', 'gamma_theta', 'e0', 'delta1', 'k1'):
            v = self.p[k]
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f'003-ex1 design.{k} must be a finite number > 0, got {v!r}')
        if self.pl['b'] == 0:
            raise ValueError('003-ex1 plant.b must be != 0 (its sign is known, Assumption 1)')
        m0 = self.p['m0']
        self.dzi = AdaptiveDeadZoneInverse(
            1, theta0=self.ini['theta_hat'], lower=[m0, 0.0, m0, -np.inf],
            upper=[np.inf, np.inf, np.inf, 0.0],
            gain=self.p['gamma_theta'], eps=self.p['e0'])

    def x0(self):
        s = np.zeros(self.N)
        s[0] = self.pl['x0']
        s[1], s[2], s[3] = self.ini['e_hat'], self.ini['a_hat'], self.ini['D_hat']
        s[4:8] = self.dzi.theta0[0]
        return s

    def signals(self, t, st):
        """Everything the loop computes at (t, state): returns a dict of floats / arrays."""
        p, sb = self.p, math.copysign(1.0, self.pl['b'])
        x, e_hat, a_hat, D_hat = st[0], st[1], st[2], st[3]
        th = st[4:8]
        yr, yr_d = 8.5 * math.sin(2.5 * t), 8.5 * 2.5 * math.cos(2.5 * t)
        z = x - yr
        d1 = p['delta1']
        f1 = 1.0 if abs(z) >= d1 else 0.0
        g = sg(z, d1)
        s = (abs(z) - d1) * f1 * g
        alpha = -p['c1'] * (abs(z) - d1) * g - a_hat * psi(x) + yr_d - D_hat * g
        ud = e_hat * alpha
        if self.compensate:
            v = float(self.dzi.inverse([ud], theta=th[None, :])[0])
        else:
            v = ud
        w = self.dzi.regressor([v])[0]
        u = float(self.dz(v))
        return dict(yr=yr, z=z, s=s, sb=sb, alpha=alpha, ud=ud, v=v, u=u, w=w)

    def rhs(self, t, st):
        p, a, b = self.p, self.pl['a'], self.pl['b']
        sig = self.signals(t, st)
        x, s, sb = st[0], sig['s'], sig['sb']
        k1 = p['k1']
        d = np.empty(self.N)
        d[0] = a * psi(x) + b * sig['u']
        d[1] = -sb * p['gamma_1'] * sig['alpha'] * s
        d[2] = p['gamma_a'] * psi(x) * s
        d[3] = p['gamma_d'] * abs(s)
        if self.compensate:
            d[4:8] = self.dzi.rate([sb * s], regressor=sig['w'][None, :],
                                   theta=st[4:8][None, :])[0]
        else:
            d[4:8] = 0.0
        d[8] = -k1 * st[8] + k1 * x
        d[9] = -k1 * st[9] + psi(x)
        d[10:14] = -k1 * st[10:14] + sig['w']
        d[14] = -k1 * st[14] + sig['u']
        return d

    def simulate(self, t_end=T_END, dt=DT):
        n = int(round(t_end / dt))
        st = self.x0()
        t = np.arange(n + 1) * dt
        X = np.empty((n + 1, self.N))
        X[0] = st
        lo, hi = self.dzi.lower[0], self.dzi.upper[0]
        for k in range(n):
            tk = t[k]
            k1 = self.rhs(tk, st)
            k2 = self.rhs(tk + dt / 2, st + dt / 2 * k1)
            k3 = self.rhs(tk + dt / 2, st + dt / 2 * k2)
            k4 = self.rhs(tk + dt, st + dt * k3)
            st = st + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            st[4:8] = np.clip(st[4:8], lo, hi)        # projection: stay in the box between stages
            X[k + 1] = st
        sig = [self.signals(tk, xk) for tk, xk in zip(t, X)]
        out = {'t': t, 'x': X[:, 0], 'e_hat': X[:, 1], 'a_hat': X[:, 2], 'D_hat': X[:, 3],
               'theta_hat': X[:, 4:8]}
        for key in ('yr', 'z', 'v', 'u', 'ud'):
            out[key] = np.array([s[key] for s in sig])
        a, b = self.pl['a'], self.pl['b']
        # eq 15, true a, b, u
        out['x_hat_exact'] = X[:, 8] + a * X[:, 9] + b * X[:, 14]
        out['x_hat'] = X[:, 8] + X[:, 2] * X[:, 9] - np.einsum('ij,ij->i', X[:, 4:8],
                                                               X[:, 10:14]) / X[:, 1]
        return out


def _figures(comp, plain, exact, eq6, output_dir, slow=None):
    import matplotlib
    matplotlib.use('Agg', force=False)
    import matplotlib.pyplot as plt
    paths = []
    t = comp['t']
    fig, ax = plt.subplots(figsize=(5.0, 3.2), dpi=100)
    ax.plot(t, plain['z'], 'r--', lw=1.0, label='without dead-zone compensation')
    ax.plot(t, eq6['z'], color='0.6', lw=0.8, label='adaptive inverse, theta_hat(0) in eq 6 order')
    ax.plot(t, comp['z'], 'b-', lw=1.2, label='adaptive inverse, paper theta_hat(0)')
    ax.plot(t, exact['z'], 'g-', lw=0.8, label='adaptive inverse, theta_hat(0) = theta')
    if slow is not None:
        ax.plot(t, slow['z'], 'm:', lw=0.8, label=f'paper theta_hat(0), D_hat gain {GAMMA_2:g}')
    ax.set_xlabel('time (s)'); ax.set_ylabel('y - y_r')
    ax.set_title(f'Fig. 2: tracking error (D_hat gain {DESIGN["gamma_d"]:g} unless noted)',
                 fontsize=9)
    ax.set_ylim(-0.4, 0.6); ax.grid(alpha=0.3); ax.legend(fontsize=7, loc='upper right')
    inset = ax.inset_axes([0.45, 0.12, 0.5, 0.3])
    m = t >= T_TRANSIENT
    inset.plot(t[m], plain['z'][m], 'r--', lw=0.8)
    inset.plot(t[m], eq6['z'][m], color='0.6', lw=0.6)
    inset.plot(t[m], comp['z'][m], 'b-', lw=0.8)
    inset.plot(t[m], exact['z'][m], 'g-', lw=0.6)
    if slow is not None:
        inset.plot(t[m], slow['z'][m], 'm:', lw=0.6)
    inset.axhline(DESIGN['delta1'], color='k', lw=0.5)
    inset.axhline(-DESIGN['delta1'], color='k', lw=0.5)
    inset.tick_params(labelsize=6)
    fig.tight_layout()
    paths.append(os.path.join(output_dir, 'p003_fig2_tracking_error.png'))
    fig.savefig(paths[-1]); plt.close(fig)

    fig, ax = plt.subplots(figsize=(5.0, 3.2), dpi=100)
    ax.plot(t, plain['v'], 'r--', lw=1.0, label='without dead-zone compensation')
    ax.plot(t, comp['v'], 'b-', lw=1.0, label='adaptive smooth inverse')
    ax.set_xlabel('time (s)'); ax.set_ylabel('v'); ax.set_title('Fig. 3: control signal v(t)')
    ax.grid(alpha=0.3); ax.legend(fontsize=8, loc='lower right')
    fig.tight_layout()
    paths.append(os.path.join(output_dir, 'p003_fig3_control.png'))
    fig.savefig(paths[-1]); plt.close(fig)

    fig, axs = plt.subplots(1, 2, figsize=(7.0, 2.8), dpi=100)
    th = comp['theta_hat']
    true = parameters_of(DeadZone(**DEAD_ZONE))[0]
    for j, (name, c) in enumerate(zip(('m_r', 'm_r b_r', 'm_l', 'm_l b_l'), 'bgrm')):
        axs[0].plot(t, th[:, j], c, lw=1.0, label=name)
        axs[0].axhline(true[j], color=c, ls=':', lw=0.8)
    axs[0].set_title('dead-zone estimates (dotted: true)', fontsize=9)
    axs[0].legend(fontsize=7, ncol=2)
    axs[0].set_xlabel('time (s)')
    axs[1].plot(t, comp['x'], 'k', lw=1.0, label='x')
    axs[1].plot(t, comp['x_hat'], 'c--', lw=1.0, label='x_hat (K-filters)')
    axs[1].set_title('state and observer', fontsize=9); axs[1].legend(fontsize=7)
    axs[1].set_xlabel('time (s)')
    fig.tight_layout()
    paths.append(os.path.join(output_dir, 'p003_estimates_observer.png'))
    fig.savefig(paths[-1]); plt.close(fig)
    return paths


def _tail(o, key='z'):
    m = o['t'] >= T_TRANSIENT
    return np.abs(o[key][m])


def _lumped(o):
    """max |L| and min D_hat after the transient, L = (a - a_hat) psi(x) + b u - alpha: what the
    robust term D_hat sg_1 has to cover once c_1 (|z| - delta_1) ~ 0 (z' = -c_1 (..) sg_1 - D_hat
    sg_1 + L)."""
    m = o['t'] >= T_TRANSIENT
    alpha = o['ud'][m] / o['e_hat'][m]
    L = (PLANT['a'] - o['a_hat'][m]) * np.tanh(0.5 * o['x'][m]) + PLANT['b'] * o['u'][m] - alpha
    return float(np.abs(L).max()), float(o['D_hat'][m].min())


def run(output_dir=None, t_end=None, dt=None) -> PaperResult:
    t_end, dt = t_end or T_END, dt or DT
    comp = Example(compensate=True).simulate(t_end, dt)
    eq6 = Example(compensate=True, initial=INITIAL_EQ6_ORDER).simulate(t_end, dt)
    exact = Example(compensate=True, initial={'theta_hat': TRUE_THETA}).simulate(t_end, dt)
    plain = Example(compensate=False).simulate(t_end, dt)
    slow = Example(compensate=True, design={'gamma_d': GAMMA_2}).simulate(t_end, dt)
    d1 = DESIGN['delta1']
    tails = {k: _tail(o) for k, o in (('c', comp), ('q', eq6), ('e', exact), ('p', plain),
                                      ('s', slow))}
    peak = {k: float(z.max()) for k, z in tails.items()}
    rms = {k: float(np.sqrt(np.mean(z ** 2))) for k, z in tails.items()}
    th = comp['theta_hat']
    m_min = float(min(th[:, 0].min(), th[:, 2].min(), eq6['theta_hat'][:, 0].min(),
                      eq6['theta_hat'][:, 2].min()))
    lumped, d_hat = _lumped(comp)
    lumped_s, d_hat_s = _lumped(slow)
    eps_obs = comp['x'] - comp['x_hat_exact']
    eps_dev = float(np.abs(eps_obs - eps_obs[0] * np.exp(-DESIGN['k1'] * comp['t'])).max())
    after = f't in [{T_TRANSIENT:g}, {t_end:g}] s'
    band = f'-> delta_1 = {d1:g} (eq 47); met if <= 1.1 delta_1'
    runs = (('c', 'paper theta_hat(0)'), ('q', 'paper theta_hat(0) read in eq 6 order'),
            ('e', 'theta_hat(0) = true theta'))
    claims = [Claim(f'max |y - y_r|, {after}, adaptive inverse, {label}', band, peak[k],
                    bool(peak[k] <= 1.1 * d1)) for k, label in runs]
    claims.append(Claim(f'max |y - y_r|, {after}, without compensation', 'reference',
                        peak['p'], True))
    better = '< 1 (Figs 2-3: "performance is improved")'
    for k, label in runs:
        for what, val in (('max', peak), ('RMS', rms)):
            claims.append(Claim(f'{what} |y - y_r| ratio, {after}: '
                                f'adaptive inverse ({label}) / without',
                                better, val[k] / val['p'], bool(val[k] < val['p'])))
    claims += [
        Claim(f'max |L|, {after}, paper theta_hat(0): '
              'lumped mismatch L = (a - a_hat) psi + b u - alpha',
              f'<= D_hat (= {d_hat:.3g}) suffices for the band (robust term D_hat sg_1)', lumped,
              bool(lumped <= d_hat)),
        Claim('min of m_r_hat, m_l_hat over the run',
              f'>= m_0 = {DESIGN["m0"]:g} (projection, eq 28)',
              m_min, bool(m_min >= DESIGN['m0'])),
        Claim('max |v| over the run', '< inf (Theorem 1: all signals bounded)',
              float(np.abs(comp['v']).max()), bool(np.all(np.isfinite(comp['v'])))),
        Claim("max |eps(t) - eps(0) e^(-k_1 t)| (observer eq 15, true a, b)",
              "~ 0 (eps' = A_0 eps)",
              eps_dev, bool(eps_dev < 1e-6)),
    ]
    choice = f'D_hat gain = gamma_2 = {GAMMA_2:g}'
    alternatives = [
        Alternative(f'max |y - y_r|, {after}, adaptive inverse, paper theta_hat(0) ({band})',
                    choice, peak['s'], bool(peak['s'] <= 1.1 * d1)),
        Alternative(f'max |L|, {after}, paper theta_hat(0) (<= D_hat = {d_hat_s:.3g} suffices '
                    'for the band)', choice, lumped_s, bool(lumped_s <= d_hat_s)),
    ]
    figures = _figures(comp, plain, exact, eq6, output_dir, slow) if output_dir else []
    return PaperResult(name=NAME, title=TITLE, claims=claims, figures=figures,
                       series={'compensated': comp, 'eq6_order_start': eq6, 'exact_start': exact,
                               'uncompensated': plain, 'gamma_2_d_hat_gain': slow},
                       unstated=UNSTATED, alternatives=alternatives)
