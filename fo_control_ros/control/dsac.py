"""DSAC (thesis ch. 1, eqs 1.14-1.29 with the sigma terms 1.54-1.57) and FO-DSAC (ch. 2, eqs
2.32-2.44).

DSAC, per axis j (decentralised, S = col(I_m, ..., I_m); see control/adaptive.py):
    e_j = y_m,j - y_a,j                                   (eq. 1.13, or e_a with a PFC, eq. 2.31)
    r_j = (e_j, y_m,j, y_m_dot,j, u_m,j, 1)              (r = [e; x_m; u_m], eq. 1.26, plus a
                                                          constant entry: an adaptive torque
                                                          offset, off with the thesis weights)
    K_P = S^T diag(S e r^T) Gamma_P                       (eq. 1.27)
    K_I' = S^T [diag(S e r^T) Gamma_I - diag(sigma S K_I)] (eq. 1.57)
    u = (K_P + K_I) r                                     (eq. 1.26)
With output 'angle_plus_rate' (y = a + a_dot, C = [I I], eq. 1.67, the thesis case) the model
output is y_m + y_m_dot (the same C on the model state); with 'angle' it is y_m.

FO-DSAC: the same with the integral gains of Caputo order alpha in (0, 1] (eq. 2.44),
    C D^alpha K_I = S^T diag(S e_a r^T) Gamma_I - sigma K_I   =>   K_I = K_I(0) + I^alpha[ ... ]
except the torque offset K_Ib (not in eq. 2.44), integrated at order 1 by DSAC's trapezoidal rule
(offset_order 'integer', the default): the error a fractional integral leaves under a constant
disturbance decays only as t^-alpha, not to zero;
using the streaming Riemann-Liouville integral of fo_control_ros.fractional (RLIntegral, 'soe' by
default, 'exact' full memory for validation). The sigma term is not in eq. 2.44; it is the eq. 1.57
safeguard carried over (default 0, as in the thesis).
"""
import numpy as np

from fo_control_ros.control.adaptive import (COMMON_PARAMS, P_BOUND, DecentralisedAdaptive,
                                             ParamSpec, gain_specs, output_specs)

# Thesis section 1.6 (Gamma_Pe = Gamma_Px = I, Gamma_Pu = 1e-6 I, Gamma_Ie = Gamma_Ix = 100 I,
# Gamma_Iu = 1e-2 I; the extracted text of Gamma_Pu lost its exponent's sign, 1e-6 is the value
# docs/controllers.md gives).
THESIS_GP = {'e': 1.0, 'x': 1.0, 'u': 1e-6, 'b': 0.0}
THESIS_GI = {'e': 100.0, 'x': 100.0, 'u': 1e-2, 'b': 0.0}
# the thesis law's groups (SAC keeps them); DSAC adds 'b', the constant regressor entry
THESIS_GROUPS = ('e', 'x', 'u')


class DSAC(DecentralisedAdaptive):
    NAME = 'dsac'
    GROUPS = THESIS_GROUPS + ('b',)
    CLIP_P = True
    PARAMS = COMMON_PARAMS + output_specs() + gain_specs(GROUPS, THESIS_GP, THESIS_GI) + (P_BOUND,)

    def _step(self, t, y, yr, xm, um):
        ym, yv, yf = self._errors(y, yr, xm)
        e0, e1, e2 = ym[0] - yv[0] - yf[0], ym[1] - yv[1] - yf[1], ym[2] - yv[2] - yf[2]
        r = [e0, xm[0], xm[3], um[0], 1.0, e1, xm[1], xm[4], um[1], 1.0,
             e2, xm[2], xm[5], um[2], 1.0]
        # SIGNAL_KEYS
        vals = [e0, e1, e2, yf[0], yf[1], yf[2], xm[0] - y[0], xm[1] - y[1], xm[2] - y[2]]
        # the torque offset K_b integrates the angle error y_m - y alone (a plain integral action;
        # with the output y = a + a_dot it would also feed a_dot back through its gain)
        u = self._adapt((e0, e1, e2), r, vals, (vals[6], vals[7], vals[8]))
        return None if u is None else (u, vals)


class FODSAC(DSAC):
    NAME = 'fodsac'
    PARAMS = DSAC.PARAMS + (
        ParamSpec('alpha', 0.8, 'Caputo order of the integral adaptive gains (eq. 2.44); 1 = DSAC',
                  1e-3, 1.0, runtime=False),
        ParamSpec('fo_method', 'soe',
                  "history of I^alpha: 'soe' (sum of exponentials, O(1) per step) or "
                  "'exact' (full memory, O(n) per step, validation)", choices=('soe', 'exact'),
                  runtime=False),
        ParamSpec('fo_eps', 1e-10, 'SOE kernel tolerance', 1e-15, 1e-2, runtime=False),
        ParamSpec('fo_horizon', 3600.0,
                  'SOE horizon: flight length the kernel approximation covers (s)', 1.0, 1e7,
                  runtime=False),
        ParamSpec('offset_order', 'integer',
                  "order of the torque offset K_Ib's integral: 'integer' (order 1, the "
                  "trapezoidal rule of DSAC: a constant disturbance is cancelled with no "
                  "residual) or 'alpha' (I^alpha like the other gains: the error left decays "
                  "only as t^-alpha)", choices=('integer', 'alpha'), runtime=False),
    )

    def _reset_integrator(self):
        from fo_control_ros.fractional import RLIntegral
        p = self.p
        kw = {'method': p['fo_method']}
        if p['fo_method'] == 'soe':
            kw.update(eps=p['fo_eps'], horizon=p['fo_horizon'])
        self._rl = RLIntegral(p['alpha'], self.dt, shape=(3 * self._nc,), **kw)
        # the offset components integrated at order 1 (offset_order 'integer'): their flat
        # indices (axis-major layout of _configure: 'x' has two entries per axis), trapezoidal
        # accumulators and previous integrands, as DSAC's _integrate
        nc, at = self._nc, 0
        for g in self.GROUPS[:self.GROUPS.index('b')]:
            at += 2 if g == 'x' else 1
        self._int_idx = [at + j * nc for j in range(3)] if p['offset_order'] == 'integer' else []
        self._acc_b = [0.0] * len(self._int_idx)
        self._fb_prev = None

    def _integrate(self, f):
        # Pure, as the base contract asks: the operator's value at this sample, lead * f + history
        # (peek leaves the history alone); the sample joins the history in _commit_integrator,
        # once the output is accepted, so a rejected step leaves I^alpha unchanged.
        x = np.array(f)
        lead, hist = self._rl.peek()
        out = (lead * x + hist).tolist()
        idx = self._int_idx
        if idx:
            # K_Ib at order 1: I_k = I_{k-1} + h/2 (f_{k-1} + f_k), I_0 = 0 (DSAC's rule)
            fb = [f[i] for i in idx]
            if self._fb_prev is None:
                acc = [0.0] * len(idx)
            else:
                h2 = 0.5 * self.dt
                acc = [a + h2 * (q + v) for a, v, q in zip(self._acc_b, fb, self._fb_prev)]
            for i, a in zip(idx, acc):
                out[i] = a
            self._pending_b = (acc, fb)
        self._pending = x
        return out

    def _commit_integrator(self):
        # f is finite (checked by _adapt), so the operator's own input checks are skipped
        self._rl._step_finite(self._pending)
        if self._int_idx:
            self._acc_b, self._fb_prev = self._pending_b
