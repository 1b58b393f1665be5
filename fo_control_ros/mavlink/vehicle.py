"""SITL-style vehicle: the attitude plant behind a MAVLink endpoint that behaves like PX4 SITL
(or ArduPilot SITL with flavour='ardupilot').

One thread owns everything (socket, MAVLink state, plant): it steps the plant at a fixed dt
against the monotonic clock (catching up when the machine was busy, re-anchoring after long
stalls), or, in lockstep, advances one telemetry period each time the setpoint answering the last
ATTITUDE sample has arrived, so a run does not depend on machine load. Sim time drives the
telemetry streams, the OFFBOARD pre-stream rule and the setpoint-loss failsafe; HEARTBEAT is sent
on wall time, as a link-liveness signal should be.

Ground-station protocols as the MAVLink spec describes them (what MAVSDK, QGroundControl and
MAVProxy use): commands with NaN in unused params, the parameter protocol over a typed table
(params.py), the mission protocol (upload stored, download, clear), HOME_POSITION, TIMESYNC,
AUTOPILOT_VERSION, the SET_MODE message, SYS_STATUS with the pre-arm bit, EXTENDED_SYS_STATE, and
a NAK to every MAVLink FTP request (no file system here). The plant is attitude-only: the vehicle
counts as in the air while armed; LAND levels it, reports landing for `land_time` s, then
reports on-ground and disarms (as PX4 and ArduPilot do after touchdown).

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
from .params import ParamTable
from .ratecontrol import RateController, RateGains

# Telemetry streams: name -> default rate (Hz). ATTITUDE at 250 Hz (the control rate); the others
# are PX4's onboard-link defaults.
DEFAULT_RATES = {'ATTITUDE': 250.0, 'ATTITUDE_QUATERNION': 50.0, 'HIGHRES_IMU': 50.0,
                 'SYS_STATUS': 5.0,
                 'EXTENDED_SYS_STATE': 5.0, 'HOME_POSITION': 0.5, 'GLOBAL_POSITION_INT': 5.0}

# Float fields in which the MAVLink spec lets NaN mean "unused / default" (MAVSDK fills unused
# command params with NaN). PARAM_SET may carry NaN: it is refused with a PARAM_VALUE answer.
NAN_ALLOWED = {
    'COMMAND_LONG': ('param1', 'param2', 'param3', 'param4', 'param5', 'param6', 'param7'),
    'COMMAND_INT': ('param1', 'param2', 'param3', 'param4', 'z'),
    # MAVSDK sends z = NaN for items that keep the altitude (a speed change, for one)
    'MISSION_ITEM_INT': ('param1', 'param2', 'param3', 'param4', 'z'),
    'MISSION_ITEM': ('param1', 'param2', 'param3', 'param4', 'x', 'y', 'z'),
    'PARAM_SET': ('param_value',),
}
HOME = (47.397742, 8.545594, 488.0)   # deg, deg, m AMSL: PX4 SITL's default home
FTP_NAK, FTP_ERR_FILE_NOT_FOUND, FTP_ERR_UNKNOWN_COMMAND = 129, 10, 7

VEHICLE_COUNTERS = link.INTAKE_COUNTERS + (
    'commands', 'commands_unsupported', 'wrong_target', 'setpoints_torque', 'setpoints_rate',
    'setpoints_attitude', 'setpoints_ignored', 'setpoints_outside_offboard', 'offboard_refused',
    'offboard_lost', 'nonfinite_torque_blocked', 'overruns', 'lockstep_timeouts', 'ticks',
    'handler_errors',
    'command_invalid', 'nan_unused', 'params_sent', 'param_set', 'param_rejected', 'param_unknown',
    'mission_items', 'mission_errors', 'timesync', 'set_mode_msg', 'ftp_nak', 'messages_ignored')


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
    # s of setpoints needed before OFFBOARD is accepted; 0: a stream present (PX4's rule: a
    # setpoint within the loss timeout, as MAVSDK's offboard.start() expects)
    offboard_prestream: float = 0.0
    prearm_ok: bool = True                 # the pre-arm bit of SYS_STATUS
    setpoint_timeout: float = 0.5          # s without setpoints -> leave OFFBOARD, level out
    signing_key: bytes | None = field(default=None, repr=False)
    rate_gains: dict | None = None
    land_time: float = 1.0                 # s from LAND to touchdown (then on ground, disarmed)
    takeoff_alt: float = 2.5               # m: MIS_TAKEOFF_ALT, altitude reported once airborne
    hover_thrust: float = 0.5              # MPC_THR_HOVER / MOT_THST_HOVER (reported only)
    guid_options: int = 0                  # ArduPilot GUID_OPTIONS (reported only)

    def __post_init__(self):
        link.dialect(self.flavour)
        for name, hz in self.rates.items():
            if name not in DEFAULT_RATES:
                raise ValueError(f'rates: unknown stream {name!r} (accepted: '
                                 f'{sorted(DEFAULT_RATES)})')
            if not (isinstance(hz, (int, float)) and math.isfinite(hz) and hz >= 0):
                raise ValueError(
                    f'rates.{name}: expected a rate in Hz >= 0 (0 disables), got {hz!r}')
        if not (math.isfinite(self.offboard_prestream) and self.offboard_prestream >= 0):
            raise ValueError('offboard_prestream: expected a number of seconds >= 0, got '
                             f'{self.offboard_prestream!r}')
        for k in ('lockstep_timeout', 'setpoint_timeout', 'land_time', 'takeoff_alt'):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f'{k}: expected a positive number of seconds, got {v!r}')


def _finite_except(msg, allowed) -> bool:
    """True if every float field of msg outside `allowed` is finite."""
    for name in msg._fieldnames:
        if name in allowed:
            continue
        v = getattr(msg, name)
        if isinstance(v, float) and not math.isfinite(v):
            return False
        if isinstance(v, list) and any(isinstance(x, float) and not math.isfinite(x) for x in v):
            return False
    return True


class VehicleIntake(Intake):
    """The link intake, with NaN accepted where the spec gives it a meaning (NAN_ALLOWED)."""

    def _classify(self, m):
        kind = super()._classify(m)
        if kind == 'nan_rejected':
            allowed = NAN_ALLOWED.get(m.get_type())
            if allowed and _finite_except(m, allowed):
                self.counters.inc('nan_unused')
                return None
        return kind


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
        self.mav = self.d.MAVLink(_PeerFile(self.sock, self.peers), self.cfg.sysid,
                                  self.cfg.compid)
        link.setup_signing(self.mav, self.cfg.signing_key)
        self.intake = VehicleIntake(self.mav, self.counters)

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
        # ('torque', controls(4,)) | ('rate', rates(3,), thrust) | ('attitude', angles(3,), thrust)
        self.setpoint = None
        self.setpoint_t = -math.inf     # sim time of the last accepted setpoint
        self.stream_start_t = None      # sim time the current setpoint stream began
        self.setpoint_stamp_us = -1     # stamp carried by the last setpoint (lockstep release)
        self.last_att_us = -1           # stamp of the last ATTITUDE sent
        self.yaw_hold = 0.0
        self.applied = np.zeros(3)
        self.max_abs_torque = 0.0
        self.events = []                # (sim t, text) of mode changes and failsafes
        self.landed_state = self.d.MAV_LANDED_STATE_ON_GROUND
        self.land_t = None              # sim time LAND began
        self.params = ParamTable(self)
        self.missions = {}              # mission_type -> list of MISSION_ITEM_INT
        self._upload = None             # (mission_type, count, items, peer sysid, compid)
        self._stop = threading.Event()
        self._thread = None
        self._last_heartbeat = -math.inf
        self._lockstep_live = False
        self._sp_count = 0              # setpoints accepted (lockstep resumes only on a new one)
        self._sp_at_timeout = -1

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
                    'landed_state': self.landed_state,
                    'angles': np.array(self.plant.angles),
                    'body_rates': np.array(self.plant.body_rates)}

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
                if self._stop.is_set():
                    break
                self.counters.inc('lockstep_timeouts')
                self._leave_lockstep()
                next_tick = time.monotonic()
            now = time.monotonic()
            self._poll(max(0.0, min(next_tick - now, 0.05)))
            now = time.monotonic()
            if now - self._last_heartbeat >= 1.0:
                self._send_heartbeat()
            steps = 0
            while next_tick <= now and steps < 50 \
                    and not (self.cfg.lockstep and self._lockstep_live):
                self._step()
                next_tick += self.dt
                steps += 1
            if now - next_tick > 0.1:      # stalled (machine busy): re-anchor instead of racing
                self.counters.inc('overruns')
                next_tick = now

    def _leave_lockstep(self):
        """Free-run until a new setpoint arrives (lockstep resumes on it)."""
        self._lockstep_live = False
        self._sp_at_timeout = self._sp_count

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
            self._check_landing()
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
                if self.cfg.lockstep and self.setpoint is not None \
                        and self._sp_count > self._sp_at_timeout \
                        and self.t - self.setpoint_t <= self.cfg.lockstep_timeout:
                    self._lockstep_live = True
            elif name == 'ATTITUDE_QUATERNION':
                q, w = m.quaternion, m.body_rates
                self.mav.attitude_quaternion_send(ms, q[0], q[1], q[2], q[3], w[0], w[1], w[2])
            elif name == 'HIGHRES_IMU':
                acc, w = m.accel, m.body_rates
                self.mav.highres_imu_send(t_us, acc[0], acc[1], acc[2], w[0], w[1], w[2],
                                          0.2, 0.0, 0.4, 1013.25, 0.0, 0.0, 25.0, 0x3F)
            elif name == 'SYS_STATUS':
                # 3D gyro, accel, mag, abs/diff pressure, GPS present, enabled and healthy; the
                # pre-arm check bit (MAVSDK's "armable"): PX4 sets it in the health word only,
                # ArduPilot in all three.
                sensors = 0x3F
                prearm = self.d.MAV_SYS_STATUS_PREARM_CHECK if self.cfg.prearm_ok else 0
                words = (sensors, sensors, sensors | prearm) if self.flavour == 'px4' else \
                    (sensors | prearm, sensors | prearm, sensors | prearm)
                self.mav.sys_status_send(*words, 250, 12600, 500, 90, 0, 0, 0, 0, 0, 0)
            elif name == 'GLOBAL_POSITION_INT':
                # Attitude-only plant: at home on the ground, at the take-off altitude in the air
                lat, lon, alt = HOME
                rel = 0.0 if self.landed_state == self.d.MAV_LANDED_STATE_ON_GROUND \
                    else self.cfg.takeoff_alt
                psi = float(m.angles[2]) % (2 * math.pi)
                self.mav.global_position_int_send(ms, int(lat * 1e7), int(lon * 1e7),
                                                  int((alt + rel) * 1000), int(rel * 1000),
                                                  0, 0, 0, int(math.degrees(psi) * 100) % 36000)
            elif name == 'EXTENDED_SYS_STATE':
                self.mav.extended_sys_state_send(self.d.MAV_VTOL_STATE_UNDEFINED,
                                                 self.landed_state)
            elif name == 'HOME_POSITION':
                lat, lon, alt = HOME
                self.mav.home_position_send(int(lat * 1e7), int(lon * 1e7), int(alt * 1000),
                                            0.0, 0.0, 0.0,
                                            [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, t_us)

    def _send_heartbeat(self):
        self._last_heartbeat = time.monotonic()
        d = self.d
        base = d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= d.MAV_MODE_FLAG_SAFETY_ARMED
        autopilot = d.MAV_AUTOPILOT_ARDUPILOTMEGA if self.flavour == 'ardupilot' \
            else d.MAV_AUTOPILOT_PX4
        status = d.MAV_STATE_ACTIVE if self.armed else d.MAV_STATE_STANDBY
        with self.lock:
            self.mav.heartbeat_send(d.MAV_TYPE_QUADROTOR, autopilot, base,
                                    self.custom_mode, status)
            # The landed state with every heartbeat too: it changes with arm, land and disarm.
            self.mav.extended_sys_state_send(d.MAV_VTOL_STATE_UNDEFINED, self.landed_state)

    # ---------------------------------------------------------------- incoming
    def _targets_me(self, m) -> bool:
        ts = getattr(m, 'target_system', 0)
        tc = getattr(m, 'target_component', 0)
        return ts in (0, self.cfg.sysid) and tc in (0, self.cfg.compid)

    def _handle(self, m):
        t = m.get_type()
        if hasattr(m, 'target_system') and t != 'FILE_TRANSFER_PROTOCOL':
            if not self._targets_me(m):
                self.counters.inc('wrong_target')
                return
        h = self._HANDLERS.get(t)
        if h is None:
            self.counters.inc('messages_ignored')   # e.g. a GCS HEARTBEAT: nothing to do
            return
        h(self, m)

    def _on_command_long(self, m):
        self._command(m, m.command,
                      (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7))

    def _on_command_int(self, m):
        self._command(m, m.command,
                      (m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z))

    def _on_actuator_target(self, m):
        if m.group_mlx != 0:
            self.counters.inc('setpoints_ignored')
            return
        controls = np.clip(np.asarray(m.controls[:4], float), -1.0, 1.0)
        self._accept_setpoint(('torque', controls), m.time_usec, 'setpoints_torque')

    def _on_attitude_target(self, m):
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

    # ---------------------------------------------------------------- parameter protocol
    def _send_param(self, i, p, dest=None):
        name = p.name.encode()
        self.mav.param_value_send(name, self.params.encode(p), p.ptype, len(self.params.params), i)
        self.counters.inc('params_sent')

    def _on_param_request_list(self, m):
        with self.lock:
            for i, p in enumerate(self.params.params):
                self._send_param(i, p)

    def _on_param_request_read(self, m):
        name = _text(m.param_id)
        with self.lock:
            hit = self.params.lookup(name, int(m.param_index))
            if hit is None:
                self.counters.inc('param_unknown')
                self._event(f'param {name or m.param_index}: no such parameter')
                return
            self._send_param(*hit)

    def _on_param_set(self, m):
        name = _text(m.param_id)
        with self.lock:
            try:
                i, p = self.params.set(name, float(m.param_value), int(m.param_type))
                self.counters.inc('param_set')
            except ValueError as exc:
                hit = self.params.lookup(name)
                self.counters.inc('param_unknown' if hit is None else 'param_rejected')
                self._event(f'PARAM_SET refused: {exc}')
                if hit is None:
                    return
                i, p = hit           # answer with the unchanged value, as the protocol asks
            self._send_param(i, p)

    # ---------------------------------------------------------------- mission protocol
    def _on_mission_request_list(self, m):
        items = self.missions.get(int(m.mission_type), [])
        self.mav.mission_count_send(m.get_srcSystem(), m.get_srcComponent(), len(items),
                                    m.mission_type)

    def _on_mission_request(self, m):
        items = self.missions.get(int(m.mission_type), [])
        seq = int(m.seq)
        if seq >= len(items):
            self.counters.inc('mission_errors')
            self.mav.mission_ack_send(m.get_srcSystem(), m.get_srcComponent(),
                                      self.d.MAV_MISSION_INVALID_SEQUENCE,
                                      m.mission_type)
            return
        it = items[seq]
        self.mav.mission_item_int_send(m.get_srcSystem(), m.get_srcComponent(), seq, it.frame,
                                       it.command,
                                       it.current, it.autocontinue, it.param1, it.param2,
                                       it.param3, it.param4,
                                       it.x, it.y, it.z, it.mission_type)

    def _on_mission_count(self, m):
        n, mt = int(m.count), int(m.mission_type)
        if n == 0:
            self.missions[mt] = []
            self._upload = None
            self.mav.mission_ack_send(m.get_srcSystem(), m.get_srcComponent(),
                                      self.d.MAV_MISSION_ACCEPTED, mt)
            return
        self._upload = (mt, n, [], m.get_srcSystem(), m.get_srcComponent())
        self.mav.mission_request_int_send(m.get_srcSystem(), m.get_srcComponent(), 0, mt)

    def _on_mission_item(self, m):
        up = self._upload
        if up is None or int(m.mission_type) != up[0]:
            self.counters.inc('mission_errors')
            self.mav.mission_ack_send(m.get_srcSystem(), m.get_srcComponent(),
                                      self.d.MAV_MISSION_DENIED,
                                      m.mission_type)
            return
        mt, n, items, sysid, compid = up
        if int(m.seq) != len(items):     # out of order: ask again for the one we need
            self.counters.inc('mission_errors')
            self.mav.mission_request_int_send(sysid, compid, len(items), mt)
            return
        if m.get_type() == 'MISSION_ITEM':   # float lat/lon: store as MISSION_ITEM_INT
            m = self.d.MAVLink_mission_item_int_message(
                m.target_system, m.target_component, m.seq, m.frame, m.command, m.current,
                m.autocontinue,
                m.param1, m.param2, m.param3, m.param4, int(round(m.x * 1e7)),
                int(round(m.y * 1e7)), m.z, mt)
        items.append(m)
        self.counters.inc('mission_items')
        if len(items) < n:
            self.mav.mission_request_int_send(sysid, compid, len(items), mt)
        else:
            self.missions[mt] = items
            self._upload = None
            self.mav.mission_ack_send(sysid, compid, self.d.MAV_MISSION_ACCEPTED, mt)

    def _on_mission_clear_all(self, m):
        self.missions[int(m.mission_type)] = []
        self.mav.mission_ack_send(m.get_srcSystem(), m.get_srcComponent(),
                                  self.d.MAV_MISSION_ACCEPTED,
                                  m.mission_type)

    def _on_mission_ack(self, m):
        pass   # the end of a download: nothing to do

    # ---------------------------------------------------------------- other protocols
    def _on_timesync(self, m):
        self.counters.inc('timesync')
        if m.tc1 == 0:     # a request: answer with our clock (ns), echoing theirs
            self.mav.timesync_send(time.monotonic_ns(), m.ts1)

    def _on_set_mode(self, m):
        """The SET_MODE message (deprecated by DO_SET_MODE but still sent by ground stations)."""
        self.counters.inc('set_mode_msg')
        cm = int(m.custom_mode)
        p = (float(m.base_mode), float(cm), 0.0) if self.flavour == 'ardupilot' else \
            (float(m.base_mode), float(link.px4_main_mode(cm)), float((cm >> 24) & 0xFF))
        with self.lock:
            result = self._do_set_mode(p)
        if self.flavour == 'ardupilot':   # ArduPilot acknowledges SET_MODE with the message id
            self._ack(m, self.d.MAVLINK_MSG_ID_SET_MODE, result)

    def _on_ftp(self, m):
        """No file system: NAK every request so clients fall back (e.g. to PARAM_REQUEST_LIST)."""
        if m.target_system not in (0, self.cfg.sysid):
            self.counters.inc('wrong_target')
            return
        req = bytes(m.payload)
        opcode = req[3]
        if opcode in (FTP_NAK, 128):     # a reply, not a request
            return
        self.counters.inc('ftp_nak')
        seq = (int.from_bytes(req[0:2], 'little') + 1) & 0xFFFF
        err = FTP_ERR_FILE_NOT_FOUND if opcode in (3, 4, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16) \
            else FTP_ERR_UNKNOWN_COMMAND
        out = bytearray(251)
        out[0:2] = seq.to_bytes(2, 'little')
        out[2], out[3], out[4], out[5] = req[2], FTP_NAK, 1, opcode
        out[12] = err
        self.mav.file_transfer_protocol_send(0, m.get_srcSystem(), m.get_srcComponent(), list(out))

    _HANDLERS = {}

    def _accept_setpoint(self, sp, stamp_us, counter):
        with self.lock:
            if self.flavour == 'ardupilot' and not link.is_offboard(self.flavour,
                                                                    self.custom_mode):
                # ArduPilot drops attitude targets outside GUIDED silently.
                self.counters.inc('setpoints_outside_offboard')
                return
            self.counters.inc(counter)
            if self.stream_start_t is None or self.t - self.setpoint_t > self.cfg.setpoint_timeout:
                self.stream_start_t = self.t
            self.setpoint = sp
            self.setpoint_t = self.t
            self.setpoint_stamp_us = int(stamp_us)
            self._sp_count += 1

    def _ack(self, m, command, result):
        self.mav.command_ack_send(command, result, 0, 0, m.get_srcSystem(), m.get_srcComponent())

    def _command(self, m, cmd, p):
        d = self.d
        self.counters.inc('commands')
        with self.lock:
            result = self._run_command(m, cmd, p)
            if result is not None:
                self._ack(m, cmd, result)
                if result == d.MAV_RESULT_DENIED:
                    self.counters.inc('command_invalid')
            if cmd in (d.MAV_CMD_COMPONENT_ARM_DISARM, d.MAV_CMD_DO_SET_MODE, d.MAV_CMD_NAV_LAND,
                       d.MAV_CMD_NAV_TAKEOFF):
                self._send_heartbeat()

    def _run_command(self, m, cmd, p):
        """Execute one command; returns the MAV_RESULT to acknowledge with (None: acknowledged
        already). NaN in a param means "unused": a required param that is NaN is DENIED."""
        d = self.d
        if cmd == d.MAV_CMD_COMPONENT_ARM_DISARM:
            if not math.isfinite(p[0]):
                return d.MAV_RESULT_DENIED
            arm = p[0] >= 0.5
            if arm and not self.armed and not self.cfg.prearm_ok:
                self._event('Arming denied: pre-arm checks failing')
                return d.MAV_RESULT_DENIED
            if arm and not self.armed:
                self.rate_ctl.reset()
                self.yaw_hold = float(self.plant.angles[2])
                # attitude-only plant: airborne when armed
                self.landed_state = d.MAV_LANDED_STATE_IN_AIR
                self.land_t = None
                self._event('armed')
            elif not arm and self.armed:
                self.landed_state = d.MAV_LANDED_STATE_ON_GROUND
                self.land_t = None
                self._leave_lockstep()
                self._event('disarmed')
            self.armed = arm
            return d.MAV_RESULT_ACCEPTED
        if cmd == d.MAV_CMD_DO_SET_MODE:
            if not (math.isfinite(p[0]) and math.isfinite(p[1])):
                return d.MAV_RESULT_DENIED
            return self._do_set_mode((p[0], p[1], p[2] if math.isfinite(p[2]) else 0.0))
        if cmd == d.MAV_CMD_NAV_LAND:
            return self._start_land()
        if cmd == d.MAV_CMD_NAV_TAKEOFF:
            if not self.armed:
                return d.MAV_RESULT_TEMPORARILY_REJECTED
            if self.flavour == 'ardupilot' and math.isfinite(p[6]) and 0.5 <= p[6] <= 100.0:
                self.cfg.takeoff_alt = float(p[6])   # ArduCopter: param7 = m above home
            elif self.flavour == 'px4' and math.isfinite(p[6]) \
                    and 0.5 <= p[6] - HOME[2] <= 100.0:
                self.cfg.takeoff_alt = float(p[6]) - HOME[2]   # PX4: param7 = m AMSL
            self._event('takeoff (attitude-only plant: in the air)')
            return d.MAV_RESULT_ACCEPTED
        if cmd == d.MAV_CMD_SET_MESSAGE_INTERVAL:
            if not (math.isfinite(p[0]) and math.isfinite(p[1])):
                return d.MAV_RESULT_DENIED
            return self._message_interval(int(p[0]), p[1])
        if cmd == d.MAV_CMD_GET_MESSAGE_INTERVAL:
            name = self._stream_name(int(p[0])) if math.isfinite(p[0]) else None
            if name is None:
                return d.MAV_RESULT_DENIED
            iv = self.intervals_us[name]
            self.mav.message_interval_send(int(p[0]), iv if iv > 0 else -1)
            return d.MAV_RESULT_ACCEPTED
        if cmd == d.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._ack(m, cmd, d.MAV_RESULT_ACCEPTED)
            self._send_autopilot_version()
            return None
        if cmd == d.MAV_CMD_REQUEST_MESSAGE:
            if not math.isfinite(p[0]):
                return d.MAV_RESULT_DENIED
            send = self._one_shot(int(p[0]))
            if send is None:
                return d.MAV_RESULT_UNSUPPORTED
            self._ack(m, cmd, d.MAV_RESULT_ACCEPTED)   # ACK first, then the message (as PX4)
            send()
            return None
        self.counters.inc('commands_unsupported')
        return d.MAV_RESULT_UNSUPPORTED

    def _one_shot(self, msgid):
        d = self.d
        if msgid == d.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return self._send_autopilot_version
        if msgid == d.MAVLINK_MSG_ID_HEARTBEAT:
            return self._send_heartbeat
        name = self._stream_name(msgid)
        if name is None:
            return None
        t_us = int(round(self.tick * self.dt * 1e6))
        return lambda: self._send_stream(name, t_us, self.plant.measure())

    def _start_land(self):
        d = self.d
        if not self.armed:
            return d.MAV_RESULT_TEMPORARILY_REJECTED
        self.landed_state = d.MAV_LANDED_STATE_LANDING
        self.land_t = self.t
        self.yaw_hold = float(self.plant.angles[2])
        mode = link.APM_LAND if self.flavour == 'ardupilot' else \
            link.px4_custom_mode(link.PX4_MAIN_AUTO, link.PX4_SUB_AUTO_LAND)
        self._set_mode(mode, f'mode {link.mode_name(self.flavour, mode)}: landing')
        return d.MAV_RESULT_ACCEPTED

    def _check_landing(self):
        if self.land_t is not None and self.armed and self.t - self.land_t >= self.cfg.land_time:
            self.land_t = None
            self.landed_state = self.d.MAV_LANDED_STATE_ON_GROUND
            self.armed = False
            self._event('landed: disarmed')
            self._send_heartbeat()

    def _do_set_mode(self, p) -> int:
        d = self.d
        if not (int(p[0]) & d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED):
            return d.MAV_RESULT_UNSUPPORTED
        if self.flavour == 'ardupilot':
            mode = int(p[1])
            if mode == link.APM_LAND:
                return self._start_land()
            if mode not in (link.APM_STABILIZE, link.APM_GUIDED, link.APM_LOITER,
                            link.APM_GUIDED_NOGPS):
                return d.MAV_RESULT_UNSUPPORTED
            self.land_t = None
            if self.armed:
                self.landed_state = d.MAV_LANDED_STATE_IN_AIR
            self.yaw_hold = float(self.plant.angles[2])
            self._set_mode(mode, f'mode {link.mode_name(self.flavour, mode)}')
            return d.MAV_RESULT_ACCEPTED
        main, sub = int(p[1]), int(p[2])
        if main not in (1, 2, 3, 4, 5, 6, 7):
            return d.MAV_RESULT_UNSUPPORTED
        if main == link.PX4_MAIN_AUTO and sub == link.PX4_SUB_AUTO_LAND:
            return self._start_land()
        if main == link.PX4_MAIN_OFFBOARD:
            streaming = (self.stream_start_t is not None and
                         self.t - self.setpoint_t <= self.cfg.setpoint_timeout and
                         self.t - self.stream_start_t >= self.cfg.offboard_prestream - 1e-9)
            if not streaming:
                self.counters.inc('offboard_refused')
                self._event('OFFBOARD refused: setpoints have not streamed for '
                            f'{self.cfg.offboard_prestream:g} s' if self.cfg.offboard_prestream
                            else 'OFFBOARD refused: no setpoint stream')
                return d.MAV_RESULT_TEMPORARILY_REJECTED
            sub = 0
        if main == link.PX4_MAIN_AUTO and sub == 0:
            sub = link.PX4_SUB_AUTO_LOITER
        self.land_t = None
        if self.armed:
            self.landed_state = d.MAV_LANDED_STATE_IN_AIR
        self.yaw_hold = float(self.plant.angles[2])
        self._set_mode(link.px4_custom_mode(main, sub),
                       f'mode {link.mode_name("px4", link.px4_custom_mode(main, sub))}')
        return d.MAV_RESULT_ACCEPTED

    def _set_mode(self, custom_mode, text):
        self.custom_mode = custom_mode
        if not link.is_offboard(self.flavour, custom_mode):
            self._leave_lockstep()      # no setpoints expected now: run in real time
        self._event(text)
        self._send_heartbeat()

    def _event(self, text):
        self.events.append((self.t, text))
        self._text_id = (getattr(self, '_text_id', 0) % 0xFFFF) + 1
        try:
            for chunk_seq, chunk in link.statustext_chunks(text, self._text_id):
                self.mav.statustext_send(self.d.MAV_SEVERITY_INFO, chunk, self._text_id
                                         if chunk_seq is not None else 0, chunk_seq or 0)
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
            self._set_rate(name,
                           DEFAULT_RATES[name] if name not in self.cfg.rates
                           else self.cfg.rates[name])
        elif interval > 0:
            self.intervals_us[name] = max(int(self.dt * 1e6), int(interval))
        else:
            return d.MAV_RESULT_DENIED
        self._next_due[name] = int(round(self.tick * self.dt * 1e6))
        return d.MAV_RESULT_ACCEPTED

    def _send_autopilot_version(self):
        d = self.d
        # No MAV_PROTOCOL_CAPABILITY_FTP: clients then use PARAM_REQUEST_LIST and plain missions.
        caps = (d.MAV_PROTOCOL_CAPABILITY_MAVLINK2 |
                d.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET |
                d.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | d.MAV_PROTOCOL_CAPABILITY_MISSION_INT |
                (d.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE if self.flavour == 'px4'
                 else d.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST))
        version = (1 << 24) | (13 << 16) | (0 << 8) | 255 if self.flavour == 'px4' \
            else (4 << 24) | (5 << 16) | 255
        self.mav.autopilot_version_send(caps, version, 0, 0, 1, b'\x00' * 8, b'\x00' * 8,
                                        b'\x00' * 8,
                                        0, 0, 0x464F434F4E54524F, [0] * 18)


def _text(raw) -> str:
    """A char[] field as text (pymavlink may hand back str or bytes, NUL-padded)."""
    if isinstance(raw, bytes):
        raw = raw.decode('utf-8', 'replace')
    return raw.split('\x00', 1)[0]


SitlVehicle._HANDLERS = {
    'COMMAND_LONG': SitlVehicle._on_command_long, 'COMMAND_INT': SitlVehicle._on_command_int,
    'SET_ACTUATOR_CONTROL_TARGET': SitlVehicle._on_actuator_target,
    'SET_ATTITUDE_TARGET': SitlVehicle._on_attitude_target,
    'PARAM_REQUEST_LIST': SitlVehicle._on_param_request_list,
    'PARAM_REQUEST_READ': SitlVehicle._on_param_request_read,
    'PARAM_SET': SitlVehicle._on_param_set,
    'MISSION_REQUEST_LIST': SitlVehicle._on_mission_request_list,
    'MISSION_REQUEST_INT': SitlVehicle._on_mission_request,
    'MISSION_REQUEST': SitlVehicle._on_mission_request,
    'MISSION_COUNT': SitlVehicle._on_mission_count,
    'MISSION_ITEM_INT': SitlVehicle._on_mission_item,
    'MISSION_ITEM': SitlVehicle._on_mission_item,
    'MISSION_CLEAR_ALL': SitlVehicle._on_mission_clear_all,
    'MISSION_ACK': SitlVehicle._on_mission_ack, 'TIMESYNC': SitlVehicle._on_timesync,
    'SET_MODE': SitlVehicle._on_set_mode, 'FILE_TRANSFER_PROTOCOL': SitlVehicle._on_ftp,
}
