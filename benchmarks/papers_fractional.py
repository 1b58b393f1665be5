"""Run time of the fractional papers' examples and the fractional engine's share of it.

Run: python benchmarks/papers_fractional.py [--quick]
For source 001 example 1 (one closed-loop run, SOE memory) and source 000 section 4 (the nine VO
runs behind its figures, exact memory) it prints the CPU time (process time) of the run, and
the engine's share: the profiler's self time of fo_control_ros/fractional/* plus the time of the
library functions (numpy, scipy) they call directly, over the profiled total. The plant and
controller right-hand sides that the solvers call back are not the engine's. The profiler slows
pure-Python code more than numpy code, so the share is indicative; the plain CPU time is measured
in a separate, unprofiled run. --quick runs shorter horizons (2 s and 4 s).
"""
import cProfile
import os
import pstats
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))  # run from a checkout
from fo_control_ros.papers import p000_sec4, p001_ex1  # noqa: E402

ENGINE = os.sep + os.path.join('fo_control_ros', 'fractional') + os.sep
PROJECT = os.sep + 'fo_control_ros' + os.sep


def engine_share(fn):
    prof = cProfile.Profile()
    prof.enable()
    fn()
    prof.disable()
    st = pstats.Stats(prof).stats
    total = sum(v[2] for v in st.values())
    engine = 0.0
    for (file, _line, _name), (_cc, _nc, tt, _ct, callers) in st.items():
        if ENGINE in file:
            engine += tt
        elif PROJECT not in file:       # library code: charge the part called from the engine
            engine += sum(c[2] for (cf, _l, _n), c in callers.items() if ENGINE in cf)
    return engine / total, total


def main():
    quick = '--quick' in sys.argv
    cases = [
        ('001-ex1', lambda: p001_ex1.simulate(t_end=2.0 if quick else 10.0, h=1e-3),
         'one run, 10 s at h = 1 ms, SOE memory (alpha = 0.6)'),
        ('000-sec4', lambda: p000_sec4._CACHE.clear() or p000_sec4.runs(
            t_end=4.0 if quick else 10.0, h=5e-3),
         'nine runs, 10 s at h = 5 ms, exact memory (variable order)'),
    ]
    print(f"{'example':10s} {'cpu [s]':>9s} {'engine share':>13s}  what")
    for name, fn, what in cases:
        t0 = time.process_time()
        fn()
        cpu = time.process_time() - t0
        share, _ = engine_share(fn)
        print(f'{name:10s} {cpu:9.2f} {100 * share:12.1f}%  {what}{" (quick)" if quick else ""}')


if __name__ == '__main__':
    main()
