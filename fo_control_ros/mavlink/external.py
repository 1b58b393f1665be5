"""A complete flight against an external autopilot (ArduCopter or PX4, real or SITL) over MAVLink,
with the controller hosted on the bridge core as in the loopback flight (flight.ControllerHost).

    1. heartbeat; streams (ATTITUDE required; IMU, landed state, altitude optional)
    2. wait until SYS_STATUS says the pre-arm checks pass (MAVSDK's "armable")
    3. take off under the autopilot's own altitude control: ArduCopter GUIDED + NAV_TAKEOFF,
       PX4 NAV_TAKEOFF (AUTO.TAKEOFF); wait for the altitude; hover
    4. attitude mode with the body-rate path (SET_ATTITUDE_TARGET, attitude ignored):
       ArduCopter GUIDED_NOGPS, PX4 OFFBOARD after a neutral pre-stream. The thrust sent means
       what the flavour says it means: ArduCopter (GUID_OPTIONS bit 3 clear) reads it as a climb
       rate, 0.5 = hold altitude; with bit 3 set, or on PX4, it is collective thrust and the
       autopilot's hover thrust (MOT_THST_HOVER / MPC_THR_HOVER) is sent.
       Controller and reference reset at the switch; yaw reference relative to the heading then.
    5. fly the scenario's references; any mode change / disarm / touchdown ends it
       (frozen, neutral)
    6. leave through a mode that holds (GUIDED / AUTO.LOITER), land, disarm only on the ground.

Body-rate setpoints are clipped to `max_body_rate` (default 3.8, 3.8, 0.5 rad/s): ArduCopter's yaw
follows a rate target with a lag of a few tenths of a second (yaw acceleration limit,
attitude-target shaping), and against the 3.5 rad/s clip of the built-in vehicle the adaptive yaw
loop limit-cycles there (yaw RMS 1.5-1.7 rad measured); 0.5 rad/s bounds that cycle (0.18 rad).

Torque mode (SET_ACTUATOR_CONTROL_TARGET) is not offered here: current PX4 releases do not accept
it over MAVLink and ArduPilot never did; body rates are the path for real autopilots.
"""
import math
import time

import numpy as np

from . import link
from .bridge import BridgeConfig, BridgeCore, CommandFailed
from .flight import ControllerHost, finish, hold_mode, request_streams, set_mode_confirmed, \
    takeoff, wait_until


class FlightLog:
    """Attitude and altitude of every ATTITUDE sample over the whole flight (all phases)."""

    def __init__(self, bridge):
        self.bridge = bridge
        self.phase = 'connect'
        # (monotonic t, phase, roll, pitch, yaw, relative_alt, landed_state, local altitude up)
        self.rows = []

    def on_attitude(self, s):
        b = self.bridge
        h = b.vertical.h
        self.rows.append((s.received, self.phase, *s.angles,
                          b.relative_alt if b.relative_alt is not None else math.nan,
                          b.landed_state if b.landed_state is not None else -1,
                          h if h is not None else math.nan))

    def phase_rows(self, phase):
        return [r for r in self.rows if r[1] == phase]


def _thrust(bridge, log):
    """(neutral thrust, altitude-hold mode) for the attitude mode, as the flavour defines the
    thrust field; the hold (vertical.py) runs on LOCAL_POSITION_NED around that thrust."""
    if bridge.cfg.flavour == 'ardupilot':
        opts = bridge.read_param('GUID_OPTIONS')
        if opts is None or not int(opts) & 8:
            log('thrust 0.5: ArduCopter GUIDED_NOGPS reads thrust as a climb rate (GUID_OPTIONS '
                f'bit 3 clear{"" if opts is not None else ", GUID_OPTIONS not reported"}): 0.5 '
                'holds the climb rate at 0, the altitude loop corrects the drift')
            return 0.5, 'climb_rate'
        hover = bridge.read_param('MOT_THST_HOVER')
        if hover is None:
            raise CommandFailed(
                'GUID_OPTIONS bit 3 (thrust as throttle) set but MOT_THST_HOVER unreadable')
        log(f'thrust around {hover:.3f}: raw throttle (GUID_OPTIONS bit 3), MOT_THST_HOVER, '
            'altitude hold')
        return float(hover), 'thrust'
    hover = bridge.read_param('MPC_THR_HOVER')
    if hover is None:
        log('MPC_THR_HOVER not reported: thrust around 0.5, altitude hold')
        return 0.5, 'thrust'
    log(f'thrust around {hover:.3f}: PX4 collective thrust at hover (MPC_THR_HOVER), altitude '
        'hold')
    return float(hover), 'thrust'


def _airborne(bridge) -> bool:
    """Armed and in the air at connection (a companion restarted during a flight)."""
    if not bridge.armed:
        return False
    if bridge.landed_state is not None:
        return bridge.landed_state != bridge.d.MAV_LANDED_STATE_ON_GROUND
    return bridge.relative_alt is not None and bridge.relative_alt > 0.5


def fly_external(connection, flavour, scenario, controller, rate=250.0, takeoff_alt=5.0,
                 duration=None,
                 hover_time=2.0, health_timeout=180.0, log=print, bridge_overrides=None,
                 tilt_limit=0.8,
                 autopilot_params=None, max_body_rate=(3.8, 3.8, 0.5), target_system=1,
                 airborne='land', error_limit=1.0, interrupted=None):
    """Fly `scenario` with `controller` (built with dt = 1/rate, body-rate output) on the autopilot
    at `connection`. Returns (FlightResult, summary dict).

    Found armed in the air (a restarted companion): `airborne` 'resume' takes over from the air
    (hold, then the attitude phase, no take-off), 'land' holds and lands. KeyboardInterrupt (the
    CLI turns SIGTERM into one too) at any point: neutral setpoints, the autopilot's hold mode,
    land, disarm on the ground; summary['interrupted'] says so. `interrupted` (a
    threading.Event) set by the caller does the same."""
    if airborne not in ('resume', 'land'):
        raise ValueError(f"airborne: expected 'resume' or 'land', got {airborne!r}")
    duration = float(scenario.duration if duration is None else duration)
    from fo_control_ros.models.reference import ReferenceModel
    opts = dict(connection=connection, flavour=flavour, output_mode='body_rate',
                setpoint_rate=rate,
                stream_rates={'ATTITUDE': rate, 'HIGHRES_IMU': 50.0, 'SYS_STATUS': 2.0,
                              'EXTENDED_SYS_STATE': 5.0,
                              'GLOBAL_POSITION_INT': 10.0, 'LOCAL_POSITION_NED': 50.0},
                target_system=int(target_system),
                output_timeout=0.1, command_timeout=1.0, heartbeat_timeout=5.0,
                max_body_rate=tuple(float(x) for x in max_body_rate))
    opts.update(bridge_overrides or {})
    bridge = BridgeCore(BridgeConfig(**opts))
    flog = FlightLog(bridge)
    host = ControllerHost(bridge, controller, ReferenceModel(1.0 / rate), scenario.setpoint,
                          duration, 1.0 / rate,
                          yaw_relative=True, tilt_limit=tilt_limit, error_limit=error_limit)

    def on_attitude(s):
        flog.on_attitude(s)
        host.on_attitude(s)
    bridge.on_attitude = on_attitude
    times = {}
    t0 = time.monotonic()
    bridge.start()
    ok_end = False
    cut = ''          # why the flight was cut short by the user or the start state
    failed = None
    try:
        if not bridge.wait_heartbeat(60):
            raise CommandFailed(f'no autopilot heartbeat on {connection} within 60 s')
        log(f'heartbeat: autopilot {bridge.autopilot}, mode {bridge.mode}')
        request_streams(bridge, log)
        if bridge.armed:     # in the air? the landed state (or altitude) tells
            t_w = time.monotonic() + 3.0
            while bridge.landed_state is None and bridge.relative_alt is None \
                    and time.monotonic() < t_w:
                time.sleep(0.05)
        in_air = _airborne(bridge)
        if not in_air:
            wait_until(lambda: bridge.armable, health_timeout, 'pre-arm checks (SYS_STATUS)')
            times['armable_s'] = time.monotonic() - t0
            log(f'armable after {times["armable_s"]:.1f} s')
        for name, value in (autopilot_params or {}).items():
            log(f'autopilot parameter {name} = {bridge.set_param(name, value):g}')
        bridge.cfg.thrust, hold = _thrust(bridge, log)
        bridge.vertical.configure(bridge.cfg.thrust, hold)
        times['armed_s'] = None

        flog.phase = 'takeoff'
        if in_air:
            log(f'vehicle armed in the air at start ({bridge.mode}, landed state '
                f'{bridge.landed_state_name}): '
                + ('taking over from the air, no take-off' if airborne == 'resume'
                   else 'holding, then landing (--airborne resume takes over instead)'))
            set_mode_confirmed(bridge, hold_mode(flavour))
            if airborne == 'land':
                cut = 'found airborne at start: landed without flying (--airborne land)'
                raise _Stop
            times['takeoff_s'] = 0.0
        else:
            # Take-off under the autopilot's altitude control.
            t_arm = time.monotonic()
            to = takeoff(bridge, takeoff_alt, arm_timeout=health_timeout, log=log)
            takeoff_alt = to['altitude']
            times['armed_s'] = t_arm - t0 + to['arm_s']
            times['takeoff_s'] = to['climb_s']
        flog.phase = 'hover'
        _sleep(hover_time, interrupted)
        times['hover_s'] = float(hover_time)

        # Attitude mode, body rates.
        flog.phase = 'switch'
        if flavour == 'ardupilot':
            set_mode_confirmed(bridge, bridge.cfg.ardupilot_offboard_mode)
            bridge.start_streaming('neutral')
            time.sleep(0.3)
        else:
            bridge.start_streaming('neutral')
            time.sleep(1.2)
            set_mode_confirmed(bridge, link.px4_custom_mode(link.PX4_MAIN_OFFBOARD))
        log(f'attitude mode {bridge.mode}: controller on, references for {duration:g} s')
        flog.phase = 'attitude'
        bridge.start_streaming('controller')
        host.active = True
        t_att = time.monotonic()
        t_end = t_att + duration * 3 + 30
        while not host.done.wait(0.05) and time.monotonic() < t_end:
            if interrupted is not None and interrupted.is_set():
                raise KeyboardInterrupt
        host.active = False
        times['attitude_s'] = time.monotonic() - t_att
        if host.disengaged:
            log(host.disengaged)
    except CommandFailed as exc:
        failed = exc
        log(f'{exc}: the vehicle is held and landed if it is armed')
    except (KeyboardInterrupt, _Stop) as exc:
        host.active = False
        host.done.set()
        if isinstance(exc, KeyboardInterrupt):
            cut = f'interrupted in phase {flog.phase}'
            log(f'{cut}: handing the vehicle to the autopilot\'s hold, then landing')
        if 'attitude_s' not in times and 't_att' in locals():
            times['attitude_s'] = time.monotonic() - t_att
    try:
        if bridge.link_up and (bridge.armed or flog.phase != 'connect'):
            flog.phase = 'land'
            t_land = time.monotonic()
            ok_end = finish(bridge, log=log)
            times['land_s'] = time.monotonic() - t_land
    except KeyboardInterrupt:
        log(f'interrupted again: vehicle left in {bridge.mode} (the autopilot holds)')
    finally:
        bridge.close()
    if failed is not None:
        raise failed
    res = host.result(bridge_state=bridge.state(), name=f'{flavour}_external')
    att = flog.phase_rows('attitude')
    tilt = max((max(abs(r[2]), abs(r[3])) for r in flog.rows), default=math.nan)
    tilt_att = max((max(abs(r[2]), abs(r[3])) for r in att), default=0.0)
    alts = np.array([r[5] for r in att], float)
    local = np.array([r[7] for r in att], float)
    local = local[np.isfinite(local)]
    alt_range = [float(local.min() - local[0]), float(local.max() - local[0])] if len(local) \
        else [math.nan, math.nan]
    ground = sum(1 for a, b in zip(att, att[1:]) if b[6] == 1 and a[6] != 1)
    # between take-off and LAND: hover, switch and attitude phases
    air = [r for r in flog.rows if r[1] in ('hover', 'switch', 'attitude')]
    on_ground_air = sum(1 for r in air if r[6] == 1)
    air_alts = np.array([r[5] for r in air], float)
    sel = res.t >= scenario.t_from if len(res.t) else np.array([], bool)
    err = (res.x_m[sel, 0:3] - res.angles[sel]) if sel.any() else np.zeros((0, 3))
    per_axis = np.sqrt(np.mean(err ** 2, axis=0)) if len(err) else np.full(3, math.nan)
    dt = np.diff(res.t)
    summary = {
        'times_s': {k: round(v, 2) for k, v in times.items() if v is not None},
        'samples': int(len(res.t)), 'flown_s': float(res.t[-1]) if len(res.t) else 0.0,
        'attitude_rate_hz': float(1.0 / np.median(dt)) if len(dt) else math.nan,
        'rms_rad': [float(x) for x in per_axis],
        'rms_total_rad': float(np.sqrt(np.mean(err ** 2))) if len(err) else math.nan,
        'max_tilt_rad': float(tilt),
        'min_alt_attitude_m': float(np.nanmin(alts)) if np.isfinite(alts).any() else math.nan,
        'ground_contacts_attitude': int(ground), 'disarmed_on_ground': bool(ok_end),
        'on_ground_samples_airborne': int(on_ground_air),
        'min_alt_airborne_m': float(np.nanmin(air_alts)) if np.isfinite(air_alts).any()
        else math.nan,
        'max_abs_roll_pitch_rad': [
            float(max((abs(r[k]) for r in flog.rows), default=math.nan)) for k in (2, 3)],
        'end_state': {'armed': bridge.armed, 'mode': bridge.mode,
                      'landed_state': bridge.landed_state_name,
                      'relative_alt_m': bridge.relative_alt},
        'disengaged': host.disengaged, 'held_samples': host.held, 'interrupted': cut,
        'max_tilt_attitude_rad': float(tilt_att),
        # local altitude (LOCAL_POSITION_NED, m up) over the attitude phase, relative to its start
        'alt_range_attitude_m': alt_range,
        'altitude_hold': bridge.vertical.mode if bridge.vertical.h is not None
        else 'off (no LOCAL_POSITION_NED)',
        'max_error_rad': float(np.max(np.abs(err))) if len(err) else math.nan,
        'latency_p99_ms': float(np.percentile(res.latency, 99) * 1e3) if len(res.latency)
        else math.nan,
        'setpoints_tx': bridge.counters['setpoints_tx'],
        'bad_datagrams': bridge.counters['bad_datagrams'],
        # ATTITUDE samples left out because a newer one was already waiting (a starved companion)
        'attitude_conflated': bridge.counters['attitude_conflated'],
        'accel_source': bridge.accel_source,
    }
    return res, summary


class _Stop(Exception):
    """End the flight early without an error (the vehicle is then held and landed)."""


def _sleep(seconds, interrupted):
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        if interrupted is not None and interrupted.is_set():
            raise KeyboardInterrupt
        time.sleep(min(0.05, max(0.0, t_end - time.monotonic())))


def verdict(s, tilt_bound=0.8, error_bound=1.0) -> str:
    """'' when the flight went as planned, else why not (the exit status is then nonzero)."""
    why = []
    if s.get('interrupted'):
        why.append(s['interrupted'])
    if s.get('disengaged'):
        why.append(f'attitude phase cut: {s["disengaged"]}')
    if s.get('max_tilt_attitude_rad', 0.0) > tilt_bound:
        why.append(f'tilt {s["max_tilt_attitude_rad"]:.2f} rad beyond {tilt_bound:g} rad')
    if s.get('max_error_rad', 0.0) > error_bound:
        why.append(f'attitude error {s["max_error_rad"]:.2f} rad beyond {error_bound:g} rad')
    if not s.get('samples', s.get('attitude_samples', 0)):
        why.append('no attitude-phase samples')
    if not s.get('disarmed_on_ground'):
        why.append('not disarmed on the ground')
    return '; '.join(why)


def phase_line(s, samples) -> str:
    """The attitude phase and its RMS, the opening of both flights' summary lines."""
    r = s['rms_rad']
    return (f'attitude phase {s["flown_s"]:.1f} s, {samples} samples at '
            f'{s["attitude_rate_hz"]:.0f} Hz; RMS (t >= t_from) roll {r[0]:.4f} pitch {r[1]:.4f} '
            f'yaw {r[2]:.4f} rad (total {s["rms_total_rad"]:.4f})')


def format_summary(s) -> str:
    return (phase_line(s, s['samples']) + '; max tilt '
            f'{s["max_tilt_rad"]:.3f} rad; min altitude {s["min_alt_attitude_m"]:.2f} m; ground '
            f'contacts {s["ground_contacts_attitude"]} (on-ground samples between take-off and '
            f'LAND {s.get("on_ground_samples_airborne", 0)}); disarmed on the ground '
            f'{s["disarmed_on_ground"]}; times {s["times_s"]}; latency p99 '
            f'{s["latency_p99_ms"]:.2f} ms; acceleration from {s["accel_source"]}; altitude '
            f'over the phase {s["alt_range_attitude_m"][0]:+.2f} .. '
            f'{s["alt_range_attitude_m"][1]:+.2f} m ({s["altitude_hold"]} hold)')
