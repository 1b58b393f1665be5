"""Start the node suite as one process per node (what `fo-control up` and `fo-control demo` run).

The same parameters as launch/sim.launch.py: each node gets config/suite.yaml (shared timing
settings, the `/**` section) and its own config file, then the command-line overrides.
Shutdown: SIGINT to every child (rclpy finalises: the recorder closes its bag), SIGTERM after a grace
period, SIGKILL as the last resort. When one child ends, the others are stopped and which one ended,
with its exit code, is reported.
"""
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import yaml

from fo_control_ros.paths import share_path

NODE_CONFIG = {
    'attitude_plant': 'plant.yaml',
    'reference_model': 'reference.yaml',
    'controller': 'controller_node.yaml',
    'recorder': 'recorder.yaml',
}
SUITE_CONFIG = 'suite.yaml'


@dataclass
class SuiteOptions:
    mode: str = 'lockstep'
    rate: float = 1000.0
    scenario: str = 'thesis_tracking'
    algorithm: str = 'asc'
    duration: float = 0.0
    record: Optional[str] = None          # bag directory -> start the recorder too
    params_files: List[str] = field(default_factory=list)
    overrides: Dict[str, Dict[str, str]] = field(default_factory=dict)  # node -> {param: value}
    nodes: tuple = ('attitude_plant', 'reference_model', 'controller')


def _value(v) -> str:
    if isinstance(v, bool):
        return 'true' if v else 'false'
    return str(v)


def _scenario_vehicle(scenario: str) -> str:
    """The vehicle file of a scenario: the controller is built for the vehicle the plant flies."""
    from fo_control_ros.simulation.scenario import load_scenario
    v = load_scenario(scenario).vehicle
    return v.path or v.name


def node_command(node: str, opts: SuiteOptions, override_dir: str) -> List[str]:
    """argv for one node process: python -m fo_control_ros.nodes.start <node> --ros-args ...

    The choices of this run go into a last, node-specific parameter file: rcl lets a node-specific
    entry of a parameter file win over `-p name:=value` (which counts as `/**`), so -p could not
    override config/<node>.yaml."""
    cmd = [sys.executable, '-m', 'fo_control_ros.nodes.start', node, '--ros-args']
    files = [SUITE_CONFIG, NODE_CONFIG.get(node)]
    if node == 'controller':
        files.insert(1, f'{opts.algorithm}.yaml')  # the controller's gains (controller: ros__parameters:)
    for name in files:
        if name:
            path = share_path('config', name)
            if os.path.isfile(path):
                cmd += ['--params-file', path]
    for path in opts.params_files:
        cmd += ['--params-file', path]
    params = {'mode': opts.mode, 'rate': float(opts.rate)}
    if node == 'attitude_plant':
        params.update(scenario=opts.scenario, duration=float(opts.duration))
        # step 0 waits for the controller and the reference model (and the recorder)
        params['wait_subscribers'] = 2 + (1 if opts.record else 0)
    elif node == 'reference_model':
        params.update(scenario=opts.scenario)
    elif node == 'controller':
        params.update(algorithm=opts.algorithm, vehicle=_scenario_vehicle(opts.scenario))
    elif node == 'recorder':
        params = {}
        if opts.record:
            params['output'] = opts.record
    # The nodes of the loop follow the plant's /clock in lockstep. Not the clock source itself, and
    # not the recorder: it stamps log_time with the receive (wall) time as rosbag2 does by default,
    # and its topic-discovery timer must run before the first /clock (the plant waits for it).
    params['use_sim_time'] = opts.mode == 'lockstep' and node not in ('attitude_plant', 'recorder')
    params.update(opts.overrides.get(node, {}))
    path = os.path.join(override_dir, f'{node}.yaml')
    with open(path, 'w') as f:
        yaml.safe_dump({node: {'ros__parameters': params}}, f)
    return cmd + ['--params-file', path]


def spawn(cmd, **kw) -> subprocess.Popen:
    """Popen a node command (see nodes/start.py) with SIGINT and SIGTERM blocked in the child
    until it can handle them: a stop request during its start-up then ends it with exit 0, not -2.
    A session of its own: our Ctrl-C is relayed to it, not doubled."""
    stop = (signal.SIGINT, signal.SIGTERM)
    old = signal.pthread_sigmask(signal.SIG_BLOCK, stop)   # the child inherits this thread's mask
    try:
        return subprocess.Popen(cmd, start_new_session=True, **kw)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


class Suite:
    """A set of node processes started together and stopped together."""

    def __init__(self, opts: SuiteOptions, env=None, log_dir=None, quiet=False):
        self.opts = opts
        self.env = dict(os.environ if env is None else env)
        self.env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        self.env.setdefault('PYTHONUNBUFFERED', '1')
        # Children import this same fo_control_ros (source checkout or install) whatever their cwd.
        root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        path = self.env.get('PYTHONPATH', '')
        if root not in path.split(os.pathsep):
            self.env['PYTHONPATH'] = root + (os.pathsep + path if path else '')
        self.log_dir = log_dir
        self.quiet = quiet
        self.procs: Dict[str, subprocess.Popen] = {}
        self._logs = []

    def start(self):
        nodes = list(self.opts.nodes)
        if self.opts.record and 'recorder' not in nodes:
            nodes.insert(0, 'recorder')  # record from the first step
        self._tmp = tempfile.TemporaryDirectory(prefix='fo_suite_')
        for node in nodes:
            cmd = node_command(node, self.opts, self._tmp.name)
            out = None
            if self.log_dir:
                os.makedirs(self.log_dir, exist_ok=True)
                out = open(os.path.join(self.log_dir, f'{node}.log'), 'w')
                self._logs.append(out)
            elif self.quiet:
                out = subprocess.DEVNULL
            self.procs[node] = spawn(cmd, env=self.env, stdout=out,
                                     stderr=subprocess.STDOUT if out is not None else None)
        return self

    def poll(self):
        """(name, returncode) of the first child that ended, else None."""
        for name, p in self.procs.items():
            rc = p.poll()
            if rc is not None:
                return name, rc
        return None

    def wait_any(self, timeout=None):
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            ended = self.poll()
            if ended is not None:
                return ended
            if deadline is not None and time.monotonic() > deadline:
                return None
            time.sleep(0.05)

    def stop(self, grace=10.0) -> Dict[str, int]:
        """Stop every child still running; returns name -> exit code."""
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + grace
        for sig in (signal.SIGTERM, signal.SIGKILL):
            for p in self.procs.values():
                try:
                    p.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    p.send_signal(sig)
            deadline = time.monotonic() + 3.0
        for p in self.procs.values():
            p.wait()
        for f in self._logs:
            f.close()
        if getattr(self, '_tmp', None) is not None:
            self._tmp.cleanup()
            self._tmp = None
        return {name: p.returncode for name, p in self.procs.items()}


def supervise(suite: Suite, timeout=None, out=sys.stdout) -> int:
    """Run until a child ends (or Ctrl-C / SIGTERM / timeout), then stop all and report. Exit code:
    0 if the suite ended because the plant finished its duration or we were asked to stop."""
    stop_requested = []

    def on_signal(signum, frame):
        stop_requested.append(signum)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        suite.start()
        print(f'fo-control up: started {", ".join(f"{n} (pid {p.pid})" for n, p in suite.procs.items())}; '
              f'mode={suite.opts.mode}', file=out, flush=True)
        deadline = None if timeout is None else time.monotonic() + timeout
        ended = None
        while not stop_requested and ended is None:
            ended = suite.poll()
            if deadline is not None and time.monotonic() > deadline:
                break
            time.sleep(0.05)
        if ended is not None:
            name, rc = ended
            what = 'finished' if rc == 0 else 'died'
            print(f'fo-control up: {name} {what} with exit code {rc}; stopping the others', file=out, flush=True)
        codes = suite.stop()
        print('fo-control up: exit codes ' + ', '.join(f'{n}={c}' for n, c in codes.items()), file=out, flush=True)
        if ended is not None and ended[1] != 0:
            return ended[1] if ended[1] > 0 else 1
        bad = {n: c for n, c in codes.items() if c not in (0, -signal.SIGINT)}
        return 1 if bad else 0
    finally:
        for s, h in old.items():
            signal.signal(s, h)
