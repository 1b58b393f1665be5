"""`fo-control robustness [--quick] --output DIR`: the robustness table (docs/robustness.md).

The table is the campaign sim/campaigns/robustness.yaml, narrowed by the options and run by the
campaign engine in DIR/campaign/ (results.parquet; a second run flies only the cells not yet
there). `--from-json DIR/robustness.json` re-renders a table already flown; `--doc FILE`
rewrites the generated section of FILE (docs/robustness.md) with it."""
import os


def register(sub):
    p = sub.add_parser('robustness',
                       help='robustness table: controllers x perturbations (JSON, CSV, heatmap)')
    p.add_argument('--output', required=True, help='directory for robustness.json / .csv / .png')
    p.add_argument('--quick', action='store_true',
                   help='a small subset with short runs (seconds of CPU)')
    p.add_argument('--workers', type=int, default=2, help='processes (default 2)')
    p.add_argument('--duration', type=float, default=None,
                   help='seconds per cell (default 20, quick 4)')
    p.add_argument('--variants', default=None,
                   help='comma list of variants, e.g. dsac,pid,asc+dob,asc@asc_actuators '
                        '(controller[@parameter file][+option...]; default: the controllers '
                        'of sim/campaigns/robustness.yaml)')
    p.add_argument('--perturbations', default=None,
                   help='comma list of single perturbations (default: all), e.g. '
                        'dead_zone,gyro_noise_bias')
    p.add_argument('--models', default=None,
                   help='comma list of actuator models: ideal, full (default both)')
    p.add_argument('--maneuvers', default=None,
                   help='comma list of maneuvers: thesis, hard (default both)')
    p.add_argument('--no-combined', action='store_true', help='skip the combined worst pairs')
    p.add_argument('--executor', default='process', choices=('inline', 'process', 'dask'),
                   help='where the cells run (default: a process pool of --workers)')
    p.add_argument('--core', default='auto', choices=('auto', 'compiled', 'python'),
                   help='closed-loop core of the cells: auto (default) the compiled one where it '
                        'covers the cell, else the Python loop; python the Python loop for all '
                        '(the same trajectories)')
    p.add_argument('--from-json', default=None,
                   help='do not fly: re-render the outputs of this robustness.json')
    p.add_argument('--doc', default=None,
                   help='rewrite the generated table section of this Markdown file '
                        '(docs/robustness.md)')
    p.set_defaults(func=_run)


def _command(args):
    """The command line that flies this table (without --output and --doc)."""
    parts = ['fo-control robustness'] + (['--quick'] if args.quick else [])
    for flag in ('variants', 'perturbations', 'models', 'maneuvers', 'duration'):
        if getattr(args, flag) is not None:
            parts.append(f'--{flag} {getattr(args, flag):g}' if flag == 'duration'
                         else f'--{flag} {getattr(args, flag)}')
    if args.no_combined:
        parts.append('--no-combined')
    if args.core != 'auto':
        parts.append(f'--core {args.core}')
    return ' '.join(parts)


def _pick(text, accepted, what):
    out = [x for x in text.split(',') if x]
    bad = [x for x in out if x not in accepted]
    if bad or not out:
        raise ValueError(f'--{what} {text!r} refused; accepted: a comma list of '
                         f'{", ".join(accepted)}')
    return tuple(out)


def _run(args):
    from fo_control_ros.robustness.table import (QUICK, campaign_dict, load_table_campaign,
                                                 run_campaign_table, summary, table_campaign,
                                                 write_outputs)
    if args.duration is not None and not args.duration > 0:
        raise ValueError(f'--duration = {args.duration} refused; accepted: a number > 0 (s)')
    variants = None
    if args.variants:
        from fo_control_ros.campaign.variants import parse_variant
        variants = [parse_variant(v) for v in args.variants.split(',') if v]
    from fo_control_ros.simulation.perturbations import SINGLE
    narrow = dict(
        variants=variants,
        perturbations=_pick(args.perturbations, SINGLE, 'perturbations')
        if args.perturbations else None,
        models=_pick(args.models, ('ideal', 'full'), 'models') if args.models else None,
        maneuvers=_pick(args.maneuvers, ('thesis', 'hard'), 'maneuvers')
        if args.maneuvers else None,
        duration=args.duration, combined=False if args.no_combined else None, core=args.core)
    if args.workers < 1:
        raise ValueError(f'--workers = {args.workers} refused; accepted: an integer >= 1')
    command = None if args.from_json else _command(args)
    if args.from_json:
        import json
        with open(args.from_json) as f:
            records = json.load(f)
        if isinstance(records, dict):                 # a doc's records (docs/robustness.json)
            command, records = records.get('command'), records['records']
    else:
        data = table_campaign(campaign_dict(QUICK) if args.quick else load_table_campaign(),
                              **narrow)
        records = run_campaign_table(data, workers=args.workers,
                                     log=lambda m: print(m, flush=True), kind=args.executor,
                                     outdir=os.path.join(args.output, 'campaign'))
    from fo_control_ros.robustness.goals import (accuracy_goals, accuracy_lines, check_goals,
                                                 goal_lines)
    # the comparisons are asked against the PID, when it is in the table; the others always
    goals = check_goals(records) or None
    accuracy = accuracy_goals(records)
    if goals is not None:
        for v, g in accuracy.items():
            goals.setdefault(v, {})['accuracy'] = g
    paths = write_outputs(records, args.output, goals)
    for line in summary(records):
        print(line)
    if goals is not None:
        for line in goal_lines({v: g for v, g in goals.items() if 'bounded' in g}):
            print(line)
    for line in accuracy_lines(accuracy):
        print(line)
    if args.doc:
        from fo_control_ros.robustness.table import update_doc
        paths['doc'] = update_doc(args.doc, records, command)
    for k, v in paths.items():
        print(f'{k}: {os.path.abspath(v)}')
    return 0
