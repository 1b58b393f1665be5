"""The robustness table driver: specs -> records (process pool) -> ratios -> JSON, CSV, heatmap.

Pass 1 flies every variant's nominal cells (their peak |u| sets the dead-zone break points),
pass 2 every single perturbation, pass 3 the two worst pairs combined (per model and maneuver:
the three single perturbations of different families with the largest mean ratio over the
variants give the pairs (1st, 2nd) and (1st, 3rd)), plus, on the full actuator model, the corner
of the delay and lag envelope (ENVELOPE_CORNER). Cells are independent, so each pass maps
evaluate_cell over its specs on an executor (campaign.executor: inline, process pool, Dask).

Two ratios per record: `pid_ratio`, the headline, is the record's max-axis RMS over the PID's
(config/pid.yaml, variant 'pid') on the same model, maneuver and perturbation (the PID is flown
whenever the plan lacks it); `ratio` is max over axes of its RMS over its own variant's nominal.
"""
import csv
import json
import os

import numpy as np

from fo_control_ros.campaign.executor import executor
from fo_control_ros.robustness.cells import evaluate_cell, variant_name
from fo_control_ros.simulation.perturbations import ENVELOPE_CORNER, PERTURBATIONS, SINGLE

BASELINE = 'pid'      # the variant pid_ratio divides by: the shipped config/pid.yaml

CONTROLLERS = ('asc', 'dsac', 'fodsac', 'sac', 'pid')
# the five controllers, plus DSAC with the options that serve it best (docs/robustness.md 3d,
# 3e: the most accurate one, and the one that keeps the hard maneuver out of limit cycles) and
# ASC's file for delayed loops (3g: the most robust set)
FULL = {'variants': [{'controller': c} for c in CONTROLLERS]
        + [{'controller': 'dsac', 'options': ['offset', 'adzi']},
           {'controller': 'dsac', 'options': ['offset', 'adzi', 'delay']},
           {'controller': 'asc', 'params_file': 'asc_robust'}]
        # the ablation: each adaptive file with its adaptation frozen at the initial gains
        + [{'controller': c, 'options': ['frozen']} for c in ('asc', 'dsac', 'fodsac')],
        'models': ('ideal', 'full'),
        'maneuvers': ('thesis', 'hard'), 'perturbations': SINGLE, 'duration': 20.0, 't_from': 5.0,
        'combined': True}
QUICK = {'variants': [{'controller': 'dsac'}, {'controller': 'pid'}], 'models': ('full',),
         'maneuvers': ('hard',),
         'perturbations': ('inertia_x2', 'input_delay_20ms', 'dead_zone', 'crazyflie'),
         'duration': 4.0,
         't_from': 1.5, 'combined': True}


def _spec(v, model, maneuver, pert, plan, peak=None):
    s = {'controller': v['controller'], 'options': list(v.get('options') or ()),
         'params_file': v.get('params_file'),
         'params': dict(v.get('params') or {}),
         'model': model, 'maneuver': maneuver, 'perturbation': pert, 'duration': plan['duration'],
         't_from': plan['t_from'], 'dt': plan.get('dt', 1e-3)}
    if peak is not None:
        s['peak_u'] = peak
    return s


def worst_pairs(records, model, maneuver, n=2, variants=None):
    """The n worst pairs of single perturbations of different families (mean ratio over
    `variants`, default all)."""
    score = {}
    for r in records:
        if variants is not None and r['variant'] not in variants:
            continue
        if r['model'] == model and r['maneuver'] == maneuver and not r['combined'] \
                and r['perturbation'] != 'nominal':
            score.setdefault(r['perturbation'], []).append(min(r['ratio'], 1e6))
    ranked = sorted(score, key=lambda p: -float(np.mean(score[p])))
    picked = []
    for p in ranked:
        families = {PERTURBATIONS[q].family for q in picked}
        if PERTURBATIONS[p].family not in families and p != 'crazyflie':
            picked.append(p)
        if len(picked) == n + 1:
            break
    return [f'{picked[0]}&{q}' for q in picked[1:]] if len(picked) > 1 else []


def _corner(plan, model, pairs):
    """[ENVELOPE_CORNER] on the full actuator model (the motor lag acts there only) when both its
    parts are in the plan and the worst pairs do not already have it."""
    parts = set(ENVELOPE_CORNER.split('&'))
    if model != 'full' or not parts <= set(plan['perturbations']) or any(
            set(p.split('&')) == parts for p in pairs):
        return []
    return [ENVELOPE_CORNER]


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


def run_table(plan, workers=2, log=print, kind='process'):
    """Every record of the plan (module docstring); `kind` is the executor."""
    asked = [variant_name(v) for v in plan['variants']]
    variants = list(plan['variants'])
    if BASELINE not in asked:
        variants.append({'controller': BASELINE})
    with executor(kind, workers, log=log) as mapper:
        nominal = [_spec(v, m, mn, 'nominal', plan) for v in variants
                   for m in plan['models'] for mn in plan['maneuvers']]
        records = list(mapper(evaluate_cell, nominal))
        log(f'nominal: {len(records)} cells')
        peak = {(r['variant'], r['model'], r['maneuver']): r['peak_u'] for r in records}
        singles = [_spec(v, m, mn, p, plan, peak[(variant_name(v), m, mn)])
                   for v in variants for m in plan['models'] for mn in plan['maneuvers']
                   for p in plan['perturbations']]
        records += list(mapper(evaluate_cell, singles))
        log(f'single perturbations: {len(singles)} cells')
        fill_ratios(records)
        if plan.get('combined'):
            combos = []
            for m in plan['models']:
                for mn in plan['maneuvers']:
                    pairs = worst_pairs(records, m, mn, variants=asked)
                    for pair in pairs + _corner(plan, m, pairs):
                        combos += [
                            _spec(v, m, mn, pair, plan, peak[(variant_name(v), m, mn)])
                            for v in variants]
            records += list(mapper(evaluate_cell, combos))
            log(f'combined: {len(combos)} cells')
            fill_ratios(records)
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


def markdown(records):
    """The table as Markdown: one row per (model, maneuver, perturbation), one column per
    variant, each cell `pid_ratio` (ratio to the own nominal; D: diverged), then the perturbations'
    definitions (simulation/perturbations.py)."""
    variants = sorted({r['variant'] for r in records}, key=lambda v: (v != BASELINE, v))
    by = {(r['model'], r['maneuver'], r['perturbation'], r['variant']): r for r in records}
    order = ['nominal', *SINGLE]
    cells = sorted({(r['model'], r['maneuver'], r['perturbation']) for r in records},
                   key=lambda c: (c[0], c[1], order.index(c[2]) if c[2] in order else 1e3, c[2]))
    dur = sorted({r.get('duration') for r in records if r.get('duration')})
    lines = [f'Cells of {", ".join(f"{d:g}" for d in dur)} s. Each entry: RMS / the PID\'s RMS on '
             f'the same cell (the headline), in brackets the ratio to the variant\'s own nominal; '
             f'pid: its RMS in rad. D: diverged.', '',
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


def update_doc(path, records):
    """Replace the generated section of a Markdown file (between BEGIN and END) by markdown()."""
    with open(path) as f:
        text = f.read()
    if BEGIN not in text or END not in text:
        raise ValueError(f'{path}: no generated section ({BEGIN} ... {END})')
    head, rest = text.split(BEGIN, 1)
    tail = rest.split(END, 1)[1]
    with open(path, 'w') as f:
        f.write(f'{head}{BEGIN}\n{markdown(records)}\n{END}{tail}')
    return path
