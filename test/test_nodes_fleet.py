"""Several vehicles on one ROS graph, nodes as real processes over real DDS: a fleet in lockstep
(uav1, uav2 with different controllers and parameters) recorded to one bag equals each vehicle's
offline run; statuses carry the node's full name and the loop's clock; a second publisher of
torque is noticed and its commands never mixed in."""
import os
import subprocess
import sys
import time

import numpy as np

from fo_control_ros import topics
from fo_control_ros.bag import BagReader
from fo_control_ros.bag.analysis import run_from_bag, vehicles
from fo_control_ros.bag.tools import Decoder
from fo_control_ros.control import make_controller
from fo_control_ros.nodes.suite import Suite, SuiteOptions, fleet_options
from fo_control_ros.simulation.runner import run
from fo_control_ros.simulation.scenario import load_scenario

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DURATION = 2.0


def _offline(algorithm, params=None, duration=DURATION):
    scenario = load_scenario('thesis_tracking').with_duration(duration)
    return scenario, run(scenario, make_controller(algorithm, params, scenario.dt))


def _statuses(bag):
    """(stamp ns, level, name, message, values) of every /diagnostics status in the bag."""
    reader = BagReader(bag, topics=('/diagnostics',))
    dec = Decoder()
    out = []
    for m in reader:
        dec.register(m.type, reader.topic(m.topic).definition)
        msg = dec.decode(m.data, m.type)
        stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        for st in msg.status:
            out.append((stamp, st.level[0] if isinstance(st.level, bytes) else int(st.level), st.name,
                        st.message, topics.status_values(st)))
    return out


def _check_equal(bag, ns, offline, n):
    ros = run_from_bag(bag, namespace=ns)
    k = np.round(ros.t / 1e-3).astype(int)
    assert k.tolist() == list(range(n)), (ns, len(k), k[:3], k[-3:])   # every step, each once
    np.testing.assert_allclose(ros.angles, offline.angles[k], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ros.x_m, offline.x_m[k], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ros.u, offline.u[k], rtol=0, atol=1e-9)


def test_two_vehicles_with_their_own_controllers_in_lockstep_each_equal_their_offline_run(tmp_path):
    bag = str(tmp_path / 'fleet')
    params = tmp_path / 'fleet.yaml'
    # uav2's PID with its own gains; uav1 keeps the ASC's file values (a section for one vehicle)
    params.write_text('/uav2/controller:\n  ros__parameters:\n    att_p: [5.0, 5.0, 3.0]\n')
    opts = SuiteOptions(mode='lockstep', duration=DURATION, scenario='thesis_tracking', record=bag,
                        params_files=[str(params)])
    fleet = fleet_options(opts, 2, ['asc', 'pid'])
    assert [(v.namespace, v.algorithm) for v in fleet] == [('uav1', 'asc'), ('uav2', 'pid')]
    suite = Suite(opts, fleet=fleet, log_dir=str(tmp_path / 'logs'))
    try:
        suite.start()
        ended = suite.wait_any(timeout=300)
    finally:
        codes = suite.stop()
    logs = {p.name: p.read_text()[-3000:] for p in (tmp_path / 'logs').iterdir()}
    assert ended is not None and ended[1] == 0 and ended[0].endswith('attitude_plant'), (ended, codes, logs)
    assert all(c in (0, -2) for c in codes.values()), (codes, logs)
    # ended only once both plants flew their duration
    assert 'finished after 2000 steps' in logs['uav1_attitude_plant.log'], logs
    assert 'finished after 2000 steps' in logs['uav2_attitude_plant.log'], logs

    assert vehicles(bag) == ['/uav1', '/uav2']
    n = int(round(DURATION / 1e-3))
    _check_equal(bag, '/uav1', _offline('asc')[1], n)
    _check_equal(bag, '/uav2', _offline('pid', {'att_p': [5.0, 5.0, 3.0]})[1], n)
    # the shared gains would not give uav2's run: its own parameters reached it
    other = _offline('pid')[1]
    assert np.abs(run_from_bag(bag, namespace='/uav2').u - other.u[:n]).max() > 1e-6

    # No byte-identical re-sent start-up messages in the bag: one message per step and topic.
    counts = {t: i.message_count for t, i in BagReader(bag).topics().items()}
    for ns in ('/uav1', '/uav2'):
        for name in ('attitude', 'imu', 'torque_cmd'):
            assert counts[f'{ns}/fo/{name}'] == n, (ns, name, counts)
        # the reference model leads by some steps: at most its lead beyond the last step
        assert n <= counts[f'{ns}/fo/reference'] <= n + 21, counts

    # Statuses: named by the node's full name, every one stamped on the loop's sim clock.
    st = _statuses(bag)
    names = {s[2] for s in st}
    assert {'/uav1/controller: asc', '/uav2/controller: pid', '/uav1/attitude_plant',
            '/uav2/attitude_plant'} <= names, names
    assert all(0 <= s[0] <= DURATION * 1e9 for s in st), sorted({(s[2], s[0]) for s in st if s[0] > DURATION * 1e9})
    for ns, algo in (('/uav1', 'asc'), ('/uav2', 'pid')):
        steps = [s[4]['steps'] for s in st if s[2] == f'{ns}/attitude_plant']
        assert steps and max(steps) == n

    # analyze reports every vehicle, or the one named
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''))
    out = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', 'analyze', bag, '--no-plots'], env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert 'fleet:/uav1: namespace /uav1: 2000 steps' in out.stdout, out.stdout
    assert 'fleet:/uav2: namespace /uav2: 2000 steps' in out.stdout, out.stdout
    one = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', 'analyze', bag, '--no-plots',
                          '--namespace', 'uav2'], env=env, capture_output=True, text=True, timeout=120)
    assert one.returncode == 0 and 'namespace /uav2: 2000 steps' in one.stdout and '/uav1' not in one.stdout, \
        one.stdout + one.stderr


def test_a_second_torque_publisher_is_named_and_never_mixed_in(ros_context, tmp_path):
    """A node that answers every measurement of uav1 with 0.3 N m: the plant reports ERROR naming
    both publishers and refuses the steps; once it is gone, the run goes on and equals the
    offline run (not one command of the intruder applied). The intruder's publisher is there
    before the suite starts and it answers once the plant reports the conflict: the lockstep
    plant holds its step from then until the intruder leaves, so the run cannot end before the
    refusal, and no command reaches the plant before the plant sees both publishers, however
    slowly this process takes its messages."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Vector3Stamped
    from fo_control_ros.nodes import common as c
    duration = 3.0
    bag = str(tmp_path / 'bag')
    opts = SuiteOptions(mode='lockstep', duration=duration, scenario='thesis_tracking', namespace='uav1',
                        record=bag)
    from rclpy.executors import SingleThreadedExecutor
    node = rclpy.create_node('intruder', context=ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    diag = []
    node.create_subscription(DiagnosticArray, '/diagnostics', diag.append, c.RELIABLE_QOS)
    pub = node.create_publisher(Vector3Stamped, '/uav1/fo/torque_cmd', c.LOCKSTEP_QOS)
    answered = []
    live = [False]

    def answer(msg):
        if live[0]:
            out = Vector3Stamped()
            out.header = msg.header
            out.vector.x = out.vector.y = out.vector.z = 0.3
            pub.publish(out)
            answered.append(1)
    node.create_subscription(Vector3Stamped, '/uav1/fo/attitude', answer, c.LOCKSTEP_READER_QOS)
    suite = Suite(opts, log_dir=str(tmp_path / 'logs'))
    error = None
    try:
        suite.start()
        end = time.monotonic() + 240
        while time.monotonic() < end and suite.poll() is None and error is None:
            ex.spin_once(timeout_sec=0.05)
            for m in diag:
                st = topics.find_status(m, 'attitude_plant', '/uav1')
                if st is not None and st.level == bytes([2]) and '/intruder' in st.message:
                    error = st
        # answer for a while (those answers must all be refused: the plant re-asks its held step
        # every 0.25-2 s), then stop and leave
        live[0] = error is not None
        stop_at = time.monotonic() + 1.0
        while time.monotonic() < end and (time.monotonic() < stop_at or (live[0] and not answered)):
            ex.spin_once(timeout_sec=0.05)
        live[0] = False
        settle = time.monotonic() + 1.0
        while time.monotonic() < settle:
            ex.spin_once(timeout_sec=0.05)
        node.destroy_publisher(pub)
        ended = suite.wait_any(timeout=240)
    finally:
        codes = suite.stop()
        ex.shutdown()
        node.destroy_node()
    logs = {p.name: p.read_text()[-3000:] for p in (tmp_path / 'logs').iterdir()}
    assert error is not None, logs
    assert '/uav1/controller' in error.message and '/intruder' in error.message, error.message
    assert answered, 'the intruder never answered'
    assert ended == ('attitude_plant', 0), (ended, codes, logs)
    values = topics.status_values(error)
    assert values['torque_sources'] == 2
    n = int(round(duration / 1e-3))
    _check_equal(bag, '/uav1', _offline('asc', duration=duration)[1], n)
    last = [s for s in _statuses(bag) if s[2] == '/uav1/attitude_plant'][-1]
    assert last[4]['torque_sources.refused_steps'] >= 1 and last[4]['torque_sources.conflicts'] == 1, last
    assert 'publishers of /uav1/fo/torque_cmd: /intruder, /uav1/controller' in logs['attitude_plant.log']


def test_two_vehicles_on_the_wall_clock_each_track_their_own_reference(tmp_path):
    """Two vehicles (uav1 ASC, uav2 PID) in wall-clock mode over real DDS, one bag: each one's
    controller flies its own plant, and each tracks its reference within bounds taken from the
    reference, not from timing: the largest error below the thesis references' amplitude, the RMS
    below a third of it. A vehicle that did not follow would err by the reference itself (RMS
    about 0.2 rad on the sines, 0.6 rad on yaw), a lost one by more; a starved loop (commands for
    a third to half of the steps under load 19) tracks worse but within them. Measured: load 11,
    max |e| 3e-3 rad (ASC) and 3e-2 rad (PID), RMS <= 1e-2 rad; load 19, max |e| 1.5e-2 and
    5.4e-2 rad, RMS <= 3.7e-2 rad. The controllers' input watchdog at 0.1 s, as for a loop on a
    busy machine (a late sample is not a lost input)."""
    scenario = load_scenario('thesis_tracking')
    amplitude = max(abs(getattr(s, 'amplitude', 0.0)) for s in scenario.setpoints)
    assert amplitude == 0.3
    bag = str(tmp_path / 'fleet')
    duration = 8.0
    opts = SuiteOptions(mode='wall', rate=250.0, duration=duration, scenario='thesis_tracking',
                        record=bag, overrides={'controller': {'input_timeout': 0.1}})
    fleet = fleet_options(opts, 2, ['asc', 'pid'])
    suite = Suite(opts, fleet=fleet, log_dir=str(tmp_path / 'logs'))
    try:
        suite.start()
        ended = suite.wait_any(timeout=300)
    finally:
        codes = suite.stop()
    logs = {p.name: p.read_text()[-3000:] for p in (tmp_path / 'logs').iterdir()}
    assert ended is not None and ended[1] == 0 and ended[0].endswith('attitude_plant'), (ended, codes, logs)
    assert all(c in (0, -2) for c in codes.values()), (codes, logs)
    assert vehicles(bag) == ['/uav1', '/uav2']
    st = _statuses(bag)
    names = {s[2] for s in st}
    assert {'/uav1/controller: asc', '/uav2/controller: pid'} <= names, names
    limit = np.asarray(scenario.vehicle.torque_limit)
    runs = {}
    for ns in ('/uav1', '/uav2'):
        r = run_from_bag(bag, namespace=ns)
        runs[ns] = r
        assert r.t[-1] > duration / 2, (ns, r.t[-1])      # it flew (how many steps: the load's)
        window = r.t >= 2.0                                 # after the reference's first swing
        e = r.error[window]
        assert np.all(np.isfinite(e)) and np.all(np.isfinite(r.u)), ns
        assert np.all(np.abs(r.u) <= limit * (1 + 1e-9)), ns
        assert np.max(np.abs(e)) < amplitude, (ns, np.max(np.abs(e), axis=0))
        assert np.max(np.sqrt(np.mean(e ** 2, axis=0))) < amplitude / 3, ns
        # the vehicle moved with its reference (not a plant left at rest: its error would be it)
        assert np.max(np.ptp(r.angles[window], axis=0)) > amplitude, ns
    # two controllers, two command streams: the ASC's and the PID's torques differ
    n = min(len(runs['/uav1'].u), len(runs['/uav2'].u))
    assert np.max(np.abs(runs['/uav1'].u[:n] - runs['/uav2'].u[:n])) > 1e-4
