"""The lockstep fast paths of the controller and the plant (fixed-layout CDR readers, checks on
plain floats) accept and reject exactly what the general path (message view, input guard) does:
the same commands, the same accept and rejection counts with their reasons, NaN and out-of-range
inputs never used."""
import math

import pytest

from fo_control_ros.nodes import cdr, common as c

NAN, INF = float('nan'), float('inf')
DT = 1_000_000


def _inputs():
    """(kind, CDR bytes) of 40 lockstep steps with hostile inputs among them."""
    out = []
    for k in range(40):
        ns = k * DT
        y = [0.1 * math.sin(0.3 * k), -0.05, 0.02]
        w = [0.01 * k, 0.0, -0.01]
        q = (1.0, 0.0, 0.0, 0.0)
        ref = ((0.1, 0.2, 0.0), (0.0, 0.01, 0.0), (0.1, 0.2, 0.0))
        frame_att = frame_imu = c.FRAME_BODY
        names = c.AXES
        if k == 5:
            y[0] = NAN
        if k == 7:
            w[1] = 1e300
        if k == 9:
            q = (NAN, 0.0, 0.0, 0.0)
        if k == 11:
            q = (2.0, 0.0, 0.0, 0.0)
        if k == 13:
            ref = ((0.1, INF, 0.0), ref[1], ref[2])
        if k == 15:
            ref = (ref[0], ref[1], (NAN, 0.0, 0.0))
        if k == 17:
            names = ('roll', 'pitch', 'yow')
        if k == 19:
            frame_att = ''
        if k == 21:
            frame_imu = 'other'           # another frame: the general path reads it
        if k == 23:
            y[2] = -60.0                  # beyond limit_angle
        if k == 25:
            ref = (ref[0], ref[1], ())    # no effort: u_m from the hold or x_m
        stamp = ns + (DT // 2 if k == 27 else 0)   # off the grid
        out.append(('reference', cdr.joint_state(ns, '', names, *ref)))
        out.append(('attitude', cdr.vector3_stamped(stamp, frame_att, *y)))
        out.append(('imu', cdr.imu(ns, frame_imu, q, w, None)))
        if k == 30:   # the same step again (the plant re-publishing): answered from the cache
            out.append(('attitude', cdr.vector3_stamped(ns, frame_att, *y)))
            out.append(('imu', cdr.imu(ns, frame_imu, q, w, None)))
        if k == 33:   # a stamp far in the future
            out.append(('attitude', cdr.vector3_stamped(ns + 10**9 * 100, frame_att, *y)))
    return out


def _fly(node, inputs):
    sent = []
    publish = node.pub_u.publish

    def keep(data):
        sent.append(bytes(data))
        publish(data)
    node.pub_u.publish = keep
    call = {'attitude': node._on_attitude, 'imu': node._on_imu, 'reference': node._on_reference}
    for kind, data in inputs:
        node._now_ns = lambda: 0
        call[kind](data)
    return sent, dict(node.guard.counts), dict(node.guard.accepted), dict(node.contract.newest), \
        node.steps, node.republished


@pytest.mark.parametrize('algorithm', ['asc', 'pid'])
def test_lockstep_fast_path_accepts_and_rejects_as_the_guard(algorithm):
    import rclpy
    from fo_control_ros.nodes.controller import ControllerNode
    # in a namespace of its own: its commands reach no other test's nodes
    rclpy.init(args=['controller', '--ros-args', '-r', '__ns:=/fo_test_fast', '-p',
                     'mode:=lockstep', '-p', f'algorithm:={algorithm}'])
    try:
        fast, slow = ControllerNode(), ControllerNode()
        slow._fast = False
        assert fast._fast
        inputs = _inputs()
        a, b = _fly(fast, inputs), _fly(slow, inputs)
        assert a == b
        sent, counts, accepted, newest, steps, republished = a
        assert counts[('attitude', 'non_finite')] == 1 and counts[('imu', 'out_of_range')] == 1
        assert counts[('imu', 'non_finite')] == 1 and counts[('imu', 'bad_quaternion')] == 1
        assert counts[('reference', 'non_finite')] == 2          # inf and NaN
        assert counts[('reference', 'bad_names')] == 1
        assert counts[('attitude', 'no_frame_id')] == 1
        assert counts[('attitude', 'out_of_range')] == 1
        assert counts[('attitude', 'off_grid')] == 1 and counts[('attitude', 'future')] == 1
        assert republished == 2 and 0 < steps < 40     # the repeated attitude and imu
        for data in sent:
            u = cdr.read_vector3_stamped(data).vector
            assert all(math.isfinite(v) for v in u)
        fast.destroy_node()
        slow.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_plant_lockstep_fast_torque_path_accepts_and_rejects_as_the_guard():
    import numpy as np
    import rclpy
    from fo_control_ros.nodes.attitude_plant import AttitudePlantNode
    rclpy.init(args=['attitude_plant', '--ros-args', '-r', '__ns:=/fo_test_fast', '-p',
                     'mode:=lockstep'])
    try:
        fast, slow = AttitudePlantNode(), AttitudePlantNode()
        slow._fast_torque = None
        torques = [cdr.vector3_stamped(0, c.FRAME_BODY, 0.1, -0.2, 0.3),
                   cdr.vector3_stamped(0, c.FRAME_BODY, NAN, 0.0, 0.0),
                   cdr.vector3_stamped(0, c.FRAME_BODY, 0.0, 1e9, 0.0),
                   cdr.vector3_stamped(0, '', 0.0, 0.0, 0.0),
                   cdr.vector3_stamped(0, 'other', 0.2, 0.0, 0.0),
                   cdr.vector3_stamped(DT, c.FRAME_BODY, 0.0, 0.0, 0.0),
                   cdr.vector3_stamped(DT // 3, c.FRAME_BODY, 0.0, 0.0, 0.0)]
        seen = []
        for node in (fast, slow):
            got = []
            for data in torques:
                node.u_for_k = None
                node._on_torque(data)
                got.append(None if node.u_for_k is None else node.u_for_k.tolist())
            seen.append((got, dict(node.guard.counts), dict(node.guard.accepted),
                         node.cmd_count, node.stale_commands))
        assert seen[0] == seen[1]
        got, counts, _, cmds, stale = seen[0]
        assert got[0] == [0.1, -0.2, 0.3] and got[4] == [0.2, 0.0, 0.0]
        assert got[1] is None and got[2] is None and got[3] is None
        assert counts == {('torque_cmd', 'non_finite'): 1, ('torque_cmd', 'out_of_range'): 1,
                          ('torque_cmd', 'no_frame_id'): 1, ('torque_cmd', 'off_grid'): 1}
        assert cmds == 3 and stale == 1
        assert isinstance(fast.u_for_k, (type(None), np.ndarray))
        fast.destroy_node()
        slow.destroy_node()
    finally:
        rclpy.try_shutdown()
