"""SITL-style vehicle: the attitude plant behind a MAVLink endpoint that behaves like PX4 SITL
(or ArduPilot SITL with flavour='ardupilot').

One thread owns everything (socket, MAVLink state, plant): it steps the plant at a fixed dt
against the monotonic clock (catching up when the machine was busy, re-anchoring after long
stalls), or, in lockstep, advances one telemetry period each time the setpoint answering the last
ATTITUDE sample has arrived, so a run does not depend on machine load. Sim time drives the
telemetry streams, the OFFBOARD pre-stream rule and the setpoint-loss failsafe; HEARTBEAT is sent
on wall time, as a link-liveness signal should be.

Networking as PX4 SITL: a UDP socket bound on 127.0.0.1; it sends to the configured remotes (e.g.
the bridge's udpin port, or 14540 for MAVSDK) and to every address that sent it a valid frame.
"""
import math
import select
import socket
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from fo_control_ros.models import kinematics

from . import link
from .link import Counters, Intake
from .ratecontrol import RateController, RateGains

# Telemetry streams: name -> default rate (Hz). ATTITUDE at 250 Hz as the issue asks; the others
# are PX4's onboard-link defaults.
DEFAULT_RATES = {'ATTITUDE': 250.0, 'ATTITUDE_QUATERNION': 50.0, 'HIGHRES_IMU': 50.0, 'SYS_STATUS': 5.0}

VEHICLE_COUNTERS = link.INTAKE_COUNTERS + (
    'commands', 'commands_unsupported', 'wrong_target', 'setpoints_torque', 'setpoints_rate',
    'setpoints_attitude', 'setpoints_ignored', 'setpoints_outside_offboard', 'offboard_refused',
    'offboard_lost', 'nonfinite_torque_blocked', 'overruns', 'lockstep_timeouts', 'ticks', 'handler_errors')


@dataclass
class VehicleConfig:
    flavour: str = 'px4'
    sysid: int = 1
    compid: int = 1
    host: str = '127.0.0.1'
    port: int = 0                          # 0: a free port (see SitlVehicle.port)
    remotes: list = field(default_factory=list)   # [(host, port)] always sent to
    rates: dict = field(default_factory=dict)     # stream name -> Hz (overrides DEFAULT_RATES)
    lockstep: bool = False
    lockstep_timeout: float = 0.2          # wall s to wait for a setpoint before free-running
    offboard_prestream: float = 1.0        # s of setpoints needed before OFFBOARD is accepted
    setpoint_timeout: float = 0.5          # s without setpoints -> leave OFFBOARD, level out
    signing_key: bytes | None = field(default=None, repr=False)
    rate_gains: dict | None = None

    def __post_init__(self):
        link.dialect(self.flavour)
        for name, hz in self.rates.items():
            if name not in DEFAULT_RATES:
                raise ValueError(f'rates: unknown stream {name!r} (accepted: {sorted(DEFAULT_RATES)})')
            if not (isinstance(hz, (int, float)) and math.isfinite(hz) and hz >= 0):
                raise ValueError(f'rates.{name}: expected a rate in Hz >= 0 (0 disables), got {hz!r}')
        for k in ('lockstep_timeout', 'offboard_prestream', 'setpoint_timeout'):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f'{k}: expected a positive number of seconds, got {v!r}')


class _PeerFile:
    """pymavlink's `file`: writes each frame to every known peer."""

    def __init__(self, sock, peers):
        self.sock, self.peers = sock, peers

    def write(self, buf):
        for addr in tuple(self.peers):
            try:
                self.sock.sendto(buf, addr)
            except OSError:
                pass  # peer gone (ECONNREFUSED) or buffer full: telemetry is best effort


class SitlVehicle:
    """The SITL-style autopilot. `start()` runs it in its own thread; `stop()` ends it."""

    def __init__(self, plant, config: VehicleConfig | None = None, vehicle=None):
        self.cfg = config or VehicleConfig()
        self.plant = plant
        self.vehicle = vehicle if vehicle is not None else plant.vehicle
        self.dt = float(plant.dt)
        self.flavour = self.cfg.flavour
        self.d = link.dialect(self.flavour)
        self.counters = Counters(*VEHICLE_COUNTERS)

        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        self.sock.bind((self.cfg.host, int(self.cfg.port)))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.peers = set((h, int(p)) for h, p in self.cfg.remotes)
        self.mav = self.d.MAVLink(_PeerFile(self.sock, self.peers), self.cfg.sysid, self.cfg.compid)
        link.setup_signing(self.mav, self.cfg.signing_key)
        self.intake = Intake(self.mav, self.counters)

        self.rate_ctl = RateController(self.vehicle.inertia, self.vehicle.torque_limit, self.dt,
                                       RateGains.from_dict(self.cfg.rate_gains))
        self.lock = threading.RLock()
        self.intervals_us = {}
        for name, hz in DEFAULT_RATES.items():
            self._set_rate(name, self.cfg.rates.get(name, hz))
        self._next_due = {name: 0 for name in DEFAULT_RATES}
        self.tick = 0
        self.armed = False
        if self.flavour == 'ardupilot':
            self.custom_mode = link.APM_STABILIZE
        else:
            self.custom_mode = link.px4_custom_mode(link.PX4_MAIN_POSCTL)
        self.setpoint = None            # ('torque', controls(4,)) | ('rate', rates(3,), thrust) | ('attitude', angles(3,), thrust)
        self.setpoint_t = -math.inf     # sim time of the last accepted setpoint
        self.stream_start_t = None      # sim time the current setpoint stream began
        self.setpoint_stamp_us = -1     # stamp carried by the last setpoint (lockstep release)
        self.last_att_us = -1           # stamp of the last ATTITUDE sent
        self.yaw_hold = 0.0
        self.applied = np.zeros(3)
        self.max_abs_torque = 0.0
        self.events = []                # (sim t, text) of mode changes and failsafes
        self._stop = threading.Event()
        self._thread = None
        self._last_heartbeat = -math.inf
        self._lockstep_live = False

    # ---------------------------------------------------------------- public
    @property
    def t(self) -> float:
        return self.tick * self.dt

    def start(self):
        self._thread = threading.Thread(target=self.run, name='sitl-vehicle', daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout=5.0):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
        self.sock.close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def state(self) -> dict:
        with self.lock:
            return {'t': self.t, 'armed': self.armed, 'custom_mode': self.custom_mode,
                    'mode': link.mode_name(self.flavour, self.custom_mode),
                    'offboard': link.is_offboard(self.flavour, self.custom_mode),
                    'angles': np.array(self.plant.angles), 'body_rates': np.array(self.plant.body_rates)}

    # ---------------------------------------------------------------- main loop
    def run(self):
        self._send_heartbeat()
        self._telemetry(force=True)
        next_tick = time.monotonic()
        while not self._stop.is_set():
            if self.cfg.lockstep and self._lockstep_live:
                if self._wait_lockstep():
                    self._step()
                    next_tick = time.monotonic()
                    continue
                self.counters.inc('lockstep_timeouts')
                self._lockstep_live = False
                next_tick = time.monotonic()
            now = time.monotonic()
            self._poll(max(0.0, min(next_tick - now, 0.05)))
            now = time.monotonic()
            if now - self._last_heartbeat >= 1.0:
                self._send_heartbeat()
            steps = 0
            while next_tick <= now and steps < 50 and not (self.cfg.lockstep and self._lockstep_live):
                self._step()
                next_tick += self.dt
                steps += 1
            if now - next_tick > 0.1:      # stalled (machine busy): re-anchor instead of racing
                self.counters.inc('overruns')
                next_tick = now

    def _wait_lockstep(self) -> bool:
        """Wait (wall time) for the setpoint answering the last ATTITUDE sample."""
        deadline = time.monotonic() + self.cfg.lockstep_timeout
        while not self._stop.is_set():
            if self.setpoint_stamp_us >= self.last_att_us:
                return True
            now = time.monotonic()
            if now - self._last_heartbeat >= 1.0:
                self._send_heartbeat()
            if now >= deadline:
                return False
            self._poll(min(deadline - now, 0.05))
        return False

    def _poll(self, timeout):
        try:
            ready, _, _ = select.select([self.sock], [], [], timeout)
        except (OSError, ValueError):
            return
        if not ready:
            return
        for _ in range(4096):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            msgs = self.intake.feed(data)
            if msgs and addr not in self.peers:
                self.peers.add(addr)
            for m in msgs:
                try:
                    self._handle(m)
                except Exception:  # noqa: BLE001 - one bad message must not take the vehicle down
                    self.counters.inc('handler_errors')

    # ---------------------------------------------------------------- plant + telemetry
    def _step(self):
        with self.lock:
            torque = self._torque()
            if not np.all(np.isfinite(torque)):
                self.counters.inc('nonfinite_torque_blocked')
                torque = np.zeros(3)
            self.applied = torque
            self.max_abs_torque = max(self.max_abs_torque, float(np.max(np.abs(torque))))
            self.plant.step(torque)
            self.tick += 1
            self.counters.inc('ticks')
            self._check_setpoint_loss()
        self._telemetry()

    def _torque(self) -> np.ndarray:
        if not self.armed:
            self.rate_ctl.reset()
            return np.zeros(3)
        m_angles = np.asarray(self.plant.angles, float)
        m_rates = np.asarray(self.plant.body_rates, float)
        fresh = self.t - self.setpoint_t <= self.cfg.setpoint_timeout
        sp = self.setpoint
        if link.is_offboard(self.flavour, self.custom_mode) and fresh and sp is not None:
            if sp[0] == 'torque':
                return np.asarray(sp[1][:3], float) * self.vehicle.torque_limit
            if sp[0] == 'rate':
                return self.rate_ctl.step(sp[1], m_rates)
            rate_sp = self.rate_ctl.rate_setpoint_from_attitude(m_angles, sp[1])
            return self.rate_ctl.step(rate_sp, m_rates)
        # Not commanded from outside: hold level (PX4 Hold / ArduPilot guided timeout behaviour).
        rate_sp = self.rate_ctl.rate_setpoint_from_attitude(m_angles, (0.0, 0.0, self.yaw_hold))
        return self.rate_ctl.step(rate_sp, m_rates)

    def _check_setpoint_loss(self):
        if self.setpoint is None or self.t - self.setpoint_t <= self.cfg.setpoint_timeout:
            return
        self.stream_start_t = None
        if link.is_offboard(self.flavour, self.custom_mode):
            self.counters.inc('offboard_lost')
            self.yaw_hold = float(self.plant.angles[2])
            if self.flavour == 'px4':
                self._set_mode(link.px4_custom_mode(link.PX4_MAIN_AUTO, link.PX4_SUB_AUTO_LOITER),
                               'offboard setpoints lost: leaving OFFBOARD, holding level')
            else:
                self._event('guided setpoints lost: holding level')
            self.setpoint = None

    def _set_rate(self, name, hz):
        self.intervals_us[name] = 0 if hz <= 0 else max(1, int(round(1e6 / hz)))

    def _telemetry(self, force=False):
        t_us = int(round(self.tick * self.dt * 1e6))
        m = None
        for name, interval in self.intervals_us.items():
            if interval <= 0:
                continue
            if force or t_us >= self._next_due[name]:
                nd = self._next_due[name] + interval
                self._next_due[name] = nd if nd > t_us else t_us + interval
                if m is None:
                    m = self.plant.measure()   # once per tick: noise/delay state advances once
                self._send_stream(name, t_us, m)

    def _send_stream(self, name, t_us, m):
        ms = t_us // 1000
        with self.lock:
            if name == 'ATTITUDE':
                a, w = m.angles, m.body_rates
                self.mav.attitude_send(ms, a[0], a[1], a[2], w[0], w[1], w[2])
                self.last_att_us = t_us
                if self.cfg.lockstep and self.setpoint is not None and \
                        self.t - self.setpoint_t <= self.cfg.lockstep_timeout:
                    self._lockstep_live = True
            elif name == 'ATTITUDE_QUATERNION':
                q, w = m.quaternion, m.body_rates
                self.mav.attitude_quaternion_send(ms, q[0], q[1], q[2], q[3], w[0], w[1], w[2])
            elif name == 'HIGHRES_IMU':
                acc, w = m.accel, m.body_rates
                self.mav.highres_imu_send(t_us, acc[0], acc[1], acc[2], w[0], w[1], w[2],
                                          0.2, 0.0, 0.4, 1013.25, 0.0, 0.0, 25.0, 0x3F)
            elif name == 'SYS_STATUS':
                sensors = 0x3F  # 3D gyro, accel, mag, abs/diff pressure, GPS
                self.mav.sys_status_send(sensors, sensors, sensors, 250, 12600, 500, 90,
                                         0, 0, 0, 0, 0, 0)

    def _send_heartbeat(self):
        self._last_heartbeat = time.monotonic()
        d = self.d
        base = d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= d.MAV_MODE_FLAG_SAFETY_ARMED
        autopilot = d.MAV_AUTOPILOT_ARDUPILOTMEGA if self.flavour == 'ardupilot' else d.MAV_AUTOPILOT_PX4
        status = d.MAV_STATE_ACTIVE if self.armed else d.MAV_STATE_STANDBY
        with self.lock:
            self.mav.heartbeat_send(d.MAV_TYPE_QUADROTOR, autopilot, base, self.custom_mode, status)

    # ---------------------------------------------------------------- incoming
    def _targets_me(self, m) -> bool:
        ts = getattr(m, 'target_system', 0)
        tc = getattr(m, 'target_component', 0)
        return ts in (0, self.cfg.sysid) and tc in (0, self.cfg.compid)

    def _handle(self, m):
        t = m.get_type()
        if t in ('COMMAND_LONG', 'COMMAND_INT', 'SET_ACTUATOR_CONTROL_TARGET', 'SET_ATTITUDE_TARGET'):
            if not self._targets_me(m):
                self.counters.inc('wrong_target')
                return
        if t == 'COMMAND_LONG':
            self._command(m, m.command, (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7))
        elif t == 'COMMAND_INT':
            self._command(m, m.command, (m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z))
        elif t == 'SET_ACTUATOR_CONTROL_TARGET':
            if m.group_mlx != 0:
                self.counters.inc('setpoints_ignored')
                return
            controls = np.clip(np.asarray(m.controls[:4], float), -1.0, 1.0)
            self._accept_setpoint(('torque', controls), m.time_usec, 'setpoints_torque')
        elif t == 'SET_ATTITUDE_TARGET':
            mask = int(m.type_mask)
            thrust = float(m.thrust)
            if mask & 0x80:   # attitude ignored: body rates (each ignored axis commands zero rate)
                rates = np.array([0.0 if mask & 1 else m.body_roll_rate,
                                  0.0 if mask & 2 else m.body_pitch_rate,
                                  0.0 if mask & 4 else m.body_yaw_rate])
                self._accept_setpoint(('rate', rates, thrust), m.time_boot_ms * 1000, 'setpoints_rate')
            else:
                q = np.asarray(m.q, float)
                if not np.linalg.norm(q) > 1e-6:
                    self.counters.inc('setpoints_ignored')
                    return
                self._accept_setpoint(('attitude', kinematics.quaternion_to_euler(q), thrust),
                                      m.time_boot_ms * 1000, 'setpoints_attitude')

    def _accept_setpoint(self, sp, stamp_us, counter):
        with self.lock:
            if self.flavour == 'ardupilot' and not link.is_offboard(self.flavour, self.custom_mode):
                # ArduPilot drops attitude targets outside GUIDED silently.
                self.counters.inc('setpoints_outside_offboard')
                return
            self.counters.inc(counter)
            if self.stream_start_t is None or self.t - self.setpoint_t > self.cfg.setpoint_timeout:
                self.stream_start_t = self.t
            self.setpoint = sp
            self.setpoint_t = self.t
            self.setpoint_stamp_us = int(stamp_us)

    def _ack(self, m, command, result):
        self.mav.command_ack_send(command, result, 0, 0, m.get_srcSystem(), m.get_srcComponent())

    def _command(self, m, cmd, p):
        d = self.d
        self.counters.inc('commands')
        with self.lock:
            if cmd == d.MAV_CMD_COMPONENT_ARM_DISARM:
                arm = p[0] >= 0.5
                if arm and not self.armed:
                    self.rate_ctl.reset()
                    self.yaw_hold = float(self.plant.angles[2])
                self.armed = arm
                self._event('armed' if arm else 'disarmed')
                self._ack(m, cmd, d.MAV_RESULT_ACCEPTED)
                self._send_heartbeat()
            elif cmd == d.MAV_CMD_DO_SET_MODE:
                self._ack(m, cmd, self._do_set_mode(p))
                self._send_heartbeat()
            elif cmd == d.MAV_CMD_SET_MESSAGE_INTERVAL:
                self._ack(m, cmd, self._message_interval(int(p[0]), p[1]))
            elif cmd == d.MAV_CMD_GET_MESSAGE_INTERVAL:
                name = self._stream_name(int(p[0]))
                if name is None:
                    self._ack(m, cmd, d.MAV_RESULT_DENIED)
                else:
                    iv = self.intervals_us[name]
                    self.mav.message_interval_send(int(p[0]), iv if iv > 0 else -1)
                    self._ack(m, cmd, d.MAV_RESULT_ACCEPTED)
            elif cmd == d.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES or (
                    cmd == d.MAV_CMD_REQUEST_MESSAGE and int(p[0]) == d.MAVLINK_MSG_ID_AUTOPILOT_VERSION):
                self._ack(m, cmd, d.MAV_RESULT_ACCEPTED)
                self._send_autopilot_version()
            elif cmd == d.MAV_CMD_REQUEST_MESSAGE and int(p[0]) == d.MAVLINK_MSG_ID_HEARTBEAT:
                self._ack(m, cmd, d.MAV_RESULT_ACCEPTED)
                self._send_heartbeat()
            else:
                self.counters.inc('commands_unsupported')
                self._ack(m, cmd, d.MAV_RESULT_UNSUPPORTED)

    def _do_set_mode(self, p) -> int:
        d = self.d
        if not (int(p[0]) & d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED):
            return d.MAV_RESULT_UNSUPPORTED
        if self.flavour == 'ardupilot':
            mode = int(p[1])
            if mode not in (link.APM_STABILIZE, link.APM_GUIDED, link.APM_LOITER, link.APM_GUIDED_NOGPS):
                return d.MAV_RESULT_UNSUPPORTED
            self._set_mode(mode, f'mode {link.mode_name(self.flavour, mode)}')
            return d.MAV_RESULT_ACCEPTED
        main, sub = int(p[1]), int(p[2])
        if main not in (1, 2, 3, 4, 5, 6, 7):
            return d.MAV_RESULT_UNSUPPORTED
        if main == link.PX4_MAIN_OFFBOARD:
            streaming = (self.stream_start_t is not None and
                         self.t - self.setpoint_t <= self.cfg.setpoint_timeout and
                         self.t - self.stream_start_t >= self.cfg.offboard_prestream - 1e-9)
            if not streaming:
                self.counters.inc('offboard_refused')
                self._event('OFFBOARD refused: setpoints have not streamed for '
                            f'{self.cfg.offboard_prestream:g} s')
                return d.MAV_RESULT_TEMPORARILY_REJECTED
            sub = 0
        if main == link.PX4_MAIN_AUTO and sub == 0:
            sub = link.PX4_SUB_AUTO_LOITER
        self.yaw_hold = float(self.plant.angles[2])
        self._set_mode(link.px4_custom_mode(main, sub), f'mode {link.mode_name("px4", link.px4_custom_mode(main, sub))}')
        return d.MAV_RESULT_ACCEPTED

    def _set_mode(self, custom_mode, text):
        self.custom_mode = custom_mode
        self._event(text)
        self._send_heartbeat()

    def _event(self, text):
        self.events.append((self.t, text))
        try:
            self.mav.statustext_send(self.d.MAV_SEVERITY_INFO, text[:50].encode())
        except Exception:  # noqa: BLE001 - a status text must never take the vehicle down
            pass

    def _stream_name(self, msgid):
        for name in DEFAULT_RATES:
            if getattr(self.d, f'MAVLINK_MSG_ID_{name}') == msgid:
                return name
        return None

    def _message_interval(self, msgid, interval) -> int:
        d = self.d
        name = self._stream_name(msgid)
        if name is None or not math.isfinite(interval):
            return d.MAV_RESULT_DENIED
        if interval == -1:
            self.intervals_us[name] = 0
        elif interval == 0:
            self._set_rate(name, DEFAULT_RATES[name] if name not in self.cfg.rates else self.cfg.rates[name])
        elif interval > 0:
            self.intervals_us[name] = max(int(self.dt * 1e6), int(interval))
        else:
            return d.MAV_RESULT_DENIED
        self._next_due[name] = int(round(self.tick * self.dt * 1e6))
        return d.MAV_RESULT_ACCEPTED

    def _send_autopilot_version(self):
        d = self.d
        caps = (d.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | d.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET |
                d.MAV_PROTOCOL_CAPABILITY_COMMAND_INT)
        version = (1 << 24) | (13 << 16) | (0 << 8) | 255 if self.flavour == 'px4' else (4 << 24) | (5 << 16) | 255
        self.mav.autopilot_version_send(caps, version, 0, 0, 1, b'\x00' * 8, b'\x00' * 8, b'\x00' * 8,
                                        0, 0, 0x464F434F4E54524F, [0] * 18)
