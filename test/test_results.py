"""One result type, one RMS, one offline loop and one dead-zone host wrapper for every host."""
import numpy as np
import pytest

from fo_control_ros.control import make_controller
from fo_control_ros.mavlink.flight import FlightResult, ControllerHost, run_offline
from fo_control_ros.simulation.metrics import compute_metrics, tracking_rms
from fo_control_ros.simulation.runner import RunResult, run
from fo_control_ros.simulation.scenario import load_scenario

FIELDS = ('t', 'angles', 'y_rate', 'x_m', 'u_m', 'u', 'true_angles', 'body_rates', 'applied_torque')


def test_mavlink_offline_twin_is_the_offline_runner_at_the_plant_rate():
    """Same step count, step order, reference order and host wrapper: identical arrays (before,
    run_offline flew one extra step and used its own loop)."""
    sc = load_scenario('robustness_compensated').with_duration(1.0)
    a = run(sc, make_controller('asc', None, sc.dt))
    b = run_offline(sc, make_controller('asc', None, sc.dt), 'torque', 1.0 / sc.dt)
    assert isinstance(b, RunResult) and len(b.t) == sc.n_steps
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert 'dz_inv.roll' in b.diagnostics       # the scenario's dead-zone inverse was applied
    np.testing.assert_array_equal(a.diagnostics['dz_inv.roll'], b.diagnostics['dz_inv.roll'])


def test_held_control_rate_uses_the_scenario_reference_at_the_control_step():
    sc = load_scenario('thesis_tracking').with_duration(2.0)
    r = run_offline(sc, make_controller('asc', dt=1 / 250), 'torque', 250.0)
    assert len(r.t) == 500 and r.t[1] == pytest.approx(0.004)
    ref = sc.build_reference(0.004)
    for k in range(500):                  # x_m(t_k) before the model steps with u_m(t_k)
        np.testing.assert_array_equal(r.x_m[k], ref.x_m)
        np.testing.assert_array_equal(r.u_m[k], sc.setpoint(r.t[k]))
        ref.step(r.u_m[k])
    with pytest.raises(ValueError, match='must divide'):
        run_offline(sc, make_controller('asc', dt=1 / 300), 'torque', 300.0)


def test_flight_result_is_a_run_result_and_there_is_one_rms():
    sc = load_scenario('thesis_tracking').with_duration(6.0)
    r = run(sc, make_controller('pid', None, sc.dt))
    per_axis, total = tracking_rms(r, 5.0)
    np.testing.assert_array_equal(per_axis, compute_metrics(r, 5.0)['rms'])
    sel = r.t >= 5.0 - 1e-9
    assert total == pytest.approx(np.sqrt(np.mean(r.error[sel] ** 2)), rel=1e-15)
    assert r.rms_error(5.0) == total
    fr = FlightResult(r.t, r.angles, r.y_rate, r.x_m, r.u_m, r.u, diagnostics=r.diagnostics,
                      latency=np.full(len(r.t), 1e-3))
    assert isinstance(fr, RunResult) and fr.to_run_result('x') is fr and fr.scenario == 'x'
    assert fr.meta['latency_p50_s'] == pytest.approx(1e-3)
    # measured angles here (no true state in a flight): the same function, the same number
    assert fr.rms_error(5.0) == pytest.approx(tracking_rms(
        RunResult(r.t, r.angles, r.y_rate, r.x_m, r.u_m, r.u), 5.0)[1], rel=0)


def test_empty_flight_result_has_the_run_result_shapes():
    host = ControllerHost(None, None, None, None, 1.0, 0.001)
    fr = host.result()
    assert fr.angles.shape == (0, 3) and fr.x_m.shape == (0, 6) and fr.t.shape == (0,)


def test_body_rate_mode_refuses_a_torque_dead_zone_inverse():
    sc = load_scenario('robustness_compensated').with_duration(0.1)
    with pytest.raises(ValueError, match='dead-zone inverse'):
        run_offline(sc, make_controller('asc', dt=1 / 250), 'body_rate', 250.0)


def test_lockstep_controller_node_applies_the_scenario_dead_zone_inverse(ros_context, tmp_path):
    """The controller node wraps the controller as the offline runner does (before: not at all)."""
    from fo_control_ros.nodes.monitor import Monitor
    from fo_control_ros.nodes.suite import MONITOR_AS_RECORDER, Suite, SuiteOptions
    duration = 1.0
    monitor = Monitor('lockstep', name='fo_test_dz_monitor', context=ros_context)
    suite = Suite(SuiteOptions(mode='lockstep', duration=duration, algorithm='asc',
                               scenario='robustness_compensated',
                               overrides=MONITOR_AS_RECORDER),
                  log_dir=str(tmp_path / 'logs'))
    try:
        suite.start()
        ended = suite.wait_any(timeout=240)
    finally:
        suite.stop()
        monitor.close()
    assert ended == ('attitude_plant', 0), ended
    ros = monitor.to_result(t0_ns=0)
    sc = load_scenario('robustness_compensated').with_duration(duration)
    off = run(sc, make_controller('asc', None, sc.dt))
    k = np.round(ros.t / sc.dt).astype(int)
    # the monitor may join late on a busy machine (its torque subscription matched after the start):
    # every step it saw counts, and it saw the last ones
    assert len(k) > 0 and k.max() == sc.n_steps - 1
    np.testing.assert_allclose(ros.u, off.u[k], rtol=0, atol=1e-9)
    assert 'dz_inv.roll' in ros.diagnostics
