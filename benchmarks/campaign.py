"""Campaign engine on Dask: throughput with 1 and 2 workers, per-cell overhead, projected wall time.

    .venv/bin/python benchmarks/campaign.py [--cells 32] [--durations 10 20] [--repeat 2]

1. Throughput: the same cells (pid and asc on the thesis references, `--durations` s each: 10 s,
   and 20 s as the overhead figure's cell) on an embedded LocalCluster of 1 then 2
   single-threaded worker processes; cells/s from the first submit to the last row (the
   cluster's start is not counted). Aim: 2 workers >= 1.8x of 1. On 2 cores the scheduler and
   the client share the cores with the 2 workers, so shorter cells pay relatively more.
2. Overhead per cell against a 20 s cell: on 1 worker, (wall of the batch - sum of the cells' own
   run time measured inside the worker) / cells, divided by the run time of that 20 s cell. Aim < 5 %.
3. Projection for sim/campaigns/robustness.yaml: one run per (controller, scenario, actuator) class
   measured here, times the number of cells of each class, divided by N cores busy as the 2
   workers of 1. were (cells' own run time / (workers x wall)); printed for 2, 16 and 64 cores.
The machine may be shared: the load average is printed with every figure; ratios come from one run.
"""
import argparse
import os
import sys
import tempfile
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')


def load() -> str:
    return ' '.join(f'{x:.2f}' for x in os.getloadavg())


def cells_for(duration, n, controllers=('pid', 'asc')):
    from fo_control_ros.campaign.spec import campaign_from_dict
    reps = max(1, n // (2 * len(controllers)))
    c = campaign_from_dict({'name': 'bench', 'controllers': {k: {} for k in controllers},
                            'scenarios': ['thesis_tracking'], 'overrides': {'duration': float(duration)},
                            'perturbations': [{'name': 'nominal'}, {'name': 'gyro', 'set': {'plant.gyro_noise': 0.005}}],
                            'repeats': reps, 'metrics': {'t_from': min(5.0, duration / 2)}})
    return c.cells[:n], c.metric_names


def batch(client, cells, names):
    """(wall s of the batch, sum of the cells' own run times s)."""
    from fo_control_ros.campaign.engine import run_cells
    from fo_control_ros.campaign.store import ResultStore
    walls = []
    with tempfile.TemporaryDirectory() as d:
        store = ResultStore(d, names)
        # distinct keys per batch: nothing is served from a previous batch
        tag = str(time.time_ns())
        specs = [dict(s, cell_id=s['cell_id'] + tag) for s in cells]
        t0 = time.perf_counter()
        run_cells(client, specs, store, progress=False, on_row=lambda r: walls.append(r['wall_s']))
        wall = time.perf_counter() - t0
    assert len(walls) == len(cells)
    return wall, sum(walls)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    # (a shipped campaign has hundreds of cells; with few, the last cells' tail, one worker idle,
    # weighs on the 2-worker figure)
    ap.add_argument('--cells', type=int, default=32)
    ap.add_argument('--durations', type=float, nargs='+', default=[10.0, 20.0],
                    help='simulated seconds per throughput cell (one measurement each)')
    ap.add_argument('--repeat', type=int, default=2, help='best of N batches per figure')
    args = ap.parse_args()
    from fo_control_ros.campaign.cell import run_cell
    from fo_control_ros.campaign.engine import dask_client

    print(f'load average at start: {load()} ({os.cpu_count()} cores)')
    for duration in args.durations:
        cells, names = cells_for(duration, args.cells)
        for c in cells[:2]:                    # warm the imports of this process (not measured)
            run_cell(dict(c, scenario_data=dict(c['scenario_data'], duration=0.1)))
        rate, eff_n = {}, {}
        for n in (1, 2):
            with dask_client(workers=n, log=lambda *_: None) as client:
                client.run(lambda: __import__('fo_control_ros.campaign.cell'))  # imports before timing
                best = min(batch(client, cells, names) for _ in range(args.repeat))
            rate[n] = len(cells) / best[0]
            eff_n[n] = best[1] / (n * best[0])   # busy fraction of the workers: load-independent
            print(f'{n} worker(s): {len(cells)} cells of {duration:g} s in {best[0]:.2f} s = '
                  f'{rate[n]:.2f} cells/s (cells own run time {best[1]:.2f} s, workers busy '
                  f'{100 * eff_n[n]:.0f} %); load {load()}')
        speedup = rate[2] / rate[1]
        print(f'{duration:g} s cells, 2 workers / 1 worker: {speedup:.2f}x (aim >= 1.8x); at equal '
              f'cell cost (busy fractions) {2 * eff_n[2] / eff_n[1]:.2f}x')

    long, names = cells_for(20.0, 4, controllers=('pid',))
    direct = min(run_cell(long[0])['wall_s'] for _ in range(2))
    with dask_client(workers=1, log=lambda *_: None) as client:
        client.run(lambda: __import__('fo_control_ros.campaign.cell'))
        runs = [batch(client, long, names) for _ in range(args.repeat)]
    over = min((wall - own) / len(long) for wall, own in runs)
    print(f'20 s cell: {direct:.3f} s direct in this process; engine overhead per cell {1000 * over:.1f} ms = '
          f'{100 * over / direct:.2f} % of the cell (aim < 5 %); load {load()}')

    from fo_control_ros.campaign.spec import load_campaign
    rob = load_campaign('robustness')
    classes = {}
    for c in rob.cells:
        crazyflie = c['overrides'].get('vehicle') or 'crazyflie' in (c.get('apply') or '')
        classes.setdefault((c['algorithm'], c['scenario'], bool(crazyflie)), []).append(c)
    cpu = 0.0
    for key, group in sorted(classes.items()):
        t = run_cell(group[0])['wall_s']
        cpu += t * len(group)
        print(f'  {key[0]:7s} {key[1]:16s}{" crazyflie" if key[2] else "":10s} {t:.3f} s x {len(group)} cells')
    eff = min(1.0, eff_n[2])
    print(f'robustness.yaml: {len(rob.cells)} cells, {cpu:.0f} s of runs on one core; load {load()}')
    for n in (2, 16, 64):
        print(f'  projected on {n:2d} cores: {cpu / (n * eff) / 60:.1f} min '
              f'(workers busy {100 * eff:.0f} % as measured with 2)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
