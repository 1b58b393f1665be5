"""Restart semantics.

Over real DDS, nodes in separate processes, wall clock (PID):
- the controller SIGKILLed mid-flight: the plant falls back to zero torque after its command timeout
  (instead of holding the last torque); a restarted controller starts from the live state with a
  fresh adaptive state and tracks again;
- the plant SIGKILLed and restarted (from its initial state): the reference model restarts at the
  plant's t = 0 and the controller resets after the outage, so tracking recovers.
In lockstep (ASC): the restarted controller joins at the live step and tracks again.
Waits are event-based and generous (a restarted process may take many seconds to come up on a
loaded machine, and the plant drifts meanwhile): each recovery is a tracking bound reached.

Offline (no ROS): the ASC restarted fresh far from its reference, with the torque at its limit,
recovers (its error integral does not wind up while the torque is saturated).
"""
import signal
import subprocess
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray

from fo_control_ros.nodes import common as c
from fo_control_ros.nodes.monitor import Monitor
from fo_control_ros.nodes.suite import Suite, SuiteOptions, node_command

RATE = 100.0   # the cheapest rate: the loop must keep up on a loaded 2-core machine
BOUND = 0.05   # rad: max |track error| over 1 s that counts as tracking again
WAIT = 120.0   # s: generous, a restart on a starved machine takes long


def _track(monitor, since):
    """Max |track_error| over the controller diagnostics received after `since` (monotonic)."""
    with monitor.lock:
        rows = [d for tr, lvl, msg, d, _ in monitor.diagnostics if tr > since and 'track_error.roll' in d]
    if not rows:
        return None
    return max(max(abs(d[f'track_error.{a}']) for a in c.AXES) for d in rows)


def _tracking_again(monitor, since, timeout=WAIT):
    """Wait until the controller, heard after `since` (monotonic), has tracked within BOUND over a
    whole second of control (RATE steps, counted by its own step counter: the same in wall clock and
    lockstep); that second's max |track error| (None: never)."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        with monitor.lock:
            rows = [d for tr, lvl, msg, d, _ in monitor.diagnostics if tr > since and 'track_error.roll' in d]
        if rows and rows[-1].get('steps', 0) - rows[0].get('steps', 0) >= RATE:
            last = [d for d in rows if d['steps'] >= rows[-1]['steps'] - RATE]
            worst = max(max(abs(d[f'track_error.{a}']) for a in c.AXES) for d in last)
            if worst < BOUND:
                return worst
        time.sleep(0.5)
    return None


def test_controller_and_plant_restarts_recover(ros_context, tmp_path, algorithm='pid'):
    # Wall clock: PID. How far the plant drifts before a restarted controller is up, and the loop's
    # delay on a starved machine, are the machine's (docs/safety.md), so the ASC's wall-clock
    # recovery is measured (benchmarks/fault_campaign.py), and asserted below in lockstep and offline.
    monitor = Monitor('wall', name='fo_test_restart_monitor', context=ros_context, imu=False, torque=False)
    plant_diag = []
    lock = threading.Lock()

    def on_plant(msg):
        d = c.diagnostics_dict(msg, 'attitude_plant')   # /diagnostics carries the controller's too
        if d:
            with lock:
                plant_diag.append((time.monotonic(), msg.status[0].level[0], d))
    monitor.node.create_subscription(DiagnosticArray, c.TOPIC_DIAGNOSTICS, on_plant, c.RELIABLE_QOS)
    opts = SuiteOptions(mode='wall', rate=RATE, algorithm=algorithm, scenario='thesis_tracking',
                        overrides={'controller': {'input_timeout': 0.1},
                                   'attitude_plant': {'diagnostics_period': 0.2, 'command_timeout': 0.1}})
    suite = Suite(opts, log_dir=str(tmp_path / 'logs'))
    extra = []
    try:
        suite.start()
        assert monitor.wait_for(lambda m: any(d[3].get('steps', 0) > 6 * RATE for d in m.diagnostics), WAIT)
        before = _tracking_again(monitor, 0.0)
        assert before is not None, f'{algorithm} does not track before any fault'
        # -- controller killed: zero torque at the plant after its command timeout
        suite.procs['controller'].send_signal(signal.SIGKILL)
        killed = time.monotonic()

        def timed_out():
            with lock:
                return any(tr > killed and d.get('command_timeout.active') == 1.0 for tr, lvl, d in plant_diag)
        assert monitor.wait_for(lambda m: timed_out(), WAIT), \
            'the plant kept applying the dead controller\'s last torque'
        ctrl = subprocess.Popen(node_command('controller', opts, str(tmp_path)), env=suite.env,
                                stdout=open(tmp_path / 'controller2.log', 'w'), stderr=subprocess.STDOUT)
        extra.append(ctrl)
        back = time.monotonic()
        after_ctrl = _tracking_again(monitor, back)
        assert after_ctrl is not None, f'{algorithm}: no tracking within {BOUND} rad after a controller restart'
        # -- plant killed and restarted from its initial state: reference realigns, controller resets
        suite.procs['attitude_plant'].send_signal(signal.SIGKILL)
        suite.procs['attitude_plant'].wait()
        plant = subprocess.Popen(node_command('attitude_plant', opts, str(tmp_path)), env=suite.env,
                                 stdout=open(tmp_path / 'plant2.log', 'w'), stderr=subprocess.STDOUT)
        extra.append(plant)
        back2 = time.monotonic()
        assert monitor.wait_for(lambda m: any(tr > back2 and d.get('resets', 0) >= 1 and d.get('steps', 0)
                                              for tr, lvl, msg, d, _ in m.diagnostics), WAIT)
        reset_at = min(tr for tr, lvl, msg, d, _ in monitor.diagnostics if tr > back2 and d.get('resets', 0) >= 1)
        after_plant = _tracking_again(monitor, reset_at)
        print(f'{algorithm}: max |track error| over 1 s: before {before:.3g} rad, after a controller restart '
              f'{after_ctrl}, after a plant restart {after_plant}')
        assert after_plant is not None, f'{algorithm}: no tracking within {BOUND} rad after a plant restart'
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


def test_asc_controller_restart_in_lockstep_recovers(ros_context, tmp_path):
    """Lockstep: the plant waits for the restarted ASC (no drift, no delay), re-publishing the step
    with /clock (the new controller's sim clock starts at 0 and would reject t_k as future), and
    the controller joins at the live step with a fresh adaptive state and tracks again."""
    monitor = Monitor('lockstep', name='fo_test_restart_ls_monitor', context=ros_context, imu=False,
                      torque=False)
    opts = SuiteOptions(mode='lockstep', rate=RATE, algorithm='asc', scenario='thesis_tracking')
    suite = Suite(opts, log_dir=str(tmp_path / 'logs'))
    extra = []
    try:
        suite.start()
        before = _tracking_again(monitor, 0.0)
        assert before is not None, 'asc does not track in lockstep before any fault'
        # beyond the 256 steps a controller without /clock accepts: the waiting plant must send it
        assert monitor.wait_for(lambda m: any(d[3].get('steps', 0) > 4 * RATE for d in m.diagnostics), WAIT)
        with monitor.lock:
            steps_before = max(d[3].get('steps', 0) for d in monitor.diagnostics)
        suite.procs['controller'].send_signal(signal.SIGKILL)
        suite.procs['controller'].wait()
        ctrl = subprocess.Popen(node_command('controller', opts, str(tmp_path)), env=suite.env,
                                stdout=open(tmp_path / 'controller2.log', 'w'), stderr=subprocess.STDOUT)
        extra.append(ctrl)
        back = time.monotonic()
        after = _tracking_again(monitor, back)
        with monitor.lock:
            fresh = [d for tr, lvl, msg, d, _ in monitor.diagnostics if tr > back and 'steps' in d]
        print(f'asc lockstep: max |track error| over 1 s before {before:.3g} rad, after a restart {after}')
        assert after is not None, f'asc: no tracking within {BOUND} rad after a controller restart'
        # a new controller (its own step count from 0) at the live step: the plant went on from
        # where it waited, not from t = 0
        assert fresh[0]['steps'] < steps_before <= round(fresh[0]['t'] * RATE)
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


class _Restarted:
    """A fresh controller (its time from 0) after `gap` s of zero torque from t = t1: what the loop
    sees when the controller process is killed and started again while the plant drifts."""

    def __init__(self, algorithm, dt, t1, gap):
        from fo_control_ros import control
        self._make = lambda: control.make_controller(algorithm, control.load_params(algorithm), dt)
        self.ctrl, self.t1, self.gap, self.t0 = self._make(), t1, gap, None

    def reset(self):
        self.ctrl.reset()

    def step(self, t, y, y_rate, x_m, u_m):
        if t < self.t1:
            return self.ctrl.step(t, y, y_rate, x_m, u_m)
        if t < self.t1 + self.gap:
            out = self.ctrl.step(t, y, y_rate, x_m, u_m)
            out.u = np.zeros(3)
            return out
        if self.t0 is None:
            self.t0, self.ctrl = t, self._make()
        return self.ctrl.step(t - self.t0, y, y_rate, x_m, u_m)


def test_asc_restarted_far_from_its_reference_recovers():
    """8 s of zero torque leave the vehicle 0.8, 1.2, 0.6 rad off its reference (roll, pitch, yaw);
    the fresh ASC (config/asc.yaml) drives the torques into their limits. Without conditional
    integration its error integral wound up there and yaw sat in a limit cycle 1.33 rad off (gains
    80-430); with the torque offset K_b integrating at the limit too, K_b reached its bound within
    0.1 s and the vehicle tumbled (yaw 270 rad off at 20 s). Now it comes back: within 0.02 rad
    after 19 s, 3e-3 rad after 19.5 s (PID: 4e-4 rad after 18 s). The file's kinematic map (stage
    body_torques) spends the small yaw torque on the pitch recovery's coupling first
    (-sin(roll) Jz/Jy u_pitch at 0.8 rad roll), so yaw comes back about a second after roll and
    pitch (without the map: 1e-3 rad after 17 s). The dead-zone inverse keeps its estimates while
    the axis is at its limit: updated there, they grew into a relay that held yaw 0.037 rad off
    after 19 s (now 2.8e-3 after 19 s, 4.8e-4 after 19.5 s)."""
    from fo_control_ros.simulation import runner
    from fo_control_ros.simulation.scenario import load_scenario
    sc = load_scenario('thesis_tracking')
    res = runner.run(sc, _Restarted('asc', 1 / 250, 6.0, 8.0), control_rate=250.0)
    e = np.abs(res.x_m[:, :3] - res.true_angles)
    assert e[(res.t > 13.0) & (res.t < 14.0)].max() > 1.0      # the restart really is far off
    assert np.asarray(res.diagnostics['sat.yaw'])[res.t > 14.0].max() == 1.0   # at the limit
    assert e[res.t > 19.0].max() < 0.03, e[res.t > 19.0].max(axis=0)
    assert e[res.t > 19.5].max() < 0.01, e[res.t > 19.5].max(axis=0)


def test_reference_model_restart_resumes_from_the_live_state(ros_context, tmp_path):
    """Wall clock, over DDS: the reference model SIGKILLed and restarted while the vehicle flies. The
    controller holds zero torque meanwhile (reference stale) and the vehicle drifts; the restarted
    model starts from the live attitude and rates on the plant's time, not from the scenario's
    reference of now, so the controller resumes without the drift as its error: tracking within
    the bound over the first second after the reference is back."""
    monitor = Monitor('wall', name='fo_test_restart_ref_monitor', context=ros_context, imu=False, torque=False)
    opts = SuiteOptions(mode='wall', rate=RATE, algorithm='pid', scenario='thesis_tracking',
                        overrides={'controller': {'input_timeout': 0.1},
                                   'attitude_plant': {'diagnostics_period': 0.2, 'command_timeout': 0.1}})
    suite = Suite(opts, log_dir=str(tmp_path / 'logs'))
    ref = None
    try:
        suite.start()
        assert monitor.wait_for(lambda m: any(d[3].get('steps', 0) > 6 * RATE for d in m.diagnostics), WAIT)
        assert _tracking_again(monitor, 0.0) is not None, 'pid does not track before any fault'
        suite.procs['reference_model'].send_signal(signal.SIGKILL)
        suite.procs['reference_model'].wait()
        killed = time.monotonic()
        # the controller fails safe: zero torque while the reference is stale
        assert monitor.wait_for(lambda m: any(tr > killed and d.get('failsafe.active') == 1.0
                                              for tr, lvl, msg, d, _ in m.diagnostics), WAIT)
        time.sleep(1.0)
        ref = subprocess.Popen(node_command('reference_model', opts, str(tmp_path)), env=suite.env,
                               stdout=open(tmp_path / 'reference2.log', 'w'), stderr=subprocess.STDOUT)
        back = time.monotonic()

        def resumed():
            return [tr for tr, lvl, msg, d, _ in monitor.diagnostics
                    if tr > back and d.get('failsafe.active') == 0.0 and 'track_error.roll' in d]
        assert monitor.wait_for(lambda m: resumed(), WAIT), 'control never resumed'
        first = resumed()[0]
        # the first second of control after the reference came back (RATE steps by the step counter)
        end = time.monotonic() + WAIT
        while time.monotonic() < end:
            with monitor.lock:
                rows = [d for tr, lvl, msg, d, _ in monitor.diagnostics if tr >= first and 'track_error.roll' in d]
            if rows and rows[-1]['steps'] - rows[0]['steps'] >= RATE:
                break
            time.sleep(0.2)
        worst = max(max(abs(d[f'track_error.{a}']) for a in c.AXES) for d in rows
                    if d['steps'] <= rows[0]['steps'] + RATE)
    finally:
        if ref is not None and ref.poll() is None:
            ref.send_signal(signal.SIGINT)
            try:
                ref.wait(timeout=20)
            except subprocess.TimeoutExpired:
                ref.kill()
        suite.stop()
        monitor.close()
    log = (tmp_path / 'reference2.log').read_text()
    print(f'pid: max |track error| over the first second after a reference model restart {worst:.3g} rad')
    assert worst < BOUND, f'{worst:.3g} rad: the controller resumed on the drift'
    assert 'reference restarted from the live attitude' in log, log


def test_recover_requests_are_answered_once_each_with_their_stamp(ros_context, tmp_path):
    """Wall clock, over DDS: the reference model answers every fo/reset 'recover' request with the
    request's stamp, its id: 'recover_skipped' within recover_after of its start (the scenario's
    initial state is right then), 'recovered' after it (restarted from the live attitude). A
    request sent again before its answer arrived (the requester repeats until answered) gets the
    same answer and restarts nothing again: one restart per request, however often it comes."""
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Header
    opts = SuiteOptions(mode='wall', rate=RATE, scenario='thesis_tracking',
                        overrides={'reference_model': {'realign': False, 'wait_for_attitude': False,
                                                       'recover_after': 1.0}})
    node = rclpy.create_node('fo_test_recover', context=ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    answers = []
    node.create_subscription(Header, c.TOPIC_RESET, lambda m: answers.append(
        (m.frame_id, c.stamp_to_ns(m.stamp))) if m.frame_id != 'recover' else None, c.RELIABLE_QOS)
    ask = node.create_publisher(Header, c.TOPIC_RESET, c.RELIABLE_QOS)
    att = node.create_publisher(Vector3Stamped, c.TOPIC_ATTITUDE, c.SENSOR_QOS)
    log = tmp_path / 'reference.log'
    proc = subprocess.Popen(node_command('reference_model', opts, str(tmp_path)),
                            stdout=open(log, 'w'), stderr=subprocess.STDOUT)

    def request(stamp_ns, times=1):
        msg = Header(frame_id='recover')
        msg.stamp = c.ns_to_stamp(stamp_ns)
        for _ in range(times):
            ask.publish(msg)

    def answered(stamp_ns, timeout=WAIT, repeat=True):
        """The answers with this stamp, asking again every 0.2 s until one came."""
        end = time.monotonic() + timeout
        next_ask = 0.0
        while time.monotonic() < end:
            got = [a for a in answers if a[1] == stamp_ns]
            if got:
                return got
            if repeat and time.monotonic() >= next_ask:
                request(stamp_ns)
                next_ask = time.monotonic() + 0.2
            out = Vector3Stamped()
            out.header.stamp = node.get_clock().now().to_msg()
            out.header.frame_id = c.FRAME_BODY
            out.vector.x, out.vector.y, out.vector.z = 0.1, -0.05, 0.2
            att.publish(out)
            ex.spin_once(timeout_sec=0.02)
        return []
    try:
        # no answer before the model runs: the request is asked again until one comes
        early = node.get_clock().now().nanoseconds
        first = answered(early)
        assert first and first[0][0] == 'recover_skipped', (first, log.read_text())
        time.sleep(1.5)                                   # past recover_after
        late = node.get_clock().now().nanoseconds
        got = answered(late)
        assert got and got[0][0] == 'recovered', (got, log.read_text())
        request(late, times=5)                            # the same request again, five times
        request(early, times=2)
        end = time.monotonic() + 5.0
        while time.monotonic() < end and len([a for a in answers if a[1] == late]) < 6:
            ex.spin_once(timeout_sec=0.05)
        again = [a for a in answers if a[1] == late]
        assert len(again) >= 2 and {a[0] for a in again} == {'recovered'}, again
        assert {a[0] for a in answers if a[1] == early} == {'recover_skipped'}
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
        ex.shutdown()
        node.destroy_node()
    text = log.read_text()
    assert text.count('reference restarted from the live attitude') == 1, text
