"""Hostile input over real DDS: the controller and the plant, each a node in its own process, fed by
this test's publishers. Stamps outside the time contract, physically impossible values and
malformed messages are rejected and counted with their reason, and valid data that follows is used
at once (no freeze). The plant applies no command with an arbitrary stamp, falls back to zero torque
when commands stop, and stops (saying why) instead of integrating a diverged state."""
import os
import subprocess
import sys
import threading
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from diagnostic_msgs.msg import DiagnosticArray

from fo_control_ros.nodes import common as c

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENV = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''), PYTHONUNBUFFERED='1')
S = 1_000_000_000


class Probe:
    """Publishes the controller's or the plant's inputs; records torque, attitude and diagnostics."""

    def __init__(self, ctx, name):
        self.node = rclpy.create_node(name, context=ctx)
        n = self.node
        q = c.SENSOR_QOS
        self.pub_att = n.create_publisher(c.Vector3Stamped, c.TOPIC_ATTITUDE, q)
        self.pub_imu = n.create_publisher(c.Imu, c.TOPIC_IMU, q)
        self.pub_ref = n.create_publisher(c.JointState, c.TOPIC_REFERENCE, q)
        self.pub_u = n.create_publisher(c.Vector3Stamped, c.TOPIC_TORQUE, q)
        self.lock = threading.Lock()
        self.torque, self.attitude, self.diag = [], [], []
        n.create_subscription(c.Vector3Stamped, c.TOPIC_TORQUE, self._on_u, q)
        n.create_subscription(c.Vector3Stamped, c.TOPIC_ATTITUDE, self._on_att, q)
        n.create_subscription(c.Imu, c.TOPIC_IMU, self._on_imu, q)
        n.create_subscription(DiagnosticArray, c.TOPIC_DIAGNOSTICS, self._on_diag, c.RELIABLE_QOS)
        self.rates = []
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(n)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self._stop:
            try:
                self.ex.spin_once(timeout_sec=0.05)
            except Exception:
                if self._stop:
                    return
                raise

    def _on_u(self, msg):
        with self.lock:
            self.torque.append((time.monotonic(), c.stamp_to_ns(msg.header.stamp), c.vector3_array(msg)))

    def _on_att(self, msg):
        with self.lock:
            self.attitude.append((time.monotonic(), c.vector3_array(msg)))

    def _on_imu(self, msg):
        with self.lock:
            self.rates.append((time.monotonic(), c.imu_arrays(msg)[1]))

    def _on_diag(self, msg):
        st = msg.status[0]
        with self.lock:
            self.diag.append((time.monotonic(), st.level[0], st.message, c.diagnostics_dict(msg)))

    def last_diag(self, name_part):
        with self.lock:
            for d in reversed(self.diag):
                if name_part in d[2] or name_part == '':
                    return d
        return None

    def wait(self, cond, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self.lock:
                if cond(self):
                    return True
            time.sleep(0.02)
        return False

    def close(self):
        self._stop = True
        self.thread.join(timeout=5)
        self.ex.shutdown()
        self.node.destroy_node()


def _start(module, *params):
    args = [sys.executable, '-m', f'fo_control_ros.nodes.{module}', '--ros-args']
    for p in params:
        args += ['-p', p]
    return subprocess.Popen(args, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(2)
    try:
        return proc.communicate(timeout=20)[0]
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate()[0]


def _send(probe, y=(0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0), ref=(0.0, 0.0, 0.0), stamp=None, ref_stamp=None,
          q=(1.0, 0.0, 0.0, 0.0), frame='base_link', names=('roll', 'pitch', 'yaw'), effort=(0.0, 0.0, 0.0)):
    ns = time.time_ns() if stamp is None else stamp
    r = c.reference_msg(ns if ref_stamp is None else ref_stamp, list(ref) + [0.0, 0.0, 0.0], effort)
    r.name = list(names)
    r.effort = [float(v) for v in effort]
    probe.pub_ref.publish(r)
    probe.pub_att.publish(c.vector3_msg(ns, y, frame_id=frame))
    probe.pub_imu.publish(c.imu_msg(ns, q, w, frame_id=frame))
    return ns


def _flow(probe, seconds, **kw):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        _send(probe, **kw)
        time.sleep(0.005)


def _counts(probe):
    d = probe.last_diag('')
    return {} if d is None else d[3]


def test_controller_time_contract_ranges_and_layout_over_dds(ros_context):
    ctrl = _start('controller', 'algorithm:=pid', 'rate:=200.0', 'input_timeout:=0.5', 'diagnostics_every:=5')
    probe = Probe(ros_context, 'fo_test_hostile_ctrl')
    try:
        # this probe subscribes to attitude too: the controller makes it two
        assert probe.wait(lambda p: p.node.count_subscribers(c.TOPIC_ATTITUDE) >= 2, 30), 'controller not up'
        end = time.monotonic() + 30
        while len(probe.torque) < 20 and time.monotonic() < end:
            _flow(probe, 0.2)
        assert len(probe.torque) >= 20, 'no torque from the controller'

        def answered_after(t0):
            with probe.lock:
                return sum(1 for tr, s, u in probe.torque if tr > t0 and abs(s - time.time_ns()) < 5 * S)

        def inject(key, **bad):
            """Send a bad sample until its rejection is counted under `key` (the controller's depth-1
            best-effort queue may let the next sample replace it), valid data in between."""
            end = time.monotonic() + 20
            while time.monotonic() < end:
                _send(probe, **bad)
                _flow(probe, 0.05, ref=(0.2, 0.0, 0.0))
                if _counts(probe).get(key, 0) >= 1:
                    return
            raise AssertionError(f'{key} never counted: {_counts(probe)}')

        # 1. A future-stamped attitude+imu pair (+1000 s): rejected, and the next real ones are used.
        inject('rejected.attitude.future', stamp=time.time_ns() + 1000 * S)
        inject('rejected.imu.future', stamp=time.time_ns() + 1000 * S)
        t0 = time.monotonic()
        _flow(probe, 1.0)
        assert answered_after(t0) > 20, 'the controller froze after a future-stamped measurement'
        # 2. A future-stamped reference: rejected; later real references are used (track error follows).
        inject('rejected.reference.future', ref=(0.05, 0.0, 0.0), ref_stamp=time.time_ns() + 1000 * S)
        _flow(probe, 0.5, ref=(0.2, 0.0, 0.0))
        assert probe.wait(lambda p: p.diag and abs(p.diag[-1][3].get('track_error.roll', 0) - 0.2) < 1e-6, 10), \
            _counts(probe)
        # 3. Past and zero stamps; 4. physically impossible values, like NaN; 5. malformed messages:
        # wrong-length effort, empty names, NaN in the quaternion, empty frame_id.
        cases = [('rejected.attitude.past', dict(stamp=time.time_ns() - 100 * S)),
                 ('rejected.imu.zero', dict(stamp=0)),
                 ('rejected.reference.zero', dict(ref_stamp=0)),
                 ('rejected.attitude.out_of_range', dict(y=(1e300, 0.0, 0.0))),
                 ('rejected.imu.out_of_range', dict(w=(0.0, 1.7e308, 0.0))),
                 ('rejected.reference.out_of_range', dict(ref=(1e300, 0.0, 0.0))),
                 ('rejected.attitude.non_finite', dict(y=(float('nan'), 0.0, 0.0))),
                 ('rejected.reference.wrong_size', dict(effort=(0.0, 0.0))),
                 ('rejected.reference.bad_names', dict(names=())),
                 ('rejected.attitude.no_frame_id', dict(frame='')),
                 ('rejected.imu.non_finite', dict(q=(float('nan'), 0.0, 0.0, 0.0)))]
        for key, bad in cases:
            if key.endswith('past'):
                bad = dict(stamp=time.time_ns() - 100 * S)
            inject(key, **bad)
        _flow(probe, 0.5, ref=(0.2, 0.0, 0.0))
        d = _counts(probe)
        total = sum(v for k, v in d.items() if k.startswith('rejected.') and k.count('.') == 2)
        assert total == d['rejected.total'], d      # every rejection has its reason
        with probe.lock:
            torques = np.array([u for _, _, u in probe.torque])
        assert np.all(np.isfinite(torques)) and np.max(np.abs(torques)) < 100.0
        # the reasons are visible in the numbers of the diagnostics, and control goes on
        assert d['steps'] > 100 and abs(d['track_error.roll'] - 0.2) < 1e-6
        # 6. Tracking error beyond the declared bounds raises the level: WARN beyond 0.5, ERROR beyond 2.
        _flow(probe, 0.6, ref=(1.0, 0.0, 0.0))
        assert probe.wait(lambda p: p.diag[-1][1] == c.LEVEL_WARN and 'tracking error' in p.diag[-1][2], 10), \
            probe.diag[-1][:3]
        _flow(probe, 0.6, ref=(3.0, 0.0, 0.0))
        assert probe.wait(lambda p: p.diag[-1][1] == c.LEVEL_ERROR and 'tracking error' in p.diag[-1][2], 10), \
            probe.diag[-1][:3]
        _flow(probe, 0.6, ref=(0.1, 0.0, 0.0))
        assert probe.wait(lambda p: p.diag[-1][1] == c.LEVEL_OK, 10), probe.diag[-1][:3]
    finally:
        probe.close()
        out = _stop(ctrl)
    assert 'Traceback' not in out, out


def test_plant_refuses_arbitrary_stamps_times_out_commands_and_stops_when_diverged(ros_context):
    plant = _start('attitude_plant', 'mode:=wall', 'rate:=200.0', 'command_timeout:=0.2',
                   'diagnostics_period:=0.2', 'scenario:=thesis_tracking')
    probe = Probe(ros_context, 'fo_test_hostile_plant')
    try:
        assert probe.wait(lambda p: len(p.attitude) > 10, 30), 'plant not publishing'
        # the plant discovers our torque publisher (this probe subscribes to torque too)
        assert probe.wait(lambda p: p.node.count_subscribers(c.TOPIC_TORQUE) >= 2, 30)
        # 1. Commands with zero, far-future and far-past stamps: never applied, counted.
        for stamp in (0, time.time_ns() + 1000 * S, time.time_ns() - 100 * S):
            for _ in range(5):
                probe.pub_u.publish(c.vector3_msg(stamp, [50.0, 0.0, 0.0]))
                time.sleep(0.01)
        time.sleep(0.5)
        with probe.lock:
            rates = np.array([w for _, w in probe.rates[-20:]])
        assert np.max(np.abs(rates[:, 0])) < 1.0, 'a command with an arbitrary stamp was applied'
        assert probe.wait(lambda p: any(d[3].get('rejected.torque_cmd.zero', 0) >= 1
                                        and d[3].get('rejected.torque_cmd.future', 0) >= 1
                                        and d[3].get('rejected.torque_cmd.past', 0) >= 1 for d in p.diag), 5), \
            probe.diag[-1] if probe.diag else 'no plant diagnostics'
        # 2. A valid command, then silence: after command_timeout the plant applies zero torque.
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            probe.pub_u.publish(c.vector3_msg(time.time_ns(), [0.02, 0.0, 0.0]))
            time.sleep(0.005)
        stopped = time.monotonic()
        assert probe.wait(lambda p: any(tr > stopped and d.get('command_timeout.active') == 1.0 and lvl == 2
                                        for tr, lvl, msg, d in p.diag), 5)
        # enough samples after the timeout, however slowly a busy machine delivers them
        assert probe.wait(lambda p: sum(1 for tr, _ in p.rates if tr > stopped + 0.5) > 10, 60)
        with probe.lock:
            late = [(tr, w[0]) for tr, w in probe.rates if tr > stopped + 0.5]
        spin_up = late[-1][1] - late[0][1]
        # zero torque: the roll rate no longer grows (held 0.02 N m would add > 0.1 rad/s here)
        assert abs(spin_up) < 0.02, spin_up
        # 3. An impossible but in-range torque diverges the plant: it stops and says why.
        end = time.monotonic() + 5
        while plant.poll() is None and time.monotonic() < end:
            probe.pub_u.publish(c.vector3_msg(time.time_ns(), [90.0, 0.0, 0.0]))
            time.sleep(0.005)
        assert plant.wait(timeout=10) == 3
        with probe.lock:
            angles = np.array([a for _, a in probe.attitude])
        assert np.all(np.isfinite(angles))
    finally:
        probe.close()
        out = _stop(plant)
    assert 'plant diverged' in out and 'beyond' in out, out
