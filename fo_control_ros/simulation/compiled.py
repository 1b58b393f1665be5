"""The compiled closed-loop core: `run` flies a scenario with a controller in numba-compiled code
(simulation/kernels.py) and returns the RunResult the Python runner returns for it.

The Python path (control/loop.py, simulation/runner.py) is the readable reference and the default;
this one is chosen with `core='compiled'` (or `core='auto'`) on runner.run. It covers:

- controllers: pid, dsac, fodsac (SOE memory), asc, sac; every stage of control/stages.py
  (gyro_bias, ppf, dob of each dob_kind, body_torques, deadzone_inverse fixed or adaptive with
  its filter and deadzone_min_break, dither, body_rates); PFC none or first_order (asc
  pfc_reference included); adapt on or off, every drift protection of control/adaptive.py;
- plant: ideal or full actuator chain (mixer, rotor limits, motor lag), inertia scale and inertia
  events, dead zone, input and measurement delay, angle and gyro noise, gyro bias, constant /
  sine / pulse disturbances; integer-order rigid body;
- reference model of integer order; setpoints of the scenario files (constant, sine, steps);
- the runner at the scenario's step (no slower control rate, no `drive`).

Anything else (the inverse PFC, the host's dead-zone inverse, a fractional plant or reference
model, a held control rate, a controller or scenario subclass) is flown by the Python path:
`uncovered(...)` says why, and `core='compiled'` warns with that reason (CompiledFallback) before
falling back.

The numbers are read from the Python objects themselves (the controller's configured values, the
built plant and reference model), so both paths fly the same configuration; the controller
object is reset and left as it is (its state does not follow the compiled run). Compilation is
cached on disk (numba cache=True): the first call of a process loads it (or compiles it, about
half a minute once per installation); `warm_up()` does it ahead and returns the seconds it took.
"""
import time
from collections import namedtuple

import numpy as np

from fo_control_ros.result import RunResult

COVERED = ('pid', 'dsac', 'fodsac', 'asc', 'sac')
STAGES = ('gyro_bias', 'ppf', 'dob', 'body_torques', 'deadzone_inverse', 'dither', 'body_rates')


class CompiledFallback(UserWarning):
    """The compiled core does not cover a configuration: the Python path flies it."""


PlantP = namedtuple('PlantP', (
    'dt ideal limit dz_on dz n_in n_meas rotor binv thrust k_thrust fmin fmax tau_up tau_down '
    'ev_time ev_J ev_Ji dist_kind dist_vec dist_omega dist_phase dist_t0 dist_dur noise '
    'angle_noise_on gyro_noise_on gyro_bias_on angle_noise gyro_noise gyro_bias').split())
PlantS = namedtuple('PlantS', 'x wcmd last_cmd in_fifo meas_hist meas applied tau J Ji work f i'
                    .split())
BaseS = namedtuple('BaseS', ('law gyro_bias ppf dob dz dither bt bJ br limit rl ly v s cmd '
                             'last_u last_d faults F D Z W').split())
GyroS = namedtuple('GyroS', 'dt l1 l2 a_hat b_hat r_prev a_new b_new r_new f'.split())
# the stages ppf, dob, deadzone_inverse, dither (control/stages.py), held by BaseS (F D Z W);
# body_torques (bt, bJ) and body_rates (br) keep no state
PpfS = namedtuple('PpfS', 'T k_a m kappa f seen'.split())
DobS = namedtuple('DobS', ('kind c J share lead rho coef H pend q0 h keep buf tab dhat prev i f')
                  .split())
DzS = namedtuple('DzS', ('th lower upper gain eps fc dt rw bmin elim eband lim v s w s_f w_f gr '
                         'gl').split())
DitherS = namedtuple('DitherS', 'k signs amp i'.split())
PidC = namedtuple('PidC', ('att_p att_ff rate_max rate_p rate_i rate_d rate_ff rate_i_limit lp '
                           'dt').split())
PidS = namedtuple('PidS', 'i wf wf_new i_new sat_dir wsp w f'.split())
AdaptC = namedtuple('AdaptC', (
    'variant nc dt integrator gp gi sig k0 bnd em kt pb dead_band freeze robust adapt_on clip_p '
    'out_sum ff any_ff has_pfc pfc_a pfc_b pfc_s0 pfc_D pfc_ref T lam ilim pbnd pbnd_on jn limit '
    'soe_rho soe_coef soe_w soe_lead int_b sgp sgi ssg sbd spb sk0 clip_sac euler_out').split())
AdaptS = namedtuple('AdaptS', (
    'kI acc f_prev wr fv kn k integ r H pend u_prev pfc ie ie_new e_prev e_new us_prev us_new '
    'w_prev w_new pfc_star w3 wb3 at_lim f sKI sacc sacc_new sfp sf sKI_new sK').split())

_F = np.float64


def _a(v, n=None):
    out = np.array(v, dtype=_F).reshape(-1)
    if n is not None and out.shape != (n,):
        raise ValueError(f'compiled core: expected {n} values, got {out.shape}')
    return out


# ---- coverage ----------------------------------------------------------------------------------
def uncovered(scenario, controller, control_rate=None, drive=None):
    """None if the compiled core flies this run exactly as the Python path does, else the
    reason (one sentence naming what is not covered)."""
    from fo_control_ros.control import ASC, DSAC, FODSAC, PID, SAC
    from fo_control_ros.simulation.scenario import AxisSetpoint, Scenario
    if drive is not None:
        return 'a drive (autopilot rate loop) between the command and the plant'
    if control_rate is not None and abs(control_rate * scenario.dt - 1.0) > 1e-9:
        return f'a control rate ({control_rate:g} Hz) slower than the plant rate'
    if type(scenario) is not Scenario or 'setpoint' in vars(scenario):
        return 'a scenario whose setpoint() is replaced'
    if not all(type(s) is AxisSetpoint and s.type in ('constant', 'sine', 'steps')
               for s in scenario.setpoints):
        return 'setpoints other than constant / sine / steps'
    if scenario.dead_zone_inverse:
        return "the host's dead-zone inverse (host.dead_zone_inverse)"
    if scenario.reference_alpha != 1.0:
        return f'a fractional reference model (alpha {scenario.reference_alpha:g})'
    o = scenario.plant_options
    if o.fractional is not None:
        return 'a fractional-order plant (plant.fractional)'
    if type(controller) not in (PID, DSAC, FODSAC, ASC, SAC):
        name = getattr(controller, 'NAME', type(controller).__name__)
        return f'controller {name!r} (covered: {", ".join(COVERED)})'
    extra = [s for s in controller.stages if s not in STAGES]
    if extra:
        return f'stage(s) {", ".join(extra)} (covered: {", ".join(STAGES)})'
    if type(controller) is not PID:
        if controller.q['pfc'] not in ('none', 'first_order'):
            return f"pfc {controller.q['pfc']!r} (covered: none, first_order)"
        if type(controller) is FODSAC:
            rl = controller._rl
            if not (rl.method == 'soe' and rl._fast and rl.rule == 'trapezoid'
                    and rl.memory.n_local == 1 and not rl.variable):
                return f"fodsac fo_method {controller.p['fo_method']!r} (covered: soe)"
    return None


# ---- packing -----------------------------------------------------------------------------------
def _noise_rows(plant, n):
    """The standard normal draws of the plant's measurements, one row per measurement (the reset
    one and one per step), in the order the plant draws them (angles, then rates)."""
    o = plant.options
    k = 3 * bool(np.any(o.angle_noise > 0)) + 3 * bool(np.any(o.gyro_noise > 0))
    if not k:
        return np.zeros((n + 1, 0))
    rng = np.random.default_rng(o.seed)
    return rng.standard_normal((n + 1) * k).reshape(n + 1, k)


def pack_plant(plant, n):
    """(PlantP, PlantS) of a freshly reset AttitudePlant for n steps."""
    from fo_control_ros.models.vehicle import scale_inertia
    o, v = plant.options, plant.vehicle
    dz = np.zeros((3, 4))
    if plant.dead_zone is not None:
        dz[:] = np.array(plant._dz, dtype=_F)
    evs = list(plant._events)
    ev_J = np.zeros((len(evs), 9))
    ev_Ji = np.zeros((len(evs), 9))
    for i, e in enumerate(evs):
        J = scale_inertia(v.inertia, e.inertia_scale)
        ev_J[i] = J.ravel()
        ev_Ji[i] = np.linalg.inv(J).ravel()
    dist = plant._dist
    kinds = {'constant': 0, 'sine': 1, 'pulse': 2}
    dvec = np.zeros((len(dist), 3))
    for i, d in enumerate(dist):
        dvec[i] = d.amplitude if d.type == 'sine' else d.torque
    P = PlantP(
        dt=float(plant.dt), ideal=bool(plant.ideal), limit=_a(plant._limit, 3),
        dz_on=plant.dead_zone is not None, dz=dz, n_in=int(plant.n_in),
        n_meas=int(plant.n_meas),
        rotor=np.array([plant._cx, plant._cy, plant._cz], dtype=_F),
        binv=np.array(plant._binv, dtype=_F), thrust=float(plant.thrust),
        k_thrust=float(v.k_thrust), fmin=float(plant._fmin), fmax=float(plant._fmax),
        tau_up=float(v.tau_up), tau_down=float(v.tau_down),
        ev_time=_a([e.time for e in evs]), ev_J=ev_J, ev_Ji=ev_Ji,
        dist_kind=np.array([kinds[d.type] for d in dist], dtype=np.int64), dist_vec=dvec,
        dist_omega=_a([d.omega for d in dist]), dist_phase=_a([d.phase for d in dist]),
        dist_t0=_a([d.t0 for d in dist]), dist_dur=_a([d.duration for d in dist]),
        noise=_noise_rows(plant, n),
        angle_noise_on=bool(np.any(o.angle_noise > 0)),
        gyro_noise_on=bool(np.any(o.gyro_noise > 0)),
        gyro_bias_on=bool(np.any(o.gyro_bias != 0)),
        angle_noise=_a(o.angle_noise, 3), gyro_noise=_a(o.gyro_noise, 3),
        gyro_bias=_a(o.gyro_bias, 3))
    x = np.zeros(10)
    x[:len(plant._x)] = plant._x
    S = PlantS(x=x, wcmd=_a(plant._wcmd, 4), last_cmd=_a(plant._last_cmd, 3),
               in_fifo=np.zeros((max(P.n_in, 1), 3)), meas_hist=np.zeros((P.n_meas + 1, 6)),
               meas=np.zeros(6), applied=_a(plant._applied, 3), tau=np.zeros(3),
               J=_a(plant._J, 9), Ji=_a(plant._Ji, 9), work=np.zeros((3, 3)),
               f=np.array([plant.t, plant._t_mid]),
               i=np.array([plant.k, 0, 0, plant.rejected_commands, 0], dtype=np.int64))
    return P, S


def _pid(ctrl):
    c = PidC(att_p=_a(ctrl._ap, 3), att_ff=_a(ctrl._aff, 3), rate_max=_a(ctrl._rmax, 3),
             rate_p=_a(ctrl._kp, 3), rate_i=_a(ctrl._ki, 3), rate_d=_a(ctrl._kd, 3),
             rate_ff=_a(ctrl._kff, 3), rate_i_limit=_a(ctrl._ilim, 3), lp=float(ctrl._lp),
             dt=float(ctrl.dt))
    s = PidS(i=_a(ctrl._i, 3), wf=np.zeros(3), wf_new=np.zeros(3), i_new=np.zeros(3),
             sat_dir=np.array(ctrl._sat_dir, dtype=np.int64), wsp=np.zeros(3), w=np.zeros(3),
             f=np.zeros(1))
    return c, s


def _adaptive(ctrl):
    from fo_control_ros.control import ASC, FODSAC, SAC
    nc, m = ctrl._nc, 3 * ctrl._nc
    asc = type(ctrl) is ASC
    sac = type(ctrl) is SAC
    z12, z312 = np.zeros(12), np.zeros((3, 12))
    if sac:
        sgp, sgi, ssg, sbd = (_a(x, 12) for x in (ctrl._GP, ctrl._GI, ctrl._SG, ctrl._BD))
        spb = _a(ctrl._PB[:, 0], 3) if ctrl._PB is not None else np.zeros(3)
        sk0 = np.array(ctrl._K0, dtype=_F)
    else:
        sgp, sgi, ssg, sbd, spb, sk0 = z12, z12, z12, z12, np.zeros(3), z312
    ff = np.zeros(nc, dtype=np.bool_)
    for i in (ctrl._ff or ()):
        ff[i] = True
    pf = ctrl._pfc if ctrl._has_pfc else None
    pfc = [(p._a, p._b, p.s0, p.gain) for p in pf] if pf is not None else [(0.0,) * 4] * 3
    pfc = np.array(pfc, dtype=_F).T
    rho, coef, w, lead, integ = np.zeros(0), np.zeros((0, 2)), np.zeros(2), 0.0, 0
    int_b = np.zeros(m, dtype=np.bool_)      # FO-DSAC's entries integrated at order 1 (K_Ib)
    if type(ctrl) is FODSAC:
        mem = ctrl._rl.memory
        rho, coef = _a(mem.rho[:, 0]), np.array(mem.coef, dtype=_F).reshape(-1, 2)
        w, lead, integ = _a(mem.w_local[0], 2), float(ctrl._rl._lead_plain(1)), 1
        for i in ctrl._int_idx:
            int_b[i] = True
    ref = asc and ctrl._pfc_star is not None
    c = AdaptC(
        variant=2 if sac else (1 if asc else 0), nc=int(nc), dt=float(ctrl.dt), integrator=integ,
        gp=_a(ctrl._gp, m), gi=_a(ctrl._gi, m), sig=_a(ctrl._sig, m), k0=_a(ctrl._k0, m),
        bnd=_a(ctrl._bnd, m), em=_a(ctrl._em, m), kt=_a(ctrl._kt, m),
        pb=_a(ctrl._pb, m) if ctrl._clip_p else np.zeros(m),
        dead_band=_a(ctrl._db, 3), freeze=float(ctrl._freeze), robust=bool(ctrl._robust),
        adapt_on=bool(ctrl._adapt_on), clip_p=bool(ctrl._clip_p), out_sum=bool(ctrl._out_sum),
        ff=ff, any_ff=bool(ff.any()), has_pfc=bool(ctrl._has_pfc), pfc_a=pfc[0].copy(),
        pfc_b=pfc[1].copy(), pfc_s0=pfc[2].copy(), pfc_D=pfc[3].copy(), pfc_ref=bool(ref),
        T=_a(ctrl._T, 3) if asc else np.zeros(3), lam=_a(ctrl._lam, 3) if asc else np.zeros(3),
        ilim=_a(ctrl._ilim, 3) if asc else np.zeros(3),
        pbnd=_a(ctrl._pbnd, 3) if asc else np.zeros(3), pbnd_on=bool(asc and ctrl._pbnd_on),
        jn=_a(ctrl._jn, 3) if asc else np.zeros(3), limit=_a(ctrl._lim, 3),
        soe_rho=rho, soe_coef=coef, soe_w=w, soe_lead=lead, int_b=int_b, sgp=sgp, sgi=sgi, ssg=ssg,
        sbd=sbd, spb=spb, sk0=sk0, clip_sac=bool(sac and ctrl._PB is not None),
        euler_out=bool(asc and ctrl._euler_out))
    z3 = np.zeros(3)
    s = AdaptS(
        kI=_a(ctrl._kI, m), acc=np.zeros(m), f_prev=np.zeros(m), wr=np.zeros(m),
        fv=np.zeros(m), kn=np.zeros(m), k=np.zeros(m), integ=np.zeros(m), r=np.zeros(m),
        H=np.zeros((len(rho), m)), pend=np.zeros((2, m)), u_prev=_a(ctrl._u_prev, 3),
        pfc=np.zeros(3), ie=z3.copy(), ie_new=z3.copy(), e_prev=z3.copy(), e_new=z3.copy(),
        us_prev=z3.copy(), us_new=z3.copy(), w_prev=z3.copy(), w_new=z3.copy(),
        pfc_star=z3.copy(), w3=z3.copy(), wb3=z3.copy(), at_lim=z3.copy(), f=np.zeros(5),
        sKI=np.array(ctrl._KI, dtype=_F) if sac else z312.copy(), sacc=z312.copy(),
        sacc_new=z312.copy(), sfp=z312.copy(), sf=z312.copy(), sKI_new=z312.copy(),
        sK=z312.copy())
    return c, s


_DUMMY = {}


def _dummies():
    """Placeholders for the law a run does not use (one compiled signature for every law)."""
    if not _DUMMY:
        from fo_control_ros.control import DSAC, PID
        _DUMMY['pid'] = _pid(PID({}, 1e-3))
        _DUMMY['adaptive'] = _adaptive(DSAC({}, 1e-3))
    return _DUMMY


# dead-zone inverse modes (BaseS.dz)
DZ_NONE, DZ_FIXED, DZ_ADAPTIVE = 0, 1, 2


def _ppf(st):
    """PpfS of stage ppf (reset), or a placeholder for None."""
    if st is None:
        return PpfS(T=1.0, k_a=0.5, m=1.0, kappa=np.ones(3), f=np.zeros(2), seen=np.zeros(3))
    pf = st.pf
    return PpfS(T=float(pf.T), k_a=float(pf.k_a), m=float(pf.m), kappa=_a(st.kappa, 3),
                f=np.zeros(2), seen=np.zeros(3))


def _dob(st):
    """DobS of stage dob (reset): kind 0 the SOE memory of a constant order (integer: none),
    kind 1 the short memory of the variable order."""
    z3 = np.zeros(3)
    if st is None:
        return DobS(kind=0, c=z3.copy(), J=np.ones(3), share=0.0, lead=0.0, rho=np.zeros(0),
                    coef=np.zeros(0), H=np.zeros((0, 3)), pend=z3.copy(), q0=1.0, h=1.0, keep=1,
                    buf=np.zeros((1, 3)), tab=np.zeros(2), dhat=z3.copy(), prev=z3.copy(),
                    i=np.zeros(3, dtype=np.int64), f=np.zeros(1))
    op = st.dob._op
    mem = op.memory
    short = op.method == 'short'
    if short:
        q0 = float(st.q['dob_order'])
        rho, coef, lead, keep = np.zeros(0), np.zeros(0), 0.0, int(mem.keep)
    else:
        q0, keep = 1.0, 1
        rho, coef, lead = _a(mem.rho[:, 0]), _a(mem.coef[:, 0]), float(op._lead_plain(1))
    return DobS(kind=int(short), c=_a(st.dob.gain, 3), J=_a(st.J, 3), share=float(st.share),
                lead=lead, rho=rho, coef=coef, H=np.zeros((len(rho), 3)), pend=z3.copy(), q0=q0,
                h=float(op.h), keep=keep, buf=np.zeros((keep, 3)), tab=np.zeros(keep + 1),
                dhat=z3.copy(), prev=z3.copy(), i=np.zeros(3, dtype=np.int64),
                f=np.array([np.nan]))


def _dz(st):
    """DzS of stage deadzone_inverse (reset); the fixed inverse is the adaptive one with its
    estimates held."""
    z3, z34 = np.zeros(3), np.zeros((3, 4))
    if st is None:
        return DzS(th=np.ones((3, 4)), lower=z34.copy(), upper=z34.copy(), gain=z34.copy(),
                   eps=np.ones(3), fc=0.0, dt=1.0, rw=0.0, bmin=0.0, elim=0.0, eband=0.0,
                   lim=z3.copy(), v=z3.copy(), s=z3.copy(), w=z34.copy(), s_f=z3.copy(),
                   w_f=z34.copy(), gr=z3.copy(), gl=z3.copy())
    z = st.dzi
    return DzS(th=np.array(st.estimates, dtype=_F), lower=np.array(z.lower, dtype=_F),
               upper=np.array(z.upper, dtype=_F), gain=np.array(z.gain, dtype=_F),
               eps=_a(z.eps, 3), fc=float(z.filter_corner), dt=float(st.dt), rw=float(st.rw),
               bmin=float(st.bmin), elim=float(st.elim), eband=float(st.eband),
               lim=_a(st.lim, 3), v=_a(st._v, 3), s=z3.copy(),
               w=z34.copy(), s_f=z3.copy(), w_f=z34.copy(), gr=z3.copy(), gl=z3.copy())


def _dither(st):
    from fo_control_ros.control.stages import DITHER_SIGNS
    return DitherS(k=0.0 if st is None else float(st.k), signs=np.array(DITHER_SIGNS, dtype=_F),
                   amp=np.zeros(3), i=np.zeros(1, dtype=np.int64))


def pack_controller(ctrl):
    """(BaseS, GyroS, PidC, PidS, AdaptC, AdaptS, n_law) of a reset controller."""
    from fo_control_ros.control import PID
    d = _dummies()
    nk = len(ctrl._keys)
    nlaw = len(ctrl._law_keys)
    st = ctrl.stages
    gb = 'gyro_bias' in st
    dz = DZ_NONE if ctrl._dzf is None and ctrl._dza is None else (
        DZ_FIXED if ctrl._dzf is not None else DZ_ADAPTIVE)
    n_stage = 3 * (gb + ('ppf' in st) + ('dob' in st) + ('dither' in st)
                   + ('body_torques' in st) + ('body_rates' in st)) + \
        (3 if dz == DZ_FIXED else 9 if dz == DZ_ADAPTIVE else 0)
    if nk != nlaw + 6 + n_stage + 2:
        raise ValueError(f'compiled core: {ctrl.NAME} diagnostics layout not covered')
    pid = type(ctrl) is PID
    B = BaseS(law=0 if pid else 1, gyro_bias=gb, ppf=ctrl._ppf is not None,
              dob=ctrl._dob is not None, dz=dz, dither=ctrl._dith is not None,
              bt=ctrl._bt is not None,
              bJ=_a(ctrl._bt.J, 3) if ctrl._bt is not None else np.ones(3),
              br=ctrl._br is not None, limit=_a(ctrl._lim, 3), rl=np.zeros(3), ly=np.zeros(3),
              v=np.zeros(3),
              s=np.zeros(3), cmd=np.zeros(3), last_u=_a(ctrl._last_u, 3), last_d=np.zeros(nk),
              faults=np.array([ctrl.faults, 0], dtype=np.int64), F=_ppf(ctrl._ppf),
              D=_dob(ctrl._dob), Z=_dz(ctrl._dzf if ctrl._dzf is not None else ctrl._dza),
              W=_dither(ctrl._dith))
    if gb:
        e = ctrl._gb.gbe
        G = GyroS(dt=float(e.dt), l1=_a(e._l1, 3), l2=_a(e._l2, 3), a_hat=np.zeros(3),
                  b_hat=_a(e._b_hat, 3), r_prev=np.zeros(3), a_new=np.zeros(3),
                  b_new=np.zeros(3), r_new=np.zeros(3), f=np.zeros(1))
    else:
        G = GyroS(dt=1e-3, l1=np.zeros(3), l2=np.zeros(3), a_hat=np.zeros(3), b_hat=np.zeros(3),
                  r_prev=np.zeros(3), a_new=np.zeros(3), b_new=np.zeros(3), r_new=np.zeros(3),
                  f=np.zeros(1))
    CP, SP = _pid(ctrl) if pid else _copy(d['pid'])
    CA, SA = _copy(d['adaptive']) if pid else _adaptive(ctrl)
    return B, G, CP, SP, CA, SA, nlaw


def _copy(cs):
    c, s = cs
    return c, type(s)(*(np.array(v) for v in s))


def _setpoints(scenario):
    sps = scenario.setpoints
    nt = max([len(s.times) for s in sps] + [1])
    kinds = np.array([{'constant': 0, 'sine': 1, 'steps': 2}[s.type] for s in sps],
                     dtype=np.int64)
    f = np.array([[s.value, s.amplitude, s.omega, s.phase, s.offset] for s in sps], dtype=_F)
    times = np.zeros((3, nt))
    values = np.zeros((3, nt))
    count = np.zeros(3, dtype=np.int64)
    for i, s in enumerate(sps):
        times[i, :len(s.times)] = s.times
        values[i, :len(s.values)] = s.values
        count[i] = len(s.times)
    return kinds, f, times, values, count


# ---- the run -----------------------------------------------------------------------------------
def warm_up() -> float:
    """Load (or compile) the compiled core in this process; the seconds it took."""
    from fo_control_ros.simulation.scenario import Scenario
    from fo_control_ros.control import PID
    t0 = time.perf_counter()
    run(Scenario(name='warm_up', duration=2e-3), PID({}, 1e-3))
    return time.perf_counter() - t0


def _prepare(scenario, controller):
    """The kernel's arguments for one run (the controller is reset) and what unpacking needs."""
    plant = scenario.build_plant()
    reference = scenario.build_reference()
    controller.reset()
    n, dt = scenario.n_steps, scenario.dt
    P, S = pack_plant(plant, n)
    B, G, CP, SP, CA, SA, nlaw = pack_controller(controller)
    rows = np.empty((n, 27))
    diag = np.empty((n, len(controller._keys)))
    RC = np.array(reference._coef, dtype=_F)
    args = (n, float(dt), *_setpoints(scenario), RC, P, S, B, G, CP, SP, CA, SA, nlaw, rows, diag)
    return args, plant


def _fly(args):
    from fo_control_ros.simulation import kernels
    return kernels.fly(*args)


def _result(scenario, controller, name, args, plant, rejected) -> RunResult:
    n, dt = scenario.n_steps, scenario.dt
    B, rows, diag = args[10], args[-2], args[-1]
    assert type(B) is BaseS
    hist = {}
    accepted = B.faults[1] != 0
    D = np.ascontiguousarray(diag.T)          # one pass; each history is then a row of it
    for j, key in enumerate(controller._keys):
        if accepted or key in ('faults', 'fault'):
            hist[key] = D[j]
    R = rows
    return RunResult(t=np.arange(n) * dt, angles=R[:, 6:9].copy(), y_rate=R[:, 9:12].copy(),
                     x_m=R[:, 12:18].copy(), u_m=R[:, 18:21].copy(), u=R[:, 21:24].copy(),
                     diagnostics=hist, name=name or getattr(controller, 'NAME', 'controller'),
                     scenario=scenario.name, true_angles=R[:, 3:6].copy(),
                     body_rates=R[:, 0:3].copy(), applied_torque=R[:, 24:27].copy(),
                     torque_limit=plant.torque_limit.copy(),
                     meta={'dt': dt, 'rejected_commands': int(rejected),
                           'vehicle': scenario.vehicle.name, 'core': 'compiled'})


def run(scenario, controller, name=None) -> RunResult:
    """runner.run(scenario, controller, name=name) in compiled code (the caller checked
    `uncovered`)."""
    args, plant = _prepare(scenario, controller)
    return _result(scenario, controller, name, args, plant, _fly(args))


def run_many(runs, threads=None) -> list:
    """run() of every (scenario, controller, name) in `runs`, in that order, each the same
    RunResult as alone (the caller checked `uncovered` for each). The kernel releases the GIL, so
    `threads` of them fly at once in this process (default: the CPUs this process may use); the
    packing and unpacking around them stay on the calling thread. The controllers must be
    distinct objects."""
    import os
    from concurrent.futures import ThreadPoolExecutor
    runs = list(runs)
    if len({id(c) for _, c, _ in runs}) != len(runs):
        raise ValueError('compiled.run_many: one controller object per run')
    if threads is None:
        threads = len(os.sched_getaffinity(0))
    threads = max(1, min(int(threads), len(runs)))
    prepared = [_prepare(s, c) for s, c, _ in runs]
    if threads == 1:
        rejected = [_fly(a) for a, _ in prepared]
    else:
        with ThreadPoolExecutor(threads) as ex:
            rejected = list(ex.map(_fly, [a for a, _ in prepared]))
    return [_result(s, c, nm, a, p, rj)
            for (s, c, nm), (a, p), rj in zip(runs, prepared, rejected)]


__all__ = ['COVERED', 'CompiledFallback', 'run', 'run_many', 'uncovered', 'warm_up']
