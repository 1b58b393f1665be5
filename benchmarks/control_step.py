"""Cost of one controller step and the real-time factor of a 60 s offline flight at 1 kHz.

    python benchmarks/control_step.py [--seconds 60] [--steps 20000] [--only dsac,asc] [--repeat 1]

Part 1: microseconds per step of each controller alone on a recorded-like input sequence: through
the public `controller.step()` (arrays in, ControlOutput with the diagnostics dict out: what the
controller node and the MAVLink bridge pay) and through `step_floats` (lists in, diagnostic values
out: what the offline runner calls).
Part 2: the thesis_tracking scenario stretched to 60 s, flown by the offline runner
(simulation.runner.run: plant RK4 + reference model + controller + recording of every signal and
diagnostic), microseconds per step and real-time factor = simulated seconds / wall seconds and
/ process CPU seconds (the fairer figure on a shared, loaded machine; best of --repeat runs).
The zero-torque controller line is the runner, plant and reference alone, so the controller's
share is visible. Targets: >= 50x real time for DSAC and ASC, >= 20x for FO-DSAC (SOE).
BLAS is pinned to one thread (as the Makefile and the tests do): the loop is single-threaded, and
an idle multi-threaded OpenBLAS pool spins after each call, which only adds CPU time.
"""
import argparse
import math
import os
import sys
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))   # run from a checkout

from fo_control_ros.control import make_controller  # noqa: E402
from fo_control_ros.control.base import COMMON_PARAMS, Controller  # noqa: E402
from fo_control_ros.models.kinematics import euler_rates  # noqa: E402
from fo_control_ros.simulation.runner import run  # noqa: E402
from fo_control_ros.simulation.scenario import load_scenario  # noqa: E402

CASES = [('dsac', {}), ('fodsac', {'alpha': 0.8}), ('asc', {}), ('sac', {}), ('pid', {})]
TARGET = {'dsac': 50.0, 'asc': 50.0, 'fodsac': 20.0}


def inputs(n):
    t = np.arange(n) * 1e-3
    out = []
    for k in range(n):
        tk = t[k]
        y = np.array([0.3 * math.sin(0.5 * tk) - 1e-3, 0.3 * math.sin(0.5 * tk + 1) + 1e-3, 0.6])
        yr = np.array([0.15 * math.cos(0.5 * tk), 0.15 * math.cos(0.5 * tk + 1), 0.0])
        xm = np.array([0.3 * math.sin(0.5 * tk), 0.3 * math.sin(0.5 * tk + 1), 0.6,
                       0.15 * math.cos(0.5 * tk), 0.15 * math.cos(0.5 * tk + 1), 0.0])
        um = xm[:3].copy()
        out.append((tk, y, yr, xm, um))
    return out


def per_step_us(name, params, seq, repeat=3):
    """{'step': (wall, CPU), 'lists': (wall, CPU)} microseconds per step, best of `repeat` passes
    (a shared machine only adds time)."""
    c = make_controller(name, params)
    lseq = [(t, y.tolist(), yr.tolist(), xm.tolist(), um.tolist()) for t, y, yr, xm, um in seq]
    out = {}
    n = len(seq)
    for kind, fn, data in (('step', c.step, seq), ('lists', c.step_floats, lseq)):
        for s in data[:200]:
            fn(*s)
        best = (math.inf, math.inf)
        for _ in range(repeat):
            c.reset()
            t0, c0 = time.perf_counter(), time.process_time()
            for s in data:
                fn(*s)
            best = (min(best[0], (time.perf_counter() - t0) / n * 1e6), min(best[1], (time.process_time() - c0) / n * 1e6))
        out[kind] = best
    return out


class _Zero(Controller):
    """Zero torque, no diagnostics of its own: the runner, plant and reference model alone
    (through the same list path as the real controllers)."""
    NAME = 'zero'
    PARAMS = COMMON_PARAMS

    def _step(self, t, y, yr, xm, um):
        return [0.0, 0.0, 0.0], []


def flight(sc, make, repeat):
    """(wall s, CPU s, result) of runner.run, best of `repeat` runs (a fresh controller each)."""
    best = (math.inf, math.inf, None)
    for _ in range(repeat):
        ctrl = make()
        t0, c0 = time.perf_counter(), time.process_time()
        r = run(sc, ctrl)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        best = (min(best[0], wall), min(best[1], cpu), r)
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=60.0, help='flight length for the real-time factor')
    ap.add_argument('--steps', type=int, default=20000, help='samples for the per-step cost')
    ap.add_argument('--only', default='', help='comma-separated controller names')
    ap.add_argument('--repeat', type=int, default=1, help='flights per controller (the best is printed)')
    a = ap.parse_args(argv)
    cases = [c for c in CASES if not a.only or c[0] in a.only.split(',')]
    seq = inputs(a.steps)
    print(f'controller step cost ({a.steps} samples, best of 3), microseconds per step:')
    print(f'  {"":7s} {"step() wall":>12s} {"step() CPU":>11s} {"step_floats CPU":>16s}')
    for name, p in cases:
        c = per_step_us(name, p, seq)
        print(f'  {name:7s} {c["step"][0]:12.1f} {c["step"][1]:11.1f} {c["lists"][1]:16.1f}')
    # the measurement + kinematics the public API does per step, for scale
    sc = load_scenario('thesis_tracking').with_duration(a.seconds)
    plant = sc.build_plant()
    c0 = time.process_time()
    for _ in range(a.steps):
        m = plant.measure()
        euler_rates(m.angles, m.body_rates)
        plant.step(np.zeros(3))
    print(f'  (plant.step + measure + euler_rates, public API: {(time.process_time() - c0) / a.steps * 1e6:.1f} us/step CPU)')
    print(f'\noffline flight: thesis_tracking stretched to {a.seconds:g} s at 1 kHz ({sc.n_steps} steps), runner.run, '
          f'best of {a.repeat}:')
    n = sc.n_steps
    rows = [('zero', None, _Zero)] + [(name, p, lambda name=name, p=p: make_controller(name, p)) for name, p in cases]
    for name, p, make in rows:
        wall, cpu, r = flight(sc, make, a.repeat)
        rtf, rtf_cpu = a.seconds / wall, a.seconds / cpu
        tgt = TARGET.get(name)
        verdict = '' if tgt is None else f'  target {tgt:g}x: {"met" if rtf_cpu >= tgt else "NOT met"} (CPU)'
        if name == 'zero':
            note = '   (runner + plant + reference, zero torque)'
        else:
            t_from = min(5.0, a.seconds / 2)
            e = np.sqrt(np.mean(r.error[r.t >= t_from] ** 2, axis=0))
            note = f'   (RMS e after {t_from:g} s: {", ".join(f"{v:.1e}" for v in e)} rad)'
        print(f'  {name:7s} {cpu / n * 1e6:5.1f} us/step CPU {wall / n * 1e6:5.1f} wall  real-time factor '
              f'{rtf_cpu:5.1f}x CPU {rtf:5.1f}x wall{verdict}{note}')


if __name__ == '__main__':
    main()
