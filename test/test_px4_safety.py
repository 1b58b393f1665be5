"""A companion that never strands a vehicle, `fo-control fly --connect` against the built-in vehicle
(px4 flavour, in this process) as a real process with real signals over UDP on 127.0.0.1:
Ctrl-C / SIGTERM mid-phase hand the vehicle to AUTO.LOITER and land it; a vehicle found in the
air is landed or taken over (--airborne); parameter files that cannot fly body rates are refused
in one line. Waits are for vehicle state, with hang guards only."""
import os
import signal
import subprocess
import sys
import time

os.environ['MAVLINK20'] = '1'

import pytest  # noqa: E402

from fo_control_ros.mavlink import link  # noqa: E402
from fo_control_ros.mavlink.bridge import BridgeConfig, BridgeCore  # noqa: E402
from fo_control_ros.mavlink.netutil import free_udp_port  # noqa: E402
from fo_control_ros.mavlink.vehicle import SitlVehicle, VehicleConfig  # noqa: E402
from fo_control_ros.simulation.scenario import load_scenario  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HANG_GUARD_S = 600.0
D = link.dialect('px4')


def _env():
    e = dict(os.environ)
    e['PYTHONPATH'] = ROOT + (os.pathsep + e['PYTHONPATH'] if e.get('PYTHONPATH') else '')
    return e


def _wait(cond, what, timeout=HANG_GUARD_S):
    t_end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < t_end, f'{what}: hang guard'
        time.sleep(0.02)


def _vehicle(port):
    plant = load_scenario('thesis_tracking').build_plant()
    return SitlVehicle(plant, VehicleConfig(remotes=[('127.0.0.1', port)])).start()


def _fly(port, tmp_path, *extra, duration=60.0):
    out = open(tmp_path / 'fly.log', 'w')
    return subprocess.Popen([sys.executable, '-m', 'fo_control_ros.cli', 'fly', '--connect',
                             f'udpin:127.0.0.1:{port}', '--flavour', 'px4', '--duration',
                             str(duration), '--output', str(tmp_path / 'out'), *extra],
                            env=_env(), stdout=out, stderr=subprocess.STDOUT)


def _events_after(v, n):
    return [e for _, e in v.events[n:]]


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signal_mid_phase_holds_in_auto_loiter_then_lands(tmp_path, sig):
    port = free_udp_port()
    v = _vehicle(port)
    fly = _fly(port, tmp_path)
    try:
        # in the attitude phase: OFFBOARD, armed, the controller's rates arriving
        _wait(lambda: v.state()['offboard'] and v.armed and v.counters['setpoints_rate'] > 500,
              'attitude phase')
        n = len(v.events)
        fly.send_signal(sig)
        rc = fly.wait(HANG_GUARD_S)
    finally:
        if fly.poll() is None:
            fly.kill()
        v.stop()
    out = (tmp_path / 'fly.log').read_text()
    print(out)
    after = _events_after(v, n)
    modes = [e for e in after if e.startswith('mode ')]
    # the first thing after the signal is the autopilot's hold, then the landing, disarmed
    assert modes[:2] == ['mode AUTO.LOITER', 'mode AUTO.LAND: landing'], after
    assert 'landed: disarmed' in after and not v.armed
    assert rc == 130, out
    assert 'interrupted in phase attitude' in out and 'flight NOT as planned' in out
    assert 'Traceback' not in out


def _put_in_the_air(port):
    """Arm and take off the vehicle as a previous companion run would have left it."""
    b = BridgeCore(BridgeConfig(connection=f'udpin:127.0.0.1:{port}', flavour='px4',
                                output_mode='body_rate')).start()
    try:
        assert b.wait_heartbeat(60)
        b.arm(True)
        assert b.command(D.MAV_CMD_NAV_TAKEOFF, (0,) * 7) == D.MAV_RESULT_ACCEPTED
    finally:
        b.close()


@pytest.mark.parametrize('choice', ['land', 'resume'])
def test_started_while_airborne_lands_or_takes_over_without_a_take_off(tmp_path, choice):
    port = free_udp_port()
    v = _vehicle(port)
    try:
        _put_in_the_air(port)
        _wait(lambda: v.armed, 'armed')
        n = len(v.events)
        fly = _fly(port, tmp_path, '--airborne', choice, duration=4.0)
        rc = fly.wait(HANG_GUARD_S)
    finally:
        v.stop()
    out = (tmp_path / 'fly.log').read_text()
    print(out)
    after = _events_after(v, n)
    assert 'vehicle armed in the air at start' in out
    assert not any(e.startswith('takeoff') or e == 'armed' for e in after), after
    assert after[-1] == 'landed: disarmed' and not v.armed, after
    if choice == 'land':
        assert rc == 1 and 'landed without flying (--airborne land)' in out, out
        assert not any('OFFBOARD' in e for e in after), after
    else:
        assert rc == 0 and 'flight: as planned' in out, out
        assert 'mode OFFBOARD' in after, after


def _cli(*args):
    r = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', *args], env=_env(),
                       capture_output=True, text=True, timeout=300)
    return r.returncode, r.stdout + r.stderr


def test_parameter_files_that_cannot_fly_body_rates_are_refused_in_one_line():
    url = 'udpin:127.0.0.1:9'
    rc, out = _cli('fly', '--connect', url, '--algorithm', 'pid', '--params-file',
                   os.path.join(ROOT, 'config', 'pid.yaml'))
    assert rc == 1 and out.count('\n') == 1, out
    assert 'pid.yaml: its outputs are torques (scaling: vehicle' in out
    rc, out = _cli('fly', '--connect', url, '--algorithm', 'dsac')
    assert rc == 1 and out.count('\n') == 1, out
    assert 'needs a body-rate parameter file for dsac' in out and '--params-file' in out
    rc, out = _cli('fly', '--connect', url, '--target-system', '300')
    assert rc == 1 and 'target_system: expected an integer in [1, 255], got 300' in out, out


def test_two_flights_in_a_row_on_one_vehicle_px4_flavour():
    """The whole fly --connect sequence twice on one vehicle: each ends disarmed on the ground in
    a mode the next can arm from."""
    from fo_control_ros.control import load_params, make_controller
    from fo_control_ros.mavlink.external import fly_external, verdict
    from fo_control_ros.paths import share_path
    scenario = load_scenario('thesis_tracking').with_duration(7.0)
    port = free_udp_port()
    v = _vehicle(port)
    try:
        for _ in range(2):
            ctl = make_controller('asc', load_params('asc', share_path('config',
                                                                        'body_rate.yaml')),
                                  dt=1 / 250.0)
            res, s = fly_external(f'udpin:127.0.0.1:{port}', 'px4', scenario, ctl,
                                  hover_time=0.5, log=lambda *_: None)
            assert verdict(s) == '', s
            assert s['samples'] >= 0.9 * 7.0 * 250 and s['rms_total_rad'] < 0.05, s
            assert s['bad_datagrams'] == 0 and not v.armed
            assert s['end_state']['mode'] in ('AUTO.LAND', 'AUTO.LOITER'), s['end_state']
    finally:
        v.stop()
    assert [e for _, e in v.events].count('landed: disarmed') == 2
