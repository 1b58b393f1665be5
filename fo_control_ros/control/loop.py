"""The closed-loop core: the one step order of every host (offline runner, MAVLink host, controller
node), on plain floats.

At sample k, time t_k:

    1. reference   u_m = setpoint(t_k), x_m = reference state at t_k
    2. measurement y = measured angles, y_rate = W(y) omega (Euler-angle rates from body rates)
    3. controller  u, diagnostics = controller.step_floats(t_k, y, y_rate, x_m, u_m)
    4. actuators   u goes to the plant: held over n_sub plant steps (input delay, saturation,
                   dead zone and motor lag are the plant's), or handed to `drive`
    5. plant       t_k -> t_{k+1}; the reference model too, with u_m

A host calls the parts it runs in process and does its own I/O between them:
- the offline runner flies everything here (`step`);
- the MAVLink host gets the measurement from the vehicle: `inputs`, `control`, then (once the
  command is sent) `advance_reference`;
- the controller node gets the measurement and the reference over topics: `control` only.

Interface of the parts (float level, lists read and never modified; a compiled core keeps it):
    plant.measured() -> (angles [3], body_rates [3]); plant.advance(torque [3]);
    plant.state_floats() -> true state; plant.applied_floats() -> applied torque [3]
    reference.state() -> x_m [6]; reference.advance(u_m [3])
    controller.step_floats(t, y, y_rate, x_m, u_m) -> (u [3], keys tuple, values list); any other
    controller object is called through its public step() (arrays in, ControlOutput out).
"""
import numpy as np

from fo_control_ros.control.base import Controller
from fo_control_ros.models.kinematics import euler_rates_floats


def controller_step(controller):
    """f(t, y, y_rate, x_m, u_m) -> (u list, keys, values) for any controller: its step_floats
    when its step() is the base one, else its public step() with the arrays and the dict; None
    for a host built without a controller (its result is the empty run)."""
    if controller is None:
        return None
    if isinstance(controller, Controller) and type(controller).step is Controller.step:
        return controller.step_floats
    step = controller.step

    def generic(t, yl, yr, xm, um):
        out = step(t, np.array(yl), np.array(yr), np.array(xm), np.array(um))
        d = out.diagnostics
        return np.array(out.u, dtype=float).reshape(-1).tolist(), tuple(d), list(d.values())
    return generic


def setpoint_floats(setpoint, setpoints=None):
    """f(t) -> [u_m0, u_m1, u_m2]: the per-axis setpoint functions called directly when given
    (the same floats as setpoint(t)), else setpoint(t) as floats."""
    if setpoints is not None:
        s0, s1, s2 = setpoints
        return lambda t: [float(s0(t)), float(s1(t)), float(s2(t))]
    return lambda t: np.asarray(setpoint(t), dtype=float).reshape(3).tolist()


class ClosedLoop:
    """The step order of the module docstring for one controller, with the parts a host runs in
    process (plant, reference and setpoint are optional). `n_sub`: plant steps per control step;
    `drive(plant) -> f(u, n_sub)` replaces the held torque (e.g. an autopilot rate loop)."""

    def __init__(self, controller, reference=None, setpoint=None, plant=None, n_sub=1,
                 drive=None):
        self.controller = controller
        self.reference = reference
        self.plant = plant
        self.n_sub = int(n_sub)
        self.setpoint = setpoint          # f(t) -> list of 3 floats (setpoint_floats)
        self.control = controller_step(controller)
        self._drive = drive(plant) if drive is not None else None

    def reset(self):
        self.controller.reset()

    def inputs(self, t):
        """1. reference: (u_m, x_m) at t."""
        return self.setpoint(t), self.reference.state()

    def actuate(self, u):
        """4-5. the command u (list of 3 floats) to the plant for one control step."""
        if self._drive is not None:
            self._drive(np.array(u), self.n_sub)
            return
        advance = self.plant.advance
        for _ in range(self.n_sub):
            advance(list(u))               # the plant keeps its list

    def advance_reference(self, um):
        """5. the reference model t_k -> t_{k+1} with u_m."""
        self.reference.advance(um)

    def step(self, t):
        """One control step of an in-process loop: (y, y_rate, x_m, u_m, u, keys, values)."""
        um = self.setpoint(t)
        xm = self.reference.state()
        yl, wl = self.plant.measured()
        yr = euler_rates_floats(yl[0], yl[1], wl[0], wl[1], wl[2])
        u, keys, vals = self.control(t, yl, yr, xm, um)
        if self.n_sub == 1 and self._drive is None:
            self.plant.advance(list(u))
        else:
            self.actuate(u)
        self.reference.advance(um)
        return yl, yr, xm, um, u, keys, vals
