"""nodes/cdr.py: the struct codec of the loop's messages against rclpy's own (de)serialisation."""
import struct

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from fo_control_ros.nodes import cdr, common as c

FRAMES = ('base_link', '', 'ab', 'abc', 'abcd')
STAMPS = (0, 1, 123456789012, 5 * 10**9 + 7)


@pytest.mark.parametrize('fid', FRAMES)
def test_vector3_stamped_both_ways(fid):
    rng = np.random.default_rng(len(fid))
    for ns in STAMPS:
        v = rng.normal(size=3)
        ours = cdr.vector3_stamped(ns, fid, *v)
        assert deserialize_message(ours, Vector3Stamped) == c.vector3_msg(ns, v, frame_id=fid)
        r = cdr.read_vector3_stamped(serialize_message(c.vector3_msg(ns, v, frame_id=fid)))
        assert r.vector == tuple(v) and r.header.frame_id == fid       # bit for bit
        assert r.header.stamp == divmod(ns, 10**9)


@pytest.mark.parametrize('fid', FRAMES)
def test_imu_both_ways(fid):
    rng = np.random.default_rng(10 + len(fid))
    for ns in STAMPS:
        q, w = rng.normal(size=4), rng.normal(size=3)
        for acc in (None, rng.normal(size=3)):
            msg = c.imu_msg(ns, q, w, acc, frame_id=fid)
            assert deserialize_message(cdr.imu(ns, fid, q, w, acc), Imu) == msg
            r = cdr.read_imu(serialize_message(msg))
            assert r.orientation == (q[1], q[2], q[3], q[0]) and r.angular_velocity == tuple(w)
            assert r.linear_acceleration_covariance[0] == (-1.0 if acc is None else 0.0)
            assert r.header.frame_id == fid and r.header.stamp == divmod(ns, 10**9)


@pytest.mark.parametrize('n', range(4))
def test_joint_state_both_ways(n):
    rng = np.random.default_rng(20 + n)
    x = rng.normal(size=6)
    for u in (None, rng.normal(size=3)):
        msg = c.reference_msg(7 * 10**9 + n, x, u)
        msg.header.frame_id = 'f' * n
        r = cdr.read_joint_state(serialize_message(msg))
        assert r.name == c.AXES and r.position == tuple(x[:3]) and r.velocity == tuple(x[3:])
        assert r.effort == (() if u is None else tuple(u)) and r.header.frame_id == 'f' * n
        ours = cdr.joint_state(7 * 10**9 + n, 'f' * n, c.AXES, x[:3], x[3:],
                               [] if u is None else u)
        assert deserialize_message(ours, JointState) == msg
    # empty arrays between full ones, names of every length (alignment)
    m = JointState()
    m.header.frame_id = 'x' * n
    m.name = ['a' * n, 'bb']
    m.position, m.velocity, m.effort = [], [1.0] * n, [2.0]
    r = cdr.read_joint_state(serialize_message(m))
    assert r.name == ('a' * n, 'bb') and r.position == () and r.velocity == (1.0,) * n
    assert r.effort == (2.0,)
    ours = cdr.joint_state(0, m.header.frame_id, r.name, [], r.velocity, r.effort)
    assert deserialize_message(ours, JointState) == m


def test_clock():
    for ns in STAMPS:
        msg = Clock()
        msg.clock = c.ns_to_stamp(ns)
        assert deserialize_message(cdr.clock(ns), Clock) == msg
        assert cdr.read_clock(serialize_message(msg)) == divmod(ns, 10**9)


@pytest.mark.parametrize('n', range(5))
def test_diagnostic_array_as_rclpy_reads_it(n):
    from diagnostic_msgs.msg import DiagnosticArray
    values = {'k' * i: (0.1 * i if i % 2 else i) for i in range(n * 3)}
    values['flag'] = True
    for ns in STAMPS:
        msg = c.diagnostics_msg(ns, 'controller: ' + 'x' * n, values, n % 3, 'm' * n, 'h' * n)
        ours = c.diagnostics_cdr(ns, 'controller: ' + 'x' * n, values, n % 3, 'm' * n, 'h' * n)
        # (rclpy leaves its padding bytes as they were: compare what reads back, and the length)
        assert deserialize_message(ours, DiagnosticArray) == msg
        assert len(ours) == len(serialize_message(msg))


def test_bad_bytes_named():
    with pytest.raises(cdr.CdrError, match='little-endian'):
        cdr.read_vector3_stamped(b'\x00\x00\x00\x00' + bytes(40))
    with pytest.raises(cdr.CdrError, match='frame_id'):
        cdr.read_imu(b'\x00\x01\x00\x00' + bytes(8) + b'\xff\x00\x00\x00')
    good = cdr.vector3_stamped(5, 'base_link', 1.0, 2.0, 3.0)
    with pytest.raises(cdr.CdrError, match='Vector3Stamped'):
        cdr.read_vector3_stamped(good[:-4])
    # what the struct decoder does not read (big-endian CDR) goes to rclpy's: the nodes' fallback
    name = b'base_link\x00'
    be = b'\x00\x00\x00\x00' + struct.pack('>iI', 3, 4) + struct.pack('>I', len(name)) + name
    be += b'\x00' * ((4 - len(be)) % 8) + struct.pack('>3d', 1.0, 2.0, 3.0)
    with pytest.raises(cdr.CdrError):
        cdr.read_vector3_stamped(be)
    msg = c.view(be, cdr.read_vector3_stamped, Vector3Stamped)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.vector.y) == (3, 4, 2.0)
