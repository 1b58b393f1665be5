"""Controllers (ROS-free): SAC, DSAC, FO-DSAC, ASC and a PX4-structure PID, one interface (base.py).

    ctrl = make_controller('dsac')                 # parameters from config/dsac.yaml
    ctrl = make_controller('asc', {'T': 0.1})      # file values, then these overrides
    out = ctrl.step(t, y, y_rate, x_m, u_m)        # out.u (3,) torque N m, out.diagnostics {name: float}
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
        raise ValueError(f'controller {name!r} unknown; accepted: {", ".join(CONTROLLERS)}') from None


def load_params(name: str, path: str | None = None) -> dict:
    """The parameters of config/NAME.yaml (ROS parameter file: controller: ros__parameters: ...),
    without the node-level key 'algorithm'. ValueError naming the file and key if malformed."""
    cls = controller_class(name)
    if path is None:
        from fo_control_ros.paths import share_path
        path = share_path('config', f'{name}.yaml')
    with open(path) as f:
        data = yaml.safe_load(f)
    try:
        params = dict(data['controller']['ros__parameters'])
    except (TypeError, KeyError):
        raise ValueError(f'{path}: expected the ROS parameter layout controller: ros__parameters: ...') from None
    algo = params.pop('algorithm', name)
    if algo != name:
        raise ValueError(f'{path}: algorithm = {algo!r} but the file is loaded for {name!r}')
    known = {s.name for s in cls.PARAMS}
    extra = sorted(set(params) - known)
    if extra:
        raise ValueError(f'{path}: unknown parameter(s) {", ".join(extra)} for {name}')
    return params


def make_controller(name: str, params: dict | None = None, dt: float = 1e-3, defaults: str = 'file') -> Controller:
    """A controller by name (asc | dsac | fodsac | sac | pid). defaults='file' starts from
    config/NAME.yaml, defaults='code' from the ParamSpec defaults; `params` override either."""
    cls = controller_class(name)
    base = {}
    if defaults == 'file':
        from fo_control_ros.paths import share_path
        if os.path.isfile(share_path('config', f'{name}.yaml')):
            base = load_params(name)
    elif defaults != 'code':
        raise ValueError(f"defaults = {defaults!r} refused; accepted: 'file', 'code'")
    base.update(dict(params or {}))
    return cls(base, dt=dt)


__all__ = ['ASC', 'AXES', 'CONTROLLERS', 'ControlOutput', 'Controller', 'DSAC', 'FODSAC', 'PID', 'ParamSpec', 'SAC',
           'controller_class', 'load_params', 'make_controller']
