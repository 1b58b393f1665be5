"""Restart semantics over real DDS, wall clock, nodes in separate processes:
- the controller SIGKILLed mid-flight: the plant falls back to zero torque after its command timeout
  (instead of holding the last torque); a restarted controller starts from the live state with a
  fresh adaptive state and tracks again;
- the plant SIGKILLed and restarted (from its initial state): the reference model restarts at the
  plant's t = 0 and the controller resets after the outage, so tracking recovers.
"""
import signal
import subprocess
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray

from fo_control_ros.nodes import common as c
from fo_control_ros.nodes.monitor import Monitor
from fo_control_ros.nodes.suite import Suite, SuiteOptions, node_command

RATE = 100.0   # the cheapest rate: the loop must keep up on a loaded 2-core machine


def _track(monitor, since):
    """Max |track_error| over the controller diagnostics received after `since` (monotonic)."""
    with monitor.lock:
        rows = [d for tr, lvl, msg, d, _ in monitor.diagnostics if tr > since and 'track_error.roll' in d]
    if not rows:
        return None
    return max(max(abs(d[f'track_error.{a}']) for a in c.AXES) for d in rows)


def test_controller_and_plant_restarts_recover(ros_context, tmp_path):
    monitor = Monitor('wall', name='fo_test_restart_monitor', context=ros_context, imu=False, torque=False)
    plant_diag = []
    lock = threading.Lock()

    def on_plant(msg):
        d = c.diagnostics_dict(msg, 'attitude_plant')   # /diagnostics carries the controller's too
        if d:
            with lock:
                plant_diag.append((time.monotonic(), msg.status[0].level[0], d))
    monitor.node.create_subscription(DiagnosticArray, c.TOPIC_DIAGNOSTICS, on_plant, c.RELIABLE_QOS)
    # PID: restart semantics are the hosts' (plant, reference, controller node), the same for every
    # law; an adaptive law restarted far from its reference on a starved machine is a robustness
    # question measured by benchmarks/fault_campaign.py, not asserted here.
    opts = SuiteOptions(mode='wall', rate=RATE, algorithm='pid', scenario='thesis_tracking',
                        overrides={'controller': {'input_timeout': 0.1},
                                   'attitude_plant': {'diagnostics_period': 0.2, 'command_timeout': 0.1}})
    suite = Suite(opts, log_dir=str(tmp_path / 'logs'))
    extra = []
    try:
        suite.start()
        assert monitor.wait_for(lambda m: any(d[3].get('steps', 0) > 6 * RATE for d in m.diagnostics), 90)
        before = _track(monitor, time.monotonic() - 1.0)
        # -- controller killed: zero torque at the plant after its command timeout
        suite.procs['controller'].send_signal(signal.SIGKILL)
        killed = time.monotonic()
        time.sleep(1.0)
        with lock:
            timeouts = [d for tr, lvl, d in plant_diag if tr > killed and d.get('command_timeout.active') == 1.0]
        assert timeouts, 'the plant kept applying the dead controller\'s last torque'
        ctrl = subprocess.Popen(node_command('controller', opts, str(tmp_path)), env=suite.env,
                                stdout=open(tmp_path / 'controller2.log', 'w'), stderr=subprocess.STDOUT)
        extra.append(ctrl)
        back = time.monotonic()
        assert monitor.wait_for(lambda m: any(tr > back and d.get('steps', 0) > 5 * RATE
                                              for tr, lvl, msg, d, _ in m.diagnostics), 90)
        after_ctrl = _track(monitor, time.monotonic() - 1.0)
        # -- plant killed and restarted from its initial state: reference realigns, controller resets
        suite.procs['attitude_plant'].send_signal(signal.SIGKILL)
        time.sleep(1.0)
        plant = subprocess.Popen(node_command('attitude_plant', opts, str(tmp_path)), env=suite.env,
                                 stdout=open(tmp_path / 'plant2.log', 'w'), stderr=subprocess.STDOUT)
        extra.append(plant)
        back2 = time.monotonic()
        assert monitor.wait_for(lambda m: any(tr > back2 and d.get('resets', 0) >= 1 and d.get('steps', 0)
                                              for tr, lvl, msg, d, _ in m.diagnostics), 60)
        reset_at = min(tr for tr, lvl, msg, d, _ in monitor.diagnostics if tr > back2 and d.get('resets', 0) >= 1)
        time.sleep(5.0)
        after_plant = _track(monitor, time.monotonic() - 1.0)
        print(f'max |track error| over 1 s: before {before:.3g} rad, 5 s after a controller restart '
              f'{after_ctrl:.3g} rad, 5 s after a plant restart {after_plant:.3g} rad')
        assert after_ctrl < 0.05 and after_plant < 0.05, (before, after_ctrl, after_plant)
        assert reset_at > back2
    finally:
        for p in extra:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()
        suite.stop()
        monitor.close()
    ref_log = (tmp_path / 'logs' / 'reference_model.log').read_text()
    assert 'reference restarted at its t = 0' in ref_log, ref_log
