"""`fo-control demo`: the node suite flies a scenario (thesis_tracking, ASC, 20 s, lockstep by
default) while the recorder writes the bag; then the metrics and the thesis-style plots are
computed from the bag (bag.analysis.run_from_bag, the `fo-control analyze` logic) next to the
offline run of the same case.
"""
import json
import os
import shutil
import sys
import time

import numpy as np


def _progress_node(context):
    """A small node following the plant's /diagnostics (1 Hz) for a progress line."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from fo_control_ros.nodes import common as c
    from fo_control_ros.nodes.attitude_plant import TOPIC_PLANT_DIAGNOSTICS
    node = rclpy.create_node('fo_demo_progress', context=context)
    state = {'t': 0.0}

    def on_diag(msg):
        state.update(c.diagnostics_dict(msg, 'attitude_plant'))
    node.create_subscription(DiagnosticArray, TOPIC_PLANT_DIAGNOSTICS, on_diag, c.RELIABLE_QOS)
    return node, state


def _is_bag_dir(path):
    return os.path.isdir(path) and (os.path.isfile(os.path.join(path, 'metadata.yaml'))
                                    or any(f.endswith('.mcap') for f in os.listdir(path)))


def _jsonable(metrics):
    out = {}
    for k, v in metrics.items():
        if isinstance(v, np.ndarray):
            out[k] = v.tolist()
        elif isinstance(v, dict):
            out[k] = {kk: float(vv) for kk, vv in v.items()}
        else:
            out[k] = v
    return out


def demo_bag(output: str) -> str:
    """Where the demo records: OUTPUT/bag."""
    return os.path.join(os.path.abspath(output), 'bag')


def run_demo(args, opts) -> int:
    """The demo of `args` with the suite options `opts` (checked, recording to demo_bag)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from fo_control_ros.nodes.suite import Suite

    out = os.path.abspath(args.output)
    bag = opts.record
    if args.duration <= 0:
        raise ValueError('--duration must be > 0 s for the demo')
    os.makedirs(out, exist_ok=True)
    if os.path.exists(bag):
        if not _is_bag_dir(bag):
            raise ValueError(f'--output {out}: {bag} exists and is not a bag directory; choose '
                             'another --output')
        shutil.rmtree(bag)  # a previous demo's bag
    logs = os.path.join(out, 'logs')
    print(f'fo-control demo: {opts.scenario} with {opts.algorithm} for {opts.duration:g} s, '
          f'{opts.mode} mode at {opts.rate:g} Hz; nodes in separate processes over DDS '
          f'(ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID", "0")}); recording to {bag}',
          flush=True)

    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    suite = Suite(opts, log_dir=logs)
    started = time.monotonic()
    ended = None
    try:
        node, state = _progress_node(context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        suite.start()
        last_print = 0.0
        while ended is None:
            executor.spin_once(timeout_sec=0.2)
            ended = suite.poll()
            now = time.monotonic()
            if now - last_print >= 5.0:
                last_print = now
                print(f'  t = {state.get("t", 0.0):6.2f} / {opts.duration:g} s simulated, '
                      f'{now - started:5.1f} s wall', flush=True)
            if now - started > 60 + 20 * opts.duration:
                print('fo-control demo: the suite did not finish in time; stopping it',
                      file=sys.stderr)
                break
    except KeyboardInterrupt:
        print('fo-control demo: interrupted; stopping the suite', file=sys.stderr)
        suite.stop()
        return 130
    finally:
        codes = suite.stop()
        try:
            node.destroy_node()
        except Exception:
            pass
        rclpy.try_shutdown(context=context)
    wall = time.monotonic() - started
    if ended is None or ended != ('attitude_plant', 0):
        print(f'fo-control demo: the suite ended early: {ended} (exit codes {codes}); '
              f'logs in {logs}', file=sys.stderr)
        return 1
    print(f'suite finished: {opts.duration:g} s simulated in {wall:.1f} s wall; exit codes '
          + ', '.join(f'{n}={c}' for n, c in codes.items()), flush=True)
    return _analyse(opts, bag, out, logs, compare=not args.no_offline)


def _analyse(opts, bag, out, logs, compare=True) -> int:
    from fo_control_ros.bag.analysis import run_from_bag
    from fo_control_ros.simulation.metrics import compute_metrics, format_table
    from fo_control_ros.simulation.plots import plot_runs

    name = f'ROS {opts.mode} ({opts.algorithm})'
    result = run_from_bag(bag, name=name, scenario=opts.scenario)
    t_from = min(5.0, float(result.t[-1]) / 2)
    rows = {name: compute_metrics(result, t_from=t_from)}
    runs = {name: result}
    if compare:
        from fo_control_ros.control import make_controller
        from fo_control_ros.simulation.runner import run
        from fo_control_ros.simulation.scenario import load_scenario
        scenario = load_scenario(opts.scenario).with_duration(opts.duration)
        if abs(scenario.dt - 1.0 / opts.rate) > 1e-12:
            scenario = scenario.with_dt(1.0 / opts.rate)
        offline = run(scenario,
                      make_controller(opts.algorithm, None, scenario.dt, vehicle=scenario.vehicle),
                      name=f'offline ({opts.algorithm})')
        rows[offline.name] = compute_metrics(offline, t_from=t_from)
        runs[offline.name] = offline
    print(f'\nmetrics from the bag ({len(result.t)} steps, t >= {t_from:g} s):')
    table = format_table(rows)
    print(table)
    if compare:
        diff = np.abs(rows[name]['rms'] - rows[offline.name]['rms'])
        print(f'|RMS(ROS) - RMS(offline)| per axis: {", ".join(f"{d:.2e}" for d in diff)} rad'
              + (' (lockstep reproduces the offline step order)' if opts.mode == 'lockstep'
                 else ''))
    plots = plot_runs(runs, os.path.join(out, 'plots'),
                      title=f'{opts.scenario}: {opts.algorithm} over ROS 2')
    with open(os.path.join(out, 'metrics.txt'), 'w') as f:
        f.write(table + '\n')
    with open(os.path.join(out, 'metrics.json'), 'w') as f:
        json.dump({k: _jsonable(v) for k, v in rows.items()}, f, indent=2)
    print(f'\nbag:      {bag}   (ros2 bag info / Foxglove / rosbags; fo-control analyze {bag})')
    print(f'plots:    {os.path.join(out, "plots")}  ({len(plots)} PNG: '
          + ', '.join(os.path.basename(p) for p in plots) + ')')
    print(f'metrics:  {os.path.join(out, "metrics.txt")}, {os.path.join(out, "metrics.json")}')
    print(f'node logs: {logs}')
    return 0
