"""Run time of each source paper's example (fo_control_ros.papers), wall and process CPU seconds.

    python benchmarks/papers.py [--only 003-ex1,002-ex1] [--repeat 1]

Each example registers a BENCH entry below: a function returning a dict of named parts, each a
callable that runs one part of the example (e.g. the full loop, or the share of a sub-component such
as the fractional engine). Examples whose module is not built in this version are skipped.
CPU seconds are the fairer figure on a shared, loaded machine; the best of --repeat runs is printed.
"""
import argparse
import os
import sys
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))   # run from a checkout

from fo_control_ros import papers  # noqa: E402


def _p003(mod):
    return {
        'closed loop, adaptive inverse (40 s, RK4 dt 2 ms)': lambda: mod.Example(True).simulate(),
        'closed loop, without compensation (40 s)': lambda: mod.Example(False).simulate(),
        'run() (4 loops, claims, no figures)': lambda: mod.run(),
    }


def _p002(mod):
    return {'run() (claims, no figures)': lambda: mod.run()}


# example name -> parts; other examples add their entry here
BENCH = {'003-ex1': _p003, '002-ex1': _p002}


def _time(fn, repeat):
    best = (float('inf'), float('inf'))
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        fn()
        best = min(best, (time.perf_counter() - w, time.process_time() - c))
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--only', default='', help='comma-separated example names')
    ap.add_argument('--repeat', type=int, default=1)
    args = ap.parse_args(argv)
    built = papers.available()
    names = [n for n in (args.only.split(',') if args.only else BENCH) if n]
    for name in names:
        if name not in BENCH:
            print(f'{name}: no benchmark entry (known: {", ".join(BENCH)})')
            continue
        if name not in built:
            print(f'{name}: not built in this version, skipped')
            continue
        parts = BENCH[name](built[name])
        print(f'{name}: {built[name].TITLE}')
        for part, fn in parts.items():
            wall, cpu = _time(fn, args.repeat)
            print(f'  {part:55s} wall {wall:8.2f} s   cpu {cpu:8.2f} s')


if __name__ == '__main__':
    main()
