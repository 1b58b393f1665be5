"""Wall-clock tracking of the node suite over real DDS, against the offline run at 1 kHz and at
the flight's own rate (what the lockstep suite flies, bit-equal to offline at that rate).

Wall-clock Python nodes on a shared 2-core machine: the tracking quality depends on scheduling
(measured 1.1-1.9x the offline RMS on a quiet machine, 3.5x to divergence under load), so it is
measured here and printed, never asserted in the tests. --hogs starts that many busy-loop
processes beside the suite.
Usage: python benchmarks/wall_tracking.py [--flights 2] [--rate 500] [--hogs 0]
       [--algorithm asc] [--params-file config/asc_robust.yaml]
"""
import argparse
import os
import subprocess
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', '44')

import rclpy  # noqa: E402

from fo_control_ros.control import load_params, make_controller  # noqa: E402
from fo_control_ros.nodes.monitor import Monitor  # noqa: E402
from fo_control_ros.nodes.suite import Suite, SuiteOptions  # noqa: E402
from fo_control_ros.simulation.metrics import compute_metrics  # noqa: E402
from fo_control_ros.simulation.runner import run  # noqa: E402
from fo_control_ros.simulation.scenario import load_scenario  # noqa: E402

FLY = 12.0          # seconds of flight used for the RMS (window t >= 5 s, as the offline metric)


def _tracking_wall(monitor, t_first):
    """(t, y, y_m): each attitude with the reference model output interpolated to its stamp (both
    streams are stamped with the wall clock; pairing with the previous sample instead would add up to
    a period of reference motion, ~3e-4 rad at 2 ms, to the error)."""
    with monitor.lock:
        att = sorted(monitor.attitude.items())
        ref = sorted((s, v[0][:3]) for s, v in monitor.reference.items() if v[0] is not None)
    rs = np.array([s for s, _ in ref], dtype=float)
    rv = np.array([v for _, v in ref])
    st = np.array([s for s, _ in att], dtype=float)
    y = np.array([a for _, a in att])
    keep = (st >= t_first) & (st >= rs[0]) & (st <= rs[-1])
    y_m = np.stack([np.interp(st[keep], rs, rv[:, i]) for i in range(3)], axis=1)
    return (st[keep] - t_first) * 1e-9, y[keep], y_m


def _fly_wall(ctx, tmp_path, attempt, rate, algorithm='asc', params_file=None):
    """One wall-clock flight at `rate` Hz of the suite; (RMS ROS, RMS offline) as totals and per axis."""
    # only what the RMS needs: every callback in this process takes CPU from the nodes on 2 cores
    monitor = Monitor('wall', name=f'fo_test_wall_monitor{attempt}', context=ctx, imu=False, torque=False)
    # While measuring tracking, a generous input_timeout: on a loaded 2-core machine scheduling stalls
    # of 20+ ms happen, and each would (correctly) trigger the zero-torque failsafe. The failsafe is
    # checked in the next test with the default 20 ms.
    # The plant starts once controller, reference model and this monitor listen to it, and the
    # reference model once controller and monitor listen to it: the run is seen from its first step.
    opts = SuiteOptions(mode='wall', rate=rate, algorithm=algorithm, scenario='thesis_tracking',
                        params_files=[params_file] if params_file else [],
                        overrides={'controller': {'input_timeout': 0.1},
                                   'attitude_plant': {'wait_subscribers': 3},
                                   'reference_model': {'wait_subscribers': 2}})
    suite = Suite(opts, log_dir=str(tmp_path / f'logs{attempt}'))
    try:
        suite.start()
        # flight time starts with the reference model, which starts at the plant's first attitude
        if not monitor.wait_for(lambda m: any(d[3].get('steps', 0) > 0 for d in m.diagnostics), 120):
            raise SystemExit('the controller never stepped')
        with monitor.lock:
            first_cmd = min(monitor.reference)
            late = (min(monitor.attitude) - first_cmd) * 1e-9
        monitor.wait_for(lambda m: max(m.attitude, default=0) - first_cmd > FLY * 1e9, 240)
        t, y, y_m = _tracking_wall(monitor, first_cmd)
        sel = (t >= 5.0) & (t <= FLY)
        rms_ros = np.sqrt(np.mean((y_m[sel] - y[sel]) ** 2, axis=0))
        scenario = load_scenario('thesis_tracking').with_duration(FLY)
        params = load_params(algorithm, path=params_file)
        rms_off = compute_metrics(run(scenario, make_controller(algorithm, params, scenario.dt)),
                                  t_from=5.0)['rms']
        same = scenario.with_dt(1.0 / rate)
        rms_lock = compute_metrics(run(same, make_controller(algorithm, params, same.dt)),
                                   t_from=5.0)['rms']
        # The tracking error as one number: RMS of |y_m - y| (Euclidean over the three axes).
        total_ros, total_off = float(np.sqrt(np.sum(rms_ros ** 2))), float(np.sqrt(np.sum(rms_off ** 2)))
        total_lock = float(np.sqrt(np.sum(rms_lock ** 2)))
        print(f'wall {rate:g} Hz RMS per axis {rms_ros} total {total_ros:.3e}; offline (1 kHz) {rms_off} total '
              f'{total_off:.3e}; ratio {total_ros / total_off:.2f}; lockstep/offline at {rate:g} Hz total '
              f'{total_lock:.3e}, ratio {total_ros / total_lock:.2f}; samples {int(sel.sum())} of '
              f'{int((FLY - 5.0) * rate)}; first attitude seen {late * 1e3:.1f} ms after the first reference; '
              f'load {os.getloadavg()[0]:.1f}')

    finally:
        codes = suite.stop()
        monitor.close()
    print('exit codes', codes)
    return total_ros, total_off, total_lock


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--flights', type=int, default=2)
    ap.add_argument('--rate', type=float, default=500.0)
    ap.add_argument('--hogs', type=int, default=0, help='busy-loop processes started beside the suite')
    ap.add_argument('--algorithm', default='asc', help='controller (default asc)')
    ap.add_argument('--params-file', default=None,
                    help="the controller's parameter file (default: its shipped one)")
    args = ap.parse_args()
    if args.params_file:
        args.params_file = os.path.abspath(args.params_file)
    hogs = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(args.hogs)]
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    ratios, lock = [], []
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for attempt in range(args.flights):
                total_ros, total_off, total_lock = _fly_wall(ctx, __import__('pathlib').Path(tmp), attempt,
                                                             args.rate, args.algorithm,
                                                             args.params_file)
                ratios.append(total_ros / total_off)
                lock.append(total_ros / total_lock)
    finally:
        rclpy.try_shutdown(context=ctx)
        for h in hogs:
            h.kill()
            h.wait()
    print(f'wall {args.rate:g} Hz flights, {args.hogs} hogs: RMS ratio to offline at 1 kHz (aim <= 2):',
          ['%.2f' % r for r in ratios], f'; to lockstep at {args.rate:g} Hz (aim <= 3):', ['%.2f' % r for r in lock])


if __name__ == '__main__':
    main()
