"""The robustness table: a campaign of the one engine (campaign/), rows -> records -> ratios ->
JSON, CSV, heatmap, the Markdown table.

The table is the campaign sim/campaigns/robustness.yaml: controller variants x {maneuver, model}
scenarios x the named perturbations, with the combined stage (campaign.combine: per model and
maneuver the two worst pairs of different families, plus the delay and lag corner on the full
model). `fo-control robustness` loads it, narrows it to the asked variants, models, maneuvers and
perturbations (table_campaign), and runs it with campaign.engine.run_campaign, as `fo-control
campaign robustness` does; the rows (results.parquet) become the table's records here.

Two ratios per record: `pid_ratio`, the headline, is the record's max-axis RMS over the PID's
(config/pid.yaml, variant 'pid') on the same model, maneuver and perturbation (the PID is flown
whenever the plan lacks it); `ratio` is max over axes of its RMS over its own variant's nominal.
"""
import csv
import json
import math
import os
import tempfile

import numpy as np
import yaml

from fo_control_ros.campaign.variants import variant_name
from fo_control_ros.simulation.perturbations import PERTURBATIONS, SINGLE

BASELINE = 'pid'      # the variant pid_ratio divides by: the shipped config/pid.yaml
CAMPAIGN = 'robustness'   # sim/campaigns/robustness.yaml: the table

QUICK = {'variants': [{'controller': 'dsac'}, {'controller': 'pid'}], 'models': ('full',),
         'maneuvers': ('hard',),
         'perturbations': ('inertia_x2', 'input_delay_20ms', 'dead_zone', 'crazyflie'),
         'duration': 4.0,
         't_from': 1.5, 'combined': True}
# columns reported as 1e9 when not finite (JSON has no inf)
_FINITE = ('max_abs_e', 'gain_slope', 'estimate_slope', 'offset', 'gain_travel', 'hf_fraction')
AXES = ('roll', 'pitch', 'yaw')


def controller_entry(v):
    """A campaign controller entry of a variant {'controller', 'params_file', 'options',
    'params'}."""
    e = {'algorithm': v['controller']}
    if v.get('params_file'):
        e['params_file'] = v['params_file']
    if v.get('options'):
        e['overlays'] = list(v['options'])
    if v.get('params'):
        e['params'] = dict(v['params'])
    return e


def campaign_dict(plan):
    """The campaign (a dict, as in a campaign file) of a plan {variants, models, maneuvers,
    perturbations, duration, t_from, dt, combined, core (default auto)}."""
    return table_campaign(
        {'name': CAMPAIGN, 'controllers': {variant_name(v): controller_entry(v)
                                           for v in plan['variants']},
         'scenarios': [{'maneuver': mn, 'model': m} for m in plan['models']
                       for mn in plan['maneuvers']],
         'overrides': {'duration': float(plan['duration']), 'dt': float(plan.get('dt', 1e-3))},
         'perturbations': [{'name': 'nominal'}] + [{'apply': p} for p in plan['perturbations']],
         'metrics': {'t_from': float(plan['t_from']), 'names': ['rms', 'max_abs_e']},
         'combined': bool(plan.get('combined')), 'core': plan.get('core', 'auto')})


def table_campaign(data, variants=None, models=None, maneuvers=None, perturbations=None,
                   duration=None, combined=None, core=None):
    """The table's campaign dict narrowed: variants (parsed variant dicts) replace the
    controllers, models / maneuvers / single perturbations replace the table's, duration the run
    length (the metrics window then starts at most a third into it), core the closed-loop core of
    the cells; the PID baseline is added when absent (and the combined pairs are then chosen by
    the asked variants only)."""
    import copy
    data = copy.deepcopy(data)
    if variants is not None:
        data['controllers'] = {variant_name(v): controller_entry(v) for v in variants}
    if models is not None or maneuvers is not None:
        have = data['scenarios']
        models = models or list(dict.fromkeys(x.get('model', 'full') for x in have))
        maneuvers = maneuvers or list(dict.fromkeys(x['maneuver'] for x in have))
        data['scenarios'] = [{'maneuver': mn, 'model': m} for m in models for mn in maneuvers]
    if perturbations is not None:
        data['perturbations'] = [{'name': 'nominal'}] + [{'apply': p} for p in perturbations]
    if duration is not None:
        data['overrides'] = dict(data.get('overrides') or {}, duration=float(duration))
        met = data.setdefault('metrics', {})
        met['t_from'] = min(float(met.get('t_from', 5.0)), duration / 3)
    if combined is not None:
        data['combined'] = combined
    if core is not None:
        data['core'] = core
    asked = list(data['controllers'])
    if BASELINE not in asked:
        data['controllers'][BASELINE] = {'algorithm': BASELINE}
        if data.get('combined'):
            c = {} if data['combined'] is True else dict(data['combined'])
            data['combined'] = dict(c, scored_by=asked)
    return data


def load_table_campaign():
    """The table's campaign dict: sim/campaigns/robustness.yaml."""
    from fo_control_ros.models.config import load_yaml, resolve
    return load_yaml(resolve(CAMPAIGN, 'campaigns', 'campaign'))


def record(row, cell):
    """The table's record of a campaign row (robustness.cells describes the keys)."""
    if row['error']:
        raise ValueError(f'cell {cell["controller"]} / {cell["scenario"]} / '
                         f'{cell["perturbation"]}: {row["error"]}')
    data = cell['scenario_data']
    rec = {'controller': cell['algorithm'], 'variant': cell['controller'],
           'model': (data.get('plant') or {}).get('actuator', 'ideal'),
           'maneuver': data.get('_maneuver', cell['scenario']),
           'perturbation': cell['perturbation'], 'combined': '&' in cell['perturbation'],
           'duration': float(data['duration']),
           'rms': [row[f'rms_{a}'] for a in AXES], 'max_abs_e': row['max_abs_e'],
           'saturated': row['sat_frac'], 'diverged': bool(row['diverged']),
           'hf_fraction': row['hf_fraction'], 'offset': row['offset'],
           'gain_travel': row['gain_travel'], 'gain_slope': row['gain_slope'],
           'estimate_slope': row['estimate_slope'],
           'peak_u': [row[f'peak_u_{a}'] for a in AXES], 'ratio': None, 'pid_ratio': None,
           'physical': json.loads(row['physical'] or '{}'), 'wall': row['wall_s'],
           'core': row.get('core')}
    rec['rms'] = [x if math.isfinite(x) else 1e9 for x in rec['rms']]
    for k in _FINITE:
        if not math.isfinite(rec[k]):
            rec[k] = 1e9
    return rec


def run_campaign_table(data, workers=2, log=print, kind='process', outdir=None):
    """Every record of the table's campaign dict `data`, run by the campaign engine in `outdir`
    (results.parquet there; finished cells are not flown again) or a temporary directory."""
    from fo_control_ros.campaign.engine import run_campaign
    from fo_control_ros.campaign.spec import campaign_from_dict
    from fo_control_ros.campaign.store import ResultStore
    campaign = campaign_from_dict(data, name=CAMPAIGN)
    with tempfile.TemporaryDirectory() as tmp:
        out = outdir or tmp
        os.makedirs(out, exist_ok=True)
        with open(os.path.join(out, 'campaign.yaml'), 'w') as f:    # what `report` reads
            yaml.safe_dump(data, f, sort_keys=False)
        run_campaign(campaign, out, workers=workers, progress=False, log=log, executor=kind)
        rows = {r['cell_id']: r for r in ResultStore(out, campaign.metric_names).read()
                .to_pylist()}
    return fill_ratios([record(rows[c['cell_id']], c) for c in campaign.cells])


def run_table(plan, workers=2, log=print, kind='process', outdir=None):
    """Every record of the plan (campaign_dict); `kind` is the executor."""
    return run_campaign_table(campaign_dict(plan), workers, log, kind, outdir)


def fill_ratios(records):
    """ratio = max over axes of rms / the same variant's nominal rms (same model and maneuver)."""
    nom = {
        (r['variant'], r['model'], r['maneuver']): r['rms'] for r in records
        if r['perturbation'] == 'nominal'}
    for r in records:
        base = nom.get((r['variant'], r['model'], r['maneuver']))
        r['ratio'] = None if base is None else float(
            max(a / max(b, 1e-12) for a, b in zip(r['rms'], base)))
    pid = {(r['model'], r['maneuver'], r['perturbation']): max(r['rms']) for r in records
           if r['variant'] == BASELINE}
    for r in records:
        base = pid.get((r['model'], r['maneuver'], r['perturbation']))
        r['pid_ratio'] = None if base is None else float(max(r['rms']) / max(base, 1e-12))
    return records


def _g(x):
    return '' if x is None else f'{x:.6g}'


def write_outputs(records, outdir, goals=None):
    os.makedirs(outdir, exist_ok=True)
    paths = {'json': os.path.join(outdir, 'robustness.json'),
             'csv': os.path.join(outdir, 'robustness.csv'),
             'png': os.path.join(outdir, 'robustness.png')}
    with open(paths['json'], 'w') as f:
        json.dump(records, f, indent=1)
    cols = ('controller', 'variant', 'model', 'maneuver', 'perturbation', 'combined', 'rms_roll',
            'rms_pitch',
            'rms_yaw', 'pid_ratio', 'ratio', 'max_abs_e', 'saturated', 'diverged', 'hf_fraction',
            'offset', 'gain_travel', 'gain_slope', 'estimate_slope')
    with open(paths['csv'], 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in records:
            w.writerow([r['controller'], r['variant'], r['model'], r['maneuver'],
                        r['perturbation'], r['combined'],
                        *[f'{x:.6g}' for x in r['rms']], _g(r['pid_ratio']), _g(r['ratio']),
                        f'{r["max_abs_e"]:.6g}',
                        f'{r["saturated"]:.4f}', r['diverged'], f'{r["hf_fraction"]:.4g}',
                        f'{r["offset"]:.4g}', f'{r["gain_travel"]:.4g}',
                        f'{r["gain_slope"]:.4g}', f'{r.get("estimate_slope", 0.0):.4g}'])
    heatmap(records, paths['png'])
    if goals is not None:
        paths['goals'] = os.path.join(outdir, 'robustness_goals.json')
        with open(paths['goals'], 'w') as f:
            json.dump(goals, f, indent=1)
    return paths


def heatmap(records, path):
    """log10(pid_ratio) per (variant, model, maneuver) row and perturbation column, the ratio as
    text; D marks divergence (campaign.report.heatmap_png)."""
    from fo_control_ros.campaign.report import heatmap_png
    rows = sorted({(r['variant'], r['model'], r['maneuver']) for r in records})
    cols = [p for p in ['nominal', *SINGLE] if any(r['perturbation'] == p for r in records)]
    cols += sorted({r['perturbation'] for r in records if r['combined']})
    M = np.full((len(rows), len(cols)), np.nan)
    text = [['' for _ in cols] for _ in rows]
    for r in records:
        i, j = rows.index((r['variant'], r['model'], r['maneuver'])), cols.index(r['perturbation'])
        q = r.get('pid_ratio')
        if q is not None:
            M[i, j] = np.log10(max(q, 1e-3))
            text[i][j] = f'{q:.2g}'
        if r['diverged']:
            text[i][j] = 'D'
    return heatmap_png(path, M, ['/'.join(r) for r in rows],
                       [c.replace('&', '\n&') for c in cols], text,
                       'robustness: RMS over the PID\'s on the same cell (D: diverged)',
                       'log10(RMS / PID RMS)', vmin=-1.0, vmax=1.0, fontsize=6)


def _where(r):
    return f'{r["model"]}/{r["maneuver"]}/{r["perturbation"]}'


def summary(records):
    """Lines: per variant, accuracy against the PID (cells at or below its RMS, the worst
    pid_ratio), then the worst single and combined ratio to its own nominal, divergences, worst
    saturation, gain slopes."""
    out = []
    for v in sorted({r['variant'] for r in records}):
        rs = [r for r in records if r['variant'] == v]
        single = [r for r in rs if not r['combined'] and r['perturbation'] != 'nominal']
        comb = [r for r in rs if r['combined']]
        q = [r for r in rs if r.get('pid_ratio') is not None]
        wq = max(q, key=lambda r: r['pid_ratio']) if q else None
        ws = max(single, key=lambda r: r['ratio']) if single else None
        wc = max(comb, key=lambda r: r['ratio']) if comb else None
        out.append(f'{v:14s} '
                   + (f'vs pid: <= 1 on {sum(r["pid_ratio"] <= 1.0 for r in q)}/{len(q)} '
                      f'cells, worst x{wq["pid_ratio"]:.3g} ({_where(wq)}); ' if wq and v != 'pid'
                      else '')
                   + (f'worst single x{ws["ratio"]:.3g} ({_where(ws)})' if ws else 'nominal only')
                   + (f', worst combined x{wc["ratio"]:.3g} ({_where(wc)})' if wc else '')
                   + f', diverged {sum(r["diverged"] for r in rs)}, max saturated '
                     f'{max(r["saturated"] for r in rs):.3f}'
                   + f', max gain slope {max(r["gain_slope"] for r in rs):.3g}/s'
                   + (f', dead-zone estimates {est:.3g}/s'
                      if (est := max(r.get('estimate_slope', 0.0) for r in rs)) else ''))
    return out


BEGIN, END = '<!-- generated: fo-control robustness --doc -->', '<!-- end of generated table -->'


def markdown(records, command=None):
    """The table as Markdown: one row per (model, maneuver, perturbation), one column per
    variant, each cell `pid_ratio` (ratio to the own nominal; D: diverged), then the perturbations'
    definitions (simulation/perturbations.py); `command`: the command that flew it, shown first.
    """
    variants = sorted({r['variant'] for r in records}, key=lambda v: (v != BASELINE, v))
    by = {(r['model'], r['maneuver'], r['perturbation'], r['variant']): r for r in records}
    order = ['nominal', *SINGLE]
    cells = sorted({(r['model'], r['maneuver'], r['perturbation']) for r in records},
                   key=lambda c: (c[0], c[1], order.index(c[2]) if c[2] in order else 1e3, c[2]))
    dur = sorted({r.get('duration') for r in records if r.get('duration')})
    lines = ([f'Generated by `{command} --doc docs/robustness.md` (the records: '
              f'docs/robustness.json).', ''] if command else [])
    lines += [f'Cells of {", ".join(f"{d:g}" for d in dur)} s. Each entry: RMS / the PID\'s RMS '
              f'on the same cell (the headline), in brackets the ratio to the variant\'s own '
              f'nominal; pid: its RMS in rad. D: diverged.', '',
             '| model | maneuver | perturbation | ' + ' | '.join(variants) + ' |',
             '|---|---|---|' + '---|' * len(variants)]
    for m, mn, p in cells:
        row = []
        for v in variants:
            r = by.get((m, mn, p, v))
            if r is None:
                row.append('')
            elif r['diverged']:
                row.append('D')
            elif v == BASELINE:
                row.append(f'{max(r["rms"]):.3g} ({r["ratio"]:.3g})')
            else:
                q = r.get('pid_ratio')
                row.append(f'{q:.3g} ({r["ratio"]:.3g})' if q is not None else '')
        lines.append(f'| {m} | {mn} | {p} | ' + ' | '.join(row) + ' |')
    lines += ['', '| perturbation | what it does |', '|---|---|']
    lines += [f'| `{k}` | {p.description} |' for k, p in PERTURBATIONS.items()]
    return '\n'.join(lines)


def records_path(doc):
    """The records file of a generated doc: docs/robustness.md -> docs/robustness.json."""
    return os.path.splitext(doc)[0] + '.json'


def doc_records(records):
    """The records as the doc keeps them: sorted, without the wall time and the core that flew
    them (not results)."""
    keep = [{k: v for k, v in r.items() if k not in ('wall', 'core')} for r in records]
    return sorted(keep, key=lambda r: (r['variant'], r['model'], r['maneuver'], r['perturbation']))


def update_doc(path, records, command=None):
    """Replace the generated section of a Markdown file (between BEGIN and END) by markdown(),
    and write the records beside it (records_path: what the section is made of)."""
    with open(path) as f:
        text = f.read()
    if BEGIN not in text or END not in text:
        raise ValueError(f'{path}: no generated section ({BEGIN} ... {END})')
    head, rest = text.split(BEGIN, 1)
    tail = rest.split(END, 1)[1]
    records = doc_records(records)
    with open(records_path(path), 'w') as f:
        json.dump({'command': command, 'records': records}, f, indent=1)
        f.write('\n')
    with open(path, 'w') as f:
        f.write(f'{head}{BEGIN}\n{markdown(records, command)}\n{END}{tail}')
    return path


def doc_section(path):
    """The generated section of a Markdown file (between BEGIN and END)."""
    with open(path) as f:
        text = f.read()
    return text.split(BEGIN, 1)[1].split(END, 1)[0].strip('\n')
