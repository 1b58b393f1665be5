"""The SITL-style vehicle over real UDP on 127.0.0.1, seen by independent clients (pymavlink's
mavutil, MAVSDK) and by hostile ones (fuzzing, spoofing without the signing key)."""
import os
import socket
import time

os.environ['MAVLINK20'] = '1'

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from fo_control_ros.mavlink import fuzz, link  # noqa: E402
from fo_control_ros.mavlink.netutil import free_udp_port  # noqa: E402
from fo_control_ros.mavlink.vehicle import SitlVehicle, VehicleConfig  # noqa: E402
from fo_control_ros.models.plant import AttitudePlant  # noqa: E402

D = link.dialect('px4')


def make_vehicle(angles0=(0.0, 0.0, 0.0), **cfg):
    plant = AttitudePlant('iris', 1e-3)
    plant.reset(angles0)
    return SitlVehicle(plant, VehicleConfig(**cfg)).start()


def client(port, key=None, sysid=255):
    c = mavutil.mavlink_connection(f'udpout:127.0.0.1:{port}', source_system=sysid, source_component=190,
                                   dialect='common')
    # 250 Hz telemetry fills a default socket buffer in about a second if not read.
    c.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    if key is not None:
        link.setup_signing(c.mav, key)
    c.mav.heartbeat_send(D.MAV_TYPE_GCS, D.MAV_AUTOPILOT_INVALID, 0, 0, D.MAV_STATE_ACTIVE)
    return c


def _wait(cond, timeout=10.0):
    """Wait for a condition (an event, not a time: a loaded machine may be slow)."""
    t_end = time.monotonic() + timeout
    while not cond() and time.monotonic() < t_end:
        time.sleep(0.002)
    return cond()


def recv(c, kind, timeout=5.0, cond=lambda m: True):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        m = c.recv_match(type=kind, blocking=True, timeout=0.2)
        if m is not None and cond(m):
            return m
    raise AssertionError(f'no {kind} within {timeout} s')


def drain(c):
    while c.recv_match(blocking=False) is not None:
        pass


def ack(c, cmd, params, timeout=5.0):
    drain(c)
    c.mav.command_long_send(1, 1, cmd, 0, *(list(params) + [0.0] * (7 - len(params))))
    return recv(c, 'COMMAND_ACK', timeout, lambda m: m.command == cmd).result


def stream_rates(c, seconds, rates=(0.0, 0.0, 0.0), vehicle=None):
    """Stream body-rate setpoints for `seconds` of vehicle time (wall-clock bounded)."""
    t_end = time.monotonic() + seconds * 10 + 5
    t0 = vehicle.t if vehicle else None
    while time.monotonic() < t_end:
        c.mav.set_attitude_target_send(0, 1, 1, 0x80, [1, 0, 0, 0], *rates, 0.5)
        time.sleep(0.01)
        drain(c)
        if vehicle is not None and vehicle.t - t0 >= seconds:
            return
    if vehicle is not None:
        raise AssertionError('vehicle clock did not advance')


def test_mavutil_client_sees_heartbeat_attitude_and_arms():
    v = make_vehicle(angles0=(0.1, -0.05, 0.3))
    c = client(v.port)
    try:
        hb = recv(c, 'HEARTBEAT', cond=lambda m: m.get_srcSystem() == 1)
        assert hb.autopilot == D.MAV_AUTOPILOT_PX4 and hb.type == D.MAV_TYPE_QUADROTOR
        assert hb.base_mode & D.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert not hb.base_mode & D.MAV_MODE_FLAG_SAFETY_ARMED
        assert hb.get_srcComponent() == 1 and hb.system_status == D.MAV_STATE_STANDBY
        att = recv(c, 'ATTITUDE')
        assert att.roll == pytest.approx(0.1, abs=1e-6) and att.pitch == pytest.approx(-0.05, abs=1e-6)
        assert att.yaw == pytest.approx(0.3, abs=1e-6)
        q = recv(c, 'ATTITUDE_QUATERNION')
        assert np.linalg.norm([q.q1, q.q2, q.q3, q.q4]) == pytest.approx(1.0, abs=1e-6)
        imu = recv(c, 'HIGHRES_IMU')
        assert imu.zacc == pytest.approx(-9.81, abs=0.05)
        recv(c, 'SYS_STATUS')

        assert ack(c, D.MAV_CMD_COMPONENT_ARM_DISARM, [1]) == D.MAV_RESULT_ACCEPTED
        hb = recv(c, 'HEARTBEAT', cond=lambda m: m.base_mode & D.MAV_MODE_FLAG_SAFETY_ARMED)
        assert hb.system_status == D.MAV_STATE_ACTIVE
        assert ack(c, D.MAV_CMD_COMPONENT_ARM_DISARM, [0]) == D.MAV_RESULT_ACCEPTED
        recv(c, 'HEARTBEAT', cond=lambda m: not m.base_mode & D.MAV_MODE_FLAG_SAFETY_ARMED)

        # OFFBOARD without streamed setpoints is refused, like PX4.
        assert ack(c, D.MAV_CMD_DO_SET_MODE, [1, 6, 0]) == D.MAV_RESULT_TEMPORARILY_REJECTED
        # Anything not implemented gets an explicit UNSUPPORTED.
        assert ack(c, D.MAV_CMD_NAV_TAKEOFF, []) == D.MAV_RESULT_TEMPORARILY_REJECTED   # disarmed
        assert ack(c, D.MAV_CMD_DO_SET_SERVO, [1, 1500]) == D.MAV_RESULT_UNSUPPORTED
        # AUTOPILOT_VERSION on request.
        assert ack(c, D.MAV_CMD_REQUEST_MESSAGE, [D.MAVLINK_MSG_ID_AUTOPILOT_VERSION]) == D.MAV_RESULT_ACCEPTED
        ver = recv(c, 'AUTOPILOT_VERSION')
        assert ver.capabilities & D.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        assert ver.capabilities & D.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    finally:
        c.close()
        v.stop()


def _attitude_spacing_ms(c, n=6, timeout=3.0):
    stamps = []
    t_end = time.monotonic() + timeout
    while len(stamps) < n and time.monotonic() < t_end:
        m = c.recv_match(type='ATTITUDE', blocking=True, timeout=0.2)
        if m is not None:
            stamps.append(m.time_boot_ms)
    assert len(stamps) == n, 'ATTITUDE stream missing'
    return np.diff(stamps)


def test_set_message_interval_honours_rate_disable_and_default():
    v = make_vehicle()
    c = client(v.port)
    try:
        recv(c, 'HEARTBEAT')
        assert set(_attitude_spacing_ms(c)) == {4}                  # default 250 Hz (vehicle time)
        att = D.MAVLINK_MSG_ID_ATTITUDE
        assert ack(c, D.MAV_CMD_SET_MESSAGE_INTERVAL, [att, 10000]) == D.MAV_RESULT_ACCEPTED
        time.sleep(0.05)
        c.recv_match(type='ATTITUDE', blocking=False)
        assert set(_attitude_spacing_ms(c)[1:]) == {10}             # 100 Hz
        assert ack(c, D.MAV_CMD_SET_MESSAGE_INTERVAL, [att, -1]) == D.MAV_RESULT_ACCEPTED
        time.sleep(0.1)
        while c.recv_match(blocking=False) is not None:
            pass
        t_end = time.monotonic() + 0.4
        while time.monotonic() < t_end:
            m = c.recv_match(type='ATTITUDE', blocking=True, timeout=0.1)
            assert m is None, 'ATTITUDE still streaming after interval -1'
        assert ack(c, D.MAV_CMD_SET_MESSAGE_INTERVAL, [att, 0]) == D.MAV_RESULT_ACCEPTED
        assert set(_attitude_spacing_ms(c)[1:]) == {4}              # back to the default
        # A stream the vehicle does not have is denied, not silently accepted.
        assert ack(c, D.MAV_CMD_SET_MESSAGE_INTERVAL, [D.MAVLINK_MSG_ID_GPS_RAW_INT, 1e5]) == D.MAV_RESULT_DENIED
    finally:
        c.close()
        v.stop()


def test_offboard_after_prestream_then_setpoint_loss_leaves_offboard_and_levels():
    v = make_vehicle()
    c = client(v.port)
    try:
        recv(c, 'HEARTBEAT')
        stream_rates(c, 1.1, vehicle=v)
        assert ack(c, D.MAV_CMD_DO_SET_MODE, [1, 6, 0]) == D.MAV_RESULT_ACCEPTED
        assert ack(c, D.MAV_CMD_COMPONENT_ARM_DISARM, [1]) == D.MAV_RESULT_ACCEPTED
        recv(c, 'HEARTBEAT', cond=lambda m: link.px4_main_mode(m.custom_mode) == 6)
        # Commanded roll rate 0.5 rad/s through the vehicle's rate loop.
        stream_rates(c, 0.5, rates=(0.5, 0.0, 0.0), vehicle=v)
        assert v.state()['body_rates'][0] == pytest.approx(0.5, abs=0.05)
        rolled = v.state()['angles'][0]
        assert rolled > 0.1
        hb = recv(c, 'HEARTBEAT', timeout=5.0, cond=lambda m: link.px4_main_mode(m.custom_mode) != 6)
        assert link.mode_name('px4', hb.custom_mode) == 'AUTO.LOITER'
        assert hb.base_mode & D.MAV_MODE_FLAG_SAFETY_ARMED      # still flying: a failsafe, not a kill
        t_left = [t for t, text in v.events if 'setpoints lost' in text][0]
        # Left OFFBOARD 0.5 s (vehicle time) after the last setpoint, to the millisecond step.
        assert t_left - v.setpoint_t == pytest.approx(0.501, abs=0.0015)
        assert v.counters['offboard_lost'] == 1
        assert any('setpoints lost' in text for _, text in v.events)
        t_end = time.monotonic() + 10
        while v.t < t_left + 2.0 and time.monotonic() < t_end:
            time.sleep(0.05)
        st = v.state()
        assert abs(st['angles'][0]) < 0.05 * rolled and abs(st['angles'][1]) < 0.01   # levelled
    finally:
        c.close()
        v.stop()


def test_ardupilot_flavour_guided_nogps_and_silent_drop_outside_guided():
    v = make_vehicle(flavour='ardupilot')
    c = mavutil.mavlink_connection(f'udpout:127.0.0.1:{v.port}', source_system=255, dialect='ardupilotmega')
    A = link.dialect('ardupilot')
    try:
        c.mav.heartbeat_send(6, 8, 0, 0, 0)
        hb = recv(c, 'HEARTBEAT', cond=lambda m: m.get_srcSystem() == 1)
        assert hb.autopilot == A.MAV_AUTOPILOT_ARDUPILOTMEGA and hb.custom_mode == link.APM_STABILIZE
        for _ in range(20):
            c.mav.set_attitude_target_send(0, 1, 1, 0x80, [1, 0, 0, 0], 0.3, 0, 0, 0.5)
        assert _wait(lambda: v.counters['setpoints_outside_offboard'] >= 20), v.counters
        assert v.counters['setpoints_outside_offboard'] == 20 and v.counters['setpoints_rate'] == 0
        assert ack(c, A.MAV_CMD_DO_SET_MODE, [1, link.APM_GUIDED_NOGPS]) == A.MAV_RESULT_ACCEPTED
        recv(c, 'HEARTBEAT', cond=lambda m: m.custom_mode == link.APM_GUIDED_NOGPS)
        c.mav.set_attitude_target_send(0, 1, 1, 0x80, [1, 0, 0, 0], 0.3, 0, 0, 0.5)
        assert _wait(lambda: v.counters['setpoints_rate'] >= 1)
        assert v.counters['setpoints_rate'] == 1
    finally:
        c.close()
        v.stop()


def test_mavsdk_connects_and_reads_attitude():
    mavsdk = pytest.importorskip('mavsdk', reason='mavsdk (>= 4, embedded C++ core) not installed')
    from mavsdk.plugins.telemetry import Telemetry
    port = free_udp_port()
    v = make_vehicle(angles0=(0.1, -0.05, 0.3), remotes=[('127.0.0.1', port)])
    m = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION))
    try:
        assert int(m.add_any_connection(f'udpin://127.0.0.1:{port}')) == 0      # SUCCESS
        system = m.first_autopilot(15.0)
        assert system is not None and system.is_connected()
        assert system.get_system_id() == 1
        tel = Telemetry(system)
        got = []
        tel.subscribe_attitude_euler(lambda e, _u: got.append((e.roll_deg, e.pitch_deg, e.yaw_deg)))
        t_end = time.monotonic() + 10
        while len(got) < 5 and time.monotonic() < t_end:
            time.sleep(0.05)
        assert len(got) >= 5
        assert np.allclose(got[-1], np.degrees([0.1, -0.05, 0.3]), atol=1e-3)
    finally:
        m.destroy()
        v.stop()


def _blast(port, frames, counter, base, batch=500, timeout=60.0):
    """Send datagrams in batches, each after the receiver has taken in the previous one (UDP has
    no flow control; this keeps the socket buffer from dropping what the test must count)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t_end = time.monotonic() + timeout
    try:
        for i in range(0, len(frames), batch):
            for f in frames[i:i + batch]:
                s.sendto(f, ('127.0.0.1', port))
            while counter() < base + min(i + batch, len(frames)):
                assert time.monotonic() < t_end, f'receiver took {counter() - base} of {i + batch} datagrams'
                time.sleep(0.001)
    finally:
        s.close()


def _nan_obeyed(frames):
    """(frames whose only non-finite fields are ones the spec lets be NaN, commands among them)."""
    from fo_control_ros.mavlink.vehicle import NAN_ALLOWED, _finite_except
    mav = D.MAVLink(None)
    obeyed = cmds = 0
    for f in frames:
        m = mav.parse_char(f)
        allowed = NAN_ALLOWED.get(m.get_type())
        if allowed and _finite_except(m, allowed):
            obeyed += 1
            cmds += m.get_type() in ('COMMAND_LONG', 'COMMAND_INT')
    return obeyed, cmds


def test_fuzz_1e5_frames_at_vehicle_no_crash_all_counted_no_nan_in_plant():
    n = 100_000
    frames, kinds = fuzz.at_vehicle(n, seed=5)
    v = make_vehicle()
    try:
        time.sleep(0.1)
        base = v.counters.snapshot()
        _blast(v.port, frames, lambda: v.counters['datagrams'], base['datagrams'])
        c = {k: v.counters[k] - base.get(k, 0) for k in v.counters.snapshot()}
        per_kind = {k: kinds.count(k) for k in fuzz.KINDS}
        assert c['datagrams'] == n
        # NaN frames: obeyed where the spec gives NaN a meaning (unused command params, mission
        # item params, a PARAM_SET that is then refused), rejected and counted everywhere else.
        obeyed, obeyed_cmds = _nan_obeyed([f for f, k in zip(frames, kinds) if k == 'nan'])
        assert 0 < obeyed < per_kind['nan']
        assert c['nan_unused'] == obeyed and c['nan_rejected'] == per_kind['nan'] - obeyed
        # Every other datagram is rejected somewhere: by the intake, or (valid frames addressed
        # to another system) by the target check.
        assert c['bad_datagrams'] + c['wrong_target'] + obeyed == n
        assert c['wrong_target'] == per_kind['wrong_sysid']
        assert c['truncated'] >= per_kind['truncated'] and c['bad_crc'] >= per_kind['bad_crc']
        assert c['frames_ok'] == c['wrong_target'] + obeyed
        assert c['setpoints_torque'] + c['setpoints_rate'] + c['setpoints_attitude'] == 0
        assert c['commands'] == obeyed_cmds     # each answered (ACK), none dropped
        assert c['nonfinite_torque_blocked'] == 0
        st = v.state()
        assert np.all(np.isfinite(st['angles'])) and np.all(np.isfinite(st['body_rates']))
        assert v._thread.is_alive()
        # Still a working autopilot afterwards.
        cl = client(v.port)
        try:
            assert ack(cl, D.MAV_CMD_COMPONENT_ARM_DISARM, [1]) == D.MAV_RESULT_ACCEPTED
        finally:
            cl.close()
    finally:
        v.stop()


def test_signing_unsigned_setpoint_ignored_signed_obeyed():
    key = os.urandom(32)
    v = make_vehicle(signing_key=key)
    signed = client(v.port, key=key)
    unsigned = client(v.port)
    wrong = client(v.port, key=os.urandom(32))
    try:
        hb = recv(signed, 'HEARTBEAT', cond=lambda m: m.get_srcSystem() == 1)
        assert hb._signed                                     # the vehicle signs what it sends
        # Unsigned and wrongly signed setpoints and commands do nothing.
        for c in (unsigned, wrong):
            for _ in range(50):
                c.mav.set_attitude_target_send(0, 1, 1, 0x80, [1, 0, 0, 0], 0.5, 0, 0, 0.5)
            c.mav.command_long_send(1, 1, D.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        # counted however slowly a busy machine reads them (51 from `unsigned` + its heartbeat)
        end = time.monotonic() + 30
        while time.monotonic() < end and (v.counters['unsigned_rejected'] < 52
                                          or v.counters['bad_signature'] < 52):
            time.sleep(0.05)
        assert v.counters['setpoints_rate'] == 0 and not v.armed
        assert v.counters['unsigned_rejected'] >= 52
        assert v.counters['bad_signature'] >= 52
        # Correctly signed: accepted, OFFBOARD, armed, and the commanded rate is flown.
        stream_rates(signed, 1.1, vehicle=v)
        assert ack(signed, D.MAV_CMD_DO_SET_MODE, [1, 6, 0]) == D.MAV_RESULT_ACCEPTED
        assert ack(signed, D.MAV_CMD_COMPONENT_ARM_DISARM, [1]) == D.MAV_RESULT_ACCEPTED
        stream_rates(signed, 0.4, rates=(0.5, 0.0, 0.0), vehicle=v)
        assert v.state()['body_rates'][0] == pytest.approx(0.5, abs=0.05)
        # Spoofed unsigned opposite command while signed ones continue: ignored.
        before = v.counters['unsigned_rejected']
        for _ in range(60):
            unsigned.mav.set_attitude_target_send(0, 1, 1, 0x80, [1, 0, 0, 0], -0.5, 0, 0, 0.5)
            signed.mav.set_attitude_target_send(0, 1, 1, 0x80, [1, 0, 0, 0], 0.5, 0, 0, 0.5)
            time.sleep(0.01)
        end = time.monotonic() + 30   # a count of frames sent, not of a time window
        while time.monotonic() < end and v.counters['unsigned_rejected'] - before < 60:
            time.sleep(0.05)
        assert v.counters['unsigned_rejected'] - before >= 60
        assert v.state()['body_rates'][0] == pytest.approx(0.5, abs=0.05)
    finally:
        for c in (signed, unsigned, wrong):
            c.close()
        v.stop()


def test_fo_control_sitl_command_serves_a_mavlink_client():
    import subprocess
    import sys
    port = free_udp_port()
    c = mavutil.mavlink_connection(f'udpin:127.0.0.1:{port}', source_system=255, dialect='common')
    proc = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.cli', 'sitl', '--port', '0', '--remote',
                             f'127.0.0.1:{port}', '--attitude-rate', '100', '--duration', '20', '--status', '0'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        hb = recv(c, 'HEARTBEAT', timeout=30, cond=lambda m: m.get_srcSystem() == 1)
        assert hb.autopilot == D.MAV_AUTOPILOT_PX4
        assert set(_attitude_spacing_ms(c)[1:]) == {10}           # --attitude-rate 100
        assert ack(c, D.MAV_CMD_COMPONENT_ARM_DISARM, [1]) == D.MAV_RESULT_ACCEPTED
    finally:
        proc.terminate()
        out = proc.communicate(timeout=10)[0]
        c.close()
    assert 'SITL vehicle (px4' in out and proc.returncode == 0, out
