"""`fo-control sim` and `fo-control compare`: offline closed-loop runs, metrics table, PNG figures.

    fo-control sim --scenario thesis_tracking --algorithm dsac [--param k=v ...] [--output DIR]
                   [--bag]
    fo-control compare --scenario thesis_tracking [--controllers asc,dsac,fodsac,sac,pid]
                       [--output DIR]
    fo-control scenarios

Each writes into DIR (default sim_output/<scenario>-<controller> or sim_output/<scenario>-compare):
metrics.txt (the printed table), <name>.npz per run (RunResult.save_npz), the PNGs of plots.py and,
with --bag, <name>_bag/ (rosbag2 MCAP, bag/runbag.py).
"""
import os
import sys

import numpy as np
import yaml

DEFAULT_CONTROLLERS = 'asc,dsac,fodsac,sac,pid'


def parse_params(items, prefix_ok=False) -> dict:
    """['k=v', ...] -> {k: yaml(v)}; with prefix_ok, 'ctrl.k=v' -> {'ctrl': {k: v}} too."""
    out: dict = {}
    for item in items or []:
        if '=' not in item:
            raise ValueError(f'--param {item!r}: expected NAME=VALUE')
        key, value = item.split('=', 1)
        key = key.strip()
        if not key:
            raise ValueError(f'--param {item!r}: empty parameter name')
        try:
            v = yaml.safe_load(value)
        except yaml.YAMLError:
            v = value
        if prefix_ok and '.' in key:
            ctrl, name = key.split('.', 1)
            out.setdefault(ctrl, {})[name] = v
        else:
            out[key] = v
    return out


def _load(args):
    from fo_control_ros.simulation.scenario import load_scenario
    s = load_scenario(args.scenario)
    if args.duration is not None:
        s = s.with_duration(args.duration)
    return s


def _progress(args):
    return (not args.no_progress) and sys.stderr.isatty()


def _run_one(scenario, name, params, progress):
    from fo_control_ros.control import make_controller
    from fo_control_ros.simulation.runner import run
    ctrl = make_controller(name, params or None, dt=scenario.dt, vehicle=scenario.vehicle)
    return run(scenario, ctrl, progress=progress, name=name)


def _finish(results, scenario, outdir, t_from, plots=True, bag=False):
    from fo_control_ros.simulation.metrics import compute_metrics, format_table
    from fo_control_ros.simulation.plots import plot_runs
    os.makedirs(outdir, exist_ok=True)
    metrics = {n: compute_metrics(r, t_from) for n, r in results.items()}
    table = format_table(metrics)
    head = (f'scenario {scenario.name} ({scenario.duration:g} s at {1 / scenario.dt:g} Hz, '
            f'vehicle {scenario.vehicle.name})')
    print(head)
    print(table)
    with open(os.path.join(outdir, 'metrics.txt'), 'w') as f:
        f.write(head + '\n' + table + '\n')
    for n, r in results.items():
        r.save_npz(os.path.join(outdir, f'{n}.npz'))
        if not metrics[n]['finite']:
            print(f'warning: {n}: the run produced non-finite values', file=sys.stderr)
    if bag:
        from fo_control_ros.bag.runbag import write_run_bag
        for n, r in results.items():
            print(f'bag: {write_run_bag(r, os.path.join(outdir, f"{n}_bag"), controller_name=n)}')
    if plots:
        paths = plot_runs(results, outdir)
        print(f'figures: {", ".join(paths)}')
    print(f'output: {os.path.abspath(outdir)}')
    return metrics


def _t_from(args, scenario):
    if args.t_from is not None:
        return args.t_from
    # a --duration shorter than the scenario's window start: use the second half of the run
    return scenario.t_from if scenario.t_from < scenario.duration else scenario.duration / 2


def cmd_sim(args) -> int:
    scenario = _load(args)
    params = {}
    if args.params_file:
        from fo_control_ros.control import load_params
        # e.g. config/asc_actuators.yaml
        params.update(load_params(args.controller, args.params_file))
    params.update(parse_params(args.param))
    result = _run_one(scenario, args.controller, params, _progress(args))
    outdir = args.output or os.path.join('sim_output', f'{scenario.name}-{args.controller}')
    t_from = _t_from(args, scenario)
    _finish({args.controller: result}, scenario, outdir, t_from, plots=not args.no_plots,
            bag=args.bag)
    return 0


def cmd_compare(args) -> int:
    scenario = _load(args)
    names = [n.strip() for n in args.controllers.split(',') if n.strip()]
    if not names:
        raise ValueError('--controllers: give at least one controller name')
    if len(set(names)) != len(names):
        raise ValueError(f'--controllers: duplicate names in {args.controllers!r}')
    params = parse_params(args.param, prefix_ok=True)
    unknown = [k for k, v in params.items() if not isinstance(v, dict) or k not in names]
    if unknown:
        raise ValueError(f'--param {unknown[0]}: use CONTROLLER.NAME=VALUE with CONTROLLER in '
                         f'{",".join(names)}')
    results = {n: _run_one(scenario, n, params.get(n), _progress(args)) for n in names}
    outdir = args.output or os.path.join('sim_output', f'{scenario.name}-compare')
    t_from = _t_from(args, scenario)
    _finish(results, scenario, outdir, t_from, plots=not args.no_plots, bag=args.bag)
    return 0


def _effects(s) -> str:
    o = s.plant_options
    on = [f'actuator {o.actuator}']
    if not (np.isscalar(o.inertia_scale) and o.inertia_scale == 1.0):
        on.append('inertia scaled')
    on += [name for name, flag in (
        ('dead zone', o.dead_zone is not None), ('input delay', o.input_delay > 0),
        ('measurement delay', o.measurement_delay > 0), ('gyro noise', np.any(o.gyro_noise > 0)),
        ('gyro bias', np.any(o.gyro_bias != 0)), ('angle noise', np.any(o.angle_noise > 0)),
        ('disturbances', bool(o.disturbances)), ('inertia events', bool(o.events)),
        ('fractional plant', o.fractional is not None),
        ('fractional reference', s.reference_alpha < 1),
        ('dead-zone inverse', bool(s.dead_zone_inverse))) if flag]
    return ', '.join(on)


def cmd_scenarios(args) -> int:
    from fo_control_ros.models.config import available
    from fo_control_ros.simulation.scenario import load_scenario
    for name in available('scenarios'):
        s = load_scenario(name)
        print(f'{name:24s} {s.duration:6g} s  {s.vehicle.name:10s} {s.description}')
        print(f'{"":24s} {_effects(s)}')
    return 0


def _common(p):
    from fo_control_ros.models.config import available
    shipped = ', '.join(available('scenarios')) or 'none found'
    p.add_argument('--scenario', required=True,
                   help=f'scenario name in sim/scenarios/ ({shipped}) or a YAML path')
    p.add_argument('--output', default=None,
                   help='output directory (default sim_output/<scenario>-...)')
    p.add_argument('--duration', type=float, default=None,
                   help='override the scenario duration (s)')
    p.add_argument('--t-from', type=float, default=None,
                   help='metrics window start (s; default from the scenario)')
    p.add_argument('--no-plots', action='store_true', help='skip the PNG figures')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    p.add_argument('--bag', action='store_true',
                   help='also write each run as a rosbag2 MCAP bag DIR/<controller>_bag (topics '
                        'of a ROS run)')


def register(sub):
    """Add this subpackage's subcommands to the fo-control parser."""
    p = sub.add_parser('scenarios',
                       help='list the shipped simulation scenarios and the plant effects each '
                            'switches on')
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser('sim',
                       help='run one controller on a scenario offline (no ROS): metrics + plots')
    _common(p)
    p.add_argument('--algorithm', '--controller', dest='controller', required=True,
                   help='asc, dsac, fodsac, sac or pid (--controller: the old spelling)')
    p.add_argument('--param', action='append', default=[], metavar='NAME=VALUE',
                   help='controller parameter override (repeatable; VALUE parsed as YAML)')
    p.add_argument('--params-file', metavar='YAML',
                   help='controller parameter set (ROS parameter file, e.g. '
                        'config/asc_actuators.yaml); '
                        '--param values override it')
    p.set_defaults(func=cmd_sim)

    p = sub.add_parser('compare',
                       help='run several controllers on one scenario: one table, one figure set')
    _common(p)
    p.add_argument('--controllers', default=DEFAULT_CONTROLLERS,
                   help=f'comma-separated (default {DEFAULT_CONTROLLERS})')
    p.add_argument('--param', action='append', default=[], metavar='CONTROLLER.NAME=VALUE',
                   help='parameter override for one controller (repeatable)')
    p.set_defaults(func=cmd_compare)
