"""The one controller interface shared by the offline runner, the controller node and the MAVLink bridge.

Signals (all numpy float arrays, SI units, per axis roll, pitch, yaw):
    t       time of the sample (s); the controller runs at the fixed step `dt` it was built with
    y       measured Euler angles a = (phi, theta, psi), shape (3,)
    y_rate  measured Euler-angle rates a_dot = W(a) omega, shape (3,)
    x_m     reference-model state, channel-interleaved: (y_m[0..2], y_m_dot[0..2]), shape (6,)
    u_m     reference-model input (commanded angles), shape (3,)
    u       body torque command (N m), shape (3,)
"""
from dataclasses import dataclass, field
from typing import Any, Dict, Mapping

import numpy as np


@dataclass(frozen=True)
class ParamSpec:
    """A tunable parameter: nodes declare it as a ROS parameter with this range and description."""
    name: str
    default: Any
    description: str
    lo: float | None = None          # inclusive bounds for numbers (each element for lists)
    hi: float | None = None
    choices: tuple | None = None     # allowed values for strings
    runtime: bool = True             # may change while running (takes effect on the next step)


@dataclass
class ControlOutput:
    u: np.ndarray
    # Flat name -> float (or short 1-D array) map: augmented error e_a, PFC output y_f, every adaptive
    # gain, saturation/projection flags, fault counters. Nodes publish it, bags record it.
    diagnostics: Dict[str, Any] = field(default_factory=dict)


class Controller:
    """Base class. Subclasses define NAME, PARAMS (tuple of ParamSpec) and _step()."""
    NAME = 'base'
    PARAMS: tuple = ()

    def __init__(self, params: Mapping[str, Any] | None = None, dt: float = 1e-3):
        raise TypeError('Controller is abstract')  # subclasses implement construction + validation

    def reset(self) -> None:
        raise TypeError('Controller is abstract')

    def step(self, t: float, y, y_rate, x_m, u_m) -> ControlOutput:
        raise TypeError('Controller is abstract')

    def set_param(self, name: str, value: Any) -> None:
        """Change one parameter at run time; ValueError naming the parameter and its range if refused."""
        raise TypeError('Controller is abstract')
