"""Run campaign cells on Dask distributed and store the rows as they finish.

By default an embedded LocalCluster: one single-threaded worker process per core (the runner is
pure Python, so processes, not threads, give parallelism). With `scheduler='tcp://HOST:8786'` the
cells go to an existing cluster (`dask scheduler` + `dask worker ...`) whose workers have this
package installed. Short cells travel in batches (campaign.cell.run_cell_batch: one task, one
round trip, several cells; `batch_size`); a worker that dies has its tasks rescheduled by the
scheduler on the others, and the client writes each cell once.
"""
import os
import sys
import time
from contextlib import contextmanager

from fo_control_ros.campaign.cell import run_cell_batch
from fo_control_ros.campaign.interrupt import graceful_sigint
from fo_control_ros.campaign.store import ResultStore


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


# cells per task at most: a batch's rows reach the store together, so it stays short
MAX_BATCH = 16
# Dask pays about a millisecond of scheduling and a round trip per task, so its guidance is tasks
# of 100 ms and more; a compiled cell is often shorter. Estimated cost of a compiled cell: its
# setup and reduction plus its steps (measured on this project's cells, per core).
TASK_S = 0.2
CELL_SETUP_S = 0.015
COMPILED_STEP_S = 5e-6


def cell_cost(spec: dict) -> float:
    """Estimated seconds of one cell on one core (the Python path counts as one task's worth)."""
    if spec.get('core', 'auto') == 'python':
        return TASK_S
    data = spec.get('scenario_data') or {}
    try:
        steps = float(data.get('duration', 20.0)) / float(data.get('dt', 1e-3))
    except (TypeError, ValueError, ZeroDivisionError):
        return TASK_S
    return CELL_SETUP_S + steps * COMPILED_STEP_S


def batch_size(n_cells: int, workers: int, cost: float = TASK_S) -> int:
    """Cells per task: enough for about TASK_S of work per task (cells of `cost` s each), while
    every worker still gets about eight tasks (the last ones even out the load); at most
    MAX_BATCH."""
    want = max(1, int(TASK_S / max(cost, 1e-6)))
    spread = max(1, n_cells // max(1, 8 * workers))
    return max(1, min(MAX_BATCH, want, spread))


def batches(cells: list, size: int) -> list:
    return [cells[i:i + size] for i in range(0, len(cells), max(1, size))]


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None, log=print):
    """A distributed.Client on `scheduler`, or on a new LocalCluster of `workers` processes."""
    import logging

    import dask
    from distributed import Client, LocalCluster
    cluster = None
    if scheduler:
        client = Client(scheduler, timeout=30)
    else:
        n = workers or cores()
        # workers inherit the environment: single-threaded BLAS, like fo-control's own runs
        os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
        os.environ.setdefault('OMP_NUM_THREADS', '1')
        # Our workers run CPU-bound pure-Python cells: Dask's statistical profiler (a stack sample
        # every 10 ms in each worker) and its GIL monitor only take CPU from them.
        with dask.config.set({'distributed.worker.profile.enabled': False,
                              'distributed.admin.system-monitor.gil.enabled': False}):
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   host='127.0.0.1', dashboard_address='127.0.0.1:0',
                                   silence_logs=logging.ERROR)
        client = Client(cluster)
    try:
        info = client.scheduler_info()
        log(f'dask: scheduler {client.scheduler.address}, {len(info.get("workers", {}))} workers, '
            f'dashboard {client.dashboard_link}')
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_cells(client, cells, store: ResultStore, progress=True, flush_s: float = 2.0,
              flush_rows: int = 200,
              desc='cells', initial=0, total=None, on_row=None, batch: int | None = None) -> dict:
    """Submit every cell, in batches of `batch` cells per task (default: batch_size for the
    cluster's workers; 1 sends single cells), write rows as they come back; returns counts. A task
    lost beyond the scheduler's allowed failures (KilledWorker) has its cells written as `engine:`
    errors, retried by the next run. On Ctrl-C the finished rows are written, then
    KeyboardInterrupt is raised."""
    from distributed import as_completed
    from tqdm import tqdm
    total = len(cells) + initial if total is None else total
    bar = tqdm(total=total, initial=initial, desc=desc, unit='cell', disable=not progress,
               smoothing=0.1,
               file=sys.stderr, dynamic_ncols=True)
    if batch is None:
        cost = max((cell_cost(c) for c in cells), default=TASK_S)
        batch = batch_size(len(cells), len(client.scheduler_info().get('workers', {})) or 1,
                           cost)
    by_key = {}
    futures = []
    for part in batches(list(cells), batch):
        ids = part[0]['cell_id'] if len(part) == 1 else f'{part[0]["cell_id"]}+{len(part) - 1}'
        # one thread per batch: each worker process is one of the cluster's cores
        f = client.submit(run_cell_batch, part, 1, key=f'cell-{ids}', pure=False)
        by_key[f.key] = part
        futures.append(f)
    counts = {'run': 0, 'errors': 0, 'diverged': 0, 'engine_errors': 0}
    buf, last = [], time.monotonic()
    seen = set()
    ready = as_completed(futures)
    try:
        with graceful_sigint(log=lambda m: print(m, file=sys.stderr)) as stop:
            while not ready.is_empty() and not stop.is_set():
                if not ready.has_ready():
                    # idle: rows finished a while ago reach the disk even if nothing else finishes
                    if buf and time.monotonic() - last > flush_s:
                        store.append(buf)
                        buf, last = [], time.monotonic()
                    time.sleep(0.05)
                    continue
                for fut in ready.next_batch(block=False):
                    part = by_key[fut.key]
                    try:
                        rows = fut.result()
                    # the task never returned (worker lost too often)
                    except Exception as exc:
                        rows = [run_cell_failed(spec, exc) for spec in part]
                        counts['engine_errors'] += len(part)
                    fut.release()
                    for row in rows:
                        if row['cell_id'] in seen:    # defensive: a cell is written once per run
                            continue
                        seen.add(row['cell_id'])
                        buf.append(row)
                        counts['run'] += 1
                        counts['errors'] += bool(row['error'])
                        counts['diverged'] += bool(row.get('diverged'))
                        if on_row:
                            on_row(row)
                        bar.update(1)
                if len(buf) >= flush_rows or time.monotonic() - last > flush_s:
                    store.append(buf)
                    buf, last = [], time.monotonic()
            interrupted = stop.is_set()
    finally:
        for f in futures:
            if not f.done():
                f.cancel()
        store.append(buf)
        bar.close()
    if interrupted:
        raise KeyboardInterrupt
    return counts


def _batch_one_thread(part):
    return run_cell_batch(part, 1)


def run_cell_failed(spec, exc) -> dict:
    import json
    row = {k: spec.get(k) for k in ('cell_id', 'campaign', 'controller', 'algorithm', 'scenario',
                                    'perturbation',
                                    'group', 'repeat', 'seed')}
    row.update(overrides=json.dumps(spec.get('overrides', {}), sort_keys=True),
               spec=json.dumps(spec, sort_keys=True),
               error=f'engine: {type(exc).__name__}: {exc}', diverged=False,
               finished_at=time.time())
    return row


@contextmanager
def cell_runner(kind='dask', scheduler=None, workers=None, progress=True, log=print, batch=None):
    """fn(cells, store, desc, initial, total) -> counts, on the executor `kind`
    (campaign.executor): Dask writes the rows as they finish (run_cells), the others per batch."""
    if kind == 'dask':
        with dask_client(scheduler, workers, log=log) as client:
            yield lambda cells, store, **kw: run_cells(client, cells, store, progress=progress,
                                                       batch=batch, **kw)
        return
    from fo_control_ros.campaign.executor import executor

    def run(cells, store, **kw):
        n = workers or cores()
        cost = max((cell_cost(c) for c in cells), default=TASK_S)
        parts = batches(list(cells), batch or batch_size(len(cells), n, cost))
        rows = [r for part in mapper(_batch_one_thread, parts) for r in part]
        store.append(rows)
        return {'run': len(rows), 'errors': sum(bool(r['error']) for r in rows),
                'diverged': sum(bool(r.get('diverged')) for r in rows), 'engine_errors': 0}
    with executor(kind, workers or cores(), scheduler, log=log) as mapper:
        yield run


def run_campaign(campaign, outdir: str, scheduler: str | None = None, workers: int | None = None,
                 progress: bool = True, retry_errors: bool = False, log=print,
                 executor: str = 'dask', batch: int | None = None) -> dict:
    """Run the cells of `campaign` not already in outdir; merge the rows into results.parquet.
    `batch`: cells per task (run_cells; default batch_size).

    In stages (campaign.combine): when cells need the nominal peak torque, the nominal cells
    first (their rows give it); then the others; then, with `combined:`, the combined pairs the
    rows so far choose (added to campaign.cells)."""
    import shutil

    from fo_control_ros.campaign import combine
    from fo_control_ros.campaign.spec import cells_for
    os.makedirs(outdir, exist_ok=True)
    copy = os.path.join(outdir, 'campaign.yaml')
    if campaign.path and not (os.path.exists(copy) and os.path.samefile(campaign.path, copy)):
        shutil.copyfile(campaign.path, copy)      # what the report reads (order, baseline)
    store = ResultStore(outdir, campaign.metric_names)
    store.merge()                             # parts left by a killed run
    done = store.done(retry_errors)
    todo = [c for c in campaign.cells if c['cell_id'] not in done]
    skipped = len(campaign.cells) - len(todo)
    log(f'campaign {campaign.name}: {len(campaign.cells)} cells ({len(campaign.controllers)} '
        f'controllers x {len(campaign.scenarios)} scenarios x {len(campaign.perturbations)} '
        f'perturbations x '
        f'{campaign.repeats} seeds); {skipped} done already, {len(todo)} to run'
        + ('; then the combined pairs' if campaign.combined else ''))
    t0 = time.perf_counter()
    counts = {'run': 0, 'errors': 0, 'diverged': 0, 'engine_errors': 0}

    def rows():
        store.merge()
        return store.read().to_pylist()

    try:
        peaks = any(combine.needs_peak(c) for c in todo)
        first = [c for c in todo if combine._plain_nominal(c)] if peaks else []
        stages = [first, [c for c in todo if not (peaks and combine._plain_nominal(c))]]
        with cell_runner(executor, scheduler, workers, progress, log, batch) as runner:
            total, initial = len(campaign.cells), skipped
            for i, cells in enumerate(stages):
                if i and peaks:
                    combine.fill_peaks(cells, rows())
                if cells:
                    got = runner(cells, store, desc=campaign.name, initial=initial, total=total)
                    initial += len(cells)
                    for k in counts:
                        counts[k] += got[k]
            if campaign.combined:
                extra = cells_for(campaign, combine.combined_perturbations(campaign, rows()))
                campaign.cells += extra
                done = store.done(retry_errors)
                more = [c for c in extra if c['cell_id'] not in done]
                combine.fill_peaks(more, rows())
                log(f'combined: {len(extra)} cells, {len(more)} to run')
                if more:
                    got = runner(more, store, desc=f'{campaign.name} combined', initial=0,
                                 total=len(more))
                    for k in counts:
                        counts[k] += got[k]
    finally:
        n = store.merge()
        log(f'results: {store.results_path} ({n} rows)')
    counts.update(total=len(campaign.cells), skipped=skipped, wall_s=time.perf_counter() - t0,
                  results=store.results_path)
    log(f'{counts["run"]} cells run in {counts["wall_s"]:.1f} s: {counts["errors"]} with an '
        f'error, {counts["diverged"]} diverged')
    return counts
