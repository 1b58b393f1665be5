"""An in-process observer of the suite's topics (tests, `fo-control demo`, benchmarks/ros_loop.py).

Subscribes attitude, reference, torque and the controller diagnostics, keyed by header stamp, so a
run over DDS can be compared step by step with the offline runner. Spins in a background thread.
"""
import threading
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from geometry_msgs.msg import Vector3Stamped
from diagnostic_msgs.msg import DiagnosticArray

from fo_control_ros.nodes import common as c
from fo_control_ros.nodes.loop import WaitSetLoop
from fo_control_ros.topics import CONTROLLER, find_status, status_values


def monitor_qos(mode: str) -> QoSProfile:
    # Reliable subscribers to reliable lockstep streams get every step; best effort matches both.
    # The depth holds a whole test flight (10 s at 1 kHz): a monitor thread starved for seconds on
    # a busy machine must not lose what queued meanwhile.
    rel = ReliabilityPolicy.RELIABLE if mode == 'lockstep' else ReliabilityPolicy.BEST_EFFORT
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20000, reliability=rel,
                      durability=DurabilityPolicy.VOLATILE)


class Monitor:
    def __init__(self, mode='lockstep', name='fo_monitor', context=None, imu=True, torque=True):
        self.context = context
        self.node = rclpy.create_node(name, context=context)
        self.lock = threading.Lock()
        self.attitude = {}      # stamp_ns -> (3,)
        self.reference = {}     # stamp_ns -> (x_m (6,), u_m (3,) or None)
        self.imu = {}           # stamp_ns -> body rates (3,)
        self.torque = []        # (receive monotonic, stamp_ns, (3,))
        self.torque_by_stamp = {}
        self.attitude_recv = []  # (receive monotonic, stamp_ns)
        self.diagnostics = []   # (receive monotonic, level, message, dict)
        qos = monitor_qos(mode)
        n = self.node
        n.create_subscription(Vector3Stamped, c.TOPIC_ATTITUDE, self._on_att, qos)
        n.create_subscription(c.JointState, c.TOPIC_REFERENCE, self._on_ref, qos)
        if imu:  # needed for to_result (y_rate); skipping it saves a callback per step
            n.create_subscription(c.Imu, c.TOPIC_IMU, self._on_imu, qos)
        if torque:
            n.create_subscription(Vector3Stamped, c.TOPIC_TORQUE, self._on_u, qos)
        n.create_subscription(DiagnosticArray, c.TOPIC_DIAGNOSTICS, self._on_diag, c.RELIABLE_QOS)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(n)
        self.loop = WaitSetLoop(n, self.executor, max_wait=0.05)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self._stop:
            try:
                self.loop.spin_once(0.05)
            except Exception:  # context shut down under us while stopping
                if self._stop:
                    return
                raise

    def close(self, drain=0.3):
        # Take what is still queued (the loop may have finished a moment before we looked) until
        # nothing came for `drain` s, at most 5 s.
        self._stop = True
        self.thread.join(timeout=5)
        quiet_since, deadline = time.monotonic(), time.monotonic() + 5.0
        while drain > 0 and time.monotonic() - quiet_since < drain and time.monotonic() < deadline:
            try:
                if self.loop.spin_once(0.05):
                    quiet_since = time.monotonic()
            except Exception:  # context already shut down
                break
        self.executor.shutdown(timeout_sec=1)
        self.node.destroy_node()

    def _on_att(self, msg):
        ns = c.stamp_to_ns(msg.header.stamp)
        with self.lock:
            self.attitude[ns] = c.vector3_array(msg)
            self.attitude_recv.append((time.monotonic(), ns))

    def _on_imu(self, msg):
        with self.lock:
            self.imu[c.stamp_to_ns(msg.header.stamp)] = c.imu_arrays(msg)[1]

    def _on_ref(self, msg):
        x_m, u_m = c.reference_arrays(msg)
        with self.lock:
            self.reference[c.stamp_to_ns(msg.header.stamp)] = (x_m, u_m)

    def _on_u(self, msg):
        with self.lock:
            ns = c.stamp_to_ns(msg.header.stamp)
            u = c.vector3_array(msg)
            self.torque.append((time.monotonic(), ns, u))
            self.torque_by_stamp[ns] = u

    def _on_diag(self, msg):
        # not the plant's, not another vehicle's
        st = find_status(msg, CONTROLLER, self.node.get_namespace())
        if st is None:
            return
        with self.lock:
            self.diagnostics.append((time.monotonic(), st.level[0], st.message,
                                     status_values(st), c.stamp_to_ns(msg.header.stamp)))

    # -- results
    def wait_for(self, predicate, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                if predicate(self):
                    return True
            time.sleep(0.02)
        return False

    def tracking(self):
        """(t (s), y (N,3), y_m (N,3)) over the stamps that have both attitude and reference."""
        with self.lock:
            stamps = sorted(
                s for s in self.attitude
                if s in self.reference and self.reference[s][0] is not None)
            y = np.array([self.attitude[s] for s in stamps]).reshape(-1, 3)
            y_m = np.array([self.reference[s][0][:3] for s in stamps]).reshape(-1, 3)
        t = np.array(stamps, dtype=float) * 1e-9
        return t, y, y_m


    def to_result(self, name='ros', scenario='', t0_ns=None):
        """A simulation.runner.RunResult of the steps seen completely (attitude, imu, reference,
        torque), so the offline metrics and plots apply. Controller diagnostics (published every N
        steps) are held between their samples."""
        from fo_control_ros.models.kinematics import euler_rates
        from fo_control_ros.result import RunResult
        with self.lock:
            stamps = sorted(s for s in self.attitude if s in self.imu and s in self.reference
                            and s in self.torque_by_stamp and self.reference[s][0] is not None)
            y = np.array([self.attitude[s] for s in stamps]).reshape(-1, 3)
            w = np.array([self.imu[s] for s in stamps]).reshape(-1, 3)
            x_m = np.array([self.reference[s][0] for s in stamps]).reshape(-1, 6)
            u_m = np.array([self.reference[s][1] if self.reference[s][1] is not None
                            else np.full(3, np.nan) for s in stamps]).reshape(-1, 3)
            u = np.array([self.torque_by_stamp[s] for s in stamps]).reshape(-1, 3)
            diags = sorted((d[4], d[3]) for d in self.diagnostics)
        st = np.array(stamps, dtype=np.int64)
        t0 = st[0] if (t0_ns is None and len(st)) else (t0_ns or 0)
        t = (st - t0) * 1e-9
        hist = {}
        keys = sorted({k for _, d in diags for k in d})
        dstamps = np.array([s for s, _ in diags], dtype=np.int64)
        # last diagnostics at or before each step
        pos = np.searchsorted(dstamps, st, side='right') - 1
        for key in keys:
            vals = np.array([d.get(key, np.nan) for _, d in diags] + [np.nan])
            hist[key] = vals[np.where(pos >= 0, pos, len(diags))]
        return RunResult(t=t, angles=y, y_rate=euler_rates(y, w) if len(y) else y, x_m=x_m,
                         u_m=u_m, u=u,
                         diagnostics=hist, name=name, scenario=scenario)

