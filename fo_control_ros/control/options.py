"""The source papers' techniques as options of every controller (components in
fo_control_ros/robust/).

Per sample, around the law (control/base.py, Controller._step_lists):

1. prescribed performance (ppf: true; source 001 eqs 8-9, robust/ppf.py): the law is given
   y' = y_m - kappa P(t) eps(e, t) instead of y, e = y_m - y, with eps the error transformation of
   the envelope -kappa P(t) < e < kappa P(t). Near e = 0 the law sees about e (unit slope); towards
   the envelope the seen error grows without bound, so a law that keeps its error bounded keeps e
   inside the envelope (outside it, e is pulled just inside: saturate=True).
2. disturbance observer (dob: integer | fractional | variable; source 000 eqs 26-27 and 55,
   robust/dob.py) on the Euler-rate channel  D^q a_dot = J^-1 u + d  (J: the vehicle's nominal
   axis inertia; d lumps the dead zone, external torque, inertia error and the gyroscopic term):
   the controller adds -dob_share J d_hat to the law's torque before the saturation, and the
   observer is fed the saturated torque (what the plant receives, dead zone aside).
3. adaptive dead-zone inverse (deadzone_adaptive: true; source 003 eqs 4-12 and 28,
   robust/deadzone_inverse.py): after the saturation, the command is v = DI(u) with estimated
   slopes and break points, updated with the error signal s = -(e + deadzone_rate_weight e_dot)
   (a positive e asks for more torque, so the estimate of the break point grows); with
   deadzone_filter > 0 both the signal and the regressor are low-passed first.
   With deadzone_dither k > 0 a square dither of amplitude k max(b_r_hat, -b_l_hat) per axis is
   added to v (dither linearisation: Zames and Shneydor, IEEE TAC 21(5), 1976). Averaged over the
   pattern, a dead zone whose break points the dither spans acts as a line (the mean of its two
   slopes) plus a constant offset: no relay step where the estimates are off, so no hunting
   around zero torque. The axes use the Walsh rows (+-+-, ++--, +--+): each pairwise product
   averages to zero as well, so the rotor mixing (rotor speed as the square root of thrust)
   rectifies no dither into torque. The PFC and the estimates' update see the command without
   the dither.
4. gyro-bias estimate (gyro_bias_estimate: true; robust/gyro_bias.py): before everything else,
   the measured rate is replaced by r - b_hat, b_hat from a complementary filter of the measured
   attitude against the integrated rate (time constant gyro_bias_tau).
Diagnostics: 'gyro_bias.<axis>' (b_hat, rad/s), 'dob.<axis>' (J d_hat, N m), 'dz_v.<axis>' (command
after the adaptive inverse), 'dz_br.<axis>', 'dz_bl.<axis>' (estimated break points),
'dz_dither.<axis>' (dither amplitude, N m), 'ppf_e.<axis>' (error the law sees).
"""
import math

import numpy as np

AXES = ('roll', 'pitch', 'yaw')
# dither signs per sample (roll, pitch, yaw): Walsh rows of period 4, zero mean, and every product
# of two axes zero mean too
DITHER_SIGNS = ((1.0, 1.0, 1.0), (-1.0, 1.0, -1.0), (1.0, -1.0, -1.0), (-1.0, -1.0, 1.0))


class Options:
    def __init__(self, ctrl):
        q = ctrl.q
        self.dt = ctrl.dt
        from fo_control_ros.control.base import VehicleScale
        vs = ctrl.vehicle if ctrl.vehicle is not None else VehicleScale.of(None)
        self.J = list(vs.inertia)
        self.lim = np.array(ctrl._lim)
        self.keys = ()
        self.gbe = None
        if q['gyro_bias_estimate']:
            from fo_control_ros.robust.gyro_bias import GyroBiasEstimator
            self.gbe = GyroBiasEstimator(q['gyro_bias_tau'], self.dt)
            self.keys += tuple('gyro_bias.' + a for a in AXES)
        self.pf = None
        if q['ppf']:
            from fo_control_ros.robust.ppf import PerformanceFunction
            w = np.array(q['ppf_width'])
            self.pf = PerformanceFunction(T=q['ppf_T'], k_a=q['ppf_k_a'], m=q['ppf_m'],
                                          kappa_low=w, kappa_high=w)
            self.kappa = w
            self.keys += tuple('ppf_e.' + a for a in AXES)
        self.dob_kind = q['dob']
        self.dob = None
        if self.dob_kind != 'none':
            from fo_control_ros.robust.dob import DisturbanceObserver
            c = np.array(q['dob_bandwidth'])
            if self.dob_kind == 'integer':
                self.dob = DisturbanceObserver(c, self.dt, shape=(3,), order=1.0)
            elif self.dob_kind == 'fractional':
                self.dob = DisturbanceObserver(c, self.dt, shape=(3,), order=q['dob_order'],
                                               method='soe')
            else:
                q0 = q['dob_order']
                self.dob = DisturbanceObserver(c, self.dt, shape=(3,), method='short', window=400,
                                               order=lambda t, q0=q0: q0
                                               + (1.0 - q0) * math.exp(-t))
            self.share = q['dob_share']
            self.keys += tuple('dob.' + a for a in AXES)
        self.dzi = None
        if q['deadzone_adaptive']:
            from fo_control_ros.robust.deadzone_inverse import AdaptiveDeadZoneInverse
            L = self.lim
            mr, ml = np.array(q['deadzone_m_r']), np.array(q['deadzone_m_l'])
            br, bl = np.array(q['deadzone_b_r']), -np.array(q['deadzone_b_l'])
            theta0 = np.stack([mr, mr * br, ml, ml * bl], axis=1)
            g = np.array(q['deadzone_gain'])
            gain = np.stack([g / L, g * L, g / L, g * L], axis=1)
            lower = np.stack([0.5 * np.ones(3), np.zeros(3), 0.5 * np.ones(3), -L], axis=1)
            upper = np.stack([2.0 * np.ones(3), L, 2.0 * np.ones(3), np.zeros(3)], axis=1)
            self.dzi = AdaptiveDeadZoneInverse(3, theta0=theta0, lower=lower,
                                               upper=upper, gain=gain,
                                               eps=q['deadzone_smoothing'],
                                               filter_corner=q['deadzone_filter'])
            self.rw = q['deadzone_rate_weight']
            self.keys += tuple(f'dz_{k}.{a}' for k in ('v', 'br', 'bl') for a in AXES)
            self.dither = float(q['deadzone_dither'])
            if self.dither > 0:
                self.keys += tuple('dz_dither.' + a for a in AXES)
        self.reset()

    def reset(self):
        self._t0 = None
        self._dhat = [0.0, 0.0, 0.0]
        self._ppf_e = [0.0, 0.0, 0.0]
        self._dither_k = 0
        if self.dob is not None:
            self.dob.reset()
        if self.dzi is not None:
            self.dzi.reset()
        if self.gbe is not None:
            self.gbe.reset()

    def correct_rates(self, yl, rl):
        if self.gbe is None:
            return rl
        return self.gbe.step(yl, rl)

    def _time(self, t):
        if self._t0 is None:
            self._t0 = t
        return max(0.0, t - self._t0)

    def error_transform(self, t, yl, xl):
        if self.pf is None:
            return yl
        tt = self._time(t)
        e = np.array([xl[0] - yl[0], xl[1] - yl[1], xl[2] - yl[2]])
        eps = self.pf.transform(e, tt, saturate=True)
        seen = (self.kappa * self.pf.value(tt) * eps).tolist()
        self._ppf_e = seen
        return [xl[0] - seen[0], xl[1] - seen[1], xl[2] - seen[2]]

    def add_compensation(self, t, v, rl):
        if self.dob is None:
            return v
        d, J, k = self._dhat, self.J, self.share
        return [v[0] - k * J[0] * d[0], v[1] - k * J[1] * d[1], v[2] - k * J[2] * d[2]]

    def after_output(self, t, u, yl, rl, xl, vals):
        """u: the saturated (and fixed-inverse) command; returns the command sent; appends
        diagnostics."""
        if self.gbe is not None:
            self.gbe.commit()
            vals += self.gbe.bias
        if self.pf is not None:
            vals += self._ppf_e
        if self.dob is not None:
            J = self.J
            vals += [J[0] * self._dhat[0], J[1] * self._dhat[1], J[2] * self._dhat[2]]
            # the estimate for the next sample: D^q a_dot = J^-1 u + d, with this sample's torque
            self._dhat = self.dob.step(np.array(rl), np.array(u) / np.array(J)).tolist()
        if self.dzi is not None:
            e = np.array([xl[j] - yl[j] + self.rw * (xl[3 + j] - rl[j]) for j in range(3)])
            self.dzi.update(-e, self.dt)
            v = np.clip(self.dzi.inverse(np.array(u)), -self.lim, self.lim)
            th = self.dzi.estimates
            br, bl = th[:, 1] / th[:, 0], th[:, 3] / th[:, 2]
            vals += v.tolist()
            vals += br.tolist()
            vals += bl.tolist()
            if self.dither > 0:
                amp = self.dither * np.maximum(br, -bl)
                signs = DITHER_SIGNS[self._dither_k % 4]
                self._dither_k += 1
                v = np.clip(v + amp * signs, -self.lim, self.lim)
                vals += amp.tolist()
            u = v.tolist()
        return u


def configure_options(ctrl):
    """Set ctrl._opts (None when no option is on) and ctrl._opt_keys."""
    q = ctrl.q
    if q['deadzone_dither'] > 0 and not q['deadzone_adaptive']:
        raise ValueError(f"deadzone_dither = {q['deadzone_dither']} needs deadzone_adaptive = "
                         'true: the amplitude follows the estimated break points')
    if not (q['ppf'] or q['dob'] != 'none' or q['deadzone_adaptive'] or q['gyro_bias_estimate']):
        ctrl._opts, ctrl._opt_keys = None, ()
        return
    old = getattr(ctrl, '_opts', None)
    if old is not None and getattr(ctrl, '_opts_q', None) == {
        k: q[k] for k in q if not ctrl._specs[k].runtime}:
        old.share = q['dob_share']            # runtime-changeable: keep the observer state
        old.rw = q['deadzone_rate_weight']
        ctrl._opt_keys = old.keys
        return
    ctrl._opts = Options(ctrl)
    ctrl._opts_q = {k: q[k] for k in q if not ctrl._specs[k].runtime}
    ctrl._opt_keys = ctrl._opts.keys
