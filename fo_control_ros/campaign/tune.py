"""`fo-control tune`: Optuna studies per controller, the same trial budget each, trials on Dask.

Tuning file (YAML; scenarios, overrides and metrics as in a campaign file):

    name: nominal
    scenarios: [thesis_tracking, steps]      the nominal set every trial flies
    overrides: {duration: 6.0}
    metrics: {t_from: 1.0, diverge_above: 1.0}
    perturbations: [{name: nominal}, {apply: disturbance_10}]   optional, as in a campaign
                                   file: every trial flies each scenario under each of them
    trials: 40                     budget per controller (evaluated trials; the same for all)
    seed: 1                        sampler seed
    sampler: tpe                   tpe (default) | random (seeded random search)
    cost: {effort: 0.01, saturation: 0.1, aggregate: mean}   aggregate: mean (default) or
                                   geometric (below)
    controllers:
      pid:
        params_file: config/pid.yaml           optional, default config/<algorithm>.yaml
        space:
          att_p: {scale: [0.5, 2.0], log: true}     factor on the file's value (every axis)
          rate_d: {range: [0.0, 0.02]}              absolute value (the same on every axis)

Cost of a trial, averaged over the scenarios (window t >= t_from):
    mean over axes of RMS e (rad) + effort * (int |u|^2 dt) / window (N^2 m^2)
    + saturation * fraction of samples with an axis at the vehicle's torque limit.
`aggregate: geometric` averages the scenarios' logarithms instead (the geometric mean): each
scenario then weighs by its relative change, so cells whose errors are 100x apart (the thesis
references and the hard maneuver) count alike; `mean` lets the largest errors decide.
A trial whose run diverges (non-finite, or |e| > diverge_above) stops at that scenario and is
pruned (Optuna keeps it as worse than every complete trial; it counts in the budget as a failed
trial). A trial whose parameters the controller refuses (a ValueError while it is built: a value
out of its range, a PFC the design check refuses) is pruned the same way, as refused, so the
sampler learns to leave that region instead of sampling it again (a failed trial tells it
nothing); it counts in the budget. A trial whose run raises otherwise is failed.

Storage: Optuna's RDB storage, sqlite:///DIR/study.db by default, one study per controller named
<file name>-<label>; a rerun continues the studies. Trials cut off by Ctrl-C (or left running by a
killed run, found at the next start) are marked failed ('interrupted', not counted in the budget)
and their parameters evaluated again.
The best trial of each study is written as DIR/<label>.yaml, the ROS parameter file layout of
config/<algorithm>.yaml (loadable by `fo-control sim --params-file`), with the study's figures in
its header comment.
"""
import json
import math
import os
import re
import sys
import time
from dataclasses import dataclass

from fo_control_ros import __version__
from fo_control_ros.campaign.interrupt import graceful_sigint
from fo_control_ros.models.config import ConfigError, check_keys, join, load_yaml, number

KEYS = ('name', 'description', 'scenarios', 'overrides', 'perturbations', 'metrics', 'trials',
        'seed', 'sampler', 'cost', 'controllers')
SAMPLERS = ('tpe', 'random')
AGGREGATES = ('mean', 'geometric')


@dataclass
class Tuning:
    name: str
    trials: int
    seed: int
    effort_weight: float
    saturation_weight: float
    controllers: dict          # label -> {'algorithm', 'params', 'params_file', 'space', 'cells'}
    path: str | None = None
    sampler: str = 'tpe'
    description: str = ''
    aggregate: str = 'mean'


def load_tuning(name_or_path: str) -> Tuning:
    """Tuning file from sim/tuning/<name>.yaml or a path."""
    from fo_control_ros.models.config import resolve
    path = resolve(name_or_path, 'tuning', 'tuning file')
    return tuning_from_dict(load_yaml(path), path)


def tuning_from_dict(data: dict, path: str | None = None) -> Tuning:
    from fo_control_ros.campaign.spec import campaign_from_dict
    try:
        check_keys(data, KEYS, '')
        ctrls = data.get('controllers')
        if not isinstance(ctrls, dict) or not ctrls:
            raise ConfigError('controllers',
                              'missing required key (label -> {params_file, space})')
        name = str(data.get('name', os.path.splitext(os.path.basename(path or 'tune'))[0]))
        trials = number(data.get('trials', 20), 'trials', lo=1, hi=100000, integer=True)
        seed = number(data.get('seed', 0), 'seed', lo=0, integer=True)
        sampler = data.get('sampler', 'tpe')
        if sampler not in SAMPLERS:
            raise ConfigError('sampler', f'must be one of {", ".join(SAMPLERS)}, got {sampler!r}')
        cost = data.get('cost') or {}
        check_keys(cost, ('effort', 'saturation', 'aggregate'), 'cost')
        ew = number(cost.get('effort', 0.01), 'cost.effort', lo=0)
        sw = number(cost.get('saturation', 0.1), 'cost.saturation', lo=0)
        agg = cost.get('aggregate', 'mean')
        if agg not in AGGREGATES:
            raise ConfigError('cost.aggregate',
                              f'must be one of {", ".join(AGGREGATES)}, got {agg!r}')
        out = {}
        for label, entry in ctrls.items():
            key = join('controllers', label)
            check_keys(entry or {}, ('algorithm', 'params_file', 'params', 'space'), key)
            entry = dict(entry or {})
            space_data = entry.pop('space', None)
            camp = {'name': name, 'controllers': {label: entry},
                    'scenarios': data.get('scenarios'),
                    'overrides': data.get('overrides') or {}, 'metrics': data.get('metrics') or {}}
            if data.get('perturbations'):
                camp['perturbations'] = data['perturbations']
            c = campaign_from_dict(camp)
            ctrl = c.controllers[label]
            space = _space(space_data, ctrl, join(key, 'space'))
            out[label] = dict(ctrl, space=space, cells=c.cells)
        return Tuning(name=name, trials=trials, seed=seed, effort_weight=ew, saturation_weight=sw,
                      controllers=out, sampler=sampler, aggregate=agg,
                      path=path, description=str(data.get('description', '')))
    except ConfigError as exc:
        raise (exc.in_file(path) if path else exc) from None


def _space(data, ctrl, key) -> dict:
    from fo_control_ros.control import controller_class
    if not isinstance(data, dict) or not data:
        raise ConfigError(
            key, 'missing: give at least one parameter {scale: [lo, hi]} or {range: [lo, hi]}')
    names = controller_class(ctrl['algorithm']).accepted_names()
    out = {}
    for pname, d in data.items():
        k = join(key, pname)
        if pname not in names:
            raise ConfigError(k, f'not a parameter of {ctrl["algorithm"]}')
        check_keys(d, ('scale', 'range', 'log'), k)
        kinds = [x for x in ('scale', 'range') if x in d]
        if len(kinds) != 1:
            raise ConfigError(k, 'give exactly one of scale: [lo, hi] or range: [lo, hi]')
        kind = kinds[0]
        b = d[kind]
        if not isinstance(b, list) or len(b) != 2:
            raise ConfigError(join(k, kind), f'must be [low, high], got {b!r}')
        lo = number(b[0], f'{join(k, kind)}[0]', lo=0 if kind == 'range' else None,
                    lo_open=kind == 'scale')
        hi = number(b[1], f'{join(k, kind)}[1]', lo=lo, lo_open=True)
        log = bool(d.get('log', False))
        if log and lo <= 0:
            raise ConfigError(join(k, kind), f'log needs low > 0, got {lo}')
        base = ctrl['params'].get(pname)
        if kind == 'scale' and lo <= 0:
            raise ConfigError(join(k, kind), 'scale factors must be > 0')
        numeric_list = isinstance(base, list) and base and all(isinstance(x, (int, float))
                                                               for x in base)
        if not (isinstance(base, (int, float)) or numeric_list):
            raise ConfigError(k, f'only numeric parameters can be tuned, the set has {base!r}')
        out[pname] = {'kind': kind, 'low': lo, 'high': hi, 'log': log}
    return out


def trial_params(ctrl: dict, values: dict) -> dict:
    """The controller's full parameter set with the trial's values applied."""
    params = dict(ctrl['params'])
    for pname, sp in ctrl['space'].items():
        x = values[pname]
        base = params[pname]
        if sp['kind'] == 'scale':
            params[pname] = ([float(v) * x for v in base] if isinstance(base, list)
                             else float(base) * x)
        else:
            params[pname] = [float(x)] * len(base) if isinstance(base, list) else float(x)
    return params


def evaluate_trial(cells: list, params: dict, effort_weight: float,
                   saturation_weight: float, aggregate: str = 'mean') -> dict:
    """Fly every nominal scenario with `params` (stops at the first divergence); the trial's cost.
    """
    from fo_control_ros.campaign.cell import run_cell
    from fo_control_ros.campaign.cell import build_cell
    t0 = time.perf_counter()
    out = {'scenarios': {}, 'diverged': None, 'error': '', 'cost': math.nan}
    costs = []
    try:
        build_cell(dict(cells[0], params=params))
    except ValueError as exc:
        out['refused'] = f'{type(exc).__name__}: {exc}'
        out['wall_s'] = time.perf_counter() - t0
        return out
    for spec in cells:
        row = run_cell(dict(spec, params=params))
        name = spec['scenario'] + ('' if spec['perturbation'] == 'nominal'
                                   else f'/{spec["perturbation"]}')
        if row['error']:
            out['error'] = f'{name}: {row["error"]}'
            break
        window = float(spec['scenario_data']['duration']) - row['t_from']
        c = (sum(row[f'rms_{a}'] for a in ('roll', 'pitch', 'yaw')) / 3
             + effort_weight * row['effort_sum'] / max(window, 1e-9)
             + saturation_weight * row['sat_frac'])
        out['scenarios'][name] = {'cost': c, 'rms_max': row['rms_max'],
                                  'sat_frac': row['sat_frac'],
                                  'diverged': row['diverged']}
        if row['diverged'] or not math.isfinite(c):
            out['diverged'] = name
            break
        costs.append(c)
    if not out['error'] and not out['diverged']:
        if aggregate == 'geometric':
            out['cost'] = (math.exp(sum(math.log(c) for c in costs) / len(costs))
                           if all(c > 0 for c in costs) else 0.0)
        else:
            out['cost'] = sum(costs) / len(costs)
    out['wall_s'] = time.perf_counter() - t0
    return out


def _distributions(space):
    from optuna.distributions import FloatDistribution
    return {n: FloatDistribution(sp['low'], sp['high'], log=sp['log']) for n, sp in space.items()}


def _baseline_point(ctrl) -> dict | None:
    """The parameter file's own set as a trial (factor 1, or the file value), when inside the
    space."""
    point = {}
    for pname, sp in ctrl['space'].items():
        if sp['kind'] == 'scale':
            x = 1.0
        else:
            base = ctrl['params'][pname]
            vals = base if isinstance(base, list) else [base]
            if len(set(map(float, vals))) != 1:
                return None
            x = float(vals[0])
        if not sp['low'] <= x <= sp['high']:
            return None
        point[pname] = x
    return point


def _counted(study) -> list:
    """The trials of the budget: evaluated ones (complete, diverged, failed), not the interrupted.
    """
    from optuna.trial import TrialState
    skip = set(study.user_attrs.get('interrupted', []))
    return [t for t in study.get_trials(deepcopy=False)
            if t.state in (TrialState.COMPLETE, TrialState.PRUNED)
            or (t.state == TrialState.FAIL and t.number not in skip)]


def close_interrupted(study, number: int, params: dict, dists: dict):
    """Mark a trial cut off by an interruption: failed, listed in the study's 'interrupted' (not
    in the budget), and its point queued again (a half-asked point is completed by the sampler)."""
    from optuna.trial import TrialState
    study.set_user_attr('interrupted',
                        sorted(set(study.user_attrs.get('interrupted', [])) | {number}))
    study.tell(number, state=TrialState.FAIL, skip_if_finished=True)
    point = {k: v for k, v in params.items() if k in dists}
    study.enqueue_trial(point, user_attrs={'retry_of': number})


def open_studies(tuning: Tuning, storage: str, log=print) -> dict:
    import optuna
    from optuna.trial import TrialState
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    studies = {}
    for i, (label, ctrl) in enumerate(tuning.controllers.items()):
        study = optuna.create_study(
            storage=storage, study_name=f'{tuning.name}-{label}', direction='minimize',
            load_if_exists=True,
            sampler=(optuna.samplers.RandomSampler(seed=tuning.seed + i)
                     if tuning.sampler == 'random' else optuna.samplers.TPESampler(
                         seed=tuning.seed + i, constant_liar=True,
                         n_startup_trials=max(2, min(10, tuning.trials // 3)))))
        dists = _distributions(ctrl['space'])
        stale = [t for t in study.get_trials(deepcopy=False) if t.state in (TrialState.RUNNING,
                                                                            TrialState.WAITING)]
        for t in stale:                      # left by a killed run: evaluate the same point again
            if t.state == TrialState.RUNNING:
                close_interrupted(study, t.number, t.params, dists)
        if stale:
            log(f'tune {label}: {sum(t.state == TrialState.RUNNING for t in stale)} interrupted '
                f'trial(s) '
                'marked failed (not counted) and queued again')
        if not study.get_trials(deepcopy=False):
            point = _baseline_point(ctrl)
            if point is not None:
                study.enqueue_trial(point, user_attrs={'baseline': True})
        study.set_user_attr('algorithm', ctrl['algorithm'])
        study.set_user_attr('budget', tuning.trials)
        studies[label] = (study, dists)
    return studies


def run_tuning(tuning: Tuning, outdir: str, scheduler: str | None = None,
               workers: int | None = None,
               storage: str | None = None, progress: bool = True, log=print) -> dict:
    from tqdm import tqdm

    from fo_control_ros.campaign.engine import dask_client
    os.makedirs(outdir, exist_ok=True)
    storage = storage or f'sqlite:///{os.path.abspath(os.path.join(outdir, "study.db"))}'
    studies = open_studies(tuning, storage, log=log)
    done = {label: len(_counted(s)) for label, (s, _) in studies.items()}
    total = tuning.trials * len(studies)
    log(f'tune {tuning.name}: {len(studies)} controllers x {tuning.trials} trials on '
        f'{len(next(iter(tuning.controllers.values()))["cells"])} scenarios; storage {storage}; '
        f'{sum(done.values())} trials done already')
    if sum(done.values()) < total:
        with dask_client(scheduler, workers, log=log) as client:
            slots = max(1, len(client.scheduler_info().get('workers', {})))
            bar = tqdm(total=total, initial=sum(done.values()), desc=f'tune {tuning.name}',
                       unit='trial',
                       disable=not progress, file=sys.stderr, dynamic_ncols=True)
            pending = {}
            try:
                with graceful_sigint(log=lambda m: print(m, file=sys.stderr)) as stop:
                    while not stop.is_set():
                        _fill(tuning, studies, done, pending, client, slots)
                        if not pending:
                            break
                        finished = [f for f in pending if f.done()]
                        if not finished:
                            time.sleep(0.05)
                            continue
                        for fut in finished:
                            label, trial = pending.pop(fut)
                            try:
                                res = fut.result()
                            except Exception as exc:
                                res = {'error': f'engine: {type(exc).__name__}: {exc}',
                                       'scenarios': {},
                                       'diverged': None}
                            _tell(studies[label][0], trial, res)
                            done[label] += 1
                            bar.update(1)
                    interrupted = stop.is_set()
            finally:
                bar.close()
                for fut, (label, trial) in pending.items():
                    fut.cancel()
                    study, dists = studies[label]
                    close_interrupted(study, trial.number, trial.params, dists)
            if interrupted:
                raise KeyboardInterrupt
    results = {}
    for label, (study, _) in studies.items():
        results[label] = write_best(tuning, label, study, outdir, storage)
        r = results[label]
        log(f'tune {label}: {r["trials"]} trials ({r["complete"]} complete, {r["diverged"]} '
            f'diverged, {r["refused"]} refused, '
            f'{r["failed"]} failed); best cost {r.get("best_cost", float("nan")):.6g}'
            + (f' (file set {r["baseline_cost"]:.6g})' if r.get(
                'baseline_cost') is not None else '')
            + (f' -> {r["best_file"]}' if r.get('best_file') else ''))
    with open(os.path.join(outdir, 'tune_summary.json'), 'w') as f:
        json.dump(results, f, indent=2)
    return results


def _fill(tuning, studies, done, pending, client, slots):
    """Ask new trials until every worker has one; controllers round-robin, so each advances at
    the same pace."""
    for label in sorted(studies,
                        key=lambda lb: done[lb] + sum(v[0] == lb for v in pending.values())):
        inflight = sum(v[0] == label for v in pending.values())
        if len(pending) >= slots or done[label] + inflight >= tuning.trials:
            continue
        study, dists = studies[label]
        trial = study.ask(dists)
        ctrl = tuning.controllers[label]
        params = trial_params(ctrl, trial.params)
        fut = client.submit(evaluate_trial, ctrl['cells'], params, tuning.effort_weight,
                            tuning.saturation_weight, tuning.aggregate, pure=False)
        pending[fut] = (label, trial)


def _tell(study, trial, res):
    from optuna.trial import TrialState
    for k, v in (('scenarios', res.get('scenarios', {})), ('wall_s', res.get('wall_s'))):
        trial.set_user_attr(k, v)
    if res.get('refused'):
        trial.set_user_attr('refused', res['refused'])
        trial.report(1e6, step=0)
        study.tell(trial, state=TrialState.PRUNED)
    elif res.get('error'):
        trial.set_user_attr('error', res['error'])
        study.tell(trial, state=TrialState.FAIL)
    elif res.get('diverged'):
        trial.set_user_attr('diverged', res['diverged'])
        # the scenarios flown before the divergence, as steps: the sampler ranks it below completes
        trial.report(1e6, step=len(res.get('scenarios', {})))
        study.tell(trial, state=TrialState.PRUNED)
    else:
        study.tell(trial, res['cost'])


def write_best(tuning, label, study, outdir, storage) -> dict:
    from optuna.trial import TrialState
    from fo_control_ros.control import load_params, make_controller
    trials = _counted(study)
    summary = {'study': study.study_name, 'storage': storage, 'trials': len(trials),
               'complete': sum(t.state == TrialState.COMPLETE for t in trials),
               'diverged': sum(t.state == TrialState.PRUNED and 'refused' not in t.user_attrs
                               for t in trials),
               'refused': sum(t.state == TrialState.PRUNED and 'refused' in t.user_attrs
                              for t in trials),
               'failed': sum(t.state == TrialState.FAIL for t in trials), 'best_file': None}
    base = [t for t in trials if t.user_attrs.get('baseline') and t.state == TrialState.COMPLETE]
    summary['baseline_cost'] = base[0].value if base else None
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    if not complete:
        return summary
    best = min(complete, key=lambda t: t.value)
    ctrl = tuning.controllers[label]
    params = trial_params(ctrl, best.params)
    tuned = {n: params[n] for n in ctrl['space']}
    summary.update(best_cost=best.value, best_trial=best.number, best_values=best.params,
                   tuned=tuned,
                   best_scenarios=best.user_attrs.get('scenarios', {}))
    header = [
        f'# {ctrl["algorithm"]}: tuned by `fo-control tune` (Optuna '
        f'{"random search" if tuning.sampler == "random" else "TPE"}), study '
        f'{study.study_name!r}',
        f'# storage {storage}',
        f'# budget {tuning.trials} trials: {summary["complete"]} complete, {summary["diverged"]} '
        f'diverged (pruned), {summary["refused"]} refused by the controller, '
        f'{summary["failed"]} failed; best trial #{best.number}, cost {best.value:.6g}'
        + (f' (the parameter file it started from: {summary["baseline_cost"]:.6g})'
           if summary['baseline_cost'] is not None else ''),
        f'# cost = {"geometric " if tuning.aggregate == "geometric" else ""}mean over scenarios '
        f'of [mean RMS e + {tuning.effort_weight:g} effort/window + '
        f'{tuning.saturation_weight:g} saturated fraction]',
        '# nominal scenarios (window t >= t_from): ' + ', '.join(
            f'{n} RMS max {v["rms_max"]:.4g} rad, saturated {100 * v["sat_frac"]:.1f} %'
            for n, v in summary['best_scenarios'].items()),
        '# tuned: ' + ', '.join(f'{n} = {_flow(v)}' for n, v in tuned.items()),
        f'# base file {ctrl["params_file"] or "config/" + ctrl["algorithm"] + ".yaml"}; '
        f'fo_control_ros {__version__}',
    ]
    text = _param_file_text(ctrl, params, header)
    path = os.path.join(outdir, f'{label}.yaml')
    with open(path, 'w') as f:
        f.write(text)
    # loads as shipped
    make_controller(ctrl['algorithm'], load_params(ctrl['algorithm'], path), defaults='code')
    summary['best_file'] = path
    return summary


def _num(x) -> str:
    # YAML 1.1 (PyYAML) reads '1e-06' as a string: the mantissa needs a dot; a whole float keeps
    # '.0' so ROS reads a double, not an integer
    s = f'{float(x):.9g}'
    if 'e' in s:
        return s.replace('e', '.0e') if '.' not in s.split('e')[0] else s
    return s if '.' in s or 'n' in s else s + '.0'


def _flow(v) -> str:
    if isinstance(v, list):
        return '[' + ', '.join(_flow(x) for x in v) + ']'
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, float):
        return _num(v)
    if isinstance(v, str) and re.fullmatch(r'[A-Za-z_][A-Za-z0-9_]*', v) and v not in (
            'true', 'false', 'null', 'yes', 'no', 'on', 'off'):
        return v
    return json.dumps(v)


def _param_file_text(ctrl, params, header) -> str:
    """An overlay parameter file (the layout of config/*.yaml): the header, then `stages` and the
    values of `params` (the law's and those stages') that differ from the ParamSpec defaults
    (`scaling` always: the values' meaning depends on it)."""
    from fo_control_ros.control import controller_class
    from fo_control_ros.control.base import validate_value
    algo = ctrl['algorithm']
    out = ['/**/controller:', '  ros__parameters:', f'    algorithm: {algo}']
    stages = list(params.get('stages') or [])
    if stages:
        # the base file's stages and their parameters go with the tuned law: without them the
        # file would fly another controller than the trials did
        out.append(f'    stages: {_flow(stages)}')
    for spec in controller_class(algo).param_specs(stages):
        if spec.name not in params:
            continue
        v = validate_value(algo, spec, params[spec.name])
        if spec.name == 'scaling' or v != validate_value(algo, spec, spec.default):
            out.append(f'    {spec.name}: {_flow(v)}')
    return '\n'.join(header + out) + '\n'
