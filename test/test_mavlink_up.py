"""`fo-control up --connect URL --flavour px4`: the ROS path to an external autopilot, flown against
the built-in SITL vehicle (`fo-control sitl`, its own process) over UDP 127.0.0.1, every node a
process, real DDS. At the offboard switch the bridge publishes /fo/reset: the controller resets
(its `resets` count) and the reference model restarts at the switch (its stamps on the grid of the
reset stamp). Disarmed, or out of the attitude mode, the bridge publishes /fo/engaged false and the
controller is frozen: its `steps` stop while its `held` samples grow. Waits are event-based and generous; nothing here depends on the machine's speed."""
import os
import signal
import subprocess
import sys
import threading
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Header
from std_srvs.srv import SetBool

from fo_control_ros.mavlink.netutil import free_udp_port
from fo_control_ros.nodes import common as c
from fo_control_ros.nodes.fly import _call

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RATE = 100.0
WAIT = 120.0


def _env():
    e = dict(os.environ)
    e['PYTHONPATH'] = ROOT + (os.pathsep + e['PYTHONPATH'] if e.get('PYTHONPATH') else '')
    e.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return e


def _until(ex, pred, timeout=WAIT):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        ex.spin_once(timeout_sec=0.1)
    return pred()


def test_up_connect_resets_controller_and_reference_at_the_offboard_switch(ros_context, tmp_path):
    vport, bport = free_udp_port(), free_udp_port()
    vehicle = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.cli', 'sitl', '--port', str(vport),
                                '--remote', f'127.0.0.1:{bport}', '--status', '0'], env=_env(),
                               stdout=open(tmp_path / 'sitl.log', 'w'), stderr=subprocess.STDOUT)
    up = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.cli', 'up', '--connect',
                           f'udpin:127.0.0.1:{bport}', '--flavour', 'px4', '--rate', str(RATE),
                           '--log-dir', str(tmp_path / 'logs')], env=_env(), start_new_session=True,
                          stdout=open(tmp_path / 'up.log', 'w'), stderr=subprocess.STDOUT)
    node = rclpy.create_node('fo_test_up_connect', context=ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    lock = threading.Lock()
    ctrl, state, resets, refs = [], [], [], []

    def on_diag(msg):
        d = c.diagnostics_dict(msg, 'controller')
        if d:
            with lock:
                ctrl.append(d)

    node.create_subscription(DiagnosticArray, c.TOPIC_DIAGNOSTICS, on_diag, c.RELIABLE_QOS)
    node.create_subscription(DiagnosticArray, c.TOPIC_VEHICLE_STATE,
                             lambda m: state.append({kv.key: kv.value for kv in m.status[0].values}),
                             c.STATE_QOS)
    node.create_subscription(Header, c.TOPIC_RESET, resets.append, c.RELIABLE_QOS)
    node.create_subscription(c.JointState, c.TOPIC_REFERENCE,
                             lambda m: refs.append(c.stamp_to_ns(m.header.stamp)), c.stream_qos('wall'))
    arm = node.create_client(SetBool, '/mavlink_bridge/arm')
    offboard = node.create_client(SetBool, '/mavlink_bridge/offboard')
    try:
        assert _until(ex, lambda: state and state[-1].get('link_up') == '1'), 'bridge never saw the vehicle'
        assert _until(ex, lambda: len(ctrl) > 5 and node.count_subscribers(c.TOPIC_RESET) >= 2), \
            'controller / reference model not up'
        # disarmed on the ground: the bridge says not engaged, the controller is frozen (no
        # step, zero output) while samples keep coming
        assert _until(ex, lambda: ctrl[-1].get('engaged') == 0 and ctrl[-1].get('held', 0) > 0)
        steps_before, held_before = ctrl[-1]['steps'], ctrl[-1]['held']
        assert _until(ex, lambda: ctrl[-1]['held'] > held_before + RATE)
        assert ctrl[-1]['steps'] == steps_before
        assert ctrl[-1].get('resets', 0) == 0
        _call(node, ex, arm, True, 60)
        _call(node, ex, offboard, True, 90)
        assert _until(ex, lambda: resets), 'no /fo/reset at the offboard switch'
        (reset,) = resets
        assert reset.frame_id == 'offboard'
        reset_ns = c.stamp_to_ns(reset.stamp)
        # the controller reset once and goes on stepping; the reference restarted at the switch:
        # every reference from then on is stamped reset + j dt
        assert _until(ex, lambda: ctrl[-1].get('resets', 0) == 1 and ctrl[-1]['steps'] > steps_before + RATE), \
            [ctrl[-1].get(k) for k in ('resets', 'steps', 'held', 'engaged', 'failsafe.count')]
        dt_ns = round(1e9 / RATE)
        assert _until(ex, lambda: len([s for s in refs if s >= reset_ns]) > RATE)
        after = [s for s in refs if s >= reset_ns]
        assert all((s - reset_ns) % dt_ns == 0 for s in after), [(s - reset_ns) % dt_ns for s in after[:5]]
        assert _until(ex, lambda: state[-1].get('resets_sent') == '1' and state[-1].get('engaged') == '1')
        assert ctrl[-1]['engaged'] == 1
        # out of the attitude mode: frozen again
        _call(node, ex, offboard, False, 90)
        assert _until(ex, lambda: ctrl[-1].get('engaged') == 0)
        steps_out, held_out = ctrl[-1]['steps'], ctrl[-1]['held']
        assert _until(ex, lambda: ctrl[-1]['held'] > held_out + RATE)
        assert ctrl[-1]['steps'] == steps_out
    finally:
        os.killpg(up.pid, signal.SIGINT)
        try:
            up.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(up.pid, signal.SIGKILL)
            up.wait()
        vehicle.send_signal(signal.SIGINT)
        try:
            vehicle.wait(timeout=20)
        except subprocess.TimeoutExpired:
            vehicle.kill()
        node.destroy_node()
    logs = {n: (tmp_path / 'logs' / f'{n}.log').read_text() for n in ('controller', 'reference_model')}
    assert 'reset (offboard): adaptive state reset' in logs['controller'], logs['controller']
    assert 'reset (offboard): reference restarted at its t = 0' in logs['reference_model']
    assert up.returncode == 0, (tmp_path / 'up.log').read_text()


def test_up_connect_refuses_what_it_cannot_fly():
    def run(*args):
        r = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', 'up', *args], env=_env(),
                           capture_output=True, text=True, timeout=120)
        return r.returncode, r.stderr
    assert run('--flavour', 'px4') == (1, 'fo-control up: error: up --flavour: only with --connect URL\n')
    rc, err = run('--connect', 'udpin:127.0.0.1:9', '--algorithm', 'pid')
    assert rc == 1 and 'pid with body-rate output needs a body-rate parameter file for pid' \
        in err and '--params-file' in err
    rc, err = run('--connect', 'udpin:127.0.0.1:9', '--algorithm', 'pid', '--params-file',
                  os.path.join(ROOT, 'config', 'pid.yaml'))
    assert rc == 1 and 'its outputs are torques' in err and 'scaling: none' in err, err
    rc, err = run('--connect', 'udpin:127.0.0.1:9', '--mode', 'lockstep')
    assert rc == 1 and 'use --mode wall' in err


@pytest.mark.parametrize('how', ['controller_killed', 'sigint'])
def test_up_fly_holds_and_lands_when_the_controller_dies_or_on_ctrl_c(tmp_path, how):
    """A controller node killed mid-phase (the bridge loses its controller), or Ctrl-C to
    `up --fly`: the vehicle goes to AUTO.LOITER, then lands and disarms; the exit status is 1 and
    the summary says why. The built-in vehicle in this process, `up` a real process tree."""
    import json
    import re
    from fo_control_ros.mavlink import link
    from fo_control_ros.mavlink.vehicle import SitlVehicle, VehicleConfig
    from fo_control_ros.simulation.scenario import load_scenario
    port = free_udp_port()
    v = SitlVehicle(load_scenario('thesis_tracking').build_plant(),
                    VehicleConfig(remotes=[('127.0.0.1', port)])).start()
    logs = tmp_path / 'logs'
    out = tmp_path / 'up.log'
    # started with SIGINT ignored, as a background job of a script is (and as this test may be):
    # `up --fly` sets its own handler, so kill -INT still lands the vehicle
    up = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.cli', 'up', '--connect',
                           f'udpin:127.0.0.1:{port}', '--fly', '--duration', '120', '--log-dir',
                           str(logs)], env=_env(), start_new_session=True, stdout=open(out, 'w'),
                          stderr=subprocess.STDOUT,
                          preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    try:
        end = time.monotonic() + 600          # hang guard
        while not (link.is_offboard('px4', v.custom_mode) and v.armed
                   and v.counters['setpoints_rate'] > 300):
            assert time.monotonic() < end and up.poll() is None, out.read_text()
            time.sleep(0.05)
        n = len(v.events)
        if how == 'sigint':
            up.send_signal(signal.SIGINT)
        else:
            pid = int(re.search(r'controller \(pid (\d+)\)', out.read_text()).group(1))
            os.kill(pid, signal.SIGKILL)
        rc = up.wait(600)
    finally:
        if up.poll() is None:
            os.killpg(up.pid, signal.SIGKILL)
        v.stop()
    text = out.read_text()
    print(text)
    after = [e for _, e in v.events[n:]]
    modes = [e for e in after if e.startswith('mode ')]
    # a guard and ~/land may both ask (resends under load repeat a mode): the distinct sequence
    seq = [m for i, m in enumerate(modes) if i == 0 or m != modes[i - 1]]
    assert seq[:2] == ['mode AUTO.LOITER', 'mode AUTO.LAND: landing'], after
    assert 'landed: disarmed' in after and not v.armed, after
    assert rc == 1, text
    s = json.loads((logs / 'summary.json').read_text())
    why = 'interrupted' if how == 'sigint' else 'node controller exited'
    assert why in s['disengaged'] and 'the bridge holds and lands' in s['disengaged'], s
    assert s['disarmed_on_ground'] and 'flight NOT as planned' in text
    assert 'Traceback' not in text
