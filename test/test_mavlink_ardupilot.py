"""Flights from the ground and back (take-off, the thesis references in the attitude mode, hold,
LAND, disarm on the ground): `fly_external` (the `fo-control fly --connect` sequence) and
`fo-control up --connect --fly` (the ROS path: node processes, real DDS). Against the built-in
vehicle (ardupilot flavour) always, and against real ArduCopter SITL when ARDUPILOT_SITL points to
its binary (built with sim/ardupilot_sitl.sh, started through `sim/ardupilot_sitl.sh run`). Real
UDP on 127.0.0.1, free ports. Waits are for events, with generous hang guards only."""
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time

os.environ['MAVLINK20'] = '1'

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from fo_control_ros.control import load_params, make_controller  # noqa: E402
from fo_control_ros.mavlink.external import fly_external, format_summary  # noqa: E402
from fo_control_ros.mavlink.netutil import free_udp_port  # noqa: E402
from fo_control_ros.mavlink.vehicle import SitlVehicle, VehicleConfig  # noqa: E402
from fo_control_ros.paths import share_path  # noqa: E402
from fo_control_ros.simulation.scenario import load_scenario  # noqa: E402

RATE = 250.0
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SITL_BINARY = os.environ.get('ARDUPILOT_SITL', '')
needs_sitl = pytest.mark.skipif(
    not SITL_BINARY,
    reason='ARDUPILOT_SITL not set: export ARDUPILOT_SITL=/path/to/arducopter (build: '
           'ARDUPILOT_SRC=... SITL_OPT=-O1 sim/ardupilot_sitl.sh build, see its header)')
FLIGHT_S = float(os.environ.get('ARDUPILOT_FLIGHT_S', '20'))
HANG_GUARD_S = 1800.0     # a hung flight fails instead of blocking the suite; never a timing bound


def _controller():
    return make_controller('asc', load_params('asc', share_path('config', 'body_rate.yaml')),
                           dt=1.0 / RATE)


def _env():
    e = dict(os.environ)
    e['PYTHONPATH'] = ROOT + (os.pathsep + e['PYTHONPATH'] if e.get('PYTHONPATH') else '')
    e.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return e


def _stop(proc, sig=signal.SIGINT, group=False):
    try:
        os.killpg(proc.pid, sig) if group else proc.send_signal(sig)
        proc.wait(timeout=30)
    except (subprocess.TimeoutExpired, ProcessLookupError):
        proc.kill()
        proc.wait()


@pytest.fixture
def arducopter(tmp_path):
    """ArduCopter SITL through sim/ardupilot_sitl.sh run PORT; yields the port it sends to."""
    src = os.environ.get('ARDUPILOT_SRC') or os.path.abspath(
        os.path.join(os.path.dirname(SITL_BINARY), '..', '..', '..'))
    defaults = os.path.join(src, 'Tools', 'autotest', 'default_params', 'copter.parm')
    assert os.path.isfile(defaults), f'copter.parm not found under {src}: set ARDUPILOT_SRC'
    port = free_udp_port()
    work = tempfile.mkdtemp(prefix='arducopter-', dir=tmp_path)
    env = dict(os.environ, ARDUPILOT_SRC=src, ARDUPILOT_SITL=SITL_BINARY, SITL_DIR=work)
    proc = subprocess.Popen([os.path.join(ROOT, 'sim', 'ardupilot_sitl.sh'), 'run', str(port)],
                            env=env, stdout=open(tmp_path / 'arducopter.log', 'w'),
                            stderr=subprocess.STDOUT)
    try:
        yield port
    finally:
        _stop(proc, signal.SIGTERM)


def _assert_from_ground_and_back(s, duration, rms_rp, rms_yaw):
    """The flight flew the whole attitude phase in the air and ended landed and disarmed."""
    assert s['disarmed_on_ground'] and not s['disengaged'], s
    assert s['end_state']['landed_state'] in ('ON_GROUND', 'unknown') \
        and s['end_state']['armed'] in (False, '0'), s['end_state']
    assert s['flown_s'] >= duration - 0.1, s['flown_s']
    assert max(s['max_abs_roll_pitch_rad']) < 0.8, s['max_abs_roll_pitch_rad']    # no flip
    assert max(s['rms_rad'][:2]) < rms_rp and s['rms_rad'][2] < rms_yaw, s['rms_rad']


def test_external_sequence_against_builtin_vehicle_ardupilot_flavour():
    scenario = load_scenario('thesis_tracking').with_duration(8.0)
    port = free_udp_port()
    plant = scenario.build_plant()
    v = SitlVehicle(plant,
                    VehicleConfig(flavour='ardupilot', remotes=[('127.0.0.1', port)])).start()
    logs = []
    try:
        res, s = fly_external(f'udpin:127.0.0.1:{port}', 'ardupilot', scenario, _controller(),
                              rate=RATE, hover_time=0.5, log=logs.append)
    finally:
        v.stop()
    print(format_summary(s))
    events = [e for _, e in v.events]
    # The sequence, in order: GUIDED, armed, take-off, GUIDED_NOGPS, GUIDED (hold), LAND, on the
    # ground.
    order = ['mode GUIDED', 'armed', 'takeoff', 'mode GUIDED_NOGPS', 'mode GUIDED', 'mode LAND',
             'landed: disarmed']
    pos = 0
    for e in events:
        if pos < len(order) and e.startswith(order[pos]):
            pos += 1
    assert pos == len(order), events
    assert 'disarmed' not in [e for e in events[:events.index('mode LAND: landing')]], events
    assert s['disarmed_on_ground'] and not s['disengaged'] and s['ground_contacts_attitude'] == 0
    assert s['on_ground_samples_airborne'] == 0
    assert s['samples'] >= 0.9 * 8.0 * RATE and abs(res.t[0]) < 1e-9
    assert s['rms_total_rad'] < 0.05 and s['max_tilt_rad'] < 0.6
    # the built-in vehicle has no position model: LOCAL_POSITION_NED refused, no altitude hold
    assert any('optional streams refused' in m and 'LOCAL_POSITION_NED' in m for m in logs), logs
    assert np.all(np.isfinite(res.angles))


def _wait_text(path, text, proc):
    end = time.monotonic() + 600                     # hang guard
    while text not in path.read_text():
        assert proc.poll() is None, path.read_text()
        assert time.monotonic() < end, f'{text!r}: hang guard'
        time.sleep(0.1)


def _up_fly(port, tmp_path, duration, kill_controller=False, sigint=False):
    """`fo-control up --connect udpin:127.0.0.1:PORT --flavour ardupilot --fly`; its summary.
    With kill_controller, the controller node is killed (SIGKILL) 2 s into the attitude phase;
    with sigint, `up` gets SIGINT there."""
    logs = tmp_path / 'logs'
    out = tmp_path / 'up.log'
    up = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.cli', 'up', '--connect',
                           f'udpin:127.0.0.1:{port}', '--flavour', 'ardupilot', '--fly',
                           '--duration', str(duration), '--log-dir', str(logs)], env=_env(),
                          start_new_session=True, stdout=open(out, 'w'),
                          stderr=subprocess.STDOUT)
    try:
        if kill_controller or sigint:
            _wait_text(out, 'offboard: ', up)
            time.sleep(2.0)
            if sigint:
                up.send_signal(signal.SIGINT)
            else:
                pid = int(re.search(r'controller \(pid (\d+)\)', out.read_text()).group(1))
                os.kill(pid, signal.SIGKILL)
        rc = up.wait(timeout=HANG_GUARD_S)
    finally:
        if up.poll() is None:
            _stop(up, group=True)
    out = (tmp_path / 'up.log').read_text()
    print(out)
    assert (logs / 'summary.json').is_file(), out
    s = json.loads((logs / 'summary.json').read_text())
    return rc, s, out


def test_up_fly_against_builtin_vehicle_ardupilot_flavour(tmp_path):
    """The ROS path from the ground and back: ~/takeoff, ~/offboard, references, ~/land."""
    vport, bport = free_udp_port(), free_udp_port()
    vehicle = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.cli', 'sitl', '--flavour',
                                'ardupilot', '--port', str(vport), '--remote',
                                f'127.0.0.1:{bport}', '--status', '0'], env=_env(),
                               stdout=open(tmp_path / 'sitl.log', 'w'), stderr=subprocess.STDOUT)
    try:
        rc, s, out = _up_fly(bport, tmp_path, 8.0)
    finally:
        _stop(vehicle)
    assert rc == 0, out
    assert 'mode GUIDED' in s['takeoff'] and 'take-off: 5 m' in s['takeoff'], s['takeoff']
    assert s['on_ground_states_airborne'] == 0
    # wall clock over DDS on a loaded machine: looser than the in-process flight
    _assert_from_ground_and_back(s, 8.0, 0.1, 0.1)
    assert 'landing in LAND' in s['land'] and 'disarmed' in s['land'], s['land']


@needs_sitl
def test_flight_against_arducopter_sitl_takeoff_references_land_disarm(arducopter):
    scenario = load_scenario('thesis_tracking').with_duration(FLIGHT_S)
    logs = []
    res, s = fly_external(f'udpin:127.0.0.1:{arducopter}', 'ardupilot', scenario, _controller(),
                          rate=RATE, takeoff_alt=5.0, log=logs.append)
    print('\n'.join(logs))
    print('ArduCopter SITL:', format_summary(s))
    print(json.dumps(s, indent=1))
    assert any("HIGHRES_IMU': 'DENIED'" in m for m in logs)      # optional: fell back
    assert s['accel_source'] in ('SCALED_IMU', 'RAW_IMU')
    assert s['ground_contacts_attitude'] == 0 and s['on_ground_samples_airborne'] == 0
    assert s['min_alt_airborne_m'] > 1.0                                # no ground hit
    _assert_from_ground_and_back(s, FLIGHT_S, 0.1, 0.5)
    assert s['end_state']['landed_state'] == 'ON_GROUND'


@needs_sitl
@pytest.mark.parametrize('algorithm,name', [('pid', 'ardupilot_body_rate_pid'),
                                            ('asc', 'ardupilot_body_rate'),
                                            ('dsac', 'ardupilot_body_rate_dsac')])
def test_the_arducopter_files_track_without_the_yaw_limit_cycle(arducopter, algorithm, name):
    """The files for ArduCopter's rate loop (yaw gain 1.5): on the thesis references no yaw limit
    cycle (the PX4-gain files measured 0.12-0.16 rad of yaw RMS and 0.017-0.032 rad of roll and
    pitch here; these 5e-4 .. 1e-3 rad of yaw, about 1e-4 rad of roll and pitch)."""
    from fo_control_ros.cli.mavlink import body_rate_params
    params = body_rate_params(algorithm, share_path('config', f'{name}.yaml'))
    ctrl = make_controller(algorithm, params, dt=1.0 / RATE)
    scenario = load_scenario('thesis_tracking').with_duration(FLIGHT_S)
    res, s = fly_external(f'udpin:127.0.0.1:{arducopter}', 'ardupilot', scenario, ctrl,
                          rate=RATE, takeoff_alt=5.0)
    print(name, 'ArduCopter SITL:', format_summary(s))
    _assert_from_ground_and_back(s, FLIGHT_S, 0.01, 0.02)
    assert s['min_alt_airborne_m'] > 1.0


@needs_sitl
def test_up_fly_against_arducopter_sitl_takeoff_references_land_disarm(arducopter, tmp_path):
    rc, s, out = _up_fly(arducopter, tmp_path, FLIGHT_S)
    assert rc == 0, out
    assert s['on_ground_states_airborne'] == 0
    assert s['min_alt_airborne_m'] > 1.0                                # no ground hit
    _assert_from_ground_and_back(s, FLIGHT_S, 0.1, 0.5)
    assert s['end_state']['landed_state'] == 'ON_GROUND'


@needs_sitl
@pytest.mark.parametrize('how', ['controller_killed', 'sigint'])
def test_up_fly_against_arducopter_sitl_controller_killed_or_ctrl_c_holds_then_lands(
        arducopter, tmp_path, how):
    rc, s, out = _up_fly(arducopter, tmp_path, 60.0, kill_controller=how == 'controller_killed',
                         sigint=how == 'sigint')
    assert rc == 1 and 'flight NOT as planned' in out and 'Traceback' not in out, out
    why = 'interrupted' if how == 'sigint' else 'node controller exited'
    assert why in s['disengaged'], s['disengaged']
    assert 'the bridge holds and lands' in s['disengaged'], s['disengaged']
    assert s['disarmed_on_ground'] and max(s['max_abs_roll_pitch_rad']) < 0.8, s
    assert s['end_state']['landed_state'] == 'ON_GROUND'


@needs_sitl
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_fly_connect_against_arducopter_sitl_signal_holds_then_lands(arducopter, tmp_path, sig):
    out = tmp_path / 'fly.log'
    fly = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.cli', 'fly', '--connect',
                            f'udpin:127.0.0.1:{arducopter}', '--flavour', 'ardupilot',
                            '--duration', '60', '--output', str(tmp_path / 'out')], env=_env(),
                           stdout=open(out, 'w'), stderr=subprocess.STDOUT)
    try:
        _wait_text(out, 'controller on', fly)
        time.sleep(2.0)
        fly.send_signal(sig)
        rc = fly.wait(HANG_GUARD_S)
    finally:
        if fly.poll() is None:
            fly.kill()
            fly.wait()
    text = out.read_text()
    print(text)
    after = text[text.index('controller on'):]
    assert 'interrupted in phase attitude' in after, text
    i_hold, i_land = after.find('holding in GUIDED'), after.find('landing in LAND')
    assert 0 <= i_hold < i_land, text
    assert 'vehicle on the ground and disarmed' in after and 'Traceback' not in text
    assert rc == 130 and 'flight NOT as planned' in text


def _put_in_the_air(port):
    """GUIDED, arm and NAV_TAKEOFF to 5 m, as a companion that died would have left ArduCopter;
    returns once it reports IN_AIR above 3 m."""
    from pymavlink.dialects.v20 import common as D

    from fo_control_ros.mavlink.bridge import BridgeConfig, BridgeCore, CommandFailed
    from fo_control_ros.mavlink.flight import hold_mode, set_mode_confirmed
    b = BridgeCore(BridgeConfig(connection=f'udpin:127.0.0.1:{port}', flavour='ardupilot',
                                output_mode='body_rate',
                                stream_rates={'SYS_STATUS': 5.0, 'EXTENDED_SYS_STATE': 5.0,
                                              'LOCAL_POSITION_NED': 10.0})).start()
    try:
        assert b.wait_heartbeat(120)
        b.request_streams()
        end = time.monotonic() + 300                   # hang guard
        while not b.armable:
            assert time.monotonic() < end, 'ArduCopter never armable'
            time.sleep(0.2)
        set_mode_confirmed(b, hold_mode('ardupilot'))
        while True:            # ArduCopter refuses arming for a while after the pre-arm bit
            try:
                if b.arm(True):
                    break
            except CommandFailed:
                pass
            assert time.monotonic() < end, 'ArduCopter refused to arm'
            time.sleep(1.0)
        assert b.command(D.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 5.0)) == D.MAV_RESULT_ACCEPTED
        while not (b.landed_state_name == 'IN_AIR' and (b.vertical.h or 0.0) > 3.0):
            assert time.monotonic() < end, 'ArduCopter did not climb'
            time.sleep(0.1)
    finally:
        b.close()


@needs_sitl
@pytest.mark.parametrize('choice', ['land', 'resume'])
def test_fly_connect_against_arducopter_sitl_started_while_airborne(arducopter, tmp_path, choice):
    _put_in_the_air(arducopter)
    r = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', 'fly', '--connect',
                        f'udpin:127.0.0.1:{arducopter}', '--flavour', 'ardupilot', '--airborne',
                        choice, '--duration', '8', '--output', str(tmp_path / 'out')],
                       env=_env(), capture_output=True, text=True, timeout=HANG_GUARD_S)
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
