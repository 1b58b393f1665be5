"""Bridge core against the SITL vehicle over real UDP on 127.0.0.1: loopback flights (torque and
body_rate), failsafes, fuzzing and signing at the bridge."""
import os
import socket
import time

os.environ['MAVLINK20'] = '1'

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from fo_control_ros.control import load_params, make_controller  # noqa: E402
from fo_control_ros.mavlink import fuzz, link  # noqa: E402
from fo_control_ros.mavlink.bridge import BridgeConfig, BridgeCore, CommandFailed  # noqa: E402
from fo_control_ros.mavlink.flight import fly_loopback, prepare, run_offline  # noqa: E402
from fo_control_ros.mavlink.netutil import free_udp_port  # noqa: E402
from fo_control_ros.mavlink.vehicle import SitlVehicle, VehicleConfig  # noqa: E402
from fo_control_ros.models.plant import AttitudePlant  # noqa: E402
from fo_control_ros.paths import share_path  # noqa: E402
from fo_control_ros.simulation import runner  # noqa: E402
from fo_control_ros.simulation.metrics import compute_metrics  # noqa: E402
from fo_control_ros.simulation.scenario import load_scenario  # noqa: E402

FLIGHT_S = 8.0   # short flights keep the file fast; the bounds below are stated for 8 s, t >= 5 s


def total_rms(result):
    return float(np.sqrt(np.mean(compute_metrics(result, t_from=5.0)['rms'] ** 2)))


def pair(key=None, bridge_kw=None, vehicle_kw=None, on_attitude=None):
    port = free_udp_port()
    plant = AttitudePlant('iris', 1e-3)
    v = SitlVehicle(plant, VehicleConfig(remotes=[('127.0.0.1', port)], signing_key=key, **(vehicle_kw or {})))
    kw = dict(connection=f'udpin:127.0.0.1:{port}', torque_limit=tuple(plant.vehicle.torque_limit), signing_key=key)
    kw.update(bridge_kw or {})
    b = BridgeCore(BridgeConfig(**kw), on_attitude=on_attitude).start()
    v.start()
    return b, v


def test_torque_mode_loopback_flight_within_3x_offline():
    sc = load_scenario('thesis_tracking').with_duration(FLIGHT_S)
    offline = runner.run(sc, make_controller('asc'))
    flight = fly_loopback(sc, make_controller('asc', dt=1e-3), mode='torque', control_rate=1000.0,
                          lockstep=True, duration=FLIGHT_S, log=lambda *_: None)
    loop = flight.to_run_result('thesis_tracking')
    assert len(loop.t) == len(offline.t) + 1 and loop.t[-1] == pytest.approx(FLIGHT_S)
    r_off, r_loop = total_rms(offline), total_rms(loop)
    print(f'torque mode RMS: offline {r_off:.3e} rad, loopback {r_loop:.3e} rad, ratio {r_loop / r_off:.4f}')
    assert r_loop <= 3.0 * r_off
    assert r_loop < 0.02                           # and it really tracks (amplitude 0.3 rad)
    assert np.all(np.isfinite(loop.angles))
    st = flight.bridge_state
    assert st['bad_datagrams'] == 0 and st['setpoints_tx'] >= len(loop.t) - 1
    assert flight.vehicle_counters['setpoints_torque'] >= len(loop.t)
    assert any('mode OFFBOARD' in e for _, e in flight.events) and any('disarmed' in e for _, e in flight.events)


def test_body_rate_mode_loopback_flight_tracks():
    """Bound: the body_rate loop flies the plant 'vehicle rate PID + rigid body' with the
    config/body_rate.yaml controller at 250 Hz. Its offline twin (run_offline, same rate loop,
    same controller and rate) is the reference: lockstep makes the loop the same computation up to
    MAVLink's float32 fields, so 3x (the torque-mode criterion) holds with a wide margin; in
    absolute terms RMS < 0.02 rad, under 7 % of the 0.3 rad reference amplitude."""
    sc = load_scenario('thesis_tracking').with_duration(FLIGHT_S)
    params = load_params('asc', share_path('config', 'body_rate.yaml'))
    rate = 250.0
    offline = run_offline(sc, make_controller('asc', params, dt=1 / rate), 'body_rate', rate, FLIGHT_S)
    flight = fly_loopback(sc, make_controller('asc', params, dt=1 / rate), mode='body_rate', control_rate=rate,
                          lockstep=True, duration=FLIGHT_S, log=lambda *_: None)
    r_off, r_loop = offline.rms_error(5.0), flight.rms_error(5.0)
    print(f'body_rate mode RMS: offline twin {r_off:.3e} rad, loopback {r_loop:.3e} rad, ratio {r_loop / r_off:.4f}')
    assert r_loop <= 3.0 * r_off
    assert r_loop < 0.02
    assert flight.vehicle_counters['setpoints_rate'] >= len(flight.t)
    assert np.max(np.abs(flight.u)) <= 3.8 + 1e-9     # rate commands within the configured limit


def test_bridge_reports_link_down_when_heartbeat_lost_and_stops_commanding():
    states = []
    b, v = pair(bridge_kw={'heartbeat_timeout': 3.0})
    b.on_state = states.append
    try:
        assert b.wait_heartbeat(10)
        assert b.request_streams() == {k: 0 for k in ('ATTITUDE', 'ATTITUDE_QUATERNION', 'HIGHRES_IMU', 'SYS_STATUS')}
        b.start_streaming('neutral')
        assert _wait(lambda: b.counters['neutral_tx'] > 10) and b.state()['link_up']
        v.stop()                                    # autopilot gone
        t0 = time.monotonic()
        while b.state()['link_up'] and time.monotonic() - t0 < 10:
            time.sleep(0.05)
        st = b.state()
        assert not st['link_up'] and 'heartbeat lost for 3 s' in st['link_reason']
        lost_after = time.monotonic() - t0
        print(f'link down {lost_after:.2f} s after the vehicle stopped (heartbeat_timeout 3 s)')
        assert lost_after > 2.0   # not before the timeout (how much later depends on scheduling)
        assert not st['streaming'] and st['link_down_events'] == 1
        assert any(not s['link_up'] for s in states)
        sent = b.counters['neutral_tx'] + b.counters['setpoints_tx']
        assert not b.send_output([0.1, 0, 0])
        time.sleep(0.2)
        assert b.counters['neutral_tx'] + b.counters['setpoints_tx'] == sent
        with pytest.raises(CommandFailed, match='link down'):
            b.arm(True)
    finally:
        b.close()


def test_bridge_stops_streaming_when_controller_output_stale():
    b, v = pair(bridge_kw={'output_timeout': 0.1})
    try:
        prepare(b, log=lambda *_: None)
        b.start_streaming('controller')
        for _ in range(20):
            b.send_output([0.0, 0.0, 0.0])
            time.sleep(0.01)
        sent = b.counters['setpoints_tx']
        time.sleep(0.5)                              # controller silent
        st = b.state()
        assert st['output_state'] == 'stale' and st['output_stale_events'] == 1
        assert b.counters['setpoints_tx'] == sent    # nothing streamed meanwhile
        # The vehicle's own failsafe takes over (setpoint loss -> hold).
        t_end = time.monotonic() + 5
        while b.offboard and time.monotonic() < t_end:
            time.sleep(0.05)
        assert b.mode == 'AUTO.LOITER' and b.armed
    finally:
        b.close()
        v.stop()


def test_fuzz_1e5_frames_at_bridge_no_crash_all_counted_no_nan_published():
    n = 100_000
    frames, kinds = fuzz.at_bridge(n, seed=3)
    seen = []
    b, v = pair(on_attitude=lambda s: seen.append(np.concatenate([s.angles, s.body_rates, s.euler_rates,
                                                                  s.quaternion, s.accel])))
    try:
        assert b.wait_heartbeat(10)
        base = b.counters.snapshot()
        port = int(b.cfg.connection.rsplit(':', 1)[1])
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        t_end = time.monotonic() + 90
        for i in range(0, n, 500):
            for f in frames[i:i + 500]:
                s.sendto(f, ('127.0.0.1', port))
            while b.counters['bad_datagrams'] - base['bad_datagrams'] < min(i + 500, n):
                assert time.monotonic() < t_end, 'bridge stopped taking datagrams'
                time.sleep(0.001)
        s.close()
        c = {k: b.counters[k] - base[k] for k in base}
        per_kind = {k: kinds.count(k) for k in fuzz.KINDS}
        assert c['bad_datagrams'] == n                 # every fuzzed datagram counted as bad
        assert c['foreign_system'] == per_kind['wrong_sysid']
        assert c['nan_rejected'] == per_kind['nan']
        assert c['truncated'] >= per_kind['truncated'] and c['bad_crc'] >= per_kind['bad_crc']
        assert sum(c[k] for k in link.INTAKE_COUNTERS if k not in ('frames_ok', 'datagrams', 'bad_datagrams')) >= n
        assert _wait(lambda: len(seen) > 100)
        arr = np.array(seen)
        assert np.all(np.isfinite(arr))
        # Only the vehicle's true (level, resting) attitude was ever published, never fuzz values.
        assert np.max(np.abs(arr[:, :9])) < 1e-9
        assert b.state()['link_up'] and b._thread.is_alive()
    finally:
        b.close()
        v.stop()


def test_bridge_signing_rejects_unsigned_spoofed_attitude_and_never_shows_key(tmp_path):
    key_file = tmp_path / 'key'
    key_file.write_text('correct horse battery staple\n')
    key = link.load_signing_key(str(key_file))
    assert len(key) == 32
    seen = []
    b, v = pair(key=key, on_attitude=lambda s: seen.append(s.angles.copy()))
    try:
        prepare(b, log=lambda *_: None)              # signed both ways: the whole sequence works
        assert b.armed and b.offboard
        port = int(b.cfg.connection.rsplit(':', 1)[1])
        D = link.dialect('px4')
        spoof = D.MAVLink(None, 1, 1)                # claims to be the autopilot, has no key
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        before = b.counters['unsigned_rejected']
        for i in range(200):
            s.sendto(bytes(D.MAVLink_attitude_message(i, 1.0, 1.0, 1.0, 0, 0, 0).pack(spoof)), ('127.0.0.1', port))
        wrong = D.MAVLink(None, 1, 1)
        link.setup_signing(wrong, os.urandom(32))
        for i in range(200):
            s.sendto(bytes(D.MAVLink_attitude_message(i, 1.0, 1.0, 1.0, 0, 0, 0).pack(wrong)), ('127.0.0.1', port))
        s.close()
        # (awaited, not slept: a loaded machine may take its time over the 400 datagrams)
        assert _wait(lambda: b.counters['unsigned_rejected'] - before >= 200 and b.counters['bad_signature'] >= 200), \
            b.counters
        assert b.counters['unsigned_rejected'] - before == 200
        assert np.max(np.abs(np.array(seen))) < 0.1   # the spoofed 1.0 rad never got through
        text = repr(b.state()) + repr(b.cfg) + repr(v.cfg)
        assert key.hex() not in text and repr(key) not in text and 'horse' not in text
        assert b.state()['signing'] and len(b.state()['signing_key_id']) == 8
    finally:
        b.close()
        v.stop()


def test_bridge_config_rejects_bad_values_with_reasons():
    with pytest.raises(ValueError, match='output_mode'):
        BridgeConfig(output_mode='thrust')
    with pytest.raises(ValueError, match='target_system'):
        BridgeConfig(target_system=0)
    with pytest.raises(ValueError, match='stream_rates.ATTITUDE'):
        BridgeConfig(stream_rates={'ATTITUDE': float('nan')})
    with pytest.raises(ValueError, match='flavour'):
        BridgeConfig(flavour='inav')
    with pytest.raises(ValueError, match=r'rejected_retry_time: expected a number in \[0.0, 60.0\]'):
        BridgeConfig(rejected_retry_time=-1.0)


def test_fly_in_process_command_writes_bag_plots_metrics(tmp_path):
    from fo_control_ros.cli import main
    from fo_control_ros.bag.analysis import run_from_bag
    out = tmp_path / 'fly'
    assert main(['fly', '--sitl', '--in-process', '--mode', 'body_rate', '--duration', '6', '--output', str(out)]) == 0
    text = (out / 'metrics.txt').read_text()
    assert 'loopback' in text and 'offline' in text and 'mode OFFBOARD' in text
    assert (out / 'bag' / 'metadata.yaml').is_file() and list((out / 'bag').glob('*.mcap'))
    assert (out / 'attitude.png').stat().st_size > 1000
    run = run_from_bag(str(out / 'bag'))
    assert len(run.t) >= 6 * 250 and np.all(np.isfinite(run.angles))


def test_bridge_flies_ardupilot_flavour_in_guided_nogps_body_rate():
    b, v = pair(bridge_kw={'flavour': 'ardupilot', 'output_mode': 'body_rate'}, vehicle_kw={'flavour': 'ardupilot'})
    try:
        prepare(b, prestream=0.2, log=lambda *_: None)
        assert b.mode == 'GUIDED_NOGPS' and b.armed and b.autopilot == link.dialect('ardupilot').MAV_AUTOPILOT_ARDUPILOTMEGA
        b.start_streaming('controller')
        t_end = time.monotonic() + 10
        t0 = v.t
        while v.t - t0 < 0.5 and time.monotonic() < t_end:
            b.send_output([0.3, 0.0, 0.0])
            time.sleep(0.004)
        assert v.state()['body_rates'][0] == pytest.approx(0.3, abs=0.03)
        assert v.counters['setpoints_rate'] > 50
    finally:
        b.close()
        v.stop()


def _wait(cond, timeout=10.0):
    t_end = time.monotonic() + timeout
    while not cond() and time.monotonic() < t_end:
        time.sleep(0.002)
    return cond()


@pytest.mark.parametrize('mode', ['torque', 'body_rate'])
def test_stale_controller_gets_neutral_setpoint_at_once_not_the_last_command(mode):
    """A controller that stops sending: the vehicle gets a neutral setpoint within the bridge's
    output timeout (0.1 s), long before its own 0.5 s setpoint timeout; the state says why."""
    b, v = pair(bridge_kw={'output_timeout': 0.1, 'output_mode': mode})
    try:
        prepare(b, log=lambda *_: None)
        # (armed arrives with the heartbeat, the landed state in the message after it)
        assert _wait(lambda: b.engaged), b.state()
        b.start_streaming('controller')
        u = [0.5, 0.0, 0.0]                         # 0.5 N m, or 0.5 rad/s
        for _ in range(30):
            assert b.send_output(u)
            time.sleep(0.01)
        assert _wait(lambda: v.setpoint is not None and abs(v.setpoint[1][0]) > 0.1)
        last_cmd_t = v.t
        assert _wait(lambda: b.state()['output_state'] == 'stale')
        assert _wait(lambda: abs(v.setpoint[1][0]) == 0.0)
        neutral_after = v.t - last_cmd_t            # vehicle (sim) seconds
        st = b.state()
        # (>= 1: a descheduled test thread may already have looked stale once while sending)
        assert st['stale_neutral_tx'] >= 1 and st['output_stale_events'] >= 1
        assert 'no controller output' in b.stale_reason
        # The neutral came from the bridge, before the vehicle's own setpoint-loss failsafe.
        assert v.counters['offboard_lost'] == 0 and v.state()['offboard']
        print(f'{mode}: neutral setpoint {neutral_after * 1e3:.0f} ms (vehicle time) after the last command')
        if mode == 'body_rate':                     # zero rates keep streaming: the vehicle holds
            n = b.counters['stale_neutral_tx']
            assert _wait(lambda: b.counters['stale_neutral_tx'] > n) and b.offboard
        # Output resumes: streaming the controller again.
        assert b.send_output(u) and b.state()['output_state'] == 'streaming controller'
    finally:
        b.close()
        v.stop()


def test_outputs_held_neutral_and_host_frozen_when_disarmed_or_out_of_mode():
    from fo_control_ros.mavlink.flight import ControllerHost
    from fo_control_ros.models.reference import ReferenceModel
    b, v = pair(bridge_kw={'output_mode': 'body_rate'})
    ctrl = make_controller('asc', load_params('asc', share_path('config', 'body_rate.yaml')), dt=1 / 250)
    host = ControllerHost(b, ctrl, ReferenceModel(1 / 250), lambda t: np.array([0.2, 0.0, 0.0]), 60.0, 1 / 250,
                          yaw_relative=True)
    b.on_attitude = host.on_attitude
    try:
        b.wait_heartbeat(10)
        b.start_streaming('controller')
        host.active = True
        # disarmed: frozen, neutral
        assert _wait(lambda: host.held > 0 and b.counters['output_held'] > 0)
        assert not host.rows
        assert v.counters['setpoints_rate'] == 0 or np.all(v.setpoint[1] == 0)
        prepare(b, log=lambda *_: None)            # (re-streams neutral, arms, OFFBOARD)
        b.start_streaming('controller')
        assert _wait(lambda: len(host.rows) > 50)
        assert host.yaw0 == pytest.approx(v.state()['angles'][2], abs=0.05)
        assert abs(host.rows[0][0]) < 1e-9           # t = 0 at the switch
        # Leaving OFFBOARD ends the flight: no controller step after it.
        b.set_offboard(False)
        assert _wait(lambda: host.done.is_set())
        n = len(host.rows)
        time.sleep(0.2)
        assert len(host.rows) == n and 'left the attitude loop' in host.disengaged
    finally:
        b.close()
        v.stop()


def test_keep_rate_answers_every_attitude_sample_when_outputs_come_unevenly():
    # Outputs are sent from the attitude callback itself, on the bridge's receive thread, in an
    # uneven pattern: every count below is then read in program order, not raced against it.
    b, v = pair(bridge_kw={'output_mode': 'body_rate', 'keep_rate': True, 'output_timeout': 30.0})
    rows = []                                     # per sample: tx, resent, link, state, outputs

    def on_attitude(sample):
        c = b.counters
        row = [c['setpoints_tx'], c['output_resent'], b.link_up, b.output_state, 0]
        if len(rows) % 13 in (0, 1, 5):           # bursts and gaps, far from the 250 Hz of ATTITUDE
            row[4] = int(b.send_output([0.1, 0.0, 0.0]))
        rows.append(row)

    try:
        prepare(b, log=lambda *_: None)
        assert _wait(lambda: b.engaged), b.state()
        b.start_streaming('controller')
        assert b.send_output([0.1, 0.0, 0.0])
        b.on_attitude = on_attitude
        assert _wait(lambda: len(rows) >= 120, timeout=60.0), len(rows)
        b.on_attitude = None
        pairs = [(a, z) for a, z in zip(rows, rows[1:])
                 if a[2] and z[2] and a[3] == z[3] == 'streaming controller']
        assert len(pairs) > 100
        for a, z in pairs:
            # Exactly one setpoint per ATTITUDE: the output sent after the previous sample, or
            # else the newest output again (a resend).
            assert z[0] - a[0] == 1, (a, z)
            assert z[1] - a[1] == (0 if a[4] else 1), (a, z)
        assert sum(r[4] for r in rows) >= 120 * 3 // 13
        assert _wait(lambda: v.setpoint[1][0] == pytest.approx(0.1))
    finally:
        b.on_attitude = None
        b.close()
        v.stop()


def test_offboard_asked_before_the_prestream_is_retried_until_the_vehicle_accepts():
    # the vehicle answers TEMPORARILY_REJECTED until setpoints have streamed offboard_prestream s
    # (PX4's rule); the bridge asks again instead of failing, and says how often
    b, v = pair(vehicle_kw={'offboard_prestream': 0.6})
    try:
        b.wait_heartbeat(10)
        b.arm(True)
        b.start_streaming('neutral')
        assert b.set_offboard(True)
        assert b.wait_mode(lambda x: x.offboard, 3.0)
        assert b.counters['command_rejected_retries'] >= 1
        assert v.counters['offboard_refused'] >= b.counters['command_rejected_retries']
    finally:
        b.close()
        v.stop()
    # with no time to retry, the refusal is the answer, named
    b, v = pair(bridge_kw={'rejected_retry_time': 0.0}, vehicle_kw={'offboard_prestream': 30.0})
    try:
        b.wait_heartbeat(10)
        b.start_streaming('neutral')
        with pytest.raises(CommandFailed, match='enter offboard refused by the autopilot: '
                                                'MAV_RESULT_TEMPORARILY_REJECTED'):
            b.set_offboard(True)
        assert b.counters['command_rejected_retries'] == 0
    finally:
        b.close()
        v.stop()


@pytest.mark.parametrize('conflate', [True, False])
def test_attitude_backlog_conflated_to_the_newest_sample_only_when_asked(conflate):
    """A reader that fell behind (here: its callback held until 40 more samples wait in the
    socket) hands on only the newest of the waiting ATTITUDE samples with conflate_attitude, and
    counts the others; without it, every sample in order. Deterministic: loopback datagrams are
    in the receiving socket when sendto returns."""
    from pymavlink.dialects.v20 import common as mav
    import threading
    port = free_udp_port()
    seen, release = [], threading.Event()

    def on_attitude(s):
        seen.append(s.time_boot_ms)
        if len(seen) == 1:
            release.wait(20)

    b = BridgeCore(BridgeConfig(connection=f'udpin:127.0.0.1:{port}', conflate_attitude=conflate),
                   on_attitude=on_attitude).start()
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        enc = mav.MAVLink(None, srcSystem=1, srcComponent=1)

        def send(ms):
            s.sendto(enc.attitude_encode(ms, 0.01, 0.02, 0.03, 0.0, 0.0, 0.0).pack(enc),
                     ('127.0.0.1', port))
        send(1)
        assert _wait(lambda: len(seen) == 1, 60)
        for ms in range(2, 42):
            send(ms)
        release.set()
        assert _wait(lambda: seen[-1] == 41, 60)
        if conflate:
            assert seen == [1, 41]
            assert b.counters['attitude_conflated'] == 39
        else:
            assert seen == list(range(1, 42))
            assert b.counters['attitude_conflated'] == 0
        assert b.counters['attitude_rx'] == len(seen)
    finally:
        release.set()
        s.close()
        b.close()
