"""Control stages: the source papers' techniques around a controller's law (components in
fo_control_ros/robust/).

A controller's configuration lists the stages it uses (`stages: [gyro_bias, ppf, dob,
deadzone_inverse, dither]`, any subset, default none). Each stage is a small class with its own
ParamSpecs (named with the stage's prefix), its diagnostics keys and a compatibility check. The
step order is fixed (control/base.py, Controller.step_floats), not the list order:

    gyro_bias (rate correction) -> ppf (error transformation) -> law -> dob (compensation) ->
    saturation -> body_torques -> deadzone_inverse (fixed or adaptive) -> dither -> body_rates

1. gyro_bias (robust/gyro_bias.py): the measured rate is replaced by r - b_hat, b_hat from a
   complementary filter of the measured attitude against the integrated rate (time constant
   gyro_bias_tau). Diagnostics 'gyro_bias.<axis>' (b_hat, rad/s).
2. ppf (source 001 eqs 8-9, robust/ppf.py): the law is given y' = y_m - kappa P(t) eps(e, t)
   instead of y, e = y_m - y, eps the error transformation of the envelope -kappa P(t) < e <
   kappa P(t). Near e = 0 the law sees about e (unit slope); towards the envelope the seen error
   grows without bound, so a law that keeps its error bounded keeps e inside the envelope
   (outside it, e is pulled just inside). Diagnostics 'ppf_e.<axis>' (the error the law sees).
3. dob (source 000 eqs 26-27 and 55, robust/dob.py) on the Euler-rate channel
   D^q a_dot = J^-1 u + d (J: the vehicle's nominal axis inertia; d lumps the dead zone, external
   torque, inertia error and the gyroscopic term): -dob_share J d_hat is added to the law's torque
   before the saturation; the observer is fed the command after the saturation (and after a fixed
   dead-zone inverse). dob_kind: integer, fractional (order dob_order) or variable (order
   dob_order + (1 - dob_order) e^(-t/1 s)). Diagnostics 'dob.<axis>' (J d_hat, N m).
4. deadzone_inverse (source 003 eqs 4-12 and 28, robust/deadzone_inverse.py): after the
   saturation the command is v = DI(u), clipped to the torque limit. deadzone_adaptive false: the
   slopes and break points deadzone_m_*, deadzone_b_* are fixed (diagnostics 'dz_inv.<axis>', the
   command). deadzone_adaptive true: they are the initial estimates, updated with the error signal
   s = -(e + deadzone_rate_weight e_dot) (a positive e asks for more torque, so the estimated
   break point grows); with deadzone_filter > 0 the signal and the regressor are low-passed first
   (diagnostics 'dz_v.<axis>' command, 'dz_br.<axis>', 'dz_bl.<axis>' estimated break points).
   With deadzone_min_break > 0 the inverse (and the dither) use the estimates shrunk by it,
   b_r_hat - deadzone_min_break and b_l_hat + deadzone_min_break, each stopped at zero: the stage
   acts only while the estimated dead zone is significant (on a plant without one the estimates
   wander by a few 1e-3 N m and the jump of the inverse at zero then only adds ripple).
   The update's error signal can be made robust (the dead-zone and saturation modifications
   of robust adaptive control): reduced towards zero by deadzone_error_deadband (errors no dead
   zone explains move no estimate), then clipped to +-deadzone_error_limit (a large transient
   error, e.g. a step through a loop delay, grows the break points no faster than a small
   lasting one, instead of into a relay that limit-cycles).
   An axis whose command is at the torque limit keeps its estimates (conditional integration:
   a larger break point delivers no more torque there).
   The law (PFC, anti-windup) sees the torque it asked for, not the pre-compensated command.
5. dither (needs deadzone_inverse with deadzone_adaptive: true): a square dither of amplitude
   deadzone_dither max(b_r_hat, -b_l_hat) per axis (of the shrunk estimates with
   deadzone_min_break) added to the command (dither linearisation: Zames and Shneydor, IEEE TAC
   21(5), 1976). Averaged over the pattern, a dead zone whose break points the dither spans acts
   as a line (the mean of its two slopes) plus a constant offset: no
   relay step where the estimates are off, so no hunting around zero torque. The axes use the
   Walsh rows (+-+-, ++--, +--+): each pairwise product averages to zero as well, so the rotor
   mixing (rotor speed as the square root of thrust) rectifies no dither into torque. The PFC and
   the estimates' update see the command without the dither. Diagnostics 'dz_dither.<axis>'
   (amplitude, N m).

The flags of earlier parameter files (gyro_bias_estimate, ppf, dob, deadzone_inverse,
deadzone_adaptive, deadzone_dither > 0) are translated into stages when the parameters are read
(`translate`).

6. body_torques (for a torque output): the laws are decentralised in the Euler angles (each
   axis's torque as if J_j a_j'' = u_j); the body torque that makes the Euler-angle
   accelerations J^-1 u is tau = J N(a) J^-1 u at the measured attitude (J the nominal inertia,
   N(a) as in body_rates below), sent clipped to the torque limit. The law's feedforward part
   (Controller._body_frame_part: the adaptive offset K_b, an estimate of a constant body-frame
   torque) is sent unmapped, and ASC's PFC reference torque is taken into the law's coordinates
   (control/asc.py). The later stages (dead-zone inverse, dither) act on the body torque.
   Diagnostics 'tau_body.<axis>' (N m).
7. body_rates (for a body-rate output, an autopilot's rate loop behind the controller): the law
   controls Euler angles, and seen through a rate loop the vehicle is close to a_dot = u, so its
   command is an Euler-rate setpoint; the stage sends the body rates of it at the measured
   attitude, omega_sp = N(a) u = (u_r - sin(theta) u_y, cos(phi) u_p + sin(phi) cos(theta) u_y,
   -sin(phi) u_p + cos(phi) cos(theta) u_y), as PX4's attitude loop (and control/pid.py) map
   theirs. Without it a yaw-rate command at a tilt is flown about the tilted body z axis and
   couples into roll and pitch. The saturation and the law (PFC, anti-windup) act on the
   Euler-rate command. Needs scaling none; refused with the torque stages (dob,
   deadzone_inverse, dither). Diagnostics 'omega_sp.<axis>' (rad/s, the command sent).

`HostDeadZoneInverse` is the same fixed inverse applied by a host around any controller (a
scenario's `host.dead_zone_inverse`, Scenario.host_controller).
"""
import math

import numpy as np

from fo_control_ros.control.base import AXES, ControlOutput, ParamSpec
from fo_control_ros.models.kinematics import body_rates_floats

# dither signs per sample (roll, pitch, yaw): Walsh rows of period 4, zero mean, and every product
# of two axes zero mean too
DITHER_SIGNS = ((1.0, 1.0, 1.0), (-1.0, 1.0, -1.0), (1.0, -1.0, -1.0), (-1.0, -1.0, 1.0))


def _axes(prefix):
    return tuple(prefix + a for a in AXES)


class Stage:
    """A stage around the law. NAME: its name in `stages`; PARAMS: its ParamSpecs; `keys`: its
    diagnostics (in the order its values are appended); `check(q, stages)` refuses an
    incompatible configuration (ValueError naming the parameter)."""
    NAME = ''
    PARAMS: tuple = ()
    NEEDS: tuple = ()

    def __init__(self, q, dt, inertia, limit):
        self.dt = dt
        self.J = list(inertia)
        self.lim = np.array(limit)
        self.q = {s.name: q[s.name] for s in self.PARAMS}
        self.keys = ()

    @classmethod
    def check(cls, q, stages):
        for need in cls.NEEDS:
            if need not in stages:
                raise ValueError(f'stage {cls.NAME!r} needs stage {need!r} in stages')

    def structure(self, q):
        """The construction-time values this stage was built with (a change rebuilds it)."""
        return {s.name: q[s.name] for s in self.PARAMS if not s.runtime}

    def retune(self, q):
        """Take the runtime-changeable values of q, state kept."""

    def reset(self):
        pass


class GyroBias(Stage):
    NAME = 'gyro_bias'
    PARAMS = (
        ParamSpec('gyro_bias_tau', 0.25, 'time constant of the gyro-bias estimate (s): '
                  'complementary filter of the measured attitude against the integrated rate '
                  '(robust/gyro_bias.py); the law gets the corrected rate', 1e-3, 1e4,
                  runtime=False),
    )

    def __init__(self, q, dt, inertia, limit):
        super().__init__(q, dt, inertia, limit)
        from fo_control_ros.robust.gyro_bias import GyroBiasEstimator
        self.gbe = GyroBiasEstimator(q['gyro_bias_tau'], dt)
        self.keys = _axes('gyro_bias.')

    def reset(self):
        self.gbe.reset()

    def rates(self, yl, rl):
        return self.gbe.step(yl, rl)

    def after(self, vals):
        self.gbe.commit()
        vals += self.gbe.bias


class PPF(Stage):
    NAME = 'ppf'
    PARAMS = (
        ParamSpec('ppf_T', 2.0, 'settling time T of the performance function (s)', 1e-3, 1e4,
                  runtime=False),
        ParamSpec('ppf_k_a', 0.2, 'final envelope fraction k_a in (0, 1)', 1e-4, 0.9999,
                  runtime=False),
        ParamSpec('ppf_m', 3.2, 'settling-regulator exponent m (> 0.5)', 0.51, 100.0,
                  runtime=False),
        ParamSpec('ppf_width', [0.5, 0.5, 0.5], 'envelope half-width kappa at t = 0 per axis '
                  '(rad)', 1e-4, 10.0, runtime=False),
    )

    def __init__(self, q, dt, inertia, limit):
        super().__init__(q, dt, inertia, limit)
        from fo_control_ros.robust.ppf import PerformanceFunction
        w = np.array(q['ppf_width'])
        self.pf = PerformanceFunction(T=q['ppf_T'], k_a=q['ppf_k_a'], m=q['ppf_m'],
                                      kappa_low=w, kappa_high=w)
        self.kappa = w
        self.keys = _axes('ppf_e.')
        self.reset()

    def reset(self):
        self._t0 = None
        self._seen = [0.0, 0.0, 0.0]

    def transform(self, t, yl, xl):
        """The angles the law is given (y' = y_m - seen error)."""
        if self._t0 is None:
            self._t0 = t
        tt = max(0.0, t - self._t0)
        e = np.array([xl[0] - yl[0], xl[1] - yl[1], xl[2] - yl[2]])
        eps = self.pf.transform(e, tt, saturate=True)
        seen = (self.kappa * self.pf.value(tt) * eps).tolist()
        self._seen = seen
        return [xl[0] - seen[0], xl[1] - seen[1], xl[2] - seen[2]]

    def after(self, vals):
        vals += self._seen


class DOB(Stage):
    NAME = 'dob'
    PARAMS = (
        ParamSpec('dob_kind', 'integer',
                  "disturbance observer on the Euler-rate channel (source 000 eqs 26-27, 55): "
                  "'integer', 'fractional' (order dob_order) or 'variable' (order dob_order + "
                  "(1 - dob_order) e^(-t/1 s))",
                  choices=('integer', 'fractional', 'variable'), runtime=False),
        ParamSpec('dob_bandwidth', [10.0, 10.0, 10.0],
                  'DOB gain c per axis (rad/s): bandwidth of the estimate', 1e-3, 1e4,
                  runtime=False),
        ParamSpec('dob_order', 0.9, 'DOB fractional order q in (0, 1]', 1e-3, 1.0,
                  runtime=False),
        ParamSpec('dob_share', 1.0,
                  'fraction of the estimated disturbance torque J d_hat compensated', 0.0, 1.0),
    )

    def __init__(self, q, dt, inertia, limit):
        super().__init__(q, dt, inertia, limit)
        from fo_control_ros.robust.dob import DisturbanceObserver
        c = np.array(q['dob_bandwidth'])
        kind = q['dob_kind']
        if kind == 'integer':
            self.dob = DisturbanceObserver(c, dt, shape=(3,), order=1.0)
        elif kind == 'fractional':
            self.dob = DisturbanceObserver(c, dt, shape=(3,), order=q['dob_order'],
                                           method='soe')
        else:
            q0 = q['dob_order']
            self.dob = DisturbanceObserver(c, dt, shape=(3,), method='short', window=400,
                                           order=lambda t, q0=q0: q0 + (1.0 - q0) * math.exp(-t))
        self.share = q['dob_share']
        self.keys = _axes('dob.')
        self.reset()

    def retune(self, q):
        self.share = q['dob_share']

    def reset(self):
        self._dhat = [0.0, 0.0, 0.0]
        self.dob.reset()

    def compensate(self, v):
        d, J, k = self._dhat, self.J, self.share
        return [v[0] - k * J[0] * d[0], v[1] - k * J[1] * d[1], v[2] - k * J[2] * d[2]]

    def after(self, u, rl, vals):
        J = self.J
        vals += [J[0] * self._dhat[0], J[1] * self._dhat[1], J[2] * self._dhat[2]]
        # the estimate for the next sample: D^q a_dot = J^-1 u + d, with this sample's torque
        self._dhat = self.dob.step(np.array(rl), np.array(u) / np.array(J)).tolist()


class DeadZoneInverse(Stage):
    NAME = 'deadzone_inverse'
    PARAMS = (
        ParamSpec('deadzone_adaptive', False,
                  'false: the fixed smooth dead-zone inverse (source 003 eqs 4-5) with the '
                  'slopes and break points below; true: adaptive (source 003 eqs 4-12, update '
                  'eq. 28), the values below are the initial estimates', runtime=False),
        ParamSpec('deadzone_m_r', [1.0, 1.0, 1.0],
                  'dead-zone right slope m_r per axis (compensator model)', 1e-6, 1e6),
        ParamSpec('deadzone_m_l', [1.0, 1.0, 1.0],
                  'dead-zone left slope m_l per axis (compensator model)', 1e-6, 1e6),
        ParamSpec('deadzone_b_r', [0.0, 0.0, 0.0],
                  'dead-zone right break-point b_r >= 0 per axis (N m)', 0.0, 1e4, unit='L'),
        ParamSpec('deadzone_b_l', [0.0, 0.0, 0.0],
                  'dead-zone left break-point magnitude |b_l| per axis (N m)', 0.0, 1e4,
                  unit='L'),
        ParamSpec('deadzone_smoothing', 0.01, 'smoothing width of the inverse (N m), 0 < eps',
                  1e-9, 1e3, unit='L'),
        ParamSpec('deadzone_gain', [2.0, 2.0, 2.0],
                  'adaptation gain of the dead-zone estimates (1/(rad s)); the break '
                  'point rate is this times the axis torque limit', 0.0, 1e6),
        ParamSpec('deadzone_rate_weight', 0.2,
                  'error signal of the dead-zone update: e + this * e_dot (s)', 0.0, 10.0),
        ParamSpec('deadzone_filter', 0.0,
                  'low-pass corner of the dead-zone update\'s error signal and regressor (rad/s; '
                  '0: the paper\'s update; robust/deadzone_inverse.py)', 0.0, 1e4,
                  runtime=False),
        ParamSpec('deadzone_min_break', 0.0,
                  'adaptive inverse: break-point estimates are compensated (and dithered) only '
                  'beyond this size, by |b_hat| - this (N m; 0: every estimate; the estimates '
                  'themselves adapt as before)', 0.0, 1e4, unit='L'),
        ParamSpec('deadzone_error_limit', 0.0,
                  'adaptive inverse: the update\'s error signal is clipped to +- this (rad; 0: '
                  'not clipped), so a large transient error moves the estimates no faster '
                  'than a small lasting one', 0.0, 10.0),
        ParamSpec('deadzone_error_deadband', 0.0,
                  'adaptive inverse: the update\'s error signal is reduced by this towards zero '
                  '(rad; 0: none; the dead-zone modification of robust adaptive control): '
                  'errors below it, which no dead zone explains, move no estimate', 0.0, 10.0),
    )

    def __init__(self, q, dt, inertia, limit):
        super().__init__(q, dt, inertia, limit)
        from fo_control_ros.robust.deadzone_inverse import AdaptiveDeadZoneInverse
        L = self.lim
        mr, ml = np.array(q['deadzone_m_r']), np.array(q['deadzone_m_l'])
        br, bl = np.array(q['deadzone_b_r']), -np.array(q['deadzone_b_l'])
        theta0 = np.stack([mr, mr * br, ml, ml * bl], axis=1)
        self.adaptive = q['deadzone_adaptive']
        self.rw = q['deadzone_rate_weight']
        self.bmin = q['deadzone_min_break']
        self.elim = q['deadzone_error_limit']
        self.eband = q['deadzone_error_deadband']
        if self.adaptive:
            g = np.array(q['deadzone_gain'])
            gain = np.stack([g / L, g * L, g / L, g * L], axis=1)
            lower = np.stack([0.5 * np.ones(3), np.zeros(3), 0.5 * np.ones(3), -L], axis=1)
            upper = np.stack([2.0 * np.ones(3), L, 2.0 * np.ones(3), np.zeros(3)], axis=1)
            self.keys = tuple(f'dz_{k}.{a}' for k in ('v', 'br', 'bl') for a in AXES)
        else:
            # fixed: the same inverse with its estimates held in a box of one point
            gain, lower, upper = 0.0, theta0, theta0
            self.keys = _axes('dz_inv.')
        self.dzi = AdaptiveDeadZoneInverse(3, theta0=theta0, lower=lower, upper=upper, gain=gain,
                                           eps=q['deadzone_smoothing'],
                                           filter_corner=q['deadzone_filter'])
        # the adaptive step on floats (the operations of AdaptiveDeadZoneInverse.update and
        # .inverse, in their order): numpy per element costs about 50x more on 3 axes
        z = self.dzi
        self._lo, self._hi, self._g = z.lower.tolist(), z.upper.tolist(), z.gain.tolist()
        self._eps, self._fc, self._L = z.eps.tolist(), z.filter_corner, self.lim.tolist()
        self._a = dt * self._fc / (1.0 + dt * self._fc)     # the update low-pass, backward Euler
        self.reset()

    def structure(self, q):
        s = super().structure(q)
        if not self.adaptive:
            # the fixed inverse holds no state: every value rebuilds it (torque limit included)
            s.update({k: q[k] for k in ('deadzone_m_r', 'deadzone_m_l', 'deadzone_b_r',
                                        'deadzone_b_l', 'deadzone_smoothing')})
            s['torque_limit'] = q['torque_limit']
        return s

    def retune(self, q):
        self.rw = q['deadzone_rate_weight']
        self.bmin = q['deadzone_min_break']
        self.elim = q['deadzone_error_limit']
        self.eband = q['deadzone_error_deadband']

    def reset(self):
        self.dzi.reset()
        self._th = self.dzi.theta0.tolist()     # theta_hat per axis: m_r, m_r b_r, m_l, m_l b_l
        self._v = [0.0] * 3                     # the last command (unclipped): the regressor's
        self._s_f = [0.0] * 3                   # low-passed error signal and regressor
        self._w_f = [[0.0] * 4 for _ in range(3)]

    @property
    def estimates(self) -> np.ndarray:
        """theta_hat of the adaptive inverse, shape (3, 4): m_r, m_r b_r, m_l, m_l b_l (a copy)."""
        return np.array(self._th)

    def fixed(self, u, vals):
        """The fixed inverse of the saturated command u (list); appends 'dz_inv.<axis>'."""
        u = np.clip(self.dzi.inverse(np.array(u)), -self.lim, self.lim).tolist()
        vals += u
        return u

    def adapt(self, u, yl, rl, xl, vals):
        """The adaptive inverse of u (list) after one update; (command, break points b_r, b_l
        the dither uses), lists. The update (source 003 eq 28) on s = -e, e = e_angle +
        rate_weight e_rate reduced by the deadband and clipped to the limit, with the regressor
        of the last command, low-passed when deadzone_filter > 0, projected on the box; an axis
        whose command u is at the torque limit keeps its estimates (a larger break point would
        deliver no more torque there: a restart far off, a large step)."""
        rw, band, elim, dt, fc, a = self.rw, self.eband, self.elim, self.dt, self._fc, self._a
        th, lo, hi, g, eps, L = self._th, self._lo, self._hi, self._g, self._eps, self._L
        for j in range(3):
            e = xl[j] - yl[j] + rw * (xl[3 + j] - rl[j])
            if not math.isfinite(e):
                raise ValueError(f'dead-zone update error must be finite, got {e}')
            if band > 0.0:
                e = e - band if e > band else (e + band if e < -band else 0.0)
            if elim > 0.0:
                e = -elim if e < -elim else (elim if e > elim else e)
            sj = -e
            vj = self._v[j]
            pr = 0.5 * (1.0 + math.tanh(vj / eps[j]))
            pl = 1.0 - pr
            w = [-pr * vj, pr, -pl * vj, pl]
            if fc > 0.0:
                sj = self._s_f[j] = self._s_f[j] + a * (sj - self._s_f[j])
                wf = self._w_f[j]
                for c in range(4):
                    wf[c] = wf[c] + a * (w[c] - wf[c])
                w = wf
            if u[j] >= L[j] or u[j] <= -L[j]:
                continue                            # at the limit: no dead zone explains e
            tj, lj, hj, gj = th[j], lo[j], hi[j], g[j]
            for c in range(4):
                raw = -gj[c] * w[c] * sj
                x = tj[c]
                if (x <= lj[c] and raw < 0.0) or (x >= hj[c] and raw > 0.0):
                    raw = 0.0                       # projection: frozen on the box, outwards
                x = x + dt * raw
                tj[c] = lj[c] if x < lj[c] else (hj[c] if x > hj[c] else x)
        bmin = self.bmin
        out, brs, bls, grs, gls = [], [], [], [], []
        for j in range(3):
            m_r, mb_r, m_l, mb_l = th[j]
            br, bl = mb_r / m_r, mb_l / m_l
            gr, gl = br, bl
            if bmin > 0.0:
                # only a significant estimate is compensated: break points shrunk by bmin (soft
                # threshold, continuous in the estimate), so the inverse's jump at zero and the
                # dither vanish where the estimates only wander (a plant without a dead zone)
                gr, gl = max(br - bmin, 0.0), min(bl + bmin, 0.0)
                mb_r, mb_l = m_r * gr, m_l * gl
            uj = u[j]
            pr = 0.5 * (1.0 + math.tanh(uj / eps[j]))
            v = (uj + mb_r) / m_r * pr + (uj + mb_l) / m_l * (1.0 - pr)
            self._v[j] = v                          # the next update's regressor: before the clip
            out.append(-L[j] if v < -L[j] else (L[j] if v > L[j] else v))
            brs.append(br)
            bls.append(bl)
            grs.append(gr)
            gls.append(gl)
        vals += out
        vals += brs
        vals += bls
        return out, grs, gls


class Dither(Stage):
    NAME = 'dither'
    NEEDS = ('deadzone_inverse',)
    PARAMS = (
        ParamSpec('deadzone_dither', 1.0,
                  'square dither on the adaptive dead-zone inverse\'s command: amplitude this '
                  'times the larger estimated break point per axis, sign pattern of period 4 '
                  'samples', 0.0, 10.0, runtime=False),
    )

    @classmethod
    def check(cls, q, stages):
        if 'deadzone_inverse' not in stages or not q.get('deadzone_adaptive'):
            raise ValueError(f"deadzone_dither = {q['deadzone_dither']} (stage 'dither') needs "
                             'deadzone_adaptive = true in stage deadzone_inverse: the '
                             'amplitude follows the estimated break points')

    def __init__(self, q, dt, inertia, limit):
        super().__init__(q, dt, inertia, limit)
        self.k = float(q['deadzone_dither'])
        self._L = self.lim.tolist()
        self.keys = _axes('dz_dither.')
        self.reset()

    def reset(self):
        self._n = 0

    def apply(self, v, br, bl, vals):
        k, L = self.k, self._L
        signs = DITHER_SIGNS[self._n % 4]
        self._n += 1
        amp = [k * (br[j] if br[j] >= -bl[j] else -bl[j]) for j in range(3)]
        out = []
        for j in range(3):
            x = v[j] + amp[j] * signs[j]
            out.append(-L[j] if x < -L[j] else (L[j] if x > L[j] else x))
        vals += amp
        return out


class BodyTorques(Stage):
    NAME = 'body_torques'

    @classmethod
    def check(cls, q, stages):
        if 'body_rates' in stages:
            raise ValueError("stage 'body_torques' refused with stage 'body_rates': one output "
                             'map, torques or body rates')

    def __init__(self, q, dt, inertia, limit):
        super().__init__(q, dt, inertia, limit)
        self.keys = _axes('tau_body.')

    def map(self, u, yl, vals, body=None):
        J = self.J
        b = body or (0.0, 0.0, 0.0)
        w = body_rates_floats(yl[0], yl[1], (u[0] - b[0]) / J[0], (u[1] - b[1]) / J[1],
                              (u[2] - b[2]) / J[2])
        out = []
        for j in range(3):
            v, lim = b[j] + J[j] * w[j], self.lim[j]
            out.append(lim if v > lim else (-lim if v < -lim else v))
        vals += out
        return out


class BodyRates(Stage):
    NAME = 'body_rates'
    TORQUE_STAGES = ('dob', 'deadzone_inverse', 'dither')

    @classmethod
    def check(cls, q, stages):
        torque = [s for s in cls.TORQUE_STAGES if s in stages]
        if torque:
            raise ValueError(f"stage 'body_rates' (a body-rate setpoint out) refused with "
                             f"stage(s) {', '.join(torque)}: they act on torque commands")
        if q.get('scaling', 'none') != 'none':
            raise ValueError(f"stage 'body_rates' needs scaling = none (u in rad/s), got scaling "
                             f"= {q['scaling']!r}")

    def __init__(self, q, dt, inertia, limit):
        super().__init__(q, dt, inertia, limit)
        self.keys = _axes('omega_sp.')

    def map(self, u, yl, vals):
        w = body_rates_floats(yl[0], yl[1], u[0], u[1], u[2])
        vals += w
        return w


# in step order
STAGES = {s.NAME: s for s in (GyroBias, PPF, DOB, BodyTorques, DeadZoneInverse, Dither,
                              BodyRates)}
STAGE_OF = {p.name: s.NAME for s in STAGES.values() for p in s.PARAMS}
# the flags of earlier parameter files, with the values that switch nothing on
LEGACY_FLAGS = {'gyro_bias_estimate': False, 'ppf': False, 'dob': 'none',
                'deadzone_inverse': False, 'deadzone_dither': 0.0}
_LEGACY_NAMES = tuple(LEGACY_FLAGS) + ('deadzone_adaptive',)
# what chooses the stages: read before a host declares the stage parameters
CHOOSING = ('stages',) + _LEGACY_NAMES
# the names a parameter file may still hold besides the stages' own (for name checks)
NAME_SPECS = (
    ParamSpec('stages', list(STAGES), 'the stages around the law (control/stages.py), any '
              'subset, in any order; construction time', runtime=False),
    ParamSpec('gyro_bias_estimate', False, 'earlier flag: true is stage gyro_bias',
              runtime=False),
    ParamSpec('ppf', False, 'earlier flag: true is stage ppf', runtime=False),
    ParamSpec('dob', 'none', "earlier flag: a kind is stage dob with that dob_kind",
              choices=('none', 'integer', 'fractional', 'variable'), runtime=False),
    ParamSpec('deadzone_inverse', False, 'earlier flag: true is stage deadzone_inverse with '
              'deadzone_adaptive false', runtime=False),
)


def specs(stages) -> tuple:
    """The ParamSpecs of the listed stages, in step order."""
    return tuple(p for name in STAGES if name in stages for p in STAGES[name].PARAMS)


def check_names(stages, owner='controller'):
    """The stage names in step order; ValueError naming an unknown one."""
    if isinstance(stages, str) or not hasattr(stages, '__iter__') or \
            not all(isinstance(s, str) for s in stages):
        raise ValueError(f'{owner}: parameter \'stages\' = {stages!r} refused; accepted: a list '
                         f'of {", ".join(STAGES)}')
    unknown = [s for s in stages if s not in STAGES]
    if unknown:
        raise ValueError(f'{owner}: parameter \'stages\' = {list(stages)!r} refused: unknown '
                         f'stage(s) {", ".join(map(repr, unknown))}; accepted: '
                         f'{", ".join(STAGES)}')
    return [s for s in STAGES if s in stages]


def translate(params, owner='controller', unlisted='refuse') -> dict:
    """The parameters with the earlier files' flags turned into `stages` (+ dob_kind,
    deadzone_adaptive, deadzone_dither), ValueError naming a stage parameter given for a stage not
    listed. Input with flags (an earlier file, or an earlier file plus overrides) keeps working
    whole: the parameters of stages its flags leave off had no effect and are dropped.
    unlisted: what happens to the parameters of stages not listed otherwise: 'refuse', 'drop', or
    'keep' (a layer that tunes a stage a later layer switches on)."""
    p = dict(params)
    listed = 'stages' in p          # a list decides; deadzone_adaptive then only chooses
    stages = set(check_names(p.pop('stages', []) or [], owner))
    legacy = any(k in p for k in _LEGACY_NAMES)

    def flag(name, kind):
        from fo_control_ros import validation
        spec = ParamSpec(name, kind, 'earlier flag', lo=0.0, hi=10.0,
                         choices=('none', 'integer', 'fractional', 'variable')
                         if isinstance(kind, str) else None)
        return validation.validate(spec, p.pop(name), owner)

    if 'gyro_bias_estimate' in p and flag('gyro_bias_estimate', False):
        stages.add('gyro_bias')
    if 'ppf' in p and flag('ppf', False):
        stages.add('ppf')
    if 'dob' in p:
        kind = flag('dob', 'none')
        if kind != 'none':
            stages.add('dob')
            p['dob_kind'] = kind
    fixed = 'deadzone_inverse' in p and flag('deadzone_inverse', False)
    adaptive = p.get('deadzone_adaptive') is True
    if fixed and adaptive:
        raise ValueError(f'{owner}: deadzone_inverse = true and deadzone_adaptive = true: one '
                         'dead-zone inverse, fixed or adaptive (stage deadzone_inverse, '
                         'deadzone_adaptive true or false)')
    if fixed:
        stages.add('deadzone_inverse')
        p['deadzone_adaptive'] = False
    if adaptive and not listed:
        stages.add('deadzone_inverse')
    if 'deadzone_dither' in p:
        from fo_control_ros import validation
        p['deadzone_dither'] = validation.validate(Dither.PARAMS[0], p['deadzone_dither'], owner)
        if p['deadzone_dither'] > 0:
            stages.add('dither')
    ordered = [s for s in STAGES if s in stages]
    for name in list(p):
        stage = STAGE_OF.get(name)
        if stage is None or stage in stages:
            continue
        if name == 'deadzone_adaptive' and p[name] is False:
            del p[name]             # the flag's off value
        elif name == 'deadzone_dither' and p[name] == 0:
            del p[name]             # 0: no dither
        elif unlisted == 'keep':
            continue
        elif unlisted == 'drop' or legacy:
            del p[name]             # an earlier file: inert without its flag
        else:
            raise ValueError(f'{owner}: parameter {name!r} belongs to stage {stage!r}, which is '
                             f'not in stages {ordered}')
    p['stages'] = ordered
    return p


def overlay(base, over, owner='controller', unlisted='refuse') -> dict:
    """`base` with `over` on top, each read on its own (translate): 'stages' in `over` replaces
    the list; an earlier flag in `over` switches its stage on or off in the list (so
    `gyro_bias_estimate: false` on a file that lists gyro_bias turns it off, as it did when it
    was a flag). Input with flags (either layer) drops the parameters of stages left off;
    `unlisted` as in translate otherwise."""
    from fo_control_ros import validation
    o = dict(over)
    legacy = any(k in base for k in _LEGACY_NAMES) or any(k in o for k in _LEGACY_NAMES)
    p = translate(base, owner, unlisted='keep' if unlisted == 'keep' else 'drop')
    stages = set(p.pop('stages'))
    adaptive = 'deadzone_inverse' in stages and p.get('deadzone_adaptive') is True
    fixed = 'deadzone_inverse' in stages and not adaptive
    listed = 'stages' in o
    if listed:                      # the list decides; deadzone_adaptive which inverse
        stages = set(check_names(o.pop('stages') or [], owner))
        adaptive = 'deadzone_inverse' in stages and \
            o.get('deadzone_adaptive', p.get('deadzone_adaptive')) is True
        fixed = 'deadzone_inverse' in stages and not adaptive
    for flag, stage in (('gyro_bias_estimate', 'gyro_bias'), ('ppf', 'ppf')):
        if flag in o:
            on = validation.validate(ParamSpec(flag, False, 'earlier flag'), o.pop(flag), owner)
            (stages.add if on else stages.discard)(stage)
    if 'dob' in o:
        kind = validation.validate(ParamSpec('dob', 'none', 'earlier flag', choices=(
            'none', 'integer', 'fractional', 'variable')), o.pop('dob'), owner)
        if kind == 'none':
            stages.discard('dob')
        else:
            stages.add('dob')
            o['dob_kind'] = kind
    dz_flags = listed or 'deadzone_inverse' in o or 'deadzone_adaptive' in o
    if 'deadzone_inverse' in o:
        fixed = validation.validate(ParamSpec('deadzone_inverse', False, 'earlier flag'),
                                    o.pop('deadzone_inverse'), owner)
        if fixed and 'deadzone_adaptive' not in o:
            adaptive = False
    if 'deadzone_adaptive' in o and not listed:     # with a list it only chooses the inverse
        adaptive = o['deadzone_adaptive'] is True
    if fixed and adaptive:
        raise ValueError(f'{owner}: deadzone_inverse = true and deadzone_adaptive = true: one '
                         'dead-zone inverse, fixed or adaptive (stage deadzone_inverse, '
                         'deadzone_adaptive true or false)')
    if dz_flags:
        if fixed or adaptive:
            stages.add('deadzone_inverse')
            o['deadzone_adaptive'] = adaptive
        else:
            stages.discard('deadzone_inverse')
    if 'deadzone_dither' in o:
        o['deadzone_dither'] = validation.validate(Dither.PARAMS[0], o['deadzone_dither'], owner)
        (stages.add if o['deadzone_dither'] > 0 else stages.discard)('dither')
    # the base's values of stages the overrides leave off go with them (a file's effective
    # values carry its stages' defaults); an override's own values of such a stage are refused
    for name in [k for k in p if STAGE_OF.get(k) is not None and STAGE_OF[k] not in stages]:
        del p[name]
    p.update(o)
    p['stages'] = [s for s in STAGES if s in stages]
    return translate(p, owner, unlisted='drop' if legacy and unlisted == 'refuse' else unlisted)


def build(q, stages, dt, inertia, limit, old=None) -> dict:
    """The stage objects by name for the physical values q; `old` stages whose construction-time
    values are unchanged are kept (state and all) with their runtime values retuned."""
    for name in stages:
        STAGES[name].check(q, stages)
    out = {}
    for name in stages:
        prev = (old or {}).get(name)
        if prev is not None and prev.structure(q) == prev.built_with:
            prev.retune(q)
            out[name] = prev
            continue
        st = STAGES[name](q, dt, inertia, limit)
        st.built_with = st.structure(q)
        out[name] = st
    return out


class HostDeadZoneInverse:
    """Any controller with the fixed smooth dead-zone inverse applied by its host to the output
    (the scenario's host.dead_zone_inverse, Scenario.host_controller): the same inverse as stage
    deadzone_inverse (robust/deadzone_inverse.py), here for a known dead zone of the plant.
    Diagnostics gain 'dz_inv.<axis>' (the compensated command)."""

    def __init__(self, controller, dead_zone, eps: float, limit=None):
        if not eps > 0:
            raise ValueError(f'dead-zone inverse eps must be > 0, got {eps}')
        from fo_control_ros.robust.deadzone_inverse import AdaptiveDeadZoneInverse, parameters_of
        self.controller, self.dead_zone, self.eps = controller, dead_zone, float(eps)
        self.limit = None if limit is None else np.asarray(limit, float)
        th = parameters_of(dead_zone, 3)
        self._dzi = AdaptiveDeadZoneInverse(3, theta0=th, lower=th, upper=th, gain=0.0,
                                            eps=self.eps)
        self.NAME = getattr(controller, 'NAME', 'controller')
        self.PARAMS = getattr(controller, 'PARAMS', ())

    def reset(self):
        self.controller.reset()

    def set_param(self, name, value):
        self.controller.set_param(name, value)

    def step(self, t, y, y_rate, x_m, u_m) -> ControlOutput:
        out = self.controller.step(t, y, y_rate, x_m, u_m)
        v = self._dzi.inverse(np.asarray(out.u, float))
        if self.limit is not None:
            v = np.clip(v, -self.limit, self.limit)
        diag = dict(out.diagnostics)
        for i, a in enumerate(AXES):
            diag[f'dz_inv.{a}'] = float(v[i])
        return ControlOutput(u=v, diagnostics=diag)
