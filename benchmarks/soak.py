"""Wall-clock soak of the suite (separate processes, real DDS): --minutes at --rate Hz, optionally
beside --hogs busy-loop processes. Printed, never asserted: tracking error per minute, the largest
adaptive gain, diagnostics levels seen, whether the plant diverged (it stops and says so), RSS
growth of each node from minute 1 to the end, the load average.

Usage: python benchmarks/soak.py [--minutes 10] [--rate 250] [--hogs 0] [--algorithm asc]
"""
import argparse
import os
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
from fo_control_ros.nodes.suite import Suite, SuiteOptions  # noqa: E402


def rss_kb(pid):
    try:
        with open(f'/proc/{pid}/status') as f:
            for line in f:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--minutes', type=float, default=10.0)
    ap.add_argument('--rate', type=float, default=250.0)
    ap.add_argument('--hogs', type=int, default=0, help='busy-loop processes started beside the suite')
    ap.add_argument('--algorithm', default='asc')
    args = ap.parse_args()
    out = tempfile.mkdtemp(prefix='fo_soak_')
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('fo_soak', context=ctx)
    lock = threading.Lock()
    ctrl, plant = [], []

    def on_ctrl(msg):
        d = c.diagnostics_dict(msg, 'controller')
        if not d:
            return on_plant(msg)
        with lock:
            ctrl.append((time.monotonic(), msg.status[0].level[0], msg.status[0].message, d))

    def on_plant(msg):
        d = c.diagnostics_dict(msg, 'attitude_plant')
        if not d:
            return
        with lock:
            plant.append((time.monotonic(), msg.status[0].level[0], msg.status[0].message, d))
    node.create_subscription(DiagnosticArray, c.TOPIC_DIAGNOSTICS, on_ctrl, c.RELIABLE_QOS)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    stop = []
    th = threading.Thread(target=lambda: [ex.spin_once(timeout_sec=0.1) for _ in iter(lambda: bool(stop), True)],
                          daemon=True)
    th.start()
    hogs = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(args.hogs)]
    opts = SuiteOptions(mode='wall', rate=args.rate, algorithm=args.algorithm, scenario='thesis_tracking',
                        overrides={'controller': {'input_timeout': 0.1, 'diagnostics_every': 25}})
    suite = Suite(opts, log_dir=os.path.join(out, 'logs'))
    loads, rss0, rss1 = [], {}, {}
    try:
        suite.start()
        t0 = time.monotonic()
        end = t0 + args.minutes * 60.0
        while time.monotonic() < end and suite.poll() is None:
            time.sleep(5.0)
            loads.append(os.getloadavg()[0])
            if not rss0 and time.monotonic() - t0 > 60.0:
                rss0 = {n: rss_kb(p.pid) for n, p in suite.procs.items()}
        ended = suite.poll()
        rss1 = {n: rss_kb(p.pid) for n, p in suite.procs.items()}
    finally:
        codes = suite.stop()
        for h in hogs:
            h.kill()
            h.wait()
        stop.append(1)
        th.join(timeout=5)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    with lock:
        rows = list(ctrl)
        prow = list(plant)
    print(f'soak: {args.algorithm} at {args.rate:g} Hz wall clock for {args.minutes:g} min, {args.hogs} hogs; '
          f'load average 1 min: mean {np.mean(loads):.1f}, max {np.max(loads):.1f}')
    print(f'ended early: {ended}' if ended else 'ran the full time')
    t_first = rows[0][0] if rows else 0.0
    print(f'{"minute":>6s} {"max|e| rad":>11s} {"rms e rad":>10s} {"max|K|":>10s} {"levels (0/1/2)":>16s}')
    for m in range(int(np.ceil(args.minutes))):
        sel = [r for r in rows if t_first + 60 * m <= r[0] < t_first + 60 * (m + 1)]
        if not sel:
            continue
        e = np.array([[r[3].get(f'track_error.{a}', np.nan) for a in c.AXES] for r in sel])
        k = max((abs(v) for r in sel for kk, v in r[3].items() if kk.startswith('K')), default=0.0)
        lv = [sum(1 for r in sel if r[1] == L) for L in (0, 1, 2)]
        print(f'{m:6d} {np.nanmax(np.abs(e)):11.3g} {np.sqrt(np.nanmean(e ** 2)):10.3g} {k:10.3g} '
              f'{"/".join(map(str, lv)):>16s}')
    div = [r for r in prow if r[3].get('diverged')]
    print('plant diverged: ' + (div[0][2] if div else 'no'))
    msgs = sorted({r[2] for r in rows if r[1] != 0})[:8]
    print('non-OK controller messages (first kinds): ' + ('; '.join(msgs) if msgs else 'none'))
    for n in rss1:
        a, b = rss0.get(n), rss1.get(n)
        if a and b:
            print(f'RSS {n}: {a / 1024:.1f} MiB at 1 min -> {b / 1024:.1f} MiB at the end ({(b - a) / a * 100:+.1f} %)')
    print(f'exit codes {codes}; logs in {out}')


if __name__ == '__main__':
    main()
