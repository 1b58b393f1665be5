"""Lockstep sim time over real DDS, nodes in separate processes: the ROS run equals the offline runner."""
import numpy as np

from fo_control_ros.control import make_controller
from fo_control_ros.nodes.monitor import Monitor
from fo_control_ros.nodes.suite import MONITOR_AS_RECORDER, Suite, SuiteOptions
from fo_control_ros.simulation.metrics import compute_metrics
from fo_control_ros.simulation.runner import run
from fo_control_ros.simulation.scenario import load_scenario

DURATION = 10.0


def test_lockstep_thesis_case_equals_offline_runner(ros_context, tmp_path):
    _lockstep_equals_offline(ros_context, tmp_path, DURATION, t_from=5.0, joined_by=2500,
                             rms_below=5e-3)


def test_lockstep_short_run_equals_offline_runner(ros_context, tmp_path):
    # the same contract on 2 s (the fast tier's copy): every step compared; ASC's RMS after 1 s is
    # 0.018 rad offline (the 0.3 rad references untracked would leave some 0.2)
    _lockstep_equals_offline(ros_context, tmp_path, 2.0, t_from=1.0, joined_by=1000,
                             rms_below=0.03)


def _lockstep_equals_offline(ros_context, tmp_path, duration, t_from, joined_by, rms_below):
    monitor = Monitor('lockstep', name='fo_test_monitor', context=ros_context)
    # The plant starts stepping once the monitor listens too (controller + reference + monitor).
    suite = Suite(SuiteOptions(mode='lockstep', duration=duration, algorithm='asc', scenario='thesis_tracking',
                               overrides=MONITOR_AS_RECORDER),
                  log_dir=str(tmp_path / 'logs'))
    try:
        suite.start()
        ended = suite.wait_any(timeout=240)
    finally:
        codes = suite.stop()
        monitor.close()
    logs = {p.name: p.read_text() for p in (tmp_path / 'logs').iterdir()}
    assert ended == ('attitude_plant', 0), (ended, codes, logs)
    assert all(c in (0, -2) for c in codes.values()), (codes, logs)

    ros = monitor.to_result(name='ros', t0_ns=0)
    scenario = load_scenario('thesis_tracking').with_duration(duration)
    offline = run(scenario, make_controller('asc', None, scenario.dt))
    n = scenario.n_steps
    k = np.round(ros.t / scenario.dt).astype(int)
    # Every step from the monitor's first complete one on reached it (reliable lockstep streams); the
    # first ones may have gone out before its subscription to the controller's torque was matched.
    assert k.min() < joined_by, f'monitor joined late: first complete step {k.min()}'
    assert set(range(k.min(), n)) == set(k.tolist()), f'{n - k.min() - len(k)} steps missing'
    assert k.max() == n - 1
    # Step by step: the same angles, reference, model input and torque as the offline run.
    np.testing.assert_allclose(ros.angles, offline.angles[k], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ros.x_m, offline.x_m[k], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ros.u_m, offline.u_m[k], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ros.u, offline.u[k], rtol=0, atol=1e-9)
    # The headline metric: RMS tracking error after t_from within 1e-6 rad of the offline run.
    m_ros, m_off = compute_metrics(ros, t_from=t_from), compute_metrics(offline, t_from=t_from)
    assert m_ros['samples'] == m_off['samples'] == n - round(t_from / scenario.dt)
    assert np.all(np.abs(m_ros['rms'] - m_off['rms']) <= 1e-6), (m_ros['rms'], m_off['rms'])
    assert np.all(m_off['rms'] < rms_below)  # and it is a tracking run, not two identical failures
    print('lockstep RMS', m_ros['rms'], 'offline RMS', m_off['rms'])
