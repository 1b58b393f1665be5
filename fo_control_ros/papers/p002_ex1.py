"""Source 002 (Chiang, Chang, Int. J. Control Sci. Eng. 2019), example 1: observer-based robust
adaptive fuzzy regulation of an underactuated system with input time delay in the nonlinearity and
a dead-zone input, with `fo_control_ros.robust.fuzzy.FuzzyApproximator` and
`robust.observer.FuzzyStateObserver`.

Plant (eq 68, two second-order channels driven by the one input u through the dead zone,
E = [1, 1]):

    x_11' = x_12,  x_12' = f_1(x(t - tau)) + D(u) + delta_1(x, t)
    x_21' = x_22,  x_22' = f_2(x(t - tau)) + D(u) + delta_2(x, t),     y = [x_11, x_21]
    D: dead zone (eq 3) m_r = m_l = 0.7, E_a = E_b = 0.5 (break-points +-0.5), tau = 1 s.

Observer (eqs 13, 37-43): see the component. Controller: eq 50 makes x_hat^T P B E D(u) cancel
every other term of V' for V = x_hat^T P x_hat / 2, dividing by |x_hat^T P B E|^2. Implemented
literally (`Example(controller='eq50')`: division regularised, sgn -> sat) it diverges here and
is reported as an alternative run: |x| passes 10 at 6.7 s and 1e6 at 14.2 s, |u| up to 1.5e4.
The two channels share the one input, so only their common mode is controllable (x_11 - x_21
obeys its own unforced dynamics; with the example's equal initial states and equal f_i, delta_i
it stays 0; from distinct starts, X0_DISTINCT, it drifts). The claims use the project's own law,
which keeps eq 50's parts (the fuzzy estimate f_hat, the observer's robust term nu, the
estimate phi_hat of 1/m, the robust dead-zone term rho_hat sgn) on the common mode
q = mean(x_hat_i1), r = mean(x_hat_i2):

    w = -mean(f_hat + nu) - k_1 q - k_2 r,    s_c = [0 1] P_c [q, r]^T,
    u = phi_hat w - (rho_hat / m_min) sat(s_c / eps)
    phi_hat' = Proj_[0, 1/m_min](-eta s_c w),   rho_hat' = gamma_rho |s_c|      (eqs 53-54 form)

with P_c from A_c^T P_c + P_c A_c = -I, A_c = [[0, 1], [-k_1, -k_2]]: V_c = [q r] P_c [q r]^T / 2
+ m phi~^2 / (2 eta) + ... gives V_c' <= -|(q, r)|^2 / 2 + terms in y~ (-> 0 with the observer)
once rho_hat covers |d(u)| <= rho (eqs 4-7).

Reconstructed (the extracted text lost symbols):
- f_1, f_2: the text keeps "0.1 sin(x_i1(t - tau))" and "0.1 x_i1(t - tau) sin(x_i2(t - tau))" and
  loses the operators and a constant between them; used f_i = 0.1 sin(x_i1(t - tau))
  - 0.1 x_i1(t - tau) sin(x_i2(t - tau)) (bounded by 0.1 (1 + |x_i1|) on the fuzzy domain).
- delta_i = 0.1 x_i2(t)^2 sin(t) (text: "0.1x2( ) sint ( )t", "0.1x22( ) sint ( )").
- The controller, as above; sgn -> sat(./eps), eps = 0.05 (Remark 2). phi_hat starts at 0 as in
  the paper, projected to [0, 1/m_min].
- Not given: k_1 = 1, k_2 = 2 (common-mode poles -1, -1), g0 = 10 (state-variable filter, unit DC
  gain), Q = I, N_f = 50 (fuzzy parameter bound), eps_nu = 0.01, 20 s simulated (RK4, dt = 0.01 s,
  the paper's sampling time; tau = 100 steps exactly, delayed values interpolated at half steps).
- The observer is driven by D(u), as eqs 13-14 require (see the component's note).
Figs 3-6 (states and estimates) and 7-8 (estimation errors x~_11, x~_12) have no numbers in the
text: the claims are the theorems' (bounded signals, estimation errors and states to a
neighbourhood of 0).
"""
import math
import os

import numpy as np

from scipy.linalg import solve_continuous_lyapunov

from fo_control_ros.models.deadzone import DeadZone
from fo_control_ros.papers.base import Alternative, Claim, PaperResult
from fo_control_ros.robust.fuzzy import FuzzyApproximator
from fo_control_ros.robust.observer import FuzzyStateObserver

TITLE = ('Chiang-Chang 2019, example 1: observer-based robust adaptive fuzzy control, '
         'time delay and dead zone')
NAME = '002-ex1'

DEAD_ZONE = dict(m_r=0.7, m_l=0.7, b_r=0.5, b_l=-0.5)
PARAMS = dict(tau=1.0, m_min=0.5, m_max=1.0, gamma_f=0.7, gamma_h=4.0, gamma_w1=9.0,
              gamma_rho=0.01,
              eta=5.0, l=((1.0, 0.7), (1.0, 0.7)), g0=10.0, bound=50.0, eps=0.05, eps_nu=0.01,
              k1=1.0, k2=2.0)
X0 = (3.0, 1.0, 3.0, 1.0)
X_HAT0 = (2.8, 0.9, 2.8, 0.9)
# distinct channel starts (the project's choice): the paper's equal x(0) hide the mode x_11 - x_21
X0_DISTINCT = (3.0, 1.0, 2.0, 0.0)
X_HAT0_DISTINCT = (2.8, 0.9, 1.8, -0.1)
THETA0 = 0.18
T_END, DT = 20.0, 0.01
EPS_50 = 0.05
DIVERGED = 1e6       # |x| beyond which a run is stopped as diverged
CENTERS = (-2.0, -1.5, -0.5, 0.5, 1.5, 2.0)    # NB, NM, NS, PS, PM, PB over [-3, 3]
UNSTATED = {
    'controller': {'value': "the project's common-mode law", 'why': (
        'eq 50 as printed divides by |x_hat^T P B E|^2 and diverges here (alternatives); the '
        "project's law keeps its parts (f_hat, nu, phi_hat, rho_hat sat) on the channels' "
        'common mode, the only mode the one input controls')},
    'k1, k2': {'value': [PARAMS['k1'], PARAMS['k2']], 'why': "the project's law's common-mode "
                                                             'poles -1, -1'},
    'g0': {'value': PARAMS['g0'], 'why': 'state-variable filter constant, not printed'},
    'Q': {'value': 'I', 'why': 'Lyapunov weight of the observer, not printed'},
    'N_f': {'value': PARAMS['bound'], 'why': 'fuzzy parameter bound, not printed'},
    'eps_nu, eps': {'value': [PARAMS['eps_nu'], PARAMS['eps']], 'why': (
        'smoothing widths of the robust terms (sgn -> sat, Remark 2), not printed')},
    'f_1, f_2': {'value': '0.1 sin(x_i1(t - tau)) - 0.1 x_i1(t - tau) sin(x_i2(t - tau))',
                 'why': 'operators and a constant lost in the extraction'},
    'delta_i': {'value': '0.1 x_i2^2 sin t', 'why': 'read from "0.1x2( ) sint ( )t"'},
    'run length': {'value': T_END, 'why': "the figures' time axis is not in the text"},
    'eq 50 regularisation': {'value': EPS_50, 'why': (
        'the literal law divides by |x_hat^T P B E|^2: a / (a^2 + eps^2) instead of 1 / a')},
}


def f_true(xd):
    """f_i(x(t - tau)) (reconstructed, see the module docstring)."""
    out = np.empty(2)
    for i in range(2):
        x1, x2 = xd[2 * i], xd[2 * i + 1]
        out[i] = 0.1 * math.sin(x1) - 0.1 * x1 * math.sin(x2)
    return out


def delta_true(x, t):
    return np.array([0.1 * x[1] ** 2 * math.sin(t), 0.1 * x[3] ** 2 * math.sin(t)])


def sat(x):
    return max(-1.0, min(1.0, x))


class Example:
    """controller 'common' (the reconstruction used) or 'eq50' (eq 50 as printed, regularised)."""

    def __init__(self, params=None, controller='common', x0=X0, x_hat0=X_HAT0):
        if controller not in ('common', 'eq50'):
            raise ValueError(f"002-ex1 controller must be 'common' or 'eq50', got {controller!r}")
        self.controller = controller
        self.x0, self.x_hat0 = np.asarray(x0, dtype=float), np.asarray(x_hat0, dtype=float)
        if self.x0.shape != (4,) or self.x_hat0.shape != (4,) or not (
                np.all(np.isfinite(self.x0)) and np.all(np.isfinite(self.x_hat0))):
            raise ValueError(f'002-ex1 x0 and x_hat0 must be 4 finite numbers, got {x0!r}, '
                             f'{x_hat0!r}')
        self.p = {**PARAMS, **(params or {})}
        for k in ('tau', 'm_min', 'm_max', 'eta', 'eps', 'k1', 'k2'):
            v = self.p[k]
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f'002-ex1 {k} must be a finite number > 0, got {v!r}')
        if not self.p['m_min'] <= self.p['m_max']:
            raise ValueError(f'002-ex1 m_min must be <= m_max, got {self.p["m_min"]} > '
                             f'{self.p["m_max"]}')
        if abs(self.p['tau'] / DT - round(self.p['tau'] / DT)) > 1e-9:
            raise ValueError(f'002-ex1 tau must be a multiple of dt = {DT}, got {self.p["tau"]}')
        self.dz = DeadZone(**DEAD_ZONE)
        fuzzy = FuzzyApproximator([CENTERS] * 4, widths=1.0, n_out=2, theta0=THETA0,
                                  bound=self.p['bound'], shoulders=5.0)
        self.obs = FuzzyStateObserver(2, fuzzy, self.p['l'], gamma_f=self.p['gamma_f'],
                                      gamma_w1=self.p['gamma_w1'], gamma_h=self.p['gamma_h'],
                                      g0=self.p['g0'], eps_nu=self.p['eps_nu'], x_hat0=self.x_hat0)
        self.E = np.ones(2)
        Ac = np.array([[0.0, 1.0], [-self.p['k1'], -self.p['k2']]])
        self.Pc = solve_continuous_lyapunov(Ac.T, -np.eye(2))
        self.no = self.obs.size

    def control_eq50(self, s_obs, phi, rho, y, xhd):
        """Eq 50 as printed: a D(u) cancels N in V' for V = x_hat^T P x_hat / 2, a = x_hat^T P B E,
        the division by a^2 regularised by EPS_50^2; returns u and (w, s) such that phi' = -eta s w
        is the gradient law of phi_hat, rho' = gamma_rho |s|."""
        p, P = self.p, self.obs.P
        x_hat = s_obs[:4]
        pv = self.obs.B.T @ P @ x_hat
        a = float(pv @ self.E)
        nu = self.obs.robust_term(s_obs, y)
        f_hat = self.obs.f_hat(s_obs, xhd)
        N = float(pv @ f_hat + pv @ nu + x_hat @ P @ self.obs.L @ y) + 0.5 * float(pv @ pv)
        g = a * N / (a * a + EPS_50 ** 2)
        u = -rho / p['m_min'] * sat(a / p['eps']) - phi * g
        return u, -g, a

    def control(self, s_obs, phi, rho, y, xhd):
        """u (reconstructed eq 50, common mode; see the module docstring), w and s_c."""
        if self.controller == 'eq50':
            return self.control_eq50(s_obs, phi, rho, y, xhd)
        p = self.p
        x_hat = s_obs[:4]
        nu = self.obs.robust_term(s_obs, y)
        f_hat = self.obs.f_hat(s_obs, xhd)
        q, r = float(np.mean(x_hat[0::2])), float(np.mean(x_hat[1::2]))
        w = -float(np.mean(f_hat + nu)) - p['k1'] * q - p['k2'] * r
        s_c = float(self.Pc[1] @ (q, r))
        u = phi * w - rho / p['m_min'] * sat(s_c / p['eps'])
        return u, w, s_c

    def rhs(self, t, st, xd, xhd):
        p = self.p
        x, s_obs, phi, rho = st[:4], st[4:4 + self.no], st[-2], st[-1]
        y = x[[0, 2]]
        u, w, s_c = self.control(s_obs, phi, rho, y, xhd)
        D = float(self.dz(u))
        dx = self.obs.A @ x + self.obs.B @ (f_true(xd) + self.E * D + delta_true(x, t))
        ds = self.obs.derivative(s_obs, y, self.E * D, xhd)
        dphi = -p['eta'] * s_c * w
        if (phi <= 0 and dphi < 0) or (phi >= 1 / p['m_min'] and dphi > 0):
            dphi = 0.0
        drho = p['gamma_rho'] * abs(s_c)
        return np.concatenate([dx, ds, [dphi, drho]]), u, D, s_c

    def simulate(self, t_end=None, dt=DT):
        t_end = t_end or T_END
        n = int(round(t_end / dt))
        lag = int(round(self.p['tau'] / dt))
        st = np.concatenate([self.x0, self.obs.initial_state(), [0.0, 0.0]])
        t = np.arange(n + 1) * dt
        X = np.empty((n + 1, st.size))
        X[0] = st
        U, Dz, S = np.zeros(n + 1), np.zeros(n + 1), np.zeros(n + 1)

        # x(t_k + frac dt - tau), x_hat likewise; constant before t = 0
        def delayed(k, frac):
            j = k - lag
            if j < 0:
                a = X[0]
                return a[:4], a[4:8]
            a = X[j] if frac == 0 or j + 1 > k else (1 - frac) * X[j] + frac * X[j + 1]
            return a[:4], a[4:8]

        diverged = None
        for k in range(n):
            tk = t[k]
            if not np.all(np.isfinite(st)) or np.abs(st[:4]).max() > DIVERGED:
                # the loop has left every bounded set: stop, the rest is NaN
                diverged = float(tk)
                X[k:] = np.nan
                U[k:], Dz[k:], S[k:] = np.nan, np.nan, np.nan
                break
            xd, xhd = delayed(k, 0.0)
            k1, U[k], Dz[k], S[k] = self.rhs(tk, st, xd, xhd)
            xd, xhd = delayed(k, 0.5)
            k2 = self.rhs(tk + dt / 2, st + dt / 2 * k1, xd, xhd)[0]
            k3 = self.rhs(tk + dt / 2, st + dt / 2 * k2, xd, xhd)[0]
            xd, xhd = delayed(k, 1.0)
            k4 = self.rhs(tk + dt, st + dt * k3, xd, xhd)[0]
            st = st + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            self.obs.project(st[4:4 + self.no])
            st[-2] = min(max(st[-2], 0.0), 1 / self.p['m_min'])
            X[k + 1] = st
        if diverged is None:
            xd, xhd = delayed(n, 0.0)
            U[n], Dz[n], S[n] = self.rhs(t[n], st, xd, xhd)[1:]
        M = self.obs.fuzzy.n_rules
        return {'t': t, 'x': X[:, :4], 'x_hat': X[:, 4:8], 'u': U, 'D': Dz, 's': S,
                'phi_hat': X[:, -2],
                'rho_hat': X[:, -1], 'w1_hat': X[:, -4], 'h_hat': X[:, -3], 'diverged': diverged,
                'theta_norm': np.linalg.norm(X[:, 4 + 6:4 + 6 + 2 * M], axis=1)}


def _figures(o, output_dir):
    import matplotlib
    matplotlib.use('Agg', force=False)
    import matplotlib.pyplot as plt
    t, x, xh = o['t'], o['x'], o['x_hat']
    labels = ('x_11', 'x_12', 'x_21', 'x_22')
    paths = []
    fig, axs = plt.subplots(2, 2, figsize=(7.0, 4.6), dpi=90)
    for j, ax in enumerate(axs.ravel()):
        ax.plot(t, x[:, j], 'b-', lw=1.2, label=labels[j])
        ax.plot(t, xh[:, j], 'r--', lw=1.0, label='estimate')
        ax.set_title(f'Fig. {3 + j}: {labels[j]} and its estimate', fontsize=9)
        ax.set_xlabel('time (s)', fontsize=8); ax.grid(alpha=0.3); ax.legend(fontsize=7)
        ax.tick_params(labelsize=7)
    fig.tight_layout()
    paths.append(os.path.join(output_dir, 'p002_fig3-6_states_estimates.png'))
    fig.savefig(paths[-1]); plt.close(fig)
    fig, axs = plt.subplots(1, 3, figsize=(8.0, 2.6), dpi=90)
    for j, ax in enumerate(axs[:2]):
        ax.plot(t, x[:, j] - xh[:, j], 'k-', lw=1.0)
        ax.set_title(f'Fig. {7 + j}: estimation error of {labels[j]}', fontsize=9)
        ax.set_xlabel('time (s)', fontsize=8); ax.grid(alpha=0.3); ax.tick_params(labelsize=7)
    axs[2].plot(t, o['u'], 'b-', lw=0.8, label='u')
    axs[2].plot(t, o['D'], 'r--', lw=0.8, label='D(u)')
    axs[2].set_title('control u and dead-zone output D(u)', fontsize=9)
    axs[2].set_xlabel('time (s)', fontsize=8); axs[2].grid(alpha=0.3); axs[2].legend(fontsize=7)
    axs[2].tick_params(labelsize=7)
    fig.tight_layout()
    paths.append(os.path.join(output_dir, 'p002_fig7-8_estimation_errors.png'))
    fig.savefig(paths[-1]); plt.close(fig)
    return paths


def _first_time(o, bound):
    """First time max |x| reaches bound (or the run diverged), nan if never."""
    x = np.abs(o['x']).max(axis=1)
    hit = np.where(~(x < bound))[0]
    return float(o['t'][hit[0]]) if len(hit) else float('nan')


def _alternatives(t_end):
    eq50 = 'eq 50 as printed (1/a regularised a/(a^2 + 0.05^2), a = x_hat^T P B E), paper x(0)'
    alts = []
    o = Example(controller='eq50').simulate(t_end)
    for bound in (10.0, DIVERGED):
        tb = _first_time(o, bound)
        alts.append(Alternative(f'first time max |x| >= {bound:g} (Theorem 2: bounded)', eq50, tb,
                                bool(not math.isfinite(tb))))
    fin = np.isfinite(o['u'])
    alts.append(Alternative('max |u| before the divergence (Theorem 2: bounded)', eq50,
                            float(np.abs(o['u'][fin]).max()), False))
    distinct = (f"the project's common-mode law, distinct channel starts x(0) = {X0_DISTINCT}")
    o = Example(x0=X0_DISTINCT, x_hat0=X_HAT0_DISTINCT).simulate(t_end)
    t, x = o['t'], o['x']
    tail = t >= t[-1] - 5.0
    alts.append(Alternative('max |x| over the last 5 s / |x(0)| (3) (regulation, Figs 3-6)',
                            distinct, float(np.abs(x[tail]).max()) / 3.0,
                            bool(np.abs(x[tail]).max() < 3.0)))
    alts.append(Alternative('|x_11 - x_21| at the end (the mode the one input cannot move)',
                            distinct, float(abs(x[-1, 0] - x[-1, 2])),
                            bool(abs(x[-1, 0] - x[-1, 2]) < 3.0)))
    err = np.abs(x - o['x_hat'])
    alts.append(Alternative('max |x - x_hat| over the last 5 s / at t = 0 (Theorem 1)', distinct,
                            float(err[tail].max() / err[0].max()),
                            bool(err[tail].max() < err[0].max())))
    o = Example(controller='eq50', x0=X0_DISTINCT, x_hat0=X_HAT0_DISTINCT).simulate(t_end)
    tb = _first_time(o, DIVERGED)
    alts.append(Alternative(f'first time max |x| >= {DIVERGED:g} (Theorem 2: bounded)',
                            eq50.replace('paper x(0)', f'x(0) = {X0_DISTINCT}'), tb,
                            bool(not math.isfinite(tb))))
    return alts


def run(output_dir=None, t_end=None) -> PaperResult:
    o = Example().simulate(t_end)
    t, x, xh = o['t'], o['x'], o['x_hat']
    err = np.abs(x - xh)
    tail = t >= t[-1] - 5.0
    e0 = float(err[0].max())
    claims = [
        Claim('max |x| over the run', '< inf (Theorem 2: all signals bounded)',
              float(np.abs(x).max()),
              bool(np.all(np.isfinite(x)) and np.abs(x).max() < 1e3)),
        Claim('max |u| over the run', '< inf (Theorem 2)', float(np.abs(o['u']).max()),
              bool(np.all(np.isfinite(o['u'])))),
        Claim(f'max |x - x_hat| over the last 5 s / at t = 0 ({e0:g})',
              '< 1 (Theorem 1: estimation errors to a neighbourhood of 0; Figs 7-8)',
              float(err[tail].max()) / e0, bool(err[tail].max() < e0)),
        Claim('max |x| over the last 5 s / |x(0)| (3)', '< 1 (regulation, Figs 3-6)',
              float(np.abs(x[tail]).max()) / 3.0, bool(np.abs(x[tail]).max() < 3.0)),
        Claim('max ||Theta_f|| over the run', f'<= N_f = {PARAMS["bound"]:g} (projection, eq 41)',
              float(o['theta_norm'].max()), bool(o['theta_norm'].max() <= PARAMS['bound'] + 1e-9)),
    ]
    figures = _figures(o, output_dir) if output_dir else []
    return PaperResult(name=NAME, title=TITLE, claims=claims, figures=figures, series=o,
                       unstated=UNSTATED, alternatives=_alternatives(t_end or T_END))
