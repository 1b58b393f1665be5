"""Campaign files (sim/campaigns/*.yaml): which controllers fly which scenarios under which
perturbations.

    name: smoke
    description: text
    controllers:                    label -> parameter set; the label is the algorithm unless
      pid: {}                       `algorithm:` says otherwise
      asc_act: {algorithm: asc, params_file: config/asc_actuators.yaml,
                params: {T: [0.3, 0.3, 0.3]}}
      dsac_frozen: {algorithm: dsac, overlays: [frozen]}   named overlays of the robustness
                                    variants (campaign/variants.py), before `params`
    scenarios: [thesis_tracking, steps]       names in sim/scenarios/ or paths
    overrides: {duration: 4.0}      scenario-dict overrides applied to every base scenario
    perturbations:                  each entry gives one or more perturbations (overrides of the
      - name: nominal               scenario dict by dotted key, as in the scenario files)
      - name: inertia
        grid: {plant.inertia_scale: [0.5, 2.0]}         cartesian product of the listed values
      - name: delay
        random: {plant.input_delay: {type: uniform, low: 0.0, high: 0.03, round: 0.001}}
        samples: 4                                      draws from the campaign seed
      - name: lag_and_delay
        set: {scale.motor_lag: 2.0, plant.input_delay: 0.02}
        scenarios: [steps]          only on these base scenarios (default: all)
      - apply: disturbance_10       named perturbations of simulation/perturbations.py ('a&b'
                                    for several; the name defaults to it), resolved per cell:
                                    e.g. dead_zone's break points are fractions of the nominal
                                    run's peak torque, flown first by the cell
    repeats: 3                      Monte Carlo seeds per cell (plant.seed: the noise generator)
    seed: 1                         campaign seed: random draws and the repeats' plant seeds
    baseline: nominal               the perturbation the report divides by (default: nominal)
    metrics: {t_from: 2.0, names: [rms, max_abs_e, effort], diverge_above: 1.0,
              saturated_above: 0.05}
    core: auto                      the closed-loop core of the cells (simulation.runner.run):
                                    auto (default) the compiled one where it covers the cell,
                                    compiled (a warning where it does not), python; the same
                                    trajectories, so not part of a cell's identity

Override keys are dotted paths into the scenario dict (plant.inertia_scale, plant.dead_zone,
plant.gyro_noise, vehicle, setpoint.roll.omega, ...) and are validated by the scenario loader, so
a bad value is refused with its key. Two keys act on what the scenario schema has no knob for:
    scale.motor_lag   multiplies the vehicle's motor time constants tau_up and tau_down
    scale.frequency   multiplies every sine setpoint's omega and divides every step time

Errors are ConfigError (a ValueError) naming the file, the dotted key and the reason.
"""
import copy
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field

import numpy as np

from fo_control_ros import __version__
from fo_control_ros.models.config import ConfigError, check_keys, join, load_yaml, number, resolve
from fo_control_ros.simulation.metrics import PER_AXIS
from fo_control_ros.simulation.scenario import KEYS as SCENARIO_KEYS

KEYS = ('name', 'description', 'controllers', 'scenarios', 'overrides', 'perturbations', 'repeats',
        'seed', 'baseline', 'metrics', 'combined', 'core')
MANEUVER_KEYS = ('maneuver', 'model')
COMBINED_KEYS = ('pairs', 'scored_by', 'corner')
CONTROLLER_KEYS = ('algorithm', 'params_file', 'overlays', 'params')
PERTURBATION_KEYS = ('name', 'apply', 'set', 'grid', 'random', 'samples', 'scenarios')
METRIC_KEYS = ('t_from', 'names', 'diverge_above', 'saturated_above')
SCALE_KEYS = ('scale.motor_lag', 'scale.frequency')
DISTRIBUTIONS = {'uniform': ('low', 'high'), 'loguniform': ('low', 'high'),
                 'normal': ('mean', 'std'),
                 'choice': ('values',)}


@dataclass
class Campaign:
    name: str
    controllers: dict            # label -> {'algorithm', 'params_file', 'params' (the full set)}
    scenarios: list              # [(name, scenario dict after the common overrides)]
    # [(label, group, overrides dict, scenario names or None = all, named perturbations or None)]
    perturbations: list
    repeats: int = 1
    seed: int = 0
    baseline: str = 'nominal'
    t_from: float | None = None
    metric_names: tuple = ('rms', 'max_abs_e', 'effort', 'max_abs_u')
    diverge_above: float = 1.0
    saturated_above: float = 0.05
    description: str = ''
    # the combined stage (campaign.combine): {'pairs', 'scored_by', 'corner'} or None
    combined: dict | None = None
    core: str = 'auto'           # simulation.runner.run(..., core=)
    path: str | None = None
    cells: list = field(default_factory=list)


def load_campaign(name_or_path: str) -> Campaign:
    """Campaign from sim/campaigns/<name>.yaml or a path; every cell validated (errors name key).
    """
    path = resolve(name_or_path, 'campaigns', 'campaign')
    return campaign_from_dict(load_yaml(path), path, name=str(name_or_path))


def campaign_from_dict(data: dict, path: str | None = None, name: str = 'campaign') -> Campaign:
    try:
        c = _parse(data, name)
        c.path = path
        c.cells = _cells(c)
        return c
    except ConfigError as exc:
        raise (exc.in_file(path) if path else exc) from None


def _parse(data, name) -> Campaign:
    check_keys(data, KEYS, '')
    for key in ('controllers', 'scenarios'):
        if not data.get(key):
            raise ConfigError(key, 'missing required key (give at least one)')
    controllers = {}
    ctrls = data['controllers']
    if isinstance(ctrls, list):
        ctrls = {c: {} for c in ctrls}
    if not isinstance(ctrls, dict):
        raise ConfigError('controllers',
                          f'must be a mapping label -> parameter set, got {ctrls!r}')
    for label, entry in ctrls.items():
        controllers[str(label)] = controller_entry(entry, str(label), join('controllers', label))
    scen_list = data['scenarios']
    if not isinstance(scen_list, list) or not all(isinstance(s, (str, dict)) for s in scen_list):
        raise ConfigError('scenarios',
                          f'must be a list of scenario names or paths, or {{maneuver, model}} '
                          f'mappings, got {scen_list!r}')
    common = data.get('overrides') or {}
    check_overrides(common, 'overrides')
    met = data.get('metrics') or {}
    check_keys(met, METRIC_KEYS, 'metrics')
    t_from = None if met.get('t_from') is None else number(met['t_from'], 'metrics.t_from', lo=0)
    if t_from is not None:                    # the campaign's window replaces the scenarios' own
        common = dict(common, **{'metrics.t_from': t_from})
    scenarios = []
    for i, s in enumerate(scen_list):
        if isinstance(s, dict):
            sdata = _maneuver_scenario(s, f'scenarios[{i}]')
        else:
            try:
                spath = resolve(s, 'scenarios', 'scenario')
            except FileNotFoundError as exc:
                raise ConfigError(f'scenarios[{i}]', str(exc)) from None
            sdata = load_yaml(spath)
            sdata.setdefault('name', s)
        scenarios.append((str(sdata['name']), apply_overrides(sdata, common)))
    names = [n for n, _ in scenarios]
    if len(set(names)) != len(names):
        raise ConfigError('scenarios', f'duplicate names in {names!r}')
    repeats = number(data.get('repeats', 1), 'repeats', lo=1, hi=100000, integer=True)
    seed = number(data.get('seed', 0), 'seed', lo=0, hi=2 ** 31, integer=True)
    names = met.get('names', ['rms', 'max_abs_e', 'effort', 'max_abs_u'])
    if not isinstance(names, list) or not names:
        raise ConfigError('metrics.names',
                          f'must be a non-empty list of {", ".join(PER_AXIS)}, got {names!r}')
    for i, n in enumerate(names):
        if n not in PER_AXIS:
            raise ConfigError(f'metrics.names[{i}]',
                              f'must be one of {", ".join(PER_AXIS)}, got {n!r}')
    if 'rms' not in names:
        names = ['rms'] + list(names)
    perturbations = _perturbations(data.get('perturbations') or [{'name': 'nominal'}], seed,
                                   [n for n, _ in scenarios])
    labels = [p[0] for p in perturbations]
    baseline = data.get('baseline', 'nominal')
    if baseline not in labels:
        raise ConfigError('baseline',
                          f'must name one of the perturbations ({", ".join(labels)}), got '
                          f'{baseline!r}')
    from fo_control_ros.simulation.runner import CORES
    core = data.get('core', 'auto')
    if core not in CORES:
        raise ConfigError('core', f'must be one of {", ".join(CORES)}, got {core!r}')
    return Campaign(
        name=str(data.get('name', name)), core=core, description=str(data.get('description', '')),
        controllers=controllers, scenarios=scenarios, perturbations=perturbations, repeats=repeats,
        seed=seed,
        baseline=baseline, t_from=t_from, metric_names=tuple(dict.fromkeys(names)),
        combined=_combined(data.get('combined'), controllers, perturbations),
        diverge_above=number(met.get('diverge_above', 1.0), 'metrics.diverge_above', lo=0,
                             lo_open=True),
        saturated_above=number(met.get('saturated_above', 0.05), 'metrics.saturated_above', lo=0,
                               hi=1))


def _maneuver_scenario(entry, key):
    """The scenario dict of a {maneuver, model} entry: a maneuver of the robustness table
    (simulation.perturbations.MANEUVERS) on an actuator model, named 'maneuver/model'."""
    from fo_control_ros.simulation.perturbations import MANEUVERS, maneuver_dict
    check_keys(entry, MANEUVER_KEYS, key)
    if entry.get('maneuver') not in MANEUVERS:
        raise ConfigError(join(key, 'maneuver'), f'must be one of {", ".join(MANEUVERS)}, got '
                                                 f'{entry.get("maneuver")!r}')
    model = entry.get('model', 'full')
    if model not in ('ideal', 'full'):
        raise ConfigError(join(key, 'model'), f'must be ideal or full, got {model!r}')
    return maneuver_dict(entry['maneuver'], model=model)


def _combined(entry, controllers, perturbations):
    """The combined stage: after the other cells, the `pairs` worst pairs of named single
    perturbations (mean ratio to the nominal over the `scored_by` controllers, default all) per
    scenario, plus the `corner` ('a&b', default the delay and lag envelope) on the full actuator
    model; `combined: true` takes the defaults."""
    if entry is None or entry is False:
        return None
    from fo_control_ros.simulation.perturbations import ENVELOPE_CORNER, parse
    entry = {} if entry is True else entry
    if not isinstance(entry, dict):
        raise ConfigError('combined', f'must be true or a mapping {{pairs, scored_by, corner}}, '
                                      f'got {entry!r}')
    check_keys(entry, COMBINED_KEYS, 'combined')
    pairs = number(entry.get('pairs', 2), 'combined.pairs', lo=1, hi=10, integer=True)
    scored = entry.get('scored_by') or list(controllers)
    for i, c in enumerate(scored):
        if c not in controllers:
            raise ConfigError(f'combined.scored_by[{i}]', f'must name a controller '
                                                          f'({", ".join(controllers)}), got {c!r}')
    corner = entry.get('corner', ENVELOPE_CORNER)
    if corner:
        try:
            parse(corner)
        except ValueError as exc:
            raise ConfigError('combined.corner', str(exc)) from None
    if not any(p[4] for p in perturbations):
        raise ConfigError('combined', 'needs named single perturbations (apply:) to pair')
    return {'pairs': pairs, 'scored_by': list(scored), 'corner': corner or None}


def controller_entry(entry, label: str, key: str) -> dict:
    """{'algorithm', 'params_file', 'params'}: the parameter file's values, then each named
    overlay, then `params` on top, validated by building the controller once."""
    from fo_control_ros.control import controller_class, make_controller
    entry = entry or {}
    check_keys(entry, CONTROLLER_KEYS, key)
    algo = entry.get('algorithm', label)
    try:
        controller_class(algo)
    except ValueError as exc:
        raise ConfigError(join(key, 'algorithm'), str(exc)) from None
    pfile = _params_path(entry.get('params_file'))
    overlays = entry.get('overlays') or []
    if not isinstance(overlays, list):
        raise ConfigError(join(key, 'overlays'), f'must be a list of overlay names, got '
                                                 f'{overlays!r}')
    from fo_control_ros.campaign.variants import option_params, variant_params
    for i, name in enumerate(overlays):
        try:
            option_params(algo, name)
        except ValueError as exc:
            raise ConfigError(f'{join(key, "overlays")}[{i}]', str(exc)) from None
    extra = entry.get('params') or {}
    check_keys(extra, sorted(controller_class(algo).accepted_names()), join(key, 'params'))
    # the variants' layering (campaign.variants.variant_params): the controller's shipped file,
    # the entry's file on it, the overlays, then `params`
    try:
        params = (variant_params(algo, pfile, overlays, extra) if _has_default(algo)
                  else dict(extra))
    except (ValueError, FileNotFoundError, OSError) as exc:
        raise ConfigError(join(key, 'params_file' if pfile else 'params'), str(exc)) from None
    try:
        make_controller(algo, params, defaults='code')
    except ValueError as exc:
        raise ConfigError(join(key, 'params'), str(exc)) from None
    return {'algorithm': algo, 'params_file': pfile, 'overlays': list(overlays),
            'params': _plain(params)}


def _params_path(pfile):
    """A parameter file as given, or else inside the installed share/ (config/x.yaml of a shipped
    campaign, or a bare name of config/ as in the variants: asc_robust)."""
    import os
    if not pfile or os.path.isabs(str(pfile)) or os.path.isfile(str(pfile)):
        return pfile
    if os.sep not in str(pfile) and not str(pfile).endswith('.yaml'):
        pfile = f'config/{pfile}.yaml'
    from fo_control_ros.paths import share_path
    try:
        shared = share_path(*str(pfile).split('/'))
    except FileNotFoundError:
        return pfile
    return shared if os.path.isfile(shared) else pfile


def _has_default(algo) -> bool:
    import os
    from fo_control_ros.paths import share_path
    return os.path.isfile(share_path('config', f'{algo}.yaml'))


def check_overrides(overrides, key):
    if not isinstance(overrides, dict):
        raise ConfigError(key, f'must be a mapping dotted.key -> value, got {overrides!r}')
    for k in overrides:
        head = str(k).split('.')[0]
        if head == 'scale':
            if k not in SCALE_KEYS:
                raise ConfigError(join(key, k),
                                  f'unknown scale key (allowed: {", ".join(SCALE_KEYS)})')
        elif head not in SCENARIO_KEYS:
            raise ConfigError(join(key, k),
                              f'not a scenario key (first part one of {", ".join(SCENARIO_KEYS)}, '
                                            f'or {", ".join(SCALE_KEYS)})')


def apply_overrides(sdata: dict, overrides: dict) -> dict:
    """A deep copy of the scenario dict with each dotted key set (scale.* kept for the cell)."""
    out = copy.deepcopy(sdata)
    for k, v in overrides.items():
        if k in SCALE_KEYS:
            out.setdefault('_scale', {})[k.split('.', 1)[1]] = v
            continue
        parts = str(k).split('.')
        d = out
        for p in parts[:-1]:
            nxt = d.get(p)
            if not isinstance(nxt, dict):
                nxt = d[p] = {}
            d = nxt
        d[parts[-1]] = copy.deepcopy(v)
    return out


def _perturbations(entries, seed, scenario_names) -> list:
    if not isinstance(entries, list):
        raise ConfigError('perturbations', 'must be a list of {name, set | grid | random}')
    out, seen = [], set()
    for i, p in enumerate(entries):
        key = f'perturbations[{i}]'
        check_keys(p, PERTURBATION_KEYS, key)
        named = p.get('apply')
        if named is not None:
            if isinstance(named, list):
                named = '&'.join(str(x) for x in named)
            from fo_control_ros.simulation.perturbations import parse
            try:
                parse(named)
            except ValueError as exc:
                raise ConfigError(join(key, 'apply'), str(exc)) from None
            p = dict(p, name=p.get('name', named))
        if not isinstance(p.get('name'), str) or not p['name']:
            raise ConfigError(join(key, 'name'),
                              f'must be a non-empty string, got {p.get("name")!r}')
        group = p['name']
        only = p.get('scenarios')
        if only is not None:
            if not isinstance(only, list) or not only:
                raise ConfigError(join(key, 'scenarios'),
                                  f'must be a non-empty list of scenario names, got {only!r}')
            for j, n in enumerate(only):
                if n not in scenario_names:
                    raise ConfigError(f'{join(key, "scenarios")}[{j}]',
                                      f'must name a base scenario ({", ".join(scenario_names)}), '
                                      f'got {n!r}')
        fixed = p.get('set') or {}
        check_overrides(fixed, join(key, 'set'))
        made = []
        if p.get('grid'):
            grid = p['grid']
            check_overrides(grid, join(key, 'grid'))
            for k, vals in grid.items():
                if not isinstance(vals, list) or not vals:
                    raise ConfigError(join(join(key, 'grid'), k),
                                      f'must be a non-empty list of values, got {vals!r}')
            keys = list(grid)
            for combo in itertools.product(*(grid[k] for k in keys)):
                ov = dict(fixed, **dict(zip(keys, combo)))
                label = group + '[' + ','.join(f'{k.split(".")[-1]}={_short(v)}' for k,
                                               v in zip(keys, combo)) + ']'
                made.append((label, ov))
        if p.get('random'):
            rnd = p['random']
            check_overrides(rnd, join(key, 'random'))
            samples = number(p.get('samples', 1), join(key, 'samples'), lo=1, hi=100000,
                             integer=True)
            # one stream per entry: adding an entry does not move the draws of the others
            rng = np.random.default_rng([seed, i])
            for s in range(samples):
                ov = dict(fixed)
                for k, dist in rnd.items():
                    ov[k] = _draw(dist, rng, join(join(key, 'random'), k))
                made.append((f'{group}#{s}', ov))
        elif 'samples' in p:
            raise ConfigError(join(key, 'samples'), 'only used with random')
        if not made:
            made = [(group, dict(fixed))]
        for label, ov in made:
            if label in seen:
                raise ConfigError(join(key, 'name'), f'perturbation {label!r} defined twice')
            seen.add(label)
            out.append((label, group, _plain(ov), only, named))
    return out


def _draw(dist, rng, key):
    if not isinstance(dist, dict):
        raise ConfigError(key,
                          f'must be a distribution {{type: {" | ".join(DISTRIBUTIONS)}, ...}}, '
                          f'got {dist!r}')
    typ = dist.get('type')
    if typ not in DISTRIBUTIONS:
        raise ConfigError(join(key, 'type'),
                          f'must be one of {", ".join(DISTRIBUTIONS)}, got {typ!r}')
    check_keys(dist, ('type', 'round', 'size') + DISTRIBUTIONS[typ], key)
    for name in DISTRIBUTIONS[typ]:
        if name not in dist:
            raise ConfigError(join(key, name), f'missing, required by a {typ} distribution')
    size = dist.get('size')
    n = None if size is None else number(size, join(key, 'size'), lo=1, hi=3, integer=True)
    if typ == 'choice':
        vals = dist['values']
        if not isinstance(vals, list) or not vals:
            raise ConfigError(join(key, 'values'), f'must be a non-empty list, got {vals!r}')
        return copy.deepcopy(vals[int(rng.integers(len(vals)))])
    a = number(dist[DISTRIBUTIONS[typ][0]], join(key, DISTRIBUTIONS[typ][0]))
    b = number(dist[DISTRIBUTIONS[typ][1]], join(key, DISTRIBUTIONS[typ][1]), lo=0)
    if typ in ('uniform', 'loguniform') and b < a:
        raise ConfigError(join(key, 'high'), f'must be >= low = {a}, got {b}')
    if typ == 'loguniform' and a <= 0:
        raise ConfigError(join(key, 'low'), f'must be > 0 for a loguniform distribution, got {a}')
    if typ == 'uniform':
        x = rng.uniform(a, b, n)
    elif typ == 'loguniform':
        x = np.exp(rng.uniform(math.log(a), math.log(b), n))
    else:
        x = rng.normal(a, b, n)
    if dist.get('round') is not None:
        q = number(dist['round'], join(key, 'round'), lo=0, lo_open=True)
        x = np.round(np.asarray(x) / q) * q
        x = np.round(x, 12)
    return np.asarray(x).tolist()


def _short(v) -> str:
    if isinstance(v, float):
        return f'{v:g}'
    if isinstance(v, (list, dict)):
        return json.dumps(v, separators=(',', ':'))
    return str(v)


def _plain(obj):
    """JSON-able copy (numpy scalars and arrays to Python)."""
    return json.loads(json.dumps(
        obj, default=lambda o: o.tolist() if hasattr(o, 'tolist') else str(o)))


def cell_hash(spec: dict) -> str:
    """Key of a cell: hash of everything that decides its result, plus the package version (not
    the core that flies it: the same trajectory either way)."""
    text = json.dumps({k: v for k, v in spec.items() if k not in ('cell_id', 'core')},
                      sort_keys=True,
                      separators=(',', ':'))
    return hashlib.sha256(f'{__version__}\n{text}'.encode()).hexdigest()[:20]


def _cells(c: Campaign) -> list:
    """Every cell spec (a JSON-able dict) of the campaign, each validated by the scenario loader.
    """
    from fo_control_ros.campaign.cell import build_scenario
    cells = []
    for sname, sdata in c.scenarios:
        for label, group, ov, only, named in c.perturbations:
            if only is not None and sname not in only:
                continue
            base = apply_overrides(sdata, ov)
            for r in range(c.repeats):
                seed = c.seed * 1000 + r
                data = apply_overrides(base, {'plant.seed': seed})
                if r == 0:
                    try:
                        if named:       # checked with a stand-in peak torque
                            from fo_control_ros.simulation.perturbations import \
                                apply_perturbations
                            build_scenario(apply_perturbations(data, named, [1e-3] * 3))
                        else:
                            build_scenario(data)
                    except ConfigError as exc:
                        raise ConfigError(
                            f'perturbations {label!r} on scenario {sname!r}: {exc.key}',
                                          exc.reason) from None
                for clabel, ctrl in c.controllers.items():
                    spec = {'campaign': c.name, 'controller': clabel,
                            'algorithm': ctrl['algorithm'],
                            'params': ctrl['params'], 'scenario': sname,
                            'scenario_data': _plain(data),
                            'perturbation': label, 'group': group, 'overrides': ov, 'repeat': r,
                            'seed': seed,
                            't_from': c.t_from, 'metric_names': list(c.metric_names),
                            'diverge_above': c.diverge_above, 'saturated_above': c.saturated_above}
                    if named:
                        spec['apply'] = named
                    spec['core'] = c.core
                    spec['cell_id'] = cell_hash(spec)
                    cells.append(spec)
    ids = [s['cell_id'] for s in cells]
    if len(set(ids)) != len(ids):
        raise ConfigError('perturbations',
                          'two cells have the same specification (duplicate perturbations)')
    return cells


def cells_for(c: Campaign, perturbations: list) -> list:
    """The cells of campaign `c` for other perturbation entries (the combined stage)."""
    from dataclasses import replace
    return _cells(replace(c, perturbations=perturbations, cells=[]))
