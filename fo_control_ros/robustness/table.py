"""The robustness table driver: specs -> records (process pool) -> ratios -> JSON, CSV, heatmap.

Pass 1 flies every variant's nominal cells (their peak |u| sets the dead-zone break points),
pass 2 every single perturbation, pass 3 the two worst pairs combined (per model and maneuver:
the three single perturbations of different families with the largest mean ratio over the
variants give the pairs (1st, 2nd) and (1st, 3rd)), plus, on the full actuator model, the corner
of the delay and lag envelope (cells.ENVELOPE_CORNER). Cells are independent, so each pass maps
evaluate_cell over its specs (concurrent.futures here; any map works).
"""
import csv
import json
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from fo_control_ros.robustness.cells import (ENVELOPE_CORNER, PERTURBATIONS, SINGLE, evaluate_cell,
                                             variant_name)

CONTROLLERS = ('asc', 'dsac', 'fodsac', 'sac', 'pid')
# the five controllers, plus DSAC with the options that serve it best (docs/robustness.md 3d,
# 3e: the most accurate one, and the one that keeps the hard maneuver out of limit cycles) and
# ASC's file for delayed loops (3g: the most robust set)
FULL = {'variants': [{'controller': c} for c in CONTROLLERS]
        + [{'controller': 'dsac', 'options': ['offset', 'adzi']},
           {'controller': 'dsac', 'options': ['offset', 'adzi', 'delay']},
           {'controller': 'asc', 'params_file': 'asc_robust'}],
        'models': ('ideal', 'full'),
        'maneuvers': ('thesis', 'hard'), 'perturbations': SINGLE, 'duration': 20.0, 't_from': 5.0,
        'combined': True}
QUICK = {'variants': [{'controller': 'dsac'}, {'controller': 'pid'}], 'models': ('full',),
         'maneuvers': ('hard',),
         'perturbations': ('inertia_x2', 'input_delay_20ms', 'dead_zone', 'crazyflie'),
         'duration': 4.0,
         't_from': 1.5, 'combined': True}


def _mapper(workers):
    if workers <= 1:
        return None, map
    ex = ProcessPoolExecutor(workers)
    return ex, ex.map


def _spec(v, model, maneuver, pert, plan, peak=None):
    s = {'controller': v['controller'], 'options': list(v.get('options') or ()),
         'params_file': v.get('params_file'),
         'params': dict(v.get('params') or {}),
         'model': model, 'maneuver': maneuver, 'perturbation': pert, 'duration': plan['duration'],
         't_from': plan['t_from'], 'dt': plan.get('dt', 1e-3)}
    if peak is not None:
        s['peak_u'] = peak
    return s


def worst_pairs(records, model, maneuver, n=2):
    """The n worst pairs of single perturbations of different families (mean ratio over
    variants)."""
    score = {}
    for r in records:
        if r['model'] == model and r['maneuver'] == maneuver and not r['combined'] \
                and r['perturbation'] != 'nominal':
            score.setdefault(r['perturbation'], []).append(min(r['ratio'], 1e6))
    ranked = sorted(score, key=lambda p: -float(np.mean(score[p])))
    picked = []
    for p in ranked:
        if PERTURBATIONS[p][1] not in {PERTURBATIONS[q][1] for q in picked} and p != 'crazyflie':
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
    return records


def run_table(plan, workers=2, log=print):
    ex, mapper = _mapper(workers)
    try:
        nominal = [_spec(v, m, mn, 'nominal', plan) for v in plan['variants']
                   for m in plan['models'] for mn in plan['maneuvers']]
        records = list(mapper(evaluate_cell, nominal))
        log(f'nominal: {len(records)} cells')
        peak = {(r['variant'], r['model'], r['maneuver']): r['peak_u'] for r in records}
        singles = [_spec(v, m, mn, p, plan, peak[(variant_name(v), m, mn)])
                   for v in plan['variants'] for m in plan['models'] for mn in plan['maneuvers']
                   for p in plan['perturbations']]
        records += list(mapper(evaluate_cell, singles))
        log(f'single perturbations: {len(singles)} cells')
        fill_ratios(records)
        if plan.get('combined'):
            combos = []
            for m in plan['models']:
                for mn in plan['maneuvers']:
                    pairs = worst_pairs(records, m, mn)
                    for pair in pairs + _corner(plan, m, pairs):
                        combos += [
                            _spec(v, m, mn, pair, plan, peak[(variant_name(v), m, mn)])
                            for v in plan['variants']]
            records += list(mapper(evaluate_cell, combos))
            log(f'combined: {len(combos)} cells')
            fill_ratios(records)
    finally:
        if ex is not None:
            ex.shutdown()
    return records


def write_outputs(records, outdir, goals=None):
    os.makedirs(outdir, exist_ok=True)
    paths = {'json': os.path.join(outdir, 'robustness.json'),
             'csv': os.path.join(outdir, 'robustness.csv'),
             'png': os.path.join(outdir, 'robustness.png')}
    with open(paths['json'], 'w') as f:
        json.dump(records, f, indent=1)
    cols = ('controller', 'variant', 'model', 'maneuver', 'perturbation', 'combined', 'rms_roll',
            'rms_pitch',
            'rms_yaw', 'ratio', 'max_abs_e', 'saturated', 'diverged', 'gain_slope',
            'estimate_slope')
    with open(paths['csv'], 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in records:
            w.writerow([r['controller'], r['variant'], r['model'], r['maneuver'],
                        r['perturbation'], r['combined'],
                        *[f'{x:.6g}' for x in r['rms']], f'{r["ratio"]:.6g}',
                        f'{r["max_abs_e"]:.6g}',
                        f'{r["saturated"]:.4f}', r['diverged'], f'{r["gain_slope"]:.4g}',
                        f'{r.get("estimate_slope", 0.0):.4g}'])
    heatmap(records, paths['png'])
    if goals is not None:
        paths['goals'] = os.path.join(outdir, 'robustness_goals.json')
        with open(paths['goals'], 'w') as f:
            json.dump(goals, f, indent=1)
    return paths


def heatmap(records, path):
    """log10(ratio) per (variant, model, maneuver) row and perturbation column; D marks
    divergence."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    rows = sorted({(r['variant'], r['model'], r['maneuver']) for r in records})
    cols = [p for p in ['nominal', *SINGLE] if any(r['perturbation'] == p for r in records)]
    cols += sorted({r['perturbation'] for r in records if r['combined']})
    M = np.full((len(rows), len(cols)), np.nan)
    div = []
    for r in records:
        i, j = rows.index((r['variant'], r['model'], r['maneuver'])), cols.index(r['perturbation'])
        M[i, j] = np.log10(max(r['ratio'], 1e-3))
        if r['diverged']:
            div.append((i, j))
    fig, ax = plt.subplots(figsize=(1.0 + 0.55 * len(cols), 1.2 + 0.28 * len(rows)))
    im = ax.imshow(M, cmap='RdYlGn_r', vmin=-0.5, vmax=2.0, aspect='auto')
    for i, j in div:
        ax.text(j, i, 'D', ha='center', va='center', fontsize=7, color='k')
    ax.set_xticks(range(len(cols)), [c.replace('&', '\n&') for c in cols], rotation=70, fontsize=6)
    ax.set_yticks(range(len(rows)), ['/'.join(r) for r in rows], fontsize=6)
    fig.colorbar(im, ax=ax, label='log10(RMS ratio to nominal)')
    ax.set_title('robustness: RMS ratio to the variant\'s nominal (D: diverged)', fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def summary(records):
    """Lines: per variant, the worst single and combined ratio, divergences, worst saturation."""
    out = []
    for v in sorted({r['variant'] for r in records}):
        rs = [r for r in records if r['variant'] == v]
        single = [r for r in rs if not r['combined'] and r['perturbation'] != 'nominal']
        comb = [r for r in rs if r['combined']]
        ws = max(single, key=lambda r: r['ratio']) if single else None
        wc = max(comb, key=lambda r: r['ratio']) if comb else None
        out.append(f'{v:14s} worst single x{ws["ratio"]:.3g} '
                   f'({ws["model"]}/{ws["maneuver"]}/{ws["perturbation"]})'
                   + (f', worst combined x{wc["ratio"]:.3g} '
                      f'({wc["model"]}/{wc["maneuver"]}/{wc["perturbation"]})'
                      if wc else '')
                   + f', diverged {sum(r["diverged"] for r in rs)}, max saturated '
                     f'{max(r["saturated"] for r in rs):.3f}'
                   + f', max gain slope {max(r["gain_slope"] for r in rs):.3g}/s'
                   + (f', dead-zone estimates {est:.3g}/s'
                      if (est := max(r.get('estimate_slope', 0.0) for r in rs)) else ''))
    return out
