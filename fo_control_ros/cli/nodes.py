"""`fo-control` subcommands of nodes/: `up` (the suite, a process per node) and `demo`."""
import os

MODES = ('lockstep', 'wall')
ALGORITHMS = ('asc', 'dsac', 'fodsac', 'sac', 'pid')


def _suite_args(p, duration_default):
    p.add_argument('--mode', choices=MODES, default='lockstep',
                   help='lockstep: plant publishes /clock, deterministic and faster than real '
                        'time (default); wall: fixed-rate loops on the wall clock')
    p.add_argument('--algorithm', type=_algorithms, default=['asc'], metavar='|'.join(ALGORITHMS),
                   help='controller (default asc); with --vehicles N one for all or a comma '
                        'list, one per vehicle (asc,pid)')
    p.add_argument('--scenario', default='thesis_tracking',
                   help='scenario name or YAML path (default thesis_tracking)')
    p.add_argument('--rate', type=float, default=1000.0,
                   help='step rate in Hz, 100-2000 (default 1000)')
    p.add_argument('--duration', type=float, default=duration_default,
                   help='simulated seconds; the suite stops when the plant is done (default '
                        f'{duration_default:g}'
                        + (', 0 = until Ctrl-C)' if duration_default == 0 else ')'))
    p.add_argument('--params-file', action='append', default=[], metavar='YAML',
                   help='extra ROS parameter file for every node (repeatable)')


def _algorithms(text: str) -> list:
    """--algorithm: one name, or a comma list (one per vehicle of --vehicles)."""
    names = [a.strip() for a in text.split(',') if a.strip()]
    bad = [a for a in names if a not in ALGORITHMS]
    if not names or bad:
        import argparse
        raise argparse.ArgumentTypeError(f"{text!r}: one of {', '.join(ALGORITHMS)}, or a comma "
                                         'list of them (one per vehicle)')
    return names


def _options(args, record=None):
    from fo_control_ros.nodes.suite import SuiteOptions, check_options
    if not 100.0 <= args.rate <= 2000.0:
        raise ValueError(f'--rate {args.rate:g} out of range: allowed [100, 2000] Hz')
    if args.duration < 0:
        raise ValueError(f'--duration {args.duration:g} out of range: allowed >= 0 s')
    algorithms = args.algorithm if isinstance(args.algorithm, list) else [args.algorithm]
    if len(algorithms) > 1 and getattr(args, 'vehicles', 1) != len(algorithms):
        raise ValueError(f'--algorithm {",".join(algorithms)}: {len(algorithms)} controllers '
                         f'for {getattr(args, "vehicles", 1)} vehicle(s); give one, or one per '
                         'vehicle (--vehicles)')
    for f in args.params_file:
        if not os.path.isfile(f):
            raise FileNotFoundError(f'--params-file {f}: no such file')
    # before any node starts: a bad scenario would otherwise end the plant and reference model with
    # a traceback each
    from fo_control_ros.simulation.scenario import load_scenario
    load_scenario(args.scenario)
    return check_options(SuiteOptions(mode=args.mode, rate=args.rate, scenario=args.scenario,
                                      algorithm=algorithms[0], duration=args.duration,
                                      record=record, params_files=list(args.params_file),
                                      namespace=getattr(args, 'namespace', '') or ''))


def connect_options(opts, url: str, flavour: str, target_system: int = 1):
    """The suite flying an external autopilot over MAVLink: mavlink_bridge (body rates, wall clock)
    in place of the plant, with reference model and controller (config/body_rate.yaml for the ASC:
    its output is a body-rate setpoint). Arm and switch with the bridge's ~/arm and ~/offboard; at
    the switch it publishes /fo/reset and controller and reference restart there."""
    from fo_control_ros.paths import share_path
    if opts.mode != 'wall':
        raise ValueError(
            'up --connect: an external autopilot runs on its own clock; use --mode wall')
    from fo_control_ros.cli.mavlink import body_rate_params
    files = [share_path('config', 'mavlink_body_rate.yaml')]
    # refused here, in one line, rather than by the controller node after start-up
    import yaml
    own = [f for f in opts.params_files      # a controller section: controller, /**/controller
           if any(str(k).rsplit('/', 1)[-1] == 'controller'
                  for k in (yaml.safe_load(open(f)) or {}))]
    if own:
        for f in own:
            body_rate_params(opts.algorithm, f)
    else:
        body_rate_params(opts.algorithm)
    if opts.algorithm == 'asc':
        files.append(share_path('config', 'body_rate.yaml'))
    bridge = {'connection': url, 'flavour': flavour, 'output_mode': 'body_rate', 'mode': 'wall',
              'stream_rate_attitude': float(opts.rate), 'setpoint_rate': float(opts.rate),
              'target_system': int(target_system)}
    # The controller's input watchdog at the bridge's output timeout: an attitude sample 20-30 ms
    # late over DDS on a loaded machine is not a lost input (the autopilot keeps flying the last
    # rates meanwhile), and a 20 ms watchdog answered it with zero rates and, after a gap,
    # an adaptive-state reset in mid-air. The bridge's own guard takes over a controller that is
    # really gone (controller_lost_time).
    ctl = {'input_timeout': 0.1}
    opts.params_files = files + list(opts.params_files)
    opts.overrides = {**opts.overrides, 'mavlink_bridge': bridge,
                      'controller': {**opts.overrides.get('controller', {}), **ctl}}
    opts.nodes = ('mavlink_bridge', 'reference_model', 'controller')
    return opts


def _up(args) -> int:
    from fo_control_ros.nodes.suite import Suite, supervise
    record = os.path.abspath(args.record) if args.record else None
    if args.rate is None:
        args.rate = 250.0 if args.connect else 1000.0
    if args.mode is None:
        args.mode = 'wall' if args.connect else 'lockstep'
    opts = _options(args, record)
    if args.connect:
        opts = connect_options(opts, args.connect, args.flavour or 'px4', args.target_system)
    elif args.flavour is not None:
        raise ValueError('up --flavour: only with --connect URL')
    if args.fly:
        if not args.connect:
            raise ValueError('up --fly: only with --connect URL')
        return _up_fly(args, opts)
    fleet = None
    if args.vehicles != 1:
        from fo_control_ros.nodes.suite import fleet_options
        if args.connect or args.namespace:
            raise ValueError('up --vehicles: the simulated vehicles uav1..uavN (not with '
                             '--connect or --namespace)')
        fleet = fleet_options(opts, args.vehicles, args.algorithm)
    suite = Suite(opts, log_dir=args.log_dir, fleet=fleet)
    return supervise(suite, timeout=args.timeout)


def _up_fly(args, opts) -> int:
    import json
    from fo_control_ros.nodes.fly import fly_connected, format_connected
    from fo_control_ros.simulation.scenario import load_scenario
    scenario = load_scenario(args.scenario)
    duration = float(args.duration or scenario.duration)
    opts.duration = 0.0       # the nodes run until stopped; the flight counts its own time
    opts.overrides['mavlink_bridge']['takeoff_alt'] = float(args.takeoff_alt)
    print(f'fo-control up --fly: {args.connect} ({args.flavour or "px4"}), take-off to '
          f'{args.takeoff_alt:g} m, {scenario.name} {duration:g} s, {opts.algorithm} at '
          f'{opts.rate:g} Hz, then land', flush=True)
    from fo_control_ros.cli import stop_signals_interrupt
    try:
        with stop_signals_interrupt(defer=True) as stop:
            s = fly_connected(opts, duration, t_from=scenario.t_from,
                              log=lambda m: print(f'fo-control up: {m}', flush=True),
                              log_dir=args.log_dir, stop_requested=stop)
    except RuntimeError as exc:
        print(f'fo-control up --fly: {exc}', flush=True)
        return 1
    print(format_connected(s), flush=True)
    if args.log_dir:
        with open(os.path.join(args.log_dir, 'summary.json'), 'w') as f:
            json.dump(s, f, indent=1)
    from fo_control_ros.mavlink.external import verdict
    why = verdict(s)
    if s['flown_s'] < duration - 0.1 and not why:
        why = f'flown {s["flown_s"]:.1f} s of {duration:g} s'
    print('fo-control up: flight as planned' if not why else
          f'fo-control up: flight NOT as planned: {why}', flush=True)
    return 0 if not why else 1


def _demo(args) -> int:
    from fo_control_ros.nodes.demo import demo_bag, run_demo
    # every input checked before anything is started, created or removed
    return run_demo(args, _options(args, record=demo_bag(args.output)))


def cmd_replay(args):
    ros_args = ['replay', '--ros-args', '-p', f'bag:={os.path.abspath(args.bag)}',
                '-p', f'rate:={float(args.rate)}', '-p',
                f'loop:={"true" if args.loop else "false"}',
                '-p', f'start_offset:={float(args.start_offset)}', '-p',
                f'clock:={float(args.clock)}',
                '-p', f'wait_for_subscribers:={int(args.wait_for_subscribers)}']
    if args.topics:
        ros_args += ['-p', 'topics:=[' + ','.join(f"'{t}'" for t in args.topics) + ']']
    if args.remap:
        ros_args += ['-p', 'remap:=[' + ','.join(f"'{r}'" for r in args.remap) + ']']
    if args.qos_overrides:
        ros_args += ['-p', f'qos_overrides:={os.path.abspath(args.qos_overrides)}']
    from fo_control_ros.nodes import replay  # imports rclpy: only for this command
    return replay.main(ros_args)


def register(sub):
    """Add this subpackage's subcommands to the fo-control parser."""
    p = sub.add_parser('up',
                       help='start the node suite (plant, reference model, controller), a process '
                            'per node',
                       description='Start attitude_plant, reference_model and controller (and the '
                                   'recorder with --record) as separate processes with the '
                                   'parameters of launch/sim.launch.py. Ctrl-C stops all; when '
                                   'one node ends the others are stopped and its exit code '
                                   'reported.')
    _suite_args(p, 0.0)
    p.add_argument('--record', metavar='BAG_DIR',
                   help='also run the recorder into this bag directory')
    p.add_argument('--connect', metavar='URL', default=None,
                   help='fly an external autopilot over MAVLink (e.g. udpin:127.0.0.1:14550): '
                        'mavlink_bridge (body rates) instead of the plant, wall clock, default '
                        'rate 250 Hz; arm and switch with /mavlink_bridge/arm and '
                        '/mavlink_bridge/offboard')
    p.add_argument('--flavour', choices=('px4', 'ardupilot'), default=None,
                   help='autopilot flavour for --connect (default px4)')
    p.add_argument('--target-system', type=int, default=1, metavar='SYSID',
                   help='with --connect: the autopilot\'s MAVLink system id (default 1)')
    p.add_argument('--log-dir', metavar='DIR', help='write each node\'s output to DIR/<node>.log')
    p.add_argument('--fly', action='store_true',
                   help='with --connect: fly once over the bridge\'s services (take-off, '
                        'attitude mode, the scenario\'s references for --duration s or the '
                        'scenario\'s, land, disarm), print the measured flight, stop the suite')
    p.add_argument('--takeoff-alt', type=float, default=5.0,
                   help='--fly: take-off altitude above home (m, default 5)')
    p.add_argument('--timeout', type=float, default=None,
                   help='stop the suite after this many wall seconds')
    p.add_argument('--namespace', default='', metavar='NS',
                   help="the vehicle's ROS namespace (e.g. uav1): its topics are /NS/fo/..., its "
                        'nodes /NS/controller ..., its lockstep clock /NS/clock')
    p.add_argument('--vehicles', type=int, default=1, metavar='N',
                   help='fly N simulated vehicles in this ROS domain, namespaces uav1..uavN, each '
                        'with its own nodes (--algorithm a,b,... one per vehicle; per-vehicle '
                        'parameters under /uavK/<node>: in a --params-file), one --record bag')
    # --connect changes the defaults: wall clock at 250 Hz
    p.set_defaults(func=_up, mode=None, rate=None)

    p = sub.add_parser('demo',
                       help='fly the thesis tracking case with the ASC over ROS, record, analyse, '
                            'plot',
                       description='Run the node suite (lockstep by default) on thesis_tracking '
                                   'with the ASC for 20 s, record the bag, then print the metrics '
                                   'and write the thesis-style plots computed from the bag, next '
                                   'to the offline run of the same case.')
    _suite_args(p, 20.0)
    p.add_argument('--output', default='demo_output', metavar='DIR',
                   help='where bag, plots, metrics go')
    p.add_argument('--no-offline', action='store_true', help='skip the offline comparison run')
    p.set_defaults(func=_demo)

    p = sub.add_parser('replay', help='play a bag back over ROS 2 (ours, rosbag2 or rosbags bags)')
    p.add_argument('bag', help='bag directory or .mcap file')
    p.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1)')
    p.add_argument('--loop', action='store_true', help='repeat at the end')
    p.add_argument('--start-offset', type=float, default=0.0, help='skip the first seconds')
    p.add_argument('--topics', nargs='+', default=[], help='play only these topics')
    p.add_argument('--remap', action='append', default=[], metavar='FROM:=TO',
                   help='rename a topic (repeatable)')
    p.add_argument('--clock', type=float, default=0.0, metavar='HZ',
                   help='publish /clock at HZ (0: off)')
    p.add_argument('--qos-overrides', default='', metavar='YAML',
                   help='per-topic QoS overrides (rosbag2 format)')
    p.add_argument('--wait-for-subscribers', type=int, default=1, metavar='N',
                   help='wait (up to 10 s) until every topic has N subscribers, so the first '
                        'messages are not lost to discovery (default 1; 0: publish at once)')
    p.set_defaults(func=cmd_replay)
