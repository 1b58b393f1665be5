"""The robustness table's pass/fail questions, asked of its records (docs/robustness.md section 5).

For each adaptive variant of a table:
- bounded: within `single` x of its nominal RMS on every single perturbation, within `combined` x
  on the combined ones, no cell diverged, none saturated more than `saturated` of the time;
- beats the baseline: on every cell where the baseline (the PID) degrades more than `single` x,
  the variant degrades less than the baseline;
- more accurate than the baseline, on the same cells: the variant's max-axis RMS is below the
  baseline's (an absolute comparison: a ratio reads a better nominal as more degradation);
- settled: on every cell, nominal included, the adaptive gains' final relative slope
  (`gain_slope`) is below `slope` per second. The goal asks it of 60 s runs (`--duration 60`); a
  shorter table asks it of gains that had less time to settle.
Each answer lists the cells that fail it, so a table says where a controller falls short.
"""

SINGLE_LIMIT, COMBINED_LIMIT, SATURATED_LIMIT, SLOPE_LIMIT = 2.0, 3.0, 0.05, 1e-3
SETTLED_DURATION = 60.0   # s: the run length the settled question is asked of


def _key(r):
    return r['model'], r['maneuver'], r['perturbation']


def _cell(r):
    return {'model': r['model'], 'maneuver': r['maneuver'], 'perturbation': r['perturbation'],
            'ratio': r['ratio'], 'saturated': r['saturated'], 'diverged': r['diverged']}


def _unsettled(r):
    return dict(_cell(r), gain_slope=r['gain_slope'], duration=r.get('duration'))


def check_goals(records, baseline='pid', single=SINGLE_LIMIT, combined=COMBINED_LIMIT,
                saturated=SATURATED_LIMIT, slope=SLOPE_LIMIT):
    """{variant: {'bounded': [...], 'beats_baseline': [...], 'more_accurate': [...],
    'settled': [...], 'cells': n}} (the failing cells) for every variant but the baseline; a
    failing cell of 'beats_baseline' also carries the baseline's ratio, one of 'more_accurate'
    both max-axis RMS, one of 'settled' its gain slope and duration. Nominal cells count for
    divergence, saturation and settling only. Without the baseline in the records the two
    comparisons with it are None."""
    base = {_key(r): r for r in records if r['variant'] == baseline}
    out = {}
    for v in sorted({r['variant'] for r in records} - {baseline}):
        rs = [r for r in records if r['variant'] == v]
        bounded, beats, accurate = [], [], []
        settled = [_unsettled(r) for r in rs if not r['gain_slope'] < slope]
        for r in rs:
            limit = combined if r['combined'] else single
            nominal = r['perturbation'] == 'nominal'
            if r['diverged'] or r['saturated'] > saturated or (not nominal and
                                                                not r['ratio'] <= limit):
                bounded.append(_cell(r))
            b = base.get(_key(r))
            if nominal or b is None or not b['ratio'] > single:
                continue
            if not (r['ratio'] < b['ratio'] and not r['diverged']):
                beats.append(dict(_cell(r), baseline_ratio=b['ratio']))
            if not (max(r['rms']) < max(b['rms']) and not r['diverged']):
                accurate.append(dict(_cell(r), rms=max(r['rms']), baseline_rms=max(b['rms'])))
        out[v] = {'bounded': bounded, 'beats_baseline': beats if base else None,
                  'more_accurate': accurate if base else None, 'settled': settled,
                  'cells': len(rs)}
    return out


def goal_lines(goals, baseline='pid'):
    """One line per variant: how many cells fail each goal, and the worst of them."""
    def worst(cells):
        if cells is None:
            return f'no {baseline} in the table'
        if not cells:
            return 'met'
        w = max(cells, key=lambda c: (c['diverged'], c['ratio']))
        return (f'{len(cells)} cell(s) fail, worst {w["model"]}/{w["maneuver"]}/'
                f'{w["perturbation"]} x{w["ratio"]:.3g}' + (' diverged' if w['diverged'] else ''))

    def steepest(cells):
        if not cells:
            return 'met'
        w = max(cells, key=lambda c: c['gain_slope'])
        return (f'{len(cells)} cell(s) fail, worst {w["model"]}/{w["maneuver"]}/'
                f'{w["perturbation"]} {w["gain_slope"]:.3g}/s')

    lines = []
    for v, g in goals.items():
        durations = {c['duration'] for c in g['settled'] if c.get('duration') is not None}
        short = (f' (runs of {min(durations):g} s; the goal is for {SETTLED_DURATION:g} s)'
                 if durations and min(durations) < SETTLED_DURATION else '')
        lines.append(f'{v:14s} within {SINGLE_LIMIT:g}x/{COMBINED_LIMIT:g}x, no divergence, '
                     f'saturated <= {SATURATED_LIMIT:.0%}: {worst(g["bounded"])}; '
                     f'degrades less than {baseline} where it degrades > {SINGLE_LIMIT:g}x: '
                     f'{worst(g["beats_baseline"])}; smaller RMS than {baseline} there: '
                     f'{worst(g["more_accurate"])}; gains settled (slope < {SLOPE_LIMIT:g}/s): '
                     f'{steepest(g["settled"])}{short}')
    return lines


# accuracy against the PID (the table's headline)
PID_LIMIT, PID_DEGRADED_LIMIT, FODSAC_PID_LIMIT = 1.0, 0.5, 1.2
OFFSET_LIMIT, HF_LIMIT, ABLATION_LIMIT = 2.0, 0.1, 1.5
ADAPTATION_CELLS = ('payload', 'inertia', 'disturbance')


def accuracy_goals(records, baseline='pid'):
    """{variant: {question: [failing cells]}} for the accuracy questions against the PID:
    pid      pid_ratio <= 1 on every cell (FO-DSAC: 1.2), <= 0.5 where the PID degrades more than
             2x its own nominal;
    offset   on the disturbance_* cells, offset <= 2x the variant's nominal max-axis RMS;
    hf       hf_fraction <= 0.1 on every cell without a dead zone;
    frozen   (variants with a '+frozen' twin in the table) the twin's RMS >= 1.5x this one's on
             the payload, inertia and disturbance cells.
    A failing cell carries the value that fails."""
    by = {(r['variant'], r['model'], r['maneuver'], r['perturbation']): r for r in records}
    out = {}
    for v in sorted({r['variant'] for r in records} - {baseline}):
        rs = [r for r in records if r['variant'] == v]
        limit = FODSAC_PID_LIMIT if rs[0]['controller'] == 'fodsac' else PID_LIMIT
        g = {'pid': [], 'offset': [], 'hf': [], 'frozen': []}
        for r in rs:
            cell = {'model': r['model'], 'maneuver': r['maneuver'],
                    'perturbation': r['perturbation']}
            q = r.get('pid_ratio')
            b = by.get((baseline, r['model'], r['maneuver'], r['perturbation']))
            lim = limit
            if b is not None and b.get('ratio') is not None and b['ratio'] > 2.0:
                lim = min(limit, PID_DEGRADED_LIMIT)
            if q is not None and (r['diverged'] or q > lim):
                g['pid'].append(dict(cell, pid_ratio=q, limit=lim))
            nom = by.get((v, r['model'], r['maneuver'], 'nominal'))
            if r['perturbation'].startswith('disturbance_') and nom is not None \
                    and not r['offset'] <= OFFSET_LIMIT * max(nom['rms']):
                g['offset'].append(dict(cell, offset=r['offset'], nominal_rms=max(nom['rms'])))
            if 'dead_zone' not in r['perturbation'] and not r['hf_fraction'] <= HF_LIMIT:
                g['hf'].append(dict(cell, hf_fraction=r['hf_fraction']))
            twin = by.get((v + '+frozen', r['model'], r['maneuver'], r['perturbation']))
            if twin is not None and any(k in r['perturbation'] for k in ADAPTATION_CELLS) \
                    and not max(twin['rms']) >= ABLATION_LIMIT * max(r['rms']):
                g['frozen'].append(dict(cell, frozen_over_adaptive=max(twin['rms'])
                                        / max(max(r['rms']), 1e-12)))
        if not any(k[0] == v + '+frozen' for k in by):
            g['frozen'] = None          # no ablation twin in the table
        out[v] = g
    return out


def accuracy_lines(goals):
    """One line per variant: the number of failing cells per accuracy question."""
    return [f'{v:14s} accuracy: ' + ', '.join(
        f'{k} ' + ('not asked (no +frozen twin)' if cells is None else
                  'met' if not cells else f'{len(cells)} fail') for k, cells in g.items())
        for v, g in goals.items()]
