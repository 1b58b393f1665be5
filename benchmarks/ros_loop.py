"""ROS loop timings on this machine, in one run (numbers printed, never asserted):

1. raw rclpy ping-pong round trip (two processes, Vector3Stamped, best-effort depth 1 like the
   suite's wall-clock streams, the classic executor like our nodes): p50 / p99
2. our closed-loop step round trip at 1 kHz wall clock: the plant publishes attitude+imu of a step,
   the controller (ASC) answers with the torque stamped for that step; measured in the plant from
   publish to the answer's arrival: p50 / p99
3. the plant's deadline-miss rate at 1 kHz wall clock (a measurement out more than one period
   after its release)
4. recorder throughput with zero drops (benchmarks/recorder_throughput.py measure())

Aims: closed-loop p99 <= 2x raw ping-pong p99; misses < 1 %; recorder >= 20k msg/s.
Usage: python benchmarks/ros_loop.py [--seconds 12] [--pings 3000] [--no-recorder]
"""
import argparse
import os
import subprocess
import sys
import textwrap
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

PONG = textwrap.dedent('''
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from fo_control_ros.nodes import common as c
    rclpy.init()
    try:
        node = rclpy.create_node('fo_bench_pong')
        pub = node.create_publisher(Vector3Stamped, '/fo_bench/pong', c.SENSOR_QOS)
        node.create_subscription(Vector3Stamped, '/fo_bench/ping', pub.publish, c.SENSOR_QOS)
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        rclpy.try_shutdown()
''')


# This process's own rclpy nodes and the ones it starts must share one domain: set it here, once.
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', '43')


def _env():
    env = dict(os.environ)
    env['PYTHONPATH'] = ROOT + os.pathsep + env.get('PYTHONPATH', '')
    return env


def ping_pong(n=3000, period=1e-3):
    """Round trips (s) of n pings, one in flight at a time, paced at `period`."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from geometry_msgs.msg import Vector3Stamped
    from fo_control_ros.nodes import common as c
    pong = subprocess.Popen([sys.executable, '-c', PONG], env=_env())
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    rtt, got = [], []
    try:
        node = rclpy.create_node('fo_bench_ping', context=ctx)
        pub = node.create_publisher(Vector3Stamped, '/fo_bench/ping', c.SENSOR_QOS)
        node.create_subscription(Vector3Stamped, '/fo_bench/pong', lambda m: got.append(time.perf_counter()),
                                 c.SENSOR_QOS)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + 60
        while (pub.get_subscription_count() == 0 or node.count_publishers('/fo_bench/pong') == 0) \
                and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        # warm up until pongs come back
        while not got and time.monotonic() < deadline:
            pub.publish(c.vector3_msg(0, [0.0, 0.0, 0.0]))
            ex.spin_once(timeout_sec=0.05)
        if not got:
            raise RuntimeError('ping-pong: no pong within 60 s (pong process not discovered)')
        lost = 0
        for i in range(n):
            got.clear()
            t0 = time.perf_counter()
            pub.publish(c.vector3_msg(i, [float(i), 0.0, 0.0]))
            while not got and time.perf_counter() - t0 < 0.1:
                ex.spin_once(timeout_sec=0.1)
            if got:
                rtt.append(got[0] - t0)
            else:
                lost += 1
            pause = t0 + period - time.perf_counter()
            if pause > 0:
                time.sleep(pause)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        pong.send_signal(2)
        pong.wait(timeout=20)
    return np.asarray(rtt), lost


def closed_loop(seconds=12.0, rate=1000.0):
    """Wall-clock suite at `rate`; the plant's diagnostics carry round trips and deadline misses."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from diagnostic_msgs.msg import DiagnosticArray
    from fo_control_ros.nodes import common as c
    from fo_control_ros.nodes.attitude_plant import TOPIC_PLANT_DIAGNOSTICS
    from fo_control_ros.nodes.suite import Suite, SuiteOptions
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    last = {}
    suite = Suite(SuiteOptions(mode='wall', rate=rate, algorithm='asc', duration=seconds), env=_env(), quiet=True)
    try:
        node = rclpy.create_node('fo_bench_loop', context=ctx)
        node.create_subscription(DiagnosticArray, TOPIC_PLANT_DIAGNOSTICS,
                                 lambda m: last.update(c.diagnostics_dict(m, 'attitude_plant')), c.RELIABLE_QOS)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        suite.start()
        deadline = time.monotonic() + seconds + 120
        while suite.poll() is None and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:  # the plant's final diagnostics
            ex.spin_once(timeout_sec=0.1)
        node.destroy_node()
    finally:
        suite.stop()
        rclpy.try_shutdown(context=ctx)
    return last


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--seconds', type=float, default=12.0, help='closed-loop run length (s)')
    ap.add_argument('--pings', type=int, default=3000)
    ap.add_argument('--no-recorder', action='store_true', help='skip the recorder throughput part')
    args = ap.parse_args(argv)
    try:
        load = os.getloadavg()
        print(f'machine: {os.cpu_count()} cores, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}')
    except OSError:
        pass

    rtt, lost = ping_pong(args.pings)
    p50, p99 = np.percentile(rtt, [50, 99]) * 1e6
    print(f'raw rclpy ping-pong round trip ({len(rtt)} pings, {lost} lost): p50 {p50:.0f} us, p99 {p99:.0f} us')

    d = closed_loop(args.seconds)
    if 'round_trip_p99_us' not in d:
        print(f'closed loop: no round trips reported (plant diagnostics: {d})')
        return 1
    l50, l99 = d['round_trip_p50_us'], d['round_trip_p99_us']
    steps, misses = d.get('steps', 0), d.get('deadline_misses', 0)
    print(f'closed-loop step round trip plant -> controller (asc) -> plant at 1 kHz '
          f'({int(d.get("round_trips", 0))} steps): p50 {l50:.0f} us, p99 {l99:.0f} us '
          f'-> p99 ratio to raw ping-pong {l99 / p99:.2f} (aim <= 2)')
    print(f'deadline misses at 1 kHz wall clock: {int(misses)} of {int(steps)} steps = '
          f'{100.0 * misses / max(steps, 1):.2f} % (aim < 1 %); measurement lateness p50 '
          f'{d.get("lateness_p50_us", float("nan")):.0f} us, p99 {d.get("lateness_p99_us", float("nan")):.0f} us')

    if not args.no_recorder:
        sys.path.insert(0, os.path.join(ROOT, 'benchmarks'))
        try:
            import recorder_throughput
        except ImportError as exc:
            print(f'recorder throughput: benchmarks/recorder_throughput.py not importable ({exc})')
        else:
            r = recorder_throughput.measure()
            print(f'recorder throughput with zero drops: {r["max_zero_drop_rate"]:.0f} msg/s (aim >= 20000)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
