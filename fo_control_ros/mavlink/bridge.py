"""Bridge core (ROS-free): an onboard companion's side of a MAVLink link to a PX4 or ArduPilot.

A reader thread owns the receive side: it parses every datagram through `link.Intake` (malformed,
foreign, unsigned and non-finite frames are dropped and counted), tracks the autopilot's
HEARTBEAT (link up/down), decodes ATTITUDE / ATTITUDE_QUATERNION / HIGHRES_IMU into samples handed
to callbacks, sends our HEARTBEAT at 1 Hz, answers each ATTITUDE with a neutral setpoint while
pre-streaming, and watches the controller output for staleness. Commands (`command()`, `arm()`,
`set_offboard()`, `request_streams()`) are called from other threads: they send COMMAND_LONG and
wait for the matching COMMAND_ACK, resending with an incremented confirmation field.

Output modes: 'torque' -> SET_ACTUATOR_CONTROL_TARGET group 0, torque normalised by the vehicle's
torque limit; 'body_rate' -> SET_ATTITUDE_TARGET with type_mask 0x80 (attitude ignored), body
rates in rad/s and a normalised thrust. Every setpoint carries the time stamp of the newest
ATTITUDE sample, which a lockstep simulator uses to release its next step.
"""
import math
import os
import select
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from . import link
from .link import Counters, Intake
from .params import REAL32, decode_value, encode_value
from .vertical import HOLD_MODES, VerticalHold

OUTPUT_MODES = ('torque', 'body_rate')
STREAMS = ('ATTITUDE', 'ATTITUDE_QUATERNION', 'HIGHRES_IMU', 'SYS_STATUS', 'EXTENDED_SYS_STATE',
           'GLOBAL_POSITION_INT', 'SCALED_IMU', 'RAW_IMU', 'LOCAL_POSITION_NED')
# Messages whose numbers the bridge acts on: NaN in them is rejected and counted. In any other
# message NaN passes uncounted as bad (PX4 sends NaN on purpose, e.g. VFR_HUD.airspeed without an
# airspeed sensor, POSITION_TARGET_LOCAL_NED fields it does not control).
CONSUMED = ('HEARTBEAT', 'COMMAND_ACK', 'ATTITUDE', 'ATTITUDE_QUATERNION', 'HIGHRES_IMU',
            'SCALED_IMU', 'RAW_IMU', 'SYS_STATUS', 'EXTENDED_SYS_STATE', 'GLOBAL_POSITION_INT',
            'LOCAL_POSITION_NED', 'STATUSTEXT')
REQUIRED_STREAMS = ('ATTITUDE',)      # the control loop needs it; every other stream is optional
# Acceleration sources in order of preference: a denied HIGHRES_IMU (ArduPilot has none) falls
# back to SCALED_IMU, then RAW_IMU (ArduPilot sends both in mG), then gravity from ATTITUDE.
IMU_FALLBACK = ('HIGHRES_IMU', 'SCALED_IMU', 'RAW_IMU')
G = 9.80665

BRIDGE_COUNTERS = link.INTAKE_COUNTERS + (
    'heartbeats_rx', 'heartbeats_tx', 'attitude_rx', 'imu_rx', 'setpoints_tx', 'neutral_tx',
    'commands_tx', 'command_resends', 'command_timeouts', 'commands_failed', 'output_nonfinite',
    'output_dropped', 'output_stale_events', 'link_down_events', 'stream_request_failures',
    'handler_errors', 'stale_neutral_tx', 'output_held', 'output_resent',
    'command_rejected_retries', 'nan_unused', 'acks_superseded', 'attitude_conflated')


@dataclass
class BridgeConfig:
    connection: str = 'udpin:127.0.0.1:14540'
    target_system: int = 1
    target_component: int = 1
    source_system: int = 1
    source_component: int = 191            # MAV_COMP_ID_ONBOARD_COMPUTER
    flavour: str = 'px4'
    output_mode: str = 'torque'
    setpoint_rate: float = 250.0           # Hz; neutral pre-stream fallback rate
    stream_rates: dict = field(default_factory=lambda: {
        'ATTITUDE': 250.0, 'ATTITUDE_QUATERNION': 50.0, 'HIGHRES_IMU': 50.0, 'SYS_STATUS': 5.0})
    torque_limit: tuple = (1.0, 1.0, 1.0)  # N m per axis: normalisation of torque-mode controls
    max_body_rate: tuple = (3.8, 3.8, 3.5) # rad/s clip of body_rate setpoints
    thrust: float = 0.5                    # normalised thrust sent with every setpoint (hover)
    heartbeat_timeout: float = 3.0
    output_timeout: float = 0.1            # s without controller output -> stop streaming
    command_timeout: float = 0.5           # s per try
    command_retries: int = 3               # resends after the first try
    # s to keep asking again when the autopilot answers arm / mode TEMPORARILY_REJECTED (the
    # result means "retry later": PX4 refuses OFFBOARD until setpoints have streamed long enough)
    rejected_retry_time: float = 5.0
    ardupilot_offboard_mode: int = link.APM_GUIDED_NOGPS
    # answer every ATTITUDE: re-send the newest output when none came since the last sample
    # (wall-clock hosts, uneven outputs)
    keep_rate: bool = False
    # >0: SCHED_FIFO priority of the reader thread (Linux, needs root or CAP_SYS_NICE), as
    # companion-computer stacks run their links
    rt_priority: int = 0
    signing_key: bytes | None = field(default=None, repr=False)   # never printed
    # s to wait after an ACK for a second one for the same command (PX4 main answers DO_SET_MODE
    # ACCEPTED, then with its real result): the last one within the window counts
    ack_window: float = 0.15
    # thrust of body-rate setpoints while streaming: 'off' (the constant `thrust`), 'thrust'
    # (altitude hold, collective thrust around `thrust` as hover) or 'climb_rate' (ArduCopter's
    # default reading); see vertical.py. Needs LOCAL_POSITION_NED, else the constant.
    altitude_hold: str = 'off'
    # of several ATTITUDE samples waiting in the socket, act on the newest only (wall-clock hosts
    # that step on the newest measurement, e.g. the ROS node). Off: every sample is handed on, as
    # hosts that step a fixed dt per sample need (fly --connect, lockstep).
    conflate_attitude: bool = False

    def __post_init__(self):
        link.dialect(self.flavour)
        if self.output_mode not in OUTPUT_MODES:
            raise ValueError(
                f'output_mode must be one of {OUTPUT_MODES}, got {self.output_mode!r}')
        for k in ('target_system', 'source_system'):
            v = getattr(self, k)
            if not (isinstance(v, int) and 1 <= v <= 255):
                raise ValueError(f'{k}: expected an integer in [1, 255], got {v!r}')
        for k in ('target_component', 'source_component'):
            v = getattr(self, k)
            if not (isinstance(v, int) and 0 <= v <= 255):
                raise ValueError(f'{k}: expected an integer in [0, 255], got {v!r}')
        for k, lo, hi in (('setpoint_rate', 1.0, 2000.0), ('heartbeat_timeout', 0.1, 60.0),
                          ('output_timeout', 0.001, 60.0), ('command_timeout', 0.01, 10.0),
                          ('thrust', 0.0, 1.0), ('rejected_retry_time', 0.0, 60.0),
                          ('ack_window', 0.0, 5.0)):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
                raise ValueError(f'{k}: expected a number in [{lo}, {hi}], got {v!r}')
        if self.altitude_hold not in HOLD_MODES:
            raise ValueError(f'altitude_hold: expected one of {HOLD_MODES}, got '
                             f'{self.altitude_hold!r}')
        if not (isinstance(self.rt_priority, int) and 0 <= self.rt_priority <= 99):
            raise ValueError('rt_priority: expected an integer in [0, 99] (0: normal '
                             f'scheduling), got {self.rt_priority!r}')
        if not (isinstance(self.command_retries, int) and 0 <= self.command_retries <= 20):
            raise ValueError('command_retries: expected an integer in [0, 20], got '
                             f'{self.command_retries!r}')
        for name, hz in self.stream_rates.items():
            if name not in STREAMS:
                raise ValueError(f'stream_rates: unknown stream {name!r} (accepted: {STREAMS})')
            if not (isinstance(hz, (int, float)) and math.isfinite(hz) and 0 <= hz <= 2000):
                raise ValueError(
                    f'stream_rates.{name}: expected Hz in [0, 2000] (0 disables), got {hz!r}')
        for k in ('torque_limit', 'max_body_rate'):
            v = np.asarray(getattr(self, k), float)
            if v.shape != (3,) or not np.all(np.isfinite(v)) or np.any(v <= 0):
                raise ValueError(f'{k}: expected 3 positive finite numbers, got '
                                 f'{getattr(self, k)!r}')


@dataclass
class AttitudeSample:
    time_boot_ms: int
    received: float          # monotonic s when its datagram was read from the socket
    angles: np.ndarray       # (3,) rad
    body_rates: np.ndarray   # (3,) rad/s
    euler_rates: np.ndarray  # (3,) a_dot = W(a) omega
    quaternion: np.ndarray   # (4,) w, x, y, z
    accel: np.ndarray        # (3,) m/s^2 from the newest HIGHRES_IMU (zeros before the first)
    received_cpu: float = 0.0  # reader thread's CPU clock (time.thread_time) at the socket read


class CommandFailed(RuntimeError):
    pass


class BridgeCore:
    def __init__(self, config: BridgeConfig, on_attitude=None, on_state=None):
        from pymavlink import mavutil
        self.cfg = config
        self.d = link.dialect(config.flavour)
        self.counters = Counters(*BRIDGE_COUNTERS)
        self.on_attitude = on_attitude
        self.on_state = on_state
        self.conn = mavutil.mavlink_connection(config.connection,
                                               source_system=config.source_system,
                                               source_component=config.source_component,
                                               dialect='ardupilotmega'
                                               if config.flavour == 'ardupilot'
                                               else 'development')
        self._udp = isinstance(self.conn, mavutil.mavudp)
        if self._udp:
            self.conn.port.setsockopt(__import__('socket').SOL_SOCKET,
                                      __import__('socket').SO_RCVBUF, 8 << 20)
        self.mav = self.d.MAVLink(self, config.source_system, config.source_component)
        link.setup_signing(self.mav, config.signing_key)
        self.intake = Intake(self.mav, self.counters, accept_systems={config.target_system},
                             nan_checked=CONSUMED)
        self.signing = config.signing_key is not None
        self.key_id = link.key_fingerprint(config.signing_key) if self.signing else ''
        self.torque_limit = np.asarray(config.torque_limit, float)
        self.max_rate = np.asarray(config.max_body_rate, float)
        self._torque_limit_f = tuple(float(x) for x in self.torque_limit)
        self._max_rate_f = tuple(float(x) for x in self.max_rate)

        self._send_lock = threading.Lock()
        self._ack_cond = threading.Condition()
        # one command in flight at a time: two threads waiting for ACKs of the same command id
        # (a guard's hold while ~/land runs) would take each other's answer
        self._cmd_lock = threading.RLock()
        self._acks = {}                 # command id -> (result, monotonic time)
        self._target_addr = None
        self._stop = threading.Event()
        self._thread = None
        self._hb_event = threading.Event()
        self._last_tx_hb = -math.inf
        self.last_heartbeat = None      # monotonic time of the last autopilot HEARTBEAT
        self.link_up = False
        self.link_reason = 'waiting for autopilot heartbeat'
        self.armed = False
        self.custom_mode = 0
        self.system_status = 0
        self.autopilot = None
        self.streaming = False          # setpoints go out at all
        self.source = 'neutral'         # 'neutral' (pre-stream) or 'controller'
        self.output_state = 'idle'
        self.last_output = None         # monotonic time of the last controller output
        self._last_sp_tx = -math.inf
        self.latest = None              # newest AttitudeSample
        self._accel = np.zeros(3)
        # which message the acceleration comes from (see IMU_FALLBACK)
        self.accel_source = 'ATTITUDE'
        # MAV_LANDED_STATE from EXTENDED_SYS_STATE (None: not reported)
        self.landed_state = None
        self.relative_alt = None        # m above home from GLOBAL_POSITION_INT
        self.home_amsl = None           # m AMSL of home (GLOBAL_POSITION_INT alt - relative_alt)
        self.stale_reason = ''
        self.sensors = None             # (present, health) bits of the newest SYS_STATUS
        self.statustexts = []           # (monotonic t, severity, text), newest 50
        self._texts = link.TextAssembler()
        self._params = {}               # name -> (raw float, MAV_PARAM_TYPE)
        self.param_types = {}           # name -> MAV_PARAM_TYPE, as the autopilot answered
        self.vertical = VerticalHold(max(0.05, min(0.95, config.thrust)),
                                     'off' if config.altitude_hold == 'off'
                                     else config.altitude_hold)
        self._last_u = None             # newest controller output (for keep_rate)
        self._sent_since_att = False
        self._quat = None
        self._rx_time = time.monotonic()
        self._rx_cpu = time.thread_time()
        self.rt_active = False
        self.rt_error = ''

    # ---------------------------------------------------------------- pymavlink file interface
    def write(self, buf):
        if self._udp and self.conn.udp_server:
            if self._target_addr is None:
                return   # udpin: nobody to talk to before the autopilot spoke
            try:
                self.conn.port.sendto(buf, self._target_addr)
            except OSError:
                pass
        else:
            self.conn.write(buf)

    def _send(self, fn, *args):
        with self._send_lock:
            fn(*args)

    # ---------------------------------------------------------------- lifecycle
    def start(self):
        self._thread = threading.Thread(target=self._run, name='mavlink-bridge', daemon=True)
        self._thread.start()
        return self

    def close(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(3.0)
        try:
            self.conn.close()
        except OSError:
            pass

    def wait_heartbeat(self, timeout=10.0) -> bool:
        return self._hb_event.wait(timeout)

    # ---------------------------------------------------------------- state
    @property
    def mode(self) -> str:
        return link.mode_name(self.cfg.flavour, self.custom_mode)

    @property
    def offboard(self) -> bool:
        """In the attitude mode our setpoints fly: PX4 OFFBOARD, ArduCopter the configured
        `ardupilot_offboard_mode` (GUIDED_NOGPS) only. ArduCopter GUIDED also takes attitude
        targets, but there it is the take-off and holding mode: the controller is not engaged."""
        if self.cfg.flavour == 'ardupilot':
            return int(self.custom_mode) == int(self.cfg.ardupilot_offboard_mode)
        return link.is_offboard(self.cfg.flavour, self.custom_mode)

    @property
    def on_ground(self) -> bool:
        return self.landed_state == self.d.MAV_LANDED_STATE_ON_GROUND

    @property
    def landed_state_name(self) -> str:
        if self.landed_state is None:
            return 'unknown'
        e = self.d.enums['MAV_LANDED_STATE'].get(self.landed_state)
        return e.name.replace('MAV_LANDED_STATE_', '') if e is not None else str(self.landed_state)

    @property
    def armable(self):
        """Pre-arm checks passed (MAV_SYS_STATUS_PREARM_CHECK in SYS_STATUS's health word, as
        MAVSDK reads it), None before the first SYS_STATUS. PX4 sets the bit in the health word
        only (never in present/enabled); ArduPilot in all three, so an ArduPilot without it in
        the present word does not report it (None)."""
        if self.sensors is None:
            return None
        bit = self.d.MAV_SYS_STATUS_PREARM_CHECK
        if self.cfg.flavour == 'ardupilot' and not self.sensors[0] & bit:
            return None
        return bool(self.sensors[1] & bit)

    def _bytewise(self) -> bool:
        return self.cfg.flavour == 'px4'     # MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE

    def read_param(self, name, timeout=3.0):
        """PARAM_REQUEST_READ by name; the value decoded by the answer's param_type (float for
        REAL32, int for the integer types), or None without an answer."""
        raw = self._read_param_raw(name, timeout)
        return None if raw is None else decode_value(raw[0], raw[1], self._bytewise())

    def _read_param_raw(self, name, timeout):
        self._params.pop(name, None)
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            self._send(self.mav.param_request_read_send, self.cfg.target_system,
                       self.cfg.target_component,
                       name.encode(), -1)
            with self._ack_cond:
                self._ack_cond.wait_for(lambda: name in self._params,
                                        min(0.5, max(0.0, t_end - time.monotonic())))
                if name in self._params:
                    return self._params[name]
        return None

    def set_param(self, name, value, timeout=3.0, ptype=None):
        """PARAM_SET until the PARAM_VALUE answer shows the value; returns it (decoded). The type
        is the one the autopilot gave for the parameter (read first unless `ptype` is given), and
        integers travel encoded as the flavour does (PX4 byte-wise, ArduPilot cast). Raises
        CommandFailed if the autopilot does not know the parameter or does not confirm."""
        if ptype is None:
            ptype = self.param_types.get(name)
        if ptype is None:
            if self._read_param_raw(name, min(timeout, 3.0)) is None:
                raise CommandFailed(f'parameter {name}: no PARAM_VALUE answer (unknown to the '
                                    'autopilot?)')
            ptype = self.param_types[name]
        try:
            raw = encode_value(value, ptype, self._bytewise())
        except ValueError as exc:
            raise CommandFailed(f'parameter {name}: {exc}') from None
        want = decode_value(raw, ptype, self._bytewise())
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            self._params.pop(name, None)
            self._send(self.mav.param_set_send, self.cfg.target_system, self.cfg.target_component,
                       name.encode(), raw, int(ptype))
            with self._ack_cond:
                self._ack_cond.wait_for(lambda: name in self._params,
                                        min(0.5, max(0.0, t_end - time.monotonic())))
                got = self._params.get(name)
            if got is not None:
                val = decode_value(got[0], got[1], self._bytewise())
                if abs(val - want) <= 1e-6 * max(1.0, abs(want)):
                    return val
        raise CommandFailed(f'PARAM_SET {name}={value:g} not confirmed by the autopilot')

    @property
    def engaged(self) -> bool:
        """The controller's output reaches the vehicle only when it is armed, in the attitude
        (offboard) mode and not on the ground; otherwise outputs are neutral and hosts freeze
        their adaptation."""
        return self.armed and self.offboard and not self.on_ground

    def state(self) -> dict:
        """Vehicle and link state plus counters (the signing key never appears, only its id)."""
        age = math.inf if self.last_heartbeat is None else time.monotonic() - self.last_heartbeat
        s = {'link_up': self.link_up, 'link_reason': self.link_reason, 'armed': self.armed,
             'mode': self.mode, 'custom_mode': self.custom_mode, 'offboard': self.offboard,
             'system_status': self.system_status, 'heartbeat_age': age,
             'streaming': self.streaming,
             'source': self.source, 'output_state': self.output_state, 'engaged': self.engaged,
             'landed_state': self.landed_state_name, 'relative_alt': self.relative_alt,
             'local_alt': self.vertical.h,
             'accel_source': self.accel_source,
             'output_mode': self.cfg.output_mode, 'flavour': self.cfg.flavour,
             'signing': self.signing, 'signing_key_id': self.key_id,
             'target': f'{self.cfg.target_system}/{self.cfg.target_component}'}
        s.update(self.counters.snapshot())
        return s

    def _notify(self):
        if self.on_state is not None:
            self.on_state(self.state())

    # ---------------------------------------------------------------- reader thread
    def _run(self):
        if self.cfg.rt_priority > 0:
            try:   # pid 0 = this thread on Linux
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.cfg.rt_priority))
                self.rt_active = True
            except (AttributeError, PermissionError, OSError) as exc:
                self.rt_error = f'SCHED_FIFO {self.cfg.rt_priority} refused: {exc}'
        fd = self.conn.port.fileno() if self._udp else self.conn.fd
        while not self._stop.is_set():
            now = time.monotonic()
            if now - self._last_tx_hb >= 1.0:
                self._send_heartbeat(now)
            self._watchdogs(now)
            try:
                if fd is not None:
                    ready, _, _ = select.select([fd], [], [], 0.01)
                else:
                    ready = [True]
            except (OSError, ValueError):
                if self._stop.is_set():
                    return
                raise
            if not ready:
                continue
            # Drain what the socket holds, then act on it: every message in order; with
            # conflate_attitude, of several ATTITUDE samples only the newest reaches the loop. A
            # companion that fell behind (a starved CPU) would otherwise publish samples that are
            # already old, its delay growing with the backlog, and COMMAND_ACKs would wait behind
            # them.
            batch = []
            for _ in range(1024):
                try:
                    if self._udp:
                        data, addr = self.conn.port.recvfrom(65535)
                    else:
                        data, addr = self.conn.recv(), None
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    break
                if not data:
                    break
                # latency is measured from the socket read
                rx = (time.monotonic(), time.thread_time())
                batch.append((self.intake.feed(data, per_datagram=self._udp), addr, rx))
                if not self._udp:
                    break
            last_att = None
            if self.cfg.conflate_attitude:
                for msgs, _, _ in batch:
                    for m in msgs:
                        if m.get_type() == 'ATTITUDE':
                            last_att = m
            for msgs, addr, rx in batch:
                self._rx_time, self._rx_cpu = rx
                for m in msgs:
                    if self._udp and m.get_srcSystem() == self.cfg.target_system:
                        self._target_addr = addr
                    if last_att is not None and m is not last_att \
                            and m.get_type() == 'ATTITUDE':
                        self.counters.inc('attitude_conflated')
                        continue
                    try:
                        self._handle(m)
                    except Exception:  # noqa: BLE001 - e.g. a callback error: count, keep the link
                        self.counters.inc('handler_errors')

    def _send_heartbeat(self, now):
        self._last_tx_hb = now
        d = self.d
        self._send(self.mav.heartbeat_send, d.MAV_TYPE_ONBOARD_CONTROLLER,
                   d.MAV_AUTOPILOT_INVALID, 0, 0,
                   d.MAV_STATE_ACTIVE)
        self.counters.inc('heartbeats_tx')

    def _watchdogs(self, now):
        if self.link_up and now - self.last_heartbeat > self.cfg.heartbeat_timeout:
            self.link_up = False
            self.link_reason = f'autopilot heartbeat lost for {self.cfg.heartbeat_timeout:g} s'
            self.counters.inc('link_down_events')
            self.streaming = False      # stop commanding: the autopilot's failsafe takes over
            self.output_state = 'stopped: link down'
            self._notify()
        if self.streaming and self.source == 'controller' and self.last_output is not None and \
                now - self.last_output > self.cfg.output_timeout:
            if self.output_state != 'stale':
                # Neutral at once (zero torque / zero body rates = hold attitude), not the last
                # command until the autopilot's own setpoint timeout.
                self.output_state = 'stale'
                self.stale_reason = (f'no controller output for {self.cfg.output_timeout:g} s: '
                                     + ('zero body rates (hold) streamed'
                                        if self.cfg.output_mode == 'body_rate'
                                        else 'zero torque sent, then silence (autopilot failsafe '
                                             'levels)'))
                self.counters.inc('output_stale_events')
                if self.latest is not None and self.link_up:
                    self._send_setpoint((0.0, 0.0, 0.0), self.latest.time_boot_ms, neutral=True)
                    self.counters.inc('stale_neutral_tx')
                self._notify()
            elif self.cfg.output_mode == 'body_rate' and self.link_up \
                    and self.latest is not None \
                    and now - self._last_sp_tx > 1.0 / self.cfg.setpoint_rate:
                self._send_setpoint((0.0, 0.0, 0.0), self.latest.time_boot_ms, neutral=True)
                self.counters.inc('stale_neutral_tx')
        if self.streaming and self.source == 'neutral' and self.link_up and \
                now - self._last_sp_tx > 1.5 / self.cfg.setpoint_rate and self.latest is not None:
            self._send_setpoint((0.0, 0.0, 0.0), self.latest.time_boot_ms, neutral=True)

    def _handle(self, m):
        t = m.get_type()
        if t == 'HEARTBEAT':
            if m.get_srcComponent() != self.cfg.target_component:
                return          # e.g. a gimbal or camera of the same system
            self.counters.inc('heartbeats_rx')
            self.last_heartbeat = time.monotonic()
            self.armed = bool(m.base_mode & self.d.MAV_MODE_FLAG_SAFETY_ARMED)
            changed = self.custom_mode != m.custom_mode or not self.link_up
            self.custom_mode = m.custom_mode
            self.system_status = m.system_status
            self.autopilot = m.autopilot
            if not self.link_up:
                self.link_up = True
                self.link_reason = 'heartbeat received'
            self._hb_event.set()
            if changed:
                self._notify()
        elif t == 'COMMAND_ACK':
            with self._ack_cond:
                if m.command in self._acks and self._acks[m.command][0] != m.result:
                    self.counters.inc('acks_superseded')
                self._acks[m.command] = (m.result, time.monotonic())
                self._ack_cond.notify_all()
        elif t == 'ATTITUDE':
            self._on_attitude(m)
        elif t == 'ATTITUDE_QUATERNION':
            self._quat = np.array([m.q1, m.q2, m.q3, m.q4])
        elif t == 'HIGHRES_IMU':
            self.counters.inc('imu_rx')
            self.accel_source = t
            self._accel = np.array([m.xacc, m.yacc, m.zacc])
        elif t in ('SCALED_IMU', 'RAW_IMU'):
            if self.accel_source == 'HIGHRES_IMU' \
                    or (t == 'RAW_IMU' and self.accel_source == 'SCALED_IMU'):
                return
            self.counters.inc('imu_rx')
            self.accel_source = t
            self._accel = np.array([m.xacc, m.yacc, m.zacc], float) * (G / 1000.0)   # mG
        elif t == 'SYS_STATUS':
            self.sensors = (m.onboard_control_sensors_present, m.onboard_control_sensors_health)
        elif t == 'STATUSTEXT':
            raw = m.text if isinstance(m.text, bytes) else str(m.text).encode('utf-8')
            for sev, text in self._texts.feed(m.get_srcComponent(), m.severity,
                                              getattr(m, 'id', 0), getattr(m, 'chunk_seq', 0),
                                              raw):
                self.statustexts.append((time.monotonic(), sev, text))
            del self.statustexts[:-50]
        elif t == 'PARAM_VALUE':
            name = _text(m.param_id)
            ptype = int(m.param_type)
            if ptype == REAL32 and not math.isfinite(m.param_value):
                self.counters.inc('nan_rejected')
                return
            with self._ack_cond:
                self._params[name] = (m.param_value, ptype)
                self.param_types[name] = ptype
                self._ack_cond.notify_all()
        elif t == 'LOCAL_POSITION_NED':
            self.vertical.on_position(m.time_boot_ms, m.z, m.vz, self._rx_time)
        elif t == 'EXTENDED_SYS_STATE':
            if self.landed_state != m.landed_state:
                self.landed_state = m.landed_state
                self._notify()
        elif t == 'GLOBAL_POSITION_INT':
            self.relative_alt = m.relative_alt / 1000.0
            self.home_amsl = (m.alt - m.relative_alt) / 1000.0

    def _on_attitude(self, m):
        self.counters.inc('attitude_rx')
        # Plain float math (kinematics.euler_rates / euler_to_quaternion, unrolled): numpy's
        # per-call overhead on 3-vectors would dominate the bridge's latency.
        phi, th, psi = m.roll, m.pitch, m.yaw
        p, q, r = m.rollspeed, m.pitchspeed, m.yawspeed
        sp, cp, ct, tt = math.sin(phi), math.cos(phi), math.cos(th), math.tan(th)
        a_dot = (p + sp * tt * q + cp * tt * r, cp * q - sp * r, (sp * q + cp * r) / ct)
        cr, sr = math.cos(phi / 2), math.sin(phi / 2)
        cy, sy = math.cos(psi / 2), math.sin(psi / 2)
        c2, s2 = math.cos(th / 2), math.sin(th / 2)
        quat = (cr * c2 * cy + sr * s2 * sy, sr * c2 * cy - cr * s2 * sy,
                cr * s2 * cy + sr * c2 * sy, cr * c2 * sy - sr * s2 * cy)
        if quat[0] < 0:
            quat = tuple(-x for x in quat)
        if self.accel_source == 'ATTITUDE':   # no IMU stream: specific force of gravity (FRD)
            self._accel = np.array((G * math.sin(th), -G * sp * ct, -G * cp * ct))
        sample = AttitudeSample(int(m.time_boot_ms), self._rx_time, np.array((phi, th, psi)),
                                np.array((p, q, r)), np.array(a_dot), np.array(quat),
                                self._accel.copy(),
                                self._rx_cpu)
        self.latest = sample
        if self.streaming and self.source == 'neutral' and self.link_up:
            self._send_setpoint((0.0, 0.0, 0.0), sample.time_boot_ms, neutral=True)
        elif self.cfg.keep_rate and self.streaming and self.source == 'controller' \
                and self.link_up and not self._sent_since_att and self._last_u is not None \
                and self.output_state != 'stale':
            # No new output since the previous sample: the newest again, so one setpoint answers
            # every ATTITUDE (the configured rate) however unevenly outputs arrive.
            self._send_setpoint(self._last_u, sample.time_boot_ms)
            self.counters.inc('output_resent')
        self._sent_since_att = False
        if self.on_attitude is not None:
            self.on_attitude(sample)

    # ---------------------------------------------------------------- setpoints
    def start_streaming(self, source='neutral'):
        """Begin streaming setpoints: 'neutral' (zero torque / zero rates) to pre-stream before
        OFFBOARD, 'controller' to forward `send_output()`."""
        if source not in ('neutral', 'controller'):
            raise ValueError(f"source must be 'neutral' or 'controller', got {source!r}")
        if source == 'controller':
            self.last_output = time.monotonic()
        if not self.streaming or not self.vertical.active:
            # altitude held from the first setpoint of a stream on (neutral pre-stream included)
            self.vertical.engage()
        self._last_u = None
        self.source = source
        self.streaming = True
        self.output_state = 'streaming ' + source
        self._notify()

    def stop_streaming(self):
        self.vertical.release()
        self.streaming = False
        self.output_state = 'stopped'
        self._notify()

    def send_output(self, u, stamp_ms=None) -> bool:
        """Forward one controller output (torque N m, or body rates rad/s in body_rate mode)."""
        try:
            u0, u1, u2 = (float(x) for x in u)     # plain floats: this is the per-sample hot path
        except (TypeError, ValueError):
            self.counters.inc('output_nonfinite')
            return False
        if not (math.isfinite(u0) and math.isfinite(u1) and math.isfinite(u2)):
            self.counters.inc('output_nonfinite')
            return False
        if self.source == 'controller':
            self.last_output = time.monotonic()
            if self.output_state == 'stale':
                self.output_state = 'streaming controller'
                self._notify()
        if not (self.streaming and self.source == 'controller' and self.link_up):
            self.counters.inc('output_dropped')
            return False
        if stamp_ms is None:
            stamp_ms = self.latest.time_boot_ms if self.latest is not None else 0
        if not self.engaged:
            # Disarmed, on the ground or not in the attitude mode: neutral, never the output.
            self.counters.inc('output_held')
            self._send_setpoint((0.0, 0.0, 0.0), stamp_ms, neutral=True)
            return False
        self._last_u = (u0, u1, u2)
        self._sent_since_att = True
        self._send_setpoint((u0, u1, u2), stamp_ms)
        return True

    def _send_setpoint(self, u, stamp_ms, neutral=False):
        c = self.cfg
        if c.output_mode == 'torque':
            lim = self._torque_limit_f
            ctl = [max(-1.0, min(1.0, float(x) / L)) for x, L in zip(u, lim)]
            controls = [ctl[0], ctl[1], ctl[2], c.thrust, 0.0, 0.0, 0.0, 0.0]
            self._send(self.mav.set_actuator_control_target_send, int(stamp_ms) * 1000, 0,
                       c.target_system, c.target_component, controls)
        else:
            r = [max(-L, min(L, float(x))) for x, L in zip(u, self._max_rate_f)]
            thrust = c.thrust
            if self.vertical.active and self.latest is not None:
                a = self.latest.angles
                thrust = self.vertical.thrust(float(a[0]), float(a[1]), time.monotonic(),
                                              c.thrust)
            self._send(self.mav.set_attitude_target_send, int(stamp_ms) & 0xFFFFFFFF,
                       c.target_system,
                       c.target_component, self.d.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE,
                       [1.0, 0.0, 0.0, 0.0], r[0], r[1], r[2], thrust)
        self._last_sp_tx = time.monotonic()
        self.counters.inc('neutral_tx' if neutral else 'setpoints_tx')

    # ---------------------------------------------------------------- commands
    def command(self, cmd, params=(0, 0, 0, 0, 0, 0, 0), timeout=None, retries=None) -> int:
        """COMMAND_LONG with resend until a COMMAND_ACK arrives; returns MAV_RESULT.
        Raises CommandFailed (with the reason) on timeout or when the link is down."""
        with self._cmd_lock:
            return self._command(cmd, params, timeout, retries)

    def _command(self, cmd, params, timeout, retries) -> int:
        if not self.link_up:
            raise CommandFailed(f'command {cmd} not sent: link down ({self.link_reason})')
        timeout = self.cfg.command_timeout if timeout is None else timeout
        retries = self.cfg.command_retries if retries is None else retries
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        t0 = time.monotonic()
        for attempt in range(retries + 1):
            sent = time.monotonic()
            self._send(self.mav.command_long_send, self.cfg.target_system,
                       self.cfg.target_component,
                       int(cmd), attempt, *p)
            self.counters.inc('commands_tx')
            if attempt:
                self.counters.inc('command_resends')
            deadline = sent + timeout
            with self._ack_cond:
                while True:
                    ack = self._acks.get(int(cmd))
                    if ack is not None and ack[1] >= t0:
                        result = ack[0]
                        if result != self.d.MAV_RESULT_IN_PROGRESS:
                            # a second ACK may follow at once: the last in the window counts
                            t_last = ack[1]
                            while True:
                                left = t_last + self.cfg.ack_window - time.monotonic()
                                if left <= 0:
                                    break
                                self._ack_cond.wait(left)
                                t_last = self._acks[int(cmd)][1]
                            result = self._acks.pop(int(cmd))[0]
                            return result
                        deadline = time.monotonic() + timeout   # in progress: keep waiting
                    left = deadline - time.monotonic()
                    if left <= 0:
                        break
                    self._ack_cond.wait(left)
        self.counters.inc('command_timeouts')
        raise CommandFailed(f'command {cmd}: no COMMAND_ACK after {retries + 1} tries of '
                            f'{timeout:g} s')

    def _expect(self, what, result):
        if result != self.d.MAV_RESULT_ACCEPTED:
            self.counters.inc('commands_failed')
            name = self.d.enums['MAV_RESULT'][result].name \
                if result in self.d.enums['MAV_RESULT'] else result
            raise CommandFailed(f'{what} refused by the autopilot: {name}')
        return True

    def _command_retrying(self, cmd, params):
        """command(), asked again every 0.2 s while the answer is TEMPORARILY_REJECTED, for up to
        rejected_retry_time s; returns the last MAV_RESULT."""
        t_end = time.monotonic() + self.cfg.rejected_retry_time
        while True:
            r = self.command(cmd, params)
            if r != self.d.MAV_RESULT_TEMPORARILY_REJECTED or time.monotonic() + 0.2 > t_end:
                return r
            self.counters.inc('command_rejected_retries')
            time.sleep(0.2)

    def arm(self, arm=True) -> bool:
        r = self._command_retrying(self.d.MAV_CMD_COMPONENT_ARM_DISARM, (1.0 if arm else 0.0,))
        return self._expect('arm' if arm else 'disarm', r)

    def set_offboard(self, enable=True) -> bool:
        flag = self.d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.cfg.flavour == 'ardupilot':
            # leave into GUIDED, which holds: LOITER would follow a zero RC throttle down
            mode = self.cfg.ardupilot_offboard_mode if enable else link.APM_GUIDED
            params = (flag, mode)
        else:
            params = (flag, link.PX4_MAIN_OFFBOARD, 0) if enable else \
                (flag, link.PX4_MAIN_AUTO, link.PX4_SUB_AUTO_LOITER)
        r = self._command_retrying(self.d.MAV_CMD_DO_SET_MODE, params)
        return self._expect('enter offboard' if enable else 'leave offboard', r)

    def request_streams(self) -> dict:
        """MAV_CMD_SET_MESSAGE_INTERVAL for every configured stream; {name: MAV_RESULT or None}.
        A refused HIGHRES_IMU is replaced by the next of IMU_FALLBACK; without any IMU stream the
        acceleration is gravity seen in the ATTITUDE (accel_source says which)."""
        out = {}

        def ask(name, hz):
            msgid = getattr(self.d, f'MAVLINK_MSG_ID_{name}')
            interval = -1 if hz <= 0 else 1e6 / hz
            try:
                out[name] = self.command(self.d.MAV_CMD_SET_MESSAGE_INTERVAL, (msgid, interval))
            except CommandFailed:
                out[name] = None
            if out[name] != self.d.MAV_RESULT_ACCEPTED:
                self.counters.inc('stream_request_failures')
            return out[name] == self.d.MAV_RESULT_ACCEPTED

        for name, hz in self.cfg.stream_rates.items():
            if name in IMU_FALLBACK[1:]:
                continue
            ok = ask(name, hz)
            if name == 'HIGHRES_IMU' and not ok and hz > 0:
                for alt in IMU_FALLBACK[1:]:
                    if ask(alt, hz):
                        break
        return out

    def missing_required(self, results: dict) -> dict:
        """The required streams a request_streams() result did not get accepted."""
        return {
            k: v for k, v in results.items()
            if k in REQUIRED_STREAMS and v != self.d.MAV_RESULT_ACCEPTED}

    def result_name(self, result) -> str:
        if result is None:
            return 'no ACK'
        e = self.d.enums['MAV_RESULT'].get(result)
        return e.name.replace('MAV_RESULT_', '') if e is not None else str(result)

    def wait_mode(self, predicate, timeout=3.0) -> bool:
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            if predicate(self):
                return True
            time.sleep(0.01)
        return predicate(self)


def _text(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode('utf-8', 'replace')
    return raw.split('\x00', 1)[0]
