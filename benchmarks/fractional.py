"""Fractional engine timings (run: python benchmarks/fractional.py). Prints, in one run:

1. time per step of the exact (full-memory) and SOE RL integral after histories of 1e3..1e6
   samples (scalar state), and the ratio 1e6 / 1e3 for each;
2. the number of exponentials for eps = 1e-6, 1e-9 (and the default 1e-10), horizon 1e6 h;
3. the SOE step time on a 45-element (3 x 15) state, the FO-DSAC gain-matrix use case;
4. the FDE solver step (6-state linear plant, SOE memory).
The exact operator's history beyond 1e4 samples is pre-filled (writing its buffer directly)
instead of stepped, since stepping it 1e6 times is O(n^2); the SOE operator is stepped through
every sample. Timings are the minimum over repeated batches of the process CPU time (the machine may be shared
by other jobs; wall-clock is printed too for the 45-element case).
"""
import os
import sys
import time
import timeit

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))  # run from a checkout
from fo_control_ros.fractional import (CaputoDerivative, FDESolver, GLDerivative, RLIntegral,  # noqa: E402
                                       power_kernel_soe)

H = 1e-3
ALPHA = 0.5
HISTORIES = (1_000, 10_000, 100_000, 1_000_000)


CLOCK = time.process_time   # CPU time of this process: time spent descheduled on a shared machine
#                             does not count (wall-clock numbers are printed alongside in part 3)


def batch_us(op, x, steps, clock=None):
    clock = clock or CLOCK
    t0 = clock()
    for _ in range(steps):
        op.step(x)
    return 1e6 * (clock() - t0) / steps


def per_step_us(op, x, steps, batches=9, clock=None):
    """Minimum over batches: the least disturbed estimate on a shared machine."""
    return min(batch_us(op, x, steps, clock) for _ in range(batches))


def interleaved_us(ops, x, steps, rounds=15):
    """Time several operators in alternating rounds so load changes hit them alike (min per op)."""
    best = [float('inf')] * len(ops)
    for _ in range(rounds):
        for i, op in enumerate(ops):
            best[i] = min(best[i], batch_us(op, x, steps))
    return best


def prefill_exact(op, n, x=1.0):
    """Put n samples of value x into an exact RLIntegral's history (as n steps would)."""
    mem = op.memory
    cap = 1 << int(np.ceil(np.log2(n + 1)))
    mem.buf = np.full((mem.p, mem.m, cap), float(x))
    mem.count = n
    op._prev = np.full(op.m, float(x))
    op.n = n + 1
    mem.advance()


def history_table():
    print(f'1. RL integral alpha={ALPHA}, h={H}, scalar state: CPU time per step after n samples')
    exact, soe = [], []
    for n in HISTORIES:
        e = RLIntegral(ALPHA, H, method='exact')
        if n <= 10_000:
            for _ in range(n):
                e.step(1.0)
        else:
            prefill_exact(e, n)
        exact.append(e)
        s = RLIntegral(ALPHA, H, method='soe')
        for _ in range(n):                    # the SOE operator really runs through n samples
            s.step(1.0)
        soe.append(s)
    # few steps for the exact operator, so its history length barely changes while timed
    te = [min(batch_us(e, 1.0, max(5, 300_000 // n)) for _ in range(5)) for e, n in zip(exact, HISTORIES)]
    ts = interleaved_us(soe, 1.0, steps=500)
    print(f'   {"n":>9} {"exact us/step":>14} {"SOE us/step":>12}')
    for n, a, b in zip(HISTORIES, te, ts):
        print(f'   {n:>9} {a:>14.1f} {b:>12.1f}')
    print(f'   ratio 1e6/1e3: exact {te[-1] / te[0]:.1f} (pure O(n) growth would be 1000; per-call '
          f'overhead dominates at 1e3), SOE {ts[-1] / ts[0]:.2f} (target <= 1.5); N_exp = {soe[0].n_exp}')
    return te, ts


def n_exp_table():
    print('2. number of exponentials (horizon T = 1e6 h), kernel t^(beta-1)/Gamma(beta):')
    for eps in (1e-6, 1e-9, 1e-10):
        counts = []
        for beta in (0.3, 0.5, 0.7, 0.9):
            s, w, err = power_kernel_soe(beta, H, 1e6 * H, eps)
            counts.append(f'beta={beta}: {len(s)} (err {err:.1e})')
        print(f'   eps={eps:g}: ' + ', '.join(counts))


def matrix_state():
    print('3. SOE step on a 3x15 (45-element) state, alpha=0.5, h=1e-3:')
    x = np.random.default_rng(0).normal(size=(3, 15))
    out = {}
    for name, cls, kw in (('RLIntegral eps=1e-10', RLIntegral, {}),
                          ('RLIntegral eps=1e-6', RLIntegral, {'eps': 1e-6}),
                          ('RLIntegral rectangle eps=1e-10', RLIntegral, {'rule': 'rectangle'}),
                          ('CaputoDerivative eps=1e-10', CaputoDerivative, {}),
                          ('GLDerivative eps=1e-10', GLDerivative, {})):
        op = cls(ALPHA, H, shape=(3, 15), method='soe', **kw)
        for _ in range(2000):
            op.step(x)
        us = per_step_us(op, x, steps=1000)
        wall = per_step_us(op, x, steps=1000, clock=time.perf_counter)
        out[name] = us
        print(f'   {name:<32} N_exp={op.n_exp:>3}  {us:6.1f} us/step CPU, {wall:6.1f} wall  (target <= 20 us)')
    scalar = RLIntegral(ALPHA, H, method='soe')
    print(f'   (scalar RLIntegral SOE for comparison: {per_step_us(scalar, 1.0, 1000):.1f} us/step CPU)')
    ref = np.ones(45)
    t_ref = min(timeit.repeat(lambda: np.add(ref, ref), number=20000, repeat=5)) / 20000 * 1e6
    print(f'   (machine reference: one 45-element numpy add takes {t_ref:.2f} us here)')
    return out


def fde_step():
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3:, :3] = -2.0 * np.eye(3)
    A[3:, 3:] = -3.0 * np.eye(3)
    B = np.vstack((np.zeros((3, 3)), 2.0 * np.eye(3)))
    s = FDESolver((A, B), 0.8, H, np.zeros(6), memory='soe')
    u = np.ones(3)
    for _ in range(1000):
        s.step(u)
    us = per_step_us(s, u, steps=500, batches=5)
    print(f'4. FDESolver 6-state linear plant, alpha=0.8, SOE memory, trapezoid: {us:.1f} us/step '
          f'(N_exp={s.n_exp})')


def main():
    t0 = time.time()
    n_exp_table()
    history_table()
    matrix_state()
    fde_step()
    print(f'total benchmark time {time.time() - t0:.0f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
