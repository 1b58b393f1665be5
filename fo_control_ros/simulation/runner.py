"""Offline closed loop: plant + reference model + controller at a fixed step (1 kHz default), no
ROS.

The step order is the closed-loop core's (control/loop.py; the ROS lockstep loop and the MAVLink
host run the same core, so a lockstep ROS run equals this run to 1e-6 rad). At step k = 0 .. N-1,
t_k = k dt: reference (u_m = scenario.setpoint(t_k), x_m) -> measurement (angles, Euler-angle
rates) -> controller -> plant (t_k -> t_{k+1}, RK4, actuators) and reference (ZOH exact); recorded:
t_k, y, y_rate, x_m, u_m, u, the diagnostics and the true state at t_k, the applied torque.

N = round(duration / dt). The controller is reset() first; the plant starts at the scenario's
initial state, the reference at zero. If the scenario asks for the dead-zone inverse, the host
applies it (Scenario.host_controller).

A host with a slower control rate (the MAVLink loop, control_rate < 1/dt) runs the same order at
the control step dtc = n_sub dt: the command is held over n_sub plant steps (or handed to `drive`,
e.g. the autopilot's rate loop in body_rate mode), the reference model steps with dtc.
"""
import numpy as np

from fo_control_ros.control.loop import ClosedLoop, setpoint_floats
from fo_control_ros.result import RunResult  # noqa: F401  (the runner's result type)
from fo_control_ros.simulation.scenario import Scenario

AXES = ('roll', 'pitch', 'yaw')


def _fill_histories(diag: dict, segments, n: int) -> dict:
    """Write [(keys, first step, values)] into diag: name -> (n,) float array, NaN where a key was
    absent. `values` holds the rows one after the other (len(keys) values per step). Values that
    are not numbers (strings, arrays) are not recorded as histories."""
    for keys, k0, flat in segments:
        m = len(keys)
        if not m:
            continue
        rows = len(flat) // m
        try:
            cols = np.array(flat, dtype=float).reshape(rows, m).T
        except (TypeError, ValueError):
            cols = []
            for j in range(m):
                try:
                    cols.append(np.array(flat[j::m], dtype=float))
                except (TypeError, ValueError):
                    cols.append(None)
        for key, col in zip(keys, cols):
            if col is None or col.ndim != 1:
                continue
            h = diag.get(key)
            if h is None:
                h = diag[key] = np.full(n, np.nan)
            h[k0:k0 + rows] = col
    return diag


# steps between conversions of the recorded rows to arrays (bounded memory, cache-warm)
CHUNK = 1000


CORES = ('python', 'compiled', 'auto')


def run(scenario, controller, progress=False, name: str | None = None,
        control_rate: float | None = None,
        drive=None, core: str = 'python') -> RunResult:
    """Fly `controller` through `scenario` (see the module docstring for the exact step order).

    Parameters
    ----------
    scenario : simulation.scenario.Scenario
        Plant, reference, setpoints, duration and host settings.
    controller : control.base.Controller
        Built with dt = 1 / control_rate (the scenario's dt by default).
    progress : bool
        Show a tqdm progress bar.
    name : str, optional
        Name of the run (default: the controller's NAME).
    control_rate : float, optional
        Control rate in Hz if slower than the plant's; must divide it.
    drive : callable, optional
        drive(plant) -> step(command, n_sub): what turns a command into n_sub plant steps
        (default: the command is the torque, held).
    core : str
        'python' (default): this module's loop, the reference. 'compiled': the numba core of
        simulation/compiled.py, the same trajectory; a configuration it does not cover is flown
        here after a CompiledFallback warning naming why. 'auto': compiled where covered, else
        here without a warning. result.meta['core'] says which one flew.

    Returns
    -------
    RunResult
        One row per control step.

    The loop runs on plain floats (control/loop.py): the same floats that measure() /
    euler_rates / setpoint() / x_m / step() carry in arrays, so the result is the one of the
    array-based step order."""
    if core not in CORES:
        raise ValueError(f'core = {core!r} refused; accepted: {", ".join(CORES)}')
    if core != 'python':
        from fo_control_ros.simulation import compiled
        why = compiled.uncovered(scenario, controller, control_rate, drive)
        if why is None:
            return compiled.run(scenario, controller, name)
        if core == 'compiled':
            import warnings
            warnings.warn(f'compiled core: {why} is not covered; the Python path flies '
                          f'{scenario.name}/{getattr(controller, "NAME", "controller")}',
                          compiled.CompiledFallback, stacklevel=2)
    if drive is not None or (control_rate is not None
                             and abs(control_rate * scenario.dt - 1.0) > 1e-9):
        return _run_held(scenario, controller, control_rate or 1.0 / scenario.dt, drive, name)
    plant = scenario.build_plant()
    reference = scenario.build_reference()
    loop = ClosedLoop(scenario.host_controller(controller, plant), reference,
                      _setpoint(scenario), plant)
    loop.reset()
    n, dt = scenario.n_steps, scenario.dt
    t = np.arange(n) * dt            # t_k = k dt (the same float as k * dt below)
    state, applied, step = plant.state_floats, plant.applied_floats, loop.step
    nx = len(state())                # body rates, angles (, rotor speeds)
    width = nx + 21                  # one recorded row: x, y, y_rate, x_m, u_m, u, applied torque
    blocks, diag = [], {}
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=n,
                   desc=f'{scenario.name}/{name or getattr(controller, "NAME", "controller")}',
                   unit='step', unit_scale=True, leave=False, mininterval=0.5)
    for c0 in range(0, n, CHUNK):
        # this chunk's rows, flat (list += list is the cheapest way to collect floats in CPython)
        F = []
        segments, seg_keys, D = [], None, None
        for k in range(c0, min(n, c0 + CHUNK)):
            F += state()                             # true state at t_k
            yl, yr, xm, um, u, keys, vals = step(k * dt)
            F += yl
            F += yr
            F += xm
            F += um
            F += u
            F += applied()
            # diagnostics: values per run of steps with the same keys
            if keys is not seg_keys and keys != seg_keys:
                D = []
                segments.append((keys, k, D))
            seg_keys = keys
            D += vals
        blocks.append(np.array(F, dtype=float).reshape(-1, width))
        _fill_histories(diag, segments, n)
        if bar is not None:
            bar.update(len(F) // width)
    if bar is not None:
        bar.close()
    R = np.concatenate(blocks) if blocks else np.zeros((0, width))
    X = R[:, 0:6]
    Y, YR, XM, UM, U, TQ = (R[:, nx + a:nx + b].copy() for a,
                            b in ((0, 3), (3, 6), (6, 12), (12, 15), (15, 18),
                                                                  (18, 21)))
    return RunResult(t=t, angles=Y, y_rate=YR, x_m=XM, u_m=UM, u=U, diagnostics=diag,
                     name=name or getattr(controller, 'NAME', 'controller'),
                     scenario=scenario.name,
                     true_angles=X[:, 3:6].copy(), body_rates=X[:, 0:3].copy(), applied_torque=TQ,
                     torque_limit=plant.torque_limit.copy(),
                     meta={'dt': dt, 'rejected_commands': plant.rejected_commands,
                           'vehicle': scenario.vehicle.name, 'core': 'python'})


def run_batch(runs, core: str = 'auto', threads: int | None = None) -> list:
    """run(scenario, controller, name=name, core=core) of every (scenario, controller, name) in
    `runs`, in order, each the same RunResult as alone. The runs the compiled core covers fly
    together (compiled.run_many: `threads` at once in this process); the others one after the
    other here, after them. A run that raises is returned as its exception, in its place, so one
    bad run does not cost the batch."""
    if core not in CORES:
        raise ValueError(f'core = {core!r} refused; accepted: {", ".join(CORES)}')
    runs = list(runs)
    out = [None] * len(runs)
    fast = []
    if core != 'python':
        from fo_control_ros.simulation import compiled
        for i, (scenario, controller, _) in enumerate(runs):
            if compiled.uncovered(scenario, controller) is None:
                fast.append(i)
        if fast:
            try:
                done = compiled.run_many([runs[i] for i in fast], threads)
            except Exception:           # find which: alone, each run raises its own error
                done = None
            if done is None:
                fast = []
            else:
                for i, r in zip(fast, done):
                    out[i] = r
    for i, (scenario, controller, name) in enumerate(runs):
        if out[i] is None:
            try:
                out[i] = run(scenario, controller, name=name, core=core)
            except Exception as exc:  # returned in its place: the caller reports it per run
                out[i] = exc
    return out


def _setpoint(scenario):
    """The scenario's setpoint as floats: its per-axis functions directly, unless a subclass or
    the instance replaces setpoint()."""
    if type(scenario).setpoint is Scenario.setpoint and 'setpoint' not in vars(scenario):
        return setpoint_floats(None, scenario.setpoints)
    return setpoint_floats(scenario.setpoint)


def _run_held(scenario, controller, control_rate, drive, name) -> RunResult:
    """run() at a control step of n_sub plant steps (the step order of the module docstring)."""
    plant = scenario.build_plant()
    n_sub = int(round(1.0 / (control_rate * plant.dt)))
    if n_sub < 1 or abs(n_sub * plant.dt * control_rate - 1.0) > 1e-9:
        raise ValueError(
            f'control_rate {control_rate:g} Hz must divide the plant rate {1 / plant.dt:g} Hz')
    dtc = n_sub * plant.dt
    reference = scenario.build_reference(dtc)
    loop = ClosedLoop(scenario.host_controller(controller, plant), reference,
                      _setpoint(scenario), plant, n_sub=n_sub, drive=drive)
    loop.reset()
    n = int(round(scenario.duration / dtc))
    rows, diag = [], []
    for k in range(n):
        true = plant.state_floats()[0:6]
        yl, yr, xm, um, u, keys, vals = loop.step(k * dtc)
        rows.append(true + yl + yr + xm + um + list(u) + list(plant.applied_floats()))
        diag.append((keys, k, vals))
    R = np.array(rows, dtype=float).reshape(-1, 27)
    hist = _fill_histories({}, diag, n)
    return RunResult(t=np.arange(n) * dtc, angles=R[:, 6:9], y_rate=R[:, 9:12], x_m=R[:, 12:18],
                     u_m=R[:, 18:21], u=R[:, 21:24], diagnostics=hist,
                     name=name or getattr(controller, 'NAME', 'controller'),
                     scenario=scenario.name,
                     true_angles=R[:, 3:6], body_rates=R[:, 0:3], applied_torque=R[:, 24:27],
                     torque_limit=plant.torque_limit.copy(),
                     meta={'dt': dtc, 'rejected_commands': plant.rejected_commands,
                           'vehicle': scenario.vehicle.name})
