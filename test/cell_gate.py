"""Dask worker preload for the campaign tests: cells and trials wait at a gate the test controls.

With FO_TEST_CELL_GATE=DIR in a worker's environment, each task (campaign.cell.run_cell,
campaign.cell.run_cell_batch, campaign.tune.evaluate_trial) first waits until DIR/open exists or it
can claim one DIR/token-* file (an atomic rename). So a test decides how many tasks finish before
it interrupts a campaign, whatever the machine's speed: "two rows, then Ctrl-C" (with one cell per
task) holds on a fast idle machine as on a busy one.
"""
import functools
import glob
import os
import threading
import time

GATE_ENV = 'FO_TEST_CELL_GATE'


def wait_at(gate: str):
    while not os.path.exists(os.path.join(gate, 'open')):
        for token in sorted(glob.glob(os.path.join(gate, 'token-*'))):
            try:
                os.rename(token, os.path.join(gate, f'taken-{os.path.basename(token)}-{os.getpid()}'))
                return
            except OSError:                   # another worker claimed it first
                continue
        time.sleep(0.02)


_inside = threading.local()


def gated(fn, gate):
    """fn waiting at the gate once per task: a trial's own cells (run_cell inside evaluate_trial)
    pass freely."""
    @functools.wraps(fn)
    def run(*args, **kwargs):
        if getattr(_inside, 'task', False):
            return fn(*args, **kwargs)
        wait_at(gate)
        _inside.task = True
        try:
            return fn(*args, **kwargs)
        finally:
            _inside.task = False
    return run


def dask_setup(worker):
    gate = os.environ.get(GATE_ENV)
    if not gate:
        return
    # the client pickles these functions by reference (module, name): the worker gets the gated ones
    import fo_control_ros.campaign.cell as cell
    import fo_control_ros.campaign.tune as tune
    cell.run_cell = gated(cell.run_cell, gate)
    cell.run_cell_batch = gated(cell.run_cell_batch, gate)
    tune.evaluate_trial = gated(tune.evaluate_trial, gate)
