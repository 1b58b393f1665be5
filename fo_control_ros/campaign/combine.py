"""The stages of a campaign whose cells depend on other cells' rows (campaign.engine runs them).

- The nominal peak torque: a cell whose named perturbation is relative to the nominal run's peak
  |u| (the dead zones) takes it from the row of its nominal cell (same controller, scenario and
  seed, no overrides) when that row exists, instead of flying the nominal run again.
- The combined pairs (`combined:` in the campaign file): per scenario, the three named single
  perturbations of different families with the largest mean ratio to the nominal (over the
  `scored_by` controllers) give the pairs (1st, 2nd) and (1st, 3rd); on the full actuator model
  also the `corner` (the delay and lag envelope) when both its parts were flown alone and no pair
  is it already.
"""
import json

import numpy as np

AXES = ('roll', 'pitch', 'yaw')


def _plain_nominal(spec):
    return not spec.get('apply') and not spec.get('overrides')


def _key(row_or_spec):
    return row_or_spec['controller'], row_or_spec['scenario'], row_or_spec['repeat']


def needs_peak(spec) -> bool:
    from fo_control_ros.simulation.perturbations import NEEDS_PEAK
    return spec.get('peak_u') is None and not spec.get('overrides') and any(
        n in NEEDS_PEAK for n in str(spec.get('apply') or '').split('&'))


def fill_peaks(cells, rows) -> int:
    """Set `peak_u` of the cells that need it from their nominal cells' rows; how many got it."""
    nominal = {_key(r): [r[f'peak_u_{a}'] for a in AXES] for r in rows
               if not r.get('error') and _plain_nominal(json.loads(r['spec']))
               and r.get('peak_u_roll') is not None}
    n = 0
    for c in cells:
        if needs_peak(c) and _key(c) in nominal:
            c['peak_u'] = nominal[_key(c)]
            n += 1
    return n


def ratios(cells, rows):
    """{cell_id: max over axes of rms / its nominal cell's rms}, for the cells with a nominal
    row."""
    by_id = {r['cell_id']: r for r in rows if not r.get('error')}
    nominal = {}
    for c in cells:
        r = by_id.get(c['cell_id'])
        if r is not None and _plain_nominal(c):
            nominal[_key(c)] = [r[f'rms_{a}'] for a in AXES]
    out = {}
    for c in cells:
        r, base = by_id.get(c['cell_id']), nominal.get(_key(c))
        if r is not None and base is not None:
            out[c['cell_id']] = float(max(r[f'rms_{a}'] / max(b, 1e-12)
                                          for a, b in zip(AXES, base)))
    return out


def worst_pairs(scores, n=2):
    """The n worst pairs 'a&b' of single perturbations of different families from
    {name: [ratios]} (insertion order breaks ties)."""
    from fo_control_ros.simulation.perturbations import PERTURBATIONS
    ranked = sorted(scores, key=lambda p: -float(np.mean(scores[p])))
    picked = []
    for p in ranked:
        families = {PERTURBATIONS[q].family for q in picked}
        if PERTURBATIONS[p].family not in families and p != 'crazyflie':
            picked.append(p)
        if len(picked) == n + 1:
            break
    return [f'{picked[0]}&{q}' for q in picked[1:]] if len(picked) > 1 else []


def combined_perturbations(campaign, rows) -> list:
    """The perturbation entries (label, group, overrides, scenarios, named) of the combined stage:
    per scenario its worst pairs and, on the full actuator model, the corner."""
    spec = campaign.combined
    singles = [c for c in campaign.cells if c.get('apply') and '&' not in c['apply']
               and not c.get('overrides')]
    q = ratios(campaign.cells, rows)
    flown = {c['apply'] for c in singles}
    chosen = {}                                   # pair -> scenario names, in first-seen order
    for sname, sdata in campaign.scenarios:
        scores = {}
        for c in singles:
            if c['scenario'] == sname and c['controller'] in spec['scored_by'] \
                    and c['cell_id'] in q:
                scores.setdefault(c['apply'], []).append(min(q[c['cell_id']], 1e6))
        pairs = worst_pairs(scores, spec['pairs'])
        corner = spec['corner']
        if corner and (sdata.get('plant') or {}).get('actuator') == 'full' \
                and set(corner.split('&')) <= flown \
                and not any(set(p.split('&')) == set(corner.split('&')) for p in pairs):
            pairs.append(corner)
        for p in pairs:
            chosen.setdefault(p, []).append(sname)
    return [(p, p, {}, names, p) for p, names in chosen.items()]
