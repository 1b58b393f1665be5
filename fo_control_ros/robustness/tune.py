"""Equal-effort tuning on the nominal Iris case (docs/robustness.md, "fair comparison").

Every controller gets the same search: N evaluations (default 12) of a seeded log-uniform random
search over three multiplicative factors in [1/2, 2] applied to groups of its file's values
(SEARCH below), plus the file itself as evaluation 0. The objective is the sum over the thesis
and hard maneuvers (full actuator model, nominal Iris) of the max-axis RMS after t_from. The
best factors are printed with the overrides they mean; a file is then written by hand and kept
fixed for every perturbation of the robustness table.

    python -m fo_control_ros.robustness.tune --controllers pid,dsac --evals 12 --duration 8
"""
import argparse
import json
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from fo_control_ros.robustness.cells import evaluate_cell

# controller -> three groups of parameters, each group scaled by one factor
SEARCH = {
    'pid': (('att_p',), ('rate_p', 'rate_d'), ('rate_i',)),
    'dsac': (('gamma_i_e', 'gamma_i_x', 'gamma_i_u'), ('k_i0_e',), ('gain_bound_e',)),
    'fodsac': (('gamma_i_e', 'gamma_i_x', 'gamma_i_u'), ('k_i0_e',), ('gain_bound_e',)),
    'sac': (('gamma_i_e', 'gamma_i_x', 'gamma_i_u'), ('k_i0_e',), ('gain_bound_e',)),
    'asc': (('gamma_i_e', 'gamma_i_s', 'gamma_i_x'), ('pfc_D',), ('T',)),
}


def overrides(controller, factors):
    from fo_control_ros.control import load_params
    base = load_params(controller)
    out = {}
    for group, f in zip(SEARCH[controller], factors):
        for name in group:
            v = base[name]
            out[name] = [x * f for x in v] if isinstance(v, list) else v * f
    return out


def objective(args):
    controller, factors, duration = args
    params = overrides(controller, factors)
    total = 0.0
    for maneuver in ('thesis', 'hard'):
        r = evaluate_cell({'controller': controller, 'params': params, 'model': 'full',
                           'maneuver': maneuver,
                           'perturbation': 'nominal', 'duration': duration,
                           't_from': duration / 3})
        total += 1e3 if r['diverged'] else max(r['rms'])
    return total


def search(controller, evals=12, duration=8.0, seed=0, workers=2):
    rng = np.random.default_rng(seed)
    cands = [(1.0, 1.0, 1.0)] + [
        tuple(float(x) for x in 2.0 ** rng.uniform(-1, 1, 3)) for _ in range(evals)]
    with ProcessPoolExecutor(workers) as ex:
        scores = list(ex.map(objective, [(controller, c, duration) for c in cands]))
    i = int(np.argmin(scores))
    return {'controller': controller, 'evaluations': len(cands), 'file_score': scores[0],
            'best_score': scores[i],
            'best_factors': cands[i], 'best_overrides': overrides(controller, cands[i]),
            'groups': SEARCH[controller]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--controllers', default='pid,dsac,fodsac,sac,asc')
    ap.add_argument('--evals', type=int, default=12)
    ap.add_argument('--duration', type=float, default=8.0)
    ap.add_argument('--seed', type=int, default=0)
    a = ap.parse_args(argv)
    for c in a.controllers.split(','):
        res = search(c, a.evals, a.duration, a.seed)
        print(json.dumps({k: v for k, v in res.items() if k != 'best_overrides'}), flush=True)


if __name__ == '__main__':
    main()
