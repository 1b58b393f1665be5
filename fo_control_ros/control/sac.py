"""SAC, Simple Adaptive Control with full gain matrices (the baseline DSAC decentralises; thesis
eqs 1.14-1.26 without the diag/S structure, sigma terms as eq. 1.57):

    r    = [e_a; x_m; u_m]                 (12,), x_m interleaved (y_m, y_m_dot)
    K_P  = e_a r^T Gamma_P                 (3 x 12)
    K_I' = e_a r^T Gamma_I - K_I diag(sigma)
    u    = (K_P + K_I) r

Every axis's error adapts every column, so the roll gain row also sees pitch and yaw signals.
Gamma_P, Gamma_I, sigma, K_I(0) and the projection bounds are diagonal/per column and use the
same parameter names as DSAC (gamma_p_e [3], gamma_p_x [6], gamma_p_u [3], ...); K_I(0) sets the
decentralised entries (K_e[j,j], K_x[j,j], K_x[j,3+j], K_u[j,j]), the rest start at zero.
The integral uses the same trapezoidal rule as DSAC (see control/adaptive.py), the output and
PFC options are DSAC's.

Diagnostics: the per-axis names of DSAC for the decentralised entries ('K_e.roll' = K_e[0,0],
'K_x.roll' = K_x[0,0], 'K_xd.roll' = K_x[0,3], 'K_u.roll' = K_u[0,0], integral parts 'K_I*'),
every entry of the total gain as 'K_e[i,j]' (3x3), 'K_x[i,j]' (3x6), 'K_u[i,j]' (3x3), and the
Frobenius norm 'K_norm'.
"""
import numpy as np

from fo_control_ros.control.adaptive import (COMMON_PARAMS, P_BOUND, DecentralisedAdaptive,
                                             gain_specs, output_specs)
from fo_control_ros.control.base import AXES
from fo_control_ros.control.dsac import THESIS_GI, THESIS_GP, THESIS_GROUPS

_COLS = ['e'] * 3 + ['x'] * 6 + ['u'] * 3
_IDX = list(range(3)) + list(range(6)) + list(range(3))


class SAC(DecentralisedAdaptive):
    NAME = 'sac'
    GROUPS = THESIS_GROUPS
    PARAMS = COMMON_PARAMS + output_specs() + gain_specs(GROUPS, THESIS_GP, THESIS_GI) + (P_BOUND,)

    def _configure(self, changed=None):
        super()._configure(changed)     # output mode, PFC, per-axis tables (used for K_I(0) only)
        p = self.q
        self._GP = np.array([p['gamma_p_' + g][i] for g, i in zip(_COLS, _IDX)])
        self._GI = np.array([p['gamma_i_' + g][i] for g, i in zip(_COLS, _IDX)])
        self._SG = np.array([p['sigma_' + g][i] for g, i in zip(_COLS, _IDX)])
        self._BD = np.array([p['gain_bound_' + g][i] for g, i in zip(_COLS, _IDX)])
        # |K_P| per row (axis), P_BOUND; None: no bound (1e9, the thesis law), no clip per step
        self._PB = np.array(p['gain_bound_p'])[:, None] if min(p['gain_bound_p']) < 1e9 \
            else None
        K0 = np.zeros((3, 12))
        for j in range(3):
            K0[j, j] = p['k_i0_e'][j]
            K0[j, 3 + j] = p['k_i0_x'][j]
            K0[j, 6 + j] = p['k_i0_x'][3 + j]
            K0[j, 9 + j] = p['k_i0_u'][j]
        self._K0 = K0
        names = {}
        for i in range(3):
            for c in range(12):
                g = _COLS[c]
                names[(i, c)] = f'K_{g}[{i},{c if g == "e" else (c - 3 if g == "x" else c - 9)}]'
        self._full_names = names
        keys = []
        for a in AXES:
            keys += ['e_a.' + a, 'y_f.' + a, 'e.' + a, 'proj.' + a]
            for n in ('e', 'x', 'xd', 'u'):
                keys += [f'K_{n}.{a}', f'K_I{n}.{a}']
        self._law_keys = tuple(keys) + tuple(names.values()) + ('K_norm',)

    def _reset_integrator(self):
        self._KI = self._K0.copy()
        self._acc_sac = np.zeros((3, 12))
        self._f_sac = None

    def _step(self, t, y, yr, xm, um):
        ym, yv, yf = self._errors(y, yr, xm)
        e = np.array([ym[j] - yv[j] - yf[j] for j in range(3)])
        r = np.concatenate([e, xm, um])
        er = np.outer(e, r)
        f = er * self._GI - self._KI * self._SG
        if not self._adapt_on:            # adapt = false: the gains stay at K_I(0)
            f[:] = 0.0
        KI = self._KI
        out_push = ((KI >= self._BD) & (f > 0)) | ((KI <= -self._BD) & (f < 0))
        f[out_push] = 0.0
        if not np.all(np.isfinite(f)):
            return None
        # trapezoidal rule, I_0 = 0 (the same rule as DSAC)
        acc = self._acc_sac if self._f_sac is None \
            else self._acc_sac + 0.5 * self.dt * (self._f_sac + f)
        KI_new = self._K0 + acc
        clipped = np.abs(KI_new) > self._BD
        KI_new = np.clip(KI_new, -self._BD, self._BD)
        KP = er * self._GP if self._adapt_on else 0.0 * er
        K = (KP if self._PB is None else np.clip(KP, -self._PB, self._PB)) + KI_new
        u = K @ r
        self._pending_sac = (acc, f, KI_new)
        proj = (out_push | clipped).any(axis=1).tolist()
        el, Kl, KIl = e.tolist(), K.tolist(), KI_new.tolist()
        vals = []
        for j in range(3):
            Kj, KIj = Kl[j], KIl[j]
            vals += (el[j], yf[j], xm[j] - y[j], float(proj[j]),
                     Kj[j], KIj[j], Kj[3 + j], KIj[3 + j], Kj[6 + j], KIj[6 + j],
                     Kj[9 + j], KIj[9 + j])
        for (i, c) in self._full_names:
            vals.append(Kl[i][c])
        vals.append(float(np.sqrt((K * K).sum())))
        return u.tolist(), vals

    def _after_output(self, v):
        self._acc_sac, self._f_sac, self._KI = self._pending_sac
        pfc = self._pfc
        for j in range(3):
            if pfc[j] is not None:
                pfc[j].advance(v[j])
        self._u_prev = v

    def _body_frame_part(self):
        return None        # the centralised law has no per-axis torque offset

    def gains(self):
        """Current integral gain matrices {'K_e': 3x3, 'K_x': 3x6, 'K_u': 3x3} (lists)."""
        KI = self._KI
        return {'e': KI[:, :3].tolist(), 'x': KI[:, 3:9].tolist(), 'u': KI[:, 9:].tolist()}
