"""Variants: named configuration overlays on a controller's file (robustness table, campaigns).

A variant is 'controller[@file][+overlay...]' (parse_variant): the controller's shipped file
(config/<controller>.yaml), or another parameter file of it, then each named overlay of OVERLAYS
in turn, then the cell's own overrides. An overlay is a parameter dict (or a function of the
controller giving one, where the values or their validity depend on it).
"""


def variant_params(controller, params_file=None, options=(), params=None):
    """The parameters of a variant, layer by layer: the controller's file, the variant's file
    (stacked on it), the options, the overrides; an option may tune a stage that another switches
    on ('delay' with or without 'adzi'). Campaign controller entries are built the same way."""
    from fo_control_ros.control import load_params
    from fo_control_ros.control.stages import overlay, translate
    out = load_params(controller)
    layers = [load_params(controller, params_file_path(params_file))] if params_file else []
    layers += [option_params(controller, opt) for opt in options or ()]
    layers.append(params or {})
    for layer in layers:
        out = overlay(out, layer, controller, unlisted='keep')
    return translate(out, controller, unlisted='drop')


def build_controller(spec, scenario):
    """The controller of a cell: variant_params, built for the vehicle the scenario flies (the
    nominal vehicle, not the perturbed plant)."""
    from fo_control_ros.control import make_controller
    from fo_control_ros.models.vehicle import load_vehicle
    params = variant_params(spec['controller'], spec.get('params_file'), spec.get('options'),
                            spec.get('params'))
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


def _paper_inverse():
    from fo_control_ros.control.stages import DeadZoneInverse
    p = {s.name: s.default for s in DeadZoneInverse.PARAMS}
    p['deadzone_adaptive'] = True
    return _fresh(p)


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


def frozen_params(controller):
    """The 'frozen' overlay: adaptation frozen at the initial gains (the ablation of the
    adaptive laws). The controller's own switch when it has one (`adapt: false`), else every
    adaptation rate Gamma and leak sigma at zero, so K = K_I(0) for the whole run."""
    from fo_control_ros.control import controller_class
    specs = {s.name: s for s in controller_class(controller).PARAMS}
    if 'adapt' in specs:
        return {'adapt': False}
    out = {n: ([0.0] * len(s.default) if isinstance(s.default, list) else 0.0)
           for n, s in specs.items() if n.startswith(('gamma_', 'sigma_'))}
    if not out:
        raise ValueError(f"overlay 'frozen' is for the adaptive controllers (asc, dsac, fodsac, "
                         f'sac), not {controller!r}')
    return out


# overlay name -> parameter overrides (control/options.py; components in fo_control_ros/robust/)
OVERLAYS = {
    'dob': lambda c: {'dob': 'integer'},                # disturbance observer, integer order
    'fodob': lambda c: {'dob': 'fractional'},           # fractional order 0.9
    'vodob': lambda c: {'dob': 'variable'},             # variable order 1 -> 0.9
    # adaptive smooth dead-zone inverse with source 003's update (the stage's defaults)
    'adzi': lambda c: _paper_inverse(),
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
    # the ablation: adaptation frozen at the initial gains
    'frozen': frozen_params,
}
# the name the variant strings and older callers use
VARIANT_OPTIONS = OVERLAYS


def option_params(controller, option):
    try:
        make = OVERLAYS[option]
    except KeyError:
        raise ValueError(f'option {option!r} unknown; accepted: '
                         f'{", ".join(OVERLAYS)}') from None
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
