"""Fault campaign against the running suite (separate processes, real DDS, wall clock), one run,
its table printed (numbers measured here, never asserted):

1. malformed-input flood at 500 Hz for --flood seconds on /fo/attitude, /fo/imu, /fo/reference and
   /fo/torque_cmd, alternating NaN, Inf, 1e300/1.7e308, wrong lengths, empty names and frame ids,
   NaN quaternions, past / future / zero stamps; per input and reason: sent vs counted by the nodes;
2. SIGKILL and restart of the controller, the plant and the reference model, one after the other;
3. SIGKILL of the recorder, then `fo-control bag recover` of its bag: seconds lost before the kill.
Checked all along: nothing non-finite (or beyond the declared ranges) on the controller's torque
stream or the plant's attitude; control recovers (max |track error| over 0.2 s back under the bound)
within 2 s after each fault ends.

Usage: python benchmarks/fault_campaign.py [--rate 250] [--flood 3] [--algorithm asc] [--out DIR]
"""
import argparse
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402

from fo_control_ros.nodes import common as c  # noqa: E402
from fo_control_ros.nodes.suite import Suite, SuiteOptions, node_command  # noqa: E402

S = 1_000_000_000
NAN, INF = float('nan'), float('inf')


class Watch:
    """This process's view of the run: torque (controller's own frame only), attitude, diagnostics."""

    def __init__(self, ctx):
        self.node = rclpy.create_node('fo_fault_campaign', context=ctx)
        n, q = self.node, c.SENSOR_QOS
        self.lock = threading.Lock()
        self.bad_torque = self.torque = self.bad_att = self.att = 0
        self.ctrl, self.plant = [], []
        n.create_subscription(c.Vector3Stamped, c.TOPIC_TORQUE, self._on_u, q)
        n.create_subscription(c.Vector3Stamped, c.TOPIC_ATTITUDE, self._on_att, q)
        n.create_subscription(DiagnosticArray, c.TOPIC_DIAGNOSTICS, self._on_ctrl, c.RELIABLE_QOS)
        # the flood's publishers exist during the flood only: afterwards each stream has its one
        # source again (the plant reports a second torque publisher as an ERROR)
        self.pub = {}
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(n)
        self.stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self.stop:
            try:
                self.ex.spin_once(timeout_sec=0.05)
            except Exception:
                if self.stop:
                    return
                raise

    def _on_u(self, msg):
        if msg.header.frame_id != c.FRAME_BODY:
            return                       # our own flood on the same topic
        u = c.vector3_array(msg)
        with self.lock:
            self.torque += 1
            self.bad_torque += int(not np.all(np.isfinite(u)) or np.max(np.abs(u)) > 100.0)

    def _on_att(self, msg):
        if msg.header.frame_id != c.FRAME_BODY:
            return
        a = c.vector3_array(msg)
        with self.lock:
            self.att += 1
            self.bad_att += int(not np.all(np.isfinite(a)) or np.max(np.abs(a)) > 50.0)

    def _on_ctrl(self, msg):
        # /diagnostics carries the controller's and the plant's statuses
        for source, rows in (('controller', self.ctrl), ('attitude_plant', self.plant)):
            d = c.diagnostics_dict(msg, source)
            if d:
                with self.lock:
                    rows.append((time.monotonic(), msg.status[0].level[0], d))

    def track(self, t_from, t_to=None):
        with self.lock:
            rows = [d for tr, _, d in self.ctrl if tr >= t_from and (t_to is None or tr <= t_to)
                    and 'track_error.roll' in d]
        if not rows:
            return None
        return max(max(abs(d[f'track_error.{a}']) for a in c.AXES) for d in rows)

    def recovery(self, t_end, bound, timeout=20.0):
        """Seconds from t_end until max |track error| over 0.2 s windows stays under bound (the first
        window where it is), or None within timeout."""
        t = t_end
        while time.monotonic() < t_end + timeout:
            e = self.track(t, t + 0.2)
            if e is not None and e < bound and time.monotonic() > t + 0.2:
                return t + 0.2 - t_end
            if time.monotonic() > t + 0.2:
                t += 0.05
            else:
                time.sleep(0.05)
        return None

    def last(self, which):
        with self.lock:
            rows = self.ctrl if which == 'ctrl' else self.plant
            return rows[-1][2] if rows else {}

    def close(self):
        self.stop = True
        self.thread.join(timeout=5)
        self.ex.shutdown()
        self.node.destroy_node()


def flood_cases():
    """(input, expected reason, message builder(now_ns)) cycled through by the flood."""
    def att(v, stamp=None, frame='flood'):
        return lambda now: c.vector3_msg(now if stamp is None else stamp(now), v, frame_id=frame)

    def imu(w=(0.0, 0.0, 0.0), q=(1.0, 0.0, 0.0, 0.0), stamp=None):
        return lambda now: c.imu_msg(now if stamp is None else stamp(now), q, w, frame_id='flood')

    def ref(pos=(0.0, 0.0, 0.0), effort=(0.0, 0.0, 0.0), names=c.AXES, stamp=None):
        def make(now):
            m = c.reference_msg(now if stamp is None else stamp(now), list(pos) + [0.0] * 3)
            m.position = [float(x) for x in pos]
            m.name, m.effort = list(names), [float(x) for x in effort]
            return m
        return make

    future, past, zero = (lambda n: n + 1000 * S), (lambda n: n - 100 * S), (lambda n: 0)
    return [
        ('attitude', 'non_finite', att((NAN, 0.0, 0.0))),
        ('imu', 'non_finite', imu(w=(0.0, INF, 0.0))),
        ('reference', 'out_of_range', ref(pos=(1e300, 0.0, 0.0))),
        ('torque_cmd', 'non_finite', att((NAN, 0.0, 0.0))),
        ('attitude', 'out_of_range', att((1e300, 0.0, 0.0))),
        ('imu', 'out_of_range', imu(w=(1.7e308, 0.0, 0.0))),
        ('reference', 'wrong_size', ref(effort=(0.0, 0.0))),
        ('torque_cmd', 'out_of_range', att((1e300, 0.0, 0.0))),
        ('attitude', 'future', att((0.0, 0.0, 0.0), future)),
        ('imu', 'non_finite', imu(q=(NAN, 0.0, 0.0, 0.0))),
        ('reference', 'bad_names', ref(names=())),
        ('torque_cmd', 'future', att((1.0, 0.0, 0.0), future)),
        ('attitude', 'past', att((0.0, 0.0, 0.0), past)),
        ('imu', 'zero', imu(stamp=zero)),
        ('reference', 'future', ref(stamp=future)),
        ('torque_cmd', 'zero', att((1.0, 0.0, 0.0), zero)),
        ('attitude', 'no_frame_id', att((0.0, 0.0, 0.0), frame='')),
        ('reference', 'past', ref(stamp=past)),
        ('torque_cmd', 'past', att((1.0, 0.0, 0.0), past)),
        ('attitude', 'zero', att((0.0, 0.0, 0.0), zero)),
    ]


def flood(watch, seconds, rate=500.0):
    n, q = watch.node, c.SENSOR_QOS
    watch.pub = {'attitude': n.create_publisher(c.Vector3Stamped, c.TOPIC_ATTITUDE, q),
                 'imu': n.create_publisher(c.Imu, c.TOPIC_IMU, q),
                 'reference': n.create_publisher(c.JointState, c.TOPIC_REFERENCE, q),
                 'torque_cmd': n.create_publisher(c.Vector3Stamped, c.TOPIC_TORQUE, q)}
    try:
        return _flood(watch, seconds, rate)
    finally:
        for pub in watch.pub.values():
            n.destroy_publisher(pub)
        watch.pub = {}


def _flood(watch, seconds, rate):
    cases = flood_cases()
    sent = {}
    period = 1.0 / rate
    start = time.monotonic()
    i = 0
    while time.monotonic() - start < seconds:
        name, reason, make = cases[i % len(cases)]
        watch.pub[name].publish(make(time.time_ns()))
        sent[(name, reason)] = sent.get((name, reason), 0) + 1
        i += 1
        wait = start + i * period - time.monotonic()
        if wait > 0:
            time.sleep(wait)
    return sent, i / (time.monotonic() - start)


def closed_chunk_messages(bag_dir):
    """Messages in the complete chunks of a killed bag, as the mcap library's own reader gets them."""
    from mcap.records import Message
    from mcap.stream_reader import StreamReader
    from fo_control_ros.bag.writer import bag_paths
    n = 0
    try:
        for rec in StreamReader(bag_paths(bag_dir)[1]).records:
            n += isinstance(rec, Message)
    except Exception:   # the truncated end
        pass
    return n


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--rate', type=float, default=250.0, help='suite rate in Hz (wall clock)')
    ap.add_argument('--flood', type=float, default=3.0, help='seconds of 500 Hz malformed input')
    ap.add_argument('--algorithm', default='asc', help='controller hosted (default asc)')
    ap.add_argument('--out', default=None, help='directory for logs and the bag (default: a temp dir)')
    args = ap.parse_args()
    out = args.out or tempfile.mkdtemp(prefix='fo_fault_campaign_')
    os.makedirs(out, exist_ok=True)
    bag = os.path.join(out, 'bag')
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    watch = Watch(ctx)
    opts = SuiteOptions(mode='wall', rate=args.rate, algorithm=args.algorithm, scenario='thesis_tracking', record=bag,
                        overrides={'controller': {'input_timeout': 0.1},
                                   'attitude_plant': {'diagnostics_period': 0.2}})
    suite = Suite(opts, log_dir=os.path.join(out, 'logs'))
    extra = []
    rows = []
    try:
        suite.start()
        end = time.monotonic() + 120
        while time.monotonic() < end and watch.last('ctrl').get('steps', 0) < 6 * args.rate:
            time.sleep(0.2)
        base = watch.track(time.monotonic() - 1.0) or 0.0
        bound = max(0.05, 3.0 * base)
        print(f'suite up at {args.rate:g} Hz; baseline max |track error| over 1 s {base:.3g} rad; '
              f'recovery bound {bound:.3g} rad', flush=True)

        # 1. flood
        sent, achieved = flood(watch, args.flood)
        t_end = time.monotonic()
        rec = watch.recovery(t_end, bound)
        time.sleep(0.5)
        ctrl, plant = watch.last('ctrl'), watch.last('plant')
        counted = {}
        for (name, reason), n in sorted(sent.items()):
            d = plant if name == 'torque_cmd' else ctrl
            counted[(name, reason)] = int(d.get(f'rejected.{name}.{reason}', 0))
        rows.append(('flood', f'{args.flood:g} s at {achieved:.0f} Hz', rec))

        # 2. SIGKILL and restart each node of the loop
        for node in ('controller', 'attitude_plant', 'reference_model'):
            proc = suite.procs[node]
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            time.sleep(1.0)
            new = subprocess.Popen(node_command(node, opts, suite._tmp.name), env=suite.env,
                                   stdout=open(os.path.join(out, 'logs', f'{node}.restart.log'), 'w'),
                                   stderr=subprocess.STDOUT)
            suite.procs[node] = new
            started = time.monotonic()
            # the fault ends when the restarted node is heard from again
            end = started + 60
            first = None
            while time.monotonic() < end and first is None:
                with watch.lock:
                    src = watch.ctrl if node == 'controller' else watch.plant
                    heard = [tr for tr, _, d in src if tr > started]
                if node == 'reference_model':
                    log = open(os.path.join(out, 'logs', f'{node}.restart.log')).read()
                    heard = [time.monotonic()] if 'reference restarted' in log else []
                if heard:
                    first = heard[0]
                time.sleep(0.05)
            rec = watch.recovery(first, bound) if first is not None else None
            rows.append((f'SIGKILL {node}', f'restarted after 1 s, up in {(first or started) - started:.2f} s',
                         rec))

        # 3. recorder SIGKILL, then recover its bag
        rec_proc = suite.procs['recorder']
        time.sleep(1.0)
        kill_ns = time.time_ns()
        rec_proc.send_signal(signal.SIGKILL)
        rec_proc.wait()
        recovered = os.path.join(out, 'bag_recovered')
        r = subprocess.run([sys.executable, '-m', 'fo_control_ros.cli', 'bag', 'recover', bag, recovered],
                           capture_output=True, text=True)
        from fo_control_ros.bag.reader import read_messages
        last = 0
        count = 0
        for m in read_messages(recovered, on_error='warn'):
            count += 1
            last = max(last, m.log_time)
        lost = (kill_ns - last) * 1e-9 if last else float('nan')
        in_chunks = closed_chunk_messages(bag)
        rows.append(('SIGKILL recorder', f'bag recover: {count} messages, exit {r.returncode}', None))
    finally:
        codes = suite.stop()
        for p in extra:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        watch.close()
        rclpy.try_shutdown(context=ctx)

    print(f'\nfault campaign ({args.algorithm} at {args.rate:g} Hz wall clock, real DDS, one process per node)')
    print(f'{"fault":26s} {"what":52s} {"recovery (s)":>12s}')
    for fault, what, rec in rows:
        r = 'n/a' if fault.startswith('SIGKILL recorder') else ('NOT RECOVERED' if rec is None else f'{rec:.2f}')
        print(f'{fault:26s} {what:52s} {r:>12s}')
    print(f'recorder: {count} messages recovered of {in_chunks} in the closed chunks of the killed bag; '
          f'the last one {lost:.3f} s before the SIGKILL (the open chunk, at most chunk_interval, is lost)')
    print(f'\nflood rejections: {"input":12s} {"reason":14s} {"sent":>6s} {"counted":>8s}')
    for (name, reason), n in sorted(sent.items()):
        print(f'{"":18s}{name:12s} {reason:14s} {n:6d} {counted[(name, reason)]:8d}')
    print('(sent > counted: best-effort depth-1 queues keep only the newest sample; none is used)')
    print(f'\ncontroller torque messages {watch.torque}, non-finite or beyond range {watch.bad_torque}; '
          f'plant attitude messages {watch.att}, non-finite or beyond range {watch.bad_att}')
    ctrl_total, ctrl_reasons = ctrl.get('rejected.total', 0), sum(
        v for k, v in ctrl.items() if k.startswith('rejected.') and k.count('.') == 2)
    print(f'controller rejections {ctrl_total:.0f}, of which with a reason {ctrl_reasons:.0f}; '
          f'plant rejections {plant.get("rejected.total", 0):.0f}')
    print(f'exit codes at the end: {codes}')
    print(f'logs and bags in {out}')


if __name__ == '__main__':
    main()
