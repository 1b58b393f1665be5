"""Ground-station protocols of the SITL vehicle over real UDP on 127.0.0.1, with raw pymavlink
(every protocol frame by frame) and with MAVSDK (a full client: health, version, parameters, arm,
Offboard attitude rates, disarm)."""
import math
import os
import struct
import time

os.environ['MAVLINK20'] = '1'

import pytest  # noqa: E402

from fo_control_ros.mavlink import link  # noqa: E402
from fo_control_ros.mavlink.netutil import free_udp_port  # noqa: E402
from test_sitl import ack, client, drain, make_vehicle, recv  # noqa: E402

D = link.dialect('px4')
NAN = math.nan


def command_nan(c, cmd, params, timeout=5.0):
    """COMMAND_LONG with every param not given set to NaN, as MAVSDK sends it."""
    drain(c)
    p = list(params) + [NAN] * (7 - len(params))
    c.mav.command_long_send(1, 1, cmd, 0, *p)
    return recv(c, 'COMMAND_ACK', timeout, lambda m: m.command == cmd).result


def _pid(m):
    return m.param_id if isinstance(m.param_id, str) else m.param_id.decode()


def test_commands_with_nan_unused_params_are_obeyed_not_dropped():
    v = make_vehicle()
    c = client(v.port)
    try:
        recv(c, 'HEARTBEAT')
        assert command_nan(c, D.MAV_CMD_COMPONENT_ARM_DISARM, [1.0]) == D.MAV_RESULT_ACCEPTED
        assert v.state()['armed']
        assert command_nan(c, D.MAV_CMD_SET_MESSAGE_INTERVAL,
                           [D.MAVLINK_MSG_ID_SYS_STATUS, 1e5]) == D.MAV_RESULT_ACCEPTED
        assert v.intervals_us['SYS_STATUS'] == 100_000
        # DO_SET_MODE POSCTL with NaN sub mode (unused): accepted, sub mode 0.
        assert command_nan(c, D.MAV_CMD_DO_SET_MODE, [1.0, 3.0]) == D.MAV_RESULT_ACCEPTED
        assert v.state()['mode'] == 'POSCTL'
        # A required param NaN: DENIED (invalid), not UNSUPPORTED, not silence.
        assert command_nan(c, D.MAV_CMD_COMPONENT_ARM_DISARM, []) == D.MAV_RESULT_DENIED
        assert command_nan(c, D.MAV_CMD_REQUEST_MESSAGE, []) == D.MAV_RESULT_DENIED
        # An unknown command: UNSUPPORTED.
        assert command_nan(c, D.MAV_CMD_DO_SET_SERVO, [1.0]) == D.MAV_RESULT_UNSUPPORTED
        # COMMAND_INT with NaN params: disarm.
        drain(c)
        c.mav.command_int_send(1, 1, 0, D.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0.0, NAN, NAN, NAN, 0, 0, NAN)
        assert recv(c, 'COMMAND_ACK', cond=lambda m: m.command == D.MAV_CMD_COMPONENT_ARM_DISARM).result == \
            D.MAV_RESULT_ACCEPTED
        assert not v.state()['armed']
        assert v.counters['bad_datagrams'] == 0 and v.counters['nan_unused'] >= 7
        assert v.counters['command_invalid'] == 2
        # NaN where the spec gives it no meaning (a setpoint) is still rejected and counted.
        c.mav.set_attitude_target_send(0, 1, 1, 0x80, [1, 0, 0, 0], NAN, 0, 0, 0.5)
        t_end = time.monotonic() + 5
        while v.counters['nan_rejected'] < 1 and time.monotonic() < t_end:
            time.sleep(0.01)
        assert v.counters['nan_rejected'] == 1 and v.counters['setpoints_rate'] == 0
    finally:
        c.close()
        v.stop()


def test_parameter_protocol_list_read_set_typed_px4_names():
    v = make_vehicle()
    c = client(v.port)
    try:
        recv(c, 'HEARTBEAT')
        drain(c)
        c.mav.param_request_list_send(1, 1)
        got = {}
        t_end = time.monotonic() + 10
        while time.monotonic() < t_end:
            m = c.recv_match(type='PARAM_VALUE', blocking=True, timeout=0.5)
            if m is None:
                break
            got[m.param_index] = m
            if len(got) == m.param_count:
                break
        n = next(iter(got.values())).param_count
        assert len(got) == n == len(v.params.params) and n >= 20
        names = {_pid(m): m for m in got.values()}
        for name in ('MC_ROLLRATE_P', 'MC_PITCHRATE_I', 'MC_YAWRATE_D', 'MC_RR_INT_LIM', 'MC_ROLL_P',
                     'MC_ROLLRATE_MAX', 'COM_OF_LOSS_T', 'MAV_SYS_ID'):
            assert name in names, name
        # Rate P in PX4's normalised units: physical gain 20 1/s * J / torque limit.
        J, tl = v.vehicle.inertia[0, 0], v.vehicle.torque_limit[0]
        assert names['MC_ROLLRATE_P'].param_value == pytest.approx(20.0 * J / tl, rel=1e-6)
        assert names['MC_ROLLRATE_P'].param_type == D.MAV_PARAM_TYPE_REAL32
        assert names['MC_ROLLRATE_MAX'].param_value == pytest.approx(math.degrees(3.8), rel=1e-6)
        # INT32 encoded bytewise (PX4).
        sysid = names['MAV_SYS_ID']
        assert sysid.param_type == D.MAV_PARAM_TYPE_INT32
        assert struct.unpack('<i', struct.pack('<f', sysid.param_value))[0] == 1

        # Read by name and by index.
        drain(c)
        c.mav.param_request_read_send(1, 1, b'MC_ROLL_P', -1)
        m = recv(c, 'PARAM_VALUE', cond=lambda m: _pid(m) == 'MC_ROLL_P')
        assert m.param_value == pytest.approx(6.5)
        idx = m.param_index
        c.mav.param_request_read_send(1, 1, b'', idx)
        assert _pid(recv(c, 'PARAM_VALUE', cond=lambda m: m.param_index == idx)) == 'MC_ROLL_P'

        # Set: answered with PARAM_VALUE, applied to the rate controller.
        c.mav.param_set_send(1, 1, b'MC_ROLLRATE_P', 0.3, D.MAV_PARAM_TYPE_REAL32)
        m = recv(c, 'PARAM_VALUE', cond=lambda m: _pid(m) == 'MC_ROLLRATE_P')
        assert m.param_value == pytest.approx(0.3)
        assert v.rate_ctl.g.p[0] == pytest.approx(0.3 * tl / J, rel=1e-6)
        # Refusals leave the value and answer with it: wrong type, out of range, NaN.
        for val, ptype in ((0.5, D.MAV_PARAM_TYPE_INT32), (99.0, D.MAV_PARAM_TYPE_REAL32),
                           (NAN, D.MAV_PARAM_TYPE_REAL32)):
            drain(c)
            c.mav.param_set_send(1, 1, b'MC_ROLLRATE_P', val, ptype)
            m = recv(c, 'PARAM_VALUE', cond=lambda m: _pid(m) == 'MC_ROLLRATE_P')
            assert m.param_value == pytest.approx(0.3)
        assert v.counters['param_rejected'] == 3 and v.counters['param_set'] == 1
        texts = [t for _, t in v.events if 'PARAM_SET refused' in t]
        assert any('outside' in t for t in texts) and any('type' in t for t in texts)
        # Unknown name: counted, no PARAM_VALUE.
        c.mav.param_set_send(1, 1, b'MC_NO_SUCH', 1.0, D.MAV_PARAM_TYPE_REAL32)
        t_end = time.monotonic() + 5
        while v.counters['param_unknown'] < 1 and time.monotonic() < t_end:
            time.sleep(0.01)
        assert v.counters['param_unknown'] == 1
    finally:
        c.close()
        v.stop()


def test_ardupilot_flavour_parameter_names_and_cast_encoding():
    v = make_vehicle(flavour='ardupilot')
    c = client(v.port)
    try:
        recv(c, 'HEARTBEAT')
        drain(c)
        c.mav.param_request_read_send(1, 1, b'ATC_RAT_RLL_P', -1)
        m = recv(c, 'PARAM_VALUE', cond=lambda m: _pid(m) == 'ATC_RAT_RLL_P')
        assert m.param_value > 0 and m.param_type == D.MAV_PARAM_TYPE_REAL32
        c.mav.param_request_read_send(1, 1, b'SYSID_THISMAV', -1)
        m = recv(c, 'PARAM_VALUE', cond=lambda m: _pid(m) == 'SYSID_THISMAV')
        assert m.param_value == 1.0                       # C cast
        c.mav.param_set_send(1, 1, b'ATC_ANG_PIT_P', 4.5, D.MAV_PARAM_TYPE_REAL32)
        recv(c, 'PARAM_VALUE', cond=lambda m: _pid(m) == 'ATC_ANG_PIT_P' and abs(m.param_value - 4.5) < 1e-6)
        assert v.rate_ctl.g.att_p[1] == pytest.approx(4.5)
        names = [p.name for p in v.params.params]
        assert {'ATC_RAT_PIT_I', 'ATC_RAT_YAW_IMAX', 'ATC_RATE_R_MAX', 'GUID_TIMEOUT'} <= set(names)
    finally:
        c.close()
        v.stop()


def test_mission_protocol_empty_upload_download_clear():
    v = make_vehicle()
    c = client(v.port)
    try:
        recv(c, 'HEARTBEAT')
        drain(c)
        c.mav.mission_request_list_send(1, 1, 0)
        assert recv(c, 'MISSION_COUNT').count == 0
        # Upload two items: the vehicle requests each, then ACKs.
        c.mav.mission_count_send(1, 1, 2, 0)
        for seq in range(2):
            req = recv(c, 'MISSION_REQUEST_INT')
            assert req.seq == seq
            c.mav.mission_item_int_send(1, 1, seq, D.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, D.MAV_CMD_NAV_WAYPOINT,
                                        0, 1, 0.0, 2.0, 0.0, NAN, 473977420 + seq, 85455940, 10.0 + seq, 0)
        assert recv(c, 'MISSION_ACK').type == D.MAV_MISSION_ACCEPTED
        # Download.
        c.mav.mission_request_list_send(1, 1, 0)
        assert recv(c, 'MISSION_COUNT').count == 2
        c.mav.mission_request_int_send(1, 1, 1, 0)
        it = recv(c, 'MISSION_ITEM_INT')
        assert it.seq == 1 and it.x == 473977421 and it.z == pytest.approx(11.0) and math.isnan(it.param4)
        c.mav.mission_ack_send(1, 1, D.MAV_MISSION_ACCEPTED, 0)
        # Clear.
        c.mav.mission_clear_all_send(1, 1, 0)
        assert recv(c, 'MISSION_ACK').type == D.MAV_MISSION_ACCEPTED
        c.mav.mission_request_list_send(1, 1, 0)
        assert recv(c, 'MISSION_COUNT').count == 0
        # An item without an upload in progress: DENIED.
        c.mav.mission_item_int_send(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0)
        assert recv(c, 'MISSION_ACK').type == D.MAV_MISSION_DENIED
        assert v.counters['bad_datagrams'] == 0
    finally:
        c.close()
        v.stop()


def test_home_version_timesync_sys_status_extended_state():
    v = make_vehicle()
    c = client(v.port)
    try:
        recv(c, 'HEARTBEAT')
        assert command_nan(c, D.MAV_CMD_REQUEST_MESSAGE, [D.MAVLINK_MSG_ID_HOME_POSITION]) == D.MAV_RESULT_ACCEPTED
        home = recv(c, 'HOME_POSITION')
        assert home.latitude == 473977420 and home.longitude == 85455940
        assert command_nan(c, D.MAV_CMD_REQUEST_MESSAGE, [D.MAVLINK_MSG_ID_AUTOPILOT_VERSION]) == D.MAV_RESULT_ACCEPTED
        ver = recv(c, 'AUTOPILOT_VERSION')
        assert ver.capabilities & D.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        assert ver.capabilities & D.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        assert not ver.capabilities & D.MAV_PROTOCOL_CAPABILITY_FTP
        assert (ver.flight_sw_version >> 24) == 1
        assert command_nan(c, D.MAV_CMD_REQUEST_MESSAGE, [D.MAVLINK_MSG_ID_GPS_RAW_INT]) == D.MAV_RESULT_UNSUPPORTED
        drain(c)
        c.mav.timesync_send(0, 123456789)
        ts = recv(c, 'TIMESYNC', cond=lambda m: m.ts1 == 123456789)
        assert ts.tc1 > 0
        st = recv(c, 'SYS_STATUS')
        pre = D.MAV_SYS_STATUS_PREARM_CHECK
        # PX4: the pre-arm bit in the health word only, never present / enabled
        assert st.onboard_control_sensors_health & pre
        assert not st.onboard_control_sensors_present & pre
        assert not st.onboard_control_sensors_enabled & pre
        assert recv(c, 'EXTENDED_SYS_STATE').landed_state == D.MAV_LANDED_STATE_ON_GROUND
        assert ack(c, D.MAV_CMD_COMPONENT_ARM_DISARM, [1]) == D.MAV_RESULT_ACCEPTED
        recv(c, 'EXTENDED_SYS_STATE', cond=lambda m: m.landed_state == D.MAV_LANDED_STATE_IN_AIR)
    finally:
        c.close()
        v.stop()


def test_set_mode_message_and_land_then_disarm_on_ground_both_flavours():
    for flavour in ('px4', 'ardupilot'):
        v = make_vehicle(flavour=flavour, land_time=0.5)
        c = client(v.port)
        try:
            recv(c, 'HEARTBEAT')
            assert ack(c, D.MAV_CMD_COMPONENT_ARM_DISARM, [1]) == D.MAV_RESULT_ACCEPTED
            flag = D.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            drain(c)
            if flavour == 'px4':
                c.mav.set_mode_send(1, flag, link.px4_custom_mode(link.PX4_MAIN_AUTO, link.PX4_SUB_AUTO_LOITER))
                recv(c, 'HEARTBEAT', cond=lambda m: m.custom_mode == link.px4_custom_mode(4, 3))
                assert v.state()['mode'] == 'AUTO.LOITER'
                land = link.px4_custom_mode(link.PX4_MAIN_AUTO, link.PX4_SUB_AUTO_LAND)
            else:
                c.mav.set_mode_send(1, flag, link.APM_LOITER)
                assert recv(c, 'COMMAND_ACK', cond=lambda m: m.command == D.MAVLINK_MSG_ID_SET_MODE).result == \
                    D.MAV_RESULT_ACCEPTED
                assert v.state()['mode'] == 'LOITER'
                land = link.APM_LAND
            c.mav.set_mode_send(1, flag, land)
            recv(c, 'HEARTBEAT', cond=lambda m: m.custom_mode == land)
            assert v.state()['mode'] in ('AUTO.LAND', 'LAND')
            recv(c, 'EXTENDED_SYS_STATE', cond=lambda m: m.landed_state == D.MAV_LANDED_STATE_LANDING)
            hb = recv(c, 'HEARTBEAT', timeout=10, cond=lambda m: not m.base_mode & D.MAV_MODE_FLAG_SAFETY_ARMED)
            assert hb is not None and v.state()['landed_state'] == D.MAV_LANDED_STATE_ON_GROUND
            assert any('landed: disarmed' in t for _, t in v.events)
        finally:
            c.close()
            v.stop()


def test_ftp_request_gets_nak_so_clients_stop():
    v = make_vehicle()
    c = client(v.port)
    try:
        recv(c, 'HEARTBEAT')
        drain(c)
        payload = bytearray(251)
        payload[0:2] = (7).to_bytes(2, 'little')
        payload[3] = 4      # OpenFileRO
        path = b'@PARAM/param.pck'
        payload[4] = len(path)
        payload[12:12 + len(path)] = path
        c.mav.file_transfer_protocol_send(0, 1, 1, list(payload))
        r = bytes(recv(c, 'FILE_TRANSFER_PROTOCOL').payload)
        assert r[3] == 129 and r[5] == 4 and int.from_bytes(r[0:2], 'little') == 8 and r[12] == 10
        payload[3] = 99     # unknown opcode
        c.mav.file_transfer_protocol_send(0, 1, 1, list(payload))
        r = bytes(recv(c, 'FILE_TRANSFER_PROTOCOL').payload)
        assert r[3] == 129 and r[12] == 7
        assert v.counters['ftp_nak'] == 2
    finally:
        c.close()
        v.stop()


def test_mavsdk_full_flight_health_version_params_arm_offboard_rates_disarm():
    mavsdk = pytest.importorskip('mavsdk', reason='mavsdk (>= 4, embedded C++ core) not installed')
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.info import Info
    from mavsdk.plugins.offboard import AttitudeRate, Offboard
    from mavsdk.plugins.param import Param
    from mavsdk.plugins.telemetry import Telemetry
    port = free_udp_port()
    v = make_vehicle(remotes=[('127.0.0.1', port)])
    m = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION))
    try:
        assert int(m.add_any_connection(f'udpin://127.0.0.1:{port}')) == 0
        system = m.first_autopilot(15.0)
        assert system is not None and system.is_connected()
        tel = Telemetry(system)
        t_end = time.monotonic() + 30
        while not tel.health().is_armable and time.monotonic() < t_end:
            time.sleep(0.1)
        assert tel.health().is_armable
        ver = Info(system).get_version()
        assert ver.flight_sw_major == 1 and ver.flight_sw_minor == 13
        param = Param(system)
        allp = param.get_all_params()
        names = {p.name for p in allp.float_params} | {p.name for p in allp.int_params}
        assert len(names) == len(v.params.params) and 'MC_ROLLRATE_P' in names
        assert 'MAV_SYS_ID' in {p.name for p in allp.int_params}
        param.set_param_float('MC_ROLLRATE_P', 0.25)
        assert param.get_param_float('MC_ROLLRATE_P') == pytest.approx(0.25)
        action, off = Action(system), Offboard(system)
        action.arm()
        assert v.state()['armed']
        # MAVSDK's standard flow: one setpoint, then start (MAVSDK streams it from then on);
        # PX4 accepts OFFBOARD once the stream is there
        off.set_attitude_rate(AttitudeRate(0.0, 0.0, 0.0, 0.5))
        off.start()
        assert v.state()['offboard']
        off.set_attitude_rate(AttitudeRate(5.0, 0.0, 0.0, 0.5))     # deg/s
        time.sleep(5.0)
        st = v.state()
        assert st['offboard'] and st['body_rates'][0] == pytest.approx(math.radians(5.0), abs=0.02)
        off.stop()
        assert not v.state()['offboard']
        action.disarm()
        assert not v.state()['armed']
        assert v.counters['bad_datagrams'] == 0 and v.counters['nan_unused'] > 0
        assert v.counters['setpoints_rate'] > 50
    finally:
        m.destroy()
        v.stop()
