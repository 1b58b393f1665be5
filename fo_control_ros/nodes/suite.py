"""Start the node suite as one process per node (what `fo-control up` and `fo-control demo` run).

The same parameters as launch/sim.launch.py (both use node_parameters): each node gets
config/suite.yaml (shared timing settings, the `/**` section) and its own config file, then the
choices of this run as a last, node-specific file.
Shutdown: SIGINT to every child (rclpy finalises: the recorder closes its bag), SIGTERM after a
grace period, SIGKILL as the last resort. When one child ends, the others are stopped and which one
ended, with its exit code, is reported.
"""
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import dataclasses

import yaml

from fo_control_ros.paths import share_path

NODE_CONFIG = {
    'attitude_plant': 'plant.yaml',
    'reference_model': 'reference.yaml',
    'controller': 'controller_node.yaml',
    'recorder': 'recorder.yaml',
}
SUITE_CONFIG = 'suite.yaml'
# Lockstep with one more listener of every stream (a nodes.monitor.Monitor, counted like a
# recorder): the plant, the reference model and the controller each wait for it to be matched
# before step 0, so it receives the whole run however slow discovery is on a loaded machine.
# (/fo/attitude: the controller and the monitor; the reference model follows /clock.)
MONITOR_AS_RECORDER = {'attitude_plant': {'wait_subscribers': 2},
                       'reference_model': {'wait_subscribers': 2},
                       'controller': {'wait_subscribers': 2}}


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
    use_sim_time: Optional[bool] = None   # None: the loop nodes follow /clock in lockstep only
    namespace: str = ''                   # the vehicle's ROS namespace ('' = root), e.g. 'uav1'


def _value(v) -> str:
    if isinstance(v, bool):
        return 'true' if v else 'false'
    return str(v)


def _scenario_vehicle(scenario: str) -> str:
    """The vehicle file of a scenario: the controller is built for the vehicle the plant flies."""
    from fo_control_ros.simulation.scenario import load_scenario
    v = load_scenario(scenario).vehicle
    return v.path or v.name


def node_parameters(node: str, opts: SuiteOptions) -> Tuple[List[str], Dict[str, object]]:
    """The parameters of one node of the suite: (parameter files in order, this run's choices).

    The one builder of `fo-control up` (node_command) and launch/sim.launch.py. The choices must go
    into a LAST parameter file, under the node's full name (write_node_file): rcl applies the
    sections in the order their keys first appear, and config/suite.yaml's `/**` comes first, so
    a `-p name:=value` or a launch_ros parameter dict (more `/**` entries) could not override
    config/<node>.yaml's `/**/<node>` section (config/suite.yaml)."""
    files = [SUITE_CONFIG, NODE_CONFIG.get(node)]
    if node == 'controller':
        # the controller's gains (/**/controller: ros__parameters:)
        files.insert(1, f'{opts.algorithm}.yaml')
    paths = [share_path('config', name) for name in files if name]
    # the shipped files name their node `/**/<node>`: they apply in any namespace
    paths = [p for p in paths if os.path.isfile(p)] + list(opts.params_files)
    params: Dict[str, object] = {'mode': opts.mode, 'rate': float(opts.rate)}
    if node == 'attitude_plant':
        params.update(scenario=opts.scenario, duration=float(opts.duration))
        # step 0 waits for the controller (and the recorder) on /fo/attitude, in wall-clock mode
        # for the reference model too (in lockstep it follows /clock; see reference_model.py)
        params['wait_subscribers'] = (1 if opts.mode == 'lockstep' else 2) + (
            1 if opts.record else 0)
    elif node == 'reference_model':
        params.update(scenario=opts.scenario)
        if opts.mode == 'lockstep':
            # /fo/reference: the controller (and the recorder, from the first step on)
            params['wait_subscribers'] = 1 + (1 if opts.record else 0)
    elif node == 'controller':
        params.update(algorithm=opts.algorithm, scenario=opts.scenario,
                      vehicle=_scenario_vehicle(opts.scenario))
        if opts.mode == 'lockstep':
            # /fo/torque_cmd: the plant or the MAVLink bridge (and the recorder)
            params['wait_subscribers'] = 1 + (1 if opts.record else 0)
    elif node == 'mavlink_bridge':
        del params['rate']  # it streams at its own setpoint_rate
    elif node == 'recorder':
        params = {}
        if opts.record:
            params['output'] = opts.record
    # The nodes of the loop follow the plant's /clock in lockstep. Not the clock source itself, and
    # not the recorder: it stamps log_time with the receive (wall) time as rosbag2 does by default,
    # and its topic-discovery timer must run before the first /clock (the plant waits for it).
    # use_sim_time=True/False forces it for the loop nodes (e.g. wall mode under `replay --clock`).
    if node in ('attitude_plant', 'recorder'):
        params['use_sim_time'] = False
    elif opts.use_sim_time is None:
        params['use_sim_time'] = opts.mode == 'lockstep'
    else:
        params['use_sim_time'] = bool(opts.use_sim_time)
    # the suite's shared settings only where declared
    known = known_parameters(node, opts.algorithm)
    params = {k: v for k, v in params.items() if k in known}
    params.update(opts.overrides.get(node, {}))
    return paths, params


def write_node_file(node: str, params: Dict[str, object], directory: str,
                    namespace: str = '') -> str:
    """params as the node-specific parameter file <directory>/<node>.yaml (its section named by
    the node's full name, so it applies in the node's namespace); returns its path."""
    from fo_control_ros.paramfile import fully_qualified
    prefix = namespace.strip('/').replace('/', '_')
    path = os.path.join(directory, f'{prefix + "_" if prefix else ""}{node}.yaml')
    with open(path, 'w') as f:
        yaml.safe_dump({fully_qualified(node, namespace or '/'): {'ros__parameters': params}}, f)
    return path


def ros_arguments(opts: SuiteOptions) -> List[str]:
    """The remappings of a vehicle's nodes: its namespace, and in a namespace its own /clock
    (<ns>/clock: each lockstep plant is the clock of its own vehicle only)."""
    ns = opts.namespace.strip('/')
    if not ns:
        return []
    return ['-r', f'__ns:=/{ns}', '-r', f'/clock:=/{ns}/clock']


def node_command(node: str, opts: SuiteOptions, override_dir: str) -> List[str]:
    """argv for one node process: python -m fo_control_ros.nodes.start <node> --ros-args ...
    (the files of node_parameters, then this run's choices as the last, node-specific file)."""
    cmd = [sys.executable, '-m', 'fo_control_ros.nodes.start', node, '--ros-args']
    cmd += ros_arguments(opts)
    files, params = node_parameters(node, opts)
    for path in files + [write_node_file(node, params, override_dir, opts.namespace)]:
        cmd += ['--params-file', path]
    return cmd


def vehicle_name(i: int) -> str:
    """The namespace of vehicle i (1-based) of a fleet: uav1, uav2, ..."""
    return f'uav{i}'


def fleet_options(opts: SuiteOptions, vehicles: int,
                  algorithms: Sequence[str] = ()) -> List[SuiteOptions]:
    """One SuiteOptions per vehicle (namespaces uav1..uavN), each with its own controller
    (algorithms: one for all, or one per vehicle); the recording (one bag for all) is the
    fleet's, started once (Suite.commands)."""
    if vehicles < 1:
        raise ValueError(f'vehicles {vehicles} out of range: allowed >= 1')
    algorithms = list(algorithms) or [opts.algorithm]
    if len(algorithms) == 1:
        algorithms = algorithms * vehicles
    if len(algorithms) != vehicles:
        raise ValueError(f'{len(algorithms)} algorithms for {vehicles} vehicles: give one, or one '
                         'per vehicle')
    return [dataclasses.replace(opts, namespace=vehicle_name(i + 1), algorithm=a,
                                nodes=tuple(n for n in opts.nodes if n != 'recorder'))
            for i, a in enumerate(algorithms)]


def fleet_record_regex(fleet: Sequence[SuiteOptions]) -> str:
    """What the fleet's one recorder takes: every vehicle's streams and /diagnostics."""
    from fo_control_ros import topics
    return '|'.join(topics.record_regex(o.namespace or '/') for o in fleet)


# The arguments of launch/sim.launch.py: name, default, description, choices (None: free).
LAUNCH_ARGUMENTS = (
    ('mode', 'lockstep', 'wall clock loops, or lockstep sim time driven by the plant',
     ('wall', 'lockstep')),
    ('rate', '1000.0', 'step rate, Hz (100-2000)', None),
    ('algorithm', 'asc', 'controller hosted by the controller node (asc, dsac, fodsac, sac, pid); '
     'with vehicles > 1 one for all or a comma list, one per vehicle', None),
    ('scenario', 'thesis_tracking', 'sim/scenarios name or path', None),
    ('duration', '0.0', 'simulated seconds (0 = until Ctrl-C)', None),
    ('record', '', 'bag directory to record to (empty: none)', None),
    ('use_sim_time', 'auto', 'loop nodes on /clock: auto (in lockstep), true or false',
     ('auto', 'true', 'false')),
    ('params_file', '', 'extra ROS parameter file for every node, before the choices above', None),
    ('namespace', '', "the vehicle's ROS namespace (e.g. uav1; empty: the root namespace)", None),
    ('vehicles', '1', 'number of vehicles, each in its namespace uav1..uavN (1: one vehicle in '
     '`namespace`)', None),
)
ALGORITHM_CHOICES = ('asc', 'dsac', 'fodsac', 'sac', 'pid')
RATE_RANGE = (100.0, 2000.0)


def check_options(opts: SuiteOptions) -> SuiteOptions:
    """ValueError naming the setting and its range unless every node of the suite accepts it
    (the nodes would refuse it one by one after the others started)."""
    lo, hi = RATE_RANGE
    if not lo <= opts.rate <= hi:
        raise ValueError(f'rate {opts.rate:g} out of range: allowed [{lo:g}, {hi:g}] Hz')
    if not opts.duration >= 0:
        raise ValueError(f'duration {opts.duration:g} out of range: allowed >= 0 s')
    if opts.algorithm not in ALGORITHM_CHOICES:
        raise ValueError(f"algorithm {opts.algorithm!r}: one of {'|'.join(ALGORITHM_CHOICES)}")
    ns = opts.namespace.strip('/')
    if ns and not all(part and (part[0].isalpha() or part[0] == '_') and
                      all(ch.isalnum() or ch == '_' for ch in part) for part in ns.split('/')):
        raise ValueError(f'namespace {opts.namespace!r}: ROS name tokens (letters, digits, _; '
                         'not starting with a digit) separated by /')
    return opts


def options_from_launch(values: Dict[str, str]) -> SuiteOptions:
    """SuiteOptions from launch argument strings (missing ones take LAUNCH_ARGUMENTS' defaults);
    ValueError naming the argument and its range for what a node would refuse."""
    return plan_from_launch(values)[0]


def plan_from_launch(values: Dict[str, str]) -> Tuple[SuiteOptions, Optional[List[SuiteOptions]]]:
    """(options, fleet or None) from launch argument strings: the fleet (fleet_options) when
    vehicles > 1."""
    v = {name: str(values.get(name, default)) for name, default, _, _ in LAUNCH_ARGUMENTS}
    for name, _, _, choices in LAUNCH_ARGUMENTS:
        if choices and v[name] not in choices:
            raise ValueError(f"launch argument {name}:={v[name]!r}: one of {'|'.join(choices)}")
    try:
        rate, duration = float(v['rate']), float(v['duration'])
    except ValueError:
        raise ValueError(f"launch arguments rate:={v['rate']!r} and duration:={v['duration']!r} "
                         'must be numbers') from None
    try:
        vehicles = int(v['vehicles'])
    except ValueError:
        raise ValueError(f"launch argument vehicles:={v['vehicles']!r}: an integer >= 1") from None
    if vehicles < 1:
        raise ValueError(f"launch argument vehicles:={v['vehicles']!r}: an integer >= 1")
    algorithms = [a.strip() for a in v['algorithm'].split(',') if a.strip()]
    sim_time = {'auto': None, 'true': True, 'false': False}[v['use_sim_time']]
    nodes = ('attitude_plant', 'reference_model', 'controller') \
        + (('recorder',) if v['record'] else ())
    opts = SuiteOptions(mode=v['mode'], rate=rate, scenario=v['scenario'],
                        algorithm=algorithms[0] if algorithms else '',
                        duration=duration, record=v['record'] or None, use_sim_time=sim_time,
                        params_files=[v['params_file']] if v['params_file'] else [], nodes=nodes,
                        namespace=v['namespace'].strip('/'))
    for a in algorithms or ['']:
        try:
            check_options(dataclasses.replace(opts, algorithm=a))
        except ValueError as exc:
            raise ValueError(f'launch argument {exc}') from None
    if vehicles == 1:
        if len(algorithms) != 1:
            raise ValueError(f"launch argument algorithm:={v['algorithm']!r}: one algorithm for "
                             'one vehicle')
        return opts, None
    if opts.namespace:
        raise ValueError('launch arguments namespace and vehicles: the vehicles of a fleet are '
                         'uav1..uavN; give one of them')
    return opts, fleet_options(opts, vehicles, algorithms)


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


def known_parameters(node: str, algorithm: str) -> list:
    """The parameters a node of the suite declares (its own, rclpy's, the controller's gains)."""
    import importlib
    from fo_control_ros.nodes.common import ROS_OWN_PARAMS
    mod = importlib.import_module(f'fo_control_ros.nodes.{node}')
    extra = []
    if node == 'controller':
        specs = tuple(mod.NODE_PARAMS) + tuple(mod.controller_specs(algorithm))
        # the stage choice ('stages', the earlier flags) and the stages' parameters: read by
        # the node at start-up (declared or consumed), not unknown
        from fo_control_ros.control import stages as cst
        extra = ['stages'] + sorted(set(cst.CHOOSING) | set(cst.STAGE_OF))
    else:
        specs = tuple(mod.PARAMS)
    return [s.name for s in specs] + extra + list(ROS_OWN_PARAMS)


def known_specs(node: str, algorithm: str) -> list:
    """The ParamSpecs of a node of the suite (the controller's with its algorithm's gains)."""
    import importlib
    mod = importlib.import_module(f'fo_control_ros.nodes.{node}')
    if node == 'controller':
        return list(mod.NODE_PARAMS) + list(mod.controller_specs(algorithm))
    return list(mod.PARAMS)


def check_config(cmds: Dict[str, List[str]], opts: SuiteOptions) -> None:
    """ParamFileError (a ValueError: one line per problem, naming file, line and key) if any
    parameter file of any node is unreadable, empty, not valid YAML, names a misspelt node, gives
    a node a key it does not declare or a value of the wrong type (in the node's namespace)."""
    from fo_control_ros import paramfile
    problems = []
    ns = '/' + opts.namespace.strip('/')
    for node, cmd in cmds.items():
        try:
            paramfile.check_files(paramfile.files_from_args(cmd),
                                  {node: known_parameters(node, opts.algorithm)},
                                  {node: known_specs(node, opts.algorithm)},
                                  namespace=ns)
        except paramfile.ParamFileError as exc:
            problems += [line for line in str(exc).splitlines() if line not in problems]
    if problems:
        raise paramfile.ParamFileError('\n'.join(problems))


class Suite:
    """A set of node processes started together and stopped together: one vehicle's nodes, or
    with `fleet` (fleet_options) every vehicle's, each in its namespace, and one recorder."""

    def __init__(self, opts: SuiteOptions, env=None, log_dir=None, quiet=False,
                 fleet: Optional[Sequence[SuiteOptions]] = None):
        self.opts = opts
        self.fleet = list(fleet) if fleet else None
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

    def commands(self, directory: str) -> Dict[str, List[str]]:
        """label -> argv of every node process: the node's name (a fleet: <ns>/<node>, and one
        recorder for all)."""
        if self.fleet is None:
            nodes = list(self.opts.nodes)
            if self.opts.record and 'recorder' not in nodes:
                nodes.insert(0, 'recorder')  # record from the first step
            return {node: node_command(node, self.opts, directory) for node in nodes}
        cmds = {}
        if self.opts.record:
            rec = dataclasses.replace(self.opts, namespace='', overrides={
                'recorder': {'regex': fleet_record_regex(self.fleet)}})
            cmds['recorder'] = node_command('recorder', rec, directory)
        for v in self.fleet:
            for node in v.nodes:
                cmds[f'{v.namespace}/{node}'] = node_command(node, v, directory)
        return cmds

    def start(self):
        self._tmp = tempfile.TemporaryDirectory(prefix='fo_suite_')
        cmds = self.commands(self._tmp.name)
        # every file once, before any node starts (each vehicle's in its namespace)
        if self.fleet is None:
            check_config(cmds, self.opts)
        else:
            for v in self.fleet:
                check_config({label.rsplit('/', 1)[-1]: cmd for label, cmd in cmds.items()
                              if label.startswith(v.namespace + '/')}, v)
            check_config({k: v for k, v in cmds.items() if k == 'recorder'}, self.opts)
        for node, cmd in cmds.items():
            out = None
            if self.log_dir:
                os.makedirs(self.log_dir, exist_ok=True)
                out = open(os.path.join(self.log_dir, f'{node.replace("/", "_")}.log'), 'w')
                self._logs.append(out)
            elif self.quiet:
                out = subprocess.DEVNULL
            self.procs[node] = spawn(cmd, env=self.env, stdout=out,
                                     stderr=subprocess.STDOUT if out is not None else None)
        return self

    def poll(self):
        """(name, returncode) of the first child that ended, else None. A plant that finished
        its duration (exit 0) ends the run only once every vehicle's plant has."""
        plants = [n for n in self.procs if n.rsplit('/', 1)[-1] in ('attitude_plant',)]
        for name, p in self.procs.items():
            rc = p.poll()
            if rc is None:
                continue
            if rc == 0 and name in plants and any(self.procs[q].poll() is None for q in plants):
                continue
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
        """Stop every child still running; returns name -> exit code. The mavlink_bridge goes
        last: stopped, it hands an airborne vehicle to the autopilot's hold and exits once the
        hold is confirmed, so it must outlive the nodes that command it."""
        last = [n for n in self.procs if n == 'mavlink_bridge']
        for name, p in self.procs.items():
            if p.poll() is None and name not in last:
                p.send_signal(signal.SIGINT)
        if last:
            t_end = time.monotonic() + grace
            for name, p in self.procs.items():
                if name not in last:
                    try:
                        p.wait(timeout=max(0.0, t_end - time.monotonic()))
                    except subprocess.TimeoutExpired:
                        pass
            for name in last:
                if self.procs[name].poll() is None:
                    self.procs[name].send_signal(signal.SIGINT)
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
        print('fo-control up: started '
              f'{", ".join(f"{n} (pid {p.pid})" for n, p in suite.procs.items())}; '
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
            print(f'fo-control up: {name} {what} with exit code {rc}; stopping the others',
                  file=out, flush=True)
        codes = suite.stop()
        print('fo-control up: exit codes ' + ', '.join(f'{n}={c}' for n, c in codes.items()),
              file=out, flush=True)
        if ended is not None and ended[1] != 0:
            return ended[1] if ended[1] > 0 else 1
        bad = {n: c for n, c in codes.items() if c not in (0, -signal.SIGINT)}
        return 1 if bad else 0
    finally:
        for s, h in old.items():
            signal.signal(s, h)
