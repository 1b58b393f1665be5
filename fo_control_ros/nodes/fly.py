"""Loopback flight over ROS: SITL vehicle + mavlink_bridge node + controller + reference_model +
recorder nodes, a process per node (the `fo-control up` machinery), real DDS between them.

All in lockstep: the SITL vehicle advances one ATTITUDE period when the setpoint answering its
last sample arrived; the bridge publishes /fo/attitude, /fo/imu (and /clock) stamped with flight
time k dt; the reference model and controller answer each stamp once; the bridge forwards the
torque command stamped t_k back as the vehicle's setpoint. The run is therefore the offline loop
computed by five programs over UDP and DDS. rclpy is imported only when a flight starts.
"""
import os
import time

from fo_control_ros import topics
from fo_control_ros.mavlink.vehicle import SitlVehicle, VehicleConfig


def _call(node, executor, client, value, timeout, check=None):
    """Call a Trigger (value None) or SetBool service and wait for its answer; check() runs
    between spins (it may raise to abandon the wait)."""
    from std_srvs.srv import SetBool, Trigger
    if not client.wait_for_service(timeout_sec=timeout):
        raise RuntimeError(f'service {client.srv_name} not available after {timeout:g} s')
    fut = client.call_async(Trigger.Request() if value is None else SetBool.Request(data=value))
    t_end = time.monotonic() + timeout
    while not fut.done() and time.monotonic() < t_end:
        executor.spin_once(timeout_sec=0.05)
        if check is not None:
            check()
    if not fut.done():
        raise RuntimeError(f'{client.srv_name}: no response in {timeout:g} s')
    res = fut.result()
    if not res.success:
        raise RuntimeError(f'{client.srv_name}({value}) failed: {res.message}')
    return res.message


def fly_ros(scenario, algorithm='asc', mode='torque', rate=1000.0, duration=None, bag_dir='bag',
            params_files=(), log=print, startup_timeout=90.0, log_dir=None):
    """Fly and record; returns (bag_dir, vehicle events, vehicle counters)."""
    import rclpy
    from fo_control_ros.nodes.mavlink_bridge import TOPIC_VEHICLE_STATE, STATE_QOS
    from fo_control_ros.nodes.suite import Suite, SuiteOptions
    from diagnostic_msgs.msg import DiagnosticArray
    from std_srvs.srv import SetBool, Trigger
    from fo_control_ros.mavlink.netutil import free_udp_port

    duration = float(scenario.duration if duration is None else duration)
    port = free_udp_port()
    plant = scenario.build_plant()
    # A generous lockstep wait: five processes on a loaded machine may each be descheduled for
    # seconds, and a vehicle that free-runs meanwhile is no longer lockstep (the loop then sees
    # a delay). The bridge's stale-output guard waits as long; the vehicle leaves lockstep at
    # once when the flight leaves OFFBOARD.
    wait_s = 30.0
    vehicle = SitlVehicle(plant,
                          VehicleConfig(remotes=[('127.0.0.1', port)], lockstep=True,
                                        lockstep_timeout=wait_s))
    bridge = {'connection': f'udpin:127.0.0.1:{port}', 'mode': 'lockstep', 'use_sim_time': False,
              'output_mode': mode, 'stream_rate_attitude': float(rate),
              'setpoint_rate': float(rate),
              'vehicle': scenario.vehicle.name, 'output_timeout': wait_s}
    opts = SuiteOptions(mode='lockstep', rate=rate, scenario=scenario.path or scenario.name,
                        algorithm=algorithm,
                        duration=duration, record=bag_dir, params_files=list(params_files),
                        overrides={'mavlink_bridge': bridge},
                        nodes=('mavlink_bridge', 'reference_model', 'controller'))
    suite = Suite(opts, log_dir=log_dir, quiet=log_dir is None)
    vehicle.start()
    # our own context: callers (tests, hosts) may have rclpy running
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('fo_fly_sitl', context=ctx)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    states = []
    node.create_subscription(DiagnosticArray, TOPIC_VEHICLE_STATE, states.append, STATE_QOS)
    arm = node.create_client(SetBool, '/mavlink_bridge/arm')
    offboard = node.create_client(SetBool, '/mavlink_bridge/offboard')
    land = node.create_client(Trigger, '/mavlink_bridge/land')
    try:
        suite.start()
        log(f'started {", ".join(f"{n} (pid {p.pid})" for n, p in suite.procs.items())}')

        def link_up():
            return states and any(
                kv.key == 'link_up' and kv.value == '1' for kv in states[-1].status[0].values)

        def ready():
            # controller + recorder subscribe to the attitude and to the reference (the reference
            # model follows /clock once both listen to it); the controller publishes torque
            return (link_up() and node.count_subscribers(topics.ATTITUDE.name) >= 2 and
                    node.count_subscribers(topics.REFERENCE.name) >= 2 and
                    node.count_publishers(topics.TORQUE.name) >= 1 and
                    node.count_publishers(topics.REFERENCE.name) >= 1)

        t_end = time.monotonic() + startup_timeout
        while not ready() and time.monotonic() < t_end:
            executor.spin_once(timeout_sec=0.1)
            ended = suite.poll()
            if ended:
                raise RuntimeError(f'node {ended[0]} exited with code {ended[1]} during start-up')
        if not ready():
            raise RuntimeError(f'suite not ready after {startup_timeout:g} s (link up: '
                               f'{bool(link_up())})')
        time.sleep(1.0)    # let DDS finish matching the lockstep (reliable) endpoints
        log(_call(node, executor, arm, True, 30))
        log(_call(node, executor, offboard, True, 60))
        t0 = vehicle.t
        t_end = time.monotonic() + duration * 30 + 60
        while vehicle.t - t0 < duration + 0.05 and time.monotonic() < t_end:
            executor.spin_once(timeout_sec=0.1)
            ended = suite.poll()
            if ended:
                raise RuntimeError(
                    f'node {ended[0]} exited with code {ended[1]} during the flight')
        log(f'flew {vehicle.t - t0:.2f} s of vehicle time; lockstep timeouts '
            f'{vehicle.counters["lockstep_timeouts"]}')
        log(_call(node, executor, offboard, False, 30))
        log(_call(node, executor, land, None, 60))      # hold, LAND, disarm on the ground
    finally:
        codes = suite.stop()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        vehicle.stop()
    bad = {n: c for n, c in codes.items() if c not in (0, -2)}
    if bad:
        log(f'warning: node exit codes {bad}')
    return os.path.abspath(bag_dir), list(vehicle.events), vehicle.counters.snapshot()


def fly_connected(opts, duration, t_from=0.0, hover_time=2.0, log=print, log_dir=None,
                  startup_timeout=120.0, takeoff_timeout=300.0, land_timeout=180.0,
                  stop_requested=None):
    """`fo-control up --connect URL --fly`: start the suite of `opts` (connect_options: bridge,
    reference model, controller, a process each, wall clock), then drive the flight over the
    bridge's services as any ROS client would: ~/takeoff (arm, climb under the autopilot's
    altitude control), hover, ~/offboard true (attitude mode; controller and reference restart
    at /fo/reset), `duration` s of references (counted on the reference stamps from the reset),
    ~/land (hold, LAND, disarm on the ground). Measured from the bridge's topics, i.e. the
    autopilot's ATTITUDE stream: RMS per axis of reference minus attitude for t >= t_from (yaw
    relative to the heading at the switch), max |roll| / |pitch| over the whole flight, landed
    state and altitude from /fo/vehicle_state. A non-empty stop_requested (the list a deferred
    signal handler fills) ends the flight as Ctrl-C does: checked between spins, never raised
    inside rclpy. Returns the summary dict."""
    import threading

    import numpy as np
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Vector3Stamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Header
    from std_srvs.srv import SetBool, Trigger

    from fo_control_ros.nodes import common as c
    from fo_control_ros.nodes.suite import Suite

    suite = Suite(opts, log_dir=log_dir, quiet=log_dir is None)
    ctx = rclpy.Context()
    # no rclpy signal handlers: Ctrl-C must reach us (and land the vehicle through the bridge),
    # not shut the context down under the running flight
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('fo_fly_connected', context=ctx)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    lock = threading.Lock()
    att, ref, states, resets = [], [], [], []
    phase = ['start']

    def on_att(m):
        with lock:
            att.append((c.stamp_to_ns(m.header.stamp), m.vector.x, m.vector.y, m.vector.z))

    def on_ref(m):
        with lock:
            ref.append((c.stamp_to_ns(m.header.stamp), *list(m.position)[:3]))

    def on_state(m):
        with lock:
            states.append((time.monotonic(), phase[0],
                           {kv.key: kv.value for kv in m.status[0].values}))

    node.create_subscription(Vector3Stamped, c.TOPIC_ATTITUDE, on_att, c.stream_qos('wall'))
    node.create_subscription(JointState, c.TOPIC_REFERENCE, on_ref, c.stream_qos('wall'))
    node.create_subscription(DiagnosticArray, c.TOPIC_VEHICLE_STATE, on_state, c.STATE_QOS)
    node.create_subscription(Header, c.TOPIC_RESET, resets.append, c.RELIABLE_QOS)
    takeoff = node.create_client(Trigger, '/mavlink_bridge/takeoff')
    offboard = node.create_client(SetBool, '/mavlink_bridge/offboard')
    land = node.create_client(Trigger, '/mavlink_bridge/land')
    times, messages = {}, {}
    tolerate = []         # set once a node died mid-flight: the bridge lands regardless
    stop_requested = [] if stop_requested is None else stop_requested

    def check_stop():
        # until the landing: that is what a stop asks for, and it is not interrupted again
        if stop_requested and not tolerate and phase[0] not in ('land', 'end'):
            raise KeyboardInterrupt

    def spin_until(pred, timeout, what):
        t_end = time.monotonic() + timeout
        while not pred():
            if time.monotonic() > t_end:
                raise RuntimeError(f'{what}: not within {timeout:g} s')
            executor.spin_once(timeout_sec=0.05)
            check_stop()
            ended = suite.poll()
            if ended and not tolerate:
                raise RuntimeError(f'node {ended[0]} exited with code {ended[1]} ({what})')

    def last_state(key):
        return states[-1][2].get(key) if states else None

    def timed(name, client, value, timeout):
        phase[0] = name
        t = time.monotonic()
        messages[name] = _call(node, executor, client, value, timeout, check=check_stop)
        times[f'{name}_s'] = round(time.monotonic() - t, 2)
        log(f'{name}: {messages[name]}')

    t0 = time.monotonic()
    try:
        suite.start()
        log(f'started {", ".join(f"{n} (pid {p.pid})" for n, p in suite.procs.items())}')
        spin_until(lambda: last_state('link_up') == '1', startup_timeout, 'autopilot link')
        spin_until(lambda: node.count_publishers(c.TOPIC_TORQUE) >= 1
                   and node.count_publishers(c.TOPIC_REFERENCE) >= 1
                   and node.count_subscribers(c.TOPIC_RESET) >= 2, startup_timeout,
                   'controller and reference model')
        times['ready_s'] = round(time.monotonic() - t0, 2)
        disengaged, interrupted = '', ''
        reset_ns = float('inf')   # no attitude phase until the switch
        try:
            timed('takeoff', takeoff, None, takeoff_timeout)
            phase[0] = 'hover'
            t_h = time.monotonic() + hover_time
            spin_until(lambda: time.monotonic() >= t_h, hover_time + 5, 'hover')
            timed('offboard', offboard, True, 60)
            spin_until(lambda: resets, 30, '/fo/reset at the switch')
            reset_ns = c.stamp_to_ns(resets[0].stamp)
            phase[0] = 'attitude'
            t_att = time.monotonic()

            def flown():
                with lock:
                    return bool(ref) and (ref[-1][0] - reset_ns) * 1e-9 >= duration

            def left():
                return last_state('engaged') == '0' and time.monotonic() - t_att > 2.0

            spin_until(lambda: flown() or left(), duration * 3 + 60,
                       f'{duration:g} s of references')
            times['attitude_s'] = round(time.monotonic() - t_att, 2)
            disengaged = '' if flown() else (
                f'left the attitude loop: mode {last_state("mode")}, armed '
                f'{last_state("armed")}, landed state {last_state("landed_state")}')
            if disengaged and last_state('guard'):
                disengaged += f' ({last_state("guard")})'
        except (RuntimeError, KeyboardInterrupt) as exc:
            # a node that died or a stop request mid-flight: the bridge (still up) lands
            bridge = suite.procs.get('mavlink_bridge')
            if bridge is None or bridge.poll() is not None or last_state('armed') != '1':
                raise
            tolerate.append(1)
            interrupted = ('interrupted' if isinstance(exc, KeyboardInterrupt) or stop_requested
                           else str(exc))
            disengaged = f'{interrupted}: the bridge holds and lands the vehicle'
            log(disengaged)
        land_ns = node.get_clock().now().nanoseconds   # the bridge stamps with this clock too
        timed('land', land, None, land_timeout)
        phase[0] = 'end'
        # the latched state after the landing
        spin_until(lambda: last_state('armed') == '0', 10, 'disarmed state published')
        end = dict(states[-1][2])
    finally:
        codes = suite.stop()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    with lock:
        a = np.array(att, float).reshape(-1, 4)
        rf = np.array(ref, float).reshape(-1, 4)
    # by stamp, not by arrival: samples still queued when ~/land was called belong to the flight
    flight = (a[:, 0] >= reset_ns) & (a[:, 0] < land_ns)
    fa = a[flight]
    rf = rf[rf[:, 0] >= reset_ns]
    # each attitude sample against the newest reference at its stamp (what the controller used)
    idx = np.searchsorted(rf[:, 0], fa[:, 0], side='right') - 1
    ok = idx >= 0
    t = (fa[ok, 0] - reset_ns) * 1e-9
    err = rf[idx[ok], 1:4] - fa[ok, 1:4]
    sel = (t >= t_from) & (t <= duration)
    e = err[sel]
    air = [s for _, p, s in states if p in ('hover', 'offboard', 'attitude')]
    alts = [float(s['relative_alt']) for s in air if s.get('relative_alt') not in (None, 'None')]
    # the local altitude (LOCAL_POSITION_NED, m up) over the attitude phase, against the phase's
    # first state: what the altitude hold keeps (GLOBAL_POSITION_INT's relative altitude moves in
    # steps of up to 1 m on PX4 SIH)
    phase_alts = [float(s['local_alt']) for _, p, s in states
                  if p == 'attitude' and s.get('local_alt') not in (None, 'None')]
    summary = {
        'times_s': times, 'attitude_samples': int(len(fa)),
        'attitude_rate_hz': float(1e9 / np.median(np.diff(fa[:, 0]))) if len(fa) > 1
        else float('nan'),
        'flown_s': float(t[-1]) if len(t) else 0.0,
        'rms_rad': [float(x) for x in np.sqrt(np.mean(e ** 2, axis=0))] if len(e)
        else [float('nan')] * 3,
        'rms_total_rad': float(np.sqrt(np.mean(e ** 2))) if len(e) else float('nan'),
        'max_abs_roll_pitch_rad': [float(np.max(np.abs(a[:, k]))) if len(a) else float('nan')
                                   for k in (1, 2)],
        'on_ground_states_airborne': sum(1 for s in air if s.get('landed_state') == 'ON_GROUND'),
        'min_alt_airborne_m': min(alts) if alts else float('nan'),
        'alt_range_attitude_m': [min(phase_alts) - phase_alts[0], max(phase_alts) - phase_alts[0]]
        if phase_alts else [float('nan')] * 2,
        'disengaged': disengaged, 'interrupted': interrupted,
        'takeoff': messages.get('takeoff', ''),
        'max_tilt_attitude_rad': float(np.max(np.abs(fa[:, 1:3]))) if len(fa) else 0.0,
        'max_error_rad': float(np.max(np.abs(e))) if len(e) else float('nan'),
        'land': messages.get('land', ''),
        'end_state': {k: end.get(k) for k in ('armed', 'mode', 'landed_state', 'relative_alt',
                                             'engaged')},
        'disarmed_on_ground': end.get('armed') == '0'
        and end.get('landed_state') in ('ON_GROUND', 'unknown'),
        'node_exit_codes': codes,
    }
    return summary


def format_connected(s) -> str:
    from fo_control_ros.mavlink.external import phase_line
    return (phase_line(s, s['attitude_samples']) + '; max |roll| |pitch| '
            f'{s["max_abs_roll_pitch_rad"][0]:.3f} {s["max_abs_roll_pitch_rad"][1]:.3f} rad; '
            f'on-ground states between take-off and LAND {s["on_ground_states_airborne"]}; min '
            f'altitude {s["min_alt_airborne_m"]:.2f} m; altitude over the phase '
            f'{s["alt_range_attitude_m"][0]:+.2f} .. {s["alt_range_attitude_m"][1]:+.2f} m; end '
            f'{s["end_state"]}; times '
            f'{s["times_s"]}')
