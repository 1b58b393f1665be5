"""Flights against real PX4 SITL (SIH quadrotor) when PX4_SITL points to its `bin/px4` (build:
docs/mavlink.md, section PX4): a whole flight twice on one PX4 process (take-off, the thesis
references in OFFBOARD with the altitude held, hold, land, disarmed, armable again), no
arming while PX4's pre-arm bit is clear, and `fo-control fly --connect` stopped by Ctrl-C or
SIGTERM in the attitude phase handing the vehicle to AUTO.LOITER, then landing it. Real UDP on
127.0.0.1; waits are for events, with hang guards only."""
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

os.environ['MAVLINK20'] = '1'

import pytest  # noqa: E402

from fo_control_ros.control import load_params, make_controller  # noqa: E402
from fo_control_ros.mavlink import link  # noqa: E402
from fo_control_ros.mavlink.bridge import BridgeConfig, BridgeCore, CommandFailed  # noqa: E402
from fo_control_ros.mavlink.external import fly_external, format_summary  # noqa: E402
from fo_control_ros.mavlink.flight import set_mode_confirmed  # noqa: E402
from fo_control_ros.paths import share_path  # noqa: E402
from fo_control_ros.simulation.scenario import load_scenario  # noqa: E402

PX4 = os.environ.get('PX4_SITL', '')
needs_px4 = pytest.mark.skipif(
    not PX4, reason='PX4_SITL not set: export PX4_SITL=/path/to/build/px4_sitl_sih/bin/px4 '
                    '(PX4 SITL with the SIH quadrotor, see docs/mavlink.md, section PX4)')
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
INSTANCE = int(os.environ.get('PX4_INSTANCE', '7'))
FLIGHT_S = float(os.environ.get('PX4_FLIGHT_S', '20'))
RATE = 250.0
ALT_GOAL_M = 0.5


def _controller():
    return make_controller('asc', load_params('asc', share_path('config', 'body_rate.yaml')),
                           dt=1.0 / RATE)


@pytest.fixture(scope='module')
def px4():
    """PX4 SITL, SIH quadrotor, instance INSTANCE, MAV_SYS_ID 1; yields the offboard URL."""
    build = os.path.dirname(os.path.dirname(os.path.abspath(PX4)))
    work = tempfile.mkdtemp(prefix='px4-sitl-')
    env = dict(os.environ, PX4_SIM_MODEL='sihsim_quadx', PX4_SIMULATOR='sihsim',
               PX4_PARAM_MAV_SYS_ID='1', PX4_GCS_REMOTE_PORT=str(14650 + INSTANCE))
    sock = f'/tmp/px4-sock-{INSTANCE}'
    if os.path.exists(sock):
        os.unlink(sock)
    log = open(os.path.join(work, 'px4.log'), 'w')
    proc = subprocess.Popen([PX4, '-i', str(INSTANCE), '-d', os.path.join(build, 'etc')],
                            cwd=work, env=env, stdin=subprocess.DEVNULL, stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    try:
        yield f'udpin:127.0.0.1:{14540 + INSTANCE}'
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        log.close()
        if os.path.exists(sock):
            os.unlink(sock)
        shutil.rmtree(work, ignore_errors=True)


@needs_px4
def test_px4_sitl_flight_twice_on_one_process_altitude_held(px4):
    scenario = load_scenario('thesis_tracking').with_duration(FLIGHT_S)
    for k in range(2):
        logs = []
        res, s = fly_external(px4, 'px4', scenario, _controller(), rate=RATE,
                              log=lambda m: (logs.append(m), print(m, flush=True)))
        print(f'flight {k + 1}: {format_summary(s)}')
        assert s['disarmed_on_ground'] and not s['disengaged'] and not s['interrupted'], s
        assert s['flown_s'] >= FLIGHT_S - 0.1 and s['on_ground_samples_airborne'] == 0
        assert s['max_tilt_attitude_rad'] < 0.8 and max(s['rms_rad']) < 0.1, s['rms_rad']
        assert s['altitude_hold'] == 'thrust'
        lo, hi = s['alt_range_attitude_m']
        assert -ALT_GOAL_M <= lo <= hi <= ALT_GOAL_M, (lo, hi)
        # a clean PX4 link: its own messages and intended NaN are not bad datagrams
        assert s['bad_datagrams'] == 0, s['bad_datagrams']
        # ends where the next flight can arm: not OFFBOARD
        assert not s['end_state']['mode'].startswith('OFFBOARD'), s['end_state']
        assert any('landing in AUTO.LAND' in m for m in logs), logs


@needs_px4
def test_px4_sitl_no_arming_while_the_prearm_bit_is_clear(px4):
    """PX4 computes its pre-arm bit for the current mode: OFFBOARD without a setpoint stream
    clears it. The flight must then wait, never arm, and give up with the reason."""
    b = BridgeCore(BridgeConfig(connection=px4, flavour='px4', output_mode='body_rate',
                                stream_rates={'ATTITUDE': 50.0, 'SYS_STATUS': 5.0})).start()
    try:
        assert b.wait_heartbeat(120)
        b.request_streams()
        t_end = time.monotonic() + 120
        while not b.armable and time.monotonic() < t_end:
            time.sleep(0.1)
        assert b.armable, 'PX4 never armable'
        b.start_streaming('neutral')
        set_mode_confirmed(b, link.px4_custom_mode(link.PX4_MAIN_OFFBOARD))
        b.stop_streaming()
        t_end = time.monotonic() + 30
        while b.armable and time.monotonic() < t_end:
            time.sleep(0.05)
        assert b.armable is False and not b.armed
        sysid = b.cfg.target_system
    finally:
        b.close()
    scenario = load_scenario('thesis_tracking').with_duration(2.0)
    with pytest.raises(CommandFailed, match=r'pre-arm checks \(SYS_STATUS\): not reached'):
        fly_external(px4, 'px4', scenario, _controller(), health_timeout=5.0,
                     target_system=sysid)
    b = BridgeCore(BridgeConfig(connection=px4, flavour='px4', output_mode='body_rate',
                                stream_rates={'ATTITUDE': 50.0, 'SYS_STATUS': 5.0})).start()
    try:
        assert b.wait_heartbeat(30) and not b.armed
        set_mode_confirmed(b, link.px4_custom_mode(link.PX4_MAIN_AUTO, link.PX4_SUB_AUTO_LOITER))
        t_end = time.monotonic() + 30
        while not b.armable and time.monotonic() < t_end:
            time.sleep(0.05)
        assert b.armable is True       # the bit follows the mode: armable again, never armed
    finally:
        b.close()


def _vehicle_state(url, sysid=1):
    """(armed, mode, landed state) from a fresh link once the companion has gone."""
    b = BridgeCore(BridgeConfig(connection=url, flavour='px4', output_mode='body_rate',
                                target_system=sysid,
                                stream_rates={'EXTENDED_SYS_STATE': 5.0})).start()
    try:
        assert b.wait_heartbeat(30), 'no PX4 heartbeat after the companion exited'
        b.request_streams()
        t_end = time.monotonic() + 10
        while b.landed_state is None and time.monotonic() < t_end:
            time.sleep(0.05)
        return b.armed, b.mode, b.landed_state_name
    finally:
        b.close()


@needs_px4
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_px4_sitl_signal_mid_phase_holds_in_auto_loiter_then_lands(px4, tmp_path, sig):
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    env['PYTHONPATH'] = ROOT + (os.pathsep + env['PYTHONPATH'] if env.get('PYTHONPATH') else '')
    log = tmp_path / 'fly.log'
    with open(log, 'w') as out:
        fly = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.cli', 'fly', '--connect',
                                px4, '--flavour', 'px4', '--duration', '60', '--output',
                                str(tmp_path / 'out')], env=env, stdout=out,
                               stderr=subprocess.STDOUT)
        try:
            t_end = time.monotonic() + 300
            while 'controller on' not in log.read_text():
                assert fly.poll() is None, log.read_text()
                assert time.monotonic() < t_end, 'attitude phase: hang guard'
                time.sleep(0.1)
            time.sleep(2.0)          # well inside the 60 s phase
            fly.send_signal(sig)
            rc = fly.wait(300)
        finally:
            if fly.poll() is None:
                fly.kill()
                fly.wait()
    text = log.read_text()
    print(text)
    after = text[text.index('controller on'):]
    assert 'interrupted in phase attitude' in after, text
    # the hold first (mode confirmed from PX4's heartbeat), then the landing, disarmed on the
    # ground
    i_hold, i_land = after.find('holding in AUTO.LOITER'), after.find('landing in AUTO.LAND')
    assert 0 <= i_hold < i_land, text
    assert 'vehicle on the ground and disarmed' in after and 'Traceback' not in text
    assert rc == 130 and 'flight NOT as planned' in text
    armed, mode, landed = _vehicle_state(px4)
    assert not armed and landed == 'ON_GROUND' and not mode.startswith('OFFBOARD'), \
        (armed, mode, landed)


def _up_fly(url, tmp_path, duration, kill_controller=False):
    """`fo-control up --connect URL --flavour px4 --fly --record BAG`; (rc, summary, output). With
    kill_controller, the controller node is killed (SIGKILL) 2 s into the attitude phase."""
    import json
    import re
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    env['PYTHONPATH'] = ROOT + (os.pathsep + env['PYTHONPATH'] if env.get('PYTHONPATH') else '')
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    logs, out = tmp_path / 'logs', tmp_path / 'up.log'
    up = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.cli', 'up', '--connect', url,
                           '--flavour', 'px4', '--fly', '--duration', str(duration),
                           '--log-dir', str(logs), '--record', str(tmp_path / 'bag')],
                          env=env, start_new_session=True, stdout=open(out, 'w'),
                          stderr=subprocess.STDOUT)
    try:
        if kill_controller:
            t_end = time.monotonic() + 600            # hang guard
            while 'offboard: ' not in out.read_text():
                assert up.poll() is None, out.read_text()
                assert time.monotonic() < t_end, 'attitude phase: hang guard'
                time.sleep(0.1)
            time.sleep(2.0)
            pid = int(re.search(r'controller \(pid (\d+)\)', out.read_text()).group(1))
            os.kill(pid, signal.SIGKILL)
        rc = up.wait(timeout=1800)
    finally:
        if up.poll() is None:
            os.killpg(up.pid, signal.SIGKILL)
            up.wait()
    text = out.read_text()
    print(text)
    assert (logs / 'summary.json').is_file(), text
    return rc, json.loads((logs / 'summary.json').read_text()), text


@needs_px4
def test_px4_sitl_up_fly_ros_path_from_ground_and_back_bag_analyzed(px4, tmp_path):
    rc, s, text = _up_fly(px4, tmp_path, FLIGHT_S)
    assert rc == 0 and 'Traceback' not in text, text
    assert s['disarmed_on_ground'] and not s['disengaged'] and not s['interrupted'], s
    assert s['flown_s'] >= FLIGHT_S - 0.5 and s['on_ground_states_airborne'] == 0
    assert s['max_tilt_attitude_rad'] < 0.8 and max(s['rms_rad']) < 0.1, s['rms_rad']
    lo, hi = s['alt_range_attitude_m']
    assert -ALT_GOAL_M <= lo <= hi <= ALT_GOAL_M, (lo, hi)
    assert not str(s['end_state']['mode']).startswith('OFFBOARD'), s['end_state']
    a = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', 'analyze',
                        str(tmp_path / 'bag'), '--output', str(tmp_path / 'analysis')],
                       capture_output=True, text=True, cwd=ROOT)
    assert a.returncode == 0, a.stdout + a.stderr
    assert os.listdir(tmp_path / 'analysis'), a.stdout


@needs_px4
def test_px4_sitl_up_fly_controller_killed_holds_then_lands(px4, tmp_path):
    rc, s, text = _up_fly(px4, tmp_path, 60.0, kill_controller=True)
    assert rc == 1 and 'flight NOT as planned' in text and 'Traceback' not in text, text
    assert 'node controller exited' in s['disengaged'], s['disengaged']
    assert 'the bridge holds and lands' in s['disengaged'], s['disengaged']
    assert s['disarmed_on_ground'], s
    armed, mode, landed = _vehicle_state(px4)
    assert not armed and landed == 'ON_GROUND' and not mode.startswith('OFFBOARD'), \
        (armed, mode, landed)


def _put_in_the_air(url):
    """Arm PX4 and take off (NAV_TAKEOFF to MIS_TAKEOFF_ALT), as a companion that died would have
    left it; returns once PX4 reports IN_AIR 1.5 m above where it stood (LOCAL_POSITION_NED: on
    one PX4 process after earlier flights the ground is not at 0 in the local frame)."""
    from pymavlink.dialects.v20 import common as D
    b = BridgeCore(BridgeConfig(connection=url, flavour='px4', output_mode='body_rate',
                                stream_rates={'SYS_STATUS': 5.0, 'EXTENDED_SYS_STATE': 5.0,
                                              'LOCAL_POSITION_NED': 10.0})).start()
    try:
        assert b.wait_heartbeat(120)
        b.request_streams()
        t_end = time.monotonic() + 120
        while not b.armable and time.monotonic() < t_end:
            time.sleep(0.1)
        assert b.armable, 'PX4 never armable'
        while b.vertical.h is None and time.monotonic() < t_end:
            time.sleep(0.1)
        assert b.vertical.h is not None, 'no LOCAL_POSITION_NED from PX4'
        h0 = b.vertical.h
        nan = float('nan')
        t_end = time.monotonic() + 120                # hang guard
        tries = []
        while not (b.landed_state_name == 'IN_AIR' and b.vertical.h - h0 > 1.5):
            if not b.armed and len(tries) < 3:
                # first time, or PX4 disarmed on the ground before the climb began (its pre-flight
                # auto-disarm after a landing just before): arm and ask again, as an operator would
                b.arm(True)
                tries.append(b.command(D.MAV_CMD_NAV_TAKEOFF, (nan,) * 7))
            assert time.monotonic() < t_end, (
                f'PX4 did not climb: takeoff answers {tries}, armed {b.armed}, mode {b.mode}, '
                f'landed state {b.landed_state_name}, h {b.vertical.h} (on the ground {h0})')
            time.sleep(0.1)
        assert tries[-1] == D.MAV_RESULT_ACCEPTED, tries
    finally:
        b.close()


@needs_px4
@pytest.mark.parametrize('choice', ['land', 'resume'])
def test_px4_sitl_started_while_airborne_lands_or_takes_over(px4, tmp_path, choice):
    _put_in_the_air(px4)
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    env['PYTHONPATH'] = ROOT + (os.pathsep + env['PYTHONPATH'] if env.get('PYTHONPATH') else '')
    r = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', 'fly', '--connect', px4,
                        '--flavour', 'px4', '--airborne', choice, '--duration', '8', '--output',
                        str(tmp_path / 'out')], env=env, capture_output=True, text=True,
                       timeout=900)
    out = r.stdout + r.stderr
    print(out)
    assert 'vehicle armed in the air at start' in out and 'Traceback' not in out, out
    assert not re.search(r'airborne at [0-9.]+ m', out), out      # no take-off
    assert 'vehicle on the ground and disarmed' in out, out
    if choice == 'land':
        assert r.returncode == 1 and 'landed without flying (--airborne land)' in out, out
        assert 'controller on' not in out, out
    else:
        assert r.returncode == 0 and 'flight: as planned' in out, out
        assert 'controller on' in out, out
    armed, mode, landed = _vehicle_state(px4)
    assert not armed and landed == 'ON_GROUND' and not mode.startswith('OFFBOARD'), \
        (armed, mode, landed)
