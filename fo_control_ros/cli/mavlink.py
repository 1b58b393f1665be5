"""`fo-control sitl` (the SITL-style vehicle) and `fo-control fly --sitl` (a loopback flight)."""
import os
import signal
import time


def _hostport(text):
    host, sep, port = text.rpartition(':')
    if not sep or not port.isdigit() or not (0 < int(port) < 65536):
        raise ValueError(f'--remote {text!r}: expected HOST:PORT with PORT in 1..65535')
    return (host or '127.0.0.1', int(port))


def cmd_sitl(args) -> int:
    from fo_control_ros.simulation.scenario import load_scenario
    from fo_control_ros.mavlink.link import load_signing_key
    from fo_control_ros.mavlink.vehicle import SitlVehicle, VehicleConfig
    scenario = load_scenario(args.scenario)
    plant = scenario.build_plant()
    rates = {}
    if args.attitude_rate is not None:
        rates['ATTITUDE'] = args.attitude_rate
    key = load_signing_key(args.signing_key_file) if args.signing_key_file else None
    cfg = VehicleConfig(flavour=args.flavour, host=args.host, port=args.port,
                        remotes=[_hostport(r) for r in args.remote], rates=rates,
                        lockstep=args.lockstep,
                        signing_key=key)
    v = SitlVehicle(plant, cfg)
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    v.start()
    print(f'SITL vehicle ({args.flavour}, {scenario.vehicle.name}, plant {1 / plant.dt:g} Hz'
          f'{", lockstep" if args.lockstep else ""}{", signing on" if key else ""}) on udp '
          f'{args.host}:{v.port}; sending to '
          f'{", ".join(f"{h}:{p}" for h, p in cfg.remotes) or "peers that call in"}',
          flush=True)
    t_end = None if args.duration is None else time.monotonic() + args.duration
    last = 0.0
    try:
        while not stop and (t_end is None or time.monotonic() < t_end):
            time.sleep(0.1)
            if args.status and time.monotonic() - last >= args.status:
                last = time.monotonic()
                st = v.state()
                print(f't={st["t"]:.1f}s mode={st["mode"]} armed={st["armed"]} '
                      f'rpy={st["angles"].round(3).tolist()} '
                      f'bad_datagrams={v.counters["bad_datagrams"]}',
                      flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        v.stop()
    return 0


def cmd_fly(args) -> int:
    if args.mode is None:
        args.mode = 'body_rate' if args.connect else 'torque'
    if args.connect:
        return _fly_external(args)
    if not args.sitl:
        raise ValueError('fly: give --sitl (loopback with the built-in SITL vehicle) or --connect '
                         'URL (an external autopilot, e.g. udpin:127.0.0.1:14550)')
    from fo_control_ros.control import load_params, make_controller
    from fo_control_ros.simulation.metrics import compute_metrics, format_table
    from fo_control_ros.simulation.scenario import load_scenario
    from fo_control_ros.mavlink.flight import fly_loopback, run_offline
    scenario = load_scenario(args.scenario)
    if args.duration is not None:
        scenario = scenario.with_duration(args.duration)
    rate = args.rate or (1000.0 if args.mode == 'torque' else 250.0)
    params = None
    if args.mode == 'body_rate':
        params = body_rate_params(args.controller, args.params)
    elif args.params:
        params = load_params(args.controller, args.params)
    outdir = args.output or os.path.join('sim_output', f'fly-{scenario.name}-{args.mode}')
    os.makedirs(outdir, exist_ok=True)
    if not args.in_process and not args.realtime:
        return _fly_ros(args, scenario, rate, params, outdir)
    print(f'loopback flight: {scenario.name} {scenario.duration:g} s, {args.controller}, mode '
          f'{args.mode}, {rate:g} Hz, {"lockstep" if not args.realtime else "real time"}',
          flush=True)
    flight = fly_loopback(scenario, make_controller(args.controller, params, dt=1.0 / rate,
                                                    vehicle=scenario.vehicle), mode=args.mode,
                          control_rate=rate, lockstep=not args.realtime,
                          log=lambda m: print(m, flush=True), vehicle_process=args.realtime)
    results = {'loopback': flight.to_run_result(scenario.name)}
    if not args.no_offline:
        off = run_offline(scenario, make_controller(args.controller, params, dt=1.0 / rate,
                                                    vehicle=scenario.vehicle), args.mode, rate)
        results['offline'] = off
    t_from = scenario.t_from
    metrics = {n: compute_metrics(r, t_from) for n, r in results.items()}
    table = format_table(metrics)
    lat = flight.latency * 1e6
    import numpy as np
    summary = (f'samples {len(flight.t)}, latency ATTITUDE->setpoint (incl. controller) p50 '
               f'{np.percentile(lat, 50):.0f} us p99 {np.percentile(lat, 99):.0f} us; bridge bad '
               f'datagrams {flight.bridge_state["bad_datagrams"]}, vehicle events: '
               + '; '.join(f'{t:.2f}s {e}' for t, e in flight.events))
    _write_table(outdir, table, summary)
    results['loopback'].save_npz(os.path.join(outdir, 'loopback.npz'))
    if not args.no_bag:
        from fo_control_ros.bag.runbag import write_run_bag
        bag = write_run_bag(results['loopback'], os.path.join(outdir, 'bag'),
                            controller_name=args.controller)
        print(f'bag: {bag}')
    _finish_plots(args, results, outdir, f'loopback {args.mode} vs offline')
    return 0 if metrics['loopback']['finite'] else 1


def _fly_external(args) -> int:
    import json
    from fo_control_ros.control import make_controller
    from fo_control_ros.simulation.scenario import load_scenario
    from fo_control_ros.mavlink.external import fly_external, format_summary
    if args.mode != 'body_rate':
        raise ValueError('fly --connect: only --mode body_rate (SET_ATTITUDE_TARGET body rates). '
                         'Torque mode (SET_ACTUATOR_CONTROL_TARGET) is not accepted over MAVLink '
                         'by current PX4 releases, nor by ArduPilot')
    scenario = load_scenario(args.scenario)
    if args.duration is not None:
        scenario = scenario.with_duration(args.duration)
    rate = args.rate or 250.0
    params = body_rate_params(args.controller, args.params)
    print(f'external flight: {args.connect} ({args.flavour}), {scenario.name} '
          f'{scenario.duration:g} s, {args.controller}, body_rate {rate:g} Hz, take-off to '
          f'{args.takeoff_alt:g} m', flush=True)
    from fo_control_ros.mavlink.bridge import CommandFailed
    from fo_control_ros.mavlink.external import verdict
    from fo_control_ros.cli import stop_signals_interrupt
    try:
        with stop_signals_interrupt():     # Ctrl-C, SIGTERM: the autopilot's hold, then land
            res, summary = fly_external(args.connect, args.flavour, scenario,
                                        make_controller(args.controller, params, dt=1.0 / rate,
                                                        vehicle=scenario.vehicle), rate=rate,
                                        takeoff_alt=args.takeoff_alt,
                                        log=lambda m: print(m, flush=True),
                                        autopilot_params=_name_values(args.set_param),
                                        max_body_rate=tuple(args.max_body_rate),
                                        target_system=args.target_system,
                                        airborne=args.airborne)
    except CommandFailed as exc:
        print(f'fly --connect: {exc}', flush=True)
        return 1
    except (OSError, RuntimeError) as exc:     # one line, never a traceback, for a user
        print(f'fly --connect: {type(exc).__name__}: {exc}', flush=True)
        return 1
    outdir = args.output or os.path.join('sim_output', f'fly-{args.flavour}-{scenario.name}')
    os.makedirs(outdir, exist_ok=True)
    line = format_summary(summary)
    print(line)
    with open(os.path.join(outdir, 'summary.json'), 'w') as f:
        json.dump(summary, f, indent=1)
    if len(res.t):
        res.to_run_result(scenario.name).save_npz(os.path.join(outdir, 'flight.npz'))
    print(f'output: {os.path.abspath(outdir)}')
    why = verdict(summary)
    print('flight: as planned' if not why else f'flight NOT as planned: {why}', flush=True)
    if summary.get('interrupted', '').startswith('interrupted'):
        return 130
    return 0 if not why else 1


TORQUE_SCALING = 'vehicle'   # the shipped torque files: gains normalised to the vehicle (N m)


def body_rate_params(algorithm, path=None) -> dict:
    """Controller parameters for body-rate output (the controller's u is a rate setpoint in
    rad/s). config/body_rate.yaml serves the ASC; any other algorithm needs its own file
    (config/body_rate_dsac.yaml, config/body_rate_pid.yaml are shipped, and for ArduCopter's rate
    loop config/ardupilot_body_rate*.yaml). A file
    whose outputs are torques (scaling: vehicle, torque_limit in N m: config/pid.yaml, asc.yaml,
    ...) is refused: flown as body rates its gains would be wrong by the vehicle's inertia."""
    from fo_control_ros.control import load_params
    from fo_control_ros.paths import share_path
    if path is None:
        if algorithm != 'asc':
            shipped = {'dsac': 'body_rate_dsac.yaml', 'pid': 'body_rate_pid.yaml'}.get(algorithm)
            hint = (f'config/{shipped} is the shipped one for {algorithm}' if shipped
                    else "config/body_rate.yaml is the ASC's")
            raise ValueError(f'--algorithm {algorithm} with body-rate output needs a body-rate '
                             f'parameter file for {algorithm}: give --params-file YAML (its '
                             f'u a rate setpoint in rad/s, scaling: none; {hint})')
        path = share_path('config', 'body_rate.yaml')
    params = load_params(algorithm, path)
    if params.get('scaling', TORQUE_SCALING) == TORQUE_SCALING:
        raise ValueError(f'{path}: its outputs are torques (scaling: '
                         f'{params.get("scaling", TORQUE_SCALING)}, torque_limit in N m), not '
                         'body rates: body-rate output needs a body-rate file (scaling: none, '
                         'torque_limit = rate limit in rad/s, e.g. config/body_rate.yaml for asc)')
    return params


def _name_values(items):
    out = {}
    for it in items or []:
        name, sep, val = it.partition('=')
        try:
            out[name.strip()] = float(val)
        except ValueError:
            raise ValueError(f'--set-param {it!r}: expected NAME=NUMBER') from None
        if not sep or not name.strip():
            raise ValueError(f'--set-param {it!r}: expected NAME=NUMBER')
    return out


def _write_table(outdir, table, summary):
    print(table)
    print(summary)
    with open(os.path.join(outdir, 'metrics.txt'), 'w') as f:
        f.write(table + '\n' + summary + '\n')


def _finish_plots(args, results, outdir, title):
    if not args.no_plots:
        from fo_control_ros.simulation.plots import plot_runs
        paths = plot_runs(results, outdir, title=title)
        print(f'figures: {", ".join(paths)}')
    print(f'output: {os.path.abspath(outdir)}')


def _fly_ros(args, scenario, rate, params, outdir) -> int:
    from fo_control_ros.bag.analysis import run_from_bag
    from fo_control_ros.control import make_controller
    from fo_control_ros.paths import share_path
    from fo_control_ros.simulation.metrics import compute_metrics, format_table
    from fo_control_ros.mavlink.flight import run_offline
    from fo_control_ros.nodes.fly import fly_ros  # the ROS flight: node processes
    if args.realtime:
        raise ValueError('the ROS flight runs in lockstep (the nodes follow the vehicle clock); '
                         'use --in-process')
    files = []
    if args.mode == 'body_rate' or args.params:
        files.append(args.params or share_path('config', 'body_rate.yaml'))
    print(f'loopback flight over ROS: {scenario.name} {scenario.duration:g} s, {args.controller}, '
          f'mode {args.mode}, {rate:g} Hz, lockstep, nodes: mavlink_bridge, reference_model, '
          'controller, recorder', flush=True)
    bag = os.path.join(outdir, 'bag')
    if os.path.exists(bag):
        raise ValueError(f'{bag} exists already: choose another --output')
    bag, events, counters = fly_ros(scenario, args.controller, args.mode, rate, bag_dir=bag,
                                    params_files=files,
                                    log=lambda m: print(m, flush=True),
                                    log_dir=os.path.join(outdir, 'logs'))
    results = {'ros_loopback': run_from_bag(bag, name='ros_loopback', scenario=scenario.name)}
    if not args.no_offline:
        off = run_offline(scenario, make_controller(args.controller, params, dt=1.0 / rate,
                                                    vehicle=scenario.vehicle), args.mode, rate)
        results['offline'] = off
    metrics = {n: compute_metrics(r, scenario.t_from) for n, r in results.items()}
    table = format_table(metrics)
    summary = 'vehicle events: ' + '; '.join(f'{t:.2f}s {e}' for t, e in events) + \
        f'; lockstep timeouts {counters["lockstep_timeouts"]}, ' \
        f'bad datagrams {counters["bad_datagrams"]}'
    _write_table(outdir, table, summary)
    print(f'bag: {bag}')
    _finish_plots(args, results, outdir, f'ROS loopback {args.mode} vs offline')
    return 0 if metrics['ros_loopback']['finite'] else 1


def register(sub):
    """Add this subpackage's subcommands to the fo-control parser."""
    p = sub.add_parser('sitl',
                       help='run the SITL-style MAVLink vehicle (PX4 or ArduPilot flavour) on UDP')
    p.add_argument('--host', default='127.0.0.1', help='address to bind (default 127.0.0.1)')
    p.add_argument('--port', type=int, default=14580,
                   help='UDP port to bind (0: any free port; default 14580)')
    p.add_argument('--remote', action='append', default=[], metavar='HOST:PORT',
                   help='always send to this address (e.g. 127.0.0.1:14540, the bridge/MAVSDK '
                        'port); repeatable')
    p.add_argument('--flavour', choices=('px4', 'ardupilot'), default='px4')
    p.add_argument('--scenario', default='thesis_tracking',
                   help='vehicle, initial state and plant options')
    p.add_argument('--attitude-rate', type=float, default=None,
                   help='ATTITUDE rate (Hz; default 250)')
    p.add_argument('--lockstep', action='store_true',
                   help='advance only when the answering setpoint arrived')
    p.add_argument('--signing-key-file', default=None,
                   help='MAVLink 2 signing key (32 bytes, hex, or passphrase)')
    p.add_argument('--duration', type=float, default=None,
                   help='stop after this many seconds (default: run)')
    p.add_argument('--status', type=float, default=2.0, help='status line every N s (0: quiet)')
    p.set_defaults(func=cmd_sitl)

    p = sub.add_parser('fly',
                       help='fly a controller through MAVLink: --sitl = loopback with the SITL '
                            'vehicle')
    p.add_argument('--sitl', action='store_true',
                   help='start the SITL vehicle and fly over UDP loopback')
    p.add_argument('--connect', default=None, metavar='URL',
                   help='fly an external autopilot (mavutil URL, e.g. udpin:127.0.0.1:14550): '
                        'wait for health, take off, attitude mode (body rates), references, hold, '
                        'land, disarm on the ground')
    p.add_argument('--flavour', choices=('px4', 'ardupilot'), default='px4',
                   help='autopilot flavour for --connect')
    p.add_argument('--takeoff-alt', type=float, default=5.0,
                   help='--connect: take-off altitude (m)')
    p.add_argument('--max-body-rate', type=float, nargs=3, default=(3.8, 3.8, 0.5),
                   metavar=('P', 'Q', 'R'),
                   help='--connect: body-rate setpoint clip in rad/s (default 3.8 3.8 0.5: the '
                        'yaw clip bounds a limit cycle against a lagging autopilot yaw loop, see '
                        'docs/mavlink.md)')
    p.add_argument('--set-param', action='append', default=[], metavar='NAME=VALUE',
                   help='--connect: set an autopilot parameter before take-off, of the type the '
                        'autopilot gives it (REAL32 or an integer type); repeatable')
    p.add_argument('--target-system', type=int, default=1, metavar='SYSID',
                   help='--connect: the autopilot\'s MAVLink system id (PX4 MAV_SYS_ID, ArduPilot '
                        'SYSID_THISMAV; default 1)')
    p.add_argument('--airborne', choices=('land', 'resume'), default='land',
                   help='--connect, vehicle found armed in the air: land (default; hold, then '
                        'land) or resume (take over from the air, no take-off)')
    p.add_argument('--mode', choices=('torque', 'body_rate'), default=None,
                   help='bridge output mode (default: torque with --sitl, body_rate with '
                        '--connect)')
    p.add_argument('--algorithm', '--controller', dest='controller', default='asc',
                   help='asc | dsac | fodsac | sac | pid (--controller: the old spelling)')
    p.add_argument('--params-file', '--params', dest='params', default=None, metavar='YAML',
                   help='controller parameter file (body_rate default: config/body_rate.yaml)')
    p.add_argument('--scenario', default='thesis_tracking')
    p.add_argument('--duration', type=float, default=None,
                   help='override the scenario duration (s)')
    p.add_argument('--rate', type=float, default=None,
                   help='control/ATTITUDE rate (Hz; torque 1000, body_rate 250)')
    p.add_argument('--realtime', action='store_true',
                   help='vehicle on the wall clock (its own process) instead of lockstep; implies '
                        '--in-process')
    p.add_argument('--in-process', action='store_true',
                   help='no ROS: host controller + reference model on the bridge core in this '
                        'process (fast); default: mavlink_bridge, reference_model, controller, '
                        'recorder node processes over DDS')
    p.add_argument('--output', default=None, help='output directory (bag, plots, metrics)')
    p.add_argument('--no-offline', action='store_true', help='skip the offline comparison run')
    p.add_argument('--no-bag', action='store_true')
    p.add_argument('--no-plots', action='store_true')
    p.set_defaults(func=cmd_fly)


