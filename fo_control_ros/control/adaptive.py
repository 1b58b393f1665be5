"""Shared machinery of the decentralised adaptive controllers (DSAC, FO-DSAC, ASC).

Decentralised law (thesis eqs 1.26-1.29 with the sigma terms of eq. 1.57; docs/controllers.md):
with S = col(I_m, ..., I_m) the products S^T diag(S e r^T) Gamma keep, for axis j, only the
entries of r that belong to axis j. With x_m channel-interleaved (y_m[0:3], y_m_dot[0:3]) axis j
sees r_j = (e_j, y_m_j, y_m_dot_j, u_m_j) (ASC adds psi_j), and per component c

    K_P[j,c] = Gamma_P[c] * w_j * r_j[c]
    K_I[j,c] = K_I0[j,c] + integral of ( Gamma_I[c] * w_j * r_j[c] - sigma[c] * K_I[j,c] )
    u_j      = sum_c (K_P[j,c] + K_I[j,c]) r_j[c]

where w_j is the adaptation signal: the (augmented) output error e_j for DSAC/FO-DSAC, the
synergetic residual s_j for ASC. The constant entry 1 of DSAC's r_j makes K_I for it an adaptive
torque offset, K_Ib' = Gamma_Ib w_j: integral action on w, the usual way a model-reference adaptive
law cancels a constant disturbance (off with the thesis weights, Gamma_b = 0; docs/robustness.md
section 3d).

Discrete integrator, shared by DSAC and FO-DSAC so that FO-DSAC at alpha = 1 is DSAC to round-off:
the integrand f_k is formed at sample k with the sigma term on the previous gain K_I,k-1 (explicit,
no implicit solve), and K_I,k = K_I0 + I_k[f] with the rule of
`fo_control_ros.fractional.RLIntegral` at order 1 (see `integrate_rule` below for which rule that
is); FO-DSAC replaces I_k by the streaming Riemann-Liouville integral I^alpha of the same
integrand.

Drift protection (all off in the code defaults, on in the shipped files, see docs/robustness.md):
leak_to 'initial' makes the sigma term -sigma (K_I - K_I(0)); emod_<g> adds the e-modification
-emod |w_j| (K_I - K_target); dead_band stops the Gamma_I term while |w_j| is inside the band
(dead_band_freeze: the leak too).

Gain bounds (projection): if |K_I[j,c]| has reached gain_bound[c] and the integrand pushes it
further out, the integrand is set to 0 for that sample, and K_I is clipped to the bound; any
such event sets 'proj.<axis>' = 1. DSAC / FO-DSAC (CLIP_P) also clip every K_P[j,c] to
+-gain_bound_p[j] (off at 1e9; K_P grows with the square of a large error, docs/robustness.md
section 3e).

Output choice (parameter `output`): 'angle_plus_rate' is y = a + a_dot (C = [I I], thesis eq.
1.67), and then the model output is y_m + y_m_dot (the same C applied to the model state), so e = 0
means a - y_m decays with unit time constant; 'angle' is y = a. A PFC (parameter `pfc`) adds y_f:
e_a = y_m - (y + y_f). The PFC is driven by the saturated torque the controller asked for; a PFC
with feed-through D_f (Theorem 2.2 design) uses the previous sample's torque in y_f (one-sample
delay, avoiding an algebraic loop through the adaptive gains).
"""
import math

from fo_control_ros.control.base import AXES, COMMON_PARAMS, Controller, ParamSpec
from fo_control_ros.models.pfc import build_pfc

# component name -> (length of its parameter lists, diagnostic name(s) per axis)
_SIZES = {'e': 3, 'x': 6, 'u': 3, 's': 3, 'b': 3}
# the ablation switch every adaptive law declares: adapt = false flies the same file with the gains
# frozen at K_I(0) (no K_P, no K_I update)
ADAPT = ParamSpec('adapt', True,
                  'adapt the gains (false: the gains stay at their initial values K_I(0), no '
                  'proportional part: the same law as a fixed linear controller, for ablation)',
                  runtime=False)
_LONG = {'e': 'output error e_a', 'x': 'model state x_m (interleaved y_m, y_m_dot)',
         'u': 'model input u_m',
         's': 'macro-variable psi',
         'b': 'constant regressor entry 1 (an adaptive torque offset: integral action on w)'}


def gain_specs(groups, gp, gi, sigma=None, k0=None, bound=None):
    """ParamSpecs gamma_p_<g>, gamma_i_<g>, sigma_<g>, emod_<g>, k_i0_<g>, gain_bound_<g> for
    groups (e, x, u, s), plus the shared drift-protection switches leak_to and dead_band."""
    sigma, k0, bound = sigma or {}, k0 or {}, bound or {}
    out = []
    for g in groups:
        n = _SIZES[g]
        out += [
            ParamSpec(f'gamma_p_{g}', [float(gp[g])] * n,
                      f'proportional adaptation weights Gamma_P for the {_LONG[g]}',
                      0.0, 1e9, unit='J'),
            ParamSpec(f'gamma_i_{g}', [float(gi[g])] * n,
                      f'integral adaptation weights Gamma_I for the {_LONG[g]}',
                      0.0, 1e9, unit='J'),
            ParamSpec(f'sigma_{g}', [float(sigma.get(g, 0.0))] * n,
                      f'sigma-modification leak of K_I for the {_LONG[g]} (1/s)', 0.0, 1e4),
            ParamSpec(f'emod_{g}', [0.0] * n,
                      f'e-modification leak of K_I for the {_LONG[g]}, times |w| (1/(rad s))',
                      0.0, 1e6),
            ParamSpec(f'k_i0_{g}', [float(k0.get(g, 0.0))] * n,
                      f'initial integral gain K_I(0) for the {_LONG[g]}', -1e6, 1e6,
                      runtime=False, unit='J'),
            ParamSpec(f'gain_bound_{g}', [float(bound.get(g, 1e3))] * n,
                      f'projection bound |K_I| <= bound for the {_LONG[g]}',
                      1e-9, 1e9, unit='J'),
        ]
    out += [
        ParamSpec('leak_to', 'zero',
                  "target of the sigma / e-modification leak: 'zero' (thesis eq. 1.57) or "
                  "'initial' (K_I is pulled back to K_I(0), the nominal stabilising gains)",
                  choices=('zero', 'initial')),
        ParamSpec('dead_band', [0.0, 0.0, 0.0],
                  'no adaptation of K_I while |w| (the adaptation signal) is below '
                  'this per axis (rad)', 0.0, 1e3),
        ParamSpec('dead_band_freeze', False,
                  'inside the dead band also stop the sigma / e-modification leak, '
                  'so K_I is held (the dead-zone modification of Ioannou and Sun, sec. 8.5.4)'),
        ADAPT,
    ]
    return tuple(out)


# The bound on the proportional gains of DSAC, FO-DSAC and SAC (ASC has its own gain_bound_p,
# which scales its adaptation signal instead).
P_BOUND = ParamSpec('gain_bound_p', [1e9, 1e9, 1e9],
                    'bound |K_P| <= this per axis on every proportional gain Gamma_P w r (each '
                    'clipped; 1e9: none, the thesis law)', 1e-9, 1e9, unit='J')


def output_specs(outputs=('angle_plus_rate', 'angle'), default_output='angle_plus_rate',
                 default_pfc='none',
                 D=0.02, s0=20.0):
    return (
        ParamSpec('output', default_output,
                  "controlled output: 'angle_plus_rate' y = a + a_dot (C = [I I], eq. 1.67) "
                  "or 'angle' y = a (use a PFC)", choices=tuple(outputs), runtime=False),
        ParamSpec('pfc', default_pfc,
                  "parallel feedforward compensator: 'none', 'first_order' D/(1+s/s0), "
                  "'inverse' (Theorem 2.2: inverse of a lead controller k(s+z)/(s+p), fractional "
                  "if pfc_alpha < 1)",
                  choices=('none', 'first_order', 'inverse'), runtime=False),
        ParamSpec('pfc_D', [D] * 3, 'first-order PFC gain D per axis (rad/(N m))', -1e3, 1e3,
                  unit='1/J'),
        ParamSpec('pfc_s0', [s0] * 3,
                  'first-order PFC corner frequency s0 per axis (rad/s)', 1e-6, 1e6),
        ParamSpec('pfc_k', [20.0] * 3,
                  'inverse PFC: gain k of the stabilising lead controller (N m/rad)', 1e-9, 1e9,
                  unit='J'),
        ParamSpec('pfc_zero', [2.0] * 3,
                  'inverse PFC: zero z of the lead controller (rad/s)', 1e-9, 1e6),
        ParamSpec('pfc_pole', [40.0] * 3,
                  'inverse PFC: pole p of the lead controller (rad/s)', 1e-9, 1e6),
        ParamSpec('pfc_alpha', 1.0,
                  'inverse PFC: fractional order of the controller/PFC (1 = integer)', 1e-3, 1.0),
        ParamSpec('pfc_oustaloup_wb', 0.01,
                  'inverse FO-PFC: Oustaloup band low edge (rad/s)', 1e-9, 1e9),
        ParamSpec('pfc_oustaloup_wh', 1000.0,
                  'inverse FO-PFC: Oustaloup band high edge (rad/s)', 1e-9, 1e9),
        ParamSpec('pfc_oustaloup_N', 5, 'inverse FO-PFC: Oustaloup order N (2N+1 poles)', 1, 20),
        ParamSpec('nominal_inertia', [0.029125, 0.029125, 0.055225],
                  'nominal axis inertias for the PFC minimum-phase check only (kg m^2)', 1e-12,
                  1e6, unit='J'),
        ParamSpec('nominal_actuator_lag', 0.025,
                  'nominal actuator time constant for the PFC check (s)', 0.0, 10.0,
                  unit='tau'),
    )


_PROJ = tuple('proj.' + a for a in AXES)


class DecentralisedAdaptive(Controller):
    """Base of DSAC / FO-DSAC / ASC. Subclasses set GROUPS (component groups in r order per axis)
    and SIGNAL_KEYS (names of the values their _step puts before the gains)."""
    GROUPS = ('e', 'x', 'u')
    CLIP_P = False              # True: the class has P_BOUND and _adapt clips K_P to it (SAC
                                # has P_BOUND too and clips in its own law)
    SIGNAL_KEYS = tuple(f'{k}.{a}' for k in ('e_a', 'y_f', 'e') for a in AXES)
    # the groups whose torque the PFC does not see (a PFC of DC gain D turns the torque that
    # cancels a constant disturbance d into a standing angle error D d: e_a = 0 at y = y_m - y_f)
    FF_GROUPS = ('b',)

    # ---- configuration -----------------------------------------------------------------------
    # Internal layout: flat lists of 3 * nc floats, axis-major (axis j owns entries j*nc ..
    # j*nc+nc-1), so the per-step law is a handful of list comprehensions over zip() (fast in
    # CPython).
    def _configure(self, changed=None):
        p = self.q                       # physical values (see Controller.physical)
        comps = []                       # flat: (group, index into the group's lists)
        for j in range(3):
            for g in self.GROUPS:
                if g == 'x':
                    comps += [('x', j), ('x', 3 + j)]
                else:
                    comps.append((g, j))
        self._nc = len(comps) // 3
        self._gp = [p['gamma_p_' + g][i] for g, i in comps]
        self._gi = [p['gamma_i_' + g][i] for g, i in comps]
        self._sig = [p['sigma_' + g][i] for g, i in comps]
        self._k0 = [p['k_i0_' + g][i] for g, i in comps]
        self._bnd = [p['gain_bound_' + g][i] for g, i in comps]
        # clipped K_P (DSAC, FO-DSAC; P_BOUND): per axis, on every component of that axis
        self._clip_p = self.CLIP_P and min(self.p['gain_bound_p']) < 1e9     # normalised value
        if self._clip_p:
            self._pb = [b for b in p['gain_bound_p'] for _ in range(len(comps) // 3)]
        # drift protection (control/adaptive.py docstring): leak target, e-modification, dead band
        self._em = [p['emod_' + g][i] for g, i in comps]
        self._db = list(p['dead_band'])
        self._freeze = 0.0 if p['dead_band_freeze'] else 1.0    # leak factor inside the band
        self._kt = list(self._k0) if p['leak_to'] == 'initial' else [0.0] * len(comps)
        self._robust = any(self._em) or any(self._db) or any(self._kt)
        self._adapt_on = bool(p['adapt'])
        # the feedforward components (FF_GROUPS: the torque offset K_b)
        # by their index in axis 0's components; those that can never move from zero are left out
        at, ff = 0, []
        for g in self.GROUPS:
            n = 2 if g == 'x' else 1
            live = any(p['gamma_i_' + g]) or any(p['gamma_p_' + g]) or any(p['k_i0_' + g])
            if g in self.FF_GROUPS and live:
                ff += range(at, at + n)
            at += n
        self._ff = tuple(ff) or None
        self._bmin = min(self._bnd)
        # "some K_I possibly at its bound": recompute on the next step
        self._near = None
        self._out_sum = p['output'] == 'angle_plus_rate'
        if changed is None or changed.startswith(('pfc', 'nominal', 'output')):
            old = getattr(self, '_pfc', None)
            new = [build_pfc(p['pfc'], j, p, self.dt, output=p['output']) for j in range(3)]
            if old is not None and new[0] is not None and old[0] is not None:
                for o, n_ in zip(old, new):          # keep the PFC state across a re-tune
                    if getattr(o, 'x', None) is not None and o.x.shape == n_.x.shape:
                        n_.x = o.x.copy()
                    if hasattr(o, 'xs'):
                        n_.xs = o.xs
            self._pfc = new
            self._has_pfc = new[0] is not None
        names = []
        for g in self.GROUPS:
            names += ['x', 'xd'] if g == 'x' else [g]
        self._gain_names = names
        self._names_total = tuple('K_' + n + '.' + a for a in AXES for n in names)
        self._names_int = tuple('K_I' + n + '.' + a for a in AXES for n in names)
        # the law's diagnostics: the subclass's signals, then what _adapt appends
        self._law_keys = self.SIGNAL_KEYS + self._names_total + self._names_int + _PROJ

    def _reset(self):
        self._kI = list(self._k0)
        self._near = None
        self._u_prev = [0.0, 0.0, 0.0]
        for pf in (self._pfc or ()):
            if pf is not None:
                pf.reset()
        self._reset_integrator()

    # ---- integrator (DSAC: order 1; FO-DSAC overrides) ---------------------------------------
    def _reset_integrator(self):
        self._f_prev = None
        self._acc = [0.0] * (3 * self._nc)

    def _integrate(self, f):
        """I_k[f] for the flat integrand list of sample k by the trapezoidal rule
        I_0 = 0, I_k = I_{k-1} + h/2 (f_{k-1} + f_k): exactly what RLIntegral (rule 'trapezoid',
        its default) gives at alpha = 1, so FO-DSAC with alpha = 1 reproduces DSAC.
        Pure: the new accumulator is committed in _commit_integrator once the output is
        accepted."""
        if self._f_prev is None:
            out = [0.0] * len(f)
        else:
            h2 = 0.5 * self.dt
            out = [a + h2 * (q + x) for a, x, q in zip(self._acc, f, self._f_prev)]
        self._pending = (out, f)
        return out

    def _commit_integrator(self):
        self._acc, self._f_prev = self._pending

    # ---- the adaptive law --------------------------------------------------------------------
    def _errors(self, y, yr, xm):
        """(y_m of the chosen output, y of the chosen output, y_f) per axis."""
        if self._out_sum:
            ym = [xm[0] + xm[3], xm[1] + xm[4], xm[2] + xm[5]]
            yv = [y[0] + yr[0], y[1] + yr[1], y[2] + yr[2]]
        else:
            ym = xm[0:3]
            yv = y
        if self._has_pfc:
            up, pfc = self._u_prev, self._pfc
            yf = [pfc[0].y(up[0]), pfc[1].y(up[1]), pfc[2].y(up[2])]
        else:
            yf = [0.0, 0.0, 0.0]
        return ym, yv, yf

    def _adapt(self, w, r, vals, wb=None):
        """The decentralised law for adaptation signals w (3,) and the flat regressor r (3 nc,).
        Returns u (3,) or None (non-finite law) and appends the total gains, the integral gains and
        the projection flags to vals; the new K_I is committed in _after_output. (Comprehensions,
        with the rare projection cases in separate loops: the fastest form in CPython.)"""
        nc = self._nc
        if not self._adapt_on:
            return self._frozen(r, vals)
        w0, w1, w2 = w
        kI, bnd, bmin = self._kI, self._bnd, self._bmin
        if nc == 4:                                              # w_j r_j[c]
            wr = [w0 * r[0], w0 * r[1], w0 * r[2], w0 * r[3], w1 * r[4], w1 * r[5],
                  w1 * r[6], w1 * r[7],
                  w2 * r[8], w2 * r[9], w2 * r[10], w2 * r[11]]
        elif nc == 5:
            wr = [w0 * r[0], w0 * r[1], w0 * r[2], w0 * r[3], w0 * r[4], w1 * r[5],
                  w1 * r[6], w1 * r[7],
                  w1 * r[8], w1 * r[9], w2 * r[10], w2 * r[11], w2 * r[12], w2 * r[13], w2 * r[14]]
        elif nc == 6:
            wr = [w0 * r[0], w0 * r[1], w0 * r[2], w0 * r[3], w0 * r[4], w0 * r[5],
                  w1 * r[6], w1 * r[7], w1 * r[8], w1 * r[9], w1 * r[10], w1 * r[11],
                  w2 * r[12], w2 * r[13], w2 * r[14], w2 * r[15], w2 * r[16], w2 * r[17]]
        else:
            wr = [a * x for a, x in zip([w0] * nc + [w1] * nc + [w2] * nc, r)]
        if wb is not None and self._ff is not None:
            # the feedforward gains adapt with wb instead of w (ASC: the angle error, see asc.py)
            for i in self._ff:
                for j in range(3):
                    wr[i + j * nc] = wb[j] * r[i + j * nc]
        if self._robust:
            f = self._robust_integrand(w, wr, kI)
        else:
            f = [g * a - sg * k for g, a, sg, k in zip(self._gi, wr, self._sig, kI)]
        proj = [0.0, 0.0, 0.0]
        near = self._near
        if near is None:
            near = max(kI) >= bmin or min(kI) <= -bmin
        if near:                                                 # some gain possibly at its bound
            for i, (k, b, v) in enumerate(zip(kI, bnd, f)):
                if (k >= b and v > 0.0) or (k <= -b and v < 0.0):
                    f[i] = 0.0                                   # projection: hold at the bound
                    proj[i // nc] = 1.0
        if not math.isfinite(sum(f)):
            return None                   # overflowing law: hold the last output, count a fault
        kn = [k0 + Ii for k0, Ii in zip(self._k0, self._integrate(f))]
        hi, lo = max(kn), min(kn)
        if hi > bmin or lo < -bmin:
            for i, (k, b) in enumerate(zip(kn, bnd)):
                if k > b or k < -b:
                    kn[i] = b if k > 0.0 else -b
                    proj[i // nc] = 1.0
        # the next step's "near" test on these gains (a clipped gain sits at its bound >= bmin)
        self._near_pending = hi >= bmin or lo <= -bmin
        if self._clip_p:                                         # bounded K_P (P_BOUND)
            k = [(b if x > b else (-b if x < -b else x)) + ki
                 for x, b, ki in zip([gp * a for gp, a in zip(self._gp, wr)], self._pb, kn)]
        else:
            k = [gp * a + ki for gp, a, ki in zip(self._gp, wr, kn)]         # K = K_P + K_I
        # u_j = sum_c K[j,c] r_j[c], added left to right from 0.0 (not sum(): Python >= 3.12
        # compensates)
        if nc == 4:
            u = [0.0 + k[0] * r[0] + k[1] * r[1] + k[2] * r[2] + k[3] * r[3],
                 0.0 + k[4] * r[4] + k[5] * r[5] + k[6] * r[6] + k[7] * r[7],
                 0.0 + k[8] * r[8] + k[9] * r[9] + k[10] * r[10] + k[11] * r[11]]
        elif nc == 5:
            u = [0.0 + k[0] * r[0] + k[1] * r[1] + k[2] * r[2] + k[3] * r[3] + k[4] * r[4],
                 0.0 + k[5] * r[5] + k[6] * r[6] + k[7] * r[7] + k[8] * r[8] + k[9] * r[9],
                 0.0 + k[10] * r[10] + k[11] * r[11] + k[12] * r[12] + k[13] * r[13]
                 + k[14] * r[14]]
        else:
            u = self._product(k, r)
        vals += k
        vals += kn
        vals += proj
        self._kI_pending = kn
        self._kr_pending = (k, r)
        return u

    def _product(self, k, r):
        """u_j = sum_c K[j,c] r_j[c] for any number of components per axis."""
        nc = self._nc
        u = [0.0, 0.0, 0.0]
        for i, (kt, x) in enumerate(zip(k, r)):
            u[i // nc] += kt * x
        return u

    def _frozen(self, r, vals):
        """adapt = false: u = K_I(0) r, the gains never move (the ablation of the adaptation)."""
        k = self._k0
        u = self._product(k, r)
        vals += k
        vals += k
        vals += [0.0, 0.0, 0.0]
        self._kI_pending = k
        self._kr_pending = (k, r)
        self._near_pending = None
        return u

    def _robust_integrand(self, w, wr, kI):
        """Integrand with drift protection, per component c of axis j:
            f = g_j Gamma_I w_j r_c - (sigma + emod |w_j|) (K_I - K_T)
        g_j = 0 inside the dead band |w_j| < dead_band_j (Peterson and Narendra 1982; Ioannou and
        Sun, Robust Adaptive Control, section 8.5.4), else 1; sigma-modification (thesis eqs
        1.54-1.57; Ioannou and Kokotovic 1983) and e-modification (Narendra and Annaswamy 1987)
        leak toward K_T = K_I(0) when leak_to is 'initial' (the nominal gains are the safe ones),
        else 0."""
        nc = self._nc
        aw, on, lk = [], [], []
        for j in range(3):
            a = abs(w[j])
            aw += [a] * nc
            inside = a < self._db[j]
            on += [0.0 if inside else 1.0] * nc
            lk += [self._freeze if inside else 1.0] * nc
        return [o * g * x - q * (sg + em * a) * (k - kt) for o, q, g, x, sg, em, a, k, kt
                in zip(on, lk, self._gi, wr, self._sig, self._em, aw, kI, self._kt)]

    def _after_output(self, v):
        self._kI = self._kI_pending
        self._near = self._near_pending
        if self._adapt_on:
            self._commit_integrator()
        if self._has_pfc:
            if self._ff is not None:
                # the PFC is driven by the torque without the feedforward part (FF_GROUPS)
                ff = self._body_frame_part()
                v = [v[j] - ff[j] for j in range(3)]
            pfc = self._pfc
            pfc[0].advance(v[0])
            pfc[1].advance(v[1])
            pfc[2].advance(v[2])
        self._u_prev = v

    def _body_frame_part(self):
        """The feedforward part of the last command (FF_GROUPS: the torque offset K_b, an
        estimate of a constant body-frame torque): stage body_torques sends it unmapped."""
        if self._ff is None:
            return None
        (k, r), nc = self._kr_pending, self._nc
        return [sum(k[i + j * nc] * r[i + j * nc] for i in self._ff) for j in range(3)]

    # ---- diagnostics helpers -----------------------------------------------------------------
    def gains(self):
        """Current integral gains K_I per axis as {component name: [roll, pitch, yaw]}."""
        nc = self._nc
        return {
            n: [self._kI[j * nc + c] for j in range(3)] for c, n in enumerate(self._gain_names)}


__all__ = ['ADAPT', 'DecentralisedAdaptive', 'P_BOUND', 'gain_specs', 'output_specs',
           'COMMON_PARAMS', 'ParamSpec']
