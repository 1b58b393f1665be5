"""Recorder throughput: messages/s the `recorder` node writes with zero drops.

A publisher process sends geometry_msgs/Vector3Stamped (44-byte CDR) on /fo/attitude at a series of
target rates, `duration` seconds each (reliable, keep-last 20000), waiting for all acknowledgements
between phases; then a flood phase sends as fast as it can. The recorder (its own process, default
parameters except the output) writes the bag; afterwards the bag is read back and every phase's
messages are counted (header.stamp.sec = phase, nanosec = sequence number), so "zero drops" means
every sent message is in the bag. Prints one table; `measure()` returns the numbers as a dict
(benchmarks/ros_loop.py calls it).

    python benchmarks/recorder_throughput.py [--rates 5000,10000,20000,30000,40000] [--duration 2]
"""
import argparse
import json
import os
import signal
import struct
import subprocess
import sys
import tempfile
import textwrap

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

PUBLISHER = textwrap.dedent('''
    import json, struct, sys, time
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
    from rclpy.serialization import serialize_message
    from geometry_msgs.msg import Vector3Stamped
    cfg = json.loads(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node('fo_bench_publisher')
    pub = node.create_publisher(Vector3Stamped, '/fo/attitude',
                                QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20000,
                                           reliability=ReliabilityPolicy.RELIABLE))
    end = time.monotonic() + 60
    while pub.get_subscription_count() == 0 and time.monotonic() < end:
        time.sleep(0.05)
    time.sleep(1.0)
    m = Vector3Stamped(); m.header.frame_id = 'b'; m.vector.x = 1.0
    tpl = serialize_message(m)
    head, tail = tpl[:4], tpl[12:]
    pack = struct.Struct('<iI').pack
    publish = pub.publish
    out = []
    for phase, rate in enumerate(cfg['rates'] + [0]):
        n = int(rate * cfg['duration']) if rate else cfg['flood']
        t0 = time.perf_counter()
        if rate:
            batch = max(1, int(rate / 1000))  # one batch per millisecond
            sent = 0
            while sent < n:
                for _ in range(min(batch, n - sent)):
                    publish(head + pack(phase, sent) + tail)
                    sent += 1
                due = t0 + sent / rate
                while True:
                    left = due - time.perf_counter()
                    if left <= 0:
                        break
                    if left > 2e-4:
                        time.sleep(1e-4)
        else:
            for i in range(n):
                publish(head + pack(phase, i) + tail)
        elapsed = time.perf_counter() - t0
        pub.wait_for_all_acked(Duration(seconds=30))
        out.append({'phase': phase, 'target_rate': rate, 'sent': n, 'send_rate': n / elapsed})
        time.sleep(0.5)
    time.sleep(1.0)
    print('RESULT ' + json.dumps(out), flush=True)
    node.destroy_node(); rclpy.try_shutdown()
''')


def _env(domain_id):
    e = dict(os.environ)
    e['PYTHONPATH'] = ROOT + (os.pathsep + e['PYTHONPATH'] if e.get('PYTHONPATH') else '')
    e['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if domain_id is not None:
        e['ROS_DOMAIN_ID'] = str(domain_id)
    e.setdefault('ROS_DOMAIN_ID', '41')
    return e


def measure(rates=(5000, 10000, 20000, 30000, 40000), duration=2.0, flood=40000, domain_id=None, workdir=None,
            timeout=600.0) -> dict:
    """Run the recorder against a publisher process; returns
    {'phases': [{'target_rate', 'sent', 'send_rate', 'recorded', 'drops'}], 'flood': {...},
     'max_zero_drop_rate': msg/s (highest achieved send rate of a phase with zero drops), 'bag': path}."""
    from fo_control_ros.bag import BagReader

    env = _env(domain_id)
    workdir = workdir or tempfile.mkdtemp(prefix='fo_recorder_bench_')
    bag = os.path.join(workdir, 'bench_bag')
    rec = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.nodes.recorder', '--ros-args',
                            '-p', f'output:={bag}', '-p', 'discovery_period:=0.2'],
                           env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    log = []
    while True:  # until the recorder is up (its start-up summary line), so its CPU count starts there
        line = rec.stdout.readline()
        log.append(line)
        if not line or ('recorder:' in line and '-> ' in line):
            break
    cpu0 = _cpu_seconds(rec.pid)
    try:
        cfg = {'rates': [float(r) for r in rates], 'duration': float(duration), 'flood': int(flood)}
        pub = subprocess.run([sys.executable, '-c', PUBLISHER, json.dumps(cfg)], env=env,
                             capture_output=True, text=True, timeout=timeout)
    finally:
        cpu1 = _cpu_seconds(rec.pid)
        rec.send_signal(signal.SIGINT)
        rec_out, _ = rec.communicate(timeout=120)
        rec_out = ''.join(log) + rec_out
    lines = [ln for ln in pub.stdout.splitlines() if ln.startswith('RESULT ')]
    if pub.returncode != 0 or not lines:
        raise RuntimeError(f'publisher failed ({pub.returncode}): {pub.stderr[-2000:]}')
    phases = json.loads(lines[0][len('RESULT '):])
    counts = {}
    first = {}
    last = {}
    unpack = struct.Struct('<iI').unpack_from
    for m in BagReader(bag):
        phase, seq = unpack(m.data, 4)
        counts[phase] = counts.get(phase, 0) + 1
        first.setdefault(phase, m.log_time)
        last[phase] = m.log_time
    for p in phases:
        p['recorded'] = counts.get(p['phase'], 0)
        p['drops'] = p['sent'] - p['recorded']
        span = (last.get(p['phase'], 0) - first.get(p['phase'], 0)) * 1e-9
        p['record_rate'] = (p['recorded'] - 1) / span if span > 0 else float('nan')
    flood_phase = phases[-1]
    zero = [p['send_rate'] for p in phases[:-1] if p['drops'] == 0]
    if flood_phase['drops'] == 0:
        zero.append(flood_phase['send_rate'])
    total = sum(counts.values())
    cpu_us = (cpu1 - cpu0) / total * 1e6 if total and cpu1 is not None and cpu0 is not None else float('nan')
    return {'phases': phases[:-1], 'flood': flood_phase, 'max_zero_drop_rate': max(zero) if zero else 0.0,
            'recorder_cpu_us_per_msg': cpu_us, 'recorder_capacity_per_core': 1e6 / cpu_us if cpu_us > 0 else 0.0,
            'bag': bag, 'recorder_exit': rec.returncode, 'recorder_log': rec_out[-1000:]}


def _cpu_seconds(pid):
    """utime + stime of a process (Linux /proc), None elsewhere."""
    try:
        with open(f'/proc/{pid}/stat') as f:
            fields = f.read().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        return None


def format_result(res) -> str:
    rows = ['phase        target/s    sent/s    sent  recorded  drops  record/s']
    for p in res['phases'] + [res['flood']]:
        name = f'{int(p["target_rate"])}' if p['target_rate'] else 'flood'
        rows.append(f'{name:<10} {p["target_rate"]:>10.0f} {p["send_rate"]:>9.0f} {p["sent"]:>7d} '
                    f'{p["recorded"]:>9d} {p["drops"]:>6d} {p["record_rate"]:>9.0f}')
    aim = '' if res['max_zero_drop_rate'] >= 20000 else '  -- BELOW AIM'
    limit = ('; limited by what the publisher process could send' if res['flood']['drops'] == 0 else
             '; the flood phase dropped messages')
    rows.append(f'recorder throughput with zero drops: {res["max_zero_drop_rate"]:.0f} msg/s (aim >= 20000){aim}{limit}')
    rows.append(f'recorder CPU per message: {res["recorder_cpu_us_per_msg"]:.1f} us '
                f'(= {res["recorder_capacity_per_core"]:.0f} msg/s on one free core)')
    return '\n'.join(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--rates', default='5000,10000,20000,30000,40000', help='comma-separated target rates (msg/s)')
    ap.add_argument('--duration', type=float, default=2.0, help='seconds per phase')
    ap.add_argument('--flood', type=int, default=40000, help='messages in the as-fast-as-possible phase')
    ap.add_argument('--json', action='store_true', help='also print the result as JSON')
    args = ap.parse_args(argv)
    res = measure([float(r) for r in args.rates.split(',') if r], args.duration, args.flood)
    print(format_result(res))
    if args.json:
        print(json.dumps({k: v for k, v in res.items() if k != 'recorder_log'}, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
