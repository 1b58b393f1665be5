"""Shared pieces of the campaign tests: a real Dask cluster on 127.0.0.1, small campaign files."""
import os
import socket
import subprocess
import sys
import time

import yaml

BIN = os.path.dirname(sys.executable)
DASK = os.path.join(BIN, 'dask')
FO = os.path.join(BIN, 'fo-control')


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


GATE_PRELOAD = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'cell_gate.py')


class Cluster:
    """`dask scheduler` and N `dask worker` processes (no nanny: a killed worker stays dead).

    The workers preload cell_gate.py with a gate directory, open by default: `hold(n)` lets only
    n more cells (or trials) start, `release()` opens it again."""

    def __init__(self, n_workers=2, log_dir=None, gate_dir=None):
        import tempfile
        self.gate = gate_dir or tempfile.mkdtemp(prefix='fo-gate-')
        self.release()
        self.port = free_port()
        self.address = f'tcp://127.0.0.1:{self.port}'
        self.log_dir = log_dir
        self.procs = []
        self.scheduler = self._start('scheduler', [DASK, 'scheduler', '--host', '127.0.0.1', '--port', str(self.port),
                                                   '--no-dashboard', '--no-show'])
        self.workers = [self._start(f'worker{i}', [DASK, 'worker', self.address, '--nthreads', '1', '--no-nanny',
                                                   '--host', '127.0.0.1', '--no-dashboard', '--name', f'w{i}',
                                                   '--preload', GATE_PRELOAD])
                        for i in range(n_workers)]
        from distributed import Client
        with Client(self.address, timeout=60) as c:
            c.wait_for_workers(n_workers, timeout=120)

    def _start(self, name, cmd):
        out = open(os.path.join(self.log_dir, f'{name}.log'), 'w') if self.log_dir else subprocess.DEVNULL
        env = dict(os.environ, OPENBLAS_NUM_THREADS='1', OMP_NUM_THREADS='1', FO_TEST_CELL_GATE=self.gate)
        p = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env)
        self.procs.append(p)
        return p

    def hold(self, tokens: int):
        """From now on only `tokens` more cells start (the test starts its campaign after this)."""
        import glob
        for f in glob.glob(os.path.join(self.gate, '*')):
            os.remove(f)
        for i in range(tokens):
            open(os.path.join(self.gate, f'token-{i:04d}'), 'w').close()

    def release(self):
        open(os.path.join(self.gate, 'open'), 'w').close()

    def close(self):
        for p in reversed(self.procs):
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        import shutil
        shutil.rmtree(self.gate, ignore_errors=True)


def write_campaign(path, controllers=('pid', 'asc'), scenarios=('thesis_tracking',), duration=4.0, repeats=1,
                   perturbations=None, **extra) -> str:
    data = {
        'name': 'test',
        'controllers': {c: {} for c in controllers},
        'scenarios': list(scenarios),
        'overrides': {'duration': duration},
        'perturbations': perturbations or [
            {'name': 'nominal'},
            {'name': 'inertia', 'grid': {'plant.inertia_scale': [0.5, 2.0]}},
            {'name': 'gyro', 'set': {'plant.gyro_noise': 0.005}},
        ],
        'repeats': repeats,
        'seed': 3,
        'metrics': {'t_from': 1.0},
    }
    data.update(extra)
    with open(path, 'w') as f:
        yaml.safe_dump(data, f)
    return str(path)


def fo_control(*args, timeout=600, **kw):
    return subprocess.run([FO, *map(str, args)], capture_output=True, text=True, timeout=timeout, **kw)


def rows(outdir) -> list:
    import pyarrow.parquet as pq
    return pq.read_table(os.path.join(outdir, 'results.parquet')).to_pylist()


def part_rows(outdir) -> int:
    import glob

    import pyarrow.parquet as pq
    n = 0
    for f in glob.glob(os.path.join(outdir, 'parts', 'part-*.parquet')):
        try:
            n += pq.read_metadata(f).num_rows
        except OSError:
            pass
    return n


def interrupt_when(cluster, args, cond, what, timeout=300):
    """Start `fo-control ARGS --scheduler <cluster>`, wait until cond(), send SIGINT, open the gate;
    returns (return code, output)."""
    import signal
    p = subprocess.Popen([FO, *map(str, args), '--scheduler', cluster.address, '--no-progress'],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert wait_for(cond, timeout=timeout), what
        p.send_signal(signal.SIGINT)
        log, _ = p.communicate(timeout=120)
    finally:
        cluster.release()
        if p.poll() is None:
            p.kill()
    return p.returncode, log


def wait_for(cond, timeout=300, every=0.2):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(every)
    return False
