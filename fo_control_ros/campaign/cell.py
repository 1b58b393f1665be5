"""One campaign cell: one offline run with the project's runner, reduced to one result row.

A cell spec (campaign/spec.py) is a JSON-able dict: controller algorithm and parameters, the
scenario dict after the perturbation's overrides, the metric window, the closed-loop core
(`core`: auto, the default, compiled or python; simulation.runner.run). `run_cell(spec)` never
raises: a failing cell comes back as a row with `error` set, so it never stops a campaign.
"""
import os
import socket
import time
import traceback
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
                ('finite', 'bool'), ('hf_fraction', 'float64'), ('offset', 'float64'),
                ('gain_travel', 'float64'), ('gain_slope', 'float64'),
                ('estimate_slope', 'float64'), ('max_abs_e', 'float64'),
                ('peak_u_roll', 'float64'),
                ('peak_u_pitch', 'float64'), ('peak_u_yaw', 'float64'), ('physical', 'string'),
                ('error', 'string'), ('wall_s', 'float64'), ('worker', 'string'),
                ('core', 'string'),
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
    """The Scenario of a cell's scenario dict, with the campaign's scale.* keys applied
    (simulation.perturbations.apply_scale)."""
    from fo_control_ros.simulation.perturbations import apply_scale
    return apply_scale(data)


def _resolved(spec):
    """The cell's scenario dict with its named perturbations (`apply`) resolved; those relative to
    the nominal peak torque take it from the spec's `peak_u` (the engine fills it from the nominal
    cell's row) or else fly the nominal cell first (same controller, same scenario)."""
    data = spec['scenario_data']
    names = spec.get('apply')
    if not names:
        return data
    from fo_control_ros.simulation.perturbations import NEEDS_PEAK, apply_perturbations
    peak = spec.get('peak_u')
    if peak is None and any(n in NEEDS_PEAK for n in names.split('&')):
        from fo_control_ros.simulation.runner import run
        nominal = dict(spec, apply=None)
        scenario, controller, _ = build_cell(nominal)
        peak = run(scenario, controller, core=cell_core(spec)).summary(scenario.t_from)['peak_u']
    return apply_perturbations(data, names, peak)


def cell_core(spec: dict) -> str:
    """The closed-loop core a cell is flown with (runner.run's `core`)."""
    return spec.get('core', 'auto')


def build_cell(spec: dict):
    """(scenario, controller, t_from) of a cell, as the runner takes them."""
    from fo_control_ros.control import make_controller
    data = _resolved(spec)
    scenario = build_scenario(data)
    # built for the airframe it flies, as filed: a motor-lag scale perturbs the plant, not what the
    # controller is told about it
    nominal = {k: v for k, v in data.items() if k != '_scale'}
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
    return run(scenario, controller, name=spec['controller'], core=cell_core(spec)), t_from


# the controller's physical values a row keeps (the robustness table's `physical`)
PHYSICAL = ('torque_limit', 'gamma_i_e', 'k_i0_e', 'pfc_D', 'rate_p')


def reduce_result(result, t_from, spec) -> dict:
    """Metric columns of a run: the requested per-axis metrics, then the one reduction of every
    table (simulation.metrics.reduce_run): rms_max, saturation, divergence, hf_fraction, offset,
    gain_travel."""
    from fo_control_ros.simulation.metrics import compute_metrics, reduce_run
    red = reduce_run(result, t_from, diverge_above=spec['diverge_above'])
    m = compute_metrics(result, t_from, reduced=red)
    row = {}
    for n in spec['metric_names']:
        v = np.asarray(m[n], float)
        for i, a in enumerate(AXES):
            row[f'{n}_{a}'] = float(v[i])
        if n != 'rms':
            key = f'{n}_sum' if n == 'effort' else f'{n}_max'
            row[key] = float(np.sum(v) if n == 'effort' else np.max(v))
    row['rms_max'] = red['rms_max']
    row['sat_frac'] = red['saturated']
    row['saturated'] = row['sat_frac'] > spec['saturated_above']
    row['finite'] = bool(m['finite'])
    row['diverged'] = red['diverged'] or not m['finite']
    for k in ('hf_fraction', 'offset', 'gain_travel', 'gain_slope', 'estimate_slope',
              'max_abs_e'):
        row[k] = red[k]
    for a, x in zip(AXES, red['peak_u']):
        row[f'peak_u_{a}'] = x
    return row


def _plain(x):
    return x.tolist() if hasattr(x, 'tolist') else str(x)


def _head(spec: dict) -> dict:
    import json
    row = {k: spec.get(k) for k in ('cell_id', 'campaign', 'controller', 'algorithm', 'scenario',
                                    'perturbation',
                                    'group', 'repeat', 'seed')}
    row['overrides'] = json.dumps(spec.get('overrides', {}), sort_keys=True)
    row['spec'] = json.dumps(spec, sort_keys=True)
    row['version'] = __version__
    row['error'] = ''
    return row


def _failed(row, exc):
    tb = traceback.extract_tb(exc.__traceback__)
    where = f' ({os.path.basename(tb[-1].filename)}:{tb[-1].lineno})' if tb else ''
    row['error'] = f'{type(exc).__name__}: {exc}{where}'
    row['diverged'] = False


def _finish(row, spec, result, controller, t_from):
    import json
    row['core'] = result.meta['core']             # the one that flew it
    row['t_from'] = float(t_from)
    row.update(reduce_result(result, t_from, spec))
    row['physical'] = json.dumps({k: v for k, v in controller.physical().items()
                                  if k in PHYSICAL}, default=_plain)


def _stamp(row, wall):
    row['wall_s'] = wall
    row['worker'] = f'{socket.gethostname()}:{os.getpid()}'
    row['finished_at'] = time.time()
    return row


def run_cell(spec: dict) -> dict:
    """The result row of one cell (never raises; `error` holds the failure)."""
    t0 = time.perf_counter()
    row = _head(spec)
    try:
        from fo_control_ros.simulation.runner import run
        scenario, controller, t_from = build_cell(spec)
        result = run(scenario, controller, name=spec['controller'], core=cell_core(spec))
        _finish(row, spec, result, controller, t_from)
    except Exception as exc:  # a failing cell is a result too
        _failed(row, exc)
    return _stamp(row, time.perf_counter() - t0)


def run_cell_batch(specs: list, threads: int | None = None) -> list:
    """The rows of several cells in one call, in order, each the row run_cell gives it (never
    raises); a batch is the unit the engines send to a worker. The cells fly `threads` at a time
    (default: the CPUs this process may use) through simulation.runner.run_batch: those on the
    compiled core at once in this process (the kernel releases the GIL), and each group is reduced
    to rows before the next flies, so memory holds `threads` runs, not the batch. Each row's
    `wall_s` is the batch's wall time shared equally among its cells."""
    from fo_control_ros.simulation.runner import run_batch
    t0 = time.perf_counter()
    if threads is None:
        threads = len(os.sched_getaffinity(0))
    threads = max(1, int(threads))
    rows = [_head(s) for s in specs]
    todo = list(zip(rows, specs))
    for i in range(0, len(todo), threads):
        built, runs = [], []
        for row, spec in todo[i:i + threads]:
            try:
                scenario, controller, t_from = build_cell(spec)
            except Exception as exc:
                _failed(row, exc)
                continue
            built.append((row, spec, controller, t_from))
            runs.append((scenario, controller, spec['controller'], cell_core(spec)))
        results = [None] * len(runs)
        for core in dict.fromkeys(r[3] for r in runs):
            idx = [j for j, r in enumerate(runs) if r[3] == core]
            for j, r in zip(idx, run_batch([runs[j][:3] for j in idx], core=core,
                                           threads=threads)):
                results[j] = r
        for (row, spec, controller, t_from), result in zip(built, results):
            try:
                if isinstance(result, Exception):
                    raise result
                _finish(row, spec, result, controller, t_from)
            except Exception as exc:
                _failed(row, exc)
    wall = (time.perf_counter() - t0) / max(len(rows), 1)
    return [_stamp(row, wall) for row in rows]
