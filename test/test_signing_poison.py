"""MAVLink signing cannot be poisoned: a forged frame claiming a genuine stream with a timestamp near
2^48 must not move that stream's timestamp, in either direction (client -> vehicle, vehicle ->
bridge), over real UDP on 127.0.0.1. Replays of genuine frames are counted apart from forgeries."""
import os
import socket
import time

os.environ['MAVLINK20'] = '1'

from pymavlink import mavutil  # noqa: E402

from fo_control_ros.mavlink import link  # noqa: E402
from fo_control_ros.mavlink.bridge import BridgeConfig, BridgeCore  # noqa: E402
from fo_control_ros.mavlink.flight import prepare  # noqa: E402
from fo_control_ros.mavlink.netutil import free_udp_port  # noqa: E402
from fo_control_ros.mavlink.vehicle import SitlVehicle, VehicleConfig  # noqa: E402
from fo_control_ros.models.plant import AttitudePlant  # noqa: E402


def _wait(cond, timeout=10.0):
    """Wait for a condition (an event, not a time: a loaded machine may be slow)."""
    t_end = time.monotonic() + timeout
    while not cond() and time.monotonic() < t_end:
        time.sleep(0.002)
    return cond()

D = link.dialect('px4')
NEAR_2_48 = 2**48 - 1000


def forger(sysid, compid, key=None, timestamp=NEAR_2_48):
    """A MAVLink encoder claiming (link 0, sysid, compid) that signs with `key` (a wrong one if None)
    and a chosen timestamp."""
    mav = D.MAVLink(None, sysid, compid)
    link.setup_signing(mav, key if key is not None else os.urandom(32))
    mav.signing.timestamp = timestamp
    return mav


def client(port, key, sysid=255):
    c = mavutil.mavlink_connection(f'udpout:127.0.0.1:{port}', source_system=sysid, source_component=190,
                                   dialect='common')
    c.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    link.setup_signing(c.mav, key)
    c.mav.heartbeat_send(D.MAV_TYPE_GCS, D.MAV_AUTOPILOT_INVALID, 0, 0, D.MAV_STATE_ACTIVE)
    return c


def ack(c, cmd, params, timeout=5.0):
    while c.recv_match(blocking=False) is not None:
        pass
    c.mav.command_long_send(1, 1, cmd, 0, *(list(params) + [0.0] * (7 - len(params))))
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        m = c.recv_match(type='COMMAND_ACK', blocking=True, timeout=0.2)
        if m is not None and m.command == cmd:
            return m.result
    return None


def test_forged_future_timestamp_does_not_lock_a_signed_client_out_of_the_vehicle():
    key = os.urandom(32)
    plant = AttitudePlant('iris', 1e-3)
    plant.reset((0.0, 0.0, 0.0))
    v = SitlVehicle(plant, VehicleConfig(signing_key=key)).start()
    good = client(v.port, key)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        assert good.recv_match(type='HEARTBEAT', blocking=True, timeout=5.0) is not None
        # The attacker has no key: frames claiming the client's stream, stamped near 2^48.
        bad = forger(255, 190)
        for _ in range(20):
            s.sendto(bytes(D.MAVLink_command_long_message(1, 1, D.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                                          1, 0, 0, 0, 0, 0, 0).pack(bad)), ('127.0.0.1', v.port))
        assert _wait(lambda: v.counters['bad_signature'] >= 20) and not v.armed
        # The genuine client is still heard, and so is a fresh one with the same ids.
        assert ack(good, D.MAV_CMD_COMPONENT_ARM_DISARM, [1]) == D.MAV_RESULT_ACCEPTED
        assert v.armed
        fresh = client(v.port, key)
        try:
            assert ack(fresh, D.MAV_CMD_COMPONENT_ARM_DISARM, [0]) == D.MAV_RESULT_ACCEPTED
            assert not v.armed
        finally:
            fresh.close()
        # A genuine but old frame (a replay) is refused and counted as a replay, not a forgery.
        forgeries = v.counters['bad_signature']
        old = forger(255, 190, key=key, timestamp=int((time.time() - 1420070400 - 5.0) * 100_000))
        for _ in range(5):
            s.sendto(bytes(D.MAVLink_command_long_message(1, 1, D.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                                          1, 0, 0, 0, 0, 0, 0).pack(old)), ('127.0.0.1', v.port))
        assert _wait(lambda: v.counters['replay'] >= 5), v.counters
        assert v.counters['replay'] == 5 and v.counters['bad_signature'] == forgeries and not v.armed
    finally:
        s.close()
        good.close()
        v.stop()


def test_forged_future_timestamp_on_the_vehicle_stream_does_not_cut_the_bridge_off():
    key = os.urandom(32)
    port = free_udp_port()
    plant = AttitudePlant('iris', 1e-3)
    v = SitlVehicle(plant, VehicleConfig(remotes=[('127.0.0.1', port)], signing_key=key))
    b = BridgeCore(BridgeConfig(connection=f'udpin:127.0.0.1:{port}', signing_key=key,
                                torque_limit=tuple(plant.vehicle.torque_limit))).start()
    v.start()
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        prepare(b, log=lambda *_: None)
        bad = forger(1, 1)                      # claims the autopilot's stream, no key
        for i in range(50):
            s.sendto(bytes(D.MAVLink_attitude_message(i, 1.0, 1.0, 1.0, 0, 0, 0).pack(bad)), ('127.0.0.1', port))
        assert _wait(lambda: b.counters['bad_signature'] >= 50), b.counters
        before = b.counters['frames_ok']
        # Genuine telemetry keeps coming (ATTITUDE alone streams at 250 Hz) and the link stays up.
        ok = _wait(lambda: b.counters['frames_ok'] - before > 100)
        assert ok, f'only {b.counters["frames_ok"] - before} genuine frames accepted in 10 s after the forgery'
        assert b.state()['link_up']
        assert b.counters['bad_signature'] >= 50 and b.counters['replay'] == 0
    finally:
        s.close()
        b.close()
        v.stop()
