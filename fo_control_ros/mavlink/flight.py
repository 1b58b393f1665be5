"""Loopback flight without ROS: SITL vehicle + bridge core + controller + reference model over UDP.

The controller is hosted on the bridge's ATTITUDE callback, in the order of the offline runner
(simulation/runner.py): at each ATTITUDE sample k (t_k from the vehicle's time_boot_ms, counted
from the first sample after arming):
    y = angles, y_rate = W(y) omega; u_m = scenario.setpoint(t_k); x_m = reference.x_m;
    out = controller.step(t_k, y, y_rate, x_m, u_m); send out.u; reference.step(u_m); record.
In lockstep the vehicle advances one telemetry period only after the answer to its last sample
arrived, so with ATTITUDE at the plant rate the loop is step-for-step the offline one (up to
MAVLink's float32 fields); in real time the same code runs against the wall clock.

Sequence: connect (heartbeat), request streams (ATTITUDE required, the others optional), pre-stream
neutral setpoints for `prestream` s of vehicle time, OFFBOARD, arm, fly `duration` s (controller
and reference reset at the switch, the first sample being t = 0), then leave through a mode that
holds, land, and disarm once the vehicle reports itself on the ground.

Whenever the vehicle is disarmed, on the ground or out of the attitude mode (BridgeCore.engaged),
the controller is not stepped (its adaptation is frozen) and the bridge sends neutral setpoints.
"""
import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from fo_control_ros.result import RunResult
from fo_control_ros.simulation.runner import run

from . import link
from .bridge import BridgeConfig, BridgeCore, CommandFailed
from .vehicle import SitlVehicle, VehicleConfig


@dataclass
class FlightResult(RunResult):
    """A loopback flight: the offline runner's RunResult plus what the link measured."""
    name: str = 'loopback'
    # s, ATTITUDE -> setpoint sent
    latency: np.ndarray = field(default_factory=lambda: np.zeros(0))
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

    def __init__(self, bridge, controller, reference, setpoint, duration, dt, yaw_relative=False,
                 tilt_limit=None, error_limit=None):
        self.bridge, self.controller, self.reference = bridge, controller, reference
        self.setpoint, self.duration, self.dt = setpoint, float(duration), float(dt)
        # the closed-loop core's step order (control/loop.py): this host's plant is the vehicle
        from fo_control_ros.control.loop import ClosedLoop, setpoint_floats
        self.loop = ClosedLoop(controller, reference, setpoint_floats(setpoint))
        # yaw_relative: the yaw reference is relative to the heading at the switch (a real vehicle
        # points anywhere); recorded angles are then relative too (yaw0 says to what).
        self.yaw_relative = bool(yaw_relative)
        # tilt_limit (rad): |roll| or |pitch| beyond it ends the attitude phase at once (neutral
        # setpoints; the caller's finish() hands the vehicle to a mode that holds).
        self.tilt_limit = tilt_limit
        # error_limit (rad): |reference - angle| beyond it on any axis ends the phase the same way
        self.error_limit = error_limit
        self.yaw0 = 0.0
        self.held = 0                 # samples answered with neutral (not engaged)
        self.disengaged = ''          # why the flight ended early, if it did
        self.extra = []               # (relative_alt,) per recorded sample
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
        b = self.bridge
        if not b.engaged:
            # Frozen: no controller step; the bridge answers with a neutral setpoint.
            self.held += 1
            b.send_output((0.0, 0.0, 0.0), s.time_boot_ms)
            if self.rows:
                self.disengaged = (f'vehicle left the attitude loop at t={self.rows[-1][0]:.2f} '
                                   f's: mode {b.mode}, {"armed" if b.armed else "disarmed"}, '
                                   f'landed state {b.landed_state_name}')
                self.done.set()
            return
        if self.t0_ms is None:
            # The switch: controller and reference start from zero state at t = 0.
            self.controller.reset()
            self.reference.reset()
            self.t0_ms = s.time_boot_ms
            self.yaw0 = float(s.angles[2]) if self.yaw_relative else 0.0
        t = (s.time_boot_ms - self.t0_ms) / 1000.0
        if self.tilt_limit is not None \
                and max(abs(s.angles[0]), abs(s.angles[1])) > self.tilt_limit:
            b.start_streaming('neutral')
            self.disengaged = (f'tilt {max(abs(s.angles[0]), abs(s.angles[1])):.2f} rad beyond '
                               f'{self.tilt_limit:g} rad at t={t:.2f} s: controller stopped, '
                               'neutral setpoints')
            self.done.set()
            return
        angles = s.angles
        if self.yaw0:
            angles = s.angles.copy()
            angles[2] = math.remainder(angles[2] - self.yaw0, 2 * math.pi)
        if t > self.duration + 1e-9:
            self.done.set()
            return
        try:
            loop = self.loop
            u_m, x_m = loop.inputs(t)
            u, keys, vals = loop.control(t, np.asarray(angles, float).tolist(),
                                         np.asarray(s.euler_rates, float).tolist(), x_m, u_m)
            sent = self.bridge.send_output(u, s.time_boot_ms)
            if not sent and not self.rows:
                # Raced the switch to controller streaming: start over at the next sample.
                self.controller.reset()
                self.t0_ms = None
                return
            self.latency.append(time.monotonic() - s.received)
            loop.advance_reference(u_m)
        except Exception as exc:  # noqa: BLE001 - reported, the flight stops cleanly
            self.errors.append(repr(exc))
            self.done.set()
            return
        self.rows.append((t, angles, s.euler_rates, x_m, u_m, u))
        if self.error_limit is not None:
            e = max(abs(float(x_m[i]) - float(angles[i])) for i in range(3))
            if e > self.error_limit:
                b.start_streaming('neutral')
                self.disengaged = (f'attitude error {e:.2f} rad beyond {self.error_limit:g} rad '
                                   f'at t={t:.2f} s: controller stopped, neutral setpoints')
                self.done.set()
        self.extra.append(b.relative_alt if b.relative_alt is not None else math.nan)
        for k, v in zip(keys, vals):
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


def run_offline(scenario, controller, mode='torque', control_rate=1000.0, duration=None,
                rate_gains=None):
    """The offline runner (simulation.runner.run: same step order, same host wrapper) at the
    control rate, the command held over the plant steps in between; mode 'body_rate' puts
    RateLoopPlant between controller and plant."""
    if duration is not None:
        scenario = scenario.with_duration(float(duration))
    drive = None
    if mode == 'body_rate':
        _no_torque_wrapper(scenario)
        drive = lambda plant: RateLoopPlant(plant, rate_gains).step  # noqa: E731
    return run(scenario, controller, name=f'offline_{mode}', control_rate=control_rate,
               drive=drive)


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


def request_streams(bridge, log=print):
    """Ask for the configured streams; only the required ones (ATTITUDE) must be accepted."""
    results = bridge.request_streams()
    missing = bridge.missing_required(results)
    if missing:
        raise CommandFailed('required streams not accepted: '
                            + ', '.join(
                                f'{k} {bridge.result_name(v)}' for k, v in missing.items()))
    refused = {
        k: bridge.result_name(v) for k, v in results.items() if v != bridge.d.MAV_RESULT_ACCEPTED}
    log(f'streams accepted: {sorted(k for k in results if k not in refused)}'
        + (f'; optional streams refused: {refused} (acceleration from {bridge.accel_source})'
           if refused else ''))
    return results


def prepare(bridge, prestream=1.2, timeout=20.0, log=print):
    """Heartbeat, stream requests, neutral pre-stream, OFFBOARD, arm. Raises CommandFailed."""
    if not bridge.wait_heartbeat(timeout):
        raise CommandFailed(f'no autopilot heartbeat within {timeout:g} s')
    request_streams(bridge, log)
    bridge.start_streaming('neutral')
    if not _wait_vehicle_time(bridge, prestream, timeout):
        raise CommandFailed('vehicle clock did not advance during the pre-stream')
    bridge.set_offboard(True)
    bridge.arm(True)
    if not bridge.wait_mode(lambda b: b.armed and b.offboard, 3.0):
        raise CommandFailed(f'vehicle did not report armed + offboard (mode {bridge.mode}, armed '
                            f'{bridge.armed})')
    log(f'vehicle armed, mode {bridge.mode}')


def set_mode_confirmed(bridge, custom_mode, timeout=5.0):
    """DO_SET_MODE, then wait until the HEARTBEAT shows the mode. Raises CommandFailed."""
    if bridge.custom_mode == custom_mode and bridge.link_up:
        return          # there already (e.g. a guard switched to the hold before ~/land)
    flag = bridge.d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if bridge.cfg.flavour == 'ardupilot':
        params = (flag, custom_mode)
    else:
        params = (flag, link.px4_main_mode(custom_mode), (int(custom_mode) >> 24) & 0xFF)
    # TEMPORARILY_REJECTED asked again (PX4 refuses OFFBOARD until its setpoint check passed)
    bridge._expect(f'mode {link.mode_name(bridge.cfg.flavour, custom_mode)}',
                   bridge._command_retrying(bridge.d.MAV_CMD_DO_SET_MODE, params))
    if not bridge.wait_mode(lambda b: b.custom_mode == custom_mode, timeout):
        raise CommandFailed(f'mode {link.mode_name(bridge.cfg.flavour, custom_mode)} not '
                            f'confirmed by the heartbeat within {timeout:g} s (shows '
                            f'{bridge.mode})')


def hold_mode(flavour) -> int:
    """A mode that holds position without pilot input: ArduCopter GUIDED (LOITER would follow a
    zero RC throttle down), PX4 AUTO.LOITER."""
    return link.APM_GUIDED if flavour == 'ardupilot' \
        else link.px4_custom_mode(link.PX4_MAIN_AUTO, link.PX4_SUB_AUTO_LOITER)


def land_mode(flavour) -> int:
    return link.APM_LAND if flavour == 'ardupilot' \
        else link.px4_custom_mode(link.PX4_MAIN_AUTO, link.PX4_SUB_AUTO_LAND)


def wait_until(cond, timeout, what):
    """Poll `cond` until true; CommandFailed naming `what` after `timeout` s."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if cond():
            return
        time.sleep(0.05)
    raise CommandFailed(f'{what}: not reached within {timeout:g} s')


def retry_refused(bridge, action, what, timeout, log=print):
    """Call `action` until the autopilot accepts it, retrying while it refuses (its checks, e.g.
    the EKF, may still be settling after SYS_STATUS first says armable); the refusal reasons come
    from its STATUSTEXTs. Raises CommandFailed after `timeout` s."""
    t_end = time.monotonic() + timeout
    told = None
    while True:
        since = time.monotonic()
        try:
            return action()
        except CommandFailed as exc:
            time.sleep(0.3)
            why = '; '.join(sorted({t for ts, _, t in bridge.statustexts if ts >= since - 0.5}))
            if time.monotonic() > t_end:
                raise CommandFailed(f'{exc} ({why or "no reason sent"})') from None
            if why != told:      # once per reason, not once per try
                log(f'{what} refused, retrying: {why or exc}')
                told = why
            time.sleep(2.0)


def arm_when_ready(bridge, timeout, log=print):
    """Arm, retrying while the autopilot refuses (see retry_refused)."""
    return retry_refused(bridge, lambda: bridge.arm(True), 'arming', timeout, log)


def takeoff(bridge, altitude=5.0, arm_timeout=180.0, climb_timeout=60.0, log=print) -> dict:
    """Arm and take off under the autopilot's own altitude control, then wait until 90 % of the
    altitude is reached: ArduCopter GUIDED + NAV_TAKEOFF to `altitude` (m above home), PX4
    NAV_TAKEOFF (AUTO.TAKEOFF) to home's AMSL + `altitude` (its MIS_TAKEOFF_ALT when no global
    position is reported). The vehicle is left hovering in that mode.
    Returns {'altitude': target m, 'reached': m or None, 'arm_s': s, 'climb_s': s}.
    Raises CommandFailed."""
    d = bridge.d
    t0 = time.monotonic()
    h0 = bridge.vertical.h      # local altitude on the ground (m up), None without the stream
    if bridge.cfg.flavour == 'ardupilot':
        # GUIDED needs a position estimate: refused until the EKF has one
        retry_refused(bridge, lambda: set_mode_confirmed(bridge, link.APM_GUIDED), 'mode GUIDED',
                      arm_timeout, log)
        arm_when_ready(bridge, max(1.0, arm_timeout - (time.monotonic() - t0)), log)
        bridge._expect('take-off',
                       bridge.command(d.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, float(altitude))))
    else:
        # PX4: param7 is the altitude AMSL (home's AMSL + altitude); without a global position
        # PX4 climbs to its MIS_TAKEOFF_ALT
        amsl = math.nan
        if altitude is not None and bridge.home_amsl is not None:
            amsl = bridge.home_amsl + float(altitude)
        else:
            mis = bridge.read_param('MIS_TAKEOFF_ALT')
            altitude = float(mis) if mis is not None else float(altitude or 2.5)
        arm_when_ready(bridge, arm_timeout, log)
        bridge._expect('take-off', bridge.command(d.MAV_CMD_NAV_TAKEOFF,
                                                  (math.nan, 0, 0, math.nan, math.nan,
                                                   math.nan, amsl)))
    t_climb = time.monotonic()
    v = bridge.vertical
    if v.h is not None and h0 is not None:
        # the local position (LOCAL_POSITION_NED) is smoother than GLOBAL_POSITION_INT's
        # relative altitude (PX4 SIH: +-1 m steps); PX4 ends its take-off in AUTO.LOITER, which
        # also counts (its AMSL target and the local estimate can disagree by a metre or more)
        seen = [False]
        px4_takeoff = link.px4_custom_mode(link.PX4_MAIN_AUTO, link.PX4_SUB_AUTO_TAKEOFF)
        px4_loiter = link.px4_custom_mode(link.PX4_MAIN_AUTO, link.PX4_SUB_AUTO_LOITER)

        def climbed_enough():
            if bridge.cfg.flavour == 'px4':
                if bridge.custom_mode == px4_takeoff:
                    seen[0] = True
                elif seen[0] and bridge.custom_mode == px4_loiter and v.h - h0 >= 0.5 * altitude:
                    return True
            return v.h - h0 >= 0.9 * altitude
        wait_until(climbed_enough, climb_timeout, f'take-off to {altitude:g} m')
    else:
        if bridge.relative_alt is None:
            time.sleep(1.0)
        if bridge.relative_alt is not None:
            wait_until(lambda: bridge.relative_alt >= 0.9 * altitude, climb_timeout,
                       f'take-off to {altitude:g} m')
        else:
            log('no altitude reported (no GLOBAL_POSITION_INT): take-off not measured')
    climbed = v.h - h0 if v.h is not None and h0 is not None else bridge.relative_alt
    out = {'altitude': float(altitude), 'reached': climbed,
           'arm_s': t_climb - t0, 'climb_s': time.monotonic() - t_climb}
    log((f'airborne at {climbed:.2f} m' if climbed is not None
         else 'take-off commanded, altitude unknown')
        + f' after {out["climb_s"]:.1f} s, mode {bridge.mode}, landed state '
        f'{bridge.landed_state_name}')
    return out


def finish(bridge, log=print, hold_time=1.0, land_timeout=90.0):
    """Leave the attitude mode through a mode that holds, land, and disarm once on the ground
    (never in the air). Best effort: failures are logged; returns True if it ended disarmed."""
    fl = bridge.cfg.flavour
    try:
        bridge.start_streaming('neutral')
        if bridge.armed:
            set_mode_confirmed(bridge, hold_mode(fl))
            log(f'holding in {bridge.mode}')
            time.sleep(hold_time)
            set_mode_confirmed(bridge, land_mode(fl))
            log(f'landing in {bridge.mode}')
        bridge.stop_streaming()
        t_end = time.monotonic() + land_timeout
        while bridge.armed and time.monotonic() < t_end:
            on_ground = bridge.on_ground or (bridge.landed_state is None
                                             and bridge.relative_alt is not None
                                             and bridge.relative_alt < 0.2)
            if on_ground:
                bridge.arm(False)
                break
            time.sleep(0.05)
        bridge.wait_mode(lambda b: not b.armed, 3.0)
        if bridge.armed:
            log(f'vehicle still armed in {bridge.mode}: not confirmed on the ground, '
                'no disarm sent')
            return False
        if fl == 'px4' and bridge.wait_mode(lambda b: b.offboard, 1.5):
            # PX4 goes back to OFFBOARD once disarmed after a landing that left it, and refuses
            # to arm there: leave it in a mode the next flight can arm from
            set_mode_confirmed(bridge, hold_mode(fl))
        log(f'vehicle on the ground and disarmed, mode {bridge.mode}')
        return True
    except CommandFailed as exc:
        log(f'shutdown command failed: {exc}')
        return False
    finally:
        bridge.stop_streaming()


class _VehicleProcess:
    """`fo-control sitl` as a child process (the vehicle's loop then has a Python interpreter, and
    a GIL, of its own, as PX4 SITL is a separate program)."""

    def __init__(self, scenario, remote_port, lockstep, flavour):
        import subprocess
        import sys
        cmd = [sys.executable, '-m', 'fo_control_ros.cli', 'sitl', '--port', '0', '--remote',
               f'127.0.0.1:{remote_port}', '--scenario', scenario.path or scenario.name,
               '--status', '0',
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
                              'HIGHRES_IMU': 50.0, 'SYS_STATUS': 5.0, 'EXTENDED_SYS_STATE': 5.0},
                setpoint_rate=control_rate, flavour=vcfg.flavour,
                output_timeout=max(0.1, 5.0 / control_rate))
    opts.update(bridge_overrides or {})
    bridge = BridgeCore(BridgeConfig(**opts))
    host = ControllerHost(bridge, controller, reference, scenario.setpoint, duration,
                          1.0 / control_rate)
    bridge.on_attitude = host.on_attitude
    bridge.start()
    if not vehicle_process:
        vehicle.start()
    try:
        prepare(bridge, log=log)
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


__all__ = ['FlightResult', 'ControllerHost', 'RateLoopPlant', 'run_offline', 'prepare', 'finish',
           'fly_loopback', 'takeoff', 'arm_when_ready', 'wait_until',
           'request_streams', 'set_mode_confirmed', 'hold_mode', 'land_mode']
