"""PID baseline in the PX4 multicopter structure (mc_att_control + mc_rate_control), torque units.

    attitude:  a_dot_sp = att_p * (y_m - a) + att_ff * y_m_dot
               (Euler-rate setpoint; PX4 runs the P loop on the quaternion error, for |a| well
               inside +-pi/2 the Euler error is the same to first order), clipped to
               +-rate_max, then omega_sp = N(a) a_dot_sp (body rates)
    rate:      omega = N(a) a_dot (measured body rate),  e_w = omega_sp - omega
               tau = rate_p e_w + I + rate_d * d/dt(-omega_f) + rate_ff * omega_sp
               I  += rate_i e_w dt, clipped to +-rate_i_limit, and frozen in the direction that
                     pushed the output into saturation on the previous sample (PX4's anti-windup)
               omega_f: gyro low-pass at d_cutoff (Hz) for the D term only (PX4 IMU_DGYRO_CUTOFF)
    output:    per-axis torque saturation (base class)

The setpoint is the reference-model output (y_m, y_m_dot), the same trajectory the adaptive
controllers follow, so the comparison is like for like. The default gains were tuned once on the
nominal Iris-like vehicle (J = diag(0.029125, 0.029125, 0.055225), motor lag 12.5/25 ms, 1 kHz) on
the thesis_tracking references and are then kept fixed for every robustness scenario.
Diagnostics: 'e.<axis>' = 'e_a.<axis>' (angle error), 'y_f.<axis>' = 0, 'rate_sp.<axis>',
'rate_err.<axis>', 'i.<axis>' (integrator).
"""
import math

from fo_control_ros.control.base import AXES, COMMON_PARAMS, Controller, ParamSpec


class PID(Controller):
    NAME = 'pid'
    PARAMS = COMMON_PARAMS + (
        ParamSpec('att_p', [6.5, 6.5, 4.0],
                  'attitude P gain (1/s), PX4 MC_ROLL_P/MC_PITCH_P/MC_YAW_P', 0.0, 1e3),
        ParamSpec('att_ff', [1.0, 1.0, 1.0],
                  'feed-forward weight of the reference angle rate y_m_dot', 0.0, 10.0),
        ParamSpec('rate_max', [3.84, 3.84, 3.49],
                  'body-rate setpoint limit (rad/s), PX4 MC_*RATE_MAX', 1e-3, 1e3),
        ParamSpec('rate_p', [0.45, 0.45, 0.8], 'rate P gain (N m s/rad)', 0.0, 1e4, unit='J'),
        ParamSpec('rate_i', [0.6, 0.6, 0.6], 'rate I gain (N m/rad)', 0.0, 1e4, unit='J'),
        ParamSpec('rate_d', [0.006, 0.006, 0.0], 'rate D gain (N m s^2/rad)', 0.0, 1e3, unit='J'),
        ParamSpec('rate_ff', [0.0, 0.0, 0.0],
                  'rate feed-forward gain on omega_sp (N m s/rad), PX4 MC_*RATE_FF', 0.0, 1e3,
                  unit='J'),
        ParamSpec('rate_i_limit', [0.3, 0.3, 0.3], 'integrator limit (N m), PX4 MC_*R_INT_LIM',
                  0.0, 1e4, unit='L'),
        ParamSpec('d_cutoff', 30.0,
                  'gyro low-pass cutoff for the D term (Hz), 0 = no filter', 0.0, 1e4),
    )

    _law_keys = tuple(f'{k}.{a}' for a in AXES for k in ('e', 'e_a', 'y_f', 'rate_sp',
                                                         'rate_err', 'i'))

    def _configure(self, changed=None):
        mapped = [s for s in ('body_torques', 'body_rates') if s in self.stages]
        if mapped:
            raise ValueError(f"pid: stage {mapped[0]!r} refused: the PID's attitude loop maps its "
                             'Euler-rate setpoint to body rates itself (omega_sp = N(a) a_dot_sp)')
        p = self.q
        self._ap, self._aff, self._rmax = p['att_p'], p['att_ff'], p['rate_max']
        self._kp, self._ki, self._kd, self._kff = (p['rate_p'], p['rate_i'], p['rate_d'],
                                                   p['rate_ff'])
        self._ilim = p['rate_i_limit']
        fc = p['d_cutoff']
        self._lp = 1.0 if fc <= 0 else 1.0 - math.exp(-2.0 * math.pi * fc * self.dt)

    def _reset(self):
        self._i = [0.0, 0.0, 0.0]
        self._wf = None
        self._sat_dir = [0, 0, 0]
        self._pending = None

    def _step(self, t, y, yr, xm, um):
        phi, theta = y[0], y[1]
        sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
        # Euler-rate setpoint from the angle P loop with the reference rate as feed-forward
        ad = [0.0] * 3
        for j in range(3):
            v = self._ap[j] * (xm[j] - y[j]) + self._aff[j] * xm[3 + j]
            lim = self._rmax[j]
            ad[j] = lim if v > lim else (-lim if v < -lim else v)
        # omega = N(a) a_dot for the setpoint and the measurement
        wsp = [ad[0] - st * ad[2], cp * ad[1] + sp * ct * ad[2], -sp * ad[1] + cp * ct * ad[2]]
        w = [yr[0] - st * yr[2], cp * yr[1] + sp * ct * yr[2], -sp * yr[1] + cp * ct * yr[2]]
        wf_old = self._wf if self._wf is not None else w
        lp = self._lp
        wf = [wf_old[j] + lp * (w[j] - wf_old[j]) for j in range(3)]
        vals = []
        u = [0.0] * 3
        i_new = [0.0] * 3
        dt = self.dt
        for j in range(3):
            e = wsp[j] - w[j]
            i = self._i[j]
            di = self._ki[j] * e * dt
            if not ((self._sat_dir[j] > 0 and di > 0) or (self._sat_dir[j] < 0 and di < 0)):
                i += di
            il = self._ilim[j]
            i = il if i > il else (-il if i < -il else i)
            i_new[j] = i
            u[j] = (self._kp[j] * e + i - self._kd[j] * (wf[j] - wf_old[j]) / dt
                    + self._kff[j] * wsp[j])
            ea = xm[j] - y[j]
            # e, e_a, y_f, rate_sp, rate_err, i of this axis
            vals += (ea, ea, 0.0, wsp[j], e, i)
        self._pending = (i_new, wf, u)
        return u, vals

    def _after_output(self, v):
        i_new, wf, u = self._pending
        self._i, self._wf = i_new, wf
        self._sat_dir = [1 if u[j] > v[j] else (-1 if u[j] < v[j] else 0) for j in range(3)]
