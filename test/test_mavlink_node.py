"""The mavlink_bridge node as a real process: MAVLink over UDP to the SITL vehicle, ROS over DDS."""
import os
import socket
import subprocess
import sys
import time

os.environ['MAVLINK20'] = '1'

import numpy as np  # noqa: E402
import pytest  # noqa: E402

rclpy = pytest.importorskip('rclpy')
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402
from std_srvs.srv import SetBool  # noqa: E402

from fo_control_ros.mavlink import fuzz, link  # noqa: E402
from fo_control_ros.mavlink.netutil import free_udp_port  # noqa: E402
from fo_control_ros.mavlink.vehicle import SitlVehicle, VehicleConfig  # noqa: E402
from fo_control_ros.models.plant import AttitudePlant  # noqa: E402
from fo_control_ros.nodes import common  # noqa: E402
from fo_control_ros.nodes.mavlink_bridge import STATE_QOS, TOPIC_VEHICLE_STATE  # noqa: E402


def _spin_until(ex, cond, timeout):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.05)
        if cond():
            return True
    return cond()


def _state(msg):
    return {kv.key: kv.value for kv in msg.status[0].values}


def _stop_all(node, ctx, proc, v):
    """Tear down a bridge test: the test node and its context, the bridge process (killed if it
    does not stop within 10 s), the vehicle. Returns the bridge's output."""
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    proc.terminate()
    try:
        out = proc.communicate(timeout=10)[0]
    except subprocess.TimeoutExpired:
        proc.kill()
        out = proc.communicate()[0]
    v.stop()
    return out


def test_bridge_node_publishes_attitude_imu_state_and_arms(tmp_path):
    port = free_udp_port()
    plant = AttitudePlant('iris', 1e-3)
    plant.reset((0.2, -0.1, 0.5))
    key_file = tmp_path / 'key'
    key_file.write_text('node test passphrase')
    from fo_control_ros.mavlink.link import load_signing_key
    key = load_signing_key(str(key_file))
    v = SitlVehicle(plant, VehicleConfig(remotes=[('127.0.0.1', port)], signing_key=key)).start()
    proc = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.nodes.mavlink_bridge', '--ros-args',
                             '-p', f'connection:=udpin:127.0.0.1:{port}', '-p', f'signing_key_file:={key_file}'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('test_mavlink_node', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    att, imu, states = [], [], []
    node.create_subscription(Vector3Stamped, common.TOPIC_ATTITUDE, att.append, common.SENSOR_QOS)
    node.create_subscription(Imu, common.TOPIC_IMU, imu.append, common.SENSOR_QOS)
    node.create_subscription(DiagnosticArray, TOPIC_VEHICLE_STATE, states.append, STATE_QOS)
    torque = node.create_publisher(Vector3Stamped, common.TOPIC_TORQUE, common.SENSOR_QOS)
    arm = node.create_client(SetBool, '/mavlink_bridge/arm')
    out = ''
    try:
        assert _spin_until(ex, lambda: len(att) > 20 and len(imu) > 20 and states, 40), 'no topics from the bridge'
        a = common.vector3_array(att[-1])
        assert np.allclose(a, (0.2, -0.1, 0.5), atol=1e-6)
        q, w, acc = common.imu_arrays(imu[-1])
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-6) and np.allclose(w, 0, atol=1e-9)
        assert _spin_until(ex, lambda: _state(states[-1]).get('link_up') == '1', 10)
        assert _state(states[-1])['signing'] == '1'

        # NaN torque commands are rejected at the node and counted; nothing non-finite is sent.
        bad = Vector3Stamped()
        bad.vector.x = float('nan')
        for _ in range(5):
            torque.publish(bad)
            _spin_until(ex, lambda: False, 0.05)
        # Fuzz the bridge's UDP port: no NaN ever reaches /fo/attitude or /fo/imu.
        frames, _ = fuzz.at_bridge(5000, seed=11)
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for i, f in enumerate(frames):
            s.sendto(f, ('127.0.0.1', port))
            if i % 100 == 0:
                _spin_until(ex, lambda: False, 0.01)
        s.close()
        n0 = len(att)
        ok = _spin_until(ex, lambda: len(att) > n0 + 50 and int(_state(states[-1]).get('rejected_torque_cmd', 0)) >= 1
                         and int(_state(states[-1]).get('bad_datagrams', 0)) == 5000, 20)
        assert ok, _state(states[-1])
        # Signing is on: the well-formed fuzz frames (NaN fields, foreign systems) carry no signature
        # and are already rejected as unsigned.
        assert int(_state(states[-1])['unsigned_rejected']) >= 2000
        A = np.array([common.vector3_array(m) for m in att])
        W = np.array([common.imu_arrays(m)[1] for m in imu])
        assert np.all(np.isfinite(A)) and np.all(np.isfinite(W))
        assert np.allclose(A, (0.2, -0.1, 0.5), atol=1e-6)   # only the (resting) vehicle's attitude
        assert arm.wait_for_service(timeout_sec=10)
        fut = arm.call_async(SetBool.Request(data=True))
        assert _spin_until(ex, fut.done, 15)
        assert fut.result().success, fut.result().message
        assert _spin_until(ex, lambda: _state(states[-1]).get('armed') == '1', 5)
        assert v.armed

        # The key never appears in the published state.
        text = ' '.join(f'{kv.key}={kv.value}' for m in states for kv in m.status[0].values)
        assert key.hex() not in text and 'passphrase' not in text
    finally:
        out = _stop_all(node, ctx, proc, v)
    assert 'node test passphrase' not in out and key.hex() not in out
    assert proc.returncode == 0, out


def test_ros_loopback_flight_nodes_over_dds_tracks_like_offline(tmp_path):
    """`fo-control fly --sitl --ros` machinery: SITL vehicle (lockstep) + mavlink_bridge +
    reference_model + controller + recorder processes. The loop is lockstep, so the bag is the
    offline run computed over UDP and DDS: the same references, the attitude step by step within
    MAVLink's float32 rounding, and the bag ends with the controller's flight (the samples of the
    autopilot's hold after ~/offboard false are not stamped as flight)."""
    from fo_control_ros.bag.analysis import run_from_bag
    from fo_control_ros.control import make_controller
    from fo_control_ros.mavlink.flight import run_offline
    from fo_control_ros.nodes.fly import fly_ros
    from fo_control_ros.simulation.metrics import compute_metrics
    from fo_control_ros.simulation.scenario import load_scenario
    sc = load_scenario('thesis_tracking').with_duration(6.0)
    rate = 250.0
    bag, events, counters = fly_ros(sc, 'asc', 'torque', rate, bag_dir=str(tmp_path / 'bag'), log=lambda *_: None,
                                    log_dir=str(tmp_path / 'logs'))
    run = run_from_bag(bag)
    off = run_offline(sc, make_controller('asc', dt=1 / rate, vehicle=sc.vehicle), 'torque', rate)
    n = len(off.t)
    info = f'samples {len(run.t)}, events {events}, counters {counters}'
    assert run.t[-1] >= 5.9 and len(run.t) >= n, info
    assert np.allclose(run.t[:n], off.t)
    # the steps after the scenario's end are the controller's too, not the autopilot's hold
    # (which levels the vehicle: errors up to 0.05 rad when they were recorded)
    e_off = np.abs(off.x_m[:, :3] - off.angles)[off.t >= 5.0].max()
    e_end = np.abs(run.x_m[n:, :3] - run.angles[n:]).max(initial=0.0)
    assert e_end < 2.0 * e_off, f'error after the end {e_end:.3g} rad vs {e_off:.3g}; ' + info
    dev = float(np.abs(run.angles[:n] - off.angles).max())
    assert np.abs(run.x_m[:n] - off.x_m).max() < 1e-9, info      # the reference model's steps
    r_ros = float(np.sqrt(np.mean(compute_metrics(run, 5.0)['rms'] ** 2)))
    r_off = float(np.sqrt(np.mean(compute_metrics(off, 5.0)['rms'] ** 2)))
    print(f'ROS loopback RMS {r_ros:.3e} rad, offline {r_off:.3e} rad, ratio {r_ros / r_off:.3f}; '
          f'max |attitude - offline| {dev:.2e} rad')
    info = f'rms {r_ros:.3e} vs {r_off:.3e}, max deviation {dev:.2e}, ' + info
    assert dev < 1e-5, info                       # measured 3e-8 (float32 attitude on MAVLink)
    assert r_ros <= 1.5 * r_off, info             # measured 0.98 (the bag's window ends later)
    assert np.all(np.isfinite(run.angles)) and np.all(np.isfinite(run.u)), info
    assert counters['setpoints_torque'] > 6.0 * rate and counters['bad_datagrams'] == 0, info
    assert [e for _, e in events][:2] == ['armed', 'mode OFFBOARD'], info


def test_lockstep_bridge_sends_an_unanswered_step_again():
    """Lockstep: a flight step whose sample the controller never got (a best-effort reader drops
    it under load) is published again after republish_period, the vehicle stays in lockstep (no
    wall-clock timeout, no free-running) and the flight goes on step by step."""
    port = free_udp_port()
    v = SitlVehicle(AttitudePlant('iris', 1e-3),
                    VehicleConfig(remotes=[('127.0.0.1', port)], lockstep=True,
                                  lockstep_timeout=60.0)).start()
    proc = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.nodes.mavlink_bridge', '--ros-args',
                             '-p', f'connection:=udpin:127.0.0.1:{port}', '-p', 'mode:=lockstep',
                             '-p', 'use_sim_time:=false', '-p', 'stream_rate_attitude:=250.0',
                             '-p', 'setpoint_rate:=250.0', '-p', 'output_timeout:=60.0',
                             '-p', 'republish_period:=0.1'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('test_lockstep_loss', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    lost_ns = 200_000_000                    # the first copy of the step at 0.2 s is "lost"
    stamps, diags = [], []
    torque = node.create_publisher(Vector3Stamped, common.TOPIC_TORQUE, common.stream_qos('lockstep'))

    def on_att(m):
        ns = common.stamp_to_ns(m.header.stamp)
        stamps.append(ns)
        if ns == lost_ns and stamps.count(ns) == 1:
            return
        cmd = Vector3Stamped()
        cmd.header.stamp = m.header.stamp
        torque.publish(cmd)

    node.create_subscription(Vector3Stamped, common.TOPIC_ATTITUDE, on_att, common.stream_qos('lockstep'))
    node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, common.RELIABLE_QOS)
    arm = node.create_client(SetBool, '/mavlink_bridge/arm')
    offboard = node.create_client(SetBool, '/mavlink_bridge/offboard')
    try:
        assert _spin_until(ex, lambda: diags and _state(diags[-1]).get('link_up') == '1', 40)
        assert _spin_until(ex, lambda: torque.get_subscription_count() >= 1, 20)
        for client in (arm, offboard):
            assert client.wait_for_service(timeout_sec=10)
            fut = client.call_async(SetBool.Request(data=True))
            assert _spin_until(ex, fut.done, 60) and fut.result().success, fut.result()
        assert _spin_until(ex, lambda: stamps and max(stamps) >= 400_000_000, 120), (stamps[-5:], v.counters.snapshot())
        assert _spin_until(ex, lambda: int(_state(diags[-1]).get('republished', 0)) >= 1, 10)
    finally:
        _stop_all(node, ctx, proc, v)
    steps = sorted(set(stamps))
    assert stamps.count(lost_ns) >= 2                              # sent again
    assert np.all(np.diff(steps) == 4_000_000), np.diff(steps)     # every step, in lockstep
    assert v.counters['lockstep_timeouts'] == 0 and v.counters['offboard_lost'] == 0
    assert proc.returncode == 0


HOLD = link.px4_custom_mode(link.PX4_MAIN_AUTO, link.PX4_SUB_AUTO_LOITER)


def test_bridge_node_names_a_second_publisher_of_setpoints():
    port = free_udp_port()
    v = SitlVehicle(AttitudePlant('iris', 1e-3), VehicleConfig(remotes=[('127.0.0.1', port)])).start()
    proc = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.nodes.mavlink_bridge', '--ros-args',
                             '-p', f'connection:=udpin:127.0.0.1:{port}', '-p', 'output_mode:=body_rate'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('test_bridge_sources', context=ctx)
    other = rclpy.create_node('intruder', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    diags = []
    node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, common.RELIABLE_QOS)
    node.create_publisher(Vector3Stamped, common.TOPIC_TORQUE, common.SENSOR_QOS)
    try:
        def level():
            return diags[-1].status[0].level if diags else None
        assert _spin_until(ex, lambda: diags and _state(diags[-1]).get('link_up') == '1', 40)
        assert _spin_until(ex, lambda: _state(diags[-1]).get('torque_sources') == '/test_bridge_sources', 20)
        assert level() != bytes([common.LEVEL_ERROR])
        other.create_publisher(Vector3Stamped, common.TOPIC_TORQUE, common.SENSOR_QOS)
        assert _spin_until(ex, lambda: level() == bytes([common.LEVEL_ERROR]), 20)
        msg = diags[-1].status[0].message
        assert msg == f'2 publishers of {common.TOPIC_TORQUE}: /intruder, /test_bridge_sources (one source per command stream)', msg
        other.destroy_node()          # the swap done: one source again, the error clears
        assert _spin_until(ex, lambda: level() != bytes([common.LEVEL_ERROR]), 20)
    finally:
        _stop_all(node, ctx, proc, v)
    assert proc.returncode == 0


def test_bridge_node_services_do_not_block_stale_controller_neutral_on_diagnostics():
    """Wall mode, body_rate: while ~/offboard pre-streams and waits for its ACK, /fo/attitude keeps
    flowing; the mode is confirmed before the answer; a controller that stops gets a neutral
    setpoint at once and /diagnostics goes WARN naming why."""
    port = free_udp_port()
    plant = AttitudePlant('iris', 1e-3)
    # the vehicle's own setpoint timeout (it runs in this process, beside the spinning test) is not
    # what this test checks: long enough that a stall of this process does not drop OFFBOARD
    v = SitlVehicle(plant, VehicleConfig(remotes=[('127.0.0.1', port)], setpoint_timeout=2.0)).start()
    proc = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.nodes.mavlink_bridge', '--ros-args',
                             '-p', f'connection:=udpin:127.0.0.1:{port}', '-p', 'output_mode:=body_rate',
                             # controller_lost_time well above the gap between the mode confirmation
                             # and this test's first command, which a loaded machine can stretch
                             '-p', 'output_timeout:=0.1', '-p', 'controller_lost_time:=3.0'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('test_mavlink_node_srv', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    att, diags = [], []
    node.create_subscription(Vector3Stamped, common.TOPIC_ATTITUDE, att.append, common.SENSOR_QOS)
    node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, common.RELIABLE_QOS)
    torque = node.create_publisher(Vector3Stamped, common.TOPIC_TORQUE, common.SENSOR_QOS)
    arm = node.create_client(SetBool, '/mavlink_bridge/arm')
    offboard = node.create_client(SetBool, '/mavlink_bridge/offboard')
    try:
        assert _spin_until(ex, lambda: len(att) > 20 and diags and
                           _state(diags[-1]).get('link_up') == '1', 40), 'bridge not up'
        assert arm.wait_for_service(timeout_sec=10) and offboard.wait_for_service(timeout_sec=10)
        fut = arm.call_async(SetBool.Request(data=True))
        assert _spin_until(ex, fut.done, 15) and fut.result().success
        n0 = len(att)
        fut = offboard.call_async(SetBool.Request(data=True))
        during = []
        assert _spin_until(ex, lambda: during.append(len(att)) or fut.done(), 30)
        res = fut.result()
        assert res.success and 'OFFBOARD' in res.message, res.message
        assert v.state()['offboard']                  # confirmed before the answer
        # The service took >= the 1.2 s pre-stream; attitude kept arriving meanwhile.
        assert len(att) - n0 > 100, len(att) - n0
        cmd = Vector3Stamped()
        # a gentle roll rate: a second of it (longer if this process stalls) stays far from the
        # bridge's 0.8 rad tilt guard, whose hold would end the stream this test watches
        cmd.vector.x = 0.1
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            torque.publish(cmd)
            _spin_until(ex, lambda: False, 0.01)
        assert v.setpoint[1][0] == pytest.approx(0.1)
        assert _spin_until(ex, lambda: v.setpoint[1][0] == 0.0, 5)        # neutral after the silence
        # then, the controller still silent after controller_lost_time: the autopilot's hold
        assert _spin_until(ex, lambda: v.custom_mode == HOLD, 10), v.events
        assert _spin_until(ex, lambda: diags and diags[-1].status[0].level == bytes([common.LEVEL_ERROR]), 5)
        msg = diags[-1].status[0].message
        assert "ended into the autopilot's hold: controller output lost" in msg, msg
        assert int(_state(diags[-1])['stale_neutral_tx']) >= 1
        assert v.armed and 'mode AUTO.LOITER' in [e for _, e in v.events]
    finally:
        _stop_all(node, ctx, proc, v)
    assert proc.returncode == 0


def test_bridge_takeoff_service_does_not_claim_success_without_an_altitude():
    """An autopilot that reports no altitude (GLOBAL_POSITION_INT switched off): ~/takeoff arms
    and commands the take-off, but answers failure, saying the climb was not confirmed, never
    "airborne at nan m" as a success."""
    from std_srvs.srv import Trigger
    port = free_udp_port()
    v = SitlVehicle(AttitudePlant('iris', 1e-3), VehicleConfig(remotes=[('127.0.0.1', port)],
                                                               rates={'GLOBAL_POSITION_INT': 0.0})).start()
    proc = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.nodes.mavlink_bridge', '--ros-args',
                             '-p', f'connection:=udpin:127.0.0.1:{port}', '-p', 'output_mode:=body_rate',
                             '-p', 'stream_rate_global_position_int:=0.0'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('test_bridge_takeoff', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    states = []
    node.create_subscription(DiagnosticArray, TOPIC_VEHICLE_STATE, states.append, STATE_QOS)
    takeoff = node.create_client(Trigger, '/mavlink_bridge/takeoff')
    try:
        assert _spin_until(ex, lambda: states and _state(states[-1]).get('link_up') == '1', 40)
        assert v.intervals_us['GLOBAL_POSITION_INT'] == 0
        assert takeoff.wait_for_service(timeout_sec=20)
        fut = takeoff.call_async(Trigger.Request())
        assert _spin_until(ex, fut.done, 120)
        res = fut.result()
        assert not res.success, res.message
        assert 'take-off not confirmed' in res.message and 'nan' not in res.message, res.message
        assert v.armed and any(e.startswith('takeoff') for _, e in v.events)
    finally:
        _stop_all(node, ctx, proc, v)
