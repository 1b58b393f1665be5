"""ASC, adaptive synergetic control: THIS PROJECT'S FORMULATION (DESIGN.md section 4).

The thesis (ch. 3) derives an SAC-like adaptive law from a synergetic macro-variable of the
augmented error and reports four adaptive gains K_e, K_x, K_u, K_s, but its equations are missing
from the available text. This module implements the formulation fixed by DESIGN.md, per axis j:

    e_a   = y_m - (y + y_f)                    augmented error (y = angle, y_f = PFC output)
    psi   = e_a + Lambda * integral(e_a)       macro-variable (Lambda >= 0)
    s     = T psi_dot + psi                    synergetic residual; s = 0 is the manifold
                                               dynamics T psi_dot + psi = 0
    u     = K_e e_a + K_s psi + K_x x_m + K_u u_m
    r     = [e_a; psi; x_m; u_m]
    K_P   = S^T diag(S s r^T) Gamma_P
    K_I'  = S^T [diag(S s r^T) Gamma_I - diag(sigma S K_I)]

psi_dot = e_a_dot + Lambda e_a, with e_a_dot = y_m_dot - y_rate - y_f_dot from the model state
(exact), the measured angle rate and the PFC state derivative evaluated with the previous control
sample: no numerical differentiation of measurements. With T -> 0 and Lambda = 0, s = psi = e_a
and ASC reduces to DSAC (with K_e + K_s as the error gain).

The error integral uses the trapezoidal rule and is clipped to +-e_integral_limit (anti-windup).
Diagnostics add 'psi.<axis>', 's.<axis>' and the gains 'K_s.<axis>', 'K_Is.<axis>'.
"""
from fo_control_ros.control.adaptive import COMMON_PARAMS, DecentralisedAdaptive, ParamSpec, gain_specs, output_specs
from fo_control_ros.control.base import AXES

# DESIGN section 4 quick-check set (y = angle, PFC D = 0.02, s0 = 20 rad/s, T = 0.2 s, Lambda = 0.5).
QUICK_GP = {'e': 20.0, 's': 20.0, 'x': 20.0, 'u': 1e-3}
QUICK_GI = {'e': 200.0, 's': 200.0, 'x': 200.0, 'u': 1.0}


class ASC(DecentralisedAdaptive):
    NAME = 'asc'
    GROUPS = ('e', 's', 'x', 'u')          # r_j = (e_a, psi, y_m, y_m_dot, u_m)
    SIGNAL_KEYS = tuple(f'{k}.{a}' for a in AXES for k in ('e_a', 'y_f', 'e', 'psi', 's'))
    PARAMS = COMMON_PARAMS + output_specs(outputs=('angle',), default_output='angle', default_pfc='first_order') + (
        ParamSpec('T', [0.2, 0.2, 0.2], 'synergetic time constant T of the manifold T psi_dot + psi = 0 (s)', 0.0, 1e3),
        ParamSpec('Lambda', [0.5, 0.5, 0.5], 'integral weight Lambda of the macro-variable psi (1/s)', 0.0, 1e3),
        ParamSpec('e_integral_limit', [10.0, 10.0, 10.0], 'anti-windup clip of integral(e_a) (rad s)', 1e-9, 1e9),
    ) + gain_specs(GROUPS, QUICK_GP, QUICK_GI)

    def _configure(self, changed=None):
        super()._configure(changed)
        self._T = list(self.p['T'])
        self._lam = list(self.p['Lambda'])
        self._ilim = list(self.p['e_integral_limit'])

    def _reset(self):
        super()._reset()
        self._ie = [0.0, 0.0, 0.0]
        self._e_prev = [0.0, 0.0, 0.0]
        self._ie_pending = self._ie

    def _step(self, t, y, yr, xm, um):
        ym, yv, yf = self._errors(y, yr, xm)
        pfc, up = self._pfc, self._u_prev
        h2 = 0.0 if self._first else 0.5 * self.dt
        w, r, e_now, ie_new, vals = [], [], [], [], []
        for j, (ymj, yvj, yfj, iej, epj, lim, lam, T, pf) in enumerate(
                zip(ym, yv, yf, self._ie, self._e_prev, self._ilim, self._lam, self._T, pfc)):
            e = ymj - yvj - yfj
            ie = iej + h2 * (e + epj)
            ie = lim if ie > lim else (-lim if ie < -lim else ie)
            yfd = pf.ydot(up[j]) if pf is not None else 0.0
            e_dot = xm[3 + j] - yr[j] - yfd
            psi = e + lam * ie
            s = T * (e_dot + lam * e) + psi
            w.append(s)
            e_now.append(e)
            ie_new.append(ie)
            r += (e, psi, xm[j], xm[3 + j], um[j])
            vals += (e, yfj, xm[j] - y[j], psi, s)        # SIGNAL_KEYS of this axis
        u = self._adapt(w, r, vals)
        if u is None:
            return None
        self._pending_e = (ie_new, e_now)
        return u, vals

    def _after_output(self, v):
        super()._after_output(v)
        self._ie, self._e_prev = self._pending_e
        self._first = False

    def _reset_integrator(self):
        super()._reset_integrator()
        self._first = True
