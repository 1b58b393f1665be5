"""Flights through `fly_external` (the `fo-control fly --connect` sequence): against the built-in
vehicle (ardupilot flavour) always, and against real ArduCopter SITL when ARDUPILOT_SITL points to
its binary (built with sim/ardupilot_sitl.sh). Real UDP on 127.0.0.1, free ports."""
import os
import subprocess
import tempfile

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


def _controller():
    return make_controller('asc', load_params('asc', share_path('config', 'body_rate.yaml')), dt=1.0 / RATE)


def test_external_sequence_against_builtin_vehicle_ardupilot_flavour():
    scenario = load_scenario('thesis_tracking').with_duration(8.0)
    port = free_udp_port()
    plant = scenario.build_plant()
    v = SitlVehicle(plant, VehicleConfig(flavour='ardupilot', remotes=[('127.0.0.1', port)])).start()
    logs = []
    try:
        res, s = fly_external(f'udpin:127.0.0.1:{port}', 'ardupilot', scenario, _controller(), rate=RATE,
                              hover_time=0.5, log=logs.append)
    finally:
        v.stop()
    print(format_summary(s))
    events = [e for _, e in v.events]
    # The sequence, in order: GUIDED, armed, take-off, GUIDED_NOGPS, GUIDED (hold), LAND, on the ground.
    order = ['mode GUIDED', 'armed', 'takeoff', 'mode GUIDED_NOGPS', 'mode GUIDED', 'mode LAND', 'landed: disarmed']
    pos = 0
    for e in events:
        if pos < len(order) and e.startswith(order[pos]):
            pos += 1
    assert pos == len(order), events
    assert 'disarmed' not in [e for e in events[:events.index('mode LAND: landing')]], events
    assert s['disarmed_on_ground'] and not s['disengaged'] and s['ground_contacts_attitude'] == 0
    assert s['samples'] >= 0.9 * 8.0 * RATE and abs(res.t[0]) < 1e-9
    assert s['rms_total_rad'] < 0.05 and s['max_tilt_rad'] < 0.6
    assert any('optional streams refused' in m and 'GLOBAL_POSITION_INT' in m for m in logs), logs
    assert np.all(np.isfinite(res.angles))


@pytest.mark.skipif(not os.environ.get('ARDUPILOT_SITL'),
                    reason='ARDUPILOT_SITL not set: export ARDUPILOT_SITL=/path/to/arducopter '
                           '(build: ARDUPILOT_SRC=... sim/ardupilot_sitl.sh build)')
def test_flight_against_arducopter_sitl_takeoff_references_land_disarm():
    binary = os.environ['ARDUPILOT_SITL']
    src = os.environ.get('ARDUPILOT_SRC') or os.path.abspath(os.path.join(os.path.dirname(binary), '..', '..', '..'))
    defaults = os.path.join(src, 'Tools', 'autotest', 'default_params', 'copter.parm')
    assert os.path.isfile(defaults), f'copter.parm not found under {src}: set ARDUPILOT_SRC'
    scenario = load_scenario('thesis_tracking').with_duration(float(os.environ.get('ARDUPILOT_FLIGHT_S', '20')))
    port = free_udp_port()
    work = tempfile.mkdtemp(prefix='arducopter-')
    proc = subprocess.Popen([binary, '--model', '+', '--speedup', '1', '--defaults', defaults, '-I0', '--wipe',
                             '--serial0', f'udpclient:127.0.0.1:{port}'], cwd=work,
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    logs = []
    try:
        res, s = fly_external(f'udpin:127.0.0.1:{port}', 'ardupilot', scenario, _controller(), rate=RATE,
                              takeoff_alt=5.0, log=logs.append)
    finally:
        proc.terminate()
        proc.wait(10)
    print('\n'.join(logs))
    print('ArduCopter SITL:', format_summary(s))
    assert any("HIGHRES_IMU': 'DENIED'" in m for m in logs)      # optional: fell back
    assert s['accel_source'] in ('SCALED_IMU', 'RAW_IMU')
    assert s['disarmed_on_ground'] and not s['disengaged']
    assert s['ground_contacts_attitude'] == 0 and s['min_alt_attitude_m'] > 1.0    # no ground hit
    assert s['max_tilt_rad'] < 1.0                                                  # no flip
    assert s['flown_s'] >= scenario.duration - 0.1
    # Measured 0.023 / 0.024 / 0.18 rad (yaw clip 0.5 rad/s, docs/mavlink.md); bounds with margin.
    assert max(s['rms_rad'][:2]) < 0.1 and s['rms_rad'][2] < 0.5, s['rms_rad']
