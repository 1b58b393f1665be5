"""ASC, adaptive synergetic control: THIS PROJECT'S FORMULATION (docs/controllers.md).

The thesis (ch. 3) derives an SAC-like adaptive law from a synergetic macro-variable of the
augmented error and reports four adaptive gains K_e, K_x, K_u, K_s, but its equations are missing
from the available text. This module implements the formulation of docs/controllers.md, per axis j:

    e_a   = y_m - (y + y_f)                    augmented error (y = angle, y_f = PFC output)
    psi   = e_a + Lambda * integral(e_a)       macro-variable (Lambda >= 0)
    s     = T psi_dot + psi                    synergetic residual; s = 0 is the manifold
                                               dynamics T psi_dot + psi = 0
    u     = K_e e_a + K_s psi + K_x x_m + K_u u_m + K_b
    r     = [e_a; psi; x_m; u_m; 1]
    K_P   = S^T diag(S s r^T) Gamma_P
    K_I'  = S^T [diag(S s r^T) Gamma_I - diag(sigma S K_I)]

psi_dot = e_a_dot + Lambda e_a, with e_a_dot = y_m_dot - y_rate - y_f_dot from the model state
(exact), the measured angle rate and the PFC state derivative evaluated with the previous control
sample: no numerical differentiation of measurements. With T -> 0 and Lambda = 0, s = psi = e_a
and ASC reduces to DSAC (with K_e + K_s as the error gain).

The error integral uses the trapezoidal rule and is clipped to +-e_integral_limit (anti-windup);
it is held while the axis torque is at its limit in the direction of e_a (conditional
integration: a fresh controller far from its reference, e.g. after a restart, otherwise winds it
up at the limit and ends in a limit cycle, docs/safety.md).
Diagnostics add 'psi.<axis>', 's.<axis>' and the gains 'K_s.<axis>', 'K_Is.<axis>'.

K_b, the constant entry of r, is an adaptive torque offset: it integrates the angle error
y_m - y (not s) and the PFC is driven by the torque without it (control/adaptive.py,
FF_GROUPS), so a constant disturbance leaves no standing angle error D d through the PFC.

pfc_reference: e_a -> 0 leaves the angle error at y_f, the PFC output of the applied torque. The
option offsets y_f (and y_f_dot) by y_f*, the same PFC driven by u*, the nominal rigid body's
torque on the model trajectory (_ideal_torque); 'y_f' in the diagnostics is then y_f - y_f*.
"""
from fo_control_ros.control.adaptive import (COMMON_PARAMS, DecentralisedAdaptive, ParamSpec,
                                             gain_specs, output_specs)
from fo_control_ros.control.base import AXES
from fo_control_ros.models.kinematics import body_rates_floats, euler_rates_floats
from fo_control_ros.models.pfc import build_pfc

# docs/controllers.md quick-check set (y = angle, PFC D = 0.02, s0 = 20 rad/s, T = 0.2 s, Lambda =
# 0.5).
QUICK_GP = {'e': 20.0, 's': 20.0, 'x': 20.0, 'u': 1e-3, 'b': 0.0}
QUICK_GI = {'e': 200.0, 's': 200.0, 'x': 200.0, 'u': 1.0, 'b': 0.0}


class ASC(DecentralisedAdaptive):
    NAME = 'asc'
    GROUPS = ('e', 's', 'x', 'u', 'b')     # r_j = (e_a, psi, y_m, y_m_dot, u_m, 1)
    SIGNAL_KEYS = tuple(f'{k}.{a}' for a in AXES for k in ('e_a', 'y_f', 'e', 'psi', 's'))
    PARAMS = COMMON_PARAMS + output_specs(outputs=('angle',), default_output='angle',
                                          default_pfc='first_order') + (
        ParamSpec('T', [0.2, 0.2, 0.2],
                  'synergetic time constant T of the manifold T psi_dot + psi = 0 (s)', 0.0, 1e3),
        ParamSpec('Lambda', [0.5, 0.5, 0.5],
                  'integral weight Lambda of the macro-variable psi (1/s)', 0.0, 1e3),
        ParamSpec('e_integral_limit', [10.0, 10.0, 10.0],
                  'anti-windup clip of integral(e_a) (rad s)', 1e-9, 1e9),
        ParamSpec('pfc_reference', False,
                  'add to the model output the PFC response to the torque the nominal rigid '
                  'body needs to follow the model, u* = J w\' + w x J w (e_a = y_m + y_f* - y - '
                  'y_f): without it the angle error is the PFC output y_f itself'),
        ParamSpec('gain_bound_p', [1e9, 1e9, 1e9],
                  'bound |K_P| <= this per axis on every proportional gain '
                  'Gamma_P s r: s is scaled down for the adaptation where the largest would '
                  'exceed it',
                  1e-9, 1e9, unit='J'),
    ) + gain_specs(GROUPS, QUICK_GP, QUICK_GI)

    def _configure(self, changed=None):
        super()._configure(changed)
        self._T = list(self.p['T'])
        self._lam = list(self.p['Lambda'])
        self._ilim = list(self.p['e_integral_limit'])
        self._pbnd = list(self.q['gain_bound_p'])
        nc = self._nc
        self._gpj = [self._gp[j * nc:(j + 1) * nc] for j in range(3)]
        self._pbnd_on = min(self._pbnd) < 1e9
        # the reference-side PFC (pfc_reference): a second copy of the axis PFC driven by u*
        ref = bool(self.p['pfc_reference'])
        if ref and not self._has_pfc:
            raise ValueError("pfc_reference = true needs a PFC (pfc is 'none'): it offsets the "
                             "PFC's output")
        if changed is None or changed.startswith(('pfc', 'nominal', 'output')) or \
                ref != (getattr(self, '_pfc_star', None) is not None):
            q = self.q
            self._pfc_star = ([build_pfc(q['pfc'], j, q, self.dt, output=q['output'])
                               for j in range(3)] if ref else None)
            self._reset_reference_pfc()
        self._jn = list(self.q['nominal_inertia'])
        # stage body_torques: the command is an Euler-axis torque, sent as J N(a) J^-1 u; u* then
        # in the same coordinates
        self._euler_out = 'body_torques' in self.stages

    def _reset_reference_pfc(self):
        for pf in (self._pfc_star or ()):
            pf.reset()
        self._us_prev = [0.0, 0.0, 0.0]   # u* of the previous step (drives y_f*)
        self._w_prev = None               # the model's body rates of the previous step

    def _reset(self):
        super()._reset()
        self._ie = [0.0, 0.0, 0.0]
        self._e_prev = [0.0, 0.0, 0.0]
        self._ie_pending = self._ie
        self._at_limit = [0.0, 0.0, 0.0]   # +1 / -1: the last torque of the axis at its limit
        self._reset_reference_pfc()

    def _step(self, t, y, yr, xm, um):
        # per axis, written out (a loop over the axes costs more than the arithmetic); the output
        # is the angle (ASC has no other), so _errors() reduces to y_m = x_m[0:3], y, y_f
        up = self._u_prev
        h2 = 0.0 if self._first else 0.5 * self.dt
        (ie0, ie1, ie2), (ep0, ep1, ep2) = self._ie, self._e_prev
        (l0, l1, l2), (a0, a1, a2), (T0, T1, T2) = self._ilim, self._lam, self._T
        if self._has_pfc:                 # y_f and y_f_dot with the previous control sample
            q0, q1, q2 = self._pfc
            f0, f1, f2 = q0.y(up[0]), q1.y(up[1]), q2.y(up[2])
            fd0, fd1, fd2 = q0.ydot(up[0]), q1.ydot(up[1]), q2.ydot(up[2])
        else:
            f0 = f1 = f2 = fd0 = fd1 = fd2 = 0.0
        if self._pfc_star is not None:
            # y_f* of u*: the PFC output the nominal rigid body's torque on the model trajectory
            # would make, taken off y_f (so e_a = 0 leaves y = y_m, not y = y_m - y_f)
            g0, g1, g2 = self._pfc_star
            us = self._us_prev
            f0 -= g0.y(us[0])
            f1 -= g1.y(us[1])
            f2 -= g2.y(us[2])
            fd0 -= g0.ydot(us[0])
            fd1 -= g1.ydot(us[1])
            fd2 -= g2.ydot(us[2])
            self._us_pending, self._w_pending = self._ideal_torque(xm)
        e0, e1, e2 = xm[0] - y[0] - f0, xm[1] - y[1] - f1, xm[2] - y[2] - f2                # e_a
        # integral(e_a)
        i0, i1, i2 = ie0 + h2 * (e0 + ep0), ie1 + h2 * (e1 + ep1), ie2 + h2 * (e2 + ep2)
        # anti-windup
        i0 = l0 if i0 > l0 else (-l0 if i0 < -l0 else i0)
        i1 = l1 if i1 > l1 else (-l1 if i1 < -l1 else i1)
        i2 = l2 if i2 > l2 else (-l2 if i2 < -l2 else i2)
        p0, p1, p2 = e0 + a0 * i0, e1 + a1 * i1, e2 + a2 * i2                              # psi
        # s = T (e_a_dot + Lambda e_a) + psi
        s0 = T0 * (xm[3] - yr[0] - fd0 + a0 * e0) + p0
        s1 = T1 * (xm[4] - yr[1] - fd1 + a1 * e1) + p1
        s2 = T2 * (xm[5] - yr[2] - fd2 + a2 * e2) + p2
        r = [e0, p0, xm[0], xm[3], um[0], 1.0, e1, p1, xm[1], xm[4], um[1], 1.0,
             e2, p2, xm[2], xm[5], um[2], 1.0]
        vals = [e0, f0, xm[0] - y[0], p0, s0, e1, f1, xm[1] - y[1], p1, s1,      # SIGNAL_KEYS
                e2, f2, xm[2] - y[2], p2, s2]
        w = self._bounded((s0, s1, s2), r) if self._pbnd_on else (s0, s1, s2)
        # the offset K_b integrates the angle error e = y_m - y, not s: the PFC does not see K_b
        # (adaptive.py), so e_a = 0 holds for any K_b and only e itself says where K_b belongs.
        # Held while the axis torque is at its limit in the direction of e (conditional
        # integration, as integral(e_a)): far from the reference K_b would otherwise run to its
        # bound, and that offset, which no PFC lead damps, tumbles the vehicle.
        wb = [vals[2], vals[7], vals[12]]
        al = self._at_limit
        for j in range(3):
            if al[j] * wb[j] > 0.0:
                wb[j] = 0.0
        u = self._adapt(w, r, vals, wb)
        if u is None:
            return None
        self._pending_e = ([i0, i1, i2], [e0, e1, e2])
        return u, vals

    def _ideal_torque(self, xm):
        """u* of the nominal rigid body on the model trajectory, J w' + w x (J w) with
        w = N(y_m) y_m' (ZYX, models/kinematics.py) and w' by a backward difference of w (exact
        data); zero on the first step. Returns (u*, w)."""
        w = body_rates_floats(xm[0], xm[1], xm[3], xm[4], xm[5])
        wp = self._w_prev
        if wp is None:
            return [0.0, 0.0, 0.0], w
        (j0, j1, j2), dt = self._jn, self.dt
        tau = [j0 * (w[0] - wp[0]) / dt + (j2 - j1) * w[1] * w[2],
               j1 * (w[1] - wp[1]) / dt + (j0 - j2) * w[2] * w[0],
               j2 * (w[2] - wp[2]) / dt + (j1 - j0) * w[0] * w[1]]
        if self._euler_out:       # u* = J W(y_m) J^-1 tau*: the body torque seen per Euler axis
            a = euler_rates_floats(xm[0], xm[1], tau[0] / j0, tau[1] / j1, tau[2] / j2)
            tau = [j0 * a[0], j1 * a[1], j2 * a[2]]
        return tau, w

    def _bounded(self, s, r):
        """The adaptation signal with every |K_P| = |Gamma_P s r| <= gain_bound_p: K_P grows with s
        times r, quadratically in the error, and through the PFC's y_f_dot in s it feeds the last
        torque back within one sample; a large error (a restart far off, a starved loop) would
        make that loop's gain exceed 1 and the torque chatter between its limits."""
        out = list(s)
        nc = self._nc
        for j in range(3):
            big = max(abs(g * x) for g, x in zip(self._gpj[j], r[j * nc:(j + 1) * nc])) * abs(s[j])
            if big > self._pbnd[j]:
                out[j] = s[j] * self._pbnd[j] / big
        return out

    def _after_output(self, v):
        DecentralisedAdaptive._after_output(self, v)
        ie, e = self._pending_e
        lim = self._lim
        self._at_limit = [1.0 if v[j] >= lim[j] else (-1.0 if v[j] <= -lim[j] else 0.0)
                          for j in range(3)]
        for j in range(3):
            # conditional integration: a torque at its limit cannot remove the error, so its
            # integral would only wind up (and overshoot once the torque comes off the limit)
            if (v[j] >= lim[j] and e[j] > 0.0) or (v[j] <= -lim[j] and e[j] < 0.0):
                ie[j] = self._ie[j]
        self._ie, self._e_prev = ie, e
        self._first = False
        if self._pfc_star is not None:
            us = self._us_pending
            for pf, x in zip(self._pfc_star, us):
                pf.advance(x)
            self._us_prev, self._w_prev = us, self._w_pending

    def _reset_integrator(self):
        super()._reset_integrator()
        self._first = True
