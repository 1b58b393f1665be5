"""Replay over real DDS, separate processes: a bag written by the `rosbags` library (types the suite
does not use) is played by `fo-control replay` (the replay node) and received by a subscriber with the
right contents, topic selection and remapping, /clock, and QoS from the recorded offers + overrides."""
import json
import os
import subprocess
import sys
import textwrap

import pytest

from rosbags.rosbag2 import Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_typestore

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
N = 20
T0 = 1_700_000_000_000_000_000
STEP = 50_000_000  # 50 ms between messages in the bag

SUBSCRIBER = textwrap.dedent('''
    import json, sys, time
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
    from std_msgs.msg import String
    from geometry_msgs.msg import PoseStamped
    from rosgraph_msgs.msg import Clock
    n = int(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node('fo_test_replay_sink')
    got = {'/chatter': [], '/replayed/pose': [], '/pose': [], '/ignored': [], '/clock': []}
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(String, '/chatter', lambda m: got['/chatter'].append(m.data), qos)
    node.create_subscription(String, '/ignored', lambda m: got['/ignored'].append(m.data), qos)
    pose = lambda key: (lambda m: got[key].append(
        [m.header.stamp.sec, m.header.frame_id, m.pose.position.x, m.pose.position.y, m.pose.orientation.w]))
    node.create_subscription(PoseStamped, '/replayed/pose', pose('/replayed/pose'), qos)
    node.create_subscription(PoseStamped, '/pose', pose('/pose'), qos)
    node.create_subscription(Clock, '/clock', lambda m: got['/clock'].append(
        m.clock.sec * 1000000000 + m.clock.nanosec), qos)
    print('READY', flush=True)
    end = time.monotonic() + 90
    offers = {}
    while time.monotonic() < end and (len(got['/chatter']) < n or len(got['/replayed/pose']) < n):
        rclpy.spin_once(node, timeout_sec=0.05)
        for t in ('/chatter', '/replayed/pose', '/ignored', '/pose'):
            for info in node.get_publishers_info_by_topic(t):
                if info.node_name == 'replay':
                    q = info.qos_profile
                    offers[t] = [q.reliability.name, q.durability.name]
    for _ in range(10):
        rclpy.spin_once(node, timeout_sec=0.05)
    print('RESULT ' + json.dumps({'got': got, 'offers': offers}), flush=True)
    node.destroy_node(); rclpy.try_shutdown()
''')


def env():
    e = dict(os.environ)
    e['PYTHONPATH'] = ROOT + (os.pathsep + e['PYTHONPATH'] if e.get('PYTHONPATH') else '')
    return e


def qos(reliability, durability):
    return parse_qos([{'history': 'keep_last', 'depth': 10, 'reliability': reliability, 'durability': durability,
                       'deadline': {'sec': 0, 'nsec': 0}, 'lifespan': {'sec': 0, 'nsec': 0},
                       'liveliness': 'automatic', 'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
                       'avoid_ros_namespace_conventions': False}])


def write_rosbags_bag(path):
    store = get_typestore(Stores.ROS2_JAZZY)
    String, Pose = store.types['std_msgs/msg/String'], store.types['geometry_msgs/msg/PoseStamped']
    H, T = store.types['std_msgs/msg/Header'], store.types['builtin_interfaces/msg/Time']
    P, Pt, Q = (store.types[t] for t in ('geometry_msgs/msg/Pose', 'geometry_msgs/msg/Point',
                                         'geometry_msgs/msg/Quaternion'))
    with Writer(path, version=9) as w:
        chatter = w.add_connection('/chatter', 'std_msgs/msg/String', typestore=store,
                                   offered_qos_profiles=qos('reliable', 'volatile'))
        pose = w.add_connection('/pose', 'geometry_msgs/msg/PoseStamped', typestore=store,
                                offered_qos_profiles=qos('reliable', 'volatile'))
        ignored = w.add_connection('/ignored', 'std_msgs/msg/String', typestore=store)
        for i in range(N):
            t = T0 + i * STEP
            w.write(chatter, t, store.serialize_cdr(String(data=f'hello {i}'), String.__msgtype__))
            msg = Pose(header=H(stamp=T(sec=i, nanosec=0), frame_id='map'),
                       pose=P(position=Pt(x=float(i), y=-0.5 * i, z=0.0), orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0)))
            w.write(pose, t + 1000, store.serialize_cdr(msg, Pose.__msgtype__))
            w.write(ignored, t + 2000, store.serialize_cdr(String(data='no'), String.__msgtype__))


def test_rosbags_bag_replays_to_a_subscriber(tmp_path):
    bag = tmp_path / 'from_rosbags'
    write_rosbags_bag(bag)
    overrides = tmp_path / 'qos.yaml'
    overrides.write_text('/chatter:\n  durability: transient_local\n')
    sink = subprocess.Popen([sys.executable, '-c', SUBSCRIBER, str(N)], env=env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert sink.stdout.readline().strip() == 'READY'
        play = subprocess.run(
            [sys.executable, '-m', 'fo_control_ros.cli', 'replay', str(bag), '--rate', '2', '--clock', '50',
             '--topics', '/chatter', '/pose', '--remap', '/pose:=/replayed/pose',
             '--qos-overrides', str(overrides), '--wait-for-subscribers', '1'],
            env=env(), capture_output=True, text=True, timeout=180)
        out, err = sink.communicate(timeout=120)
    finally:
        if sink.poll() is None:
            sink.kill()
    assert play.returncode == 0, play.stderr
    assert 'published 40 messages' in play.stderr + play.stdout
    line = [ln for ln in out.splitlines() if ln.startswith('RESULT ')]
    assert line, err
    res = json.loads(line[0][len('RESULT '):])
    got = res['got']
    assert got['/chatter'] == [f'hello {i}' for i in range(N)]
    assert got['/replayed/pose'] == [[i, 'map', float(i), -0.5 * i, 1.0] for i in range(N)]
    assert got['/pose'] == [] and got['/ignored'] == []  # remapped away / not selected
    # QoS: recorded offer (reliable, volatile) for the pose; the override made /chatter transient_local
    assert res['offers']['/replayed/pose'] == ['RELIABLE', 'VOLATILE']
    assert res['offers']['/chatter'] == ['RELIABLE', 'TRANSIENT_LOCAL']
    assert '/ignored' not in res['offers']
    # /clock carries bag time: inside the bag's span, never going backwards
    clock = got['/clock']
    assert len(clock) >= 5
    assert all(T0 <= c <= T0 + N * STEP for c in clock)
    assert clock == sorted(clock)


def test_replay_refuses_bad_input(tmp_path):
    res = subprocess.run([sys.executable, '-m', 'fo_control_ros.nodes.replay', '--ros-args',
                          '-p', f'bag:={tmp_path / "missing"}'], env=env(), capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 2
    assert "parameter 'bag'" in res.stderr and 'missing' in res.stderr and 'Traceback' not in res.stderr
    res = subprocess.run([sys.executable, '-m', 'fo_control_ros.nodes.replay', '--ros-args',
                          '-p', 'bag:=/tmp', '-p', 'rate:=0.0'], env=env(), capture_output=True, text=True,
                         timeout=120)
    assert res.returncode != 0 and 'rate' in res.stderr and '0.01' in res.stderr


LOOP_SINK = textwrap.dedent('''
    import sys, time
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    want = int(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node('fo_test_loop_sink')
    got = []
    node.create_subscription(String, '/chatter', lambda m: got.append(m.data),
                             QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    print('READY', flush=True)
    end = time.monotonic() + 90
    while time.monotonic() < end and len(got) < want:
        rclpy.spin_once(node, timeout_sec=0.05)
    print('GOT ' + '|'.join(got), flush=True)
    node.destroy_node(); rclpy.try_shutdown()
''')


def test_replay_start_offset_and_loop(tmp_path):
    import signal
    bag = tmp_path / 'from_rosbags'
    write_rosbags_bag(bag)
    sink = subprocess.Popen([sys.executable, '-c', LOOP_SINK, '25'], env=env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    play = None
    try:
        assert sink.stdout.readline().strip() == 'READY'
        # skip the first 0.5 s of the bag (chatter 0..9 at 50 ms), play at 4x, loop until stopped
        play = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.nodes.replay', '--ros-args',
                                 '-p', f'bag:={bag}', '-p', 'start_offset:=0.5', '-p', 'rate:=4.0',
                                 '-p', 'loop:=true', '-p', "topics:=['/chatter']", '-p', 'wait_for_subscribers:=1'],
                                env=env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        out, _ = sink.communicate(timeout=120)
    finally:
        if play is not None:
            play.send_signal(signal.SIGINT)
            play_out, _ = play.communicate(timeout=60)
        if sink.poll() is None:
            sink.kill()
    assert play.returncode == 0, play_out
    got = [ln for ln in out.splitlines() if ln.startswith('GOT ')][0][4:].split('|')
    one_pass = [f'hello {i}' for i in range(10, N)]
    assert got == (one_pass * 3)[:25]  # looped: 10..19, 10..19, 10..14


def test_replay_qos_from_recorded_offers():
    from fo_control_ros.bag.rosbag2_yaml import make_qos
    from fo_control_ros.nodes.replay import apply_overrides, offer_profile, parse_remaps, to_qos
    be = make_qos(history='unknown', depth=0, reliability='best_effort', durability='transient_local')
    prof = offer_profile([be, dict(be)], depth=7)  # same offers: that profile, keep-last history
    assert (prof['history'], prof['depth'], prof['reliability'], prof['durability']) == (
        'keep_last', 7, 'best_effort', 'transient_local')
    q = to_qos(prof)
    assert q.reliability.name == 'BEST_EFFORT' and q.durability.name == 'TRANSIENT_LOCAL' and q.depth == 7
    mixed = offer_profile([be, make_qos(reliability='reliable')], depth=7)  # rosbag2 falls back to default
    assert (mixed['reliability'], mixed['durability']) == ('reliable', 'volatile')
    assert offer_profile([], 5)['reliability'] == 'reliable'
    assert apply_overrides(prof, {'reliability': 'reliable', 'depth': 3}, '/x')['depth'] == 3
    import pytest
    with pytest.raises(ValueError, match="unknown QoS key 'reliablity'"):
        apply_overrides(prof, {'reliablity': 'reliable'}, '/x')
    assert parse_remaps(['/a:=/b', '/c=/d']) == {'/a': '/b', '/c': '/d'}
    with pytest.raises(ValueError, match="remap"):
        parse_remaps(['/a'])


def test_clock_schedule_keeps_its_rate_when_every_wakeup_is_late():
    """/clock ticks on a fixed grid: a loop that wakes 4.6 ms late each time (on a fake clock)
    still gets 100 ticks per second at 100 Hz; scheduling from the late wake-up gave 68."""
    from fo_control_ros.bag.playback import ClockSchedule
    clock = ClockSchedule(100.0)
    now, ticks = 0.0, 0
    while now < 10.0 - 1e-9:
        if clock.due(now):
            ticks += 1
        now += clock.wait(now) + 0.0046     # sleep until due, wake late
    assert ticks in (1000, 1001)
    # more than a period behind (a stall): one tick, then the grid restarts from now
    late = ClockSchedule(100.0)
    assert late.due(0.0) and late.due(1.0) and not late.due(1.001)
    assert abs(late.wait(1.001) - 0.009) < 1e-12
    import pytest
    with pytest.raises(ValueError, match='clock'):
        ClockSchedule(0.0)


COUNT_SINK = textwrap.dedent('''
    import json, sys, time
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node('fo_test_count_sink')
    got = {'/a': [], '/b': []}
    qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
    for t in got:
        node.create_subscription(String, t, lambda m, t=t: got[t].append(m.data), qos)
    print('READY', flush=True)
    while sys.stdin.readline().strip() != 'STOP':   # the test says when the replay has ended
        pass
    end = time.monotonic() + 5
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    print('GOT ' + json.dumps(got), flush=True)
    node.destroy_node(); rclpy.try_shutdown()
''')


def test_replay_waits_for_subscribers_by_default_and_delivers_every_message(tmp_path):
    """200 messages on each of two reliable topics, 1 ms apart, played by the node (waiting for
    subscribers by default) to a subscriber started after it: none is lost to discovery."""
    store = get_typestore(Stores.ROS2_JAZZY)
    String = store.types['std_msgs/msg/String']
    bag = tmp_path / 'burst'
    n = 200
    with Writer(bag, version=9) as w:
        conns = {t: w.add_connection(t, 'std_msgs/msg/String', typestore=store,
                                     offered_qos_profiles=qos('reliable', 'volatile'))
                 for t in ('/a', '/b')}
        for i in range(n):
            for j, (t, c) in enumerate(conns.items()):
                w.write(c, T0 + i * 1_000_000 + j, store.serialize_cdr(String(data=f'{t} {i}'),
                                                                       String.__msgtype__))
    # The sink starts once the replay is up: without waiting for subscribers the 0.2 s bag would
    # be over before the sink exists. wait_timeout is raised only so that a slow start cannot end the wait.
    play = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.nodes.replay', '--ros-args',
                             '-p', f'bag:={bag}', '-p', 'queue_depth:=1000',
                             '-p', 'wait_timeout:=300.0'],
                            env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    sink = None
    try:
        head = []
        for ln in play.stderr:       # the node's start line: its publishers exist from here on
            head.append(ln)
            if 'topics=' in ln:
                break
        sink = subprocess.Popen([sys.executable, '-c', COUNT_SINK], env=env(),
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        assert sink.stdout.readline().strip() == 'READY', ''.join(head)
        # The sink takes nothing until STOP: DDS receives and acknowledges in its own threads,
        # into the subscription's keep-all history, so the count does not depend on spinning.
        play_out, play_err = play.communicate(timeout=400)
        play_err = ''.join(head) + play_err
        out, err = sink.communicate('STOP\n', timeout=120)
    finally:
        for proc in (play, sink):
            if proc is not None and proc.poll() is None:
                proc.kill()
    assert play.returncode == 0, play_err
    assert f'published {2 * n} messages' in play_err + play_out
    line = [ln for ln in out.splitlines() if ln.startswith('GOT ')]
    assert line, err
    got = json.loads(line[0][4:])
    for t in ('/a', '/b'):
        assert got[t] == [f'{t} {i}' for i in range(n)], (t, len(got[t]))


def test_two_part_type_names_replay(tmp_path):
    """rosbag2 writes and reads two-part type names (`std_msgs/String`, e.g. its own test bags):
    replay publishes them as pkg/msg/Type, every message to a subscriber over DDS."""
    import sqlite3
    from fo_control_ros.nodes.recorder import load_msg_class
    from std_msgs.msg import String
    assert load_msg_class('std_msgs/String') is String
    with pytest.raises(ValueError, match="type name 'String'"):
        load_msg_class('String')
    bag = tmp_path / 'two_part'
    write_rosbags_bag(bag)
    db = next(bag.glob('*.db3'))
    con = sqlite3.connect(db)
    con.execute("UPDATE topics SET type = replace(type, '/msg/', '/')")
    con.commit()
    assert sorted(r[0] for r in con.execute('SELECT type FROM topics')) == [
        'geometry_msgs/PoseStamped', 'std_msgs/String', 'std_msgs/String']
    con.close()
    meta = bag / 'metadata.yaml'
    meta.write_text(meta.read_text().replace('/msg/', '/'))
    sink = subprocess.Popen([sys.executable, '-c', LOOP_SINK, str(N)], env=env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert sink.stdout.readline().strip() == 'READY'
        play = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', 'replay', str(bag), '--rate', '5',
                               '--topics', '/chatter'], env=env(), capture_output=True, text=True, timeout=180)
        out, err = sink.communicate(timeout=120)
    finally:
        if sink.poll() is None:
            sink.kill()
    assert play.returncode == 0, play.stderr
    assert 'not importable' not in play.stderr, play.stderr
    assert f'published {N} messages' in play.stderr + play.stdout, play.stderr
    got = [ln for ln in out.splitlines() if ln.startswith('GOT ')][0][4:].split('|')
    assert got == [f'hello {i}' for i in range(N)]
