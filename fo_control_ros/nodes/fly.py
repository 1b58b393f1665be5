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


def _call(node, executor, client, value, timeout):
    from std_srvs.srv import SetBool, Trigger
    if not client.wait_for_service(timeout_sec=timeout):
        raise RuntimeError(f'service {client.srv_name} not available after {timeout:g} s')
    fut = client.call_async(Trigger.Request() if value is None else SetBool.Request(data=value))
    t_end = time.monotonic() + timeout
    while not fut.done() and time.monotonic() < t_end:
        executor.spin_once(timeout_sec=0.05)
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
