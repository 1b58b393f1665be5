"""Controllers (ROS-free): SAC, DSAC, FO-DSAC, ASC, a PX4-structure PID; one interface (base.py).

    ctrl = make_controller('dsac')                 # parameters from config/dsac.yaml
    ctrl = make_controller('asc', {'T': 0.1})      # file values, then these overrides
    out = ctrl.step(t, y, y_rate, x_m, u_m)        # out.u (3,) torque N m, out.diagnostics dict
    ctrl.set_param('gamma_i_e', [50.0] * 3)         # next step; ValueError naming name and range
    ctrl.reset()

Inputs: y Euler angles (3,), y_rate Euler-angle rates (3,), x_m (6,) = (y_m[0:3], y_m_dot[0:3]),
u_m (3,). Classes: CONTROLLERS[name] with NAME, PARAMS (tuple of base.ParamSpec); construction
validates every parameter; a non-finite input is rejected (output held, fault counted).

Diagnostics (flat dict str -> float, <axis> in roll, pitch, yaw), every controller:
    u.<axis>        torque the controller asked for, after saturation (N m)
    sat.<axis>      1.0 if that axis saturated at torque_limit this sample
    e.<axis>        angle tracking error y_m - a (rad)
    e_a.<axis>      error the law uses: augmented y_m - (y + y_f) (DSAC family), angle error (PID)
    y_f.<axis>      PFC output (0 without a PFC)
    faults          non-finite inputs (or a non-finite law) rejected since reset()
    fault           1.0 on a held sample, else 0.0
    stages (control/stages.py): gyro_bias.<axis>, ppf_e.<axis>, dob.<axis>, dz_inv.<axis> (the
    fixed dead-zone inverse), dz_v.<axis>, dz_br.<axis>, dz_bl.<axis> (the adaptive one),
    dz_dither.<axis>
DSAC, FO-DSAC, ASC, SAC (decentralised entries):
    K_e.<axis> K_x.<axis> K_xd.<axis> K_u.<axis>       total gains K = K_P + K_I on e_a, y_m,
                                                       y_m_dot, u_m
    K_Ie.<axis> K_Ix.<axis> K_Ixd.<axis> K_Iu.<axis>   their integral (adaptive-state) parts
    proj.<axis>     1.0 if a gain projection/clip acted on that axis this sample
ASC adds K_s.<axis>, K_Is.<axis> (gain on psi), psi.<axis> (macro-variable), s.<axis> (residual).
SAC adds every entry of the total gain matrices K_e[i,j] (3x3), K_x[i,j] (3x6), K_u[i,j] (3x3)
and K_norm (Frobenius norm of K).
PID adds rate_sp.<axis> (body-rate setpoint, rad/s), rate_err.<axis>, i.<axis> (integrator, N m).
"""
import os

import yaml

from fo_control_ros.control.asc import ASC
from fo_control_ros.control.base import AXES, ControlOutput, Controller, ParamSpec
from fo_control_ros.control.dsac import DSAC, FODSAC
from fo_control_ros.control.pid import PID
from fo_control_ros.control.sac import SAC

CONTROLLERS = {'asc': ASC, 'dsac': DSAC, 'fodsac': FODSAC, 'sac': SAC, 'pid': PID}


def controller_class(name: str):
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise ValueError(
            f'controller {name!r} unknown; accepted: {", ".join(CONTROLLERS)}') from None


# the node-name keys a controller parameter file may use (rcl's wildcard form applies in any
# namespace)
NODE_KEYS = ('/**/controller', 'controller', '/controller')


def load_params(name: str, path: str | None = None) -> dict:
    """The effective parameters of config/NAME.yaml or `path` (ROS parameter file:
    /**/controller: ros__parameters: ..., or controller:), without the node-level key
    'algorithm': the defaults of the controller with the file's stages, then the file's values
    (the shipped files set only those that differ from the defaults), earlier stage flags
    translated (control/stages.py). ValueError naming the file and key if malformed."""
    cls = controller_class(name)
    if path is None:
        from fo_control_ros.paths import share_path
        path = share_path('config', f'{name}.yaml')
    with open(path) as f:
        data = yaml.safe_load(f)
    sections = [data[k]['ros__parameters'] for k in NODE_KEYS
                if isinstance(data, dict) and isinstance(data.get(k), dict)
                and isinstance(data[k].get('ros__parameters'), dict)]
    if not sections:
        raise ValueError(f'{path}: expected the ROS parameter layout '
                         '/**/controller: ros__parameters: ... (or controller:)')
    params = {}
    for section in sections:
        params.update(section)
    algo = params.pop('algorithm', name)
    if algo != name:
        raise ValueError(f'{path}: algorithm = {algo!r} but the file is loaded for {name!r}')
    extra = sorted(set(params) - cls.accepted_names())
    if extra:
        raise ValueError(f'{path}: unknown parameter(s) {", ".join(extra)} for {name}')
    from fo_control_ros.control.stages import translate
    params = translate(params, name, unlisted='keep')
    out = {s.name: (list(s.default) if isinstance(s.default, list) else s.default)
           for s in cls.param_specs(tuple(params.get('stages') or ()))}
    out['stages'] = []
    out.update(params)
    return out


def make_controller(name: str, params: dict | None = None, dt: float = 1e-3,
                    defaults: str = 'file',
                    vehicle=None) -> Controller:
    """A controller by name (asc | dsac | fodsac | sac | pid). defaults='file' starts from
    config/NAME.yaml, defaults='code' from the ParamSpec defaults; `params` override either.
    `vehicle` (a models.vehicle.Vehicle, a vehicle name or YAML path; None: the Iris) is the
    vehicle the controller flies: with `scaling: vehicle` (the shipped files) the normalised values
    are turned into physical ones for it (Controller.physical())."""
    cls = controller_class(name)
    base = {}
    if defaults == 'file':
        from fo_control_ros.paths import share_path
        if os.path.isfile(share_path('config', f'{name}.yaml')):
            base = load_params(name)
    elif defaults != 'code':
        raise ValueError(f"defaults = {defaults!r} refused; accepted: 'file', 'code'")
    from fo_control_ros.control.stages import overlay
    return cls(overlay(base, dict(params or {}), name), dt=dt, vehicle=vehicle)


__all__ = ['ASC', 'AXES', 'CONTROLLERS', 'ControlOutput', 'Controller', 'DSAC', 'FODSAC', 'PID',
           'ParamSpec', 'SAC',
           'controller_class', 'load_params', 'make_controller']


# the controller node's own settings (input timeout, hold, trigger): not a controller's parameters
NODE_FILE = 'controller_node.yaml'


def shipped_files() -> list:
    """(algorithm, path) of every shipped controller parameter file: config/*.yaml with a
    /**/controller section that names an algorithm, config/controller_node.yaml excepted."""
    import glob
    from fo_control_ros.paths import share_path
    out = []
    for path in sorted(glob.glob(share_path('config', '*.yaml'))):
        if os.path.basename(path) == NODE_FILE:
            continue
        with open(path) as f:
            data = yaml.safe_load(f)
        sec = data.get('/**/controller') if isinstance(data, dict) else None
        if isinstance(sec, dict) and 'algorithm' in (sec.get('ros__parameters') or {}):
            out.append((sec['ros__parameters']['algorithm'], path))
    return out
