"""One cell of the robustness table as a pure function: evaluate_cell(spec) -> record.

A spec is a plain dict (picklable, JSON-able) so any engine can map it (concurrent.futures here,
a Dask campaign later):

    controller   asc | dsac | fodsac | sac | pid (parameters from config/<controller>.yaml)
    params_file  another parameter file of that controller, optional: a name of config/ (e.g.
                 'asc_actuators') or a path; variant 'asc@asc_actuators' (parse_variant)
    options      list of option names of VARIANT_OPTIONS (e.g. ['dob']); variant = '+'.join
    params       extra parameter overrides (normalised values), optional
    model        'ideal' | 'full' actuator model
    maneuver     'thesis' | 'hard'
    perturbation name (key of PERTURBATIONS, or 'a&b' for a combination)
    duration     s; t_from (s, metrics window start)
    dt           s (default 1e-3)
    peak_u       [3] peak |u| of the nominal run (needed by the dead_zone perturbation)

The record: controller, variant, model, maneuver, perturbation, combined, rms [3], ratio (None
here; the table fills it from the nominal record), max_abs_e, saturated (fraction of samples
with some axis at the vehicle's torque limit), diverged, gain_slope, estimate_slope (the same
measure of the dead-zone inverse's break-point estimates; 0 without them), peak_u [3], wall (s).
"""
import math
import time
from dataclasses import replace

import numpy as np

# perturbation name -> (description, family); the family keeps combinations meaningful
PERTURBATIONS = {
    'nominal': ('nominal Iris', 'none'),
    'inertia_x0.5': ('true inertia 0.5 J', 'inertia'),
    'inertia_x2': ('true inertia 2 J', 'inertia'),
    'motor_lag_x2': ('motor time constants x2 (full model only acts)', 'lag'),
    'input_delay_10ms': ('input delay 10 ms', 'delay'),
    'input_delay_20ms': ('input delay 20 ms', 'delay'),
    'input_delay_30ms': ('input delay 30 ms', 'delay'),
    'dead_zone': (
        'asymmetric dead zone, break points 20 % / -50 % of nominal peak |u|, slopes 1.05',
        'dead_zone'),
    'gyro_noise_bias': ('gyro noise 0.02 rad/s per sample, bias (0.01, -0.01, 0.005) rad/s',
                        'sensor'),
    'ref_freq_x2': ('reference frequencies x2', 'freq'),
    'ref_freq_x3': ('reference frequencies x3', 'freq'),
    'hand_push': ('extra hand pushes (pulses of 25-35 % of the torque limit)', 'push'),
    'crazyflie': ('Crazyflie vehicle, same references (ratio to the Iris nominal)', 'vehicle'),
}
SINGLE = tuple(k for k in PERTURBATIONS if k != 'nominal')
# the corner of the delay and lag envelope the adaptive controllers are designed for (30 ms, twice
# the motor lag): the table flies it on the full actuator model whatever the worst pairs are
ENVELOPE_CORNER = 'input_delay_30ms&motor_lag_x2'
# rad: a max |e| above this (or a non-finite state) counts as diverged
DIVERGED_ERROR = 1.0


def _thesis_setpoint(k):
    return {'roll': {'type': 'sine', 'amplitude': 0.3, 'omega': 0.5 * k},
            'pitch': {'type': 'sine', 'amplitude': 0.3, 'omega': 0.5 * k, 'phase': 1.0},
            'yaw': 0.6}


def _hard_setpoint(k, duration):
    """Steps and faster sines (sim/scenarios/hard_maneuver.yaml); k scales the frequencies."""
    period = 4.0 / k
    times = [0.0] + [1.0 + i * period / 2 for i in range(int(duration * k / 2) + 1)]
    vals = [0.0] + [0.35 * (1 if i % 2 == 0 else -1) for i in range(len(times) - 1)]
    return {'roll': {'type': 'steps', 'times': times, 'values': vals},
            'pitch': {'type': 'sine', 'amplitude': 0.3, 'omega': 2.0 * k, 'phase': 0.5},
            'yaw': {'type': 'sine', 'amplitude': 0.4, 'omega': 1.0 * k}}


def _push_scale(vehicle):
    """Per-axis torque of a push of 'one Iris torque limit' on this vehicle: the Iris limit times
    J / J_iris, i.e. the same angular acceleration (the Crazyflie's limit is 6x the Iris's in
    angular acceleration; a push of a fraction of its own limit would be a 6x harder push)."""
    from fo_control_ros.models.vehicle import load_vehicle
    iris = load_vehicle('iris')
    return [float(L * j / ji) for L, j, ji in zip(iris.torque_limit, np.diag(vehicle.inertia),
                                                  np.diag(iris.inertia))]


def _pushes(vehicle, t0, frac=(0.5, 0.4, 0.4)):
    """Hand pushes as 0.2 s pulses: fractions of the Iris torque limit, in angular acceleration."""
    L = _push_scale(vehicle)
    return [{'type': 'pulse', 'torque': [frac[0] * L[0], 0.0, 0.0], 't0': t0, 'duration': 0.2},
            {'type': 'pulse', 'torque': [0.0, -frac[1] * L[1], frac[2] * L[2]], 't0': t0 + 1.5,
             'duration': 0.2}]


def build_scenario(spec):
    """The Scenario of a cell spec (see the module docstring)."""
    from fo_control_ros.models.vehicle import load_vehicle
    from fo_control_ros.simulation.scenario import scenario_from_dict
    perts = spec['perturbation'].split('&')
    for p in perts:
        if p not in PERTURBATIONS:
            raise ValueError(
                f'perturbation {p!r} unknown; accepted: {", ".join(PERTURBATIONS)} or a&b')
    duration = float(spec['duration'])
    vehicle = load_vehicle('crazyflie' if 'crazyflie' in perts else 'iris')
    k = 3.0 if 'ref_freq_x3' in perts else (2.0 if 'ref_freq_x2' in perts else 1.0)
    plant = {'actuator': spec['model'], 'disturbances': []}
    if spec['maneuver'] == 'thesis':
        setpoint = _thesis_setpoint(k)
    elif spec['maneuver'] == 'hard':
        setpoint = _hard_setpoint(k, duration)
        # the reference model bounds the angular acceleration (~2 rad/s^2 per rad), so the torque
        # share of the hard maneuver comes from rejecting pushes of 40-50 % of the torque limit
        plant['disturbances'] += _pushes(vehicle, 0.4 * duration)
    else:
        raise ValueError(f"maneuver {spec['maneuver']!r} unknown; accepted: thesis, hard")
    dt = float(spec.get('dt', 1e-3))
    for p in perts:
        if p.startswith('inertia_x'):
            plant['inertia_scale'] = float(p[len('inertia_x'):])
        elif p.startswith('input_delay_'):
            plant['input_delay'] = round(float(p[len('input_delay_'):-2]) * 1e-3 / dt) * dt
        elif p == 'dead_zone':
            peak = spec.get('peak_u')
            if peak is None:
                raise ValueError('perturbation dead_zone needs peak_u (the nominal run\'s peak '
                                 '|u| per axis)')
            plant['dead_zone'] = {'m_r': 1.05, 'm_l': 1.05, 'b_r': [0.2 * float(x) for x in peak],
                                  'b_l': [-0.5 * float(x) for x in peak]}
        elif p == 'gyro_noise_bias':
            plant.update(gyro_noise=0.02, gyro_bias=[0.01, -0.01, 0.005], seed=1)
        elif p == 'hand_push':
            plant['disturbances'] += _pushes(vehicle, 0.7 * duration, (0.35, 0.3, 0.25))
    sc = scenario_from_dict({'name': f"{spec['maneuver']}/{spec['perturbation']}",
                             'duration': duration, 'dt': dt,
                             'vehicle': vehicle.path, 'setpoint': setpoint, 'plant': plant,
                             'metrics': {'t_from': float(spec.get('t_from',
                                                                  min(5.0, duration / 2)))}})
    if 'motor_lag_x2' in perts:
        sc = replace(sc,
                     vehicle=replace(sc.vehicle, tau_up=2 * sc.vehicle.tau_up,
                                     tau_down=2 * sc.vehicle.tau_down))
    return sc


def build_controller(spec, scenario):
    """The controller of a cell: its parameter file, the variant's options, the spec's overrides,
    built for the vehicle the scenario flies (the nominal vehicle, not the perturbed plant)."""
    from fo_control_ros.control import load_params, make_controller
    from fo_control_ros.control.stages import overlay, translate
    from fo_control_ros.models.vehicle import load_vehicle
    # layer by layer: the controller's file, the variant's file, the options, the overrides; an
    # option may tune a stage that another switches on ('delay' with or without 'adzi')
    name = spec['controller']
    params = load_params(name)
    layers = [load_params(name, params_file_path(spec['params_file']))] \
        if spec.get('params_file') else []
    layers += [option_params(name, opt) for opt in spec.get('options') or ()]
    layers.append(spec.get('params') or {})
    for layer in layers:
        params = overlay(params, layer, name, unlisted='keep')
    params = translate(params, name, unlisted='drop')
    # motor_lag_x2 is a plant perturbation
    nominal_vehicle = load_vehicle(scenario.vehicle.name)
    return make_controller(spec['controller'], params, dt=scenario.dt, vehicle=nominal_vehicle,
                           defaults='code')


# The 'offset' option (docs/robustness.md, section 3d), per unit Iris inertia: Gamma_Ib = 30 J,
# |K_Ib| <= 20 % of the Iris torque limit, leak 0.05 1/s; the bias estimate at tau 0.03 s (with
# the 0.25 s one the offset integrates the estimate's lag on yaw).
OFFSET = {'gamma_i_b': [0.87, 0.87, 1.66], 'gain_bound_b': [0.57, 0.35, 0.155],
          'sigma_b': [0.05, 0.05, 0.05], 'gyro_bias_estimate': True, 'gyro_bias_tau': 0.03}


def _fresh(params):
    """A copy of an option's parameter table whose lists the caller may change."""
    return {k: list(v) if isinstance(v, list) else v for k, v in params.items()}


def offset_params(controller):
    if controller not in ('dsac', 'fodsac'):
        raise ValueError(f"option 'offset' is for dsac and fodsac (a constant regressor entry of "
                         f'their law), not {controller!r}')
    return _fresh(OFFSET)


# The 'delay' option (docs/robustness.md, section 3e): |K_P| <= 1 per unit Iris inertia on every
# entry (the torque of K_P = Gamma_P w r grows with the cube of a large error, and with 30 ms
# delay it drives an 8 Hz limit cycle), and the dead-zone update low-passed at 4.5 rad/s with
# gain 1.5 (used only with 'adzi').
DELAY = {'gain_bound_p': [1.0] * 3, 'deadzone_gain': [1.5] * 3, 'deadzone_filter': 4.5}
# ASC (sections 3g, 3k): its PFC redesigned for a 30 ms loop delay (D 0.4 rad/(N m), s0 5 rad/s per
# unit Iris inertia, checked by build_pfc against that delay; D 0.3 passes the check too but
# limit-cycles with 30 ms and twice the motor lag), with the same dead-zone update on the angle
# error alone (the rate term fed gyro noise into ASC's estimates: gyro cell 6.5x, 1.16x without
# it).
ASC_DELAY = {'pfc': 'first_order', 'pfc_D': [0.4] * 3, 'pfc_s0': [5.0] * 3,
             'nominal_loop_delay': 0.03, 'deadzone_gain': [1.5] * 3, 'deadzone_filter': 4.5,
             'deadzone_rate_weight': 0.0}


def delay_params(controller):
    if controller not in ('dsac', 'fodsac', 'sac', 'asc'):
        raise ValueError(f"option 'delay' is for the adaptive controllers (dsac, fodsac, sac, "
                         f'asc), not {controller!r}')
    return _fresh(ASC_DELAY if controller == 'asc' else DELAY)


# ASC (section 3h): the adaptation kept to the error gains K_e, K_psi, leaked toward their
# initial values at 0.1 1/s. The model-state and model-input gains of asc_actuators.yaml stay
# within 1e-2 of zero and move the nominal RMS by under 1 %, but still move by more than 1e-3 of
# themselves per second after 60 s; without the leak K_e creeps up under a persistent error
# (30 ms delay with a dead zone).
ASC_SETTLE = {'gamma_p_x': [0.0] * 6, 'gamma_i_x': [0.0] * 6, 'gamma_p_u': [0.0] * 3,
              'gamma_i_u': [0.0] * 3, 'leak_to': 'initial', 'sigma_e': [0.1] * 3,
              'sigma_s': [0.1] * 3}


def settle_params(controller):
    if controller != 'asc':
        raise ValueError(f"option 'settle' is for asc (its error gains K_e, K_psi adapt alone), "
                         f'not {controller!r}')
    return _fresh(ASC_SETTLE)


def dither_params(controller):
    """The 'dither' option (docs/robustness.md, section 3l): a square dither of the size of the
    estimated break points on the adaptive dead-zone inverse's command (with 'adzi')."""
    return {'deadzone_adaptive': True, 'deadzone_dither': 1.0}


def feedforward_params(controller):
    """The 'ff' option (docs/robustness.md, section 3f): K_Ix(0), K_Iu(0) at the model-matching
    gains of the nominal vehicle, J (A_m row 2) and J B_m[2]: u = J y_m'' makes a = y_m for the
    double integrator J a'' = u (exact for the integer-order reference model). With leak_to
    'initial' the leak pulls the gains back toward them."""
    if controller not in ('dsac', 'fodsac', 'sac'):
        raise ValueError(f"option 'ff' is for dsac, fodsac and sac (model-state and model-input "
                         f'gains of the thesis law), not {controller!r}')
    from fo_control_ros.control.base import VehicleScale
    from fo_control_ros.models.reference import A_AXIS, B_AXIS
    J = VehicleScale.of(None).inertia          # per unit Iris inertia: the reference vehicle's
    return {'k_i0_x': [float(A_AXIS[1, 0] * j) for j in J] + [float(A_AXIS[1, 1] * j) for j in J],
            'k_i0_u': [float(B_AXIS[1] * j) for j in J]}


def pfc_reference_params(controller):
    """The 'pfcref' option (docs/robustness.md, section 3i): the PFC response to the nominal
    rigid body's ideal torque on the model trajectory offsets the PFC output."""
    if controller != 'asc':
        raise ValueError(f"option 'pfcref' is for asc (pfc_reference of its law), not "
                         f'{controller!r}')
    return {'pfc_reference': True}


# option name -> parameter overrides (control/options.py; components in fo_control_ros/robust/)
VARIANT_OPTIONS = {
    'dob': lambda c: {'dob': 'integer'},                # disturbance observer, integer order
    'fodob': lambda c: {'dob': 'fractional'},           # fractional order 0.9
    'vodob': lambda c: {'dob': 'variable'},             # variable order 1 -> 0.9
    'adzi': lambda c: {'deadzone_adaptive': True},      # adaptive smooth dead-zone inverse
    # the same with a square dither spanning the estimated break points
    'dither': dither_params,
    # prescribed-performance error transformation
    'ppf': lambda c: {'ppf': True},
    # DSAC / FO-DSAC: adaptive torque offset (integral action) with a fast gyro-bias estimate
    'offset': offset_params,
    # bounded proportional gains (ASC: a PFC for 30 ms delay), low-passed dead-zone update
    'delay': delay_params,
    # DSAC / FO-DSAC / SAC: model-matching feedforward gains as the initial (and leak) gains
    'ff': feedforward_params,
    # ASC: adaptation of the error gains only, leaked toward their initial values
    'settle': settle_params,
    # ASC: the PFC output offset by the PFC response to the ideal torque of the model trajectory
    'pfcref': pfc_reference_params,
}


def option_params(controller, option):
    try:
        make = VARIANT_OPTIONS[option]
    except KeyError:
        raise ValueError(f'option {option!r} unknown; accepted: '
                         f'{", ".join(VARIANT_OPTIONS) or "none"}') from None
    return make(controller)


def variant_name(spec):
    head = spec['controller'] + (f"@{spec['params_file']}" if spec.get('params_file') else '')
    return '+'.join([head] + list(spec.get('options') or ()))


def params_file_path(name):
    """A parameter file by config/ name ('asc_actuators') or path; ValueError if it is absent."""
    import os

    from fo_control_ros.paths import share_path
    is_path = os.sep in name or name.endswith('.yaml')
    path = name if is_path else share_path('config', f'{name}.yaml')
    if not os.path.isfile(path):
        raise ValueError(f'parameter file {name!r} not found ({path}); accepted: a name of '
                         f"{share_path('config')} without .yaml, or a path to a YAML file")
    return path


def parse_variant(text):
    """'controller[@file][+option...]' -> {'controller', 'params_file', 'options'}; ValueError
    naming the unknown part."""
    from fo_control_ros.control import CONTROLLERS
    head, *options = text.split('+')
    controller, _, pfile = head.partition('@')
    if controller not in CONTROLLERS:
        raise ValueError(f'variant {text!r}: controller {controller!r} unknown; accepted: '
                         f'{", ".join(CONTROLLERS)}')
    for opt in options:
        option_params(controller, opt)
    if pfile:
        params_file_path(pfile)
    return {'controller': controller, 'params_file': pfile or None, 'options': options}


# the adaptive dead-zone inverse's break-point estimates (source 003 eq. 28): adapted online
# like the gains, reported apart from them (`estimate_slope`)
ESTIMATES = ('dz_bl', 'dz_br')


def gain_slope(t, diag, tail=0.25, prefix='K_I'):
    """Max over the integral gains K_I* (the diagnostics named `prefix`*) of the relative drift
    rate at the end of the run (1/s):
    |mean over the last `tail` of the run - mean over the `tail` before| / (tail duration) / scale,
    scale = max(|mean over the last tail|, 0.05 max |gain| over the run, 1e-12). Means over windows
    (not a line fit) so a gain that oscillates with a periodic reference but does not drift reads
    ~0; the floor keeps gains that sit near zero from dividing by ~0."""
    keys = [k for k in diag if k.startswith(prefix)]
    if not keys:
        return 0.0
    n = len(t)
    m = max(1, int(n * tail))
    if 2 * m > n:
        return float('nan')
    span = float(t[-1] - t[-m]) + float(t[1] - t[0])
    worst = 0.0
    for k in keys:
        g = diag[k]
        if not np.all(np.isfinite(g)):
            return float('inf')
        last, before = float(np.mean(g[-m:])), float(np.mean(g[-2 * m:-m]))
        scale = max(abs(last), 0.05 * float(np.max(np.abs(g))), 1e-12)
        worst = max(worst, abs(last - before) / span / scale)
    return float(worst)


def evaluate_cell(spec: dict) -> dict:
    """Fly one cell and return its record (module docstring). Pure: no files, no globals."""
    from fo_control_ros.simulation.runner import run
    t0 = time.perf_counter()
    sc = build_scenario(spec)
    ctrl = build_controller(spec, sc)
    perts = spec['perturbation'].split('&')
    rec = {'controller': spec['controller'], 'variant': variant_name(spec), 'model': spec['model'],
           'maneuver': spec['maneuver'], 'perturbation': spec['perturbation'],
           'combined': len(perts) > 1,
           'duration': sc.duration}
    with np.errstate(all='ignore'):
        r = run(sc, ctrl)
        m = r.t >= sc.t_from - 1e-9
        e = r.error[m]
        finite = bool(np.all(np.isfinite(e)))
        rms = np.sqrt(np.mean(e ** 2, axis=0)) if finite else np.full(3, np.inf)
        max_e = float(np.max(np.abs(e))) if finite else float('inf')
        lim = np.asarray(r.torque_limit, float)
        sat = float(np.mean(np.any(np.abs(r.u) >= lim * (1 - 1e-9), axis=1)))
        rec.update(rms=[float(x) for x in rms], ratio=None, max_abs_e=max_e, saturated=sat,
                   diverged=bool(not finite or max_e > DIVERGED_ERROR),
                   gain_slope=gain_slope(r.t, r.diagnostics),
                   estimate_slope=gain_slope(r.t, r.diagnostics, prefix=ESTIMATES),
                   peak_u=[float(x) for x in np.max(np.abs(r.u), axis=0)],
                   physical={k: v for k, v in ctrl.physical().items()
                             if k in ('torque_limit', 'gamma_i_e', 'k_i0_e', 'pfc_D', 'rate_p')},
                   wall=time.perf_counter() - t0)
    for k in ('rms',):
        rec[k] = [x if math.isfinite(x) else 1e9 for x in rec[k]]
    if not math.isfinite(rec['max_abs_e']):
        rec['max_abs_e'] = 1e9
    for k in ('gain_slope', 'estimate_slope'):
        if not math.isfinite(rec[k]):
            rec[k] = 1e9
    return rec
