"""ROS loop timings on this machine, in one run (numbers printed, never asserted).

1. The floor: a raw rclpy ping-pong between two processes (Vector3Stamped, one in flight), driven
   three ways: the classic executor (spin_once) and a plain wait set with take_message
   (fo_control_ros.nodes.loop.WaitSetLoop), both with reliable readers and message objects, and
   the loop way (what the lockstep nodes do: one take per ready subscription, raw CDR bytes,
   reliable writers, best-effort readers). p50 / p99 round trip. --transports SHM,UDPv4 repeats
   the loop-way floor over other Fast DDS builtin transports (FASTDDS_BUILTIN_TRANSPORTS).
2. Lockstep at --rate (1 kHz) with the recorder on: real-time factor, wall time per step against the
   raw round trip of this run, CPU time per step of each node process (/proc), and the bag checked
   complete (every step of every stream recorded).
3. Wall clock with the recorder on at 250, 500 and 1000 Hz: deadline-miss rate (a measurement out
   more than one period after its release) and the plant -> controller -> plant round trip.

--without-recorder flies the lockstep part a second time without the recorder, so the recorder's
share of a step is known.

--hogs N starts N busy-loop processes for the whole run (killed at the end), to report under-load
numbers. The machine load average is printed next to every part: on a shared machine compare the
ratios inside one run, not absolute times across runs.

Aims on a quiet 2-core machine: lockstep >= 2x real time with a step within 2x of the raw round
trip; wall misses < 1 % at 250 Hz and < 5 % at 500 Hz.
Usage: python benchmarks/ros_loop.py [--lockstep-seconds 10] [--wall-seconds 8] [--pings 2000]
                                     [--rates 250,500,1000] [--hogs 2] [--skip-wall]
                                     [--transports SHM,UDPv4] [--floor-only]
                                     [--without-recorder]
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

# This process's own rclpy nodes and the ones it starts must share one domain: set it here, once.
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', '43')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
# the ping-pongs run with the Fast DDS profile the nodes load (run_node), so the floor and the
# loop see the same middleware settings
from fo_control_ros.nodes.common import use_dds_profile  # noqa: E402
DDS_PROFILE = use_dds_profile()

PONG = textwrap.dedent('''
    import sys
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from geometry_msgs.msg import Vector3Stamped
    from fo_control_ros.nodes import common as c
    from fo_control_ros.nodes.loop import WaitSetLoop
    rclpy.init()
    try:
        node = rclpy.create_node('fo_bench_pong')
        pub = node.create_publisher(Vector3Stamped, '/fo_bench/pong', c.LOCKSTEP_QOS)
        reader = c.LOCKSTEP_READER_QOS if sys.argv[1] == 'loop' else c.LOCKSTEP_QOS
        node.create_subscription(Vector3Stamped, '/fo_bench/ping', pub.publish, reader,
                                 raw=sys.argv[1] == 'loop')
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        if sys.argv[1] == 'executor':
            ex.spin()
        else:
            WaitSetLoop(node, ex, drain=sys.argv[1] != 'loop').spin_until(lambda: False)
    except KeyboardInterrupt:
        pass
    finally:
        rclpy.try_shutdown()
''')


def _env():
    env = dict(os.environ)
    env['PYTHONPATH'] = ROOT + os.pathsep + env.get('PYTHONPATH', '')
    return env


def _load():
    try:
        return 'load average %.2f %.2f %.2f' % os.getloadavg()
    except OSError:
        return 'load average n/a'


def ping_pong(way, n=2000):
    """Round trips (s) of n pings, one in flight at a time, both ends driven the `way` given:
    executor or waitset (reliable readers, message objects), or loop: the way the lockstep nodes
    run (wait set taking one message per ready subscription, raw CDR bytes, reliable writers and
    best-effort readers, common.LOCKSTEP_READER_QOS)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from geometry_msgs.msg import Vector3Stamped
    from fo_control_ros.nodes import cdr, common as c
    from fo_control_ros.nodes.loop import WaitSetLoop
    pong = subprocess.Popen([sys.executable, '-c', PONG, way], env=_env())
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    rtt, got = [], []
    try:
        node = rclpy.create_node('fo_bench_ping', context=ctx)
        pub = node.create_publisher(Vector3Stamped, '/fo_bench/ping', c.LOCKSTEP_QOS)
        reader = c.LOCKSTEP_READER_QOS if way == 'loop' else c.LOCKSTEP_QOS
        node.create_subscription(Vector3Stamped, '/fo_bench/pong', lambda m: got.append(time.perf_counter()),
                                 reader, raw=way == 'loop')
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        loop = WaitSetLoop(node, ex, drain=way != 'loop')
        ping = (lambda i: cdr.vector3_stamped(i, c.FRAME_BODY, float(i), 0.0, 0.0)) if way == 'loop' \
            else (lambda i: c.vector3_msg(i, [float(i), 0.0, 0.0]))
        spin = (lambda t: ex.spin_once(timeout_sec=t)) if way == 'executor' else loop.spin_once
        deadline = time.monotonic() + 60
        while (pub.get_subscription_count() == 0 or node.count_publishers('/fo_bench/pong') == 0) \
                and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        while not got and time.monotonic() < deadline:  # warm up until pongs come back
            pub.publish(ping(0))
            spin(0.05)
        if not got:
            raise RuntimeError('ping-pong: no pong within 60 s (pong process not discovered)')
        time.sleep(0.2)
        spin(0.0)
        for i in range(n):
            got.clear()
            t0 = time.perf_counter()
            pub.publish(ping(i))
            while not got and time.perf_counter() - t0 < 1.0:
                spin(0.1)
            if got:
                rtt.append(got[0] - t0)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        pong.send_signal(2)
        pong.wait(timeout=20)
    return np.asarray(rtt)


def _cpu_seconds(pid, task=None):
    path = f'/proc/{pid}/stat' if task is None else f'/proc/{pid}/task/{task}/stat'
    try:
        with open(path) as f:
            fields = f.read().rsplit(')', 1)[1].split()
    except OSError:
        return float('nan')
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _cpu(pid):
    """(all threads, the Python main thread) CPU seconds of a process; the rest is DDS threads."""
    return _cpu_seconds(pid), _cpu_seconds(pid, pid)


def run_suite(mode, rate, seconds, bag):
    """Run the suite with the recorder; the plant's diagnostics (once a second) give steps against
    wall time. Returns (last diagnostics, steps/s over the run, CPU s per step per node)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from diagnostic_msgs.msg import DiagnosticArray
    from fo_control_ros.nodes import common as c
    from fo_control_ros.nodes.attitude_plant import TOPIC_PLANT_DIAGNOSTICS
    from fo_control_ros.nodes.suite import Suite, SuiteOptions
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    seen = []   # (monotonic, steps, cpu per node)
    last = {}
    suite = Suite(SuiteOptions(mode=mode, rate=rate, algorithm='asc', duration=seconds, record=bag),
                  env=_env(), quiet=True)

    def on_diag(msg):
        d = c.diagnostics_dict(msg, 'attitude_plant')
        last.update(d)
        seen.append((time.monotonic(), d.get('steps', 0.0),
                     {n: _cpu(p.pid) for n, p in suite.procs.items()}))
    try:
        node = rclpy.create_node('fo_bench_loop', context=ctx)
        node.create_subscription(DiagnosticArray, TOPIC_PLANT_DIAGNOSTICS, on_diag, c.RELIABLE_QOS)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        suite.start()
        deadline = time.monotonic() + 60 + 30 * seconds
        while suite.procs['attitude_plant'].poll() is None and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:  # the plant's final diagnostics
            ex.spin_once(timeout_sec=0.1)
        node.destroy_node()
    finally:
        codes = suite.stop()
        rclpy.try_shutdown(context=ctx)
    if any(code not in (0, -2) for code in codes.values()):
        print(f'  {mode} suite: exit codes {codes}')
    running = [s for s in seen if s[1] > 0]
    rate_steps, cpu = float('nan'), {}
    if len(running) >= 3:
        # from the first report with steps to the second to last (the final one comes after the loop)
        (t0, k0, c0), (t1, k1, c1) = running[0], running[-2]
        if k1 > k0:
            rate_steps = (k1 - k0) / (t1 - t0)
            cpu = {n: tuple((b - a) / (k1 - k0) for a, b in zip(c0[n], c1[n])) for n in c0}
    return last, rate_steps, cpu


def bag_counts(bag, dt):
    """Messages per topic, and for each vehicle stream the steps (from header stamps) it lacks."""
    from fo_control_ros.bag.reader import BagReader
    from fo_control_ros.nodes import cdr
    counts, steps = {}, {}
    for m in BagReader(bag).messages():
        counts[m.topic] = counts.get(m.topic, 0) + 1
        if m.topic.startswith('/fo/'):
            stamp = cdr._read_header(m.data)[0].stamp
            t = stamp.sec + stamp.nanosec * 1e-9
            steps.setdefault(m.topic, set()).add(round(t / dt))
    return counts, steps


def _ranges(missing):
    out, run = [], []
    for k in sorted(missing):
        if run and k != run[-1] + 1:
            out.append(run)
            run = []
        run.append(k)
    if run:
        out.append(run)
    return ', '.join(f'{r[0]}-{r[-1]}' if len(r) > 1 else str(r[0]) for r in out[:5])


def start_hogs(n):
    hog = 'while True: pass'
    return [subprocess.Popen([sys.executable, '-c', hog]) for _ in range(n)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--lockstep-seconds', type=float, default=10.0, help='simulated seconds of the lockstep run')
    ap.add_argument('--wall-seconds', type=float, default=8.0, help='length of each wall-clock run (s)')
    ap.add_argument('--rate', type=float, default=1000.0, help='lockstep step rate (Hz)')
    ap.add_argument('--rates', default='250,500,1000', help='wall-clock rates (Hz), comma separated')
    ap.add_argument('--pings', type=int, default=2000)
    ap.add_argument('--hogs', type=int, default=0, help='busy-loop processes to run alongside')
    ap.add_argument('--skip-wall', action='store_true')
    ap.add_argument('--transports', default='',
                    help='also the loop-way floor over these Fast DDS builtin transports, comma separated '
                         '(FASTDDS_BUILTIN_TRANSPORTS: SHM, UDPv4, DEFAULT, LARGE_DATA), each in a child process')
    ap.add_argument('--floor-only', action='store_true', help='only the raw ping-pong floors')
    ap.add_argument('--without-recorder', action='store_true',
                    help='also lockstep without the recorder, right after the run with it: '
                         "the recorder's share of a step")
    args = ap.parse_args(argv)
    hogs = start_hogs(args.hogs)
    tmp = tempfile.mkdtemp(prefix='fo_bench_loop_')
    try:
        transport = os.environ.get('FASTDDS_BUILTIN_TRANSPORTS', 'default (SHM + UDPv4)')
        print(f'machine: {os.cpu_count()} cores, {_load()}; {args.hogs} CPU hog(s) running; '
              f'transports {transport}; Fast DDS profile {DDS_PROFILE or "none"}', flush=True)
        floor = {}
        for way in ('executor', 'waitset', 'loop'):
            rtt = ping_pong(way, args.pings)
            p50, p99 = np.percentile(rtt, [50, 99]) * 1e6
            floor[way] = p50
            qos = 'best-effort readers, raw' if way == 'loop' else 'reliable'
            print(f'raw ping-pong round trip, {way:8s} ({len(rtt)} pings, {qos}): p50 {p50:5.0f} us, '
                  f'p99 {p99:6.0f} us   [{_load()}]', flush=True)
        for t in (t for t in args.transports.split(',') if t):
            env = dict(_env(), FASTDDS_BUILTIN_TRANSPORTS=t)
            out = subprocess.run([sys.executable, os.path.abspath(__file__), '--floor-only',
                                  '--pings', str(args.pings)], env=env, capture_output=True, text=True)
            for line in out.stdout.splitlines():
                if line.startswith('raw ping-pong round trip, loop'):
                    print(f'  over {t}: {line}', flush=True)
        if args.floor_only:
            return 0

        bag = os.path.join(tmp, 'lockstep')
        d, sps, cpu = run_suite('lockstep', args.rate, args.lockstep_seconds, bag)
        n = int(round(args.lockstep_seconds * args.rate))
        step_us = 1e6 / sps if sps == sps else float('nan')
        print(f'lockstep at {args.rate:g} Hz with the recorder: {sps / args.rate:.2f}x real time, '
              f'{step_us:.0f} us per step = {step_us / floor["waitset"]:.2f}x the wait-set round trip '
              f'({step_us / floor["executor"]:.2f}x the executor one, {step_us / floor["loop"]:.2f}x the '
              f'loop-way one) (aims >= 2x real time, <= 2x)   [{_load()}]')
        if cpu:
            print('  CPU per step (all threads / Python main thread): '
                  + ', '.join(f'{k} {v[0] * 1e6:.0f} / {v[1] * 1e6:.0f} us'
                              for k, v in cpu.items())
                  + f'; total {sum(v[0] for v in cpu.values()) * 1e6:.0f}'
                  f' / {sum(v[1] for v in cpu.values()) * 1e6:.0f} us')
        if args.without_recorder:
            _, sps0, cpu0 = run_suite('lockstep', args.rate, args.lockstep_seconds, None)
            step0 = 1e6 / sps0 if sps0 == sps0 else float('nan')
            print(f'lockstep at {args.rate:g} Hz without the recorder: {sps0 / args.rate:.2f}x real '
                  f'time, {step0:.0f} us per step = {step0 / floor["waitset"]:.2f}x the wait-set round '
                  f'trip; the recorder adds {step_us - step0:.0f} us a step ({step_us / step0:.2f}x), '
                  f'CPU total {sum(v[0] for v in cpu0.values()) * 1e6:.0f} us a step without it   '
                  f'[{_load()}]', flush=True)
        counts, steps = bag_counts(bag, 1.0 / args.rate)
        streams = ('/fo/attitude', '/fo/imu', '/fo/torque_cmd', '/fo/reference', '/fo/setpoint')
        short = {t: _ranges(set(range(n)) - steps.get(t, set())) for t in streams
                 if not set(range(n)) <= steps.get(t, set())}
        print(f'  bag: {sum(counts.values())} messages; ' + ', '.join(f'{t} {c}' for t, c in sorted(counts.items()))
              + (f'; INCOMPLETE, steps missing: {short}' if short
                 else f'; every stream has all {n} steps'),
              flush=True)

        if not args.skip_wall:
            for rate in (float(r) for r in args.rates.split(',') if r):
                d, _, _ = run_suite('wall', rate, args.wall_seconds, os.path.join(tmp, f'wall{rate:g}'))
                steps, misses = int(d.get('steps', 0)), int(d.get('deadline_misses', 0))
                print(f'wall clock at {rate:g} Hz with the recorder: {misses} of {steps} deadlines missed = '
                      f'{100.0 * misses / max(steps, 1):.2f} %; lateness p50 {d.get("lateness_p50_us", float("nan")):.0f}'
                      f' us, p99 {d.get("lateness_p99_us", float("nan")):.0f} us; round trip p50 '
                      f'{d.get("round_trip_p50_us", float("nan")):.0f} us, p99 {d.get("round_trip_p99_us", float("nan")):.0f}'
                      f' us   [{_load()}]', flush=True)
    finally:
        for h in hogs:
            h.kill()
            h.wait()
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
