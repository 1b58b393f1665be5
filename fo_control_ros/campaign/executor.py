"""Executors of experiment cells: map a pure cell function over JSON-able specs.

    with executor('process', workers=2) as run_map:
        records = run_map(evaluate_cell, specs)       # in spec order

'inline' runs in this process (workers is ignored), 'process' on a concurrent.futures process
pool, 'dask' on a Dask LocalCluster (campaign.engine.dask_client; or an existing scheduler with
scheduler='tcp://HOST:8786'). The robustness table and the campaigns map their cells through one
of these; the campaign engine adds a result store and resume on top of the Dask one.
"""
from contextlib import contextmanager

KINDS = ('inline', 'process', 'dask')


@contextmanager
def executor(kind='process', workers=2, scheduler=None, log=print):
    if kind not in KINDS:
        raise ValueError(f'executor {kind!r} unknown; accepted: {", ".join(KINDS)}')
    if kind == 'inline' or (kind == 'process' and workers <= 1):
        yield lambda fn, specs: list(map(fn, specs))
    elif kind == 'process':
        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(workers) as ex:
            yield lambda fn, specs: list(ex.map(fn, specs))
    else:
        from fo_control_ros.campaign.engine import dask_client
        with dask_client(scheduler, workers, log=log) as client:
            yield lambda fn, specs: client.gather(client.map(fn, list(specs), pure=False))
