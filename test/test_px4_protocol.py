"""The MAVLink details PX4 relies on, against the built-in vehicle and hand-made autopilot frames
over real UDP on 127.0.0.1: parameters by type, two ACKs for one command, the pre-arm bit in the
health word, chunked STATUSTEXT, PX4's own messages and NaN fields, the altitude hold's thrust."""
import math
import os
import socket
import struct
import time

os.environ['MAVLINK20'] = '1'

import pytest  # noqa: E402

from fo_control_ros.mavlink import link  # noqa: E402
from fo_control_ros.mavlink.bridge import BridgeConfig, BridgeCore, CommandFailed  # noqa: E402
from fo_control_ros.mavlink.netutil import free_udp_port  # noqa: E402
from fo_control_ros.mavlink.params import decode_value, encode_value  # noqa: E402
from fo_control_ros.mavlink.vehicle import SitlVehicle, VehicleConfig  # noqa: E402
from fo_control_ros.mavlink.vertical import G, VerticalHold  # noqa: E402
from fo_control_ros.simulation.scenario import load_scenario  # noqa: E402

D = link.dialect('px4')


def wait(cond, timeout=30.0, what='condition'):
    t_end = time.monotonic() + timeout      # a hang guard, never a timing bound
    while not cond():
        assert time.monotonic() < t_end, f'{what} not reached'
        time.sleep(0.01)


def pair(flavour='px4', vehicle_kw=None, bridge_kw=None):
    port = free_udp_port()
    plant = load_scenario('thesis_tracking').build_plant()
    v = SitlVehicle(plant, VehicleConfig(flavour=flavour, remotes=[('127.0.0.1', port)],
                                         **(vehicle_kw or {}))).start()
    b = BridgeCore(BridgeConfig(connection=f'udpin:127.0.0.1:{port}', flavour=flavour,
                                output_mode='body_rate', **(bridge_kw or {}))).start()
    assert b.wait_heartbeat(30)
    return b, v


# ------------------------------------------------------------------ parameters
def test_param_values_encoded_and_decoded_by_type_both_ways():
    # PX4 copies an integer's bytes into the float: INT32 1 reads as the denormal 1.4e-45
    raw = encode_value(1, 6, bytewise=True)
    assert raw == pytest.approx(1.4e-45, rel=0.01) and raw != 1.0
    assert decode_value(raw, 6, bytewise=True) == 1
    for ptype, vals in ((1, (0, 7, 255)), (2, (-128, -1, 127)), (3, (0, 65535)),
                        (4, (-32768, 12345)), (5, (0, 4_000_000_000)), (6, (-7, 2 ** 31 - 1))):
        for val in vals:
            for bytewise in (True, False):
                if not bytewise and abs(val) > 2 ** 24:
                    continue        # a cast float holds 24 bits exactly
                got = decode_value(encode_value(val, ptype, bytewise), ptype, bytewise)
                assert got == val and isinstance(got, int), (ptype, val, bytewise, got)
    # byte-wise UINT8 255: 0xFF in the low byte only
    assert struct.pack('<f', encode_value(255, 1, True)) == b'\xff\0\0\0'
    assert encode_value(0.25, 9, True) == 0.25 and decode_value(0.25, 9, False) == 0.25
    with pytest.raises(ValueError, match='does not fit parameter type 1'):
        encode_value(256, 1, True)
    with pytest.raises(ValueError, match='not an integer'):
        encode_value(1.5, 6, True)


@pytest.mark.parametrize('flavour', ['px4', 'ardupilot'])
def test_set_param_takes_the_type_from_the_vehicles_answer(flavour):
    b, v = pair(flavour)
    try:
        if flavour == 'px4':
            assert b.read_param('MAV_SYS_ID') == 1 and b.param_types['MAV_SYS_ID'] == 6
            assert b.set_param('MIS_TAKEOFF_ALT', 4.0) == pytest.approx(4.0)
            assert b.param_types['MIS_TAKEOFF_ALT'] == 9 and v.cfg.takeoff_alt == 4.0
        else:
            assert b.read_param('GUID_OPTIONS') == 0
            assert b.set_param('GUID_OPTIONS', 8) == 8 and b.param_types['GUID_OPTIONS'] == 6
            assert v.cfg.guid_options == 8
            with pytest.raises(CommandFailed, match='GUID_OPTIONS.*not an integer'):
                b.set_param('GUID_OPTIONS', 2.5)
        with pytest.raises(CommandFailed, match='NO_SUCH_PARAM: no PARAM_VALUE answer'):
            b.set_param('NO_SUCH_PARAM', 1.0, timeout=1.0)
        assert v.counters['param_rejected'] == 0
    finally:
        b.close()
        v.stop()


# ------------------------------------------------------------------ a hand-made autopilot
class FakeAutopilot:
    """A bare MAVLink endpoint on UDP that sends what a test tells it to."""

    def __init__(self, port, sysid=1):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(('127.0.0.1', 0))
        self.sock.settimeout(0.05)
        self.dest = ('127.0.0.1', port)
        self.mav = D.MAVLink(self, sysid, 1)

    def write(self, buf):
        self.sock.sendto(buf, self.dest)

    def heartbeat(self):
        self.mav.heartbeat_send(D.MAV_TYPE_QUADROTOR, D.MAV_AUTOPILOT_PX4,
                                D.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0, D.MAV_STATE_STANDBY)

    def recv(self, kind, timeout=10.0):
        parser = D.MAVLink(None, 250, 1)
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            try:
                data = self.sock.recv(65535)
            except socket.timeout:
                self.heartbeat()
                continue
            for m in parser.parse_buffer(data) or []:
                if m.get_type() == kind:
                    return m
        raise AssertionError(f'no {kind}')

    def close(self):
        self.sock.close()


def _bridge_and_fake(**kw):
    port = free_udp_port()
    b = BridgeCore(BridgeConfig(connection=f'udpin:127.0.0.1:{port}', **kw)).start()
    ap = FakeAutopilot(port)
    wait(lambda: (ap.heartbeat(), b.link_up)[1], what='link up')
    return b, ap


def test_the_last_of_two_acks_within_the_window_counts():
    # PX4 main answers DO_SET_MODE twice: ACCEPTED, then the real result
    b, ap = _bridge_and_fake(command_retries=0, command_timeout=5.0)
    import threading
    out = {}
    th = threading.Thread(target=lambda: out.setdefault(
        'r', b.command(D.MAV_CMD_DO_SET_MODE, (1, 6, 0))))
    th.start()
    try:
        cmd = ap.recv('COMMAND_LONG')
        assert cmd.command == D.MAV_CMD_DO_SET_MODE
        ap.mav.command_ack_send(cmd.command, D.MAV_RESULT_ACCEPTED, 0, 0, 1, 191)
        ap.mav.command_ack_send(cmd.command, D.MAV_RESULT_TEMPORARILY_REJECTED, 0, 0, 1, 191)
        th.join(30)
        assert out['r'] == D.MAV_RESULT_TEMPORARILY_REJECTED
        assert b.counters['acks_superseded'] == 1
    finally:
        th.join(30)
        b.close()
        ap.close()


def test_px4_messages_and_intended_nan_are_clean_traffic_bad_frames_still_counted():
    b, ap = _bridge_and_fake()
    try:
        base = b.counters['frames_ok']
        # messages outside pymavlink's common that PX4 streams (ids 8, 380, 410, 411, 436)
        ap.mav.send(D.mavlink_map[8](1000, 90, 95, 1200, 800, 0, 0, 0, 10, 9, 1))
        ap.mav.send(D.mavlink_map[380](-1, -1, -1, -1, -1))
        ap.mav.send(D.mavlink_map[410](0, 0, 1234567, 5000, 3, 0x66, list(range(40))))
        ap.mav.send(D.mavlink_map[411](17, 0))
        ap.mav.current_mode_send(0, link.px4_custom_mode(3), link.px4_custom_mode(3))
        # NaN that PX4 sends on purpose, in messages the bridge does not act on
        ap.mav.vfr_hud_send(math.nan, 0.0, 90, 50, 5.0, 0.0)
        ap.mav.position_target_local_ned_send(1, 1, 0, math.nan, math.nan, -5.0, 0, 0, 0, 0, 0,
                                              0, 0, 0)
        # the fake's heartbeats count as frames too: wait for the two NaN messages themselves
        wait(lambda: b.counters['frames_ok'] >= base + 7 and b.counters['nan_unused'] >= 2,
             what='seven frames, two of them with intended NaN')
        assert b.counters['bad_datagrams'] == 0 and b.counters['unknown_msg'] == 0
        assert b.counters['nan_unused'] == 2
        # genuinely bad: a corrupted CRC, NaN in the attitude the loop would fly on
        buf = bytearray(D.MAVLink_attitude_message(1, 0.1, 0.0, 0.0, 0, 0, 0).pack(ap.mav))
        buf[-1] ^= 0xFF
        ap.sock.sendto(bytes(buf), ap.dest)
        ap.mav.attitude_send(2, math.nan, 0.0, 0.0, 0.0, 0.0, 0.0)
        wait(lambda: b.counters['bad_datagrams'] == 2, what='two bad datagrams')
        assert b.counters['bad_crc'] == 1 and b.counters['nan_rejected'] == 1
        assert b.latest is None            # neither reached the control loop
    finally:
        b.close()
        ap.close()


def test_px4_extra_messages_have_mavlinks_checksums_and_decode_field_by_field():
    # CRC_EXTRA as MAVLink's generator gives them for common.xml (the C headers PX4 builds)
    assert {i: D.mavlink_map[i].crc_extra for i in (8, 380, 410, 411, 413)} == \
        {8: 117, 380: 232, 410: 160, 411: 106, 413: 77}
    mav = D.MAVLink(None, 1, 1)
    ev = D.mavlink_map[410](190, 1, 0xDEADBEEF, 123456, 7, 0x66, list(range(100, 140)))
    node = D.mavlink_map[8](10 ** 12, 90, 95, 1200, 800, 3, 4, 5, 10, 9, 1)
    for msg in (ev, node):
        back = mav.decode(bytearray(msg.pack(mav)))
        assert back.get_type() == msg.get_type()
        assert [getattr(back, f) for f in msg._fieldnames] == \
            [getattr(msg, f) for f in msg._fieldnames]
    assert len(ev.pack(mav)) == 12 + 53      # MAVLink 2 header + checksum, EVENT's 53 bytes


# ------------------------------------------------------------------ STATUSTEXT
def test_long_statustext_travels_in_chunks_and_is_joined_again():
    reason = ('MC_ROLLRATE_P: 1e+30 outside [0, 5]; MC_PITCHRATE_P: 1e+30 outside [0, 5]; '
              'MC_YAWRATE_P: 1e+30 outside [0, 5]')           # 3 chunks
    chunks = link.statustext_chunks(reason, 7)
    assert [c[0] for c in chunks] == [0, 1, 2] and len(chunks[0][1]) == 50
    assert b''.join(c for _, c in chunks).decode() == reason
    exact = 'x' * 100                          # fills two chunks: an empty third ends it
    assert [len(c) for _, c in link.statustext_chunks(exact, 8)] == [50, 50, 0]
    assert link.statustext_chunks('short', 9) == [(None, b'short')]
    b, v = pair()
    try:
        v._event(reason)
        v._event(exact)
        wait(lambda: sum(1 for _, _, t in b.statustexts if t in (reason, exact)) == 2,
             what='both texts joined')
        assert not any('[incomplete]' in t for _, _, t in b.statustexts)
    finally:
        b.close()
        v.stop()


# ------------------------------------------------------------------ pre-arm
def test_px4_prearm_bit_in_the_health_word_only_and_no_arming_while_it_is_clear():
    from fo_control_ros.mavlink.external import fly_external
    from fo_control_ros.control import load_params, make_controller
    from fo_control_ros.paths import share_path
    scenario = load_scenario('thesis_tracking').with_duration(2.0)
    port = free_udp_port()
    plant = scenario.build_plant()
    v = SitlVehicle(plant, VehicleConfig(remotes=[('127.0.0.1', port)],
                                         prearm_ok=False)).start()
    ctl = make_controller('asc', load_params('asc', share_path('config', 'body_rate.yaml')),
                          dt=1 / 250.0)
    logs = []
    try:
        with pytest.raises(CommandFailed, match=r'pre-arm checks \(SYS_STATUS\): not reached'):
            fly_external(f'udpin:127.0.0.1:{port}', 'px4', scenario, ctl, health_timeout=3.0,
                         log=logs.append)
        assert not any(e == 'armed' for _, e in v.events), v.events
        assert not v.armed
    finally:
        v.stop()
    # and the bridge reads the health word: armable once the bit is set there
    b, v = pair()
    try:
        wait(lambda: b.sensors is not None, what='SYS_STATUS')
        bit = D.MAV_SYS_STATUS_PREARM_CHECK
        assert b.sensors[1] & bit and not b.sensors[0] & bit and b.armable is True
        v.cfg.prearm_ok = False
        wait(lambda: b.armable is False, what='health bit cleared')
        assert b.command(D.MAV_CMD_COMPONENT_ARM_DISARM, (1,)) == D.MAV_RESULT_DENIED
        wait(lambda: any('Arming denied' in t for _, _, t in b.statustexts), what='reason')
    finally:
        b.close()
        v.stop()


def test_offboard_accepted_once_a_setpoint_stream_is_present():
    b, v = pair(bridge_kw={'rejected_retry_time': 0.0})
    try:
        assert b.command(D.MAV_CMD_DO_SET_MODE, (1, 6, 0)) == D.MAV_RESULT_TEMPORARILY_REJECTED
        b.start_streaming('neutral')
        wait(lambda: v.counters['setpoints_rate'] >= 1, what='a setpoint')
        assert b.command(D.MAV_CMD_DO_SET_MODE, (1, 6, 0)) == D.MAV_RESULT_ACCEPTED
        wait(lambda: b.offboard, what='OFFBOARD in the heartbeat')
    finally:
        b.close()
        v.stop()


# ------------------------------------------------------------------ altitude hold
def test_altitude_hold_thrust_law():
    h = VerticalHold(hover=0.489, kp=1.44, kd=2.4, ki=0.25)
    assert h.thrust(0.0, 0.0, 0.0, 0.5) == 0.5             # not engaged: the constant
    h.on_position(1000, -5.0, 0.0, 100.0)                    # 5 m up, still
    assert h.engage() and h.h_ref == 5.0
    # at the reference, level: the hover thrust; tilted 0.3 rad in roll and pitch: divided by
    # the cosines (the vertical share of the thrust held)
    assert h.thrust(0.0, 0.0, 100.0, 0.5) == pytest.approx(0.489)
    assert h.thrust(0.3, 0.3, 100.0, 0.5) == pytest.approx(0.489 / math.cos(0.3) ** 2)
    # 0.5 m low, sinking at 0.2 m/s: a = 1.44*0.5 + 2.4*0.2 = 1.2 m/s^2 up
    h.on_position(1020, -4.5, 0.2, 100.02)
    assert h.thrust(0.0, 0.0, 100.02, 0.5) == pytest.approx(
        0.489 * (1 + (1.2 + 0.25 * 0.5 * 0.02) / G))
    assert h.integral == pytest.approx(0.5 * 0.02)
    assert h.thrust(1.4, 0.0, 100.02, 0.5) == 0.92           # clipped at t_max
    assert h.thrust(0.0, 0.0, 101.0, 0.5) == 0.5             # position 0.98 s old: the constant
    assert (h.h_min, h.h_max) == (4.5, 5.0)
    c = VerticalHold(mode='climb_rate', v_max=2.5, kp_rate=1.0)
    c.on_position(0, -3.0, 0.0, 0.0)
    c.engage()
    c.on_position(20, -2.0, 0.0, 0.0)                         # 1 m low: climb at 1 m/s
    assert c.thrust(0.0, 0.0, 0.0, 0.5) == pytest.approx(0.5 + 1.0 / 5.0)
    with pytest.raises(ValueError, match='altitude_hold'):
        VerticalHold(mode='fast')
