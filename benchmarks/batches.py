"""Cells in batches against cells one by one, in one run (numbers printed, never asserted).

    .venv/bin/python benchmarks/batches.py [--workers 2] [--durations 5 20] [--repeat 2]

The cells are the robustness table's (asc, dsac, fodsac, pid on the full actuator model, thesis
references, every single perturbation: 92 cells), flown on the compiled core. For each duration:

1. Dask (embedded LocalCluster of `--workers` single-threaded processes): the same cells sent one
   per task (`--batch 1`) and in batches (the engine's default size), after one untimed pass;
   cells/s from the first submit to the last row, best of `--repeat` (alternated).
2. In one process: campaign.cell.run_cell one by one against run_cell_batch with one thread and
   with `--workers` threads (the compiled kernel releases the GIL).

The ratio batch / single is the figure; the machine may be shared (load average printed).
"""
import argparse
import os
import sys
import tempfile
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def load() -> str:
    return ' '.join(f'{x:.2f}' for x in os.getloadavg())


def table_cells(duration):
    from fo_control_ros.campaign.spec import campaign_from_dict
    from fo_control_ros.robustness.table import campaign_dict
    from fo_control_ros.simulation.perturbations import SINGLE
    variants = [{'controller': c} for c in ('asc', 'dsac', 'fodsac', 'pid')]
    plan = {'variants': variants, 'models': ('full',), 'maneuvers': ('thesis',),
            'perturbations': tuple(SINGLE), 'duration': float(duration),
            't_from': min(5.0, duration / 2), 'dt': 1e-3, 'combined': False, 'core': 'compiled'}
    c = campaign_from_dict(campaign_dict(plan), name='bench')
    return c.cells, c.metric_names


def with_peaks(cells):
    """The cells with the nominal peak torque filled in (as the engine does after its nominal
    stage), so that every cell is one run."""
    from fo_control_ros.campaign import combine
    from fo_control_ros.campaign.cell import run_cell_batch
    nominal = [c for c in cells if combine._plain_nominal(c)]
    rows = run_cell_batch(nominal, 1)
    out = [dict(c) for c in cells]
    combine.fill_peaks(out, rows)
    return out


def dask_rate(client, cells, names, batch, repeat):
    from fo_control_ros.campaign.engine import run_cells
    from fo_control_ros.campaign.store import ResultStore
    best = None
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as d:
            store = ResultStore(d, names)
            tag = str(time.time_ns())             # distinct keys: nothing served from before
            specs = [dict(s, cell_id=s['cell_id'] + tag) for s in cells]
            t0 = time.perf_counter()
            counts = run_cells(client, specs, store, progress=False, batch=batch)
            wall = time.perf_counter() - t0
        assert counts['run'] == len(cells) and not counts['errors'], counts
        best = wall if best is None else min(best, wall)
    return len(cells) / best


def local_rate(fn, cells, repeat):
    best = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        rows = fn(cells)
        wall = time.perf_counter() - t0
        assert len(rows) == len(cells) and not any(r['error'] for r in rows)
        best = wall if best is None else min(best, wall)
    return len(cells) / best


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--durations', type=float, nargs='+', default=[5.0, 20.0])
    ap.add_argument('--repeat', type=int, default=2)
    args = ap.parse_args()
    from fo_control_ros.campaign.cell import run_cell, run_cell_batch
    from fo_control_ros.campaign.engine import batch_size, cell_cost, dask_client
    from fo_control_ros.simulation import compiled
    print(f'load average at start: {load()} ({os.cpu_count()} cores)')
    print(f'compiled core loaded in {compiled.warm_up():.2f} s')
    for duration in args.durations:
        cells, names = table_cells(duration)
        cells = with_peaks(cells)
        size = batch_size(len(cells), args.workers, max(cell_cost(c) for c in cells))
        print(f'\n{len(cells)} cells of {duration:g} s (load {load()})')
        with dask_client(workers=args.workers, log=lambda *_: None) as client:
            client.run(compiled.warm_up)              # each worker loads the kernel once
            # one untimed pass: each worker's first cells pay imports and file parsing once
            dask_rate(client, cells, names, None, 1)
            single = batched = 0.0
            for _ in range(args.repeat):              # alternated: the load drifts alike
                single = max(single, dask_rate(client, cells, names, 1, 1))
                batched = max(batched, dask_rate(client, cells, names, None, 1))
        print(f'  dask, {args.workers} workers: one cell per task {single:.2f} cells/s, '
              f'batches of {size} {batched:.2f} cells/s: x{batched / single:.2f}  '
              f'(load {load()})')
        rows = run_cell_batch(cells, 1)               # untimed, as on the cluster
        shared = {r['wall_s'] for r in rows}
        print(f'  a batch of {len(rows)} cells: wall_s per row {sorted(shared)} (one value: the '
              "batch's wall time shared equally)")
        one = local_rate(lambda cs: [run_cell(c) for c in cs], cells, args.repeat)
        b1 = local_rate(lambda cs: run_cell_batch(cs, 1), cells, args.repeat)
        bn = local_rate(lambda cs: run_cell_batch(cs, args.workers), cells, args.repeat)
        print(f'  one process: run_cell one by one {one:.2f} cells/s, run_cell_batch 1 thread '
              f'{b1:.2f} (x{b1 / one:.2f}), {args.workers} threads {bn:.2f} (x{bn / one:.2f})  '
              f'(load {load()})')


if __name__ == '__main__':
    main()
