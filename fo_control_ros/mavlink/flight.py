"""Loopback flight without ROS: SITL vehicle + bridge core + controller + reference model over UDP.

The controller is hosted on the bridge's ATTITUDE callback, in the order of the offline runner
(simulation/runner.py): at each ATTITUDE sample k (t_k from the vehicle's time_boot_ms, counted
from the first sample after arming):
    y = angles, y_rate = W(y) omega; u_m = scenario.setpoint(t_k); x_m = reference.x_m;
    out = controller.step(t_k, y, y_rate, x_m, u_m); send out.u; reference.step(u_m); record.
In lockstep the vehicle advances one telemetry period only after the answer to its last sample
arrived, so with ATTITUDE at the plant rate the loop is step-for-step the offline one (up to
MAVLink's float32 fields); in real time the same code runs against the wall clock.

Sequence: connect (heartbeat), request streams (ACK checked), pre-stream neutral setpoints for
`prestream` s of vehicle time, OFFBOARD, arm, fly `duration` s, stop, leave OFFBOARD, disarm.
"""
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from fo_control_ros.result import RunResult
from fo_control_ros.simulation.runner import run

from .bridge import BridgeConfig, BridgeCore, CommandFailed
from .vehicle import SitlVehicle, VehicleConfig


@dataclass
class FlightResult(RunResult):
    """A loopback flight: the offline runner's RunResult plus what the link measured."""
    name: str = 'loopback'
    latency: np.ndarray = field(default_factory=lambda: np.zeros(0))  # s, ATTITUDE -> setpoint sent
    bridge_state: dict = field(default_factory=dict)
    vehicle_counters: dict = field(default_factory=dict)
    events: list = field(default_factory=list)

    def __post_init__(self):
        super().__post_init__()
        self.latency = np.asarray(self.latency, float)
        if len(self.latency):
            self.meta.setdefault('latency_p50_s', float(np.percentile(self.latency, 50)))
            self.meta.setdefault('latency_p99_s', float(np.percentile(self.latency, 99)))

    def to_run_result(self, scenario_name=''):
        """Itself (it is a RunResult), with the scenario's name set if given."""
        if scenario_name:
            self.scenario = scenario_name
        return self


class ControllerHost:
    """Runs controller + reference model on each attitude sample; records the flight."""

    def __init__(self, bridge, controller, reference, setpoint, duration, dt):
        self.bridge, self.controller, self.reference = bridge, controller, reference
        self.setpoint, self.duration, self.dt = setpoint, float(duration), float(dt)
        self.active = False
        self.done = threading.Event()
        self.t0_ms = None
        self.rows = []
        self.diag = {}
        self.latency = []
        self.errors = []

    def on_attitude(self, s):
        if not self.active or self.done.is_set():
            return
        if self.t0_ms is None:
            self.t0_ms = s.time_boot_ms
        t = (s.time_boot_ms - self.t0_ms) / 1000.0
        if t > self.duration + 1e-9:
            self.done.set()
            return
        try:
            u_m = np.asarray(self.setpoint(t), float)
            x_m = np.array(self.reference.x_m, float)
            out = self.controller.step(t, s.angles, s.euler_rates, x_m, u_m)
            sent = self.bridge.send_output(out.u, s.time_boot_ms)
            if not sent and not self.rows:
                # Raced the switch to controller streaming: start over at the next sample.
                self.controller.reset()
                self.t0_ms = None
                return
            self.latency.append(time.monotonic() - s.received)
            self.reference.step(u_m)
        except Exception as exc:  # noqa: BLE001 - reported, the flight stops cleanly
            self.errors.append(repr(exc))
            self.done.set()
            return
        self.rows.append((t, s.angles, s.euler_rates, x_m, u_m, np.asarray(out.u, float)))
        for k, v in out.diagnostics.items():
            self.diag.setdefault(k, []).append(v)

    def result(self, **extra) -> FlightResult:
        cols = list(zip(*self.rows)) if self.rows else [[]] * 6
        arr = [np.array(c, float).reshape(len(self.rows), -1) if self.rows else np.zeros((0, w))
               for c, w in zip(cols, (1, 3, 3, 6, 3, 3))]
        arr[0] = arr[0].reshape(-1)
        diag = {k: np.asarray(v, float) for k, v in self.diag.items()}
        return FlightResult(*arr, diagnostics=diag, latency=np.array(self.latency), **extra)


class RateLoopPlant:
    """'Autopilot rate loop + rigid body': the plant a controller sees in body_rate mode. Input: a
    body-rate setpoint (rad/s), held over `control_dt`; the vehicle's own PX4-structure rate PID
    (the same RateController the SITL vehicle runs) turns it into torque at the plant step."""

    def __init__(self, plant, rate_gains=None):
        from .ratecontrol import RateController, RateGains
        self.plant = plant
        self.rate_ctl = RateController(plant.vehicle.inertia, plant.vehicle.torque_limit, plant.dt,
                                       RateGains.from_dict(rate_gains))

    def measure(self):
        return self.plant.measure()

    def step(self, rate_sp, n_sub=1):
        for _ in range(n_sub):
            self.plant.step(self.rate_ctl.step(rate_sp, self.plant.body_rates))


def run_offline(scenario, controller, mode='torque', control_rate=1000.0, duration=None, rate_gains=None):
    """The offline runner (simulation.runner.run: same step order, same host wrapper) at the control
    rate, the command held over the plant steps in between; mode 'body_rate' puts RateLoopPlant
    between controller and plant."""
    if duration is not None:
        scenario = scenario.with_duration(float(duration))
    drive = None
    if mode == 'body_rate':
        _no_torque_wrapper(scenario)
        drive = lambda plant: RateLoopPlant(plant, rate_gains).step  # noqa: E731
    return run(scenario, controller, name=f'offline_{mode}', control_rate=control_rate, drive=drive)


def _no_torque_wrapper(scenario):
    if scenario.dead_zone_inverse:
        raise ValueError(f'{scenario.name}: the dead-zone inverse acts on torque commands; '
                         'body_rate mode sends rates (fly it in torque mode)')


def _wait_vehicle_time(bridge, seconds, timeout):
    """Wait until the vehicle's clock (ATTITUDE time_boot_ms) advanced by `seconds`."""
    t_end = time.monotonic() + timeout
    while bridge.latest is None and time.monotonic() < t_end:
        time.sleep(0.01)
    if bridge.latest is None:
        raise CommandFailed('no ATTITUDE received from the vehicle')
    start = bridge.latest.time_boot_ms
    while bridge.latest.time_boot_ms - start < seconds * 1000 and time.monotonic() < t_end:
        time.sleep(0.005)
    return bridge.latest.time_boot_ms - start >= seconds * 1000


def prepare(bridge, prestream=1.2, timeout=20.0, log=print):
    """Heartbeat, stream requests, neutral pre-stream, OFFBOARD, arm. Raises CommandFailed."""
    if not bridge.wait_heartbeat(timeout):
        raise CommandFailed(f'no autopilot heartbeat within {timeout:g} s')
    results = bridge.request_streams()
    bad = {k: v for k, v in results.items() if v != bridge.d.MAV_RESULT_ACCEPTED}
    if bad:
        raise CommandFailed(f'stream rate requests not accepted: {bad}')
    log(f'streams accepted: {sorted(results)}')
    bridge.start_streaming('neutral')
    if not _wait_vehicle_time(bridge, prestream, timeout):
        raise CommandFailed('vehicle clock did not advance during the pre-stream')
    bridge.set_offboard(True)
    bridge.arm(True)
    if not bridge.wait_mode(lambda b: b.armed and b.offboard, 3.0):
        raise CommandFailed(f'vehicle did not report armed + offboard (mode {bridge.mode}, armed {bridge.armed})')
    log(f'vehicle armed, mode {bridge.mode}')


def finish(bridge, log=print):
    """Stop the controller stream, leave OFFBOARD (hold), disarm; best effort."""
    try:
        bridge.start_streaming('neutral')
        bridge.set_offboard(False)
        bridge.arm(False)
        log(f'vehicle disarmed, mode {bridge.mode}')
    except CommandFailed as exc:
        log(f'shutdown command failed: {exc}')
    bridge.stop_streaming()


class _VehicleProcess:
    """`fo-control sitl` as a child process (the vehicle's loop then has a Python interpreter, and
    a GIL, of its own, as PX4 SITL is a separate program)."""

    def __init__(self, scenario, remote_port, lockstep, flavour):
        import subprocess
        import sys
        cmd = [sys.executable, '-m', 'fo_control_ros.cli', 'sitl', '--port', '0', '--remote',
               f'127.0.0.1:{remote_port}', '--scenario', scenario.path or scenario.name, '--status', '0',
               '--flavour', flavour] + (['--lockstep'] if lockstep else [])
        self.proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL)
        self.events = []
        self.counters = {}

    def stop(self):
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except Exception:  # noqa: BLE001 - last resort
            self.proc.kill()


def fly_loopback(scenario, controller, mode='torque', control_rate=1000.0, lockstep=True,
                 duration=None, vehicle_config=None, bridge_overrides=None, log=print,
                 vehicle_process=False) -> FlightResult:
    """Fly `scenario` with `controller` through a SITL vehicle over UDP loopback: the vehicle on a
    thread of this process, or (vehicle_process=True) as a `fo-control sitl` child process. The
    controller must have been built with dt = 1/control_rate."""
    duration = float(scenario.duration if duration is None else duration)
    plant = scenario.build_plant()
    reference = scenario.build_reference(1.0 / control_rate)
    if mode == 'body_rate':
        _no_torque_wrapper(scenario)
    controller = scenario.host_controller(controller, plant)   # as every host: runner, node
    bridge_host = '127.0.0.1'
    from .netutil import free_udp_port
    bport = free_udp_port()
    vcfg = vehicle_config or VehicleConfig()
    vcfg.remotes = list(vcfg.remotes) + [(bridge_host, bport)]
    vcfg.lockstep = lockstep
    if vehicle_process:
        vehicle = _VehicleProcess(scenario, bport, lockstep, vcfg.flavour)
    else:
        vehicle = SitlVehicle(plant, vcfg)
    opts = dict(connection=f'udpin:{bridge_host}:{bport}', output_mode=mode,
                torque_limit=tuple(plant.vehicle.torque_limit),
                stream_rates={'ATTITUDE': control_rate, 'ATTITUDE_QUATERNION': 50.0,
                              'HIGHRES_IMU': 50.0, 'SYS_STATUS': 5.0},
                setpoint_rate=control_rate, flavour=vcfg.flavour,
                output_timeout=max(0.1, 5.0 / control_rate))
    opts.update(bridge_overrides or {})
    bridge = BridgeCore(BridgeConfig(**opts))
    host = ControllerHost(bridge, controller, reference, scenario.setpoint, duration, 1.0 / control_rate)
    bridge.on_attitude = host.on_attitude
    bridge.start()
    if not vehicle_process:
        vehicle.start()
    try:
        prepare(bridge, log=log)
        controller.reset()
        reference.reset()
        bridge.start_streaming('controller')
        host.active = True
        # Real time needs `duration`; lockstep is faster. Generous margin for a loaded machine.
        if not host.done.wait(duration * 20 + 30):
            log('flight did not complete in time')
        host.active = False
        finish(bridge, log=log)
    finally:
        bridge.close()
        vehicle.stop()
    if host.errors:
        raise RuntimeError(f'controller host failed: {host.errors[0]}')
    counters = vehicle.counters if vehicle_process else vehicle.counters.snapshot()
    return host.result(bridge_state=bridge.state(), vehicle_counters=counters,
                       events=list(vehicle.events), name=f'loopback_{mode}')


__all__ = ['FlightResult', 'ControllerHost', 'RateLoopPlant', 'run_offline', 'prepare', 'finish', 'fly_loopback']
