"""The recorder node over real DDS, recorder and publisher in separate processes: the bag opens in
rosbags with the right types, counts, values and offered QoS; SIGKILL loses at most the open chunk."""
import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from mcap.exceptions import EndOfFile
from mcap.records import Message
from mcap.stream_reader import StreamReader
from rosbags.highlevel import AnyReader

from fo_control_ros.bag import BagCorruptError, BagReader
from fo_control_ros.bag.tools import recover

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# Publisher process: each topic gets `count` messages whose values encode the index; it waits until
# the recorder has subscribed, publishes, waits for acknowledgements, then reports what it sent.
PUBLISHER = textwrap.dedent('''
    import json, sys, time
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, HistoryPolicy
    from rclpy.duration import Duration
    from geometry_msgs.msg import Vector3Stamped
    from sensor_msgs.msg import JointState
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from std_msgs.msg import String
    cfg = json.loads(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node('fo_test_publisher')
    pubs = {}
    for topic, spec in cfg['topics'].items():
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000,
                         reliability=ReliabilityPolicy[spec['reliability'].upper()],
                         durability=DurabilityPolicy[spec.get('durability', 'volatile').upper()])
        cls = {'v3': Vector3Stamped, 'js': JointState, 'diag': DiagnosticArray, 'str': String}[spec['kind']]
        pubs[topic] = (node.create_publisher(cls, topic, qos), spec)
    end = time.monotonic() + 60
    while time.monotonic() < end and not all(
            p.get_subscription_count() >= s.get('subscribers', 1) for t, (p, s) in pubs.items() if s.get('wait', True)):
        time.sleep(0.05)
    time.sleep(0.5)
    def make(kind, i):
        if kind == 'v3':
            m = Vector3Stamped(); m.header.stamp.sec = i; m.header.frame_id = 'base_link'
            m.vector.x, m.vector.y, m.vector.z = i * 0.5, -1.0 * i, 0.125
        elif kind == 'js':
            m = JointState(); m.header.stamp.nanosec = i; m.name = ['roll', 'pitch', 'yaw']
            m.position = [float(i), 2.0 * i, 3.0 * i]; m.velocity = [0.0, 0.0, -float(i)]
        elif kind == 'diag':
            m = DiagnosticArray(); st = DiagnosticStatus(); st.name = 'controller'
            st.values = [KeyValue(key='K_e.roll', value=repr(i / 7.0))]; m.status = [st]
        else:
            m = String(); m.data = f'other {i}'
        return m
    n = max(s['count'] for p, s in pubs.values())
    period = 1.0 / cfg.get('rate', 500.0)
    t0 = time.monotonic()
    for i in range(n):
        for topic, (p, s) in pubs.items():
            if i < s['count']:
                for _ in range(s.get('repeat', 1)):
                    p.publish(make(s['kind'], i))
        delay = t0 + (i + 1) * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    for topic, (p, s) in pubs.items():
        if s['reliability'] == 'reliable':
            p.wait_for_all_acked(Duration(seconds=10))
    print('SENT', flush=True)
    time.sleep(cfg.get('linger', 1.0))
    node.destroy_node(); rclpy.try_shutdown()
''')


def env():
    e = dict(os.environ)
    e['PYTHONPATH'] = ROOT + (os.pathsep + e['PYTHONPATH'] if e.get('PYTHONPATH') else '')
    return e


def start_recorder(out, *params):
    cmd = [sys.executable, '-m', 'fo_control_ros.nodes.recorder', '--ros-args', '-p', f'output:={out}',
           '-p', 'discovery_period:=0.2']
    for p in params:
        cmd += ['-p', p]
    return subprocess.Popen(cmd, env=env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def publish(cfg, timeout=120):
    return subprocess.run([sys.executable, '-c', PUBLISHER, json.dumps(cfg)], env=env(), capture_output=True,
                          text=True, timeout=timeout)


def wait_started(proc, timeout=60):
    """Read the recorder's output until its start-up summary line (then signals reach our handlers)."""
    lines = []
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if '-> ' in line and 'recorder:' in line:
            return ''.join(lines)
    raise AssertionError('recorder did not start: ' + ''.join(lines))


def stop(proc, sig=signal.SIGINT, timeout=60):
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=timeout)
    return proc.returncode, out


def test_recorded_bag_opens_in_rosbags_with_types_counts_values_and_qos(tmp_path):
    out = tmp_path / 'run'
    rec = start_recorder(out)
    try:
        cfg = {'rate': 400.0, 'topics': {
            '/fo/attitude': {'kind': 'v3', 'count': 300, 'reliability': 'reliable'},
            '/fo/reference': {'kind': 'js', 'count': 300, 'reliability': 'reliable'},
            '/fo/controller/diagnostics': {'kind': 'diag', 'count': 60, 'reliability': 'reliable',
                                           'durability': 'transient_local'},
            '/fo/imu': {'kind': 'v3', 'count': 40, 'reliability': 'best_effort'},
            '/other/chatter': {'kind': 'str', 'count': 30, 'reliability': 'reliable', 'wait': False},
        }}
        res = publish(cfg)
        assert res.returncode == 0 and 'SENT' in res.stdout, res.stderr
    finally:
        code, log = stop(rec)
    assert code == 0, log
    assert sorted(os.listdir(out)) == ['metadata.yaml', 'run_0.mcap']
    with AnyReader([out]) as ar:
        conns = {c.topic: c for c in ar.connections}
        assert set(conns) == {'/fo/attitude', '/fo/reference', '/fo/controller/diagnostics', '/fo/imu'}
        assert conns['/fo/attitude'].msgtype == 'geometry_msgs/msg/Vector3Stamped'
        assert conns['/fo/reference'].msgtype == 'sensor_msgs/msg/JointState'
        assert conns['/fo/controller/diagnostics'].msgtype == 'diagnostic_msgs/msg/DiagnosticArray'
        # reliable streams: every message, exactly once
        assert conns['/fo/attitude'].msgcount == 300
        assert conns['/fo/reference'].msgcount == 300
        assert conns['/fo/controller/diagnostics'].msgcount == 60
        assert 1 <= conns['/fo/imu'].msgcount <= 40  # best effort may drop under load
        # the publishers' offered QoS, as rosbag2 records it
        qa = conns['/fo/attitude'].ext.offered_qos_profiles[0]
        assert qa.reliability.name == 'RELIABLE' and qa.durability.name == 'VOLATILE'
        qd = conns['/fo/controller/diagnostics'].ext.offered_qos_profiles[0]
        assert qd.durability.name == 'TRANSIENT_LOCAL'
        assert conns['/fo/imu'].ext.offered_qos_profiles[0].reliability.name == 'BEST_EFFORT'
        assert conns['/fo/attitude'].digest.startswith('RIHS01_')
        seen = {t: [] for t in conns}
        times = []
        for c, t, raw in ar.messages():
            m = ar.deserialize(raw, c.msgtype)
            times.append(t)
            if c.topic in ('/fo/attitude', '/fo/imu'):
                seen[c.topic].append((m.header.stamp.sec, m.vector.x, m.vector.y, m.vector.z))
            elif c.topic == '/fo/reference':
                seen[c.topic].append((m.header.stamp.nanosec, list(m.name), list(m.position), list(m.velocity)))
            else:
                seen[c.topic].append(float(m.status[0].values[0].value))
    assert seen['/fo/attitude'] == [(i, i * 0.5, -1.0 * i, 0.125) for i in range(300)]
    assert seen['/fo/reference'] == [(i, ['roll', 'pitch', 'yaw'], [float(i), 2.0 * i, 3.0 * i],
                                      [0.0, 0.0, -float(i)]) for i in range(300)]
    assert seen['/fo/controller/diagnostics'] == [i / 7.0 for i in range(60)]
    imu = [s[0] for s in seen['/fo/imu']]
    assert imu == sorted(set(imu)) and set(imu) <= set(range(40))
    assert min(times) > 0
    # log_time = receive time >= publish_time = source time, both real clocks
    for m in BagReader(out):
        assert 0 < m.publish_time <= m.log_time < m.publish_time + 30_000_000_000


def _mcap_library_count(path):
    """Messages the mcap library's own stream reader gets from a killed file before it fails."""
    n = 0
    try:
        for rec in StreamReader(str(path)).records:
            if isinstance(rec, Message):
                n += 1
    except (EndOfFile, Exception):
        pass
    return n


def test_sigkill_loses_at_most_the_open_chunk(tmp_path):
    out = tmp_path / 'killed'
    chunk = 4096
    rec = start_recorder(out, f'chunk_size:={chunk}', 'chunk_interval:=60.0')
    n = 500
    try:
        res = publish({'rate': 500.0, 'linger': 0.1, 'topics': {
            '/fo/attitude': {'kind': 'v3', 'count': n, 'reliability': 'reliable'}}})
        assert res.returncode == 0, res.stderr
        time.sleep(2.0)  # acknowledged by DDS; let the recorder take and write the last ones
    finally:
        rec.send_signal(signal.SIGKILL)
        rec.communicate(timeout=30)
    assert rec.returncode == -signal.SIGKILL
    mcap = out / 'killed_0.mcap'
    assert not (out / 'metadata.yaml').exists()  # never finalised
    got = []
    with pytest.raises(BagCorruptError) as exc:
        for m in BagReader(out):
            got.append(m)
    assert str(mcap) in str(exc.value) and 'offset' in str(exc.value)
    # exactly what the mcap library itself reads from the complete chunks, in order, the first ones sent
    assert len(got) == _mcap_library_count(mcap)
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    xs = [store.deserialize_cdr(m.data, m.type).vector.x for m in got]
    assert xs == [i * 0.5 for i in range(len(got))]
    # at most the open chunk is lost: fewer messages than fit in one chunk (each record > 60 bytes)
    assert n - chunk // 60 <= len(got) < n
    # recover gives a finalised bag with all of them that rosbags opens
    count, errors = recover(str(out), str(tmp_path / 'recovered'))
    assert count == len(got) and errors
    with AnyReader([tmp_path / 'recovered']) as ar:
        (c,) = ar.connections
        assert c.msgcount == len(got) and c.ext.offered_qos_profiles[0].reliability.name == 'RELIABLE'
    cli = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', 'bag', 'recover', str(out),
                          str(tmp_path / 'recovered2')], env=env(), capture_output=True, text=True, timeout=120)
    assert cli.returncode == 0 and f'recovered {len(got)} messages' in cli.stdout, cli.stderr


def test_recorder_sigterm_finalises_and_bad_parameter_is_refused(tmp_path):
    rec = start_recorder(tmp_path / 'quiet', 'regex:=^/nothing_here$')
    wait_started(rec)
    code, log = stop(rec, signal.SIGTERM)
    assert code == 0, log
    assert (tmp_path / 'quiet' / 'metadata.yaml').exists()
    assert list(BagReader(tmp_path / 'quiet')) == []
    bad = start_recorder(tmp_path / 'bad', 'compression:=gzip')
    out, _ = bad.communicate(timeout=60)
    assert bad.returncode != 0
    assert 'compression' in out and 'zstd' in out


SINK = textwrap.dedent('''
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from geometry_msgs.msg import Vector3Stamped
    rclpy.init()
    node = rclpy.create_node('fo_test_sink')
    node.create_subscription(Vector3Stamped, '/fo/torque_cmd', lambda m: None,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    print('READY', flush=True)
    try:
        rclpy.spin(node)
    except BaseException:
        pass
''')


def test_topic_seen_only_through_a_subscriber_is_recorded_from_its_first_message(tmp_path):
    """As in lockstep: the plant subscribes /fo/torque_cmd before the controller publishes; the recorder
    subscribes then already, so the first commands are in the bag, with the publisher's offer."""
    sink = subprocess.Popen([sys.executable, '-c', SINK], env=env(), stdout=subprocess.PIPE, text=True)
    rec = None
    try:
        assert sink.stdout.readline().strip() == 'READY'
        rec = start_recorder(tmp_path / 'early')
        # The recorder may subscribe during its start-up (before its summary line) or later.
        lines = wait_started(rec).splitlines()
        while not any('recording /fo/torque_cmd' in line for line in lines):
            line = rec.stdout.readline()
            if not line:
                raise AssertionError('recorder never subscribed /fo/torque_cmd: ' + '\n'.join(lines))
            lines.append(line)
        line = next(line for line in lines if 'recording /fo/torque_cmd' in line)
        assert '(0 publisher(s) so far)' in line
        res = publish({'rate': 500.0, 'topics': {
            '/fo/torque_cmd': {'kind': 'v3', 'count': 100, 'reliability': 'reliable',
                               'durability': 'transient_local', 'subscribers': 2}}})  # sink + recorder
        assert res.returncode == 0, res.stderr
    finally:
        if rec is not None:
            code, log = stop(rec)
        sink.kill()
        sink.communicate(timeout=30)
    assert code == 0, log
    with AnyReader([tmp_path / 'early']) as ar:
        (c,) = ar.connections
        assert c.topic == '/fo/torque_cmd' and c.msgcount == 100
        assert c.ext.offered_qos_profiles[0].durability.name == 'TRANSIENT_LOCAL'  # the publisher's offer
        assert [ar.deserialize(d, c.msgtype).header.stamp.sec for _, _, d in ar.messages()] == list(range(100))


def test_sigkill_mid_stream_keeps_every_message_up_to_the_last_closed_chunk(tmp_path):
    """Chunks closed on their age (as in a running suite), three topics published together, the
    recorder SIGKILLed while they still flow: the recovered bag holds every message of every closed
    chunk, each topic's messages without a gap from the first, and every topic up to the newest
    message recovered (a chunk closes between two take passes, never with one topic drained and
    another's older messages still queued); only the open chunk is lost."""
    out = tmp_path / 'killed'
    topics = ('/fo_kill/a', '/fo_kill/b', '/fo_kill/c')
    rec = start_recorder(out, 'chunk_interval:=0.2', 'batch_period:=0.02', "regex:='^/fo_kill/'")
    wait_started(rec)
    pub = subprocess.Popen([sys.executable, '-c', PUBLISHER, json.dumps({'rate': 100.0, 'linger': 0.1, 'topics': {
        t: {'kind': 'v3', 'count': 3000, 'reliability': 'reliable'} for t in topics}})],
        env=env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    mcap = out / 'killed_0.mcap'
    try:
        end = time.monotonic() + 120
        while time.monotonic() < end and (not mcap.exists() or _mcap_library_count(mcap) < 600):
            assert pub.poll() is None, pub.stdout.read()
            time.sleep(0.2)
        assert pub.poll() is None, 'the publisher ended before the kill'
        rec.send_signal(signal.SIGKILL)
        rec.communicate(timeout=30)
    finally:
        pub.kill()
        pub.communicate(timeout=30)
        if rec.poll() is None:
            rec.kill()
    assert rec.returncode == -signal.SIGKILL
    in_chunks = _mcap_library_count(mcap)
    count, errors = recover(str(out), str(tmp_path / 'recovered'))
    assert errors and count == in_chunks >= 600
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    seqs = {t: [] for t in topics}
    for m in BagReader(tmp_path / 'recovered'):
        seqs[m.topic].append(int(store.deserialize_cdr(m.data, m.type).header.stamp.sec))
    for t, s in seqs.items():
        assert s == list(range(len(s))), t
    newest = max(len(s) for s in seqs.values()) - 1
    published = len(topics) * (newest + 1)          # every topic up to the newest message recovered
    print(f'recovered {count} of {published} published up to the last closed chunk '
          f'({", ".join(f"{t} {len(s)}" for t, s in seqs.items())})')
    # only the newest publication round may be split by the chunk boundary
    assert count >= published - (len(topics) - 1), seqs


def test_a_re_sent_stamped_message_is_recorded_once(tmp_path):
    """A lockstep plant re-sends an unanswered step, byte for byte: the bag holds it once (a
    1000-step run, 1000 steps). An unstamped message that repeats is a new one and kept."""
    out = tmp_path / 'resent'
    rec = start_recorder(out, "regex:=^/fo/|^/other$")
    try:
        wait_started(rec)
        res = publish({'topics': {'/fo/attitude': {'kind': 'v3', 'count': 30, 'reliability': 'reliable',
                                                   'repeat': 2},
                                  '/other': {'kind': 'str', 'count': 30, 'reliability': 'reliable', 'repeat': 2}},
                       'rate': 100.0})
        assert 'SENT' in res.stdout, res.stderr
    finally:
        code, log = stop(rec)
    assert code == 0, log
    from fo_control_ros.bag import BagReader
    counts = {t: i.message_count for t, i in BagReader(str(out)).topics().items()}
    assert counts == {'/fo/attitude': 30, '/other': 60}, (counts, log)
    assert '30 re-sent duplicates not written' in log, log
