"""Bag format without ROS: rosbag2 schema text, QoS/metadata YAML, reading by other tools (rosbags,
mcap, mcap-ros2-support), bags made by rosbag2 and rosbags, truncated and corrupt files, recovery."""
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosbags.typesys import Stores, get_typestore

from fo_control_ros.bag import BagCorruptError, BagReader, BagWriter, msgdef, rosbag2_yaml
from fo_control_ros.bag.tools import Decoder, info, recover

SEP = '\n' + '=' * 80 + '\n'
STORE = get_typestore(Stores.ROS2_JAZZY)


def share_msg(pkg, name):
    path = os.path.join(sys.prefix, 'share', pkg, 'msg', name + '.msg')
    with open(path, encoding='utf-8', newline='') as f:
        return f.read()


# Expected dependency order worked out by hand from the .msg files: rosbag2 appends each dependency
# once, depth first, the dependencies of one file in sorted order.
EXPECTED_ORDER = {
    'geometry_msgs/msg/Vector3Stamped': ['geometry_msgs/Vector3', 'std_msgs/Header', 'builtin_interfaces/Time'],
    'sensor_msgs/msg/Imu': ['geometry_msgs/Quaternion', 'geometry_msgs/Vector3', 'std_msgs/Header',
                            'builtin_interfaces/Time'],
    'sensor_msgs/msg/JointState': ['std_msgs/Header', 'builtin_interfaces/Time'],
    'diagnostic_msgs/msg/DiagnosticArray': ['diagnostic_msgs/DiagnosticStatus', 'diagnostic_msgs/KeyValue',
                                            'std_msgs/Header', 'builtin_interfaces/Time'],
    'rosgraph_msgs/msg/Clock': ['builtin_interfaces/Time'],
    'geometry_msgs/msg/PoseStamped': ['geometry_msgs/Pose', 'geometry_msgs/Point', 'geometry_msgs/Quaternion',
                                      'std_msgs/Header', 'builtin_interfaces/Time'],
}


@pytest.mark.parametrize('type_name', sorted(EXPECTED_ORDER))
def test_schema_text_is_rosbag2s(type_name):
    text = msgdef.full_text(type_name)
    pkg, _, name = type_name.split('/')
    expected = share_msg(pkg, name)
    for dep in EXPECTED_ORDER[type_name]:
        dpkg, dname = dep.split('/')
        expected += SEP + 'MSG: ' + dep + '\n' + share_msg(dpkg, dname)
    assert text == expected
    names = [part.split('\n', 1)[0] for part in text.split(SEP)[1:]]
    assert len(names) == len(set(names))  # every dependency once


def test_schema_decodes_with_mcap_ros2_and_rosbags(tmp_path):
    from mcap_ros2.decoder import DecoderFactory
    msg = STORE.types['sensor_msgs/msg/Imu'](
        header=STORE.types['std_msgs/msg/Header'](
            stamp=STORE.types['builtin_interfaces/msg/Time'](sec=3, nanosec=7), frame_id='base_link'),
        orientation=STORE.types['geometry_msgs/msg/Quaternion'](x=0.1, y=0.2, z=0.3, w=0.9),
        orientation_covariance=np.zeros(9),
        angular_velocity=STORE.types['geometry_msgs/msg/Vector3'](x=1.5, y=-2.5, z=3.25),
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=STORE.types['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=9.81),
        linear_acceleration_covariance=np.zeros(9))
    with BagWriter(tmp_path / 'b') as w:
        w.add_topic('/fo/imu', 'sensor_msgs/msg/Imu', [rosbag2_yaml.make_qos(depth=1, reliability='best_effort')])
        w.write('/fo/imu', STORE.serialize_cdr(msg, 'sensor_msgs/msg/Imu'), 10_000, 9_000)
    with open(tmp_path / 'b' / 'b_0.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        (schema, channel, m, decoded), = list(reader.iter_decoded_messages())
        assert schema.name == 'sensor_msgs/msg/Imu' and schema.encoding == 'ros2msg'
        assert channel.message_encoding == 'cdr'
        assert channel.metadata['topic_type_hash'] == msgdef.type_hash('sensor_msgs/msg/Imu')
        assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
        assert (m.log_time, m.publish_time) == (10_000, 9_000)
        assert decoded.angular_velocity.z == 3.25 and decoded.header.frame_id == 'base_link'
        assert reader.get_summary().chunk_indexes[0].compression == 'zstd'
    dec = Decoder()
    (bm,) = list(BagReader(tmp_path / 'b'))
    assert dec.decode(bm.data, bm.type).orientation.w == 0.9


def test_qos_yaml_is_rosbag2s():
    q = rosbag2_yaml.make_qos(depth=1, reliability='best_effort')
    # yaml-cpp's Dump of rosbag2's QoS vector, version 9 (policy names from rmw_qos_*_to_str)
    assert rosbag2_yaml.dump_qos_profiles([q]) == (
        '- history: keep_last\n  depth: 1\n  reliability: best_effort\n  durability: volatile\n'
        '  deadline:\n    sec: 9223372036\n    nsec: 854775807\n'
        '  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: automatic\n'
        '  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n'
        '  avoid_ros_namespace_conventions: false')
    # version 8 (integer policies, Foxy-era infinity) as found in older bags reads to the same profile
    v8 = ('- history: 1\n  depth: 1\n  reliability: 2\n  durability: 2\n  deadline:\n    sec: 2147483647\n'
          '    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n'
          '  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n'
          '  avoid_ros_namespace_conventions: false')
    assert rosbag2_yaml.parse_qos_profiles(v8) == [q]
    with pytest.raises(ValueError, match='reliability'):
        rosbag2_yaml.normalize_qos(dict(q, reliability='sometimes'))


def _write_suite_bag(path, n=200, chunk_size=2048):
    V = STORE.types['geometry_msgs/msg/Vector3Stamped']
    H, T, V3 = (STORE.types[t] for t in ('std_msgs/msg/Header', 'builtin_interfaces/msg/Time',
                                         'geometry_msgs/msg/Vector3'))
    sent = []
    with BagWriter(path, chunk_size=chunk_size, custom_data={'run': 'unit'}) as w:
        w.add_topic('/fo/attitude', 'geometry_msgs/msg/Vector3Stamped',
                    [rosbag2_yaml.make_qos(depth=1, reliability='best_effort')])
        w.add_topic('/fo/torque_cmd', 'geometry_msgs/Vector3Stamped', [rosbag2_yaml.make_qos()])
        for i in range(n):
            topic = '/fo/attitude' if i % 3 else '/fo/torque_cmd'
            m = V(header=H(stamp=T(sec=i, nanosec=i), frame_id='base_link'), vector=V3(x=i * 0.25, y=-i, z=1.0))
            data = bytes(STORE.serialize_cdr(m, V.__msgtype__))
            w.write(topic, data, 1_000_000_000 + i * 1_000_000, 999_000_000 + i * 1_000_000)
            sent.append((topic, data))
    return sent


def test_metadata_yaml_and_rosbag2_record(tmp_path):
    bag = tmp_path / 'run1'
    sent = _write_suite_bag(bag)
    assert sorted(os.listdir(bag)) == ['metadata.yaml', 'run1_0.mcap']
    text = (bag / 'metadata.yaml').read_text()
    meta = yaml.safe_load(text)['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['message_count'] == len(sent)
    assert meta['relative_file_paths'] == ['run1_0.mcap']
    assert meta['files'][0]['message_count'] == len(sent)
    assert meta['duration']['nanoseconds'] == (len(sent) - 1) * 1_000_000
    assert meta['starting_time']['nanoseconds_since_epoch'] == 1_000_000_000
    assert meta['custom_data'] == {'run': 'unit'}
    topics = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    assert topics['/fo/torque_cmd']['topic_metadata']['type'] == 'geometry_msgs/msg/Vector3Stamped'
    assert topics['/fo/torque_cmd']['message_count'] == sum(1 for t, _ in sent if t == '/fo/torque_cmd')
    assert topics['/fo/attitude']['topic_metadata']['offered_qos_profiles'][0]['reliability'] == 'best_effort'
    # the `rosbag2` metadata record inside the MCAP holds the same map (last one written at close)
    with open(bag / 'run1_0.mcap', 'rb') as f:
        records = [m for m in make_reader(f).iter_metadata() if m.name == 'rosbag2']
    assert len(records) == 1  # one, complete (no empty duplicate from the open)
    assert yaml.safe_load(records[-1].metadata['serialized_metadata']) == meta
    # rosbags reads the directory through metadata.yaml, with our QoS and counts
    from rosbags.rosbag2 import Reader
    with Reader(bag) as r:
        assert r.message_count == len(sent)
        conns = {c.topic: c for c in r.connections}
        assert conns['/fo/attitude'].ext.offered_qos_profiles[0].reliability.name == 'BEST_EFFORT'
        assert conns['/fo/attitude'].ext.offered_qos_profiles[0].depth == 1
        assert conns['/fo/attitude'].digest == msgdef.type_hash('geometry_msgs/msg/Vector3Stamped')
        got = [(c.topic, bytes(d)) for c, _, d in r.messages()]
    assert got == sent
    with AnyReader([bag]) as ar:
        vals = [ar.deserialize(d, c.msgtype).vector.x for c, _, d in ar.messages()]
    assert vals == [i * 0.25 for i in range(len(sent))]


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_reads_rosbags_made_bags(tmp_path, storage):
    from rosbags.rosbag2 import StoragePlugin
    String = STORE.types['std_msgs/msg/String']
    path = tmp_path / f'rb_{storage}'
    with RosbagsWriter(path, version=9, storage_plugin=StoragePlugin[storage.upper()]) as w:
        c = w.add_connection('/chatter', 'std_msgs/msg/String', typestore=STORE)
        for i in range(5):
            w.write(c, 100 + i, STORE.serialize_cdr(String(data=f'msg {i}'), 'std_msgs/msg/String'))
    msgs = list(BagReader(path))
    assert [(m.topic, m.type, m.log_time) for m in msgs] == [('/chatter', 'std_msgs/msg/String', 100 + i)
                                                             for i in range(5)]
    assert [Decoder().decode(m.data, m.type).data for m in msgs] == [f'msg {i}' for i in range(5)]


def _complete_chunk_messages(path, cut):
    """Independent oracle from the mcap library's summary of the intact file: the log times of
    messages in chunks that end at or before byte `cut`."""
    with open(path, 'rb') as f:
        reader = make_reader(f)
        chunks = reader.get_summary().chunk_indexes
        end_time = max([c.message_end_time for c in chunks if c.chunk_start_offset + c.chunk_length <= cut],
                       default=-1)
        return [m.log_time for _, _, m in reader.iter_messages(log_time_order=False) if m.log_time <= end_time]


@pytest.mark.parametrize('fraction', [0.3, 0.62, 0.97])
def test_truncated_file_gives_error_and_intact_messages(tmp_path, fraction):
    bag = tmp_path / 'b'
    sent = _write_suite_bag(bag, n=300)
    mcap_path = bag / 'b_0.mcap'
    data = mcap_path.read_bytes()
    cut = int(len(data) * fraction)
    expected = _complete_chunk_messages(mcap_path, cut)
    assert 0 < len(expected) <= len(sent)  # 0.97 cuts into the summary: all messages intact, no footer
    broken = tmp_path / 'cut.mcap'
    broken.write_bytes(data[:cut])
    got = []
    with pytest.raises(BagCorruptError) as exc:
        for m in BagReader(broken):
            got.append(m)
    assert [m.log_time for m in got] == expected
    assert [m.data for m in got] == [d for _, d in sent[:len(got)]]
    assert str(broken) in str(exc.value) and 'offset' in str(exc.value) and 'truncated' in str(exc.value)
    # warn mode yields the same and warns instead
    with pytest.warns(UserWarning, match='offset'):
        assert len(list(BagReader(broken, on_error='warn'))) == len(expected)
    # recover: a new, finalised bag with exactly the intact messages, readable by rosbags
    count, errors = recover(str(broken), str(tmp_path / 'fixed'))
    assert count == len(expected) and errors
    with AnyReader([tmp_path / 'fixed']) as ar:
        assert [bytes(d) for _, _, d in ar.messages()] == [m.data for m in got]
    assert info(str(tmp_path / 'fixed'))['errors'] == []


def test_corrupt_chunk_is_skipped_and_reported(tmp_path):
    bag = tmp_path / 'b'
    sent = _write_suite_bag(bag, n=300)
    mcap_path = bag / 'b_0.mcap'
    with open(mcap_path, 'rb') as f:
        reader = make_reader(f)
        chunks = reader.get_summary().chunk_indexes
        victim = chunks[len(chunks) // 2]
        lost = {m.log_time for _, _, m in reader.iter_messages(starting_at=victim.message_start_time,
                                                               ending_at=victim.message_end_time)}
    data = bytearray(mcap_path.read_bytes())
    # damage the compressed payload (the last bytes of the chunk record), keep the framing
    end = victim.chunk_start_offset + victim.chunk_length
    for i in range(end - 12, end - 4):
        data[i] ^= 0xFF
    mcap_path.write_bytes(bytes(data))
    got = []
    with pytest.raises(BagCorruptError) as exc:
        for m in BagReader(bag):
            got.append(m.log_time)
    assert f'offset {victim.chunk_start_offset}' in str(exc.value)
    all_times = [1_000_000_000 + i * 1_000_000 for i in range(len(sent))]
    assert got == [t for t in all_times if t not in lost]


def test_bag_info_cli_and_bad_input(tmp_path):
    bag = tmp_path / 'b'
    _write_suite_bag(bag, n=30)
    out = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', 'bag', 'info', str(bag)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert '/fo/attitude' in out.stdout and 'geometry_msgs/msg/Vector3Stamped' in out.stdout
    assert 'Messages:  30' in out.stdout and 'Duration:  0.029 s' in out.stdout
    with pytest.raises(ValueError, match='log_time'):
        with BagWriter(tmp_path / 'c') as w:
            w.add_topic('/x', 'std_msgs/msg/String')
            w.write('/x', b'\0\1\0\0\1\0\0\0\0', 0)
    with pytest.raises(ValueError, match='compression'):
        BagWriter(tmp_path / 'd', compression='gzip')
    with pytest.raises(ValueError, match='chunk_size'):
        BagWriter(tmp_path / 'e', chunk_size=10)
    notmcap = tmp_path / 'x.mcap'
    notmcap.write_bytes(b'hello world, not a bag')
    with pytest.raises(BagCorruptError, match='bad magic'):
        list(BagReader(notmcap))


def test_bag_info_exits_non_zero_on_a_damaged_bag_and_prints_exact_start(tmp_path):
    from fo_control_ros.bag.tools import format_info
    bag = tmp_path / 'b'
    _write_suite_bag(bag, n=200)
    mcap_path = next(bag.glob('*.mcap'))
    data = mcap_path.read_bytes()
    mcap_path.write_bytes(data[:int(len(data) * 0.6)])          # killed while writing
    out = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', 'bag', 'info', str(bag)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 1, (out.stdout, out.stderr)
    assert 'DAMAGE' in out.stdout and 'damaged' in out.stderr and 'recover' in out.stderr
    # the start second is the nanoseconds, digit for digit (a float / 1e9 rounds at 2**53 ns)
    text = format_info({'path': 'p', 'files': [], 'storage': 'mcap', 'message_count': 1, 'duration': 0.0,
                        'start': 1_765_000_000_123_456_789, 'topics': {}, 'errors': []})
    assert 'Start:     1765000000.123456789 s (ns 1765000000123456789)' in text


def test_cdr_encode_is_read_by_mcap_ros2_and_refuses_bad_fields():
    """bag/cdr.py (rosbags' public API) encodes what mcap-ros2-support's own decoder reads back."""
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    from fo_control_ros.bag import cdr
    header = {'stamp': {'sec': 12, 'nanosec': 345}, 'frame_id': 'base_link'}
    msgs = {
        'geometry_msgs/msg/Vector3Stamped': {'header': header,
                                             'vector': {'x': 0.5, 'y': -1.25, 'z': 3.0}},
        'sensor_msgs/msg/JointState': {'header': header, 'name': ['roll', 'pitch', 'yaw'],
                                       'position': [1.0, 2.0, 3.0], 'velocity': [0.0, -1.0, 4.5],
                                       'effort': [7.0, 8.0, 9.0]},
        'diagnostic_msgs/msg/DiagnosticArray': {'header': header, 'status': [
            {'level': 1, 'name': 'controller: pid', 'message': 'ok', 'hardware_id': 'fo',
             'values': [{'key': 'steps', 'value': '10890'}]}]},
    }
    factory = DecoderFactory()
    for i, (typ, value) in enumerate(msgs.items()):
        data = cdr.encode(typ, value)
        decode = factory.decoder_for('cdr', Schema(id=i + 1, name=typ, encoding='ros2msg',
                                                   data=msgdef.full_text(typ).encode()))
        back = decode(data)
        assert (back.header.stamp.sec, back.header.stamp.nanosec) == (12, 345)
        assert cdr.decode(data, typ).header.frame_id == 'base_link'
    assert back.status[0].level == 1 and back.status[0].values[0].value == '10890'
    decode_joint = factory.decoder_for('cdr', Schema(
        id=9, name='sensor_msgs/msg/JointState', encoding='ros2msg',
        data=msgdef.full_text('sensor_msgs/msg/JointState').encode()))
    joint = decode_joint(cdr.encode('sensor_msgs/msg/JointState', msgs['sensor_msgs/msg/JointState']))
    assert list(joint.name) == ['roll', 'pitch', 'yaw'] and list(joint.velocity) == [0.0, -1.0, 4.5]
    with pytest.raises(ValueError, match=r"missing fields \['vector'\]"):
        cdr.encode('geometry_msgs/msg/Vector3Stamped', {'header': header})
    with pytest.raises(ValueError, match=r"unknown fields \['w'\]"):
        cdr.encode('geometry_msgs/msg/Vector3Stamped', {
            'header': header, 'vector': {'x': 0.0, 'y': 0.0, 'z': 0.0, 'w': 1.0}})
    with pytest.raises(ValueError, match='nosuch_msgs/msg/X'):
        cdr.encode('nosuch_msgs/msg/X', {})
