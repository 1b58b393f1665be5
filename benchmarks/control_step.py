"""Cost of one controller step and the real-time factor of a 60 s offline flight at 1 kHz.

    python benchmarks/control_step.py [--seconds 60] [--steps 20000] [--only dsac,asc]

Part 1: microseconds per `controller.step()` on a recorded-like input sequence (controller alone).
Part 2: the thesis_tracking scenario stretched to 60 s, flown by the offline runner
(simulation.runner.run: plant RK4 + reference model + controller + recording), wall time and
real-time factor = simulated seconds / wall seconds (and / process CPU seconds, which is the
fairer figure on a shared, loaded machine). The plant-only loop (zero torque, same runner steps
without a controller) is printed too, so the controller's share is visible.
Targets (issue 3): >= 50x real time for DSAC and ASC, >= 20x for FO-DSAC (SOE history).
"""
import argparse
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))   # run from a checkout

from fo_control_ros.control import make_controller
from fo_control_ros.models.kinematics import euler_rates
from fo_control_ros.simulation.runner import run
from fo_control_ros.simulation.scenario import load_scenario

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
    """(wall, CPU) microseconds per step, best of `repeat` passes (a shared machine only adds time)."""
    c = make_controller(name, params)
    for s in seq[:200]:
        c.step(*s)
    best = (math.inf, math.inf)
    n = len(seq)
    for _ in range(repeat):
        c.reset()
        t0, c0 = time.perf_counter(), time.process_time()
        for s in seq:
            c.step(*s)
        best = (min(best[0], (time.perf_counter() - t0) / n * 1e6), min(best[1], (time.process_time() - c0) / n * 1e6))
    return best


class _Zero:
    """No controller: zero torque (measures plant + reference + runner bookkeeping)."""
    NAME = 'plant only'

    def reset(self):
        pass

    def step(self, t, y, y_rate, x_m, u_m):
        from fo_control_ros.control.base import ControlOutput
        return ControlOutput(np.zeros(3), {})


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=60.0, help='flight length for the real-time factor')
    ap.add_argument('--steps', type=int, default=20000, help='samples for the per-step cost')
    ap.add_argument('--only', default='', help='comma-separated controller names')
    a = ap.parse_args(argv)
    cases = [c for c in CASES if not a.only or c[0] in a.only.split(',')]
    seq = inputs(a.steps)
    print(f'controller step cost ({a.steps} samples, best of 3):')
    for name, p in cases:
        wall, cpu = per_step_us(name, p, seq)
        print(f'  {name:7s} {wall:8.1f} us/step wall  {cpu:8.1f} us/step CPU')
    # the measurement + kinematics the runner does per step, for scale
    sc = load_scenario('thesis_tracking').with_duration(a.seconds)
    plant = sc.build_plant()
    t0 = time.perf_counter()
    for _ in range(a.steps):
        m = plant.measure()
        euler_rates(m.angles, m.body_rates)
        plant.step(np.zeros(3))
    print(f'  (plant.step + measure + euler_rates alone: {(time.perf_counter() - t0) / a.steps * 1e6:.1f} us/step)')
    print(f'\noffline flight: thesis_tracking stretched to {a.seconds:g} s at 1 kHz ({sc.n_steps} steps), runner.run:')
    t0, c0 = time.perf_counter(), time.process_time()
    run(sc, _Zero())
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(f'  {"(none)":7s} wall {wall:6.2f} s  real-time factor {a.seconds / wall:6.1f}x wall, '
          f'{a.seconds / cpu:6.1f}x CPU   (plant + reference + runner, zero torque)')
    for name, p in cases:
        t0, c0 = time.perf_counter(), time.process_time()
        r = run(sc, make_controller(name, p))
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        rtf, rtf_cpu = a.seconds / wall, a.seconds / cpu
        tgt = TARGET.get(name)
        verdict = '' if tgt is None else f'  target {tgt:g}x: {"met" if rtf >= tgt else "NOT met"}'
        e = np.sqrt(np.mean(r.error[r.t >= 5.0] ** 2, axis=0))
        print(f'  {name:7s} wall {wall:6.2f} s  real-time factor {rtf:6.1f}x wall, {rtf_cpu:6.1f}x CPU{verdict}'
              f'   (RMS e after 5 s: {", ".join(f"{v:.1e}" for v in e)} rad)')


if __name__ == '__main__':
    main()
