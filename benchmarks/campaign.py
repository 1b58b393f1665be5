"""Campaign engine on Dask: throughput with 1 and 2 workers, per-cell overhead, projected wall time.

    .venv/bin/python benchmarks/campaign.py [--cells 16] [--duration 10] [--repeat 3]

1. Throughput: the same cells (pid and asc on the thesis references, `--duration` s each) on an
   embedded LocalCluster of 1 then 2 single-threaded worker processes; cells/s from the first
   submit to the last row (the cluster's start is not counted). Aim: 2 workers >= 1.8x of 1.
2. Overhead per cell against a 20 s cell: on 1 worker, (wall of the batch - sum of the cells' own
   run time measured inside the worker) / cells, divided by the run time of that 20 s cell. Aim < 5 %.
3. Projection for sim/campaigns/robustness.yaml: one run per (controller, scenario, actuator) class
   measured here, times the number of cells of each class, divided by N cores at the 2-worker
   efficiency measured in 1.; printed for 2, 16 and 64 cores.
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
    ap.add_argument('--cells', type=int, default=16)
    ap.add_argument('--duration', type=float, default=10.0, help='simulated seconds per throughput cell')
    ap.add_argument('--repeat', type=int, default=2, help='best of N batches per figure')
    args = ap.parse_args()
    from fo_control_ros.campaign.cell import run_cell
    from fo_control_ros.campaign.engine import dask_client

    print(f'load average at start: {load()} ({os.cpu_count()} cores)')
    cells, names = cells_for(args.duration, args.cells)
    for c in cells[:2]:                        # warm the imports of this process (not measured)
        run_cell(dict(c, scenario_data=dict(c['scenario_data'], duration=0.1)))
    rate = {}
    for n in (1, 2):
        with dask_client(workers=n, log=lambda *_: None) as client:
            client.run(lambda: __import__('fo_control_ros.campaign.cell'))     # imports done before timing
            best = min(batch(client, cells, names) for _ in range(args.repeat))
        rate[n] = len(cells) / best[0]
        print(f'{n} worker(s): {len(cells)} cells of {args.duration:g} s in {best[0]:.2f} s = {rate[n]:.2f} cells/s '
              f'(cells own run time {best[1]:.2f} s); load {load()}')
    speedup = rate[2] / rate[1]
    print(f'2 workers / 1 worker: {speedup:.2f}x (aim >= 1.8x)')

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
        classes.setdefault((c['algorithm'], c['scenario'], bool(c['overrides'].get('vehicle'))), []).append(c)
    cpu = 0.0
    for key, group in sorted(classes.items()):
        t = run_cell(group[0])['wall_s']
        cpu += t * len(group)
        print(f'  {key[0]:7s} {key[1]:16s}{" crazyflie" if key[2] else "":10s} {t:.3f} s x {len(group)} cells')
    eff = speedup / 2
    print(f'robustness.yaml: {len(rob.cells)} cells, {cpu:.0f} s of runs on one core; load {load()}')
    for n in (2, 16, 64):
        print(f'  projected on {n:2d} cores: {cpu / (n * min(1.0, eff)) / 60:.1f} min '
              f'(at the measured 2-worker efficiency {100 * eff:.0f} %)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
