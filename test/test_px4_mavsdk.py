"""MAVSDK's own example flows against the built-in vehicle (px4 flavour), as they are written for
PX4: takeoff and land, offboard attitude (one setpoint, start, then stream), mission upload and
download with a speed item, parameters. MAVSDK (the wheel with its embedded C++ core) over real
UDP on 127.0.0.1. Every wait is on vehicle or telemetry state, never on elapsed time."""
import math
import os
import time

os.environ['MAVLINK20'] = '1'

import pytest  # noqa: E402

from fo_control_ros.mavlink import link  # noqa: E402
from fo_control_ros.mavlink.netutil import free_udp_port  # noqa: E402
from fo_control_ros.mavlink.vehicle import HOME, SitlVehicle, VehicleConfig  # noqa: E402
from fo_control_ros.simulation.scenario import load_scenario  # noqa: E402

mavsdk = pytest.importorskip('mavsdk', reason='mavsdk (>= 4, embedded C++ core) not installed')
HANG_GUARD_S = 120.0


def _until(cond, what):
    t_end = time.monotonic() + HANG_GUARD_S     # a hang guard, never a timing bound
    while not cond():
        assert time.monotonic() < t_end, f'{what}: not reached'
        time.sleep(0.02)


@pytest.fixture
def system():
    port = free_udp_port()
    plant = load_scenario('thesis_tracking').build_plant()
    v = SitlVehicle(plant, VehicleConfig(remotes=[('127.0.0.1', port)])).start()
    m = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(
        mavsdk.ComponentType.GROUND_STATION))
    try:
        assert int(m.add_any_connection(f'udpin://127.0.0.1:{port}')) == 0
        s = m.first_autopilot(30.0)
        assert s is not None and s.is_connected()
        yield s, v
    finally:
        m.destroy()
        v.stop()


def test_mavsdk_takeoff_offboard_attitude_land_and_params(system):
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.offboard import Attitude, Offboard
    from mavsdk.plugins.param import Param
    from mavsdk.plugins.telemetry import Telemetry
    s, v = system
    tel, action, off, param = Telemetry(s), Action(s), Offboard(s), Param(s)
    _until(lambda: tel.health().is_armable, 'armable (pre-arm bit in the health word)')
    assert param.get_param_float('MIS_TAKEOFF_ALT') == pytest.approx(2.5)
    param.set_param_float('MIS_TAKEOFF_ALT', 3.0)
    assert action.get_takeoff_altitude() == pytest.approx(3.0)
    assert param.get_param_int('MAV_SYS_ID') == 1              # INT32, byte-wise
    action.arm()
    action.takeoff()
    _until(lambda: tel.in_air(), 'in the air')
    # GLOBAL_POSITION_INT: at home, at the take-off altitude
    _until(lambda: tel.position().relative_altitude_m > 2.9, 'altitude reported')
    pos = tel.position()
    assert pos.latitude_deg == pytest.approx(HOME[0], abs=1e-6)
    assert pos.relative_altitude_m == pytest.approx(3.0, abs=0.01)
    # the offboard example: one setpoint, start (MAVSDK streams it), then new setpoints
    off.set_attitude(Attitude(0.0, 0.0, 0.0, 0.5))
    off.start()
    assert link.is_offboard('px4', v.custom_mode)
    off.set_attitude(Attitude(10.0, 0.0, 0.0, 0.5))            # deg
    _until(lambda: abs(v.state()['angles'][0] - math.radians(10.0)) < 0.01, 'roll 10 deg')
    off.stop()
    assert not link.is_offboard('px4', v.custom_mode)
    action.land()
    _until(lambda: not tel.armed(), 'landed and disarmed')
    assert not tel.in_air() and v.counters['bad_datagrams'] == 0
    assert v.counters['setpoints_attitude'] > 0


def test_mavsdk_mission_with_a_speed_item_uploads_and_downloads(system):
    from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan
    s, v = system
    mission = Mission(s)

    def item(dlat, speed):
        return MissionItem(HOME[0] + dlat, HOME[1], 10.0, speed, True, math.nan, math.nan,
                           MissionItem.CameraAction.NONE, math.nan, math.nan, math.nan,
                           math.nan, math.nan, MissionItem.VehicleAction.NONE)
    plan = MissionPlan([item(1e-4, 5.0), item(2e-4, 2.0), item(3e-4, 2.0)])
    mission.upload_mission(plan)
    # MAVSDK sends a DO_CHANGE_SPEED item per speed change, with z = NaN (unused)
    assert v.counters['nan_unused'] > 0 and v.counters['mission_errors'] == 0
    got = mission.download_mission()
    assert len(got.mission_items) == 3
    for a, b in zip(plan.mission_items, got.mission_items):
        assert b.latitude_deg == pytest.approx(a.latitude_deg, abs=1e-7)
        assert b.relative_altitude_m == pytest.approx(10.0)
        assert b.speed_m_s == pytest.approx(a.speed_m_s)
    assert v.counters['bad_datagrams'] == 0
