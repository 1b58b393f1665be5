"""`fo-control` subcommands of the bag subpackage: bag info / bag recover, analyze (no ROS;
`replay` is a node: cli/nodes.py).

    fo-control bag info BAG              topics, types, counts, duration (and any damage found)
    fo-control bag recover IN OUT        rewrite every intact message of a damaged/killed bag
                                         into OUT
    fo-control analyze BAG [--namespace NS] [--output D]
                                         metrics table and thesis-style plots from a bag, every
                                         vehicle (namespace) in it, no ROS
"""
import argparse
import os
import sys


def cmd_info(args):
    from fo_control_ros.bag.tools import format_info, info
    d = info(args.bag)
    print(format_info(d))
    if d['errors']:
        print(f"fo-control bag info: {args.bag} is damaged ({len(d['errors'])} problem(s) above); "
              f"'fo-control bag recover' rebuilds the intact part", file=sys.stderr)
        return 1
    return 0


def cmd_recover(args):
    from fo_control_ros.bag.tools import recover
    count, errors = recover(args.input, args.output)
    for f, off, reason in errors:
        print(f'damage: {f}: offset {off}: {reason}', file=sys.stderr)
    print(f'recovered {count} messages into {args.output}')
    return 0


def cmd_analyze(args):
    from fo_control_ros.simulation.metrics import compute_metrics, format_table
    from fo_control_ros.simulation.plots import plot_runs

    from fo_control_ros.bag.analysis import run_from_bag, vehicles
    import warnings
    name = args.name or os.path.basename(os.path.abspath(args.bag).rstrip(os.sep))
    results = {}
    with warnings.catch_warnings(record=True) as caught:   # one line each, no source lines
        warnings.simplefilter('always')
        # every vehicle of the bag (one per namespace with a fo/attitude topic), or the one named
        spaces = ['/' + args.namespace.strip('/')] if args.namespace else (vehicles(args.bag)
                                                                           or ['/'])
        single = spaces == ['/']
        for ns in spaces:
            run = name if single else f'{name}:{ns}'
            results[run] = (ns, run_from_bag(args.bag, name=run, scenario=args.title or run,
                                             namespace=ns))
    for text in dict.fromkeys(str(w.message) for w in caught):   # each damage once
        print(f'fo-control analyze: warning: {text}', file=sys.stderr)
    metrics = {}
    for run, (ns, result) in results.items():
        t_from = args.t_from if args.t_from is not None else min(5.0, float(result.t[-1]) / 2)
        metrics[run] = compute_metrics(result, t_from=t_from)
        print(('' if single else f'{run}: namespace {ns}: ')
              + f'{len(result.t)} steps, {result.t[-1]:.3f} s; metrics from t >= {t_from:g} s')
    print(format_table(metrics))
    if not args.no_plots:
        for run, (ns, result) in results.items():
            outdir = args.output or os.path.join(os.path.dirname(os.path.abspath(args.bag)),
                                                 name + '_plots')
            if not single:
                outdir = os.path.join(outdir, ns.strip('/'))
            for p in plot_runs({run: result}, outdir):
                print(f'plot: {p}')
    return 0


def register(sub):
    """Add this subpackage's subcommands to the fo-control parser."""
    p = sub.add_parser('bag', help='inspect or recover rosbag2 MCAP bags (no ROS needed)')
    bsub = p.add_subparsers(dest='bag_command', metavar='BAG_COMMAND')
    q = bsub.add_parser('info', help='topics, types, message counts, duration')
    q.add_argument('bag', help='bag directory or .mcap file')
    # the default now: exit 1 if damaged
    q.add_argument('--strict', action='store_true', help=argparse.SUPPRESS)
    q.set_defaults(func=cmd_info)
    q = bsub.add_parser('recover',
                        help='rewrite every intact message of a damaged or unfinished bag')
    q.add_argument('input', help='damaged bag directory or .mcap file')
    q.add_argument('output', help='new bag directory (must not exist)')
    q.set_defaults(func=cmd_recover)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])

    p = sub.add_parser('analyze', help='metrics table and plots from a recorded bag (no ROS)')
    p.add_argument('bag', help='bag directory or .mcap file')
    p.add_argument('--output', default='',
                   help='plot directory (default BAG_plots next to the bag)')
    p.add_argument('--t-from', type=float, default=None,
                   help='metrics window start (s; default min(5, T/2))')
    p.add_argument('--name', default='', help='run name in table and legends (default bag name)')
    p.add_argument('--title', default='', help='plot title (default run name)')
    p.add_argument('--no-plots', action='store_true', help='only print the metrics')
    p.add_argument('--namespace', default='', metavar='NS',
                   help='the vehicle to analyse (e.g. uav1; default: every vehicle in the bag)')
    p.set_defaults(func=cmd_analyze)
