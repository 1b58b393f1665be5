"""One campaign cell: one offline run with the project's runner, reduced to one result row.

A cell spec (campaign/spec.py) is a JSON-able dict: controller algorithm and parameters, the
scenario dict after the perturbation's overrides, the metric window. `run_cell(spec)` never raises:
a failing cell comes back as a row with `error` set, so it never stops a campaign.
"""
import math
import os
import socket
import time
import traceback
from dataclasses import replace

import numpy as np

from fo_control_ros import __version__

AXES = ('roll', 'pitch', 'yaw')
# what a row always has (report and resume rely on these); metric columns are added per campaign
BASE_COLUMNS = (('cell_id', 'string'), ('campaign', 'string'), ('controller', 'string'),
                ('algorithm', 'string'),
                ('scenario', 'string'), ('perturbation', 'string'), ('group', 'string'),
                ('overrides', 'string'),
                ('repeat', 'int64'), ('seed', 'int64'), ('t_from', 'float64'),
                ('rms_max', 'float64'),
                ('sat_frac', 'float64'), ('saturated', 'bool'), ('diverged', 'bool'),
                ('finite', 'bool'),
                ('error', 'string'), ('wall_s', 'float64'), ('worker', 'string'),
                ('finished_at', 'float64'),
                ('version', 'string'), ('spec', 'string'))


def metric_columns(names) -> list:
    """Per-axis columns <name>_<axis> and one reduction <name>_max (effort: <name>_sum)."""
    cols = []
    for n in names:
        cols += [f'{n}_{a}' for a in AXES]
        if n != 'rms':
            cols.append(f'{n}_sum' if n == 'effort' else f'{n}_max')
    return cols


def build_scenario(data: dict):
    """The Scenario of a cell's scenario dict, with the campaign's scale.* keys applied."""
    from fo_control_ros.models.config import ConfigError, number
    from fo_control_ros.simulation.scenario import scenario_from_dict
    data = dict(data)
    scale = data.pop('_scale', None) or {}
    if 'frequency' in scale:
        k = number(scale['frequency'], 'scale.frequency', lo=0, lo_open=True)
        sp = {}
        for axis, v in (data.get('setpoint') or {}).items():
            if isinstance(v, dict) and v.get('type') == 'sine' and 'omega' in v:
                v = dict(v, omega=v['omega'] * k)
            elif (isinstance(v, dict) and v.get('type') == 'steps'
                  and isinstance(v.get('times'), list)):
                v = dict(v, times=[t / k for t in v['times']])
            sp[axis] = v
        data['setpoint'] = sp
    s = scenario_from_dict(data, name=str(data.get('name', 'scenario')))
    if 'motor_lag' in scale:
        k = number(scale['motor_lag'], 'scale.motor_lag', lo=0, lo_open=True)
        if s.plant_options.actuator != 'full':
            raise ConfigError('scale.motor_lag',
                              'needs plant.actuator: full (the ideal actuator has no motor lag)')
        s = replace(s, vehicle=replace(s.vehicle, tau_up=s.vehicle.tau_up * k,
                                       tau_down=s.vehicle.tau_down * k))
    return s


def build_cell(spec: dict):
    """(scenario, controller, t_from) of a cell, as the runner takes them."""
    from fo_control_ros.control import make_controller
    scenario = build_scenario(spec['scenario_data'])
    # built for the airframe it flies, as filed: a motor-lag scale perturbs the plant, not what the
    # controller is told about it
    nominal = {k: v for k, v in spec['scenario_data'].items() if k != '_scale'}
    controller = make_controller(spec['algorithm'], spec['params'], dt=scenario.dt,
                                 defaults='code',
                                 vehicle=build_scenario(nominal).vehicle)
    t_from = spec.get('t_from')
    if t_from is None:
        t_from = scenario.t_from
    return scenario, controller, float(t_from)


def run_spec(spec: dict):
    """Fly one cell: the RunResult and its metrics window start."""
    from fo_control_ros.simulation.runner import run
    scenario, controller, t_from = build_cell(spec)
    return run(scenario, controller, name=spec['controller']), t_from


def reduce_result(result, t_from, spec) -> dict:
    """Metric columns of a run, the saturation fraction and the divergence flag."""
    from fo_control_ros.simulation.metrics import compute_metrics
    m = compute_metrics(result, t_from)
    row = {}
    for n in spec['metric_names']:
        v = np.asarray(m[n], float)
        for i, a in enumerate(AXES):
            row[f'{n}_{a}'] = float(v[i])
        if n != 'rms':
            key = f'{n}_sum' if n == 'effort' else f'{n}_max'
            row[key] = float(np.sum(v) if n == 'effort' else np.max(v))
    rms = np.asarray(m['rms'], float)
    row['rms_max'] = float(np.max(rms)) if np.all(np.isfinite(rms)) else math.inf
    t = np.asarray(result.t)
    w = t >= t_from - 1e-9
    u = np.asarray(result.u)[w]
    lim = np.asarray(result.torque_limit if result.torque_limit is not None else spec[
        'params']['torque_limit'], float)
    # saturation against the flown vehicle's limit (the controller's own limit may be another one)
    row['sat_frac'] = float(np.mean(np.any(np.abs(u) >= lim * (1 - 1e-6),
                                           axis=1))) if len(u) else 0.0
    row['saturated'] = row['sat_frac'] > spec['saturated_above']
    row['finite'] = bool(m['finite'])
    max_e = float(np.max(np.abs(result.error[w]))) if m['finite'] else math.inf
    row['diverged'] = (not m['finite']) or max_e > spec['diverge_above']
    return row


def run_cell(spec: dict) -> dict:
    """The result row of one cell (never raises; `error` holds the failure)."""
    import json
    t0 = time.perf_counter()
    row = {k: spec.get(k) for k in ('cell_id', 'campaign', 'controller', 'algorithm', 'scenario',
                                    'perturbation',
                                    'group', 'repeat', 'seed')}
    row['overrides'] = json.dumps(spec.get('overrides', {}), sort_keys=True)
    row['spec'] = json.dumps(spec, sort_keys=True)
    row['version'] = __version__
    row['error'] = ''
    try:
        result, t_from = run_spec(spec)
        row['t_from'] = float(t_from)
        row.update(reduce_result(result, t_from, spec))
    except Exception as exc:  # a failing cell is a result too
        tb = traceback.extract_tb(exc.__traceback__)
        where = f' ({os.path.basename(tb[-1].filename)}:{tb[-1].lineno})' if tb else ''
        row['error'] = f'{type(exc).__name__}: {exc}{where}'
        row['diverged'] = False
    row['wall_s'] = time.perf_counter() - t0
    row['worker'] = f'{socket.gethostname()}:{os.getpid()}'
    row['finished_at'] = time.time()
    return row
