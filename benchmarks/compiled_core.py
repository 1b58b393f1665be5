"""The compiled closed-loop core against the Python path: microseconds per step, real-time factor,
compile time, and the wall time of the table in docs/robustness.md.

    python benchmarks/compiled_core.py [--seconds 20] [--model full] [--only asc,dsac]
                                       [--no-compile] [--table] [--table-python]

Part 1, start-up: the first call of the compiled core in a fresh process, once with an empty
numba cache (the compilation, paid once per installation) and once with the cache on disk (what
every later process pays).
Part 2, per shipped controller file (config/*.yaml with a controller section): the thesis
manoeuvre of the robustness table on the full actuator model (mixer, rotor limits, motor lag),
flown by simulation.runner.run with core='python' and core='compiled', process CPU microseconds
per 1 kHz step (best of --repeat; CPU time is the fairer figure on a shared machine) and the
real-time factor 1 ms / step; files the compiled core does not cover say why and show the Python
figure only. Goals: >= 300x real time compiled, >= 100x for FO-DSAC.
Part 3 (--table): the table of docs/robustness.md (variants asc, dsac, fodsac, pid, full model,
thesis manoeuvre, every single perturbation, no combined pairs: 92 cells of 20 s) run by the
campaign engine on a process pool of two workers with the core 'auto', its wall time;
--table-python adds the Python core's (hours on a shared 2-core machine).
Printed ratios, never asserted.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time
import warnings

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

# run from a checkout
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


from fo_control_ros.campaign.variants import build_controller  # noqa: E402
from fo_control_ros.control import shipped_files  # noqa: E402
from fo_control_ros.simulation import compiled  # noqa: E402
from fo_control_ros.simulation.perturbations import cell_scenario  # noqa: E402
from fo_control_ros.simulation.runner import run  # noqa: E402

GOAL = {'fodsac': 100.0}
GOAL_ALL = 300.0
WARM = ('import time; t0 = time.perf_counter(); from fo_control_ros.simulation import compiled; '
        'c = compiled.warm_up(); print(f"{time.perf_counter() - t0:.2f} {c:.2f}")')


def start_up(cache_dir=None):
    """(seconds of import + first call, seconds of the first call) in a fresh process."""
    env = dict(os.environ)
    if cache_dir is not None:
        env['NUMBA_CACHE_DIR'] = cache_dir
    out = subprocess.run([sys.executable, '-c', WARM], env=env, capture_output=True, text=True,
                         check=True, cwd=os.path.dirname(os.path.abspath(__file__)))
    a, b = out.stdout.split()
    return float(a), float(b)


def cpu_us(sc, ctrl, core, repeat):
    best = float('inf')
    for _ in range(repeat):
        c0 = time.process_time()
        run(sc, ctrl, core=core)
        best = min(best, (time.process_time() - c0) / sc.n_steps * 1e6)
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seconds', type=float, default=20.0)
    ap.add_argument('--model', default='full', choices=('full', 'ideal'))
    ap.add_argument('--only', default='', help='comma list of file names (asc, asc_robust, ..)')
    ap.add_argument('--repeat', type=int, default=2)
    ap.add_argument('--table', action='store_true')
    ap.add_argument('--table-python', action='store_true')
    ap.add_argument('--no-compile', action='store_true', help='skip the cold compilation')
    a = ap.parse_args()

    print('== start-up of the compiled core (fresh process)')
    if not a.no_compile:
        with tempfile.TemporaryDirectory() as tmp:
            tot, first = start_up(tmp)
        print(f'   empty cache (compilation): first call {first:6.1f} s, '
              f'with imports {tot:6.1f} s')
    tot, first = start_up()
    print(f'   cache on disk:             first call {first:6.1f} s, with imports {tot:6.1f} s')
    compiled.warm_up()

    print(f'== {a.seconds:g} s thesis manoeuvre, {a.model} actuator model, CPU us per 1 kHz step')
    print(f'   {"file":18s} {"python":>9s} {"x rt":>6s} {"compiled":>9s} {"x rt":>7s} '
          f'{"speed-up":>8s}  goal')
    sc = cell_scenario('thesis', 'nominal', duration=a.seconds, model=a.model)
    only = set(x for x in a.only.split(',') if x)
    for algo, path in shipped_files():
        name = os.path.basename(path)[:-5]
        if only and name not in only:
            continue
        spec = {'controller': algo}
        if name != algo:
            spec['params_file'] = path
        ctrl = build_controller(spec, sc)
        py = cpu_us(sc, ctrl, 'python', a.repeat)
        why = compiled.uncovered(sc, ctrl)
        if why is not None:
            print(f'   {name:18s} {py:9.1f} {1e3 / py:6.1f} {"-":>9s} {"-":>7s} {"-":>8s}  '
                  f'(Python path: {why})')
            continue
        with warnings.catch_warnings():
            warnings.simplefilter('error', compiled.CompiledFallback)
            cu = cpu_us(sc, ctrl, 'compiled', a.repeat)
        goal = GOAL.get(algo, GOAL_ALL)
        rt = 1e3 / cu
        print(f'   {name:18s} {py:9.1f} {1e3 / py:6.1f} {cu:9.2f} {rt:7.0f} {py / cu:8.1f}  '
              f'>= {goal:g}x {"met" if rt >= goal else "NOT met"}')

    if a.table or a.table_python:
        from fo_control_ros.robustness.table import run_table
        from fo_control_ros.simulation.perturbations import SINGLE
        plan = {'variants': [{'controller': c} for c in ('asc', 'dsac', 'fodsac', 'pid')],
                'models': ('full',), 'maneuvers': ('thesis',), 'perturbations': SINGLE,
                'duration': 20.0, 't_from': 5.0, 'combined': False}
        cores = (['auto'] if a.table else []) + (['python'] if a.table_python else [])
        for core in cores:
            t0 = time.perf_counter()
            recs = run_table(dict(plan, core=core), workers=2, log=lambda m: None)
            flew = sorted({r['core'] for r in recs})
            print(f'== robustness table ({len(recs)} cells of {plan["duration"]:g} s, 2 workers, '
                  f'core {core}, flown by {"/".join(flew)}): '
                  f'{time.perf_counter() - t0:.1f} s wall')


if __name__ == '__main__':
    main()
